//! The grasp LP against independent references: a KKT certificate on every solve (primal
//! feasibility, dual feasibility, complementary slackness, zero duality gap), a separate dense
//! simplex on the paper's printed LP for random problems, and one test per outcome.

mod support;

use ffgrasp::{
    Contact, EdgeLimit, GraspError, GraspProblem, GraspSettings, GraspSolution, GraspSolver,
    GraspStatus, LpError, disturbance,
};
use ffkin::{Mat3x4, Vec3, Vec4};
use nalgebra::DMatrix;
use proptest::prelude::*;
use support::{printed_lp_max_t, printed_lp_max_t_checked};

/// Checks the KKT conditions of the last solve in Clarabel's convention (min qᵀx,
/// Ax + s = b, s ∈ {0}⁶ × R₊; dual Aᵀz + q = 0, z_ineq ≥ 0), rebuilding A and b from the
/// polyhedra and the contact points as the LP's documentation states.
fn check_certificate(solver: &GraspSolver, problem: &GraspProblem<'_>, sol: &GraspSolution) {
    let lp = solver.lp().unwrap();
    let (x, z) = (lp.primal(), lp.dual());
    let n = problem.contacts.len();
    let r = lp.rows_per_contact();
    let t = x[3 * n];
    assert!((t - sol.d_min).abs() < 1e-12);
    let scale = 1.0 + problem.mass_kg * problem.gravity_mps2.norm() + t.abs();
    let w = problem.gravity_mps2 * problem.mass_kg;
    let f = |i: usize| Vec3::new(x[3 * i], x[3 * i + 1], x[3 * i + 2]);
    // Primal feasibility: equilibrium and every row (padded rows repeat the last facet).
    let total: Vec3 = (0..n).map(f).sum::<Vec3>() + w;
    let moment: Vec3 = (0..n)
        .map(|i| (problem.contacts[i].point - problem.com).cross(&f(i)))
        .sum();
    assert!(
        total.norm() < 1e-6 * scale,
        "force balance off by {}",
        total.norm()
    );
    assert!(
        moment.norm() < 1e-4 * scale,
        "moment balance off by {}",
        moment.norm()
    );
    let mut gap = -t - w.dot(&Vec3::new(z[0], z[1], z[2]));
    let mut sum_z = 0.0;
    let mut stationarity = vec![Vec3::zeros(); n];
    for (i, poly) in solver.polyhedra().iter().enumerate() {
        for l in 0..r {
            let row = l.min(poly.len() - 1);
            let zl = z[6 + i * r + l];
            let slack = poly.b(row) - poly.a(row).dot(&f(i)) - t;
            assert!(
                slack >= -1e-6 * scale,
                "row {l} of contact {i} violated by {}",
                -slack
            );
            assert!(zl >= -1e-9, "negative dual {zl}");
            assert!(
                (slack * zl).abs() < 1e-6 * scale,
                "complementary slackness: {slack} · {zl}"
            );
            sum_z += zl;
            gap += poly.b(row) * zl;
            stationarity[i] += poly.a(row) * zl;
        }
        // Column f_i: force rows, moment rows of S(p_i − p_m), inequality rows.
        let arm = problem.contacts[i].point - problem.com;
        let zm = Vec3::new(z[3], z[4], z[5]);
        // (S(arm)ᵀ zm) = −arm × zm.
        let col = Vec3::new(z[0], z[1], z[2]) - arm.cross(&zm) + stationarity[i];
        assert!(
            col.norm() < 1e-6 * scale,
            "dual stationarity of contact {i} off by {}",
            col.norm()
        );
    }
    assert!((sum_z - 1.0).abs() < 1e-7, "Σz = {sum_z}");
    assert!(gap.abs() < 1e-6 * scale, "duality gap {gap}");
}

fn joint_limit(jac: [f64; 12], tau: [f64; 4]) -> EdgeLimit {
    EdgeLimit::Joints {
        jacobian: Mat3x4::from_column_slice(&jac),
        tau_max: Vec4::from(tau),
    }
}

/// Four fingers around a box of half-size 50 mm, pushing inward (a door-mirror-like grasp).
fn box_contacts(limit: EdgeLimit, mu: f64) -> [Contact; 4] {
    let c = |p: [f64; 3], n: [f64; 3]| Contact {
        point: Vec3::from(p),
        normal: Vec3::from(n),
        tangent: None,
        mu,
        limit,
        uncertainty: Default::default(),
    };
    [
        c([50.0, 10.0, 20.0], [-1.0, 0.0, 0.0]),
        c([-50.0, 10.0, 20.0], [1.0, 0.0, 0.0]),
        c([-40.0, 5.0, -30.0], [0.6, 0.0, 0.8]),
        c([40.0, 5.0, -30.0], [-0.6, 0.0, 0.8]),
    ]
}

/// A contact on the X axis at `x` mm pushing towards the origin (μ 1, a 100 N cap).
fn axial_contact(x: f64) -> Contact {
    Contact {
        point: Vec3::new(x, 0.0, 0.0),
        normal: Vec3::new(-x.signum(), 0.0, 0.0),
        tangent: None,
        mu: 1.0,
        limit: EdgeLimit::Cap(100.0),
        uncertainty: Default::default(),
    }
}

fn solve(problem: &GraspProblem<'_>) -> (GraspSolver, GraspSolution) {
    let mut solver = GraspSolver::new(GraspSettings::default());
    let sol = solver.solve(problem).unwrap();
    (solver, sol)
}

#[test]
fn optimal_with_positive_margin() {
    let contacts = box_contacts(EdgeLimit::Cap(60.0), 1.0);
    let problem = GraspProblem {
        mass_kg: 1.0,
        gravity_mps2: Vec3::new(0.0, -9.81, 0.0),
        com: Vec3::zeros(),
        contacts: &contacts,
    };
    let (solver, sol) = solve(&problem);
    assert_eq!(sol.status, GraspStatus::Optimal);
    assert!(sol.d_min > 0.0 && sol.grasp_ok());
    check_certificate(&solver, &problem, &sol);
    for (f, poly) in sol.forces().iter().zip(solver.polyhedra()) {
        assert!(poly.min_distance(f).1 >= sol.d_min - 1e-6);
    }
    let simplex = printed_lp_max_t(
        &contacts.map(|c| c.point),
        &problem.com,
        &(problem.gravity_mps2 * problem.mass_kg),
        solver.polyhedra(),
    )
    .unwrap();
    assert!(
        (simplex - sol.d_min).abs() < 1e-6 * (1.0 + simplex.abs()),
        "{simplex} vs {}",
        sol.d_min
    );
    // The planner's active-set method answers this problem, with the same optimum.
    let mut fresh = GraspSolver::new(GraspSettings::default());
    let fast = fresh
        .solve_value(&problem)
        .unwrap()
        .expect("a well-posed four-contact LP");
    assert!(
        (fast.d_min - simplex).abs() < 1e-9 * (1.0 + simplex.abs()),
        "{} vs {simplex}",
        fast.d_min
    );
}

#[test]
fn the_active_set_method_declines_what_it_cannot_decide() {
    // Two contacts (not the planner's four), and a rank-deficient equilibrium: Clarabel's.
    let c = axial_contact;
    let two = [c(40.0), c(-40.0)];
    let problem = GraspProblem {
        mass_kg: 1.0,
        gravity_mps2: Vec3::new(0.0, -9.81, 0.0),
        com: Vec3::zeros(),
        contacts: &two,
    };
    let mut solver = GraspSolver::new(GraspSettings::default());
    assert!(solver.solve_value(&problem).unwrap().is_none());
    let collinear = [c(40.0), c(-40.0), c(20.0), c(-20.0)];
    let problem = GraspProblem {
        contacts: &collinear,
        ..problem
    };
    assert!(solver.solve_value(&problem).unwrap().is_none());
}

#[test]
fn optimal_with_negative_margin() {
    // 20 kg against 5 N caps: no force set meets every limit; t < 0 is still the optimum.
    let contacts = box_contacts(EdgeLimit::Cap(5.0), 1.0);
    let problem = GraspProblem {
        mass_kg: 20.0,
        gravity_mps2: Vec3::new(0.0, -9.81, 0.0),
        com: Vec3::zeros(),
        contacts: &contacts,
    };
    let (solver, sol) = solve(&problem);
    assert_eq!(sol.status, GraspStatus::Optimal);
    assert!(sol.d_min < 0.0 && !sol.grasp_ok());
    check_certificate(&solver, &problem, &sol);
    let simplex = printed_lp_max_t(
        &contacts.map(|c| c.point),
        &problem.com,
        &(problem.gravity_mps2 * problem.mass_kg),
        solver.polyhedra(),
    )
    .unwrap();
    assert!((simplex - sol.d_min).abs() < 1e-6 * (1.0 + simplex.abs()));
}

#[test]
fn inconsistent_equilibrium_is_infeasible() {
    // Two contacts on the X axis cannot balance a weight whose line misses that axis.
    let c = axial_contact;
    let contacts = [c(40.0), c(-40.0)];
    let problem = GraspProblem {
        mass_kg: 1.0,
        gravity_mps2: Vec3::new(0.0, -9.81, 0.0),
        com: Vec3::new(0.0, 0.0, 20.0),
        contacts: &contacts,
    };
    let (solver, sol) = solve(&problem);
    assert_eq!(sol.status, GraspStatus::Infeasible);
    assert!(sol.forces().is_empty() && sol.disturbance.is_none() && !sol.grasp_ok());
    assert!(
        printed_lp_max_t(
            &contacts.map(|c| c.point),
            &problem.com,
            &(problem.gravity_mps2 * problem.mass_kg),
            solver.polyhedra()
        )
        .is_none()
    );
}

#[test]
fn rank_deficient_grasp_map_with_consistent_load() {
    // The same two contacts with the centre of mass on their axis: A_e has rank 5, the load is
    // in its range, and the LP is optimal.
    let c = axial_contact;
    let contacts = [c(40.0), c(-40.0)];
    let problem = GraspProblem {
        mass_kg: 1.0,
        gravity_mps2: Vec3::new(0.0, -9.81, 0.0),
        com: Vec3::new(10.0, 0.0, 0.0),
        contacts: &contacts,
    };
    let (solver, sol) = solve(&problem);
    assert_eq!(sol.status, GraspStatus::Optimal);
    check_certificate(&solver, &problem, &sol);
    let simplex = printed_lp_max_t(
        &contacts.map(|c| c.point),
        &problem.com,
        &(problem.gravity_mps2 * problem.mass_kg),
        solver.polyhedra(),
    )
    .unwrap();
    assert!((simplex - sol.d_min).abs() < 1e-6 * (1.0 + simplex.abs()));
    assert!(sol.disturbance.unwrap().xi_eq.is_finite());
}

#[test]
fn zero_mass_gives_internal_forces_only() {
    let contacts = box_contacts(EdgeLimit::Cap(30.0), 0.8);
    let problem = GraspProblem {
        mass_kg: 0.0,
        gravity_mps2: Vec3::new(0.0, -9.81, 0.0),
        com: Vec3::zeros(),
        contacts: &contacts,
    };
    let (solver, sol) = solve(&problem);
    assert_eq!(sol.status, GraspStatus::Optimal);
    let total: Vec3 = sol.forces().iter().sum();
    assert!(total.norm() < 1e-6);
    check_certificate(&solver, &problem, &sol);
}

#[test]
fn equal_caps_with_flat_cap_facets() {
    let contacts = box_contacts(EdgeLimit::Cap(40.0), 0.5);
    let problem = GraspProblem {
        mass_kg: 2.0,
        gravity_mps2: Vec3::new(0.0, -9.81, 0.0),
        com: Vec3::new(0.0, 5.0, 0.0),
        contacts: &contacts,
    };
    let (solver, sol) = solve(&problem);
    for p in solver.polyhedra() {
        assert_eq!(p.len(), 9); // 8 sides + one flat cap
    }
    check_certificate(&solver, &problem, &sol);
}

#[test]
fn re_solving_in_place_equals_a_fresh_solver() {
    let mut reused = GraspSolver::new(GraspSettings::default());
    let limits = [
        joint_limit(
            [
                120.0, 0.0, 10.0, 200.0, -30.0, 40.0, 150.0, 20.0, -10.0, 0.2, 0.9, 0.1,
            ],
            [2800.0, 11200.0, 5600.0, 120.0],
        ),
        EdgeLimit::Cap(50.0),
    ];
    for (step, limit) in limits.iter().cycle().take(6).enumerate() {
        let contacts = box_contacts(*limit, 0.6 + 0.1 * step as f64);
        let problem = GraspProblem {
            mass_kg: 0.5 + step as f64,
            gravity_mps2: Vec3::new(0.0, -9.81, 2.0 * step as f64).normalize() * 9.81,
            com: Vec3::new(step as f64, 0.0, -2.0),
            contacts: &contacts,
        };
        let a = reused.solve(&problem).unwrap();
        check_certificate(&reused, &problem, &a);
        let (_, b) = solve(&problem);
        assert_eq!(a.status, b.status);
        assert!(
            (a.d_min - b.d_min).abs() < 1e-7 * (1.0 + b.d_min.abs()),
            "step {step}: {} vs {}",
            a.d_min,
            b.d_min
        );
    }
}

#[test]
fn bad_problems_are_errors() {
    let contacts = box_contacts(EdgeLimit::Cap(40.0), 0.5);
    let mut solver = GraspSolver::new(GraspSettings::default());
    let p = |mass_kg: f64, contacts: &'static [Contact]| GraspProblem {
        mass_kg,
        gravity_mps2: Vec3::new(0.0, -9.81, 0.0),
        com: Vec3::zeros(),
        contacts,
    };
    let leaked: &'static [Contact] = Box::leak(Box::new(contacts));
    assert_eq!(
        solver.solve(&p(-1.0, leaked)).unwrap_err(),
        GraspError::Mass
    );
    assert_eq!(
        solver.solve(&p(1.0, &[])).unwrap_err(),
        GraspError::ContactCount(0)
    );
    let mut bad = contacts;
    bad[2].mu = -1.0;
    let bad: &'static [Contact] = Box::leak(Box::new(bad));
    assert!(matches!(
        solver.solve(&p(1.0, bad)).unwrap_err(),
        GraspError::Cone { contact: 2, .. }
    ));
    assert!(matches!(
        GraspSettings::builder().edges(2).build(),
        Err(ffgrasp::SettingsError::Edges)
    ));
    let _ = LpError::Numerical;
}

/// ξ and ξ_eq against general dense SVDs and pseudo-inverses of the printed matrices.
#[test]
fn disturbance_matches_dense_linear_algebra() {
    let points =
        box_contacts(EdgeLimit::Cap(1.0), 1.0).map(|c| c.point + Vec3::new(3.0, 300.0, 60.0));
    let com = Vec3::new(5.0, 320.0, 58.0);
    let g = |p: &Vec3| {
        let mut m = DMatrix::zeros(6, 3);
        for i in 0..3 {
            m[(i, i)] = 1.0;
        }
        let s = [[0.0, -p.z, p.y], [p.z, 0.0, -p.x], [-p.y, p.x, 0.0]];
        for r in 0..3 {
            for c in 0..3 {
                m[(3 + r, c)] = s[r][c];
            }
        }
        m
    };
    let mut ae = DMatrix::zeros(6, 12);
    for (i, p) in points.iter().enumerate() {
        ae.view_mut((0, 3 * i), (6, 3)).copy_from(&g(p));
    }
    let gm = g(&com);
    let gp = gm.clone().pseudo_inverse(1e-12).unwrap();
    let svd = (&gp * &ae).svd(true, false);
    let mut sig: Vec<f64> = svd.singular_values.iter().copied().collect();
    sig.sort_by(|a, b| b.total_cmp(a));
    let d = disturbance(&points, &com, 2.5);
    for k in 0..3 {
        assert!(
            (d.sigma[k] - sig[k]).abs() < 1e-8 * sig[0],
            "σ{k}: {} vs {}",
            d.sigma[k],
            sig[k]
        );
    }
    assert!((d.xi - 2.5 * sig[2]).abs() < 1e-8 * sig[0]);
    let b = ae.clone().pseudo_inverse(1e-12).unwrap() * &gm;
    let smax = b.svd(false, false).singular_values.max();
    assert!(
        (d.xi_eq - 2.5 / smax).abs() < 1e-8 * d.xi_eq,
        "ξ_eq {} vs {}",
        d.xi_eq,
        2.5 / smax
    );
    // ξ_eq does not depend on the origin: shift everything.
    let shift = Vec3::new(-100.0, 50.0, 7.0);
    let moved = disturbance(&points.map(|p| p + shift), &(com + shift), 2.5);
    assert!((moved.xi_eq - d.xi_eq).abs() < 1e-9 * d.xi_eq);
    // ξ as printed does (PAPER-NOTES 15).
    assert!((moved.xi - d.xi).abs() > 1e-6 * d.xi);
}

fn random_contact() -> impl Strategy<Value = Contact> {
    (
        [-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64],
        [-0.4..0.4f64, -0.4..0.4f64, -0.4..0.4f64],
        0.3..2.0f64,
        proptest::collection::vec(-250.0..250.0f64, 9),
        [-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64],
        prop_oneof![Just(None), (10.0..80.0f64).prop_map(Some)],
    )
        .prop_map(|(dir, tilt, mu, rev, pris, cap)| {
            let d = Vec3::from(dir);
            let d = if d.norm() < 1e-2 {
                Vec3::x()
            } else {
                d.normalize()
            };
            let point = d * 60.0;
            let normal = (-d + Vec3::from(tilt)).normalize();
            let mut jac = [0.0; 12];
            jac[..9].copy_from_slice(&rev);
            jac[9..].copy_from_slice(&pris);
            let limit = match cap {
                Some(c) => EdgeLimit::Cap(c),
                None => joint_limit(jac, [2800.0, 11200.0, 5600.0, 120.0]),
            };
            Contact {
                point,
                normal,
                tangent: None,
                mu,
                limit,
                uncertainty: Default::default(),
            }
        })
}

/// A draw of the random-problem property test on which Clarabel with the default settings
/// stops with InsufficientProgress: the LP's second solver (more equilibration and
/// regularisation) answers it, with a KKT certificate and the simplex's optimum.
#[test]
fn a_stalled_solve_is_solved_again() {
    let contact = |p: [f64; 3], n: [f64; 3], mu: f64, cap: f64| Contact {
        point: Vec3::from(p),
        normal: Vec3::from(n),
        tangent: None,
        mu,
        limit: EdgeLimit::Cap(cap),
        uncertainty: Default::default(),
    };
    let contacts = [
        contact(
            [44.254644470265404, -7.168890087922865, -39.87647749886753],
            [-0.6463245376462327, 0.29117721862313833, 0.7053229185212095],
            0.48761624742597326,
            13.600111471471518,
        ),
        contact(
            [-0.6172564886982925, -42.46824851313924, 42.3800290544191],
            [0.09724959796921664, 0.8977728112602712, -0.4295887510825385],
            1.63136012559021,
            49.51081194119085,
        ),
        contact(
            [-40.808548515302284, 10.986580952602685, 42.59057885314695],
            [0.7053072493058614, -0.41610852240893903, -0.573929770664712],
            0.9856269927977039,
            77.752362718004,
        ),
    ];
    let g = Vec3::new(0.6582508743209667, -0.4416813476544297, 0.9995979718995601);
    let problem = GraspProblem {
        mass_kg: 1.755695049902672,
        gravity_mps2: g.normalize() * 9.81,
        com: Vec3::new(-8.681920024201242, -9.404545755097628, 5.003704261642875),
        contacts: &contacts,
    };
    let mut solver = GraspSolver::new(GraspSettings::builder().edges(6).build().unwrap());
    let sol = solver.solve(&problem).expect("the second solver answers");
    assert_eq!(sol.status, GraspStatus::Optimal);
    check_certificate(&solver, &problem, &sol);
    let points = contacts.map(|c| c.point);
    let t = printed_lp_max_t(
        &points,
        &problem.com,
        &(problem.gravity_mps2 * problem.mass_kg),
        solver.polyhedra(),
    )
    .expect("feasible");
    assert!(
        (t - sol.d_min).abs() < 1e-6 * (1.0 + t.abs()),
        "simplex {t} vs clarabel {}",
        sol.d_min
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]

    /// Random problems: Clarabel's optimum equals the simplex optimum of the printed LP, and
    /// the certificate holds; infeasible exactly when the simplex says so.
    #[test]
    fn random_problems_match_the_simplex(contacts in proptest::collection::vec(random_contact(), 3..=4),
                                         mass in 0.0..3.0f64,
                                         g in [-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64],
                                         com in [-10.0..10.0f64, -10.0..10.0f64, -10.0..10.0f64],
                                         edges in prop_oneof![Just(4usize), Just(6), Just(8)],
                                         refine in any::<bool>()) {
        let g = Vec3::from(g);
        prop_assume!(g.norm() > 1e-2);
        let problem = GraspProblem { mass_kg: mass, gravity_mps2: g.normalize() * 9.81, com: Vec3::from(com), contacts: &contacts };
        let settings = GraspSettings::builder().edges(edges).iterative_refinement(refine).build().unwrap();
        let mut solver = GraspSolver::new(settings);
        let sol = solver.solve(&problem).unwrap();
        let points: Vec<Vec3> = contacts.iter().map(|c| c.point).collect();
        let checked = printed_lp_max_t_checked(&points, &problem.com, &(problem.gravity_mps2 * mass), solver.polyhedra(), 1e-7);
        // A reference whose own answer breaks the printed constraints lost its digits: such
        // rare ill-conditioned draws are rejected (proptest counts and bounds rejections);
        // Clarabel's KKT certificate is checked on every optimal solve regardless. So is a
        // reference that calls infeasible a problem whose feasible optimum the certificate
        // has just proved (its phase 1 lost the digits: 1 draw in ~5000).
        if sol.status == GraspStatus::Optimal {
            check_certificate(&solver, &problem, &sol);
        }
        prop_assume!(checked.is_none_or(|(_, ok)| ok));
        prop_assume!(checked.is_some() || sol.status != GraspStatus::Optimal);
        let simplex = checked.map(|(t, _)| t);
        match (sol.status, simplex) {
            (GraspStatus::Infeasible, None) => {}
            (GraspStatus::Optimal, Some(t)) => {
                prop_assert!((t - sol.d_min).abs() < 1e-5 * (1.0 + t.abs()), "simplex {} vs clarabel {}", t, sol.d_min);
            }
            // Clarabel's AlmostSolved meets its reduced gap tolerance, 5e-5 relative.
            (GraspStatus::OptimalReducedAccuracy, Some(t)) => {
                prop_assert!((t - sol.d_min).abs() < 1e-4 * (1.0 + t.abs()), "simplex {} vs clarabel {} (reduced accuracy)", t, sol.d_min);
            }
            (status, s) => prop_assert!(false, "clarabel {:?} but simplex {:?}", status, s),
        }
    }

    /// Random four-contact problems: the active-set method of the planner's searches finds the
    /// simplex optimum of the printed LP and Clarabel's, or declines (and Clarabel decides);
    /// its forces balance the load and keep d_min from every plane.
    #[test]
    fn the_active_set_method_matches_the_simplex(contacts in proptest::collection::vec(random_contact(), 4..=4),
                                                 mass in 0.0..3.0f64,
                                                 g in [-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64],
                                                 com in [-10.0..10.0f64, -10.0..10.0f64, -10.0..10.0f64],
                                                 edges in prop_oneof![Just(4usize), Just(6), Just(8)]) {
        let g = Vec3::from(g);
        prop_assume!(g.norm() > 1e-2);
        let problem = GraspProblem { mass_kg: mass, gravity_mps2: g.normalize() * 9.81, com: Vec3::from(com), contacts: &contacts };
        let settings = GraspSettings::builder().edges(edges).build().unwrap();
        let mut solver = GraspSolver::new(settings);
        let sol = solver.solve(&problem).unwrap();
        let fast = solver.solve_value(&problem).unwrap();
        let points: Vec<Vec3> = contacts.iter().map(|c| c.point).collect();
        let weight = problem.gravity_mps2 * mass;
        let checked = printed_lp_max_t_checked(&points, &problem.com, &weight, solver.polyhedra(), 1e-7);
        prop_assume!(checked.is_none_or(|(_, ok)| ok));
        if let Some(opt) = fast {
            let mut total = weight;
            let mut moment = Vec3::zeros();
            for (i, f) in opt.forces.iter().enumerate() {
                total += f;
                moment += (points[i] - problem.com).cross(f);
                let p = &solver.polyhedra()[i];
                for l in 0..p.len() {
                    let d = (p.b(l) - p.a(l).dot(f)) / p.a(l).norm();
                    prop_assert!(d >= opt.d_min - 1e-6 * (1.0 + opt.d_min.abs()), "contact {} plane {}: {} < {}", i, l, d, opt.d_min);
                }
            }
            prop_assert!(total.norm() < 1e-6 * (1.0 + weight.norm()) && moment.norm() < 1e-4 * (1.0 + weight.norm()));
            // The forces just checked are feasible: a reference that calls the problem
            // infeasible lost its digits in phase 1 (1 draw in ~5000), and is no reference.
            prop_assume!(checked.is_some());
            let t = checked.map(|(t, _)| t).expect("assumed above");
            prop_assert!((t - opt.d_min).abs() < 1e-6 * (1.0 + t.abs()), "simplex {} vs active set {}", t, opt.d_min);
            // Clarabel's AlmostSolved meets its reduced gap tolerance, 5e-5 relative.
            let tol = if sol.status == GraspStatus::OptimalReducedAccuracy { 1e-4 } else { 1e-6 };
            prop_assert!((sol.d_min - opt.d_min).abs() < tol * (1.0 + t.abs()), "clarabel {} ({:?}) vs active set {}", sol.d_min, sol.status, opt.d_min);
        }
    }
}

/// The robust margin of `forces` by brute force: the least distance from its plane of every
/// true force f − e, e a vertex of the contact's error zonotope (2^k sign patterns), over
/// every facet. The support function is not used.
fn robust_margin_by_vertices(
    polyhedra: &[ffgrasp::ConstraintPolyhedron],
    contacts: &[Contact],
    forces: &[Vec3],
) -> f64 {
    let mut least = f64::INFINITY;
    for ((p, c), f) in polyhedra.iter().zip(contacts).zip(forces) {
        let g = c.uncertainty.generators();
        for signs in 0..1u32 << g.len() {
            let e: Vec3 = g
                .iter()
                .enumerate()
                .map(|(k, g)| if signs & (1 << k) != 0 { *g } else { -*g })
                .sum();
            least = least.min(p.min_distance(&(f - e)).1);
        }
    }
    least
}

fn random_uncertainty() -> impl Strategy<Value = ffgrasp::ForceUncertainty> {
    proptest::collection::vec([-3.0..3.0f64, -3.0..3.0f64, -3.0..3.0f64], 0..=4).prop_map(|g| {
        let g: Vec<Vec3> = g.into_iter().map(Vec3::from).collect();
        ffgrasp::ForceUncertainty::from_generators(&g).unwrap()
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The LP on the shrunk polyhedra: its optimum is the brute-force robust margin of its
    /// forces (every true force the estimate stands for, at the vertices of its error set),
    /// no lower than the robust margin of the paper's optimal forces measured the same way,
    /// and no higher than the paper's d_min; with no uncertainty it is d_min.
    #[test]
    fn the_robust_margin_is_the_least_margin_of_every_true_force(
        contacts in proptest::collection::vec(random_contact(), 4),
        errors in proptest::collection::vec(random_uncertainty(), 4),
        mass in 0.0..3.0f64,
    ) {
        let robust: Vec<Contact> = contacts
            .iter()
            .zip(&errors)
            .map(|(c, u)| Contact { uncertainty: *u, ..*c })
            .collect();
        fn problem(mass_kg: f64, contacts: &[Contact]) -> GraspProblem<'_> {
            GraspProblem { mass_kg, gravity_mps2: Vec3::new(0.0, 0.0, -9.81), com: Vec3::zeros(), contacts }
        }
        let (paper_solver, paper) = solve(&problem(mass, &contacts));
        prop_assume!(paper.status == GraspStatus::Optimal);
        prop_assert_eq!(paper.robust_margin, paper.d_min);
        let (solver, sol) = solve(&problem(mass, &robust));
        prop_assert_eq!(sol.status, GraspStatus::Optimal);
        let scale = 1.0 + sol.d_min.abs();
        let brute = robust_margin_by_vertices(solver.polyhedra(), &robust, sol.forces());
        prop_assert!((brute - sol.robust_margin).abs() <= 1e-5 * scale,
            "LP {} brute force {}", sol.robust_margin, brute);
        prop_assert!((solver.least_distance(sol.forces()) - sol.d_min).abs() <= 1e-9 * scale);
        let paper_forces_robust =
            robust_margin_by_vertices(paper_solver.polyhedra(), &robust, paper.forces());
        prop_assert!(sol.robust_margin >= paper_forces_robust - 1e-5 * scale);
        prop_assert!(sol.robust_margin <= paper.d_min + 1e-5 * scale);
        prop_assert!(sol.d_min <= paper.d_min + 1e-5 * scale);
    }
}
