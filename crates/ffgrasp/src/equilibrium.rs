//! Equilibrium of the grasped object (eq. 25–26) and the grasp map G(x).

use ffkin::{Mat3, Vec3};
use nalgebra::{Matrix3x6, Matrix6, Matrix6x3, SymmetricEigen};

/// G(x) = [I₃; S(x)] (6×3) of eq. (26): the wrench of a unit force applied at x, moments in
/// N·mm about the origin of the frame of x.
pub fn grasp_map(x: &Vec3) -> Matrix6x3<f64> {
    let mut g = Matrix6x3::zeros();
    g.fixed_view_mut::<3, 3>(0, 0).copy_from(&Mat3::identity());
    g.fixed_view_mut::<3, 3>(3, 0).copy_from(&skew(x));
    g
}

/// S(x) with S(x)·y = x × y.
pub fn skew(x: &Vec3) -> Mat3 {
    Mat3::new(0.0, -x.z, x.y, x.z, 0.0, -x.x, -x.y, x.x, 0.0)
}

/// W = A_e·A_eᵀ = Σ_i G(p_i)·G(p_i)ᵀ (6×6), without forming A_e.
pub fn grasp_gram(points: &[Vec3]) -> Matrix6<f64> {
    let mut w = Matrix6::zeros();
    for p in points {
        let g = grasp_map(p);
        w += g * g.transpose();
    }
    w
}

/// Moore–Penrose pseudo-inverse of a symmetric positive semi-definite 6×6 matrix (eigenvalues
/// below `rel_tol`·λ_max count as zero: a rank-deficient grasp map).
pub fn pinv_psd6(w: &Matrix6<f64>, rel_tol: f64) -> Matrix6<f64> {
    let eig = SymmetricEigen::new(*w);
    let lmax = eig.eigenvalues.iter().fold(0.0f64, |m, l| m.max(l.abs()));
    let mut out = Matrix6::zeros();
    for i in 0..6 {
        let l = eig.eigenvalues[i];
        if l > rel_tol * lmax && l > 0.0 {
            let v = eig.eigenvectors.column(i);
            out += v * v.transpose() / l;
        }
    }
    out
}

/// G(x)⁺ = (GᵀG)⁻¹Gᵀ (3×6): G has full column rank (its upper block is I₃).
pub fn grasp_map_pinv(x: &Vec3) -> Matrix3x6<f64> {
    let g = grasp_map(x);
    let gtg = g.transpose() * g;
    gtg.try_inverse()
        .expect("GᵀG = I + SᵀS is positive definite")
        * g.transpose()
}
