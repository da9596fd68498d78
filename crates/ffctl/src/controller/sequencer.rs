//! The grasp sequencer: requests, and the phases Idle → Preshape → Approach → Squeeze →
//! Hold → Release → Idle (Fault from anywhere) with their joint moves and timeouts.

use ffkin::{Joint, Vec3, joint_line};

use super::{
    CONTACT_CONFIRM_S, Controller, FingerState, MOVE_TOL, clamp_inside, force_control::continues,
};
use crate::types::{Feedback, GraspTarget, Phase, Reason, Request};

/// Where a joint move stands ([`Controller::joint_move`]).
pub(super) struct JointMove {
    /// Every finger's joints at their goal, within `MOVE_TOL`, and the interpolation done.
    pub arrived: bool,
    /// How long the move's interpolation lasts, s: its slowest joint at its speed.
    pub duration_s: f64,
}

impl Controller {
    pub(super) fn phase_time(&self, stamp_ns: u64) -> f64 {
        stamp_ns.saturating_sub(self.state.phase_start_ns) as f64 * 1e-9
    }

    pub(super) fn enter(&mut self, phase: Phase, stamp_ns: u64) {
        self.state.status.phase = phase;
        self.state.phase_start_ns = stamp_ns;
    }

    pub(super) fn refuse(&mut self) {
        self.state.status.counters.requests_refused += 1;
    }

    pub(super) fn handle_request(&mut self, request: &Request, fb: &Feedback) {
        let phase = self.state.status.phase;
        if !request.accepted_in(phase) {
            self.refuse();
            return;
        }
        match *request {
            Request::None => {}
            Request::Abort => self.fault(Reason::Aborted, fb),
            Request::ResetFault => {
                self.state.status.reason = Reason::None;
                self.state.target = None;
                self.hold_here(fb);
                self.enter(Phase::Idle, fb.stamp_ns);
            }
            Request::Grasp(target) => self.start_grasp(target, fb),
            Request::UpdateForces(forces) => {
                let refs = self.state.status.force_ref;
                for (fs, r) in self.state.fingers.iter_mut().zip(refs) {
                    fs.ramp_from = r;
                }
                self.state.planned = forces;
                // Restart the ramp clock (in Squeeze this also restarts its timeout).
                self.enter(phase, fb.stamp_ns);
            }
            Request::Release => {
                let refs = self.state.status.force_ref;
                for (fs, r) in self.state.fingers.iter_mut().zip(refs) {
                    fs.ramp_from = r;
                }
                self.enter(Phase::Release, fb.stamp_ns);
            }
        }
    }

    /// Every joint's move and reference where the joint is now.
    pub(super) fn hold_here(&mut self, fb: &Feedback) {
        for i in 0..4 {
            let q = fb.joints(i);
            let fs = &mut self.state.fingers[i];
            fs.move_from = q;
            fs.move_to = q;
            fs.q_ref = q;
        }
    }

    /// Finger i's planned inward contact normal, hand frame (zero without a grasp). By
    /// reference: the target holds the polyhedra (kilobytes), not to be copied per tick.
    fn planned_normal(&self, i: usize) -> Vec3 {
        self.state
            .target
            .as_ref()
            .map_or(Vec3::zeros(), |t| t.normals_hand[i])
    }

    pub(super) fn start_grasp(&mut self, target: GraspTarget, fb: &Feedback) {
        let theta = self.config.theta_bar;
        let standoff = self.config.standoff_mm;
        for i in 0..4 {
            let f = &self.fingers[i];
            let q1 = if i < 2 { target.q_s_mm[i] } else { 0.0 };
            let n = target.normals_hand[i].normalize();
            let p_c = target.contacts_hand[i];
            let current = fb.joints(i);
            // The contact posture (Theorem 2 with Theorem 1) on the plan's branch, then the
            // approach's start behind it (`ffkin::Finger::approach_start`).
            let seed = target.contact_joints.map_or(current, |q| q[i]);
            match f.ik_nearest(
                q1,
                &f.point_to_base(&p_c),
                &f.vector_to_base(&n),
                theta,
                &seed,
            ) {
                Ok(q_c) => {
                    let (q_pre, s) = f.approach_start(q1, &p_c, &n, &q_c, standoff);
                    let fs = &mut self.state.fingers[i];
                    // Keep the PID integrators: the joints are held against gravity right now.
                    *fs = FingerState {
                        pid: fs.pid,
                        q_ref: current,
                        move_from: current,
                        move_to: q_pre,
                        standoff: q_pre,
                        contact: q_c,
                        standoff_mm: s,
                        ..FingerState::default()
                    };
                }
                Err(_) => {
                    self.state.target = Some(target);
                    self.fault(Reason::Unreachable, fb);
                    return;
                }
            }
        }
        self.state.target = Some(target);
        self.state.q_s_mm = target.q_s_mm;
        self.state.planned = target.forces_hand;
        self.state.status.plan_id = target.plan_id;
        self.state.status.in_contact = [false; 4];
        self.state.status.reason = Reason::None;
        self.enter(Phase::Preshape, fb.stamp_ns);
    }

    /// Interpolates every finger's joint move for the phase time. The move takes as long as
    /// its slowest joint at its speed (q1 at its URDF velocity limit), so its duration is
    /// known from where it starts and ends.
    pub(super) fn joint_move(&mut self, fb: &Feedback) -> JointMove {
        let t = self.phase_time(fb.stamp_ns);
        let speed = self.config.move_speed_rad_s;
        let mut progress = JointMove {
            arrived: true,
            duration_s: 0.0,
        };
        for i in 0..4 {
            let f = &self.fingers[i];
            let fs = &mut self.state.fingers[i];
            // The goal as the reference will be clamped, so that "arrived" can happen.
            let goal = clamp_inside(f, &fs.move_to, &self.config);
            let (a, b) = (fs.move_from.to_array(), goal.to_array());
            let mut duration: f64 = 0.0;
            for k in 0..5 {
                let v = match k {
                    0 => f.limits.get(Joint::Q1).velocity.max(1e-9),
                    4 => speed * 100.0,
                    _ => speed,
                };
                duration = duration.max((b[k] - a[k]).abs() / v);
            }
            progress.duration_s = progress.duration_s.max(duration);
            let s = if duration > 0.0 {
                (t / duration).min(1.0)
            } else {
                1.0
            };
            fs.q_ref = joint_line(&fs.move_from, &goal, s);
            let q = fb.joints(i).to_array();
            for k in 0..5 {
                let used = k != 0 || f.has_base_joint;
                if used && (s < 1.0 || (q[k] - b[k]).abs() > MOVE_TOL[k]) {
                    progress.arrived = false;
                }
            }
        }
        progress
    }

    pub(super) fn sequence(&mut self, fb: &Feedback, dt: f64) {
        let cfg = self.config;
        let t = self.phase_time(fb.stamp_ns);
        let ramp = (t / cfg.force_ramp_s).min(1.0);
        match self.state.status.phase {
            Phase::Idle => {
                self.state.status.force_ref = [Vec3::zeros(); 4];
                for fs in &mut self.state.fingers {
                    fs.q_ref = fs.move_to;
                    fs.force_ff = Vec3::zeros();
                }
            }
            Phase::Preshape => {
                // The timeout counts from the end of the move's own interpolation: a 56 mm base
                // move at the ball screw's 10 mm/s takes 5.6 s and is no fault; joints that do
                // not arrive within `preshape_s` after it are.
                let progress = self.joint_move(fb);
                if progress.arrived {
                    for fs in &mut self.state.fingers {
                        fs.approach_mm = 0.0;
                        fs.q_ref = fs.move_to;
                    }
                    self.enter(Phase::Approach, fb.stamp_ns);
                } else if t > progress.duration_s + cfg.phase_timeouts.preshape_s {
                    self.fault(Reason::PreshapeTimeout, fb);
                }
            }
            Phase::Approach => {
                // Only what the approach needs: the target holds the polyhedra (kilobytes).
                let Some((normals_hand, contacts_hand)) = self
                    .state
                    .target
                    .as_ref()
                    .map(|t| (t.normals_hand, t.contacts_hand))
                else {
                    return;
                };
                for i in 0..4 {
                    if self.state.status.in_contact[i] {
                        let n = normals_hand[i].normalize();
                        let f_ref = n * cfg.contact_force_n;
                        let error = self.state.fingers[i].force_filtered - f_ref;
                        self.force_control(i, f_ref, error, n, dt);
                        continue;
                    }
                    let f = &self.fingers[i];
                    let n = normals_hand[i].normalize();
                    let fs = &mut self.state.fingers[i];
                    // The least normal force the friction zonotope allows (its box): contact is
                    // certain only when even that passes the threshold (eq. 48: the friction is
                    // hyperstatic, so a free finger can read a few newtons).
                    let half = self.state.status.force_upper[i] - self.state.status.force_mean[i];
                    let least_normal = fs.force_filtered.dot(&n) - n.abs().dot(&half);
                    fs.contact_s = if least_normal >= cfg.contact_force_n {
                        fs.contact_s + dt
                    } else {
                        0.0
                    };
                    if fs.contact_s >= CONTACT_CONFIRM_S {
                        // First contact: p_0 of eq. (50), and q3 + q4 held where it touched. The
                        // approach already holds Q34 of the planned contact; Q34(q2⁰) of the
                        // measured q2⁰ differs from it by the approach's error, and switching to
                        // it would jerk the pad while it presses.
                        let q = fb.joints(i);
                        fs.p0_hand = f.point_to_hand(&f.fingertip(&q));
                        fs.q34_hold = q.q34();
                        fs.force_integral = Vec3::zeros();
                        fs.offset = Vec3::zeros();
                        fs.q_ref = q;
                        self.state.status.in_contact[i] = true;
                        continue;
                    }
                    fs.approach_mm += cfg.approach_speed_mm_s * dt;
                    if fs.approach_mm > fs.standoff_mm + cfg.max_overtravel_mm {
                        self.fault(Reason::ContactMissing, fb);
                        return;
                    }
                    if fs.approach_mm <= fs.standoff_mm {
                        // Up to the planned contact: from the stand-off posture to the contact
                        // posture in joint space (both within the limits, so every point between
                        // is; a straight line along n with q3 + q4 held may need the other q4
                        // branch on the way), a line that `Finger::keeps_force_lever` checked.
                        let s = fs.approach_mm / fs.standoff_mm.max(1e-9);
                        fs.q_ref = joint_line(&fs.standoff, &fs.contact, s);
                    } else {
                        // Past it (the part is not where it was planned): on along n.
                        let p_d = contacts_hand[i] + n * (fs.approach_mm - fs.standoff_mm);
                        let q1 = if i < 2 { self.state.q_s_mm[i] } else { 0.0 };
                        if let Ok(q) =
                            f.ik_fixed_q34(q1, &f.point_to_base(&p_d), fs.contact.q34(), &fs.q_ref)
                        {
                            if continues(&fs.q_ref, &q) {
                                fs.q_ref = q;
                            }
                        }
                    }
                }
                if self.state.status.in_contact.iter().all(|c| *c) {
                    for i in 0..4 {
                        self.state.fingers[i].ramp_from = self.state.status.force_ref[i];
                    }
                    self.enter(Phase::Squeeze, fb.stamp_ns);
                } else if t > cfg.phase_timeouts.approach_s {
                    self.fault(Reason::ApproachTimeout, fb);
                }
            }
            Phase::Squeeze | Phase::Hold => {
                let mut converged = ramp >= 1.0;
                let fingers = &self.state.fingers;
                let f_refs: [Vec3; 4] = core::array::from_fn(|i| {
                    fingers[i].ramp_from + (self.state.planned[i] - fingers[i].ramp_from) * ramp
                });
                // Squeeze: the part is on its seat, which takes a net force, so the whole error
                // is the fingers' to correct (pushing the part into its seat is one). Hold: the
                // arm lifts the part, whose net force physics then sets; only the internal part
                // is controlled (`internal_part`), else the estimate's bias walks the part.
                let internal = self.internal_errors(&f_refs);
                let errors: [Vec3; 4] = if self.state.status.phase == Phase::Hold {
                    internal
                } else {
                    core::array::from_fn(|i| fingers[i].force_filtered - f_refs[i])
                };
                for i in 0..4 {
                    let n = self.planned_normal(i);
                    self.force_control(i, f_refs[i], errors[i], n, dt);
                    // The squeeze is done when the internal forces are there: the net error is
                    // the seat's (on it) or the estimate's bias (a part the closing pads lifted
                    // off it, as the flanged ring), which no finger can correct: judged on the
                    // whole error, such a squeeze never converged.
                    converged &=
                        internal[i].norm() <= cfg.converged_fraction * f_refs[i].norm() + 0.05;
                }
                if self.state.status.phase == Phase::Squeeze {
                    if converged {
                        for i in 0..4 {
                            self.state.fingers[i].ramp_from = self.state.planned[i];
                        }
                        self.enter(Phase::Hold, fb.stamp_ns);
                    } else if t > cfg.phase_timeouts.squeeze_s {
                        self.fault(Reason::SqueezeTimeout, fb);
                    }
                }
            }
            Phase::Release => {
                if t < cfg.force_ramp_s {
                    // The part is back on its seat: the whole error, as in Squeeze.
                    for i in 0..4 {
                        let f_ref = self.state.fingers[i].ramp_from * (1.0 - ramp);
                        let error = self.state.fingers[i].force_filtered - f_ref;
                        let n = self.planned_normal(i);
                        self.force_control(i, f_ref, error, n, dt);
                    }
                    // Where the opening move starts, once the forces are down.
                    for fs in &mut self.state.fingers {
                        fs.move_from = fs.q_ref;
                        fs.move_to = fs.standoff;
                    }
                } else {
                    self.state.status.force_ref = [Vec3::zeros(); 4];
                    for fs in &mut self.state.fingers {
                        fs.force_ff = Vec3::zeros();
                    }
                    // The opening move runs on the time after the ramp.
                    let saved = self.state.phase_start_ns;
                    self.state.phase_start_ns = saved + (cfg.force_ramp_s * 1e9) as u64;
                    let progress = self.joint_move(fb);
                    self.state.phase_start_ns = saved;
                    if progress.arrived {
                        self.state.target = None;
                        self.state.status.in_contact = [false; 4];
                        self.hold_here(fb);
                        self.enter(Phase::Idle, fb.stamp_ns);
                    } else if t > cfg.force_ramp_s
                        + progress.duration_s
                        + cfg.phase_timeouts.release_s
                    {
                        self.fault(Reason::ReleaseTimeout, fb);
                    }
                }
            }
            Phase::Fault => {
                self.state.status.force_ref = [Vec3::zeros(); 4];
                for fs in &mut self.state.fingers {
                    fs.force_ff = Vec3::zeros();
                }
                let _ = self.joint_move(fb);
            }
        }
    }
}
