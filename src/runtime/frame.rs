//! What a step gives back: the frame (bones, organ surfaces, tendons) and
//! its statistics.

use nalgebra::Isometry3;

use crate::record::{Frame, OrganFrame};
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
    /// Handing the frame to the recorder (0 without one).
    pub record: f64,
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
        self.record += b.record;
        self.total += b.total;
    }
}

/// What one step did: counters, not errors (STYLE).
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
    /// Whether the solve reached the tolerance.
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

/// The last step's output (read only).
#[derive(Clone, Debug, Default)]
pub struct RuntimeFrame {
    pub(super) frame: Frame,
    pub(super) pose: Pose,
    pub(super) clamp: ClampReport,
    pub(super) stats: StepStats,
    pub(super) report: NewtonReport,
}

impl RuntimeFrame {
    /// Frame index.
    pub fn index(&self) -> u64 {
        self.frame.index
    }

    /// Clock time of the pose, s.
    pub fn time(&self) -> f64 {
        self.stats.time
    }

    /// The pose solved for (clamped to the joint limits), radians.
    pub fn pose(&self) -> &Pose {
        &self.pose
    }

    /// What the joint limits clamped.
    pub fn clamp(&self) -> &ClampReport {
        &self.clamp
    }

    /// (n_bones) world-from-bone transforms, in [`crate::skeleton::HandSkeleton::bones`] order.
    pub fn bones(&self) -> &[Isometry3<f64>] {
        &self.frame.bones
    }

    /// (n_organs) organ surfaces (positions, normals, strain colour scalar),
    /// in [`super::Runtime::scene`]'s organ order (which names them and holds their triangles).
    pub fn organs(&self) -> &[OrganFrame] {
        &self.frame.organs
    }

    /// (n_tendons) material centreline of each tendon group, insertion first, m.
    pub fn tendons(&self) -> &[Vec<[f32; 3]>] {
        &self.frame.tendons
    }

    /// Step statistics.
    pub fn stats(&self) -> &StepStats {
        &self.stats
    }

    /// The Newton solve's full report.
    pub fn report(&self) -> &NewtonReport {
        &self.report
    }

    /// The frame as the recorder takes it.
    pub fn as_record_frame(&self) -> &Frame {
        &self.frame
    }
}
