//! Validation of every received frame: shared memory is untrusted input. Each check names the
//! field it refuses; nothing here allocates or panics, whatever the bytes.
//!
//! One file, over 600 lines on purpose: every check of the untrusted input sits in one place,
//! frame by frame in the order of `docs/wire.md`, so that a review of what the daemon accepts
//! reads one file.

use crate::frames::*;

/// Largest |position| (mm or rad) and |velocity| a bus may report or be commanded.
pub const MAX_AXIS_VALUE: f64 = 1.0e5;
/// Largest |effort| (N or N·mm) on the bus.
pub const MAX_AXIS_EFFORT: f64 = 1.0e6;
/// Largest |coordinate| of an object position in a request, mm.
pub const MAX_POSITION_MM: f64 = 1.0e4;
/// Largest |gravity − acceleration| a request may give, m/s² (about 10 g).
pub const MAX_GRAVITY_MPS2: f64 = 100.0;
/// A request's rotation quaternion must have a norm within this of 1.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1.0e-6;

/// Every way a frame can be bad.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum FrameError {
    /// The payload has the wrong number of bytes.
    #[error("{frame}: {found} bytes, expected {expected}")]
    Length {
        /// Frame type.
        frame: &'static str,
        /// Its size.
        expected: usize,
        /// Bytes received.
        found: usize,
    },
    /// Another wire version.
    #[error("{frame}: wire version {found}, this build speaks {expected}")]
    Version {
        /// Frame type.
        frame: &'static str,
        /// [`WIRE_VERSION`].
        expected: u32,
        /// The frame's version.
        found: u32,
    },
    /// A code field holds an undefined value.
    #[error("{field}: unknown code {value}")]
    UnknownCode {
        /// The field.
        field: &'static str,
        /// Its value.
        value: u32,
    },
    /// A bit-set field has undefined bits.
    #[error("{field}: undefined bits {value:#x}")]
    UnknownBits {
        /// The field.
        field: &'static str,
        /// The undefined bits.
        value: u32,
    },
    /// A reserved field is not zero.
    #[error("{field}: reserved field is not zero")]
    Reserved {
        /// The field.
        field: &'static str,
    },
    /// A NaN or infinity.
    #[error("{field}[{index}]: not a finite number")]
    NonFinite {
        /// The field.
        field: &'static str,
        /// Index into it (axis, component), 0 for a scalar.
        index: usize,
    },
    /// A number outside its range.
    #[error("{field}[{index}]: {value} is outside ±{limit}")]
    OutOfRange {
        /// The field.
        field: &'static str,
        /// Index into it.
        index: usize,
        /// The value.
        value: f64,
        /// The allowed magnitude.
        limit: f64,
    },
    /// A vector longer than its limit (its norm is checked, not each component).
    #[error(
        "{field}: norm {norm} is above {limit} (the vector's length is limited, not each component)"
    )]
    NormTooLarge {
        /// The field.
        field: &'static str,
        /// Its norm.
        norm: f64,
        /// The largest norm allowed.
        limit: f64,
    },
    /// A rotation quaternion that is not a unit quaternion.
    #[error("{field}: quaternion norm {norm} is not 1")]
    NotUnit {
        /// The field.
        field: &'static str,
        /// Its norm.
        norm: f64,
    },
    /// A zero id where one is required.
    #[error("{field}: must not be zero")]
    Zero {
        /// The field.
        field: &'static str,
    },
    /// A name that is empty, not UTF-8, has bytes after its NUL padding or characters outside
    /// `[A-Za-z0-9_-]`.
    #[error("{field}: not a valid name ([A-Za-z0-9_-], 1..={max} bytes, NUL padded)")]
    BadName {
        /// The field.
        field: &'static str,
        /// Its capacity.
        max: usize,
    },
}

fn version(frame: &'static str, found: u32) -> Result<(), FrameError> {
    if found == WIRE_VERSION {
        Ok(())
    } else {
        Err(FrameError::Version {
            frame,
            expected: WIRE_VERSION,
            found,
        })
    }
}

fn finite_within(
    field: &'static str,
    index: usize,
    value: f64,
    limit: f64,
) -> Result<(), FrameError> {
    if !value.is_finite() {
        Err(FrameError::NonFinite { field, index })
    } else if value.abs() > limit {
        Err(FrameError::OutOfRange {
            field,
            index,
            value,
            limit,
        })
    } else {
        Ok(())
    }
}

fn all_finite(field: &'static str, values: &[f64]) -> Result<(), FrameError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(FrameError::NonFinite { field, index }),
        None => Ok(()),
    }
}

fn bits(field: &'static str, value: u32, defined: u32) -> Result<(), FrameError> {
    if value & !defined == 0 {
        Ok(())
    } else {
        Err(FrameError::UnknownBits {
            field,
            value: value & !defined,
        })
    }
}

fn reserved(field: &'static str, value: u32) -> Result<(), FrameError> {
    if value == 0 {
        Ok(())
    } else {
        Err(FrameError::Reserved { field })
    }
}

fn unit_quaternion(field: &'static str, q: &[f64; 4]) -> Result<(), FrameError> {
    all_finite(field, q)?;
    let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(FrameError::NotUnit { field, norm });
    }
    Ok(())
}

/// The name in a NUL-padded field: `[A-Za-z0-9_-]`, at least one byte, nothing after the
/// padding starts.
pub fn name<'a>(field: &'static str, bytes: &'a [u8]) -> Result<&'a str, FrameError> {
    let bad = FrameError::BadName {
        field,
        max: bytes.len(),
    };
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    if end == 0 || bytes[end..].iter().any(|&b| b != 0) {
        return Err(bad);
    }
    let s = &bytes[..end];
    if !s
        .iter()
        .all(|&b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
    {
        return Err(bad);
    }
    // ASCII by the check above.
    core::str::from_utf8(s).map_err(|_| bad)
}

impl BusFeedback {
    /// Checks version, status bits, reserved fields and every number.
    pub fn validate(&self) -> Result<(), FrameError> {
        version("BusFeedback", self.version)?;
        bits("bus_status", self.bus_status, bus_status::ALL)?;
        for (i, a) in self.axes.iter().enumerate() {
            finite_within("axes.position", i, a.position, MAX_AXIS_VALUE)?;
            finite_within("axes.velocity", i, a.velocity, MAX_AXIS_VALUE)?;
            finite_within("axes.effort", i, a.effort, MAX_AXIS_EFFORT)?;
            bits("axes.status", a.status, axis_status::ALL)?;
            reserved("axes.reserved", a.reserved)?;
        }
        Ok(())
    }
}

impl BusCommand {
    /// Checks version, modes, reserved fields and every set-point.
    pub fn validate(&self) -> Result<(), FrameError> {
        version("BusCommand", self.version)?;
        reserved("reserved", self.reserved)?;
        for (i, a) in self.axes.iter().enumerate() {
            if a.mode > axis_mode::TORQUE {
                return Err(FrameError::UnknownCode {
                    field: "axes.mode",
                    value: a.mode,
                });
            }
            reserved("axes.reserved", a.reserved)?;
            finite_within("axes.position", i, a.position, MAX_AXIS_VALUE)?;
            finite_within("axes.effort", i, a.effort, MAX_AXIS_EFFORT)?;
        }
        Ok(())
    }
}

impl HandState {
    /// Checks version, codes and numbers (margins may be +∞: no grasp).
    pub fn validate(&self) -> Result<(), FrameError> {
        version("HandState", self.version)?;
        if self.phase > 6 {
            return Err(FrameError::UnknownCode {
                field: "phase",
                value: self.phase,
            });
        }
        bits("in_contact_mask", self.in_contact_mask, 0xF)?;
        if self.saturated > 1 {
            return Err(FrameError::UnknownCode {
                field: "saturated",
                value: self.saturated,
            });
        }
        all_finite("positions", &self.positions)?;
        all_finite("efforts", &self.efforts)?;
        for (field, v) in [
            ("force_mean_hand", &self.force_mean_hand),
            ("force_lower_hand", &self.force_lower_hand),
            ("force_upper_hand", &self.force_upper_hand),
            ("force_ref_hand", &self.force_ref_hand),
        ] {
            all_finite(field, v.as_flattened())?;
        }
        for (i, m) in self.margin.iter().chain([&self.margin_min]).enumerate() {
            if m.is_nan() || *m == f64::NEG_INFINITY {
                return Err(FrameError::NonFinite {
                    field: "margin",
                    index: i,
                });
            }
        }
        all_finite("xi", &[self.xi])?;
        all_finite("gravity_hand_mps2", &self.gravity_hand_mps2)?;
        all_finite("phase_time_s", &[self.phase_time_s])
    }
}

impl SimTruth {
    /// Checks version, masks and numbers.
    pub fn validate(&self) -> Result<(), FrameError> {
        version("SimTruth", self.version)?;
        bits("contact_mask", self.contact_mask, 0xF)?;
        bits("slip_mask", self.slip_mask, 0xF)?;
        if self.on_seat > 1 {
            return Err(FrameError::UnknownCode {
                field: "on_seat",
                value: self.on_seat,
            });
        }
        all_finite("object_position_mm", &self.object_position_mm)?;
        unit_quaternion("object_rotation_wxyz", &self.object_rotation_wxyz)?;
        all_finite("contact_force_hand", self.contact_force_hand.as_flattened())?;
        all_finite(
            "pressure_centre_hand_mm",
            self.pressure_centre_hand_mm.as_flattened(),
        )?;
        all_finite(
            "contact_moment_hand_nmm",
            self.contact_moment_hand_nmm.as_flattened(),
        )?;
        all_finite("slip_mm", &self.slip_mm)?;
        all_finite("gravity_hand_mps2", &self.gravity_hand_mps2)
    }
}

/// A library object's name as it came in a request (validated: `[A-Za-z0-9_-]`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ObjectName {
    bytes: [u8; NAME_LEN],
    len: u8,
}

impl ObjectName {
    /// A name from text; `None` if it is not a valid name.
    pub fn new(s: &str) -> Option<Self> {
        let bytes = fixed_str::<NAME_LEN>(s)?;
        name("object_name", &bytes).ok()?;
        Some(Self {
            bytes,
            len: s.len() as u8,
        })
    }

    /// The name.
    pub fn as_str(&self) -> &str {
        // Validated ASCII at construction.
        core::str::from_utf8(&self.bytes[..self.len as usize]).unwrap_or("")
    }

    /// The NUL-padded field.
    pub fn to_field(self) -> [u8; NAME_LEN] {
        self.bytes
    }
}

/// An object pose in a request: Σh ← object.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectPoseHand {
    /// Origin, mm.
    pub position_mm: [f64; 3],
    /// Rotation (w, x, y, z), unit.
    pub rotation_wxyz: [f64; 4],
}

/// A validated client request (the typed form of a `ControlRequest` frame; the controller has
/// its own `ffctl::Request`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ClientRequest {
    /// PING.
    Ping,
    /// PLAN.
    Plan {
        /// Library object.
        object: ObjectName,
        /// Starting pose; `None`: the object model's initial pose.
        pose: Option<ObjectPoseHand>,
        /// Optimise the full pose.
        full_pose: bool,
    },
    /// GRASP.
    Grasp {
        /// Plan id (non-zero).
        plan_id: u32,
    },
    /// RELEASE.
    Release,
    /// ABORT.
    Abort,
    /// SET_ORIENTATION.
    SetOrientation {
        /// Gravity minus acceleration in Σh, m/s².
        gravity_hand_mps2: [f64; 3],
    },
    /// ACQUIRE_LEASE.
    AcquireLease,
    /// RELEASE_LEASE.
    ReleaseLease,
    /// GET_STATISTICS.
    GetStatistics,
    /// RESET_FAULT.
    ResetFault,
}

impl ClientRequest {
    /// True for requests that command motion and need the control lease.
    pub fn needs_lease(&self) -> bool {
        matches!(
            self,
            ClientRequest::Grasp { .. }
                | ClientRequest::Release
                | ClientRequest::SetOrientation { .. }
                | ClientRequest::ResetFault
        )
    }

    /// The request's wire code.
    pub fn code(&self) -> u32 {
        match self {
            ClientRequest::Ping => request_code::PING,
            ClientRequest::Plan { .. } => request_code::PLAN,
            ClientRequest::Grasp { .. } => request_code::GRASP,
            ClientRequest::Release => request_code::RELEASE,
            ClientRequest::Abort => request_code::ABORT,
            ClientRequest::SetOrientation { .. } => request_code::SET_ORIENTATION,
            ClientRequest::AcquireLease => request_code::ACQUIRE_LEASE,
            ClientRequest::ReleaseLease => request_code::RELEASE_LEASE,
            ClientRequest::GetStatistics => request_code::GET_STATISTICS,
            ClientRequest::ResetFault => request_code::RESET_FAULT,
        }
    }

    /// The request as a frame from `client_id`, number `request_id`.
    pub fn to_frame(&self, client_id: u64, request_id: u64) -> ControlRequest {
        let mut f = ControlRequest {
            code: self.code(),
            client_id,
            request_id,
            ..ControlRequest::default()
        };
        match *self {
            ClientRequest::Plan {
                object,
                pose,
                full_pose,
            } => {
                f.object_name = object.to_field();
                if let Some(p) = pose {
                    f.flags |= plan_flags::USE_POSE;
                    f.position_mm = p.position_mm;
                    f.rotation_wxyz = p.rotation_wxyz;
                }
                if full_pose {
                    f.flags |= plan_flags::FULL_POSE;
                }
            }
            ClientRequest::Grasp { plan_id } => f.plan_id = plan_id,
            ClientRequest::SetOrientation { gravity_hand_mps2 } => {
                f.gravity_hand_mps2 = gravity_hand_mps2
            }
            _ => {}
        }
        f
    }
}

/// A request frame that passed validation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValidRequest {
    /// Who sent it.
    pub client_id: u64,
    /// The client's request number.
    pub request_id: u64,
    /// What it asks.
    pub request: ClientRequest,
}

impl ControlRequest {
    /// Checks version, client id, every number (finite) and the flags whatever the code, then
    /// the fields the code uses; returns the request.
    pub fn validate(&self) -> Result<ValidRequest, FrameError> {
        version("ControlRequest", self.version)?;
        if self.client_id == 0 {
            return Err(FrameError::Zero { field: "client_id" });
        }
        // Every number and bit set of the frame, whether this code uses it or not: a NaN or
        // an unknown flag anywhere is a bad frame.
        all_finite("position_mm", &self.position_mm)?;
        all_finite("rotation_wxyz", &self.rotation_wxyz)?;
        all_finite("gravity_hand_mps2", &self.gravity_hand_mps2)?;
        bits("flags", self.flags, plan_flags::ALL)?;
        let request = match self.code {
            request_code::PING => ClientRequest::Ping,
            request_code::PLAN => {
                bits("flags", self.flags, plan_flags::ALL)?;
                let object = ObjectName::new(name("object_name", &self.object_name)?).ok_or(
                    FrameError::BadName {
                        field: "object_name",
                        max: NAME_LEN,
                    },
                )?;
                let pose = if self.flags & plan_flags::USE_POSE != 0 {
                    for (i, &v) in self.position_mm.iter().enumerate() {
                        finite_within("position_mm", i, v, MAX_POSITION_MM)?;
                    }
                    unit_quaternion("rotation_wxyz", &self.rotation_wxyz)?;
                    Some(ObjectPoseHand {
                        position_mm: self.position_mm,
                        rotation_wxyz: self.rotation_wxyz,
                    })
                } else {
                    None
                };
                ClientRequest::Plan {
                    object,
                    pose,
                    full_pose: self.flags & plan_flags::FULL_POSE != 0,
                }
            }
            request_code::GRASP => {
                if self.plan_id == 0 {
                    return Err(FrameError::Zero { field: "plan_id" });
                }
                ClientRequest::Grasp {
                    plan_id: self.plan_id,
                }
            }
            request_code::RELEASE => ClientRequest::Release,
            request_code::ABORT => ClientRequest::Abort,
            request_code::SET_ORIENTATION => {
                let g = self.gravity_hand_mps2;
                all_finite("gravity_hand_mps2", &g)?;
                let norm = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
                if norm > MAX_GRAVITY_MPS2 {
                    return Err(FrameError::NormTooLarge {
                        field: "gravity_hand_mps2",
                        norm,
                        limit: MAX_GRAVITY_MPS2,
                    });
                }
                ClientRequest::SetOrientation {
                    gravity_hand_mps2: g,
                }
            }
            request_code::ACQUIRE_LEASE => ClientRequest::AcquireLease,
            request_code::RELEASE_LEASE => ClientRequest::ReleaseLease,
            request_code::GET_STATISTICS => ClientRequest::GetStatistics,
            request_code::RESET_FAULT => ClientRequest::ResetFault,
            value => {
                return Err(FrameError::UnknownCode {
                    field: "code",
                    value,
                });
            }
        };
        Ok(ValidRequest {
            client_id: self.client_id,
            request_id: self.request_id,
            request,
        })
    }
}

impl ControlResponse {
    /// Checks version, status, phase, numbers and the message text (`code` echoes the
    /// request's, whatever it was).
    pub fn validate(&self) -> Result<(), FrameError> {
        version("ControlResponse", self.version)?;
        if self.status > response_status::MAX {
            return Err(FrameError::UnknownCode {
                field: "status",
                value: self.status,
            });
        }
        if self.phase > 6 {
            return Err(FrameError::UnknownCode {
                field: "phase",
                value: self.phase,
            });
        }
        for (field, v) in [
            ("d_min", &[self.d_min][..]),
            ("xi", &[self.xi]),
            ("xi_eq", &[self.xi_eq]),
            ("q_s_mm", &self.q_s_mm),
            ("object_position_mm", &self.object_position_mm),
            ("object_rotation_wxyz", &self.object_rotation_wxyz),
            ("contacts_hand_mm", self.contacts_hand_mm.as_flattened()),
            ("normals_hand", self.normals_hand.as_flattened()),
            ("forces_hand", self.forces_hand.as_flattened()),
        ] {
            all_finite(field, v)?;
        }
        if text(&self.message).is_none() {
            return Err(FrameError::BadName {
                field: "message",
                max: MESSAGE_LEN,
            });
        }
        // `last_code` is the refused request's code as received (any number: an unknown code
        // is a refusal too); its status is a refusal's, or 0 before the first.
        let r = &self.refusals;
        if r.last_status != 0 && !Refusals::is_refusal(r.last_status) {
            return Err(FrameError::UnknownCode {
                field: "refusals.last_status",
                value: r.last_status,
            });
        }
        if let Some(status) = (0..r.by_status.len() as u32)
            .find(|&s| !Refusals::is_refusal(s) && r.by_status[s as usize] != 0)
        {
            return Err(FrameError::UnknownCode {
                field: "refusals.by_status",
                value: status,
            });
        }
        Ok(())
    }

    /// The message text (empty if none or not UTF-8).
    pub fn message(&self) -> &str {
        text(&self.message).unwrap_or("")
    }
}

impl SimRequest {
    /// Checks version, code, fault kind, axis and values.
    pub fn validate(&self) -> Result<(), FrameError> {
        version("SimRequest", self.version)?;
        if self.code == 0 || self.code > sim_request_code::MAX {
            return Err(FrameError::UnknownCode {
                field: "code",
                value: self.code,
            });
        }
        if self.code == sim_request_code::INJECT_FAULT {
            if self.fault_kind == 0 || self.fault_kind > fault_kind::MAX {
                return Err(FrameError::UnknownCode {
                    field: "fault_kind",
                    value: self.fault_kind,
                });
            }
            if self.axis as usize >= AXES {
                return Err(FrameError::UnknownCode {
                    field: "axis",
                    value: self.axis,
                });
            }
            finite_within("duration_s", 0, self.duration_s, 1.0e6)?;
            finite_within("value", 0, self.value, 1.0e6)?;
            if self.duration_s < 0.0 || self.value < 0.0 {
                return Err(FrameError::OutOfRange {
                    field: if self.duration_s < 0.0 {
                        "duration_s"
                    } else {
                        "value"
                    },
                    index: 0,
                    value: self.duration_s.min(self.value),
                    limit: 1.0e6,
                });
            }
        }
        if self.code == sim_request_code::SEAT {
            for (k, v) in self.position_mm.iter().enumerate() {
                finite_within("position_mm", k, *v, 1.0e4)?;
            }
            unit_quaternion("rotation_wxyz", &self.rotation_wxyz)?;
        }
        if self.code == sim_request_code::RUN_UNTIL {
            finite_within("value", 0, self.value, 1.0e6)?;
            if self.value < 0.0 {
                return Err(FrameError::OutOfRange {
                    field: "value",
                    index: 0,
                    value: self.value,
                    limit: 1.0e6,
                });
            }
        }
        Ok(())
    }
}

impl SimResponse {
    /// Checks version, status and numbers.
    pub fn validate(&self) -> Result<(), FrameError> {
        version("SimResponse", self.version)?;
        if self.status > response_status::MAX {
            return Err(FrameError::UnknownCode {
                field: "status",
                value: self.status,
            });
        }
        all_finite(
            "times",
            &[
                self.sim_time_s,
                self.scenario_time_s,
                self.scenario_length_s,
            ],
        )
    }
}
