//! Statics: Theorem 3 (the largest fingertip force along a direction) and the gravity torques
//! of the links.

use crate::jacobian::joints_2_to_5;
use crate::joints::{FingerJoints, Joint};
use crate::math::{Mat3x4, Vec3, Vec4};
use crate::model::Finger;

/// The largest force along a direction that the joint limits allow (Theorem 3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceLimit {
    /// f_max, N. Infinite when no joint resists the direction.
    pub f_max_n: f64,
    /// The joint whose limit f_max saturates (`None` when f_max is infinite).
    pub limiting_joint: Option<Joint>,
}

/// Theorem 3, eq. (19)–(22): with u = Jᵀ·n_f (eq. 20), f_max = min_i τ_i,max / |u_i| (eq. 19).
///
/// `j_2_5` holds the columns ∂p/∂q of joints 2..5 (mm/rad, mm/mm) in the frame of `direction`;
/// `tau_max` the limits of joints 2..5 (N·mm, N·mm, N·mm, N). `direction` is normalised here;
/// a zero direction, or one that no joint resists (u = 0), gives f_max = ∞.
pub fn max_force_along(j_2_5: &Mat3x4, direction: &Vec3, tau_max: &Vec4) -> ForceLimit {
    let norm = direction.norm();
    let mut best = ForceLimit {
        f_max_n: f64::INFINITY,
        limiting_joint: None,
    };
    if norm == 0.0 || !norm.is_finite() {
        return best;
    }
    let u = j_2_5.tr_mul(&(direction / norm));
    for k in 0..4 {
        let ui = u[k].abs();
        if ui > 0.0 {
            let f = tau_max[k] / ui;
            if f < best.f_max_n {
                best = ForceLimit {
                    f_max_n: f,
                    limiting_joint: Joint::from_statics_index(k),
                };
            }
        }
    }
    best
}

/// The left inverse L of Jᵀ (L·Jᵀ = I, 3×4) that eq. (47) reads a force with, f̂ = L·τ, each
/// of the four torque equations weighted by its joint-friction uncertainty (eq. 48's interval
/// half-widths `half_width`, N·mm for q2..q4 and N for q5; W = diag(1/w²), a zero width
/// weighted 1): L = (J·W·Jᵀ)⁻¹·J·W, the paper's (Jᵀ)⁺ when all widths are equal. The torques
/// are N·mm and the q5 force N, and the along-finger force is seen directly by q5 but only
/// through 24 mm levers by q3, q4: unweighted, the N·mm rows would decide it. A torque error
/// δτ reads as the force error L·δτ, so |f̂ − f| ≤ |L|·w for any friction inside the interval.
/// `None` at a singular posture (J·W·Jᵀ not invertible).
pub fn friction_left_inverse(j: &Mat3x4, half_width: &Vec4) -> Option<Mat3x4> {
    let weight = half_width.map(|w| if w > 0.0 { 1.0 / (w * w) } else { 1.0 });
    let jw = j * nalgebra::Matrix4::from_diagonal(&weight);
    let inv = (jw * j.transpose()).try_inverse()?;
    Some(inv * jw)
}

impl Finger {
    /// Theorem 3 for this finger at `q`: the largest force the fingertip can apply along
    /// `direction_base` (Σi0) within the effort limits of joints 2..5.
    pub fn max_force(&self, q: &FingerJoints, direction_base: &Vec3) -> ForceLimit {
        max_force_along(
            &joints_2_to_5(&self.jacobian(q)),
            direction_base,
            &self.tau_max(),
        )
    }

    /// Joint torques that hold links 2..5 against gravity at `q`: τ_g = −Σ_k J_c,kᵀ·m_k·g for
    /// joints 2..5 (N·mm for q2..q4, N for q5), `gravity_base` in m/s² in Σi0.
    ///
    /// The motors apply τ = Jᵀf + τ_g when the fingertip pushes with f (eq. 18), so a force
    /// estimator subtracts τ_g from the measured torques before eq. (47). The paper gives the
    /// masses of links 3..5; link 2 is included with the URDF's estimate (its centre of mass on
    /// the q2 axis contributes nothing there). For a revolute joint j with axis w_j through o_j,
    /// τ_g,j = −w_j · Σ_{k moved by j} (c_k − o_j) × m_k·g; for q5, τ_g,5 = −X5 · m5·g.
    pub fn gravity_torques(&self, q: &FingerJoints, gravity_base: &Vec3) -> Vec4 {
        let fr = self.link_frames(q);
        let [_, l2, l3, l4, l5] = &self.links;
        let c2 = fr.o2 + fr.r2 * l2.com_mm;
        let c3 = fr.o2 + fr.r3 * l3.com_mm;
        let c4 = fr.o4 + fr.r4 * l4.com_mm;
        let c5 = fr.p + fr.r5 * l5.com_mm;
        let w2 = gravity_base * l2.mass_kg;
        let w3 = gravity_base * l3.mass_kg;
        let w4 = gravity_base * l4.mass_kg;
        let w5 = gravity_base * l5.mass_kg;
        // Joint axes in Σi0: q2 about −Y of link 1 (= the base), q3 and q4 about −Z of link 2.
        let axis2 = -Vec3::y();
        let axis34 = -fr.r2.column(2).into_owned();
        let x5 = fr.r5.column(0).into_owned();
        // Moment of gravity about a point o of the links beyond it, N·mm.
        let m4 = (c4 - fr.o4).cross(&w4) + (c5 - fr.o4).cross(&w5);
        let m3 = (c3 - fr.o2).cross(&w3) + (c4 - fr.o2).cross(&w4) + (c5 - fr.o2).cross(&w5);
        let m2 = m3 + (c2 - fr.o2).cross(&w2);
        Vec4::new(
            -axis2.dot(&m2),
            -axis34.dot(&m3),
            -axis34.dot(&m4),
            -x5.dot(&w5),
        )
    }

    /// [`Finger::gravity_torques`] for a gravity vector given in the hand frame Σh, m/s².
    pub fn gravity_torques_hand(&self, q: &FingerJoints, gravity_hand: &Vec3) -> Vec4 {
        self.gravity_torques(q, &self.vector_to_base(gravity_hand))
    }
}
