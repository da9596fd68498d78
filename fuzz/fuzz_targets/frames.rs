//! Any bytes as each frame that crosses shared memory: decoding and validation never panic;
//! a refusal is a typed `FrameError` with a message (docs/wire.md, Validation).
#![no_main]

use ffipc::{
    BusCommand, BusFeedback, ControlRequest, ControlResponse, Frame, FrameError, HandState,
    SimRequest, SimResponse, SimTruth,
};
use libfuzzer_sys::fuzz_target;

/// The input cut (or taken whole) as one `T`: decoded, then validated.
fn check<T: Frame, V>(data: &[u8], validate: fn(&T) -> Result<V, FrameError>) {
    let bytes = &data[..size_of::<T>().min(data.len())];
    let refused = match T::from_bytes(bytes) {
        Ok(frame) => validate(&frame).err(),
        Err(e) => Some(e),
    };
    if let Some(e) = refused {
        assert!(!e.to_string().is_empty());
    }
}

fuzz_target!(|data: &[u8]| {
    check::<BusFeedback, ()>(data, BusFeedback::validate);
    check::<BusCommand, ()>(data, BusCommand::validate);
    check::<HandState, ()>(data, HandState::validate);
    check(data, ControlRequest::validate);
    check::<ControlResponse, ()>(data, ControlResponse::validate);
    check::<SimTruth, ()>(data, SimTruth::validate);
    check::<SimRequest, ()>(data, SimRequest::validate);
    check::<SimResponse, ()>(data, SimResponse::validate);
});
