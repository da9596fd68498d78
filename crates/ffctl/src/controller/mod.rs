//! The tick: supervisor ([`supervisor`]), sequencer ([`sequencer`]), force estimator, force
//! controller of eq. (50) ([`force_control`]), joint PID of eq. (49).
//!
//! `Controller::tick` is a pure function of the controller's state and its arguments: it
//! reads no clock (time is the feedback's bus stamp), allocates nothing, takes no lock and
//! logs nothing, so the same inputs give bit-identical commands (what replay relies on).
mod force_control;
mod sequencer;
mod supervisor;

pub use force_control::internal_part;

use ffkin::{Finger, FingerJoints, HandModel, Joint, Mat3x4, Vec3, Vec4, joints_2_to_5};

use crate::config::ControllerConfig;
use crate::estimator::estimate_from_jacobian;
use crate::pid::{JointPid, PidGains, PidInput};
use crate::types::{
    Command, Feedback, GraspTarget, Inputs, JointCommand, JointMode, Phase, Status,
};

/// Joint position tolerance for "a move is done": rad, and mm for the prismatic joints.
const MOVE_TOL: [f64; 5] = [0.5, 0.02, 0.02, 0.02, 0.5];

/// The normal force must stay above the threshold this long to count as contact, s
/// (inertial torques of a move would otherwise read as a force).
const CONTACT_CONFIRM_S: f64 = 0.05;

/// Per finger: the Jacobian of joints 2..5 in the hand frame, and the gravity torques.
type FingerModels = ([Mat3x4; 4], [Vec4; 4]);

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
    pub q_s_mm: [f64; 2],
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

    /// One control cycle: `feedback` in, `out` written (every joint, every tick).
    pub fn tick(&mut self, feedback: &Feedback, inputs: &Inputs, out: &mut Command) {
        let fb = feedback;
        self.state.status.counters.ticks += 1;
        out.answers_sequence = fb.sequence;
        let (finite, dt) = self.supervise_inputs(fb, inputs);
        let gravity = if finite {
            inputs.gravity_hand
        } else {
            Vec3::zeros()
        };
        let models = self.finger_models(fb, finite, &gravity);
        self.estimate_forces(fb, finite, dt, &models);
        if finite {
            self.supervise_limits(fb);
        }
        self.handle_request(&inputs.request, fb);
        self.sequence(fb, dt);
        if finite {
            self.supervise_tracking(fb);
        }
        self.drive_outputs(fb, finite, dt, &models, out);
        self.supervise_outputs(fb, out);
        self.state.status.phase_time_s = self.phase_time(fb.stamp_ns);
    }

    /// Per finger once: the Jacobian of joints 2..5 in the hand frame and the gravity
    /// torques (the estimator and the feedforward share them); zero for non-finite inputs.
    /// A finger in contact is read at the point where its pad bears ([`Self::bearing_pad`]).
    fn finger_models(
        &self,
        fb: &Feedback,
        finite: bool,
        gravity: &Vec3,
    ) -> ([Mat3x4; 4], [Vec4; 4]) {
        let mut jac_hand = [Mat3x4::zeros(); 4];
        let mut tau_g = [Vec4::zeros(); 4];
        if finite {
            for i in 0..4 {
                let f = &self.fingers[i];
                let q = fb.joints(i);
                let j = match self.bearing_pad(i, &q) {
                    Some(point_pad) => f.pad_point_and_jacobian(&q, &point_pad).1,
                    None => f.jacobian(&q),
                };
                jac_hand[i] = f.base_rotation() * joints_2_to_5(&j);
                tau_g[i] = f.gravity_torques_hand(&q, gravity);
            }
        }
        (jac_hand, tau_g)
    }

    /// Where finger `i`'s pad bears at `q`, pad frame, mm, while it is in contact and the
    /// pad has a stiffness: its tilt against the planned contact normal and its reference's
    /// normal force (at least the contact threshold) through [`ffkin::bearing_point`].
    fn bearing_pad(&self, i: usize, q: &FingerJoints) -> Option<Vec3> {
        let k = self.config.pad_stiffness_n_per_mm;
        if k <= 0.0 || !self.state.status.in_contact[i] {
            return None;
        }
        let f = &self.fingers[i];
        let pad = f.pad.as_ref()?;
        let n_hand = self.state.target.as_ref()?.normals_hand[i].try_normalize(1e-12)?;
        let pose = f.fk(q);
        let n_base = f.vector_to_base(&n_hand);
        let n_pad = Vec3::new(
            n_base.dot(&pose.x5),
            n_base.dot(&pose.y5),
            n_base.dot(&pose.z5),
        );
        let force_n = self.state.status.force_ref[i]
            .dot(&n_hand)
            .max(self.config.contact_force_n);
        Some(ffkin::bearing_point(pad, &n_pad, force_n, k))
    }

    /// The force estimates of eq. (46)–(48), their low-pass and the live margins d.
    fn estimate_forces(&mut self, fb: &Feedback, finite: bool, dt: f64, models: &FingerModels) {
        let cfg = self.config;
        let (jac_hand, tau_g) = models;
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
            // By reference: the target holds the polyhedra (kilobytes), not to be copied per tick.
            s.margin[i] = self
                .state
                .target
                .as_ref()
                .map_or(f64::INFINITY, |t| t.polyhedra[i].margin(&est.mean));
            margin_min = margin_min.min(s.margin[i]);
            let fs = &mut self.state.fingers[i];
            if est.mean.iter().all(|x| x.is_finite()) {
                let alpha = dt / (dt + cfg.gains.force_filter_s);
                fs.force_filtered += (est.mean - fs.force_filtered) * alpha;
            }
        }
        self.state.status.margin_min = margin_min;
    }

    /// Outputs: q1 position-held, q2..q5 by the joint PID of eq. (49) with gravity and
    /// force feedforward; efforts bounded by the limits (a fraction of them in Fault).
    fn drive_outputs(
        &mut self,
        fb: &Feedback,
        finite: bool,
        dt: f64,
        models: &FingerModels,
        out: &mut Command,
    ) {
        let cfg = self.config;
        let fraction = if self.state.status.phase == Phase::Fault {
            cfg.safe_effort_fraction
        } else {
            1.0
        };
        let (jac_hand, tau_g) = models;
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
                let gains = PidGains {
                    kp: g.kp[k],
                    kv: g.kv[k],
                    ki: g.ki[k],
                    effort_limit: tau_max[k],
                    integral_limit: g.integral_limit_fraction * f.tau_max()[k],
                };
                let input = PidInput {
                    q_d: q_ref.get(Joint::ALL[joint]),
                    q: pos,
                    q_dot: vel,
                    feedforward: ff[k],
                };
                let terms = self.state.fingers[i].pid[k].step(&gains, input, dt);
                saturated |= terms.saturated;
                cmd[joint] = JointCommand {
                    mode: JointMode::Torque,
                    position: 0.0,
                    effort: terms.output,
                };
            }
        }
        self.state.status.saturated = saturated;
    }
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
