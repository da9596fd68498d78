//! What a simulator needs beyond the statics: the Jacobian of any point fixed on the pad (a
//! contact off the 5th frame's origin) and the joint-space mass matrix of the links as point
//! masses (their URDF masses at their centres of mass).

use crate::fk::LinkFrames;
use crate::joints::FingerJoints;
use crate::math::{Mat3x5, Vec3};
use crate::model::Finger;

/// 5×5 joint-space matrix (q1..q5).
pub type Mat5 = nalgebra::Matrix5<f64>;

/// Joint axes and points of one configuration: for each joint, `(axis, origin, revolute)`.
fn joint_axes(finger: &Finger, fr: &LinkFrames) -> [(Vec3, Vec3, bool); 5] {
    let q1_axis = if finger.has_base_joint {
        Vec3::z()
    } else {
        Vec3::zeros()
    };
    // Joint 2 turns about −Y of the base, joints 3 and 4 about −Z of link 2, joint 5 slides
    // along X5 (see crate::urdf).
    let axis34 = -fr.r2.column(2).into_owned();
    [
        (q1_axis, Vec3::zeros(), false),
        (-Vec3::y(), fr.o2, true),
        (axis34, fr.o2, true),
        (axis34, fr.o4, true),
        (fr.r5.column(0).into_owned(), fr.p, false),
    ]
}

/// ∂c/∂q of a point c moved by joints `0..moved` (columns of the others are zero).
fn point_jacobian(axes: &[(Vec3, Vec3, bool); 5], c: &Vec3, moved: usize) -> Mat3x5 {
    let mut j = Mat3x5::zeros();
    for (k, (axis, origin, revolute)) in axes.iter().enumerate().take(moved) {
        let col = if *revolute {
            axis.cross(&(c - origin))
        } else {
            *axis
        };
        j.set_column(k, &col);
    }
    j
}

/// The pad of one configuration, its link frames evaluated once: the points of the pad and
/// their Jacobians from it (a simulator's pressure samples, many per pad and step).
#[derive(Clone, Copy, Debug)]
pub struct PadJacobians {
    /// The pad frame's origin p in Σi0, mm.
    origin: Vec3,
    /// Σi0 ← pad frame (X5, Y5, Z5).
    rotation: crate::math::Mat3,
    axes: [(Vec3, Vec3, bool); 5],
}

impl PadJacobians {
    /// The point `point_pad` (mm, pad frame) in Σi0 and its Jacobian ∂c/∂q (3×5).
    pub fn point_and_jacobian(&self, point_pad: &Vec3) -> (Vec3, Mat3x5) {
        let c = self.origin + self.rotation * point_pad;
        (c, point_jacobian(&self.axes, &c, 5))
    }
}

impl Finger {
    /// The pad at `q`, for [`PadJacobians::point_and_jacobian`] of any number of its points.
    pub fn pad_jacobians(&self, q: &FingerJoints) -> PadJacobians {
        let fr = self.link_frames(q);
        PadJacobians {
            origin: fr.p,
            rotation: fr.r5,
            axes: joint_axes(self, &fr),
        }
    }

    /// The point `point_pad` (mm, in the pad frame X5, Y5, Z5) in Σi0 and its Jacobian
    /// ∂c/∂q (3×5): for a contact at c the joints feel τ = Jᵀf (eq. 18 at c instead of p).
    pub fn pad_point_and_jacobian(&self, q: &FingerJoints, point_pad: &Vec3) -> (Vec3, Mat3x5) {
        self.pad_jacobians(q).point_and_jacobian(point_pad)
    }

    /// Joint-space mass matrix M(q) of links 1..5 as point masses at their centres of mass:
    /// M = Σ_l m_l J_lᵀ J_l, kg (q1, q5 rows) · mm²/rad² mixed as the joints' units; kinetic
    /// energy ½ q̇ᵀ M q̇ in kg·mm²/s². Rotor inertia and the links' own rotational inertia are
    /// not included (a simulator adds its drives' reflected inertia to the diagonal).
    pub fn link_mass_matrix(&self, q: &FingerJoints) -> Mat5 {
        let fr = self.link_frames(q);
        let axes = joint_axes(self, &fr);
        let [l1, l2, l3, l4, l5] = &self.links;
        let coms = [
            (
                Vec3::new(0.0, 0.0, self.effective_q1(q.q1)) + l1.com_mm,
                l1.mass_kg,
                1,
            ),
            (fr.o2 + fr.r2 * l2.com_mm, l2.mass_kg, 2),
            (fr.o2 + fr.r3 * l3.com_mm, l3.mass_kg, 3),
            (fr.o4 + fr.r4 * l4.com_mm, l4.mass_kg, 4),
            (fr.p + fr.r5 * l5.com_mm, l5.mass_kg, 5),
        ];
        let mut m = Mat5::zeros();
        for (c, mass, moved) in coms {
            let j = point_jacobian(&axes, &c, moved);
            m += j.transpose() * j * mass;
        }
        m
    }

    /// Gravity potential energy of the links, N·mm (U = −Σ m_l g·c_l with g in m/s², c in mm).
    pub fn link_potential_energy(&self, q: &FingerJoints, gravity_base: &Vec3) -> f64 {
        let fr = self.link_frames(q);
        let [l1, l2, l3, l4, l5] = &self.links;
        let terms = [
            (
                Vec3::new(0.0, 0.0, self.effective_q1(q.q1)) + l1.com_mm,
                l1.mass_kg,
            ),
            (fr.o2 + fr.r2 * l2.com_mm, l2.mass_kg),
            (fr.o2 + fr.r3 * l3.com_mm, l3.mass_kg),
            (fr.o4 + fr.r4 * l4.com_mm, l4.mass_kg),
            (fr.p + fr.r5 * l5.com_mm, l5.mass_kg),
        ];
        -terms
            .iter()
            .map(|(c, m)| m * gravity_base.dot(c))
            .sum::<f64>()
    }
}
