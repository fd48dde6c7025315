//! Reuse of a Cholesky factor across Newton steps (and solves): the Newton
//! system $A d = b$ of the current Hessian is solved by conjugate gradients
//! preconditioned with the factor $L L^T$ of an earlier one (a *stale*
//! factor), so a step costs a matrix–vector product and two triangular solves
//! per CG iteration instead of a numeric factorization.
//!
//! $A$ is the assembled (upper-triangular CSC, permuted) Hessian $H$ plus the
//! diagonal shift of the Newton mode ([`Shift`]): none for the exact Hessian,
//! $\sigma I$ for a projected one that needed a shift, $\delta\,\mathrm{diag}(|H|)$
//! for a damped step. CG stops when the residual falls to
//! $\|A d - b\|_2 \le \eta\,\|b\|_2$ (an inexact Newton step with forcing term
//! $\eta$: the Newton residual then falls by about $\eta$ per step where the
//! quadratic model holds), or gives up — the caller refactorizes — after a
//! set number of iterations, earlier (from the third) when the mean rate of
//! residual decrease so far would need more than that, or on a direction of
//! non-positive curvature $p^T A p \le 0$ (an indefinite $A$). With the
//! factor of $A$ itself CG converges in one iteration (tested).
//!
//! # References
//! - Saad, Y. (2003). Iterative Methods for Sparse Linear Systems, 2nd ed., Algorithm 9.1 (preconditioned CG).
//! - Dembo, R., Eisenstat, S., Steihaug, T. (1982). Inexact Newton methods. SIAM J. Numer. Anal. 19(2).
//! - Nocedal, J., Wright, S. (2006). Numerical Optimization, 2nd ed., §7.1 (CG with negative-curvature exit).

use super::cholesky::SparseCholesky;
use super::pattern::HessianPattern;

/// The diagonal shift added to the assembled Hessian to form the Newton system.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shift {
    /// $A = H$.
    None,
    /// $A = H + \sigma I$ (a projected Hessian that needed a shift to factorize).
    Uniform(f64),
    /// $A = H + \delta\,\mathrm{diag}(|H|)$ (a damped, Levenberg–Marquardt step).
    Scaled(f64),
}

/// How a PCG solve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PcgOutcome {
    /// The relative residual reached the tolerance after this many iterations.
    Converged(usize),
    /// The iteration cap was reached first.
    NotConverged(usize),
    /// A search direction had $p^T A p \le 0$ at this iteration.
    NegativeCurvature(usize),
}

impl PcgOutcome {
    /// CG iterations done (matrix–vector products).
    pub fn iterations(self) -> usize {
        match self {
            Self::Converged(k) | Self::NotConverged(k) | Self::NegativeCurvature(k) => k,
        }
    }
}

/// Reused vectors of a PCG solve.
#[derive(Clone, Debug, Default)]
pub struct PcgWorkspace {
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
}

/// $y = A v$ for the symmetric matrix whose upper triangle `values` has
/// `pattern` (permuted DOF order), plus `shift`.
pub fn symmetric_product(pattern: &HessianPattern, values: &[f64], shift: Shift, v: &[f64], y: &mut [f64]) {
    y.fill(0.0);
    for j in 0..pattern.n_dofs {
        let (start, end) = (pattern.col_ptr[j] as usize, pattern.col_ptr[j + 1] as usize);
        // the diagonal is the last entry of each column
        let diag = end - 1;
        let vj = v[j];
        let mut dot = 0.0;
        for (&i, &a) in pattern.row_idx[start..diag].iter().zip(&values[start..diag]) {
            let i = i as usize;
            y[i] += a * vj;
            dot += a * v[i];
        }
        let d = values[diag];
        let shifted = match shift {
            Shift::None => d,
            Shift::Uniform(sigma) => d + sigma,
            Shift::Scaled(delta) => d + delta * d.abs(),
        };
        y[j] += dot + shifted * vj;
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Solves $A x = b$ (permuted DOF order) by CG preconditioned with the last
/// factorization held by `cholesky`, from $x = 0$, to $\|Ax - b\|_2 \le$
/// `tolerance` $\|b\|_2$ in at most `max_iterations` iterations (see the
/// module docs for the early exits). `x` holds the
/// last iterate whatever the outcome; each iteration with a positive curvature
/// keeps it a descent direction of the quadratic model ($b^T x > 0$).
#[allow(clippy::too_many_arguments)]
pub fn pcg(
    cholesky: &mut SparseCholesky,
    pattern: &HessianPattern,
    values: &[f64],
    shift: Shift,
    b: &[f64],
    x: &mut [f64],
    tolerance: f64,
    max_iterations: usize,
    ws: &mut PcgWorkspace,
) -> PcgOutcome {
    let n = b.len();
    for v in [&mut ws.r, &mut ws.z, &mut ws.p, &mut ws.q] {
        v.resize(n, 0.0);
    }
    x.fill(0.0);
    let b_norm = dot(b, b).sqrt();
    if b_norm == 0.0 {
        return PcgOutcome::Converged(0);
    }
    ws.r.copy_from_slice(b);
    ws.z.copy_from_slice(b);
    cholesky.solve_in_place(&mut ws.z);
    ws.p.copy_from_slice(&ws.z);
    let mut rz = dot(&ws.r, &ws.z);
    for k in 1..=max_iterations {
        symmetric_product(pattern, values, shift, &ws.p, &mut ws.q);
        let curvature = dot(&ws.p, &ws.q);
        // (NaN counts as non-positive)
        if curvature.is_nan() || curvature <= 0.0 || rz.is_nan() || rz <= 0.0 {
            return PcgOutcome::NegativeCurvature(k);
        }
        let alpha = rz / curvature;
        for ((xi, ri), (pi, qi)) in x.iter_mut().zip(ws.r.iter_mut()).zip(ws.p.iter().zip(&ws.q)) {
            *xi += alpha * pi;
            *ri -= alpha * qi;
        }
        let relative = dot(&ws.r, &ws.r).sqrt() / b_norm;
        if relative <= tolerance {
            return PcgOutcome::Converged(k);
        }
        // give up early when the rate so far, kept up, would need more than the cap
        if k == max_iterations
            || (k >= 3 && k as f64 * tolerance.ln() / relative.ln().min(-1e-12) > max_iterations as f64)
        {
            return PcgOutcome::NotConverged(k);
        }
        ws.z.copy_from_slice(&ws.r);
        cholesky.solve_in_place(&mut ws.z);
        let rz_next = dot(&ws.r, &ws.z);
        let beta = rz_next / rz;
        rz = rz_next;
        for (pi, zi) in ws.p.iter_mut().zip(&ws.z) {
            *pi = zi + beta * *pi;
        }
    }
    PcgOutcome::NotConverged(max_iterations)
}
