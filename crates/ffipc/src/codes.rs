//! The codes of `HandState.phase` and `HandState.reason` (and of `ControlResponse`), with
//! their names: the one table that the daemon, its tools, the tests and clients in other
//! languages go by (docs/wire.md lists the same; a test compares the Python client's).

/// Grasp phases (`HandState.phase`).
pub mod phase {
    /// Holding still, no grasp.
    pub const IDLE: u32 = 0;
    /// Base joints to q_s, fingertips to a stand-off along each normal.
    pub const PRESHAPE: u32 = 1;
    /// Toward the contacts until each finger feels its contact.
    pub const APPROACH: u32 = 2;
    /// Force references ramp to the planned forces.
    pub const SQUEEZE: u32 = 3;
    /// Tracking the force references.
    pub const HOLD: u32 = 4;
    /// Forces ramp down, fingers open.
    pub const RELEASE: u32 = 5;
    /// The safe state, with a reason.
    pub const FAULT: u32 = 6;
    /// The largest code.
    pub const MAX: u32 = FAULT;
    /// The name of each code, in code order.
    pub const NAMES: [&str; MAX as usize + 1] = [
        "idle", "preshape", "approach", "squeeze", "hold", "release", "fault",
    ];

    /// The name of a code ("unknown" beyond [`MAX`]).
    pub fn name(code: u32) -> &'static str {
        NAMES.get(code as usize).copied().unwrap_or("unknown")
    }
}

/// Fault reasons, or the last refused request (`HandState.reason`).
pub mod reason {
    /// No fault.
    pub const NONE: u32 = 0;
    /// A client aborted (or the daemon stopped).
    pub const ABORTED: u32 = 1;
    /// A silent bus (the daemon's clock), stamps too far apart or too many frames lost.
    pub const STALE_FEEDBACK: u32 = 2;
    /// The bus stamp did not advance.
    pub const BAD_TIMESTAMP: u32 = 3;
    /// A non-finite number in the feedback or the inputs.
    pub const NON_FINITE: u32 = 4;
    /// A drive reported a fault (or its command watchdog).
    pub const DRIVE_FAULT: u32 = 5;
    /// A joint left its limits (with the margin).
    pub const JOINT_LIMIT: u32 = 6;
    /// |q3 + q4| exceeded π/2 (with the margin).
    pub const Q34_LIMIT: u32 = 7;
    /// An actuator stayed saturated too long.
    pub const ACTUATOR_SATURATION: u32 = 8;
    /// An estimated force stayed outside its constraint polyhedron too long.
    pub const FORCE_OUTSIDE_POLYHEDRON: u32 = 9;
    /// Preshape did not finish in time.
    pub const PRESHAPE_TIMEOUT: u32 = 10;
    /// Approach did not find every contact in time.
    pub const APPROACH_TIMEOUT: u32 = 11;
    /// A finger went past its contact by the overtravel without feeling it.
    pub const CONTACT_MISSING: u32 = 12;
    /// Squeeze did not converge in time.
    pub const SQUEEZE_TIMEOUT: u32 = 13;
    /// Release did not finish in time.
    pub const RELEASE_TIMEOUT: u32 = 14;
    /// The grasp target cannot be reached (IK).
    pub const UNREACHABLE: u32 = 15;
    /// A request the phase does not accept (not a fault).
    pub const REQUEST_REFUSED: u32 = 16;
    /// A joint did not follow its moving reference (a frozen encoder, a blocked joint).
    pub const TRACKING_ERROR: u32 = 17;
    /// The largest code.
    pub const MAX: u32 = TRACKING_ERROR;
    /// The name of each code, in code order.
    pub const NAMES: [&str; MAX as usize + 1] = [
        "none",
        "aborted",
        "stale feedback",
        "bad time stamp",
        "non-finite input",
        "drive fault",
        "joint limit",
        "q3+q4 limit",
        "actuator saturation",
        "force outside its polyhedron",
        "preshape timeout",
        "approach timeout",
        "contact missing",
        "squeeze timeout",
        "release timeout",
        "unreachable",
        "request refused",
        "tracking error",
    ];

    /// The name of a code ("unknown" beyond [`MAX`]).
    pub fn name(code: u32) -> &'static str {
        NAMES.get(code as usize).copied().unwrap_or("unknown")
    }
}
