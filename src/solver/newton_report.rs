//! What a Newton solve reports, and why one cannot proceed.

use super::cholesky::{FactorizationError, SymbolicError};

/// Wall-clock seconds spent in each stage of a solve.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SolveSeconds {
    /// Gradient and Hessian assembly.
    pub assembly: f64,
    /// Numeric Cholesky factorization (with retries).
    pub factorization: f64,
    /// Triangular solves (and the PCG solves of [`super::FactorReuse`]).
    pub solve: f64,
    /// Energy evaluations of the line search.
    pub line_search: f64,
    /// Whole solve.
    pub total: f64,
}

impl std::ops::AddAssign for SolveSeconds {
    /// Sums every stage (a solve continued, or many frames' solves).
    fn add_assign(&mut self, b: Self) {
        self.assembly += b.assembly;
        self.factorization += b.factorization;
        self.solve += b.solve;
        self.line_search += b.line_search;
        self.total += b.total;
    }
}

/// What one quasistatic solve did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NewtonReport {
    /// Newton steps taken.
    pub iterations: usize,
    /// Whether the tolerance was reached.
    pub converged: bool,
    /// Final relative gradient norm $\|g\|_\infty / f_{ref}$.
    pub residual: f64,
    /// Final $\|g\|_\infty$, N.
    pub residual_inf: f64,
    /// Relative residual before each step and at the end (length iterations + 1).
    pub residual_history: Vec<f64>,
    /// Final total energy, J.
    pub energy: f64,
    /// Time split.
    pub seconds: SolveSeconds,
    /// Line searches that found no acceptable step.
    pub line_search_stalls: usize,
    /// Factorizations that needed a diagonal shift (each retry counted).
    pub regularizations: usize,
    /// Newton directions that were not descent directions (replaced by $-g$).
    pub non_descent_steps: usize,
    /// Tets with $\det F \le 0$ at the end.
    pub inverted_tets: usize,
    /// Newton steps that used the exact (unprojected) Hessian.
    pub exact_hessian_steps: usize,
    /// Exact Hessians found indefinite (then projected).
    pub exact_hessian_rejections: usize,
    /// Steps with the damped exact Hessian (after projected Newton stalled).
    pub damped_steps: usize,
    /// Numeric Cholesky factorizations, every attempt counted (shifted
    /// retries, indefinite exact Hessians, damping increases).
    pub factorizations: usize,
    /// Newton steps whose direction came from PCG with a kept factor
    /// ([`super::FactorReuse`]).
    pub pcg_steps: usize,
    /// PCG iterations, of kept and of abandoned solves.
    pub cg_iterations: usize,
    /// PCG solves abandoned for a refactorization (no convergence within the
    /// cap, non-positive curvature, not a descent direction, or no step
    /// along it).
    pub reuse_failures: usize,
    /// Chord steps: steps solved with the kept factor and the new gradient
    /// only, near convergence ([`super::NewtonSettings::chord_window`]);
    /// counted in `iterations` too.
    pub chord_steps: usize,
}

impl NewtonReport {
    /// Appends `next`, a solve that continued from where this one ended:
    /// counts and times add up, the end state is `next`'s.
    pub fn continue_with(&mut self, next: NewtonReport) {
        self.iterations += next.iterations;
        self.converged = next.converged;
        self.residual = next.residual;
        self.residual_inf = next.residual_inf;
        // next's first entry is this one's last (the same positions, refreshed)
        self.residual_history.extend(next.residual_history.into_iter().skip(1));
        self.energy = next.energy;
        self.seconds += next.seconds;
        self.line_search_stalls += next.line_search_stalls;
        self.regularizations += next.regularizations;
        self.non_descent_steps += next.non_descent_steps;
        self.inverted_tets = next.inverted_tets;
        self.exact_hessian_steps += next.exact_hessian_steps;
        self.exact_hessian_rejections += next.exact_hessian_rejections;
        self.damped_steps += next.damped_steps;
        self.factorizations += next.factorizations;
        self.pcg_steps += next.pcg_steps;
        self.cg_iterations += next.cg_iterations;
        self.reuse_failures += next.reuse_failures;
        self.chord_steps += next.chord_steps;
    }
}

impl std::fmt::Display for NewtonReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = &self.seconds;
        write!(
            f,
            "{} in {} iterations, residual {:.2e}, energy {:.6e} J, {:.1} ms (assembly {:.1}, factorization {:.1}, solve {:.1}, line search {:.1}); factorizations {}, chord steps {}, PCG steps {} (CG {}), reuse failures {}; stalls {}, shifts {}, inverted {}",
            if self.converged { "converged" } else { "NOT converged" },
            self.iterations,
            self.residual,
            self.energy,
            1e3 * s.total,
            1e3 * s.assembly,
            1e3 * s.factorization,
            1e3 * s.solve,
            1e3 * s.line_search,
            self.factorizations,
            self.chord_steps,
            self.pcg_steps,
            self.cg_iterations,
            self.reuse_failures,
            self.line_search_stalls,
            self.regularizations,
            self.inverted_tets,
        )
    }
}

/// A solve that could not proceed.
#[derive(Debug, thiserror::Error)]
pub enum SolverError {
    /// Symbolic analysis failed.
    #[error(transparent)]
    Symbolic(#[from] SymbolicError),
    /// Even the largest diagonal shift did not make the Hessian factorizable.
    #[error(transparent)]
    Factorization(#[from] FactorizationError),
    /// Positions of the wrong length.
    #[error("expected {expected} vertex positions, got {got}")]
    Dimension {
        /// Vertices in the mesh.
        expected: usize,
        /// Positions given.
        got: usize,
    },
    /// The problem's mesh or attachment topology is not the one the solver was built for.
    #[error("problem topology changed since the solver was built: {0} (build a new NewtonSolver)")]
    Topology(String),
    /// The scene could not be set up (bad mesh, material, attachment or strain).
    #[error("setup failed: {0}")]
    Setup(String),
    /// An attachment cannot enter the Hessian pattern.
    #[error(transparent)]
    Pattern(#[from] super::pattern::PatternError),
    /// The positions or the energy became NaN/infinite.
    #[error("non-finite {0} during the solve")]
    NonFinite(&'static str),
}
