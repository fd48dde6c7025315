//! Where a Newton step's direction comes from: a fresh factorization of the
//! Hessian of the current mode (switching modes as the solver's rules say),
//! PCG with the kept factor ([`super::FactorReuse`]), or a chord step with
//! the kept factor and the new gradient ([`super::NewtonSettings::chord_window`]).

use std::time::Instant;

use nalgebra::Vector3;

use super::{Mode, NewtonReport, NewtonSolver, Problem, SolverError};
use crate::solver::problem::QuasistaticProblem;
use crate::solver::reuse::{PcgOutcome, Shift, pcg};

impl NewtonSolver {
    /// Whether the kept factor may serve a step of `mode`: one of its own
    /// kind, or a projected step (a switch to the exact or the damped Hessian
    /// is factorized, which decides whether it is definite).
    fn factor_serves(&self, mode: Mode) -> bool {
        self.factor.is_some_and(|kept| kept == mode || mode == Mode::Projected)
    }

    /// Tries the Newton direction of `mode` by PCG with the kept factor
    /// ([`FactorReuse`]); true when `self.dir` holds it.
    pub(super) fn pcg_direction(&mut self, mode: Mode, damping: Option<f64>, report: &mut NewtonReport) -> bool {
        if !self.factor_serves(mode) {
            return false;
        }
        let shift = match (mode, damping) {
            (Mode::Damped, Some(delta)) => Shift::Scaled(delta),
            (Mode::Projected, _) if self.projected_shift > 0.0 => Shift::Uniform(self.projected_shift),
            _ => Shift::None,
        };
        let t = Instant::now();
        self.rhs.clear();
        self.rhs.extend(self.grad.iter().map(|g| -g));
        let r = self.settings.reuse;
        let outcome = pcg(
            &mut self.cholesky,
            &self.pattern,
            self.buffers.values(),
            shift,
            &self.rhs,
            &mut self.dir,
            if mode == Mode::Projected {
                r.tolerance
            } else {
                r.exact_tolerance.min(report.residual)
            },
            r.max_iterations,
            &mut self.pcg,
        );
        report.seconds.solve += t.elapsed().as_secs_f64();
        report.cg_iterations += outcome.iterations();
        let converged = matches!(outcome, PcgOutcome::Converged(_));
        report.reuse_failures += usize::from(!converged);
        converged
    }

    /// Factorizes the Hessian of the current mode, switching modes as the
    /// solver's rules say: damping that grows past 1 and an indefinite exact
    /// Hessian fall back to the (reassembled) projected Hessian. The factor is
    /// kept for [`FactorReuse`].
    pub(super) fn factorize(
        &mut self,
        problem: &QuasistaticProblem,
        x: &[Vector3<f64>],
        modes: Modes<'_>,
        energy: &mut f64,
        report: &mut NewtonReport,
    ) -> Result<(), SolverError> {
        let Modes {
            project,
            damping,
            exact_below,
        } = modes;
        // a failed attempt leaves the factor's values unusable
        self.factor = None;
        if let Some(delta) = damping.as_mut() {
            let t = Instant::now();
            loop {
                report.factorizations += 1;
                if self
                    .cholesky
                    .factorize_scaled_shift(&self.pattern, self.buffers.values(), *delta)
                    .is_ok()
                {
                    break;
                }
                *delta *= 10.0;
                report.regularizations += 1;
                if *delta > 1.0 {
                    break;
                }
            }
            report.seconds.factorization += t.elapsed().as_secs_f64();
            if *delta > 1.0 {
                // not even heavy damping makes it definite: back to projection
                *damping = None;
                *project = true;
                *energy = self.assemble(problem, x, Some(true), report)?;
            } else {
                self.factor = Some(Mode::Damped);
            }
        } else if !*project {
            let t = Instant::now();
            report.factorizations += 1;
            let definite = self
                .cholesky
                .factorize_unshifted(&self.pattern, self.buffers.values())
                .is_ok();
            report.seconds.factorization += t.elapsed().as_secs_f64();
            if definite {
                self.factor = Some(Mode::Exact);
            } else {
                // the exact Hessian is indefinite here: project from now on
                report.exact_hessian_rejections += 1;
                *exact_below = exact_below.min(report.residual) * self.settings.exact_hessian_retry;
                *project = true;
                *energy = self.assemble(problem, x, Some(true), report)?;
            }
        }
        if self.factor.is_none() {
            let t = Instant::now();
            let info = self.cholesky.factorize(&self.pattern, self.buffers.values());
            report.seconds.factorization += t.elapsed().as_secs_f64();
            let info = info?;
            report.factorizations += 1 + info.retries;
            report.regularizations += info.retries;
            self.projected_shift = info.shift;
            self.factor = Some(Mode::Projected);
        }
        Ok(())
    }

    /// One chord step: the direction from the kept factor and the current
    /// gradient, the line search, and the gradient at the new positions.
    /// False (nothing moved) when the direction is not a descent direction
    /// or the line search finds no step.
    pub(super) fn chord_step<P: Problem>(
        &mut self,
        access: &mut P,
        x: &mut [Vector3<f64>],
        energy: &mut f64,
        report: &mut NewtonReport,
    ) -> Result<bool, SolverError> {
        self.factor_direction(report);
        let slope = self.slope();
        if slope.is_nan() || slope >= 0.0 {
            return Ok(false);
        }
        if self.line_search(access.problem(), x, *energy, slope, report).is_none() {
            return Ok(false);
        }
        x.copy_from_slice(&self.trial);
        access.refresh(x);
        *energy = self.assemble(access.problem(), x, None, report)?;
        report.iterations += 1;
        report.chord_steps += 1;
        Ok(true)
    }
}

/// The Newton loop's choice of Hessian, as [`NewtonSolver::factorize`] may change it.
pub(super) struct Modes<'a> {
    pub(super) project: &'a mut bool,
    pub(super) damping: &'a mut Option<f64>,
    pub(super) exact_below: &'a mut f64,
}

pub(super) fn mode_of(project: bool, damping: Option<f64>) -> Mode {
    match (damping, project) {
        (Some(_), _) => Mode::Damped,
        (None, true) => Mode::Projected,
        (None, false) => Mode::Exact,
    }
}
