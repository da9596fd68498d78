//! The polygonal friction cone inscribed in the Coulomb cone (§3.2, eq. 27, Fig. 11).

use std::f64::consts::PI;

use ffkin::Vec3;

/// Largest number of cone edges K supported (fixed capacity: nothing allocates).
pub const MAX_EDGES: usize = 32;

/// Why a friction cone cannot be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ConeError {
    /// The normal is zero or not finite.
    #[error("the contact normal is zero or not finite")]
    BadNormal,
    /// The tangent is zero, not finite, or parallel to the normal.
    #[error("the tangent is zero, not finite or parallel to the normal")]
    BadTangent,
    /// μ is not a positive finite number.
    #[error("the friction coefficient must be positive and finite")]
    BadFriction,
    /// K is outside 3..=MAX_EDGES.
    #[error("the number of cone edges must be in 3..=32")]
    BadEdgeCount,
}

/// The K-gon cone inscribed in the friction cone |t_xᵀf|, |t_yᵀf| ≤ μ·nᵀf around the inward
/// normal n: edge k (k = 0..K−1) along v_k = normalize(n + μ·(cos(2πk/K)·t_x + sin(2πk/K)·t_y)),
/// t_y = n × t_x.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrictionCone {
    /// Unit inward normal n (the pushing direction).
    pub normal: Vec3,
    /// Unit tangent t_x ⟂ n.
    pub tangent_x: Vec3,
    /// t_y = n × t_x.
    pub tangent_y: Vec3,
    /// Friction coefficient μ.
    pub mu: f64,
    edges: usize,
    directions: [Vec3; MAX_EDGES],
}

impl FrictionCone {
    /// The cone of `edges` = K edges around `normal` (normalised here). Without a `tangent`,
    /// t_x is the coordinate axis with the smallest |n_j| (lowest index on ties) with its
    /// component along n removed; a given tangent is orthogonalised against n the same way.
    pub fn new(
        normal: &Vec3,
        tangent: Option<&Vec3>,
        mu: f64,
        edges: usize,
    ) -> Result<Self, ConeError> {
        let len = normal.norm();
        if !(len.is_finite() && len > 1e-9) {
            return Err(ConeError::BadNormal);
        }
        if !(mu.is_finite() && mu > 0.0) {
            return Err(ConeError::BadFriction);
        }
        if !(3..=MAX_EDGES).contains(&edges) {
            return Err(ConeError::BadEdgeCount);
        }
        let n = normal / len;
        let t = match tangent {
            Some(t) => *t,
            None => {
                let mut axis = 0;
                for j in 1..3 {
                    if n[j].abs() < n[axis].abs() {
                        axis = j;
                    }
                }
                let mut e = Vec3::zeros();
                e[axis] = 1.0;
                e
            }
        };
        let t = t - n * n.dot(&t);
        let t_len = t.norm();
        if !(t_len.is_finite() && t_len > 1e-9) {
            return Err(ConeError::BadTangent);
        }
        let tx = t / t_len;
        let ty = n.cross(&tx);
        let mut directions = [Vec3::zeros(); MAX_EDGES];
        for (k, d) in directions.iter_mut().enumerate().take(edges) {
            let angle = 2.0 * PI * k as f64 / edges as f64;
            *d = (n + (tx * angle.cos() + ty * angle.sin()) * mu).normalize();
        }
        Ok(Self {
            normal: n,
            tangent_x: tx,
            tangent_y: ty,
            mu,
            edges,
            directions,
        })
    }

    /// Number of edges K.
    #[inline]
    pub fn edges(&self) -> usize {
        self.edges
    }

    /// The unit edge directions v_0..v_{K−1}.
    #[inline]
    pub fn directions(&self) -> &[Vec3] {
        &self.directions[..self.edges]
    }

    /// True when f lies in the exact Coulomb cone ‖f − (nᵀf)n‖ ≤ μ·nᵀf (with tolerance `tol`, N).
    pub fn coulomb_contains(&self, f: &Vec3, tol: f64) -> bool {
        let fn_ = self.normal.dot(f);
        (f - self.normal * fn_).norm() <= self.mu * fn_ + tol
    }
}
