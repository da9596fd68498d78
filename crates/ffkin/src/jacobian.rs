//! The Jacobian ∂p/∂q of eq. (18), from differentiating eq. (1) by hand.

use crate::fk::PadPose;
use crate::joints::FingerJoints;
use crate::math::{Mat3x4, Mat3x5, Vec3};
use crate::model::Finger;

impl Finger {
    /// J = ∂p/∂q (3×5, columns q1..q5) of eq. (1) in Σi0: mm/mm for q1 and q5, mm/rad for
    /// q2..q4. The statics τ = Jᵀf of eq. (18) use the columns of joints 2..5
    /// ([`joints_2_to_5`]; PAPER-NOTES item 9). For a finger without a base joint the q1
    /// column is zero.
    ///
    /// With a, h as in eq. (15) (p_x = c2·a + s2·Z45, p_y = h + Z12, p_z = s2·a − c2·Z45 + q1):
    /// ∂a/∂q3 = h, ∂h/∂q3 = −a; ∂a/∂q4 = q̄5·c34 − Y45·s34, ∂h/∂q4 = −(q̄5·s34 + Y45·c34);
    /// ∂a/∂q5 = s34, ∂h/∂q5 = c34.
    #[inline]
    pub fn jacobian(&self, q: &FingerJoints) -> Mat3x5 {
        self.fk_and_jacobian(q).1
    }

    /// Forward kinematics and the Jacobian from one evaluation of the sines and cosines.
    pub fn fk_and_jacobian(&self, q: &FingerJoints) -> (PadPose, Mat3x5) {
        let k = &self.params;
        let t = self.trig(q);
        let pose = self.pose_from(&t, q);
        let da4 = t.q5_bar * t.c34 - k.y45 * t.s34;
        let dh4 = -(t.q5_bar * t.s34 + k.y45 * t.c34);
        let q1_col = if self.has_base_joint {
            Vec3::z()
        } else {
            Vec3::zeros()
        };
        let cols = [
            q1_col,
            Vec3::new(-(t.s2 * t.a - k.z45 * t.c2), 0.0, t.c2 * t.a + k.z45 * t.s2),
            Vec3::new(t.c2 * t.h, -t.a, t.s2 * t.h),
            Vec3::new(t.c2 * da4, dh4, t.s2 * da4),
            pose.x5,
        ];
        (pose, Mat3x5::from_columns(&cols))
    }
}

/// The columns of joints 2..5 of a full 3×5 Jacobian: the J of τ = Jᵀf (eq. 18).
#[inline]
pub fn joints_2_to_5(j: &Mat3x5) -> Mat3x4 {
    j.fixed_columns::<4>(1).into_owned()
}

/// The force lever of a finger, mm: the least singular value of its Jacobian over the
/// revolute joints 2..4 (`j` the columns of joints 2..5, [`joints_2_to_5`], in any frame;
/// τ = Jᵀf of eq. 18, N·mm of torque per N of force). The sensorless estimate (eq. 47) turns
/// a torque error δτ into a force error of up to |δτ| / lever; the lever vanishes where the
/// columns of q3 and q4 are parallel (pad, q3 and q4 axes in line, a straight finger), and
/// the estimate of the force across the finger with it.
pub fn force_lever_mm(j: &Mat3x4) -> f64 {
    let revolute = j.fixed_columns::<3>(0);
    let jtj = revolute.transpose() * revolute;
    jtj.symmetric_eigenvalues().min().max(0.0).sqrt()
}
