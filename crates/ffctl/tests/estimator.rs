//! The force estimator of eq. (46)–(48) against torques generated from known forces:
//! exact without friction, and the true force inside the reported bounds with friction
//! anywhere inside the interval; over the joint ranges of every finger.

use ffctl::estimate_force;
use ffkin::{FingerJoints, HandModel, Joint, Vec3, Vec4, joints_2_to_5};
use proptest::prelude::*;

fn hand() -> &'static HandModel {
    static H: std::sync::OnceLock<HandModel> = std::sync::OnceLock::new();
    H.get_or_init(HandModel::default_hand)
}

fn joints(finger: usize, u: [f64; 5]) -> FingerJoints {
    let f = hand().finger(finger);
    let mut q = [0.0; 5];
    for j in Joint::ALL {
        let l = f.limits.get(j);
        q[j.index()] = l.lower + u[j.index()] * l.range();
    }
    let mut q = FingerJoints::from_array(q);
    q.q3 = (u[2] * 2.0 - 1.0) * 1.5 - q.q4; // |q3 + q4| ≤ 1.5 < π/2
    q
}

/// τ_measured = Jᵀf + τ_g − τ_f (the motors hold the links, push with f, and friction τ_f
/// helps them).
fn torques(finger: usize, q: &FingerJoints, f_hand: &Vec3, g_hand: &Vec3, tau_f: &Vec4) -> Vec4 {
    let fi = hand().finger(finger);
    joints_2_to_5(&fi.jacobian(q)).tr_mul(&fi.vector_to_base(f_hand))
        + fi.gravity_torques_hand(q, g_hand)
        - tau_f
}

fn well_conditioned(finger: usize, q: &FingerJoints) -> bool {
    let f = hand().finger(finger);
    let j = joints_2_to_5(&f.jacobian(q));
    let s = (j * j.transpose()).symmetric_eigenvalues();
    s.min() > 1e-3 * s.max()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn exact_without_friction(finger in 0usize..4, u in [0.0..1.0f64, 0.0..1.0f64, 0.0..1.0f64, 0.0..1.0f64, 0.0..1.0f64],
                              f in [-40.0..40.0f64, -40.0..40.0f64, -40.0..40.0f64], g in [-9.81..9.81f64, -9.81..9.81f64, -9.81..9.81f64]) {
        let q = joints(finger, u);
        prop_assume!(well_conditioned(finger, &q));
        let (f, g) = (Vec3::from(f), Vec3::from(g));
        let tau = torques(finger, &q, &f, &g, &Vec4::zeros());
        let est = estimate_force(hand().finger(finger), &q, &tau, &g, &Vec4::zeros(), &Vec4::zeros());
        prop_assert!((est.mean - f).norm() < 1e-9 * (1.0 + f.norm()), "{:?} vs {:?}", est.mean, f);
        prop_assert!(est.residual < 1e-6);
        prop_assert_eq!(est.lower, est.mean);
        prop_assert_eq!(est.upper, est.mean);
    }

    #[test]
    fn friction_inside_the_interval_keeps_the_force_inside_the_bounds(
        finger in 0usize..4, u in [0.0..1.0f64, 0.0..1.0f64, 0.0..1.0f64, 0.0..1.0f64, 0.0..1.0f64],
        f in [-40.0..40.0f64, -40.0..40.0f64, -40.0..40.0f64],
        s in [0.0..1.0f64, 0.0..1.0f64, 0.0..1.0f64, 0.0..1.0f64],
        widths in [1.0..60.0f64, 1.0..60.0f64, 1.0..60.0f64, 0.1..2.0f64], skew in 0.2..1.8f64) {
        let q = joints(finger, u);
        prop_assume!(well_conditioned(finger, &q));
        let fp = Vec4::from(widths);
        let fm = fp * skew;
        // τ_f anywhere in [−τ_fm, τ_fp].
        let tau_f = Vec4::from_fn(|k, _| -fm[k] + s[k] * (fm[k] + fp[k]));
        let g = Vec3::new(0.0, 9.81, 0.0);
        let f = Vec3::from(f);
        let tau = torques(finger, &q, &f, &g, &tau_f);
        let est = estimate_force(hand().finger(finger), &q, &tau, &g, &fp, &fm);
        for k in 0..3 {
            prop_assert!(f[k] >= est.lower[k] - 1e-9 && f[k] <= est.upper[k] + 1e-9, "component {k}: {} not in [{}, {}]", f[k], est.lower[k], est.upper[k]);
        }
        prop_assert!(est.lower.iter().zip(est.upper.iter()).all(|(l, u)| l <= u));
    }
}

#[test]
fn a_torque_no_contact_force_explains_shows_in_the_residual() {
    let finger = 0;
    let q = joints(finger, [0.3, 0.5, 0.6, 0.4, 0.5]);
    let g = Vec3::new(0.0, 9.81, 0.0);
    let mut tau = torques(finger, &q, &Vec3::new(-10.0, 2.0, 3.0), &g, &Vec4::zeros());
    let clean = estimate_force(
        hand().finger(finger),
        &q,
        &tau,
        &g,
        &Vec4::zeros(),
        &Vec4::zeros(),
    );
    // A torque on q3 and q4 that cancels at the fingertip is not a force: Jᵀf cannot make it.
    let f = hand().finger(finger);
    let j = joints_2_to_5(&f.jacobian(&q));
    let null = {
        // The direction of torques outside the range of Jᵀ: the null space of J, the
        // eigenvector of JᵀJ (4×4) with the eigenvalue 0.
        let eig = nalgebra::SymmetricEigen::new(j.transpose() * j);
        let k = eig.eigenvalues.imin();
        eig.eigenvectors.column(k).into_owned()
    };
    tau += null * 500.0;
    let dirty = estimate_force(
        hand().finger(finger),
        &q,
        &tau,
        &g,
        &Vec4::zeros(),
        &Vec4::zeros(),
    );
    assert!(clean.residual < 1e-6);
    assert!((dirty.residual - 500.0).abs() < 1e-6, "{}", dirty.residual);
    assert!((dirty.mean - clean.mean).norm() < 1e-9);
}
