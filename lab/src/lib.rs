//! Small self-contained scenes: experiments from the paper that the examples
//! print and the tests check.
//!
//! Most of them are **stability cases**: each
//! reproduces a method that the seed (Zheng et al. 2022, supplementary §2)
//! or the literature reports to fail and runs our method beside it
//! (`tests/stability_*.rs` assert the comparison, `examples/stability_table.rs`
//! prints it as a table):
//! - [`straight_muscle`]: insertions 20 % closer; without the contraction
//!   degree of freedom the muscle bends, with the Eq. 2 fit it contracts;
//! - [`extrapolation`]: pose-space strains at and beyond the joint limits,
//!   far from the example poses and under extrapolating weights, linear
//!   blending against log-Euclidean;
//! - [`hinge`]: a joint flexed 90° in one frame; undamped Newton against
//!   projected Newton with a line search and the carried warm start;
//! - [`inversion`]: inverted and collapsing starts; St. Venant–Kirchhoff
//!   against stable neo-Hookean;
//! - [`bent_bar`]: a fit whose target is bent 90°; the seed's geometric
//!   shape-modeling method ([`geometric_fit`], supplementary §2.2, Eq. 7)
//!   against the plastic-strain fit;
//! - [`sparse_markers`]: the seed's pose-space fit with sparse markers and a
//!   dense pull toward the neighbours' blend ([`marker_fit`],
//!   supplementary §2.1, Eq. 5) against our dense per-pose fit.
//!
//! # References
//! - Zheng, M., Wang, B., Huang, J., Barbič, J. (2022). Simulation of hand anatomy using medical imaging. ACM TOG 41(6), supplementary material.

pub mod bent_bar;
pub mod extrapolation;
pub mod geometric_fit;
pub mod hinge;
pub mod inversion;
pub mod marker_fit;
pub mod sparse_markers;
pub mod straight_muscle;

pub use bent_bar::{BentBar, BentBarOutcome, BentBarSetup};
pub use extrapolation::{FieldStats, StrainAudit};
pub use geometric_fit::{GeometricFit, GeometricSettings, StrainRange, geometric_shape_fit, polar_strains};
pub use hinge::{HingeJoint, HingeOutcome, JumpMethod};
pub use inversion::{InversionOutcome, InversionScene, InvertedStart};
pub use marker_fit::{Marker, MarkerFit, MarkerFitSettings, fit_to_markers};
pub use sparse_markers::{MarkerOutcome, MarkerScene, SparseMarkers};
pub use straight_muscle::{StraightMuscle, StraightMuscleFit, StraightMuscleOutcome, StraightMuscleRun};

use handsim::fibers::FiberError;
use handsim::fit::{BbwError, ContractionError, StrainFitError};
use handsim::model::fibers::HandleError;
use handsim::posespace::PoseSpaceError;
use handsim::solver::dirichlet::LinearSolveError;
use handsim::solver::{ProblemError, SolverError};

/// Why a scene could not be set up or run.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The quasistatic solve failed.
    #[error(transparent)]
    Solver(#[from] SolverError),
    /// The problem rejected the mesh, an attachment or the strains.
    #[error("problem: {0}")]
    Problem(#[from] ProblemError),
    /// A muscle's fiber field failed.
    #[error("fiber field: {0}")]
    Fiber(#[from] FiberError),
    /// The contraction handles could not be chosen.
    #[error("contraction handles: {0}")]
    Handles(#[from] HandleError),
    /// The bounded biharmonic basis failed.
    #[error("contraction basis: {0}")]
    Bbw(#[from] BbwError),
    /// The Eq. 2 contraction fit failed.
    #[error("contraction fit: {0}")]
    Contraction(#[from] ContractionError),
    /// The plastic-strain fit failed.
    #[error("strain fit: {0}")]
    StrainFit(#[from] StrainFitError),
    /// A sparse linear solve of a geometric fit failed.
    #[error("linear solve: {0}")]
    LinearSolve(#[from] LinearSolveError),
    /// The pose space failed.
    #[error("pose space: {0}")]
    PoseSpace(#[from] PoseSpaceError),
    /// A mesh, material or attachment of the scene is invalid.
    #[error("setup: {0}")]
    Setup(String),
}
