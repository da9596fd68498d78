//! A joint-space plant for the controller's tests: four fingers with inertia, joint friction
//! inside the configured interval, gravity, and compliant urethane pads against fixed contact
//! surfaces (normal and tangential springs once touched). It shares only the hand model with
//! the controller; it does not allocate after construction.

#![allow(dead_code)]
// Fingers and joints index several parallel arrays here.
#![allow(clippy::needless_range_loop)]

use ffctl::{Command, Feedback, GraspTarget, JointFeedback, JointMode, MarginRows};
use ffkin::{FingerJoints, HandModel, Vec3, Vec4, joints_2_to_5};

/// Effective inertias of joints 2..5 (reflected motor inertia dominates): N·mm·s²/rad, N·s²/mm.
pub const INERTIA: [f64; 4] = [0.5, 10.0, 2.0, 0.005];
/// Viscous joint damping: N·mm·s/rad, N·s/mm.
pub const DAMPING: [f64; 4] = [20.0, 20.0, 20.0, 0.02];
/// Urethane pad stiffness, normal and tangential, N/mm; contact damping N·s/mm.
pub const K_NORMAL: f64 = 5.0;
pub const K_TANGENT: f64 = 2.0;
pub const C_CONTACT: f64 = 0.05;

/// One fixed contact surface: a plane through `point` with inward normal `normal` (hand frame).
#[derive(Clone, Copy, Debug)]
pub struct Surface {
    pub point: Vec3,
    pub normal: Vec3,
    /// Where the pad first touched (the anchor of the tangential spring).
    pub anchor: Option<Vec3>,
}

pub struct Plant {
    pub hand: HandModel,
    pub q: [FingerJoints; 4],
    pub qd: [[f64; 5]; 4],
    pub gravity: Vec3,
    /// Coulomb friction magnitude per joint 2..5 (smoothed by tanh).
    pub coulomb: Vec4,
    pub surfaces: [Option<Surface>; 4],
    /// Last applied efforts of joints 2..5 (what the drives report).
    pub effort: [Vec4; 4],
    pub sequence: u64,
    pub stamp_ns: u64,
}

impl Plant {
    pub fn new(hand: HandModel, q: [FingerJoints; 4], coulomb: Vec4) -> Self {
        Self {
            hand,
            q,
            qd: [[0.0; 5]; 4],
            gravity: Vec3::new(0.0, 9.81, 0.0),
            coulomb,
            surfaces: [None; 4],
            effort: [Vec4::zeros(); 4],
            sequence: 0,
            stamp_ns: 0,
        }
    }

    /// The force finger `i` applies to its surface, hand frame, N.
    pub fn contact_force(&self, i: usize) -> Vec3 {
        let Some(s) = self.surfaces[i] else {
            return Vec3::zeros();
        };
        let f = self.hand.finger(i);
        let p = f.point_to_hand(&f.fingertip(&self.q[i]));
        let depth = (p - s.point).dot(&s.normal);
        if depth <= 0.0 {
            return Vec3::zeros();
        }
        let v = f.vector_to_hand(&(f.jacobian(&self.q[i]) * nalgebra::Vector5::from(self.qd[i])));
        let anchor = s.anchor.unwrap_or(p);
        let tangential = {
            let d = p - anchor;
            d - s.normal * d.dot(&s.normal)
        };
        s.normal * (K_NORMAL * depth + C_CONTACT * v.dot(&s.normal)).max(0.0)
            + tangential * K_TANGENT
    }

    /// The feedback frame of the current state (one per bus cycle).
    pub fn feedback(&self) -> Feedback {
        let mut fb = Feedback {
            sequence: self.sequence,
            stamp_ns: self.stamp_ns,
            ..Feedback::default()
        };
        for i in 0..4 {
            let q = self.q[i].to_array();
            for k in 0..5 {
                fb.fingers[i][k] = JointFeedback {
                    position: q[k],
                    velocity: self.qd[i][k],
                    effort: if k == 0 { 0.0 } else { self.effort[i][k - 1] },
                    status: 0,
                };
            }
        }
        fb
    }

    /// Applies `cmd` for one bus period `dt_s` (10 sub-steps, semi-implicit Euler).
    pub fn step(&mut self, cmd: &Command, dt_s: f64) {
        let sub = 10;
        let h = dt_s / sub as f64;
        for i in 0..4 {
            for k in 0..4 {
                let c = cmd.fingers[i][k + 1];
                self.effort[i][k] = if c.mode == JointMode::Torque {
                    c.effort
                } else {
                    0.0
                };
            }
        }
        for _ in 0..sub {
            for i in 0..4 {
                let f = self.hand.finger(i);
                // The ball-screw base joint follows its position set-point at its speed limit.
                let c1 = cmd.fingers[i][0];
                if f.has_base_joint && c1.mode == JointMode::Position {
                    let v = f.limits.get(ffkin::Joint::Q1).velocity;
                    let step = (c1.position - self.q[i].q1).clamp(-v * h, v * h);
                    self.q[i].q1 += step;
                    self.qd[i][0] = step / h;
                }
                let fc = self.contact_force(i);
                let reaction =
                    joints_2_to_5(&f.jacobian(&self.q[i])).tr_mul(&f.vector_to_base(&fc));
                let tau_g = f.gravity_torques_hand(&self.q[i], &self.gravity);
                let mut q = self.q[i].to_array();
                for k in 0..4 {
                    let v = self.qd[i][k + 1];
                    let friction = self.coulomb[k] * (v / 1e-3).tanh() + DAMPING[k] * v;
                    let acc = (self.effort[i][k] - tau_g[k] - reaction[k] - friction) / INERTIA[k];
                    self.qd[i][k + 1] += acc * h;
                    q[k + 1] += self.qd[i][k + 1] * h;
                }
                self.q[i] = FingerJoints::from_array(q);
                // Touching: anchor the tangential spring.
                if let Some(s) = &mut self.surfaces[i] {
                    let p = f.point_to_hand(&f.fingertip(&self.q[i]));
                    let depth = (p - s.point).dot(&s.normal);
                    if depth > 0.0 && s.anchor.is_none() {
                        s.anchor = Some(p);
                    } else if depth <= 0.0 {
                        s.anchor = None;
                    }
                }
            }
        }
        self.sequence += 1;
        self.stamp_ns += (dt_s * 1e9).round() as u64;
    }
}

/// The grasp target of the door mirror's optimal plan (the planner from Example 3's start):
/// contacts, normals, planned forces, each contact's polyhedron as margin rows, and the
/// joints at the contacts.
pub fn door_mirror_target() -> (GraspTarget, [FingerJoints; 4]) {
    use ffgrasp::{
        ConstraintPolyhedron, EdgeLimit, FrictionCone, ObjectModel, Planner, PlannerSettings,
    };
    static PLAN: std::sync::OnceLock<(GraspTarget, [FingerJoints; 4])> = std::sync::OnceLock::new();
    *PLAN.get_or_init(|| {
        let hand = HandModel::default_hand();
        // From ffctl's tests (crates/ffctl) or the workspace's benches (the root).
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let path = [
            "config/objects/door_mirror.toml",
            "../../config/objects/door_mirror.toml",
        ]
        .iter()
        .map(|p| root.join(p))
        .find(|p| p.exists())
        .expect("config/objects/door_mirror.toml");
        let object = ObjectModel::load(path).unwrap();
        let plan = Planner::new(&hand, &object, PlannerSettings::default())
            .plan()
            .unwrap();
        let e = plan.optimal;
        let mut polyhedra = [MarginRows::NONE; 4];
        for i in 0..4 {
            let f = hand.finger(i);
            let cone =
                FrictionCone::new(&e.normals_hand[i], None, object.mu, object.edges).unwrap();
            let limit = EdgeLimit::Joints {
                jacobian: f.base_rotation() * joints_2_to_5(&f.jacobian(&e.q[i])),
                tau_max: f.tau_max(),
            };
            let poly = ConstraintPolyhedron::new(&cone, &limit, 1e4).unwrap();
            polyhedra[i].len = poly.len();
            for l in 0..poly.len() {
                polyhedra[i].a[l] = *poly.a(l);
                polyhedra[i].b[l] = poly.b(l);
            }
        }
        let target = GraspTarget {
            plan_id: 7,
            q_s_mm: e.config.pose.q_s_mm,
            contacts_hand: e.contacts_hand,
            normals_hand: e.normals_hand,
            forces_hand: e.forces,
            polyhedra,
            contact_joints: Some(e.q),
        };
        (target, e.q)
    })
}

/// A plant at the contact postures backed off by `back_off` rad on q3, its surfaces at the
/// target's contacts.
pub fn plant_for(target: &GraspTarget, q_contact: &[FingerJoints; 4], coulomb: Vec4) -> Plant {
    let mut q = *q_contact;
    for (i, qi) in q.iter_mut().enumerate() {
        qi.q5 = -30.0;
        qi.q3 += if i % 2 == 0 { 0.1 } else { -0.1 };
    }
    let mut plant = Plant::new(HandModel::default_hand(), q, coulomb);
    for i in 0..4 {
        plant.surfaces[i] = Some(Surface {
            point: target.contacts_hand[i],
            normal: target.normals_hand[i],
            anchor: None,
        });
    }
    plant
}
