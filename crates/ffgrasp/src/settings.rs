//! Settings of the grasp-force computation, with defaults and validation.

use crate::cone::MAX_EDGES;

/// Settings of [`GraspSolver`](crate::GraspSolver). Build with [`GraspSettings::builder`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraspSettings {
    /// Number of edges K of the polygonal friction cone (3..=32). Default 8 (PAPER-NOTES 20).
    pub edges: usize,
    /// Cap on the force along a cone edge that no joint of 2..5 resists (Theorem 3 gives ∞),
    /// N. Default 10 000 N: joint 1's ball screw and the structure carry such a force.
    pub max_edge_force_n: f64,
    /// Interior-point iteration limit. Default 100.
    pub max_iter: u32,
    /// Clarabel's duality-gap and feasibility tolerance. Default 1e-9.
    pub tolerance: f64,
    /// Iterative refinement of Clarabel's KKT solves. Default off: it nearly doubles the time
    /// of a solve (≈ 180 µs → 100 µs for Example 3) and the tests find the same optima to
    /// 1e-5 without it; `ffd forces`, which solves once, turns it on.
    pub iterative_refinement: bool,
}

impl Default for GraspSettings {
    fn default() -> Self {
        Self {
            edges: 8,
            max_edge_force_n: 1e4,
            max_iter: 100,
            tolerance: 1e-9,
            iterative_refinement: false,
        }
    }
}

/// A setting out of range.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SettingsError {
    /// `edges` outside 3..=32.
    #[error("edges must be in 3..=32")]
    Edges,
    /// `max_edge_force_n` not positive and finite.
    #[error("max_edge_force_n must be positive and finite")]
    MaxEdgeForce,
    /// `max_iter` is zero.
    #[error("max_iter must be at least 1")]
    MaxIter,
    /// `tolerance` not in (0, 1e-3].
    #[error("tolerance must be in (0, 1e-3]")]
    Tolerance,
}

impl GraspSettings {
    /// A builder starting from the defaults.
    pub fn builder() -> GraspSettingsBuilder {
        GraspSettingsBuilder(Self::default())
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), SettingsError> {
        if !(3..=MAX_EDGES).contains(&self.edges) {
            return Err(SettingsError::Edges);
        }
        if !(self.max_edge_force_n.is_finite() && self.max_edge_force_n > 0.0) {
            return Err(SettingsError::MaxEdgeForce);
        }
        if self.max_iter == 0 {
            return Err(SettingsError::MaxIter);
        }
        if !(self.tolerance > 0.0 && self.tolerance <= 1e-3) {
            return Err(SettingsError::Tolerance);
        }
        Ok(())
    }
}

/// Builder of [`GraspSettings`]; `build` validates.
#[derive(Clone, Copy, Debug)]
pub struct GraspSettingsBuilder(GraspSettings);

impl GraspSettingsBuilder {
    /// Number of cone edges K.
    pub fn edges(mut self, k: usize) -> Self {
        self.0.edges = k;
        self
    }

    /// Cap on an unresisted edge force, N.
    pub fn max_edge_force_n(mut self, f: f64) -> Self {
        self.0.max_edge_force_n = f;
        self
    }

    /// Iteration limit.
    pub fn max_iter(mut self, n: u32) -> Self {
        self.0.max_iter = n;
        self
    }

    /// Solver tolerance.
    pub fn tolerance(mut self, tol: f64) -> Self {
        self.0.tolerance = tol;
        self
    }

    /// Iterative refinement of the KKT solves.
    pub fn iterative_refinement(mut self, on: bool) -> Self {
        self.0.iterative_refinement = on;
        self
    }

    /// The validated settings.
    pub fn build(self) -> Result<GraspSettings, SettingsError> {
        self.0.validate()?;
        Ok(self.0)
    }
}
