//! One control tick in Hold with four fingers (target in DESIGN.md: median ≤ 2 µs, p99.9 ≤
//! 5 µs, no allocation). Run with `cargo bench --bench tick`; besides criterion's estimate it
//! prints the percentiles of 200 000 individually timed ticks.

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use ffctl::{Command, Controller, ControllerConfig, Inputs, Phase, Request};
use ffkin::{HandModel, Vec3};

#[path = "../crates/ffctl/tests/support/mod.rs"]
mod support;

/// A controller holding the door mirror's planned forces on the test plant, and the plant.
fn holding() -> (Controller, support::Plant) {
    let (target, q) = support::door_mirror_target();
    let config = ControllerConfig::default();
    let mut plant = support::plant_for(&target, &q, ffkin::Vec4::zeros());
    let mut ctl = Controller::new(&HandModel::default_hand(), config).unwrap();
    let mut cmd = Command::default();
    let mut request = Request::Grasp(target);
    for _ in 0..20_000 {
        ctl.tick(
            &plant.feedback(),
            &Inputs {
                request,
                gravity_hand: Vec3::new(0.0, 9.81, 0.0),
                bus_silent: false,
            },
            &mut cmd,
        );
        request = Request::None;
        plant.step(&cmd, 1e-3);
        if ctl.status().phase == Phase::Hold {
            break;
        }
    }
    assert_eq!(ctl.status().phase, Phase::Hold);
    (ctl, plant)
}

fn tick(c: &mut Criterion) {
    let (mut ctl, plant) = holding();
    // The plant stands still during the benchmark, so the loops would wind up and leave Hold:
    // every 100 ticks the controller returns to the snapshot (outside the timing).
    let hold = ctl.snapshot();
    let inputs = Inputs {
        request: Request::None,
        gravity_hand: Vec3::new(0.0, 9.81, 0.0),
        bus_silent: false,
    };
    let fb0 = plant.feedback();
    let mut cmd = Command::default();
    c.bench_function("tick_hold_4_fingers", |b| {
        b.iter_custom(|iters| {
            let mut total = std::time::Duration::ZERO;
            let mut done = 0;
            while done < iters {
                ctl.restore(hold);
                let mut fb = fb0;
                let n = (iters - done).min(100);
                let start = Instant::now();
                for _ in 0..n {
                    fb.sequence += 1;
                    fb.stamp_ns += 1_000_000;
                    ctl.tick(black_box(&fb), black_box(&inputs), &mut cmd);
                }
                total += start.elapsed();
                assert_eq!(
                    ctl.status().phase,
                    Phase::Hold,
                    "the benchmark stayed in Hold"
                );
                done += n;
            }
            total
        })
    });

    // Percentiles of single ticks (each timed alone, so they include the clock's own cost).
    let mut samples: Vec<u64> = Vec::with_capacity(200_000);
    let mut fb = fb0;
    for k in 0..200_000 {
        if k % 100 == 0 {
            ctl.restore(hold);
            fb = fb0;
        }
        fb.sequence += 1;
        fb.stamp_ns += 1_000_000;
        let t = Instant::now();
        ctl.tick(black_box(&fb), black_box(&inputs), &mut cmd);
        samples.push(t.elapsed().as_nanos() as u64);
    }
    samples.sort_unstable();
    let p = |q: f64| samples[((samples.len() as f64 - 1.0) * q) as usize];
    println!(
        "tick_hold_4_fingers, 200000 single ticks: p50 {} ns, p99 {} ns, p99.9 {} ns, max {} ns",
        p(0.5),
        p(0.99),
        p(0.999),
        samples[samples.len() - 1]
    );
}

criterion_group!(benches, tick);
criterion_main!(benches);
