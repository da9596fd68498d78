//! Joint coordinates of one finger and the names of its joints.

use std::fmt;

/// One of the five joints of a finger, numbered as in the paper (q1..q5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Joint {
    /// Prismatic base joint (ball screw), mm. Fingers 0 and 1 only.
    Q1,
    /// Revolute joint 2, rad.
    Q2,
    /// Revolute joint 3, rad.
    Q3,
    /// Revolute joint 4, rad.
    Q4,
    /// Prismatic tip extension (rack and pinion), mm.
    Q5,
}

impl Joint {
    /// All joints in order q1..q5.
    pub const ALL: [Joint; 5] = [Joint::Q1, Joint::Q2, Joint::Q3, Joint::Q4, Joint::Q5];

    /// Position of the joint in q1..q5 order (q1 → 0).
    #[inline]
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The joint's paper name, `"q1"`..`"q5"`.
    pub const fn name(self) -> &'static str {
        match self {
            Joint::Q1 => "q1",
            Joint::Q2 => "q2",
            Joint::Q3 => "q3",
            Joint::Q4 => "q4",
            Joint::Q5 => "q5",
        }
    }

    /// True for the prismatic joints q1 and q5 (positions in mm, efforts in N).
    pub const fn is_prismatic(self) -> bool {
        matches!(self, Joint::Q1 | Joint::Q5)
    }

    /// The joint among q2..q5 at position `k` of a 4-vector of joints 2..5.
    pub const fn from_statics_index(k: usize) -> Option<Joint> {
        match k {
            0 => Some(Joint::Q2),
            1 => Some(Joint::Q3),
            2 => Some(Joint::Q4),
            3 => Some(Joint::Q5),
            _ => None,
        }
    }
}

impl fmt::Display for Joint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Joint coordinates of one finger: q1 and q5 in mm, q2..q4 in rad (the paper's units).
///
/// Fingers 2 and 3 have no first joint: their `q1` is 0 and is ignored.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FingerJoints {
    /// Prismatic base joint, mm.
    pub q1: f64,
    /// Revolute joint 2, rad.
    pub q2: f64,
    /// Revolute joint 3, rad.
    pub q3: f64,
    /// Revolute joint 4, rad.
    pub q4: f64,
    /// Prismatic tip extension, mm (−54…0 on the real hand).
    pub q5: f64,
}

impl FingerJoints {
    /// From `[q1, q2, q3, q4, q5]`.
    #[inline]
    pub const fn from_array(q: [f64; 5]) -> Self {
        Self {
            q1: q[0],
            q2: q[1],
            q3: q[2],
            q4: q[3],
            q5: q[4],
        }
    }

    /// As `[q1, q2, q3, q4, q5]`.
    #[inline]
    pub const fn to_array(self) -> [f64; 5] {
        [self.q1, self.q2, self.q3, self.q4, self.q5]
    }

    /// The coordinate of one joint.
    #[inline]
    pub const fn get(&self, joint: Joint) -> f64 {
        match joint {
            Joint::Q1 => self.q1,
            Joint::Q2 => self.q2,
            Joint::Q3 => self.q3,
            Joint::Q4 => self.q4,
            Joint::Q5 => self.q5,
        }
    }

    /// q3 + q4, the angle that Theorem 1 fixes, rad.
    #[inline]
    pub fn q34(&self) -> f64 {
        self.q3 + self.q4
    }

    /// True when every coordinate is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }
}
