//! `ffd bench-picks` end to end: two parts (the door mirror by name, the catalogue's clip by
//! file) × two perturbed trials, twice with the same seed. The JSON is the same both times but
//! for `timing`, the door mirror is held, every failure names its phase and reason, the clip is
//! refused by the planner with its reason and no trial, and the SVG draws both parts. And one nominal pick of the door mirror on MuJoCo, compared with the
//! same trial on ffsim. Run from `/`, so nothing is found relative to the repository.

mod support;

use std::process::Command;

/// `ffd bench-picks ARGS` from `/`: it must succeed; its JSON.
fn bench_picks(args: &[&str]) -> serde_json::Value {
    let out = Command::new(support::FFD)
        .current_dir("/")
        .arg("bench-picks")
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(stdout.lines().last().unwrap()).unwrap()
}

fn bench(svg: &std::path::Path) -> serde_json::Value {
    let clip = support::shipped("config/catalogue/clip.toml");
    bench_picks(&[
        "door_mirror",
        clip.to_str().unwrap(),
        "--trials",
        "2",
        "--seed",
        "3",
        "--jobs",
        "2",
        "--json",
        "--svg",
        svg.to_str().unwrap(),
    ])
}

fn strip_timing(v: &mut serde_json::Value) {
    if let Some(o) = v.as_object_mut() {
        o.remove("timing");
        for (_, x) in o.iter_mut() {
            strip_timing(x);
        }
    } else if let Some(a) = v.as_array_mut() {
        a.iter_mut().for_each(strip_timing);
    }
}

#[test]
fn the_same_seed_gives_the_same_benchmark_and_every_failure_is_named() {
    let dir = support::tempdir("bench_picks");
    let svg = dir.join("picks.svg");
    let mut a = bench(&svg);
    let parts = a["parts"].as_array().unwrap();
    assert_eq!(parts.len(), 2, "{a:#}");
    assert_eq!(parts[0]["part"], "door_mirror");
    assert_eq!(parts[1]["part"], "clip");
    for p in parts {
        let trials = p["trials"].as_u64().unwrap();
        let failed: u64 = p["failures"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| {
                assert!(f["phase"].is_string() && f["reason"].is_string(), "{f:#}");
                f["count"].as_u64().unwrap()
            })
            .sum();
        assert_eq!(p["succeeded"].as_u64().unwrap() + failed, trials, "{p:#}");
        for t in p["trials_detail"].as_array().unwrap() {
            assert!(t["world"]["mu_scale"].as_f64().unwrap() >= 0.8);
            assert!(t["timing"]["wall_s"].as_f64().unwrap() > 0.0);
        }
    }
    assert!(parts[0]["succeeded"].as_u64().unwrap() >= 1, "{a:#}");
    // The clip's pads would sit on its 14 mm ring: refused, not tried.
    let refused = parts[1]["refused"].as_str().unwrap_or_default();
    assert!(refused.contains("too curved for a flat pad"), "{a:#}");
    assert_eq!(parts[1]["trials"], 0, "{a:#}");
    let picture = std::fs::read_to_string(&svg).unwrap();
    assert!(picture.contains("door_mirror") && picture.contains("clip"));
    let mut b = bench(&svg);
    strip_timing(&mut a);
    strip_timing(&mut b);
    assert_eq!(a, b, "the same seed gave another benchmark");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `ffd bench-picks door_mirror --nominal --trials 1 --json EXTRA` from `/`.
fn nominal_mirror(extra: &[&str]) -> serde_json::Value {
    let args = [
        "door_mirror",
        "--nominal",
        "--trials",
        "1",
        "--seed",
        "3",
        "--json",
    ];
    bench_picks(&[&args[..], extra].concat())
}

#[test]
fn a_nominal_pick_on_mujoco_is_held_and_agrees_with_ffsim() {
    let dir = support::tempdir("bench_picks_mujoco");
    let on_ffsim = dir.join("ffsim.json");
    let ffsim = nominal_mirror(&[]);
    assert_eq!(ffsim["physics"], "ffsim");
    std::fs::write(&on_ffsim, ffsim.to_string()).unwrap();
    let mujoco = nominal_mirror(&[
        "--physics",
        "mujoco",
        "--compare",
        on_ffsim.to_str().unwrap(),
    ]);
    assert_eq!(mujoco["physics"], "mujoco");
    let part = &mujoco["parts"][0];
    assert_eq!(part["succeeded"], 1, "{mujoco:#}");
    assert_eq!(part["compared_with"]["physics"], "ffsim");
    assert_eq!(part["compared_with"]["trials"], 1);
    assert_eq!(part["disagreements"], serde_json::json!([]), "{mujoco:#}");
    std::fs::remove_dir_all(&dir).unwrap();
}
