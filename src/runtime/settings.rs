//! The runtime's settings (solver, body, clock) and its errors.

use crate::body::BodySettings;
use crate::model::AssetError;
use crate::posespace::PoseSpaceError;
use crate::solver::{FactorPrecision, NewtonSettings, ProblemError, SolverError};

/// Runtime settings.
#[derive(Clone, Debug, PartialEq)]
pub struct RuntimeSettings {
    /// How the organs attach to the bones and to each other. Default:
    /// [`BodySettings::default`] without contact rounds
    /// ([`BodySettings::contact_rounds`] = 0): two rounds cost 1.7× the
    /// Newton iterations for a held-out skin error 1 µm different (`cargo run
    /// --release -p handsim-lab --example speed_vs_accuracy`).
    pub body: BodySettings,
    /// The quasistatic solve. Default: [`NewtonSettings::default`] with
    /// tolerance 1e-2 ([`RuntimeSettings::TOLERANCE`]; the solver's is 1e-6),
    /// at most 100 iterations, and:
    /// - the exact Hessian from a solve's second step on, and again after a
    ///   step that lowered the residual ([`NewtonSettings::exact_hessian_below`]
    ///   infinite, [`NewtonSettings::exact_hessian_retry`] 1): on the hand it is
    ///   definite from a residual of about 1, where projected Newton creeps at
    ///   a rate of about 0.3 a step;
    /// - a projected first step ([`NewtonSettings::exact_first`] off): where
    ///   the bones just moved, the exact Hessian is mostly indefinite;
    /// - no factor reuse ([`crate::solver::FactorReuse`]) and no chord steps
    ///   ([`NewtonSettings::chord_window`] 0): most steps are exact ones that
    ///   factorize anyway, and a solve that ends on a chord step can stop far
    ///   from its equilibrium along a soft mode;
    /// - an `f32` factor ([`FactorPrecision::Single`]): a step needs a good
    ///   direction, not an exact one (the stopping test stays the `f64`
    ///   gradient); it takes the same iterations as `f64` in 28 % less time.
    ///
    /// Every converging tolerance gives the same held-out skin error (`cargo
    /// run --release -p handsim-lab --example speed_vs_accuracy`); 1e-2 keeps
    /// the example-pose shapes within 76 µm of their tight equilibria
    /// (`tests/runtime_examples.rs`), 1e-1 leaves them farther.
    pub newton: NewtonSettings,
    /// Extrapolate the warm start: add the last frame's correction of its
    /// carried start (the solved positions minus the carried ones, turned
    /// with the bones) to this frame's carried start, whole or half, where
    /// that lowers the energy ([`super::StepStats::extrapolation`]). The
    /// correction changes slowly along a smooth motion, so the solve starts
    /// nearer its equilibrium. Forgotten by [`super::Runtime::set_pose`],
    /// [`super::Runtime::set_pose_source`], [`super::Runtime::play`],
    /// [`super::Runtime::set_strain_source`] and [`super::Runtime::freeze`]
    /// (a correction would move the frozen tissue): an application that moves the
    /// hand continuously should give it a pose source once (a closure of
    /// the time, or a [`super::Motion`]) rather than a new pose every frame.
    /// (Kept across `set_pose`, it would end the pinch and key pinch solves
    /// of the example-pose sequence of `tests/runtime_examples.rs`, whose
    /// poses jump, just under the tolerance and far from their tight
    /// equilibria along soft modes.)
    /// Default true.
    pub extrapolate: bool,
    /// Frames per second of the clock (a step advances it by 1/fps), > 0. Default 30.
    pub fps: f64,
    /// The most pose substeps of a frame: a frame whose solve ends with
    /// inverted tets is solved again from the previous frame's state along
    /// the joint-space path to its pose in 2, then 4, ... equal substeps, up
    /// to this many, until it ends valid ([`super::StepStats::substeps`];
    /// 1: never). Default 8.
    pub max_substeps: usize,
    /// The world of the rigid objects (gravity, rapier sub-steps;
    /// [`super::objects`]).
    pub objects: super::objects::ObjectSettings,
}

impl RuntimeSettings {
    /// The runtime's default Newton tolerance, relative residual.
    pub const TOLERANCE: f64 = 1e-2;
}

impl Default for RuntimeSettings {
    fn default() -> Self {
        Self {
            body: BodySettings {
                contact_rounds: 0,
                ..Default::default()
            },
            newton: NewtonSettings {
                tolerance: Self::TOLERANCE,
                max_iterations: 100,
                reuse: crate::solver::FactorReuse::OFF,
                exact_hessian_below: f64::INFINITY,
                exact_hessian_retry: 1.0,
                exact_first: false,
                factor_precision: FactorPrecision::Single,
                ..Default::default()
            },
            extrapolate: true,
            fps: 30.0,
            max_substeps: 8,
            objects: Default::default(),
        }
    }
}

/// Why the runtime could not be built or could not step.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// The model's asset folder is invalid.
    #[error("loading the hand model: {0}")]
    Model(#[from] AssetError),
    /// The combined body could not be built.
    #[error("building the body: {0}")]
    Body(#[source] ProblemError),
    /// The solver could not be built for the body.
    #[error("building the solver: {0}")]
    Solver(#[source] SolverError),
    /// A setting is out of range.
    #[error("invalid setting {name} = {value}: {requirement}")]
    Settings {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        requirement: &'static str,
    },
    /// The strain source failed.
    #[error("frame {frame}: strain source: {source}")]
    StrainSource {
        /// Frame index.
        frame: u64,
        /// Why.
        #[source]
        source: PoseSpaceError,
    },
    /// The strain source gave strains the problem does not accept (count, not SPD).
    #[error("frame {frame}: plastic strains: {source}")]
    Strains {
        /// Frame index.
        frame: u64,
        /// Why.
        #[source]
        source: ProblemError,
    },
    /// The quasistatic solve failed (unrecoverably; slow convergence is
    /// only counted in the [`super::StepStats`]).
    #[error("frame {frame}: solve: {source}")]
    Solve {
        /// Frame index.
        frame: u64,
        /// Why.
        #[source]
        source: SolverError,
    },
}
