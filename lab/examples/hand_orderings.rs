//! Fill and factorization time of the combined hand body's Hessian for each
//! fill-reducing ordering (one numeric factorization, median of 5), then the
//! ordering the solver picks factored by faer on one thread and by the
//! tree-parallel factorization on two (`solver::tree_cholesky`), in `f64` and
//! in `f32` (`FactorPrecision::Single`), alternately, with the triangular solve.
//!
//! Run: `cargo run --release -p handsim-lab --example hand_orderings [-- LOD] [--auto-only]`
//! (`--auto-only`: only the second table).

use std::time::Instant;

use handsim::body::{BodySettings, HandBody};
use handsim::solver::cholesky::SparseCholesky;
use handsim::solver::{AssemblyBuffers, FactorPrecision, FillOrdering, HessianPattern};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let auto_only = args.iter().any(|a| a == "--auto-only");
    let lod: u8 = args.iter().find_map(|s| s.parse().ok()).unwrap_or(0);
    let model = handsim::procedural::generate_hand(lod)?;
    let (_, state) = HandBody::new(&model, &BodySettings::default())?;
    let x = state.problem.mesh.vertices.clone();
    println!(
        "hand body, level {lod}: {} tets, {} DOFs",
        state.problem.mesh.n_tets(),
        3 * state.problem.mesh.n_vertices()
    );
    let orderings: &[FillOrdering] = if auto_only {
        &[]
    } else {
        println!("| ordering | symbolic ms | factor nnz (M) | numeric factorization ms (1 thread) |");
        println!("|---|---|---|---|");
        &[
            FillOrdering::Amd,
            FillOrdering::VertexAmd,
            FillOrdering::NestedDissection,
            FillOrdering::ReverseCuthillMcKee,
        ]
    };
    for &ordering in orderings {
        let t = Instant::now();
        let pattern = HessianPattern::new(&state.problem.mesh, &state.problem.attachments, ordering)?;
        let mut chol = SparseCholesky::new(&pattern, faer::Par::Seq)?;
        let sym = t.elapsed().as_secs_f64();
        let mut buffers = AssemblyBuffers::default();
        state.problem.assemble(&x, &pattern, true, &mut buffers);
        let factor_ms = median_ms(5, || {
            chol.factorize(&pattern, buffers.values()).expect("factorize");
        });
        println!(
            "| {ordering:?} | {:.0} | {:.2} | {factor_ms:.1} |",
            sym * 1e3,
            chol.factor_nnz() as f64 / 1e6,
        );
    }

    let pattern = HessianPattern::new(&state.problem.mesh, &state.problem.attachments, FillOrdering::Auto)?;
    let mut buffers = AssemblyBuffers::default();
    state.problem.assemble(&x, &pattern, true, &mut buffers);
    println!(
        "\n| ordering Auto | factorization | numeric factorization ms, median (min) of 15 | triangular solve ms, median (min) |"
    );
    println!("|---|---|---|---|");
    let mut seq = SparseCholesky::new(&pattern, faer::Par::Seq)?;
    let mut tree = SparseCholesky::new(&pattern, faer::Par::rayon(2))?;
    let mut single = SparseCholesky::new(&pattern, faer::Par::rayon(2))?.with_precision(FactorPrecision::Single);
    let mut rhs = vec![1.0; x.len() * 3];
    for round in 0..3 {
        for (name, chol) in [
            ("faer, sequential", &mut seq),
            ("tree-parallel, 2 workers", &mut tree),
            ("tree-parallel, 2 workers, f32 factor", &mut single),
        ] {
            if round == 0 && name.starts_with("tree") && !chol.is_tree_parallel() {
                println!("(the elimination tree does not split: faer's sequential factorization below)");
            }
            let (factor_ms, factor_min) = median_min_ms(15, || {
                chol.factorize(&pattern, buffers.values()).expect("factorize");
            });
            let (solve_ms, solve_min) = median_min_ms(15, || chol.solve_in_place(&mut rhs));
            println!("| | {name} | {factor_ms:.1} ({factor_min:.1}) | {solve_ms:.2} ({solve_min:.2}) |");
        }
    }
    Ok(())
}

/// Median wall time of `runs` calls, in milliseconds.
fn median_ms(runs: usize, f: impl FnMut()) -> f64 {
    median_min_ms(runs, f).0
}

/// Median and least wall time of `runs` calls, in milliseconds (the least is
/// the steadier figure on a shared host).
fn median_min_ms(runs: usize, mut f: impl FnMut()) -> (f64, f64) {
    let mut times: Vec<f64> = (0..runs)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    (times[runs / 2], times[0])
}
