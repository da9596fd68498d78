//! What the sensorless estimate cannot know, and the robust margin (beyond the paper).
//!
//! The controller regulates its estimate f̂ of eq. (47) to the planned force, so the pad's
//! true force is f = f̂ − e, with e the estimate's error. The paper's margin d_min (eq. 36)
//! measures the planned force against each facet of its polyhedron; the part gets the margin
//! of the true force. The error set of one contact is a zonotope {Σ_k s_k·g_k : |s_k| ≤ 1}
//! (hand frame, N) whose generators g_k are
//!
//! * the hyperstatic joint friction of eq. (48): column k of the estimator's left inverse L
//!   ([`ffkin::friction_left_inverse`]) times the interval's half-width w_k, plus the effort
//!   noise n_k of that joint;
//! * where on the pad the force acts: a force f at a pad point δp off the point the estimate
//!   assumes loads joint k with an extra (ω_k × δp)·f (ω_k its axis), read as the force error
//!   L·δJ(δp)ᵀ·f. It is linear in δp, so ± ρ along the pad's X5 and Y5 are two generators,
//!   taken at the nominal force F·n along the contact normal. At a 5 mm force lever, 2 mm
//!   of bearing point at 20 N is 8 N of error; at a 20 mm lever it is 2 N.
//!
//! The robust distance of a force from facet l (unit normal a_l) is its distance less the
//! error's support h(a_l) = Σ_k |a_l·g_k|: the least distance of every true force the
//! estimate can stand for. Shrinking each facet's offset b_l by h(a_l) gives the robust
//! polyhedron, and the LP of eq. (34)–(36) on the robust polyhedra maximises the robust margin
//! instead of d_min, with no new variable or row.

use ffkin::{Finger, FingerJoints, Vec3, Vec4, friction_left_inverse, joints_2_to_5};

/// Most generators of one contact's error zonotope: four joints, two pad axes.
pub const MAX_GENERATORS: usize = 6;

/// The estimate's error set at one contact: the zonotope {Σ_k s_k·g_k : |s_k| ≤ 1}, hand
/// frame, N. [`ForceUncertainty::NONE`] is the paper's exact estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceUncertainty {
    len: usize,
    generators: [Vec3; MAX_GENERATORS],
}

impl Default for ForceUncertainty {
    fn default() -> Self {
        Self::NONE
    }
}

impl ForceUncertainty {
    /// No error: the paper's margin.
    pub const NONE: Self = Self {
        len: 0,
        generators: [Vec3::new(0.0, 0.0, 0.0); MAX_GENERATORS],
    };

    /// The zonotope of `generators` (at most [`MAX_GENERATORS`]; more are an error: `None`).
    pub fn from_generators(generators: &[Vec3]) -> Option<Self> {
        if generators.len() > MAX_GENERATORS
            || generators.iter().any(|g| !g.iter().all(|x| x.is_finite()))
        {
            return None;
        }
        let mut u = Self::NONE;
        u.generators[..generators.len()].copy_from_slice(generators);
        u.len = generators.len();
        Some(u)
    }

    /// The generators g_k, N.
    pub fn generators(&self) -> &[Vec3] {
        &self.generators[..self.len]
    }

    /// The support h(a) = max over the set of a·e = Σ_k |a·g_k|, N per unit of `a`: how far
    /// the error can push a force across a plane with normal `a`.
    pub fn support(&self, a: &Vec3) -> f64 {
        self.generators().iter().map(|g| a.dot(g).abs()).sum()
    }

    /// True for [`ForceUncertainty::NONE`] (or only zero generators).
    pub fn is_none(&self) -> bool {
        self.generators().iter().all(|g| *g == Vec3::zeros())
    }
}

/// What the controller's estimate is uncertain by, for the planner's robust margin. The
/// defaults are the shipped controller's (`config/ffd.toml`, `[controller]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimatorModel {
    /// Half-widths of eq. (48)'s joint-friction interval, (τ_f+ + τ_f−)/2 of q2..q4 (N·mm)
    /// and q5 (N).
    pub friction_half_width: Vec4,
    /// The effort measurement's noise bound per joint (N·mm, N): three standard deviations
    /// of the drives' current sensing, before the estimate's filter.
    pub effort_noise: Vec4,
    /// How far from the point the estimate assumes the pad's force may act, along each of
    /// the pad's face axes, mm (0: no bearing term).
    pub bearing_uncertainty_mm: f64,
    /// The force the bearing term is taken at, along the contact normal, N (the catalogue's
    /// planned forces are 10–30 N).
    pub bearing_force_n: f64,
}

impl Default for EstimatorModel {
    fn default() -> Self {
        Self {
            friction_half_width: Vec4::new(5.0, 10.0, 5.0, 0.2),
            effort_noise: Vec4::new(0.6, 0.6, 0.6, 0.03),
            bearing_uncertainty_mm: 2.0,
            bearing_force_n: 20.0,
        }
    }
}

/// Why an estimator model was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum EstimatorModelError {
    /// A width, a noise, the bearing uncertainty or its force is negative or not finite.
    #[error("the estimator model's {0} must be finite and not negative")]
    Negative(&'static str),
}

impl EstimatorModel {
    /// The model with every field checked.
    pub fn validated(self) -> Result<Self, EstimatorModelError> {
        let ok = |x: f64| x.is_finite() && x >= 0.0;
        if !self.friction_half_width.iter().all(|x| ok(*x)) {
            return Err(EstimatorModelError::Negative("friction_half_width"));
        }
        if !self.effort_noise.iter().all(|x| ok(*x)) {
            return Err(EstimatorModelError::Negative("effort_noise"));
        }
        if !ok(self.bearing_uncertainty_mm) {
            return Err(EstimatorModelError::Negative("bearing_uncertainty_mm"));
        }
        if !ok(self.bearing_force_n) {
            return Err(EstimatorModelError::Negative("bearing_force_n"));
        }
        Ok(self)
    }

    /// The error zonotope of finger `finger`'s estimate at joints `q`, its contact's inward
    /// normal `normal_hand` (hand frame). `None` at a singular posture (no left inverse): no
    /// force there can be estimated.
    pub fn uncertainty(
        &self,
        finger: &Finger,
        q: &FingerJoints,
        normal_hand: &Vec3,
    ) -> Option<ForceUncertainty> {
        let rot = finger.base_rotation();
        let pad = finger.pad_jacobians(q);
        let (_, j0) = pad.point_and_jacobian(&Vec3::zeros());
        let j = rot * joints_2_to_5(&j0);
        let l = friction_left_inverse(&j, &self.friction_half_width)?;
        let mut generators = [Vec3::zeros(); MAX_GENERATORS];
        let width = self.friction_half_width + self.effort_noise;
        for k in 0..4 {
            generators[k] = l.column(k) * width[k];
        }
        let f_nom =
            normal_hand.try_normalize(1e-12).unwrap_or_else(Vec3::zeros) * self.bearing_force_n;
        let rho = self.bearing_uncertainty_mm;
        for (a, axis) in [Vec3::x(), Vec3::y()].iter().enumerate() {
            // δJ of a bearing point ρ along the face axis: exact, the Jacobian is affine in
            // the point (columns ω_k × (c − o_k)).
            let (_, ja) = pad.point_and_jacobian(&(axis * rho));
            let dj = rot * joints_2_to_5(&(ja - j0));
            generators[4 + a] = l * dj.tr_mul(&f_nom);
        }
        ForceUncertainty::from_generators(&generators)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ffkin::HandModel;
    use proptest::prelude::*;

    /// The support against the brute force over the zonotope's 2^k vertices.
    #[test]
    fn the_support_is_the_most_over_the_vertices() {
        let g = [
            Vec3::new(1.0, -2.0, 0.5),
            Vec3::new(0.3, 0.1, -1.0),
            Vec3::new(-0.7, 0.4, 0.2),
        ];
        let u = ForceUncertainty::from_generators(&g).unwrap();
        for a in [
            Vec3::x(),
            Vec3::new(0.6, -0.8, 0.0),
            Vec3::new(-0.2, 0.3, 0.93),
        ] {
            let brute = (0..8u32)
                .map(|m| {
                    let e: Vec3 = (0..3)
                        .map(|k| if m & (1 << k) != 0 { g[k] } else { -g[k] })
                        .sum();
                    a.dot(&e)
                })
                .fold(f64::NEG_INFINITY, f64::max);
            assert!((u.support(&a) - brute).abs() < 1e-12);
        }
        assert_eq!(ForceUncertainty::NONE.support(&Vec3::x()), 0.0);
        assert!(ForceUncertainty::from_generators(&[Vec3::x(); 7]).is_none());
    }

    #[test]
    fn a_bad_model_is_refused_with_its_field() {
        let bad = EstimatorModel {
            bearing_uncertainty_mm: -1.0,
            ..EstimatorModel::default()
        };
        assert_eq!(
            bad.validated(),
            Err(EstimatorModelError::Negative("bearing_uncertainty_mm"))
        );
        assert!(EstimatorModel::default().validated().is_ok());
    }

    proptest! {
        /// Independent of the generators: the estimate of eq. (47) worked out from the torques
        /// a force at a pad point δp and a friction τ_f inside the interval produce (the
        /// Jacobian at δp, the estimator's own left inverse at the pad origin), and its error
        /// against the true force inside the zonotope along every direction.
        #[test]
        fn every_error_the_estimate_can_make_is_inside_the_zonotope(
            finger in 0usize..4,
            s in proptest::array::uniform4(0.15f64..0.85),
            dp in proptest::array::uniform2(-1.0f64..1.0),
            tau_f in proptest::array::uniform4(-1.0f64..1.0),
            dir in proptest::array::uniform3(-1.0f64..1.0),
        ) {
            let hand = HandModel::default_hand();
            let f = hand.finger(finger);
            let mut q = f.middle_joints().to_array();
            for k in 1..5 {
                let l = f.limits.get(ffkin::Joint::ALL[k]);
                q[k] = l.lower + (l.upper - l.lower) * s[k - 1];
            }
            let q = FingerJoints::from_array(q);
            let model = EstimatorModel::default();
            // The pad's normal Z5 as the contact's (Theorem 1 at zero tilt).
            let rot = f.base_rotation();
            let normal = rot * f.fk(&q).z5;
            let Some(u) = model.uncertainty(f, &q, &normal) else { return Ok(()); };
            let force = normal.normalize() * model.bearing_force_n;
            let point = Vec3::new(dp[0], dp[1], 0.0) * model.bearing_uncertainty_mm;
            let (_, jp) = f.pad_point_and_jacobian(&q, &point);
            let jp = rot * joints_2_to_5(&jp);
            let w = model.friction_half_width + model.effort_noise;
            let tau = jp.tr_mul(&force) + Vec4::from(tau_f).component_mul(&w);
            let (_, j0) = f.pad_point_and_jacobian(&q, &Vec3::zeros());
            let j0 = rot * joints_2_to_5(&j0);
            let l = friction_left_inverse(&j0, &model.friction_half_width).unwrap();
            let error = l * tau - force;
            let a = Vec3::from(dir);
            prop_assume!(a.norm() > 1e-3);
            let a = a.normalize();
            prop_assert!(a.dot(&error) <= u.support(&a) + 1e-9 * (1.0 + error.norm()),
                "a·e {} > h(a) {}", a.dot(&error), u.support(&a));
        }
    }
}
