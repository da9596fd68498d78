//! The force loop's internal part of the force errors (`internal_part`) against an
//! independent null-space projector of the grasp matrix, from a Householder QR of Gᵀ.
//!
//! Not from nalgebra's SVD: on this wide 6×12 matrix (singular values 700 … 0.1) its
//! fixed-epsilon convergence test stops early, U·Σ·Vᵀ misses G by 2e-3 and the
//! pseudo-inverse's projection by 1 % (nalgebra 0.35, its issue 1172; the case is kept in
//! `internal_forces.proptest-regressions`). The QR is backward stable.

use ffctl::internal_part;
use ffkin::Vec3;
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;

/// The grasp matrix G (6×12) of contacts at `points` (mm), as a dynamic matrix.
fn grasp_matrix(points: &[Vec3; 4]) -> DMatrix<f64> {
    let mut g = DMatrix::zeros(6, 12);
    for (i, p) in points.iter().enumerate() {
        for k in 0..3 {
            g[(k, 3 * i + k)] = 1.0;
        }
        // Moment rows: p × f.
        let m = p.cross_matrix();
        for r in 0..3 {
            for c in 0..3 {
                g[(3 + r, 3 * i + c)] = m[(r, c)];
            }
        }
    }
    g
}

fn stack(v: &[Vec3; 4]) -> DVector<f64> {
    DVector::from_iterator(12, v.iter().flat_map(|f| f.iter().copied()))
}

fn vec3() -> impl Strategy<Value = Vec3> {
    (-30.0..30.0f64, -30.0..30.0f64, -30.0..30.0f64).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

/// Four contacts around a part, as the hand's are: within a 120 mm box, not collinear.
fn contacts() -> impl Strategy<Value = [Vec3; 4]> {
    prop::array::uniform4((-60.0..60.0f64, 280.0..400.0f64, -60.0..60.0f64))
        .prop_map(|a| a.map(|(x, y, z)| Vec3::new(x, y, z)))
        .prop_filter("contacts spanning a plane", |p| {
            let n = (p[1] - p[0]).cross(&(p[2] - p[0]));
            n.norm() > 400.0 || (p[3] - p[0]).cross(&(p[1] - p[0])).norm() > 400.0
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Equals (I − Q·Qᵀ)·e with Gᵀ = Q·R (Q 12×6 spanning G's row space, the contacts not
    /// collinear): no net force, no net moment, the rest kept.
    #[test]
    fn equals_the_qr_null_space_projection(errors in prop::array::uniform4(vec3()), points in contacts()) {
        let g = grasp_matrix(&points);
        let e = stack(&errors);
        let q = g.transpose().qr().q();
        let reference = &e - &q * (q.transpose() * &e);
        let got = stack(&internal_part(&errors, &points));
        prop_assert!((&got - &reference).norm() <= 1e-9 * (1.0 + e.norm()), "{got} vs {reference}");
        prop_assert!((&g * &got).norm() <= 1e-8 * (1.0 + e.norm()) * 400.0);
    }

    /// A net wrench alone (every finger's error the same force, or a pure moment's forces)
    /// has no internal part; an internal one is its own.
    #[test]
    fn a_net_error_vanishes_and_an_internal_one_stays(b in vec3(), w in prop::array::uniform4(vec3()), points in contacts()) {
        let net = internal_part(&[b; 4], &points);
        prop_assert!(net.iter().all(|f| f.norm() <= 1e-9 * (1.0 + b.norm())));
        let once = internal_part(&w, &points);
        let twice = internal_part(&once, &points);
        for i in 0..4 {
            prop_assert!((once[i] - twice[i]).norm() <= 1e-9 * (1.0 + once[i].norm()));
        }
    }
}

/// Collinear contacts (G·Gᵀ singular): only the mean force is removed.
#[test]
fn collinear_contacts_remove_the_mean_force() {
    let points = [0.0, 10.0, 20.0, 30.0].map(|x| Vec3::new(x, 300.0, 0.0));
    let errors = [
        Vec3::new(1.0, 2.0, 3.0),
        Vec3::new(-1.0, 0.0, 1.0),
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(4.0, -2.0, 0.0),
    ];
    let out = internal_part(&errors, &points);
    let sum: Vec3 = out.iter().sum();
    assert!(sum.norm() < 1e-12, "{sum}");
    let mean = errors.iter().sum::<Vec3>() / 4.0;
    assert!((out[0] - (errors[0] - mean)).norm() < 1e-12);
}
