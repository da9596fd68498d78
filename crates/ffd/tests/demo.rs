//! `ffd demo` end to end: the door-mirror pick of §5 on the simulator, in lockstep (all its
//! checks, including no deadline miss) and in real time (the physics checks; a loaded CI
//! machine may miss deadlines, which the real-time run reports but does not fail on). One
//! test, so the two runs do not compete for the two cores; each uses a private prefix and
//! the demo stops its children on every exit path.

use std::process::Command;

fn demo(extra: &[&str]) -> serde_json::Value {
    let dir = std::env::temp_dir().join(format!("ffd_demo_test_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rec = dir.join(format!("demo{}.mcap", extra.len()));
    // From `/`, with the shipped part by name: nothing found relative to the repository.
    let out = Command::new(env!("CARGO_BIN_EXE_ffd"))
        .current_dir("/")
        .args(["demo", "--json", "--recording", rec.to_str().unwrap()])
        .args(extra)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let last = stdout.lines().last().unwrap_or("");
    let j: serde_json::Value = serde_json::from_str(last).unwrap_or_else(|e| {
        panic!(
            "last line is not JSON ({e}): {stdout}\n{}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    assert_eq!(
        out.status.success(),
        j["success"] == true,
        "exit status and success agree"
    );
    // The recording replays bit for bit.
    let replay = Command::new(env!("CARGO_BIN_EXE_ffd"))
        .args(["replay", rec.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        replay.status.success(),
        "replay: {}",
        String::from_utf8_lossy(&replay.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
    j
}

fn check(j: &serde_json::Value) {
    assert_eq!(j["success"], true, "{j:#}");
    for key in [
        "phases",
        "plan",
        "force_error_pct",
        "min_margin",
        "max_slip_mm",
        "deadline_misses",
        "stale_frames",
        "recording",
    ] {
        assert!(j.get(key).is_some(), "summary lacks {key}");
    }
    let names: Vec<&str> = j["phases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    for phase in [
        "plan",
        "preshape",
        "approach",
        "squeeze",
        "hold",
        "lift",
        "rotate",
        "bank",
        "turn back and put down",
        "release",
    ] {
        assert!(names.contains(&phase), "no {phase} in {names:?}");
    }
    assert!(
        j["phases"]
            .as_array()
            .unwrap()
            .iter()
            .all(|p| p["outcome"] == "ok")
    );
    assert!(j["plan"]["d_min"].as_f64().unwrap() > 13.0);
    assert!(j["force_error_pct"].as_f64().unwrap() < 10.0);
    assert!(
        j["min_margin"].as_f64().unwrap() > 0.0,
        "the forces stayed inside their polyhedra"
    );
    assert!(j["max_slip_mm"].as_f64().unwrap() < 1.0);
    assert_eq!(j["lifted"], true);
}

/// True when the run ended in the fault a stalled daemon or simulator gets: stale feedback,
/// or the drives' command watchdog (drive fault) after the daemon lost at least half the
/// 0.1 s timeout's frames.
fn stalled(j: &serde_json::Value) -> bool {
    j["phases"].as_array().into_iter().flatten().any(|p| {
        let f = &p["fault"];
        let reason = f["reason"].as_str().unwrap_or("");
        reason == "stale feedback"
            || (reason == "drive fault" && f["sequence_gaps"].as_u64().unwrap_or(0) >= 50)
    })
}

/// `--truth`: a line per 10 ms of bus time, and while the arm holds the lifted part still, all
/// four pads on it with the simulator's forces near the daemon's references.
fn check_truth(path: &std::path::Path) {
    let text = std::fs::read_to_string(path).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert!(lines.len() > 2000, "{} lines", lines.len());
    let mut last_t = -1.0;
    let mut lifted = 0;
    for l in &lines {
        let t = l["t_s"].as_f64().unwrap();
        assert!(t >= last_t + 0.0099, "{t} after {last_t}");
        last_t = t;
        for key in [
            "object_position_mm",
            "object_rotation_wxyz",
            "slip_mm",
            "gravity_hand_mps2",
        ] {
            assert!(l[key].is_array(), "no {key}: {l}");
        }
        let Some(ts) = l["scenario_s"].as_f64() else {
            continue;
        };
        // Where the arm holds still (lifted, rotated, banked): the force loop has caught up
        // with the re-solved references.
        if [(2.5, 3.0), (6.5, 7.0), (11.0, 12.0)]
            .iter()
            .any(|&(a, b)| (a..b).contains(&ts))
        {
            lifted += 1;
            assert_eq!(l["on_seat"], false, "{l}");
            assert_eq!(l["contact_mask"], 15, "{l}");
            for i in 0..4 {
                let v = |key: &str| -> [f64; 3] {
                    std::array::from_fn(|k| l[key][i][k].as_f64().unwrap())
                };
                let (f, r) = (v("contact_force_hand"), v("force_ref_hand"));
                let diff = (0..3).map(|k| (f[k] - r[k]).powi(2)).sum::<f64>().sqrt();
                let norm = r.iter().map(|x| x * x).sum::<f64>().sqrt();
                assert!(diff <= 0.3 * norm, "pad {i} at {ts} s: {f:?} vs {r:?}");
            }
        }
    }
    assert!(lifted > 150, "{lifted} lines while lifted and still");
}

#[test]
fn the_door_mirror_pick_succeeds_in_lockstep_and_in_real_time() {
    let truth = std::env::temp_dir().join(format!("ffd_demo_truth_{}.jsonl", std::process::id()));
    let lockstep = demo(&["--lockstep", "--truth", truth.to_str().unwrap()]);
    check(&lockstep);
    check_truth(&truth);
    std::fs::remove_file(&truth).unwrap();
    assert_eq!(lockstep["deadline_misses"], 0);
    assert_eq!(lockstep["stale_frames"], 0);
    // Real time on a shared machine: a stall of the daemon as long as the shipped timeouts
    // (0.1 s, seen on this 2-vCPU VM even under SCHED_FIFO) is answered with the safe state,
    // as it must be. Such a run is retried, at most twice; any other failure fails at once.
    let mut realtime = demo(&[]);
    for _ in 0..2 {
        if !stalled(&realtime) {
            break;
        }
        eprintln!("the real-time run met a stall of the machine and faulted safely; again");
        realtime = demo(&[]);
    }
    check(&realtime);
    // A dead motor during the hold: the demo fails, and says in which phase and why.
    let faulted = demo(&["--lockstep", "--fault", "dead_motor,at=8,axis=2"]);
    assert_eq!(faulted["success"], false);
    let phases = faulted["phases"].as_array().unwrap();
    let fault = phases
        .iter()
        .find(|p| p["outcome"] == "fault")
        .unwrap_or_else(|| panic!("no phase ended in the fault: {faulted:#}"));
    assert_eq!(fault["fault"]["reason"], "drive fault", "{fault:#}");
    assert!(fault["fault"]["cycles"].as_u64().unwrap() > 1000);
}
