//! A second LP method for the tests: a dense two-phase simplex with Bland's rule, written
//! separately from the code under test, and the paper's printed LP built from scratch.

#![allow(dead_code)]
// A textbook tableau reads best with row and column indices.
#![allow(clippy::needless_range_loop)]

use ffgrasp::{ConstraintPolyhedron, ObjectModel, Plan};
use ffkin::{HandModel, Vec3, joints_2_to_5};

/// min cᵀx s.t. A·x = b, x ≥ 0 (dense, two phases, Bland's rule against cycling).
/// `None` when infeasible; panics when unbounded (the grasp LP is bounded).
pub fn simplex(a: &[Vec<f64>], b: &[f64], c: &[f64]) -> Option<(f64, Vec<f64>)> {
    let m = a.len();
    let n = c.len();
    let width = n + m + 1;
    let rhs = n + m;
    let mut t = vec![vec![0.0; width]; m];
    for i in 0..m {
        let sign = if b[i] < 0.0 { -1.0 } else { 1.0 };
        for j in 0..n {
            t[i][j] = sign * a[i][j];
        }
        t[i][n + i] = 1.0;
        t[i][rhs] = sign * b[i];
    }
    let mut basis: Vec<usize> = (n..n + m).collect();
    // Pivot tolerances scale with the coefficients, not with the right-hand side (a 10 kN
    // force cap in b must not hide a 1e-8 coefficient).
    let scale = t
        .iter()
        .flat_map(|r| r[..rhs].iter())
        .fold(1.0f64, |s, v| s.max(v.abs()));
    let eps = 1e-11 * scale;

    let pivot = |t: &mut Vec<Vec<f64>>, obj: &mut Vec<f64>, r: usize, col: usize| {
        let p = t[r][col];
        for v in t[r].iter_mut() {
            *v /= p;
        }
        let row = t[r].clone();
        for (i, ti) in t.iter_mut().enumerate() {
            if i != r && ti[col] != 0.0 {
                let f = ti[col];
                for (v, rv) in ti.iter_mut().zip(&row) {
                    *v -= f * rv;
                }
            }
        }
        let f = obj[col];
        for (v, rv) in obj.iter_mut().zip(&row) {
            *v -= f * rv;
        }
    };
    let run =
        |t: &mut Vec<Vec<f64>>, obj: &mut Vec<f64>, basis: &mut Vec<usize>, allowed: usize| loop {
            let Some(col) = (0..allowed).find(|&j| obj[j] < -eps) else {
                return;
            };
            let mut best: Option<(f64, usize)> = None;
            for i in 0..m {
                if t[i][col] > eps {
                    let ratio = t[i][rhs] / t[i][col];
                    let better = match best {
                        None => true,
                        Some((br, bi)) => {
                            ratio < br - 1e-14 * scale
                                || (ratio <= br + 1e-14 * scale && basis[i] < basis[bi])
                        }
                    };
                    if better {
                        best = Some((ratio, i));
                    }
                }
            }
            let (_, r) = best.expect("the LP is unbounded");
            pivot(t, obj, r, col);
            basis[r] = col;
        };

    // Phase 1: minimise the sum of the artificials.
    let mut obj = vec![0.0; width];
    for i in 0..m {
        for j in 0..n {
            obj[j] -= t[i][j];
        }
        obj[rhs] -= t[i][rhs];
    }
    run(&mut t, &mut obj, &mut basis, n);
    if -obj[rhs] > 1e-8 * scale {
        return None;
    }
    for i in 0..m {
        if basis[i] >= n {
            if let Some(j) = (0..n).find(|&j| t[i][j].abs() > eps) {
                let mut dummy = vec![0.0; width];
                pivot(&mut t, &mut dummy, i, j);
                basis[i] = j;
            }
        }
    }
    // Phase 2.
    let mut obj = vec![0.0; width];
    obj[..n].copy_from_slice(c);
    for i in 0..m {
        let cb = if basis[i] < n { c[basis[i]] } else { 0.0 };
        if cb != 0.0 {
            for j in 0..width {
                obj[j] -= cb * t[i][j];
            }
        }
    }
    run(&mut t, &mut obj, &mut basis, n);
    let mut x = vec![0.0; n];
    for i in 0..m {
        if basis[i] < n {
            x[basis[i]] = t[i][rhs];
        }
    }
    let value = c.iter().zip(&x).map(|(a, b)| a * b).sum();
    Some((value, x))
}

fn cross_matrix(p: &Vec3) -> [[f64; 3]; 3] {
    [[0.0, -p.z, p.y], [p.z, 0.0, -p.x], [-p.y, p.x, 0.0]]
}

/// The LP as the paper prints it (eq. 26 with G about the frame origin, eq. 34–36 with the
/// given unit rows), solved by [`simplex`]: max t, or `None` when infeasible.
pub fn printed_lp_max_t(
    points: &[Vec3],
    com: &Vec3,
    weight: &Vec3,
    polyhedra: &[ConstraintPolyhedron],
) -> Option<f64> {
    solve_printed_lp(points, com, weight, polyhedra).map(|answer| {
        assert!(
            !answer.box_binds,
            "the box binds: the printed LP would be unbounded"
        );
        answer.t
    })
}

/// An optimum of the printed LP by the dense tableau.
struct PrintedAnswer {
    /// max t, N.
    t: f64,
    /// The contact forces at the optimum, N.
    forces: Vec<Vec3>,
    /// A variable reached half the box that no optimum of a bounded LP reaches: the tableau
    /// drifted (or the polyhedra are unbounded).
    box_binds: bool,
}

fn solve_printed_lp(
    points: &[Vec3],
    com: &Vec3,
    weight: &Vec3,
    polyhedra: &[ConstraintPolyhedron],
) -> Option<PrintedAnswer> {
    let nc = points.len();
    let nf = 3 * nc;
    let m_ineq: usize = polyhedra.iter().map(|p| p.len()).sum();
    // A box x_j ≤ BOX on f± and t± that never binds at the optimum (the polyhedra are
    // bounded, and checked below): it keeps the dense tableau from declaring a numerically
    // drifted column unbounded.
    const BOX: f64 = 1.0e6;
    let n_box = 2 * nf + 2;
    // x = (f⁺ (nf), f⁻ (nf), t⁺, t⁻, slacks (m_ineq), box slacks (n_box)).
    let n = 2 * nf + 2 + m_ineq + n_box;
    let mut a = Vec::new();
    let mut b = Vec::new();
    // Force rows: Σ f_i = −W; moment rows: Σ p_i × f_i = −p_m × W.
    let mw = com.cross(weight);
    for r in 0..6 {
        let mut row = vec![0.0; n];
        for (i, p) in points.iter().enumerate() {
            let s = cross_matrix(p);
            for c in 0..3 {
                let g = if r < 3 {
                    if r == c { 1.0 } else { 0.0 }
                } else {
                    s[r - 3][c]
                };
                row[3 * i + c] = g;
                row[nf + 3 * i + c] = -g;
            }
        }
        a.push(row);
        b.push(if r < 3 { -weight[r] } else { -mw[r - 3] });
    }
    let mut slack = 2 * nf + 2;
    for (i, poly) in polyhedra.iter().enumerate() {
        for l in 0..poly.len() {
            let mut row = vec![0.0; n];
            for c in 0..3 {
                row[3 * i + c] = poly.a(l)[c];
                row[nf + 3 * i + c] = -poly.a(l)[c];
            }
            row[2 * nf] = 1.0;
            row[2 * nf + 1] = -1.0;
            row[slack] = 1.0;
            slack += 1;
            a.push(row);
            b.push(poly.b(l));
        }
    }
    for j in 0..n_box {
        let mut row = vec![0.0; n];
        row[j] = 1.0;
        row[2 * nf + 2 + m_ineq + j] = 1.0;
        a.push(row);
        b.push(BOX);
    }
    let mut c = vec![0.0; n];
    c[2 * nf] = -1.0;
    c[2 * nf + 1] = 1.0;
    simplex(&a, &b, &c).map(|(v, x)| {
        let free = |j: usize| x[j] - x[nf + j];
        let largest = (0..nf)
            .map(free)
            .chain([x[2 * nf] - x[2 * nf + 1]])
            .map(f64::abs)
            .fold(0.0, f64::max);
        PrintedAnswer {
            t: -v,
            forces: (0..nc)
                .map(|i| Vec3::new(free(3 * i), free(3 * i + 1), free(3 * i + 2)))
                .collect(),
            box_binds: largest >= 0.5 * BOX,
        }
    })
}

/// [`printed_lp_max_t`], and whether the dense tableau's own answer satisfies the printed
/// constraints (equilibrium and every row a·f + t ≤ b) to `tol` relative to the data and
/// stays inside the box: a tableau without refactorisation loses digits on ill-conditioned
/// draws (10 kN caps beside 10 N ones), and then its optimum is no reference.
pub fn printed_lp_max_t_checked(
    points: &[Vec3],
    com: &Vec3,
    weight: &Vec3,
    polyhedra: &[ConstraintPolyhedron],
    tol: f64,
) -> Option<(f64, bool)> {
    let PrintedAnswer {
        t,
        forces,
        box_binds,
    } = solve_printed_lp(points, com, weight, polyhedra)?;
    let mut sum = -*weight;
    let mut moment = -com.cross(weight);
    let mut scale: f64 = weight.norm().max(1.0);
    let mut ok = !box_binds;
    for (i, (p, poly)) in points.iter().zip(polyhedra).enumerate() {
        let f = forces[i];
        sum -= f;
        moment -= p.cross(&f);
        scale = scale.max(f.norm());
        for l in 0..poly.len() {
            ok &= poly.a(l).dot(&f) + t <= poly.b(l) + tol * (1.0 + poly.b(l).abs());
        }
    }
    ok &= sum.norm() <= tol * scale && moment.norm() <= tol * scale * 100.0;
    Some((t, ok))
}

#[test]
fn simplex_solves_a_textbook_lp() {
    // max 3x + 5y s.t. x ≤ 4, 2y ≤ 12, 3x + 2y ≤ 18 → 36 at (2, 6).
    let a = vec![
        vec![1.0, 0.0, 1.0, 0.0, 0.0],
        vec![0.0, 2.0, 0.0, 1.0, 0.0],
        vec![3.0, 2.0, 0.0, 0.0, 1.0],
    ];
    let (v, x) = simplex(&a, &[4.0, 12.0, 18.0], &[-3.0, -5.0, 0.0, 0.0, 0.0]).unwrap();
    assert!((v + 36.0).abs() < 1e-12 && (x[0] - 2.0).abs() < 1e-12 && (x[1] - 6.0).abs() < 1e-12);
    // x + y = 1, x + y = 2: infeasible.
    assert!(simplex(&[vec![1.0, 1.0], vec![1.0, 1.0]], &[1.0, 2.0], &[0.0, 0.0]).is_none());
}
/// Every constraint of the optimal grasp, recomputed without the planner.
pub fn check_plan_independently(hand: &HandModel, obj: &ObjectModel, plan: &Plan) {
    let e = &plan.optimal;
    let pose = &e.config.pose;
    assert!(e.v > 0.0);
    let weight = obj.gravity_hand_mps2 * obj.mass_kg;
    let mut total = weight;
    let mut moment = Vec3::zeros();
    for i in 0..4 {
        let f = hand.finger(i);
        let q = &e.q[i];
        let c = &e.config.contacts[i];
        // The contact in the hand frame is the object's point moved by the pose (eq. 23).
        let p_hand = pose.p_m + pose.r_hm * c.point;
        let n_hand = pose.r_hm * c.normal;
        assert!((p_hand - e.contacts_hand[i]).norm() < 1e-9);
        // IK reproduces the contact, the joints are within limits, q1 is the planned q_s.
        let pad = f.fk(q);
        assert!(
            (f.point_to_hand(&pad.p) - p_hand).norm() < 1e-6,
            "finger {i} misses its contact"
        );
        assert!(
            f.within_limits(q, 1e-9),
            "finger {i} outside its limits: {q:?}"
        );
        if i < 2 {
            assert_eq!(q.q1, pose.q_s_mm[i]);
        }
        // Theorem 1: the pad's long side normal to n, its normal within θ̄.
        let n_base = f.vector_to_base(&n_hand);
        assert!(pad.x5.dot(&n_base).abs() < 1e-9);
        assert!(pad.z5.dot(&n_base) >= obj.theta_bar.cos() - 1e-9);
        // The contact lies on the mesh.
        let off = obj.distance_to_surface(&c.point).unwrap();
        assert!(
            off < 0.2,
            "{}: finger {i}'s contact is {off} mm off the surface",
            obj.name
        );
        // The force: inside the Coulomb cone and within every joint's limit (τ = Jᵀf).
        let force = e.forces[i];
        let fn_ = force.dot(&n_hand);
        assert!(
            fn_ > 0.0 && (force - n_hand * fn_).norm() <= obj.mu * fn_ + 1e-6,
            "finger {i} slips"
        );
        let tau = joints_2_to_5(&f.jacobian(q)).tr_mul(&f.vector_to_base(&force));
        for k in 0..4 {
            assert!(
                tau[k].abs() <= f.tau_max()[k] * (1.0 + 1e-9),
                "finger {i} joint {} over its limit",
                k + 2
            );
        }
        total += force;
        moment += (p_hand - pose.p_m).cross(&force);
    }
    assert!(
        total.norm() < 1e-6,
        "forces do not balance the weight: {total}"
    );
    assert!(moment.norm() < 1e-4, "moments do not balance: {moment}");
    // The LP kept with the plan is the optimum's: its contacts and the polyhedra in which the
    // optimal forces keep exactly the least distance d_min (eq. 34–36), and, with an
    // estimator model, every true force the estimate can stand for (the vertices of each
    // contact's error zonotope, `ffgrasp::uncertainty`) the robust margin V.
    let lp = &plan.optimum_lp;
    let (mut least, mut least_true) = (f64::INFINITY, f64::INFINITY);
    for i in 0..4 {
        assert_eq!(lp.contacts[i].point, e.contacts_hand[i]);
        let p = &lp.polyhedra[i];
        let g = lp.contacts[i].uncertainty.generators();
        for l in 0..p.len() {
            least = least.min(p.b(l) - p.a(l).dot(&e.forces[i]));
            for signs in 0..1u32 << g.len() {
                let err: Vec3 = g
                    .iter()
                    .enumerate()
                    .map(|(k, g)| if signs & (1 << k) != 0 { *g } else { -*g })
                    .sum();
                least_true = least_true.min(p.b(l) - p.a(l).dot(&(e.forces[i] - err)));
            }
        }
    }
    assert!(
        (least - e.d_min).abs() < 1e-6 * e.d_min.max(1.0),
        "{}: the kept polyhedra give {least}, the plan d_min = {}",
        obj.name,
        e.d_min
    );
    assert!(
        (least_true - e.v).abs() < 1e-6 * e.v.max(1.0),
        "{}: the true forces keep {least_true}, the plan V = {}",
        obj.name,
        e.v
    );
    assert_eq!(e.robust_margin.is_some(), plan_has_estimator(lp));
}

/// True when some contact of the kept LP has an estimate uncertainty.
fn plan_has_estimator(lp: &ffgrasp::OptimumLp) -> bool {
    lp.contacts.iter().any(|c| !c.uncertainty.is_none())
}

/// The planner turns the pad in 5° bins; this much of the face's rim and of the flatness is
/// left to that rounding, mm (11.7 mm from the centre × sin 2.5°, rounded up).
const TURN_BIN_SLACK_MM: f64 = 0.6;

/// Between the planner's cell middles and the grid points here, a meshed curve's facets may
/// turn it this much more, degrees.
const FACET_SLACK_DEG: f64 = 3.0;

/// Every pad of the plan has the part's surface under its face (`ffgrasp::pad_fit`), checked
/// from scratch: the core of the face that the planner's cells span (their middles), shrunk by
/// [`TURN_BIN_SLACK_MM`], laid on each contact's tangent plane with the pad's own X5 from FK,
/// and a ray along the inward normal through each point of an 11 × 7 grid over it tested
/// against every triangle of the mesh (Möller–Trumbore), not parry's tree: the nearest
/// crossing lies within the flatness of the plane, and the circle through each hit, its mirror
/// image's across the face's middle line and the middle line's hit turns at most the bound
/// (+ [`FACET_SLACK_DEG`]) where the hits are.
pub fn check_pads_fit(
    hand: &HandModel,
    obj: &ObjectModel,
    plan: &Plan,
    settings: &ffgrasp::PadFitSettings,
) {
    let (cells, flatness_mm) = (settings.cells, settings.flatness_mm);
    let Some(mesh) = &obj.mesh else { return };
    let v: Vec<Vec3> = mesh
        .vertices()
        .iter()
        .map(|p| Vec3::new(p.x, p.y, p.z))
        .collect();
    let tris: Vec<[Vec3; 3]> = mesh
        .indices()
        .iter()
        .map(|t| t.map(|k| v[k as usize]))
        .collect();
    // The nearest crossing of the ray o + t·d, t ≥ 0.
    let first_hit = |o: Vec3, d: Vec3| -> Option<f64> {
        let mut best: Option<f64> = None;
        for [a, b, c] in &tris {
            let (e1, e2) = (b - a, c - a);
            let p = d.cross(&e2);
            let det = e1.dot(&p);
            if det.abs() < 1e-12 {
                continue;
            }
            let s = o - a;
            let u = s.dot(&p) / det;
            let q = s.cross(&e1);
            let w = d.dot(&q) / det;
            let t = e2.dot(&q) / det;
            if (0.0..=1.0).contains(&u) && w >= 0.0 && u + w <= 1.0 && t >= 0.0 {
                best = Some(best.map_or(t, |b: f64| b.min(t)));
            }
        }
        best
    };
    let e = &plan.optimal;
    for i in 0..4 {
        let f = hand.finger(i);
        let Some(pad) = f.pad else { continue };
        let c = &e.config.contacts[i];
        let n = c.normal.normalize();
        let x5 = e.config.pose.r_hm.inverse() * f.vector_to_hand(&f.fk(&e.q[i]).x5);
        let e1 = (x5 - n * n.dot(&x5)).normalize();
        let e2 = n.cross(&e1);
        let [hx, hy] =
            [0, 1].map(|k| pad.half_size_mm[k] * (1.0 - 1.0 / cells[k] as f64) - TURN_BIN_SLACK_MM);
        let mut offset = [[0.0; 7]; 11];
        let face = |a: usize, b: usize| (hx * (a as f64 / 5.0 - 1.0), hy * (b as f64 / 3.0 - 1.0));
        for (a, row) in offset.iter_mut().enumerate() {
            for (b, cell) in row.iter_mut().enumerate() {
                let (u, w) = face(a, b);
                let clearance = 10.0;
                let o = c.point + e1 * u + e2 * w - n * clearance;
                let off = first_hit(o, n).map(|t| t - clearance);
                assert!(
                    off.is_some_and(|off| off.abs() <= flatness_mm + TURN_BIN_SLACK_MM),
                    "{}: finger {i}'s pad: the surface at ({u:.1}, {w:.1}) mm on its face lies \
                     {off:?} mm off the contact's plane",
                    obj.name
                );
                *cell = off.unwrap_or_default();
            }
        }
        if settings.max_turn_deg >= 90.0 {
            continue;
        }
        // The circle through a hit, its mirror image's and the middle line's between them.
        let turn_deg = |d: f64, sag: f64| -> f64 {
            if sag <= 0.0 {
                return 0.0;
            }
            (d * 2.0 * sag / (d * d + sag * sag))
                .min(1.0)
                .asin()
                .to_degrees()
        };
        for a in 0..11 {
            for b in 0..7 {
                let (u, w) = face(a, b);
                let along = turn_deg(
                    u.abs(),
                    0.5 * (offset[a][b] + offset[10 - a][b]) - offset[5][b],
                );
                let across = turn_deg(
                    w.abs(),
                    0.5 * (offset[a][b] + offset[a][6 - b]) - offset[a][3],
                );
                assert!(
                    along.max(across) <= settings.max_turn_deg + FACET_SLACK_DEG,
                    "{}: finger {i}'s pad: the surface at ({u:.1}, {w:.1}) mm on its face turns \
                     {:.1}° from the contact normal",
                    obj.name,
                    along.max(across)
                );
            }
        }
    }
}

/// No finger's link passes through the part on its approach (`ffgrasp::approach`), checked
/// from scratch: at every millimetre of each finger's approach from the controller's stand-off
/// (`ffkin::Finger::approach_start`, `standoff_mm`) to its contact, no vertex of the part's
/// mesh lies inside a collision shape of the finger's links (each shape's own inside test on
/// every vertex, not parry's).
pub fn check_approach_clear(hand: &HandModel, obj: &ObjectModel, plan: &Plan, standoff_mm: f64) {
    if let Some(what) = approach_meets(hand, obj, plan, standoff_mm) {
        panic!("{what}");
    }
}

/// What [`check_approach_clear`] finds: the first vertex of the part inside a link, named.
pub fn approach_meets(
    hand: &HandModel,
    obj: &ObjectModel,
    plan: &Plan,
    standoff_mm: f64,
) -> Option<String> {
    use ffkin::CollisionShape;
    let mesh = obj.mesh.as_ref()?;
    let e = &plan.optimal;
    let pose = &e.config.pose;
    let vertices: Vec<Vec3> = mesh
        .vertices()
        .iter()
        .map(|p| pose.p_m + pose.r_hm * Vec3::new(p.x, p.y, p.z))
        .collect();
    for i in 0..4 {
        let f = hand.finger(i);
        let (q_pre, standoff) = f.approach_start(
            e.q[i].q1,
            &e.contacts_hand[i],
            &e.normals_hand[i].normalize(),
            &e.q[i],
            standoff_mm,
        );
        let steps = standoff.ceil().max(1.0) as usize;
        for k in 0..=steps {
            let q = ffkin::joint_line(&q_pre, &e.q[i], k as f64 / steps as f64);
            let links = f.link_poses(&q);
            for (link, c) in &f.collisions {
                let to_shape = (f.base_in_hand * links[link.index()] * c.origin).inverse();
                let inside = |v: &Vec3| {
                    let p = (to_shape * nalgebra::Point3::from(*v)).coords;
                    match c.shape {
                        CollisionShape::Box { half_extents_mm: h } => {
                            p.x.abs() < h.x && p.y.abs() < h.y && p.z.abs() < h.z
                        }
                        CollisionShape::Cylinder {
                            radius_mm,
                            half_length_mm,
                        } => p.x.hypot(p.y) < radius_mm && p.z.abs() < half_length_mm,
                        CollisionShape::Sphere { radius_mm } => p.norm() < radius_mm,
                    }
                };
                if let Some(v) = vertices.iter().find(|v| inside(v)) {
                    return Some(format!(
                        "{}: finger {i}'s {link:?} ({}) holds the part's vertex {v:?} {:.1} mm before the contact",
                        obj.name,
                        c.name,
                        standoff * (1.0 - k as f64 / steps as f64)
                    ));
                }
            }
        }
    }
    None
}
