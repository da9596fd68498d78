//! Workspace root of ffhand. The crates live in `crates/`; this package owns the
//! workspace-level tests (`tests/`) and the criterion benchmarks (`benches/`).

pub use ffkin;
