//! A primal–dual active-set method for the box-constrained quadratic program
//! $$\min_x \tfrac12 x^T A x \quad\text{s.t.}\quad x_i = \bar x_i \;(i \in C),\qquad
//! \ell \le x_i \le h \;(i \notin C),$$
//! with $A$ symmetric positive semi-definite and positive definite on the
//! free vertices (Hintermüller, Ito & Kunisch 2002; the method of libigl's
//! `active_set` that Jacobson et al. 2011 use for bounded biharmonic weights).
//!
//! Each iteration fixes the vertices of the current lower and upper active
//! sets at their bound, solves the equality-constrained problem for the rest
//! exactly (one numeric sparse Cholesky factorization, [`DirichletSolver`]),
//! and updates the sets from the KKT conditions. With the gradient
//! $g = A x$, the multiplier of an active bound is $g_i$ (lower: $g_i \ge 0$;
//! upper: $g_i \le 0$), and
//! - a free vertex below $\ell - \epsilon$ (above $h + \epsilon$) joins the lower (upper) set;
//! - an active vertex whose multiplier has the wrong sign by more than
//!   $\tau = \tau_{rel}\, \max_i A_{ii}\, (h - \ell)$ is released.
//!
//! When no vertex changes set, $x$ satisfies the KKT conditions of the QP to
//! the tolerances: stationarity on the free vertices (exact up to the linear
//! solve), primal feasibility within $\epsilon$, dual feasibility within $\tau$,
//! complementarity exactly; the free values are then clamped into
//! $[\ell, h]$ (a change of at most $\epsilon$). $A$ need not be an M-matrix
//! (the biharmonic operator is not), for which the plain method can cycle: if
//! an active set repeats, the method from then on releases only the single
//! most violated bound per iteration (counted as safeguarded). An iteration
//! cap ends it with an error.
//!
//! # References
//! - Hintermüller, M., Ito, K., Kunisch, K. (2002). The primal-dual active set strategy as a semismooth Newton method. SIAM J. Optim. 13(3).
//! - Jacobson, A., Baran, I., Popović, J., Sorkine, O. (2011). Bounded biharmonic weights for real-time deformation. ACM TOG 30(4).

use std::collections::HashSet;
use std::hash::{DefaultHasher, Hash, Hasher};

use crate::solver::dirichlet::DirichletSolver;
use crate::solver::dirichlet::LinearSolveError;

/// Settings of the active-set method.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActiveSetSettings {
    /// Iteration cap (one factorization each). Default 100.
    pub max_iterations: usize,
    /// Primal tolerance $\epsilon$ (units of $x$). Default 1e-10.
    pub feasibility_tolerance: f64,
    /// Dual tolerance $\tau_{rel}$, relative to $\max_i A_{ii} (h - \ell)$. Default 1e-10.
    pub multiplier_tolerance: f64,
}

impl Default for ActiveSetSettings {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            feasibility_tolerance: 1e-10,
            multiplier_tolerance: 1e-10,
        }
    }
}

/// What one active-set solve did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ActiveSetReport {
    /// Iterations (= numeric factorizations).
    pub iterations: usize,
    /// Vertices that changed set in each iteration (the last is 0).
    pub changes: Vec<usize>,
    /// Vertices at the lower bound at the end.
    pub lower: usize,
    /// Vertices at the upper bound at the end.
    pub upper: usize,
    /// Largest bound violation of a free value before the final clamp.
    pub max_violation: f64,
    /// Largest wrong-sign multiplier of an active bound at the end (≤ τ).
    pub max_dual_violation: f64,
    /// Whether the anti-cycling safeguard was needed.
    pub safeguarded: bool,
}

/// Why the active-set solve failed.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ActiveSetError {
    /// The iteration cap was reached.
    #[error("active set not converged after {iterations} iterations ({changes} changes in the last)")]
    NotConverged {
        /// Iterations done.
        iterations: usize,
        /// Changes in the last iteration.
        changes: usize,
    },
    /// A linear solve failed.
    #[error(transparent)]
    Solve(#[from] LinearSolveError),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum State {
    Fixed,
    Free,
    Lower,
    Upper,
}

/// Solves the QP of the module docs for $A$ = `solver.matrix()`, the fixed
/// values `fixed` and the bounds `[lower, upper]`.
pub fn minimize_in_box(
    solver: &mut DirichletSolver,
    fixed: &[Option<f64>],
    lower: f64,
    upper: f64,
    settings: &ActiveSetSettings,
) -> Result<(Vec<f64>, ActiveSetReport), ActiveSetError> {
    let n = fixed.len();
    let eps = settings.feasibility_tolerance;
    let tau = settings.multiplier_tolerance * solver.matrix().max_diagonal() * (upper - lower);
    let mut state: Vec<State> = fixed
        .iter()
        .map(|f| if f.is_some() { State::Fixed } else { State::Free })
        .collect();
    let mut report = ActiveSetReport::default();
    let mut seen: HashSet<u64> = HashSet::new();
    let mut constraints = fixed.to_vec();
    loop {
        for i in 0..n {
            constraints[i] = match state[i] {
                State::Fixed => fixed[i],
                State::Free => None,
                State::Lower => Some(lower),
                State::Upper => Some(upper),
            };
        }
        let mut x = solver.solve(&constraints)?;
        report.iterations += 1;
        let g = solver.matrix().mul(&x);
        // proposed changes: (vertex, new state, violation)
        let mut enter = Vec::new();
        let mut release = Vec::new();
        for i in 0..n {
            match state[i] {
                State::Free if x[i] < lower - eps => enter.push((i, State::Lower)),
                State::Free if x[i] > upper + eps => enter.push((i, State::Upper)),
                State::Lower if g[i] < -tau => release.push((i, -g[i])),
                State::Upper if g[i] > tau => release.push((i, g[i])),
                _ => {}
            }
        }
        if report.safeguarded && release.len() > 1 {
            let worst = release
                .iter()
                .copied()
                .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)))
                .expect("non-empty");
            release = vec![worst];
        }
        let changes = enter.len() + release.len();
        report.changes.push(changes);
        if changes == 0 {
            for i in 0..n {
                match state[i] {
                    State::Free => {
                        report.max_violation = report.max_violation.max(lower - x[i]).max(x[i] - upper);
                        x[i] = x[i].clamp(lower, upper);
                    }
                    State::Lower => {
                        report.lower += 1;
                        report.max_dual_violation = report.max_dual_violation.max(-g[i]);
                    }
                    State::Upper => {
                        report.upper += 1;
                        report.max_dual_violation = report.max_dual_violation.max(g[i]);
                    }
                    State::Fixed => {}
                }
            }
            return Ok((x, report));
        }
        if report.iterations >= settings.max_iterations {
            return Err(ActiveSetError::NotConverged {
                iterations: report.iterations,
                changes,
            });
        }
        for (i, s) in enter {
            state[i] = s;
        }
        for (i, _) in release {
            state[i] = State::Free;
        }
        let mut hasher = DefaultHasher::new();
        state.hash(&mut hasher);
        if !seen.insert(hasher.finish()) {
            report.safeguarded = true;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fem::operators::SymmetricCsr;

    /// A 1-D chain with the Dirichlet energy A = tridiag(-1, 2, -1), its ends
    /// fixed at -1 and 2 outside the box [0, 1]: the minimizer is 0 at the
    /// first interior vertex, 1 at the last, and linear between.
    #[test]
    fn a_chain_with_ends_outside_the_box_is_clamped_flat_and_linear_between() {
        let n = 31;
        let rows = (0..n).map(|i: usize| {
            let mut r = Vec::new();
            if i > 0 {
                r.push(i as u32 - 1);
            }
            if i + 1 < n {
                r.push(i as u32 + 1);
            }
            r
        });
        let mut a = SymmetricCsr::zeros_with_pattern(rows);
        for i in 0..n {
            for p in a.offsets[i]..a.offsets[i + 1] {
                a.values[p] = if a.cols[p] as usize == i { 2.0 } else { -1.0 };
            }
        }
        let mut solver = DirichletSolver::new(a).unwrap();
        let mut fixed = vec![None; n];
        fixed[0] = Some(-1.0);
        fixed[n - 1] = Some(2.0);
        let (x, report) = minimize_in_box(&mut solver, &fixed, 0.0, 1.0, &ActiveSetSettings::default()).unwrap();
        for i in 1..n - 1 {
            let exact = (i - 1) as f64 / (n - 3) as f64;
            assert!((x[i] - exact).abs() < 1e-12, "x[{i}] = {}, expected {exact}", x[i]);
        }
        // the active sets are next to the ends
        assert!(x[1] == 0.0 && x[n - 2] == 1.0);
        assert_eq!((report.lower, report.upper), (1, 1));
        assert_eq!(*report.changes.last().unwrap(), 0);
        assert!(report.iterations >= 2);
    }
}
