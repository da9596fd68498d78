//! A versioned byte encoding of [`ControllerState`]: what a recording file starts with, so
//! that replay can continue a run from the middle (a rotated file) bit for bit.
//!
//! Layout: `u32` [`STATE_VERSION`], then every field in declaration order, little endian —
//! `f64` as its 8 bytes (NaN and ±∞ kept), integers as `u64`/`u32`, `bool` as one byte 0/1,
//! `Option` as a byte 0/1 then the value, arrays element by element, `Phase` and `Reason` as
//! their `u32` codes. Each struct below is written through an exhaustive destructuring, so a
//! field added to the state without being added here does not compile.

use ffkin::{FingerJoints, Vec3};

use crate::controller::{ControllerState, FingerState};
use crate::pid::JointPid;
use crate::types::{Counters, GraspTarget, MarginRows, Phase, Reason, Status};

/// Version of the encoding; a change of the layout is a new version.
pub const STATE_VERSION: u32 = 1;

/// Why bytes are not a controller state.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum StateDecodeError {
    /// The bytes end inside a field.
    Truncated,
    /// Another version of the encoding.
    Version(u32),
    /// A code that names no value of its type.
    BadCode {
        /// The type.
        what: &'static str,
        /// The code.
        code: u64,
    },
    /// Bytes after the state.
    TrailingBytes(usize),
}

impl core::fmt::Display for StateDecodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Truncated => write!(f, "the controller state is truncated"),
            Self::Version(v) => write!(
                f,
                "controller state version {v}, this binary reads version {STATE_VERSION}"
            ),
            Self::BadCode { what, code } => write!(f, "controller state: {code} is no {what}"),
            Self::TrailingBytes(n) => write!(f, "controller state: {n} bytes after its end"),
        }
    }
}

impl std::error::Error for StateDecodeError {}

/// The bytes of `state`.
pub fn encode_state(state: &ControllerState, out: &mut Vec<u8>) {
    STATE_VERSION.put(out);
    state.put(out);
}

/// The inverse of [`encode_state`]; the whole of `bytes` must be one state.
pub fn decode_state(bytes: &[u8]) -> Result<ControllerState, StateDecodeError> {
    let mut r = Reader(bytes);
    let version = u32::take(&mut r)?;
    if version != STATE_VERSION {
        return Err(StateDecodeError::Version(version));
    }
    let state = ControllerState::take(&mut r)?;
    if !r.0.is_empty() {
        return Err(StateDecodeError::TrailingBytes(r.0.len()));
    }
    Ok(state)
}

struct Reader<'a>(&'a [u8]);

impl Reader<'_> {
    fn bytes<const N: usize>(&mut self) -> Result<[u8; N], StateDecodeError> {
        let (head, rest) = self
            .0
            .split_first_chunk::<N>()
            .ok_or(StateDecodeError::Truncated)?;
        self.0 = rest;
        Ok(*head)
    }
}

trait Bytes: Sized {
    fn put(&self, out: &mut Vec<u8>);
    fn take(r: &mut Reader<'_>) -> Result<Self, StateDecodeError>;
}

impl Bytes for f64 {
    fn put(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    fn take(r: &mut Reader<'_>) -> Result<Self, StateDecodeError> {
        Ok(f64::from_le_bytes(r.bytes()?))
    }
}

impl Bytes for u64 {
    fn put(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    fn take(r: &mut Reader<'_>) -> Result<Self, StateDecodeError> {
        Ok(u64::from_le_bytes(r.bytes()?))
    }
}

impl Bytes for u32 {
    fn put(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    fn take(r: &mut Reader<'_>) -> Result<Self, StateDecodeError> {
        Ok(u32::from_le_bytes(r.bytes()?))
    }
}

impl Bytes for usize {
    fn put(&self, out: &mut Vec<u8>) {
        (*self as u64).put(out);
    }
    fn take(r: &mut Reader<'_>) -> Result<Self, StateDecodeError> {
        let v = u64::take(r)?;
        usize::try_from(v).map_err(|_| StateDecodeError::BadCode {
            what: "length",
            code: v,
        })
    }
}

impl Bytes for bool {
    fn put(&self, out: &mut Vec<u8>) {
        out.push(u8::from(*self));
    }
    fn take(r: &mut Reader<'_>) -> Result<Self, StateDecodeError> {
        match r.bytes::<1>()?[0] {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(StateDecodeError::BadCode {
                what: "bool",
                code: u64::from(b),
            }),
        }
    }
}

impl<T: Bytes> Bytes for Option<T> {
    fn put(&self, out: &mut Vec<u8>) {
        self.is_some().put(out);
        if let Some(v) = self {
            v.put(out);
        }
    }
    fn take(r: &mut Reader<'_>) -> Result<Self, StateDecodeError> {
        Ok(if bool::take(r)? {
            Some(T::take(r)?)
        } else {
            None
        })
    }
}

impl<T: Bytes + Copy + Default, const N: usize> Bytes for [T; N] {
    fn put(&self, out: &mut Vec<u8>) {
        for v in self {
            v.put(out);
        }
    }
    fn take(r: &mut Reader<'_>) -> Result<Self, StateDecodeError> {
        let mut a = [T::default(); N];
        for v in a.iter_mut() {
            *v = T::take(r)?;
        }
        Ok(a)
    }
}

impl Bytes for Vec3 {
    fn put(&self, out: &mut Vec<u8>) {
        [self.x, self.y, self.z].put(out);
    }
    fn take(r: &mut Reader<'_>) -> Result<Self, StateDecodeError> {
        Ok(Vec3::from(<[f64; 3]>::take(r)?))
    }
}

impl Bytes for FingerJoints {
    fn put(&self, out: &mut Vec<u8>) {
        self.to_array().put(out);
    }
    fn take(r: &mut Reader<'_>) -> Result<Self, StateDecodeError> {
        Ok(FingerJoints::from_array(<[f64; 5]>::take(r)?))
    }
}

impl Bytes for Phase {
    fn put(&self, out: &mut Vec<u8>) {
        (*self as u32).put(out);
    }
    fn take(r: &mut Reader<'_>) -> Result<Self, StateDecodeError> {
        let code = u32::take(r)?;
        Phase::ALL
            .into_iter()
            .find(|p| *p as u32 == code)
            .ok_or(StateDecodeError::BadCode {
                what: "phase",
                code: u64::from(code),
            })
    }
}

impl Bytes for Reason {
    fn put(&self, out: &mut Vec<u8>) {
        (*self as u32).put(out);
    }
    fn take(r: &mut Reader<'_>) -> Result<Self, StateDecodeError> {
        let code = u32::take(r)?;
        Reason::ALL
            .into_iter()
            .find(|p| *p as u32 == code)
            .ok_or(StateDecodeError::BadCode {
                what: "reason",
                code: u64::from(code),
            })
    }
}

/// `Bytes` for a struct, field by field in the order listed; the destructuring without `..`
/// makes the list exhaustive.
macro_rules! fields {
    ($t:ident { $($f:ident),* $(,)? }) => {
        impl Bytes for $t {
            fn put(&self, out: &mut Vec<u8>) {
                let $t { $($f),* } = self;
                $( $f.put(out); )*
            }
            fn take(r: &mut Reader<'_>) -> Result<Self, StateDecodeError> {
                Ok($t { $($f: Bytes::take(r)?),* })
            }
        }
    };
}

fields!(JointPid { integral });
fields!(MarginRows { len, a, b });
fields!(GraspTarget {
    plan_id,
    q_s_mm,
    contacts_hand,
    normals_hand,
    forces_hand,
    polyhedra,
    contact_joints,
});
fields!(Counters {
    ticks,
    sequence_gaps,
    stale_frames,
    tracking_violations,
    non_finite,
    saturated_ticks,
    limit_violations,
    margin_violations,
    requests_refused,
    faults,
});
fields!(Status {
    phase,
    reason,
    plan_id,
    force_mean,
    force_lower,
    force_upper,
    residual,
    force_ref,
    margin,
    margin_min,
    in_contact,
    saturated,
    phase_time_s,
    counters,
});
fields!(FingerState {
    pid,
    move_from,
    move_to,
    standoff,
    contact,
    q_ref,
    p0_hand,
    q34_hold,
    approach_mm,
    standoff_mm,
    force_integral,
    ramp_from,
    contact_s,
    force_filtered,
    offset,
    force_ff,
});
fields!(ControllerState {
    status,
    started,
    last_sequence,
    last_stamp_ns,
    phase_start_ns,
    target,
    planned,
    fingers,
    saturated_since_ns,
    margin_bad_since_ns,
    tracking_bad_since_ns,
    q_s_mm,
});
