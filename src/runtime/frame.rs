//! What a step gives back: the frame (bones, organ surfaces, tendon paths,
//! fiber arrows) with its statistics, in glam types ([`crate::math`]).
//!
//! The frame is the runtime's one output: an app reads it, and a recorder
//! ([`crate::record::Recorder`]) consumes it as it is, with the static
//! [`super::SceneDescription`] that names its arrays.

use glam::{DAffine3, Vec3};

use crate::skeleton::{ClampReport, Pose};
use crate::solver::{NewtonReport, SolveSeconds};

/// Wall-clock seconds of each stage of a step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepSeconds {
    /// Pose source and skeleton (clamping, kinematics, rapier).
    pub pose: f64,
    /// Strain source and setting the problem's strains.
    pub strains: f64,
    /// Moving the attachment targets and re-seating the sheaths.
    pub bones: f64,
    /// The Newton solve, with its own split.
    pub solve: SolveSeconds,
    /// Building the frame (surfaces, normals, colours, centrelines).
    pub frame: f64,
    /// The whole step.
    pub total: f64,
}

impl std::ops::AddAssign for StepSeconds {
    /// Sums every stage (many frames' steps: where the time goes).
    fn add_assign(&mut self, b: Self) {
        self.pose += b.pose;
        self.strains += b.strains;
        self.bones += b.bones;
        self.solve += b.solve;
        self.frame += b.frame;
        self.total += b.total;
    }
}

/// What one step did: counters, not errors. A step's anomalies (clamped
/// joints and strains, line-search stalls, inverted tets, a solve that did
/// not converge) are counted here; `Err` is for a step that could not run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepStats {
    /// Frame index (0 for the first step).
    pub frame: u64,
    /// Clock time of the pose, s.
    pub time: f64,
    /// Time split.
    pub seconds: StepSeconds,
    /// Newton iterations.
    pub newton_iterations: usize,
    /// Final relative residual $\|g\|_\infty / f_{ref}$.
    pub residual: f64,
    /// Whether the solve reached the tolerance **and** left no tet inverted.
    /// A solve that ends with inverted tets is a failed frame, whatever its
    /// residual: its tissue is not a valid state.
    pub converged: bool,
    /// Final total energy, J.
    pub energy: f64,
    /// Joint angles clamped to their limits.
    pub clamped_joints: usize,
    /// Tets whose interpolated strain was clamped by the strain source.
    pub clamped_strains: usize,
    /// Largest eigenvalue ratio of an interpolated strain (before clamping).
    pub max_strain_ratio: f64,
    /// Line searches that found no acceptable step.
    pub line_search_stalls: usize,
    /// Tets with $\det F \le 0$ after the solve.
    pub inverted_tets: usize,
    /// Solves along the path from the previous frame's pose that the frame
    /// took: 1 when its pose was reached in one, more when the first try
    /// ended with inverted tets and the pose change was subdivided
    /// ([`super::RuntimeSettings::max_substeps`]). The first try is not
    /// counted then; its Newton iterations are.
    pub substeps: usize,
    /// Skin points pressed against other skin after the solve: the
    /// self-contact springs in compression
    /// ([`crate::body::HandBody::skin_contacts`]).
    pub skin_contacts: usize,
    /// Skin points pressed against the objects after the solve
    /// ([`crate::body::object_contact`]).
    pub object_contacts: usize,
    /// The deepest skin point inside an object after the solve, m.
    pub object_depth: f64,
    /// Numeric Cholesky factorizations of the solve (every attempt).
    pub factorizations: usize,
    /// PCG iterations of the solve ([`crate::solver::FactorReuse`]).
    pub cg_iterations: usize,
    /// Chord steps of the solve, counted in `newton_iterations` too
    /// ([`crate::solver::NewtonSettings::chord_window`]).
    pub chord_steps: usize,
    /// Fraction of the last frame's correction added to the warm start
    /// ([`super::RuntimeSettings::extrapolate`]): 1, ½, or 0 where neither
    /// lowered the energy (or nothing was extrapolated).
    pub extrapolation: f64,
}

impl StepStats {
    /// The statistics of a solve alone (a scene that is not the runtime's:
    /// no pose, strain source or warm start), at frame `frame`, time `time`.
    pub fn from_report(frame: u64, time: f64, report: &NewtonReport) -> Self {
        Self {
            frame,
            time,
            seconds: StepSeconds {
                solve: report.seconds,
                total: report.seconds.total,
                ..StepSeconds::default()
            },
            newton_iterations: report.iterations,
            residual: report.residual,
            converged: report.converged && report.inverted_tets == 0,
            energy: report.energy,
            line_search_stalls: report.line_search_stalls,
            inverted_tets: report.inverted_tets,
            substeps: 1,
            factorizations: report.factorizations,
            cg_iterations: report.cg_iterations,
            chord_steps: report.chord_steps,
            ..Self::default()
        }
    }

    /// `(name, value)` of the statistics a recording plots, in plot order;
    /// the names are the rerun entity names under `stats/` and the JSON keys
    /// of the MCAP `/stats` messages.
    pub fn named(&self) -> [(&'static str, f64); 12] {
        [
            ("newton_iterations", self.newton_iterations as f64),
            ("residual", self.residual),
            ("solve_ms", self.seconds.solve.total * 1e3),
            ("step_ms", self.seconds.total * 1e3),
            ("energy", self.energy),
            ("inverted_tets", self.inverted_tets as f64),
            ("substeps", self.substeps as f64),
            ("skin_contacts", self.skin_contacts as f64),
            ("line_search_stalls", self.line_search_stalls as f64),
            ("clamped_strains", self.clamped_strains as f64),
            ("clamped_joints", self.clamped_joints as f64),
            ("converged", if self.converged { 1.0 } else { 0.0 }),
        ]
    }
}

/// One organ's surface in one frame (arrays of the
/// [`super::OrganSurface::n_vertices`] of the scene description).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OrganFrame {
    /// (n_vertices) surface vertex positions, m.
    pub positions: Vec<Vec3>,
    /// (n_vertices) unit vertex normals (area-weighted).
    pub normals: Vec<Vec3>,
    /// (n_vertices) colour scalar: the elastic strain magnitude
    /// ([`super::output`]), dimensionless.
    pub strain: Vec<f32>,
}

/// One muscle's fiber arrows in one frame ([`super::output::FiberSamples`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FiberArrows {
    /// Arrow tails, m.
    pub origins: Vec<Vec3>,
    /// Arrow vectors (tail to head), m.
    pub vectors: Vec<Vec3>,
}

/// One step's output. Its arrays follow the order of the runtime's
/// [`super::SceneDescription`] ([`super::Runtime::scene`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Frame {
    /// Frame index since the runtime was built (the `frame` timeline).
    pub index: u64,
    /// Clock time of the pose, s (restarts at 0 with [`super::Runtime::play`]).
    pub time: f64,
    /// Simulated time since the runtime was built, s: `index / fps` (the
    /// `sim_time` timeline of a recording).
    pub sim_time: f64,
    /// The pose solved for (clamped to the joint limits), radians.
    pub pose: Pose,
    /// What the joint limits clamped.
    pub clamp: ClampReport,
    /// (n_bones) world-from-bone transforms, in
    /// [`crate::skeleton::HandSkeleton::bones`] order.
    pub bones: Vec<DAffine3>,
    /// (n_organs) organ surfaces.
    pub organs: Vec<OrganFrame>,
    /// (n_tendons) material centreline of each tendon group, insertion first, m.
    pub tendons: Vec<Vec<Vec3>>,
    /// (n_fibers) fiber arrows of each muscle that has them.
    pub fibers: Vec<FiberArrows>,
    /// (n_objects) what the skin does to each object of the world, in
    /// [`super::SceneDescription::objects`] order.
    pub objects: Vec<super::objects::ObjectFrame>,
    /// Step statistics.
    pub stats: StepStats,
    /// The Newton solve's full report.
    pub report: NewtonReport,
}
