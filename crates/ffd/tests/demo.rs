//! `ffd demo` end to end: the door-mirror pick of §5 on the simulator, in lockstep (all its
//! checks, including no deadline miss) and in real time (the physics checks; a loaded CI
//! machine may miss deadlines, which the real-time run reports but does not fail on). One
//! test, so the two runs do not compete for the two cores; each uses a private prefix and
//! the demo stops its children on every exit path.

use std::process::Command;

fn demo(extra: &[&str]) -> serde_json::Value {
    demo_then(extra, |_| {})
}

/// The demo, then `inspect` on its recording before it is removed.
fn demo_then(extra: &[&str], inspect: impl FnOnce(&std::path::Path)) -> serde_json::Value {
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
    inspect(&rec);
    let _ = std::fs::remove_dir_all(&dir);
    j
}

/// A JSON message's `{x, y, z}` as a vector.
fn xyz(v: &serde_json::Value) -> nalgebra::Vector3<f64> {
    nalgebra::Vector3::new(
        v["x"].as_f64().unwrap(),
        v["y"].as_f64().unwrap(),
        v["z"].as_f64().unwrap(),
    )
}

/// The recording's Foxglove channels: `/tf` composed from `hand` to each pad equals ffkin's
/// closed-form FK at the joint values recorded with it (`/hand/joint_states` of the same
/// tick) to 1e-6 mm, every URDF link has its transform, the part has a pose, and while the
/// grasp holds every finger has an estimated and a reference force arrow and the plan's
/// contacts with their cones.
fn check_foxglove(rec: &std::path::Path) {
    use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
    let bytes = std::fs::read(rec).unwrap();
    let mut by_topic: std::collections::HashMap<String, Vec<(u64, serde_json::Value)>> =
        Default::default();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let topic = m.channel.topic.clone();
        if [
            "/tf",
            "/hand/joint_states",
            "/hand/scene",
            "/hand/phase",
            "/part/scene",
        ]
        .contains(&topic.as_str())
        {
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            by_topic.entry(topic).or_default().push((m.log_time, v));
        }
    }
    let hand = ffkin::HandModel::default_hand();
    let joints: std::collections::HashMap<u64, Vec<f64>> = by_topic["/hand/joint_states"]
        .iter()
        .map(|(t, v)| {
            let q = v["position"].as_array().unwrap();
            (*t, q.iter().map(|x| x.as_f64().unwrap()).collect())
        })
        .collect();
    let urdf_links = urdf_rs::read_from_string(ffkin::DEFAULT_URDF)
        .unwrap()
        .links;
    let (mut compared, mut worst_mm) = (0, 0.0f64);
    let mut part_poses = 0;
    for (t, tf) in &by_topic["/tf"] {
        let q = &joints[t];
        let mut poses: std::collections::HashMap<String, Isometry3<f64>> =
            [("hand".to_string(), Isometry3::identity())].into();
        let transforms = tf["transforms"].as_array().unwrap();
        // Parents before children: compose until every frame is placed.
        while poses.len() < transforms.len() + 1 {
            let before = poses.len();
            for x in transforms {
                let (parent, child) = (
                    x["parent_frame_id"].as_str().unwrap(),
                    x["child_frame_id"].as_str().unwrap(),
                );
                if let (Some(p), false) = (poses.get(parent).copied(), poses.contains_key(child)) {
                    let r = &x["rotation"];
                    let rot = UnitQuaternion::from_quaternion(Quaternion::new(
                        r["w"].as_f64().unwrap(),
                        r["x"].as_f64().unwrap(),
                        r["y"].as_f64().unwrap(),
                        r["z"].as_f64().unwrap(),
                    ));
                    let local =
                        Isometry3::from_parts(Translation3::from(xyz(&x["translation"])), rot);
                    poses.insert(child.to_string(), p * local);
                }
            }
            assert!(
                poses.len() > before,
                "/tf at {t}: frames not connected to hand"
            );
        }
        for l in &urdf_links {
            assert!(
                poses.contains_key(&l.name),
                "/tf at {t} has no frame {}",
                l.name
            );
        }
        part_poses += usize::from(poses.contains_key("part"));
        for (i, finger) in hand.fingers().iter().enumerate() {
            let axis = |k: usize| ffipc::axis_index(i, k).map_or(0.0, |a| q[a]);
            let fq = ffkin::FingerJoints {
                q1: axis(1),
                q2: axis(2),
                q3: axis(3),
                q4: axis(4),
                q5: axis(5),
            };
            let fk = finger.fk(&fq);
            let pad = poses[&format!("finger{i}_pad")];
            let p_mm = pad.translation.vector * 1e3;
            let err = (p_mm - finger.point_to_hand(&fk.p)).norm();
            let z_err =
                (pad.rotation * nalgebra::Vector3::z() - finger.vector_to_hand(&fk.z5)).norm();
            let x_err =
                (pad.rotation * nalgebra::Vector3::x() - finger.vector_to_hand(&fk.x5)).norm();
            assert!(err < 1e-6, "/tf at {t}: pad {i} {err} mm from the FK");
            assert!(
                z_err < 1e-9 && x_err < 1e-9,
                "/tf at {t}: pad {i} axes off the FK's"
            );
            worst_mm = worst_mm.max(err);
            compared += 1;
        }
    }
    assert!(compared > 1000, "{compared} pad poses compared");
    // 25 Hz of /tf over the demo's ~27 s of bus time.
    assert!(
        part_poses > 400,
        "the part has a pose in {part_poses} /tf messages"
    );
    eprintln!("/tf against ffkin's FK: {compared} pad poses, worst {worst_mm:.2e} mm");
    // While holding: arrows and contacts.
    let hold_from = by_topic["/hand/phase"]
        .iter()
        .find(|(_, v)| v["phase"] == "hold")
        .map(|(t, _)| *t)
        .expect("the grasp held");
    let (_, scene) = by_topic["/hand/scene"]
        .iter()
        .find(|(t, _)| *t > hold_from + 2_000_000_000)
        .unwrap();
    let entities = scene["entities"].as_array().unwrap();
    let forces = entities.iter().find(|e| e["id"] == "forces").unwrap();
    assert_eq!(forces["arrows"].as_array().unwrap().len(), 8, "{forces:#}");
    let contacts = entities.iter().find(|e| e["id"] == "contacts").unwrap();
    assert_eq!(contacts["spheres"].as_array().unwrap().len(), 4);
    assert_eq!(contacts["cylinders"].as_array().unwrap().len(), 4);
    let part = &by_topic["/part/scene"][0].1["entities"][0];
    assert_eq!(part["frame_id"], "part");
    assert_eq!(part["models"][0]["media_type"], "model/stl");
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
    // The whole estimate's and the truth's errors beside the tracked one; the part stayed in
    // the hand.
    let pct = |key: &str| j[key].as_f64().unwrap_or_else(|| panic!("{key}: {j:#}"));
    for key in ["estimate_error_pct", "true_force_error_pct"] {
        assert!(pct(key).is_finite() && pct(key) > 0.0, "{key}: {j:#}");
    }
    assert!(pct("max_object_drift_mm") < 5.0, "{j:#}");
    // And each finger's: the true force against its reference, the estimate against the truth.
    for key in ["true_force_error_pct", "estimate_vs_true_pct"] {
        let by_finger = j["by_finger"][key]
            .as_array()
            .unwrap_or_else(|| panic!("{j:#}"));
        assert_eq!(by_finger.len(), 4, "{j:#}");
        assert!(
            by_finger
                .iter()
                .all(|v| v.as_f64().is_some_and(|v| v > 0.0)),
            "{key}: {j:#}"
        );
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
/// four pads on it, the part still in the hand, and each pad's force over each still window near
/// the daemon's reference.
///
/// The window's mean force is judged, not each sample: once the force loop no longer walks the
/// part (Hold integrates only the internal part of the errors), a pad's simulated force can
/// alternate at about 30 Hz between two states of its 3 × 3 pressure samples (the door mirror's
/// pad 3: (−21.8, −7.7, 12.7) N and (−13.8, −6.2, 15.2) N) while the part stays within 0.01 mm
/// and the joints do not move; the part's stillness is asserted below, and the force it
/// receives on average is what the force loop delivers.
fn check_truth(path: &std::path::Path) {
    const WINDOWS: [(f64, f64); 3] = [(2.5, 3.0), (6.5, 7.0), (11.0, 12.0)];
    let text = std::fs::read_to_string(path).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert!(lines.len() > 2000, "{} lines", lines.len());
    let mut last_t = -1.0;
    let mut lifted = 0;
    // Per window: Σ true force and Σ reference per pad, the samples, the part's position range.
    let mut sums = [(
        [[0.0f64; 3]; 4],
        [[0.0f64; 3]; 4],
        0usize,
        [f64::INFINITY; 3],
        [f64::NEG_INFINITY; 3],
    ); 3];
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
        let Some(w) = WINDOWS.iter().position(|&(a, b)| (a..b).contains(&ts)) else {
            continue;
        };
        lifted += 1;
        assert_eq!(l["on_seat"], false, "{l}");
        assert_eq!(l["contact_mask"], 15, "{l}");
        let (f_sum, r_sum, n, lo, hi) = &mut sums[w];
        *n += 1;
        for i in 0..4 {
            for k in 0..3 {
                f_sum[i][k] += l["contact_force_hand"][i][k].as_f64().unwrap();
                r_sum[i][k] += l["force_ref_hand"][i][k].as_f64().unwrap();
            }
        }
        for k in 0..3 {
            let p = l["object_position_mm"][k].as_f64().unwrap();
            lo[k] = lo[k].min(p);
            hi[k] = hi[k].max(p);
        }
    }
    assert!(lifted > 150, "{lifted} lines while lifted and still");
    for (w, (f_sum, r_sum, n, lo, hi)) in sums.iter().enumerate() {
        assert!(*n > 40, "window {:?}: {n} lines", WINDOWS[w]);
        let spread = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt();
        assert!(
            spread < 0.5,
            "window {:?}: the part moved {spread} mm",
            WINDOWS[w]
        );
        for i in 0..4 {
            let (f, r) = (
                f_sum[i].map(|x| x / *n as f64),
                r_sum[i].map(|x| x / *n as f64),
            );
            let diff = (0..3).map(|k| (f[k] - r[k]).powi(2)).sum::<f64>().sqrt();
            let norm = r.iter().map(|x| x * x).sum::<f64>().sqrt();
            assert!(
                diff <= 0.3 * norm,
                "pad {i} over {:?} s: mean {f:?} vs {r:?}",
                WINDOWS[w]
            );
        }
    }
}

#[test]
fn the_door_mirror_pick_succeeds_in_lockstep_and_in_real_time() {
    let truth = std::env::temp_dir().join(format!("ffd_demo_truth_{}.jsonl", std::process::id()));
    let lockstep = demo_then(
        &["--lockstep", "--truth", truth.to_str().unwrap()],
        check_foxglove,
    );
    check(&lockstep);
    check_truth(&truth);
    std::fs::remove_file(&truth).unwrap();
    assert_eq!(lockstep["deadline_misses"], 0);
    assert_eq!(lockstep["stale_frames"], 0);
    // The shipped plan keeps every finger's true force within 10 % of its reference (issue
    // 25: the paper's optimum put finger 0 at a posture whose estimate was 23–47 % off; the
    // robust margin's plan does not, docs/architecture.md, "The robust margin").
    let by_finger = lockstep["by_finger"]["true_force_error_pct"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect::<Vec<_>>();
    assert!(by_finger.iter().all(|e| *e <= 10.0), "{by_finger:?}");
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
