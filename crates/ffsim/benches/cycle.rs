//! One simulated bus cycle (4 physics substeps, contact queries against the door mirror's
//! mesh): free fingers, and all four pads pressing on the part.

use criterion::{Criterion, criterion_group, criterion_main};
use ffgrasp::ObjectModel;
use ffipc::{AxisCommand, BusCommand, WIRE_VERSION, axis_index, axis_mode};
use ffkin::{DEFAULT_THETA_BAR_RAD, HandModel};
use ffsim::{Scenario, SimConfig, Simulator};

fn root(p: &str) -> String {
    format!("{}/../../{p}", env!("CARGO_MANIFEST_DIR"))
}

fn cycle(c: &mut Criterion) {
    let object = ObjectModel::load(root("config/objects/door_mirror.toml")).unwrap();
    let hand = HandModel::default_hand();
    let start = object
        .initial
        .expect("the door mirror has an [initial] grasp");
    // The part seated at its hand-written start's pose.
    let mut config = SimConfig::default();
    config.world.seat_position_mm = Some(start.pose.p_m.into());
    let r = nalgebra::UnitQuaternion::from_rotation_matrix(&start.pose.r_hm);
    config.world.seat_rotation_wxyz = [r.w, r.i, r.j, r.k];
    let mut sim = Simulator::new(&config, hand.clone(), &object, Scenario::builtin()).unwrap();
    c.bench_function("sim cycle, free fingers", |b| {
        b.iter(|| {
            sim.advance().unwrap();
            sim.feedback()
        })
    });
    // Every pad 0.5 mm inside the part at Example 3's initial contacts, held in position.
    let mut command = BusCommand {
        version: WIRE_VERSION,
        ..BusCommand::default()
    };
    for (i, contact) in start.contacts.iter().enumerate() {
        let f = hand.finger(i);
        let p_hand = start.pose.p_m + start.pose.r_hm * (contact.point + contact.normal * 0.5);
        let n_hand = start.pose.r_hm * contact.normal;
        let q = f
            .ik_nearest(
                0.0,
                &f.point_to_base(&p_hand),
                &f.vector_to_base(&n_hand),
                DEFAULT_THETA_BAR_RAD,
                &f.middle_joints(),
            )
            .unwrap();
        config.initial_joints[i] = q.to_array();
        for (k, v) in q.to_array().iter().enumerate() {
            if let Some(a) = axis_index(i, k + 1) {
                command.axes[a] = AxisCommand {
                    mode: axis_mode::POSITION,
                    position: *v,
                    ..AxisCommand::default()
                };
            }
        }
    }
    let mut sim = Simulator::new(&config, hand, &object, Scenario::builtin()).unwrap();
    sim.apply(&command);
    for _ in 0..50 {
        sim.advance().unwrap();
    }
    assert_eq!(
        sim.truth().contact_mask,
        0b1111,
        "all four pads press on the part"
    );
    c.bench_function("sim cycle, four pads in contact", |b| {
        b.iter(|| {
            sim.advance().unwrap();
            sim.feedback()
        })
    });
}

criterion_group!(benches, cycle);
criterion_main!(benches);
