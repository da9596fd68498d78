//! The `ffd kin` contract of DESIGN.md, through the real binary: JSON on stdout, exit 0;
//! no solution → exit 1 and one line on stderr; bad input → exit 2 and a clear message.

use std::process::{Command, Output};

use ffkin::{FingerJoints, HandModel, Vec3};
use serde_json::Value;

fn ffd(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ffd"))
        .args(args)
        .output()
        .expect("ffd runs")
}

fn json(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "ffd failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

fn vec3(v: &Value) -> Vec3 {
    let a: Vec<f64> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    Vec3::new(a[0], a[1], a[2])
}

fn stderr_line(out: &Output) -> String {
    let s = String::from_utf8_lossy(&out.stderr).to_string();
    s.trim_end().to_string()
}

#[test]
fn fk_prints_the_pad_pose_in_the_base_frame() {
    let out = json(&ffd(&[
        "kin",
        "fk",
        "--finger",
        "1",
        "--q",
        "12,-0.3,0.4,-0.1,-20",
    ]));
    let hand = HandModel::default_hand();
    let pad = hand
        .finger(1)
        .fk(&FingerJoints::from_array([12.0, -0.3, 0.4, -0.1, -20.0]));
    assert_eq!(vec3(&out["p"]), pad.p);
    assert_eq!(vec3(&out["x5"]), pad.x5);
    assert_eq!(vec3(&out["z5"]), pad.z5);
    // All joints zero: the finger points along +Y, 343.5 mm long, pad 13.9 mm off the axis.
    let out = json(&ffd(&["kin", "fk", "--finger", "0", "--q", "0,0,0,0,0"]));
    assert!((vec3(&out["p"]) - Vec3::new(0.0, 343.5, 13.9)).norm() < 1e-9);
}

#[test]
fn ik_round_trips_through_fk() {
    let q = "0,0.5,0.2,0.3,-15";
    let fk = json(&ffd(&["kin", "fk", "--finger", "2", "--q", q]));
    let p = vec3(&fk["p"]);
    let n = vec3(&fk["z5"]);
    let point = format!("{},{},{}", p.x, p.y, p.z);
    let normal = format!("{},{},{}", n.x, n.y, n.z);
    let out = json(&ffd(&[
        "kin", "ik", "--finger", "2", "--point", &point, "--normal", &normal, "--near", q,
    ]));
    let got: Vec<f64> = out["q"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    for (g, w) in got.iter().zip([0.0, 0.5, 0.2, 0.3, -15.0]) {
        assert!((g - w).abs() < 1e-6, "{got:?}");
    }
    assert!(!out["candidates"].as_array().unwrap().is_empty());
}

#[test]
fn no_ik_solution_is_exit_1_with_one_line() {
    for (point, normal, reason) in [
        ("0,300,5", "-1,0,0", "out of reach"),
        ("0,300,20", "1,0,0", "orientation impossible"),
        ("0,600,13.9", "-1,0,0", "joint limit"),
    ] {
        let out = ffd(&[
            "kin", "ik", "--finger", "0", "--point", point, "--normal", normal,
        ]);
        assert_eq!(out.status.code(), Some(1), "{point}");
        let err = stderr_line(&out);
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(reason), "{err}");
        assert!(out.stdout.is_empty());
    }
}

#[test]
fn bad_input_is_exit_2_with_a_clear_message() {
    for (args, phrase) in [
        (
            vec!["kin", "fk", "--finger", "0", "--q", "0,0,0,0"],
            "expected 5",
        ),
        (
            vec!["kin", "fk", "--finger", "0", "--q", "0,0,NaN,0,0"],
            "finite",
        ),
        (
            vec!["kin", "fk", "--finger", "7", "--q", "0,0,0,0,0"],
            "0..=3",
        ),
        (
            vec![
                "kin", "ik", "--finger", "0", "--point", "0,300,20", "--normal", "0,0,0",
            ],
            "normal is zero",
        ),
        (
            vec![
                "kin", "ik", "--finger", "0", "--point", "0,300", "--normal", "1,0,0",
            ],
            "expected 3",
        ),
        (
            vec![
                "kin",
                "ik",
                "--finger",
                "0",
                "--point",
                "0,300,20",
                "--normal",
                "-1,0,0",
                "--theta-bar",
                "95",
            ],
            "theta-bar",
        ),
        (
            vec![
                "kin",
                "fmax",
                "--finger",
                "0",
                "--q",
                "0,0,0,0,0",
                "--direction",
                "0,0,0",
            ],
            "direction is zero",
        ),
        (
            vec!["kin", "model", "--hand", "/nonexistent.urdf"],
            "cannot read URDF",
        ),
        (vec!["kin", "bogus"], "unrecognized subcommand"),
    ] {
        let out = ffd(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = stderr_line(&out);
        assert!(err.contains(phrase), "{args:?}: {err}");
    }
}

#[test]
fn a_urdf_the_closed_form_cannot_serve_is_exit_2_naming_the_joint() {
    let urdf = ffkin::DEFAULT_URDF.replacen("<axis xyz=\"0 0 -1\"/>", "<axis xyz=\"0 1 0\"/>", 1);
    let dir = std::env::temp_dir().join(format!("ffd-kin-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("moved_axis.urdf");
    std::fs::write(&path, urdf).unwrap();
    let out = ffd(&[
        "kin",
        "fk",
        "--hand",
        path.to_str().unwrap(),
        "--finger",
        "0",
        "--q",
        "0,0,0,0,0",
    ]);
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = stderr_line(&out);
    assert!(err.contains("finger0_q3") && err.contains("axis"), "{err}");
}

#[test]
fn fmax_and_jacobian_agree_with_the_library() {
    let hand = HandModel::default_hand();
    let f = hand.finger(3);
    let q = FingerJoints::from_array([0.0, -0.4, 0.3, -0.5, -10.0]);
    let out = json(&ffd(&[
        "kin",
        "fmax",
        "--finger",
        "3",
        "--q",
        "0,-0.4,0.3,-0.5,-10",
        "--direction",
        "-1,0.2,0.5",
    ]));
    let limit = f.max_force(&q, &Vec3::new(-1.0, 0.2, 0.5));
    assert_eq!(out["f_max"].as_f64().unwrap(), limit.f_max_n);
    assert_eq!(
        out["limiting_joint"].as_str(),
        limit.limiting_joint.map(|j| j.name())
    );
    let out = json(&ffd(&[
        "kin",
        "jacobian",
        "--finger",
        "3",
        "--q",
        "0,-0.4,0.3,-0.5,-10",
    ]));
    let j = f.jacobian(&q);
    for r in 0..3 {
        for c in 0..5 {
            assert_eq!(out["jacobian"][r][c].as_f64().unwrap(), j[(r, c)]);
        }
    }
}

#[test]
fn every_subcommand_has_help() {
    for args in [
        vec!["--help"],
        vec!["kin", "--help"],
        vec!["kin", "fk", "--help"],
        vec!["kin", "ik", "--help"],
    ] {
        let out = ffd(&args);
        assert!(out.status.success(), "{args:?}");
        assert!(String::from_utf8_lossy(&out.stdout).contains("Usage"));
    }
}

#[test]
fn reach_prints_polygons_that_contain_a_reachable_contact() {
    // Contact A of Example 3 (hand frame (86, 309, 90), normal −X) lies in finger 0's area.
    let out = json(&ffd(&[
        "kin",
        "reach",
        "--finger",
        "0",
        "--normal",
        "-0.99,0.02,0.12",
        "--y",
        "309",
    ]));
    let polygons = out["polygons"].as_array().unwrap();
    assert!(!polygons.is_empty() && out["area_mm2"].as_f64().unwrap() > 0.0);
    let inside = polygons.iter().any(|poly| {
        let v: Vec<(f64, f64)> = poly
            .as_array()
            .unwrap()
            .iter()
            .map(|p| (p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
            .collect();
        (0..v.len()).all(|i| {
            let (a, b) = (v[i], v[(i + 1) % v.len()]);
            (b.0 - a.0) * (90.0 - a.1) - (b.1 - a.1) * (86.0 - a.0) >= -1e-6
        })
    });
    assert!(inside, "contact A is not in finger 0's reachable area");
    let bad = ffd(&[
        "kin", "reach", "--finger", "0", "--normal", "0,0,0", "--y", "309",
    ]);
    assert_eq!(bad.status.code(), Some(2));
}
