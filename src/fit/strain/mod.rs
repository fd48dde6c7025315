//! The full plastic-strain fit of one organ in one example pose (after
//! Wang, Matcuk, Barbič 2021): per-tet 6-DOF plastic strains whose
//! static equilibrium matches a target (scanned) surface.
//!
//! $$\min_\theta\; J(\theta) = \frac12 \sum_i w_i\,(x^*_i - c_i)^T M_i (x^*_i - c_i) +
//! \frac{\lambda_s}{2} \|L\theta\|^2_{V} + \frac{\gamma}{2}\|\theta - \theta^0\|^2_{V},
//! \qquad g(x^*, F_p(\theta)) = 0,$$
//! with $F_{p,e} = \exp\theta_e$ ([`log_strain()`]), $c_i$ the closest
//! points of the target to the surface vertices and $M_i$ the
//! point-to-plane metric ([`objective`]), $L$ the tet umbrella
//! Laplacian ([`smoothness`]) and $\theta^0$ the starting field
//! (identity, or the seed's Eq. 2 contraction guess: any SPD field).
//!
//! **Choices** (and why):
//! - *SPD by construction*: the parameters are $\log F_p$, so every trial
//!   strain is SPD and interpolation in pose space (log-Euclidean) works on
//!   the same quantity; extreme strains are prevented by clamping the
//!   eigenvalues of $\log F_p$ into $\ln$ [`StrainFitSettings::stretch_range`]
//!   after each step, and counted.
//! - *Equilibrium exactly, by the adjoint method* ([`adjoint`]), not
//!   as a penalty: a penalty $\|g\|^2$ lets the shape leave equilibrium where
//!   that matches the scan (the "bumps" of the seed's §2.1), and needs a
//!   weight tuned against the data term; the adjoint costs one factorization
//!   of the equilibrium Hessian per linearization and makes every accepted
//!   iterate a true equilibrium.
//! - *Gauss–Newton / Levenberg–Marquardt with matrix-free conjugate
//!   gradients* rather than L-BFGS: the shape is a smooth but badly
//!   conditioned function of the strains (an inverse problem), where
//!   L-BFGS needs hundreds of iterations, each an equilibrium solve. The
//!   Gauss–Newton matrix $A = (H^{-1}G)^T W M (H^{-1}G) + \nabla^2 R + \mu V\Omega$
//!   is never formed: each CG product is two triangular solves with the
//!   factor already there ($\delta x = -H^{-1}G\,v$, then $-G^T H^{-1}(W M \delta x)$),
//!   so a step costs one factorization, some cheap solves and a line search.
//!   $\mu$ is adapted from the ratio of actual to predicted decrease
//!   (Levenberg–Marquardt; Nocedal & Wright §10.3), starting at
//!   [`StrainFitSettings::damping`] times a Rayleigh quotient of $A$.
//! - *Line search on the true objective*: each trial $\theta + \alpha\delta$
//!   re-solves the equilibrium with Newton, warm-started from the current
//!   one; Armijo backtracking halves $\alpha$. It starts from the largest
//!   $\alpha \le 1$ that moves no tet's $\log F_p$ by more than
//!   [`StrainFitSettings::max_step`] (a trust region in strain space: on the
//!   level-0 hypothenar fitted to the hand's scan of the fist it halved the
//!   rejected trials and the time, at the same error).
//! - *Correspondences re-computed in an outer loop* (ICP): with the closest
//!   points fixed, $J$ is smooth; after
//!   [`StrainFitSettings::inner_iterations`] steps they are re-computed on the
//!   new shape. The correspondences go both ways (organ to target and target
//!   to organ), so that the surfaces match everywhere, not only where the
//!   organ's vertices are.
//! - *A stiffness schedule* (non-rigid ICP, Amberg et al. 2007): $\lambda_s$
//!   starts at [`StrainFitSettings::initial_smoothness`] and is lowered
//!   whenever an outer iteration improves the surface error by less than
//!   [`StrainFitSettings::relative_decrease`]; at the final
//!   [`StrainFitSettings::smoothness`] that stops the fit (as does a mean
//!   surface error of [`StrainFitSettings::tolerance`]). Started soft, the
//!   fit follows the first, partly wrong correspondences into rough strains
//!   (on the level-0 thenar at the fist: stretches down to the 1/3 bound and
//!   a 1.7 mm largest error left; started stiff: 0.87–1.07 and 0.19 mm).
//!
//! # References
//! - Wang, B., Matcuk, G., Barbič, J. (2021). Modeling of personalized anatomy using plastic strains. ACM TOG 40(2).
//! - Zheng, M., Wang, B., Huang, J., Barbič, J. (2022). Simulation of hand anatomy using medical imaging. ACM TOG 41(6).
//! - Nocedal, J., Wright, S. (2006). Numerical Optimization, 2nd ed., §7.1 (Newton–CG), §10.3 (Levenberg–Marquardt).
//! - Besl, P., McKay, N. (1992). A method for registration of 3-D shapes. IEEE PAMI 14(2).
//! - Amberg, B., Romdhani, S., Vetter, T. (2007). Optimal step nonrigid ICP algorithms for surface registration. CVPR.

pub mod adjoint;
pub mod attached_organ;
pub mod log_strain;
pub mod objective;
pub mod report;
pub mod smoothness;

use std::time::Instant;

use nalgebra::Vector3;

use crate::fem::PlasticStrain;
use crate::fit::contraction::objective::dot;
use crate::fit::error::StrainFitError;
use crate::geometry::TargetSurface;
use crate::solver::{NewtonSolver, QuasistaticProblem};
use adjoint::EquilibriumSensitivity;
use log_strain::{log_parameters, log_strain, strains_from_log};
use objective::SurfaceObjective;
pub use report::{OuterIteration, StrainFit, StrainFitReport, StrainFitSeconds, StrainFitSettings};
use smoothness::Smoothness;

/// Fits the strains of `problem` (its mesh, material and attachments, the
/// targets already at the pose) so that the equilibrium's boundary `faces`
/// match `target`, starting from the strains `initial` (any SPD field) and
/// the positions `start` (near the equilibrium under `initial` at the pose:
/// load-step there first, e.g. with [`crate::fit::AttachedOrgan::solve_to_pose`]).
/// The problem is left with the fitted strains.
pub fn fit_strains(
    problem: &mut QuasistaticProblem,
    faces: &[[u32; 3]],
    target: &TargetSurface,
    initial: &[PlasticStrain],
    start: &[Vector3<f64>],
    settings: &StrainFitSettings,
) -> Result<StrainFit, StrainFitError> {
    fit_strains_with(problem, faces, target, initial, start, settings, |_| {})
}

/// [`fit_strains`], calling `progress` after every outer iteration.
pub fn fit_strains_with(
    problem: &mut QuasistaticProblem,
    faces: &[[u32; 3]],
    target: &TargetSurface,
    initial: &[PlasticStrain],
    start: &[Vector3<f64>],
    settings: &StrainFitSettings,
    progress: impl FnMut(&OuterIteration),
) -> Result<StrainFit, StrainFitError> {
    fit_strains_to_all(
        problem,
        faces,
        std::slice::from_ref(target),
        initial,
        start,
        settings,
        progress,
    )
}

/// [`fit_strains_with`] against several targets at once: one strain field
/// whose equilibrium matches all of them as well as it can (the data term is
/// the mean of the targets' data terms, [`SurfaceObjective::update_all`];
/// the report's errors are pooled, [`crate::geometry::SurfaceError::pooled`]). This is
/// the fit of a muscle in example poses that its pose space cannot tell
/// apart (the same joint angles in the joints it spans, so the same scene),
/// whose scans differ only through the rest of the hand.
pub fn fit_strains_to_all(
    problem: &mut QuasistaticProblem,
    faces: &[[u32; 3]],
    targets: &[TargetSurface],
    initial: &[PlasticStrain],
    start: &[Vector3<f64>],
    settings: &StrainFitSettings,
    mut progress: impl FnMut(&OuterIteration),
) -> Result<StrainFit, StrainFitError> {
    let clock = Instant::now();
    let n_tets = problem.mesh.n_tets();
    check_count("initial strains (one per tet)", n_tets, initial.len())?;
    check_count(
        "start positions (one per vertex)",
        problem.mesh.n_vertices(),
        start.len(),
    )?;
    if faces.is_empty() {
        return Err(StrainFitError::EmptySurface("organ"));
    }
    if targets.is_empty() || targets.iter().any(|t| t.surface.triangles.is_empty()) {
        return Err(StrainFitError::EmptySurface("target"));
    }
    let mut report = StrainFitReport::default();
    let mut solver = NewtonSolver::new(problem, settings.newton)?;
    let mut sensitivity = EquilibriumSensitivity::new(problem, solver.pattern())?;
    let mut smoothness = Smoothness::new(
        &problem.mesh,
        settings.initial_smoothness.max(settings.smoothness),
        settings.anchor,
    );
    let mut data = SurfaceObjective::new(
        &problem.mesh.vertices,
        faces,
        settings.tangential_weight,
        settings.reverse_share,
    );
    let (lo, hi) = (settings.stretch_range.0.ln(), settings.stretch_range.1.max(1.0).ln());
    let theta0 = log_parameters(initial);
    let mut theta = theta0.clone();
    let mut clamped = vec![false; n_tets];
    clamp_all(&mut theta, lo, hi, &mut clamped);
    let mut x = start.to_vec();
    problem.set_strains(&strains_from_log(&theta))?;
    let t = Instant::now();
    let first = solver.solve(problem, &mut x)?;
    report.seconds.equilibrium += t.elapsed().as_secs_f64();
    report.equilibrium_solves += 1;
    report.newton_iterations += first.iterations;
    if !first.converged {
        return Err(StrainFitError::StartNotConverged {
            residual: first.residual,
            iterations: first.iterations,
        });
    }
    let objective = |data: &SurfaceObjective, smoothness: &Smoothness, x: &[Vector3<f64>], theta: &[f64]| {
        data.value(x) + smoothness.value(theta, &theta0)
    };
    let mut mu: Option<f64> = None;
    let mut previous_error: Option<f64> = None;
    for outer in 0..settings.outer_iterations {
        let t = Instant::now();
        let (error, reverse_error) = data.update_all(&x, targets);
        report.seconds.correspondences += t.elapsed().as_secs_f64();
        if outer == 0 {
            report.error_before = error;
            report.reverse_error_before = reverse_error;
            report.objective.0 = objective(&data, &smoothness, &x, &theta);
        }
        let mean = 0.5 * (error.mean + reverse_error.mean);
        if mean <= settings.tolerance {
            report.converged = true;
            break;
        }
        if previous_error.is_some_and(|p| p - mean < settings.relative_decrease * p) {
            // stalled at this stiffness: lower it, or stop at the last one
            if smoothness.smoothness > settings.smoothness {
                smoothness.smoothness = (smoothness.smoothness * settings.smoothness_step).max(settings.smoothness);
            } else {
                report.converged = true;
                break;
            }
        }
        previous_error = Some(mean);
        report.outer_iterations += 1;
        let mut it = OuterIteration {
            error,
            reverse_error,
            smoothness: smoothness.smoothness,
            ..Default::default()
        };
        let mut j = objective(&data, &smoothness, &x, &theta);
        for _ in 0..settings.inner_iterations {
            // linearize at the current equilibrium
            let t = Instant::now();
            sensitivity.linearize(problem, &x, &theta)?;
            report.projected_hessians += sensitivity.projected as usize;
            let mut grad = sensitivity.adjoint_gradient(&data.gradient(&x));
            for (g, r) in grad.iter_mut().zip(smoothness.gradient(&theta, &theta0)) {
                *g += r;
            }
            report.seconds.linearization += t.elapsed().as_secs_f64();
            // Gauss–Newton step by CG
            let t = Instant::now();
            let mut gauss_newton = |v: &[f64]| -> Vec<f64> {
                let dx = sensitivity.shape_change(v);
                let mut out = sensitivity.shape_change_transpose(&data.apply_hessian(&dx));
                for (o, r) in out.iter_mut().zip(smoothness.apply_hessian(v)) {
                    *o += r;
                }
                out
            };
            let damping = *mu.get_or_insert_with(|| {
                let a = dot(&grad, &gauss_newton(&grad));
                let m = dot(&grad, &smoothness.apply_metric(&grad));
                settings.damping * (a / m.max(f64::MIN_POSITIVE)).max(f64::MIN_POSITIVE)
            });
            let (step, cg_iterations, model_curvature) = damped_step(
                &mut gauss_newton,
                &smoothness,
                damping,
                &grad,
                settings.cg_iterations,
                settings.cg_tolerance,
            );
            report.seconds.cg += t.elapsed().as_secs_f64();
            report.cg_iterations += cg_iterations;
            it.cg_iterations += cg_iterations;
            let slope = dot(&grad, &step);
            if slope >= 0.0 {
                break;
            }
            // δᵀ(A + ∇²R)δ of the undamped model
            let curvature = model_curvature - damping * dot(&step, &smoothness.apply_metric(&step));
            // trust region: no tet's log-strain moves by more than max_step (Frobenius);
            // then a line search on the true objective, equilibria warm-started
            let mut alpha = trust_step(&step, settings.max_step);
            let full = alpha;
            let mut accepted = None;
            for _ in 0..=settings.max_backtracks {
                let mut trial: Vec<f64> = theta.iter().zip(&step).map(|(a, d)| a + alpha * d).collect();
                let mut trial_clamped = clamped.clone();
                clamp_all(&mut trial, lo, hi, &mut trial_clamped);
                problem.set_strains(&strains_from_log(&trial))?;
                let mut xt = x.clone();
                let t = Instant::now();
                let solved = solver.solve(problem, &mut xt);
                report.seconds.equilibrium += t.elapsed().as_secs_f64();
                report.equilibrium_solves += 1;
                if let Ok(r) = &solved {
                    report.newton_iterations += r.iterations;
                }
                let jt = match solved {
                    Ok(r) if r.converged => objective(&data, &smoothness, &xt, &trial),
                    _ => f64::INFINITY,
                };
                if jt <= j + 1e-4 * alpha * slope {
                    accepted = Some((trial, xt, jt, trial_clamped));
                    break;
                }
                report.rejected_trials += 1;
                alpha *= 0.5;
            }
            let Some((trial, xt, jt, trial_clamped)) = accepted else {
                report.stalls += 1;
                problem.set_strains(&strains_from_log(&theta))?;
                mu = Some(damping * 10.0);
                break;
            };
            // Levenberg–Marquardt update of the damping
            let predicted = -(alpha * slope + 0.5 * alpha * alpha * curvature);
            let ratio = (j - jt) / predicted.max(f64::MIN_POSITIVE);
            mu = Some(if alpha < full {
                damping * 4.0
            } else if ratio > 0.75 && full == 1.0 {
                damping / 3.0
            } else if ratio < 0.25 {
                damping * 2.0
            } else {
                damping
            });
            let decrease = j - jt;
            theta = trial;
            x = xt;
            clamped = trial_clamped;
            report.steps += 1;
            it.steps += 1;
            let small = decrease < settings.relative_decrease * j;
            j = jt;
            if small {
                break;
            }
        }
        it.objective = j;
        it.elapsed = clock.elapsed().as_secs_f64();
        report.history.push(it);
        progress(&it);
    }
    // final state
    let strains = strains_from_log(&theta);
    problem.set_strains(&strains)?;
    (report.error_after, report.reverse_error_after) = data.update_all(&x, targets);
    report.objective.1 = objective(&data, &smoothness, &x, &theta);
    report.clamped_tets = clamped.iter().filter(|&&c| c).count();
    report.tets_at_bound = strains
        .iter()
        .filter(|s| {
            let e = s.eigenvalues();
            e[0] <= settings.stretch_range.0 * (1.0 + 1e-9) || e[2] >= settings.stretch_range.1 * (1.0 - 1e-9)
        })
        .count();
    report.stretch_extremes = strains.iter().fold((f64::INFINITY, 0.0f64), |(a, b), s| {
        let e = s.eigenvalues();
        (a.min(e[0]), b.max(e[2]))
    });
    report.inverted_tets = problem.count_inverted(&x);
    report.seconds.total = clock.elapsed().as_secs_f64();
    Ok(StrainFit {
        strains,
        positions: x,
        report,
    })
}

fn check_count(what: &'static str, expected: usize, got: usize) -> Result<(), StrainFitError> {
    if expected == got {
        Ok(())
    } else {
        Err(StrainFitError::Count { what, expected, got })
    }
}

/// The largest step length along `step` (per-tet log-strain parameters)
/// that moves no tet's log-strain by more than `max_step` (Frobenius), at most 1.
pub fn trust_step(step: &[f64], max_step: f64) -> f64 {
    let largest = step
        .chunks_exact(6)
        .map(|d| log_strain(d).frobenius_squared().sqrt())
        .fold(0.0, f64::max);
    (max_step / largest.max(f64::MIN_POSITIVE)).min(1.0)
}

/// Clamps every tet's log-strain eigenvalues into `[lo, hi]`, marking the clamped ones.
pub fn clamp_all(theta: &mut [f64], lo: f64, hi: f64, clamped: &mut [bool]) {
    for (six, c) in theta.chunks_exact_mut(6).zip(clamped.iter_mut()) {
        let mut l = log_strain(six);
        if l.clamp(lo, hi) {
            six.copy_from_slice(&l.0);
            *c = true;
        }
    }
}

/// The damped Gauss–Newton step $(J^T J + \mu M)\,d = -g$, with $M$ the
/// smoothness metric, by `conjugate_gradients`: `(step, CG iterations,
/// model curvature)`. Also the step of the seed's Eq. 5 fit
/// (the lab's marker fit).
pub fn damped_step(
    mut gauss_newton: impl FnMut(&[f64]) -> Vec<f64>,
    smoothness: &Smoothness,
    damping: f64,
    grad: &[f64],
    max_iterations: usize,
    tolerance: f64,
) -> (Vec<f64>, usize, f64) {
    let rhs: Vec<f64> = grad.iter().map(|g| -g).collect();
    conjugate_gradients(
        |v| {
            let mut out = gauss_newton(v);
            for (o, m) in out.iter_mut().zip(smoothness.apply_metric(v)) {
                *o += damping * m;
            }
            out
        },
        &rhs,
        max_iterations,
        tolerance,
    )
}

/// Conjugate gradients for the SPD operator `apply` from zero: returns the
/// solution, the iterations and $x^T A x$.
fn conjugate_gradients(
    mut apply: impl FnMut(&[f64]) -> Vec<f64>,
    b: &[f64],
    max_iterations: usize,
    tolerance: f64,
) -> (Vec<f64>, usize, f64) {
    let mut x = vec![0.0; b.len()];
    let mut r = b.to_vec();
    let mut p = r.clone();
    let mut rr = dot(&r, &r);
    let stop = tolerance * tolerance * rr;
    let mut iterations = 0;
    while iterations < max_iterations && rr > stop {
        let ap = apply(&p);
        let pap = dot(&p, &ap);
        if pap <= 0.0 || !pap.is_finite() {
            break;
        }
        let alpha = rr / pap;
        for i in 0..x.len() {
            x[i] += alpha * p[i];
            r[i] -= alpha * ap[i];
        }
        let rr_new = dot(&r, &r);
        let beta = rr_new / rr;
        rr = rr_new;
        for i in 0..p.len() {
            p[i] = r[i] + beta * p[i];
        }
        iterations += 1;
    }
    // A x = b - r, so xᵀ A x = xᵀ b - xᵀ r
    let curvature = dot(&x, b) - dot(&x, &r);
    (x, iterations, curvature)
}
