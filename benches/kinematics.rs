//! Closed-form kinematics of one finger (targets in DESIGN.md: FK + Jacobian ≤ 60 ns,
//! IK ≤ 150 ns). Run with `cargo bench --bench kinematics`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use ffkin::{DEFAULT_THETA_BAR_RAD, FingerJoints, HandModel};

fn kinematics(c: &mut Criterion) {
    let hand = HandModel::default_hand();
    let finger = hand.finger(0);
    let q = FingerJoints {
        q1: 20.0,
        q2: 0.4,
        q3: 0.3,
        q4: -0.2,
        q5: -10.0,
    };
    let pad = finger.fk(&q);
    let gravity = ffkin::Vec3::new(0.0, 9.81, 0.0);

    c.bench_function("fk_one_finger", |b| b.iter(|| finger.fk(black_box(&q))));
    c.bench_function("fk_and_jacobian_one_finger", |b| {
        b.iter(|| finger.fk_and_jacobian(black_box(&q)))
    });
    c.bench_function("ik_one_finger", |b| {
        b.iter(|| {
            finger.ik(
                black_box(q.q1),
                black_box(&pad.p),
                black_box(&pad.z5),
                DEFAULT_THETA_BAR_RAD,
            )
        })
    });
    c.bench_function("ik_nearest_one_finger", |b| {
        b.iter(|| {
            finger.ik_nearest(
                black_box(q.q1),
                black_box(&pad.p),
                black_box(&pad.z5),
                DEFAULT_THETA_BAR_RAD,
                black_box(&q),
            )
        })
    });
    c.bench_function("f_max_one_finger", |b| {
        b.iter(|| finger.max_force(black_box(&q), black_box(&pad.z5)))
    });
    c.bench_function("gravity_torques_one_finger", |b| {
        b.iter(|| finger.gravity_torques(black_box(&q), black_box(&gravity)))
    });
}

criterion_group!(benches, kinematics);
criterion_main!(benches);
