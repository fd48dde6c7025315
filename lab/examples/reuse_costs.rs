//! What the pieces of a Newton step of the level-0 hand cost, for judging
//! factor reuse ([`handsim::solver::FactorReuse`]): the projected Hessian
//! assembly, an energy evaluation, the numeric
//! Cholesky factorization, one pair of triangular solves and one Hessian–vector
//! product (a PCG iteration is one of each), plus the PCG iterations a fresh
//! factor needs (1) and those a factor of the previous frame needs.
//!
//! The hand is posed a third of the way from rest to a fist (frame 10 of a
//! 30-frame sequence) and solved; every operation then runs `REPS` times
//! (default 15), interleaved so that they share the host's noise, and the
//! median is printed.
//!
//! Run: `cargo run --release -p handsim-lab --no-default-features --example reuse_costs [-- REPS]`

use std::time::Instant;

use faer::Par;
use handsim::body::{BodySettings, HandBody};
use handsim::model::HandModel;
use handsim::skeleton::{Pose, Skeleton};
use handsim::solver::cholesky::SparseCholesky;
use handsim::solver::reuse::{PcgWorkspace, Shift, pcg, symmetric_product};
use handsim::solver::{AssemblyBuffers, NewtonSettings, NewtonSolver};

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let reps: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(15);
    let dir = std::path::Path::new("assets/hand");
    let model = if dir.join("manifest.json").exists() {
        HandModel::load(dir)?
    } else {
        handsim::procedural::generate_hand(0)?
    };
    let (body, mut state) = HandBody::new(&model, &BodySettings::default())?;
    let mut skeleton = handsim::skeleton::Skeleton::new(model.skeleton.clone());
    let settings = NewtonSettings {
        tolerance: 1e-4,
        max_iterations: 100,
        ..Default::default()
    };
    let mut solver = NewtonSolver::new(&state.problem, settings)?;
    let mut x = state.problem.mesh.vertices.clone();
    let pose = |s: &mut Skeleton, f: f64| s.set_pose(&Pose::lerp(&Pose::default(), &Pose::fist(), f));
    for f in 1..=10 {
        pose(&mut skeleton, f as f64 / 30.0);
        body.move_bones(&mut state, skeleton.transforms(), &mut x);
        body.solve(&mut state, &mut solver, &mut x)?;
    }
    let pattern = solver.pattern().clone();
    let problem = &state.problem;
    let mut buffers = AssemblyBuffers::default();
    problem.assemble(&x, &pattern, true, &mut buffers);
    let mut chol = SparseCholesky::new(&pattern, Par::Seq)?;
    chol.factorize(&pattern, buffers.values())?;
    let n = pattern.n_dofs;
    let mut v = vec![0.0; n];
    pattern.to_permuted(buffers.gradient(), &mut v);
    let mut y = vec![0.0; n];
    let mut times = vec![Vec::new(); 5];
    let mut lap = |i: usize, t: Instant| times[i].push(t.elapsed().as_secs_f64() * 1e3);
    for _ in 0..reps {
        let t = Instant::now();
        problem.assemble(&x, &pattern, true, &mut buffers);
        lap(0, t);
        let t = Instant::now();
        std::hint::black_box(problem.energy(&x));
        lap(1, t);
        let t = Instant::now();
        chol.factorize(&pattern, buffers.values())?;
        lap(2, t);
        y.copy_from_slice(&v);
        let t = Instant::now();
        chol.solve_in_place(&mut y);
        lap(3, t);
        let t = Instant::now();
        symmetric_product(&pattern, buffers.values(), Shift::None, &v, &mut y);
        lap(4, t);
    }
    println!(
        "level-0 hand: {} tets, {} DOFs, {} Hessian nonzeros (upper), {} factor nonzeros; {} threads; median of {reps}, ms:",
        problem.mesh.n_tets(),
        n,
        pattern.nnz(),
        chol.factor_nnz(),
        rayon::current_num_threads()
    );
    let names = [
        "projected Hessian assembly",
        "energy",
        "numeric factorization",
        "triangular solves (one pair)",
        "Hessian-vector product",
    ];
    for (name, t) in names.iter().zip(times.iter_mut()) {
        println!("  {name:30} {:8.2}", median(t));
    }

    // PCG: with the fresh factor, and with this frame's factor at the next frame
    let b: Vec<f64> = v.iter().map(|g| -g).collect();
    let mut d = vec![0.0; n];
    let mut ws = PcgWorkspace::default();
    let fresh = pcg(
        &mut chol,
        &pattern,
        buffers.values(),
        Shift::None,
        &b,
        &mut d,
        1e-2,
        50,
        &mut ws,
    );
    pose(&mut skeleton, 11.0 / 30.0);
    body.move_bones(&mut state, skeleton.transforms(), &mut x);
    let problem = &state.problem;
    problem.assemble(&x, &pattern, true, &mut buffers);
    pattern.to_permuted(buffers.gradient(), &mut v);
    let b: Vec<f64> = v.iter().map(|g| -g).collect();
    let stale = pcg(
        &mut chol,
        &pattern,
        buffers.values(),
        Shift::None,
        &b,
        &mut d,
        1e-2,
        50,
        &mut ws,
    );
    println!("  PCG to 1e-2 with the fresh factor: {fresh:?}; at the next frame's warm start with it: {stale:?}");
    Ok(())
}
