//! The full Example 3 plan (the alternating optimisation of §3.4 on the door mirror; target in
//! DESIGN.md: ≤ 100 ms). Run with `cargo bench --bench plan`.

use criterion::{Criterion, criterion_group, criterion_main};
use ffgrasp::{ObjectModel, Planner, PlannerSettings};
use ffkin::HandModel;

fn plan(c: &mut Criterion) {
    let hand = HandModel::default_hand();
    let root = env!("CARGO_MANIFEST_DIR");
    let mirror = ObjectModel::load(format!("{root}/config/objects/door_mirror.toml")).unwrap();
    let mut group = c.benchmark_group("plan");
    group.sample_size(20);
    group.bench_function("door_mirror_example3", |b| {
        b.iter(|| {
            Planner::new(&hand, &mirror, PlannerSettings::default())
                .plan()
                .unwrap()
        })
    });
    group.bench_function("door_mirror_example3_full_pose", |b| {
        b.iter(|| {
            Planner::new(
                &hand,
                &mirror,
                PlannerSettings {
                    full_pose: true,
                    ..PlannerSettings::default()
                },
            )
            .plan()
            .unwrap()
        })
    });
    let mut planner = Planner::new(&hand, &mirror, PlannerSettings::default());
    let config = Planner::config_of(&mirror.initial.expect("the door mirror has [initial]"));
    group.bench_function("one_evaluation_of_v", |b| {
        b.iter(|| planner.evaluate(&config).v)
    });
    group.bench_function("one_score_of_v_active_set", |b| {
        b.iter(|| planner.score(&config).v)
    });
    // Synthesis: each shipped part with its [initial] table removed, planned from its mesh.
    for name in ["door_mirror", "bracket", "cylinder"] {
        let mut bare = ffgrasp::ObjectModel::shipped(name).unwrap().unwrap();
        bare.initial = None;
        group.bench_function(format!("synthesised_{name}"), |b| {
            b.iter(|| {
                Planner::new(&hand, &bare, PlannerSettings::default())
                    .plan()
                    .unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, plan);
criterion_main!(benches);
