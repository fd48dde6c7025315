//! The softest modes of the shipped hand's exact Hessian at its example
//! poses: the few eigenpairs of smallest eigenvalue, found by subspace
//! inverse iteration with the sparse Cholesky factor and a Rayleigh–Ritz
//! step, and which organs and vertices carry them.
//!
//! A mode whose eigenvalue is near zero is a direction along which the
//! equilibrium is barely defined: a residual tolerance does not pin the
//! shape there, and two solves may end far apart along it.
//!
//! ```sh
//! cargo run --release -p handsim-lab --example soft_modes -- [MODES] [POSE...]
//! ```
//! MODES (default 4) eigenpairs per pose; POSE names example poses
//! (default: all). The runtime is driven through the example poses in order
//! (3 frames a move, as `tests/runtime_examples.rs`), each pose's shape is
//! solved tightly with the example's stored strains, and the Hessian is taken
//! there.

use handsim::body::HandBody;
use handsim::model::HandModel;
use handsim::runtime::{Runtime, RuntimeSettings};
use handsim::skeleton::Pose;
use handsim::solver::cholesky::SparseCholesky;
use handsim::solver::{AssemblyBuffers, HessianPattern, NewtonSettings, NewtonSolver};
use nalgebra::{DMatrix, Vector3};

const FRAMES_PER_MOVE: usize = 3;
const SWEEPS: usize = 40;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let modes: usize = args.next().map(|a| a.parse()).transpose()?.unwrap_or(4);
    let wanted: Vec<String> = args.collect();
    let model = HandModel::load("assets/hand".as_ref())?;
    let assets = model.pose_space.clone().ok_or("the hand has no per-pose strains")?;
    let settings = RuntimeSettings::default();
    let mut runtime = Runtime::new(model.clone(), settings.clone())?;
    let (reference, mut reference_state) = HandBody::new(&model, &settings.body)?;
    let mut solver = NewtonSolver::new(
        &reference_state.problem,
        NewtonSettings {
            tolerance: 1e-8,
            max_iterations: 100,
            exact_hessian_below: f64::INFINITY,
            exact_hessian_retry: 1.0,
            ..Default::default()
        },
    )?;
    let p = reference.pieces;
    println!(
        "loose pieces: {} ({} tets), {} vertices tied to the rest of their organ, {} out of reach, {} pieces left loose",
        p.pieces, p.tets, p.tied, p.unreached, p.loose
    );
    let pattern = solver.pattern().clone();
    let mut cholesky = SparseCholesky::new(&pattern, faer::Par::Seq)?;
    let mut buffers = AssemblyBuffers::default();
    let mut previous = Pose::default();
    for (e, example) in assets.examples.iter().enumerate() {
        for f in 1..=FRAMES_PER_MOVE {
            runtime.set_pose(Pose::lerp(&previous, &example.pose, f as f64 / FRAMES_PER_MOVE as f64));
            runtime.step()?;
        }
        previous = example.pose;
        if !wanted.is_empty() && !wanted.contains(&example.name) {
            continue;
        }
        let strains = assets.example_strains(&model.organs, e);
        reference_state.problem.set_strains(&strains)?;
        reference_state
            .problem
            .attachments
            .clone_from(&runtime.body_state().problem.attachments);
        let mut x = runtime.positions().to_vec();
        let report = solver.solve(&reference_state.problem, &mut x)?;
        reference_state.problem.assemble(&x, &pattern, false, &mut buffers);
        let values = buffers.values();
        let definite = cholesky.factorize_unshifted(&pattern, values).is_ok();
        if !definite {
            cholesky.factorize(&pattern, values)?;
        }
        let (vals, vecs) = softest_modes(&pattern, values, &mut cholesky, modes);
        println!(
            "{}: tight solve {} iterations (residual {:.1e}); exact Hessian {}",
            example.name,
            report.iterations,
            report.residual,
            if definite { "definite" } else { "indefinite (shifted)" }
        );
        for (m, lambda) in vals.iter().enumerate() {
            let mut per_vertex: Vec<(usize, f64)> = (0..x.len())
                .map(|v| {
                    let d = Vector3::from_fn(|i, _| vecs[(pattern.dof(v, i), m)]);
                    (v, d.norm_squared())
                })
                .collect();
            let mut organs: Vec<(String, f64)> = reference
                .organs
                .iter()
                .map(|o| (o.name.clone(), o.vertices.clone().map(|v| per_vertex[v].1).sum::<f64>()))
                .collect();
            organs.sort_by(|a, b| b.1.total_cmp(&a.1));
            per_vertex.sort_by(|a, b| b.1.total_cmp(&a.1));
            let top: Vec<String> = per_vertex
                .iter()
                .take(5)
                .map(|(v, w)| format!("{v} ({:.0} %)", 100.0 * w))
                .collect();
            let share: Vec<String> = organs
                .iter()
                .take(3)
                .map(|(n, w)| format!("{n} {:.0} %", 100.0 * w))
                .collect();
            let energy_per_100um = 0.5 * lambda * 1e-8;
            println!(
                "  mode {m}: eigenvalue {lambda:.3e} N/m (0.1 mm along it: {energy_per_100um:.1e} J); vertices {}; organs {}",
                top.join(", "),
                share.join(", ")
            );
        }
    }
    Ok(())
}

/// The `k` smallest eigenpairs of the symmetric matrix (upper CSC values in
/// `pattern`, permuted order) by subspace inverse iteration with its factor.
fn softest_modes(
    pattern: &HessianPattern,
    values: &[f64],
    cholesky: &mut SparseCholesky,
    k: usize,
) -> (Vec<f64>, DMatrix<f64>) {
    let n = pattern.n_dofs;
    // deterministic start: a smooth mix of coordinates
    let mut q = DMatrix::from_fn(n, k, |i, j| ((i * (j + 1)) as f64 * 0.618_033_988_7).fract() - 0.5);
    orthonormalize(&mut q);
    for _ in 0..SWEEPS {
        for j in 0..k {
            let mut col: Vec<f64> = q.column(j).iter().copied().collect();
            cholesky.solve_in_place(&mut col);
            q.column_mut(j).copy_from_slice(&col);
        }
        orthonormalize(&mut q);
    }
    let hq = DMatrix::from_fn(n, k, |_, _| 0.0);
    let mut hq = hq;
    for j in 0..k {
        let col: Vec<f64> = q.column(j).iter().copied().collect();
        let y = matvec(pattern, values, &col);
        hq.column_mut(j).copy_from_slice(&y);
    }
    let t = q.transpose() * &hq;
    let t = (&t + t.transpose()) * 0.5;
    let eig = t.symmetric_eigen();
    let mut order: Vec<usize> = (0..k).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let rotated = &q * &eig.eigenvectors;
    let vals = order.iter().map(|&i| eig.eigenvalues[i]).collect();
    let vecs = DMatrix::from_fn(n, k, |r, c| rotated[(r, order[c])]);
    (vals, vecs)
}

fn orthonormalize(q: &mut DMatrix<f64>) {
    for j in 0..q.ncols() {
        for i in 0..j {
            let d = q.column(i).dot(&q.column(j));
            let qi = q.column(i).into_owned();
            q.column_mut(j).axpy(-d, &qi, 1.0);
        }
        let norm = q.column(j).norm();
        q.column_mut(j).unscale_mut(norm);
    }
}

/// $y = H x$ for the upper-stored symmetric matrix.
fn matvec(pattern: &HessianPattern, values: &[f64], x: &[f64]) -> Vec<f64> {
    let mut y = vec![0.0; x.len()];
    for col in 0..pattern.n_dofs {
        let range = pattern.col_ptr[col] as usize..pattern.col_ptr[col + 1] as usize;
        for (&row, &v) in pattern.row_idx[range.clone()].iter().zip(&values[range]) {
            let row = row as usize;
            y[row] += v * x[col];
            if row != col {
                y[col] += v * x[row];
            }
        }
    }
    y
}
