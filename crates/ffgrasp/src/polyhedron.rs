//! The constraint polyhedron of one contact: the friction cone capped by the joint limits
//! (§3.2, Fig. 11–12), as the exact convex hull of {0} ∪ {f_max,k·v_k} (PAPER-NOTES item 11).

use ffkin::{Joint, Mat3x4, Vec3, Vec4, max_force_along};

use crate::cone::{FrictionCone, MAX_EDGES};

/// Largest number of facets: K side facets and at most K − 2 cap facets.
pub const MAX_FACETS: usize = 2 * MAX_EDGES - 2;

/// What bounds the force along each cone edge.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EdgeLimit {
    /// Theorem 3 along each edge: the columns ∂p/∂q of joints 2..5 in the frame of the cone
    /// (mm/rad, mm/mm) and the limits of joints 2..5 (N·mm, N·mm, N·mm, N).
    Joints {
        /// J of τ = Jᵀf (eq. 18), joints 2..5.
        jacobian: Mat3x4,
        /// τ_max of joints 2..5.
        tau_max: Vec4,
    },
    /// The same cap on every edge, N.
    Cap(f64),
}

/// What a facet stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FacetKind {
    /// A side of the friction cone, through the origin and edges `edge` and `edge + 1 (mod K)`.
    Friction {
        /// The first of its two edges.
        edge: u8,
    },
    /// A cap through three or more edge apexes f_max,k·v_k: a joint (or given) force limit.
    Limit,
}

/// Why a polyhedron cannot be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PolyhedronError {
    /// The Jacobian or the limits are not finite, or a limit is not positive.
    #[error("the edge limit is not finite and positive")]
    BadLimit,
}

/// `A_f·f ≤ b_f` (eq. 28) with unit rows, so that b_l − a_l·f is the distance of f from
/// facet l (eq. 34). Fixed capacity; the vertices are 0 and the apexes f_max,k·v_k.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConstraintPolyhedron {
    len: usize,
    a: [Vec3; MAX_FACETS],
    b: [f64; MAX_FACETS],
    kind: [FacetKind; MAX_FACETS],
    /// Bit k set when apex k lies on the facet (the origin lies on every side facet).
    apexes_on: [u64; MAX_FACETS],
    edges: usize,
    apex: [Vec3; MAX_EDGES],
    f_max: [f64; MAX_EDGES],
    limiting: [Option<Joint>; MAX_EDGES],
}

/// Relative tolerance of the facet search (points within this fraction of the polyhedron's
/// size of a plane count as on it): coplanar apexes (equal caps) give one merged facet.
const PLANE_TOL: f64 = 1e-9;

impl ConstraintPolyhedron {
    /// Builds the polyhedron of `cone` with the force along edge k limited by `limit`
    /// (Theorem 3 along v_k), an edge force that no joint resists capped at
    /// `max_edge_force_n` (joint 1's ball screw and the structure carry it).
    pub fn new(
        cone: &FrictionCone,
        limit: &EdgeLimit,
        max_edge_force_n: f64,
    ) -> Result<Self, PolyhedronError> {
        let k_edges = cone.edges();
        let mut f_max = [0.0; MAX_EDGES];
        let mut limiting = [None; MAX_EDGES];
        for (k, v) in cone.directions().iter().enumerate() {
            let (f, joint) = match limit {
                EdgeLimit::Joints { jacobian, tau_max } => {
                    if !(jacobian.iter().all(|x| x.is_finite())
                        && tau_max.iter().all(|t| t.is_finite() && *t > 0.0))
                    {
                        return Err(PolyhedronError::BadLimit);
                    }
                    let l = max_force_along(jacobian, v, tau_max);
                    (l.f_max_n, l.limiting_joint)
                }
                EdgeLimit::Cap(c) => {
                    if !(c.is_finite() && *c > 0.0) {
                        return Err(PolyhedronError::BadLimit);
                    }
                    (*c, None)
                }
            };
            if f > max_edge_force_n || !f.is_finite() {
                f_max[k] = max_edge_force_n;
                limiting[k] = None;
            } else {
                f_max[k] = f;
                limiting[k] = joint;
            }
        }
        let mut apex = [Vec3::zeros(); MAX_EDGES];
        for k in 0..k_edges {
            apex[k] = cone.directions()[k] * f_max[k];
        }
        let mut p = Self {
            len: 0,
            a: [Vec3::zeros(); MAX_FACETS],
            b: [0.0; MAX_FACETS],
            kind: [FacetKind::Limit; MAX_FACETS],
            apexes_on: [0; MAX_FACETS],
            edges: k_edges,
            apex,
            f_max,
            limiting,
        };
        // Side facets: the plane through 0, v_k, v_{k+1}, its normal pointing away from n.
        for k in 0..k_edges {
            let (vk, vn) = (cone.directions()[k], cone.directions()[(k + 1) % k_edges]);
            let mut a = vk.cross(&vn).normalize();
            if a.dot(&cone.normal) > 0.0 {
                a = -a;
            }
            let mask = (1u64 << k) | (1u64 << ((k + 1) % k_edges));
            p.push(a, 0.0, FacetKind::Friction { edge: k as u8 }, mask);
        }
        // Cap facets: planes through three apexes with every apex and the origin inside
        // (the origin strictly: a plane through it is a side). Coplanar triples merge.
        let scale = f_max[..k_edges].iter().fold(0.0f64, |m, f| m.max(*f));
        let tol = PLANE_TOL * scale;
        for i in 0..k_edges {
            for j in i + 1..k_edges {
                for l in j + 1..k_edges {
                    let normal = (apex[j] - apex[i]).cross(&(apex[l] - apex[i]));
                    let len = normal.norm();
                    if len <= PLANE_TOL * scale * scale {
                        continue; // collinear apexes
                    }
                    let mut a = normal / len;
                    let mut b = a.dot(&apex[i]);
                    if b < 0.0 {
                        a = -a;
                        b = -b;
                    }
                    if b <= tol {
                        continue;
                    }
                    let mut mask = 0u64;
                    let mut supporting = true;
                    for (m, q) in apex[..k_edges].iter().enumerate() {
                        let d = a.dot(q) - b;
                        if d > tol {
                            supporting = false;
                            break;
                        }
                        if d >= -tol {
                            mask |= 1 << m;
                        }
                    }
                    if supporting && !p.merge_cap(&a, b, mask, tol) {
                        p.push(a, b, FacetKind::Limit, mask);
                    }
                }
            }
        }
        Ok(p)
    }

    fn push(&mut self, a: Vec3, b: f64, kind: FacetKind, mask: u64) {
        debug_assert!(
            self.len < MAX_FACETS,
            "a K-edge hull has at most 2K − 2 facets"
        );
        if self.len < MAX_FACETS {
            self.a[self.len] = a;
            self.b[self.len] = b;
            self.kind[self.len] = kind;
            self.apexes_on[self.len] = mask;
            self.len += 1;
        }
    }

    /// Merges a cap plane into an equal one found before; true when it did.
    fn merge_cap(&mut self, a: &Vec3, b: f64, mask: u64, tol: f64) -> bool {
        for l in 0..self.len {
            if self.kind[l] == FacetKind::Limit
                && (self.a[l] - a).norm() <= PLANE_TOL * 1e3
                && (self.b[l] - b).abs() <= tol * 1e3
            {
                self.apexes_on[l] |= mask;
                return true;
            }
        }
        false
    }

    /// The robust polyhedron of `uncertainty` (`crate::uncertainty`): every facet moved in by
    /// the error's support along its normal, b_l − h(a_l), so that b_l − a_l·f is the least
    /// distance of every true force the estimate f can stand for. The apexes stay the
    /// paper's.
    pub fn shrunk(&self, uncertainty: &crate::uncertainty::ForceUncertainty) -> Self {
        let mut p = *self;
        for l in 0..p.len {
            p.b[l] -= uncertainty.support(&p.a[l]);
        }
        p
    }

    /// Number of facets (rows of A_f).
    #[inline]
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when there is no facet (never, for a built polyhedron).
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Unit row a_l of A_f.
    #[inline]
    pub fn a(&self, l: usize) -> &Vec3 {
        &self.a[l]
    }

    /// Entry b_l of b_f, N (the distance of facet l from the origin).
    #[inline]
    pub fn b(&self, l: usize) -> f64 {
        self.b[l]
    }

    /// What facet l stands for.
    #[inline]
    pub fn kind(&self, l: usize) -> FacetKind {
        self.kind[l]
    }

    /// The apexes (edge indices) that lie on facet l, as a bit mask.
    #[inline]
    pub fn apexes_on(&self, l: usize) -> u64 {
        self.apexes_on[l]
    }

    /// Number of cone edges K.
    #[inline]
    pub fn edges(&self) -> usize {
        self.edges
    }

    /// The apexes f_max,k·v_k, N.
    #[inline]
    pub fn apexes(&self) -> &[Vec3] {
        &self.apex[..self.edges]
    }

    /// f_max,k along each edge, N (Theorem 3, or the cap).
    #[inline]
    pub fn f_max(&self) -> &[f64] {
        &self.f_max[..self.edges]
    }

    /// The joint whose limit sets f_max,k (`None` for a given cap or an unresisted edge).
    #[inline]
    pub fn limiting_joints(&self) -> &[Option<Joint>] {
        &self.limiting[..self.edges]
    }

    /// Normalised distance d_l = b_l − a_l·f of f from facet l (eq. 34–35), N.
    #[inline]
    pub fn distance(&self, l: usize, f: &Vec3) -> f64 {
        self.b[l] - self.a[l].dot(f)
    }

    /// The facet nearest f and its distance: min_l d_l (the contact's part of eq. 36).
    pub fn min_distance(&self, f: &Vec3) -> (usize, f64) {
        let mut best = (0, f64::INFINITY);
        for l in 0..self.len {
            let d = self.distance(l, f);
            if d < best.1 {
                best = (l, d);
            }
        }
        best
    }

    /// True when f satisfies every row within `tol` N.
    pub fn contains(&self, f: &Vec3, tol: f64) -> bool {
        (0..self.len).all(|l| self.distance(l, f) >= -tol)
    }

    /// The joint that a cap facet stands for: the limiting joint of its apex nearest `f`
    /// (a cap through apexes of different joints is mixed; the nearest apex is the one a
    /// force pressing on the facet is closest to saturating). `None` for a side facet.
    pub fn facet_joint(&self, l: usize, f: &Vec3) -> Option<Joint> {
        if self.kind[l] != FacetKind::Limit {
            return None;
        }
        let mut best: Option<(f64, Option<Joint>)> = None;
        for k in 0..self.edges {
            if self.apexes_on[l] & (1 << k) != 0 {
                let d = (self.apex[k] - f).norm();
                if best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((d, self.limiting[k]));
                }
            }
        }
        best.and_then(|(_, j)| j)
    }

    /// Volume of the polyhedron, N³: (1/3)·Σ_caps b_l·area_l (the sides pass through the
    /// origin and add nothing).
    pub fn volume(&self) -> f64 {
        let mut v = 0.0;
        for l in 0..self.len {
            if self.kind[l] == FacetKind::Limit {
                v += self.b[l] * self.cap_area(l) / 3.0;
            }
        }
        v
    }

    /// Area of cap facet l: its apexes in cone order form a convex polygon.
    fn cap_area(&self, l: usize) -> f64 {
        let mut first: Option<Vec3> = None;
        let mut prev: Option<Vec3> = None;
        let mut twice_area = Vec3::zeros();
        for k in 0..self.edges {
            if self.apexes_on[l] & (1 << k) == 0 {
                continue;
            }
            let p = self.apex[k];
            match (first, prev) {
                (None, _) => first = Some(p),
                (Some(f0), Some(pp)) => twice_area += (pp - f0).cross(&(p - f0)),
                _ => {}
            }
            prev = Some(p);
        }
        0.5 * twice_area.dot(&self.a[l]).abs()
    }
}
