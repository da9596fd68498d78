//! Loading the hand from URDF and checking it against the structure of eq. (1).
//!
//! Every finger `i` must be this chain (names from DESIGN.md), with all joint frames parallel
//! except the last:
//!
//! | joint | type | axis (joint frame) | origin xyz | origin rpy |
//! |---|---|---|---|---|
//! | `finger<i>_q1` (optional) | prismatic | +Z | 0 | 0 |
//! | `finger<i>_q2` | revolute | −Y | (0, Z12, 0) | 0 |
//! | `finger<i>_q3` | revolute | −Z | 0 | 0 |
//! | `finger<i>_q4` | revolute | −Z | (Y34, X34, 0) | 0 |
//! | `finger<i>_q5` | prismatic | +X | (Y45, X45, −Z45) | pad rotation |
//!
//! The chain starts at `finger<i>_base` (Σi0, rigidly mounted on the root link `hand` through
//! fixed joints) and ends at `finger<i>_pad` (the 5th frame). The pad rotation maps the axes of
//! link 4 (x, y, z) to (X5, Y5, Z5) = (y, −z, −x) for a standard finger and (y, z, x) for a
//! mirrored one. Then the product of the joint transforms is exactly eq. (1).
//!
//! Refused: a joint of another type, a moved or tilted axis, an offset or rotation that eq. (1)
//! has no term for, a revolute or prismatic joint without `<limit>` (urdf-rs reads a missing
//! limit as lower = upper = 0, and URDF 1.2 as ±∞), a moving link without `<inertial>` (urdf-rs
//! reads it as mass 0), and a moving link that carries any other joint.
//!
//! Visual and collision geometry is ignored by the closed forms, with one exception read for
//! the simulator: the pad box, `<collision name="finger<i>_pad_box">` on `finger<i>_pad`
//! ([`PadBox`]). It is optional, but where it is present it must be an unrotated box whose
//! outer face is the pad plane Z5 = 0 (origin (0, 0, −size_z/2)); anything else is refused.

use std::collections::HashMap;

use urdf_rs::{Joint as UrdfJoint, JointType, Link, Robot};

use crate::collision::ChainLink;
use crate::error::ModelError;
use crate::joints::Joint;
use crate::math::{Iso3, MM_PER_M, Mat3, Rot3, Vec3};
use crate::model::{
    Finger, FingerKind, FingerLimits, HandModel, JointLimit, LinkInertial, LinkParams, PadBox,
    Q34_ABS_MAX,
};

/// Name of the root link, the hand frame Σh.
pub const ROOT_LINK: &str = "hand";

/// Geometric tolerance of the structure checks, metres (a micrometre would move the fingertip).
const OFFSET_TOL_M: f64 = 1e-9;
/// Tolerance of axis and rotation comparisons.
const DIRECTION_TOL: f64 = 1e-9;

/// Pad rotation of a standard finger: columns (X5, Y5, Z5) in link-4 axes = (y, −z, −x).
pub(crate) fn pad_rotation(kind: FingerKind) -> Mat3 {
    match kind {
        FingerKind::Standard => Mat3::new(0.0, 0.0, -1.0, 1.0, 0.0, 0.0, 0.0, -1.0, 0.0),
        FingerKind::Mirrored => Mat3::new(0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0),
    }
}

struct Index<'a> {
    links: HashMap<&'a str, &'a Link>,
    joints: HashMap<&'a str, &'a UrdfJoint>,
    /// Joints by the name of their parent link.
    children: HashMap<&'a str, Vec<&'a UrdfJoint>>,
    /// The joint whose child is a link.
    parent_joint: HashMap<&'a str, &'a UrdfJoint>,
}

impl<'a> Index<'a> {
    fn new(robot: &'a Robot) -> Self {
        let links = robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
        let joints = robot.joints.iter().map(|j| (j.name.as_str(), j)).collect();
        let mut children: HashMap<&str, Vec<&UrdfJoint>> = HashMap::new();
        let mut parent_joint = HashMap::new();
        for j in &robot.joints {
            children.entry(j.parent.link.as_str()).or_default().push(j);
            parent_joint.insert(j.child.link.as_str(), j);
        }
        Self {
            links,
            joints,
            children,
            parent_joint,
        }
    }
}

pub(crate) fn load(text: &str) -> Result<HandModel, ModelError> {
    let robot = urdf_rs::read_from_string(text).map_err(|e| ModelError::Parse(e.to_string()))?;
    let index = Index::new(&robot);
    if !index.links.contains_key(ROOT_LINK) {
        return Err(ModelError::MissingLink {
            link: ROOT_LINK.into(),
            why: "the root link is the hand frame",
        });
    }
    let fingers = [
        load_finger(&index, 0)?,
        load_finger(&index, 1)?,
        load_finger(&index, 2)?,
        load_finger(&index, 3)?,
    ];
    let palm = crate::collision::read_collisions(index.links[ROOT_LINK], None)?;
    Ok(HandModel::new(robot.name.clone(), fingers, palm))
}

fn load_finger(index: &Index<'_>, i: usize) -> Result<Finger, ModelError> {
    let base = format!("finger{i}_base");
    if !index.links.contains_key(base.as_str()) {
        return Err(ModelError::MissingLink {
            link: base,
            why: "it is the base frame of eq. (1)",
        });
    }
    let base_in_hand = mount_pose(index, &base)?;

    let q1 = index.joints.get(format!("finger{i}_q1").as_str()).copied();
    let mut parent = base.clone();
    let mut links = [LinkInertial::NONE; 5];
    let mut limits = [JointLimit::FIXED_AT_ZERO; 5];

    if let Some(j) = q1 {
        check_joint(j, &parent, JointType::Prismatic, [0.0, 0.0, 1.0])?;
        check_origin_zero(j, [true, true, true])?;
        check_rpy_zero(j)?;
        limits[Joint::Q1.index()] = read_limit(j, true)?;
        links[0] = read_inertial(index, &j.child.link)?;
        parent = j.child.link.clone();
    }

    let q2 = require_joint(index, i, Joint::Q2)?;
    check_joint(q2, &parent, JointType::Revolute, [0.0, -1.0, 0.0])?;
    check_origin_zero(q2, [true, false, true])?;
    check_rpy_zero(q2)?;
    if q1.is_some() {
        only_child(index, &parent, q2)?;
    }
    limits[Joint::Q2.index()] = read_limit(q2, false)?;
    links[1] = read_inertial(index, &q2.child.link)?;
    let z12 = q2.origin.xyz.0[1] * MM_PER_M;

    let q3 = require_joint(index, i, Joint::Q3)?;
    check_joint(q3, &q2.child.link, JointType::Revolute, [0.0, 0.0, -1.0])?;
    check_origin_zero(q3, [true, true, true])?;
    check_rpy_zero(q3)?;
    only_child(index, &q2.child.link, q3)?;
    limits[Joint::Q3.index()] = read_limit(q3, false)?;
    links[2] = read_inertial(index, &q3.child.link)?;

    let q4 = require_joint(index, i, Joint::Q4)?;
    check_joint(q4, &q3.child.link, JointType::Revolute, [0.0, 0.0, -1.0])?;
    check_origin_zero(q4, [false, false, true])?;
    check_rpy_zero(q4)?;
    only_child(index, &q3.child.link, q4)?;
    limits[Joint::Q4.index()] = read_limit(q4, false)?;
    links[3] = read_inertial(index, &q4.child.link)?;
    let y34 = q4.origin.xyz.0[0] * MM_PER_M;
    let x34 = q4.origin.xyz.0[1] * MM_PER_M;
    if x34.hypot(y34) < OFFSET_TOL_M * MM_PER_M {
        return Err(ModelError::UnexpectedOrigin {
            joint: q4.name.clone(),
            what: "origin (Y34, X34) is zero, so q4 is undetermined".into(),
        });
    }

    let q5 = require_joint(index, i, Joint::Q5)?;
    check_joint(q5, &q4.child.link, JointType::Prismatic, [1.0, 0.0, 0.0])?;
    only_child(index, &q4.child.link, q5)?;
    let pad = format!("finger{i}_pad");
    if q5.child.link != pad {
        return Err(ModelError::WrongLink {
            joint: q5.name.clone(),
            end: "child",
            expected: pad,
            found: q5.child.link.clone(),
        });
    }
    let kind = pad_kind(q5)?;
    limits[Joint::Q5.index()] = read_limit(q5, true)?;
    links[4] = read_inertial(index, &pad)?;
    if let Some(extra) = index.children.get(pad.as_str()).and_then(|c| c.first()) {
        return Err(ModelError::UnexpectedChild {
            link: pad,
            joint: extra.name.clone(),
        });
    }
    let xyz5 = q5.origin.xyz.0;
    let pad_box = read_pad_box(index, &pad)?;
    let mut collisions = Vec::new();
    let chain = [
        (ChainLink::Base, Some(base.as_str())),
        (ChainLink::Link1, q1.map(|j| j.child.link.as_str())),
        (ChainLink::Link2, Some(q2.child.link.as_str())),
        (ChainLink::Link3, Some(q3.child.link.as_str())),
        (ChainLink::Link4, Some(q4.child.link.as_str())),
        (ChainLink::Pad, Some(pad.as_str())),
    ];
    let pad_box_name = format!("{pad}_box");
    for (link, name) in chain {
        if let Some(l) = name.and_then(|n| index.links.get(n)) {
            for c in crate::collision::read_collisions(l, Some(&pad_box_name))? {
                collisions.push((link, c));
            }
        }
    }

    Ok(Finger {
        index: i,
        kind,
        has_base_joint: q1.is_some(),
        params: LinkParams {
            z12,
            x34,
            y34,
            x45: xyz5[1] * MM_PER_M,
            y45: xyz5[0] * MM_PER_M,
            z45: -xyz5[2] * MM_PER_M,
        },
        limits: FingerLimits {
            joints: limits,
            q34_abs_max: Q34_ABS_MAX,
        },
        links,
        base_in_hand,
        pad: pad_box,
        collisions,
    })
}

/// How far the pad box's outer face may lie off the pad plane Z5 = 0, and its centre off the
/// Z5 axis, m.
const PAD_FACE_TOL_M: f64 = 1e-6;

/// The pad box: `<collision name="finger<i>_pad_box">` on the pad link, a box with unrotated
/// axes whose outer face is the plane Z5 = 0 of eq. (1)–(2) (origin (0, 0, −thickness/2)).
/// None when the link has no collision of that name; any other shape or placement is an
/// error.
fn read_pad_box(index: &Index<'_>, link: &str) -> Result<Option<PadBox>, ModelError> {
    let Some(l) = index.links.get(link) else {
        return Ok(None);
    };
    // Collision names are unique in a model (MuJoCo's geoms): the link's name qualifies it.
    let name = format!("{link}_box");
    let Some(c) = l
        .collision
        .iter()
        .find(|c| c.name.as_deref() == Some(name.as_str()))
    else {
        return Ok(None);
    };
    let bad = |what: String| ModelError::BadPad {
        link: link.into(),
        collision: name.clone(),
        what,
    };
    let urdf_rs::Geometry::Box { size } = &c.geometry else {
        return Err(bad("must be a <box> (the pad is a flat rectangle)".into()));
    };
    let [sx, sy, sz] = size.0;
    if ![sx, sy, sz].iter().all(|v| v.is_finite() && *v > 0.0) {
        return Err(bad(format!(
            "has size ({sx}, {sy}, {sz}) m; every side must be positive"
        )));
    }
    if c.origin.rpy.0.iter().any(|a| a.abs() > PAD_FACE_TOL_M) {
        return Err(bad(
            "must not be rotated: its faces are the planes of the 5th frame".into(),
        ));
    }
    let [x, y, z] = c.origin.xyz.0;
    if x.abs() > PAD_FACE_TOL_M || y.abs() > PAD_FACE_TOL_M || (z + sz / 2.0).abs() > PAD_FACE_TOL_M
    {
        return Err(bad(format!(
            "origin ({x}, {y}, {z}) m puts its outer face off the pad plane: the origin must be \
             (0, 0, -size_z/2) = (0, 0, {}) so that the face is Z5 = 0 of eq. (1)",
            -sz / 2.0
        )));
    }
    Ok(Some(PadBox {
        half_size_mm: [sx / 2.0 * MM_PER_M, sy / 2.0 * MM_PER_M],
        thickness_mm: sz * MM_PER_M,
    }))
}

fn require_joint<'a>(
    index: &Index<'a>,
    finger: usize,
    joint: Joint,
) -> Result<&'a UrdfJoint, ModelError> {
    let name = format!("finger{finger}_{}", joint.name());
    index
        .joints
        .get(name.as_str())
        .copied()
        .ok_or(ModelError::MissingJoint {
            joint: name,
            why: "every finger has joints q2..q5",
        })
}

/// Pose of a finger base in the hand frame: the product of the fixed joints up to `hand`.
fn mount_pose(index: &Index<'_>, base: &str) -> Result<Iso3, ModelError> {
    let mut pose = Iso3::identity();
    let mut link = base;
    for _ in 0..=index.joints.len() {
        if link == ROOT_LINK {
            return Ok(pose);
        }
        let Some(j) = index.parent_joint.get(link) else {
            return Err(ModelError::BadMount {
                link: base.into(),
                what: format!(
                    "link {link} has no parent joint, so the base is not fixed to {ROOT_LINK}"
                ),
            });
        };
        if j.joint_type != JointType::Fixed {
            return Err(ModelError::BadMount {
                link: base.into(),
                what: format!(
                    "joint {} between it and {ROOT_LINK} is {:?}, not fixed",
                    j.name, j.joint_type
                ),
            });
        }
        pose = origin_pose(j) * pose;
        link = j.parent.link.as_str();
    }
    Err(ModelError::BadMount {
        link: base.into(),
        what: "its chain of parent joints has a cycle".into(),
    })
}

/// The joint origin as an isometry with the translation in mm.
fn origin_pose(j: &UrdfJoint) -> Iso3 {
    let [x, y, z] = j.origin.xyz.0;
    let [r, p, yaw] = j.origin.rpy.0;
    Iso3::from_parts(
        nalgebra::Translation3::new(x * MM_PER_M, y * MM_PER_M, z * MM_PER_M),
        nalgebra::UnitQuaternion::from_euler_angles(r, p, yaw),
    )
}

fn type_name(t: &JointType) -> &'static str {
    match t {
        JointType::Revolute => "revolute",
        JointType::Continuous => "continuous",
        JointType::Prismatic => "prismatic",
        JointType::Fixed => "fixed",
        JointType::Floating => "floating",
        JointType::Planar => "planar",
        JointType::Spherical => "spherical",
    }
}

fn check_joint(
    j: &UrdfJoint,
    parent: &str,
    expected_type: JointType,
    expected_axis: [f64; 3],
) -> Result<(), ModelError> {
    if j.joint_type != expected_type {
        return Err(ModelError::WrongJointType {
            joint: j.name.clone(),
            expected: type_name(&expected_type),
            found: type_name(&j.joint_type).into(),
        });
    }
    if j.parent.link != parent {
        return Err(ModelError::WrongLink {
            joint: j.name.clone(),
            end: "parent",
            expected: parent.into(),
            found: j.parent.link.clone(),
        });
    }
    if j.mimic.is_some() {
        return Err(ModelError::UnexpectedOrigin {
            joint: j.name.clone(),
            what: "it has a <mimic>".into(),
        });
    }
    let a = Vec3::from(j.axis.xyz.0);
    let norm = a.norm();
    let found = if norm.is_finite() && norm > 0.0 {
        a / norm
    } else {
        a
    };
    let expected = Vec3::from(expected_axis);
    if !(norm.is_finite() && norm > 0.0) || (found - expected).norm() > DIRECTION_TOL {
        return Err(ModelError::WrongAxis {
            joint: j.name.clone(),
            expected: expected_axis,
            found: [found.x, found.y, found.z],
        });
    }
    Ok(())
}

/// The components flagged `true` of the origin xyz must be zero.
fn check_origin_zero(j: &UrdfJoint, must_be_zero: [bool; 3]) -> Result<(), ModelError> {
    for (k, axis) in ["x", "y", "z"].iter().enumerate() {
        let v = j.origin.xyz.0[k];
        if !v.is_finite() || (must_be_zero[k] && v.abs() > OFFSET_TOL_M) {
            return Err(ModelError::UnexpectedOrigin {
                joint: j.name.clone(),
                what: format!("origin {axis} offset is {v} m, must be 0"),
            });
        }
    }
    Ok(())
}

fn check_rpy_zero(j: &UrdfJoint) -> Result<(), ModelError> {
    let rpy = j.origin.rpy.0;
    let r = Rot3::from_euler_angles(rpy[0], rpy[1], rpy[2]);
    if !rpy.iter().all(|v| v.is_finite()) || (r.matrix() - Mat3::identity()).norm() > DIRECTION_TOL
    {
        return Err(ModelError::UnexpectedOrigin {
            joint: j.name.clone(),
            what: format!(
                "origin rpy is ({}, {}, {}), must be a zero rotation",
                rpy[0], rpy[1], rpy[2]
            ),
        });
    }
    Ok(())
}

/// Reads the finger type from the rotation of the q5 joint origin.
fn pad_kind(q5: &UrdfJoint) -> Result<FingerKind, ModelError> {
    let rpy = q5.origin.rpy.0;
    let r = *Rot3::from_euler_angles(rpy[0], rpy[1], rpy[2]).matrix();
    for kind in [FingerKind::Standard, FingerKind::Mirrored] {
        if rpy.iter().all(|v| v.is_finite()) && (r - pad_rotation(kind)).norm() <= DIRECTION_TOL {
            return Ok(kind);
        }
    }
    Err(ModelError::UnexpectedOrigin {
        joint: q5.name.clone(),
        what: format!(
            "origin rpy ({}, {}, {}) is neither pad rotation: (X5, Y5, Z5) must be (y, -z, -x) \
             of link 4 (standard finger, rpy = (-pi/2, 0, pi/2)) or (y, z, x) (mirrored finger, \
             rpy = (pi/2, 0, pi/2))",
            rpy[0], rpy[1], rpy[2]
        ),
    })
}

/// Reads and checks `<limit>`, converting to mm, N·mm and mm/s.
fn read_limit(j: &UrdfJoint, prismatic: bool) -> Result<JointLimit, ModelError> {
    let l = &j.limit;
    let bad = |what: String| ModelError::BadLimit {
        joint: j.name.clone(),
        what,
    };
    if l.lower == 0.0 && l.upper == 0.0 && l.effort == 0.0 && l.velocity == 0.0 {
        return Err(bad(
            "has no <limit> (urdf-rs reads a missing limit as lower = upper = 0)".into(),
        ));
    }
    if !(l.lower.is_finite() && l.upper.is_finite()) {
        return Err(bad(format!(
            "limit lower = {}, upper = {}: both must be given and finite",
            l.lower, l.upper
        )));
    }
    if l.lower >= l.upper {
        return Err(bad(format!(
            "limit lower = {} is not below upper = {}",
            l.lower, l.upper
        )));
    }
    if !(l.effort.is_finite() && l.effort > 0.0) {
        return Err(bad(format!(
            "limit effort = {} must be positive (Theorem 3 divides by it)",
            l.effort
        )));
    }
    if !(l.velocity.is_finite() && l.velocity > 0.0) {
        return Err(bad(format!(
            "limit velocity = {} must be positive",
            l.velocity
        )));
    }
    // Positions: m → mm for prismatic joints; efforts: N·m → N·mm for revolute joints.
    let (pos, effort) = if prismatic {
        (MM_PER_M, 1.0)
    } else {
        (1.0, MM_PER_M)
    };
    Ok(JointLimit {
        lower: l.lower * pos,
        upper: l.upper * pos,
        effort: l.effort * effort,
        velocity: l.velocity * pos,
    })
}

fn read_inertial(index: &Index<'_>, link: &str) -> Result<LinkInertial, ModelError> {
    let Some(l) = index.links.get(link) else {
        return Err(ModelError::MissingLink {
            link: link.into(),
            why: "a joint of the finger chain names it",
        });
    };
    let m = l.inertial.mass.value;
    if m == 0.0 {
        return Err(ModelError::BadInertial {
            link: link.into(),
            what: "has no <inertial> or mass 0 (urdf-rs reads a missing inertial as mass 0); \
                   every moving link needs a mass"
                .into(),
        });
    }
    if !(m.is_finite() && m > 0.0) {
        return Err(ModelError::BadInertial {
            link: link.into(),
            what: format!("mass {m} kg must be positive and finite"),
        });
    }
    let com = Vec3::from(l.inertial.origin.xyz.0) * MM_PER_M;
    if !com.iter().all(|v| v.is_finite()) {
        return Err(ModelError::BadInertial {
            link: link.into(),
            what: "centre of mass is not finite".into(),
        });
    }
    Ok(LinkInertial {
        mass_kg: m,
        com_mm: com,
    })
}

/// A moving link must carry only the next joint of the chain (any other mass or joint would be
/// missing from the closed-form statics).
fn only_child(index: &Index<'_>, link: &str, next: &UrdfJoint) -> Result<(), ModelError> {
    if let Some(children) = index.children.get(link) {
        for c in children {
            if c.name != next.name {
                return Err(ModelError::UnexpectedChild {
                    link: link.into(),
                    joint: c.name.clone(),
                });
            }
        }
    }
    Ok(())
}
