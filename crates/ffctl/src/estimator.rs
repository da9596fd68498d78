//! Sensorless force estimation with the hyperstatic joint friction (eq. 46–48).

use ffkin::{Finger, friction_left_inverse, joints_2_to_5};
use ffkin::{FingerJoints, Mat3, Mat3x4, Vec3, Vec4};

/// What eq. (47) says about one fingertip force.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ForceEstimate {
    /// The mean estimate, hand frame, N: L·(τ − τ_g + τ̄_f), τ̄_f the middle of the friction
    /// interval and L the left inverse of Jᵀ weighted by the friction interval's widths (the
    /// paper's (Jᵀ)⁺ when all widths are equal).
    pub mean: Vec3,
    /// Lower corner of the axis-aligned box around the friction zonotope, N.
    pub lower: Vec3,
    /// Upper corner, N.
    pub upper: Vec3,
    /// ‖(τ − τ_g + τ̄_f) − Jᵀ·mean‖: four torques against three force components; large for
    /// a bad contact or a wrong model.
    pub residual: f64,
}

/// Eq. (46)–(48) for one finger at joints `q`: `tau_measured` are the efforts of joints 2..5,
/// `gravity_hand` in m/s²; friction τ_f ∈ [−`friction_neg`, `friction_pos`] per joint.
///
/// Jᵀ (4×3) has full column rank away from singular postures, so (Jᵀ)⁺ = (J·Jᵀ)⁻¹·J. The set
/// of forces is the zonotope mean + (Jᵀ)⁺·δ, |δ_j| ≤ w_j = (τ_fp + τ_fm)/2; its axis-aligned
/// bounds are mean ± Σ_j |(Jᵀ)⁺_kj|·w_j. At a singular posture the estimate is not finite.
pub fn estimate_force(
    finger: &Finger,
    q: &FingerJoints,
    tau_measured: &Vec4,
    gravity_hand: &Vec3,
    friction_pos: &Vec4,
    friction_neg: &Vec4,
) -> ForceEstimate {
    let rot: Mat3 = finger.base_rotation();
    let j: Mat3x4 = rot * joints_2_to_5(&finger.jacobian(q));
    let tau_g = finger.gravity_torques_hand(q, gravity_hand);
    estimate_from_jacobian(&j, &(tau_measured - tau_g), friction_pos, friction_neg)
}

/// [`estimate_force`] from the Jacobian of joints 2..5 in the hand frame and the measured
/// torques with the gravity torques already subtracted (the tick computes both once).
pub fn estimate_from_jacobian(
    j: &Mat3x4,
    tau_contact: &Vec4,
    friction_pos: &Vec4,
    friction_neg: &Vec4,
) -> ForceEstimate {
    let tau = tau_contact + (friction_pos - friction_neg) * 0.5;
    let half_width = (friction_pos + friction_neg) * 0.5;
    // Any left inverse keeps the bounds valid (|f̂ − f| ≤ |L|·w); the weighted one reads each
    // force component from the joints that see it best (`ffkin::friction_left_inverse`).
    let Some(pinv) = friction_left_inverse(j, &half_width) else {
        let nan = Vec3::repeat(f64::NAN);
        return ForceEstimate {
            mean: nan,
            lower: nan,
            upper: nan,
            residual: f64::NAN,
        };
    };
    let mean = pinv * tau;
    let spread = pinv.abs() * half_width;
    ForceEstimate {
        mean,
        lower: mean - spread,
        upper: mean + spread,
        residual: (tau - j.transpose() * mean).norm(),
    }
}
