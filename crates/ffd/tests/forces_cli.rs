//! The `ffd forces` contract: the JSON problem in, one JSON object out; infeasible is an
//! answer (exit 0); a malformed problem is exit 2 with one line naming the field.

use std::io::Write;
use std::process::{Command, Output, Stdio};

use ffkin::{HandModel, Vec3};
use serde_json::{Value, json};

fn ffd_stdin(args: &[&str], input: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_ffd"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("ffd runs");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

fn forces(problem: &Value) -> Output {
    ffd_stdin(&["forces", "-"], &problem.to_string())
}

fn ok(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "ffd failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

fn vec3(v: &Value) -> Vec3 {
    Vec3::new(
        v[0].as_f64().unwrap(),
        v[1].as_f64().unwrap(),
        v[2].as_f64().unwrap(),
    )
}

/// The paper's Example 3 start from `config/objects/door_mirror.toml` in the hand frame
/// (PAPER-NOTES 18–20): contacts A–D on fingers 0–3, gravity +Y_h, 2.32 kg.
fn example3(form: &str) -> Value {
    let hand = HandModel::default_hand();
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/objects/door_mirror.toml"
    );
    let mirror = ffgrasp::ObjectModel::load(path).unwrap();
    let start = mirror
        .initial
        .expect("the door mirror has an [initial] grasp");
    let (contacts, q) =
        ffgrasp::grasp_contacts(&hand, &mirror, &ffgrasp::Planner::config_of(&start)).unwrap();
    let contacts: Vec<Value> = (0..4)
        .map(|i| {
            let f = hand.finger(i);
            let (c, q) = (&contacts[i], q[i]);
            let limit = match (form, c.limit) {
                ("finger", _) => json!({"finger": i, "q": q.to_array()}),
                (_, ffgrasp::EdgeLimit::Joints { jacobian, tau_max }) => {
                    let rows: Vec<Vec<f64>> = (0..3).map(|r| jacobian.row(r).iter().copied().collect()).collect();
                    json!({"jacobian": rows, "tau_max": tau_max.as_slice()})
                }
                (_, ffgrasp::EdgeLimit::Cap(_)) => unreachable!("the planner's contacts carry Jacobians"),
            };
            let tip = f.point_to_hand(&f.fingertip(&q));
            json!({"point": [tip.x, tip.y, tip.z], "normal": [c.normal.x, c.normal.y, c.normal.z], "limit": limit})
        })
        .collect();
    let pose = start.pose;
    json!({"mass_kg": mirror.mass_kg, "gravity": [0.0, 9.81, 0.0], "com": [pose.p_m.x, pose.p_m.y, pose.p_m.z], "mu": mirror.mu, "edges": 8, "contacts": contacts})
}

#[test]
fn example3_start_is_optimal_and_consistent() {
    let out = ok(&forces(&example3("finger")));
    assert_eq!(out["status"], "optimal");
    assert_eq!(out["grasp_ok"], true);
    let d_min = out["d_min"].as_f64().unwrap();
    assert!(d_min > 0.0);
    // The forces balance the weight m·g = (0, 22.76, 0) N.
    let total: Vec3 = out["forces"].as_array().unwrap().iter().map(vec3).sum();
    assert!(
        (total + Vec3::new(0.0, 2.32 * 9.81, 0.0)).norm() < 1e-6,
        "{total}"
    );
    // Every normalised distance is at least d_min, and the limiting row attains it.
    for (i, d) in out["distances"].as_array().unwrap().iter().enumerate() {
        let d: Vec<f64> = d
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!(d.iter().all(|x| *x >= d_min - 1e-6));
        let lim = &out["limiting"][i];
        assert!(
            (lim["distance"].as_f64().unwrap() - d.iter().cloned().fold(f64::INFINITY, f64::min))
                .abs()
                < 1e-12
        );
        let poly = &out["polyhedra"][i];
        assert_eq!(poly["a"].as_array().unwrap().len(), d.len());
        assert_eq!(
            poly["kinds"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|k| *k == "friction")
                .count(),
            8
        );
    }
    assert_eq!(out["sigma"].as_array().unwrap().len(), 3);
    assert_eq!(out["ellipsoid_axes"].as_array().unwrap().len(), 3);
    assert!(out["xi_eq"].as_f64().unwrap() > 0.0);
    // The Jacobian form of the same problem gives the same answer.
    let same = ok(&forces(&example3("jacobian")));
    assert!((same["d_min"].as_f64().unwrap() - d_min).abs() < 1e-9 * d_min);
}

#[test]
fn fmax_form_file_and_stdin_agree() {
    let problem = json!({
        "mass_kg": 1.0, "gravity": [0, -9.81, 0], "com": [0, 0, 0], "mu": 1.0,
        "contacts": [
            {"point": [40, 0, 0], "normal": [-1, 0, 0], "limit": {"fmax": 50.0}},
            {"point": [-40, 0, 0], "normal": [1, 0, 0], "limit": {"fmax": 50.0}, "mu": 0.8}
        ]
    });
    let from_stdin = ok(&forces(&problem));
    let dir = std::env::temp_dir().join(format!("ffd-forces-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("p.json");
    std::fs::write(&path, problem.to_string()).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_ffd"))
        .args(["forces", path.to_str().unwrap()])
        .output()
        .unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    let from_file = ok(&out);
    assert_eq!(from_file["d_min"], from_stdin["d_min"]);
    assert_eq!(from_file["status"], "optimal");
}

#[test]
fn infeasible_is_an_answer() {
    let problem = json!({
        "mass_kg": 1.0, "gravity": [0, -9.81, 0], "com": [0, 0, 20], "mu": 1.0,
        "contacts": [
            {"point": [40, 0, 0], "normal": [-1, 0, 0], "limit": {"fmax": 50.0}},
            {"point": [-40, 0, 0], "normal": [1, 0, 0], "limit": {"fmax": 50.0}}
        ]
    });
    let out = ok(&forces(&problem));
    assert_eq!(out["status"], "infeasible");
    assert_eq!(out["grasp_ok"], false);
    assert!(out["forces"].is_null() && out["d_min"].is_null());
}

#[test]
fn malformed_problems_are_exit_2_naming_the_field() {
    let base = example3("jacobian");
    type Edit = Box<dyn Fn(&mut Value)>;
    let cases: Vec<(Edit, &str)> = vec![
        (
            Box::new(|p| p["contacts"][1]["normal"] = json!([1, 0])),
            "contacts[1].normal: has 2 entries",
        ),
        (
            Box::new(|p| p["contacts"][2]["normal"] = json!([0, 0, 0])),
            "contacts[2].normal: is zero",
        ),
        (
            Box::new(|p| p["contacts"][0]["point"] = json!([0, "NaN", 0])),
            "contacts[0].point[1]: expected a number",
        ),
        (Box::new(|p| p["mu"] = json!(0.0)), "mu: 0 must be positive"),
        (
            Box::new(|p| p["contacts"][3]["mu"] = json!(-1.0)),
            "contacts[3].mu",
        ),
        (Box::new(|p| p["edges"] = json!(2)), "edges: K = 2"),
        (
            Box::new(|p| p["contacts"][1]["limit"]["jacobian"][2] = json!([1, 2, 3])),
            "contacts[1].limit.jacobian[2]: has 3 entries, expected 4",
        ),
        (
            Box::new(|p| p["contacts"][0]["limit"]["tau_max"] = json!([1, 2, 3, 0])),
            "contacts[0].limit.tau_max",
        ),
        (
            Box::new(|p| p["contacts"][0]["limit"] = json!({"torque": 3})),
            "contacts[0].limit: expected",
        ),
        (
            Box::new(|p| {
                p.as_object_mut().unwrap().remove("mass_kg");
            }),
            "mass_kg: is missing",
        ),
        (
            Box::new(|p| p["mass_kg"] = json!(-2.0)),
            "mass_kg: must not be negative",
        ),
        (
            Box::new(|p| p["contacts"] = json!([])),
            "contacts: has 0 contacts",
        ),
        (
            Box::new(|p| p["contacts"][0]["limit"] = json!({"finger": 7, "q": [0, 0, 0, 0, 0]})),
            "contacts[0].limit.finger",
        ),
        (
            Box::new(|p| p["contacts"][0]["limit"] = json!({"finger": 0, "q": [0, 0, 0, 0, 0]})),
            "contacts[0].point: is",
        ),
    ];
    for (edit, phrase) in cases {
        let mut p = base.clone();
        edit(&mut p);
        let out = forces(&p);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{phrase}: {}",
            String::from_utf8_lossy(&out.stdout)
        );
        let err = String::from_utf8_lossy(&out.stderr).trim_end().to_string();
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(phrase), "expected '{phrase}' in: {err}");
    }
    let out = ffd_stdin(&["forces", "-"], "{ not json");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not valid JSON"));
    let out = ffd_stdin(&["forces", "/nonexistent/p.json"], "");
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn a_rounded_normal_is_normalised_and_a_short_one_warns() {
    let mut p = example3("jacobian");
    let reference = ok(&forces(&p));
    p["contacts"][0]["normal"] = json!([-0.9 * 0.99, 0.9 * 0.02, 0.9 * 0.12]);
    let out = forces(&p);
    let warned = ok(&out);
    assert!(
        (warned["d_min"].as_f64().unwrap() - reference["d_min"].as_f64().unwrap()).abs() < 1e-6
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("warning") && err.contains("contacts[0].normal: length 0.897"),
        "{err}"
    );
    p["typo_key"] = json!(1);
    let err = String::from_utf8_lossy(&forces(&p).stderr).to_string();
    assert!(err.contains("typo_key: unknown key"), "{err}");
}

#[test]
fn polyhedron_prints_the_hull_and_draws_it() {
    let dir = std::env::temp_dir().join(format!("ffd-poly-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let svg = dir.join("example2.svg");
    let out = Command::new(env!("CARGO_BIN_EXE_ffd"))
        .args([
            "polyhedron",
            "--finger",
            "0",
            "--q",
            "0,0,0,0,0",
            "--normal",
            "0,0,-1",
            "--mu",
            "2.86",
            "--edges",
            "8",
            "--svg",
            svg.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let poly = ok(&out);
    let rows = poly["a"].as_array().unwrap().len();
    assert_eq!(
        poly["kinds"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|k| *k == "friction")
            .count(),
        8
    );
    assert!(
        rows > 9,
        "Example 2 has unequal f_max, so more than one cap"
    );
    let text = std::fs::read_to_string(&svg).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(text.starts_with("<?xml") && text.trim_end().ends_with("</svg>"));
    assert_eq!(
        text.matches("<polygon").count(),
        rows,
        "one shaded face per facet"
    );
    // Neither or both of --finger/--fmax is a usage error.
    let out = Command::new(env!("CARGO_BIN_EXE_ffd"))
        .args(["polyhedron", "--normal", "0,0,1", "--mu", "1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}
