//! Where a flat pad bears when it meets a surface at a tilt (beyond the paper).
//!
//! Eq. (47) reads the joint torques as a force at the pad frame's origin. Theorem 1 lets the
//! pad meet the surface up to θ̄ = 30° off its normal, and a flat pad tilted across its 12 mm
//! width bears on its lower edge: the force acts millimetres from the origin, and at a force
//! lever of 5 mm that offset is tens of percent of the estimate. Here the pad is an elastic
//! foundation of stiffness K over its face A (N/mm for the whole face): pressed against the
//! plane of the contact until it carries the normal force F, a face point that would sit u
//! above the plane when the deepest point just touches carries the pressure
//! (K/A)·max(0, δ − u), δ the deepest point's compression. The centre of that pressure is
//! where the force acts. A pad flush with the surface bears at its centre; a tilted one on a
//! band along its lower edge that widens with F (a triangle of pressure, its centre a third
//! of the band in from the edge, while the band is narrower than the pad).

use crate::math::Vec3;
use crate::model::PadBox;

/// Cells of the face the pressure is summed over, along X5 and Y5 (cell midpoints). Theorem
/// 1 aligns the pad with the contact normal in the finger's plane, so the tilt is mostly
/// across the 12 mm width: that axis has the finer grid.
pub const BEARING_CELLS: [usize; 2] = [6, 16];

const N_CELLS: usize = BEARING_CELLS[0] * BEARING_CELLS[1];

/// The centre of pressure of `pad` against the plane of a contact, pad frame (X5, Y5 on the
/// face, Z5 = 0), mm: the pad's origin is on the plane, `normal_pad` is the contact's inward
/// normal (into the part) in the pad frame, the pad carries `normal_force_n` and its face
/// is `stiffness_n_per_mm` stiff. A force ≤ 0 is taken as a touch (the deepest cell bears).
/// Allocates nothing; it costs the control tick about 4 µs a finger on the 2-core VM of
/// BENCHMARKS.md ("The control tick").
pub fn bearing_point(
    pad: &PadBox,
    normal_pad: &Vec3,
    normal_force_n: f64,
    stiffness_n_per_mm: f64,
) -> Vec3 {
    let [hx, hy] = pad.half_size_mm;
    let [nx, ny] = BEARING_CELLS;
    let n = match normal_pad.try_normalize(1e-12) {
        Some(n) if stiffness_n_per_mm > 0.0 && stiffness_n_per_mm.is_finite() => n,
        _ => return Vec3::zeros(),
    };
    // The pad compresses along its own normal Z5: a face point's depth into the plane along
    // Z5 is (n·r)/n_z (n_z = cos of the tilt, ≥ cos θ̄; bounded away from 0 for safety).
    let n_z = n.z.max(0.1);
    let cell = |k: usize| {
        let (i, j) = (k / ny, k % ny);
        (
            -hx + hx * (2 * i + 1) as f64 / nx as f64,
            -hy + hy * (2 * j + 1) as f64 / ny as f64,
        )
    };
    // Depth of each cell's midpoint beyond the plane through the origin (into the part).
    let depth = |k: usize| {
        let (x, y) = cell(k);
        (n.x * x + n.y * y) / n_z
    };
    let deepest = (0..N_CELLS).map(depth).fold(f64::NEG_INFINITY, f64::max);
    // u: each cell's height above the plane when the deepest cell just touches, ascending.
    let mut u = [0.0; N_CELLS];
    for (k, uk) in u.iter_mut().enumerate() {
        *uk = deepest - depth(k);
    }
    u.sort_unstable_by(f64::total_cmp);
    // Σ_k max(0, δ − u_k) = F·N/K: with the m lowest cells pressed, δ = (F·N/K + Σ_{k<m} u_k)/m,
    // valid while it stays below the next cell's u.
    let load = normal_force_n.max(1e-9) * N_CELLS as f64 / stiffness_n_per_mm;
    let mut sum = 0.0;
    let mut delta = 0.0;
    for m in 1..=N_CELLS {
        sum += u[m - 1];
        delta = (load + sum) / m as f64;
        if m == N_CELLS || delta <= u[m] {
            break;
        }
    }
    let (mut weight, mut centre) = (0.0, Vec3::zeros());
    for k in 0..N_CELLS {
        let p = (delta - (deepest - depth(k))).max(0.0);
        let (x, y) = cell(k);
        weight += p;
        centre += Vec3::new(x, y, 0.0) * p;
    }
    if weight > 0.0 {
        centre / weight
    } else {
        Vec3::zeros()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const PAD: PadBox = PadBox {
        half_size_mm: [10.0, 6.0],
        thickness_mm: 3.0,
    };

    /// The elastic foundation tilted by `theta` about X5 (the normal leans towards +Y5, so
    /// the +Y5 edge is the deeper), in closed form: a triangle of pressure from that edge
    /// while the band δ/sinθ is narrower than the pad, else a trapezoid over all of it.
    fn tilted_about_x5(theta: f64, force_n: f64, stiffness: f64) -> f64 {
        let [_, hy] = PAD.half_size_mm;
        let slope = theta.tan(); // the plane's height along Z5 per mm across the face
        let band_delta = (4.0 * force_n * hy * slope / stiffness).sqrt();
        let band = band_delta / slope;
        if band <= 2.0 * hy {
            hy - band / 3.0
        } else {
            // Edge pressures a (deep side) and b: mean (a + b)/2 = F/K (per unit stiffness).
            let mean = force_n / stiffness;
            let (a, b) = (mean + hy * slope, mean - hy * slope);
            hy - 2.0 * hy * (a + 2.0 * b) / (3.0 * (a + b))
        }
    }

    #[test]
    fn a_flush_pad_bears_at_its_centre() {
        let c = bearing_point(&PAD, &Vec3::z(), 25.0, 20.0);
        assert!(c.norm() < 1e-9, "{c:?}");
    }

    #[test]
    fn without_a_stiffness_the_force_acts_at_the_origin() {
        let n = Vec3::new(0.0, 0.3, 1.0);
        assert_eq!(bearing_point(&PAD, &n, 25.0, 0.0), Vec3::zeros());
        assert_eq!(
            bearing_point(&PAD, &Vec3::zeros(), 25.0, 20.0),
            Vec3::zeros()
        );
    }

    proptest! {
        /// The grid against the closed form of a tilt across the width, on both sides of the
        /// band's reaching the far edge.
        #[test]
        fn a_tilt_across_the_width_matches_the_closed_form(
            theta_deg in 2.0..35.0f64,
            force_n in 0.5..60.0f64,
            stiffness in 5.0..60.0f64,
        ) {
            let theta = theta_deg.to_radians();
            let n = Vec3::new(0.0, theta.sin(), theta.cos());
            let c = bearing_point(&PAD, &n, force_n, stiffness);
            let expected = tilted_about_x5(theta, force_n, stiffness);
            // The midpoint grid of 16 cells across 12 mm: within a quarter of a cell.
            prop_assert!((c.y - expected).abs() < 0.2, "y {} against {}", c.y, expected);
            prop_assert!(c.x.abs() < 1e-9);
            // Mirrored tilt, mirrored centre.
            let m = bearing_point(&PAD, &Vec3::new(0.0, -theta.sin(), theta.cos()), force_n, stiffness);
            prop_assert!((m.y + c.y).abs() < 1e-9);
        }

        /// Any tilt: the centre is on the face, on the deeper side, and moves towards the
        /// middle as the force grows (the band widens).
        #[test]
        fn the_centre_is_on_the_deep_side_and_moves_in_with_the_force(
            nx in -0.5..0.5f64,
            ny in -0.5..0.5f64,
            force_n in 0.5..40.0f64,
        ) {
            let n = Vec3::new(nx, ny, 1.0);
            let c = bearing_point(&PAD, &n, force_n, 20.0);
            let [hx, hy] = PAD.half_size_mm;
            prop_assert!(c.x.abs() <= hx && c.y.abs() <= hy);
            prop_assert!(c.x * nx >= -1e-9 && c.y * ny >= -1e-9);
            let harder = bearing_point(&PAD, &n, force_n * 2.0, 20.0);
            prop_assert!(harder.x.abs() <= c.x.abs() + 1e-9 && harder.y.abs() <= c.y.abs() + 1e-9);
        }
    }
}
