//! The alternating optimisation of §3.4 (eq. 44–45): object position and base joints with the
//! contacts fixed, then the contacts within their search areas with the configuration fixed,
//! in turns until V = d_min stops improving.
//!
//! **Search method.** The V landscape over (p_m,xz, q_s) is flat, thin, piecewise smooth with
//! jumps where an IK branch appears or vanishes, and its best points lie on the boundary of the
//! reachable set (PAPER-NOTES 21): gradients stall there, and a coarse grid misses the thin
//! bands. Each half-step is therefore solved to its sub-problem's optimum (tests/optimality.rs
//! checks both against an exhaustive search):
//!
//! * Eq. (44) scans its feasible set: p_m,xz on a 3 mm lattice within ±12 mm of the current
//!   configuration (a step moves the part at most that far; the rounds go on from there), kept where fingers 2 and 3 reach their contacts (IK alone), and at each
//!   the base joints q01, q11 in the middle of their longest run of reachable 2.5 mm levels
//!   (each finger's reach depends on its own base joint only). The LP scores each such point;
//!   a compass search then runs from the best — poll ± a step along every coordinate, move to
//!   the best improving neighbour, halve the step when none improves, down to 0.01 mm.
//! * Eq. (45) is a steepest ascent: every single move (a contact to one of up to 48 spread
//!   candidates of its search area, or to any sample within 6 mm of where it is) is scored and
//!   the best taken; when none improves, every set of two to four contacts moving together
//!   among each one's 3 best single moves (the LP couples them: on the symmetric cylinder only
//!   the four together gain); until neither improves.
//!
//! The searches compare V by the active-set LP ([`crate::active_set`]); the optimum is solved
//! again by Clarabel. A step is taken only when it raises V, so V never falls; the alternation
//! stops at the first half-step that does not improve; everything is deterministic.
//!
//! Every evaluation of V runs the closed-form IK (Theorem 2 with Theorem 1; the candidate
//! nearest the middle of the joint ranges) for each finger, the Jacobians, the polyhedra and
//! the LP. An unreachable or infeasible configuration has V = −∞.

use std::cell::RefCell;
use std::collections::HashMap;

use ffkin::{FingerJoints, HandModel, IkError, Joint, Vec3, joints_2_to_5};
use nalgebra::Rotation3;

use crate::approach::{ApproachHit, ApproachSettings, FingerShapes, check_approach};
use crate::disturbance::Disturbance;
use crate::grasp::{Contact, GraspProblem, GraspSolver, GraspStatus};
use crate::object::{InitialGrasp, ObjectModel, ObjectPose, SurfacePoint};
use crate::pad_fit::{PadFitSettings, PadMisfit, check_pad_fit, pad_turn, turn_bin};
use crate::polyhedron::{ConstraintPolyhedron, EdgeLimit};
use crate::settings::GraspSettings;
use crate::synthesis::SynthesisSettings;
use crate::uncertainty::{EstimatorModel, ForceUncertainty};

/// Which starts the planner runs the alternating optimisation from ([`Planner::plan`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum StartChoice {
    /// The object's hand-written `[initial]` grasp (the paper's method); a part without one
    /// is synthesised.
    #[default]
    Initial,
    /// The synthesis's starts from the part's surface, also where `[initial]` exists.
    Synthesised,
    /// Both, the plan with the higher V kept (a start that fails leaves the other).
    Best,
}

impl StartChoice {
    /// The name `--start` and `[planner] start` use.
    pub fn name(self) -> &'static str {
        match self {
            StartChoice::Initial => "initial",
            StartChoice::Synthesised => "synthesised",
            StartChoice::Best => "best",
        }
    }

    /// The choice of a name ([`StartChoice::name`]).
    pub fn from_name(name: &str) -> Option<Self> {
        [
            StartChoice::Initial,
            StartChoice::Synthesised,
            StartChoice::Best,
        ]
        .into_iter()
        .find(|c| c.name() == name)
    }
}

/// Settings of the planner.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlannerSettings {
    /// Eq. (44) keeps p_m,xz within this distance of where the step starts (each
    /// coordinate), mm: its feasible region.
    pub pose_half_width_mm: f64,
    /// Lattice step of p_m,xz in the scan of eq. (44)'s feasible set, mm.
    pub scan_step_mm: f64,
    /// Step of the base joints' levels in that scan, mm.
    pub q_s_scan_step_mm: f64,
    /// Pattern-search starts taken from the best grid points (besides the current point).
    pub starts: usize,
    /// First pattern step of the positions (p_m, q_s), mm.
    pub first_step_mm: f64,
    /// The pattern search stops below this step, mm.
    pub min_step_mm: f64,
    /// Most candidates per contact in eq. (45), spread over its search area.
    pub max_candidates: usize,
    /// Eq. (45) then tries every sample of the search area within this distance of the best
    /// candidate, mm.
    pub contact_refine_radius_mm: f64,
    /// Most moves of eq. (45)'s steepest ascent (single moves, or joint moves of two to four
    /// contacts when no single move improves).
    pub contact_moves: usize,
    /// Best single moves per contact that eq. (45) combines when no single move improves.
    pub pair_candidates: usize,
    /// Most rounds of (44) then (45).
    pub max_rounds: usize,
    /// Also search p_m,y and the orientation (beyond the paper, `--full-pose`).
    pub full_pose: bool,
    /// How a part without `[initial]` gets its starts.
    pub synthesis: SynthesisSettings,
    /// Every pad must have the part's surface under its whole face ([`crate::pad_fit`]);
    /// `None` (the default until the squeeze converges on every plan it gives, BENCHMARKS.md):
    /// the paper's point contacts, any sample the pad can face.
    pub pad_fit: Option<PadFitSettings>,
    /// The controller's estimate and its uncertainty ([`crate::uncertainty`]): V is then the
    /// robust margin, which the searches maximise; `None`: V = d_min, the paper's.
    pub estimator: Option<EstimatorModel>,
    /// Every finger's approach from its stand-off to its contact must be free of the part
    /// ([`crate::approach`]); `None`, the paper's: contacts only.
    pub approach: Option<ApproachSettings>,
    /// Which starts to plan from.
    pub start: StartChoice,
}

impl Default for PlannerSettings {
    fn default() -> Self {
        Self {
            pose_half_width_mm: 12.0,
            scan_step_mm: 3.0,
            q_s_scan_step_mm: 2.5,
            starts: 1,
            first_step_mm: 4.0,
            min_step_mm: 0.01,
            max_candidates: 48,
            contact_refine_radius_mm: 6.0,
            contact_moves: 16,
            pair_candidates: 3,
            max_rounds: 8,
            full_pose: false,
            synthesis: SynthesisSettings::default(),
            pad_fit: None,
            estimator: None,
            approach: None,
            start: StartChoice::Initial,
        }
    }
}

/// A configuration: the object pose, base joints and the four contacts (object frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraspConfig {
    /// Pose and q_s.
    pub pose: ObjectPose,
    /// Contact of finger i, object frame.
    pub contacts: [SurfacePoint; 4],
}

/// Why a configuration has V = −∞.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Unfit {
    /// A finger cannot reach its contact.
    Unreachable {
        /// The finger.
        finger: usize,
        /// Why (Theorem 2).
        error: IkError,
    },
    /// A pad does not have the part's surface under its face ([`crate::pad_fit`]).
    PadMisfit {
        /// The finger.
        finger: usize,
        /// Where and how.
        misfit: PadMisfit,
    },
    /// The estimate of eq. (47) cannot read the finger's force at its contact posture (J·Jᵀ
    /// singular), so no margin can be kept there.
    Unestimable {
        /// The finger.
        finger: usize,
    },
    /// A finger's link meets the part on the approach to its contact ([`crate::approach`]).
    Collides {
        /// The finger.
        finger: usize,
        /// Which link, where.
        hit: ApproachHit,
    },
    /// No force set balances the load.
    Infeasible,
    /// The LP failed.
    SolverFailed,
}

/// V and everything behind it for one configuration.
#[derive(Clone, Copy, Debug)]
pub struct Evaluation {
    /// Its number in the planner's sequence of evaluations (from 1).
    pub id: usize,
    /// The configuration.
    pub config: GraspConfig,
    /// V, N (−∞ when unfit): the robust margin with the settings' estimator model, else
    /// d_min.
    pub v: f64,
    /// d_min of eq. (36): the least normalised distance of `forces` from the paper's
    /// polyhedra, N (−∞ when unfit; V when there is no estimator model).
    pub d_min: f64,
    /// The robust margin ([`crate::uncertainty`]) when the settings have an estimator model
    /// and the configuration is fit: V.
    pub robust_margin: Option<f64>,
    /// Why V = −∞.
    pub unfit: Option<Unfit>,
    /// Joints of every finger (valid when reachable).
    pub q: [FingerJoints; 4],
    /// Contacts in the hand frame, mm.
    pub contacts_hand: [Vec3; 4],
    /// Inward normals in the hand frame.
    pub normals_hand: [Vec3; 4],
    /// Optimal forces, N, hand frame.
    pub forces: [Vec3; 4],
    /// ξ, ξ_eq, σ (when feasible).
    pub disturbance: Option<Disturbance>,
}

/// What the LP was built from at the plan's optimum, kept so that nothing downstream runs the
/// IK or the LP again: the contacts with their joint-limited force bounds (the daemon re-solves
/// the forces on them when gravity turns) and each contact's constraint polyhedron (the
/// controller's live margin).
#[derive(Clone, Copy, Debug)]
pub struct OptimumLp {
    /// The LP's contacts, hand frame.
    pub contacts: [Contact; 4],
    /// Each contact's polyhedron of eq. (28), hand frame.
    pub polyhedra: [ConstraintPolyhedron; 4],
}

/// Which half-step produced a value of V.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HalfStep {
    /// Eq. (44): object position and base joints.
    Pose,
    /// Eq. (45): contact points.
    Contacts,
}

/// A finished plan.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The start it was planned from (the object's `[initial]` or a synthesised one).
    pub start: InitialGrasp,
    /// How the start was found, for a part without `[initial]`.
    pub synthesis: Option<crate::synthesis::SynthesisReport>,
    /// The object's initial grasp.
    pub initial: Evaluation,
    /// The optimum found.
    pub optimal: Evaluation,
    /// Rounds of (44) + (45) run.
    pub iterations: usize,
    /// V after every half-step, in order.
    pub history: Vec<(HalfStep, f64)>,
    /// Evaluations of V (LP solves or IK failures).
    pub evaluations: usize,
    /// The LP of `optimal` (its joint solution is `optimal.q`).
    pub optimum_lp: OptimumLp,
    /// With [`StartChoice::Best`]: each start tried and the V its plan reached, or why it
    /// failed (the kept plan is the one with the higher V).
    pub compared: Vec<(StartChoice, Result<f64, PlanError>)>,
}

/// Why planning cannot start.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// The initial grasp is unreachable.
    #[error("the initial grasp is unreachable: finger {finger}: {error}")]
    Unreachable {
        /// The finger.
        finger: usize,
        /// Why.
        error: IkError,
    },
    /// A pad of the initial grasp does not fit the part.
    #[error("the initial grasp's pad of finger {finger} does not fit the part: {misfit}")]
    PadMisfit {
        /// The finger.
        finger: usize,
        /// Where and how.
        misfit: PadMisfit,
    },
    /// The estimate cannot read a finger's force at the initial grasp.
    #[error(
        "the initial grasp puts finger {finger} where the joint torques cannot tell its force (eq. 47 singular)"
    )]
    Unestimable {
        /// The finger.
        finger: usize,
    },
    /// A finger's approach to its contact of the initial grasp meets the part.
    #[error(
        "no collision-free approach: finger {finger}'s way to its contact of the initial grasp: {hit}"
    )]
    Collides {
        /// The finger.
        finger: usize,
        /// Which link, where.
        hit: ApproachHit,
    },
    /// The initial grasp cannot balance the load.
    #[error("the initial grasp cannot balance the load (the equilibrium is inconsistent)")]
    Infeasible,
    /// The LP failed at the initial grasp.
    #[error("the grasp LP failed at the initial grasp")]
    SolverFailed,
    /// A part without `[initial]`: no contact set on its surface that the four fingers reach
    /// together balances the load.
    #[error("no grasp found on the part's surface: {0}")]
    NoGrasp(crate::synthesis::NoGrasp),
}

impl From<Unfit> for PlanError {
    fn from(unfit: Unfit) -> Self {
        match unfit {
            Unfit::Unreachable { finger, error } => Self::Unreachable { finger, error },
            Unfit::PadMisfit { finger, misfit } => Self::PadMisfit { finger, misfit },
            Unfit::Unestimable { finger } => Self::Unestimable { finger },
            Unfit::Collides { finger, hit } => Self::Collides { finger, hit },
            Unfit::Infeasible => Self::Infeasible,
            Unfit::SolverFailed => Self::SolverFailed,
        }
    }
}

/// The LP's contacts for a configuration: each contact in the hand frame by eq. (23)
/// (p_c = p_m + R_m·ᵐp_c), the IK of its finger (Theorem 2 with Theorem 1, q1 = q_s for fingers
/// 0 and 1, the candidate nearest the middle of the joint ranges), and the force limit from
/// that finger's Jacobian and joint limits (Theorem 3). The finger that cannot reach its
/// contact, and why, otherwise.
pub fn grasp_contacts(
    hand: &HandModel,
    object: &ObjectModel,
    config: &GraspConfig,
) -> Result<([Contact; 4], [FingerJoints; 4]), (usize, IkError)> {
    let pose = &config.pose;
    let mut q = [FingerJoints::default(); 4];
    let mut contacts = [Contact {
        point: Vec3::zeros(),
        normal: Vec3::z(),
        tangent: None,
        mu: object.mu,
        limit: EdgeLimit::Cap(1.0),
        uncertainty: ForceUncertainty::NONE,
    }; 4];
    for (i, contact) in contacts.iter_mut().enumerate() {
        let f = hand.finger(i);
        let p = pose.p_m + pose.r_hm * config.contacts[i].point;
        let n = pose.r_hm * config.contacts[i].normal;
        let q1 = if i < 2 { pose.q_s_mm[i] } else { 0.0 };
        let qi = f
            .ik_nearest(
                q1,
                &f.point_to_base(&p),
                &f.vector_to_base(&n),
                object.theta_bar,
                &f.middle_joints(),
            )
            .map_err(|e| (i, e))?;
        q[i] = qi;
        *contact = Contact {
            point: p,
            normal: n,
            tangent: None,
            mu: object.mu,
            limit: EdgeLimit::Joints {
                jacobian: f.base_rotation() * joints_2_to_5(&f.jacobian(&qi)),
                tau_max: f.tau_max(),
            },
            uncertainty: ForceUncertainty::NONE,
        };
    }
    Ok((contacts, q))
}

/// The pose search's coordinates (eq. 44) as a vector a compass search steps along: which
/// index is which, mm for positions and base joints, rad for the rotation vector (relative
/// to the initial orientation, the angles of `full_pose`).
mod coord {
    pub const P_X_MM: usize = 0;
    pub const P_Z_MM: usize = 1;
    /// q_s: q01 and q11, the prismatic base joints of fingers 0 and 1.
    pub const Q_S_MM: [usize; 2] = [2, 3];
    pub const P_Y_MM: usize = 4;
    pub const ROTATION_RAD: std::ops::Range<usize> = 5..8;
    /// p_x, p_z and q_s; the full pose adds p_y and the rotation.
    pub const PLANAR: usize = 4;
    pub const FULL: usize = 8;
}

/// A point of the pose search, indexed by [`coord`].
type PoseCoordinates = [f64; coord::FULL];

/// A pad-fit check's memo key: the contact point's bits (object frame), the pad's turn bin,
/// the finger.
type PadFitKey = ([u64; 3], u16, u8);

/// The planner for one object and hand.
pub struct Planner<'a> {
    hand: &'a HandModel,
    object: &'a ObjectModel,
    settings: PlannerSettings,
    solver: GraspSolver,
    evaluations: usize,
    /// Range of the base joints q01, q11 from the hand's limits, mm.
    q_s_range_mm: [(f64, f64); 2],
    /// The LP of the best feasible evaluation so far, by its id.
    best_lp: Option<(usize, f64, OptimumLp)>,
    /// The run's start ([`Planner::begin`]): the centres of the contact search areas and the
    /// reference of `full_pose`'s bounds.
    start: Option<InitialGrasp>,
    /// The pad-fit checks made, by the contact point's bits, the pad's turn bin and the finger
    /// ([`crate::pad_fit`]).
    pad_fits: RefCell<HashMap<PadFitKey, Result<(), PadMisfit>>>,
    /// The links' collision shapes, when the approach is checked and the part has a mesh.
    finger_shapes: Option<FingerShapes>,
    /// The approach checks made, by what a finger's approach depends on ([`ApproachKey`]).
    approaches: RefCell<HashMap<ApproachKey, Result<(), ApproachHit>>>,
}

/// An approach check's memo key: the finger, and the bits of its contact (object frame), the
/// part's pose and its base joint.
type ApproachKey = (u8, [u64; 3], [u64; 12], u64);

impl<'a> Planner<'a> {
    /// A planner; the LP settings follow the object (K).
    pub fn new(hand: &'a HandModel, object: &'a ObjectModel, settings: PlannerSettings) -> Self {
        let grasp = GraspSettings::builder()
            .edges(object.edges)
            .build()
            .expect("the object's K was validated on load");
        Self {
            hand,
            object,
            settings,
            solver: GraspSolver::new(grasp),
            evaluations: 0,
            q_s_range_mm: [0, 1].map(|i| {
                let l = hand.finger(i).limits.get(Joint::Q1);
                (l.lower, l.upper)
            }),
            best_lp: None,
            start: None,
            pad_fits: RefCell::new(HashMap::new()),
            finger_shapes: settings
                .approach
                .and(object.mesh.as_ref())
                .map(|_| FingerShapes::new(hand)),
            approaches: RefCell::new(HashMap::new()),
        }
    }

    /// The configuration of a start.
    pub fn config_of(start: &InitialGrasp) -> GraspConfig {
        GraspConfig {
            pose: start.pose,
            contacts: start.contacts.map(|c| SurfacePoint {
                point: c.point,
                normal: c.normal,
            }),
        }
    }

    /// The hand this planner plans for.
    pub fn hand(&self) -> &'a HandModel {
        self.hand
    }

    /// The object this planner plans for.
    pub fn object(&self) -> &'a ObjectModel {
        self.object
    }

    /// Its settings.
    pub fn settings(&self) -> &PlannerSettings {
        &self.settings
    }

    /// Evaluations of V so far.
    pub fn evaluations(&self) -> usize {
        self.evaluations
    }

    /// V of one configuration (eq. 36 after IK, Jacobians, polyhedra and the LP), with the
    /// LP solved by Clarabel and ξ: what the searches of (44)–(45) compare and a plan reports.
    pub fn evaluate(&mut self, config: &GraspConfig) -> Evaluation {
        self.evaluate_with(config, true)
    }

    /// V of one configuration by the active-set LP ([`crate::active_set`], Clarabel where it
    /// cannot decide), without ξ: the synthesis scores its many contact sets with it.
    pub fn score(&mut self, config: &GraspConfig) -> Evaluation {
        self.evaluate_with(config, false)
    }

    fn evaluate_with(&mut self, config: &GraspConfig, exact: bool) -> Evaluation {
        self.evaluations += 1;
        let pose = &config.pose;
        let mut eval = Evaluation {
            id: self.evaluations,
            config: *config,
            v: f64::NEG_INFINITY,
            d_min: f64::NEG_INFINITY,
            robust_margin: None,
            unfit: None,
            q: [FingerJoints::default(); 4],
            contacts_hand: [Vec3::zeros(); 4],
            normals_hand: [Vec3::zeros(); 4],
            forces: [Vec3::zeros(); 4],
            disturbance: None,
        };
        let mut contacts = match grasp_contacts(self.hand, self.object, config) {
            Ok((contacts, q)) => {
                eval.q = q;
                for (i, c) in contacts.iter().enumerate() {
                    eval.contacts_hand[i] = c.point;
                    eval.normals_hand[i] = c.normal;
                }
                contacts
            }
            Err((finger, error)) => {
                eval.unfit = Some(Unfit::Unreachable { finger, error });
                return eval;
            }
        };
        if let Some((finger, misfit)) = self.pad_misfit(config, &eval.q) {
            eval.unfit = Some(Unfit::PadMisfit { finger, misfit });
            return eval;
        }
        if let Some((finger, hit)) = (0..4).find_map(|i| {
            self.approach(
                i,
                config,
                &eval.q[i],
                &eval.contacts_hand[i],
                &eval.normals_hand[i],
            )
            .err()
            .map(|hit| (i, hit))
        }) {
            eval.unfit = Some(Unfit::Collides { finger, hit });
            return eval;
        }
        if let Some(model) = &self.settings.estimator {
            for (i, c) in contacts.iter_mut().enumerate() {
                match model.uncertainty(self.hand.finger(i), &eval.q[i], &c.normal) {
                    Some(u) => c.uncertainty = u,
                    None => {
                        eval.unfit = Some(Unfit::Unestimable { finger: i });
                        return eval;
                    }
                }
            }
        }
        let problem = GraspProblem {
            mass_kg: self.object.mass_kg,
            gravity_mps2: self.object.gravity_hand_mps2,
            com: pose.p_m,
            contacts: &contacts,
        };
        if !exact {
            match self.solver.solve_value(&problem) {
                Ok(Some(opt)) => {
                    eval.v = opt.d_min;
                    eval.d_min = opt.d_min;
                    if self.settings.estimator.is_some() {
                        eval.d_min = self.solver.least_distance(&opt.forces);
                        eval.robust_margin = Some(opt.d_min);
                    }
                    eval.forces.copy_from_slice(&opt.forces);
                    return eval;
                }
                Ok(None) => {}
                Err(_) => {
                    eval.unfit = Some(Unfit::SolverFailed);
                    return eval;
                }
            }
        }
        match self.solver.solve(&problem) {
            Ok(sol) if sol.status != GraspStatus::Infeasible => {
                eval.v = sol.robust_margin;
                eval.d_min = sol.d_min;
                if self.settings.estimator.is_some() {
                    eval.robust_margin = Some(sol.robust_margin);
                }
                eval.forces.copy_from_slice(sol.forces());
                eval.disturbance = sol.disturbance;
                if self.best_lp.is_none_or(|(_, v, _)| eval.v > v) {
                    let mut polyhedra = [self.solver.polyhedra()[0]; 4];
                    polyhedra.copy_from_slice(self.solver.polyhedra());
                    self.best_lp = Some((
                        eval.id,
                        eval.v,
                        OptimumLp {
                            contacts,
                            polyhedra,
                        },
                    ));
                }
            }
            Ok(_) => eval.unfit = Some(Unfit::Infeasible),
            Err(_) => eval.unfit = Some(Unfit::SolverFailed),
        }
        eval
    }

    /// The first finger whose pad does not fit the part at its contact, with the joints `q`
    /// that reach the contacts ([`crate::pad_fit`]).
    fn pad_misfit(
        &self,
        config: &GraspConfig,
        q: &[FingerJoints; 4],
    ) -> Option<(usize, PadMisfit)> {
        (0..4).find_map(|i| {
            self.pad_fit(i, &config.pose.r_hm, &config.contacts[i], &q[i])
                .err()
                .map(|m| (i, m))
        })
    }

    /// Whether finger `i`'s pad, at the joints `q` that reach `contact` (object frame) with the
    /// part turned by `r_hm`, has the part's surface under its face ([`crate::pad_fit`]):
    /// memoised per contact point and turn bin. It fits where there is nothing to check (the
    /// check off in the settings, a part without a mesh, a finger without a pad box).
    pub(crate) fn pad_fit(
        &self,
        i: usize,
        r_hm: &Rotation3<f64>,
        contact: &SurfacePoint,
        q: &FingerJoints,
    ) -> Result<(), PadMisfit> {
        let f = self.hand.finger(i);
        let (Some(settings), Some(mesh), Some(pad)) =
            (self.settings.pad_fit, self.object.mesh.as_ref(), f.pad)
        else {
            return Ok(());
        };
        // X5 in the object frame; along the normal it cannot be (Theorem 1).
        let x5 = r_hm.inverse() * f.vector_to_hand(&f.fk(q).x5);
        let Some(turn) = pad_turn(&contact.normal, &x5) else {
            return Ok(());
        };
        let (bin, middle) = turn_bin(turn);
        let key = (contact.point.data.0[0].map(f64::to_bits), bin, i as u8);
        *self
            .pad_fits
            .borrow_mut()
            .entry(key)
            .or_insert_with(|| check_pad_fit(mesh, &pad, contact, middle, &settings))
    }

    /// Whether finger `i`'s approach to its contact of `config` (at joints `q`, hand-frame
    /// point and inward normal) is free of the part ([`crate::approach`]): memoised by the
    /// contact, the pose and q1. Free where nothing is checked (the check off in the settings,
    /// a part without a mesh).
    fn approach(
        &self,
        i: usize,
        config: &GraspConfig,
        q: &FingerJoints,
        p_c_hand: &Vec3,
        n_hand: &Vec3,
    ) -> Result<(), ApproachHit> {
        let (Some(settings), Some(shapes), Some(mesh)) = (
            self.settings.approach,
            self.finger_shapes.as_ref(),
            self.object.mesh.as_ref(),
        ) else {
            return Ok(());
        };
        let pose = &config.pose;
        let mut pose_bits = [0u64; 12];
        for (b, x) in pose_bits
            .iter_mut()
            .zip(pose.p_m.iter().chain(pose.r_hm.matrix().iter()))
        {
            *b = x.to_bits();
        }
        let key = (
            i as u8,
            config.contacts[i].point.data.0[0].map(f64::to_bits),
            pose_bits,
            q.q1.to_bits(),
        );
        *self.approaches.borrow_mut().entry(key).or_insert_with(|| {
            let object_in_hand = ffkin::math::Iso3::from_parts(
                pose.p_m.into(),
                nalgebra::UnitQuaternion::from_rotation_matrix(&pose.r_hm),
            );
            check_approach(
                self.hand.finger(i),
                shapes,
                q,
                p_c_hand,
                n_hand,
                mesh,
                &object_in_hand,
                &settings,
            )
        })
    }

    /// The sample of finger `finger`'s search area nearest its start's contact at which the
    /// finger reaches the part (in `config`'s pose) and its pad fits; `None` if there is none.
    fn nearest_fitting(&self, config: &GraspConfig, finger: usize) -> Option<SurfacePoint> {
        let c = &self.start().contacts[finger];
        let f = self.hand.finger(finger);
        let pose = &config.pose;
        let q1 = if finger < 2 { pose.q_s_mm[finger] } else { 0.0 };
        self.object
            .search_area(&c.point, c.search_radius_mm)
            .into_iter()
            .find(|s| {
                let p = pose.p_m + pose.r_hm * s.point;
                let n = pose.r_hm * s.normal;
                f.ik_nearest(
                    q1,
                    &f.point_to_base(&p),
                    &f.vector_to_base(&n),
                    self.object.theta_bar,
                    &f.middle_joints(),
                )
                .is_ok_and(|q| self.pad_fit(finger, &pose.r_hm, s, &q).is_ok())
            })
    }

    /// Runs the alternating optimisation from the object's `[initial]` grasp, or, for a part
    /// without one, from the best starts that [`crate::synthesis`] finds on its surface.
    pub fn plan(&mut self) -> Result<Plan, PlanError> {
        match (self.settings.start, self.object.initial) {
            (StartChoice::Initial, Some(start)) => self.plan_from(&start),
            (StartChoice::Best, Some(start)) => {
                let hand_written = self.plan_from(&start);
                // The part lies as the hand-written start has it (unless told otherwise).
                let saved = self.settings.synthesis;
                self.settings
                    .synthesis
                    .orientation
                    .get_or_insert(start.pose.r_hm);
                let synthesised = crate::synthesis::plan_synthesised(self);
                self.settings.synthesis = saved;
                let v = |r: &Result<Plan, PlanError>| {
                    r.as_ref().map(|p| p.optimal.v).map_err(Clone::clone)
                };
                let compared = vec![
                    (StartChoice::Initial, v(&hand_written)),
                    (StartChoice::Synthesised, v(&synthesised)),
                ];
                let mut plan = match (hand_written, synthesised) {
                    (Ok(a), Ok(b)) => {
                        if b.optimal.v > a.optimal.v {
                            b
                        } else {
                            a
                        }
                    }
                    (Ok(a), Err(_)) => a,
                    (Err(_), Ok(b)) => b,
                    (Err(e), Err(_)) => return Err(e),
                };
                plan.evaluations = self.evaluations;
                plan.compared = compared;
                Ok(plan)
            }
            _ => crate::synthesis::plan_synthesised(self),
        }
    }

    /// Evaluates `start` and makes it this run's start (the centres of the contact search
    /// areas, the reference of `full_pose`'s bounds). A contact where its pad does not fit the
    /// part ([`crate::pad_fit`]) first moves to the nearest sample of its search area where it
    /// does; the evaluation returned is of the start so moved. The first step of
    /// [`Planner::plan_from`], public so that a half-step can be run and checked alone.
    pub fn begin(&mut self, start: &InitialGrasp) -> Result<Evaluation, PlanError> {
        self.best_lp = None;
        self.start = Some(*start);
        let mut config = Self::config_of(start);
        let mut initial = self.evaluate(&config);
        // A hand-written contact where the pad does not fit moves to the nearest sample of its
        // search area where it does (each finger's fit depends on its own contact only, so
        // this ends within four moves).
        while let Some(Unfit::PadMisfit { finger, misfit }) = initial.unfit {
            let Some(moved) = self.nearest_fitting(&config, finger) else {
                return Err(PlanError::PadMisfit { finger, misfit });
            };
            config.contacts[finger] = moved;
            initial = self.evaluate(&config);
        }
        match initial.unfit {
            Some(unfit) => Err(unfit.into()),
            None => Ok(initial),
        }
    }

    /// One configuration as a plan's optimum is solved: evaluated with Clarabel's LP (the
    /// centre of its optimal face, and ξ), with that LP. What [`Planner::plan_from`] ends
    /// with, and how a stored plan (a grasp database's) is made executable again: the same
    /// object, settings and configuration give the same evaluation, bit for bit.
    pub fn solve(&mut self, config: &GraspConfig) -> Result<(Evaluation, OptimumLp), PlanError> {
        self.best_lp = None;
        self.solver.reset();
        let eval = self.evaluate(config);
        if let Some(unfit) = eval.unfit {
            return Err(unfit.into());
        }
        let lp = self.best_lp.take().ok_or(PlanError::SolverFailed)?.2;
        Ok((eval, lp))
    }

    /// Runs the alternating optimisation (44)–(45) from `start`.
    pub fn plan_from(&mut self, start: &InitialGrasp) -> Result<Plan, PlanError> {
        let initial = self.begin(start)?;
        let mut best = initial;
        let mut history = Vec::new();
        let mut iterations = 0;
        // Each half-step solves its sub-problem, so one that does not improve leaves the
        // other's answer as it was: the optimisation has converged (after the first round,
        // whose pose step starts from the hand-written or synthesised start).
        for round in 0..self.settings.max_rounds {
            iterations += 1;
            let posed = self.pose_step(best);
            history.push((HalfStep::Pose, posed.v));
            let pose_stalled = posed.v - best.v <= 1e-6;
            best = posed;
            if round > 0 && pose_stalled {
                break;
            }
            let stepped = self.contact_step(best);
            history.push((HalfStep::Contacts, stepped.v));
            let contacts_stalled = stepped.v - best.v <= 1e-6;
            best = stepped;
            if contacts_stalled {
                break;
            }
        }
        // The searches compared values of the active-set LP; the optimum is solved again by
        // Clarabel, and that LP is kept.
        let (best, optimum_lp) = self.solve(&best.config)?;
        Ok(Plan {
            start: *start,
            synthesis: None,
            initial,
            optimal: best,
            iterations,
            history,
            evaluations: self.evaluations,
            optimum_lp,
            compared: Vec::new(),
        })
    }

    /// The run's start; panics before [`Planner::begin`].
    fn start(&self) -> &InitialGrasp {
        self.start
            .as_ref()
            .expect("a half-step runs after Planner::begin")
    }

    /// The coordinates the pose search moves: p_x, p_z, q01, q11 (+ p_y, rx, ry, rz).
    fn dims(&self) -> usize {
        if self.settings.full_pose {
            coord::FULL
        } else {
            coord::PLANAR
        }
    }

    fn apply(
        &self,
        base: &GraspConfig,
        origin: &ObjectPose,
        x: &PoseCoordinates,
    ) -> Option<GraspConfig> {
        use coord::*;
        let s = &self.settings;
        let b = &self.object.full_pose;
        let q_s = Q_S_MM.map(|k| x[k]);
        let q_s_ok = q_s
            .iter()
            .zip(&self.q_s_range_mm)
            .all(|(q, (lo, hi))| (*lo..=*hi).contains(q));
        let box_ok = (x[P_X_MM] - origin.p_m.x).abs() <= s.pose_half_width_mm
            && (x[P_Z_MM] - origin.p_m.z).abs() <= s.pose_half_width_mm;
        let init = &self.start().pose;
        let full_ok = (x[P_Y_MM] - init.p_m.y).abs() <= b.y_range_mm
            && x[ROTATION_RAD].iter().all(|a| a.abs() <= b.angle_range_rad);
        if !q_s_ok || !box_ok || !full_ok {
            return None;
        }
        let mut c = *base;
        c.pose.p_m = Vec3::new(x[P_X_MM], x[P_Y_MM], x[P_Z_MM]);
        c.pose.q_s_mm = q_s;
        c.pose.r_hm = Rotation3::new(Vec3::from_column_slice(&x[ROTATION_RAD])) * init.r_hm;
        Some(c)
    }

    fn coordinates(&self, c: &GraspConfig) -> PoseCoordinates {
        use coord::*;
        let p = &c.pose;
        let rv = (p.r_hm * self.start().pose.r_hm.inverse()).scaled_axis();
        let mut x = [0.0; FULL];
        x[P_X_MM] = p.p_m.x;
        x[P_Z_MM] = p.p_m.z;
        x[Q_S_MM[0]] = p.q_s_mm[0];
        x[Q_S_MM[1]] = p.q_s_mm[1];
        x[P_Y_MM] = p.p_m.y;
        x[ROTATION_RAD].copy_from_slice(rv.as_slice());
        x
    }

    /// Eq. (44): the best (p_m,xz, q_s) (and p_m,y, R_m with `full_pose`) for fixed contacts,
    /// within `pose_half_width_mm` of `current`'s p_m,xz and the base joints' range.
    pub fn pose_step(&mut self, current: Evaluation) -> Evaluation {
        let s = self.settings;
        let origin = current.config.pose;
        let mut grid = self.scan_pose(&current, &origin);
        grid.sort_by(|a, b| b.v.total_cmp(&a.v).then(a.id.cmp(&b.id)));
        let mut best = current;
        let mut starts = vec![current];
        starts.extend(grid.into_iter().take(s.starts));
        for start in starts {
            let found = self.pattern_search(start, &origin);
            if found.v > best.v {
                best = found;
            }
        }
        best
    }

    /// Eq. (44)'s feasible set, scanned: every p_m,xz on a `scan_step_mm` lattice over the
    /// box at which fingers 2 and 3 reach their contacts (IK only), and at each the levels of
    /// q01 and q11, `q_s_scan_step_mm` apart, at which fingers 0 and 1 reach theirs (each
    /// finger's reach depends on its own base joint alone). The LP then scores each reachable
    /// p_m,xz once, with each base joint in the middle of its longest run of reachable levels.
    fn scan_pose(&mut self, current: &Evaluation, origin: &ObjectPose) -> Vec<Evaluation> {
        let s = self.settings;
        let x0 = self.coordinates(&current.config);
        let n = (s.pose_half_width_mm / s.scan_step_mm).floor() as i32;
        let levels: [Vec<f64>; 2] = self.q_s_range_mm.map(|(lo, hi)| {
            let m = ((hi - lo) / s.q_s_scan_step_mm).floor() as usize;
            (0..=m)
                .map(|k| lo + k as f64 * s.q_s_scan_step_mm)
                .collect()
        });
        let mut scored = Vec::new();
        for i in -n..=n {
            for j in -n..=n {
                let mut x = x0;
                x[coord::P_X_MM] = origin.p_m.x + f64::from(i) * s.scan_step_mm;
                x[coord::P_Z_MM] = origin.p_m.z + f64::from(j) * s.scan_step_mm;
                let Some(c) = self.apply(&current.config, origin, &x) else {
                    continue;
                };
                if !(self.reaches(2, &c) && self.reaches(3, &c)) {
                    continue;
                }
                let mut q_s = [0.0; 2];
                let mut all = true;
                for k in 0..2 {
                    let mut probe = c;
                    let mut run = (0usize, 0usize); // (start, length) of the longest run
                    let mut here = 0usize;
                    for (l, q) in levels[k].iter().enumerate() {
                        probe.pose.q_s_mm[k] = *q;
                        if self.reaches(k, &probe) {
                            here += 1;
                            if here > run.1 {
                                run = (l + 1 - here, here);
                            }
                        } else {
                            here = 0;
                        }
                    }
                    if run.1 == 0 {
                        all = false;
                        break;
                    }
                    q_s[k] = levels[k][run.0 + (run.1 - 1) / 2];
                }
                if !all {
                    continue;
                }
                for k in 0..2 {
                    x[coord::Q_S_MM[k]] = q_s[k];
                }
                if let Some(c) = self.apply(&current.config, origin, &x) {
                    let e = self.score(&c);
                    if e.v.is_finite() {
                        scored.push(e);
                    }
                }
            }
        }
        scored
    }

    /// Whether finger `i` reaches its contact of `config` (Theorem 2 with Theorem 1).
    fn reaches(&self, i: usize, config: &GraspConfig) -> bool {
        let f = self.hand.finger(i);
        let pose = &config.pose;
        let p = pose.p_m + pose.r_hm * config.contacts[i].point;
        let n = pose.r_hm * config.contacts[i].normal;
        let q1 = if i < 2 { pose.q_s_mm[i] } else { 0.0 };
        f.ik(
            q1,
            &f.point_to_base(&p),
            &f.vector_to_base(&n),
            self.object.theta_bar,
        )
        .is_ok()
    }

    /// Compass search from `start` over the pose coordinates.
    fn pattern_search(&mut self, start: Evaluation, origin: &ObjectPose) -> Evaluation {
        let s = self.settings;
        let dims = self.dims();
        let mut best = start;
        let mut x = self.coordinates(&best.config);
        // Steps: mm for positions and base joints, rad for the angles (mm / 100 mm).
        let mut step = s.first_step_mm;
        // The poll that would step back to where the last move came from (known to be worse).
        let mut came_from: Option<(usize, f64)> = None;
        while step >= s.min_step_mm {
            let mut improved: Option<(PoseCoordinates, Evaluation, usize, f64)> = None;
            for d in 0..dims {
                let scale = if coord::Q_S_MM.contains(&d) {
                    2.0
                } else if coord::ROTATION_RAD.contains(&d) {
                    0.01
                } else {
                    1.0
                };
                for sign in [-1.0, 1.0] {
                    if came_from == Some((d, sign)) {
                        continue;
                    }
                    let mut y = x;
                    y[d] += sign * step * scale;
                    if let Some(c) = self.apply(&best.config, origin, &y) {
                        let e = self.score(&c);
                        let target = improved.as_ref().map_or(best.v, |(_, b, _, _)| b.v);
                        if e.v > target {
                            improved = Some((y, e, d, sign));
                        }
                    }
                }
            }
            match improved {
                Some((y, e, d, sign)) => {
                    x = y;
                    best = e;
                    came_from = Some((d, -sign));
                }
                None => {
                    step *= 0.5;
                    came_from = None;
                }
            }
        }
        best
    }

    /// Eq. (45): the best contacts in their search areas (around the start's contacts) for
    /// the fixed configuration.
    pub fn contact_step(&mut self, current: Evaluation) -> Evaluation {
        let s = self.settings;
        let areas: Vec<Vec<SurfacePoint>> = self
            .start()
            .contacts
            .iter()
            .map(|c| self.object.search_area(&c.point, c.search_radius_mm))
            .collect();
        let candidates: Vec<Vec<SurfacePoint>> =
            areas.iter().map(|a| spread(a, s.max_candidates)).collect();
        // Steepest ascent over single moves: every contact's spread candidates and every
        // sample of its area near where it is now, the others fixed; the best of all these
        // moves is taken. When none improves, sets of two to four contacts move together
        // among each one's best single moves (the LP couples them: a symmetric part can gain
        // only when all four move); then single moves again, until neither improves.
        let mut best = current;
        for _ in 0..s.contact_moves {
            let here = best;
            let mut singles: [Vec<Evaluation>; 4] = Default::default();
            for i in 0..4 {
                let centre = here.config.contacts[i].point;
                let near = areas[i]
                    .iter()
                    .filter(|c| (c.point - centre).norm() <= s.contact_refine_radius_mm);
                for cand in candidates[i].iter().chain(near) {
                    if *cand == here.config.contacts[i] {
                        continue;
                    }
                    let mut c = here.config;
                    c.contacts[i] = *cand;
                    let e = self.score(&c);
                    if e.v.is_finite() {
                        singles[i].push(e);
                    }
                    if e.v > best.v {
                        best = e;
                    }
                }
            }
            if best.v > here.v {
                continue;
            }
            for moves in &mut singles {
                moves.sort_by(|a, b| b.v.total_cmp(&a.v).then(a.id.cmp(&b.id)));
                moves.truncate(s.pair_candidates);
            }
            // Every combination of two or more contacts, each staying or taking one of its
            // best single moves ((T + 1)⁴ − 1 − 4T sets for T = `pair_candidates`).
            let choices = singles.each_ref().map(|m| m.len() + 1);
            let total: usize = choices.iter().product();
            for mut code in 1..total {
                let mut c = here.config;
                let mut moved = 0;
                for i in 0..4 {
                    let pick = code % choices[i];
                    code /= choices[i];
                    if pick > 0 {
                        c.contacts[i] = singles[i][pick - 1].config.contacts[i];
                        moved += 1;
                    }
                }
                if moved >= 2 {
                    let e = self.score(&c);
                    if e.v > best.v {
                        best = e;
                    }
                }
            }
            if best.v <= here.v {
                break;
            }
        }
        best
    }
}

/// Up to `max` of `points` spread over them by farthest-point sampling from the first.
pub(crate) fn spread(points: &[SurfacePoint], max: usize) -> Vec<SurfacePoint> {
    if points.len() <= max {
        return points.to_vec();
    }
    let mut chosen = vec![points[0]];
    let mut gap: Vec<f64> = points
        .iter()
        .map(|p| (p.point - points[0].point).norm())
        .collect();
    while chosen.len() < max {
        let (k, _) = gap.iter().enumerate().fold(
            (0, f64::MIN),
            |b, (k, d)| if *d > b.1 { (k, *d) } else { b },
        );
        chosen.push(points[k]);
        for (g, p) in gap.iter_mut().zip(points) {
            *g = g.min((p.point - points[k].point).norm());
        }
    }
    chosen
}
