//! One grasp-force problem end to end: cones, polyhedra, the LP, and ξ.

use ffkin::Vec3;

use crate::cone::{ConeError, FrictionCone};
use crate::disturbance::{Disturbance, disturbance};
use crate::lp::{GraspLp, LpData, LpError, LpOutcome};
use crate::polyhedron::{ConstraintPolyhedron, EdgeLimit, PolyhedronError};
use crate::settings::GraspSettings;
use crate::uncertainty::ForceUncertainty;

/// Most contacts a problem may have (fixed capacity).
pub const MAX_CONTACTS: usize = 8;

/// One contact: where, which way the finger pushes, the friction and what limits the force.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// Contact point, mm.
    pub point: Vec3,
    /// Inward normal of the object (the pushing direction); normalised when used.
    pub normal: Vec3,
    /// Tangent t_x of the cone; `None` picks the coordinate axis with the smallest |n_j|.
    pub tangent: Option<Vec3>,
    /// Friction coefficient μ between pad and object.
    pub mu: f64,
    /// The force limit along the cone edges.
    pub limit: EdgeLimit,
    /// The estimate's error at this contact (`crate::uncertainty`): the LP then maximises the
    /// robust margin. [`ForceUncertainty::NONE`]: the paper's d_min.
    pub uncertainty: ForceUncertainty,
}

/// A grasp-force problem; every vector in one frame.
#[derive(Clone, Copy, Debug)]
pub struct GraspProblem<'a> {
    /// Object mass, kg (0: internal forces only).
    pub mass_kg: f64,
    /// Gravity, m/s².
    pub gravity_mps2: Vec3,
    /// Centre of mass, mm.
    pub com: Vec3,
    /// The contacts (1..=8).
    pub contacts: &'a [Contact],
}

/// Why a problem could not be solved.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum GraspError {
    /// No contact, or more than [`MAX_CONTACTS`].
    #[error("a problem needs 1..=8 contacts, got {0}")]
    ContactCount(usize),
    /// Mass negative or not finite.
    #[error("the mass must be finite and not negative")]
    Mass,
    /// Gravity, centre of mass or a contact point not finite.
    #[error("a vector is not finite")]
    NotFinite,
    /// A contact's cone cannot be built.
    #[error("contact {contact}: {error}")]
    Cone {
        /// The contact.
        contact: usize,
        /// Why.
        error: ConeError,
    },
    /// A contact's polyhedron cannot be built.
    #[error("contact {contact}: {error}")]
    Polyhedron {
        /// The contact.
        contact: usize,
        /// Why.
        error: PolyhedronError,
    },
    /// The LP did not give an answer.
    #[error("grasp LP: {0}")]
    Lp(#[from] LpError),
}

/// Status of a solved problem.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GraspStatus {
    /// The LP optimum.
    Optimal,
    /// The optimum at Clarabel's reduced accuracy.
    OptimalReducedAccuracy,
    /// No force set balances the load.
    Infeasible,
}

/// The answer: forces, margins, ξ.
#[derive(Clone, Copy, Debug)]
pub struct GraspSolution {
    /// How the LP ended.
    pub status: GraspStatus,
    /// d_min: the least normalised distance of the forces from their polyhedra's planes
    /// (eq. 36), N; the LP's optimum when no contact has an uncertainty. NaN when infeasible.
    pub d_min: f64,
    /// The robust margin: the least distance less the estimate's error along each plane
    /// (`crate::uncertainty`), the LP's optimum, N; d_min when no contact has an uncertainty.
    /// NaN when infeasible.
    pub robust_margin: f64,
    contacts: usize,
    forces: [Vec3; MAX_CONTACTS],
    /// ξ, ξ_eq and the ellipsoid (None when infeasible).
    pub disturbance: Option<Disturbance>,
    /// Interior-point iterations.
    pub iterations: u32,
}

impl GraspSolution {
    /// The contact forces, N (empty when infeasible).
    pub fn forces(&self) -> &[Vec3] {
        if self.status == GraspStatus::Infeasible {
            &[]
        } else {
            &self.forces[..self.contacts]
        }
    }

    /// True for d_min ≥ 0: every force inside its polyhedron (the grasp holds).
    pub fn grasp_ok(&self) -> bool {
        self.status != GraspStatus::Infeasible && self.d_min >= 0.0
    }
}

/// Solves grasp-force problems, reusing its LP solver and polyhedron storage: after the first
/// solve of a given contact count, a solve allocates nothing of its own.
///
/// ```
/// use ffgrasp::{Contact, EdgeLimit, GraspProblem, GraspSettings, GraspSolver};
/// use ffkin::Vec3;
///
/// // Two fingers squeezing a 1 kg block from ±X, gravity along −Z.
/// let contact = |x: f64| Contact {
///     point: Vec3::new(x, 0.0, 0.0),
///     normal: Vec3::new(-x.signum(), 0.0, 0.0),
///     tangent: None,
///     mu: 1.0,
///     limit: EdgeLimit::Cap(50.0),
///     uncertainty: Default::default(),
/// };
/// let contacts = [contact(40.0), contact(-40.0)];
/// let problem = GraspProblem { mass_kg: 1.0, gravity_mps2: Vec3::new(0.0, 0.0, -9.81), com: Vec3::zeros(), contacts: &contacts };
/// let mut solver = GraspSolver::new(GraspSettings::default());
/// let solution = solver.solve(&problem).unwrap();
/// assert!(solution.grasp_ok());
/// let total: Vec3 = solution.forces().iter().sum();
/// assert!((total - Vec3::new(0.0, 0.0, 9.81)).norm() < 1e-6);
/// ```
pub struct GraspSolver {
    settings: GraspSettings,
    lp: Option<GraspLp>,
    points: [Vec3; MAX_CONTACTS],
    polyhedra: [ConstraintPolyhedron; MAX_CONTACTS],
    /// Each polyhedron shrunk by its contact's uncertainty: what the LP solves on.
    robust: [ConstraintPolyhedron; MAX_CONTACTS],
    /// True when some contact of the last build has an uncertainty.
    any_uncertainty: bool,
    /// What each polyhedron was built from (its contact without the point).
    built: [Option<Contact>; MAX_CONTACTS],
}

impl GraspSolver {
    /// A solver with validated `settings` (see [`GraspSettings::builder`]).
    pub fn new(settings: GraspSettings) -> Self {
        let empty_cone = FrictionCone::new(&Vec3::z(), None, 1.0, 3).expect("valid cone");
        let empty = ConstraintPolyhedron::new(&empty_cone, &EdgeLimit::Cap(1.0), 1.0)
            .expect("valid polyhedron");
        Self {
            settings,
            lp: None,
            points: [Vec3::zeros(); MAX_CONTACTS],
            polyhedra: [empty; MAX_CONTACTS],
            robust: [empty; MAX_CONTACTS],
            any_uncertainty: false,
            built: [None; MAX_CONTACTS],
        }
    }

    /// Forgets the LP kept between solves (and the polyhedra built for it): the next solve is a
    /// fresh solver's, so that its answer depends on its problem alone, bit for bit, not on the
    /// solves before it (a reused LP's factorisation can move the last digits).
    pub fn reset(&mut self) {
        *self = Self::new(self.settings);
    }

    /// The settings.
    pub fn settings(&self) -> &GraspSettings {
        &self.settings
    }

    /// The polyhedra of the last solve, one per contact (the paper's, not shrunk).
    pub fn polyhedra(&self) -> &[ConstraintPolyhedron] {
        &self.polyhedra[..self.lp.as_ref().map_or(0, |lp| lp.contacts())]
    }

    /// The least normalised distance of `forces` (one per contact of the last build) from
    /// the paper's polyhedra (eq. 36), N.
    pub fn least_distance(&self, forces: &[Vec3]) -> f64 {
        least_distance(&self.polyhedra, forces)
    }

    /// The LP of the last solve (its primal and dual solutions, for certificates).
    pub fn lp(&self) -> Option<&GraspLp> {
        self.lp.as_ref()
    }

    /// The LP's optimum alone (d_min, or the robust margin when a contact has an
    /// uncertainty), by the active-set method of [`crate::active_set`] (the planner's
    /// searches): the same polyhedra as [`GraspSolver::solve`], no ξ. `Ok(None)` when the
    /// method cannot decide and [`GraspSolver::solve`] must.
    pub fn solve_value(
        &mut self,
        problem: &GraspProblem<'_>,
    ) -> Result<Option<crate::active_set::ActiveSetOptimum>, GraspError> {
        let n = self.build_polyhedra(problem)?;
        let weight = problem.gravity_mps2 * problem.mass_kg;
        Ok(crate::active_set::solve(
            &self.points[..n],
            &problem.com,
            &weight,
            &self.robust[..n],
        ))
    }

    /// Checks the problem and builds each contact's cone and polyhedron; the contact count.
    fn build_polyhedra(&mut self, problem: &GraspProblem<'_>) -> Result<usize, GraspError> {
        let n = problem.contacts.len();
        if n == 0 || n > MAX_CONTACTS {
            return Err(GraspError::ContactCount(n));
        }
        if !(problem.mass_kg.is_finite() && problem.mass_kg >= 0.0) {
            return Err(GraspError::Mass);
        }
        let finite = |v: &Vec3| v.iter().all(|x| x.is_finite());
        if !finite(&problem.gravity_mps2) || !finite(&problem.com) {
            return Err(GraspError::NotFinite);
        }
        for (i, c) in problem.contacts.iter().enumerate() {
            if !finite(&c.point) {
                return Err(GraspError::NotFinite);
            }
            self.points[i] = c.point;
            // The polyhedron depends on everything of the contact but its point: a search
            // that moves one contact, or only the base joints, rebuilds only what moved.
            let key = Contact {
                point: Vec3::zeros(),
                ..*c
            };
            if self.built[i] == Some(key) {
                continue;
            }
            self.built[i] = None;
            let cone = FrictionCone::new(&c.normal, c.tangent.as_ref(), c.mu, self.settings.edges)
                .map_err(|error| GraspError::Cone { contact: i, error })?;
            self.polyhedra[i] =
                ConstraintPolyhedron::new(&cone, &c.limit, self.settings.max_edge_force_n)
                    .map_err(|error| GraspError::Polyhedron { contact: i, error })?;
            self.robust[i] = self.polyhedra[i].shrunk(&c.uncertainty);
            self.built[i] = Some(key);
        }
        self.any_uncertainty = problem.contacts.iter().any(|c| !c.uncertainty.is_none());
        Ok(n)
    }

    /// Builds the cones and polyhedra, solves the LP and computes ξ.
    pub fn solve(&mut self, problem: &GraspProblem<'_>) -> Result<GraspSolution, GraspError> {
        let n = self.build_polyhedra(problem)?;
        let s = &self.settings;
        let lp = match &mut self.lp {
            Some(lp) if lp.contacts() == n && lp.rows_per_contact() == 2 * s.edges - 2 => lp,
            slot => slot.insert(GraspLp::new(n, s.edges, s)),
        };
        let weight = problem.gravity_mps2 * problem.mass_kg;
        let outcome = lp.solve(&LpData {
            points: &self.points[..n],
            com: &problem.com,
            weight_n: &weight,
            polyhedra: &self.robust[..n],
        })?;
        let mut forces = [Vec3::zeros(); MAX_CONTACTS];
        let (status, robust_margin) = match outcome {
            LpOutcome::Optimal {
                d_min,
                reduced_accuracy,
            } => {
                for (i, f) in forces.iter_mut().enumerate().take(n) {
                    *f = lp.force(i);
                }
                let status = if reduced_accuracy {
                    GraspStatus::OptimalReducedAccuracy
                } else {
                    GraspStatus::Optimal
                };
                (status, d_min)
            }
            LpOutcome::Infeasible => (GraspStatus::Infeasible, f64::NAN),
        };
        let d_min = if self.any_uncertainty && status != GraspStatus::Infeasible {
            least_distance(&self.polyhedra[..n], &forces[..n])
        } else {
            robust_margin
        };
        let disturbance = (status != GraspStatus::Infeasible)
            .then(|| disturbance(&self.points[..n], &problem.com, d_min));
        Ok(GraspSolution {
            status,
            d_min,
            robust_margin,
            contacts: n,
            forces,
            disturbance,
            iterations: lp.iterations(),
        })
    }
}

/// The least normalised distance of `forces` from `polyhedra`, pairwise (eq. 36), N.
fn least_distance(polyhedra: &[ConstraintPolyhedron], forces: &[Vec3]) -> f64 {
    forces
        .iter()
        .zip(polyhedra)
        .map(|(f, p)| p.min_distance(f).1)
        .fold(f64::INFINITY, f64::min)
}
