//! Between the wire's frames and ffctl's types: 18 bus axes ↔ per finger q1..q5, and
//! [`step`], the one control cycle across the wire that the daemon, replay and the
//! closed-loop test run.

use ffctl::{
    Command, Controller, Feedback, Inputs, JointFeedback, JointMode, Phase, Reason, Status,
};
use ffipc::{
    AXES, AxisCommand, BusCommand, BusFeedback, FINGERS, HandState, LoopStats, WIRE_VERSION,
    axis_joint, axis_mode, axis_status,
};

/// One control cycle across the wire: the bus frame as ffctl's feedback, the tick, its
/// command as the bus frame numbered `command_sequence`. Allocates nothing.
pub fn step(
    controller: &mut Controller,
    frame: &BusFeedback,
    inputs: &Inputs,
    command_sequence: u64,
) -> BusCommand {
    let mut cmd = Command::default();
    controller.tick(&feedback(frame), inputs, &mut cmd);
    command(&cmd, command_sequence)
}

/// ffctl's feedback of a validated bus frame (the missing q1 of fingers 2, 3 stays zero).
pub fn feedback(frame: &BusFeedback) -> Feedback {
    let mut fb = Feedback {
        sequence: frame.sequence,
        stamp_ns: frame.stamp_ns,
        ..Feedback::default()
    };
    for (a, axis) in frame.axes.iter().enumerate() {
        if let Some((i, joint)) = axis_joint(a) {
            fb.fingers[i][joint - 1] = JointFeedback {
                position: axis.position,
                velocity: axis.velocity,
                effort: axis.effort,
                status: if axis.status & axis_status::FAULT != 0 {
                    ffctl::DRIVE_FAULT
                } else {
                    0
                },
            };
        }
    }
    fb
}

/// The bus frame of ffctl's command.
pub fn command(cmd: &Command, sequence: u64) -> BusCommand {
    let mut frame = BusCommand {
        version: WIRE_VERSION,
        reserved: 0,
        sequence,
        answers_sequence: cmd.answers_sequence,
        axes: [AxisCommand::default(); AXES],
    };
    for (a, axis) in frame.axes.iter_mut().enumerate() {
        if let Some((i, joint)) = axis_joint(a) {
            let j = &cmd.fingers[i][joint - 1];
            *axis = AxisCommand {
                mode: match j.mode {
                    JointMode::Off => axis_mode::OFF,
                    JointMode::Position => axis_mode::POSITION,
                    JointMode::Torque => axis_mode::TORQUE,
                },
                reserved: 0,
                position: j.position,
                effort: j.effort,
            };
        }
    }
    frame
}

/// The state frame of one cycle.
pub fn hand_state(
    frame: &BusFeedback,
    status: &Status,
    gravity_hand: &[f64; 3],
    xi: f64,
    lease_holder: u64,
    stats: &LoopStats,
) -> HandState {
    let v = |x: &nalgebra::Vector3<f64>| [x.x, x.y, x.z];
    let mut s = HandState {
        version: WIRE_VERSION,
        phase: phase_code(status.phase),
        reason: reason_code(status.reason),
        plan_id: status.plan_id,
        in_contact_mask: 0,
        saturated: u32::from(status.saturated),
        sequence: frame.sequence,
        stamp_ns: frame.stamp_ns,
        lease_holder,
        positions: [0.0; AXES],
        efforts: [0.0; AXES],
        force_mean_hand: status.force_mean.map(|f| v(&f)),
        force_lower_hand: status.force_lower.map(|f| v(&f)),
        force_upper_hand: status.force_upper.map(|f| v(&f)),
        force_ref_hand: status.force_ref.map(|f| v(&f)),
        margin: status
            .margin
            .map(|m| if m.is_nan() { f64::INFINITY } else { m }),
        margin_min: if status.margin_min.is_nan() {
            f64::INFINITY
        } else {
            status.margin_min
        },
        xi: if xi.is_finite() { xi } else { 0.0 },
        gravity_hand_mps2: *gravity_hand,
        phase_time_s: status.phase_time_s,
        stats: *stats,
    };
    for i in 0..FINGERS {
        if status.in_contact[i] {
            s.in_contact_mask |= 1 << i;
        }
    }
    for (a, axis) in frame.axes.iter().enumerate() {
        s.positions[a] = axis.position;
        s.efforts[a] = axis.effort;
    }
    // Non-finite estimates (a fault on non-finite input) are reported as zero, not sent.
    for f in s
        .force_mean_hand
        .iter_mut()
        .chain(s.force_lower_hand.iter_mut())
        .chain(s.force_upper_hand.iter_mut())
        .chain(s.force_ref_hand.iter_mut())
        .flatten()
    {
        if !f.is_finite() {
            *f = 0.0;
        }
    }
    s
}

/// The wire code of a phase (ffipc owns the codes; the match is exhaustive, so a new phase
/// in ffctl does not compile until it has one).
pub fn phase_code(phase: Phase) -> u32 {
    use ffipc::phase as p;
    match phase {
        Phase::Idle => p::IDLE,
        Phase::Preshape => p::PRESHAPE,
        Phase::Approach => p::APPROACH,
        Phase::Squeeze => p::SQUEEZE,
        Phase::Hold => p::HOLD,
        Phase::Release => p::RELEASE,
        Phase::Fault => p::FAULT,
    }
}

/// The phase of a wire code, if it is one.
pub fn phase_of(code: u32) -> Option<Phase> {
    Phase::ALL.into_iter().find(|p| phase_code(*p) == code)
}

/// The wire code of a reason (exhaustive, as [`phase_code`]).
pub fn reason_code(reason: Reason) -> u32 {
    use ffipc::reason as r;
    match reason {
        Reason::None => r::NONE,
        Reason::Aborted => r::ABORTED,
        Reason::StaleFeedback => r::STALE_FEEDBACK,
        Reason::BadTimestamp => r::BAD_TIMESTAMP,
        Reason::NonFinite => r::NON_FINITE,
        Reason::DriveFault => r::DRIVE_FAULT,
        Reason::JointLimit => r::JOINT_LIMIT,
        Reason::Q34Limit => r::Q34_LIMIT,
        Reason::ActuatorSaturation => r::ACTUATOR_SATURATION,
        Reason::ForceOutsidePolyhedron => r::FORCE_OUTSIDE_POLYHEDRON,
        Reason::PreshapeTimeout => r::PRESHAPE_TIMEOUT,
        Reason::ApproachTimeout => r::APPROACH_TIMEOUT,
        Reason::ContactMissing => r::CONTACT_MISSING,
        Reason::SqueezeTimeout => r::SQUEEZE_TIMEOUT,
        Reason::ReleaseTimeout => r::RELEASE_TIMEOUT,
        Reason::Unreachable => r::UNREACHABLE,
        Reason::RequestRefused => r::REQUEST_REFUSED,
        Reason::TrackingError => r::TRACKING_ERROR,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_phase_and_reason_has_its_own_wire_code_and_every_code_a_phase_or_reason() {
        let mut phases: Vec<u32> = Phase::ALL.iter().map(|p| phase_code(*p)).collect();
        phases.sort_unstable();
        assert_eq!(phases, (0..=ffipc::phase::MAX).collect::<Vec<_>>());
        let mut reasons: Vec<u32> = Reason::ALL.iter().map(|r| reason_code(*r)).collect();
        reasons.sort_unstable();
        assert_eq!(reasons, (0..=ffipc::reason::MAX).collect::<Vec<_>>());
        for p in Phase::ALL {
            assert_eq!(phase_of(phase_code(p)), Some(p));
        }
        assert_eq!(phase_of(ffipc::phase::MAX + 1), None);
    }

    #[test]
    fn axes_map_to_fingers_and_back() {
        let mut frame = BusFeedback {
            version: WIRE_VERSION,
            ..BusFeedback::default()
        };
        for (a, axis) in frame.axes.iter_mut().enumerate() {
            axis.position = a as f64;
            axis.status = if a == 12 { axis_status::FAULT } else { 0 };
        }
        let fb = feedback(&frame);
        assert_eq!(fb.fingers[0][0].position, 0.0);
        assert_eq!(fb.fingers[1][4].position, 9.0);
        assert_eq!(fb.fingers[2][1].position, 10.0, "finger 2 starts at q2");
        assert_eq!(fb.fingers[2][0].position, 0.0, "no q1 on finger 2");
        assert_eq!(fb.fingers[3][4].position, 17.0);
        assert_eq!(fb.fingers[2][3].status, ffctl::DRIVE_FAULT);
        let mut cmd = Command::default();
        cmd.fingers[3][2] = ffctl::JointCommand {
            mode: JointMode::Torque,
            position: 0.0,
            effort: 5.0,
        };
        let bus = command(&cmd, 4);
        assert_eq!(
            (bus.axes[15].mode, bus.axes[15].effort),
            (axis_mode::TORQUE, 5.0)
        );
        assert!(bus.validate().is_ok());
    }
}
