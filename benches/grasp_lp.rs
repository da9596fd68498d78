//! The grasp-force LP of eq. (34)–(36), 4 contacts, K = 8, on the Example 3 start (target in
//! DESIGN.md: ≤ 100 µs with in-place data updates). Run with `cargo bench --bench grasp_lp`;
//! the run also prints Clarabel's own timers for one in-place solve (where the time goes).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use ffgrasp::{
    ConstraintPolyhedron, Contact, FrictionCone, GraspProblem, GraspSettings, GraspSolver,
    disturbance,
};
use ffkin::{HandModel, Vec3};

/// Example 3's start (`config/objects/door_mirror.toml`, PAPER-NOTES 18–20) with the
/// Jacobians of the hand model.
fn example3() -> (Vec<Contact>, Vec3) {
    let hand = HandModel::default_hand();
    let mirror = ffgrasp::ObjectModel::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/config/objects/door_mirror.toml"
    ))
    .unwrap();
    let start = mirror
        .initial
        .expect("the door mirror has an [initial] grasp");
    let (contacts, _) =
        ffgrasp::grasp_contacts(&hand, &mirror, &ffgrasp::Planner::config_of(&start))
            .expect("Example 3 is reachable");
    (contacts.to_vec(), start.pose.p_m)
}

fn grasp_lp(c: &mut Criterion) {
    let (contacts, com) = example3();
    // Two gravity directions, so that each in-place solve sees new data.
    let gravities = [
        Vec3::new(0.0, 9.81, 0.0),
        Vec3::new(0.0, 9.81 * 0.8, 9.81 * 0.6),
    ];
    let problem = |g: Vec3| GraspProblem {
        mass_kg: 2.32,
        gravity_mps2: g,
        com,
        contacts: &contacts,
    };

    c.bench_function("grasp_lp_fresh_solver", |b| {
        b.iter(|| {
            let mut solver = GraspSolver::new(GraspSettings::default());
            solver.solve(black_box(&problem(gravities[0]))).unwrap()
        })
    });
    let mut solver = GraspSolver::new(GraspSettings::default());
    solver.solve(&problem(gravities[1])).unwrap();
    let mut k = 0;
    c.bench_function("grasp_lp_in_place_update", |b| {
        b.iter(|| {
            k ^= 1;
            solver.solve(black_box(&problem(gravities[k]))).unwrap()
        })
    });
    let refined = GraspSettings::builder()
        .iterative_refinement(true)
        .build()
        .unwrap();
    let mut refined_solver = GraspSolver::new(refined);
    refined_solver.solve(&problem(gravities[1])).unwrap();
    c.bench_function("grasp_lp_in_place_update_refined", |b| {
        b.iter(|| {
            k ^= 1;
            refined_solver
                .solve(black_box(&problem(gravities[k])))
                .unwrap()
        })
    });
    c.bench_function("polyhedra_4_contacts_k8", |b| {
        b.iter(|| {
            contacts
                .iter()
                .map(|ct| {
                    let cone = FrictionCone::new(&ct.normal, None, ct.mu, 8).unwrap();
                    ConstraintPolyhedron::new(black_box(&cone), &ct.limit, 1e4)
                        .unwrap()
                        .len()
                })
                .sum::<usize>()
        })
    });
    let points: Vec<Vec3> = contacts.iter().map(|c| c.point).collect();
    c.bench_function("disturbance_xi", |b| {
        b.iter(|| disturbance(black_box(&points), &com, 10.0))
    });

    // Where the time of one in-place solve goes, by Clarabel's timers.
    let sol = solver.solve(&problem(gravities[0])).unwrap();
    println!(
        "\nin-place solve: {} interior-point iterations, d_min = {:.4} N",
        sol.iterations, sol.d_min
    );
    if let Some(t) = solver
        .lp()
        .and_then(|lp| lp.clarabel())
        .and_then(|s| s.timers.as_ref())
    {
        t.print();
    }
}

criterion_group!(benches, grasp_lp);
criterion_main!(benches);
