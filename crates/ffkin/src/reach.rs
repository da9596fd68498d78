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

/// Samples of q2 per degree and of q3 over its range: the resolution of the area.
const Q2_STEP_RAD: f64 = std::f64::consts::PI / 180.0;
const Q3_SAMPLES: usize = 360;

impl Finger {
    /// The reachable area of eq. (29) at q1 = 0 — shift it by [0, q_i1] (eq. 30,
    /// [`ConvexPolygon::translated`]) for fingers 0 and 1 — for the unit inward normal
    /// `n_hand` at height `y_hand`, both in the hand frame.
    ///
    /// For every admissible q2 (Theorem 1, sampled per degree) q34 = Q34(q2) is fixed and the
    /// fingertip lies on the line p_xz = a·(c2, s2) + Z45·(s2, −c2) (eq. 15); the joint limits
    /// of q3, q4, q5 and p_y = y allow one or two intervals of a (q3 sampled over its range).
    /// Each pair of neighbouring q2 samples spans the convex hull of their segments.
    pub fn reachable_area(&self, n_hand: &Vec3, y_hand: f64, theta_bar: f64) -> Vec<ConvexPolygon> {
        let k = &self.params;
        let n = self.vector_to_base(n_hand).normalize();
        let y_base = self.point_to_base(&Vec3::new(0.0, y_hand, 0.0)).y;
        let h = y_base - k.z12;
        let l3 = self.limits.get(Joint::Q3);
        let l4 = self.limits.get(Joint::Q4);
        let l5 = self.limits.get(Joint::Q5);
        let mut polygons = Vec::new();
        for &(lo, hi) in self.q2_intervals(&n, theta_bar).as_slice() {
            let steps = ((hi - lo) / Q2_STEP_RAD).ceil().max(1.0) as usize;
            let mut previous: Vec<[Vec2; 2]> = Vec::new();
            for s in 0..=steps {
                let q2 = lo + (hi - lo) * s as f64 / steps as f64;
                let q34 = self.q34_for_normal(&n, q2);
                let (s2, c2) = q2.sin_cos();
                let (s34, c34) = q34.sin_cos();
                let mut segments: Vec<[Vec2; 2]> = Vec::new();
                if c34.abs() > 1e-6 && q34.abs() <= self.limits.q34_abs_max {
                    let q3_lo = l3.lower.max(q34 - l4.upper);
                    let q3_hi = l3.upper.min(q34 - l4.lower);
                    let mut run: Option<(f64, f64)> = None;
                    for j in 0..=Q3_SAMPLES {
                        let q3 = q3_lo + (q3_hi - q3_lo) * j as f64 / Q3_SAMPLES as f64;
                        let (s3, c3) = q3.sin_cos();
                        let q5_bar = (h + k.y45 * s34 - (k.x34 * c3 - k.y34 * s3)) / c34;
                        let valid = q3_hi >= q3_lo && l5.contains(q5_bar - k.x45, 0.0);
                        if valid {
                            let a = q5_bar * s34 + k.y45 * c34 + k.x34 * s3 + k.y34 * c3;
                            run = Some(run.map_or((a, a), |(mn, mx)| (mn.min(a), mx.max(a))));
                        }
                        if !valid || j == Q3_SAMPLES {
                            if let Some((mn, mx)) = run.take() {
                                let end = |a: f64| {
                                    let base =
                                        Vec3::new(c2 * a + s2 * k.z45, y_base, s2 * a - c2 * k.z45);
                                    let hand = self.point_to_hand(&base);
                                    Vec2::new(hand.x, hand.z)
                                };
                                segments.push([end(mn), end(mx)]);
                            }
                        }
                    }
                }
                for (a, b) in previous.iter().zip(&segments) {
                    if let Some(p) = ConvexPolygon::hull(&[a[0], a[1], b[0], b[1]]) {
                        polygons.push(p);
                    }
                }
                previous = segments;
            }
        }
        polygons
    }
}
