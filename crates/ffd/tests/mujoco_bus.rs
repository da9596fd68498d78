//! The daemon's own loop on MuJoCo (`ffd demo --physics mujoco`): the simulator's bus with
//! MuJoCo's physics under it (docs/mujoco.md). The seat error reaches MuJoCo's part exactly,
//! and a plain box meshed at 5 mm — flat faces, coplanar points near every contact — is
//! planned from its mesh and held. One test, so that its picks do not compete for the cores;
//! each demo uses a private prefix and stops its children on every exit path.

use std::process::Command;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// `ffd demo --json --lockstep --max-speed 0 --no-recording --physics mujoco EXTRA` from `/`.
fn pick(extra: &[&str]) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_ffd"))
        .current_dir("/")
        .args([
            "demo",
            "--json",
            "--lockstep",
            "--max-speed",
            "0",
            "--no-recording",
            "--physics",
            "mujoco",
        ])
        .args(extra)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let j: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap_or(""))
        .unwrap_or_else(|e| {
            panic!(
                "not JSON ({e}): {stdout}\n{}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
    assert_eq!(out.status.success(), j["success"] == true);
    assert_eq!(j["physics"], "mujoco");
    j
}

fn pose(j: &serde_json::Value) -> (Vector3<f64>, UnitQuaternion<f64>) {
    let v = |k: usize| j["position_mm"][k].as_f64().unwrap();
    let q = |k: usize| j["rotation_wxyz"][k].as_f64().unwrap();
    (
        Vector3::new(v(0), v(1), v(2)),
        UnitQuaternion::from_quaternion(Quaternion::new(q(0), q(1), q(2), q(3))),
    )
}

#[test]
fn the_daemons_loop_on_mujoco() {
    // The seat error reaches MuJoCo's part: at the start of Approach it lies at the planned
    // pose offset in the hand frame and rotated about its planned origin (the weld that seats
    // it is set above it by its sag, so that the part rests at its pose).
    let j = pick(&["--seat-error-mm=1.5,-2,0.5", "--seat-error-deg=1,-2,3"]);
    let (p, r) = pose(&j["planned_pose"]);
    let (tp, tr) = pose(&j["true_pose_at_approach"]);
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
