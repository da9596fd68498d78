//! The grasp-force LP of eq. (34)–(36) on Clarabel (PAPER-NOTES items 12–14).
//!
//! Variables x = (f_0, …, f_{N−1}, t) ∈ R^{3N+1}; maximise t, i.e. minimise −t, subject to
//!
//! * rows 0..3: Σ_i f_i = −m·g (force balance, eq. 25);
//! * rows 3..6: Σ_i (p_i − p_m) × f_i = 0 (moments about the centre of mass, PAPER-NOTES 14:
//!   equivalent to eq. 26 given the force balance, and better scaled);
//! * rows 6 + i·R + l: a_il·f_i + t ≤ b_il for every unit row of contact i's polyhedron, i.e.
//!   (b_il − a_il·f_i)/‖a_il‖ ≥ t (eq. 34–36). t is free: a negative optimum is an answer.
//!
//! Clarabel's standard form is `min qᵀx s.t. Ax + s = b, s ∈ K` with K = {0}⁶ × R₊^{N·R}.
//! The row count per contact is fixed at R = 2K − 2 (the most facets a K-edge polyhedron
//! has): a polyhedron with fewer facets repeats its last row. So the problem shape depends only
//! on N and K, the solver is built once per shape, and every later solve is an in-place data
//! update (presolve off, so that updates are allowed).
//!
//! A solve that stalls (Clarabel's InsufficientProgress, NumericalError or MaxIterations) is
//! solved once more by a second solver for badly scaled data: 50 equilibration passes instead
//! of 10 and a static regularisation of 1e-7 instead of 1e-8. About one random problem of
//! `tests/lp.rs` in 60 000 stalls the first solver, with iterative refinement on or off; the
//! second solved each of the six found (one is the test `a_stalled_solve_is_solved_again`).
//! The second solver is built at its first use.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT,
    SolverStatus, SupportedConeT, ZeroConeT,
};
use ffkin::Vec3;

use crate::polyhedron::ConstraintPolyhedron;
use crate::settings::GraspSettings;

/// How a solve ended when it did not give an answer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum LpError {
    /// The problem shape does not match the solver (contact count or padded rows).
    #[error("the problem has {found} contacts but the solver was built for {expected}")]
    ShapeMismatch {
        /// Contacts the solver was built for.
        expected: usize,
        /// Contacts given.
        found: usize,
    },
    /// Clarabel refused the problem data.
    #[error("the solver refused the problem data")]
    Setup,
    /// t is unbounded above (Clarabel: dual infeasible). Cannot happen with bounded polyhedra.
    #[error("the margin t is unbounded (a polyhedron is unbounded)")]
    Unbounded,
    /// Iteration limit reached.
    #[error("the solver reached its iteration limit")]
    MaxIterations,
    /// Time limit reached.
    #[error("the solver reached its time limit")]
    MaxTime,
    /// Numerical trouble in the factorisation.
    #[error("the solver failed numerically")]
    Numerical,
    /// The solver stopped making progress.
    #[error("the solver made insufficient progress")]
    InsufficientProgress,
    /// The solver did not run or was stopped.
    #[error("the solver did not finish")]
    NotSolved,
}

/// An answer of the LP.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LpOutcome {
    /// The optimum t* = d_min (N) was found; `reduced_accuracy` when Clarabel reached only its
    /// reduced tolerances (AlmostSolved).
    Optimal {
        /// max t = d_min, N.
        d_min: f64,
        /// True for Clarabel's AlmostSolved.
        reduced_accuracy: bool,
    },
    /// No force set balances the load (A_e·f = b_e is inconsistent): Clarabel's
    /// (Almost)PrimalInfeasible.
    Infeasible,
}

/// Equilibration passes of the second solver (Clarabel's default: 10).
const FALLBACK_EQUILIBRATE_MAX_ITER: u32 = 50;

/// Static regularisation of the second solver's KKT system (Clarabel's default: 1e-8).
const FALLBACK_STATIC_REGULARIZATION: f64 = 1e-7;

/// True for the statuses a second solve for badly scaled data may mend.
fn stalled(status: SolverStatus) -> bool {
    matches!(
        status,
        SolverStatus::InsufficientProgress
            | SolverStatus::NumericalError
            | SolverStatus::MaxIterations
    )
}

/// Maps every Clarabel status to an answer or an error.
pub fn map_status(status: SolverStatus, t: f64) -> Result<LpOutcome, LpError> {
    match status {
        SolverStatus::Solved => Ok(LpOutcome::Optimal {
            d_min: t,
            reduced_accuracy: false,
        }),
        SolverStatus::AlmostSolved => Ok(LpOutcome::Optimal {
            d_min: t,
            reduced_accuracy: true,
        }),
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            Ok(LpOutcome::Infeasible)
        }
        SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
            Err(LpError::Unbounded)
        }
        SolverStatus::MaxIterations => Err(LpError::MaxIterations),
        SolverStatus::MaxTime => Err(LpError::MaxTime),
        SolverStatus::NumericalError => Err(LpError::Numerical),
        SolverStatus::InsufficientProgress => Err(LpError::InsufficientProgress),
        SolverStatus::Unsolved | SolverStatus::CallbackTerminated => Err(LpError::NotSolved),
    }
}

/// The data of one LP: contact points, centre of mass and load, and one polyhedron per contact.
#[derive(Clone, Copy, Debug)]
pub struct LpData<'a> {
    /// Contact points, mm.
    pub points: &'a [Vec3],
    /// Centre of mass, mm (same frame).
    pub com: &'a Vec3,
    /// The load m·g, N (same frame).
    pub weight_n: &'a Vec3,
    /// One constraint polyhedron per contact.
    pub polyhedra: &'a [ConstraintPolyhedron],
}

/// The LP for N contacts with polyhedra of K edges, solved by one reused Clarabel solver.
pub struct GraspLp {
    contacts: usize,
    rows_per_contact: usize,
    settings: DefaultSettings<f64>,
    solver: Option<DefaultSolver<f64>>,
    /// The same LP with the settings for badly scaled data, for a solve that stalled.
    fallback: Option<DefaultSolver<f64>>,
    /// True when the last solve's answer is the fallback's.
    answered_by_fallback: bool,
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    nzval: Vec<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
}

impl GraspLp {
    /// An LP for `contacts` contacts with polyhedra of `edges` cone edges, with the solver
    /// options of `settings` (iteration limit, tolerance, iterative refinement).
    pub fn new(contacts: usize, edges: usize, settings: &GraspSettings) -> Self {
        let rows_per_contact = 2 * edges - 2;
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .max_iter(settings.max_iter)
            .tol_gap_abs(settings.tolerance)
            .tol_gap_rel(settings.tolerance)
            .tol_feas(settings.tolerance)
            .iterative_refinement_enable(settings.iterative_refinement)
            .build()
            .expect("valid Clarabel settings");
        // CSC structure, column by column (row indices ascending in each column).
        let mut colptr = vec![0];
        let mut rowval = Vec::new();
        for i in 0..contacts {
            for c in 0..3 {
                rowval.push(c); // force balance
                match c {
                    0 => rowval.extend([4, 5]),
                    1 => rowval.extend([3, 5]),
                    _ => rowval.extend([3, 4]),
                }
                for l in 0..rows_per_contact {
                    rowval.push(6 + i * rows_per_contact + l);
                }
                colptr.push(rowval.len());
            }
        }
        for r in 0..contacts * rows_per_contact {
            rowval.push(6 + r); // t
        }
        colptr.push(rowval.len());
        let nnz = rowval.len();
        let mut q = vec![0.0; 3 * contacts + 1];
        q[3 * contacts] = -1.0;
        Self {
            contacts,
            rows_per_contact,
            settings,
            solver: None,
            fallback: None,
            answered_by_fallback: false,
            colptr,
            rowval,
            nzval: vec![0.0; nnz],
            q,
            b: vec![0.0; 6 + contacts * rows_per_contact],
        }
    }

    /// Contacts N of this LP.
    pub fn contacts(&self) -> usize {
        self.contacts
    }

    /// Inequality rows per contact (2K − 2, padded).
    pub fn rows_per_contact(&self) -> usize {
        self.rows_per_contact
    }

    /// Writes the data into `nzval` and `b` in the CSC order of [`GraspLp::new`].
    fn fill(&mut self, data: &LpData<'_>) {
        let r = self.rows_per_contact;
        let mut k = 0;
        for (i, (p, poly)) in data.points.iter().zip(data.polyhedra).enumerate() {
            let arm = p - data.com;
            // Column c of S(arm): c = 0 → (0, z, −y), 1 → (−z, 0, x), 2 → (y, −x, 0).
            let moment = [[arm.z, -arm.y], [-arm.z, arm.x], [arm.y, -arm.x]];
            for (c, moment_c) in moment.iter().enumerate() {
                self.nzval[k] = 1.0;
                self.nzval[k + 1] = moment_c[0];
                self.nzval[k + 2] = moment_c[1];
                k += 3;
                for l in 0..r {
                    let row = l.min(poly.len() - 1);
                    self.nzval[k] = poly.a(row)[c];
                    k += 1;
                }
            }
            for l in 0..r {
                let row = l.min(poly.len() - 1);
                self.b[6 + i * r + l] = poly.b(row);
            }
        }
        for v in &mut self.nzval[k..] {
            *v = 1.0;
        }
        self.b[..3].copy_from_slice(&[-data.weight_n.x, -data.weight_n.y, -data.weight_n.z]);
        self.b[3..6].fill(0.0);
    }

    /// Solves the LP. The first call builds the Clarabel solver; later calls update its data
    /// in place. Nothing here allocates after the first call, except the fallback solver's
    /// build the first time a solve stalls (see the module's documentation).
    pub fn solve(&mut self, data: &LpData<'_>) -> Result<LpOutcome, LpError> {
        if data.points.len() != self.contacts || data.polyhedra.len() != self.contacts {
            return Err(LpError::ShapeMismatch {
                expected: self.contacts,
                found: data.points.len().min(data.polyhedra.len()),
            });
        }
        if data
            .polyhedra
            .iter()
            .any(|p| p.is_empty() || p.len() > self.rows_per_contact)
        {
            return Err(LpError::Setup);
        }
        self.fill(data);
        self.answered_by_fallback = false;
        let status = self.solve_with(false)?;
        let status = if stalled(status) {
            self.answered_by_fallback = true;
            self.solve_with(true)?
        } else {
            status
        };
        let t = self.primal()[3 * self.contacts];
        map_status(status, t)
    }

    /// Solves the filled data with the main solver or, when `fallback`, with the one for
    /// badly scaled data; each is built at its first use and updated in place after.
    fn solve_with(&mut self, fallback: bool) -> Result<SolverStatus, LpError> {
        let slot = if fallback {
            &mut self.fallback
        } else {
            &mut self.solver
        };
        match slot {
            Some(solver) => {
                solver.update_A(&self.nzval).map_err(|_| LpError::Setup)?;
                solver.update_b(&self.b).map_err(|_| LpError::Setup)?;
            }
            None => {
                let mut settings = self.settings.clone();
                if fallback {
                    settings.equilibrate_max_iter = FALLBACK_EQUILIBRATE_MAX_ITER;
                    settings.static_regularization_constant = FALLBACK_STATIC_REGULARIZATION;
                }
                let n = 3 * self.contacts + 1;
                let m = self.b.len();
                let a = CscMatrix::new(
                    m,
                    n,
                    self.colptr.clone(),
                    self.rowval.clone(),
                    self.nzval.clone(),
                );
                let p = CscMatrix::zeros((n, n));
                let cones: [SupportedConeT<f64>; 2] = [
                    ZeroConeT(6),
                    NonnegativeConeT(self.contacts * self.rows_per_contact),
                ];
                let solver = DefaultSolver::new(&p, &self.q, &a, &self.b, &cones, settings)
                    .map_err(|_| LpError::Setup)?;
                *slot = Some(solver);
            }
        }
        let solver = slot.as_mut().expect("built above");
        solver.solve();
        Ok(solver.solution.status)
    }

    /// The solver whose answer the last solve returned.
    fn answering(&self) -> Option<&DefaultSolver<f64>> {
        if self.answered_by_fallback {
            self.fallback.as_ref()
        } else {
            self.solver.as_ref()
        }
    }

    /// The contact forces of the last optimal solve, N.
    pub fn force(&self, i: usize) -> Vec3 {
        let x = self.primal();
        Vec3::new(x[3 * i], x[3 * i + 1], x[3 * i + 2])
    }

    /// Primal solution x = (f, t) of the last solve (empty before the first).
    pub fn primal(&self) -> &[f64] {
        self.answering().map_or(&[], |s| &s.solution.x)
    }

    /// Dual solution z of the last solve, one entry per row (6 equality rows, then N·R
    /// inequality rows, padded rows included), in Clarabel's convention Aᵀz + q = 0, z ∈ K*.
    pub fn dual(&self) -> &[f64] {
        self.answering().map_or(&[], |s| &s.solution.z)
    }

    /// The Clarabel solver that gave the last answer (its `timers` say where the time of a
    /// solve goes).
    pub fn clarabel(&self) -> Option<&DefaultSolver<f64>> {
        self.answering()
    }

    /// Interior-point iterations of the last solve.
    pub fn iterations(&self) -> u32 {
        self.answering().map_or(0, |s| s.solution.iterations)
    }
}
