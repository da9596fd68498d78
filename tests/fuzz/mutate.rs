//! Mutations of a valid input for the fuzz campaigns (proptest): byte deletions, insertions,
//! truncation, a duplicated line and tokens that break parsers and range checks (NaN, ±∞,
//! huge and tiny numbers, empty arrays, stray brackets, NUL). Shared by the workspace's
//! campaigns (`tests/fuzz_loaders.rs`) and ffd's (its configuration and `ffd forces`
//! input), which include this file by path.
// Each including test uses its own part.
#![allow(dead_code)]

use proptest::prelude::*;

/// Tokens that parsers and range checks must refuse cleanly.
const TOKENS: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "NaN",
    "1e308",
    "-1e308",
    "1e999",
    "0",
    "-1",
    "-0.0",
    "1e-320",
    "18446744073709551616",
    "\"\"",
    "[]",
    "{}",
    "[[",
    "]]",
    "=",
    "\n[",
    "\n[[fault]]\n",
    "\0",
    "true",
    "\"x\"",
    ",",
    "<",
    "/>",
    "</robot>",
    "f 1 2 99999999",
    "v nan 0 0",
];

/// One edit at a position (taken modulo the input's length).
#[derive(Clone, Debug)]
pub enum Edit {
    Delete { at: usize, len: usize },
    Insert { at: usize, byte: u8 },
    Token { at: usize, token: &'static str },
    Truncate { at: usize },
    DuplicateLine { at: usize },
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), 1..24usize).prop_map(|(at, len)| Edit::Delete { at, len }),
        (any::<usize>(), any::<u8>()).prop_map(|(at, byte)| Edit::Insert { at, byte }),
        (any::<usize>(), prop::sample::select(TOKENS))
            .prop_map(|(at, token)| Edit::Token { at, token }),
        any::<usize>().prop_map(|at| Edit::Truncate { at }),
        any::<usize>().prop_map(|at| Edit::DuplicateLine { at }),
    ]
}

/// One to five edits.
pub fn edits() -> impl Strategy<Value = Vec<Edit>> {
    prop::collection::vec(edit(), 1..6)
}

/// `input` with `edits` applied in order.
pub fn apply(input: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut v = input.to_vec();
    for e in edits {
        let n = v.len().max(1);
        match *e {
            Edit::Delete { at, len } => {
                let a = at % n;
                let b = (a + len).min(v.len());
                if a < b {
                    v.drain(a..b);
                }
            }
            Edit::Insert { at, byte } => v.insert((at % n).min(v.len()), byte),
            Edit::Token { at, token } => {
                let a = (at % n).min(v.len());
                // Replace the word at `a` (up to the next separator) by the token.
                let end = v[a..]
                    .iter()
                    .position(|c| b" \t\n,=]\"<>".contains(c))
                    .map_or(v.len(), |k| a + k);
                v.splice(a..end, token.bytes());
            }
            Edit::Truncate { at } => v.truncate(at % n),
            Edit::DuplicateLine { at } => {
                let a = (at % n).min(v.len());
                let start = v[..a]
                    .iter()
                    .rposition(|c| *c == b'\n')
                    .map_or(0, |k| k + 1);
                let end = v[a..]
                    .iter()
                    .position(|c| *c == b'\n')
                    .map_or(v.len(), |k| a + k + 1);
                let line = v[start..end].to_vec();
                v.splice(end..end, line);
            }
        }
    }
    v
}

/// Cases of a campaign: `FFHAND_FUZZ_CASES`, or a short CI campaign of `default`.
pub fn cases(default: u32) -> u32 {
    std::env::var("FFHAND_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}
