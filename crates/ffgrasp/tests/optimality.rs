//! Each half-step of the alternating optimisation reaches its sub-problem's optimum: the
//! planner's pose step (eq. 44) and contact step (eq. 45) against an exhaustive search of the
//! same sub-problem written here — a lattice over the feasible region, then local
//! refinement of its best points. V is Clarabel's throughout (the planner's searches compare
//! the active-set LP's values).

use ffgrasp::{Evaluation, GraspConfig, ObjectModel, Planner, PlannerSettings};
use ffkin::{HandModel, Joint};

fn object(name: &str) -> ObjectModel {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/objects");
    ObjectModel::load(dir.join(format!("{name}.toml"))).unwrap()
}

/// V at (p_x, p_z, q01, q11) with the contacts of `base`.
fn v_at(planner: &mut Planner, base: &GraspConfig, x: [f64; 4]) -> Evaluation {
    let mut c = *base;
    c.pose.p_m.x = x[0];
    c.pose.p_m.z = x[1];
    c.pose.q_s_mm = [x[2], x[3]];
    planner.evaluate(&c)
}

/// The exhaustive search of eq. (44) around `current`.
fn exhaustive_pose(planner: &mut Planner, current: &Evaluation) -> (f64, [f64; 4]) {
    let hand = planner.hand();
    let half = planner.settings().pose_half_width_mm;
    let [(lo0, hi0), (lo1, hi1)] = [0, 1].map(|i| {
        let l = hand.finger(i).limits.get(Joint::Q1);
        (l.lower, l.upper)
    });
    let base = current.config;
    let (x0, z0) = (base.pose.p_m.x, base.pose.p_m.z);
    let step = 2.0;
    let q_step = 2.5;
    let n = (half / step).round() as i32;
    let mut lattice: Vec<(f64, [f64; 4])> = Vec::new();

    for i in -n..=n {
        for j in -n..=n {
            let (x, z) = (x0 + f64::from(i) * step, z0 + f64::from(j) * step);
            let mut a = lo0;
            while a <= hi0 + 1e-9 {
                let mut b = lo1;
                while b <= hi1 + 1e-9 {
                    let e = v_at(planner, &base, [x, z, a, b]);
                    if e.v.is_finite() {
                        lattice.push((e.v, [x, z, a, b]));
                    }
                    b += q_step;
                }
                a += q_step;
            }
        }
    }
    lattice.sort_by(|a, b| b.0.total_cmp(&a.0));
    assert!(!lattice.is_empty(), "the lattice found no feasible point");
    // Refinement: a compass search from each of the best lattice points.
    let mut best = (lattice[0].0, lattice[0].1);
    for &(v0, at) in lattice.iter().take(40) {
        let (mut v, mut x) = (v0, at);
        let mut h = 2.0;
        while h >= 0.005 {
            let mut moved = false;
            for d in 0..4 {
                for sgn in [-1.0, 1.0] {
                    let mut y = x;
                    y[d] += sgn * h;
                    let outside = y[2] < lo0
                        || y[2] > hi0
                        || y[3] < lo1
                        || y[3] > hi1
                        || (y[0] - x0).abs() > half
                        || (y[1] - z0).abs() > half;
                    if outside {
                        continue;
                    }
                    let e = v_at(planner, &base, y);
                    if e.v > v {
                        v = e.v;
                        x = y;
                        moved = true;
                    }
                }
            }
            if !moved {
                h *= 0.5;
            }
        }
        if v > best.0 {
            best = (v, x);
        }
    }
    best
}

#[test]
fn the_pose_step_reaches_the_optimum_of_eq_44() {
    let hand = HandModel::default_hand();
    let obj = object("door_mirror");
    let mut planner = Planner::new(&hand, &obj, PlannerSettings::default());
    let start = planner.begin(&obj.initial.unwrap()).unwrap();
    let stepped = planner.pose_step(start);
    let (best, x) = exhaustive_pose(&mut planner, &start);
    println!(
        "door mirror, first pose step: {:.6} N at p_m,xz ({:.3}, {:.3}), q_s ({:.3}, {:.3}); exhaustive {best:.6} N at {x:?}",
        stepped.v,
        stepped.config.pose.p_m.x,
        stepped.config.pose.p_m.z,
        stepped.config.pose.q_s_mm[0],
        stepped.config.pose.q_s_mm[1]
    );
    assert!(
        stepped.v >= best * (1.0 - 1e-3),
        "the pose step reached {} N, the exhaustive search {best} N",
        stepped.v
    );
}

/// The exhaustive search of eq. (45) at `current`'s pose: every combination of `per_area`
/// samples of each contact's search area (a lattice of the product of the four areas, taken
/// evenly from each area's samples), then from the best combinations, and from `current`,
/// best responses — each contact in turn moved to the best of every sample of its area, the
/// others fixed — until none improves, and last every pair of two contacts' best few moves
/// together. V by Clarabel throughout.
fn exhaustive_contacts(
    planner: &mut Planner,
    obj: &ObjectModel,
    current: &Evaluation,
    per_area: usize,
) -> Evaluation {
    let start = obj.initial.unwrap();
    let areas: Vec<Vec<ffgrasp::SurfacePoint>> = start
        .contacts
        .iter()
        .map(|c| obj.search_area(&c.point, c.search_radius_mm))
        .collect();
    let lattice: Vec<Vec<ffgrasp::SurfacePoint>> = areas
        .iter()
        .map(|a| {
            let every = a.len().div_ceil(per_area).max(1);
            a.iter().step_by(every).copied().collect()
        })
        .collect();
    let mut combos: Vec<Evaluation> = Vec::new();
    let sizes: Vec<usize> = lattice.iter().map(Vec::len).collect();
    let total: usize = sizes.iter().product();
    for mut k in 0..total {
        let mut c = current.config;
        for i in 0..4 {
            c.contacts[i] = lattice[i][k % sizes[i]];
            k /= sizes[i];
        }
        let e = planner.evaluate(&c);
        if e.v.is_finite() {
            combos.push(e);
        }
    }
    combos.sort_by(|a, b| b.v.total_cmp(&a.v));
    let moves = |planner: &mut Planner, from: &Evaluation, i: usize| -> Vec<Evaluation> {
        let mut out: Vec<Evaluation> = areas[i]
            .iter()
            .map(|cand| {
                let mut c = from.config;
                c.contacts[i] = *cand;
                planner.evaluate(&c)
            })
            .filter(|e| e.v.is_finite())
            .collect();
        out.sort_by(|a, b| b.v.total_cmp(&a.v));
        out
    };
    let mut best = *current;
    for from in std::iter::once(*current).chain(combos.into_iter().take(8)) {
        let mut here = from;
        loop {
            let before = here.v;
            for i in 0..4 {
                if let Some(e) = moves(planner, &here, i).first() {
                    if e.v > here.v {
                        here = *e;
                    }
                }
            }
            if here.v <= before {
                break;
            }
        }
        if here.v > best.v {
            best = here;
        }
    }
    // Pairs: two contacts moved together among their best single moves.
    let tops: Vec<Vec<Evaluation>> = (0..4).map(|i| moves(planner, &best, i)).collect();
    let base = best;
    for i in 0..4 {
        for j in i + 1..4 {
            for a in tops[i].iter().take(8) {
                for b in tops[j].iter().take(8) {
                    let mut c = base.config;
                    c.contacts[i] = a.config.contacts[i];
                    c.contacts[j] = b.config.contacts[j];
                    let e = planner.evaluate(&c);
                    if e.v > best.v {
                        best = e;
                    }
                }
            }
        }
    }
    best
}

#[test]
fn the_contact_step_reaches_the_optimum_of_eq_45() {
    let hand = HandModel::default_hand();
    for name in ["door_mirror", "bracket", "cylinder"] {
        let obj = object(name);
        let mut planner = Planner::new(&hand, &obj, PlannerSettings::default());
        let start = planner.begin(&obj.initial.unwrap()).unwrap();
        let posed = planner.pose_step(start);
        let stepped = planner.contact_step(posed);
        let reference = exhaustive_contacts(&mut planner, &obj, &posed, 8);
        println!(
            "{name}, first contact step: {:.6} N from {:.6} N; exhaustive {:.6} N",
            stepped.v, posed.v, reference.v
        );
        assert!(
            stepped.v >= reference.v * (1.0 - 1e-3),
            "{name}: the contact step reached {} N, the exhaustive search {} N",
            stepped.v,
            reference.v
        );
    }
}
