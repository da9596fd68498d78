//! The closed forms of ffkin against independent references: a generic chain of the URDF's
//! joint transforms (FK, frames), central finite differences (Jacobian, gravity torques), FK
//! (IK round trips), a separate derivation of Theorem 1, and the joint limits (Theorem 3).
//! Property tests over the full joint ranges of every finger.

mod support;

use std::f64::consts::{FRAC_PI_2, PI};

use ffkin::{
    DEFAULT_URDF, Finger, FingerJoints, FingerKind, HandModel, Joint, Mat3x5, Vec3, joints_2_to_5,
    max_force_along,
};
use nalgebra::Vector3;
use proptest::prelude::*;
use support::{ChainJoint, finger_chain, link_masses_and_coms, pad_in_base, potential_energy};

const CASES: u32 = 4000;

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: CASES,
        // Failures are reported with their minimal input; no regression files in the tree.
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

struct Fixture {
    hand: HandModel,
    robot: urdf_rs::Robot,
    chains: Vec<Vec<ChainJoint>>,
}

fn fixture() -> &'static Fixture {
    static F: std::sync::OnceLock<Fixture> = std::sync::OnceLock::new();
    F.get_or_init(|| {
        let robot = urdf_rs::read_from_string(DEFAULT_URDF).expect("URDF parses");
        let chains = (0..4).map(|i| finger_chain(&robot, i)).collect();
        Fixture {
            hand: HandModel::default_hand(),
            robot,
            chains,
        }
    })
}

/// Joints uniformly over the URDF ranges; `unit` ∈ [0, 1]⁵ (q3 over its own wide range).
fn joints_in_range(f: &Finger, unit: [f64; 5]) -> FingerJoints {
    let mut q = [0.0; 5];
    for j in Joint::ALL {
        let l = f.limits.get(j);
        q[j.index()] = l.lower + unit[j.index()] * l.range();
    }
    FingerJoints::from_array(q)
}

/// Joints within every limit including |q3 + q4| ≤ π/2: q3 from q34 and q4.
fn admissible_joints(f: &Finger, unit: [f64; 5]) -> FingerJoints {
    let mut q = joints_in_range(f, unit);
    let q34 = (unit[2] * 2.0 - 1.0) * FRAC_PI_2;
    q.q3 = q34 - q.q4;
    if !f.has_base_joint {
        q.q1 = 0.0;
    }
    q
}

fn unit5() -> impl Strategy<Value = [f64; 5]> {
    [
        0.0..=1.0f64,
        0.0..=1.0f64,
        0.0..=1.0f64,
        0.0..=1.0f64,
        0.0..=1.0f64,
    ]
}

/// ∂x/∂q of a point x(q) (Σi0, mm) by central finite differences: mm/mm for q1 and q5,
/// mm/rad for q2..q4.
fn central_differences(q: [f64; 5], x: impl Fn([f64; 5]) -> Vector3<f64>) -> Mat3x5 {
    let h = 1e-5;
    let mut fd = Mat3x5::zeros();
    for k in 0..5 {
        let (mut qp, mut qm) = (q, q);
        qp[k] += h;
        qm[k] -= h;
        fd.set_column(k, &((x(qp) - x(qm)) / (2.0 * h)));
    }
    fd
}

/// ∂p/∂q of the pad point by central finite differences of the generic URDF chain.
fn chain_jacobian(finger: usize, q: [f64; 5]) -> Mat3x5 {
    let chain = &fixture().chains[finger];
    central_differences(q, |q| pad_in_base(chain, finger, q).translation.vector)
}

fn close(a: &Vec3, b: &Vector3<f64>, tol: f64) -> bool {
    (a - b).norm() <= tol
}

proptest! {
    #![proptest_config(config())]

    /// Eq. (1), (2) equal the product of the URDF's joint transforms to 1e-9 mm.
    #[test]
    fn fk_equals_generic_urdf_chain(finger in 0usize..4, unit in unit5()) {
        let fx = fixture();
        let f = fx.hand.finger(finger);
        let q = joints_in_range(f, unit);
        let pad = f.fk(&q);
        let chain = pad_in_base(&fx.chains[finger], finger, q.to_array());
        let r = chain.rotation.to_rotation_matrix();
        prop_assert!(close(&pad.p, &chain.translation.vector, 1e-9), "p {:?} vs {:?}", pad.p, chain.translation.vector);
        prop_assert!(close(&pad.x5, &r.matrix().column(0).into_owned(), 1e-12));
        prop_assert!(close(&pad.y5, &r.matrix().column(1).into_owned(), 1e-12));
        prop_assert!(close(&pad.z5, &r.matrix().column(2).into_owned(), 1e-12));
        // And in the hand frame, through the model's base transform.
        let hand = support::link_poses(&fx.chains[finger], q.to_array()).last().unwrap().1;
        prop_assert!(close(&f.point_to_hand(&pad.p), &hand.translation.vector, 1e-9));
        prop_assert!(close(&f.vector_to_hand(&pad.z5), &(hand.rotation * Vector3::z()), 1e-12));
    }

    /// ∂p/∂q equals central finite differences of the generic chain.
    #[test]
    fn jacobian_equals_central_differences(finger in 0usize..4, unit in unit5()) {
        let fx = fixture();
        let f = fx.hand.finger(finger);
        let q = joints_in_range(f, unit).to_array();
        let j = f.jacobian(&FingerJoints::from_array(q));
        let fd = chain_jacobian(finger, q);
        prop_assert!((j - fd).norm() < 1e-6, "J {j} vs FD {fd}");
        // FK and Jacobian together agree with the separate calls.
        let (pose, j2) = f.fk_and_jacobian(&FingerJoints::from_array(q));
        prop_assert_eq!(pose, f.fk(&FingerJoints::from_array(q)));
        prop_assert_eq!(j2, j);
    }

    /// The Jacobian of a point fixed on the pad equals central differences of that point on
    /// the generic chain.
    #[test]
    fn pad_point_jacobian_equals_central_differences(finger in 0usize..4, unit in unit5(),
                                                     c in [-20.0..20.0f64, -10.0..10.0f64, -5.0..5.0f64]) {
        let fx = fixture();
        let f = fx.hand.finger(finger);
        let q = joints_in_range(f, unit).to_array();
        let c_pad = Vector3::from(c);
        let (c_base, j) = f.pad_point_and_jacobian(&FingerJoints::from_array(q), &c_pad);
        let at = |q: [f64; 5]| pad_in_base(&fx.chains[finger], finger, q) * nalgebra::Point3::from(c_pad);
        prop_assert!((at(q).coords - c_base).norm() < 1e-9);
        let fd = central_differences(q, |q| at(q).coords);
        prop_assert!((j - fd).norm() < 1e-6, "J {j} vs FD {fd}");
    }

    /// ½ q̇ᵀ M(q) q̇ equals the kinetic energy ½ Σ m |ċ|² of the URDF's link masses moving
    /// with the generic chain (velocities by central differences); the potential energy
    /// equals the generic chain's.
    #[test]
    fn link_mass_matrix_gives_the_kinetic_energy(finger in 0usize..4, unit in unit5(),
                                                 qd in [-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64],
                                                 g in [-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64]) {
        let fx = fixture();
        let f = fx.hand.finger(finger);
        let q = joints_in_range(f, unit).to_array();
        let qd = nalgebra::SVector::<f64, 5>::from(qd);
        let m = f.link_mass_matrix(&FingerJoints::from_array(q));
        prop_assert!((m - m.transpose()).norm() < 1e-12 * (1.0 + m.norm()));
        let t_model = 0.5 * (qd.transpose() * m * qd)[0];
        let h = 1e-6;
        let qp: [f64; 5] = std::array::from_fn(|k| q[k] + h * qd[k]);
        let qm: [f64; 5] = std::array::from_fn(|k| q[k] - h * qd[k]);
        let (lp, lm) = (link_masses_and_coms(&fx.robot, &fx.chains[finger], finger, qp),
                        link_masses_and_coms(&fx.robot, &fx.chains[finger], finger, qm));
        let t_ref: f64 = lp.iter().zip(&lm).map(|((mass, cp), (_, cm))| {
            let v = (cp - cm) / (2.0 * h);
            0.5 * mass * v.norm_squared()
        }).sum();
        prop_assert!((t_model - t_ref).abs() < 1e-6 * (1.0 + t_ref), "T {t_model} vs {t_ref}");
        let g_base = Vector3::from(g) * 9.81;
        let u = f.link_potential_energy(&FingerJoints::from_array(q), &g_base);
        let u_ref = potential_energy(&fx.robot, &fx.chains[finger], finger, q, g_base);
        prop_assert!((u - u_ref).abs() < 1e-9 * (1.0 + u_ref.abs()));
    }

    /// IK(FK(q)) contains q, and every candidate reproduces the point, meets the limits and
    /// Theorem 1.
    #[test]
    fn ik_of_fk_contains_q(finger in 0usize..4, unit in unit5(), tilt in -0.9..0.9f64, theta_deg in 5.0..60.0f64) {
        let fx = fixture();
        let f = fx.hand.finger(finger);
        let q = admissible_joints(f, unit);
        prop_assume!(f.within_limits(&q, 0.0));
        let theta = theta_deg.to_radians();
        let pad = f.fk(&q);
        // A normal within θ̄ of Z5 that keeps X5ᵀn = 0.
        let alpha = tilt * theta;
        let n = pad.z5 * alpha.cos() + pad.y5 * alpha.sin();
        let sols = f.ik(q.q1, &pad.p, &n, theta).map_err(|e| TestCaseError::fail(format!("{e} for {q:?}")))?;
        let found = sols.as_slice().iter().any(|c| {
            c.to_array().iter().zip(q.to_array()).all(|(a, b)| (a - b).abs() < 1e-6)
        });
        prop_assert!(found, "{q:?} not among {:?}", sols.as_slice());
        for c in sols.as_slice() {
            let cp = f.fk(c);
            prop_assert!((cp.p - pad.p).norm() < 1e-7, "candidate {c:?} misses the point by {}", (cp.p - pad.p).norm());
            prop_assert!(f.within_limits(c, 1e-9));
            prop_assert!(cp.x5.dot(&n).abs() < 1e-9);
            prop_assert!(cp.z5.dot(&n) >= theta.cos() - 1e-9);
            prop_assert!(c.q34().abs() <= FRAC_PI_2 + 1e-9);
        }
        let nearest = sols.nearest(f, &q).unwrap();
        prop_assert!(nearest.to_array().iter().zip(q.to_array()).all(|(a, b)| (a - b).abs() < 1e-6));
    }

    /// Fingers 1 and 3 are the x-mirror images of fingers 0 and 2 with q2, q3, q4 negated.
    #[test]
    fn mirrored_fingers_are_mirror_images(pair in 0usize..2, unit in unit5()) {
        let fx = fixture();
        let (a, b) = (fx.hand.finger(2 * pair), fx.hand.finger(2 * pair + 1));
        prop_assert_eq!(a.kind, FingerKind::Standard);
        prop_assert_eq!(b.kind, FingerKind::Mirrored);
        let q = joints_in_range(a, unit);
        let qm = FingerJoints { q2: -q.q2, q3: -q.q3, q4: -q.q4, ..q };
        let (pa, pb) = (a.fk(&q), b.fk(&qm));
        let mirror = |v: Vec3| Vec3::new(-v.x, v.y, v.z);
        prop_assert!((pb.p - mirror(pa.p)).norm() < 1e-9);
        prop_assert!((pb.x5 - mirror(pa.x5)).norm() < 1e-12);
        prop_assert!((pb.z5 - mirror(pa.z5)).norm() < 1e-12);
        // A reflection flips handedness: Y5 = Z5 × X5 changes sign.
        prop_assert!((pb.y5 + mirror(pa.y5)).norm() < 1e-12);
        // The mirrored limits admit exactly the mirrored joints.
        prop_assert_eq!(a.within_limits(&q, 0.0), b.within_limits(&qm, 0.0));
    }

    /// Theorem 3: f_max along a direction saturates exactly one joint and exceeds none.
    #[test]
    fn f_max_saturates_exactly_one_joint(finger in 0usize..4, unit in unit5(),
                                         d in [-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64]) {
        let fx = fixture();
        let f = fx.hand.finger(finger);
        let q = joints_in_range(f, unit);
        let dir = Vec3::from(d);
        prop_assume!(dir.norm() > 1e-3);
        let n = dir.normalize();
        let limit = f.max_force(&q, &dir);
        prop_assume!(limit.f_max_n.is_finite());
        let tau = joints_2_to_5(&f.jacobian(&q)).tr_mul(&(n * limit.f_max_n));
        let tau_max = f.tau_max();
        let mut saturated = Vec::new();
        for k in 0..4 {
            prop_assert!(tau[k].abs() <= tau_max[k] * (1.0 + 1e-12), "joint {k} exceeds: {} > {}", tau[k].abs(), tau_max[k]);
            if tau[k].abs() >= tau_max[k] * (1.0 - 1e-9) {
                saturated.push(Joint::from_statics_index(k).unwrap());
            }
        }
        prop_assert_eq!(saturated.len(), 1, "saturated {:?}", saturated);
        prop_assert_eq!(Some(saturated[0]), limit.limiting_joint);
    }

    /// Eq. (47)'s weighted left inverse: L·Jᵀ = I (a force is read back from the torques it
    /// makes), and it minimises the weighted residual: any other left inverse, L plus a
    /// multiple of a row vector in Jᵀ's left null space, gives a larger weighted norm of the
    /// friction's force error (Gauss–Markov); equal widths give the pseudo-inverse (Jᵀ)⁺ of
    /// nalgebra's SVD.
    #[test]
    fn the_friction_left_inverse_reads_a_force_from_its_torques(finger in 0usize..4, unit in unit5(),
            w in [1.0..50.0f64, 1.0..50.0f64, 1.0..50.0f64, 0.04..1.0f64],
            push in [-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64]) {
        let fx = fixture();
        let f = fx.hand.finger(finger);
        let q = joints_in_range(f, unit);
        let j = joints_2_to_5(&f.jacobian(&q));
        prop_assume!(ffkin::force_lever_mm(&j) > 0.5);
        let w = ffkin::Vec4::from(w);
        let l = ffkin::friction_left_inverse(&j, &w).unwrap();
        let identity = l * j.transpose();
        // The widths span the shipped interval's (5, 10, 5 N·mm, 0.2 N) from a fifth to five
        // times each. The normal equations J·W·Jᵀ lose digits with their conditioning (the
        // columns are mm/rad beside mm/mm): up to 4·10⁻⁶ seen; a matrix that is not a left
        // inverse is off by O(1). Widths 400 times apart among q2..q4 (0.05 beside 19 N·mm)
        // lost 7 % (CI): outside what a joint-friction interval is.
        let tol = 1e-4;
        prop_assert!((identity - nalgebra::Matrix3::identity()).abs().max() < tol, "L·Jᵀ = {identity}");
        // The left null space of Jᵀ (4×3): one unit row u with u·Jᵀ = 0, a fixed vector
        // with J's rows removed by Gram–Schmidt.
        let null = {
            let mut basis: Vec<nalgebra::Vector4<f64>> = Vec::new();
            for k in 0..3 {
                let mut r = j.row(k).transpose();
                for b in &basis { r -= b * b.dot(&r); }
                basis.push(r.normalize());
            }
            let mut n = nalgebra::Vector4::new(1.0, -0.3, 0.7, 0.2);
            for b in &basis { n -= b * b.dot(&n); }
            n.normalize()
        };
        prop_assume!(null.iter().all(|x| x.is_finite()));
        let weighted = |m: &ffkin::Mat3x4| (0..4).map(|k| m.column(k).norm_squared() * w[k] * w[k]).sum::<f64>();
        let other = l + Vec3::from(push) * null.transpose();
        prop_assert!((other * j.transpose() - nalgebra::Matrix3::identity()).abs().max() < tol);
        prop_assert!(weighted(&other) >= weighted(&l) * (1.0 - 1e-9));
        let equal = ffkin::friction_left_inverse(&j, &ffkin::Vec4::repeat(3.0)).unwrap();
        let pinv = j.transpose().pseudo_inverse(1e-12).unwrap();
        prop_assert!((equal - pinv).abs().max() < 1e-9 * (1.0 + pinv.abs().max()));
    }

    /// Gravity torques equal ∂U/∂q of the potential energy of the URDF's links (central
    /// differences), in the base frame and through the hand frame.
    #[test]
    fn gravity_torques_equal_potential_gradient(finger in 0usize..4, unit in unit5(),
                                                g in [-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64]) {
        let fx = fixture();
        let f = fx.hand.finger(finger);
        let q = joints_in_range(f, unit).to_array();
        let g_base = Vector3::from(g) * 9.81;
        let tau = f.gravity_torques(&FingerJoints::from_array(q), &g_base);
        let h = 1e-6;
        for k in 1..5 {
            let (mut qp, mut qm) = (q, q);
            qp[k] += h;
            qm[k] -= h;
            let up = potential_energy(&fx.robot, &fx.chains[finger], finger, qp, g_base);
            let um = potential_energy(&fx.robot, &fx.chains[finger], finger, qm, g_base);
            let fd = (up - um) / (2.0 * h);
            prop_assert!((tau[k - 1] - fd).abs() < 1e-5 * (1.0 + fd.abs()), "joint {}: {} vs FD {}", k + 1, tau[k - 1], fd);
        }
        let g_hand = f.vector_to_hand(&g_base);
        let tau_h = f.gravity_torques_hand(&FingerJoints::from_array(q), &g_hand);
        prop_assert!((tau_h - tau).norm() < 1e-9 * (1.0 + tau.norm()));
    }

    /// Theorem 1 against a separate derivation: for a q2, the only q34 in (−π/2, π/2) with
    /// X5ᵀn = 0 is atan(−n_y/w); q2 is admissible iff that pose has Z5ᵀn ≥ cos θ̄. The
    /// intervals of eq. (4) contain exactly the admissible q2.
    #[test]
    fn theorem1_matches_direct_solution(finger in 0usize..4, q2u in 0.0..=1.0f64,
                                        n in [-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64],
                                        theta_deg in 1.0..80.0f64) {
        let fx = fixture();
        let f = fx.hand.finger(finger);
        let n = Vec3::from(n);
        prop_assume!(n.norm() > 1e-2);
        let n = n.normalize();
        let theta = theta_deg.to_radians();
        let l = f.limits.get(Joint::Q2);
        let q2 = l.lower + q2u * l.range();
        let w = n.x * q2.cos() + n.z * q2.sin();
        prop_assume!(w.abs() > 1e-6);
        let q34_direct = (-n.y / w).atan();
        let pose = f.fk(&FingerJoints { q1: 0.0, q2, q3: q34_direct, q4: 0.0, q5: 0.0 });
        prop_assert!(pose.x5.dot(&n).abs() < 1e-12);
        let z5n = pose.z5.dot(&n);
        let direct = z5n >= theta.cos();
        // Skip the measure-zero boundary where round-off decides.
        prop_assume!((z5n - theta.cos()).abs() > 1e-9);
        prop_assert_eq!(f.q2_admissible(&n, theta, q2), direct);
        let intervals = f.q2_intervals(&n, theta);
        prop_assert_eq!(intervals.contains(q2, 1e-12), direct, "q2 {} intervals {:?}", q2, intervals.as_slice());
        if direct {
            let q34 = f.q34_for_normal(&n, q2);
            prop_assert!((q34 - q34_direct).abs() < 1e-12, "Q34 {} vs {}", q34, q34_direct);
        }
    }

    /// Σi0 ↔ Σh transforms are inverse to each other and equal the URDF mount chain.
    #[test]
    fn base_and_hand_transforms_round_trip(finger in 0usize..4,
                                           p in [-500.0..500.0f64, -500.0..500.0f64, -500.0..500.0f64]) {
        let fx = fixture();
        let f = fx.hand.finger(finger);
        let p = Vec3::from(p);
        prop_assert!((f.point_to_base(&f.point_to_hand(&p)) - p).norm() < 1e-9);
        prop_assert!((f.vector_to_base(&f.vector_to_hand(&p)) - p).norm() < 1e-9);
        let mount = support::base_pose(&fx.chains[finger], finger);
        prop_assert!(close(&f.point_to_hand(&p), &(mount * nalgebra::Point3::from(p)).coords, 1e-9));
    }
}

#[test]
fn model_holds_the_parameters_of_section_2_1() {
    let hand = &fixture().hand;
    for f in hand.fingers() {
        let k = &f.params;
        let s = if f.kind == FingerKind::Standard {
            1.0
        } else {
            -1.0
        };
        assert_eq!((k.z12, k.x34, k.x45), (62.0, 61.5, 220.0));
        assert!((k.y34 - 24.0 * s).abs() < 1e-12 && (k.y45 + 24.0 * s).abs() < 1e-12);
        assert!((k.z45 + 13.9).abs() < 1e-12);
        assert_eq!(f.has_base_joint, f.index < 2);
        let deg = |j: Joint| {
            let l = f.limits.get(j);
            (l.lower.to_degrees().round(), l.upper.to_degrees().round())
        };
        assert_eq!(
            deg(Joint::Q2),
            if s > 0.0 {
                (-26.0, 90.0)
            } else {
                (-90.0, 26.0)
            }
        );
        assert_eq!(
            deg(Joint::Q4),
            if s > 0.0 {
                (-94.0, 139.0)
            } else {
                (-139.0, 94.0)
            }
        );
        let q5 = f.limits.get(Joint::Q5);
        assert_eq!((q5.lower, q5.upper), (-54.0, 0.0));
        if f.has_base_joint {
            let q1 = f.limits.get(Joint::Q1);
            assert_eq!((q1.lower, q1.upper), (0.0, 110.0));
        }
        assert_eq!(f.limits.q34_abs_max, FRAC_PI_2);
        // PAPER-NOTES item 10: geared torques, N·mm.
        let t = f.tau_max();
        assert_eq!((t[0], t[1], t[2]), (2800.0, 11200.0, 5600.0));
        let masses: Vec<f64> = f.links[2..].iter().map(|l| l.mass_kg).collect();
        assert_eq!(masses, [0.408, 0.073, 0.081]);
        assert!((f.links[4].com_mm - Vec3::new(-124.0, 0.0, 0.0)).norm() < 1e-9);
    }
    // Reconstructed layout: fingers 0 and 3 at x = +88, 1 and 2 at x = −88; 0/1 face −X/+X.
    let x = |i: usize| hand.finger(i).base_in_hand.translation.vector.x;
    assert_eq!([x(0), x(1), x(2), x(3)], [88.0, -88.0, -88.0, 88.0]);
    let z5_hand = |i: usize| {
        let f = hand.finger(i);
        f.vector_to_hand(&f.fk(&FingerJoints::default()).z5)
    };
    assert!((z5_hand(0) - Vec3::new(-1.0, 0.0, 0.0)).norm() < 1e-12);
    assert!((z5_hand(1) - Vec3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
    assert!((z5_hand(2) - Vec3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
    assert!((z5_hand(3) - Vec3::new(-1.0, 0.0, 0.0)).norm() < 1e-12);
}

/// The Example 3 start of `config/objects/door_mirror.toml` (PAPER-NOTES items 18–20: object
/// axes parallel to the hand's, p_m = (10, 340, 63) mm, q_s = 0, θ̄ = 30°) is reachable by every finger with the
/// reconstructed layout: the layout was chosen for this, so it is a regression test of it.
#[test]
fn example3_initial_contacts_are_reachable() {
    let hand = &fixture().hand;
    let mirror = ffgrasp::ObjectModel::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/config/objects/door_mirror.toml"
    ))
    .unwrap();
    let start = mirror
        .initial
        .expect("the door mirror has an [initial] grasp");
    let pose = &start.pose;
    assert_eq!(pose.p_m, Vec3::new(10.0, 340.0, 63.0));
    for c in &start.contacts {
        let f = hand.finger(c.finger);
        let p_hand = pose.p_m + pose.r_hm * c.point;
        let sols = f
            .ik(
                0.0,
                &f.point_to_base(&p_hand),
                &f.vector_to_base(&(pose.r_hm * c.normal)),
                ffkin::DEFAULT_THETA_BAR_RAD,
            )
            .unwrap_or_else(|e| panic!("finger {}: {e}", c.finger));
        for q in sols.as_slice() {
            assert!((f.point_to_hand(&f.fk(q).p) - p_hand).norm() < 1e-9);
        }
    }
}

#[test]
fn f_max_is_infinite_when_no_joint_resists() {
    // All joints 0: a force along Z at the fingertip passes through the q2 axis and is
    // perpendicular to the planes of motion of q3, q4, q5 (the ball screw of q1 takes it).
    let f = fixture().hand.finger(0);
    let limit = f.max_force(&FingerJoints::default(), &Vec3::new(0.0, 0.0, -1.0));
    assert!(limit.f_max_n.is_infinite() && limit.limiting_joint.is_none());
    let zero = max_force_along(&ffkin::Mat3x4::zeros(), &Vec3::x(), &f.tau_max());
    assert!(zero.f_max_n.is_infinite());
    let none = max_force_along(
        &joints_2_to_5(&f.jacobian(&FingerJoints::default())),
        &Vec3::zeros(),
        &f.tau_max(),
    );
    assert!(none.f_max_n.is_infinite());
}

#[test]
fn theorem1_edge_cases() {
    let f = fixture().hand.finger(0);
    // n along ±Y: every q2 works (the pad turns by q34 = ±π/2).
    let iv = f.q2_intervals(&Vec3::y(), 0.3);
    let l = f.limits.get(Joint::Q2);
    assert_eq!(iv.as_slice(), &[(l.lower, l.upper)]);
    // |n_y| > cos θ̄: only the sign condition of eq. (10) remains.
    let n = Vec3::new(-0.3, 0.95, 0.0).normalize();
    let iv = f.q2_intervals(&n, 30f64.to_radians());
    assert!(!iv.is_empty());
    for &(lo, hi) in iv.as_slice() {
        for t in [0.0, 0.5, 1.0] {
            let q2 = lo + t * (hi - lo);
            assert!(n.x * q2.cos() + n.z * q2.sin() <= 1e-12);
        }
    }
    // θ̄ = 0: the pad must face n exactly: l2 = 1, a single q2 (the interval collapses).
    let n = Vec3::new(-1.0, 0.0, 0.0);
    let iv = f.q2_intervals(&n, 0.0);
    assert_eq!(iv.as_slice().len(), 1);
    let (lo, hi) = iv.as_slice()[0];
    assert!((hi - lo).abs() < 1e-6 && lo.abs() < 1e-6, "{lo} {hi}");
    // A normal the standard finger 0 cannot face at any q2 within its range: +X.
    assert!(f.q2_intervals(&Vec3::x(), 0.5).is_empty());
    let _ = PI;
}

#[test]
fn ik_reasons_are_specific() {
    use ffkin::IkError;
    let f = fixture().hand.finger(0);
    let theta = ffkin::DEFAULT_THETA_BAR_RAD;
    let n = Vec3::new(-1.0, 0.0, 0.0);
    assert!(matches!(
        f.ik(0.0, &Vec3::new(0.0, 300.0, 5.0), &n, theta),
        Err(IkError::OutOfReachAxis { .. })
    ));
    assert_eq!(
        f.ik(0.0, &Vec3::new(0.0, 300.0, 20.0), &Vec3::x(), theta),
        Err(IkError::Orientation)
    );
    assert_eq!(
        f.ik(0.0, &Vec3::new(200.0, 300.0, 13.9), &n, theta),
        Err(IkError::OutOfReachPlane)
    );
    assert!(matches!(
        f.ik(0.0, &Vec3::new(0.0, 300.0, 20.0), &Vec3::zeros(), theta),
        Err(IkError::BadNormal)
    ));
    assert!(matches!(
        f.ik(f64::NAN, &Vec3::new(0.0, 300.0, 20.0), &n, theta),
        Err(IkError::BadPoint)
    ));
    // q1 beyond its 110 mm travel: geometry is fine, the limit is not.
    let q = FingerJoints {
        q1: 150.0,
        q2: 0.3,
        q3: 0.2,
        q4: 0.1,
        q5: -20.0,
    };
    let pad = f.fk(&q);
    assert!(matches!(
        f.ik(150.0, &pad.p, &pad.z5, theta),
        Err(IkError::JointLimit {
            joint: Joint::Q1,
            ..
        })
    ));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..config() })]

    /// Every fingertip position that FK reaches with a normal Theorem 1 admits lies in the
    /// reachable area for that normal and height (eq. 29), shifted by q1 (eq. 30).
    /// (Joints are kept 0.5 % of their range inside their limits: at a limit the admissible set
    /// can collapse to a segment, which has no area.)
    #[test]
    fn reachable_area_contains_what_fk_reaches(finger in 0usize..4, unit in [0.005..0.995f64, 0.005..0.995f64, 0.005..0.995f64, 0.005..0.995f64, 0.005..0.995f64], tilt in -0.9..0.9f64) {
        let f = fixture().hand.finger(finger);
        let q = admissible_joints(f, unit);
        prop_assume!(f.within_limits(&q, 0.0) && q.q34().abs() < FRAC_PI_2 - 1e-3);
        let theta = ffkin::DEFAULT_THETA_BAR_RAD;
        let pad = f.fk(&q);
        let n = pad.z5 * (tilt * theta).cos() + pad.y5 * (tilt * theta).sin();
        let (p_hand, n_hand) = (f.point_to_hand(&pad.p), f.vector_to_hand(&n));
        let area = f.reachable_area(&n_hand, p_hand.y, theta);
        let shift = ffkin::Vec2::new(0.0, if f.has_base_joint { q.q1 } else { 0.0 });
        let point = ffkin::Vec2::new(p_hand.x, p_hand.z);
        let inside = area.iter().any(|poly| poly.translated(&shift).contains(&point, 1.0));
        prop_assert!(inside, "{:?} not in the {} polygons of finger {}", point, area.len(), finger);
    }
}

/// The other way round: points inside the polygons are reachable by IK (the polygons are hulls
/// of sampled segments, so allow a small fraction of misses at their edges).
#[test]
fn reachable_area_points_are_reachable() {
    let hand = &fixture().hand;
    let theta = ffkin::DEFAULT_THETA_BAR_RAD;
    let normals = [
        Vec3::new(-0.99, 0.02, 0.12),
        Vec3::new(0.99, 0.06, 0.01),
        Vec3::new(0.44, 0.11, 0.89),
        Vec3::new(-0.75, 0.01, 0.66),
    ];
    for (i, n) in normals.iter().enumerate() {
        let f = hand.finger(i);
        let n = n.normalize();
        let area = f.reachable_area(&n, 310.0, theta);
        assert!(!area.is_empty(), "finger {i} has no reachable area");
        let (mut hits, mut total) = (0, 0);
        for poly in &area {
            let c = poly.vertices.iter().sum::<ffkin::Vec2>() / poly.vertices.len() as f64;
            let p_base = f.point_to_base(&Vec3::new(c.x, 310.0, c.y));
            total += 1;
            if f.ik(0.0, &p_base, &f.vector_to_base(&n), theta).is_ok() {
                hits += 1;
            }
        }
        assert!(
            hits as f64 >= 0.95 * total as f64,
            "finger {i}: {hits} of {total}"
        );
    }
}

proptest! {
    #![proptest_config(config())]

    /// The force controller's IK with q3 + q4 held (eq. 50) inverts FK.
    #[test]
    fn fixed_q34_ik_inverts_fk(finger in 0usize..4, unit in unit5()) {
        let f = fixture().hand.finger(finger);
        let q = admissible_joints(f, unit);
        prop_assume!(f.within_limits(&q, 0.0));
        let p = f.fingertip(&q);
        let got = f.ik_fixed_q34(q.q1, &p, q.q34(), &q).map_err(|e| TestCaseError::fail(format!("{e}")))?;
        prop_assert!((f.fingertip(&got) - p).norm() < 1e-7);
        prop_assert!((got.q34() - q.q34()).abs() < 1e-12);
        prop_assert!(got.to_array().iter().zip(q.to_array()).all(|(a, b)| (a - b).abs() < 1e-6), "{got:?} vs {q:?}");
    }
}

proptest! {
    #![proptest_config(config())]

    /// The force lever is the least singular value of the revolute columns (joints 2..4) of
    /// the generic chain's finite-difference Jacobian, and no force of 1 N gives less torque.
    #[test]
    fn force_lever_is_the_least_singular_value(finger in 0usize..4, unit in unit5(),
                                               dir in [-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64]) {
        let fx = fixture();
        let f = fx.hand.finger(finger);
        let q = joints_in_range(f, unit).to_array();
        let revolute = chain_jacobian(finger, q).fixed_columns::<3>(1).into_owned();
        let reference = revolute.svd(false, false).singular_values.min();
        let j = joints_2_to_5(&f.jacobian(&FingerJoints::from_array(q)));
        let lever = ffkin::force_lever_mm(&j);
        prop_assert!((lever - reference).abs() < 1e-5 * (1.0 + reference), "{lever} vs {reference}");
        let n = Vec3::from(dir);
        prop_assume!(n.norm() > 1e-3);
        let torque = j.fixed_columns::<3>(0).transpose() * n.normalize();
        prop_assert!(torque.norm() >= lever - 1e-9);
    }
}
