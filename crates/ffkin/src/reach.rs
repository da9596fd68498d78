//! Reachable areas of a fingertip (Fig. 9, eq. 29–30): the contact positions in the hand's
//! (X, Z) plane, at a given height Y_h, that a finger reaches with a given contact normal and
//! Theorem 1 satisfied, as a union of convex polygons.

use crate::joints::Joint;
use crate::math::{Vec2, Vec3};
use crate::model::Finger;

/// A convex polygon in the hand's (X, Z) plane, vertices counter-clockwise (mm).
#[derive(Clone, Debug, PartialEq)]
pub struct ConvexPolygon {
    /// Vertices (X_h, Z_h), counter-clockwise.
    pub vertices: Vec<Vec2>,
}

impl ConvexPolygon {
    /// The convex hull of `points` (Andrew's monotone chain); `None` when degenerate.
    pub fn hull(points: &[Vec2]) -> Option<Self> {
        let mut p: Vec<Vec2> = points.to_vec();
        p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
        p.dedup_by(|a, b| (*a - *b).norm() < 1e-12);
        if p.len() < 3 {
            return None;
        }
        let cross =
            |o: &Vec2, a: &Vec2, b: &Vec2| (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
        let mut hull: Vec<Vec2> = Vec::with_capacity(2 * p.len());
        for pass in 0..2 {
            let start = hull.len();
            let iter: Box<dyn Iterator<Item = &Vec2>> = if pass == 0 {
                Box::new(p.iter())
            } else {
                Box::new(p.iter().rev())
            };
            for q in iter {
                while hull.len() >= start + 2
                    && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], q) <= 0.0
                {
                    hull.pop();
                }
                hull.push(*q);
            }
            hull.pop();
        }
        (hull.len() >= 3).then_some(Self { vertices: hull })
    }

    /// The half-planes A·p ≤ b of eq. (29), one row per edge (unit normals).
    pub fn half_planes(&self) -> Vec<(Vec2, f64)> {
        let n = self.vertices.len();
        (0..n)
            .map(|i| {
                let (a, b) = (self.vertices[i], self.vertices[(i + 1) % n]);
                let e = b - a;
                let normal = Vec2::new(e.y, -e.x).normalize(); // outward for CCW
                (normal, normal.dot(&a))
            })
            .collect()
    }

    /// True when `p` lies inside or on the polygon (within `tol` mm).
    pub fn contains(&self, p: &Vec2, tol: f64) -> bool {
        self.half_planes().iter().all(|(a, b)| a.dot(p) <= b + tol)
    }

    /// The polygon moved by `offset` (eq. 30: fingers 0 and 1 by [0, q_i1]).
    pub fn translated(&self, offset: &Vec2) -> Self {
        Self {
            vertices: self.vertices.iter().map(|v| v + offset).collect(),
        }
    }

    /// Area, mm².
    pub fn area(&self) -> f64 {
        let n = self.vertices.len();
        0.5 * (0..n)
            .map(|i| {
                let (a, b) = (self.vertices[i], self.vertices[(i + 1) % n]);
                a.x * b.y - a.y * b.x
            })
            .sum::<f64>()
    }
}

/// Samples of q2 per degree, and of a(q3) within each exact interval of valid q3.
const Q2_STEP_RAD: f64 = std::f64::consts::PI / 180.0;
const A_SAMPLES: usize = 24;
/// A reachable segment: its interval of a (mm) and its end points in the hand's (X, Z) plane.
type Segment = (f64, f64, [Vec2; 2]);

/// Segments of neighbouring q2 samples whose a-intervals are this close are joined, mm.
const PAIR_SLACK_MM: f64 = 2.0;

impl Finger {
    /// The q3 (with q34 fixed) at which p_y = Z12 + h is reached with q5 within its limits:
    /// h = q̄5·c34 − Y45·s34 + h3(q3) with h3 = X34·c3 − Y34·s3 = R·cos(q3 + γ),
    /// γ = atan2(Y34, X34), so q̄5 ∈ [X45 + q5_min, X45 + q5_max] bounds cos(q3 + γ): up to
    /// two intervals per turn, intersected with `within` and merged, in increasing order.
    fn q3_intervals_for_height(
        &self,
        h: f64,
        s34: f64,
        c34: f64,
        within: (f64, f64),
    ) -> Vec<(f64, f64)> {
        use std::f64::consts::PI;
        let k = &self.params;
        let l5 = self.limits.get(Joint::Q5);
        let (b_lo, b_hi) = (k.x45 + l5.lower, k.x45 + l5.upper);
        let base = h + k.y45 * s34;
        let (h3_a, h3_b) = (base - c34 * b_hi, base - c34 * b_lo);
        let (h3_lo, h3_hi) = (h3_a.min(h3_b), h3_a.max(h3_b));
        let r = k.x34.hypot(k.y34);
        let (u_lo, u_hi) = (h3_lo / r, h3_hi / r);
        if u_lo > 1.0 || u_hi < -1.0 || within.0 > within.1 {
            return Vec::new();
        }
        let (t_min, t_max) = (u_hi.min(1.0).acos(), u_lo.max(-1.0).acos());
        let gamma = k.y34.atan2(k.x34);
        let mut out: Vec<(f64, f64)> = Vec::new();
        for turn in -2..=2 {
            let shift = f64::from(turn) * 2.0 * PI - gamma;
            for (lo, hi) in [(t_min, t_max), (-t_max, -t_min)] {
                let (lo, hi) = ((lo + shift).max(within.0), (hi + shift).min(within.1));
                if lo <= hi {
                    out.push((lo, hi));
                }
            }
        }
        out.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut merged: Vec<(f64, f64)> = Vec::new();
        for (lo, hi) in out {
            match merged.last_mut() {
                Some(last) if lo <= last.1 + 1e-12 => last.1 = last.1.max(hi),
                _ => merged.push((lo, hi)),
            }
        }
        merged
    }

    /// The reachable area of eq. (29) at q1 = 0 — shift it by [0, q_i1] (eq. 30,
    /// [`ConvexPolygon::translated`]) for fingers 0 and 1 — for the unit inward normal
    /// `n_hand` at height `y_hand`, both in the hand frame.
    ///
    /// For every admissible q2 (Theorem 1, sampled per degree) q34 = Q34(q2) is fixed and the
    /// fingertip lies on the line p_xz = a·(c2, s2) + Z45·(s2, −c2) (eq. 15); the joint limits
    /// of q3, q4, q5 and p_y = y allow one or two intervals of a (q3 sampled over its range).
    /// Each pair of neighbouring q2 samples spans the convex hull of their segments.
    pub fn reachable_area(&self, n_hand: &Vec3, y_hand: f64, theta_bar: f64) -> Vec<ConvexPolygon> {
        let n = self.vector_to_base(n_hand).normalize();
        let y_base = self.point_to_base(&Vec3::new(0.0, y_hand, 0.0)).y;
        let mut polygons = Vec::new();
        for &(lo, hi) in self.q2_intervals(&n, theta_bar).as_slice() {
            // Inset by a hair: where the sign condition of eq. (10) bounds the interval,
            // |q34| = π/2 exactly and the finger plane is edge-on (c34 = 0).
            let (lo, hi) = (lo + 1e-7, hi - 1e-7);
            if lo > hi {
                continue;
            }
            let steps = ((hi - lo) / Q2_STEP_RAD).ceil().max(2.0) as usize;
            let mut samples: Vec<(f64, Vec<Segment>)> = Vec::with_capacity(steps + 1);
            for s in 0..=steps {
                let q2 = lo + (hi - lo) * s as f64 / steps as f64;
                let segs = self.segments_at(&n, y_base, q2);
                // Where reach starts or ends between two samples, bisect for the boundary so
                // that thin bands are not lost between samples.
                if let Some((q_prev, prev)) = samples.last() {
                    if prev.is_empty() != segs.is_empty() {
                        let (mut a, mut b) = (*q_prev, q2);
                        for _ in 0..12 {
                            let mid = 0.5 * (a + b);
                            if self.segments_at(&n, y_base, mid).is_empty() == prev.is_empty() {
                                a = mid;
                            } else {
                                b = mid;
                            }
                        }
                        let edge = if prev.is_empty() { b } else { a };
                        samples.push((edge, self.segments_at(&n, y_base, edge)));
                    }
                }
                samples.push((q2, segs));
            }
            for pair in samples.windows(2) {
                // Neighbouring segments whose a-intervals overlap bound one piece.
                for (a_lo, a_hi, a) in &pair[0].1 {
                    for (b_lo, b_hi, b) in &pair[1].1 {
                        if a_lo.max(*b_lo) <= a_hi.min(*b_hi) + PAIR_SLACK_MM {
                            if let Some(p) = ConvexPolygon::hull(&[a[0], a[1], b[0], b[1]]) {
                                polygons.push(p);
                            }
                        }
                    }
                }
            }
        }
        polygons
    }

    /// The reachable segments of the fingertip line at one q2 (q34 = Q34(q2)), each with its
    /// interval of a, in the hand's (X, Z) plane.
    fn segments_at(&self, n: &Vec3, y_base: f64, q2: f64) -> Vec<Segment> {
        let k = &self.params;
        let h = y_base - k.z12;
        let l3 = self.limits.get(Joint::Q3);
        let l4 = self.limits.get(Joint::Q4);
        let q34 = self.q34_for_normal(n, q2);
        let (s2, c2) = q2.sin_cos();
        let (s34, c34) = q34.sin_cos();
        let mut segments = Vec::new();
        if c34.abs() <= 1e-12 || q34.abs() > self.limits.q34_abs_max {
            return segments;
        }
        let q3_lo = l3.lower.max(q34 - l4.upper);
        let q3_hi = l3.upper.min(q34 - l4.lower);
        for (lo3, hi3) in self.q3_intervals_for_height(h, s34, c34, (q3_lo, q3_hi)) {
            // a(q3) on an exact interval of valid q3: its range, sampled.
            let (mut mn, mut mx) = (f64::INFINITY, f64::NEG_INFINITY);
            for j in 0..=A_SAMPLES {
                let q3 = lo3 + (hi3 - lo3) * j as f64 / A_SAMPLES as f64;
                let (s3, c3) = q3.sin_cos();
                let q5_bar = (h + k.y45 * s34 - (k.x34 * c3 - k.y34 * s3)) / c34;
                let a = q5_bar * s34 + k.y45 * c34 + k.x34 * s3 + k.y34 * c3;
                mn = mn.min(a);
                mx = mx.max(a);
            }
            let end = |a: f64| {
                let base = Vec3::new(c2 * a + s2 * k.z45, y_base, s2 * a - c2 * k.z45);
                let hand = self.point_to_hand(&base);
                Vec2::new(hand.x, hand.z)
            };
            segments.push((mn, mx, [end(mn), end(mx)]));
        }
        segments
    }
}
