//! Projected Newton's method for the quasistatic equilibrium
//! $\min_x E(x)$, i.e. $\nabla E(x) = 0$ (Teran et al. 2005; Smith et al. 2018).
//!
//! Each iteration assembles the gradient $g$ and the PSD-projected Hessian $H$,
//! factorizes $H$ with a sparse Cholesky whose symbolic analysis is reused,
//! solves $H d = -g$, and backtracks $x \leftarrow x + \alpha d$ from $\alpha = 1$
//! (halving) until the Armijo condition $E(x+\alpha d) \le E(x) + c\,\alpha\, g^T d$
//! holds. It stops when the relative gradient norm
//! $r = \|g\|_\infty / f_{ref}$ is at most the tolerance, with
//! $f_{ref} = \overline{\mu_e V_e^{2/3}}$ the force that strains a typical
//! element by 100 % (so $r$ is a strain-like, mesh-size-independent residual).
//! The solve starts from the given positions (warm start).
//!
//! Per-element projection makes $H$ PSD everywhere but is not the true Hessian,
//! so near a solution where element Hessians are indefinite (stretched or
//! compressed tissue) projected Newton converges only linearly. Close to the
//! solution ([`NewtonSettings::exact_hessian_below`]) the solver therefore tries
//! the exact Hessian, which is positive definite at a stable equilibrium, and
//! falls back to the projected one for the rest of the solve if its Cholesky
//! factorization fails (and for the next step if its step needs
//! backtracking); with [`NewtonSettings::exact_first`] a warm-started solve
//! whose previous solve ended on exact steps tries the exact Hessian first.
//! The convergence is then quadratic (tested).
//!
//! The Hessian is assembled only where a Newton step needs it: after a step
//! from a residual near the tolerance the solver first computes the energy
//! and gradient alone ([`QuasistaticProblem::assemble_gradient`]), so the
//! point where a solve converges costs no Hessian. Near convergence
//! ([`NewtonSettings::chord_window`]) a step may also reuse the factor it
//! kept: $K d = -g(x)$ with the last factor $K$ and the new gradient, the
//! chord method (Kelley 1995, §5.4), which converges linearly at a rate set
//! by how far $K$ is from the Hessian at $x$; each chord step must at least
//! halve the residual, or the next step is a Newton step.
//!
//! With [`FactorReuse`] the solver keeps its last Cholesky factor, across
//! steps and across solves, and solves a step's system by conjugate gradients
//! preconditioned with it ([`super::reuse`]), factorizing only when that
//! fails; the stopping test is unchanged.
//!
//! # References
//! - Teran, J., Sifakis, E., Irving, G., Fedkiw, R. (2005). Robust quasistatic finite elements and flesh simulation. SCA.
//! - Nocedal, J., Wright, S. (2006). Numerical Optimization, 2nd ed., §3.1 (backtracking line search).
//! - Dembo, R., Eisenstat, S., Steihaug, T. (1982). Inexact Newton methods. SIAM J. Numer. Anal. 19(2).
//! - Kelley, C. T. (1995). Iterative Methods for Linear and Nonlinear Equations. SIAM, §5.4 (the chord method).

use std::time::Instant;

use faer::Par;
use nalgebra::Vector3;

use super::cholesky::SparseCholesky;
pub use super::newton_report::{NewtonReport, SolveSeconds, SolverError};
pub use super::newton_settings::{FactorReuse, NewtonSettings};
use super::ordering::FillOrdering;
use super::pattern::HessianPattern;
use super::problem::{AssemblyBuffers, QuasistaticProblem};
use super::reuse::PcgWorkspace;

/// After a Newton step from a relative residual above this many tolerances
/// the Hessian is assembled with the gradient at once: a step reduces the
/// residual by at most about this much, so another Newton step will follow.
/// From below, the gradient comes first and the Hessian only when a Newton
/// step needs it (the solve may end there, or a chord step serve).
const EAGER_HESSIAN_ABOVE: f64 = 1e3;

/// A solve ends on a chord step only at this fraction of the tolerance.
const CHORD_END: f64 = 0.1;

mod directions;
use directions::{Modes, mode_of};

/// The Hessian a Newton step uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Mode {
    /// PSD-projected, shifted if its factorization needed it.
    Projected,
    /// Exact (unprojected), definite where it factorized.
    Exact,
    /// Exact plus $\delta\,\mathrm{diag}(|H|)$.
    Damped,
}

/// Projected Newton solver bound to one problem's pattern (mesh and
/// attachment topology); reuse it for every solve of that problem.
#[derive(Debug)]
pub struct NewtonSolver {
    /// Settings used by [`NewtonSolver::solve`].
    pub settings: NewtonSettings,
    pattern: HessianPattern,
    cholesky: SparseCholesky,
    buffers: AssemblyBuffers,
    grad: Vec<f64>,
    dir: Vec<f64>,
    trial: Vec<Vector3<f64>>,
    /// Whether the last solve converged with the exact Hessian in use (warm-start
    /// hint: the next solve then tries it first).
    last_exact: bool,
    /// The kind of Hessian whose factor `cholesky` holds (`None`: no valid factor).
    factor: Option<Mode>,
    /// The diagonal shift of the last projected factorization (0: none).
    projected_shift: f64,
    /// Whether `buffers` holds the Hessian at the current positions, and
    /// whether projected (`None`: only the gradient is current).
    hessian: Option<bool>,
    /// PCG vectors ([`FactorReuse`]).
    pcg: PcgWorkspace,
    /// (n_dofs) right-hand side $-g$ of PCG.
    rhs: Vec<f64>,
}

impl NewtonSolver {
    /// Builds the Hessian pattern and the symbolic factorization.
    pub fn new(problem: &QuasistaticProblem, settings: NewtonSettings) -> Result<Self, SolverError> {
        let build = |ordering| -> Result<(HessianPattern, SparseCholesky), SolverError> {
            let frozen = problem.frozen().map(|f| f.mask());
            let pattern = HessianPattern::with_frozen(&problem.mesh, &problem.attachments, frozen, ordering)?;
            let cholesky = SparseCholesky::new(&pattern, Par::Seq)?;
            Ok((pattern, cholesky))
        };
        let (pattern, cholesky) = match settings.ordering {
            FillOrdering::Auto => {
                // symbolic analyses are cheap next to the factorizations they decide
                let amd = build(FillOrdering::Amd)?;
                let rcm = build(FillOrdering::ReverseCuthillMcKee)?;
                if rcm.1.factor_nnz() < amd.1.factor_nnz() {
                    rcm
                } else {
                    amd
                }
            }
            ordering => build(ordering)?,
        };
        let cholesky = if settings.factorization_threads == 1 {
            cholesky
        } else {
            cholesky.tree_parallel(&pattern.col_ptr, &pattern.row_idx)
        }
        .with_precision(settings.factor_precision);
        let n = pattern.n_dofs;
        Ok(Self {
            settings,
            pattern,
            cholesky,
            buffers: AssemblyBuffers::default(),
            grad: vec![0.0; n],
            dir: vec![0.0; n],
            trial: Vec::new(),
            last_exact: false,
            factor: None,
            projected_shift: 0.0,
            hessian: None,
            pcg: PcgWorkspace::default(),
            rhs: Vec::with_capacity(n),
        })
    }

    /// The Hessian pattern.
    pub fn pattern(&self) -> &HessianPattern {
        &self.pattern
    }

    /// Stored values of the Cholesky factor (fill).
    pub fn factor_nnz(&self) -> usize {
        self.cholesky.factor_nnz()
    }

    /// Last assembled gradient, and the Hessian values of the last step that
    /// needed them (the solver assembles the Hessian only for a new factor or
    /// a PCG solve, not at the point where a solve converges).
    pub fn buffers(&self) -> &AssemblyBuffers {
        &self.buffers
    }

    /// Minimizes the problem's energy starting from `x` (warm start); `x` holds
    /// the result. The attachment topology must be the one the solver was built
    /// for (targets and stiffnesses may change).
    pub fn solve(&mut self, problem: &QuasistaticProblem, x: &mut [Vector3<f64>]) -> Result<NewtonReport, SolverError> {
        self.run(&mut Fixed(problem), x)
    }

    /// Like [`NewtonSolver::solve`], for attachments that depend on where the
    /// tissue is: after every accepted Newton step, `refresh` may move
    /// attachment targets, sliding directions, contact planes and stiffnesses
    /// (not the topology) for the new positions, and the next step minimizes
    /// the refreshed energy. This is how a spring to a curve (a tendon sheath)
    /// or to a curved surface (a bone) is linearized at every step rather than
    /// once per frame: the solve ends where the gradient of the refreshed
    /// energy vanishes, so at an equilibrium of the curved constraint. Each
    /// refresh changes the energy, so the line search compares energies of the
    /// same refreshed problem only.
    pub fn solve_with<F>(
        &mut self,
        problem: &mut QuasistaticProblem,
        x: &mut [Vector3<f64>],
        refresh: F,
    ) -> Result<NewtonReport, SolverError>
    where
        F: FnMut(&mut QuasistaticProblem, &[Vector3<f64>]),
    {
        self.run(&mut Refreshed { problem, refresh }, x)
    }

    fn run<P: Problem>(&mut self, access: &mut P, x: &mut [Vector3<f64>]) -> Result<NewtonReport, SolverError> {
        let start = Instant::now();
        let nv = access.problem().mesh.n_vertices();
        if x.len() != nv {
            return Err(SolverError::Dimension {
                expected: nv,
                got: x.len(),
            });
        }
        self.pattern
            .check_topology(
                &access.problem().mesh,
                &access.problem().attachments,
                access.problem().frozen(),
            )
            .map_err(SolverError::Topology)?;
        let s = self.settings;
        let f_ref = access.problem().force_scale();
        let mut report = NewtonReport::default();
        // exact Hessian first when asked and the previous solve ended close to here
        let exact_allowed = s.exact_hessian_below > 0.0;
        // the exact Hessian is tried below this residual; an indefinite one
        // lowers it tenfold (closer to a stable minimum it is definite)
        let mut exact_below = s.exact_hessian_below;
        let mut project = !(exact_allowed && s.exact_first && self.last_exact);
        // Some(δ): damped exact Hessian, after projected Newton stalled
        let mut damping: Option<f64> = None;
        // the Hessian with the gradient where a Newton step will follow (a solve's
        // start; after a step from a residual too large to end on or near the
        // tolerance), else the gradient alone, and the Hessian only if needed
        let mut energy = self.assemble(access.problem(), x, Some(project), &mut report)?;
        // the residual before the last step when it was a chord step
        let mut chord_from: Option<f64> = None;
        loop {
            let g_inf = self.gradient_inf();
            report.residual_inf = g_inf;
            report.residual = g_inf / f_ref;
            report.residual_history.push(report.residual);
            report.energy = energy;
            // a solve ends on a chord step only a decade below the tolerance: a
            // stale factor corrects soft modes little, which the residual hides
            let tolerance = match chord_from {
                Some(_) => CHORD_END * s.tolerance,
                None => s.tolerance,
            };
            if report.residual <= tolerance {
                report.converged = true;
                break;
            }
            if report.iterations >= s.max_iterations {
                break;
            }
            // a chord step where one may serve, unless the last one did not halve the residual
            let chord_stalled = chord_from.take().is_some_and(|r| report.residual > 0.5 * r);
            if !chord_stalled
                && self.factor.is_some()
                && report.residual <= s.chord_window * s.tolerance
                && self.chord_step(access, x, &mut energy, &mut report)?
            {
                chord_from = Some(report.residual);
                continue;
            }
            let h = &report.residual_history;
            if damping.is_none()
                && project
                && s.stall_damping > 0.0
                && h.len() > 5
                && h[h.len() - 1] > 0.5 * h[h.len() - 6]
            {
                damping = Some(s.stall_damping);
                project = false;
            }
            // Newton direction: PCG with the kept factor, else a fresh factorization
            let mut may_reuse = s.reuse.enabled;
            let (accepted, reused) = loop {
                if self.hessian != Some(project) {
                    energy = self.assemble(access.problem(), x, Some(project), &mut report)?;
                }
                let reused = may_reuse && self.pcg_direction(mode_of(project, damping), damping, &mut report);
                if !reused {
                    self.factorize(
                        access.problem(),
                        x,
                        Modes {
                            project: &mut project,
                            damping: &mut damping,
                            exact_below: &mut exact_below,
                        },
                        &mut energy,
                        &mut report,
                    )?;
                    self.factor_direction(&mut report);
                }
                let mut slope = self.slope();
                if slope.is_nan() || slope >= 0.0 {
                    if reused {
                        report.reuse_failures += 1;
                        may_reuse = false;
                        continue;
                    }
                    // fall back to gradient descent scaled by the largest stiffness (N/m)
                    report.non_descent_steps += 1;
                    let values = self.buffers.values();
                    let k = self
                        .pattern
                        .diagonal
                        .iter()
                        .map(|&d| values[d as usize].abs())
                        .fold(0.0f64, f64::max)
                        .max(f64::MIN_POSITIVE);
                    self.dir.iter_mut().zip(&self.grad).for_each(|(d, g)| *d = -g / k);
                    slope = -self.grad.iter().map(|g| g * g).sum::<f64>() / k;
                }
                let accepted = self.line_search(access.problem(), x, energy, slope, &mut report);
                if accepted.is_none() && reused {
                    // the inexact direction may be the trouble: retry with a factorization
                    report.reuse_failures += 1;
                    may_reuse = false;
                    continue;
                }
                break (accepted, reused);
            };
            match mode_of(project, damping) {
                Mode::Damped => report.damped_steps += 1,
                Mode::Exact => report.exact_hessian_steps += 1,
                Mode::Projected => {}
            }
            report.pcg_steps += usize::from(reused);
            report.iterations += 1;
            match accepted {
                Some(alpha) => {
                    x.copy_from_slice(&self.trial);
                    access.refresh(x);
                    // an exact step that needed backtracking: its quadratic model is not
                    // trustworthy here, so project on the next step (and retry exact later)
                    let exact_backtracked = !project && alpha < 1.0;
                    project = !(exact_allowed && !exact_backtracked && report.residual < exact_below);
                    if let Some(delta) = damping.as_mut() {
                        *delta = if alpha < 1.0 {
                            *delta * 10.0
                        } else {
                            (*delta / 3.0).max(1e-8)
                        };
                        project = false;
                    }
                    let hessian = (report.residual > EAGER_HESSIAN_ABOVE * s.tolerance).then_some(project);
                    energy = self.assemble(access.problem(), x, hessian, &mut report)?;
                }
                None => {
                    report.line_search_stalls += 1;
                    break;
                }
            }
        }
        self.last_exact = report.converged && !project;
        report.inverted_tets = access.problem().count_inverted(x);
        report.seconds.total = start.elapsed().as_secs_f64();
        Ok(report)
    }

    fn gradient_inf(&self) -> f64 {
        self.grad.iter().fold(0.0f64, |m, g| m.max(g.abs()))
    }

    /// Energy and gradient at `x`, with the Hessian (projected when
    /// `Some(true)`) or, for `None`, without it.
    fn assemble(
        &mut self,
        problem: &QuasistaticProblem,
        x: &[Vector3<f64>],
        hessian: Option<bool>,
        report: &mut NewtonReport,
    ) -> Result<f64, SolverError> {
        let t = Instant::now();
        let energy = match hessian {
            Some(project) => problem.assemble(x, &self.pattern, project, &mut self.buffers),
            None => problem.assemble_gradient(x, &mut self.buffers),
        };
        self.pattern.to_permuted(self.buffers.gradient(), &mut self.grad);
        self.hessian = hessian;
        report.seconds.assembly += t.elapsed().as_secs_f64();
        if !energy.is_finite() {
            return Err(SolverError::NonFinite("energy"));
        }
        Ok(energy)
    }

    /// $-K^{-1} g$ into `self.dir`, with the factor `self.cholesky` holds.
    fn factor_direction(&mut self, report: &mut NewtonReport) {
        let t = Instant::now();
        self.dir.iter_mut().zip(&self.grad).for_each(|(d, g)| *d = -g);
        self.cholesky.solve_in_place(&mut self.dir);
        report.seconds.solve += t.elapsed().as_secs_f64();
    }

    /// $g^T d$ of the current direction (negative: a descent direction).
    fn slope(&self) -> f64 {
        self.dir.iter().zip(&self.grad).map(|(d, g)| d * g).sum()
    }

    /// Backtracking line search along `self.dir` (timed into `report`); on
    /// success the accepted positions are in `self.trial` and the step
    /// length is returned.
    fn line_search(
        &mut self,
        problem: &QuasistaticProblem,
        x: &[Vector3<f64>],
        energy: f64,
        slope: f64,
        report: &mut NewtonReport,
    ) -> Option<f64> {
        let t = Instant::now();
        let accepted = self.backtrack(problem, x, energy, slope);
        report.seconds.line_search += t.elapsed().as_secs_f64();
        accepted
    }

    fn backtrack(&mut self, problem: &QuasistaticProblem, x: &[Vector3<f64>], energy: f64, slope: f64) -> Option<f64> {
        let s = self.settings;
        // energy differences below this are rounding noise
        let noise = 1e3 * f64::EPSILON * (energy.abs() + problem.force_scale() * 1e-3);
        let mut alpha = 1.0;
        self.trial.resize(x.len(), Vector3::zeros());
        for _ in 0..=s.max_backtracks {
            for (v, (xt, xv)) in self.trial.iter_mut().zip(x).enumerate() {
                let p = 3 * self.pattern.vertex_perm[v] as usize;
                *xt = xv + Vector3::new(self.dir[p], self.dir[p + 1], self.dir[p + 2]) * alpha;
            }
            // predicted decrease of the full step at round-off level: take it
            if alpha == 1.0 && -slope <= noise {
                return Some(alpha);
            }
            let e = problem.energy(&self.trial);
            if e.is_finite() && (!s.line_search || e <= energy + s.armijo * alpha * slope + noise) {
                return Some(alpha);
            }
            alpha *= s.backtrack;
        }
        None
    }
}

/// A problem as the Newton loop sees it: fixed, or refreshed after each step.
trait Problem {
    fn problem(&self) -> &QuasistaticProblem;
    fn refresh(&mut self, x: &[Vector3<f64>]);
}

struct Fixed<'a>(&'a QuasistaticProblem);

impl Problem for Fixed<'_> {
    fn problem(&self) -> &QuasistaticProblem {
        self.0
    }
    fn refresh(&mut self, _x: &[Vector3<f64>]) {}
}

struct Refreshed<'a, F> {
    problem: &'a mut QuasistaticProblem,
    refresh: F,
}

impl<F: FnMut(&mut QuasistaticProblem, &[Vector3<f64>])> Problem for Refreshed<'_, F> {
    fn problem(&self) -> &QuasistaticProblem {
        self.problem
    }
    fn refresh(&mut self, x: &[Vector3<f64>]) {
        (self.refresh)(self.problem, x);
    }
}
