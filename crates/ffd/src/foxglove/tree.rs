//! The hand's links as a tree of URDF joints, for `foxglove.FrameTransforms`: each joint's
//! parent → child transform, the `<origin>` followed by the joint's motion at the bus's joint
//! values. A generic product of the URDF's transforms, so that the 3D view shows what the URDF
//! says (the tests hold it against ffkin's closed-form FK).

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use urdf_rs::JointType;

/// Metres per millimetre (the bus's lengths are mm, Foxglove's are m).
pub const M_PER_MM: f64 = 1e-3;

/// How a joint moves.
#[derive(Clone, Copy, Debug)]
enum Motion {
    Fixed,
    /// About a unit axis by the bus axis' value (rad).
    Revolute(Unit<Vector3<f64>>, usize),
    /// Along a unit axis by the bus axis' value (mm).
    Prismatic(Unit<Vector3<f64>>, usize),
}

/// One joint of the tree.
#[derive(Clone, Debug)]
struct TreeJoint {
    parent: String,
    child: String,
    /// The joint's `<origin>`, metres.
    origin: Isometry3<f64>,
    motion: Motion,
}

/// A parent → child transform at given joint values.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkTransform<'a> {
    /// The parent link.
    pub parent: &'a str,
    /// The child link.
    pub child: &'a str,
    /// The child's pose in the parent's frame, metres.
    pub pose: Isometry3<f64>,
}

/// The hand's joints in the URDF's order.
#[derive(Clone, Debug)]
pub struct HandTree {
    joints: Vec<TreeJoint>,
}

/// URDF rpy: R = Rz(yaw)·Ry(pitch)·Rx(roll).
fn rpy(r: f64, p: f64, y: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(r, p, y)
}

impl HandTree {
    /// The tree of a URDF text. A moving joint must be named `finger<i>_q<k>` with a bus axis
    /// ([`ffipc::axis_index`]); ffkin has checked the hand before the daemon gets here.
    pub fn from_urdf(text: &str) -> Result<Self, String> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| format!("hand URDF: {e}"))?;
        let joints = robot
            .joints
            .iter()
            .map(|j| {
                let [x, y, z] = j.origin.xyz.0;
                let [r, p, yaw] = j.origin.rpy.0;
                let origin = Isometry3::from_parts(Translation3::new(x, y, z), rpy(r, p, yaw));
                let axis = Unit::new_normalize(Vector3::from(j.axis.xyz.0));
                let bus_axis = || {
                    bus_axis_of(&j.name).ok_or_else(|| {
                        format!(
                            "hand URDF: moving joint {:?} is not finger<i>_q<k> of a bus axis",
                            j.name
                        )
                    })
                };
                let motion = match j.joint_type {
                    JointType::Fixed => Motion::Fixed,
                    JointType::Revolute | JointType::Continuous => {
                        Motion::Revolute(axis, bus_axis()?)
                    }
                    JointType::Prismatic => Motion::Prismatic(axis, bus_axis()?),
                    ref t => return Err(format!("hand URDF: joint {:?} is {t:?}", j.name)),
                };
                Ok(TreeJoint {
                    parent: j.parent.link.clone(),
                    child: j.child.link.clone(),
                    origin,
                    motion,
                })
            })
            .collect::<Result<Vec<_>, String>>()?;
        Ok(Self {
            joints: parents_first(joints)?,
        })
    }

    /// Every joint's parent → child transform at the bus's joint values (mm, rad; axis order).
    pub fn transforms<'a>(
        &'a self,
        positions: &'a [f64; ffipc::AXES],
    ) -> impl Iterator<Item = LinkTransform<'a>> + 'a {
        self.joints.iter().map(move |j| {
            let motion = match j.motion {
                Motion::Fixed => Isometry3::identity(),
                Motion::Revolute(axis, a) => Isometry3::from_parts(
                    Translation3::identity(),
                    UnitQuaternion::from_axis_angle(&axis, positions[a]),
                ),
                Motion::Prismatic(axis, a) => Isometry3::from_parts(
                    Translation3::from(axis.into_inner() * (positions[a] * M_PER_MM)),
                    UnitQuaternion::identity(),
                ),
            };
            LinkTransform {
                parent: &j.parent,
                child: &j.child,
                pose: j.origin * motion,
            }
        })
    }

    /// Every link's pose in the root's frame (metres), the root's own the identity.
    pub fn link_poses(
        &self,
        positions: &[f64; ffipc::AXES],
    ) -> std::collections::HashMap<String, Isometry3<f64>> {
        let mut poses = std::collections::HashMap::new();
        // Parents come first (`parents_first`), so one pass composes every chain.
        for l in self.transforms(positions) {
            let parent = poses
                .get(l.parent)
                .copied()
                .unwrap_or_else(Isometry3::identity);
            poses.insert(l.child.to_string(), parent * l.pose);
        }
        poses
    }
}

/// The joints ordered so that each comes after the joint of its parent link (a URDF may list
/// them in any order), so that the links' poses compose in one pass.
fn parents_first(mut rest: Vec<TreeJoint>) -> Result<Vec<TreeJoint>, String> {
    let children: std::collections::HashSet<String> =
        rest.iter().map(|j| j.child.clone()).collect();
    let mut placed: std::collections::HashSet<String> = rest
        .iter()
        .filter(|j| !children.contains(&j.parent))
        .map(|j| j.parent.clone())
        .collect();
    let mut ordered = Vec::with_capacity(rest.len());
    while !rest.is_empty() {
        let before = rest.len();
        let (ready, later): (Vec<_>, Vec<_>) =
            rest.into_iter().partition(|j| placed.contains(&j.parent));
        for j in ready {
            placed.insert(j.child.clone());
            ordered.push(j);
        }
        rest = later;
        if rest.len() == before {
            return Err("hand URDF: its joints form a loop".into());
        }
    }
    Ok(ordered)
}

/// The bus axis of joint `finger<i>_q<k>`.
fn bus_axis_of(name: &str) -> Option<usize> {
    let rest = name.strip_prefix("finger")?;
    let (finger, joint) = rest.split_once("_q")?;
    ffipc::axis_index(finger.parse().ok()?, joint.parse().ok()?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_moving_joint_of_the_shipped_hand_has_its_bus_axis() {
        let tree = HandTree::from_urdf(ffkin::DEFAULT_URDF).unwrap();
        let mut axes: Vec<usize> = tree
            .joints
            .iter()
            .filter_map(|j| match j.motion {
                Motion::Fixed => None,
                Motion::Revolute(_, a) | Motion::Prismatic(_, a) => Some(a),
            })
            .collect();
        axes.sort_unstable();
        assert_eq!(axes, (0..ffipc::AXES).collect::<Vec<_>>());
        assert_eq!(bus_axis_of("finger2_q1"), None);
        assert_eq!(bus_axis_of("finger3_q5"), Some(17));
    }
}
