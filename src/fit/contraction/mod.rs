//! The initial guess of a muscle in an example pose (the seed's
//! supplementary §1, Eq. 1 and Eq. 2): the contraction that,
//! at its static equilibrium, lets the muscle reach the bones.
//!
//! With the contraction strain $F_{p,t} = R_t\,\mathrm{diag}(a_t,1,1)\,R_t^T$ of
//! each tet ([`crate::fibers`]), the seed minimizes over the contraction and the
//! vertex positions $x$
//! $$\text{Eq. 1:}\quad \min_{a, x}\; \|L a\|^2 + c_1 E_{el}(a, x) + c_2 E_{att}(x),\qquad
//! \text{Eq. 2:}\quad \min_{\hat a, x}\; \|L U \hat a\|^2 + c_1 E_{el}(U\hat a, x) + c_2 E_{att}(x),$$
//! where $E_{el} = \sum_t V_t \det F_{p,t}\, \psi(F_t F_{p,t}^{-1})$ is the stable
//! neo-Hookean energy under the neutral rest shape, $E_{att}$ the
//! zero-rest-length springs from the muscle's origin and insertion vertices to
//! where the bones carry them in the pose, and $U$ the bounded biharmonic
//! basis of a few handle tets ([`bbw`]). Here $c_1 = 1$ (energies in
//! J), $c_2$ is in the springs' stiffnesses (N/m, [`muscle_pose`](mod@muscle_pose)), and
//! the smoothness term is $w\|La\|^2$ with $L$ the face-adjacency graph
//! Laplacian of the tets and $w = $ [`ContractionSettings::smoothness`]
//! $\cdot\,\mu \bar V$ (J; $\bar V$ the mean tet volume) — see
//! [`objective`](mod@objective) for the objective and its derivatives.
//!
//! **Newton's method on the joint unknowns** $(p, x)$, $p = \hat a$ (Eq. 2) or
//! $p = a$ (Eq. 1), from $p = 1$ (no contraction) and the given positions. Each
//! iteration assembles the gradient and the coupled Hessian — the $x$–$x$ block
//! per tet projected to PSD as the runtime solver does, the $x$–$p$ and $p$–$p$
//! blocks from the derivatives of the elastic energy in the contraction
//! ([`tet`]) — and solves for the step with a matrix kept
//! positive definite ([`step`]: a Schur complement onto the
//! few handles for Eq. 2, one sparse factorization of the whole system for
//! Eq. 1). Below a residual of [`ContractionSettings::exact_hessian_below`] it
//! tries the exact $x$–$x$ block, for quadratic convergence, and falls back to
//! the projected one when the exact system is not definite or its step needs
//! backtracking (as [`crate::solver::NewtonSolver`] does).
//!
//! **Step limit.** A Newton step that would change a contraction parameter by
//! more than [`ContractionSettings::max_relative_step`] of its value is scaled
//! down as a whole (it stays a descent direction): far from the solution the
//! quadratic model of the contraction is poor, and a long step into small
//! contractions costs many iterations to undo.
//!
//! **Line search and $a > 0$.** The contraction stays linear in $p$
//! ($a = U\hat a$, as in the seed), and $p$ is kept in the box
//! [`ContractionSettings::contraction_bounds`] by bound-constrained projected
//! Newton (Bertsekas 1982): a parameter at a bound whose gradient points out
//! of the box is held there for the step (its row and column left out of the
//! system), and the step is backtracked (halving) along the projection arc
//! $p(\alpha) = \mathrm{clamp}(p + \alpha d_p)$, $x(\alpha) = x + \alpha d_x$ until
//! the Armijo condition $J(\alpha) \le J + c\,(g_x^T \alpha d_x + g_p^T (p(\alpha) - p))$
//! holds. Steps that the box clamped and the parameters left at a bound are
//! counted ([`ContractionReport::clamped_steps`],
//! [`ContractionReport::params_at_bounds`]). With $U \ge 0$ and rows summing to
//! one (normalized bounded biharmonic weights) every $a_t$ lies between the
//! smallest and the largest $\hat a_j$, so the box on $\hat a$ bounds $a$;
//! and since $E_{el} \to \infty$ as $a_t \to 0^+$ (unless a tet collapses along
//! its fiber) the minimizer stays off the lower bound — a parameter at a
//! bound flags a pose the muscle cannot reach sensibly.
//!
//! **Convergence** when both relative residuals are at most
//! [`ContractionSettings::tolerance`]: $\|\nabla_x J\|_\infty / f_{ref}$ with the
//! runtime solver's force scale $f_{ref} = \overline{\mu V_t^{2/3}}$, and
//! $\max_j |\partial J/\partial p_j| / (\mu \sum_t U_{tj} V_t)$, the energy change
//! per unit contraction relative to the muscle volume the parameter governs.
//!
//! # References
//! - Zheng, M., Wang, B., Huang, J., Barbič, J. (2022). Simulation of hand anatomy using medical imaging. ACM TOG 41(6), supplementary material §1.
//! - Saito, S., Zhou, Z., Kavan, L. (2015). Computational bodybuilding: anatomically-based modeling of human bodies. ACM TOG 34(4).
//! - Wang, B., Matcuk, G., Barbič, J. (2021). Modeling of personalized anatomy using plastic strains. ACM TOG 40(2).
//! - Bertsekas, D. (1982). Projected Newton methods for optimization problems with simple constraints. SIAM J. Control Optim. 20(2).
//! - Nocedal, J., Wright, S. (2006). Numerical Optimization, 2nd ed., §3.1 (backtracking), §3.4 (modified Newton), §16.2 (Schur complement).

pub mod active_set;
pub mod bbw;
pub mod muscle_pose;
mod newton;
pub mod objective;
pub mod step;
pub mod tet;

use nalgebra::Vector3;

use crate::fem::{AttachmentSet, Material, Tet4Mesh};
use crate::fibers::field::FiberField;
use crate::fit::error::ContractionError;
use crate::solver::FillOrdering;
use bbw::ContractionBasis;
use newton::newton;
use objective::{ContractionObjective, ContractionSpace, ObjectiveParts};

/// Settings of the contraction fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContractionSettings {
    /// Smoothness weight $w$ as a multiple of $\mu \bar V$ (dimensionless). Default 1.
    pub smoothness: f64,
    /// Stop when both relative residuals (module docs) fall to this. Default 1e-6.
    pub tolerance: f64,
    /// Iteration cap. Default 100.
    pub max_iterations: usize,
    /// Armijo sufficient-decrease constant. Default 1e-4.
    pub armijo: f64,
    /// Step shrink factor per backtrack. Default 0.5.
    pub backtrack: f64,
    /// Backtracks before the line search counts as stalled. Default 40.
    pub max_backtracks: usize,
    /// Bounds of the contraction parameters (the box of the projected
    /// Newton; dimensionless). Default (0.1, 10).
    pub contraction_bounds: (f64, f64),
    /// Largest change of a contraction parameter in one step, relative to its
    /// value: a longer Newton step is scaled down as a whole. Default 0.5
    /// (without it, indefinite early steps on the hand send a handle to the
    /// lower bound and the fit takes 60 iterations to recover).
    pub max_relative_step: f64,
    /// Starting contraction of every parameter (dimensionless). Default 1 (rest).
    pub initial_contraction: f64,
    /// Below this residual, try the exact $x$–$x$ block (0 disables); after
    /// an exact system is found indefinite, only below a tenth of that
    /// residual. Default 0.1 (measured on the hand's muscles: 1e-2 leaves long
    /// linearly converging tails, 1 wastes factorizations far from the
    /// solution).
    pub exact_hessian_below: f64,
    /// Fill-reducing ordering of the $x$–$x$ block. Default [`FillOrdering::Amd`].
    pub ordering: FillOrdering,
}

impl Default for ContractionSettings {
    fn default() -> Self {
        Self {
            smoothness: 1.0,
            tolerance: 1e-6,
            max_iterations: 100,
            armijo: 1e-4,
            backtrack: 0.5,
            max_backtracks: 40,
            contraction_bounds: (0.1, 10.0),
            max_relative_step: 0.5,
            initial_contraction: 1.0,
            exact_hessian_below: 0.1,
            ordering: FillOrdering::Amd,
        }
    }
}

/// Wall-clock seconds of each stage of a fit.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContractionSeconds {
    /// Setup: the objective, the pattern, the symbolic analyses.
    pub setup: f64,
    /// Gradient and Hessian assembly.
    pub assembly: f64,
    /// Factorizations and solves of the Newton direction.
    pub direction: f64,
    /// Objective evaluations of the line search.
    pub line_search: f64,
    /// Whole fit.
    pub total: f64,
}

/// What one contraction fit did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ContractionReport {
    /// Newton steps taken.
    pub iterations: usize,
    /// Whether the tolerance was reached.
    pub converged: bool,
    /// Final $\|\nabla_x J\|_\infty / f_{ref}$.
    pub residual_x: f64,
    /// Final $\max_j |\partial J / \partial p_j| / (\mu \sum_t U_{tj} V_t)$.
    pub residual_p: f64,
    /// Final $\|\nabla_x J\|_\infty$, N.
    pub gradient_x_inf: f64,
    /// Final $\|\nabla_p J\|_\infty$, J.
    pub gradient_p_inf: f64,
    /// The larger relative residual before each step and at the end.
    pub residual_history: Vec<f64>,
    /// Final terms of the objective, J.
    pub objective: ObjectiveParts,
    /// Largest distance of an attached point from its target, m.
    pub attachment_residual_max: f64,
    /// Root-mean-square distance of the attached points from their targets, m.
    pub attachment_residual_rms: f64,
    /// Smallest and largest tet contraction $a_t$.
    pub contraction_range: (f64, f64),
    /// Tets with $\det F \le 0$ at the end.
    pub inverted_tets: usize,
    /// Contraction parameters (handles, or tets).
    pub n_params: usize,
    /// Stored values of the Cholesky factor.
    pub factor_nnz: usize,
    /// Newton steps scaled down by [`ContractionSettings::max_relative_step`].
    pub limited_steps: usize,
    /// Accepted steps that the contraction bounds clamped.
    pub clamped_steps: usize,
    /// Parameters at a bound at the end.
    pub params_at_bounds: usize,
    /// Line searches that found no acceptable step.
    pub line_search_stalls: usize,
    /// Factorizations that needed a diagonal shift (each retry counted).
    pub regularizations: usize,
    /// Steps whose Schur complement had to be made definite (Eq. 2).
    pub schur_modifications: usize,
    /// Newton directions that were not descent directions (replaced by a scaled gradient step).
    pub non_descent_steps: usize,
    /// Steps that used the exact $x$–$x$ block.
    pub exact_hessian_steps: usize,
    /// Exact systems found indefinite (then projected).
    pub exact_hessian_rejections: usize,
    /// Time split.
    pub seconds: ContractionSeconds,
}

/// The result of a contraction fit.
#[derive(Clone, Debug, PartialEq)]
pub struct ContractionFit {
    /// (n_params) the contraction parameters: $\hat a$ per handle (Eq. 2) or $a$ per tet (Eq. 1).
    pub params: Vec<f64>,
    /// (n_tets) the contraction $a_t$ of every tet.
    pub contraction: Vec<f64>,
    /// (n_vertices) the equilibrium positions, m: the initial guess of the muscle in the pose.
    pub positions: Vec<Vector3<f64>>,
    /// What the fit did.
    pub report: ContractionReport,
}

/// One muscle in one pose: what both equations share.
#[derive(Clone, Copy, Debug)]
pub struct ContractionProblem<'a> {
    /// Neutral rest mesh.
    pub mesh: &'a Tet4Mesh,
    /// The muscle's material.
    pub material: Material,
    /// Its fiber field (frames of the contraction strain).
    pub fiber: &'a FiberField,
    /// Springs from its attachment vertices to their targets in the pose.
    pub attachments: &'a AttachmentSet,
}

/// Eq. 2: the contraction in the subspace of `basis` ($a = U\hat a$), from
/// the positions `initial` (m).
pub fn fit_contraction(
    problem: &ContractionProblem<'_>,
    basis: &ContractionBasis,
    initial: &[Vector3<f64>],
    settings: &ContractionSettings,
) -> Result<ContractionFit, ContractionError> {
    newton(
        problem,
        ContractionSpace::Subspace(basis.tet_weights.clone()),
        initial,
        settings,
    )
}

/// Eq. 1: one contraction per tet, from the positions `initial` (m).
pub fn fit_contraction_per_tet(
    problem: &ContractionProblem<'_>,
    initial: &[Vector3<f64>],
    settings: &ContractionSettings,
) -> Result<ContractionFit, ContractionError> {
    newton(problem, ContractionSpace::PerTet, initial, settings)
}

impl ContractionProblem<'_> {
    /// The objective in `space` with the smoothness weight of `settings`
    /// ($w = $ [`ContractionSettings::smoothness`] $\cdot\,\mu \bar V$).
    pub fn objective(
        &self,
        space: ContractionSpace,
        settings: &ContractionSettings,
    ) -> Result<ContractionObjective, ContractionError> {
        let mesh = self.mesh;
        let mean_volume = mesh.total_volume() / mesh.n_tets().max(1) as f64;
        let weight = settings.smoothness * self.material.lame.mu * mean_volume;
        ContractionObjective::new(
            mesh,
            self.material,
            &self.fiber.fibers,
            self.attachments,
            space,
            weight,
            settings.ordering,
        )
    }
}
