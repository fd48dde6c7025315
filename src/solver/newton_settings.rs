//! Settings of the projected Newton solver ([`super::NewtonSolver`]) and of
//! its reuse of the Cholesky factor.

use super::cholesky::FactorPrecision;
use super::ordering::FillOrdering;

/// Newton solver settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NewtonSettings {
    /// Stop when $\|g\|_\infty / f_{ref}$ falls to this. Default 1e-6.
    pub tolerance: f64,
    /// Iteration cap. Default 50.
    pub max_iterations: usize,
    /// Armijo sufficient-decrease constant $c$. Default 1e-4.
    pub armijo: f64,
    /// Step shrink factor per backtrack. Default 0.5.
    pub backtrack: f64,
    /// Backtracks before the line search counts as stalled. Default 30.
    pub max_backtracks: usize,
    /// Whether to backtrack at all. Default true. `false` takes every Newton
    /// step whole (undamped Newton, accepted whenever the energy stays
    /// finite): the method that fails on large pose jumps, kept for the
    /// comparison of `tests/stability_jumps.rs`.
    pub line_search: bool,
    /// Fill-reducing ordering. Default: [`FillOrdering::Auto`] (the one of AMD
    /// and reverse Cuthill–McKee with less fill: RCM wins on slender meshes,
    /// AMD on the whole hand).
    pub ordering: FillOrdering,
    /// Threads for the numeric factorization: 1 is faer's sequential
    /// supernodal factorization; any other value the tree-parallel one of
    /// [`super::tree_cholesky`], which always uses two workers, or
    /// faer's sequential one where the elimination tree does not split (a
    /// band from reverse Cuthill–McKee). Default 2: on the shipped hand's
    /// Hessian, in `f64` on the 2-core benchmark machine, the tree-parallel
    /// factorization takes 21–27 ms against 43–55 ms for faer's sequential
    /// one (`cargo run --release -p handsim-lab --example hand_orderings --
    /// --auto-only`); faer's own parallel one is slower than its sequential one.
    pub factorization_threads: usize,
    /// The scalar of the Cholesky factor ([`FactorPrecision`]). Default
    /// [`FactorPrecision::Double`]: the offline solves (scans, fits) give
    /// assets. The runtime's default is [`FactorPrecision::Single`]
    /// ([`crate::runtime::RuntimeSettings`]).
    pub factor_precision: FactorPrecision,
    /// Below this relative residual, try the exact (unprojected) Hessian: at a
    /// stable equilibrium it is positive definite while per-element projection
    /// is not exact and slows Newton to linear convergence. Falls back to the
    /// projected Hessian for the rest of the solve when its Cholesky fails, and
    /// for the next step when its step needs backtracking. The residual that
    /// decides is the one before the step just taken (one step of lag).
    /// 0 disables; infinity tries it from the second step of every solve
    /// (the runtime's default, [`crate::runtime::RuntimeSettings`]). Default 1e-2.
    pub exact_hessian_below: f64,
    /// Whether a solve whose previous solve ended on exact steps tries the
    /// exact Hessian at its first step too. Default true; the runtime turns
    /// it off ([`crate::runtime::RuntimeSettings::newton`] says why).
    pub exact_first: bool,
    /// After the exact Hessian was found indefinite at residual $r$, it is
    /// tried again below $r$ times this (0: never again in this solve; 1: at
    /// the next step that lowered the residual, the runtime's default).
    /// Default 0.1: near folding tissue the exact Hessian is indefinite until
    /// close to the minimum, and the projected one converges only linearly
    /// there (tens of steps per frame of the level-0 fist).
    pub exact_hessian_retry: f64,
    /// When projected Newton stalls (the residual fell less than half in the
    /// last 5 steps), switch to the exact Hessian damped by
    /// $\delta\,\mathrm{diag}(|H|)$, starting at this $\delta$ (0: never).
    /// $\delta$ grows tenfold until the factorization succeeds and after a
    /// step that backtracked, and shrinks threefold after a full step
    /// (Levenberg–Marquardt; Nocedal & Wright 2006, §3.4). Per-element
    /// projection throws away the negative curvature of compressed tets; near
    /// folding tissue (the level-0 fist) that leaves projected Newton creeping
    /// at a rate of 0.9 per step, or drifting with a growing residual.
    /// Default 1e-3.
    pub stall_damping: f64,
    /// Reuse of the Cholesky factor across Newton steps and solves
    /// ([`FactorReuse`]). Default: off ([`FactorReuse::OFF`]), and the
    /// runtime leaves it off too ([`crate::runtime::RuntimeSettings`]): since
    /// the exact Hessian is tried from the second step, most steps
    /// factorize anyway, and on the hand animation the PCG solves that give
    /// up before a factorization cost more than reuse saves (`docs/performance.md`).
    /// Reuse pays where the steps are projected ones: with the exact Hessian
    /// off it saves factorizations and time.
    pub reuse: FactorReuse,
    /// Chord steps near convergence: while the relative residual is at most
    /// this many times the tolerance and a factor is kept (from this solve
    /// or the last), a step solves $K d = -g$ with that factor $K$ and the
    /// new gradient only: no Hessian assembly, no factorization (the chord
    /// method, Kelley 1995 §5.4; the line search still applies). Each chord
    /// step must at least halve the residual; one that does not, or whose
    /// direction is not a descent direction or finds no step, hands over to
    /// a Newton step, after which chord steps may be tried again. A solve
    /// ends on a chord step only at a tenth of the tolerance. 0 disables.
    /// Default 0, and the runtime's too: a solve that ends on a chord step
    /// may stop just under the tolerance far from its equilibrium along a
    /// soft mode ([`crate::runtime::RuntimeSettings::newton`]).
    pub chord_window: f64,
}

/// Reuse of the last Cholesky factor across Newton steps and solves (the
/// solver keeps it; [`super::reuse`]): a step assembles the Hessian as usual
/// and solves $A d = -g$ by conjugate gradients preconditioned with the kept
/// factor, and factorizes only when PCG misses its tolerance within
/// `max_iterations`, meets non-positive curvature, returns a non-descent
/// direction, or the line search finds no step along it.
///
/// The convergence test is unchanged (the true gradient), so a solve converges
/// to the same tolerance. A factor serves steps of its own kind (projected,
/// exact, damped) and projected steps of any kind; a switch to the exact or
/// the damped Hessian is always factorized, so that factorization still
/// decides whether the exact Hessian is definite and how much damping it needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FactorReuse {
    /// Whether to reuse the factor at all. Default false ([`FactorReuse::OFF`]).
    pub enabled: bool,
    /// PCG relative tolerance $\eta$ of projected steps: stop at
    /// $\|A d + g\|_2 \le \eta \|g\|_2$. Default 0.1: projected Newton
    /// converges only linearly where the projection matters, and a tighter
    /// solve buys nothing there.
    pub tolerance: f64,
    /// PCG relative tolerance of exact and damped steps, at most the relative
    /// residual $r$ itself (a forcing term $O(\|g\|)$ keeps Newton's quadratic
    /// convergence; Dembo et al. 1982). Default 1e-3: these steps are taken
    /// for their fast convergence, which a loose solve loses (with 0.1 an
    /// exact step on the hand shrinks the residual only tenfold).
    pub exact_tolerance: f64,
    /// PCG iterations before giving up and factorizing. Default 8: on the
    /// level-0 hand a factorization costs about 7 PCG iterations.
    pub max_iterations: usize,
}

impl FactorReuse {
    /// Reuse on, with the default PCG settings.
    pub const ON: Self = Self {
        enabled: true,
        tolerance: 0.1,
        exact_tolerance: 1e-3,
        max_iterations: 8,
    };

    /// No reuse: a factorization every Newton step (the default).
    pub const OFF: Self = Self {
        enabled: false,
        ..Self::ON
    };
}

impl Default for FactorReuse {
    fn default() -> Self {
        Self::OFF
    }
}

impl Default for NewtonSettings {
    fn default() -> Self {
        Self {
            tolerance: 1e-6,
            max_iterations: 50,
            armijo: 1e-4,
            backtrack: 0.5,
            max_backtracks: 30,
            line_search: true,
            ordering: FillOrdering::default(),
            factorization_threads: 2,
            factor_precision: FactorPrecision::Double,
            exact_hessian_below: 1e-2,
            exact_first: true,
            exact_hessian_retry: 0.1,
            stall_damping: 1e-3,
            reuse: FactorReuse::default(),
            chord_window: 0.0,
        }
    }
}
