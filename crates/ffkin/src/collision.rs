//! The links' collision geometry (URDF `<collision>`), and where it is for given joints.
//!
//! The closed forms need no geometry; the planner's approach check does (`ffgrasp::approach`):
//! a finger's links must not pass through the part on the way from the stand-off to the
//! contact. Every `<collision>` of the hand's links is read — boxes, cylinders and spheres, in
//! mm in their link's frame — except the pad box (`finger<i>_pad_box`, [`crate::PadBox`]),
//! which is what touches the part. A mesh collision is refused: the check has no shape for it.

use crate::error::ModelError;
use crate::math::{Iso3, MM_PER_M, Vec3};

/// A collision primitive, mm. A cylinder's axis is its frame's Z (URDF's convention).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CollisionShape {
    /// A box with these half-extents along X, Y, Z.
    Box {
        /// Half-extents, mm.
        half_extents_mm: Vec3,
    },
    /// A cylinder along Z, centred on its frame's origin.
    Cylinder {
        /// Radius, mm.
        radius_mm: f64,
        /// Half its length, mm.
        half_length_mm: f64,
    },
    /// A sphere centred on its frame's origin.
    Sphere {
        /// Radius, mm.
        radius_mm: f64,
    },
}

/// One `<collision>`: its name, its pose in its link's frame (mm) and its shape.
#[derive(Clone, Debug, PartialEq)]
pub struct Collision {
    /// The `name` attribute, or `<link>#<k>` for an unnamed one.
    pub name: String,
    /// Pose of the shape's frame in the link's frame, mm.
    pub origin: Iso3,
    /// The shape.
    pub shape: CollisionShape,
}

/// A link of a finger's chain, by the joint that moves it (`Finger::link_poses`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ChainLink {
    /// `finger<i>_base`, fixed to the hand (Σi0).
    Base,
    /// The child of q1 (fingers 0 and 1).
    Link1,
    /// The child of q2.
    Link2,
    /// The child of q3.
    Link3,
    /// The child of q4.
    Link4,
    /// The pad link, the child of q5 (the 5th frame).
    Pad,
}

impl ChainLink {
    /// Every link, base first.
    pub const ALL: [ChainLink; 6] = [
        Self::Base,
        Self::Link1,
        Self::Link2,
        Self::Link3,
        Self::Link4,
        Self::Pad,
    ];

    /// Its index in `Finger::link_poses`.
    pub fn index(self) -> usize {
        self as usize
    }
}

/// The collisions of one URDF link, without the one named `skip` (mm).
pub(crate) fn read_collisions(
    link: &urdf_rs::Link,
    skip: Option<&str>,
) -> Result<Vec<Collision>, ModelError> {
    let mut out = Vec::new();
    for (k, c) in link.collision.iter().enumerate() {
        let name = c
            .name
            .clone()
            .unwrap_or_else(|| format!("{}#{k}", link.name));
        if skip == Some(name.as_str()) {
            continue;
        }
        let bad = |what: String| ModelError::BadCollision {
            link: link.name.clone(),
            collision: name.clone(),
            what,
        };
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let shape = match &c.geometry {
            urdf_rs::Geometry::Box { size } => {
                let [x, y, z] = size.0;
                if ![x, y, z].into_iter().all(positive) {
                    return Err(bad(format!("is a box of size ({x}, {y}, {z}) m")));
                }
                CollisionShape::Box {
                    half_extents_mm: Vec3::new(x, y, z) * (0.5 * MM_PER_M),
                }
            }
            urdf_rs::Geometry::Cylinder { radius, length } => {
                if !positive(*radius) || !positive(*length) {
                    return Err(bad(format!(
                        "is a cylinder of radius {radius} m and length {length} m"
                    )));
                }
                CollisionShape::Cylinder {
                    radius_mm: radius * MM_PER_M,
                    half_length_mm: 0.5 * length * MM_PER_M,
                }
            }
            urdf_rs::Geometry::Sphere { radius } => {
                if !positive(*radius) {
                    return Err(bad(format!("is a sphere of radius {radius} m")));
                }
                CollisionShape::Sphere {
                    radius_mm: radius * MM_PER_M,
                }
            }
            other => {
                return Err(bad(format!(
                    "is a {other:?}: only boxes, cylinders and spheres are checked for collision"
                )));
            }
        };
        let [x, y, z] = c.origin.xyz.0;
        let [r, p, yaw] = c.origin.rpy.0;
        if ![x, y, z, r, p, yaw].iter().all(|v| v.is_finite()) {
            return Err(bad("has a non-finite origin".into()));
        }
        out.push(Collision {
            name,
            origin: Iso3::from_parts(
                nalgebra::Translation3::new(x * MM_PER_M, y * MM_PER_M, z * MM_PER_M),
                nalgebra::UnitQuaternion::from_euler_angles(r, p, yaw),
            ),
            shape,
        });
    }
    Ok(out)
}
