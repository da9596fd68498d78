//! Friction cones and constraint polyhedra against independent checks: every vertex on or
//! inside every plane, each facet touched by at least three vertices, and the volume against a
//! triangulation of the hull by parry's convex-hull algorithm.

use std::f64::consts::PI;

use ffgrasp::{ConstraintPolyhedron, EdgeLimit, FacetKind, FrictionCone};
use ffkin::{FingerJoints, HandModel, Mat3x4, Vec3, Vec4, joints_2_to_5};
use proptest::prelude::*;

const TOL: f64 = 1e-9;

/// Volume of the hull of `points` from parry's triangulation (fan from the centroid).
fn parry_volume(points: &[Vec3]) -> f64 {
    use parry3d_f64::math::Vector;
    let pts: Vec<Vector> = points.iter().map(|p| Vector::new(p.x, p.y, p.z)).collect();
    let (verts, tris) = parry3d_f64::transformation::convex_hull(&pts);
    let c = verts.iter().fold(Vector::ZERO, |a, v| a + *v) / verts.len() as f64;
    tris.iter()
        .map(|t| {
            let (a, b, d) = (
                verts[t[0] as usize] - c,
                verts[t[1] as usize] - c,
                verts[t[2] as usize] - c,
            );
            a.dot(b.cross(d)).abs() / 6.0
        })
        .sum()
}

fn check_hull(poly: &ConstraintPolyhedron) -> Result<(), TestCaseError> {
    let k = poly.edges();
    let scale = poly.f_max().iter().fold(0.0f64, |m, f| m.max(*f));
    let tol = 1e-7 * scale;
    let mut vertices: Vec<Vec3> = vec![Vec3::zeros()];
    vertices.extend_from_slice(poly.apexes());
    let (mut sides, mut caps) = (0, 0);
    for l in 0..poly.len() {
        prop_assert!((poly.a(l).norm() - 1.0).abs() < 1e-12, "row {l} not unit");
        let mut on = 0;
        for v in &vertices {
            let d = poly.distance(l, v);
            prop_assert!(d >= -tol, "vertex {v:?} outside facet {l} by {}", -d);
            if d.abs() <= tol {
                on += 1;
            }
        }
        prop_assert!(on >= 3, "facet {l} touches only {on} vertices");
        match poly.kind(l) {
            FacetKind::Friction { .. } => {
                sides += 1;
                prop_assert!(poly.b(l).abs() < 1e-12);
            }
            FacetKind::Limit => {
                caps += 1;
                prop_assert!(poly.b(l) > 0.0);
            }
        }
    }
    prop_assert_eq!(sides, k);
    prop_assert!((1..=k - 2).contains(&caps), "{caps} caps for K = {k}");
    // No two rows describe the same plane (coplanar triangles merged).
    for i in 0..poly.len() {
        for j in i + 1..poly.len() {
            let same = (poly.a(i) - poly.a(j)).norm() < 1e-6
                && (poly.b(i) - poly.b(j)).abs() < 1e-6 * scale;
            prop_assert!(!same, "rows {i} and {j} are one plane");
        }
    }
    let v = poly.volume();
    let reference = parry_volume(&vertices);
    prop_assert!(
        (v - reference).abs() <= 1e-6 * reference,
        "volume {v} vs parry {reference}"
    );
    Ok(())
}

fn unit(v: [f64; 3]) -> Option<Vec3> {
    let v = Vec3::from(v);
    (v.norm() > 1e-2).then(|| v.normalize())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, failure_persistence: None, ..ProptestConfig::default() })]

    /// Random cones, Jacobians and limits: the polyhedron is the exact hull.
    #[test]
    fn polyhedron_is_the_exact_hull(n in [-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64],
                                    mu in 0.1..3.0f64, k in 3usize..=16,
                                    jac in proptest::collection::vec(-300.0..300.0f64, 12),
                                    tau in [500.0..12000.0f64, 500.0..12000.0f64, 500.0..12000.0f64, 20.0..200.0f64]) {
        let Some(n) = unit(n) else { return Ok(()) };
        let cone = FrictionCone::new(&n, None, mu, k).unwrap();
        let jacobian = Mat3x4::from_column_slice(&jac);
        let poly = ConstraintPolyhedron::new(&cone, &EdgeLimit::Joints { jacobian, tau_max: Vec4::from(tau) }, 1e4).unwrap();
        check_hull(&poly)?;
        // Every apex saturates its limiting joint (Theorem 3) or the cap.
        for (kk, apex) in poly.apexes().iter().enumerate() {
            let t = jacobian.tr_mul(apex);
            let max_ratio = (0..4).map(|j| t[j].abs() / tau[j]).fold(0.0f64, f64::max);
            prop_assert!(max_ratio <= 1.0 + 1e-12);
            prop_assert!(max_ratio >= 1.0 - 1e-9 || poly.f_max()[kk] == 1e4);
        }
    }

    /// The cone's edges lie on the Coulomb cone and the given tangent spans the first edge.
    #[test]
    fn cone_edges_lie_on_the_friction_cone(n in [-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64],
                                           t in [-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64],
                                           mu in 0.1..3.0f64, k in 3usize..=32) {
        let (Some(n), Some(t)) = (unit(n), unit(t)) else { return Ok(()) };
        prop_assume!(n.cross(&t).norm() > 1e-3);
        let cone = FrictionCone::new(&n, Some(&t), mu, k).unwrap();
        prop_assert!((cone.tangent_x.dot(&n)).abs() < 1e-12);
        prop_assert!((cone.tangent_y - n.cross(&cone.tangent_x)).norm() < 1e-12);
        for (j, v) in cone.directions().iter().enumerate() {
            let normal_part = v.dot(&n);
            let tangential = (v - n * normal_part).norm();
            prop_assert!((tangential - mu * normal_part).abs() < 1e-12, "edge {j}");
            let angle = 2.0 * PI * j as f64 / k as f64;
            let expected = (n + (cone.tangent_x * angle.cos() + cone.tangent_y * angle.sin()) * mu).normalize();
            prop_assert!((v - expected).norm() < 1e-12);
        }
        // The inscribed cone lies inside the Coulomb cone.
        let mid = (cone.directions()[0] + cone.directions()[1]) * 0.5;
        prop_assert!(cone.coulomb_contains(&mid, 1e-12));
    }
}

#[test]
fn default_tangent_is_the_axis_with_the_smallest_normal_component() {
    let cone = FrictionCone::new(&Vec3::new(0.0, 0.0, -1.0), None, 1.0, 4).unwrap();
    assert_eq!(cone.tangent_x, Vec3::x()); // ties between x and y: the lower index
    assert_eq!(cone.tangent_y, Vec3::new(0.0, -1.0, 0.0));
    let n = Vec3::new(0.9, 0.1, 0.4).normalize();
    let cone = FrictionCone::new(&n, None, 1.0, 4).unwrap();
    let expected = (Vec3::y() - n * n.y).normalize();
    assert!((cone.tangent_x - expected).norm() < 1e-15);
}

#[test]
fn bad_cones_are_refused() {
    use ffgrasp::ConeError;
    assert_eq!(
        FrictionCone::new(&Vec3::zeros(), None, 1.0, 8),
        Err(ConeError::BadNormal)
    );
    assert_eq!(
        FrictionCone::new(&Vec3::z(), None, 0.0, 8),
        Err(ConeError::BadFriction)
    );
    assert_eq!(
        FrictionCone::new(&Vec3::z(), None, f64::NAN, 8),
        Err(ConeError::BadFriction)
    );
    assert_eq!(
        FrictionCone::new(&Vec3::z(), None, 1.0, 2),
        Err(ConeError::BadEdgeCount)
    );
    assert_eq!(
        FrictionCone::new(&Vec3::z(), Some(&Vec3::z()), 1.0, 8),
        Err(ConeError::BadTangent)
    );
}

/// Equal caps on every edge: the K apexes are coplanar and the cap is one flat K-gon facet.
#[test]
fn equal_caps_give_one_flat_cap_facet() {
    for k in [3, 4, 8, 12, 32] {
        let cone = FrictionCone::new(&Vec3::new(0.2, -0.3, 1.0), None, 0.8, k).unwrap();
        let poly = ConstraintPolyhedron::new(&cone, &EdgeLimit::Cap(40.0), 1e4).unwrap();
        assert_eq!(poly.len(), k + 1, "K = {k}");
        let cap = (0..poly.len())
            .find(|&l| poly.kind(l) == FacetKind::Limit)
            .unwrap();
        assert_eq!(poly.apexes_on(cap).count_ones() as usize, k);
        // The cap is perpendicular to n at 40·cos(atan μ).
        assert!((poly.a(cap) - cone.normal).norm() < 1e-9);
        assert!((poly.b(cap) - 40.0 / (1.0 + 0.8f64 * 0.8).sqrt()).abs() < 1e-9);
    }
}

/// The paper's Example 2 (Fig. 12): finger 0, all joints 0, n = (0, 0, −1), μ = 2.86, K = 8,
/// in the hand frame (finger 0's base frame is parallel to it). The true hull has 8 side
/// facets and caps set by q4 (the edges with an X component) and q5 (the two along ±Y).
#[test]
fn example_2_polyhedron() {
    let hand = HandModel::default_hand();
    let f = hand.finger(0);
    let q = FingerJoints::default();
    let jacobian = f.base_rotation() * joints_2_to_5(&f.jacobian(&q));
    let cone = FrictionCone::new(&Vec3::new(0.0, 0.0, -1.0), None, 2.86, 8).unwrap();
    let poly = ConstraintPolyhedron::new(
        &cone,
        &EdgeLimit::Joints {
            jacobian,
            tau_max: f.tau_max(),
        },
        1e4,
    )
    .unwrap();
    let mut vertices = vec![Vec3::zeros()];
    vertices.extend_from_slice(poly.apexes());
    proptest::test_runner::TestRunner::default()
        .run(&Just(()), |_| check_hull(&poly))
        .unwrap();
    // By hand: at q = 0 the Jacobian columns are q2 (Z45, 0, 0) = (−13.9, 0, 0),
    // q3 (X34 + X45, 0, 0) = (281.5, 0, 0), q4 (X45, −Y45, 0) = (220, 24, 0), q5 (0, 1, 0);
    // edge k has v = (2.86·cos(πk/4), −2.86·sin(πk/4), −1)/√(1 + 2.86²).
    let s = (1.0f64 + 2.86 * 2.86).sqrt();
    for (k, (fm, joint)) in poly.f_max().iter().zip(poly.limiting_joints()).enumerate() {
        let angle = PI * k as f64 / 4.0;
        let (vx, vy) = (2.86 * angle.cos() / s, -2.86 * angle.sin() / s);
        let u = [
            13.9 * vx.abs(),
            281.5 * vx.abs(),
            (220.0 * vx + 24.0 * vy).abs(),
            vy.abs(),
        ];
        let tau = [2800.0, 11200.0, 5600.0, 120.0];
        let (mut best, mut best_joint) = (f64::INFINITY, 0);
        for j in 0..4 {
            if u[j] > 1e-12 && tau[j] / u[j] < best {
                best = tau[j] / u[j];
                best_joint = j + 2;
            }
        }
        assert!((fm - best).abs() < 1e-9 * best, "edge {k}: {fm} vs {best}");
        assert_eq!(joint.unwrap().name(), format!("q{best_joint}"));
    }
    // The printed polyhedron (planes through every triple of apexes) would cut this hull:
    // with unequal f_max the true hull has fewer, larger facets.
    assert!(poly.len() < 8 + 56);
    assert!(poly.volume() > 0.0);
}

#[test]
fn min_distance_and_contains_agree() {
    let cone = FrictionCone::new(&Vec3::z(), None, 1.0, 6).unwrap();
    let poly = ConstraintPolyhedron::new(&cone, &EdgeLimit::Cap(10.0), 1e4).unwrap();
    let inside = Vec3::new(0.0, 0.0, 3.0);
    let (l, d) = poly.min_distance(&inside);
    assert!(d > 0.0 && poly.contains(&inside, 0.0));
    assert_eq!(d, poly.distance(l, &inside));
    let outside = Vec3::new(0.0, 0.0, 20.0);
    assert!(poly.min_distance(&outside).1 < 0.0 && !poly.contains(&outside, 1e-9));
    let unresisted = ConstraintPolyhedron::new(
        &cone,
        &EdgeLimit::Joints {
            jacobian: Mat3x4::zeros(),
            tau_max: Vec4::repeat(1.0),
        },
        55.0,
    )
    .unwrap();
    assert!(unresisted.f_max().iter().all(|f| *f == 55.0));
    assert!(unresisted.limiting_joints().iter().all(Option::is_none));
    let _ = TOL;
}
