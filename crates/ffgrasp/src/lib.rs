//! # ffgrasp — constraint polyhedra, the grasp-force LP and the allowable disturbance
//!
//! | paper | here |
//! |---|---|
//! | eq. (27), Fig. 11 | [`FrictionCone`]: the K-gon cone inscribed in the Coulomb cone |
//! | eq. (28), Fig. 11–12, Theorem 3 | [`ConstraintPolyhedron`]: the exact hull of {0} ∪ {f_max,k·v_k} (PAPER-NOTES 11) |
//! | eq. (25)–(26) | [`equilibrium`]: G(x), A_e |
//! | eq. (34)–(36) | [`GraspLp`]: max t s.t. A_e f = b_e, (b − a·f)/‖a‖ ≥ t (Clarabel) |
//! | eq. (37)–(43) | [`disturbance()`]: σ, the ellipsoid axes, ξ, and ξ_eq (PAPER-NOTES 15) |
//! | eq. (44)–(45) | [`Planner`]: the alternating optimisation of object pose, q_s and contacts |
//! | (beyond the paper) | [`synthesis`]: the initial grasp from the mesh alone; [`active_set`]: eq. (36) for its many scores; [`pad_fit`]: the part's surface under each whole pad |
//!
//! [`GraspSolver`] ties them together for one problem and can be called in a loop: its LP
//! solver is built once per problem shape (contact count and K) and updated in place.
//! Units: mm, N, N·mm, kg, m/s².

pub mod active_set;
pub mod approach;
pub mod cone;
pub mod disturbance;
pub mod equilibrium;
pub mod grasp;
pub mod lp;
pub mod object;
pub mod pad_fit;
pub mod planner;
pub mod polyhedron;
pub mod settings;
pub mod synthesis;
pub mod uncertainty;

#[cfg(test)]
mod test_meshes;

pub use approach::{ApproachHit, ApproachSettings, FingerShapes, check_approach};
pub use cone::{ConeError, FrictionCone, MAX_EDGES};
pub use disturbance::{Disturbance, disturbance};
pub use grasp::{
    Contact, GraspError, GraspProblem, GraspSolution, GraspSolver, GraspStatus, MAX_CONTACTS,
};
pub use lp::{GraspLp, LpData, LpError, LpOutcome, map_status};
pub use object::{
    FullPoseBounds, InitialContact, InitialGrasp, ObjectError, ObjectModel, ObjectPose,
    SurfacePoint, shipped_names,
};
pub use pad_fit::{PadFitSettings, PadMisfit, PadMisfitCounts, check_pad_fit};
pub use planner::{
    Evaluation, GraspConfig, HalfStep, OptimumLp, Plan, PlanError, Planner, PlannerSettings,
    StartChoice, Unfit, grasp_contacts,
};
pub use polyhedron::{ConstraintPolyhedron, EdgeLimit, FacetKind, MAX_FACETS, PolyhedronError};
pub use settings::{GraspSettings, GraspSettingsBuilder, SettingsError};
pub use synthesis::{NoGrasp, SynthesisReport, SynthesisSettings, synthesise};
pub use uncertainty::{EstimatorModel, EstimatorModelError, ForceUncertainty, MAX_GENERATORS};
