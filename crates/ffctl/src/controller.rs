//! The tick: supervisor, sequencer, force estimator, force controller (eq. 49–50), joint PID.
//!
//! `Controller::tick` is a pure function of the controller's state and its arguments: it
//! reads no clock (time is the feedback's bus stamp), allocates nothing, takes no lock and
//! logs nothing, so the same inputs give bit-identical commands (what replay relies on).

use ffkin::{Finger, FingerJoints, HandModel, Joint, Mat3x4, Vec3, Vec4, joints_2_to_5};

use crate::config::{ControllerConfig, SafeState};
use crate::estimator::estimate_from_jacobian;
use crate::pid::JointPid;
use crate::types::{
    Command, DRIVE_FAULT, Feedback, GraspTarget, Inputs, JointCommand, JointMode, Phase, Reason,
    Request, Status,
};

/// Joint position tolerance for "a move is done": rad, and mm for the prismatic joints.
const MOVE_TOL: [f64; 5] = [0.5, 0.02, 0.02, 0.02, 0.5];
/// The normal force must stay above the threshold this long to count as contact, s
/// (inertial torques of a move would otherwise read as a force).
const CONTACT_CONFIRM_S: f64 = 0.05;
/// An IK answer that moves a joint reference further than this in one tick is another
/// branch, not the continuation: the reference stays (rad for q2..q4, mm for q1 and q5).
const MAX_REF_STEP: [f64; 5] = [1.0, 0.3, 0.3, 0.3, 10.0];

/// Damping of the least-squares fallback of the force controller's IK, mm² (a step of the
/// singular direction costs as much as moving 1 mm).
const DLS_DAMPING_MM2: f64 = 1.0;

/// True when `b` continues `a` (no joint jumps by more than [`MAX_REF_STEP`]).
fn continues(a: &FingerJoints, b: &FingerJoints) -> bool {
    let (a, b) = (a.to_array(), b.to_array());
    (0..5).all(|k| (a[k] - b[k]).abs() <= MAX_REF_STEP[k])
}

/// Per-finger control state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FingerState {
    /// PID integrators of joints 2..5.
    pub pid: [JointPid; 4],
    /// Start and goal of a joint move (Preshape, the opening of Release, Open).
    pub move_from: FingerJoints,
    /// Goal of the joint move.
    pub move_to: FingerJoints,
    /// The posture of the stand-off (the preshape goal): where Release and Open return to.
    pub standoff: FingerJoints,
    /// The planned contact posture (Theorem 2 with Theorem 1).
    pub contact: FingerJoints,
    /// The joint reference of the last tick.
    pub q_ref: FingerJoints,
    /// p_0 of eq. (50): the fingertip at first contact, hand frame, mm.
    pub p0_hand: Vec3,
    /// q3 + q4 held during force control (eq. 50): its value at first contact, rad.
    pub q34_hold: f64,
    /// Distance travelled along the normal since the stand-off, mm.
    pub approach_mm: f64,
    /// This finger's stand-off from its contact, mm (the configured one, or less where the
    /// finger cannot back off that far with its pad orientation held).
    pub standoff_mm: f64,
    /// ∫(f − f_d) dt of eq. (50), N·s.
    pub force_integral: Vec3,
    /// Force references at the start of the current ramp, N.
    pub ramp_from: Vec3,
    /// How long the estimated normal force has been above the contact threshold, s.
    pub contact_s: f64,
    /// The force estimate through the force loop's low-pass, N.
    pub force_filtered: Vec3,
    /// Δp_d of eq. (50) as applied (rate-limited), mm.
    pub offset: Vec3,
    /// The force reference fed forward as joint torques (zero when not in force control), N.
    pub force_ff: Vec3,
}

/// Everything the tick changes: plain data, so it can be frozen and thawed (replay from the
/// middle of a recording).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControllerState {
    /// The report of the last tick.
    pub status: Status,
    /// Whether a first feedback frame has been seen.
    pub started: bool,
    /// Sequence of the last feedback.
    pub last_sequence: u64,
    /// Bus stamp of the last feedback, ns.
    pub last_stamp_ns: u64,
    /// Bus stamp at which the current phase began, ns.
    pub phase_start_ns: u64,
    /// The grasp being executed.
    pub target: Option<GraspTarget>,
    /// The force references the current ramp goes to (the plan, or a re-plan), N.
    pub planned: [Vec3; 4],
    /// Per finger.
    pub fingers: [FingerState; 4],
    /// Since when some actuator has been saturated, ns.
    pub saturated_since_ns: Option<u64>,
    /// Since when some force has been outside its polyhedron, ns.
    pub margin_bad_since_ns: Option<u64>,
    /// Since when some joint in a joint move has been outside its tracking tolerance, ns.
    pub tracking_bad_since_ns: Option<u64>,
    /// Base joints q_s during a grasp, mm.
    pub q_s: [f64; 2],
}

/// The controller of the hand.
#[derive(Clone, Debug)]
pub struct Controller {
    fingers: [Finger; 4],
    config: ControllerConfig,
    state: ControllerState,
}

impl Controller {
    /// A controller for `hand` with a validated `config`, in Idle.
    pub fn new(hand: &HandModel, config: ControllerConfig) -> Result<Self, crate::ConfigError> {
        config.validate()?;
        Ok(Self {
            fingers: hand.fingers().clone(),
            config,
            state: ControllerState::default(),
        })
    }

    /// The report of the last tick.
    pub fn status(&self) -> &Status {
        &self.state.status
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// A copy of the whole state.
    pub fn snapshot(&self) -> ControllerState {
        self.state
    }

    /// Continues from a snapshot.
    pub fn restore(&mut self, state: ControllerState) {
        self.state = state;
    }

    fn phase_time(&self, stamp_ns: u64) -> f64 {
        stamp_ns.saturating_sub(self.state.phase_start_ns) as f64 * 1e-9
    }

    fn enter(&mut self, phase: Phase, stamp_ns: u64) {
        self.state.status.phase = phase;
        self.state.phase_start_ns = stamp_ns;
    }

    fn fault(&mut self, reason: Reason, fb: &Feedback) {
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

    /// One control cycle: `feedback` in, `out` written (every joint, every tick).
    pub fn tick(&mut self, feedback: &Feedback, inputs: &Inputs, out: &mut Command) {
        let fb = feedback;
        let cfg = self.config;
        self.state.status.counters.ticks += 1;
        out.answers_sequence = fb.sequence;

        // Supervisor, part 1: the inputs themselves.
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
            for i in 0..4 {
                let q = fb.joints(i);
                let fs = &mut self.state.fingers[i];
                fs.q_ref = q;
                fs.move_from = q;
                fs.move_to = q;
            }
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
        let gravity = if finite {
            inputs.gravity_hand
        } else {
            Vec3::zeros()
        };

        // Per finger once: the Jacobian of joints 2..5 in the hand frame and the gravity
        // torques (the estimator and the feedforward share them).
        let mut jac_hand = [Mat3x4::zeros(); 4];
        let mut tau_g = [Vec4::zeros(); 4];
        if finite {
            for i in 0..4 {
                let f = &self.fingers[i];
                let q = fb.joints(i);
                jac_hand[i] = f.base_rotation() * joints_2_to_5(&f.jacobian(&q));
                tau_g[i] = f.gravity_torques_hand(&q, &gravity);
            }
        }
        // Force estimates (eq. 46–48) and live margins.
        let mut margin_min = f64::INFINITY;
        for i in 0..4 {
            let j = &fb.fingers[i];
            let tau = Vec4::new(j[1].effort, j[2].effort, j[3].effort, j[4].effort);
            let est = if finite {
                estimate_from_jacobian(
                    &jac_hand[i],
                    &(tau - tau_g[i]),
                    &cfg.friction_pos,
                    &cfg.friction_neg,
                )
            } else {
                Default::default()
            };
            let s = &mut self.state.status;
            s.force_mean[i] = est.mean;
            s.force_lower[i] = est.lower;
            s.force_upper[i] = est.upper;
            s.residual[i] = est.residual;
            s.margin[i] = self
                .state
                .target
                .map_or(f64::INFINITY, |t| t.polyhedra[i].margin(&est.mean));
            margin_min = margin_min.min(s.margin[i]);
            let fs = &mut self.state.fingers[i];
            if est.mean.iter().all(|x| x.is_finite()) {
                let alpha = dt / (dt + cfg.gains.force_filter_s);
                fs.force_filtered += (est.mean - fs.force_filtered) * alpha;
            }
        }
        self.state.status.margin_min = margin_min;

        // Supervisor, part 2: joint limits with the margin, and |q3 + q4| ≤ π/2.
        if finite {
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
                if violated.is_none() && q.q34().abs() > f.limits.q34_abs_max + cfg.limit_margin_rad
                {
                    violated = Some(Reason::Q34Limit);
                }
            }
            if let Some(reason) = violated {
                self.state.status.counters.limit_violations += 1;
                self.fault(reason, fb);
            }
        }

        self.handle_request(&inputs.request, fb);
        self.sequence(fb, dt);
        if finite {
            self.supervise_tracking(fb);
        }

        // Outputs: q1 position-held, q2..q5 by the joint PID of eq. (49) with gravity
        // feedforward; effort bounded by the limits (a fraction of them in Fault).
        let fraction = if self.state.status.phase == Phase::Fault {
            cfg.safe_effort_fraction
        } else {
            1.0
        };
        let mut saturated = false;
        for i in 0..4 {
            let f = &self.fingers[i];
            let q_ref = clamp_inside(f, &self.state.fingers[i].q_ref, &cfg);
            self.state.fingers[i].q_ref = q_ref;
            // Feedforward: the gravity torques of the links, and in force control the torques
            // τ = Jᵀ·f_d that the reference force needs (eq. 18), so that the position loop of
            // eq. (49)–(50) only corrects what the model misses.
            let force_ff = if self.state.status.phase == Phase::Fault {
                Vec3::zeros()
            } else {
                self.state.fingers[i].force_ff
            };
            let ff = if finite {
                tau_g[i] + jac_hand[i].tr_mul(&force_ff)
            } else {
                Vec4::zeros()
            };
            let tau_max = f.tau_max() * fraction;
            let cmd = &mut out.fingers[i];
            cmd[0] = if f.has_base_joint {
                JointCommand {
                    mode: JointMode::Position,
                    position: q_ref.q1,
                    effort: 0.0,
                }
            } else {
                JointCommand::default()
            };
            let g = &cfg.gains;
            for k in 0..4 {
                let joint = k + 1;
                let fbj = &fb.fingers[i][joint];
                let (pos, vel) = if finite {
                    (fbj.position, fbj.velocity)
                } else {
                    (q_ref.get(Joint::ALL[joint]), 0.0)
                };
                let terms = self.state.fingers[i].pid[k].step(
                    q_ref.get(Joint::ALL[joint]),
                    pos,
                    vel,
                    ff[k],
                    (g.kp[k], g.kv[k], g.ki[k]),
                    tau_max[k],
                    g.integral_limit_fraction * f.tau_max()[k],
                    dt,
                );
                saturated |= terms.saturated;
                cmd[joint] = JointCommand {
                    mode: JointMode::Torque,
                    position: 0.0,
                    effort: terms.output,
                };
            }
        }
        self.state.status.saturated = saturated;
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
        let outside = self.state.status.phase == Phase::Hold && margin_min < -cfg.margin_fault_n;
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
        self.state.status.phase_time_s = self.phase_time(fb.stamp_ns);
    }

    /// Supervisor, part 4: in a joint move every used joint follows its reference within the
    /// tracking tolerance, or not for longer than the tracking timeout. This is what notices
    /// a frozen encoder: the encoder is the only position sensor (the velocity is its
    /// difference), so a frozen one reads exactly like a joint at rest, and shows only when
    /// the reference moves away from it.
    fn supervise_tracking(&mut self, fb: &Feedback) {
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

    fn refuse(&mut self) {
        self.state.status.counters.requests_refused += 1;
    }

    fn handle_request(&mut self, request: &Request, fb: &Feedback) {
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

    fn hold_here(&mut self, fb: &Feedback) {
        for i in 0..4 {
            let q = fb.joints(i);
            let fs = &mut self.state.fingers[i];
            fs.move_from = q;
            fs.move_to = q;
            fs.q_ref = q;
        }
    }

    fn start_grasp(&mut self, target: GraspTarget, fb: &Feedback) {
        let theta = self.config.theta_bar;
        let standoff = self.config.standoff_mm;
        for i in 0..4 {
            let f = &self.fingers[i];
            let q1 = if i < 2 { target.q_s[i] } else { 0.0 };
            let n = target.normals_hand[i].normalize();
            let p_c = target.contacts_hand[i];
            let current = fb.joints(i);
            // The contact posture (Theorem 2 with Theorem 1), then the stand-off behind it along
            // the normal with q3 + q4 held (the pad keeps its orientation); shorter where the
            // finger cannot back off that far.
            match f.ik_nearest(
                q1,
                &f.point_to_base(&p_c),
                &f.vector_to_base(&n),
                theta,
                &current,
            ) {
                Ok(q_c) => {
                    let mut s = standoff;
                    let q_pre = loop {
                        let p_pre = p_c - n * s;
                        match f.ik_fixed_q34(q1, &f.point_to_base(&p_pre), q_c.q34(), &q_c) {
                            Ok(q) => break q,
                            Err(_) if s > 1.0 => s *= 0.5,
                            Err(_) => {
                                s = 0.0;
                                break q_c;
                            }
                        }
                    };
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
        self.state.q_s = target.q_s;
        self.state.planned = target.forces_hand;
        self.state.status.plan_id = target.plan_id;
        self.state.status.in_contact = [false; 4];
        self.state.status.reason = Reason::None;
        self.enter(Phase::Preshape, fb.stamp_ns);
    }

    /// Interpolates every finger's joint move for the phase time; true when all have arrived.
    fn joint_move(&mut self, fb: &Feedback) -> bool {
        let t = self.phase_time(fb.stamp_ns);
        let speed = self.config.move_speed_rad_s;
        let mut done = true;
        for i in 0..4 {
            let f = &self.fingers[i];
            let fs = &mut self.state.fingers[i];
            // The goal as the reference will be clamped, so that "arrived" can happen.
            let (a, b) = (
                fs.move_from.to_array(),
                clamp_inside(f, &fs.move_to, &self.config).to_array(),
            );
            let mut duration: f64 = 0.0;
            for k in 0..5 {
                let v = match k {
                    0 => f.limits.get(Joint::Q1).velocity.max(1e-9),
                    4 => speed * 100.0,
                    _ => speed,
                };
                duration = duration.max((b[k] - a[k]).abs() / v);
            }
            let s = if duration > 0.0 {
                (t / duration).min(1.0)
            } else {
                1.0
            };
            let mut r = [0.0; 5];
            for k in 0..5 {
                r[k] = a[k] + (b[k] - a[k]) * s;
            }
            fs.q_ref = FingerJoints::from_array(r);
            let q = fb.joints(i).to_array();
            for k in 0..5 {
                let used = k != 0 || f.has_base_joint;
                if used && (s < 1.0 || (q[k] - b[k]).abs() > MOVE_TOL[k]) {
                    done = false;
                }
            }
        }
        done
    }

    /// Force control of one finger in contact (eq. 50): Δp_d from a PI on the force error,
    /// then q_d = g(p_0 + Δp_d) with q3 + q4 held at Q34(q2⁰).
    fn force_control(&mut self, i: usize, f_ref: Vec3, normal: Vec3, dt: f64) {
        let g = self.config.gains;
        let f = &self.fingers[i];
        let fs = &mut self.state.fingers[i];
        let error = fs.force_filtered - f_ref;
        let previous = fs.force_integral;
        // No integration inside the estimate's own uncertainty: chasing it only makes the
        // joints stick and slip. Along the surface only a fraction integrates (see
        // Gains::tangential_integral_fraction).
        if error.norm() > g.force_deadband_n {
            fs.force_integral += match normal.try_normalize(1e-12) {
                Some(n) => {
                    let normal_part = n * error.dot(&n);
                    normal_part + (error - normal_part) * g.tangential_integral_fraction
                }
                None => error,
            } * dt;
        }
        let mut target = -(error * g.kfp + fs.force_integral * g.kfi);
        if target.norm() > g.max_offset_mm {
            // Anti-windup: keep the integral where it was and bound the offset.
            fs.force_integral = previous;
            target = -(error * g.kfp + fs.force_integral * g.kfi);
            target *= g.max_offset_mm / target.norm().max(g.max_offset_mm);
        }
        // The fingertip reference moves at a bounded speed.
        let step = target - fs.offset;
        let max_step = g.max_offset_rate_mm_s * dt;
        fs.offset += if step.norm() > max_step {
            step * (max_step / step.norm())
        } else {
            step
        };
        let p_d = fs.p0_hand + fs.offset;
        // q1 as the reference holds it: q_s moved inside the joint-limit margins (a planned
        // q_s on its limit, as the door mirror's (0, 0), would otherwise make every IK
        // solution "jump" by the margin and be refused).
        let q1 = if i < 2 { fs.q_ref.q1 } else { 0.0 };
        let p_d_base = f.point_to_base(&p_d);
        match f.ik_fixed_q34(q1, &p_d_base, fs.q34_hold, &fs.q_ref) {
            Ok(q) if continues(&fs.q_ref, &q) => fs.q_ref = q,
            _ => {
                // No continuous solution with q3 + q4 held: the fingertip is near a
                // singularity of that IK (its distance from the q2 axis at the minimum |Z45|,
                // as the door mirror's finger 0). Step toward p_d by damped least squares on
                // q2..q5 instead, so the reference keeps following the force loop.
                let (pose, j) = f.fk_and_jacobian(&fs.q_ref);
                let j = joints_2_to_5(&j);
                let dp = p_d_base - pose.p;
                let jjt = j * j.transpose() + nalgebra::Matrix3::identity() * DLS_DAMPING_MM2;
                if let Some(inv) = jjt.try_inverse() {
                    let dq = j.transpose() * (inv * dp);
                    let mut q = fs.q_ref.to_array();
                    for k in 0..4 {
                        q[k + 1] += dq[k].clamp(-MAX_REF_STEP[k + 1], MAX_REF_STEP[k + 1]);
                    }
                    fs.q_ref = clamp_inside(f, &FingerJoints::from_array(q), &self.config);
                    fs.q34_hold = fs.q_ref.q34();
                }
            }
        }
        self.state.status.force_ref[i] = f_ref;
        self.state.fingers[i].force_ff = f_ref;
    }

    fn sequence(&mut self, fb: &Feedback, dt: f64) {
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
                if self.joint_move(fb) {
                    for fs in &mut self.state.fingers {
                        fs.approach_mm = 0.0;
                        fs.q_ref = fs.move_to;
                    }
                    self.enter(Phase::Approach, fb.stamp_ns);
                } else if t > cfg.phase_timeout_s[0] {
                    self.fault(Reason::PreshapeTimeout, fb);
                }
            }
            Phase::Approach => {
                let Some(target) = self.state.target else {
                    return;
                };
                for i in 0..4 {
                    if self.state.status.in_contact[i] {
                        let n = target.normals_hand[i].normalize();
                        self.force_control(i, n * cfg.contact_force_n, n, dt);
                        continue;
                    }
                    let f = &self.fingers[i];
                    let n = target.normals_hand[i].normalize();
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
                        // branch on the way).
                        let s = fs.approach_mm / fs.standoff_mm.max(1e-9);
                        let (a, b) = (fs.standoff.to_array(), fs.contact.to_array());
                        fs.q_ref = FingerJoints::from_array(core::array::from_fn(|k| {
                            a[k] + (b[k] - a[k]) * s
                        }));
                    } else {
                        // Past it (the part is not where it was planned): on along n.
                        let p_d = target.contacts_hand[i] + n * (fs.approach_mm - fs.standoff_mm);
                        let q1 = if i < 2 { self.state.q_s[i] } else { 0.0 };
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
                } else if t > cfg.phase_timeout_s[1] {
                    self.fault(Reason::ApproachTimeout, fb);
                }
            }
            Phase::Squeeze | Phase::Hold => {
                let mut converged = ramp >= 1.0;
                for i in 0..4 {
                    let fs = &self.state.fingers[i];
                    let f_ref = fs.ramp_from + (self.state.planned[i] - fs.ramp_from) * ramp;
                    let n = self
                        .state
                        .target
                        .map_or(Vec3::zeros(), |t| t.normals_hand[i]);
                    self.force_control(i, f_ref, n, dt);
                    let err = (self.state.fingers[i].force_filtered - f_ref).norm();
                    converged &= err <= cfg.converged_fraction * f_ref.norm() + 0.05;
                }
                if self.state.status.phase == Phase::Squeeze {
                    if converged {
                        for i in 0..4 {
                            self.state.fingers[i].ramp_from = self.state.planned[i];
                        }
                        self.enter(Phase::Hold, fb.stamp_ns);
                    } else if t > cfg.phase_timeout_s[2] {
                        self.fault(Reason::SqueezeTimeout, fb);
                    }
                }
            }
            Phase::Release => {
                if t < cfg.force_ramp_s {
                    for i in 0..4 {
                        let f_ref = self.state.fingers[i].ramp_from * (1.0 - ramp);
                        let n = self
                            .state
                            .target
                            .map_or(Vec3::zeros(), |t| t.normals_hand[i]);
                        self.force_control(i, f_ref, n, dt);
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
                    let done = self.joint_move(fb);
                    self.state.phase_start_ns = saved;
                    if done {
                        self.state.target = None;
                        self.state.status.in_contact = [false; 4];
                        self.hold_here(fb);
                        self.enter(Phase::Idle, fb.stamp_ns);
                    } else if t > cfg.phase_timeout_s[3] {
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

/// A joint reference kept the limit margin inside the limits (|q3 + q4| too, by moving q3).
fn clamp_inside(f: &Finger, q: &FingerJoints, cfg: &ControllerConfig) -> FingerJoints {
    let mut out = [0.0; 5];
    for joint in Joint::ALL {
        let l = f.limits.get(joint);
        let margin = cfg.limit_margin(joint);
        let (lo, hi) = if l.range() > 2.0 * margin {
            (l.lower + margin, l.upper - margin)
        } else {
            (l.lower, l.upper)
        };
        out[joint.index()] = q.get(joint).clamp(lo, hi);
    }
    let mut q = FingerJoints::from_array(out);
    let m = f.limits.q34_abs_max - cfg.limit_margin_rad;
    if q.q34().abs() > m {
        q.q3 = q.q34().clamp(-m, m) - q.q4;
    }
    q
}

fn request_is_finite(r: &Request) -> bool {
    let v = |x: &Vec3| x.iter().all(|c| c.is_finite());
    match r {
        Request::Grasp(t) => {
            t.q_s.iter().all(|x| x.is_finite())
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
