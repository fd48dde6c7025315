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
    /// ([`BodySettings::contact_rounds`] = 0): the rounds cost 1.6× the
    /// iterations and changed the held-out skin error by 3 µm.
    pub body: BodySettings,
    /// The quasistatic solve. Default: [`NewtonSettings::default`] with
    /// tolerance 1e-2 ([`RuntimeSettings::TOLERANCE`], not the solver's 1e-6),
    /// at most 100 iterations, and a factorization per step (no
    /// [`crate::solver::FactorReuse`]: since the exact Hessian is tried from
    /// the second step, most steps factorize anyway, and the PCG solves that
    /// give up before a factorization cost more than they save; the first 40
    /// frames of the hand animation took 164 Newton iterations and 196
    /// factorizations without reuse against 175 and 163 plus 500 PCG
    /// iterations with it, 10 % less Newton time, median frame 410–418 ms
    /// against 450 ms, the slowest frame 606 ms against 1030 ms; session 8,
    /// `hand_animation -- --frames 40 --no-record --reuse off|on`,
    /// alternating). The runtime's fast default, chosen from the
    /// speed-against-accuracy chart (README): at the held-out poses every
    /// converging tolerance from 1e-6 to 1e-2 gives the same skin error (the
    /// level of detail sets it). Until session 13 it was 1e-3, because at
    /// 1e-2 a tight solve moved the example-pose shapes by up to 0.38 mm
    /// (`tests/runtime_examples.rs`); that was a loose piece of the envelope
    /// turning about an edge ([`crate::body::pieces`]). With it tied, a tight
    /// solve moves the 1e-2 shapes by at most 76 µm (the tripod, which ends
    /// at a residual of 1.4e-3 at either tolerance; 1e-3: 13 µm), and the
    /// whole demo takes 399 Newton iterations and 401 factorizations instead
    /// of 485 and 487 (session 13, `hand_animation -- --tolerance
    /// 1e-2|1e-3`, alternating: median frame 188–202 against 214–219 ms on a
    /// slow hour).
    /// The exact (unprojected) Hessian is tried from the second step of
    /// every solve on ([`NewtonSettings::exact_hessian_below`] infinite) and
    /// again after every step that lowered the residual when it was found
    /// indefinite ([`NewtonSettings::exact_hessian_retry`] 1), not only
    /// below a relative residual of 1e-2: on the hand animation it is
    /// definite from a residual of about 1 on, where projected Newton creeps
    /// at a rate of about 0.3 per step; the first 40 frames took 175 Newton
    /// iterations instead of 316, and 159 factorizations instead of 143
    /// (`examples/runtime_exact.rs`). Not at a solve's first step
    /// ([`NewtonSettings::exact_first`] off, since session 13): a frame
    /// starts where the bones just moved, and there the exact Hessian was
    /// indefinite at 22 of the 33 first steps it was tried at in the first
    /// 40 frames, a factorization wasted each; with the loose pieces tied,
    /// the whole demo at tolerance 1e-3 took 486 Newton iterations and 489
    /// factorizations with it off against 530 and 550 with it on. (Before
    /// the pieces were tied it stayed on: a piece's free turn left skin
    /// vertex 1577 up to 150 µm from the tight equilibrium of
    /// `tests/runtime_examples.rs` when the first step was projected.) No
    /// chord steps ([`NewtonSettings::chord_window`] 0; session 10): within 5
    /// tolerances they saved factorizations on the first 40 frames of the
    /// hand animation (162 instead of 177; 12 of the 147 steps were chord
    /// steps; `hand_animation -- --frames 40 --no-record --chord-window
    /// 0|5`), but a solve that ends on one may stop just under the tolerance
    /// far from its equilibrium along a soft mode, where a stale factor
    /// corrects little: in `tests/runtime_examples.rs` the key pinch then
    /// ended 245 µm (a skin vertex) from its tight equilibrium, against the
    /// 100 µm the test allows. The Cholesky factor is `f32`
    /// ([`FactorPrecision::Single`], since session 15): a Newton step needs a
    /// good direction, not an exact one, and the stopping test stays the
    /// `f64` gradient. On the hand animation the `f32` factor took the same
    /// 396 Newton iterations and 398 factorizations as the `f64` one, each
    /// factorization about a third quicker (README, Speed).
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
    /// (Kept across `set_pose`, the example-pose sequence of
    /// `tests/runtime_examples.rs`, whose poses jump, ended its pinch and key
    /// pinch solves just under the tolerance and 0.8 and 0.7 mm from their
    /// tight equilibria along soft modes, against at most 89 µm without.)
    /// Default true.
    pub extrapolate: bool,
    /// Frames per second of the clock (a step advances it by 1/fps), > 0. Default 30.
    pub fps: f64,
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
