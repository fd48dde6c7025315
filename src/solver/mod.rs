//! The quasistatic solver: total energy of a soft body, its parallel assembly
//! into a fixed sparsity pattern, a reusable faer sparse Cholesky, and
//! projected Newton with a backtracking line search.

pub mod cholesky;
pub mod dirichlet;
pub mod frozen;
pub mod newton;
mod newton_report;
mod newton_settings;
pub mod ordering;
pub mod pattern;
pub mod problem;
pub mod reuse;
pub mod tree_cholesky;

pub use cholesky::FactorPrecision;
pub use frozen::FrozenVertices;
pub use newton::{FactorReuse, NewtonReport, NewtonSettings, NewtonSolver, SolveSeconds, SolverError};
pub use ordering::FillOrdering;
pub use pattern::{HessianPattern, PatternError};
pub use problem::{AssemblyBuffers, ProblemError, QuasistaticProblem};
