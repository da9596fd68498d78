//! The daemon's own loop on MuJoCo (`ffd demo --physics mujoco`): the simulator's bus with
//! MuJoCo's physics under it (docs/mujoco.md). The seat error reaches MuJoCo's part exactly,
//! and a plain box meshed at 5 mm — flat faces, coplanar points near every contact — is
//! planned from its mesh and held. One test, so that its picks do not compete for the cores;
//! each demo uses a private prefix and stops its children on every exit path.

use nalgebra::{UnitQuaternion, Vector3};

mod support;

/// The lockstep demo on MuJoCo with `extra`.
fn pick(extra: &[&str]) -> serde_json::Value {
    let j = support::lockstep_demo(&[&["--physics", "mujoco"], extra].concat());
    assert_eq!(j["physics"], "mujoco");
    j
}

#[test]
fn the_daemons_loop_on_mujoco() {
    // The seat error reaches MuJoCo's part: at the start of Approach it lies at the planned
    // pose offset in the hand frame and rotated about its planned origin (the weld that seats
    // it is set above it by its sag, so that the part rests at its pose).
    let j = pick(&["--seat-error-mm=1.5,-2,0.5", "--seat-error-deg=1,-2,3"]);
    let (p, r) = support::pose_of(&j["planned_pose"]);
    let (tp, tr) = support::pose_of(&j["true_pose_at_approach"]);
    assert!(
        (tp - (p + Vector3::new(1.5, -2.0, 0.5))).norm() < 1e-3,
        "{j:#}"
    );
    let error = UnitQuaternion::from_euler_angles(
        1f64.to_radians(),
        (-2f64).to_radians(),
        3f64.to_radians(),
    );
    assert!(tr.angle_to(&(error * r)) < 1e-5, "{j:#}");
    if j["success"] != true {
        assert!(j["outcome"]["phase"].is_string() && j["outcome"]["reason"].is_string());
    }

    // A plain box, its grasp synthesised from the mesh, held through the arm's motion.
    let box_part = format!(
        "{}/tests/fixtures/box_100x70x50.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let j = pick(&["--object", &box_part]);
    assert_eq!(j["outcome"], "held", "{j:#}");
    assert!(j["max_slip_mm"].as_f64().unwrap() < 1.0, "{j:#}");
}

#[test]
fn a_simulator_that_dies_at_start_up_is_not_waited_for() {
    // No MuJoCo behind the interpreter: the simulator exits at once, and the demo says so
    // within seconds (it used to wait its full 30 s for the simulator's service).
    let start = std::time::Instant::now();
    let out = std::process::Command::new(support::FFD)
        .current_dir("/")
        .env("FFHAND_PYTHON", "/bin/false")
        .args([
            "demo",
            "--lockstep",
            "--no-recording",
            "--physics",
            "mujoco",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("the simulator did not come up: the sim process exited"),
        "{stderr}"
    );
    assert!(
        start.elapsed().as_secs_f64() < 20.0,
        "{:?}",
        start.elapsed()
    );
}
