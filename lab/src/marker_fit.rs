//! The seed's abandoned pose-space fit with sparse markers (Zheng et al.
//! 2022, supplementary §2.1, Eq. 5–6, one block of its block-coordinate
//! descent: pose $k$ with the other poses frozen), reproduced for the
//! stability table.
//!
//! $$\min_{\theta}\ \frac12 \|L\theta\|^2_V +
//! \frac{\alpha}{2}\, \frac{1}{M} \sum_{m=1}^{M} \frac{\|x^*_{v_m}(\theta) - t_m\|^2}{\ell^2} +
//! \frac{\gamma}{2}\, \|\theta - \bar\theta\|^2_V
//! \qquad\text{s.t.}\quad \nabla_x E(x^*, \exp\theta) = 0,$$
//! with $\theta = \log s_k$ the log-strains of the pose ([`handsim::fit::strain::log_strain`]),
//! $L$ the tet umbrella Laplacian and $\|\cdot\|_V$ the volume-weighted
//! Frobenius norm of [`handsim::fit::Smoothness`], $M$ markers: surface
//! vertices $v_m$ with targets $t_m$ (the seed's $E_{MI}$ and $E_a$ together,
//! both sparse), $\ell$ = [`MarkerFitSettings::length_scale`] so that
//! $\alpha$ and $\gamma$ are dimensionless as in the seed, and
//! $\bar\theta = \log \bar s_k$ the pose-space blend of the neighbouring
//! poses' strains ($\bar s_k = \sum_{i \in N(k)} w_{ki} s_i$, held fixed). The
//! equilibrium is enforced exactly (the adjoint gradient of
//! [`handsim::fit::EquilibriumSensitivity`]); steps are Gauss–Newton by
//! conjugate gradients with Levenberg–Marquardt damping and an Armijo line
//! search that re-solves the equilibrium, as in [`handsim::fit::strain`]
//! (the markers are fixed material points, so there is no correspondence
//! loop). Eigenvalues of $\log s_k$ are clamped into
//! $\ln$ [`MarkerFitSettings::stretch_range`].
//!
//! The seed's finding: the $\gamma$ term is dense, the markers are sparse,
//! and the shape of $\bar s_k$ does not meet the markers, so for
//! $\alpha > \gamma$ the surface reaches each marker with a local bump and
//! follows $\bar s_k$ elsewhere; for $\alpha < \gamma$ it misses the markers.
//!
//! # References
//! - Zheng, M., Wang, B., Huang, J., Barbič, J. (2022). Simulation of hand anatomy using medical imaging. ACM TOG 41(6), supplementary material §2.1.
//! - Wang, B., Matcuk, G., Barbič, J. (2021). Modeling of personalized anatomy using plastic strains. ACM TOG 40(2).
//! - Nocedal, J., Wright, S. (2006). Numerical Optimization, 2nd ed., §7.1, §10.3.

use nalgebra::Vector3;

use handsim::fem::PlasticStrain;
use handsim::fit::contraction::objective::dot;
use handsim::fit::strain::log_strain::{log_parameters, strains_from_log};
use handsim::fit::strain::{clamp_all, damped_step, trust_step};
use handsim::fit::{EquilibriumSensitivity, Smoothness, StrainFitError};
use handsim::solver::{NewtonSettings, NewtonSolver, QuasistaticProblem};

/// A marker: a mesh vertex and where it should be.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Marker {
    /// The vertex.
    pub vertex: usize,
    /// Its target, m.
    pub target: Vector3<f64>,
}

/// Settings of the Eq. 5 fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarkerFitSettings {
    /// $\alpha$, the markers' weight (dimensionless).
    pub alpha: f64,
    /// $\gamma$, the weight of the pull toward the blend (dimensionless).
    pub gamma: f64,
    /// $\ell$, the length that makes the marker term dimensionless, m. Default 1 mm.
    pub length_scale: f64,
    /// Gauss–Newton steps at most. Default 40.
    pub steps: usize,
    /// CG iterations per step at most. Default 200.
    pub cg_iterations: usize,
    /// CG relative residual. Default 1e-4.
    pub cg_tolerance: f64,
    /// Largest change of one tet's $\log F_p$ per step (Frobenius). Default 0.1.
    pub max_step: f64,
    /// Line-search halvings before giving up. Default 10.
    pub max_backtracks: usize,
    /// Stop when a step lowers the objective by less than this fraction. Default 1e-6.
    pub relative_decrease: f64,
    /// Smallest and largest stretch allowed. Default (1/3, 3).
    pub stretch_range: (f64, f64),
    /// Newton settings of the equilibrium solves. Default: tolerance 1e-8, 100 iterations.
    pub newton: NewtonSettings,
}

impl Default for MarkerFitSettings {
    fn default() -> Self {
        Self {
            alpha: 1.0,
            gamma: 1.0,
            length_scale: 1e-3,
            steps: 40,
            cg_iterations: 200,
            cg_tolerance: 1e-4,
            max_step: 0.1,
            max_backtracks: 10,
            relative_decrease: 1e-6,
            stretch_range: (1.0 / 3.0, 3.0),
            newton: NewtonSettings {
                tolerance: 1e-8,
                max_iterations: 100,
                ..NewtonSettings::default()
            },
        }
    }
}

/// What the Eq. 5 fit produced.
#[derive(Clone, Debug)]
pub struct MarkerFit {
    /// (n_tets) the fitted strains $s_k$.
    pub strains: Vec<PlasticStrain>,
    /// (n_vertices) their equilibrium, m.
    pub positions: Vec<Vector3<f64>>,
    /// Accepted steps.
    pub steps: usize,
    /// Objective (times $\ell^2$, m²) at the start and the end.
    pub objective: (f64, f64),
    /// Whether the relative-decrease criterion stopped it (not the step cap).
    pub converged: bool,
}

/// Minimizes Eq. 5 for `problem` (ties at the pose) from the blend
/// `blend` ($\bar s_k$, also the start) and positions `start` near its
/// equilibrium. The problem is left with the fitted strains.
pub fn fit_to_markers(
    problem: &mut QuasistaticProblem,
    markers: &[Marker],
    blend: &[PlasticStrain],
    start: &[Vector3<f64>],
    settings: &MarkerFitSettings,
) -> Result<MarkerFit, StrainFitError> {
    let n_tets = problem.mesh.n_tets();
    if blend.len() != n_tets || start.len() != problem.mesh.n_vertices() {
        return Err(StrainFitError::Count {
            what: "blend strains and start positions",
            expected: n_tets,
            got: blend.len(),
        });
    }
    if let Some(m) = markers.iter().find(|m| m.vertex >= start.len()) {
        return Err(StrainFitError::Count {
            what: "marker vertex below the vertex count",
            expected: start.len(),
            got: m.vertex,
        });
    }
    let l2 = settings.length_scale * settings.length_scale;
    let smoothness = Smoothness::new(&problem.mesh, l2, settings.gamma * l2);
    let weight = settings.alpha / markers.len().max(1) as f64;
    let data = |x: &[Vector3<f64>]| -> f64 {
        markers
            .iter()
            .map(|m| 0.5 * weight * (x[m.vertex] - m.target).norm_squared())
            .sum()
    };
    let (lo, hi) = (settings.stretch_range.0.ln(), settings.stretch_range.1.max(1.0).ln());
    let theta_bar = log_parameters(blend);
    let mut theta = theta_bar.clone();
    let mut solver = NewtonSolver::new(problem, settings.newton)?;
    let mut sensitivity = EquilibriumSensitivity::new(problem, solver.pattern())?;
    let mut x = start.to_vec();
    problem.set_strains(blend)?;
    let first = solver.solve(problem, &mut x)?;
    if !first.converged {
        return Err(StrainFitError::StartNotConverged {
            residual: first.residual,
            iterations: first.iterations,
        });
    }
    let objective = |x: &[Vector3<f64>], theta: &[f64]| data(x) + smoothness.value(theta, &theta_bar);
    let mut j = objective(&x, &theta);
    let j0 = j;
    let (mut steps, mut converged, mut mu) = (0, false, None::<f64>);
    for _ in 0..settings.steps {
        sensitivity.linearize(problem, &x, &theta)?;
        let mut dj_dx = vec![Vector3::zeros(); x.len()];
        for m in markers {
            dj_dx[m.vertex] += (x[m.vertex] - m.target) * weight;
        }
        let mut grad = sensitivity.adjoint_gradient(&dj_dx);
        for (g, r) in grad.iter_mut().zip(smoothness.gradient(&theta, &theta_bar)) {
            *g += r;
        }
        let mut gauss_newton = |v: &[f64]| -> Vec<f64> {
            let dx = sensitivity.shape_change(v);
            let mut w = vec![Vector3::zeros(); dx.len()];
            for m in markers {
                w[m.vertex] += dx[m.vertex] * weight;
            }
            let mut out = sensitivity.shape_change_transpose(&w);
            for (o, r) in out.iter_mut().zip(smoothness.apply_hessian(v)) {
                *o += r;
            }
            out
        };
        let damping = *mu.get_or_insert_with(|| {
            let a = dot(&grad, &gauss_newton(&grad));
            1e-3 * a / dot(&grad, &smoothness.apply_metric(&grad)).max(f64::MIN_POSITIVE)
        });
        let (step, _, _) = damped_step(
            &mut gauss_newton,
            &smoothness,
            damping,
            &grad,
            settings.cg_iterations,
            settings.cg_tolerance,
        );
        let slope = dot(&grad, &step);
        if slope >= 0.0 {
            converged = true;
            break;
        }
        let mut a = trust_step(&step, settings.max_step);
        let full = a;
        let mut accepted = None;
        for _ in 0..=settings.max_backtracks {
            let mut trial: Vec<f64> = theta.iter().zip(&step).map(|(t, d)| t + a * d).collect();
            let mut clamped = vec![false; trial.len() / 6];
            clamp_all(&mut trial, lo, hi, &mut clamped);
            problem.set_strains(&strains_from_log(&trial))?;
            let mut xt = x.clone();
            let jt = match solver.solve(problem, &mut xt) {
                Ok(r) if r.converged => objective(&xt, &trial),
                _ => f64::INFINITY,
            };
            if jt <= j + 1e-4 * a * slope {
                accepted = Some((trial, xt, jt));
                break;
            }
            a *= 0.5;
        }
        let Some((trial, xt, jt)) = accepted else {
            problem.set_strains(&strains_from_log(&theta))?;
            break;
        };
        mu = Some(if a < full { damping * 4.0 } else { damping / 3.0 });
        let small = j - jt < settings.relative_decrease * j;
        (theta, x, j) = (trial, xt, jt);
        steps += 1;
        if small {
            converged = true;
            break;
        }
    }
    let strains = strains_from_log(&theta);
    problem.set_strains(&strains)?;
    Ok(MarkerFit {
        strains,
        positions: x,
        steps,
        objective: (j0, j),
        converged,
    })
}
