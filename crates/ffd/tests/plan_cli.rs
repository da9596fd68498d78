//! The `ffd plan` contract: text, `--json` with the fields of the issue, `--svg`, the arm's
//! target (eq. 51), exit 1 for an unreachable initial grasp, exit 2 for a bad object file.

use std::path::PathBuf;
use std::process::{Command, Output};

use nalgebra::{UnitQuaternion, Vector3};
use serde_json::Value;

fn objects() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config/objects")
}

fn ffd(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ffd"))
        .args(args)
        .output()
        .expect("ffd runs")
}

fn plan_json(args: &[&str]) -> Value {
    let out = ffd(args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ffd-plan-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn json_plan_of_the_door_mirror() {
    let mirror = objects().join("door_mirror.toml");
    let mirror = mirror.to_str().unwrap();
    let d = plan_json(&["plan", "--object", mirror, "--json"]);
    assert_eq!(d["object"]["name"], "door_mirror");
    assert_eq!(d["object"]["mass_kg"], 2.32);
    assert_eq!(d["gravity_hand"][1], 9.81);
    for key in ["initial", "optimal"] {
        let e = &d[key];
        for field in ["d_min", "xi", "xi_eq"] {
            assert!(e[field].as_f64().unwrap() > 0.0, "{key}.{field}");
        }
        assert_eq!(e["q_s"].as_array().unwrap().len(), 2);
        assert_eq!(e["p_m"].as_array().unwrap().len(), 3);
        assert_eq!(e["contacts_hand"].as_array().unwrap().len(), 4);
        assert_eq!(e["normals_hand"].as_array().unwrap().len(), 4);
        assert!(
            e["q"]
                .as_array()
                .unwrap()
                .iter()
                .all(|q| q.as_array().unwrap().len() == 5)
        );
        assert!(
            e["forces"]
                .as_array()
                .unwrap()
                .iter()
                .all(|f| f.as_array().unwrap().len() == 3)
        );
    }
    // V is the robust margin as shipped: the planner never lowers it; d_min is beside it.
    assert_eq!(d["margin"], "robust");
    let robust = |e: &serde_json::Value| e["robust_margin"].as_f64().unwrap();
    assert!(robust(&d["optimal"]) >= robust(&d["initial"]));
    assert!(robust(&d["optimal"]) < d["optimal"]["d_min"].as_f64().unwrap());
    // --paper-margin: V = d_min, no robust margin.
    let paper = plan_json(&["plan", "--object", mirror, "--paper-margin", "--json"]);
    assert_eq!(paper["margin"], "paper");
    assert!(paper["optimal"]["robust_margin"].is_null());
    assert!(paper["optimal"]["d_min"].as_f64() >= paper["initial"]["d_min"].as_f64());
    assert!(d["iterations"].as_u64().unwrap() >= 1 && d["plan_ms"].as_f64().unwrap() > 0.0);
    // As shipped both starts are planned and the better kept: here the synthesised one.
    assert_eq!(d["start_choice"], "best");
    assert_eq!(d["start"]["source"], "synthesised");
    let compared = d["start"]["compared"].as_array().unwrap();
    assert_eq!(compared.len(), 2);
    assert_eq!(compared[0]["start"], "initial");
    assert!(
        compared[1]["v"].as_f64() > compared[0]["v"].as_f64(),
        "{compared:?}"
    );
    // `--start initial`: the paper's, from Example 3's start, with nothing compared.
    let hand_written = plan_json(&["plan", "--object", mirror, "--start", "initial", "--json"]);
    assert_eq!(hand_written["start"]["source"], "initial");
    assert!(hand_written["start"]["compared"].is_null());
    assert_eq!(
        hand_written["initial"]["p_m"],
        serde_json::json!([10.0, 340.0, 63.0])
    );
    assert_eq!(
        hand_written["optimal"]["robust_margin"], compared[0]["v"],
        "the compared V is that start's own plan"
    );
    // Same input, same plan (all but the time).
    let mut again = plan_json(&["plan", "--object", mirror, "--json"]);
    let mut first = d.clone();
    first.as_object_mut().unwrap().remove("plan_ms");
    again.as_object_mut().unwrap().remove("plan_ms");
    assert_eq!(first, again);
}

#[test]
fn svg_text_and_the_arms_target() {
    let dir = temp_dir("svg");
    let svg = dir.join("plan.svg");
    let mirror = objects().join("door_mirror.toml");
    let out = ffd(&[
        "plan",
        "--object",
        mirror.to_str().unwrap(),
        "--svg",
        svg.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("initial: d_min") && text.contains("optimal: d_min"),
        "{text}"
    );
    let drawing = std::fs::read_to_string(&svg).unwrap();
    assert!(
        drawing.starts_with("<?xml")
            && drawing.contains("object area")
            && drawing.contains("optimal forces")
    );
    std::fs::remove_dir_all(&dir).unwrap();

    // Eq. (51): where the arm must put the hand so that the object lands at its planned pose.
    let (p_wm, q_wm) = (
        Vector3::new(500.0, -200.0, 300.0),
        UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0),
    );
    let pose = format!(
        "{},{},{},{},{},{},{}",
        p_wm.x, p_wm.y, p_wm.z, q_wm.w, q_wm.i, q_wm.j, q_wm.k
    );
    let d = plan_json(&[
        "plan",
        "--object",
        mirror.to_str().unwrap(),
        "--json",
        "--object-pose-world",
        &pose,
    ]);
    let w = &d["hand_pose_world"];
    let f = |v: &Value, i: usize| v[i].as_f64().unwrap();
    let p_wh = Vector3::new(
        f(&w["position_mm"], 0),
        f(&w["position_mm"], 1),
        f(&w["position_mm"], 2),
    );
    let q = &w["quaternion_wxyz"];
    let q_wh = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        f(q, 0),
        f(q, 1),
        f(q, 2),
        f(q, 3),
    ));
    let p_hm = Vector3::new(
        f(&d["optimal"]["p_m"], 0),
        f(&d["optimal"]["p_m"], 1),
        f(&d["optimal"]["p_m"], 2),
    );
    assert!((p_wh + q_wh * p_hm - p_wm).norm() < 1e-6);
    let rpy = &d["optimal"]["orientation_rpy_deg"];
    let r_hm = UnitQuaternion::from_euler_angles(
        f(rpy, 0).to_radians(),
        f(rpy, 1).to_radians(),
        f(rpy, 2).to_radians(),
    );
    assert!((q_wh * r_hm).angle_to(&q_wm) < 1e-9);
    let bad = ffd(&[
        "plan",
        "--object",
        mirror.to_str().unwrap(),
        "--object-pose-world",
        "0,0,0,2,0,0,0",
    ]);
    assert_eq!(bad.status.code(), Some(2));
}

#[test]
fn an_unreachable_grasp_is_exit_1_and_a_bad_file_exit_2() {
    let dir = temp_dir("bad");
    let mesh = objects().join("door_mirror.obj");
    let text = std::fs::read_to_string(objects().join("door_mirror.toml"))
        .unwrap()
        .replace(
            "mesh = \"door_mirror.obj\"",
            &format!("mesh = {:?}", mesh.display().to_string()),
        );
    let far = dir.join("far.toml");
    std::fs::write(&far, text.replace("p_m_y_mm = 340.0", "p_m_y_mm = 600.0")).unwrap();
    let out = ffd(&[
        "plan",
        "--object",
        far.to_str().unwrap(),
        "--start",
        "initial",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("unreachable") && err.contains("finger 0") && err.lines().count() == 1,
        "{err}"
    );
    // As shipped (`--start best`) the synthesis's start answers, and the JSON says why the
    // hand-written one did not.
    let d = plan_json(&["plan", "--object", far.to_str().unwrap(), "--json"]);
    assert_eq!(d["start"]["source"], "synthesised");
    let refused = d["start"]["compared"][0]["error"].as_str().unwrap();
    assert!(refused.contains("unreachable"), "{refused}");
    let typo = dir.join("typo.toml");
    std::fs::write(&typo, text.replace("mass_kg = 2.32", "mass = 2.32")).unwrap();
    let out = ffd(&["plan", "--object", typo.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("mass"));
    std::fs::remove_dir_all(&dir).unwrap();
}

fn catalogue() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config/catalogue")
}

#[test]
fn a_mesh_alone_is_planned_and_its_options_are_checked() {
    let mesh = catalogue().join("flanged_ring.stl");
    let mesh = mesh.to_str().unwrap();
    let d = plan_json(&[
        "plan",
        "--mesh",
        mesh,
        "--mass-kg",
        "0.286",
        "--mu",
        "1.1",
        "--json",
    ]);
    assert_eq!(d["start"]["source"], "synthesised");
    assert!(d["start"]["contact_sets_feasible"].as_u64().unwrap() > 0);
    assert!(d["optimal"]["d_min"].as_f64().unwrap() > 0.0);
    assert_eq!(d["object"]["mu"].as_f64().unwrap(), 1.1);
    // The same part from its catalogue file (the mesh's own centroid, the same μ and mass)
    // plans alike.
    let file = plan_json(&[
        "plan",
        "--object",
        catalogue().join("flanged_ring.toml").to_str().unwrap(),
        "--json",
    ]);
    let (a, b) = (
        d["optimal"]["robust_margin"].as_f64().unwrap(),
        file["optimal"]["robust_margin"].as_f64().unwrap(),
    );
    // The file's centre of mass is the centroid rounded to 0.01 mm; the robust margin's
    // landscape is rougher than d_min's (its bearing term turns with the posture): 1.3 % apart.
    assert!((a - b).abs() < 0.02 * b, "{a} vs {b}");
    // By the paper's margin the two plan within 1 % (0.15 % measured).
    let paper = |args: &[&str]| {
        let mut all = args.to_vec();
        all.extend(["--paper-margin", "--json"]);
        plan_json(&all)["optimal"]["d_min"].as_f64().unwrap()
    };
    let from_mesh = paper(&["plan", "--mesh", mesh, "--mass-kg", "0.286", "--mu", "1.1"]);
    let from_file = paper(&[
        "plan",
        "--object",
        catalogue().join("flanged_ring.toml").to_str().unwrap(),
    ]);
    assert!(
        (from_mesh - from_file).abs() < 0.01 * from_file,
        "{from_mesh} vs {from_file}"
    );
    // --mesh needs --mass-kg; --object and --mesh exclude each other (usage errors, exit 2).
    for args in [
        vec!["plan", "--mesh", mesh],
        vec![
            "plan",
            "--mesh",
            mesh,
            "--mass-kg",
            "1",
            "--object",
            "door_mirror",
        ],
        vec!["plan", "--mass-kg", "1"],
    ] {
        let out = ffd(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
    }
    // A mesh that is not there: one line, exit 2.
    let out = ffd(&["plan", "--mesh", "/no/such.stl", "--mass-kg", "1"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("/no/such.stl") && err.lines().count() == 1,
        "{err}"
    );
}

#[test]
fn plan_catalogue_writes_the_grasp_database_and_the_gallery() {
    let dir = temp_dir("catalogue");
    for f in [
        "flanged_ring.toml",
        "flanged_ring.stl",
        "clip.toml",
        "clip.stl",
    ] {
        std::fs::copy(catalogue().join(f), dir.join(f)).unwrap();
    }
    // A part no hand can hold (its reason is an entry, not an error) and a broken file.
    std::fs::write(
        dir.join("anvil.toml"),
        "name = \"anvil\"\nmass_kg = 200.0\nmu = 0.2\nmesh = \"flanged_ring.stl\"\n",
    )
    .unwrap();
    std::fs::write(dir.join("broken.toml"), "name = \"broken\"\n").unwrap();
    let (db, gallery) = (dir.join("grasps.json"), dir.join("gallery.svg"));
    let out = ffd(&[
        "plan-catalogue",
        dir.to_str().unwrap(),
        "--jobs",
        "2",
        "--db",
        db.to_str().unwrap(),
        "--gallery",
        gallery.to_str().unwrap(),
    ]);
    // The broken file makes the run exit 2 (bad input, as `ffd plan`), after everything was
    // written; a part without a grasp does not.
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let d: Value = serde_json::from_str(&std::fs::read_to_string(&db).unwrap()).unwrap();
    let parts = d["parts"].as_array().unwrap();
    let status: Vec<(&str, &str)> = parts
        .iter()
        .map(|p| (p["name"].as_str().unwrap(), p["status"].as_str().unwrap()))
        .collect();
    assert_eq!(
        status,
        [
            ("anvil", "no_grasp"),
            ("broken", "error"),
            ("clip", "no_grasp"),
            ("flanged_ring", "planned")
        ]
    );
    assert!(parts[0]["reason"].as_str().unwrap().contains("200.000 kg"));
    // The clip's pads would sit on its 14 mm ring, too curved for a flat pad.
    let clip = parts[2]["reason"].as_str().unwrap();
    assert!(clip.contains("too curved for a flat pad"), "{clip}");
    for p in &parts[3..] {
        assert!(p["d_min"].as_f64().unwrap() > 0.0 && p["xi"].as_f64().unwrap() > 0.0);
        assert!(p["plan_ms"].as_f64().unwrap() > 0.0);
        assert_eq!(p["plan"]["q"].as_array().unwrap().len(), 4);
    }
    let svg = std::fs::read_to_string(&gallery).unwrap();
    assert!(svg.contains("flanged_ring: d_min") && svg.contains("anvil: no grasp"));
    // The same catalogue on one thread gives the same database (but for the times).
    let out = ffd(&[
        "plan-catalogue",
        dir.to_str().unwrap(),
        "--jobs",
        "1",
        "--json",
    ]);
    let one: Value = serde_json::from_slice(&out.stdout).unwrap();
    for (a, b) in one["parts"].as_array().unwrap().iter().zip(parts) {
        assert_eq!(a["d_min"], b["d_min"]);
        assert_eq!(a["plan"], b["plan"]);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `ffd plan --object PART` as shipped exits 1 (no grasp) with one line naming `reason`.
fn assert_refused(part: &str, reason: &str) {
    let out = ffd(&["plan", "--object", part]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(reason) && err.lines().count() == 1, "{err}");
}

#[test]
fn as_shipped_the_l_bracket_is_refused_with_the_pads_reason() {
    let bracket = catalogue().join("l_bracket.toml");
    let bracket = bracket.to_str().unwrap();
    assert_refused(bracket, "pad does not fit");
    // With the paper's point contacts (0) it is planned, and the JSON says so.
    let d = plan_json(&[
        "plan",
        "--object",
        bracket,
        "--pad-flatness-mm",
        "0",
        "--json",
    ]);
    assert_eq!(d["pad_flatness_mm"], 0.0);
    // A negative flatness is a usage error.
    let out = ffd(&["plan", "--object", bracket, "--pad-flatness-mm=-1"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--pad-flatness-mm"));
}

#[test]
fn as_shipped_the_clip_is_refused_because_its_ring_is_too_curved_for_a_pad() {
    let clip = catalogue().join("clip.toml");
    let clip = clip.to_str().unwrap();
    assert_refused(clip, "too curved for a flat pad");
    // Without the turn bound (90°) its pads go on the ring's flanks, and the JSON says so.
    let d = plan_json(&[
        "plan",
        "--object",
        clip,
        "--pad-max-turn-deg",
        "90",
        "--json",
    ]);
    assert_eq!(d["pad_max_turn_deg"], 90.0);
    assert!(d["optimal"]["d_min"].as_f64().unwrap() > 0.0, "{d:#}");
    for bad in ["0", "91", "nan"] {
        let out = ffd(&["plan", "--object", clip, "--pad-max-turn-deg", bad]);
        assert_eq!(out.status.code(), Some(2), "{bad}");
        assert!(String::from_utf8_lossy(&out.stderr).contains("--pad-max-turn-deg"));
    }
}
