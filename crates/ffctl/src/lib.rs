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
//!
//! ```
//! use ffctl::{Command, Controller, ControllerConfig, Feedback, Inputs, JointMode, Phase, Request};
//! use ffkin::{HandModel, Vec3};
//!
//! let mut ctl = Controller::new(&HandModel::default_hand(), ControllerConfig::default()).unwrap();
//! let mut feedback = Feedback { sequence: 1, stamp_ns: 1_000_000, ..Feedback::default() };
//! for (i, finger) in feedback.fingers.iter_mut().enumerate() {
//!     finger[2].position = if i % 2 == 0 { 0.3 } else { -0.3 }; // q3: a bent finger
//! }
//! let inputs = Inputs { request: Request::None, gravity_hand: Vec3::new(0.0, 9.81, 0.0), bus_silent: false };
//! let mut cmd = Command::default();
//! ctl.tick(&feedback, &inputs, &mut cmd);
//! assert_eq!(ctl.status().phase, Phase::Idle);
//! assert_eq!(cmd.answers_sequence, 1);
//! // Joints 2..5 are torque-driven; q1 of fingers 0 and 1 is position-held.
//! assert_eq!(cmd.fingers[0][0].mode, JointMode::Position);
//! assert_eq!(cmd.fingers[0][3].mode, JointMode::Torque);
//! ```

pub mod config;
pub mod controller;
pub mod estimator;
pub mod pid;
pub mod state_bytes;
pub mod types;

pub use config::{ConfigError, ControllerConfig, Gains, PhaseTimeouts, SafeState};
pub use controller::{Controller, ControllerState, FingerState, internal_part};
pub use estimator::{ForceEstimate, estimate_force, estimate_from_jacobian};
pub use pid::{JointPid, PidGains, PidInput, PidTerms};
pub use state_bytes::{STATE_VERSION, StateDecodeError, decode_state, encode_state};
pub use types::*;
