//! Theorem 1: the contact-orientation constraint (2) solved for q3 + q4 and q2.

use std::f64::consts::PI;

use crate::joints::Joint;
use crate::math::Vec3;
use crate::model::{Finger, FingerKind};

/// Tolerance of the orientation tests (dimensionless: inner products of unit vectors).
pub(crate) const ORIENTATION_TOL: f64 = 1e-12;

/// Up to two closed intervals of q2 (rad) within the joint range of q2.
///
/// The admissible set of Theorem 1 is one interval per turn of q2, of width at most π; a joint
/// range narrower than 2π meets at most two of its copies.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Q2Intervals {
    len: usize,
    intervals: [(f64, f64); 2],
}

impl Q2Intervals {
    const EMPTY: Q2Intervals = Q2Intervals {
        len: 0,
        intervals: [(0.0, 0.0); 2],
    };

    fn push(&mut self, lo: f64, hi: f64) {
        if lo <= hi && self.len < 2 {
            self.intervals[self.len] = (lo, hi);
            self.len += 1;
        }
    }

    /// The intervals `(lower, upper)` in increasing order, rad.
    pub fn as_slice(&self) -> &[(f64, f64)] {
        &self.intervals[..self.len]
    }

    /// True when no q2 in the joint range satisfies Theorem 1.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// True when `q2` lies in one of the intervals (with tolerance `tol`, rad).
    pub fn contains(&self, q2: f64, tol: f64) -> bool {
        self.as_slice()
            .iter()
            .any(|&(lo, hi)| q2 >= lo - tol && q2 <= hi + tol)
    }
}

impl Finger {
    /// Q34(q2) of Theorem 1, eq. (3) with the correction of PAPER-NOTES item 2: the q3 + q4
    /// that puts the pad's long side X5 normal to `n_base` (X5ᵀn = 0) with Z5 facing it.
    ///
    /// φ34(q2) = atan2(n_y, n_x·cos q2 + n_z·sin q2);
    /// standard fingers: Q34 = π·sgn(φ34) − φ34; mirrored fingers: Q34 = −φ34.
    ///
    /// `n_base` is the unit inward contact normal (the pushing direction) in Σi0. The result
    /// satisfies |Q34| ≤ π/2 exactly when q2 meets the sign condition of eq. (10).
    #[inline]
    pub fn q34_for_normal(&self, n_base: &Vec3, q2: f64) -> f64 {
        let (s2, c2) = q2.sin_cos();
        let phi34 = n_base.y.atan2(n_base.x * c2 + n_base.z * s2);
        match self.kind {
            FingerKind::Standard => {
                if phi34 >= 0.0 {
                    PI - phi34
                } else {
                    -PI - phi34
                }
            }
            FingerKind::Mirrored => -phi34,
        }
    }

    /// True when q2 satisfies Theorem 1 for the unit normal `n_base` (Σi0) and tolerance θ̄:
    /// with w = n_x·cos q2 + n_z·sin q2, the sign condition (w ≤ 0 standard, w ≥ 0 mirrored;
    /// eq. 10) and w² + n_y² ≥ cos²θ̄ (eq. 7, 9). Then Q34(q2) gives Z5ᵀn = √(w² + n_y²).
    #[inline]
    pub fn q2_admissible(&self, n_base: &Vec3, theta_bar: f64, q2: f64) -> bool {
        let (s2, c2) = q2.sin_cos();
        let cos_t = theta_bar.cos();
        self.pad_orientation(n_base, s2, c2, cos_t * cos_t)
            .is_some()
    }

    /// Theorem 1 at one q2 given by its sine and cosine: `None` when q2 is not admissible
    /// (see [`Finger::q2_admissible`]), else (sin, cos) of q34 = Q34(q2), without any trig:
    /// with ρ = √(w² + n_y²), cos φ34 = w/ρ and sin φ34 = n_y/ρ, so Q34 = ±π − φ34 (standard)
    /// has (sin, cos) = (n_y/ρ, −w/ρ) and Q34 = −φ34 (mirrored) has (−n_y/ρ, w/ρ).
    #[inline]
    pub(crate) fn pad_orientation(
        &self,
        n: &Vec3,
        s2: f64,
        c2: f64,
        cos2_theta: f64,
    ) -> Option<(f64, f64)> {
        let w = n.x * c2 + n.z * s2;
        let side = match self.kind {
            FingerKind::Standard => w <= ORIENTATION_TOL,
            FingerKind::Mirrored => w >= -ORIENTATION_TOL,
        };
        let rho2 = w * w + n.y * n.y;
        if !side || rho2 < cos2_theta - ORIENTATION_TOL || rho2 == 0.0 {
            return None;
        }
        let rho = rho2.sqrt();
        Some(match self.kind {
            FingerKind::Standard => (n.y / rho, -w / rho),
            FingerKind::Mirrored => (-n.y / rho, w / rho),
        })
    }

    /// The q2 intervals of Theorem 1, eq. (4) (φ2 = atan2(n_x, n_z), PAPER-NOTES item 3),
    /// intersected with the joint range of q2.
    ///
    /// l2 = √((cos²θ̄ − n_y²)/(n_x² + n_z²)); standard fingers need sin(q2 + φ2) ≤ −l2,
    /// mirrored ones sin(q2 + φ2) ≥ l2 (eq. 10). When |n_y| ≥ cos θ̄, eq. (9) constrains
    /// nothing and only the sign condition remains (l2 = 0); when n is along ±Y every q2 works.
    pub fn q2_intervals(&self, n_base: &Vec3, theta_bar: f64) -> Q2Intervals {
        let range = self.limits.get(Joint::Q2);
        let mut out = Q2Intervals::EMPTY;
        let r2 = n_base.x * n_base.x + n_base.z * n_base.z;
        if r2 <= ORIENTATION_TOL * ORIENTATION_TOL {
            out.push(range.lower, range.upper);
            return out;
        }
        let cos_t = theta_bar.cos();
        let l2 = ((cos_t * cos_t - n_base.y * n_base.y) / r2).max(0.0).sqrt();
        if l2 > 1.0 {
            return out;
        }
        let phi2 = n_base.x.atan2(n_base.z);
        let asin_l2 = l2.asin();
        // The interval of x = q2 + φ2 within one turn.
        let (x_lo, x_hi) = match self.kind {
            FingerKind::Standard => (-PI + asin_l2, -asin_l2),
            FingerKind::Mirrored => (asin_l2, PI - asin_l2),
        };
        for k in -2..=2 {
            let shift = f64::from(k) * 2.0 * PI;
            let lo = (x_lo - phi2 + shift).max(range.lower);
            let hi = (x_hi - phi2 + shift).min(range.upper);
            out.push(lo, hi);
        }
        out
    }
}
