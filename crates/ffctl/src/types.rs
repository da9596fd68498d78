//! What the tick reads and writes: plain fixed-size structs (the daemon maps wire frames onto
//! them). Per finger five joint slots q1..q5; fingers 2 and 3 have no q1 (its slot is unused).

use ffkin::{FingerJoints, Vec3};

/// Most rows of a constraint polyhedron the margin check takes (2K − 2 for K = 32).
pub const MAX_MARGIN_ROWS: usize = 62;

/// Status bit of a drive: the drive reports a fault.
pub const DRIVE_FAULT: u32 = 1 << 0;

/// One joint as the bus reports it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointFeedback {
    /// Position: mm (q1, q5) or rad (q2..q4).
    pub position: f64,
    /// Velocity: mm/s or rad/s.
    pub velocity: f64,
    /// Measured effort: force N (q1, q5) or torque N·mm (q2..q4).
    pub effort: f64,
    /// Drive status word ([`DRIVE_FAULT`], …).
    pub status: u32,
}

/// One bus cycle's feedback.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Feedback {
    /// Bus sequence number (one per cycle).
    pub sequence: u64,
    /// Bus time stamp, ns: the tick's only clock.
    pub stamp_ns: u64,
    /// Per finger, q1..q5.
    pub fingers: [[JointFeedback; 5]; 4],
}

impl Feedback {
    /// The measured joints of finger `i`.
    pub fn joints(&self, i: usize) -> FingerJoints {
        let j = &self.fingers[i];
        FingerJoints {
            q1: j[0].position,
            q2: j[1].position,
            q3: j[2].position,
            q4: j[3].position,
            q5: j[4].position,
        }
    }
}

/// Unit rows `a·f ≤ b` of a contact's constraint polyhedron in the hand frame (from the
/// planner), for the live margin d = min_l (b_l − a_l·f).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarginRows {
    /// Rows in use.
    pub len: usize,
    /// Unit normals a_l.
    pub a: [Vec3; MAX_MARGIN_ROWS],
    /// Offsets b_l, N.
    pub b: [f64; MAX_MARGIN_ROWS],
}

impl MarginRows {
    /// No rows: the margin is +∞.
    pub const NONE: MarginRows = MarginRows {
        len: 0,
        a: [Vec3::new(0.0, 0.0, 0.0); MAX_MARGIN_ROWS],
        b: [0.0; MAX_MARGIN_ROWS],
    };

    /// d = min_l (b_l − a_l·f), N (+∞ without rows).
    pub fn margin(&self, f: &Vec3) -> f64 {
        let mut d = f64::INFINITY;
        for l in 0..self.len.min(MAX_MARGIN_ROWS) {
            d = d.min(self.b[l] - self.a[l].dot(f));
        }
        d
    }

    /// The rows `(a_l, b_l)` in order; those beyond [`MAX_MARGIN_ROWS`] are dropped.
    pub fn from_rows(rows: impl IntoIterator<Item = (Vec3, f64)>) -> MarginRows {
        let mut m = MarginRows::NONE;
        for (a, b) in rows.into_iter().take(MAX_MARGIN_ROWS) {
            m.a[m.len] = a;
            m.b[m.len] = b;
            m.len += 1;
        }
        m
    }
}

impl Default for MarginRows {
    fn default() -> Self {
        Self::NONE
    }
}

/// A planned grasp, handed to the tick by the daemon.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraspTarget {
    /// Plan id (for the state the clients see).
    pub plan_id: u32,
    /// Base joints q_s = [q01, q11], mm.
    pub q_s_mm: [f64; 2],
    /// Contact points, hand frame, mm.
    pub contacts_hand: [Vec3; 4],
    /// Inward contact normals, hand frame.
    pub normals_hand: [Vec3; 4],
    /// Planned contact forces, hand frame, N.
    pub forces_hand: [Vec3; 4],
    /// Each contact's constraint polyhedron, hand frame.
    pub polyhedra: [MarginRows; 4],
    /// The joint solution at the contacts that the plan's polyhedra were built for: it seeds
    /// the controller's IK, so that the fingers take that branch. `None`: the current joints
    /// seed it (recordings made before the plan carried its solution).
    pub contact_joints: Option<[FingerJoints; 4]>,
}

/// What a client asked for at this tick.
// A grasp target is a few kilobytes held inline: boxing it would put a heap allocation on the
// real-time path.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Request {
    /// Nothing new.
    #[default]
    None,
    /// Start a grasp of this target (from Idle).
    Grasp(GraspTarget),
    /// New force references for the grasp held (a re-plan for a new gravity direction).
    UpdateForces([Vec3; 4]),
    /// Ramp the forces down and open (from Squeeze or Hold).
    Release,
    /// Go to the safe state now.
    Abort,
    /// Leave Fault for Idle.
    ResetFault,
}

impl Request {
    /// Whether a controller in `phase` takes this request; it refuses (and counts) the
    /// others. The daemon's control server asks the same before a request reaches the loop.
    pub fn accepted_in(&self, phase: Phase) -> bool {
        match self {
            Request::None | Request::Abort => true,
            Request::Grasp(_) => phase == Phase::Idle,
            Request::UpdateForces(_) => matches!(phase, Phase::Squeeze | Phase::Hold),
            Request::Release => matches!(phase, Phase::Approach | Phase::Squeeze | Phase::Hold),
            Request::ResetFault => phase == Phase::Fault,
        }
    }
}

/// The inputs of one tick besides the feedback.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inputs {
    /// A client's request.
    pub request: Request,
    /// Gravity in the hand frame, m/s² (the hand's orientation).
    pub gravity_hand: Vec3,
    /// The daemon's own wall clock saw no feedback frame for its bus timeout: `feedback` is
    /// the last frame received, given again. The tick declares [`Reason::StaleFeedback`],
    /// integrates nothing (no time passes for the controller) and outputs the safe state.
    pub bus_silent: bool,
}

/// How a joint is driven.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(u32)]
pub enum JointMode {
    /// Drive off.
    #[default]
    Off = 0,
    /// The drive holds `position` (the ball-screw base joints q1).
    Position = 1,
    /// The drive applies `effort`.
    Torque = 2,
}

/// One joint's set-point.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointCommand {
    /// Mode.
    pub mode: JointMode,
    /// Position set-point (Position mode): mm or rad.
    pub position: f64,
    /// Effort set-point (Torque mode): N or N·mm.
    pub effort: f64,
}

/// One tick's output to the bus.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Command {
    /// The feedback sequence this command answers.
    pub answers_sequence: u64,
    /// Per finger, q1..q5.
    pub fingers: [[JointCommand; 5]; 4],
}

/// Grasp phases.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(u32)]
pub enum Phase {
    /// Holding still, no grasp.
    #[default]
    Idle = 0,
    /// Base joints to q_s, fingertips to a stand-off along each normal.
    Preshape = 1,
    /// Toward the contacts at a limited speed until each finger feels its contact.
    Approach = 2,
    /// Force references ramp to the planned forces.
    Squeeze = 3,
    /// Tracking the force references.
    Hold = 4,
    /// Forces ramp down, fingers open.
    Release = 5,
    /// The safe state, with a reason.
    Fault = 6,
}

impl Phase {
    /// Every phase.
    pub const ALL: [Phase; 7] = [
        Phase::Idle,
        Phase::Preshape,
        Phase::Approach,
        Phase::Squeeze,
        Phase::Hold,
        Phase::Release,
        Phase::Fault,
    ];
}

/// Why the controller is in Fault (or the last fault): a code, never a string.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(u32)]
pub enum Reason {
    /// No fault.
    #[default]
    None = 0,
    /// A client aborted.
    Aborted = 1,
    /// No feedback within the bus timeout (the daemon's wall clock), bus stamps further
    /// apart than the stale timeout, or too many missed frames.
    StaleFeedback = 2,
    /// The bus time stamp did not advance.
    BadTimestamp = 3,
    /// A non-finite number in the feedback or the inputs.
    NonFinite = 4,
    /// A drive reported a fault.
    DriveFault = 5,
    /// A joint left its limits (with the margin).
    JointLimit = 6,
    /// |q3 + q4| exceeded π/2 (with the margin).
    Q34Limit = 7,
    /// An actuator stayed saturated longer than allowed.
    ActuatorSaturation = 8,
    /// An estimated force stayed outside its constraint polyhedron (slipping or at a torque
    /// limit) longer than allowed.
    ForceOutsidePolyhedron = 9,
    /// Preshape did not finish in time.
    PreshapeTimeout = 10,
    /// Approach did not find every contact in time.
    ApproachTimeout = 11,
    /// A finger went past its contact by the allowed overtravel without feeling it.
    ContactMissing = 12,
    /// Squeeze did not converge in time.
    SqueezeTimeout = 13,
    /// Release did not finish in time.
    ReleaseTimeout = 14,
    /// The grasp target cannot be reached (IK).
    Unreachable = 15,
    /// A request that the current phase does not accept (not a fault: counted).
    RequestRefused = 16,
    /// A joint did not follow its moving reference (a frozen encoder, a blocked joint or a
    /// drive that does not act): in a joint move, the measured position stayed further than
    /// the tracking tolerance from the reference for longer than the tracking timeout.
    TrackingError = 17,
}

impl Reason {
    /// Every reason.
    pub const ALL: [Reason; 18] = [
        Reason::None,
        Reason::Aborted,
        Reason::StaleFeedback,
        Reason::BadTimestamp,
        Reason::NonFinite,
        Reason::DriveFault,
        Reason::JointLimit,
        Reason::Q34Limit,
        Reason::ActuatorSaturation,
        Reason::ForceOutsidePolyhedron,
        Reason::PreshapeTimeout,
        Reason::ApproachTimeout,
        Reason::ContactMissing,
        Reason::SqueezeTimeout,
        Reason::ReleaseTimeout,
        Reason::Unreachable,
        Reason::RequestRefused,
        Reason::TrackingError,
    ];
}

/// Event counters (never reset by the tick).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Ticks run.
    pub ticks: u64,
    /// Sequence numbers skipped by the bus.
    pub sequence_gaps: u64,
    /// Feedback older than the timeout, and ticks on a silent bus.
    pub stale_frames: u64,
    /// Ticks on which some joint was outside its tracking tolerance in a joint move.
    pub tracking_violations: u64,
    /// Frames with a non-finite number.
    pub non_finite: u64,
    /// Ticks with at least one saturated actuator.
    pub saturated_ticks: u64,
    /// Ticks with a joint outside its limits.
    pub limit_violations: u64,
    /// Ticks with an estimated force outside its polyhedron.
    pub margin_violations: u64,
    /// Requests refused.
    pub requests_refused: u64,
    /// Faults entered.
    pub faults: u64,
}

/// The controller's report after every tick (what the daemon publishes).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Status {
    /// Phase.
    pub phase: Phase,
    /// Fault reason (or the last refused request).
    pub reason: Reason,
    /// Plan id of the grasp.
    pub plan_id: u32,
    /// Mean force estimate per finger, hand frame, N (eq. 47).
    pub force_mean: [Vec3; 4],
    /// Lower bound of the estimate (axis-aligned box of the friction zonotope), N.
    pub force_lower: [Vec3; 4],
    /// Upper bound of the estimate, N.
    pub force_upper: [Vec3; 4],
    /// Least-squares residual ‖τ − Jᵀf‖ per finger (N·mm and N mixed, as the torques).
    pub residual: [f64; 4],
    /// Force references, hand frame, N.
    pub force_ref: [Vec3; 4],
    /// Live margin d per finger, N (+∞ without a polyhedron).
    pub margin: [f64; 4],
    /// min over the fingers of `margin`.
    pub margin_min: f64,
    /// Per finger: true once Approach felt the contact.
    pub in_contact: [bool; 4],
    /// Some actuator saturated at this tick.
    pub saturated: bool,
    /// Seconds in the current phase (bus time).
    pub phase_time_s: f64,
    /// Counters.
    pub counters: Counters,
}
