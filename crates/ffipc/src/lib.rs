//! # ffipc — the ffhand wire
//!
//! Plain-old-data frames ([`frames`]) for the servo bus, the daemon's state and its control
//! service; validation of every received frame ([`validate`]: shared memory is untrusted
//! input); service names under a configurable prefix and the ports of each side
//! ([`services`], [`control`]); and the client API ([`Client`]).
//!
//! The byte layout of every frame is in `docs/wire.md` (tested against this code), so that a
//! client in another language can be written from it.

pub mod client;
pub mod codes;
pub mod control;
pub mod frames;
mod open_error;
pub mod sched;
pub mod services;
pub mod sim_control;
pub mod validate;

pub use client::{Client, ClientBuilder, ClientError, PlanRequest};
pub use codes::{phase, reason};
pub use control::{ClientOrigin, ControlIncoming, ControlServer, Incoming, status_name};
pub use frames::*;
pub use services::{
    BusDrive, BusMaster, DEFAULT_PREFIX, IpcError, IpcNode, Limits, Received, ServiceNames,
    Signals, StatePublisher, StateSubscriber, Transport, TruthPublisher, TruthSubscriber, node,
    termination_requested,
};
pub use sim_control::{SimControl, SimControlServer, SimIncoming};
pub use validate::{ClientRequest, FrameError, ObjectName, ObjectPoseHand, ValidRequest};
