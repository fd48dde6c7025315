//! Settings, per-iteration records and the report of the plastic-strain
//! fit ([`crate::fit::strain`]).

use nalgebra::Vector3;

use crate::fem::PlasticStrain;
use crate::geometry::SurfaceError;
use crate::solver::NewtonSettings;

/// Settings of the strain fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StrainFitSettings {
    /// $\lambda_s$, the weight of $\frac12\|L\theta\|^2_V$ at the end of the
    /// fit, m² (the data term is half a mean squared distance). Default
    /// 1e-6 m²: a unit of squared umbrella Laplacian costs as much as a 1 mm
    /// mean squared distance.
    pub smoothness: f64,
    /// $\lambda_s$ at the start, m². The fit starts stiff and lowers
    /// $\lambda_s$ by [`Self::smoothness_step`] whenever a correspondence update
    /// no longer improves the surface error, down to [`Self::smoothness`]
    /// (the stiffness schedule of non-rigid ICP, Amberg et al. 2007): a stiff
    /// start keeps early, wrong correspondences from pulling the strains
    /// into a rough local minimum. Default 1e-4 m².
    pub initial_smoothness: f64,
    /// Factor of each lowering of $\lambda_s$. Default 0.1.
    pub smoothness_step: f64,
    /// $\gamma$, the weight of $\frac12\|\theta - \theta^0\|^2_V$, m². Default 0.
    pub anchor: f64,
    /// $\tau$, the point-to-point share of the distance metric (0: point to
    /// plane, 1: point to point). Default 0.01 (on the spindle test, 0.01
    /// reaches a 0.019 mm mean error in 10 correspondence updates, 0.1 and 1
    /// need more than 20 for 0.022 mm; 0 lets the surface drift).
    pub tangential_weight: f64,
    /// $\rho$, the share of the reverse (target to organ) correspondences in
    /// the data term ([`crate::fit::strain::objective`]); 0 fits one way only. Default 0.5.
    pub reverse_share: f64,
    /// Correspondence updates at most. Default 30.
    pub outer_iterations: usize,
    /// Gauss–Newton steps per correspondence set at most. Default 3.
    pub inner_iterations: usize,
    /// Conjugate-gradient iterations per step at most. Default 100.
    pub cg_iterations: usize,
    /// CG stops at this relative residual. Default 1e-3.
    pub cg_tolerance: f64,
    /// Initial Levenberg–Marquardt damping relative to the Gauss–Newton
    /// matrix's Rayleigh quotient along the gradient. Default 1e-3.
    pub damping: f64,
    /// Backtracks of the line search before a step is given up. Default 8.
    pub max_backtracks: usize,
    /// Largest change of one tet's $\log F_p$ in one step (Frobenius norm):
    /// longer steps are shortened to it (a trust region in strain space).
    /// Default 0.1.
    pub max_step: f64,
    /// Smallest and largest eigenvalue allowed for $F_p$. Default (1/3, 3).
    pub stretch_range: (f64, f64),
    /// Stop when the mean surface error (the mean of both directions) is at
    /// most this, m. Default 1e-6.
    pub tolerance: f64,
    /// Stop when an outer iteration lowers that error by less than this
    /// fraction (and ends a correspondence set's steps when a step lowers
    /// the objective by less than this fraction). Default 5e-3.
    pub relative_decrease: f64,
    /// Newton settings of the equilibrium solves. Default: tolerance 1e-8,
    /// 100 iterations at most, otherwise [`NewtonSettings::default`].
    pub newton: NewtonSettings,
}

impl Default for StrainFitSettings {
    fn default() -> Self {
        Self {
            smoothness: 1e-6,
            initial_smoothness: 1e-4,
            smoothness_step: 0.1,
            anchor: 0.0,
            tangential_weight: 0.01,
            reverse_share: 0.5,
            outer_iterations: 30,
            inner_iterations: 3,
            cg_iterations: 100,
            cg_tolerance: 1e-3,
            damping: 1e-3,
            max_backtracks: 8,
            max_step: 0.1,
            stretch_range: (1.0 / 3.0, 3.0),
            tolerance: 1e-6,
            relative_decrease: 5e-3,
            newton: NewtonSettings {
                tolerance: 1e-8,
                max_iterations: 100,
                ..NewtonSettings::default()
            },
        }
    }
}

/// What one outer (correspondence) iteration did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct OuterIteration {
    /// Surface error, organ to target, when this iteration's correspondences were found (before its steps).
    pub error: SurfaceError,
    /// Surface error, target to organ, likewise.
    pub reverse_error: SurfaceError,
    /// Objective after its steps.
    pub objective: f64,
    /// Accepted Gauss–Newton steps.
    pub steps: usize,
    /// CG iterations.
    pub cg_iterations: usize,
    /// $\lambda_s$ used, m².
    pub smoothness: f64,
    /// Wall time since the fit started, s.
    pub elapsed: f64,
}

/// Wall-clock seconds of each part of a fit.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StrainFitSeconds {
    /// Equilibrium solves (the start and every line-search trial).
    pub equilibrium: f64,
    /// Hessian factorizations and strain blocks.
    pub linearization: f64,
    /// Conjugate gradients.
    pub cg: f64,
    /// Closest points.
    pub correspondences: f64,
    /// Whole fit.
    pub total: f64,
}

/// What a fit did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StrainFitReport {
    /// Outer (correspondence) iterations.
    pub outer_iterations: usize,
    /// Accepted Gauss–Newton steps.
    pub steps: usize,
    /// Line-search trials rejected (backtracks and failed equilibria).
    pub rejected_trials: usize,
    /// Steps given up after all backtracks.
    pub stalls: usize,
    /// CG iterations over all steps.
    pub cg_iterations: usize,
    /// Equilibrium solves and their Newton iterations.
    pub equilibrium_solves: usize,
    /// Newton iterations over all equilibrium solves.
    pub newton_iterations: usize,
    /// Linearizations whose exact Hessian was indefinite (projected instead).
    pub projected_hessians: usize,
    /// Surface error of the starting strains' equilibrium: distances of the
    /// organ's surface vertices to the target.
    pub error_before: SurfaceError,
    /// The same for the fitted equilibrium.
    pub error_after: SurfaceError,
    /// Distances of the target's vertices to the organ's surface at the start.
    pub reverse_error_before: SurfaceError,
    /// The same for the fitted equilibrium.
    pub reverse_error_after: SurfaceError,
    /// Objective at the start and at the end (last correspondences).
    pub objective: (f64, f64),
    /// Tets whose strain was clamped by the stretch range at least once.
    pub clamped_tets: usize,
    /// Tets at a stretch bound at the end.
    pub tets_at_bound: usize,
    /// Smallest and largest eigenvalue of the fitted strains.
    pub stretch_extremes: (f64, f64),
    /// Inverted tets at the fitted equilibrium.
    pub inverted_tets: usize,
    /// Whether the tolerance or the relative-decrease criterion stopped the fit.
    pub converged: bool,
    /// Per outer iteration.
    pub history: Vec<OuterIteration>,
    /// Time split.
    pub seconds: StrainFitSeconds,
}

/// The fitted strains, their equilibrium and the report.
#[derive(Clone, Debug)]
pub struct StrainFit {
    /// (n_tets) fitted plastic strains, SPD.
    pub strains: Vec<PlasticStrain>,
    /// (n_vertices) the equilibrium under them, m.
    pub positions: Vec<Vector3<f64>>,
    /// What the fit did.
    pub report: StrainFitReport,
}
