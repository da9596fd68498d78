//! # ffkin — the hand model and closed-form finger kinematics
//!
//! The four-fingered hand of the paper (§2; see docs/architecture.md, Sources), loaded from
//! `config/hand.urdf` with urdf-rs and checked against the structure the closed forms assume
//! ([`urdf`]), then:
//!
//! | paper | here |
//! |---|---|
//! | eq. (1), (2) | [`Finger::fk`], [`Finger::fingertip`]: p, X5, Y5, Z5 in Σi0 |
//! | eq. (18) | [`Finger::jacobian`]: ∂p/∂q, 3×5 |
//! | Theorem 1, eq. (3)–(10) | [`Finger::q34_for_normal`], [`Finger::q2_admissible`], [`Finger::q2_intervals`] |
//! | Theorem 2, eq. (11)–(17) | [`Finger::ik`], [`Finger::ik_nearest`] |
//! | Theorem 3, eq. (19)–(22) | [`max_force_along`], [`Finger::max_force`] |
//! | Fig. 9, eq. (29)–(30) | [`Finger::reachable_area`], [`ConvexPolygon`] |
//! | §4 (gravity in eq. 46) | [`Finger::gravity_torques`] |
//! | simulation | [`Finger::pad_point_and_jacobian`], [`Finger::link_mass_matrix`] |
//! | where a tilted pad bears (beyond the paper) | [`bearing_point`] |
//! | Σi0 ↔ Σh | [`Finger::point_to_hand`], [`Finger::vector_to_base`], … |
//!
//! The corrections of `PAPER-NOTES.md` items 1–9 are applied and cited where they apply.
//! Units: mm, rad, N, N·mm, kg; gravity in m/s². Nothing here allocates after loading.
//!
//! ```
//! use ffkin::{FingerJoints, HandModel, DEFAULT_THETA_BAR_RAD};
//!
//! let hand = HandModel::default_hand();
//! let finger = hand.finger(0);
//! let q = FingerJoints { q1: 20.0, q2: 0.4, q3: 0.3, q4: -0.2, q5: -10.0 };
//! let pad = finger.fk(&q);
//! // Push along the pad normal: IK finds q again among its candidates.
//! let sols = finger.ik(q.q1, &pad.p, &pad.z5, DEFAULT_THETA_BAR_RAD).unwrap();
//! assert!(sols.as_slice().iter().any(|c| (c.q4 - q.q4).abs() < 1e-9));
//! ```

pub mod approach;
pub mod bearing;
pub mod collision;
pub mod dynamics;
pub mod error;
pub mod fk;
pub mod ik;
pub mod jacobian;
pub mod joints;
pub mod math;
pub mod model;
pub mod orientation;
pub mod reach;
pub mod statics;
pub mod urdf;

pub use approach::{APPROACH_LEVER_SAMPLES, APPROACH_MIN_LEVER_MM, joint_line};
pub use bearing::{BEARING_CELLS, bearing_point};
pub use collision::{ChainLink, Collision, CollisionShape};
pub use dynamics::{Mat5, PadJacobians};
pub use error::ModelError;
pub use fk::PadPose;
pub use ik::{IK_LIMIT_TOL, IkError, IkSolutions};
pub use jacobian::{force_lever_mm, joints_2_to_5};
pub use joints::{FingerJoints, Joint};
pub use math::{Mat3, Mat3x4, Mat3x5, Vec2, Vec3, Vec4};
pub use model::{
    DEFAULT_THETA_BAR_RAD, DEFAULT_URDF, Finger, FingerKind, FingerLimits, HandModel, JointLimit,
    LimitViolation, LinkInertial, LinkParams, PadBox,
};
pub use orientation::Q2Intervals;
pub use reach::ConvexPolygon;
pub use statics::{ForceLimit, friction_left_inverse, max_force_along};
