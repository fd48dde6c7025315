//! The Newton loop of the contraction fit (see [`crate::fit::contraction`] for
//! the method): direction, step limit, backtracking along the projection arc
//! of the box, exact or projected $x$–$x$ block, and the report.

use std::time::Instant;

use nalgebra::Vector3;

use crate::fit::contraction::objective::{ContractionObjective, ContractionSpace, dot};
use crate::fit::contraction::step::StepSolver;
use crate::fit::contraction::{ContractionFit, ContractionProblem, ContractionReport, ContractionSettings};
use crate::fit::error::ContractionError;

/// Runs the fit of `problem` in `space` from the positions `initial`.
pub(crate) fn newton(
    problem: &ContractionProblem<'_>,
    space: ContractionSpace,
    initial: &[Vector3<f64>],
    s: &ContractionSettings,
) -> Result<ContractionFit, ContractionError> {
    let start = Instant::now();
    let n_vertices = problem.mesh.n_vertices();
    if initial.len() != n_vertices {
        return Err(ContractionError::Count {
            what: "initial positions",
            expected: n_vertices,
            got: initial.len(),
        });
    }
    let (a_min, a_max) = s.contraction_bounds;
    if !(a_min..=a_max).contains(&s.initial_contraction) {
        return Err(ContractionError::StartOutOfBounds {
            value: s.initial_contraction,
            min: a_min,
            max: a_max,
        });
    }
    let mut objective = problem.objective(space, s)?;
    let mut solver = StepSolver::new(&objective)?;
    let n_params = objective.n_params();
    let mut report = ContractionReport {
        n_params,
        factor_nnz: solver.factor_nnz(),
        ..ContractionReport::default()
    };
    report.seconds.setup = start.elapsed().as_secs_f64();
    let f_ref = objective.problem().force_scale();
    let mut p = vec![s.initial_contraction; n_params];
    let mut x = initial.to_vec();
    let (mut dx, mut dp) = (vec![Vector3::zeros(); n_vertices], vec![0.0; n_params]);
    // the exact x–x block is tried below `exact_below`; after a rejection, only
    // once the residual has fallen tenfold below the rejected one
    let mut exact_below = s.exact_hessian_below;
    let mut project = true;
    let timed = |t: Instant, acc: &mut f64| *acc += t.elapsed().as_secs_f64();
    let t = Instant::now();
    report.objective = objective.assemble(&p, &x, project)?;
    timed(t, &mut report.seconds.assembly);
    loop {
        // parameters at a bound whose gradient points out of the box are held
        let held: Vec<bool> = p
            .iter()
            .zip(objective.gradient_p())
            .map(|(&p, &g)| (p <= a_min && g > 0.0) || (p >= a_max && g < 0.0))
            .collect();
        report.gradient_x_inf = objective.gradient_x().iter().fold(0.0, |m, g| m.max(g.amax()));
        report.residual_x = report.gradient_x_inf / f_ref;
        let free_p = || {
            objective
                .gradient_p()
                .iter()
                .zip(&objective.param_scale)
                .zip(&held)
                .filter(|(_, h)| !**h)
                .map(|(gd, _)| gd)
        };
        report.gradient_p_inf = free_p().fold(0.0, |m, (g, _)| m.max(g.abs()));
        report.residual_p = free_p().fold(0.0, |m, (g, d)| m.max(g.abs() / d));
        let residual = report.residual_x.max(report.residual_p);
        report.residual_history.push(residual);
        if residual <= s.tolerance {
            report.converged = true;
            break;
        }
        if report.iterations >= s.max_iterations {
            break;
        }
        // Newton direction
        let t = Instant::now();
        let info = match solver.direction(&objective, !project, &held, &mut dx, &mut dp)? {
            Some(info) => info,
            None => {
                report.exact_hessian_rejections += 1;
                exact_below = exact_below.min(0.1 * residual);
                project = true;
                let ta = Instant::now();
                report.objective = objective.assemble(&p, &x, project)?;
                timed(ta, &mut report.seconds.assembly);
                solver
                    .direction(&objective, false, &held, &mut dx, &mut dp)?
                    .expect("the projected system is made definite")
            }
        };
        timed(t, &mut report.seconds.direction);
        report.regularizations += info.regularizations;
        report.schur_modifications += info.schur_modified as usize;
        report.exact_hessian_steps += !project as usize;
        let gx = objective.gradient_x();
        let gp = objective.gradient_p();
        let slope = gx.iter().zip(&dx).map(|(g, d)| g.dot(d)).sum::<f64>() + dot(gp, &dp);
        if slope.is_nan() || slope >= 0.0 {
            // a scaled gradient step: springs of the largest stiffness, and the parameters' own scale
            report.non_descent_steps += 1;
            let k = objective
                .problem()
                .attachments
                .attachments
                .iter()
                .map(|a| a.stiffness)
                .fold(f_ref, f64::max);
            dx.iter_mut().zip(gx).for_each(|(d, g)| *d = -g / k);
            for (j, d) in dp.iter_mut().enumerate() {
                *d = if held[j] {
                    0.0
                } else {
                    -gp[j] / objective.param_scale[j]
                };
            }
        }
        // no parameter may change by more than `max_relative_step` of its value
        let largest = dp.iter().zip(&p).fold(0.0f64, |m, (d, p)| m.max(d.abs() / p));
        if largest > s.max_relative_step {
            let scale = s.max_relative_step / largest;
            dx.iter_mut().for_each(|d| *d *= scale);
            dp.iter_mut().for_each(|d| *d *= scale);
            report.limited_steps += 1;
        }
        // backtracking along the projection arc p(α) = clamp(p + α d_p), x(α) = x + α d_x
        let t = Instant::now();
        let energy = objective.energy(&p, &x).total();
        let noise = 1e3 * f64::EPSILON * (energy.abs() + f_ref * 1e-3);
        let mut alpha = 1.0;
        let mut accepted = None;
        for _ in 0..=s.max_backtracks {
            let p_trial: Vec<f64> = p
                .iter()
                .zip(&dp)
                .map(|(p, d)| (p + alpha * d).clamp(a_min, a_max))
                .collect();
            let x_trial: Vec<Vector3<f64>> = x.iter().zip(&dx).map(|(x, d)| x + d * alpha).collect();
            let change = alpha * gx.iter().zip(&dx).map(|(g, d)| g.dot(d)).sum::<f64>()
                + gp.iter()
                    .zip(p_trial.iter().zip(&p))
                    .map(|(g, (a, b))| g * (a - b))
                    .sum::<f64>();
            let full_at_noise = alpha == 1.0 && -change <= noise;
            let e = objective.energy(&p_trial, &x_trial).total();
            if full_at_noise || (e.is_finite() && e <= energy + s.armijo * change.min(0.0) + noise) {
                accepted = Some((alpha, p_trial, x_trial));
                break;
            }
            alpha *= s.backtrack;
        }
        timed(t, &mut report.seconds.line_search);
        report.iterations += 1;
        let Some((alpha, p_new, x_new)) = accepted else {
            report.line_search_stalls += 1;
            break;
        };
        let clamped = p_new.iter().zip(&p).zip(&dp).any(|((&n, &o), &d)| n != o + alpha * d);
        report.clamped_steps += clamped as usize;
        p = p_new;
        x = x_new;
        let exact_backtracked = !project && alpha < 1.0;
        project = exact_backtracked || residual >= exact_below;
        let t = Instant::now();
        report.objective = objective.assemble(&p, &x, project)?;
        timed(t, &mut report.seconds.assembly);
    }
    report.params_at_bounds = p.iter().filter(|&&p| p <= a_min || p >= a_max).count();
    let contraction = objective.contraction(&p);
    finish_report(&mut report, &objective, &x, &contraction);
    report.seconds.total = start.elapsed().as_secs_f64();
    Ok(ContractionFit {
        params: p,
        contraction,
        positions: x,
        report,
    })
}

/// Attachment residuals, contraction range and inverted tets at the end.
fn finish_report(report: &mut ContractionReport, objective: &ContractionObjective, x: &[Vector3<f64>], a: &[f64]) {
    let atts = &objective.problem().attachments.attachments;
    let distances: Vec<f64> = atts.iter().map(|s| (s.point(x) - s.target).norm()).collect();
    report.attachment_residual_max = distances.iter().fold(0.0, |m, &d| m.max(d));
    report.attachment_residual_rms = if distances.is_empty() {
        0.0
    } else {
        (distances.iter().map(|d| d * d).sum::<f64>() / distances.len() as f64).sqrt()
    };
    report.contraction_range = a.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &a| {
        (lo.min(a), hi.max(a))
    });
    report.inverted_tets = objective.problem().count_inverted(x);
}
