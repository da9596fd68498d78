//! Between the wire's frames and ffctl's types: 18 bus axes ↔ per finger q1..q5.

use ffctl::{Command, Feedback, JointFeedback, JointMode, Phase, Reason, Status};
use ffipc::{
    AXES, AxisCommand, BusCommand, BusFeedback, FINGERS, HandState, LoopStats, WIRE_VERSION,
    axis_joint, axis_mode, axis_status,
};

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
        phase: status.phase as u32,
        reason: status.reason as u32,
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

/// The phase's name (for people).
pub fn phase_name(phase: u32) -> &'static str {
    match phase {
        x if x == Phase::Idle as u32 => "idle",
        x if x == Phase::Preshape as u32 => "preshape",
        x if x == Phase::Approach as u32 => "approach",
        x if x == Phase::Squeeze as u32 => "squeeze",
        x if x == Phase::Hold as u32 => "hold",
        x if x == Phase::Release as u32 => "release",
        x if x == Phase::Fault as u32 => "fault",
        _ => "unknown",
    }
}

/// The reason's name (for people).
pub fn reason_name(reason: u32) -> &'static str {
    const NAMES: [(Reason, &str); 18] = [
        (Reason::None, "none"),
        (Reason::Aborted, "aborted"),
        (Reason::StaleFeedback, "stale feedback"),
        (Reason::BadTimestamp, "bad time stamp"),
        (Reason::NonFinite, "non-finite input"),
        (Reason::DriveFault, "drive fault"),
        (Reason::JointLimit, "joint limit"),
        (Reason::Q34Limit, "q3+q4 limit"),
        (Reason::ActuatorSaturation, "actuator saturation"),
        (
            Reason::ForceOutsidePolyhedron,
            "force outside its polyhedron",
        ),
        (Reason::PreshapeTimeout, "preshape timeout"),
        (Reason::ApproachTimeout, "approach timeout"),
        (Reason::ContactMissing, "contact missing"),
        (Reason::SqueezeTimeout, "squeeze timeout"),
        (Reason::ReleaseTimeout, "release timeout"),
        (Reason::Unreachable, "unreachable"),
        (Reason::RequestRefused, "request refused"),
        (Reason::TrackingError, "tracking error"),
    ];
    NAMES
        .iter()
        .find(|(r, _)| *r as u32 == reason)
        .map_or("unknown", |(_, n)| n)
}

#[cfg(test)]
mod tests {
    use super::*;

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
