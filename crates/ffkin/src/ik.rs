//! Theorem 2: closed-form inverse kinematics for a contact point and normal with q1 fixed.

use std::fmt;

use crate::joints::{FingerJoints, Joint};
use crate::math::Vec3;
use crate::model::{Finger, LimitViolation};

/// Tolerance of the joint-limit checks on IK candidates (rad or mm): round-off only.
pub const IK_LIMIT_TOL: f64 = 1e-9;

/// Why no IK candidate exists. Ranked by how far the best candidate got, so the reason given
/// is the most specific one: reach in the (X, Z) plane, then orientation (Theorem 1), then
/// reach in the finger plane, then the joint limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum IkError {
    /// The contact normal is zero or not finite.
    BadNormal,
    /// The point or q1 is not finite.
    BadPoint,
    /// The point is too close to the q2 axis: D = √(p_x² + (p_z − q1)²) < |Z45| (eq. 16).
    OutOfReachAxis {
        /// D, mm.
        distance_mm: f64,
        /// |Z45|, mm.
        min_mm: f64,
    },
    /// Neither q2 root satisfies Theorem 1: the pad cannot face the normal within θ̄.
    Orientation,
    /// The point is out of reach in the plane of joints 3 and 4 for every q2 root: the q4
    /// equation Y34·cos q4 − X34·sin q4 = r·c34 − h·s34 − Y45 has no solution.
    OutOfReachPlane,
    /// Geometric solutions exist, but each violates a joint limit; `joint` is the one the
    /// first such candidate violates.
    JointLimit {
        /// The violated joint.
        joint: Joint,
        /// Its value in the candidate (mm or rad).
        value: f64,
    },
    /// Geometric solutions exist within the joint ranges, but with |q3 + q4| > π/2.
    Q34Limit {
        /// q3 + q4 of the candidate, rad.
        q34: f64,
    },
}

impl IkError {
    fn rank(&self) -> u8 {
        match self {
            IkError::BadNormal | IkError::BadPoint => 0,
            IkError::OutOfReachAxis { .. } => 1,
            IkError::Orientation => 2,
            IkError::OutOfReachPlane => 3,
            IkError::JointLimit { .. } | IkError::Q34Limit { .. } => 4,
        }
    }
}

impl fmt::Display for IkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IkError::BadNormal => write!(f, "the contact normal is zero or not finite"),
            IkError::BadPoint => write!(f, "the contact point or q1 is not finite"),
            IkError::OutOfReachAxis {
                distance_mm,
                min_mm,
            } => write!(
                f,
                "out of reach: the point is {distance_mm:.3} mm from the q2 axis, closer than \
                 |Z45| = {min_mm:.3} mm"
            ),
            IkError::Orientation => write!(
                f,
                "orientation impossible: at neither q2 root can the pad face the normal within \
                 theta-bar (Theorem 1)"
            ),
            IkError::OutOfReachPlane => write!(
                f,
                "out of reach: no q4 puts the pad on the point with q3 + q4 = Q34(q2)"
            ),
            IkError::JointLimit { joint, value } => {
                let unit = if joint.is_prismatic() { "mm" } else { "rad" };
                write!(
                    f,
                    "joint limit: every solution violates a joint limit ({joint} = {value:.6} {unit})"
                )
            }
            IkError::Q34Limit { q34 } => write!(
                f,
                "joint limit: every solution has |q3 + q4| = {:.6} rad > pi/2",
                q34.abs()
            ),
        }
    }
}

impl std::error::Error for IkError {}

/// The IK candidates of Theorem 2 that satisfy the joint limits and Theorem 1: at most four
/// (two q2 roots × two q4 roots), in a fixed order (q2 = ψ2 − α2, ψ2 + α2; within each,
/// q4 = −α4 − β, +α4 − β).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkSolutions {
    len: usize,
    q: [FingerJoints; 4],
}

impl IkSolutions {
    /// The candidates.
    pub fn as_slice(&self) -> &[FingerJoints] {
        &self.q[..self.len]
    }

    /// Number of candidates (1..=4 when returned by [`Finger::ik`]).
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when there is no candidate.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The candidate nearest `reference` in the range-normalised joint distance
    /// Σ_j ((q_j − ref_j)/range_j)² over q2..q5 (the first on ties).
    pub fn nearest(&self, finger: &Finger, reference: &FingerJoints) -> Option<FingerJoints> {
        let mut best: Option<(f64, FingerJoints)> = None;
        for q in self.as_slice() {
            let d = finger.normalised_distance(q, reference);
            if best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, *q));
            }
        }
        best.map(|(_, q)| q)
    }
}

impl Finger {
    /// Range-normalised squared distance between two configurations over q2..q5.
    pub fn normalised_distance(&self, a: &FingerJoints, b: &FingerJoints) -> f64 {
        [Joint::Q2, Joint::Q3, Joint::Q4, Joint::Q5]
            .iter()
            .map(|&j| {
                let r = self.limits.get(j).range().max(f64::MIN_POSITIVE);
                ((a.get(j) - b.get(j)) / r).powi(2)
            })
            .sum()
    }

    /// Theorem 2 with the corrections of PAPER-NOTES items 4–6: every joint solution that puts
    /// the 5th-frame origin on `p_base` with q1 fixed, the pad within θ̄ of the unit inward
    /// normal `n_base` (Theorem 1), and every joint within its limits. Both in Σi0, mm.
    ///
    /// * q2 = ψ2 ± arccos(Z45/D), D = √(p_x² + (p_z − q1)²), ψ2 = atan2(p_x, q1 − p_z) (eq. 11, 16);
    /// * q34 = Q34(q2) (Theorem 1), r = c2·p_x + s2·(p_z − q1), h = p_y − Z12;
    /// * Y34·cos q4 − X34·sin q4 = r·c34 − h·s34 − Y45 → q4 = −β ± arccos(k/R),
    ///   R = √(X34² + Y34²), β = atan2(X34, Y34) (eq. 12 without the division by c34);
    /// * q3 = q34 − q4 (eq. 13); q5 = r·s34 + h·c34 − X34·cos q4 − Y34·sin q4 − X45 (eq. 14).
    ///
    /// For a finger without a base joint `q1` is ignored (0). `n_base` need not be unit.
    pub fn ik(
        &self,
        q1: f64,
        p_base: &Vec3,
        n_base: &Vec3,
        theta_bar: f64,
    ) -> Result<IkSolutions, IkError> {
        let k = &self.params;
        let q1 = self.effective_q1(q1);
        let n_norm = n_base.norm();
        if !(n_norm.is_finite() && n_norm > 1e-12) {
            return Err(IkError::BadNormal);
        }
        if !(q1.is_finite() && p_base.iter().all(|v| v.is_finite())) {
            return Err(IkError::BadPoint);
        }
        let n = n_base / n_norm;
        let mut out = IkSolutions {
            len: 0,
            q: [FingerJoints::default(); 4],
        };
        let mut worst = IkError::OutOfReachAxis {
            distance_mm: 0.0,
            min_mm: k.z45.abs(),
        };
        let mut note = |e: IkError| {
            if e.rank() > worst.rank() {
                worst = e;
            }
        };

        let (px, pz) = (p_base.x, p_base.z - q1);
        let (roots2, n2) = self.q2_roots(px, pz)?;
        let h = p_base.y - k.z12;
        let target = PlaneTarget { q1, px, pz, h };
        let cos_t = theta_bar.cos();
        let cos2_theta = cos_t * cos_t;
        for &(s2, c2) in &roots2[..n2] {
            let Some((s34, c34)) = self.pad_orientation(&n, s2, c2, cos2_theta) else {
                note(IkError::Orientation);
                continue;
            };
            let q34 = s34.atan2(c34);
            let Some((cands, n4)) = self.plane_solutions(&target, (s2, c2), (q34, s34, c34)) else {
                note(IkError::OutOfReachPlane);
                continue;
            };
            for q in &cands[..n4] {
                match self.first_limit_violation(q, IK_LIMIT_TOL) {
                    None => {
                        out.q[out.len] = *q;
                        out.len += 1;
                    }
                    Some(LimitViolation::Joint(joint)) => note(IkError::JointLimit {
                        joint,
                        value: q.get(joint),
                    }),
                    Some(LimitViolation::Q34) => note(IkError::Q34Limit { q34 }),
                }
            }
        }
        if out.len == 0 { Err(worst) } else { Ok(out) }
    }

    /// The position IK `q_d = g(p_d)` of the force controller (eq. 50): q1 fixed, q3 + q4 held
    /// at `q34` (Q34(q2⁰) from the initial contact), q2, q4, q5 solved as in Theorem 2 for
    /// the point alone; of the candidates within the limits, the one nearest `reference`.
    pub fn ik_fixed_q34(
        &self,
        q1: f64,
        p_base: &Vec3,
        q34: f64,
        reference: &FingerJoints,
    ) -> Result<FingerJoints, IkError> {
        let k = &self.params;
        let q1 = self.effective_q1(q1);
        if !(q1.is_finite() && q34.is_finite() && p_base.iter().all(|v| v.is_finite())) {
            return Err(IkError::BadPoint);
        }
        let (px, pz) = (p_base.x, p_base.z - q1);
        let (roots2, n2) = self.q2_roots(px, pz)?;
        let h = p_base.y - k.z12;
        let target = PlaneTarget { q1, px, pz, h };
        let (s34, c34) = q34.sin_cos();
        let mut best: Option<(f64, FingerJoints)> = None;
        let mut worst = IkError::OutOfReachPlane;
        for &(s2, c2) in &roots2[..n2] {
            let Some((cands, n4)) = self.plane_solutions(&target, (s2, c2), (q34, s34, c34)) else {
                continue;
            };
            for q in &cands[..n4] {
                match self.first_limit_violation(q, IK_LIMIT_TOL) {
                    None => {
                        let dist = self.normalised_distance(q, reference);
                        if best.is_none_or(|(bd, _)| dist < bd) {
                            best = Some((dist, *q));
                        }
                    }
                    Some(LimitViolation::Joint(joint)) => {
                        worst = IkError::JointLimit {
                            joint,
                            value: q.get(joint),
                        }
                    }
                    Some(LimitViolation::Q34) => worst = IkError::Q34Limit { q34 },
                }
            }
        }
        best.map(|(_, q)| q).ok_or(worst)
    }

    /// The roots of eq. (16), q2 = ψ2 ∓ α2 with cos ψ2 = −p_z/D, sin ψ2 = p_x/D,
    /// cos α2 = Z45/D (p_z relative to q1): their (sin q2, cos q2) by the angle-sum formulas,
    /// one root when they coincide. Out of reach when D < |Z45|.
    fn q2_roots(&self, px: f64, pz: f64) -> Result<([(f64, f64); 2], usize), IkError> {
        let z45 = self.params.z45;
        let d = (px * px + pz * pz).sqrt();
        if d < z45.abs() || d == 0.0 {
            return Err(IkError::OutOfReachAxis {
                distance_mm: d,
                min_mm: z45.abs(),
            });
        }
        let (cos_psi, sin_psi) = (-pz / d, px / d);
        let cos_a2 = (z45 / d).clamp(-1.0, 1.0);
        let sin_a2 = (1.0 - cos_a2 * cos_a2).max(0.0).sqrt();
        let root = |sign: f64| {
            let sa = sign * sin_a2;
            (
                sin_psi * cos_a2 + cos_psi * sa,
                cos_psi * cos_a2 - sin_psi * sa,
            )
        };
        Ok(([root(-1.0), root(1.0)], if sin_a2 == 0.0 { 1 } else { 2 }))
    }

    /// Eq. (12)–(14) without the division by c34 (PAPER-NOTES 5) for one q2 and q34: with
    /// r = c2·p_x + s2·(p_z − q1) and h = p_y − Z12, Y34·cos q4 − X34·sin q4 = r·c34 − h·s34 − Y45
    /// = R·cos(q4 + β), β = atan2(X34, Y34), so q4 = ∓α4 − β; q3 = q34 − q4;
    /// q5 = r·s34 + h·c34 − X34·cos q4 − Y34·sin q4 − X45. `None` when no q4 exists.
    fn plane_solutions(
        &self,
        &PlaneTarget { q1, px, pz, h }: &PlaneTarget,
        (s2, c2): (f64, f64),
        (q34, s34, c34): (f64, f64, f64),
    ) -> Option<([FingerJoints; 2], usize)> {
        let k = &self.params;
        let radius34 = (k.x34 * k.x34 + k.y34 * k.y34).sqrt();
        let (cos_beta, sin_beta) = (k.y34 / radius34, k.x34 / radius34);
        let r = c2 * px + s2 * pz;
        let cos_a4 = (r * c34 - h * s34 - k.y45) / radius34;
        if cos_a4.abs() > 1.0 + 1e-12 {
            return None;
        }
        let cos_a4 = cos_a4.clamp(-1.0, 1.0);
        let sin_a4 = (1.0 - cos_a4 * cos_a4).max(0.0).sqrt();
        let q2 = s2.atan2(c2);
        let solution = |sign: f64| {
            let sa = sign * sin_a4;
            let c4 = cos_a4 * cos_beta + sa * sin_beta;
            let s4 = sa * cos_beta - cos_a4 * sin_beta;
            let q4 = s4.atan2(c4);
            FingerJoints {
                q1,
                q2,
                q3: q34 - q4,
                q4,
                q5: r * s34 + h * c34 - k.x34 * c4 - k.y34 * s4 - k.x45,
            }
        };
        Some((
            [solution(-1.0), solution(1.0)],
            if sin_a4 == 0.0 { 1 } else { 2 },
        ))
    }

    /// The IK candidate nearest `reference` (see [`IkSolutions::nearest`]); pass
    /// [`Finger::middle_joints`] when there is no current posture.
    pub fn ik_nearest(
        &self,
        q1: f64,
        p_base: &Vec3,
        n_base: &Vec3,
        theta_bar: f64,
        reference: &FingerJoints,
    ) -> Result<FingerJoints, IkError> {
        let sols = self.ik(q1, p_base, n_base, theta_bar)?;
        Ok(sols
            .nearest(self, reference)
            .expect("ik returns at least one candidate"))
    }
}
/// The fingertip target as the planar solution of eq. (12)–(14) sees it, mm: q1, the point
/// (p_x, p_z − q1) in the plane of q2 and h = p_y − Z12 across it.
#[derive(Clone, Copy)]
struct PlaneTarget {
    q1: f64,
    px: f64,
    pz: f64,
    h: f64,
}
