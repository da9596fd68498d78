//! Is the way to the contact free? (beyond the paper)
//!
//! The controller brings each pad to its contact from a stand-off behind it, on a straight line
//! in joint space (`ffkin::Finger::approach_start`, `ffkin::joint_line`). The paper checks the
//! contact only; a finger whose knuckle or distal link passes through the part on the way —
//! a rib beside the contact, a flange the finger reaches over — is planned and then jams.
//! So the planner asks of every finger that, at points of that line no more than
//! [`ApproachSettings::step_mm`] of stand-off apart, from the stand-off to the contact itself,
//! no collision primitive of its links in the hand's URDF (`ffkin::collision`: the rail, the
//! slider, the knuckle, the proximal and distal links) intersects the part's mesh (parry).
//! The pad box is left out: it is what touches.
//!
//! A shape meets the part when their surfaces intersect, when the shape's centre lies inside
//! the part's closed mesh (ray parity), or when a vertex of the mesh lies inside the shape: a
//! link wholly inside the part, or a small part wholly inside a link, counts too.
//!
//! What it does not see: collisions between the fingers; the palm (the synthesis keeps the part
//! below it, `SynthesisSettings::palm_clearance_mm`); a feature of the part thinner than the
//! step that slips between two points checked; the preshape move before the stand-off, which
//! starts wherever the hand is.

use ffkin::math::Iso3;
use ffkin::{ChainLink, CollisionShape, Finger, FingerJoints, HandModel, Vec3, joint_line};
use parry3d_f64::math::{Pose, Rotation, Vector};
use parry3d_f64::query::{Ray, RayCast, intersection_test};
use parry3d_f64::shape::{SharedShape, TriMesh};

/// Settings of the approach check.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ApproachSettings {
    /// The stand-off the controller backs off to before the approach, mm (its
    /// `standoff_mm`).
    pub standoff_mm: f64,
    /// The points checked on the approach are at most this much stand-off apart, mm.
    pub step_mm: f64,
}

impl Default for ApproachSettings {
    fn default() -> Self {
        Self {
            standoff_mm: 15.0,
            step_mm: 2.5,
        }
    }
}

/// Where a finger's approach meets the part: the link, and how far before the contact (the
/// stand-off left, mm; 0 at the contact itself).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ApproachHit {
    /// The link whose collision shape meets the part.
    pub link: ChainLink,
    /// How much of the stand-off was left, mm.
    pub before_contact_mm: f64,
}

impl std::fmt::Display for ApproachHit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "its {:?} meets the part {:.1} mm before the contact",
            self.link, self.before_contact_mm
        )
    }
}

/// The collision shapes of a hand's fingers as parry shapes, built once: per finger, each
/// shape's link and its pose in the link's frame (a URDF cylinder along Z turned onto parry's
/// Y).
#[derive(Clone)]
pub struct FingerShapes {
    fingers: [Vec<(ChainLink, Iso3, SharedShape)>; 4],
}

impl std::fmt::Debug for FingerShapes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let counts = self.fingers.each_ref().map(Vec::len);
        write!(f, "FingerShapes({counts:?})")
    }
}

impl FingerShapes {
    /// The shapes of `hand`'s fingers.
    pub fn new(hand: &HandModel) -> Self {
        let turn_y_to_z = Iso3::rotation(Vec3::x() * std::f64::consts::FRAC_PI_2);
        Self {
            fingers: std::array::from_fn(|i| {
                hand.finger(i)
                    .collisions
                    .iter()
                    .map(|(link, c)| match c.shape {
                        CollisionShape::Box { half_extents_mm: h } => {
                            (*link, c.origin, SharedShape::cuboid(h.x, h.y, h.z))
                        }
                        CollisionShape::Cylinder {
                            radius_mm,
                            half_length_mm,
                        } => (
                            *link,
                            c.origin * turn_y_to_z,
                            SharedShape::cylinder(half_length_mm, radius_mm),
                        ),
                        CollisionShape::Sphere { radius_mm } => {
                            (*link, c.origin, SharedShape::ball(radius_mm))
                        }
                    })
                    .collect()
            }),
        }
    }
}

fn pose(iso: &Iso3) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation;
    Pose::from_parts(
        Vector::new(t.x, t.y, t.z),
        Rotation::from_xyzw(q.i, q.j, q.k, q.w),
    )
}

/// The first link of finger `f` (shapes `shapes`) that meets `mesh` (object frame, placed in
/// the hand frame by `object_in_hand`) on the approach to the contact posture `q_c` at the
/// contact `p_c_hand` with the inward normal `n_hand` (hand frame), from the stand-off the
/// controller would use; `Ok` when none does.
#[allow(clippy::too_many_arguments)]
pub fn check_approach(
    f: &Finger,
    shapes: &FingerShapes,
    q_c: &FingerJoints,
    p_c_hand: &Vec3,
    n_hand: &Vec3,
    mesh: &TriMesh,
    object_in_hand: &Iso3,
    settings: &ApproachSettings,
) -> Result<(), ApproachHit> {
    if shapes.fingers[f.index].is_empty() {
        return Ok(());
    }
    let n = n_hand.normalize();
    let (q_pre, standoff) = f.approach_start(q_c.q1, p_c_hand, &n, q_c, settings.standoff_mm);
    let steps = (standoff / settings.step_mm.max(0.1)).ceil().max(1.0) as usize;
    // From the stand-off towards the contact: the first hit is the one the finger meets.
    for k in 0..=steps {
        let s = k as f64 / steps as f64;
        let q = joint_line(&q_pre, q_c, s);
        // Rail and slider do not move on the approach (q1 is held): checked once.
        if let Some(link) = link_meeting(f, shapes, &q, mesh, object_in_hand, k == 0) {
            return Err(ApproachHit {
                link,
                before_contact_mm: (1.0 - s) * standoff,
            });
        }
    }
    Ok(())
}

/// The first link of finger `f` whose collision shape meets `mesh` (object frame, placed in
/// the hand frame by `object_in_hand`) at joints `q`; the rail and the slider only when
/// `with_fixed`. A shape meets the part when the surfaces intersect, when its centre is inside
/// the closed mesh, or when the mesh's first vertex is inside it.
pub fn link_meeting(
    f: &Finger,
    shapes: &FingerShapes,
    q: &FingerJoints,
    mesh: &TriMesh,
    object_in_hand: &Iso3,
    with_fixed: bool,
) -> Option<ChainLink> {
    let mesh_pose = pose(object_in_hand);
    let links = f.link_poses(q);
    let vertex = mesh
        .vertices()
        .first()
        .map(|v| mesh_pose.transform_point(*v));
    shapes.fingers[f.index]
        .iter()
        .filter(|(link, _, _)| with_fixed || !matches!(link, ChainLink::Base | ChainLink::Link1))
        .find(|(link, origin, shape)| {
            let at = pose(&(f.base_in_hand * links[link.index()] * origin));
            intersection_test(&mesh_pose, mesh, &at, shape.as_ref()).is_ok_and(|h| h.intersecting)
                || inside_mesh(mesh, mesh_pose.inverse_transform_point(at.translation))
                || vertex.is_some_and(|v| shape.contains_point(&at, v))
        })
        .map(|(link, _, _)| *link)
}

/// Whether `p` (the mesh's frame) is inside the closed `mesh`: a ray from it crosses the
/// surface an odd number of times (its direction off every axis, so that it grazes no edge of
/// an axis-aligned face).
fn inside_mesh(mesh: &TriMesh, p: Vector) -> bool {
    let d = Vector::new(0.48, 0.6, 0.64);
    let mut origin = p;
    let mut crossings = 0;
    // Each crossing moves the ray's origin past the hit; a mesh has finitely many.
    for _ in 0..mesh.indices().len().min(1024) {
        match mesh.cast_local_ray(&Ray::new(origin, d), 1e9, false) {
            Some(t) => {
                crossings += 1;
                origin += d * (t + 1e-6);
            }
            None => break,
        }
    }
    crossings % 2 == 1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_meshes::{cuboid, mesh};
    use ffkin::Joint;
    use proptest::prelude::*;

    fn hand() -> &'static HandModel {
        static HAND: std::sync::OnceLock<HandModel> = std::sync::OnceLock::new();
        HAND.get_or_init(HandModel::default_hand)
    }

    /// Points on a grid through each shape of finger `f` at `q` (hand frame), and the grid's
    /// spacing (the largest cell diagonal), from the shapes' definitions in ffkin, not parry.
    fn shape_points(f: &Finger, q: &FingerJoints) -> (Vec<Vec3>, f64) {
        const N: usize = 9;
        let links = f.link_poses(q);
        let mut points = Vec::new();
        let mut diagonal: f64 = 0.0;
        for (link, c) in &f.collisions {
            let at = f.base_in_hand * links[link.index()] * c.origin;
            let half = match c.shape {
                CollisionShape::Box { half_extents_mm } => half_extents_mm,
                CollisionShape::Cylinder {
                    radius_mm,
                    half_length_mm,
                } => Vec3::new(radius_mm, radius_mm, half_length_mm),
                CollisionShape::Sphere { radius_mm } => Vec3::repeat(radius_mm),
            };
            // Of the grid over the shape's box, the points inside the shape.
            let keep = |p: &Vec3| match c.shape {
                CollisionShape::Box { .. } => true,
                CollisionShape::Cylinder { radius_mm, .. } => p.x.hypot(p.y) <= radius_mm,
                CollisionShape::Sphere { radius_mm } => p.norm() <= radius_mm,
            };
            diagonal = diagonal.max((2.0 * half / (N - 1) as f64).norm());
            for i in 0..N {
                for j in 0..N {
                    for k in 0..N {
                        let u = |n: usize| 2.0 * n as f64 / (N - 1) as f64 - 1.0;
                        let p = Vec3::new(half.x * u(i), half.y * u(j), half.z * u(k));
                        if keep(&p) {
                            points.push((at * nalgebra::Point3::from(p)).coords);
                        }
                    }
                }
            }
        }
        (points, diagonal)
    }

    /// Signed distance of `p` (the box's frame) from the box of half-extents `h`: negative
    /// inside.
    fn box_distance(p: &Vec3, h: &Vec3) -> f64 {
        let d = p.abs() - h;
        let outside = d.map(|x| x.max(0.0)).norm();
        outside + d.max().min(0.0)
    }

    fn joints_within(f: &Finger, u: [f64; 5]) -> FingerJoints {
        let joints = [Joint::Q1, Joint::Q2, Joint::Q3, Joint::Q4, Joint::Q5];
        FingerJoints::from_array(std::array::from_fn(|k| {
            let l = f.limits.get(joints[k]);
            l.lower + u[k] * (l.upper - l.lower)
        }))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// A box-shaped part anywhere near a finger in any posture within its joint ranges:
        /// the check says the links meet it exactly when points through the links' shapes,
        /// measured against the box by its own distance function, say so (up to the grid's
        /// spacing, where neither answer is wrong).
        #[test]
        fn the_links_meet_a_box_exactly_where_their_volume_does(
            finger in 0usize..4,
            u in prop::array::uniform5(0.0f64..1.0),
            half in prop::array::uniform3(5.0f64..60.0),
            near in prop::array::uniform3(-1.0f64..1.0),
            axis in prop::array::uniform3(-1.0f64..1.0),
        ) {
            let f = hand().finger(finger);
            let q = joints_within(f, u);
            let (points, spacing) = shape_points(f, &q);
            // The box centred near a point of the finger (one of its shapes' points).
            let centre = points[(points.len() - 1) * finger / 3] + Vec3::from(near) * 80.0;
            let object_in_hand = Iso3::new(centre, Vec3::from(axis));
            let h = Vec3::from(half);
            let part = mesh(&[cuboid([-h.x, -h.y, -h.z], [h.x, h.y, h.z])]);
            let to_box = object_in_hand.inverse();
            let least = points
                .iter()
                .map(|p| box_distance(&(to_box * nalgebra::Point3::from(*p)).coords, &h))
                .fold(f64::INFINITY, f64::min);
            let shapes = FingerShapes::new(hand());
            let met = link_meeting(f, &shapes, &q, &part, &object_in_hand, true);
            if least < 0.0 {
                prop_assert!(met.is_some(), "a point of the links is {least:.2} mm inside the box");
            } else if least > spacing {
                prop_assert!(met.is_none(), "{met:?} met, but every point is {least:.2} mm clear");
            }
        }
    }

    #[test]
    fn a_finger_inside_a_large_part_meets_it_and_one_far_away_does_not() {
        let f = hand().finger(0);
        let q = f.middle_joints();
        let shapes = FingerShapes::new(hand());
        let tip = f.point_to_hand(&f.fk(&q).p);
        let big = mesh(&[cuboid([-400.0; 3], [400.0; 3])]);
        // Every link inside, no surface near: met all the same.
        let around = Iso3::translation(tip.x, tip.y, tip.z);
        assert!(link_meeting(f, &shapes, &q, &big, &around, true).is_some());
        let far = Iso3::translation(tip.x + 2000.0, tip.y, tip.z);
        assert_eq!(link_meeting(f, &shapes, &q, &big, &far, true), None);
        // A part smaller than the distal link, inside it.
        let small = mesh(&[cuboid([-1.0; 3], [1.0; 3])]);
        let links = f.link_poses(&q);
        let distal = f.base_in_hand
            * links[ChainLink::Link4.index()]
            * f.collisions
                .iter()
                .find(|(l, _)| *l == ChainLink::Link4)
                .unwrap()
                .1
                .origin;
        assert_eq!(
            link_meeting(f, &shapes, &q, &small, &distal, true),
            Some(ChainLink::Link4)
        );
    }
}
