//! Chord steps near convergence ([`NewtonSettings::chord_window`]) and the
//! gradient-only assembly they and the lazy Hessian rest on: the gradient
//! pass matches the full assembly and leaves the Hessian alone; with chord
//! steps a warm-started frame sequence reaches the same tolerance and the
//! same solutions as without, with fewer factorizations.

mod common;

use common::*;
use handsim::solver::{AssemblyBuffers, NewtonReport, NewtonSettings, NewtonSolver, QuasistaticProblem};
use nalgebra::Vector3;

#[test]
fn the_gradient_pass_matches_the_full_assembly_and_leaves_the_hessian_alone() {
    let (_, problem) = small_bar([2, 2, 6], Vector3::new(0.004, 0.0, 0.006));
    let solver = NewtonSolver::new(&problem, NewtonSettings::default()).unwrap();
    let x = jitter(&problem.mesh.vertices, &mut rng(3), 0.0008);
    let mut full = AssemblyBuffers::default();
    let e_full = problem.assemble(&x, solver.pattern(), true, &mut full);
    let hessian = full.values().to_vec();
    // the gradient pass into the same buffers, at other positions and back
    let y = jitter(&problem.mesh.vertices, &mut rng(4), 0.0008);
    problem.assemble_gradient(&y, &mut full);
    let e_grad = problem.assemble_gradient(&x, &mut full);
    assert!(
        (e_grad - e_full).abs() <= 1e-12 * e_full.abs(),
        "energy {e_grad:e} against {e_full:e}"
    );
    let mut fresh = AssemblyBuffers::default();
    problem.assemble(&x, solver.pattern(), true, &mut fresh);
    let scale = fresh.gradient().iter().map(|g| g.amax()).fold(0.0, f64::max);
    assert!(scale > 0.0);
    for (v, (a, b)) in full.gradient().iter().zip(fresh.gradient()).enumerate() {
        assert!((a - b).amax() <= 1e-12 * scale, "vertex {v}: {a:?} against {b:?}");
    }
    assert_eq!(
        full.values(),
        &hessian[..],
        "the gradient pass changed the Hessian values"
    );
}

fn frames(chord_window: f64, tolerance: f64) -> (QuasistaticProblem, NewtonSolver, Vec<Solved>) {
    bend_frames(NewtonSettings {
        tolerance,
        chord_window,
        ..Default::default()
    })
}

#[test]
fn chord_steps_reach_the_same_solutions_with_fewer_factorizations() {
    let tolerance = 1e-8;
    let (problem, _, newton) = frames(0.0, tolerance);
    let (_, _, chord) = frames(1e4, tolerance);
    let mut buffers = AssemblyBuffers::default();
    for (f, ((x_n, r_n), (x_c, r_c))) in newton.iter().zip(&chord).enumerate() {
        assert!(r_n.converged && r_c.converged, "frame {f}: {r_n} / {r_c}");
        assert!(r_c.residual <= tolerance, "frame {f}: {r_c}");
        assert_eq!(r_n.chord_steps, 0, "frame {f}: {r_n}");
        assert!(r_c.chord_steps <= r_c.iterations);
        // both stop within the tolerance of the same minimum: the difference is
        // of the order of the step a tolerance-sized force makes (stiffness from
        // the Hessian's diagonal), far below the frame's motion
        let solver = NewtonSolver::new(&problem, NewtonSettings::default()).unwrap();
        problem.assemble(x_n, solver.pattern(), false, &mut buffers);
        let k_min = solver
            .pattern()
            .diagonal
            .iter()
            .map(|&d| buffers.values()[d as usize])
            .fold(f64::INFINITY, f64::min);
        let bound = 1e3 * tolerance * problem.force_scale() / k_min;
        let diff = x_n.iter().zip(x_c).map(|(p, q)| (p - q).norm()).fold(0.0, f64::max);
        assert!(
            diff <= bound.max(1e-9),
            "frame {f}: solutions {diff:e} m apart, bound {bound:e} m"
        );
    }
    let sum = |runs: &[Solved], f: fn(&NewtonReport) -> usize| runs.iter().map(|(_, r)| f(r)).sum::<usize>();
    let chord_steps = sum(&chord, |r| r.chord_steps);
    assert!(chord_steps > 0, "no chord step was taken");
    let (with, without) = (sum(&chord, |r| r.factorizations), sum(&newton, |r| r.factorizations));
    assert!(
        with < without,
        "{with} factorizations with {chord_steps} chord steps, {without} without"
    );
}
