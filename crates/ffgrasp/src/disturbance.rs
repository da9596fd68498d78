//! The allowable disturbance ξ and the disturbance ellipsoid (eq. 37–43), and the unit- and
//! origin-free margin ξ_eq of PAPER-NOTES item 15.

use ffkin::{Mat3, Vec3};
use nalgebra::{Matrix3, SymmetricEigen};

use crate::equilibrium::{grasp_gram, grasp_map, grasp_map_pinv, pinv_psd6};

/// Relative eigenvalue tolerance of the pseudo-inverses.
const RANK_TOL: f64 = 1e-12;

/// ξ, σ and the ellipsoid axes for one grasp.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Disturbance {
    /// σ1 ≥ σ2 ≥ σ3: singular values of G(p_m)⁺·A_e (eq. 40), with lengths in mm and moments
    /// about the origin of the problem's frame (so they depend on both, PAPER-NOTES 15).
    pub sigma: [f64; 3],
    /// Principal axes of the disturbance ellipsoid: the columns of U (eq. 40), unit vectors,
    /// in the order of `sigma`.
    pub axes: [Vec3; 3],
    /// ξ = min_k d_min·σ_k (eq. 43), N.
    pub xi: f64,
    /// ξ_eq = d_min / σ_max(pinv(A_e)·G(p_m)), N: the largest force at the centre of mass
    /// whose least-norm balancing forces δf keep every contact force inside its polyhedron
    /// (‖δf_i‖ ≤ ‖δf‖ ≤ d_min). Independent of units and origin.
    pub xi_eq: f64,
}

/// Eq. (37)–(43) for contacts at `points` and the centre of mass `com` (same frame, mm) and
/// the optimal margin `d_min` (N). No allocation: everything is 3×3 or 6×6.
///
/// With W = A_e·A_eᵀ: (G⁺A_e)(G⁺A_e)ᵀ = G⁺·W·G⁺ᵀ gives σ and U; and
/// pinv(A_e)·G has (pinv(A_e)G)ᵀ(pinv(A_e)G) = Gᵀ·W⁺·G.
pub fn disturbance(points: &[Vec3], com: &Vec3, d_min: f64) -> Disturbance {
    let w = grasp_gram(points);
    let gp = grasp_map_pinv(com);
    let m: Mat3 = gp * w * gp.transpose();
    let eig = SymmetricEigen::new(m);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]));
    let mut sigma = [0.0; 3];
    let mut axes = [Vec3::zeros(); 3];
    for (slot, &i) in order.iter().enumerate() {
        sigma[slot] = eig.eigenvalues[i].max(0.0).sqrt();
        axes[slot] = eig.eigenvectors.column(i).into_owned();
    }
    let g = grasp_map(com);
    let b: Matrix3<f64> = g.transpose() * pinv_psd6(&w, RANK_TOL) * g;
    let beig = SymmetricEigen::new(b);
    let lmax = beig.eigenvalues.iter().fold(0.0f64, |m, l| m.max(*l));
    let sigma_eq = lmax.max(0.0).sqrt();
    Disturbance {
        sigma,
        axes,
        xi: sigma
            .iter()
            .map(|s| d_min * s)
            .fold(f64::INFINITY, f64::min),
        xi_eq: if sigma_eq > 0.0 {
            d_min / sigma_eq
        } else {
            f64::INFINITY
        },
    }
}
