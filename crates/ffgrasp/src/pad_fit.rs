//! Does the pad fit the part where the plan puts it? (beyond the paper)
//!
//! The paper's contact is a point: any surface sample whose normal the pad can face (Theorem 1)
//! is a candidate. The real pad is a flat 20 × 12 mm face, and a contact on a rim narrower than
//! the pad, or a few millimetres from the end of a handle, is planned and then slides off in
//! the loop (the clip's 7 mm ring, the door handle's end). So the planner asks of every contact
//! that the part's surface be there under the whole face:
//!
//! * the face, turned about the contact normal as the finger's joints turn it (its X5 and Y5
//!   projected on the contact's tangent plane), is laid on that plane with its centre at the
//!   contact;
//! * a ray along the inward normal through the middle of each cell of a grid on the face
//!   (5 × 3 cells: a 16 × 8 mm core, the outer 2 mm of the urethane left to give), from
//!   [`CLEARANCE_MM`] outside the plane, must meet the part's mesh within
//!   ± [`PadFitSettings::flatness_mm`] of the plane: a hit farther off is a step (an edge, a
//!   rib or a recess under the pad), and no hit within [`CLEARANCE_MM`] beyond the plane is an
//!   overhang (the pad hangs over an edge of the part).
//!
//! * and the surface must not turn away under the face by more than
//!   [`PadFitSettings::max_turn_deg`]: along each face axis, the circle through a cell's hit,
//!   its mirror cell's and the middle cell's gives the surface's normal at the cells. Within
//!   the flatness a 14 mm tube passes (its flank falls 1.3 mm across the 8 mm core), yet it
//!   turns 35° there: the pad on it bears on a line, and a seat error of 3 mm turns that line's
//!   normal by 25°; pinched from both flanks, the clip's ring squirted out of the squeeze. As
//!   shipped the bound is θ̄ (30°): wherever under the core the seat puts the pad, the surface
//!   it meets stays within the cone Theorem 1 plans with.
//!
//! The check is the tangent plane's, not the tilted pad's: Theorem 1 lets the pad meet the
//! surface up to θ̄ off its normal, and where a tilted pad bears is the estimator's business
//! (`ffkin::bearing_point`); here the question is only whether there is surface to bear on.
//!
//! The planner memoises the answer per contact point and pad turn, with the turn rounded to
//! [`TURN_BIN_DEG`] and the check run at the bin's middle: the answer for a bin does not depend
//! on which evaluation asked first, so the search stays deterministic.

use ffkin::{PadBox, Vec3};
use parry3d_f64::math::Vector as PVec;
use parry3d_f64::query::{Ray, RayCast};
use parry3d_f64::shape::TriMesh;

use crate::object::SurfacePoint;

/// Each ray starts this far outside the contact's tangent plane, mm.
pub const CLEARANCE_MM: f64 = 10.0;

/// The pad's turn about the contact normal is rounded to bins this wide for the memo, degrees
/// (at the corner of a 20 × 12 mm pad, half a bin moves the face by 0.5 mm).
pub const TURN_BIN_DEG: f64 = 5.0;

/// The default [`PadFitSettings::max_turn_deg`], degrees.
pub const MAX_TURN_DEG: f64 = 30.0;

/// Settings of the pad-fit check.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PadFitSettings {
    /// The surface under every cell of the face lies within this distance of the contact's
    /// tangent plane, mm.
    pub flatness_mm: f64,
    /// The surface under the face turns (convex, the circle through mirrored cells' hits) at
    /// most this far from the contact normal, degrees; 90 or more: not checked.
    pub max_turn_deg: f64,
    /// Cells of the grid along X5 and Y5, each checked at its middle (each odd, so that the
    /// centre is one).
    pub cells: [usize; 2],
}

impl PadFitSettings {
    /// The check at this flatness (mm) and the default grid; `None`, the paper's point
    /// contacts, at 0.
    pub fn with_flatness(flatness_mm: f64) -> Option<Self> {
        (flatness_mm > 0.0).then(|| Self {
            flatness_mm,
            ..Self::default()
        })
    }
}

impl Default for PadFitSettings {
    fn default() -> Self {
        Self {
            flatness_mm: 3.0,
            max_turn_deg: MAX_TURN_DEG,
            cells: [5, 3],
        }
    }
}

/// Why a pad does not fit, at the face point it failed (pad face coordinates along the
/// projected X5 and Y5 from the contact, mm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PadMisfit {
    /// No surface under that point of the face: the pad hangs over an edge of the part.
    Overhang {
        /// The face point, mm.
        at_mm: [f64; 2],
    },
    /// The surface under that point is this far from the tangent plane (positive: below it,
    /// into the part), beyond the flatness.
    Step {
        /// The face point, mm.
        at_mm: [f64; 2],
        /// Distance from the plane along the inward normal, mm.
        offset_mm: f64,
    },
    /// The surface under that point turns this far from the contact normal (convex), beyond
    /// [`PadFitSettings::max_turn_deg`]: the pad would bear on a line that moves with the seat.
    Curved {
        /// The face point, mm.
        at_mm: [f64; 2],
        /// The angle between the surface's normal there and the contact's, degrees.
        turn_deg: f64,
    },
}

/// How many candidate contacts each kind of misfit refused (the synthesis's tally).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PadMisfitCounts {
    /// [`PadMisfit::Overhang`]: the pad hung over an edge.
    pub overhang: usize,
    /// [`PadMisfit::Step`]: a step or recess under the pad.
    pub step: usize,
    /// [`PadMisfit::Curved`]: the surface turned too far under the pad.
    pub curved: usize,
}

impl PadMisfitCounts {
    /// Counts one misfit.
    pub fn add(&mut self, misfit: &PadMisfit) {
        match misfit {
            PadMisfit::Overhang { .. } => self.overhang += 1,
            PadMisfit::Step { .. } => self.step += 1,
            PadMisfit::Curved { .. } => self.curved += 1,
        }
    }

    /// Adds another tally to this one.
    pub fn merge(&mut self, other: &Self) {
        self.overhang += other.overhang;
        self.step += other.step;
        self.curved += other.curved;
    }

    /// All misfits counted.
    pub fn total(&self) -> usize {
        self.overhang + self.step + self.curved
    }
}

impl std::fmt::Display for PadMisfitCounts {
    /// "12 over an edge, 3 on a step, 40 on a surface too curved" (the kinds counted).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let kinds = [
            (self.overhang, "over an edge"),
            (self.step, "on a step or recess"),
            (self.curved, "on a surface too curved for a flat pad"),
        ];
        let mut first = true;
        for (count, what) in kinds.into_iter().filter(|(c, _)| *c > 0) {
            if !first {
                f.write_str(", ")?;
            }
            write!(f, "{count} {what}")?;
            first = false;
        }
        Ok(())
    }
}

impl std::fmt::Display for PadMisfit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Overhang { at_mm } => write!(
                f,
                "the pad overhangs the part ({:.1}, {:.1}) mm from the contact",
                at_mm[0], at_mm[1]
            ),
            Self::Step { at_mm, offset_mm } => write!(
                f,
                "the surface ({:.1}, {:.1}) mm from the contact lies {offset_mm:.1} mm off the \
                 pad's plane",
                at_mm[0], at_mm[1]
            ),
            Self::Curved { at_mm, turn_deg } => write!(
                f,
                "the surface ({:.1}, {:.1}) mm from the contact turns {turn_deg:.0}° from the \
                 pad's normal (too curved for a flat pad)",
                at_mm[0], at_mm[1]
            ),
        }
    }
}

/// A unit tangent at a contact that depends on its normal alone: the reference the pad's turn
/// is measured from.
pub fn reference_tangent(normal: &Vec3) -> Vec3 {
    let n = normal.normalize();
    // The hand axis least aligned with n, crossed with it.
    let a = n.iamin();
    let mut axis = Vec3::zeros();
    axis[a] = 1.0;
    n.cross(&axis).normalize()
}

/// The turn of the pad's X5 about the contact normal from [`reference_tangent`], rad in
/// [0, π) (the face is symmetric under a half turn); `None` when X5 is along the normal.
pub fn pad_turn(normal: &Vec3, x5: &Vec3) -> Option<f64> {
    let n = normal.normalize();
    let t1 = reference_tangent(&n);
    let t2 = n.cross(&t1);
    let along = x5 - n * n.dot(x5);
    if along.norm() < 1e-9 {
        return None;
    }
    Some(
        along
            .dot(&t2)
            .atan2(along.dot(&t1))
            .rem_euclid(std::f64::consts::PI),
    )
}

/// The turn bin of a turn (see [`TURN_BIN_DEG`]) and the turn at its middle, rad.
pub fn turn_bin(turn_rad: f64) -> (u16, f64) {
    let bins = (180.0 / TURN_BIN_DEG).round() as u16;
    let bin = ((turn_rad.to_degrees() / TURN_BIN_DEG).floor() as i64).rem_euclid(i64::from(bins));
    let bin = bin as u16;
    (bin, ((f64::from(bin) + 0.5) * TURN_BIN_DEG).to_radians())
}

/// Checks that `pad`, centred on `contact` (object frame, inward normal) with its X5 turned by
/// `turn_rad` about the normal from [`reference_tangent`], has the surface of `mesh` under
/// the middle of every cell of its face within the flatness; the first cell that fails
/// otherwise (the grid walked from the centre outward, so that the reported point is the
/// nearest failure).
pub fn check_pad_fit(
    mesh: &TriMesh,
    pad: &PadBox,
    contact: &SurfacePoint,
    turn_rad: f64,
    settings: &PadFitSettings,
) -> Result<(), PadMisfit> {
    let n = contact.normal.normalize();
    let t1 = reference_tangent(&n);
    let t2 = n.cross(&t1);
    let (s, c) = turn_rad.sin_cos();
    let e1 = t1 * c + t2 * s;
    let e2 = n.cross(&e1);
    let [hx, hy] = pad.half_size_mm;
    let [nx, ny] = settings.cells.map(|n| n.max(1));
    let at = |k: usize, count: usize, half: f64| -half + half * (2 * k + 1) as f64 / count as f64;
    let face_point = |i: usize, j: usize| [at(i, nx, hx), at(j, ny, hy)];
    let mut cells: Vec<(usize, usize)> =
        (0..nx).flat_map(|i| (0..ny).map(move |j| (i, j))).collect();
    cells.sort_by(|&(ai, aj), &(bi, bj)| {
        let (a, b) = (face_point(ai, aj), face_point(bi, bj));
        (a[0].hypot(a[1]))
            .total_cmp(&b[0].hypot(b[1]))
            .then(a[0].total_cmp(&b[0]))
            .then(a[1].total_cmp(&b[1]))
    });
    // Each cell's surface distance from the plane along the inward normal, mm.
    let mut offset_mm = vec![0.0; nx * ny];
    for (i, j) in cells {
        let at_mm = face_point(i, j);
        let o = contact.point + e1 * at_mm[0] + e2 * at_mm[1] - n * CLEARANCE_MM;
        let ray = Ray::new(PVec::new(o.x, o.y, o.z), PVec::new(n.x, n.y, n.z));
        let Some(t) = mesh.cast_local_ray(&ray, 2.0 * CLEARANCE_MM + settings.flatness_mm, false)
        else {
            return Err(PadMisfit::Overhang { at_mm });
        };
        if (t - CLEARANCE_MM).abs() > settings.flatness_mm {
            return Err(PadMisfit::Step {
                at_mm,
                offset_mm: t - CLEARANCE_MM,
            });
        }
        offset_mm[i * ny + j] = t - CLEARANCE_MM;
    }
    if settings.max_turn_deg >= 90.0 {
        return Ok(());
    }
    // The surface's turn under the face: along each axis, the circle through a cell's hit,
    // its mirror cell's and the middle cell's between them (a convex sag s over the half-span
    // d: radius (d² + s²) / 2s, the normal at the cells asin(d / r) off the middle's). Read
    // from the hits, not from the triangles' normals, which a meshed curve scatters.
    let mut worst: Option<PadMisfit> = None;
    let mut consider = |a: (usize, usize), b: (usize, usize), mid: (usize, usize)| {
        let off = |(i, j): (usize, usize)| offset_mm[i * ny + j];
        let sag = 0.5 * (off(a) + off(b)) - off(mid);
        let [pa, pm] = [face_point(a.0, a.1), face_point(mid.0, mid.1)];
        let d = (pa[0] - pm[0]).hypot(pa[1] - pm[1]);
        if sag <= 0.0 || d <= 0.0 {
            return;
        }
        let radius = (d * d + sag * sag) / (2.0 * sag);
        let turn_deg = (d / radius).min(1.0).asin().to_degrees();
        let worse = match worst {
            Some(PadMisfit::Curved { turn_deg: w, .. }) => turn_deg > w,
            _ => true,
        };
        if turn_deg > settings.max_turn_deg && worse {
            worst = Some(PadMisfit::Curved {
                at_mm: pa,
                turn_deg,
            });
        }
    };
    for j in 0..ny {
        for i in 0..nx / 2 {
            consider((i, j), (nx - 1 - i, j), (nx / 2, j));
        }
    }
    for i in 0..nx {
        for j in 0..ny / 2 {
            consider((i, j), (i, ny - 1 - j), (i, ny / 2));
        }
    }
    worst.map_or(Ok(()), Err)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_meshes::{cuboid, mesh, rod_x};
    use proptest::prelude::*;

    /// The pad of config/hand.urdf: 20 × 12 mm.
    const PAD: PadBox = PadBox {
        half_size_mm: [10.0, 6.0],
        thickness_mm: 3.0,
    };

    /// A contact on the top face (z = 0) of a 100 × 70 × 50 mm box, inward normal −z.
    fn on_top(x: f64, y: f64) -> SurfacePoint {
        SurfacePoint {
            point: Vec3::new(x, y, 0.0),
            normal: -Vec3::z(),
        }
    }

    /// The turn that puts X5 along the hand axis `axis` on the top face.
    fn turn_along(axis: Vec3) -> f64 {
        pad_turn(&-Vec3::z(), &axis).unwrap()
    }

    fn block() -> TriMesh {
        mesh(&[cuboid([-50.0, -35.0, -50.0], [50.0, 35.0, 0.0])])
    }

    #[test]
    fn a_pad_in_the_middle_of_a_face_fits() {
        let s = PadFitSettings::default();
        assert_eq!(
            check_pad_fit(&block(), &PAD, &on_top(0.0, 0.0), 0.3, &s),
            Ok(())
        );
    }

    #[test]
    fn near_an_edge_the_pad_fits_only_turned_with_its_narrow_side_to_it() {
        // 7 mm from the edge x = 50: the outer cells along the length (8 mm out) overhang it,
        // those across the width (4 mm out) do not.
        let s = PadFitSettings::default();
        let c = on_top(43.0, 0.0);
        let along_x = turn_along(Vec3::x());
        let along_y = turn_along(Vec3::y());
        assert!(matches!(
            check_pad_fit(&block(), &PAD, &c, along_x, &s),
            Err(PadMisfit::Overhang { at_mm }) if at_mm[0].abs() > 7.0
        ));
        assert_eq!(check_pad_fit(&block(), &PAD, &c, along_y, &s), Ok(()));
    }

    #[test]
    fn a_rim_narrower_than_the_pad_never_fits() {
        // A 7 mm wide rail: no turn puts the 12 mm face on it.
        let rail = mesh(&[cuboid([-50.0, -3.5, -20.0], [50.0, 3.5, 0.0])]);
        let s = PadFitSettings::default();
        for k in 0..36 {
            let turn = f64::from(k) * 5f64.to_radians();
            assert!(check_pad_fit(&rail, &PAD, &on_top(0.0, 0.0), turn, &s).is_err());
        }
    }

    #[test]
    fn a_step_under_the_pad_is_named_with_its_height() {
        // A 5 mm ledge 2 mm beside the contact along x.
        let stepped = mesh(&[
            cuboid([-50.0, -35.0, -50.0], [2.0, 35.0, 0.0]),
            cuboid([2.0, -35.0, -50.0], [50.0, 35.0, -5.0]),
        ]);
        let s = PadFitSettings::default();
        match check_pad_fit(&stepped, &PAD, &on_top(0.0, 0.0), turn_along(Vec3::x()), &s) {
            Err(PadMisfit::Step { at_mm, offset_mm }) => {
                // X5 may point either way along x (the face is symmetric under a half turn).
                assert!(at_mm[0].abs() > 2.0, "{at_mm:?}");
                assert!((offset_mm - 5.0).abs() < 1e-9, "{offset_mm}");
            }
            other => panic!("{other:?}"),
        }
        // A step within the flatness is no step (and with the turn bound, the edge the pad
        // would bear on is a turn: the circle over the ledge turns 64°).
        let lenient = PadFitSettings {
            flatness_mm: 6.0,
            max_turn_deg: 90.0,
            ..s
        };
        let bounded = PadFitSettings {
            flatness_mm: 6.0,
            ..s
        };
        assert!(matches!(
            check_pad_fit(
                &stepped,
                &PAD,
                &on_top(0.0, 0.0),
                turn_along(Vec3::x()),
                &bounded
            ),
            Err(PadMisfit::Curved { .. })
        ));
        let fit = check_pad_fit(
            &stepped,
            &PAD,
            &on_top(0.0, 0.0),
            turn_along(Vec3::x()),
            &lenient,
        );
        assert_eq!(fit, Ok(()));
    }

    /// A contact on top (z = r) of a rod of radius `r` along x, inward normal −z.
    fn on_rod(r: f64) -> SurfacePoint {
        SurfacePoint {
            point: Vec3::new(0.0, 0.0, r),
            normal: -Vec3::z(),
        }
    }

    #[test]
    fn a_tube_within_the_flatness_but_too_curved_is_refused_as_curved() {
        // The clip's ring: a 14 mm tube. Across the core (±4 mm) it falls 1.3 mm, within the
        // flatness, but its normal there turns 35°.
        let rod = mesh(&[rod_x(7.0, -50.0, 50.0, 96)]);
        let s = PadFitSettings::default();
        let along = turn_along(Vec3::x());
        match check_pad_fit(&rod, &PAD, &on_rod(7.0), along, &s) {
            Err(PadMisfit::Curved { at_mm, turn_deg }) => {
                assert!((at_mm[1].abs() - 4.0).abs() < 1e-9, "{at_mm:?}");
                assert!((turn_deg - 34.8).abs() < 2.0, "{turn_deg}");
            }
            other => panic!("{other:?}"),
        }
        // Without the turn bound the same pad passes: the flatness alone lets it on.
        let flat_only = PadFitSettings {
            max_turn_deg: 90.0,
            ..s
        };
        assert_eq!(
            check_pad_fit(&rod, &PAD, &on_rod(7.0), along, &flat_only),
            Ok(())
        );
    }

    #[test]
    fn a_tube_wide_enough_carries_the_pad() {
        // The flanged ring's 70 mm tube: the normal turns 7° across the core.
        let rod = mesh(&[rod_x(35.0, -50.0, 50.0, 192)]);
        let s = PadFitSettings::default();
        assert_eq!(
            check_pad_fit(&rod, &PAD, &on_rod(35.0), turn_along(Vec3::x()), &s),
            Ok(())
        );
    }

    #[test]
    fn misfits_are_counted_by_kind() {
        let mut counts = PadMisfitCounts::default();
        counts.add(&PadMisfit::Overhang { at_mm: [0.0, 0.0] });
        counts.add(&PadMisfit::Curved {
            at_mm: [0.0, 4.0],
            turn_deg: 35.0,
        });
        counts.add(&PadMisfit::Curved {
            at_mm: [0.0, -4.0],
            turn_deg: 35.0,
        });
        assert_eq!(counts.total(), 3);
        assert_eq!(
            counts.to_string(),
            "1 over an edge, 2 on a surface too curved for a flat pad"
        );
    }

    #[test]
    fn turn_bins_cover_the_half_turn() {
        for k in 0..3600 {
            let turn = f64::from(k) * std::f64::consts::PI / 3600.0;
            let (bin, middle) = turn_bin(turn);
            assert!(bin < 36);
            assert!(
                (middle - turn).abs() <= 2.5f64.to_radians() + 1e-12,
                "{turn} {middle}"
            );
        }
    }

    proptest! {
        /// On a face, the pad fits wherever its half-diagonal keeps it off every edge, and
        /// never where even its half-width reaches past one (whatever its turn).
        #[test]
        fn the_pad_fits_a_face_as_its_rectangle_does(
            x in -49.0f64..49.0,
            y in -34.0f64..34.0,
            turn in 0.0f64..std::f64::consts::PI,
        ) {
            let s = PadFitSettings { cells: [9, 5], ..PadFitSettings::default() };
            let fit = check_pad_fit(&block(), &PAD, &on_top(x, y), turn, &s);
            let margin = (50.0 - x.abs()).min(35.0 - y.abs());
            if margin > 10f64.hypot(6.0) {
                prop_assert_eq!(fit, Ok(()));
            }
            if margin < 6.0 - 6.0 / 5.0 - 1e-6 {
                // The outermost cells' middles across the width (5 cells over 12 mm) reach
                // past the edge, whatever the turn.
                prop_assert!(fit.is_err());
            }
        }

        /// On a rod along the pad's length, the pad fits exactly when the surface under the
        /// outer cells across the width (4 mm out) turns no more than the bound: asin(4 / r).
        #[test]
        fn on_a_rod_the_pad_fits_as_the_turn_under_its_core(r in 4.5f64..60.0) {
            let rod = mesh(&[rod_x(r, -50.0, 50.0, 360)]);
            let s = PadFitSettings { flatness_mm: 10.0, ..PadFitSettings::default() };
            let fit = check_pad_fit(&rod, &PAD, &on_rod(r), turn_along(Vec3::x()), &s);
            let turn = (4.0 / r).asin().to_degrees();
            // The facets (1° apart) move the hit's normal by up to half a facet.
            if turn < s.max_turn_deg - 1.0 {
                prop_assert_eq!(fit, Ok(()));
            }
            if turn > s.max_turn_deg + 1.0 {
                prop_assert!(matches!(fit, Err(PadMisfit::Curved { .. })), "{:?}", fit);
            }
        }

        /// The turn is measured about the normal and does not depend on X5's normal part.
        #[test]
        fn the_turn_ignores_the_normal_component(
            a in 0.0f64..std::f64::consts::PI,
            lift in -3.0f64..3.0,
            nx in -1.0f64..1.0, ny in -1.0f64..1.0, nz in 0.2f64..1.0,
        ) {
            let n = Vec3::new(nx, ny, nz).normalize();
            let t1 = reference_tangent(&n);
            let t2 = n.cross(&t1);
            let x5 = t1 * a.cos() + t2 * a.sin() + n * lift;
            let turn = pad_turn(&n, &x5).unwrap();
            prop_assert!((turn - a).abs() < 1e-9 || (turn - a).abs() > std::f64::consts::PI - 1e-9);
        }
    }
}
