//! The safety supervisor: what the tick checks before and after it acts — the inputs, the
//! limits, the tracking of joint moves, saturation and the live margins — and the fault
//! that puts the hand in its safe state.

use ffkin::{Joint, Vec3};

use super::Controller;
use crate::config::SafeState;
use crate::types::{Command, DRIVE_FAULT, Feedback, Inputs, Phase, Reason, Request};

impl Controller {
    pub(super) fn fault(&mut self, reason: Reason, fb: &Feedback) {
        if self.state.status.phase == Phase::Fault {
            return;
        }
        self.state.status.reason = reason;
        self.state.status.counters.faults += 1;
        for i in 0..4 {
            let q = fb.joints(i);
            let q = if q.is_finite() {
                q
            } else {
                self.state.fingers[i].q_ref
            };
            let fs = &mut self.state.fingers[i];
            fs.move_from = q;
            fs.move_to = match (self.config.safe_state, self.state.target.is_some()) {
                (SafeState::Open, true) => fs.standoff,
                _ => q,
            };
        }
        self.enter(Phase::Fault, fb.stamp_ns);
    }

    /// Supervisor, part 1: the inputs themselves — finite numbers, the bus's sequence and
    /// stamps (or the daemon's word that it is silent), drive faults. Returns whether the
    /// inputs are finite and the time step this tick integrates over, s.
    pub(super) fn supervise_inputs(&mut self, fb: &Feedback, inputs: &Inputs) -> (bool, f64) {
        let cfg = self.config;
        let finite = fb
            .fingers
            .iter()
            .flatten()
            .all(|j| j.position.is_finite() && j.velocity.is_finite() && j.effort.is_finite())
            && inputs.gravity_hand.iter().all(|g| g.is_finite())
            && request_is_finite(&inputs.request);
        let dt = if inputs.bus_silent && self.state.started {
            // The daemon's wall clock says the bus is silent: the feedback is the last frame,
            // given again. Nothing integrates against it (dt = 0), the sequence and stamp
            // checks do not apply to a repeated frame.
            self.state.status.counters.stale_frames += 1;
            self.fault(Reason::StaleFeedback, fb);
            0.0
        } else if !self.state.started {
            self.state.started = true;
            self.state.phase_start_ns = fb.stamp_ns;
            self.hold_here(fb);
            cfg.nominal_period_s
        } else {
            let gap = fb
                .sequence
                .wrapping_sub(self.state.last_sequence)
                .wrapping_sub(1);
            if fb.sequence > self.state.last_sequence && gap > 0 {
                self.state.status.counters.sequence_gaps += gap;
                if gap >= cfg.max_sequence_gap {
                    self.fault(Reason::StaleFeedback, fb);
                }
            }
            if fb.stamp_ns <= self.state.last_stamp_ns || fb.sequence <= self.state.last_sequence {
                self.fault(Reason::BadTimestamp, fb);
                cfg.nominal_period_s
            } else {
                let dt = (fb.stamp_ns - self.state.last_stamp_ns) as f64 * 1e-9;
                if dt > cfg.stale_timeout_s {
                    self.state.status.counters.stale_frames += 1;
                    self.fault(Reason::StaleFeedback, fb);
                }
                dt.min(cfg.stale_timeout_s)
            }
        };
        self.state.last_sequence = self.state.last_sequence.max(fb.sequence);
        self.state.last_stamp_ns = self.state.last_stamp_ns.max(fb.stamp_ns);
        if !finite {
            self.state.status.counters.non_finite += 1;
            self.fault(Reason::NonFinite, fb);
        }
        if fb
            .fingers
            .iter()
            .flatten()
            .any(|j| j.status & DRIVE_FAULT != 0)
        {
            self.fault(Reason::DriveFault, fb);
        }
        (finite, dt)
    }

    /// Supervisor, part 2: joint limits with the margin, and |q3 + q4| ≤ π/2.
    pub(super) fn supervise_limits(&mut self, fb: &Feedback) {
        let cfg = self.config;
        let mut violated = None;
        for (i, f) in self.fingers.iter().enumerate() {
            let q = fb.joints(i);
            for joint in Joint::ALL {
                if (joint != Joint::Q1 || f.has_base_joint)
                    && !f
                        .limits
                        .get(joint)
                        .contains(q.get(joint), cfg.limit_margin(joint))
                {
                    violated = Some(Reason::JointLimit);
                }
            }
            if violated.is_none() && q.q34().abs() > f.limits.q34_abs_max + cfg.limit_margin_rad {
                violated = Some(Reason::Q34Limit);
            }
        }
        if let Some(reason) = violated {
            self.state.status.counters.limit_violations += 1;
            self.fault(reason, fb);
        }
    }

    /// Supervisor, part 4: in a joint move every used joint follows its reference within the
    /// tracking tolerance, or not for longer than the tracking timeout. This is what notices
    /// a frozen encoder: the encoder is the only position sensor (the velocity is its
    /// difference), so a frozen one reads exactly like a joint at rest, and shows only when
    /// the reference moves away from it.
    pub(super) fn supervise_tracking(&mut self, fb: &Feedback) {
        let cfg = self.config;
        let phase = self.state.status.phase;
        let opening = phase == Phase::Release && self.phase_time(fb.stamp_ns) >= cfg.force_ramp_s;
        let mut off = false;
        for (i, f) in self.fingers.iter().enumerate() {
            let moving = match phase {
                Phase::Preshape => true,
                Phase::Approach => !self.state.status.in_contact[i],
                Phase::Release => opening,
                _ => false,
            };
            if !moving {
                continue;
            }
            let (q, r) = (fb.joints(i), self.state.fingers[i].q_ref);
            for joint in Joint::ALL {
                let tolerance = if joint.is_prismatic() {
                    cfg.tracking_tolerance_mm
                } else {
                    cfg.tracking_tolerance_rad
                };
                if (joint != Joint::Q1 || f.has_base_joint)
                    && (q.get(joint) - r.get(joint)).abs() > tolerance
                {
                    off = true;
                }
            }
        }
        if off {
            self.state.status.counters.tracking_violations += 1;
        }
        if lasted(
            &mut self.state.tracking_bad_since_ns,
            off,
            fb.stamp_ns,
            cfg.tracking_timeout_s,
        ) {
            self.fault(Reason::TrackingError, fb);
        }
    }

    /// Supervisor, part 3: saturation that lasts, a force outside its polyhedron in Hold for
    /// too long; and a fault raised after the outputs were computed bounds them at once.
    pub(super) fn supervise_outputs(&mut self, fb: &Feedback, out: &mut Command) {
        let cfg = self.config;
        let saturated = self.state.status.saturated;
        if saturated {
            self.state.status.counters.saturated_ticks += 1;
        }
        if lasted(
            &mut self.state.saturated_since_ns,
            saturated,
            fb.stamp_ns,
            cfg.saturation_timeout_s,
        ) {
            self.fault(Reason::ActuatorSaturation, fb);
        }
        // Supervisor, part 3: a force outside its polyhedron for too long, in Hold.
        let outside = self.state.status.phase == Phase::Hold
            && self.state.status.margin_min < -cfg.margin_fault_n;
        if outside {
            self.state.status.counters.margin_violations += 1;
        }
        if lasted(
            &mut self.state.margin_bad_since_ns,
            outside,
            fb.stamp_ns,
            cfg.margin_timeout_s,
        ) {
            self.fault(Reason::ForceOutsidePolyhedron, fb);
        }
        // A fault raised after the outputs were computed bounds them already at this tick.
        if self.state.status.phase == Phase::Fault {
            for (f, cmd) in self.fingers.iter().zip(out.fingers.iter_mut()) {
                let bound = f.tau_max() * cfg.safe_effort_fraction;
                for k in 0..4 {
                    cmd[k + 1].effort = cmd[k + 1].effort.clamp(-bound[k], bound[k]);
                }
            }
        }
    }
}

/// True when a condition has held for longer than `timeout_s` of bus time; `since` remembers
/// when it began (and forgets when it ends).
fn lasted(since: &mut Option<u64>, active: bool, stamp_ns: u64, timeout_s: f64) -> bool {
    if !active {
        *since = None;
        return false;
    }
    let start = *since.get_or_insert(stamp_ns);
    (stamp_ns - start) as f64 * 1e-9 > timeout_s
}

fn request_is_finite(r: &Request) -> bool {
    let v = |x: &Vec3| x.iter().all(|c| c.is_finite());
    match r {
        Request::Grasp(t) => {
            t.q_s_mm.iter().all(|x| x.is_finite())
                && t.contacts_hand.iter().all(v)
                && t.normals_hand.iter().all(|n| v(n) && n.norm() > 1e-9)
                && t.forces_hand.iter().all(v)
                && t.polyhedra.iter().all(|p| {
                    p.a[..p.len.min(p.a.len())].iter().all(v)
                        && p.b[..p.len.min(p.b.len())].iter().all(|b| b.is_finite())
                })
        }
        Request::UpdateForces(f) => f.iter().all(v),
        _ => true,
    }
}
