//! Forward kinematics of eq. (1) and the pad axes of eq. (2).

use crate::joints::FingerJoints;
use crate::math::{Iso3, Mat3, Vec3, rot_y, rot_z};
use crate::model::{Finger, FingerKind};

/// Position and axes of the 5th frame (the pad) in the finger base frame Σi0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PadPose {
    /// Origin of the 5th frame, the contact point of the pad, mm (eq. 1).
    pub p: Vec3,
    /// X5: along the long side of the pad, pointing out of the finger (eq. 2).
    pub x5: Vec3,
    /// Y5 = Z5 × X5: along the narrow side of the pad.
    pub y5: Vec3,
    /// Z5: the pad's outward normal, which must lie within θ̄ of the contact normal (eq. 2).
    pub z5: Vec3,
}

/// Sines and cosines that eq. (1) and its derivatives share.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Trig {
    pub s2: f64,
    pub c2: f64,
    pub s34: f64,
    pub c34: f64,
    /// q̄5 = X45 + q5, mm.
    pub q5_bar: f64,
    /// In-plane coordinate a = X34·s3 + Y34·c3 + q̄5·s34 + Y45·c34 (the first row of eq. 15).
    pub a: f64,
    /// h = py − Z12 = X34·c3 − Y34·s3 + q̄5·c34 − Y45·s34.
    pub h: f64,
}

impl Finger {
    /// q1 as the finger sees it: the given value, or 0 for a finger without a base joint.
    #[inline]
    pub(crate) fn effective_q1(&self, q1: f64) -> f64 {
        if self.has_base_joint { q1 } else { 0.0 }
    }

    #[inline]
    pub(crate) fn trig(&self, q: &FingerJoints) -> Trig {
        let k = &self.params;
        let (s2, c2) = q.q2.sin_cos();
        let (s3, c3) = q.q3.sin_cos();
        let (s34, c34) = (q.q3 + q.q4).sin_cos();
        let q5_bar = k.x45 + q.q5;
        Trig {
            s2,
            c2,
            s34,
            c34,
            q5_bar,
            a: k.x34 * s3 + k.y34 * c3 + q5_bar * s34 + k.y45 * c34,
            h: k.x34 * c3 - k.y34 * s3 + q5_bar * c34 - k.y45 * s34,
        }
    }

    /// Fingertip position p of eq. (1) in Σi0, mm:
    ///
    /// p_x = q̄5·c2·s34 + Y45·c2·c34 + Z45·s2 + c2·(X34·s3 + Y34·c3)
    /// p_y = q̄5·c34 − Y45·s34 + X34·c3 − Y34·s3 + Z12
    /// p_z = q̄5·s2·s34 + Y45·s2·c34 − Z45·c2 + s2·(X34·s3 + Y34·c3) + q1
    #[inline]
    pub fn fingertip(&self, q: &FingerJoints) -> Vec3 {
        self.fingertip_from(&self.trig(q), q)
    }

    #[inline]
    pub(crate) fn fingertip_from(&self, t: &Trig, q: &FingerJoints) -> Vec3 {
        let k = &self.params;
        Vec3::new(
            t.c2 * t.a + k.z45 * t.s2,
            t.h + k.z12,
            t.s2 * t.a - k.z45 * t.c2 + self.effective_q1(q.q1),
        )
    }

    /// Forward kinematics: eq. (1) and the pad axes of eq. (2) in Σi0.
    ///
    /// X5 = [c2·s34, c34, s2·s34]; Z5 = ∓[c2·c34, −s34, s2·c34] (− standard, + mirrored);
    /// Y5 = Z5 × X5.
    #[inline]
    pub fn fk(&self, q: &FingerJoints) -> PadPose {
        self.pose_from(&self.trig(q), q)
    }

    #[inline]
    pub(crate) fn pose_from(&self, t: &Trig, q: &FingerJoints) -> PadPose {
        let x5 = Vec3::new(t.c2 * t.s34, t.c34, t.s2 * t.s34);
        let sign = self.z5_sign();
        let z5 = Vec3::new(t.c2 * t.c34, -t.s34, t.s2 * t.c34) * sign;
        // Y5 = Z5 × X5 = ±(−s2, 0, c2) with the sign of Z5: worked out by hand.
        let y5 = Vec3::new(-t.s2, 0.0, t.c2) * sign;
        PadPose {
            p: self.fingertip_from(t, q),
            x5,
            y5,
            z5,
        }
    }

    /// −1 for a standard finger, +1 for a mirrored one: the sign of Z5 in eq. (2).
    #[inline]
    pub(crate) fn z5_sign(&self) -> f64 {
        match self.kind {
            FingerKind::Standard => -1.0,
            FingerKind::Mirrored => 1.0,
        }
    }

    /// Origins and rotations of the link frames in Σi0 (the URDF link frames), for the
    /// statics (link 1, at (0, 0, q1) with the base's axes, moves no joint of the statics).
    pub(crate) fn link_frames(&self, q: &FingerJoints) -> LinkFrames {
        let k = &self.params;
        let q1 = self.effective_q1(q.q1);
        let o2 = Vec3::new(0.0, k.z12, q1);
        // Joint 2 turns about −Y, joints 3 and 4 about −Z of their frames (see crate::urdf).
        let r2 = rot_y(-q.q2);
        let r3 = r2 * rot_z(-q.q3);
        let r4 = r2 * rot_z(-(q.q3 + q.q4));
        let o4 = o2 + r3 * Vec3::new(k.y34, k.x34, 0.0);
        let p = o4 + r4 * Vec3::new(k.y45, k.x45 + q.q5, -k.z45);
        let r5 = r4 * crate::urdf::pad_rotation(self.kind);
        LinkFrames {
            o2,
            r2,
            r3,
            o4,
            r4,
            p,
            r5,
        }
    }

    /// Pose of each link frame of `ChainLink::ALL` in Σi0 (mm) at joints `q`: the URDF's link
    /// frames, from the same products as eq. (1) (link 1 at (0, 0, q1), links 2 and 3 at the
    /// intersection of joints 2 and 3, link 4 at joint 4, the pad at the fingertip).
    pub fn link_poses(&self, q: &FingerJoints) -> [Iso3; 6] {
        let fr = self.link_frames(q);
        let iso = |o: Vec3, r: Mat3| {
            Iso3::from_parts(
                o.into(),
                nalgebra::UnitQuaternion::from_rotation_matrix(
                    &nalgebra::Rotation3::from_matrix_unchecked(r),
                ),
            )
        };
        let q1 = self.effective_q1(q.q1);
        [
            Iso3::identity(),
            Iso3::translation(0.0, 0.0, q1),
            iso(fr.o2, fr.r2),
            iso(fr.o2, fr.r3),
            iso(fr.o4, fr.r4),
            iso(fr.p, fr.r5),
        ]
    }
}

/// Link frames of one finger in Σi0 (mm), see [`Finger::link_frames`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct LinkFrames {
    /// Origin of links 2 and 3 (joints 2 and 3 intersect).
    pub o2: Vec3,
    pub r2: Mat3,
    pub r3: Mat3,
    /// Origin of link 4 (joint 4).
    pub o4: Vec3,
    pub r4: Mat3,
    /// Origin of the pad frame (the fingertip).
    pub p: Vec3,
    /// Rotation of the pad frame: columns X5, Y5, Z5.
    pub r5: Mat3,
}
