//! The scalar type and the nalgebra aliases that the rest of ffkin uses.
//!
//! Algorithm code says `Vec3` or `Mat3x5`, never a raw nalgebra path. Lengths are millimetres,
//! angles radians, forces newtons, moments N·mm unless a name says otherwise.

use std::f64::consts::PI;

/// 2-vector (e.g. a point in the hand's (X, Z) plane), mm.
pub type Vec2 = nalgebra::Vector2<f64>;
/// 3-vector: a point (mm), a direction, a force (N).
pub type Vec3 = nalgebra::Vector3<f64>;
/// 4-vector: one entry per joint 2..5 (torques N·mm for 2..4, force N for 5).
pub type Vec4 = nalgebra::Vector4<f64>;
/// 3×3 matrix.
pub type Mat3 = nalgebra::Matrix3<f64>;
/// 3×4 matrix: the Jacobian columns of joints 2..5.
pub type Mat3x4 = nalgebra::Matrix3x4<f64>;
/// 3×5 matrix: the full Jacobian ∂p/∂q of one finger, columns q1..q5.
pub type Mat3x5 = nalgebra::Matrix3x5<f64>;
/// Rotation matrix.
pub type Rot3 = nalgebra::Rotation3<f64>;
/// Rigid transform with the translation in mm.
pub type Iso3 = nalgebra::Isometry3<f64>;
/// A point, mm.
pub type Point3 = nalgebra::Point3<f64>;

/// Metres → millimetres (URDF lengths are metres).
pub const MM_PER_M: f64 = 1000.0;

/// Wraps an angle to (−π, π].
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    let r = a.rem_euclid(2.0 * PI); // [0, 2π)
    if r > PI { r - 2.0 * PI } else { r }
}

/// Rotation about Y by `angle` (right-handed), as a matrix.
#[inline]
pub(crate) fn rot_y(angle: f64) -> Mat3 {
    let (s, c) = angle.sin_cos();
    Mat3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// Rotation about Z by `angle` (right-handed), as a matrix.
#[inline]
pub(crate) fn rot_z(angle: f64) -> Mat3 {
    let (s, c) = angle.sin_cos();
    Mat3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_angle_lands_in_half_open_interval() {
        for k in -20..=20 {
            let a = 0.3 + f64::from(k) * 1.1;
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI, "{a} -> {w}");
            let turns = (a - w) / (2.0 * PI);
            assert!((turns - turns.round()).abs() < 1e-12);
        }
        assert_eq!(wrap_angle(PI), PI);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-15);
    }
}
