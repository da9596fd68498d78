//! The hold of `tools/mujoco_hold.py`, in ffsim: the same plan, the same control, so that the
//! two simulators' physics can be set side by side (`tools/compare_sims.py`, docs/mujoco.md).
//!
//! ```sh
//! cargo run --release -p ffsim --example open_loop_hold -- PLAN.json PART.toml SERIES.jsonl OUT.jsonl
//! ```
//!
//! `PLAN.json` is `ffd plan --json`; `SERIES.jsonl` is what `tools/mujoco_hold.py --series`
//! wrote, read here only for its inputs: gravity and the re-solved grasp forces at each time of
//! the arm's motion. The fingers start at the plan's q and the part at its planned pose on its
//! seat (ffsim's fixture); the forces come on over 0.3 s; the seat drops away; 2 s of hold under
//! the plan's gravity; then the arm's motion. Every drive but q1 is in torque mode with
//! τ = τ_g + Jᵀf + K_p (q_plan − q) − K_v q̇ (ffkin's gravity torques and Jacobian, the daemon's
//! joint PD gains); q1 is held by its drive's position servo. One JSON line per 10 ms, with the
//! fields of `ffd demo --truth`.

use std::io::{BufRead, BufWriter, Write};

use ffgrasp::ObjectModel;
use ffipc::axis_mode;
use ffkin::{FingerJoints, HandModel, Vec3};
use ffsim::SimConfig;
use ffsim::world::{Body, DriveInput, World};
use nalgebra::UnitQuaternion;
use parry3d_f64::math::Vector as PVec;
use serde_json::{Value, json};

/// Physics step, s: ffsim's bus cycle (1 kHz) over its 4 substeps.
const DT_S: f64 = 0.00025;
/// The forces come on over this long while the seat holds the part (as in mujoco_hold.py).
const RAMP_S: f64 = 0.3;
const HOLD_S: f64 = 2.0;

fn vec3(v: &Value) -> Result<Vec3, String> {
    let a = v
        .as_array()
        .filter(|a| a.len() == 3)
        .ok_or("expected 3 numbers")?;
    let f = |i: usize| a[i].as_f64().ok_or_else(|| "not a number".to_string());
    Ok(Vec3::new(f(0)?, f(1)?, f(2)?))
}

fn forces(v: &Value) -> Result<[Vec3; 4], String> {
    let a = v
        .as_array()
        .filter(|a| a.len() == 4)
        .ok_or("expected 4 forces")?;
    Ok([vec3(&a[0])?, vec3(&a[1])?, vec3(&a[2])?, vec3(&a[3])?])
}

/// One time of the arm's motion: scenario time, gravity in Σh and the four forces.
struct Input {
    t_s: f64,
    gravity: Vec3,
    forces: [Vec3; 4],
}

fn read_series(path: &str) -> Result<Vec<Input>, String> {
    let file = std::fs::File::open(path).map_err(|e| format!("{path}: {e}"))?;
    let mut out = Vec::new();
    for line in std::io::BufReader::new(file).lines() {
        let line = line.map_err(|e| format!("{path}: {e}"))?;
        let v: Value = serde_json::from_str(&line).map_err(|e| format!("{path}: {e}"))?;
        out.push(Input {
            t_s: v["scenario_s"].as_f64().ok_or("scenario_s")?,
            gravity: vec3(&v["gravity_hand_mps2"])?,
            forces: forces(&v["force_ref_hand"])?,
        });
    }
    if out.is_empty() {
        return Err(format!("{path}: no lines"));
    }
    Ok(out)
}

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [plan_path, object_path, series_path, out_path] = args.as_slice() else {
        return Err("usage: open_loop_hold PLAN.json PART.toml SERIES.jsonl OUT.jsonl".into());
    };
    let plan: Value = serde_json::from_str(
        &std::fs::read_to_string(plan_path).map_err(|e| format!("{plan_path}: {e}"))?,
    )
    .map_err(|e| format!("{plan_path}: {e}"))?;
    let opt = &plan["optimal"];
    let object = ObjectModel::load(object_path).map_err(|e| e.to_string())?;
    let mesh = object.mesh.as_ref().ok_or("the part has no mesh")?;
    let vertices: Vec<PVec> = mesh.vertices().to_vec();
    let body = Body::from_mesh(
        &vertices,
        mesh.indices(),
        object.mass_kg,
        object.mu,
        ffkin::Vec3::zeros(),
    )?;
    let series = read_series(series_path)?;

    let mut q_plan = [[0.0; 5]; 4];
    for (i, q) in q_plan.iter_mut().enumerate() {
        for (k, v) in q.iter_mut().enumerate() {
            *v = opt["q"][i][k].as_f64().ok_or("optimal.q")?;
        }
    }
    let f_plan = forces(&opt["forces"])?;
    let g_plan = vec3(&plan["gravity_hand"])?;
    let rpy = vec3(&opt["orientation_rpy_deg"])?.map(f64::to_radians);
    let rotation = UnitQuaternion::from_euler_angles(rpy.x, rpy.y, rpy.z);
    let p_m = vec3(&opt["p_m"])?;

    let config = SimConfig::default();
    let hand = HandModel::default_hand();
    let mut world = World::new(
        hand.clone(),
        config.drives.clone(),
        config.contact.clone(),
        body,
        q_plan,
        Some((p_m, rotation)),
        g_plan,
    )
    .map_err(|e| e.to_string())?;
    let mut out = BufWriter::new(std::fs::File::create(out_path).map_err(|e| e.to_string())?);

    let end_s = series.last().map_or(0.0, |s| s.t_s);
    let steps = ((RAMP_S + HOLD_S + end_s) / DT_S).round() as usize;
    // The daemon's joint PD gains for q2..q5 (K_p, K_v; no integral): N·mm/rad, N/mm.
    let gains = ffctl::Gains::default();
    let mut inputs = [[DriveInput::default(); 5]; 4];
    let mut k_series = 0;
    for n in 0..steps {
        let t = n as f64 * DT_S;
        let (phase, gravity, f, scenario_s) = if t < RAMP_S {
            let x = t / RAMP_S;
            let s = x * x * (3.0 - 2.0 * x);
            ("ramp", g_plan, f_plan.map(|f| f * s), None)
        } else if t < RAMP_S + HOLD_S {
            ("hold", g_plan, f_plan, None)
        } else {
            let ts = t - RAMP_S - HOLD_S;
            while k_series + 1 < series.len() && series[k_series + 1].t_s <= ts {
                k_series += 1;
            }
            let s = &series[k_series];
            ("scenario", s.gravity, s.forces, Some(ts))
        };
        if t >= RAMP_S {
            world.seat.offset_mm = 200.0; // the seat drops away: the fingers alone hold the part
        }
        world.gravity_hand_mps2 = gravity;
        for i in 0..4 {
            let finger = hand.finger(i);
            let st = world.fingers[i];
            let q = FingerJoints::from_array(st.q);
            let tau = finger.jacobian(&q).transpose() * finger.vector_to_base(&f[i]);
            let tau_g = finger.gravity_torques_hand(&q, &gravity);
            inputs[i][0] = DriveInput {
                mode: axis_mode::POSITION,
                position: q_plan[i][0],
                effort: 0.0,
                dead: false,
            };
            for k in 1..5 {
                let pd = gains.kp[k - 1] * (q_plan[i][k] - st.q[k]) - gains.kv[k - 1] * st.qd[k];
                inputs[i][k] = DriveInput {
                    mode: axis_mode::TORQUE,
                    position: 0.0,
                    effort: tau_g[k - 1] + tau[k] + pd,
                    dead: false,
                };
            }
        }
        world.step(&inputs, DT_S);
        if n % 40 == 39 {
            let o = &world.object;
            let r = o.rotation.quaternion();
            let line = json!({
                "phase": phase,
                "t_s": t,
                "scenario_s": scenario_s,
                "object_position_mm": [o.position_mm.x, o.position_mm.y, o.position_mm.z],
                "object_rotation_wxyz": [r.w, r.i, r.j, r.k],
                "contact_force_hand": world.pads.map(|p| p.force_hand.as_slice().to_vec()),
                "force_ref_hand": f.map(|f| [f.x, f.y, f.z]),
                "slip_mm": world.pads.map(|p| p.slip_mm),
                "contacts": world.pads.map(|p| p.active),
            });
            writeln!(out, "{line}").map_err(|e| e.to_string())?;
        }
    }
    out.flush().map_err(|e| e.to_string())
}
