//! `ffd` — the ffhand daemon and command-line tool.
//!
//! Exit status: 0 success, 1 a domain answer that is a failure (no IK solution), 2 bad input
//! or usage. Errors go to stderr as one line.

// The doc comments of the command-line types are clap's `--help` texts: JSON shapes such as
// `[x,y,z]` in them are not intra-doc links.
#![allow(rustdoc::broken_intra_doc_links)]

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod args;
mod forces;
mod json_in;
mod kin;
mod plan;
mod polyhedron;
mod svg;

/// The ffhand daemon and command-line tool: kinematics and grasp forces of the four-fingered
/// hand.
#[derive(Debug, Parser)]
#[command(name = "ffd", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Closed-form kinematics of one finger (eq. 1, Theorems 1–3).
    Kin(kin::KinArgs),
    /// Solve the grasp-force LP (eq. 34–36) for given contacts; prints JSON. Infeasible is an
    /// answer (exit 0); a malformed problem is an error (exit 2).
    Forces(forces::ForcesArgs),
    /// The constraint polyhedron of one contact (§3.2, Fig. 12): JSON, and with --svg a
    /// picture of it inside its friction cone.
    Polyhedron(polyhedron::PolyhedronArgs),
    /// Plan a grasp of an object (§3.4: object position, base joints and contacts optimised
    /// in turns); text, --json, or an SVG like Fig. 14. Exit 1 when the initial grasp is
    /// unreachable or infeasible.
    Plan(plan::PlanArgs),
}

/// A failure with its exit status: 1 for a domain answer, 2 for bad input.
#[derive(Debug)]
pub struct CliError {
    /// Process exit status.
    pub status: u8,
    /// One line for stderr.
    pub message: String,
}

impl CliError {
    /// Bad input or usage (exit 2).
    pub fn input(message: impl Into<String>) -> Self {
        Self {
            status: 2,
            message: message.into(),
        }
    }

    /// A well-formed question whose answer is a failure (exit 1).
    pub fn domain(message: impl Into<String>) -> Self {
        Self {
            status: 1,
            message: message.into(),
        }
    }
}

/// Prints one JSON value as a line on stdout. A closed pipe (`ffd … | head`) is not an error.
pub fn print_json(value: &serde_json::Value) -> Result<(), CliError> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{value}").and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(CliError::input(format!("cannot write to stdout: {e}")))
        }
        _ => Ok(()),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Kin(args) => kin::run(args),
        Command::Forces(args) => forces::run(args),
        Command::Polyhedron(args) => polyhedron::run(args),
        Command::Plan(args) => plan::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ffd: {}", e.message);
            ExitCode::from(e.status)
        }
    }
}
