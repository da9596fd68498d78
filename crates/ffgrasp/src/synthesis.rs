//! Synthesis of the initial grasp for a part with no `[initial]` table: from its surface, its
//! mass, centre of mass and μ alone.
//!
//! **What it searches.** Object poses: the 24 orientations that map the part's own axes onto
//! the hand's (every right-angle turn about the hand axes; one given orientation with
//! [`SynthesisSettings::orientation`]), and for each the positions p_m at which every finger
//! may reach a point of the part, on a lattice of twice [`SynthesisSettings::position_step_mm`]
//! and then of the step itself around the best coarse poses. At each pose every finger takes
//! the surface points (a farthest-point spread of the mesh's faces) that its pad can meet: the
//! point inside the finger's reach (eq. 29–30, decided exactly by the closed-form IK of
//! Theorem 2) with a normal the pad can face (Theorem 1 at θ̄) and the part's surface under the
//! whole pad ([`crate::pad_fit`]); fingers 0 and 1 with the base
//! joint q_s that brings the point to their middle posture's height along Z_h. Each candidate
//! scores the largest force the finger can push along the inward normal (Theorem 3) times how
//! well the normal points at the centre of mass; at the poses whose weakest finger scores best,
//! every combination of the fingers' best candidates is scored by the force LP (eq. 36, by
//! [`crate::active_set`]). The best few distinct contact sets start the alternating optimisation
//! (44)–(45), and the best plan wins; a plan whose d_min is not positive is no grasp.
//!
//! **What it does not search.** Orientations between the right-angle ones (the pose step
//! with `full_pose` turns a plan by ±`angle_range_deg` at most); collisions of links other than
//! the pads with the part (only the palm is kept clear: the whole part lies below
//! [`SynthesisSettings::palm_clearance_mm`]); grasps with fewer than four fingers.
//!
//! Deterministic: no sampling at random; every tie is broken by index.

use ffkin::{FingerJoints, Joint, Vec3};
use nalgebra::{Matrix3, Rotation3};

use crate::object::{InitialContact, InitialGrasp, ObjectPose, SurfacePoint};
use crate::pad_fit::PadMisfitCounts;
use crate::planner::{Evaluation, Plan, PlanError, Planner};

/// Settings of the synthesis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SynthesisSettings {
    /// Surface points spread over the part (farthest-point sampling of the faces).
    pub surface_points: usize,
    /// Lattice step of the object position p_m, mm.
    pub position_step_mm: f64,
    /// Best candidates per finger whose combinations the LP scores at one pose.
    pub per_finger: usize,
    /// Two candidates of one finger are kept apart by at least this much, mm.
    pub candidate_spacing_mm: f64,
    /// Poses whose candidate combinations the LP scores.
    pub scored_poses: usize,
    /// Distinct contact sets the alternating optimisation starts from.
    pub starts: usize,
    /// Radius of each contact's search area in eq. (45), mm.
    pub search_radius_mm: f64,
    /// The part lies wholly below this height in the hand frame (Y_h away from the palm), mm.
    pub palm_clearance_mm: f64,
    /// Search this orientation R_hm only (the part as a vision system sees it lie) instead of
    /// the 24 right-angle ones.
    pub orientation: Option<Rotation3<f64>>,
}

impl Default for SynthesisSettings {
    fn default() -> Self {
        Self {
            surface_points: 300,
            position_step_mm: 20.0,
            per_finger: 2,
            candidate_spacing_mm: 12.0,
            scored_poses: 60,
            starts: 5,
            search_radius_mm: 15.0,
            palm_clearance_mm: 110.0,
            orientation: None,
        }
    }
}

/// Why no grasp was found.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct NoGrasp(pub String);

/// What the synthesis did, for reports.
#[derive(Clone, Debug, PartialEq)]
pub struct SynthesisReport {
    /// Poses tried (orientations × positions).
    pub poses: usize,
    /// Poses at which all four fingers reached the surface.
    pub reachable_poses: usize,
    /// Candidates a finger reached but refused because its pad does not fit the part there
    /// ([`crate::pad_fit`]), by kind.
    pub pad_misfits: PadMisfitCounts,
    /// Contact sets refused because a finger's link meets the part on its approach
    /// ([`crate::approach`]).
    pub approach_collisions: usize,
    /// Contact sets scored by the LP.
    pub scored: usize,
    /// Of them, those that balance the load (V > −∞).
    pub feasible: usize,
    /// V of each start and of the plan from it, N, in the order tried.
    pub starts: Vec<(f64, f64)>,
}

/// One finger's candidate at a pose.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    /// Index into the spread surface points.
    point: usize,
    /// The base joint it was reached with (fingers 0 and 1), mm.
    q1: f64,
    /// f_max along the normal × the normal's alignment with the centre of mass, N.
    score: f64,
}

/// One of the right-angle orientations and what does not depend on the position.
struct Orientation {
    r: Rotation3<f64>,
    /// The spread surface points turned into the hand's axes (relative to the centre of mass).
    turned: Vec<SurfacePoint>,
    /// Per finger, the points whose normal its pad can meet (Theorem 1).
    admissible: [Vec<usize>; 4],
    /// The box of positions p_m at which every finger may reach one of its points, mm.
    lo: Vec3,
    hi: Vec3,
}

/// A pose and its fingers' best candidates.
struct PoseCandidates {
    /// Index into the orientations.
    orientation: usize,
    pose: ObjectPose,
    fingers: [Vec<Candidate>; 4],
    /// The weakest finger's best score, N.
    score: f64,
}

/// The 24 rotations that map the coordinate axes onto themselves (signed permutation
/// matrices of determinant +1), the identity first.
fn right_angle_rotations() -> Vec<Rotation3<f64>> {
    let perms = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];
    let mut out = Vec::with_capacity(24);
    for p in perms {
        for signs in 0..8u32 {
            let mut m = Matrix3::zeros();
            for (row, col) in p.iter().enumerate() {
                m[(row, *col)] = if signs & (1 << row) != 0 { -1.0 } else { 1.0 };
            }
            if m.determinant() > 0.0 {
                out.push(Rotation3::from_matrix_unchecked(m));
            }
        }
    }
    out
}

/// Up to `max` surface points spread over the part: the mesh's face centroids with their
/// inward face normals (the samples for a point cloud), by farthest-point sampling from the
/// first, so that the choice is deterministic.
fn spread_surface(object: &crate::ObjectModel, max: usize) -> Vec<SurfacePoint> {
    let points: Vec<SurfacePoint> = match &object.mesh {
        Some(mesh) => {
            let v = mesh.vertices();
            mesh.indices()
                .iter()
                .filter_map(|t| {
                    let [a, b, c] = t.map(|k| {
                        let p = v[k as usize];
                        Vec3::new(p.x, p.y, p.z)
                    });
                    let n = (b - a).cross(&(c - a));
                    (n.norm() > 1e-9).then(|| SurfacePoint {
                        point: (a + b + c) / 3.0,
                        normal: -n.normalize(),
                    })
                })
                .collect()
        }
        None => object.samples.clone(),
    };
    crate::planner::spread(&points, max)
}

/// The box each finger's pad reaches in the hand frame (FK over a lattice of its joint
/// ranges, q1 over its whole range), mm, grown by `margin`.
fn reach_boxes(planner: &Planner, margin: f64) -> [(Vec3, Vec3); 4] {
    const LEVELS: usize = 7;
    std::array::from_fn(|i| {
        let f = planner.hand().finger(i);
        let level = |j: Joint, k: usize| {
            let l = f.limits.get(j);
            l.lower + (l.upper - l.lower) * k as f64 / (LEVELS - 1) as f64
        };
        let (mut lo, mut hi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
        let q1_levels: &[usize] = if f.has_base_joint {
            &[0, LEVELS - 1]
        } else {
            &[0]
        };
        for &a in q1_levels {
            for b in 0..LEVELS {
                for c in 0..LEVELS {
                    for d in 0..LEVELS {
                        for e in 0..LEVELS {
                            let q = FingerJoints {
                                q1: if f.has_base_joint {
                                    level(Joint::Q1, a)
                                } else {
                                    0.0
                                },
                                q2: level(Joint::Q2, b),
                                q3: level(Joint::Q3, c),
                                q4: level(Joint::Q4, d),
                                q5: level(Joint::Q5, e),
                            };
                            let p = f.point_to_hand(&f.fk(&q).p);
                            lo = lo.inf(&p);
                            hi = hi.sup(&p);
                        }
                    }
                }
            }
        }
        (lo.add_scalar(-margin), hi.add_scalar(margin))
    })
}

/// Starts for the alternating optimisation, best first (at most `settings.starts`, distinct),
/// each with its V, and the report so far.
pub fn synthesise(
    planner: &mut Planner,
    settings: &SynthesisSettings,
) -> Result<(Vec<(InitialGrasp, Evaluation)>, SynthesisReport), NoGrasp> {
    let object = planner.object();
    let hand = planner.hand();
    let theta_bar = object.theta_bar;
    let points = spread_surface(object, settings.surface_points);
    let boxes = reach_boxes(planner, 1.0);
    // Fingers 0 and 1: z of the pad in the middle posture with the base joint at zero, mm.
    let q1_centre_z: [f64; 4] = std::array::from_fn(|i| {
        let f = hand.finger(i);
        let mut q = f.middle_joints();
        q.q1 = 0.0;
        f.point_to_hand(&f.fk(&q).p).z
    });
    let step = settings.position_step_mm;
    let mut report = SynthesisReport {
        poses: 0,
        reachable_poses: 0,
        pad_misfits: PadMisfitCounts::default(),
        approach_collisions: 0,
        scored: 0,
        feasible: 0,
        starts: Vec::new(),
    };
    let mut turns: Vec<Orientation> = Vec::new();
    let rotations = match settings.orientation {
        Some(r) => vec![r],
        None => right_angle_rotations(),
    };
    for r in rotations {
        let turned: Vec<SurfacePoint> = points
            .iter()
            .map(|s| SurfacePoint {
                point: r * s.point,
                normal: r * s.normal,
            })
            .collect();
        let top = turned
            .iter()
            .map(|s| s.point.y)
            .fold(f64::INFINITY, f64::min);
        // Theorem 1 does not depend on where the part is: the normals each pad can meet.
        let admissible: [Vec<usize>; 4] = std::array::from_fn(|i| {
            let f = hand.finger(i);
            (0..turned.len())
                .filter(|&k| {
                    !f.q2_intervals(&f.vector_to_base(&turned[k].normal), theta_bar)
                        .is_empty()
                })
                .collect()
        });
        if admissible.iter().any(Vec::is_empty) {
            continue;
        }
        // Where p_m can put a point of finger i's inside its reach, for every finger (the
        // part below the palm).
        let mut lo = Vec3::repeat(f64::NEG_INFINITY);
        let mut hi = Vec3::repeat(f64::INFINITY);
        for (i, adm) in admissible.iter().enumerate() {
            let (a_lo, a_hi) = adm.iter().fold(
                (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY)),
                |(l, h), &k| (l.inf(&turned[k].point), h.sup(&turned[k].point)),
            );
            lo = lo.sup(&(boxes[i].0 - a_hi));
            hi = hi.inf(&(boxes[i].1 - a_lo));
        }
        lo.y = lo.y.max(settings.palm_clearance_mm - top);
        turns.push(Orientation {
            r,
            turned,
            admissible,
            lo,
            hi,
        });
    }
    let at = |report: &mut SynthesisReport, o: usize, p_m: Vec3| -> Option<PoseCandidates> {
        let t = &turns[o];
        if (0..3).any(|k| p_m[k] < t.lo[k] || p_m[k] > t.hi[k]) {
            return None;
        }
        report.poses += 1;
        // The fingers in turn, the pose given up at the first that reaches nothing.
        let mut fingers: [Vec<Candidate>; 4] = Default::default();
        for i in 0..4 {
            let misfits;
            (fingers[i], misfits) = finger_candidates(
                planner,
                i,
                &p_m,
                t,
                &points,
                &boxes[i],
                &q1_centre_z,
                settings,
            );
            report.pad_misfits.merge(&misfits);
            if fingers[i].is_empty() {
                return None;
            }
        }
        report.reachable_poses += 1;
        let score = fingers
            .iter()
            .map(|c| c[0].score)
            .fold(f64::INFINITY, f64::min);
        Some(PoseCandidates {
            orientation: o,
            pose: ObjectPose {
                p_m,
                r_hm: t.r,
                q_s_mm: [0.0; 2],
            },
            fingers,
            score,
        })
    };
    // A coarse lattice (twice the step) over each orientation's box, then the step's
    // lattice around the best coarse poses.
    let mut kept: Vec<PoseCandidates> = Vec::new();
    for (o, t) in turns.iter().enumerate() {
        let [xs, ys, zs] = [0, 1, 2].map(|k| lattice(t.lo[k], t.hi[k], 2.0 * step));
        for &y in &ys {
            for &x in &xs {
                for &z in &zs {
                    if let Some(pc) = at(&mut report, o, Vec3::new(x, y, z)) {
                        kept.push(pc);
                        if kept.len() > 4 * settings.scored_poses {
                            prune(&mut kept, settings.scored_poses);
                        }
                    }
                }
            }
        }
    }
    prune(&mut kept, settings.scored_poses);
    let coarse: Vec<(usize, Vec3)> = kept
        .iter()
        .map(|pc| (pc.orientation, pc.pose.p_m))
        .collect();
    for (o, centre) in coarse {
        for dx in [-1.0, 0.0, 1.0] {
            for dy in [-1.0, 0.0, 1.0] {
                for dz in [-1.0, 0.0, 1.0] {
                    if dx == 0.0 && dy == 0.0 && dz == 0.0 {
                        continue;
                    }
                    let p_m = centre + Vec3::new(dx, dy, dz) * step;
                    if let Some(pc) = at(&mut report, o, p_m) {
                        kept.push(pc);
                    }
                }
            }
        }
    }
    prune(&mut kept, settings.scored_poses);
    if kept.is_empty() {
        return Err(NoGrasp(format!(
            "at none of {} poses (24 right-angle orientations × positions within the fingers' \
             reach, the part below the palm) can all four pads meet the surface with their \
             normal within θ̄ = {:.0}° of it{}",
            report.poses,
            theta_bar.to_degrees(),
            misfit_note(&report, planner)
        )));
    }
    // The LP on every combination of each kept pose's candidates.
    let mut scored: Vec<(Evaluation, InitialGrasp)> = Vec::new();
    for pc in &kept {
        let counts = pc.fingers.each_ref().map(Vec::len);
        let total: usize = counts.iter().product();
        for combo in 0..total {
            let mut rest = combo;
            let pick: [Candidate; 4] = std::array::from_fn(|i| {
                let c = pc.fingers[i][rest % counts[i]];
                rest /= counts[i];
                c
            });
            let mut pose = pc.pose;
            pose.q_s_mm = [pick[0].q1, pick[1].q1];
            let start = InitialGrasp {
                pose,
                contacts: std::array::from_fn(|i| {
                    let s = points[pick[i].point];
                    InitialContact {
                        finger: i,
                        point: s.point,
                        normal: s.normal,
                        search_radius_mm: settings.search_radius_mm,
                    }
                }),
            };
            let e = planner.score(&Planner::config_of(&start));
            report.scored += 1;
            if matches!(e.unfit, Some(crate::planner::Unfit::Collides { .. })) {
                report.approach_collisions += 1;
            }
            if e.v.is_finite() {
                report.feasible += 1;
                scored.push((e, start));
            }
        }
    }
    if scored.is_empty() {
        return Err(NoGrasp(format!(
            "the four pads reach the surface together at {} poses, but none of the {} contact \
             sets scored there balances {:.3} kg with μ = {} within the joints' torque limits{}",
            report.reachable_poses,
            report.scored,
            object.mass_kg,
            object.mu,
            misfit_note(&report, planner)
        )));
    }
    scored.sort_by(|a, b| b.0.v.total_cmp(&a.0.v).then(a.0.id.cmp(&b.0.id)));
    let mut starts: Vec<(InitialGrasp, Evaluation)> = Vec::new();
    for (e, start) in scored {
        let distinct = starts.iter().all(|(s, _)| {
            s.pose.r_hm != start.pose.r_hm || (s.pose.p_m - start.pose.p_m).norm() > 2.0 * step
        });
        if distinct {
            starts.push((start, e));
            if starts.len() == settings.starts.max(1) {
                break;
            }
        }
    }
    Ok((starts, report))
}

/// What the pad-fit and approach checks refused, for a reason that names it (empty when they
/// refused nothing).
fn misfit_note(report: &SynthesisReport, planner: &Planner) -> String {
    let mut note = String::new();
    let misfits = &report.pad_misfits;
    if let (Some(pad), true) = (planner.hand().finger(0).pad, misfits.total() > 0) {
        let [hx, hy] = pad.half_size_mm;
        note += &format!(
            "; {} points a pad reached were refused because the {:.0} × {:.0} mm pad does not \
             fit the part there ({misfits})",
            misfits.total(),
            2.0 * hx,
            2.0 * hy
        );
    }
    if report.approach_collisions > 0 {
        note += &format!(
            "; {} contact sets were refused because a finger's link meets the part on the way \
             to its contact (no collision-free approach)",
            report.approach_collisions
        );
    }
    note
}

/// Points `step` apart over [lo, hi], centred (none when the interval is empty).
fn lattice(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    if hi.is_nan() || lo.is_nan() || hi < lo {
        return Vec::new();
    }
    let n = ((hi - lo) / step).floor() as i32;
    let first = 0.5 * (lo + hi) - 0.5 * f64::from(n) * step;
    (0..=n).map(|j| first + f64::from(j) * step).collect()
}

/// Keeps the `n` best poses (by score, then by the order found).
fn prune(kept: &mut Vec<PoseCandidates>, n: usize) {
    // A stable sort keeps the order found among equal scores.
    kept.sort_by(|a, b| b.score.total_cmp(&a.score));
    kept.truncate(n);
}

/// Finger `i`'s best candidates at `p_m` in the orientation `turn` (at most `per_finger`,
/// kept apart), best first, among the spread `points` (object frame) where its pad fits; and
/// how many it reached but refused because its pad does not fit.
#[allow(clippy::too_many_arguments)]
fn finger_candidates(
    planner: &Planner,
    i: usize,
    p_m: &Vec3,
    turn: &Orientation,
    points: &[SurfacePoint],
    reach: &(Vec3, Vec3),
    q1_centre_z: &[f64; 4],
    settings: &SynthesisSettings,
) -> (Vec<Candidate>, PadMisfitCounts) {
    let (turned, admissible) = (&turn.turned, &turn.admissible[i]);
    let mut misfits = PadMisfitCounts::default();
    let f = planner.hand().finger(i);
    let theta_bar = planner.object().theta_bar;
    let middle = f.middle_joints();
    let mut found: Vec<Candidate> = Vec::new();
    for &k in admissible {
        let s = &turned[k];
        let p = p_m + s.point;
        if (0..3).any(|a| p[a] < reach.0[a] || p[a] > reach.1[a]) {
            continue;
        }
        let to_com = p_m - p;
        let align = s.normal.dot(&to_com) / to_com.norm().max(1e-9);
        if align <= 0.0 {
            continue;
        }
        let (p_base, n_base) = (f.point_to_base(&p), f.vector_to_base(&s.normal));
        // The base joint that puts the contact where the finger's middle posture reaches.
        let q1 = if f.has_base_joint {
            let l = f.limits.get(Joint::Q1);
            (p.z - q1_centre_z[i]).clamp(l.lower, l.upper)
        } else {
            0.0
        };
        let best = f
            .ik_nearest(q1, &p_base, &n_base, theta_bar, &middle)
            .ok()
            .filter(|q| match planner.pad_fit(i, &turn.r, &points[k], q) {
                Ok(()) => true,
                Err(misfit) => {
                    misfits.add(&misfit);
                    false
                }
            })
            .map(|q| Candidate {
                point: k,
                q1,
                score: f.max_force(&q, &n_base).f_max_n.min(1e6) * align,
            });
        if let Some(c) = best {
            found.push(c);
        }
    }
    found.sort_by(|a, b| b.score.total_cmp(&a.score).then(a.point.cmp(&b.point)));
    let mut out: Vec<Candidate> = Vec::new();
    for c in found {
        let far = out.iter().all(|o| {
            (turned[o.point].point - turned[c.point].point).norm() >= settings.candidate_spacing_mm
        });
        if far {
            out.push(c);
            if out.len() == settings.per_finger.max(1) {
                break;
            }
        }
    }
    (out, misfits)
}

/// [`Planner::plan`] for a part without `[initial]`: the alternating optimisation from each
/// synthesised start, the best plan kept (the first among equals).
pub(crate) fn plan_synthesised(planner: &mut Planner) -> Result<Plan, PlanError> {
    let settings = planner.settings().synthesis;
    let (starts, mut report) = synthesise(planner, &settings).map_err(PlanError::NoGrasp)?;
    let mut best: Option<Plan> = None;
    for (start, e) in &starts {
        let plan = planner.plan_from(start)?;
        report.starts.push((e.v, plan.optimal.v));
        if best.as_ref().is_none_or(|b| plan.optimal.v > b.optimal.v) {
            best = Some(plan);
        }
    }
    // Each plan carries its own optimum's LP.
    let mut plan = best.expect("synthesise returns at least one start"); // d_min < 0: the best forces leave a friction or torque constraint (eq. 36) — no grasp.
    if plan.optimal.v <= 0.0 {
        let object = planner.object();
        return Err(PlanError::NoGrasp(NoGrasp(format!(
            "the best of {} contact sets reaches {} = {:.2} N after the alternating \
             optimisation: the fingers cannot hold {:.3} kg with μ = {} within their friction \
             cones and torque limits{}",
            report.feasible,
            if plan.optimal.robust_margin.is_some() {
                "a robust margin"
            } else {
                "d_min"
            },
            plan.optimal.v,
            object.mass_kg,
            object.mu,
            if plan.optimal.robust_margin.is_some() {
                " with the margin the force estimate needs"
            } else {
                ""
            }
        ))));
    }
    plan.evaluations = planner.evaluations();
    plan.synthesis = Some(report);
    Ok(plan)
}
