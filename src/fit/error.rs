//! Errors of the offline fit: each names the item and carries the numbers.

use crate::fibers::FiberError;
use crate::model::fibers::HandleError;
use crate::solver::dirichlet::LinearSolveError;

/// Why bounded biharmonic weights could not be computed.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum BbwError {
    /// The handles are unusable.
    #[error("handles: {0}")]
    Handles(#[from] HandleError),
    /// A connected piece of the mesh has no handle, so its weights are undefined.
    #[error("mesh piece {component} ({tets} tets) holds no handle")]
    Disconnected {
        /// Component label ([`crate::fem::topology::components`]).
        component: usize,
        /// Tets in that piece.
        tets: usize,
    },
    /// The active set kept changing.
    #[error(
        "active set for handle {handle} not converged after {iterations} iterations ({changes} vertices changed in the last)"
    )]
    NotConverged {
        /// Index of the handle (column of U).
        handle: usize,
        /// Iterations done.
        iterations: usize,
        /// Vertices whose state changed in the last iteration.
        changes: usize,
    },
    /// All weights vanish at a vertex, so they cannot be normalized.
    #[error("every weight is zero at vertex {vertex}: cannot normalize to a partition of unity")]
    ZeroSum {
        /// The vertex.
        vertex: usize,
    },
    /// A sparse solve failed.
    #[error("biharmonic solve: {0}")]
    Solve(#[from] LinearSolveError),
}

/// Why a contraction fit (the seed's Eq. 1 / Eq. 2) could not run.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ContractionError {
    /// An input has the wrong length.
    #[error("expected {expected} {what}, got {got}")]
    Count {
        /// What was given.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// The quasistatic problem rejected the strains or the attachments.
    #[error("problem: {0}")]
    Problem(#[from] crate::solver::ProblemError),
    /// An attachment cannot enter the Hessian pattern.
    #[error("pattern: {0}")]
    Pattern(#[from] crate::solver::PatternError),
    /// The symbolic Cholesky analysis failed.
    #[error("symbolic Cholesky analysis failed: {0}")]
    Symbolic(String),
    /// Even the largest diagonal shift did not make the Hessian factorizable.
    #[error("Cholesky factorization failed at (permuted) pivot {index} after {retries} diagonal shifts")]
    Factorization {
        /// Permuted index of the failing pivot.
        index: usize,
        /// Shifts tried.
        retries: usize,
    },
    /// The starting contraction lies outside the bounds.
    #[error("the starting contraction {value} lies outside the bounds [{min}, {max}]")]
    StartOutOfBounds {
        /// The starting value.
        value: f64,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// The objective or its gradient became NaN or infinite.
    #[error("non-finite {0} during the fit")]
    NonFinite(&'static str),
}

/// Why a plastic-strain fit could not run.
#[derive(Debug, thiserror::Error)]
pub enum StrainFitError {
    /// A per-tet array has the wrong length.
    #[error("expected {expected} {what}, got {got}")]
    Count {
        /// What was given.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// The target surface has no triangle, or the organ no boundary face.
    #[error("the {0} surface is empty")]
    EmptySurface(&'static str),
    /// The organ has no vertex to tie to a bone, so its equilibrium is not unique.
    #[error("organ '{organ}' has no vertex in an attachment region: its equilibrium is undetermined")]
    NoAttachment {
        /// The organ.
        organ: String,
    },
    /// An attachment region could not be found on the mesh.
    #[error("attachment regions of organ '{organ}': {source}")]
    Region {
        /// The organ.
        organ: String,
        /// Why.
        #[source]
        source: FiberError,
    },
    /// The equilibrium under the starting strains did not converge.
    #[error(
        "the equilibrium under the starting strains did not converge (residual {residual:.3e} after {iterations} Newton iterations)"
    )]
    StartNotConverged {
        /// Relative residual reached.
        residual: f64,
        /// Newton iterations.
        iterations: usize,
    },
    /// The problem could not be set up (mesh, strain, attachment).
    #[error(transparent)]
    Problem(#[from] crate::solver::ProblemError),
    /// The Newton solver or the Hessian factorization failed.
    #[error(transparent)]
    Solver(#[from] crate::solver::SolverError),
}

impl From<crate::fem::attachment::AttachmentError> for StrainFitError {
    fn from(e: crate::fem::attachment::AttachmentError) -> Self {
        Self::Problem(e.into())
    }
}
