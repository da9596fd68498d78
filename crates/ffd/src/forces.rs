//! `ffd forces PROBLEM.json`: the grasp-force LP of eq. (34)–(36) for given contacts.
//!
//! Infeasible is an answer (exit 0, `"status":"infeasible"`); a malformed problem is an error
//! (exit 2, one line naming the field).

use std::io::Read;
use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use ffgrasp::{
    Contact, EdgeLimit, FacetKind, GraspProblem, GraspSettings, GraspSolver, GraspStatus,
    MAX_CONTACTS, MAX_EDGES,
};
use ffkin::{FingerJoints, HandModel, Joint, Mat3x4, Vec3, Vec4, joints_2_to_5};
use serde_json::{Value, json};

use crate::CliError;
use crate::json_in::Field;

#[derive(Debug, Args)]
pub struct ForcesArgs {
    /// The problem (JSON; `-` reads standard input). Schema: README.md, "ffd forces".
    #[arg(value_name = "PROBLEM.json")]
    problem: PathBuf,
    /// Hand model URDF for contacts whose limit is `{"finger": I, "q": [..]}` [default: the
    /// embedded config/hand.urdf].
    #[arg(long, value_name = "PATH")]
    hand: Option<PathBuf>,
}

/// Tolerance of the FK check of a `{"finger", "q"}` contact point, mm.
const FK_POINT_TOL_MM: f64 = 0.01;
/// A normal whose length is off 1 by more than this draws a warning.
const NORMAL_LENGTH_WARN: f64 = 0.05;

/// A problem read from JSON, with the warnings it drew.
pub struct ParsedProblem {
    pub mass_kg: f64,
    pub gravity_mps2: Vec3,
    pub com: Vec3,
    pub edges: usize,
    pub contacts: Vec<Contact>,
    pub warnings: Vec<String>,
}

pub fn run(args: ForcesArgs) -> Result<(), CliError> {
    let (name, text) = read_input(&args.problem)?;
    let doc: Value = serde_json::from_str(&text)
        .map_err(|e| CliError::input(format!("{name}: not valid JSON: {e}")))?;
    let mut cached: Option<HandModel> = None;
    let mut hand = || -> Result<HandModel, CliError> {
        if cached.is_none() {
            cached = Some(crate::kin::load_hand(args.hand.as_deref())?);
        }
        Ok(cached.clone().expect("loaded above"))
    };
    let parsed = parse_problem(&doc, &mut hand)
        .map_err(|e| CliError::input(format!("{name}: {}", e.message)))?;
    for w in &parsed.warnings {
        eprintln!("ffd: warning: {name}: {w}");
    }
    let out = solve(&parsed)?;
    crate::print_json(&out)
}

fn read_input(path: &PathBuf) -> Result<(String, String), CliError> {
    if path.as_os_str() == "-" {
        let mut text = String::new();
        std::io::stdin()
            .read_to_string(&mut text)
            .map_err(|e| CliError::input(format!("cannot read standard input: {e}")))?;
        Ok(("stdin".into(), text))
    } else {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| CliError::input(format!("cannot read {name}: {e}")))?;
        Ok((name, text))
    }
}

/// Reads and validates a problem. `hand` is asked for the model only when a contact needs it.
pub fn parse_problem(
    doc: &Value,
    hand: &mut dyn FnMut() -> Result<HandModel, CliError>,
) -> Result<ParsedProblem, CliError> {
    let root = Field::root(doc);
    let mut warnings: Vec<String> = root
        .unknown_keys(&["mass_kg", "gravity", "com", "mu", "edges", "contacts"])?
        .into_iter()
        .map(|k| format!("{k}: unknown key, ignored"))
        .collect();
    let mass = root.require("mass_kg")?;
    let mass_kg = mass.number()?;
    if mass_kg < 0.0 {
        return Err(mass.error("must not be negative"));
    }
    let gravity_mps2 = root.require("gravity")?.vec3()?;
    let com = root.require("com")?.vec3()?;
    let mu_default = match root.get("mu")? {
        Some(f) => Some(positive(&f)?),
        None => None,
    };
    let edges = match root.get("edges")? {
        Some(f) => {
            let k = f.count()?;
            if k < 3 {
                return Err(f.error(format!("K = {k}: a cone needs at least 3 edges")));
            }
            if k > MAX_EDGES {
                return Err(f.error(format!("K = {k}: at most {MAX_EDGES} edges are supported")));
            }
            k
        }
        None => GraspSettings::default().edges,
    };
    let list = root.require("contacts")?;
    let items = list.elements()?;
    if items.is_empty() || items.len() > MAX_CONTACTS {
        return Err(list.error(format!(
            "has {} contacts, expected 1..={MAX_CONTACTS}",
            items.len()
        )));
    }
    let mut contacts = Vec::with_capacity(items.len());
    for c in &items {
        contacts.push(parse_contact(c, mu_default, hand, &mut warnings)?);
    }
    Ok(ParsedProblem {
        mass_kg,
        gravity_mps2,
        com,
        edges,
        contacts,
        warnings,
    })
}

fn positive(f: &Field<'_>) -> Result<f64, CliError> {
    let v = f.number()?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(f.error(format!("{v} must be positive")))
    }
}

fn parse_contact(
    c: &Field<'_>,
    mu_default: Option<f64>,
    hand: &mut dyn FnMut() -> Result<HandModel, CliError>,
    warnings: &mut Vec<String>,
) -> Result<Contact, CliError> {
    warnings.extend(
        c.unknown_keys(&["point", "normal", "tangent", "mu", "limit"])?
            .into_iter()
            .map(|k| format!("{k}: unknown key, ignored")),
    );
    let normal_field = c.require("normal")?;
    let normal = normal_field.vec3()?;
    let len = normal.norm();
    if len < 1e-9 {
        return Err(normal_field.error("is zero (shorter than 1e-9)"));
    }
    if (len - 1.0).abs() > NORMAL_LENGTH_WARN {
        warnings.push(format!(
            "{}: length {len:.4}, normalised",
            normal_field.path
        ));
    }
    let normal = normal / len;
    let tangent = match c.get("tangent")? {
        Some(t) => {
            let v = t.vec3()?;
            let perp = v - normal * normal.dot(&v);
            if perp.norm() < 1e-9 {
                return Err(t.error("is zero or parallel to the normal"));
            }
            Some(v)
        }
        None => None,
    };
    let mu = match c.get("mu")? {
        Some(f) => positive(&f)?,
        None => {
            mu_default.ok_or_else(|| c.error("has no mu and the problem gives no default mu"))?
        }
    };
    let limit_field = c.require("limit")?;
    let keys: Vec<&str> = limit_field.object()?.keys().map(String::as_str).collect();
    let (limit, fk_point) = if keys.contains(&"jacobian") || keys.contains(&"tau_max") {
        let jf = limit_field.require("jacobian")?;
        let rows = jf.elements()?;
        if rows.len() != 3 {
            return Err(jf.error(format!("has {} rows, expected 3 (x, y, z)", rows.len())));
        }
        let mut jacobian = Mat3x4::zeros();
        for (r, row) in rows.iter().enumerate() {
            let v = row.numbers::<4>()?;
            for (k, x) in v.iter().enumerate() {
                jacobian[(r, k)] = *x;
            }
        }
        let tf = limit_field.require("tau_max")?;
        let tau = tf.numbers::<4>()?;
        if tau.iter().any(|t| *t <= 0.0) {
            return Err(tf.error("every limit must be positive"));
        }
        (
            EdgeLimit::Joints {
                jacobian,
                tau_max: Vec4::from(tau),
            },
            None,
        )
    } else if keys.contains(&"fmax") {
        (
            EdgeLimit::Cap(positive(&limit_field.require("fmax")?)?),
            None,
        )
    } else if keys.contains(&"finger") || keys.contains(&"q") {
        let ff = limit_field.require("finger")?;
        let finger = ff.count()?;
        if finger > 3 {
            return Err(ff.error(format!("finger {finger} does not exist (0..3)")));
        }
        let q = FingerJoints::from_array(limit_field.require("q")?.numbers::<5>()?);
        let model = hand()?;
        let f = model.finger(finger);
        let jacobian = f.base_rotation() * joints_2_to_5(&f.jacobian(&q));
        let tip = f.point_to_hand(&f.fingertip(&q));
        (
            EdgeLimit::Joints {
                jacobian,
                tau_max: f.tau_max(),
            },
            Some(tip),
        )
    } else {
        return Err(limit_field
            .error("expected {\"jacobian\", \"tau_max\"}, {\"fmax\"} or {\"finger\", \"q\"}"));
    };
    let point = match (c.get("point")?, fk_point) {
        (Some(pf), Some(tip)) => {
            let p = pf.vec3()?;
            let off = (p - tip).norm();
            if off > FK_POINT_TOL_MM {
                return Err(pf.error(format!(
                    "is {off:.3} mm from the fingertip of the finger at q ({:.3}, {:.3}, {:.3}) in the hand frame",
                    tip.x, tip.y, tip.z
                )));
            }
            p
        }
        (Some(pf), None) => pf.vec3()?,
        (None, Some(tip)) => tip,
        (None, None) => c.require("point")?.vec3()?,
    };
    Ok(Contact {
        point,
        normal,
        tangent,
        mu,
        limit,
        uncertainty: Default::default(),
    })
}

fn v3(v: &Vec3) -> Value {
    json!([v.x, v.y, v.z])
}

fn finite_or_null(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

/// Solves a parsed problem and builds the output object.
pub fn solve(p: &ParsedProblem) -> Result<Value, CliError> {
    let settings = GraspSettings::builder()
        .edges(p.edges)
        .iterative_refinement(true)
        .build()
        .map_err(|e| CliError::input(format!("edges: {e}")))?;
    let mut solver = GraspSolver::new(settings);
    let problem = GraspProblem {
        mass_kg: p.mass_kg,
        gravity_mps2: p.gravity_mps2,
        com: p.com,
        contacts: &p.contacts,
    };
    let start = Instant::now();
    let sol = solver
        .solve(&problem)
        .map_err(|e| CliError::domain(format!("the grasp LP failed: {e}")))?;
    let solve_us = start.elapsed().as_secs_f64() * 1e6;
    let polyhedra: Vec<Value> = solver
        .polyhedra()
        .iter()
        .map(|poly| {
            let rows = 0..poly.len();
            json!({
                "a": rows.clone().map(|l| v3(poly.a(l))).collect::<Vec<_>>(),
                "b": rows.clone().map(|l| poly.b(l)).collect::<Vec<_>>(),
                "kinds": rows.map(|l| kind_name(poly.kind(l))).collect::<Vec<_>>(),
                "f_max": poly.f_max(),
                "edge_joints": poly.limiting_joints().iter().map(|j| j.map(Joint::name)).collect::<Vec<_>>(),
            })
        })
        .collect();
    let mut out = json!({
        "status": if sol.status == GraspStatus::Infeasible { "infeasible" } else { "optimal" },
        "reduced_accuracy": sol.status == GraspStatus::OptimalReducedAccuracy,
        "grasp_ok": sol.grasp_ok(),
        "polyhedra": polyhedra,
        "iterations": sol.iterations,
        "solve_us": solve_us,
    });
    let fields = out.as_object_mut().expect("an object");
    if sol.status == GraspStatus::Infeasible {
        for k in [
            "d_min",
            "forces",
            "distances",
            "limiting",
            "xi",
            "xi_eq",
            "sigma",
            "ellipsoid_axes",
        ] {
            fields.insert(k.into(), Value::Null);
        }
        return Ok(out);
    }
    let forces = sol.forces();
    let mut distances = Vec::new();
    let mut limiting = Vec::new();
    for (f, poly) in forces.iter().zip(solver.polyhedra()) {
        distances.push(
            (0..poly.len())
                .map(|l| poly.distance(l, f))
                .collect::<Vec<_>>(),
        );
        let (row, d) = poly.min_distance(f);
        limiting.push(json!({
            "row": row,
            "distance": d,
            "kind": kind_name(poly.kind(row)),
            "joint": poly.facet_joint(row, f).map(Joint::name),
        }));
    }
    let dist = sol.disturbance.expect("optimal solutions have ξ");
    fields.insert("d_min".into(), json!(sol.d_min));
    fields.insert(
        "forces".into(),
        json!(forces.iter().map(v3).collect::<Vec<_>>()),
    );
    fields.insert("distances".into(), json!(distances));
    fields.insert("limiting".into(), json!(limiting));
    fields.insert("xi".into(), json!(dist.xi));
    fields.insert("xi_eq".into(), finite_or_null(dist.xi_eq));
    fields.insert("sigma".into(), json!(dist.sigma));
    fields.insert(
        "ellipsoid_axes".into(),
        json!(dist.axes.iter().map(v3).collect::<Vec<_>>()),
    );
    Ok(out)
}

fn kind_name(k: FacetKind) -> &'static str {
    match k {
        FacetKind::Friction { .. } => "friction",
        FacetKind::Limit => "limit",
    }
}

#[cfg(test)]
mod fuzz {
    use super::*;
    use crate::fuzz_mutate as mutate;
    use proptest::prelude::*;

    /// A valid problem in the three limit forms (a finger's joints, a Jacobian with its
    /// limits, a cap).
    const SEED: &str = r#"{"mass_kg": 2.32, "gravity": [0.0, 9.81, 0.0], "com": [10.0, 340.0, 63.0], "mu": 2.86, "edges": 8,
 "contacts": [
  {"point": [143.378, 310.081, 106.680], "normal": [-1.0, 0.0, 0.0], "limit": {"finger": 0, "q": [0.0, 0.3, 0.4, -0.2, -20.0]}},
  {"point": [-35.0, 340.0, 63.0], "normal": [1.0, 0.0, 0.0], "limit": {"jacobian": [[1.0, 0.0, 3.0, 0.5], [0.0, 1.0, 0.0, 0.2], [3.0, 0.0, 1.0, 0.1]], "tau_max": [2800.0, 11200.0, 5600.0, 40.0]}},
  {"point": [-30.0, 330.0, 30.0], "normal": [0.7, 0.0, 0.7], "limit": {"jacobian": [[1.0, 2.0, 3.0, 0.5], [0.0, 1.0, 0.0, 0.2], [3.0, 0.0, 1.0, 0.1]], "tau_max": [2800.0, 11200.0, 5600.0, 40.0]}},
  {"point": [50.0, 330.0, 30.0], "normal": [-0.7, 0.0, 0.7], "limit": {"fmax": 50.0}}
 ]}"#;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(mutate::cases(300)))]

        /// `ffd forces` input, mutated: not JSON, refused with a message, or parsed; never a
        /// panic.
        #[test]
        fn a_mutated_forces_problem_is_parsed_or_refused_with_a_message(edits in mutate::edits()) {
            let text = mutate::apply(SEED.as_bytes(), &edits);
            let Ok(doc) = serde_json::from_slice::<Value>(&text) else {
                return Ok(());
            };
            let mut hand = || Ok(HandModel::default_hand());
            if let Err(e) = parse_problem(&doc, &mut hand) {
                prop_assert!(!e.message.is_empty());
            }
        }
    }

    #[test]
    fn the_seed_is_a_valid_problem() {
        let doc: Value = serde_json::from_str(SEED).unwrap();
        let mut hand = || Ok(HandModel::default_hand());
        parse_problem(&doc, &mut hand).unwrap_or_else(|e| panic!("{}", e.message));
    }
}
