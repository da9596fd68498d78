//! The simulator's core is deterministic: the same seed and commands give bit-identical
//! feedback; the seed drives the noise; faults shape the stream as configured.

use ffgrasp::ObjectModel;
use ffipc::{AxisCommand, BusCommand, Frame, WIRE_VERSION, axis_mode, axis_status, fault_kind};
use ffkin::HandModel;
use ffsim::config::FaultConfig;
use ffsim::{Fate, Scenario, SimConfig, Simulator};

fn root(p: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(p)
}

fn simulator(config: &SimConfig) -> Simulator {
    let object = ObjectModel::load(root("config/objects/door_mirror.toml")).unwrap();
    Simulator::new(
        config,
        HandModel::default_hand(),
        &object,
        Scenario::builtin(),
    )
    .unwrap()
}

/// A command stream that moves every joint: torque on q2..q4 and q5, position on q1.
fn command(n: u64, answers: u64) -> BusCommand {
    let mut c = BusCommand {
        version: WIRE_VERSION,
        sequence: n,
        answers_sequence: answers,
        ..BusCommand::default()
    };
    for (a, axis) in c.axes.iter_mut().enumerate() {
        let (_, joint) = ffipc::axis_joint(a).unwrap();
        let phase = (n as f64 * 0.01 + a as f64).sin();
        *axis = if joint == 1 {
            AxisCommand {
                mode: axis_mode::POSITION,
                position: 5.0 + phase,
                ..AxisCommand::default()
            }
        } else {
            AxisCommand {
                mode: axis_mode::TORQUE,
                effort: if joint == 5 {
                    2.0 * phase
                } else {
                    150.0 * phase
                },
                ..AxisCommand::default()
            }
        };
    }
    c
}

fn run(config: &SimConfig, cycles: u64) -> Vec<u8> {
    let mut sim = simulator(config);
    let mut stream = Vec::new();
    let mut fb = sim.feedback();
    for n in 1..=cycles {
        stream.extend_from_slice(fb.as_bytes());
        stream.extend_from_slice(sim.truth().as_bytes());
        assert!(fb.validate().is_ok());
        sim.apply(&command(n, fb.sequence));
        sim.advance().unwrap();
        if let Fate::Dropped = sim.fate() {
            stream.push(0xDD);
        }
        fb = sim.feedback();
    }
    stream
}

#[test]
fn same_seed_and_commands_give_identical_feedback() {
    let config = SimConfig {
        fault: vec![FaultConfig {
            kind: "drop_feedback".into(),
            at_s: 0.1,
            duration_s: 0.1,
            axis: 0,
            value: 0.3,
        }],
        ..SimConfig::default()
    };
    let a = run(&config, 400);
    let b = run(&config, 400);
    assert_eq!(a, b);
    assert!(a.contains(&0xDD), "the drop fault dropped nothing");
    // Another seed changes the noise (and the drops), so the seed is what makes it repeatable.
    let c = run(&SimConfig { seed: 2, ..config }, 400);
    assert_ne!(a, c);
}

#[test]
fn the_open_hand_leaves_the_part_resting_on_its_seat() {
    let mut sim = simulator(&SimConfig::default());
    let p0 = sim.world().unwrap().object.position_mm;
    let q0 = sim.world().unwrap().fingers;
    for _ in 0..1000 {
        sim.advance().unwrap();
    }
    let t = sim.truth();
    assert_eq!(t.contact_mask, 0);
    assert_eq!(t.on_seat, 1);
    assert!((sim.world().unwrap().object.position_mm - p0).norm() < 1e-3);
    for (a, b) in sim.world().unwrap().fingers.iter().zip(&q0) {
        for k in 0..5 {
            assert!(
                (a.q[k] - b.q[k]).abs() < 1e-3,
                "drives hold the initial posture"
            );
        }
    }
    let fb = sim.feedback();
    assert!(fb.validate().is_ok());
    assert!(fb.axes.iter().all(|a| a.status & axis_status::ENABLED != 0));
    assert_eq!(fb.stamp_ns, 1_000_000_000);
}

#[test]
fn faults_shape_the_stream() {
    let mut sim = simulator(&SimConfig::default());
    sim.inject(fault_kind::DEAD_MOTOR, 7, 0.0, 0.0).unwrap();
    sim.inject(fault_kind::FROZEN_ENCODER, 3, 0.0, 0.0).unwrap();
    let mut c = command(1, 1);
    c.axes[3] = AxisCommand {
        mode: axis_mode::TORQUE,
        effort: 500.0,
        ..AxisCommand::default()
    };
    sim.apply(&c);
    sim.advance().unwrap();
    let f1 = sim.feedback();
    for _ in 0..100 {
        sim.advance().unwrap();
    }
    let f2 = sim.feedback();
    assert_eq!(f2.axes[7].status, axis_status::FAULT);
    assert_eq!(f2.axes[7].effort, 0.0);
    assert_eq!(f1.axes[3].position, f2.axes[3].position, "frozen encoder");
    let moving = sim.world().unwrap().fingers[0].q[3];
    assert!(
        (moving - f2.axes[3].position).abs() > 1e-3,
        "the joint itself moved"
    );
    sim.inject(fault_kind::STALLED_BUS, 0, 0.05, 0.0).unwrap();
    assert_eq!(sim.fate(), Fate::Stalled);
    for _ in 0..60 {
        sim.advance().unwrap();
    }
    assert!(
        matches!(sim.fate(), Fate::Publish { .. }),
        "the stall ends after 50 ms"
    );
    sim.clear_faults();
    sim.apply(&c); // a command again: the drives' watchdog (tripped meanwhile) lets go
    sim.advance().unwrap();
    let f3 = sim.feedback();
    assert_ne!(f3.axes[7].status, axis_status::FAULT);
}

#[test]
fn the_drives_watchdog_bounds_the_torques_of_a_silent_master() {
    let config = SimConfig::default();
    let mut sim = simulator(&config);
    let limits = sim.effort_limits();
    let mut c = command(1, 1);
    c.axes[2] = AxisCommand {
        mode: axis_mode::TORQUE,
        effort: 0.9 * limits[2], // finger 0, q3
        ..AxisCommand::default()
    };
    sim.apply(&c);
    let timeout = (config.drives.command_timeout_s / (1.0 / config.bus.rate_hz)) as usize;
    for _ in 0..timeout - 1 {
        sim.advance().unwrap();
    }
    assert!(!sim.watchdog_tripped(), "not before the timeout");
    assert!(sim.truth().applied_effort[2] > 0.85 * limits[2]);
    for _ in 0..5 {
        sim.advance().unwrap();
    }
    assert!(sim.watchdog_tripped());
    let fb = sim.feedback();
    assert!(fb.axes.iter().all(|a| a.status & axis_status::FAULT != 0));
    let bound = config.drives.watchdog_effort_fraction * limits[2];
    assert!(sim.truth().applied_effort[2].abs() <= bound + 1e-9);
    sim.apply(&c);
    sim.advance().unwrap();
    assert!(!sim.watchdog_tripped(), "a command re-arms the drives");
    assert!(sim.feedback().axes[2].status & axis_status::FAULT == 0);
}

#[test]
fn config_ffsim_toml_is_the_defaults_and_unknown_keys_are_refused() {
    let loaded = SimConfig::load(&root("config/ffsim.toml")).unwrap();
    assert_eq!(
        loaded,
        SimConfig::default(),
        "config/ffsim.toml documents the defaults"
    );
    let dir = std::env::temp_dir().join(format!("ffsim_cfg_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[drives]\ngear_ratios = [1, 2, 4, 4, 1]\n").unwrap();
    let e = SimConfig::load(&bad).unwrap_err().to_string();
    assert!(e.contains("gear_ratios"), "{e}");
    std::fs::write(&bad, "[bus]\nrate_hz = 10000.0\n").unwrap();
    let e = SimConfig::load(&bad).unwrap_err().to_string();
    assert!(e.contains("bus.rate_hz"), "{e}");
    std::fs::write(&bad, "[[fault]]\nkind = \"gremlins\"\n").unwrap();
    let e = SimConfig::load(&bad).unwrap_err().to_string();
    assert!(e.contains("fault.kind"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_4_khz_bus_stamps_every_250_us() {
    let config = SimConfig {
        bus: ffsim::config::BusConfig {
            rate_hz: 4000.0,
            ..Default::default()
        },
        ..SimConfig::default()
    };
    let mut sim = simulator(&config);
    let a = sim.feedback();
    sim.advance().unwrap();
    let b = sim.feedback();
    assert_eq!(
        (b.sequence - a.sequence, b.stamp_ns - a.stamp_ns),
        (1, 250_000)
    );
}

/// The door mirror's hand-written start pose, as a `[world]` planned pose.
fn planned(config: &mut SimConfig) -> (ffkin::Vec3, nalgebra::UnitQuaternion<f64>) {
    let object = ObjectModel::load(root("config/objects/door_mirror.toml")).unwrap();
    let pose = object.initial.unwrap().pose;
    let r = nalgebra::UnitQuaternion::from_rotation_matrix(&pose.r_hm);
    config.world.seat_position_mm = Some(pose.p_m.into());
    config.world.seat_rotation_wxyz = [r.w, r.i, r.j, r.k];
    (pose.p_m, r)
}

fn truth_pose(sim: &Simulator) -> (ffkin::Vec3, nalgebra::UnitQuaternion<f64>) {
    let t = sim.truth();
    let [w, x, y, z] = t.object_rotation_wxyz;
    (
        ffkin::Vec3::from(t.object_position_mm),
        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z)),
    )
}

#[test]
fn the_part_lies_at_its_planned_pose_composed_with_the_seat_error() {
    // Nominal: exactly the planned pose, at rest (the seat's sag is below it).
    let mut config = SimConfig::default();
    let (p, r) = planned(&mut config);
    let mut sim = simulator(&config);
    assert!(sim.seated());
    for _ in 0..500 {
        sim.advance().unwrap();
    }
    let (tp, tr) = truth_pose(&sim);
    assert!((tp - p).norm() < 1e-9, "{tp} vs {p}");
    assert!(tr.angle_to(&r) < 1e-12);
    // With an error: offset in Σh, rotated about the planned origin (X, then Y, then Z); a
    // centre of mass off the nominal one and another mass do not move the part's frame.
    config.world.seat_error_mm = [2.0, -1.5, 3.0];
    config.world.seat_error_deg = [1.0, -2.0, 3.0];
    config.world.com_error_mm = [4.0, -3.0, 2.0];
    config.world.mass_scale = 1.1;
    let mut sim = simulator(&config);
    for _ in 0..500 {
        sim.advance().unwrap();
    }
    let (tp, tr) = truth_pose(&sim);
    assert!((tp - (p + ffkin::Vec3::new(2.0, -1.5, 3.0))).norm() < 1e-9);
    let deg = f64::to_radians;
    let error = nalgebra::UnitQuaternion::from_axis_angle(&ffkin::Vec3::z_axis(), deg(3.0))
        * nalgebra::UnitQuaternion::from_axis_angle(&ffkin::Vec3::y_axis(), deg(-2.0))
        * nalgebra::UnitQuaternion::from_axis_angle(&ffkin::Vec3::x_axis(), deg(1.0));
    assert!(tr.angle_to(&(error * r)) < 1e-12);
    // The body's centre of mass is the true one, and its mass the true mass.
    let o = sim.world().unwrap().object;
    let com = tp + tr * ffkin::Vec3::new(4.0, -3.0, 2.0);
    assert!((o.position_mm - com).norm() < 1e-9);
    let nominal = ObjectModel::load(root("config/objects/door_mirror.toml")).unwrap();
    assert!((sim.world().unwrap().body().mass_kg - 1.1 * nominal.mass_kg).abs() < 1e-12);
}

#[test]
fn an_unseated_part_waits_out_of_reach_and_a_seat_puts_it_in_the_hand() {
    let mut config = SimConfig::default();
    let (p, r) = planned(&mut config);
    config.world.seat_position_mm = None;
    config.world.seat_error_mm = [0.0, 0.0, -2.0];
    let mut sim = simulator(&config);
    assert!(!sim.seated());
    assert!(
        (truth_pose(&sim).0 - p).norm() > 1000.0,
        "out of every finger's reach"
    );
    sim.seat((p, r)).unwrap();
    assert!(sim.seated());
    sim.advance().unwrap();
    assert!((truth_pose(&sim).0 - (p - ffkin::Vec3::new(0.0, 0.0, 2.0))).norm() < 1e-9);
    // Once the arm moves, the part is in the hand: no second seat.
    sim.start_scenario();
    assert!(sim.seat((p, r)).is_err());
    // RUN_UNTIL needs a lockstep bus; on one it holds the bus at that time.
    assert!(sim.run_until(1.0).is_err());
    config.bus.mode = ffsim::BusMode::Lockstep;
    let mut sim = simulator(&config);
    sim.run_until(0.005).unwrap();
    assert!(!sim.held());
    for _ in 0..5 {
        sim.advance().unwrap();
    }
    assert!(sim.held());
}

/// The q2 drive of finger 2 moved at a constant speed by its position servo: the effort it
/// measures carries the joint's friction.
fn effort_moving_q2(friction_scale: f64) -> f64 {
    let mut config = SimConfig::default();
    config.world.friction_scale = friction_scale;
    config.drives.effort_noise = [0.0; 5];
    let mut sim = simulator(&config);
    let axis = ffipc::axis_index(2, 2).unwrap();
    let q0 = sim.feedback().axes[axis].position;
    let mut c = BusCommand {
        version: WIRE_VERSION,
        ..BusCommand::default()
    };
    let mut effort = 0.0;
    for n in 0..600u32 {
        for (a, cmd) in c.axes.iter_mut().enumerate() {
            let (i, joint) = ffipc::axis_joint(a).unwrap();
            *cmd = AxisCommand {
                mode: axis_mode::POSITION,
                position: config.initial_joints[i][joint - 1],
                ..AxisCommand::default()
            };
        }
        // 0.2 rad/s.
        c.axes[axis].position = q0 + 0.2e-3 * f64::from(n);
        sim.apply(&c);
        sim.advance().unwrap();
        let fb = sim.feedback();
        if n >= 400 {
            effort += fb.axes[axis].effort / 200.0;
        }
    }
    effort
}

#[test]
fn joint_friction_scales_in_a_moving_joints_effort() {
    let d = ffsim::config::DriveConfig::default();
    // Coulomb + viscous at 0.2 rad/s, in N·mm.
    let friction = d.coulomb_friction[1] + d.viscous_friction[1] * 0.2;
    let e1 = effort_moving_q2(1.0);
    let e2 = effort_moving_q2(2.0);
    let e0 = effort_moving_q2(0.0);
    // Each step of the scale adds the joint's friction to what the drive gives (within the
    // servo's lag: the speed it holds is not exactly the commanded one).
    for (a, b) in [(e0, e1), (e1, e2)] {
        assert!(
            ((b - a).abs() - friction).abs() < 0.2 * friction,
            "{e0} {e1} {e2} N·mm against {friction}"
        );
    }
}

#[test]
fn a_light_small_part_is_integrated_in_shorter_steps() {
    // The door mirror's physics is one step per substep, as it always was; the 33 g clip's
    // fastest mode (its pads and seat, turning it by its 37 mm radius) needs five.
    let step = |path: &str| {
        let object = ObjectModel::load(root(path)).unwrap();
        let mut config = SimConfig::default();
        config.world.seat_position_mm = Some([0.0, 300.0, 50.0]);
        Simulator::new(
            &config,
            HandModel::default_hand(),
            &object,
            Scenario::builtin(),
        )
        .unwrap()
        .world()
        .unwrap()
        .stable_step_s()
    };
    let substep = 1.0 / SimConfig::default().bus.rate_hz / 4.0;
    assert!(step("config/objects/door_mirror.toml") > substep);
    let clip = step("config/catalogue/clip.toml");
    assert!(clip < substep / 4.0 && clip > substep / 5.0, "{clip}");
}

#[test]
fn a_light_part_rests_on_its_seat() {
    // The catalogue's 33 g clip: the seat's damping must stay stable for its mass (at the
    // shipped 0.5 N·s/mm, explicit damping kicked it off the seat within 40 ms).
    let object = ObjectModel::load(root("config/catalogue/clip.toml")).unwrap();
    assert!(object.mass_kg < 0.05);
    let mut config = SimConfig::default();
    config.world.seat_position_mm = Some([9.88, 299.49, 47.82]);
    config.world.seat_rotation_wxyz = [
        std::f64::consts::FRAC_1_SQRT_2,
        -std::f64::consts::FRAC_1_SQRT_2,
        0.0,
        0.0,
    ];
    config.world.seat_error_deg = [1.7, 1.3, 2.2];
    let mut sim = Simulator::new(
        &config,
        HandModel::default_hand(),
        &object,
        Scenario::builtin(),
    )
    .unwrap();
    let (p0, r0) = truth_pose(&sim);
    for _ in 0..1000 {
        sim.advance().unwrap();
    }
    let (p, r) = truth_pose(&sim);
    assert_eq!(sim.truth().on_seat, 1);
    assert!((p - p0).norm() < 1e-6, "moved {}", (p - p0).norm());
    assert!(r.angle_to(&r0) < 1e-9);
}
