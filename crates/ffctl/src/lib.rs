//! # ffctl — the deterministic control tick
//!
//! | paper | here |
//! |---|---|
//! | eq. (46)–(48) | [`estimate_force`]: mean estimate, the friction zonotope's bounds, the residual |
//! | eq. (49) | [`JointPid`]: the joint PID (P, I, D parts visible, anti-windup) |
//! | eq. (50) | [`Controller`]: Δp_d from a force PI, q_d by IK with q3 + q4 = Q34(q2⁰) |
//! | §4, §5 | [`Controller`]: Idle → Preshape → Approach → Squeeze → Hold → Release, Fault |
//!
//! [`Controller::tick`] reads plain fixed-size structs ([`Feedback`], [`Inputs`]) and writes a
//! [`Command`]; it reads no clock, allocates nothing, takes no lock, logs nothing, and is a
//! pure function of its state and arguments. The state can be frozen and thawed
//! ([`Controller::snapshot`], [`Controller::restore`]).

pub mod config;
pub mod controller;
pub mod estimator;
pub mod pid;
pub mod types;

pub use config::{ConfigError, ControllerConfig, Gains, SafeState};
pub use controller::{Controller, ControllerState, FingerState};
pub use estimator::{ForceEstimate, estimate_force};
pub use pid::{JointPid, PidTerms};
pub use types::*;
