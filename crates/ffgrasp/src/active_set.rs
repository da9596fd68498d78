//! The grasp LP (eq. 34–36) by a primal active-set method on its reduced form: the value V
//! that the planner's searches compare thousands of times, about ten times faster than the
//! interior-point solve of [`crate::GraspLp`]. The planner solves its optimum again with
//! Clarabel, whose solution (the centre of the optimal face) is what the controller receives.
//!
//! **Reduced form.** The equilibrium A_e f = b_e (eq. 25–26; 6 rows, 3N forces) has the
//! solutions f = f_p + N·y, with f_p the least-norm one and N a basis of A_e's null space, both
//! from a QR factorisation of A_eᵀ. Eq. (36) becomes: maximise t over (y, t) subject to
//! (a_l·N_i·y + ‖a_l‖·t ≤ b_l − a_l·f_p,i) for every plane l of each contact i's polyhedron —
//! 3N − 6 + 1 variables (7 for four contacts), always feasible (t small enough).
//!
//! **Method.** From y = 0 and the least t, the working set holds the active planes: while it
//! has fewer than 3N − 5 planes, step along the objective's projection onto their null space
//! to the first plane that blocks (the lowest index among ties); at a vertex, or when the
//! projection vanishes, the multipliers of the working set decide: all non-negative is the
//! optimum (KKT), else the plane with the most negative one leaves. Every step raises t or
//! adds a plane. A rank-deficient equilibrium, an unbounded direction or more than
//! [`MAX_ITERATIONS`] steps return `None`, and the caller falls back to Clarabel.

use ffkin::Vec3;
use nalgebra::{SMatrix, SVector};

use crate::MAX_FACETS;
use crate::equilibrium::grasp_map;
use crate::polyhedron::ConstraintPolyhedron;

/// Steps before the method gives up.
pub const MAX_ITERATIONS: usize = 200;

/// Contacts of the reduced form (the planner's four fingers).
const CONTACTS: usize = 4;
/// Forces 3N.
const FORCES: usize = 3 * CONTACTS;
/// Variables: y (3N − 6) and t.
const DIMS: usize = FORCES - 6 + 1;
/// Most planes.
const MAX_ROWS: usize = CONTACTS * MAX_FACETS;

type Vd = SVector<f64, DIMS>;

/// The optimum of the grasp LP: V = d_min and the forces of one optimal vertex.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActiveSetOptimum {
    /// d_min, N.
    pub d_min: f64,
    /// One optimal force per contact, N.
    pub forces: [Vec3; CONTACTS],
    /// Steps taken.
    pub iterations: usize,
}

/// Solves eq. (36) for four contacts at `points` (hand frame, mm) with polyhedra `polyhedra`,
/// balancing `weight_n` at `com`. `None` for another number of contacts or when the method
/// cannot decide (see the module). Nothing here allocates.
pub fn solve(
    points: &[Vec3],
    com: &Vec3,
    weight_n: &Vec3,
    polyhedra: &[ConstraintPolyhedron],
) -> Option<ActiveSetOptimum> {
    if points.len() != CONTACTS || polyhedra.len() != CONTACTS {
        return None;
    }
    // A_eᵀ (3N × 6): row block i is G(p_i − com)ᵀ; b_e = (−W, 0).
    let mut aet = SMatrix::<f64, FORCES, 6>::zeros();
    for (i, p) in points.iter().enumerate() {
        let g = grasp_map(&(p - com));
        aet.fixed_view_mut::<3, 6>(3 * i, 0)
            .copy_from(&g.transpose());
    }
    let be = SVector::<f64, 6>::new(-weight_n.x, -weight_n.y, -weight_n.z, 0.0, 0.0, 0.0);
    // Householder QR of the square [A_eᵀ | I]: the first 6 columns of its Q span A_eᵀ's
    // columns, the other 3N − 6 are an orthonormal basis N of A_e's null space.
    let mut square = SMatrix::<f64, FORCES, FORCES>::identity();
    square.fixed_view_mut::<FORCES, 6>(0, 0).copy_from(&aet);
    let qr = square.qr();
    let r = qr.r();
    let scale = (0..6).map(|k| r[(k, k)].abs()).fold(0.0, f64::max);
    if scale.is_nan() || scale <= 0.0 || (0..6).any(|k| r[(k, k)].abs() <= 1e-10 * scale) {
        return None;
    }
    let q = qr.q();
    let r6 = r.fixed_view::<6, 6>(0, 0).into_owned();
    // Least-norm f_p = Q₁·R⁻ᵀ·b_e.
    let z = r6.transpose().solve_lower_triangular(&be)?;
    let f_p = q.fixed_view::<FORCES, 6>(0, 0) * z;
    let null = q.fixed_view::<FORCES, { FORCES - 6 }>(0, 6).into_owned();
    // The planes, normalised by ‖a‖: g·(y, t) ≤ h.
    let mut g = [Vd::zeros(); MAX_ROWS];
    let mut h = [0.0; MAX_ROWS];
    let mut m = 0;
    for (i, poly) in polyhedra.iter().enumerate() {
        let block = null.fixed_view::<3, { FORCES - 6 }>(3 * i, 0);
        let fp = Vec3::new(f_p[3 * i], f_p[3 * i + 1], f_p[3 * i + 2]);
        for l in 0..poly.len() {
            let a = poly.a(l);
            let norm = a.norm();
            if !(norm > 0.0 && norm.is_finite()) || m == MAX_ROWS {
                return None;
            }
            let row = block.tr_mul(a) / norm;
            g[m].fixed_view_mut::<{ FORCES - 6 }, 1>(0, 0)
                .copy_from(&row);
            g[m][DIMS - 1] = 1.0;
            h[m] = (poly.b(l) - a.dot(&fp)) / norm;
            m += 1;
        }
    }
    let (x, iterations) = maximise_last(&g[..m], &h[..m])?;
    let f = f_p + null * x.fixed_view::<{ FORCES - 6 }, 1>(0, 0);
    Some(ActiveSetOptimum {
        d_min: x[DIMS - 1],
        forces: std::array::from_fn(|i| Vec3::new(f[3 * i], f[3 * i + 1], f[3 * i + 2])),
        iterations,
    })
}

/// Maximises the last coordinate of x subject to g·x ≤ h, from x = (0, min h) (a point
/// that every plane admits, since the last entry of each g is 1).
fn maximise_last(g: &[Vd], h: &[f64]) -> Option<(Vd, usize)> {
    let m = g.len();
    let eps = 1e-12;
    let first = (0..m).min_by(|&a, &b| h[a].total_cmp(&h[b]))?;
    let mut x = Vd::zeros();
    x[DIMS - 1] = h[first];
    // Slacks h − g·x of every plane, kept up to date along the steps.
    let mut slack = [0.0; MAX_ROWS];
    for l in 0..m {
        slack[l] = h[l] - h[first];
    }
    let mut in_work = [false; MAX_ROWS];
    // The working set: at most DIMS independent planes, and their Gram matrix.
    let mut work = [0usize; DIMS];
    work[0] = first;
    in_work[first] = true;
    let mut k = 1;
    let mut gram = SMatrix::<f64, DIMS, DIMS>::identity();
    gram[(0, 0)] = g[first].norm_squared();
    let mut gp = [0.0; MAX_ROWS];
    for iteration in 0..MAX_ITERATIONS {
        // (C·Cᵀ)·λ = C·c on the working rows (c = e_last, so C·c is their last entries),
        // padded with the identity to DIMS × DIMS.
        let mut rhs = Vd::zeros();
        for a in 0..k {
            rhs[a] = g[work[a]][DIMS - 1];
        }
        let lambda = gram.cholesky()?.solve(&rhs);
        let mut p = Vd::zeros();
        p[DIMS - 1] = 1.0;
        for a in 0..k {
            p -= g[work[a]] * lambda[a];
        }
        if p.norm() > 1e-9 {
            // Along p to the first plane that blocks (the lowest index among ties).
            let mut step: Option<(f64, usize)> = None;
            for l in 0..m {
                gp[l] = g[l].dot(&p);
                if in_work[l] {
                    continue;
                }
                if gp[l] > eps {
                    let a = (slack[l] / gp[l]).max(0.0);
                    if step.is_none_or(|(best, _)| a < best - 1e-14) {
                        step = Some((a, l));
                    }
                }
            }
            let (a, l) = step?; // none: unbounded
            if k == DIMS {
                return None;
            }
            x += p * a;
            for r in 0..m {
                slack[r] -= a * gp[r];
            }
            for b in 0..k {
                let d = g[l].dot(&g[work[b]]);
                gram[(k, b)] = d;
                gram[(b, k)] = d;
            }
            gram[(k, k)] = g[l].norm_squared();
            work[k] = l;
            in_work[l] = true;
            k += 1;
            continue;
        }
        // c lies in the span of the working set: its multipliers decide.
        let (worst, value) = (0..k).fold((0, f64::INFINITY), |b, a| {
            if lambda[a] < b.1 { (a, lambda[a]) } else { b }
        });
        if value >= -1e-10 {
            return Some((x, iteration + 1));
        }
        in_work[work[worst]] = false;
        work.copy_within(worst + 1..k, worst);
        // The Gram matrix without row and column `worst`, the freed corner the identity's.
        for a in worst..k - 1 {
            for b in 0..k {
                gram[(a, b)] = gram[(a + 1, b)];
            }
        }
        for b in worst..k - 1 {
            for a in 0..k - 1 {
                gram[(a, b)] = gram[(a, b + 1)];
            }
        }
        for r in 0..DIMS {
            gram[(k - 1, r)] = 0.0;
            gram[(r, k - 1)] = 0.0;
        }
        gram[(k - 1, k - 1)] = 1.0;
        k -= 1;
    }
    None
}
