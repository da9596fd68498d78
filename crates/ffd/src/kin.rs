//! `ffd kin`: forward and inverse kinematics, Jacobian and Theorem 3 of one finger.

use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};
use ffkin::{
    DEFAULT_THETA_BAR_RAD, Finger, FingerJoints, FingerKind, HandModel, Joint, Vec3, joints_2_to_5,
};
use serde_json::{Value, json};

use crate::CliError;
use crate::args::{parse_finite, parse_joints, parse_vec3};

#[derive(Debug, Args)]
pub struct KinArgs {
    /// Hand model URDF [default: the embedded config/hand.urdf].
    #[arg(long, global = true, value_name = "PATH")]
    hand: Option<PathBuf>,

    #[command(subcommand)]
    command: KinCommand,
}

#[derive(Debug, Subcommand)]
enum KinCommand {
    /// Forward kinematics (eq. 1, 2): fingertip position and pad axes in the finger base
    /// frame, mm. Prints {"p":[x,y,z],"x5":[..],"y5":[..],"z5":[..]}.
    Fk {
        /// Finger 0..3.
        #[arg(long, value_parser = clap::value_parser!(u8).range(0..=3))]
        finger: u8,
        /// Joints q1,q2,q3,q4,q5: q1 and q5 in mm, q2..q4 in rad. Fingers 2 and 3 ignore q1.
        #[arg(long, value_name = "Q1,Q2,Q3,Q4,Q5", value_parser = parse_joints, allow_hyphen_values = true)]
        q: [f64; 5],
    },
    /// Inverse kinematics (Theorem 2 with Theorem 1) for a contact point and inward normal in
    /// the finger base frame. Prints {"q":[q1..q5],"candidates":[[..],..]}; exit 1 when no
    /// solution is within the joint limits.
    Ik {
        /// Finger 0..3.
        #[arg(long, value_parser = clap::value_parser!(u8).range(0..=3))]
        finger: u8,
        /// The base joint q1, mm (ignored for fingers 2 and 3).
        #[arg(long, default_value_t = 0.0, value_parser = parse_finite, allow_hyphen_values = true)]
        q1: f64,
        /// Contact point X,Y,Z in the finger base frame, mm.
        #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
        point: [f64; 3],
        /// Inward contact normal NX,NY,NZ (the pushing direction); normalised here.
        #[arg(long, value_name = "NX,NY,NZ", value_parser = parse_vec3, allow_hyphen_values = true)]
        normal: [f64; 3],
        /// Orientation tolerance θ̄ of eq. (2), degrees, in [0, 90).
        #[arg(long, value_name = "DEG", default_value_t = DEFAULT_THETA_BAR_RAD.to_degrees(), value_parser = parse_finite)]
        theta_bar: f64,
        /// Choose the candidate nearest this posture (q1..q5) [default: the middle of every
        /// joint range].
        #[arg(long, value_name = "Q1,Q2,Q3,Q4,Q5", value_parser = parse_joints, allow_hyphen_values = true)]
        near: Option<[f64; 5]>,
    },
    /// The Jacobian ∂p/∂q (eq. 18) in the finger base frame: 3 rows of 5 columns (q1..q5).
    Jacobian {
        /// Finger 0..3.
        #[arg(long, value_parser = clap::value_parser!(u8).range(0..=3))]
        finger: u8,
        /// Joints q1,q2,q3,q4,q5 (mm, rad, rad, rad, mm).
        #[arg(long, value_name = "Q1,Q2,Q3,Q4,Q5", value_parser = parse_joints, allow_hyphen_values = true)]
        q: [f64; 5],
    },
    /// Theorem 3: the largest fingertip force along a direction (finger base frame) within the
    /// effort limits of joints 2..5, and the joint that limits it.
    Fmax {
        /// Finger 0..3.
        #[arg(long, value_parser = clap::value_parser!(u8).range(0..=3))]
        finger: u8,
        /// Joints q1,q2,q3,q4,q5 (mm, rad, rad, rad, mm).
        #[arg(long, value_name = "Q1,Q2,Q3,Q4,Q5", value_parser = parse_joints, allow_hyphen_values = true)]
        q: [f64; 5],
        /// Force direction DX,DY,DZ; normalised here.
        #[arg(long, value_name = "DX,DY,DZ", value_parser = parse_vec3, allow_hyphen_values = true)]
        direction: [f64; 3],
    },
    /// Reachable area (Fig. 9, eq. 29–30): the contact positions in the hand's (X, Z) plane
    /// at height Y that the fingertip reaches with the pad within θ̄ of the normal, as convex
    /// polygons {"polygons":[[[x,z],..],..],"area_mm2":..}. Hand frame, mm.
    Reach {
        /// Finger 0..3.
        #[arg(long, value_parser = clap::value_parser!(u8).range(0..=3))]
        finger: u8,
        /// Inward contact normal NX,NY,NZ in the hand frame; normalised here.
        #[arg(long, value_name = "NX,NY,NZ", value_parser = parse_vec3, allow_hyphen_values = true)]
        normal: [f64; 3],
        /// Height Y of the contacts in the hand frame, mm.
        #[arg(long, value_parser = parse_finite, allow_hyphen_values = true)]
        y: f64,
        /// The base joint q1 (eq. 30 shifts the area by it along Z), mm; fingers 0 and 1.
        #[arg(long, default_value_t = 0.0, value_parser = parse_finite, allow_hyphen_values = true)]
        q1: f64,
        /// Orientation tolerance θ̄ of eq. (2), degrees, in [0, 90).
        #[arg(long, value_name = "DEG", default_value_t = DEFAULT_THETA_BAR_RAD.to_degrees(), value_parser = parse_finite)]
        theta_bar: f64,
    },
    /// The loaded hand model: link parameters, limits, finger types and base poses (JSON).
    Model,
}

/// The hand of `--hand PATH`, or the embedded default.
pub fn load_hand(path: Option<&Path>) -> Result<HandModel, CliError> {
    match path {
        None => Ok(HandModel::default_hand()),
        Some(path) => HandModel::from_urdf_file(path)
            .map_err(|e| CliError::input(format!("{}: {e}", path.display()))),
    }
}

pub fn run(args: KinArgs) -> Result<(), CliError> {
    let hand = load_hand(args.hand.as_deref())?;
    let out = match args.command {
        KinCommand::Fk { finger, q } => {
            let pad = hand.finger(finger.into()).fk(&FingerJoints::from_array(q));
            json!({"p": v3(&pad.p), "x5": v3(&pad.x5), "y5": v3(&pad.y5), "z5": v3(&pad.z5)})
        }
        KinCommand::Ik {
            finger,
            q1,
            point,
            normal,
            theta_bar,
            near,
        } => ik(
            hand.finger(finger.into()),
            q1,
            point,
            normal,
            theta_bar,
            near,
        )?,
        KinCommand::Jacobian { finger, q } => {
            let j = hand
                .finger(finger.into())
                .jacobian(&FingerJoints::from_array(q));
            let rows: Vec<Vec<f64>> = (0..3).map(|r| j.row(r).iter().copied().collect()).collect();
            json!({ "jacobian": rows })
        }
        KinCommand::Fmax {
            finger,
            q,
            direction,
        } => {
            let d = Vec3::from(direction);
            if d.norm() < 1e-9 {
                return Err(CliError::input("--direction: the direction is zero"));
            }
            let f = hand.finger(finger.into());
            let jac = joints_2_to_5(&f.jacobian(&FingerJoints::from_array(q)));
            let limit = ffkin::max_force_along(&jac, &d, &f.tau_max());
            json!({
                "f_max": if limit.f_max_n.is_finite() { json!(limit.f_max_n) } else { Value::Null },
                "limiting_joint": limit.limiting_joint.map(Joint::name),
            })
        }
        KinCommand::Reach {
            finger,
            normal,
            y,
            q1,
            theta_bar,
        } => {
            let n = Vec3::from(normal);
            if n.norm() < 1e-9 {
                return Err(CliError::input("--normal: the normal is zero"));
            }
            if !(0.0..90.0).contains(&theta_bar) {
                return Err(CliError::input(format!(
                    "--theta-bar: {theta_bar} degrees is outside [0, 90)"
                )));
            }
            let f = hand.finger(finger.into());
            let shift = ffkin::Vec2::new(0.0, if f.has_base_joint { q1 } else { 0.0 });
            let polygons: Vec<ffkin::ConvexPolygon> = f
                .reachable_area(&n.normalize(), y, theta_bar.to_radians())
                .iter()
                .map(|p| p.translated(&shift))
                .collect();
            json!({
                "polygons": polygons.iter().map(|p| p.vertices.iter().map(|v| [v.x, v.y]).collect::<Vec<_>>()).collect::<Vec<_>>(),
                "area_mm2": polygons.iter().map(ffkin::ConvexPolygon::area).sum::<f64>(),
            })
        }
        KinCommand::Model => model_json(&hand),
    };
    crate::print_json(&out)
}

fn ik(
    finger: &Finger,
    q1: f64,
    point: [f64; 3],
    normal: [f64; 3],
    theta_bar_deg: f64,
    near: Option<[f64; 5]>,
) -> Result<Value, CliError> {
    let n = Vec3::from(normal);
    if n.norm() < 1e-9 {
        return Err(CliError::input("--normal: the normal is zero"));
    }
    if !(0.0..90.0).contains(&theta_bar_deg) {
        return Err(CliError::input(format!(
            "--theta-bar: {theta_bar_deg} degrees is outside [0, 90)"
        )));
    }
    let sols = finger
        .ik(q1, &Vec3::from(point), &n, theta_bar_deg.to_radians())
        .map_err(|e| {
            CliError::domain(format!("no IK solution for finger {}: {e}", finger.index))
        })?;
    let reference = near
        .map(FingerJoints::from_array)
        .unwrap_or_else(|| finger.middle_joints());
    let chosen = sols
        .nearest(finger, &reference)
        .expect("ik returned at least one candidate");
    let candidates: Vec<[f64; 5]> = sols.as_slice().iter().map(|q| q.to_array()).collect();
    Ok(json!({ "q": chosen.to_array(), "candidates": candidates }))
}

fn model_json(hand: &HandModel) -> Value {
    let fingers: Vec<Value> = hand
        .fingers()
        .iter()
        .map(|f| {
            let k = &f.params;
            let limits: serde_json::Map<String, Value> = Joint::ALL
                .iter()
                .filter(|&&j| j != Joint::Q1 || f.has_base_joint)
                .map(|&j| {
                    let l = f.limits.get(j);
                    (
                        j.name().to_string(),
                        json!({"lower": l.lower, "upper": l.upper, "effort": l.effort, "velocity": l.velocity}),
                    )
                })
                .collect();
            let t = f.base_in_hand.translation.vector;
            let r = f.base_rotation();
            json!({
                "index": f.index,
                "kind": match f.kind { FingerKind::Standard => "standard", FingerKind::Mirrored => "mirrored" },
                "has_base_joint": f.has_base_joint,
                "params_mm": {"z12": k.z12, "x34": k.x34, "y34": k.y34, "x45": k.x45, "y45": k.y45, "z45": k.z45},
                "limits": limits,
                "q34_abs_max": f.limits.q34_abs_max,
                "masses_kg": f.links.iter().map(|l| l.mass_kg).collect::<Vec<_>>(),
                "base_in_hand": {"translation_mm": v3(&t), "rotation_rows": (0..3).map(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)]]).collect::<Vec<_>>()},
            })
        })
        .collect();
    json!({"name": hand.name, "fingers": fingers})
}

fn v3(v: &Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}
