//! Independent reference for the closed forms: a generic product of the URDF's joint
//! transforms, built straight from the `<origin>` and `<axis>` elements with code that shares
//! nothing with ffkin's closed forms.

#![allow(dead_code)]

use std::collections::HashMap;

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};
use urdf_rs::{JointType, Robot};

/// Millimetres per metre.
const MM: f64 = 1000.0;

/// One joint of a chain from the root link `hand` to a finger's pad.
#[derive(Clone, Debug)]
pub struct ChainJoint {
    pub name: String,
    pub child: String,
    /// Origin transform, translation in mm.
    pub origin: Isometry3<f64>,
    pub motion: Motion,
}

#[derive(Clone, Debug)]
pub enum Motion {
    Fixed,
    /// Rotation about a unit axis by q_k (rad), k = 1..5.
    Revolute(Unit<Vector3<f64>>, usize),
    /// Translation along a unit axis by q_k (mm), k = 1..5.
    Prismatic(Unit<Vector3<f64>>, usize),
}

/// URDF rpy → rotation, composed from three elementary rotations: R = Rz(yaw)·Ry(pitch)·Rx(roll).
fn rpy(r: f64, p: f64, y: f64) -> UnitQuaternion<f64> {
    let rx = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), r);
    let ry = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), p);
    let rz = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), y);
    rz * ry * rx
}

/// The chain of joints from `hand` to `finger<i>_pad`.
pub fn finger_chain(robot: &Robot, finger: usize) -> Vec<ChainJoint> {
    let by_child: HashMap<&str, &urdf_rs::Joint> = robot
        .joints
        .iter()
        .map(|j| (j.child.link.as_str(), j))
        .collect();
    let mut link = format!("finger{finger}_pad");
    let mut chain = Vec::new();
    while link != "hand" {
        let j = by_child[link.as_str()];
        let [x, y, z] = j.origin.xyz.0;
        let [r, p, yaw] = j.origin.rpy.0;
        let origin =
            Isometry3::from_parts(Translation3::new(x * MM, y * MM, z * MM), rpy(r, p, yaw));
        let axis = Unit::new_normalize(Vector3::from(j.axis.xyz.0));
        let k = j
            .name
            .rsplit("_q")
            .next()
            .and_then(|s| s.parse::<usize>().ok())
            .unwrap_or(0);
        let motion = match j.joint_type {
            JointType::Fixed => Motion::Fixed,
            JointType::Revolute | JointType::Continuous => Motion::Revolute(axis, k),
            JointType::Prismatic => Motion::Prismatic(axis, k),
            ref t => panic!("unexpected joint type {t:?}"),
        };
        chain.push(ChainJoint {
            name: j.name.clone(),
            child: j.child.link.clone(),
            origin,
            motion,
        });
        link = j.parent.link.clone();
    }
    chain.reverse();
    chain
}

/// Pose of every link of the chain in the hand frame for joints q = [q1..q5] (mm, rad):
/// (child link name, pose).
pub fn link_poses(chain: &[ChainJoint], q: [f64; 5]) -> Vec<(String, Isometry3<f64>)> {
    let mut t = Isometry3::identity();
    let mut out = Vec::new();
    for j in chain {
        let motion = match &j.motion {
            Motion::Fixed => Isometry3::identity(),
            Motion::Revolute(axis, k) => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(axis, q[k - 1]),
            ),
            Motion::Prismatic(axis, k) => Isometry3::from_parts(
                Translation3::from(axis.into_inner() * q[k - 1]),
                UnitQuaternion::identity(),
            ),
        };
        t = t * j.origin * motion;
        out.push((j.child.clone(), t));
    }
    out
}

/// Pose of `finger<i>_base` in the hand frame.
pub fn base_pose(chain: &[ChainJoint], finger: usize) -> Isometry3<f64> {
    let name = format!("finger{finger}_base");
    link_poses(chain, [0.0; 5])
        .into_iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| t)
        .expect("base link in chain")
}

/// Pose of the pad (5th frame) in the finger's base frame.
pub fn pad_in_base(chain: &[ChainJoint], finger: usize, q: [f64; 5]) -> Isometry3<f64> {
    let base = base_pose(chain, finger);
    let pad = link_poses(chain, q).last().expect("non-empty chain").1;
    base.inverse() * pad
}

/// Potential energy of the links beyond joint 1 in gravity `g_base` (m/s², base frame),
/// N·mm: U = −Σ m_k·g·c_k with the centres of mass from the URDF's `<inertial>` origins.
pub fn potential_energy(
    robot: &Robot,
    chain: &[ChainJoint],
    finger: usize,
    q: [f64; 5],
    g_base: Vector3<f64>,
) -> f64 {
    link_masses_and_coms(robot, chain, finger, q)
        .iter()
        .map(|(m, c)| -m * g_base.dot(c))
        .sum()
}

/// Mass (kg) and centre of mass in Σi0 (mm) of every link of the generic chain.
pub fn link_masses_and_coms(
    robot: &Robot,
    chain: &[ChainJoint],
    finger: usize,
    q: [f64; 5],
) -> Vec<(f64, Vector3<f64>)> {
    let base = base_pose(chain, finger);
    let links: HashMap<&str, &urdf_rs::Link> =
        robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
    link_poses(chain, q)
        .into_iter()
        .map(|(name, pose)| {
            let l = links[name.as_str()]; // A link without <inertial> has mass 0 here.
            let com_link = Point3::from(Vector3::from(l.inertial.origin.xyz.0) * MM);
            let com_base = base.inverse() * pose * com_link;
            (l.inertial.mass.value, com_base.coords)
        })
        .collect()
}

/// The joints of one `<joint name=…>` block of a URDF text replaced by `f`.
pub fn edit_joint(urdf: &str, joint: &str, f: impl FnOnce(&str) -> String) -> String {
    edit_element(urdf, &format!("<joint name=\"{joint}\""), "</joint>", f)
}

/// The `<link name=…>` block of a URDF text replaced by `f`.
pub fn edit_link(urdf: &str, link: &str, f: impl FnOnce(&str) -> String) -> String {
    let open = format!("<link name=\"{link}\">");
    edit_element(urdf, &open, "</link>", f)
}

fn edit_element(urdf: &str, open: &str, close: &str, f: impl FnOnce(&str) -> String) -> String {
    let start = urdf
        .find(open)
        .unwrap_or_else(|| panic!("{open} not in URDF"));
    let end = start + urdf[start..].find(close).expect("closing tag") + close.len();
    format!("{}{}{}", &urdf[..start], f(&urdf[start..end]), &urdf[end..])
}
