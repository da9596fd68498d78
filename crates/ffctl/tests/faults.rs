//! Every fault of the safety supervisor and the sequencer: the right safe state and reason
//! code, the counters, and recovery by ResetFault.

mod support;

use ffctl::{
    Command, Controller, ControllerConfig, DRIVE_FAULT, Feedback, Inputs, Phase, Reason, Request,
    SafeState,
};
use ffkin::{HandModel, Vec3, Vec4};
use support::{Plant, door_mirror_target, plant_for};

const DT: f64 = 1e-3;

fn inputs(request: Request) -> Inputs {
    Inputs {
        request,
        gravity_hand: Vec3::new(0.0, 9.81, 0.0),
        bus_silent: false,
    }
}

fn setup(config: ControllerConfig) -> (Controller, Plant, Command) {
    let (target, q) = door_mirror_target();
    let plant = plant_for(&target, &q, Vec4::zeros());
    (
        Controller::new(&HandModel::default_hand(), config).unwrap(),
        plant,
        Command::default(),
    )
}

fn run(ctl: &mut Controller, plant: &mut Plant, cmd: &mut Command, ticks: usize, request: Request) {
    let mut r = request;
    for _ in 0..ticks {
        ctl.tick(&plant.feedback(), &inputs(r), cmd);
        r = Request::None;
        plant.step(cmd, DT);
        if ctl.status().phase == Phase::Fault {
            return;
        }
    }
}

fn run_until(
    ctl: &mut Controller,
    plant: &mut Plant,
    cmd: &mut Command,
    phase: Phase,
    request: Request,
) {
    let mut r = request;
    for _ in 0..20_000 {
        ctl.tick(&plant.feedback(), &inputs(r), cmd);
        r = Request::None;
        plant.step(cmd, DT);
        if ctl.status().phase == phase || ctl.status().phase == Phase::Fault {
            break;
        }
    }
    assert_eq!(
        ctl.status().phase,
        phase,
        "stopped in {:?} ({:?})",
        ctl.status().phase,
        ctl.status().reason
    );
}

/// Grasps the door mirror's plan on `plant` until the controller holds it.
fn grasp_until_hold(ctl: &mut Controller, plant: &mut Plant, cmd: &mut Command) {
    let (t, _) = door_mirror_target();
    run_until(ctl, plant, cmd, Phase::Hold, Request::Grasp(t));
}

/// The safe state bounds every effort to the configured fraction of the limits.
fn assert_safe(ctl: &Controller, cmd: &Command, reason: Reason) {
    let st = ctl.status();
    assert_eq!(st.phase, Phase::Fault);
    assert_eq!(st.reason, reason);
    assert!(st.counters.faults >= 1);
    let hand = HandModel::default_hand();
    let fraction = ctl.config().safe_effort_fraction;
    for i in 0..4 {
        let limit = hand.finger(i).tau_max() * fraction;
        for k in 0..4 {
            assert!(
                cmd.fingers[i][k + 1].effort.abs() <= limit[k] + 1e-9,
                "finger {i} joint {} beyond the safe bound",
                k + 2
            );
        }
    }
}

/// One more tick in Fault, so that the command is the safe state's.
fn tick_once(ctl: &mut Controller, fb: &Feedback, cmd: &mut Command) {
    ctl.tick(fb, &inputs(Request::None), cmd);
}

#[test]
fn stale_feedback_by_time_stamp_and_by_sequence_gap() {
    let (mut ctl, mut plant, mut cmd) = setup(ControllerConfig::default());
    run(&mut ctl, &mut plant, &mut cmd, 50, Request::None);
    plant.stamp_ns += 50_000_000; // 50 ms of silence > 20 ms timeout
    let fb = plant.feedback();
    ctl.tick(&fb, &inputs(Request::None), &mut cmd);
    tick_once(
        &mut ctl,
        &Feedback {
            sequence: fb.sequence + 1,
            stamp_ns: fb.stamp_ns + 1_000_000,
            ..fb
        },
        &mut cmd,
    );
    assert_safe(&ctl, &cmd, Reason::StaleFeedback);
    assert_eq!(ctl.status().counters.stale_frames, 1);

    let (mut ctl, mut plant, mut cmd) = setup(ControllerConfig::default());
    run(&mut ctl, &mut plant, &mut cmd, 50, Request::None);
    plant.sequence += 10; // ten frames lost
    run(&mut ctl, &mut plant, &mut cmd, 2, Request::None);
    assert_safe(&ctl, &cmd, Reason::StaleFeedback);
    assert_eq!(ctl.status().counters.sequence_gaps, 10);
}

#[test]
fn a_small_gap_is_counted_not_a_fault() {
    let (mut ctl, mut plant, mut cmd) = setup(ControllerConfig::default());
    run(&mut ctl, &mut plant, &mut cmd, 50, Request::None);
    plant.sequence += 2;
    run(&mut ctl, &mut plant, &mut cmd, 50, Request::None);
    assert_eq!(ctl.status().phase, Phase::Idle);
    assert_eq!(ctl.status().counters.sequence_gaps, 2);
}

#[test]
fn a_time_stamp_that_does_not_advance() {
    let (mut ctl, mut plant, mut cmd) = setup(ControllerConfig::default());
    run(&mut ctl, &mut plant, &mut cmd, 20, Request::None);
    let mut fb = plant.feedback();
    fb.stamp_ns -= 1_000_000; // one period back
    ctl.tick(&fb, &inputs(Request::None), &mut cmd);
    tick_once(&mut ctl, &plant.feedback(), &mut cmd);
    assert_safe(&ctl, &cmd, Reason::BadTimestamp);
}

#[test]
fn non_finite_feedback_gravity_or_request() {
    for case in 0..3 {
        let (mut ctl, mut plant, mut cmd) = setup(ControllerConfig::default());
        run(&mut ctl, &mut plant, &mut cmd, 20, Request::None);
        let mut fb = plant.feedback();
        let mut inp = inputs(Request::None);
        match case {
            0 => fb.fingers[2][3].position = f64::NAN,
            1 => inp.gravity_hand.y = f64::INFINITY,
            _ => {
                let (mut t, _) = door_mirror_target();
                t.forces_hand[1].x = f64::NAN;
                inp.request = Request::Grasp(t);
            }
        }
        ctl.tick(&fb, &inp, &mut cmd);
        assert!(
            cmd.fingers
                .iter()
                .flatten()
                .all(|j| j.effort.is_finite() && j.position.is_finite()),
            "case {case}: a non-finite command"
        );
        plant.step(&cmd, DT);
        tick_once(&mut ctl, &plant.feedback(), &mut cmd);
        assert_safe(&ctl, &cmd, Reason::NonFinite);
        assert_eq!(ctl.status().counters.non_finite, 1);
    }
}

#[test]
fn a_drive_fault() {
    let (mut ctl, mut plant, mut cmd) = setup(ControllerConfig::default());
    run(&mut ctl, &mut plant, &mut cmd, 20, Request::None);
    let mut fb = plant.feedback();
    fb.fingers[1][2].status |= DRIVE_FAULT;
    ctl.tick(&fb, &inputs(Request::None), &mut cmd);
    assert_safe(&ctl, &cmd, Reason::DriveFault);
}

#[test]
fn joint_limits_and_the_coupled_limit() {
    let (mut ctl, mut plant, mut cmd) = setup(ControllerConfig::default());
    run(&mut ctl, &mut plant, &mut cmd, 20, Request::None);
    let mut fb = plant.feedback();
    fb.fingers[0][1].position = 2.0; // q2 of finger 0 beyond 90°
    ctl.tick(&fb, &inputs(Request::None), &mut cmd);
    assert_safe(&ctl, &cmd, Reason::JointLimit);

    let (mut ctl, mut plant, mut cmd) = setup(ControllerConfig::default());
    run(&mut ctl, &mut plant, &mut cmd, 20, Request::None);
    let mut fb = plant.feedback();
    fb.fingers[3][2].position = 0.0;
    fb.fingers[3][3].position = 1.64; // q3 + q4 = 1.64 > π/2 + 0.02, q4 within its limits
    ctl.tick(&fb, &inputs(Request::None), &mut cmd);
    assert_safe(&ctl, &cmd, Reason::Q34Limit);
    assert!(ctl.status().counters.limit_violations >= 1);
}

#[test]
fn an_unreachable_target_and_an_abort() {
    let (mut ctl, mut plant, mut cmd) = setup(ControllerConfig::default());
    let (mut t, _) = door_mirror_target();
    t.contacts_hand[2].y += 400.0;
    run(&mut ctl, &mut plant, &mut cmd, 3, Request::Grasp(t));
    assert_safe(&ctl, &cmd, Reason::Unreachable);

    let (mut ctl, mut plant, mut cmd) = setup(ControllerConfig::default());
    let (t, _) = door_mirror_target();
    run(&mut ctl, &mut plant, &mut cmd, 100, Request::Grasp(t));
    assert_eq!(ctl.status().phase, Phase::Preshape);
    run(&mut ctl, &mut plant, &mut cmd, 3, Request::Abort);
    assert_safe(&ctl, &cmd, Reason::Aborted);
    // Requests the Fault phase does not take are refused and counted; ResetFault recovers.
    run(&mut ctl, &mut plant, &mut cmd, 1, Request::Release);
    assert_eq!(ctl.status().counters.requests_refused, 1);
    ctl.tick(&plant.feedback(), &inputs(Request::ResetFault), &mut cmd);
    assert_eq!(ctl.status().phase, Phase::Idle);
    assert_eq!(ctl.status().reason, Reason::None);
}

#[test]
fn a_missing_contact_and_a_preshape_that_never_arrives() {
    // No object: Approach runs past the contact by the overtravel.
    let (mut ctl, mut plant, mut cmd) = setup(ControllerConfig::default());
    plant.surfaces = [None; 4];
    let (t, _) = door_mirror_target();
    run_until(
        &mut ctl,
        &mut plant,
        &mut cmd,
        Phase::Approach,
        Request::Grasp(t),
    );
    run(&mut ctl, &mut plant, &mut cmd, 20_000, Request::None);
    assert_safe(&ctl, &cmd, Reason::ContactMissing);

    // Drives that do not move: the joints do not follow the preshape's reference (a tracking
    // error, well before the preshape's timeout); with the tracking check relaxed, Preshape
    // times out (before the saturation it also causes).
    for (tracking_timeout_s, reason) in [
        (0.2, Reason::TrackingError),
        (10.0, Reason::PreshapeTimeout),
    ] {
        let config = ControllerConfig {
            phase_timeouts: ffctl::PhaseTimeouts {
                preshape_s: 0.5,
                ..Default::default()
            },
            saturation_timeout_s: 10.0,
            tracking_timeout_s,
            ..ControllerConfig::default()
        };
        let (mut ctl, plant, mut cmd) = setup(config);
        let (t, _) = door_mirror_target();
        frozen_until_fault(&mut ctl, &plant, &mut cmd, t, 5_000);
        assert_safe(&ctl, &cmd, reason);
    }
}

/// Ticks the controller on feedback that never changes but for its stamp (drives that do not
/// move), from a GRASP of `target` until it faults or `ticks` pass; the fault's time, s.
fn frozen_until_fault(
    ctl: &mut Controller,
    plant: &Plant,
    cmd: &mut Command,
    target: ffctl::GraspTarget,
    ticks: usize,
) -> f64 {
    let mut fb = plant.feedback();
    let start = fb.stamp_ns;
    let mut request = Request::Grasp(target);
    for _ in 0..ticks {
        ctl.tick(&fb, &inputs(request), cmd);
        if ctl.status().phase == Phase::Fault {
            break;
        }
        request = Request::None;
        fb.sequence += 1;
        fb.stamp_ns += 1_000_000;
    }
    (fb.stamp_ns - start) as f64 * 1e-9
}

/// A preshape's timeout counts from the end of its joint move: the door handle's plan moves a
/// base joint 56 mm at the ball screw's 10 mm/s, 5.6 s, longer than the shipped 5 s timeout.
/// Here the base joints start 60 mm from the plan's (6 s of move): a plant that follows
/// arrives and approaches; drives that do not move fault with PreshapeTimeout only once the
/// move's own 6 s and the timeout have passed.
#[test]
fn a_long_base_move_is_no_preshape_timeout_and_stuck_drives_still_are() {
    const AWAY_MM: f64 = 60.0;
    let timeouts = ffctl::PhaseTimeouts::default();
    let hand = HandModel::default_hand();
    // The ball screw's speed from the URDF (10 mm/s): the move's own duration.
    let move_s = AWAY_MM / hand.finger(0).limits.get(ffkin::Joint::Q1).velocity;
    assert!(
        move_s > timeouts.preshape_s,
        "the move outlasts the timeout"
    );
    let (target, q_contact) = door_mirror_target();
    let away = |plant: &mut Plant| {
        for i in 0..2 {
            let q_s = target.q_s_mm[i];
            plant.q[i].q1 = if q_s + AWAY_MM <= 110.0 {
                q_s + AWAY_MM
            } else {
                q_s - AWAY_MM
            };
        }
    };

    let mut plant = plant_for(&target, &q_contact, Vec4::zeros());
    away(&mut plant);
    let mut ctl = Controller::new(&hand, ControllerConfig::default()).unwrap();
    let mut cmd = Command::default();
    let t0 = plant.stamp_ns;
    run_until(
        &mut ctl,
        &mut plant,
        &mut cmd,
        Phase::Approach,
        Request::Grasp(target),
    );
    let preshape_s = (plant.stamp_ns - t0) as f64 * 1e-9;
    assert!(
        preshape_s > move_s && preshape_s < move_s + 1.0,
        "the preshape took {preshape_s} s"
    );

    // The same start with drives that never move, the tracking check relaxed: the fault comes
    // after the move's duration plus the shipped timeout, not at the timeout alone.
    let config = ControllerConfig {
        saturation_timeout_s: 100.0,
        tracking_timeout_s: 100.0,
        ..ControllerConfig::default()
    };
    let mut plant = plant_for(&target, &q_contact, Vec4::zeros());
    away(&mut plant);
    let mut ctl = Controller::new(&hand, config).unwrap();
    let faulted_s = frozen_until_fault(&mut ctl, &plant, &mut cmd, target, 20_000);
    assert_safe(&ctl, &cmd, Reason::PreshapeTimeout);
    let expected = move_s + timeouts.preshape_s;
    assert!(
        (faulted_s - expected).abs() < 0.01,
        "faulted at {faulted_s} s, expected {expected} s"
    );
}

#[test]
fn a_silent_bus_is_stale_feedback_and_nothing_integrates_against_it() {
    let (mut ctl, mut plant, mut cmd) = setup(ControllerConfig::default());
    grasp_until_hold(&mut ctl, &mut plant, &mut cmd);
    // The daemon's clock says the bus went silent: the last frame is given again, flagged.
    let last = plant.feedback();
    let silent = Inputs {
        bus_silent: true,
        ..inputs(Request::None)
    };
    ctl.tick(&last, &silent, &mut cmd);
    assert_safe(&ctl, &cmd, Reason::StaleFeedback);
    assert_eq!(ctl.status().counters.stale_frames, 1);
    let after_first = ctl.snapshot();
    let first_cmd = cmd;
    for _ in 0..500 {
        ctl.tick(&last, &silent, &mut cmd);
    }
    // Frozen feedback, no time: no integrator moves, the safe command stays bit for bit.
    let now = ctl.snapshot();
    for i in 0..4 {
        assert_eq!(now.fingers[i].pid, after_first.fingers[i].pid, "finger {i}");
        assert_eq!(
            now.fingers[i].force_integral, after_first.fingers[i].force_integral,
            "finger {i}"
        );
    }
    assert_eq!(cmd, first_cmd);
    assert_eq!(ctl.status().counters.stale_frames, 501);
    assert_eq!(ctl.status().counters.faults, 1);
    // The bus comes back: the frames after the silence are accepted (no bad-time-stamp
    // fault on top), and the hand stays in its safe state until reset.
    run(&mut ctl, &mut plant, &mut cmd, 50, Request::None);
    assert_safe(&ctl, &cmd, Reason::StaleFeedback);
}

#[test]
fn a_frozen_encoder_in_a_joint_move_is_a_tracking_error() {
    // The q5 encoder of the finger whose preshape moves q5 the most freezes as the preshape
    // starts: the reading stays while the reference moves on, and the supervisor stops the
    // hand within the tracking timeout after the error passes its tolerance.
    let config = ControllerConfig::default();
    let (t, _) = door_mirror_target();
    let (mut probe, mut plant, mut cmd) = setup(config);
    probe.tick(&plant.feedback(), &inputs(Request::Grasp(t)), &mut cmd);
    let moves = probe
        .snapshot()
        .fingers
        .map(|f| (f.move_to.q5 - f.move_from.q5).abs());
    let finger = (0..4)
        .max_by(|&a, &b| moves[a].total_cmp(&moves[b]))
        .unwrap();
    assert!(moves[finger] > 5.0, "the preshape moves q5 by {moves:?} mm");
    let (mut ctl, _, _) = setup(config);
    let frozen = plant.feedback().fingers[finger][4].position;
    let mut request = Request::Grasp(t);
    let mut ticks = 0;
    while ticks < 5000 && ctl.status().phase != Phase::Fault {
        let mut fb = plant.feedback();
        fb.fingers[finger][4].position = frozen;
        fb.fingers[finger][4].velocity = 0.0;
        ctl.tick(&fb, &inputs(request), &mut cmd);
        request = Request::None;
        plant.step(&cmd, DT);
        ticks += 1;
    }
    assert_safe(&ctl, &cmd, Reason::TrackingError);
    assert!(ctl.status().counters.tracking_violations > 0);
    // Within the move: the q5 reference runs at 100 mm/s, so past the 3 mm tolerance after
    // a few tens of ms, then the 0.2 s timeout (before the saturation it also causes).
    assert!(
        ticks as f64 * DT < config.tracking_timeout_s + 0.2,
        "{ticks} ticks"
    );
}

#[test]
fn a_force_outside_its_polyhedron_in_hold() {
    let (mut ctl, mut plant, mut cmd) = setup(ControllerConfig::default());
    plant.coulomb = Vec4::zeros();
    grasp_until_hold(&mut ctl, &mut plant, &mut cmd);
    assert!(ctl.status().margin_min > 0.0);
    // The torques of finger 1 read three times larger: its force leaves the polyhedron.
    for _ in 0..1000 {
        let mut fb = plant.feedback();
        for k in 1..5 {
            fb.fingers[1][k].effort *= 3.0;
        }
        ctl.tick(&fb, &inputs(Request::None), &mut cmd);
        plant.step(&cmd, DT);
        if ctl.status().phase == Phase::Fault {
            break;
        }
    }
    assert!(ctl.status().counters.margin_violations > 0);
    assert_safe(&ctl, &cmd, Reason::ForceOutsidePolyhedron);
}

#[test]
fn the_open_safe_state_backs_away_to_the_stand_off() {
    let config = ControllerConfig {
        safe_state: SafeState::Open,
        ..ControllerConfig::default()
    };
    let (mut ctl, mut plant, mut cmd) = setup(config);
    grasp_until_hold(&mut ctl, &mut plant, &mut cmd);
    run(&mut ctl, &mut plant, &mut cmd, 1, Request::Abort);
    for _ in 0..3000 {
        ctl.tick(&plant.feedback(), &inputs(Request::None), &mut cmd);
        plant.step(&cmd, DT);
    }
    assert_eq!(ctl.status().reason, Reason::Aborted);
    // The fingers let go of the part.
    assert!(
        (0..4).all(|i| plant.contact_force(i).norm() < 0.5),
        "{:?}",
        (0..4)
            .map(|i| plant.contact_force(i).norm())
            .collect::<Vec<_>>()
    );
}
