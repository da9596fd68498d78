//! The hand model: four fingers, their link parameters, limits, masses and base frames.

use std::f64::consts::FRAC_PI_2;

use crate::collision::{ChainLink, Collision};
use crate::error::ModelError;
use crate::joints::{FingerJoints, Joint};
use crate::math::{Iso3, Mat3, Vec3, Vec4};

/// The hand of `config/hand.urdf`, embedded so that the binaries run without the file.
pub const DEFAULT_URDF: &str = include_str!("../../../config/hand.urdf");

/// Default contact-orientation tolerance θ̄ of eq. (2): 30° (PAPER-NOTES item 20).
pub const DEFAULT_THETA_BAR_RAD: f64 = std::f64::consts::PI / 6.0;

/// The two finger types. Fingers 0 and 2 are [`FingerKind::Standard`], fingers 1 and 3 their
/// mirror images: the x-mirror of the standard finger with q2, q3, q4 negated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FingerKind {
    /// Fingers 0 and 2: Z5 = −[c2·c34, −s34, s2·c34] (eq. 2).
    Standard,
    /// Fingers 1 and 3: Z5 = +[c2·c34, −s34, s2·c34] (eq. 2).
    Mirrored,
}

/// Link parameters of eq. (1), mm (§2.1: Z12 = 62, X34 = 61.5, Y34 = ±24, X45 = 220,
/// Y45 = ∓24, Z45 = −13.9).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkParams {
    /// Offset from joint 1 to joint 2 along the finger, mm.
    pub z12: f64,
    /// Length of link 3 along its long side, mm.
    pub x34: f64,
    /// Lateral offset of link 3, mm (+24 standard, −24 mirrored).
    pub y34: f64,
    /// Length of link 4 to the pad at q5 = 0, mm.
    pub x45: f64,
    /// Lateral offset of the pad, mm (−24 standard, +24 mirrored).
    pub y45: f64,
    /// Offset of the pad from the plane of joints 3 and 4, mm (−13.9).
    pub z45: f64,
}

/// Range, effort and speed limit of one joint, in model units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimit {
    /// Lower position limit: mm (prismatic) or rad (revolute).
    pub lower: f64,
    /// Upper position limit: mm or rad.
    pub upper: f64,
    /// Maximum effort: N (prismatic) or N·mm (revolute).
    pub effort: f64,
    /// Maximum speed: mm/s or rad/s.
    pub velocity: f64,
}

impl JointLimit {
    /// A joint held at 0 (the missing q1 of fingers 2 and 3).
    pub const FIXED_AT_ZERO: JointLimit = JointLimit {
        lower: 0.0,
        upper: 0.0,
        effort: 0.0,
        velocity: 0.0,
    };

    /// True when `value` lies in [lower − tol, upper + tol].
    #[inline]
    pub fn contains(&self, value: f64, tol: f64) -> bool {
        value >= self.lower - tol && value <= self.upper + tol
    }

    /// Width of the range.
    #[inline]
    pub fn range(&self) -> f64 {
        self.upper - self.lower
    }

    /// Middle of the range.
    #[inline]
    pub fn middle(&self) -> f64 {
        0.5 * (self.lower + self.upper)
    }
}

/// Joint limits of one finger, including the coupled limit that URDF cannot say.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FingerLimits {
    /// Limits of q1..q5, indexed by [`Joint::index`].
    pub joints: [JointLimit; 5],
    /// The coupled limit |q3 + q4| ≤ `q34_abs_max` of §2.1, rad (π/2). It is not in the URDF:
    /// it lives here, and Theorem 1 and the IK rely on it.
    pub q34_abs_max: f64,
}

impl FingerLimits {
    /// The limit of one joint.
    #[inline]
    pub fn get(&self, joint: Joint) -> &JointLimit {
        &self.joints[joint.index()]
    }
}

/// A limit that a configuration violates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LimitViolation {
    /// The range of one joint.
    Joint(Joint),
    /// The coupled limit |q3 + q4| ≤ π/2.
    Q34,
}

/// Mass and centre of mass of one link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkInertial {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Centre of mass in the link's own (URDF) frame, mm.
    pub com_mm: Vec3,
}

impl LinkInertial {
    /// No link (the missing link 1 of fingers 2 and 3).
    pub const NONE: LinkInertial = LinkInertial {
        mass_kg: 0.0,
        com_mm: Vec3::new(0.0, 0.0, 0.0),
    };
}

/// The urethane pad as a box on the pad link (the 5th frame of eq. (1)): centred on the X5 and
/// Y5 axes, its outer face the pad plane Z5 = 0 through the contact point of eq. (1)–(2), its
/// body below the plane (Z5 < 0). Read from the URDF's `<collision name="finger<i>_pad_box">`;
/// the closed forms never use it (the contact point is the frame's origin), the simulator
/// samples it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PadBox {
    /// Half-extents along X5 and Y5, mm.
    pub half_size_mm: [f64; 2],
    /// Thickness along Z5, mm.
    pub thickness_mm: f64,
}

/// One finger of the hand: everything the closed forms need.
#[derive(Clone, Debug, PartialEq)]
pub struct Finger {
    /// Finger number 0..3.
    pub index: usize,
    /// Standard (0, 2) or mirrored (1, 3) type, read from the pad rotation.
    pub kind: FingerKind,
    /// True when the finger has the prismatic base joint q1 (fingers 0 and 1).
    pub has_base_joint: bool,
    /// Link parameters of eq. (1).
    pub params: LinkParams,
    /// Joint limits.
    pub limits: FingerLimits,
    /// Links 1..4 and the pad (link 5), in that order. Link 1 is [`LinkInertial::NONE`] for a
    /// finger without q1.
    pub links: [LinkInertial; 5],
    /// Pose of the finger base frame Σi0 in the hand frame Σh, mm.
    pub base_in_hand: Iso3,
    /// The pad box, when the URDF has one (`<collision name="finger<i>_pad_box">` on
    /// `finger<i>_pad`).
    pub pad: Option<PadBox>,
    /// Every other `<collision>` of the chain's links, with its link
    /// ([`crate::collision`]).
    pub collisions: Vec<(ChainLink, Collision)>,
}

impl Finger {
    /// Joint limits of joints 2..5 as the 4-vector of Theorem 3: N·mm for q2..q4, N for q5.
    pub fn tau_max(&self) -> Vec4 {
        let j = &self.limits.joints;
        Vec4::new(j[1].effort, j[2].effort, j[3].effort, j[4].effort)
    }

    /// True when every joint, and |q3 + q4|, is within its limits (with tolerance `tol` in the
    /// joint's unit). q1 is not checked for a finger without a base joint.
    pub fn within_limits(&self, q: &FingerJoints, tol: f64) -> bool {
        self.first_limit_violation(q, tol).is_none()
    }

    /// The first limit that `q` violates: q1..q5 in order, then the coupled |q3 + q4|.
    pub fn first_limit_violation(&self, q: &FingerJoints, tol: f64) -> Option<LimitViolation> {
        for joint in Joint::ALL {
            if joint == Joint::Q1 && !self.has_base_joint {
                continue;
            }
            if !self.limits.get(joint).contains(q.get(joint), tol) {
                return Some(LimitViolation::Joint(joint));
            }
        }
        if q.q34().abs() > self.limits.q34_abs_max + tol {
            return Some(LimitViolation::Q34);
        }
        None
    }

    /// The middle of every joint range (q1 = 0 without a base joint): the default posture that
    /// [`Finger::ik_nearest`](crate::Finger::ik_nearest) prefers.
    pub fn middle_joints(&self) -> FingerJoints {
        let m = |j: Joint| self.limits.get(j).middle();
        FingerJoints {
            q1: if self.has_base_joint {
                m(Joint::Q1)
            } else {
                0.0
            },
            q2: m(Joint::Q2),
            q3: m(Joint::Q3),
            q4: m(Joint::Q4),
            q5: m(Joint::Q5),
        }
    }

    /// A point in the finger base frame Σi0 → the hand frame Σh (mm).
    #[inline]
    pub fn point_to_hand(&self, p_base: &Vec3) -> Vec3 {
        self.base_in_hand.transform_point(&(*p_base).into()).coords
    }

    /// A point in the hand frame Σh → the finger base frame Σi0 (mm).
    #[inline]
    pub fn point_to_base(&self, p_hand: &Vec3) -> Vec3 {
        self.base_in_hand
            .inverse_transform_point(&(*p_hand).into())
            .coords
    }

    /// A direction or force in Σi0 → Σh.
    #[inline]
    pub fn vector_to_hand(&self, v_base: &Vec3) -> Vec3 {
        self.base_in_hand.rotation * v_base
    }

    /// A direction or force in Σh → Σi0.
    #[inline]
    pub fn vector_to_base(&self, v_hand: &Vec3) -> Vec3 {
        self.base_in_hand.rotation.inverse_transform_vector(v_hand)
    }

    /// Rotation of Σi0 in Σh as a matrix (columns: the base axes in the hand frame).
    #[inline]
    pub fn base_rotation(&self) -> Mat3 {
        *self.base_in_hand.rotation.to_rotation_matrix().matrix()
    }
}

/// The hand: four fingers loaded from a URDF and checked against the structure of eq. (1).
///
/// ```
/// let hand = ffkin::HandModel::default_hand();
/// let finger = hand.finger(0);
/// assert_eq!(finger.params.x45, 220.0);
/// assert!(finger.has_base_joint);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct HandModel {
    /// The `<robot name>` of the URDF.
    pub name: String,
    fingers: [Finger; 4],
    /// The `<collision>`s of the root link (the palm), hand frame.
    palm: Vec<Collision>,
}

impl HandModel {
    /// Number of fingers.
    pub const FINGERS: usize = 4;

    pub(crate) fn new(name: String, fingers: [Finger; 4], palm: Vec<Collision>) -> Self {
        Self {
            name,
            fingers,
            palm,
        }
    }

    /// The root link's collisions (the palm), hand frame, mm.
    pub fn palm(&self) -> &[Collision] {
        &self.palm
    }

    /// The hand of the embedded `config/hand.urdf`.
    pub fn default_hand() -> Self {
        Self::from_urdf_str(DEFAULT_URDF).expect("the embedded config/hand.urdf is valid")
    }

    /// Loads and checks a URDF file.
    pub fn from_urdf_file(path: impl AsRef<std::path::Path>) -> Result<Self, ModelError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| ModelError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_urdf_str(&text)
    }

    /// Loads and checks a URDF text; see [`crate::urdf`] for the structure it must have.
    pub fn from_urdf_str(text: &str) -> Result<Self, ModelError> {
        crate::urdf::load(text)
    }

    /// Finger `i` (0..3). Panics when `i > 3`; see [`HandModel::get`].
    #[inline]
    pub fn finger(&self, i: usize) -> &Finger {
        &self.fingers[i]
    }

    /// Finger `i`, or `None` when `i > 3`.
    #[inline]
    pub fn get(&self, i: usize) -> Option<&Finger> {
        self.fingers.get(i)
    }

    /// All four fingers.
    #[inline]
    pub fn fingers(&self) -> &[Finger; 4] {
        &self.fingers
    }

    /// Replaces the force limit of every tip-extension joint q5, N. The paper prints no pinion
    /// radius, so this limit is a configuration value (PAPER-NOTES item 10).
    pub fn with_q5_force_limit(mut self, force_n: f64) -> Self {
        for f in &mut self.fingers {
            f.limits.joints[Joint::Q5.index()].effort = force_n;
        }
        self
    }
}

/// |q3 + q4| ≤ π/2 (§2.1).
pub(crate) const Q34_ABS_MAX: f64 = FRAC_PI_2;
