//! Why a URDF cannot become a [`HandModel`](crate::HandModel).

use thiserror::Error;

/// A URDF that the closed-form kinematics of eq. (1) cannot serve, or that could not be read.
///
/// Every variant names the joint or link at fault, so that the message alone says what to fix.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ModelError {
    /// The file could not be read.
    #[error("cannot read URDF {path}: {message}")]
    Io {
        /// The path given.
        path: String,
        /// The operating system's reason.
        message: String,
    },
    /// urdf-rs could not parse the text.
    #[error("cannot parse URDF: {0}")]
    Parse(String),
    /// A link that the hand must have is not in the file.
    #[error("link {link} is missing ({why})")]
    MissingLink {
        /// Name of the missing link.
        link: String,
        /// What needs it.
        why: &'static str,
    },
    /// A joint that the finger chain must have is not in the file.
    #[error("joint {joint} is missing ({why})")]
    MissingJoint {
        /// Name of the missing joint.
        joint: String,
        /// What needs it.
        why: &'static str,
    },
    /// A joint has another type than the closed form assumes.
    #[error("joint {joint}: type is {found}, but the closed form of eq. (1) needs {expected}")]
    WrongJointType {
        /// Joint name.
        joint: String,
        /// The type the closed form needs.
        expected: &'static str,
        /// The type in the file.
        found: String,
    },
    /// A joint connects other links than the finger chain needs.
    #[error("joint {joint}: {end} link is {found}, but the finger chain needs {expected}")]
    WrongLink {
        /// Joint name.
        joint: String,
        /// `"parent"` or `"child"`.
        end: &'static str,
        /// The link the chain needs there.
        expected: String,
        /// The link in the file.
        found: String,
    },
    /// A joint axis differs from the axis of eq. (1).
    #[error(
        "joint {joint}: axis is ({:.6}, {:.6}, {:.6}), but eq. (1) needs ({}, {}, {})",
        found[0], found[1], found[2], expected[0], expected[1], expected[2]
    )]
    WrongAxis {
        /// Joint name.
        joint: String,
        /// The unit axis eq. (1) needs, in the joint frame.
        expected: [f64; 3],
        /// The normalised axis in the file.
        found: [f64; 3],
    },
    /// A joint origin has an offset or rotation that eq. (1) has no term for.
    #[error("joint {joint}: {what} (eq. (1) has no term for it)")]
    UnexpectedOrigin {
        /// Joint name.
        joint: String,
        /// Which component and its value.
        what: String,
    },
    /// A revolute or prismatic joint has no usable `<limit>`.
    #[error("joint {joint}: {what}")]
    BadLimit {
        /// Joint name.
        joint: String,
        /// What is wrong with the limit.
        what: String,
    },
    /// A moving link has no mass.
    #[error("link {link}: {what}")]
    BadInertial {
        /// Link name.
        link: String,
        /// What is wrong with the inertial.
        what: String,
    },
    /// A moving link carries a joint that the closed form does not model.
    #[error(
        "link {link}: child joint {joint} is not part of the finger chain the closed form models"
    )]
    UnexpectedChild {
        /// Link name.
        link: String,
        /// The extra joint.
        joint: String,
    },
    /// A finger base is not fixed to the root link `hand`.
    #[error("link {link}: {what}")]
    BadMount {
        /// The finger base link.
        link: String,
        /// Why it is not rigidly mounted on `hand`.
        what: String,
    },
    /// The pad link's `<collision name="finger<i>_pad_box">` is not a box whose outer face is
    /// the pad plane.
    #[error("link {link}: collision {collision} {what}")]
    BadPad {
        /// The pad link.
        link: String,
        /// The collision's name.
        collision: String,
        /// What is wrong with the pad box.
        what: String,
    },
    /// A `<collision>` the approach check cannot use.
    #[error("link {link}: collision {collision} {what}")]
    BadCollision {
        /// The link.
        link: String,
        /// The collision's name.
        collision: String,
        /// What is wrong with it.
        what: String,
    },
}
