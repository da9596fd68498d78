//! The frames: `#[repr(C)]` plain old data, one version field each, only integers, floats
//! and byte arrays (every byte pattern is a valid value; meaning is checked by
//! [`crate::validate`]). The byte layout is documented in `docs/wire.md` and tested against it.
//!
//! Units as everywhere in ffhand: mm, rad, N, N·mm, s; stamps in ns. Byte order is the host's
//! (shared memory never leaves the machine).
//!
//! One file, over 600 lines on purpose: the wire is every frame field by field with its unit,
//! read in one place beside `docs/wire.md`; split, a reader would page between files to see
//! one frame's layout.

use iceoryx2::prelude::ZeroCopySend;

/// The wire version; every frame carries it and a receiver refuses any other.
pub const WIRE_VERSION: u32 = 3;
/// The first wire version with today's bus frames (`BusFeedback`, `BusCommand`): version 3
/// changed `ControlResponse` only, so a recording from this version on replays; its commands
/// are compared with their version field taken as recorded.
pub const BUS_LAYOUT_SINCE: u32 = 2;
/// Number of bus axes: fingers 0 and 1 have q1..q5, fingers 2 and 3 q2..q5.
pub const AXES: usize = 18;
/// Number of fingers.
pub const FINGERS: usize = 4;
/// Bytes of an object name (UTF-8, NUL padded).
pub const NAME_LEN: usize = 64;
/// Bytes of a response message (UTF-8, NUL padded).
pub const MESSAGE_LEN: usize = 128;

/// First axis of each finger.
pub const FINGER_FIRST_AXIS: [usize; FINGERS] = [0, 5, 10, 14];
/// First joint (1-based, q1..q5) of each finger on the bus.
pub const FINGER_FIRST_JOINT: [usize; FINGERS] = [1, 1, 2, 2];

/// The bus axis of joint `joint` (1..=5) of finger `finger`, `None` for the missing q1 of
/// fingers 2 and 3 (and for indices out of range).
pub const fn axis_index(finger: usize, joint: usize) -> Option<usize> {
    if finger >= FINGERS || joint < FINGER_FIRST_JOINT[finger] || joint > 5 {
        return None;
    }
    Some(FINGER_FIRST_AXIS[finger] + joint - FINGER_FIRST_JOINT[finger])
}

/// The (finger, joint 1..=5) of bus axis `axis`.
pub const fn axis_joint(axis: usize) -> Option<(usize, usize)> {
    let mut finger = FINGERS;
    while finger > 0 {
        finger -= 1;
        if axis >= FINGER_FIRST_AXIS[finger] {
            let joint = FINGER_FIRST_JOINT[finger] + axis - FINGER_FIRST_AXIS[finger];
            return if joint <= 5 {
                Some((finger, joint))
            } else {
                None
            };
        }
    }
    None
}

/// Status bits of one axis ([`AxisFeedback::status`]).
pub mod axis_status {
    /// The drive reports a fault (same bit as `ffctl::DRIVE_FAULT`).
    pub const FAULT: u32 = 1 << 0;
    /// The drive limited its output to its torque (force) limit this cycle.
    pub const SATURATED: u32 = 1 << 1;
    /// The drive is powered and follows commands.
    pub const ENABLED: u32 = 1 << 2;
    /// Every defined bit.
    pub const ALL: u32 = FAULT | SATURATED | ENABLED;
}

/// Status bits of the bus ([`BusFeedback::bus_status`]).
pub mod bus_status {
    /// The bus is a simulator.
    pub const SIMULATED: u32 = 1 << 0;
    /// The bus advances one cycle per command (lockstep), not by the clock.
    pub const LOCKSTEP: u32 = 1 << 1;
    /// No valid command arrived for the previous cycle; the drives kept the last one.
    pub const COMMAND_MISSED: u32 = 1 << 2;
    /// Every defined bit.
    pub const ALL: u32 = SIMULATED | LOCKSTEP | COMMAND_MISSED;
}

/// Drive modes ([`AxisCommand::mode`]).
pub mod axis_mode {
    /// Drive off (no torque).
    pub const OFF: u32 = 0;
    /// The drive holds `position` with its own servo (the ball-screw base joints q1).
    pub const POSITION: u32 = 1;
    /// The drive applies `effort`.
    pub const TORQUE: u32 = 2;
}

/// One axis of a [`BusFeedback`].
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("ffhand::AxisFeedback")]
#[repr(C)]
pub struct AxisFeedback {
    /// Position: mm (q1, q5) or rad (q2..q4).
    pub position: f64,
    /// Velocity: mm/s or rad/s.
    pub velocity: f64,
    /// Measured effort: force N (q1, q5) or torque N·mm (q2..q4), at the joint.
    pub effort: f64,
    /// [`axis_status`] bits.
    pub status: u32,
    /// Zero.
    pub reserved: u32,
}

/// Bus → daemon, once per bus cycle (service `<prefix>/bus/feedback`).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("ffhand::BusFeedback")]
#[repr(C)]
pub struct BusFeedback {
    /// [`WIRE_VERSION`].
    pub version: u32,
    /// [`bus_status`] bits.
    pub bus_status: u32,
    /// Cycle number, +1 per cycle.
    pub sequence: u64,
    /// Bus time of the sample, ns (monotonic, the controller's only clock).
    pub stamp_ns: u64,
    /// The axes, in [`axis_index`] order.
    pub axes: [AxisFeedback; AXES],
}

/// One axis of a [`BusCommand`].
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("ffhand::AxisCommand")]
#[repr(C)]
pub struct AxisCommand {
    /// [`axis_mode`].
    pub mode: u32,
    /// Zero.
    pub reserved: u32,
    /// Position set-point (POSITION): mm or rad.
    pub position: f64,
    /// Effort set-point (TORQUE): N or N·mm, at the joint.
    pub effort: f64,
}

/// Daemon → bus, once per feedback frame (service `<prefix>/bus/command`).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("ffhand::BusCommand")]
#[repr(C)]
pub struct BusCommand {
    /// [`WIRE_VERSION`].
    pub version: u32,
    /// Zero.
    pub reserved: u32,
    /// The daemon's command number, +1 per command.
    pub sequence: u64,
    /// The [`BusFeedback::sequence`] this command answers.
    pub answers_sequence: u64,
    /// The axes, in [`axis_index`] order.
    pub axes: [AxisCommand; AXES],
}

/// The daemon's loop statistics (in [`HandState`] and the statistics response).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("ffhand::LoopStats")]
#[repr(C)]
pub struct LoopStats {
    /// Control cycles run.
    pub cycles: u64,
    /// Feedback received → command published of the last cycle (daemon's clock), ns.
    pub last_cycle_ns: u64,
    /// Largest feedback → command time so far, ns.
    pub max_cycle_ns: u64,
    /// Largest |feedback period − nominal period| so far, between the receipts of consecutive
    /// frames by the daemon's monotonic clock (real-time buses; a lockstep bus has no
    /// period), ns.
    pub max_jitter_ns: u64,
    /// Cycles whose command left later than the deadline (or feedback that never came).
    pub deadline_misses: u64,
    /// Feedback frames older than the timeout, or waits that timed out.
    pub stale_frames: u64,
    /// Received bus frames that failed validation (dropped).
    pub bad_frames: u64,
    /// Client requests that failed validation or were refused.
    pub bad_requests: u64,
    /// Bus sequence numbers skipped.
    pub sequence_gaps: u64,
    /// Recorder records dropped because its queue was full.
    pub recorder_drops: u64,
    /// Force LP re-solves applied (gravity following).
    pub replans: u64,
    /// Feedback frames that repeated the last one's sequence (a lockstep bus re-sends when
    /// its command is late): not ticked on, the last command published again.
    pub duplicate_frames: u64,
    /// Command or state publishes that failed (the frame was not sent).
    pub publish_failures: u64,
    /// SCHED_FIFO priority the RT thread runs at, 0 = the normal scheduler.
    pub rt_priority: u64,
}

/// Daemon → clients, every cycle (service `<prefix>/state`, history 1).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("ffhand::HandState")]
#[repr(C)]
pub struct HandState {
    /// [`WIRE_VERSION`].
    pub version: u32,
    /// Grasp phase: 0 idle, 1 preshape, 2 approach, 3 squeeze, 4 hold, 5 release, 6 fault.
    pub phase: u32,
    /// Reason code of the fault or the last refused request (ffctl `Reason`), 0 none.
    pub reason: u32,
    /// Plan id of the active grasp, 0 none.
    pub plan_id: u32,
    /// Bit i: finger i is in contact.
    pub in_contact_mask: u32,
    /// 1 if an actuator saturated this cycle, else 0.
    pub saturated: u32,
    /// The feedback sequence of this cycle.
    pub sequence: u64,
    /// The bus stamp of this cycle, ns.
    pub stamp_ns: u64,
    /// Client id of the control lease holder, 0 none.
    pub lease_holder: u64,
    /// Joint positions, [`axis_index`] order, mm / rad.
    pub positions: [f64; AXES],
    /// Joint efforts measured, N / N·mm.
    pub efforts: [f64; AXES],
    /// Estimated contact force per finger, hand frame, N (eq. 47).
    pub force_mean_hand: [[f64; 3]; FINGERS],
    /// Lower bound of the estimate (hyperstatic friction interval), N.
    pub force_lower_hand: [[f64; 3]; FINGERS],
    /// Upper bound of the estimate, N.
    pub force_upper_hand: [[f64; 3]; FINGERS],
    /// Force reference per finger, hand frame, N.
    pub force_ref_hand: [[f64; 3]; FINGERS],
    /// Live margin d per finger, N (+∞ without a grasp).
    pub margin: [f64; FINGERS],
    /// Least live margin, N (+∞ without a grasp).
    pub margin_min: f64,
    /// Allowable disturbance ξ of the active plan at the current gravity, N (0 none).
    pub xi: f64,
    /// Gravity (minus the hand's acceleration) in the hand frame, m/s².
    pub gravity_hand_mps2: [f64; 3],
    /// Seconds in the current phase (bus time).
    pub phase_time_s: f64,
    /// Loop statistics.
    pub stats: LoopStats,
}

/// Request codes ([`ControlRequest::code`]).
pub mod request_code {
    /// Liveness and a summary (phase, lease holder).
    pub const PING: u32 = 1;
    /// Plan a grasp of a library object (name, optional pose) — slow, answered when done.
    pub const PLAN: u32 = 2;
    /// Execute a plan (`plan_id`). Needs the lease.
    pub const GRASP: u32 = 3;
    /// Release the held part. Needs the lease.
    pub const RELEASE: u32 = 4;
    /// Stop into the safe state. Anyone may abort, unless the daemon's `abort_from` is
    /// "holder" (docs/security.md).
    pub const ABORT: u32 = 5;
    /// The hand's orientation as the gravity vector in Σh. Needs the lease.
    pub const SET_ORIENTATION: u32 = 6;
    /// Take the control lease (granted if free, expired or already held).
    pub const ACQUIRE_LEASE: u32 = 7;
    /// Give the lease back.
    pub const RELEASE_LEASE: u32 = 8;
    /// Loop statistics.
    pub const GET_STATISTICS: u32 = 9;
    /// Leave Fault for Idle. Needs the lease.
    pub const RESET_FAULT: u32 = 10;
    /// The largest code.
    pub const MAX: u32 = RESET_FAULT;

    /// The name of a request code as docs/wire.md spells it ("unknown" outside 1..=MAX).
    pub fn name(code: u32) -> &'static str {
        const NAMES: [&str; MAX as usize + 1] = [
            "none",
            "PING",
            "PLAN",
            "GRASP",
            "RELEASE",
            "ABORT",
            "SET_ORIENTATION",
            "ACQUIRE_LEASE",
            "RELEASE_LEASE",
            "GET_STATISTICS",
            "RESET_FAULT",
        ];
        NAMES.get(code as usize).copied().unwrap_or("unknown")
    }
}

/// Bits of [`ControlRequest::flags`] (PLAN).
pub mod plan_flags {
    /// `position_mm` / `rotation_wxyz` give the object's pose in Σh; without it the object
    /// model's initial pose is the starting guess.
    pub const USE_POSE: u32 = 1 << 0;
    /// Optimise the full object pose, not only its position (eq. 44 over SE(3)).
    pub const FULL_POSE: u32 = 1 << 1;
    /// Every defined bit.
    pub const ALL: u32 = USE_POSE | FULL_POSE;
}

/// Client → daemon (service `<prefix>/control`, request-response).
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("ffhand::ControlRequest")]
#[repr(C)]
pub struct ControlRequest {
    /// [`WIRE_VERSION`].
    pub version: u32,
    /// [`request_code`].
    pub code: u32,
    /// The client's id (non-zero, chosen at connect); the lease is held by an id.
    pub client_id: u64,
    /// The client's request number (echoed in the response).
    pub request_id: u64,
    /// GRASP: the plan to execute.
    pub plan_id: u32,
    /// PLAN: [`plan_flags`].
    pub flags: u32,
    /// PLAN: object name in the library (UTF-8, NUL padded, `[A-Za-z0-9_-]`).
    pub object_name: [u8; NAME_LEN],
    /// PLAN with USE_POSE: object origin in Σh, mm.
    pub position_mm: [f64; 3],
    /// PLAN with USE_POSE: object rotation Σh ← object, unit quaternion (w, x, y, z).
    pub rotation_wxyz: [f64; 4],
    /// SET_ORIENTATION: gravity minus the hand's acceleration, in Σh, m/s².
    pub gravity_hand_mps2: [f64; 3],
}

impl Default for ControlRequest {
    fn default() -> Self {
        Self {
            version: WIRE_VERSION,
            code: 0,
            client_id: 0,
            request_id: 0,
            plan_id: 0,
            flags: 0,
            object_name: [0; NAME_LEN],
            position_mm: [0.0; 3],
            rotation_wxyz: [1.0, 0.0, 0.0, 0.0],
            gravity_hand_mps2: [0.0; 3],
        }
    }
}

/// Response status codes ([`ControlResponse::status`]).
pub mod response_status {
    /// Done.
    pub const OK: u32 = 0;
    /// The request frame failed validation (the message says how).
    pub const BAD_REQUEST: u32 = 1;
    /// Another client holds the control lease.
    pub const LEASE_HELD: u32 = 2;
    /// No object of that name in the library.
    pub const UNKNOWN_OBJECT: u32 = 3;
    /// No plan of that id.
    pub const UNKNOWN_PLAN: u32 = 4;
    /// The planner found no feasible grasp.
    pub const PLAN_FAILED: u32 = 5;
    /// The controller's phase does not accept the request now.
    pub const REFUSED: u32 = 6;
    /// The planner is busy with another request.
    pub const BUSY: u32 = 7;
    /// The daemon failed internally (the message says how).
    pub const INTERNAL: u32 = 8;
    /// The largest code.
    pub const MAX: u32 = INTERNAL;
}

/// Daemon → client, one per request.
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("ffhand::ControlResponse")]
#[repr(C)]
pub struct ControlResponse {
    /// [`WIRE_VERSION`].
    pub version: u32,
    /// The request's code.
    pub code: u32,
    /// [`response_status`].
    pub status: u32,
    /// Grasp phase after the request (as [`HandState::phase`]).
    pub phase: u32,
    /// The request's `request_id`.
    pub request_id: u64,
    /// Client id of the lease holder after the request, 0 none.
    pub lease_holder: u64,
    /// PLAN: the new plan's id; GRASP: the plan executed.
    pub plan_id: u32,
    /// Reason code (as [`HandState::reason`]).
    pub reason: u32,
    /// PLAN: least normalised distance d_min of the forces to the polyhedra planes, N.
    pub d_min: f64,
    /// PLAN: allowable disturbance ξ, N.
    pub xi: f64,
    /// PLAN: equivalent allowable disturbance ξ_eq, N.
    pub xi_eq: f64,
    /// PLAN: prismatic base joints q_s (fingers 0, 1), mm.
    pub q_s_mm: [f64; 2],
    /// PLAN: planned object origin in Σh, mm.
    pub object_position_mm: [f64; 3],
    /// PLAN: planned object rotation Σh ← object (w, x, y, z).
    pub object_rotation_wxyz: [f64; 4],
    /// PLAN: contact points, Σh, mm.
    pub contacts_hand_mm: [[f64; 3]; FINGERS],
    /// PLAN: inward contact normals, Σh.
    pub normals_hand: [[f64; 3]; FINGERS],
    /// PLAN: planned contact forces, Σh, N.
    pub forces_hand: [[f64; 3]; FINGERS],
    /// Loop statistics at the time of the response.
    pub stats: LoopStats,
    /// Human-readable detail (errors), UTF-8, NUL padded.
    pub message: [u8; MESSAGE_LEN],
    /// The control server's refusals so far, this response's included.
    pub refusals: Refusals,
}

/// The refusals of client requests by kind (in every [`ControlResponse`]): their sum is
/// [`LoopStats::bad_requests`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("ffhand::Refusals")]
#[repr(C)]
pub struct Refusals {
    /// Refusals by the answer's [`response_status`], indexed by the code: BAD_REQUEST (1),
    /// LEASE_HELD (2), UNKNOWN_OBJECT (3), UNKNOWN_PLAN (4), REFUSED (6), BUSY (7). The
    /// entries of OK (0), PLAN_FAILED (5) and INTERNAL (8) stay 0: they are not refusals.
    pub by_status: [u64; 9],
    /// Requests the controller refused after the server had passed them (its phase changed
    /// in between; answered OK, the refusal shows in the state).
    pub by_controller: u64,
    /// The last refused request's code ([`request_code`]), 0 none yet.
    pub last_code: u32,
    /// Its answer's status.
    pub last_status: u32,
    /// Its `client_id` label.
    pub last_client_id: u64,
}

impl Refusals {
    /// True for the statuses that are refusals (the request was bad or not allowed now).
    pub fn is_refusal(status: u32) -> bool {
        use response_status as s;
        matches!(
            status,
            s::BAD_REQUEST
                | s::LEASE_HELD
                | s::UNKNOWN_OBJECT
                | s::UNKNOWN_PLAN
                | s::REFUSED
                | s::BUSY
        )
    }

    /// Counts a refusal of request `code` from `client_id` with `status`.
    pub fn count(&mut self, code: u32, status: u32, client_id: u64) {
        self.by_status[status as usize] += 1;
        self.last_code = code;
        self.last_status = status;
        self.last_client_id = client_id;
    }

    /// All refusals: the server's and the controller's.
    pub fn total(&self) -> u64 {
        self.by_status.iter().sum::<u64>() + self.by_controller
    }
}

impl Default for ControlResponse {
    fn default() -> Self {
        Self {
            version: WIRE_VERSION,
            code: 0,
            status: response_status::OK,
            phase: 0,
            request_id: 0,
            lease_holder: 0,
            plan_id: 0,
            reason: 0,
            d_min: 0.0,
            xi: 0.0,
            xi_eq: 0.0,
            q_s_mm: [0.0; 2],
            object_position_mm: [0.0; 3],
            object_rotation_wxyz: [1.0, 0.0, 0.0, 0.0],
            contacts_hand_mm: [[0.0; 3]; FINGERS],
            normals_hand: [[0.0; 3]; FINGERS],
            forces_hand: [[0.0; 3]; FINGERS],
            stats: LoopStats::default(),
            message: [0; MESSAGE_LEN],
            refusals: Refusals::default(),
        }
    }
}

/// Simulator ground truth, every bus cycle (service `<prefix>/sim/truth`). The daemon never
/// reads it; tests and the demo's summary do.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("ffhand::SimTruth")]
#[repr(C)]
pub struct SimTruth {
    /// [`WIRE_VERSION`].
    pub version: u32,
    /// Bit i: pad i touches the object.
    pub contact_mask: u32,
    /// The bus cycle this truth belongs to.
    pub sequence: u64,
    /// Its bus stamp, ns.
    pub stamp_ns: u64,
    /// 1 while the object rests on its seat, else 0.
    pub on_seat: u32,
    /// Bit i: pad i slides (kinetic friction) this cycle.
    pub slip_mask: u32,
    /// Object origin in Σh, mm.
    pub object_position_mm: [f64; 3],
    /// Object rotation Σh ← object (w, x, y, z).
    pub object_rotation_wxyz: [f64; 4],
    /// Force of pad i on the object, Σh, N.
    pub contact_force_hand: [[f64; 3]; FINGERS],
    /// Sliding distance accumulated at contact i since it was made, mm.
    pub slip_mm: [f64; FINGERS],
    /// Gravity minus acceleration in Σh of this cycle (the scenario), m/s².
    pub gravity_hand_mps2: [f64; 3],
    /// Joint effort the drives apply, axis order, N·mm (N for q1 and q5).
    pub applied_effort: [f64; AXES],
    /// Where pad i pushes on the object: the centre of its contact's normal pressure, Σh, mm
    /// (zero while it touches nothing).
    pub pressure_centre_hand_mm: [[f64; 3]; FINGERS],
    /// The moment of pad i's forces on the object about its origin (`object_position_mm`), Σh,
    /// N·mm (a pad's pressure is spread: its force at the pressure centre is not the whole of
    /// its moment).
    pub contact_moment_hand_nmm: [[f64; 3]; FINGERS],
}

/// Frames as bytes and back (every frame is plain old data).
///
/// # Safety
/// Implemented only for `#[repr(C)]` types whose fields are integers, floats and arrays of
/// them, with no padding bytes, so that every byte pattern is a valid value.
pub unsafe trait Frame: Copy + 'static {
    /// The frame's name (for errors).
    const NAME: &'static str;

    /// The frame's bytes.
    fn as_bytes(&self) -> &[u8] {
        // SAFETY: plain old data without padding (trait contract).
        unsafe {
            core::slice::from_raw_parts((self as *const Self).cast::<u8>(), size_of::<Self>())
        }
    }

    /// A frame from exactly `size_of::<Self>()` bytes (any alignment); the value is not yet
    /// validated.
    fn from_bytes(bytes: &[u8]) -> Result<Self, crate::FrameError> {
        if bytes.len() != size_of::<Self>() {
            return Err(crate::FrameError::Length {
                frame: Self::NAME,
                expected: size_of::<Self>(),
                found: bytes.len(),
            });
        }
        // SAFETY: the length is checked; every byte pattern is a valid value (trait contract).
        Ok(unsafe { core::ptr::read_unaligned(bytes.as_ptr().cast::<Self>()) })
    }
}

macro_rules! frame {
    ($($t:ident),*) => {$(
        // SAFETY: $t is repr(C) of u32/u64/f64/u8 arrays laid out without padding; the
        // padding-free layout is asserted below and in the wire-layout test.
        unsafe impl Frame for $t {
            const NAME: &'static str = stringify!($t);
        }
    )*};
}
frame!(
    AxisFeedback,
    BusFeedback,
    AxisCommand,
    BusCommand,
    LoopStats,
    HandState,
    ControlRequest,
    ControlResponse,
    SimTruth
);

// No padding: every size is the sum of its fields (checked field by field in tests/wire.rs).
const _: () = assert!(size_of::<AxisFeedback>() == 32);
const _: () = assert!(size_of::<BusFeedback>() == 24 + 32 * AXES);
const _: () = assert!(size_of::<AxisCommand>() == 24);
const _: () = assert!(size_of::<BusCommand>() == 24 + 24 * AXES);
const _: () = assert!(size_of::<LoopStats>() == 112);

/// `s` into a NUL-padded byte array; `None` if it does not fit.
pub fn fixed_str<const N: usize>(s: &str) -> Option<[u8; N]> {
    if s.len() > N {
        return None;
    }
    let mut out = [0u8; N];
    out[..s.len()].copy_from_slice(s.as_bytes());
    Some(out)
}

/// `s` into a NUL-padded byte array, cut at a character boundary if it is too long.
pub fn fixed_str_lossy<const N: usize>(s: &str) -> [u8; N] {
    let mut end = s.len().min(N);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    let mut out = [0u8; N];
    out[..end].copy_from_slice(&s.as_bytes()[..end]);
    out
}

/// The text of a NUL-padded byte array (up to the first NUL), if it is UTF-8.
pub fn text(bytes: &[u8]) -> Option<&str> {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    core::str::from_utf8(&bytes[..end]).ok()
}

/// Simulator request codes ([`SimRequest::code`]).
pub mod sim_request_code {
    /// Start the scenario's hand motion now (the arm controller's "go").
    pub const START_SCENARIO: u32 = 1;
    /// Inject a fault ([`SimRequest::fault_kind`], `axis`, `duration_s`, `value`).
    pub const INJECT_FAULT: u32 = 2;
    /// Clear every injected fault.
    pub const CLEAR_FAULTS: u32 = 3;
    /// Report the simulator's times.
    pub const STATUS: u32 = 4;
    /// Seat the part at its planned pose ([`SimRequest::position_mm`], `rotation_wxyz`, Σh):
    /// the simulator puts it there composed with the world's seat error. Refused while a pad
    /// touches the part or once the scenario runs.
    pub const SEAT: u32 = 5;
    /// Lockstep: run the bus up to bus time [`SimRequest::value`] s and hold there (the
    /// cycle that reaches it is the last; requests are still served and the last feedback
    /// re-sent while held). Refused on a real-time bus.
    pub const RUN_UNTIL: u32 = 6;
    /// The largest code.
    pub const MAX: u32 = RUN_UNTIL;
}

/// Fault kinds of the simulator ([`SimRequest::fault_kind`], config `kind`).
pub mod fault_kind {
    /// Feedback frames dropped with probability `value` (0..=1).
    pub const DROP_FEEDBACK: u32 = 1;
    /// Every feedback frame delayed by `value` ms.
    pub const LATENCY_SPIKE: u32 = 2;
    /// The encoder of `axis` reports a frozen position.
    pub const FROZEN_ENCODER: u32 = 3;
    /// The motor of `axis` gives no torque and reports FAULT.
    pub const DEAD_MOTOR: u32 = 4;
    /// No feedback at all.
    pub const STALLED_BUS: u32 = 5;
    /// The largest kind.
    pub const MAX: u32 = STALLED_BUS;
}

/// Test or demo → simulator (service `<prefix>/sim/control`, request-response).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("ffhand::SimRequest")]
#[repr(C)]
pub struct SimRequest {
    /// [`WIRE_VERSION`].
    pub version: u32,
    /// [`sim_request_code`].
    pub code: u32,
    /// INJECT_FAULT: [`fault_kind`].
    pub fault_kind: u32,
    /// INJECT_FAULT: the axis (FROZEN_ENCODER, DEAD_MOTOR), 0..18.
    pub axis: u32,
    /// INJECT_FAULT: how long, s (0: until cleared).
    pub duration_s: f64,
    /// INJECT_FAULT: probability (DROP_FEEDBACK) or delay in ms (LATENCY_SPIKE);
    /// RUN_UNTIL: the bus time to hold at, s.
    pub value: f64,
    /// SEAT: the part's planned origin in Σh, mm.
    pub position_mm: [f64; 3],
    /// SEAT: its planned rotation Σh ← object (w, x, y, z), unit.
    pub rotation_wxyz: [f64; 4],
}

/// Simulator → requester.
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("ffhand::SimResponse")]
#[repr(C)]
pub struct SimResponse {
    /// [`WIRE_VERSION`].
    pub version: u32,
    /// The request's code.
    pub code: u32,
    /// [`response_status`] (OK or BAD_REQUEST).
    pub status: u32,
    /// 1 once the scenario runs, else 0.
    pub scenario_running: u32,
    /// Bus time, s.
    pub sim_time_s: f64,
    /// Time since the scenario started, s (0 before).
    pub scenario_time_s: f64,
    /// The scenario's length, s.
    pub scenario_length_s: f64,
    /// 1 while a lockstep bus holds at its RUN_UNTIL time, else 0.
    pub held: u32,
    /// 1 once the part is seated in the hand (a configured pose or a SEAT), else 0.
    pub seated: u32,
    /// Detail, UTF-8, NUL padded.
    pub message: [u8; MESSAGE_LEN],
}

impl Default for SimResponse {
    fn default() -> Self {
        Self {
            version: WIRE_VERSION,
            code: 0,
            status: response_status::OK,
            scenario_running: 0,
            sim_time_s: 0.0,
            scenario_time_s: 0.0,
            scenario_length_s: 0.0,
            held: 0,
            seated: 0,
            message: [0; MESSAGE_LEN],
        }
    }
}

frame!(SimRequest, SimResponse);
