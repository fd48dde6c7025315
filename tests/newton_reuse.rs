//! Reuse of the Cholesky factor ([`FactorReuse`]): PCG with a fresh factor is
//! one iteration, with a stale one it still solves the system; with reuse on,
//! a bar stretch and a sequence of frames converge to the same tolerance and
//! the same solution as without it, with fewer factorizations than Newton
//! steps.

mod common;

use common::*;
use handsim::solver::cholesky::SparseCholesky;
use handsim::solver::reuse::{PcgOutcome, PcgWorkspace, Shift, pcg, symmetric_product};
use handsim::solver::{AssemblyBuffers, FactorReuse, NewtonReport, NewtonSettings, NewtonSolver, QuasistaticProblem};
use nalgebra::Vector3;

fn settings(tolerance: f64, reuse: FactorReuse) -> NewtonSettings {
    NewtonSettings {
        tolerance,
        reuse,
        ..Default::default()
    }
}

/// How far apart two solutions that each reached `tolerance` may be: each is
/// within $\|g\|_2 / \lambda_{min}(H)$ of the true minimum (locally quadratic
/// energy), with $\|g\|_2 \le \sqrt{n}\,\|g\|_\infty \le \sqrt{n}\cdot$
/// tolerance $\cdot f_{ref}$ and $\lambda_{min}$ the smallest eigenvalue of
/// the exact Hessian at `x` (dense, small meshes only); times 2 for the two
/// solutions and 2 for the nonlinearity.
fn solution_bound(problem: &QuasistaticProblem, solver: &NewtonSolver, x: &[Vector3<f64>], tolerance: f64) -> f64 {
    let mut buffers = AssemblyBuffers::default();
    problem.assemble(x, solver.pattern(), false, &mut buffers);
    let dense = solver.pattern().to_dense(buffers.values());
    let lambda_min = dense.symmetric_eigen().eigenvalues.min();
    assert!(lambda_min > 0.0, "the exact Hessian at the solution is not definite");
    let n = solver.pattern().n_dofs as f64;
    4.0 * n.sqrt() * tolerance * problem.force_scale() / lambda_min
}

fn max_difference(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> f64 {
    a.iter().zip(b).map(|(p, q)| (p - q).norm()).fold(0.0, f64::max)
}

/// Assembled projected Hessian and $-g$ (permuted) of `problem` at `x`.
fn system(problem: &QuasistaticProblem, solver: &NewtonSolver, x: &[Vector3<f64>]) -> (AssemblyBuffers, Vec<f64>) {
    let mut buffers = AssemblyBuffers::default();
    problem.assemble(x, solver.pattern(), true, &mut buffers);
    let mut b = vec![0.0; solver.pattern().n_dofs];
    solver.pattern().to_permuted(buffers.gradient(), &mut b);
    b.iter_mut().for_each(|v| *v = -*v);
    (buffers, b)
}

#[test]
fn pcg_with_a_fresh_factor_takes_one_iteration_and_a_stale_one_still_solves() {
    let (_, problem) = small_bar([2, 2, 6], Vector3::new(0.004, 0.0, 0.006));
    let solver = NewtonSolver::new(&problem, NewtonSettings::default()).unwrap();
    let pattern = solver.pattern();
    let x0 = jitter(&problem.mesh.vertices, &mut rng(7), 0.0005);
    let (h0, b0) = system(&problem, &solver, &x0);
    let mut chol = SparseCholesky::new(pattern, faer::Par::Seq).unwrap();
    chol.factorize(pattern, h0.values()).unwrap();
    let mut direct = b0.clone();
    chol.solve_in_place(&mut direct);
    let mut d = vec![0.0; b0.len()];
    let mut ws = PcgWorkspace::default();
    let outcome = pcg(
        &mut chol,
        pattern,
        h0.values(),
        Shift::None,
        &b0,
        &mut d,
        1e-10,
        20,
        &mut ws,
    );
    assert_eq!(outcome, PcgOutcome::Converged(1));
    let scale = direct.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let err = d.iter().zip(&direct).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(err < 1e-9 * scale, "PCG {err:e} off the direct solve (scale {scale:e})");

    // the same factor for the system at other positions: more iterations, same answer
    let x1 = jitter(&problem.mesh.vertices, &mut rng(8), 0.001);
    let (h1, b1) = system(&problem, &solver, &x1);
    let outcome = pcg(
        &mut chol,
        pattern,
        h1.values(),
        Shift::None,
        &b1,
        &mut d,
        1e-10,
        200,
        &mut ws,
    );
    assert!(matches!(outcome, PcgOutcome::Converged(k) if k > 1), "{outcome:?}");
    let mut residual = vec![0.0; b1.len()];
    symmetric_product(pattern, h1.values(), Shift::None, &d, &mut residual);
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    residual.iter_mut().zip(&b1).for_each(|(r, b)| *r -= b);
    assert!(
        norm(&residual) <= 1e-10 * norm(&b1) * 1.0001,
        "{:e}",
        norm(&residual) / norm(&b1)
    );

    // a negative definite matrix is refused at the first direction
    let negated: Vec<f64> = h1.values().iter().map(|v| -v).collect();
    let outcome = pcg(
        &mut chol,
        pattern,
        &negated,
        Shift::None,
        &b1,
        &mut d,
        1e-10,
        200,
        &mut ws,
    );
    assert_eq!(outcome, PcgOutcome::NegativeCurvature(1));
}

#[test]
fn symmetric_product_matches_the_dense_matrix_with_shifts() {
    let (_, problem) = small_bar([1, 2, 3], Vector3::new(0.001, 0.0, 0.002));
    let solver = NewtonSolver::new(&problem, NewtonSettings::default()).unwrap();
    let pattern = solver.pattern();
    let x = jitter(&problem.mesh.vertices, &mut rng(9), 0.0005);
    let (h, _) = system(&problem, &solver, &x);
    let dense = pattern.to_dense(h.values());
    let v: Vec<f64> = (0..pattern.n_dofs).map(|i| (i as f64 * 0.37).sin()).collect();
    // dense is in original DOF order, v in permuted order
    let mut v_orig = vec![0.0; v.len()];
    for vert in 0..problem.mesh.n_vertices() {
        for i in 0..3 {
            v_orig[3 * vert + i] = v[pattern.dof(vert, i)];
        }
    }
    let expected = &dense * nalgebra::DVector::from_vec(v_orig.clone());
    for (shift, diag) in [
        (Shift::None, 0.0),
        (Shift::Uniform(3.0), 3.0),
        (Shift::Scaled(0.5), f64::NAN),
    ] {
        let mut y = vec![0.0; v.len()];
        symmetric_product(pattern, h.values(), shift, &v, &mut y);
        for vert in 0..problem.mesh.n_vertices() {
            for i in 0..3 {
                let (p, o) = (pattern.dof(vert, i), 3 * vert + i);
                let add = if diag.is_nan() { 0.5 * dense[(o, o)].abs() } else { diag };
                let want = expected[o] + add * v_orig[o];
                assert!(
                    (y[p] - want).abs() <= 1e-9 * want.abs().max(1.0),
                    "{shift:?}: {} vs {want}",
                    y[p]
                );
            }
        }
    }
}

#[test]
fn bar_stretch_with_reuse_converges_to_the_same_solution() {
    let (_, problem) = small_bar([2, 2, 8], Vector3::new(0.006, 0.0, 0.008));
    let tolerance = 1e-9;
    let mut solvers =
        [FactorReuse::OFF, FactorReuse::ON].map(|r| NewtonSolver::new(&problem, settings(tolerance, r)).unwrap());
    let results: Vec<Solved> = solvers
        .iter_mut()
        .map(|s| {
            let mut x = problem.mesh.vertices.clone();
            let report = s.solve(&problem, &mut x).unwrap();
            assert!(report.converged && report.residual <= tolerance, "{report}");
            (x, report)
        })
        .collect();
    let (off, on) = (&results[0], &results[1]);
    assert_eq!(off.1.pcg_steps, 0);
    assert!(off.1.factorizations >= off.1.iterations, "{}", off.1);
    let bound = solution_bound(&problem, &solvers[0], &off.0, tolerance);
    let diff = max_difference(&off.0, &on.0);
    assert!(diff <= bound, "solutions {diff:e} m apart, bound {bound:e} m");
    assert!(on.1.pcg_steps > 0, "{}", on.1);
    assert!(on.1.factorizations < on.1.iterations, "{}", on.1);
}

fn frames(reuse: FactorReuse, tolerance: f64) -> (QuasistaticProblem, NewtonSolver, Vec<Solved>) {
    bend_frames(settings(tolerance, reuse))
}

#[test]
fn frame_sequence_with_reuse_matches_and_factorizes_less_than_it_iterates() {
    let tolerance = 1e-8;
    let (problem, solver, off) = frames(FactorReuse::OFF, tolerance);
    let (_, _, on) = frames(FactorReuse::ON, tolerance);
    for (f, ((x_off, r_off), (x_on, r_on))) in off.iter().zip(&on).enumerate() {
        assert!(r_off.converged && r_on.converged, "frame {f}: {r_off} / {r_on}");
        assert!(r_on.residual <= tolerance, "frame {f}: {r_on}");
        let bound = solution_bound(&problem, &solver, x_off, tolerance);
        let diff = max_difference(x_off, x_on);
        assert!(
            diff <= bound,
            "frame {f}: solutions {diff:e} m apart, bound {bound:e} m"
        );
    }
    let sum = |runs: &[Solved], f: fn(&NewtonReport) -> usize| runs.iter().map(|(_, r)| f(r)).sum::<usize>();
    let (iterations, factorizations) = (sum(&on, |r| r.iterations), sum(&on, |r| r.factorizations));
    assert!(
        factorizations < iterations,
        "{factorizations} factorizations in {iterations} Newton steps"
    );
    assert!(factorizations < sum(&off, |r| r.factorizations));
    // the factor is kept from frame to frame: some frame needs none at all
    assert!(
        on.iter().any(|(_, r)| r.iterations > 0 && r.factorizations == 0),
        "{:?}",
        on.iter().map(|(_, r)| r.factorizations).collect::<Vec<_>>()
    );
}

#[test]
fn singular_hessian_with_reuse_is_regularized_and_converges() {
    // no attachments: the projected Hessian is singular and needs a shift
    let (_, mut problem) = small_bar([2, 2, 3], Vector3::zeros());
    problem.attachments.attachments.clear();
    let mut x = jitter(&problem.mesh.vertices, &mut rng(41), 0.0005);
    let mut solver = NewtonSolver::new(&problem, settings(1e-6, FactorReuse::ON)).unwrap();
    let report = solver.solve(&problem, &mut x).unwrap();
    assert!(report.converged, "{report}");
    assert!(report.regularizations > 0, "{report}");
    assert!(report.energy < 1e-12, "{report}");
}
