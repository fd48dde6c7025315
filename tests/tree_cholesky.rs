//! The tree-parallel supernodal Cholesky and its triangular solves (`solver::tree_cholesky`), in f64
//! and in f32 (`FactorPrecision::Single`), against
//! faer's sequential one and against dense solves.

use handsim::solver::FactorPrecision;
use handsim::solver::cholesky::SparseCholesky;

/// Upper-triangular CSC pattern and values of an SPD matrix: the 7-point
/// Laplacian of an `nx × ny × nz` grid with 3 DOFs per node coupled by dense
/// 3×3 blocks (like an elasticity Hessian), plus a diagonal shift.
fn grid_matrix(nx: usize, ny: usize, nz: usize) -> (Vec<u32>, Vec<u32>, Vec<f64>) {
    let node = |i: usize, j: usize, k: usize| (k * ny + j) * nx + i;
    let nn = nx * ny * nz;
    let n = 3 * nn;
    let mut cols: Vec<Vec<(u32, f64)>> = vec![Vec::new(); n];
    let mut push = |r: usize, c: usize, v: f64| {
        let (r, c) = (r.min(c), r.max(c));
        cols[c].push((r as u32, v));
    };
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let a = node(i, j, k);
                let mut nbrs = Vec::new();
                if i + 1 < nx {
                    nbrs.push(node(i + 1, j, k));
                }
                if j + 1 < ny {
                    nbrs.push(node(i, j + 1, k));
                }
                if k + 1 < nz {
                    nbrs.push(node(i, j, k + 1));
                }
                for p in 0..3 {
                    for q in p..3 {
                        let v = if p == q { 7.0 + (a % 5) as f64 * 0.1 } else { 0.3 };
                        push(3 * a + p, 3 * a + q, v);
                    }
                }
                for &b in &nbrs {
                    for p in 0..3 {
                        for q in 0..3 {
                            let v = if p == q {
                                -1.0
                            } else {
                                0.05 * ((p + 2 * q + a) % 3) as f64
                            };
                            push(3 * a + p, 3 * b + q, v);
                        }
                    }
                }
            }
        }
    }
    let mut col_ptr = vec![0u32];
    let mut row_idx = Vec::new();
    let mut values = Vec::new();
    for mut c in cols {
        c.sort_by_key(|e| e.0);
        for (r, v) in c {
            row_idx.push(r);
            values.push(v);
        }
        col_ptr.push(row_idx.len() as u32);
    }
    (col_ptr, row_idx, values)
}

/// Largest |a_i - b_i|.
fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max)
}

/// Largest |a_i|.
fn max_abs(a: &[f64]) -> f64 {
    a.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

fn matvec(col_ptr: &[u32], row_idx: &[u32], values: &[f64], x: &[f64]) -> Vec<f64> {
    let n = col_ptr.len() - 1;
    let mut y = vec![0.0; n];
    for c in 0..n {
        for k in col_ptr[c] as usize..col_ptr[c + 1] as usize {
            let r = row_idx[k] as usize;
            y[r] += values[k] * x[c];
            if r != c {
                y[c] += values[k] * x[r];
            }
        }
    }
    y
}

#[test]
fn tree_parallel_factor_solves_like_faer() {
    let (col_ptr, row_idx, values) = grid_matrix(14, 9, 7);
    let n = col_ptr.len() - 1;
    let mut seq = SparseCholesky::from_upper(&col_ptr, &row_idx, true, faer::Par::Seq).unwrap();
    let mut tree = SparseCholesky::from_upper(&col_ptr, &row_idx, true, faer::Par::rayon(2)).unwrap();
    assert!(tree.is_tree_parallel(), "the grid's elimination tree splits");
    seq.factorize_upper(&col_ptr, &row_idx, &values).unwrap();
    tree.factorize_upper(&col_ptr, &row_idx, &values).unwrap();
    let b: Vec<f64> = (0..n).map(|i| ((i * 37) % 11) as f64 - 5.0).collect();
    let mut xs = b.clone();
    seq.solve_in_place(&mut xs);
    let mut xt = b.clone();
    tree.solve_in_place(&mut xt);
    let r = matvec(&col_ptr, &row_idx, &values, &xt);
    let res = max_diff(&r, &b);
    let diff = max_diff(&xs, &xt);
    assert!(res < 1e-9, "residual {res}");
    assert!(diff < 1e-10, "solutions differ by {diff}");
}

#[test]
fn tree_parallel_factor_reports_an_indefinite_matrix() {
    let (col_ptr, row_idx, mut values) = grid_matrix(12, 8, 6);
    let n = col_ptr.len() - 1;
    // one diagonal entry far below zero: not positive definite
    let c = n / 3;
    let diag = col_ptr[c + 1] as usize - 1;
    assert_eq!(row_idx[diag] as usize, c);
    values[diag] = -50.0;
    let mut tree = SparseCholesky::from_upper(&col_ptr, &row_idx, true, faer::Par::rayon(2)).unwrap();
    assert!(tree.is_tree_parallel());
    let pivot = tree.factorize_upper(&col_ptr, &row_idx, &values).unwrap_err();
    assert!(pivot < n, "pivot {pivot} is a permuted index");
    let mut seq = SparseCholesky::from_upper(&col_ptr, &row_idx, true, faer::Par::Seq).unwrap();
    assert!(seq.factorize_upper(&col_ptr, &row_idx, &values).is_err());
}

#[test]
fn tree_parallel_factor_of_the_hand_hessian_matches_faer() {
    use handsim::body::{BodySettings, HandBody};
    use handsim::model::HandModel;
    use handsim::solver::{AssemblyBuffers, FillOrdering, HessianPattern};
    let model = HandModel::load("assets/hand".as_ref()).expect("shipped hand");
    let (_, state) = HandBody::new(&model, &BodySettings::default()).unwrap();
    let x = state.problem.mesh.vertices.clone();
    for ordering in [FillOrdering::Amd, FillOrdering::VertexAmd] {
        let pattern = HessianPattern::new(&state.problem.mesh, &state.problem.attachments, ordering).unwrap();
        let mut buffers = AssemblyBuffers::default();
        state.problem.assemble(&x, &pattern, true, &mut buffers);
        // the rest-pose Hessian is nearly singular (solutions of the two
        // factorizations differ along its soft modes by far more than
        // round-off): a small shift makes the comparison well posed
        let mut values = buffers.values().to_vec();
        let max_diag = pattern.diagonal.iter().map(|&d| values[d as usize]).fold(0.0, f64::max);
        for &d in &pattern.diagonal {
            values[d as usize] += 1e-6 * max_diag;
        }
        let mut seq = SparseCholesky::new(&pattern, faer::Par::Seq).unwrap();
        let mut tree = SparseCholesky::new(&pattern, faer::Par::rayon(2)).unwrap();
        assert!(
            tree.is_tree_parallel(),
            "{ordering:?}: the hand's elimination tree splits"
        );
        seq.factorize(&pattern, &values).unwrap();
        tree.factorize(&pattern, &values).unwrap();
        let n = pattern.n_dofs;
        let b: Vec<f64> = (0..n).map(|i| ((i * 13) % 7) as f64 - 3.0).collect();
        let (mut xs, mut xt) = (b.clone(), b.clone());
        seq.solve_in_place(&mut xs);
        tree.solve_in_place(&mut xt);
        let r = matvec(&pattern.col_ptr, &pattern.row_idx, &values, &xt);
        let scale = max_abs(&xs);
        let res = max_diff(&r, &b);
        let diff = max_diff(&xs, &xt);
        assert!(res < 1e-8 * max_abs(&b), "{ordering:?}: residual {res}");
        assert!(
            diff < 1e-10 * scale,
            "{ordering:?}: solutions differ by {diff} (scale {scale})"
        );
    }
}

/// Relative 2-norm difference of `a` from `b`.
fn rel_diff(a: &[f64], b: &[f64]) -> f64 {
    let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let den: f64 = b.iter().map(|y| y * y).sum();
    (num / den).sqrt()
}

#[test]
fn single_precision_factors_solve_like_double_on_both_paths() {
    let (col_ptr, row_idx, values) = grid_matrix(14, 9, 7);
    let n = col_ptr.len() - 1;
    let b: Vec<f64> = (0..n).map(|i| ((i * 37) % 11) as f64 - 5.0).collect();
    let mut exact = b.clone();
    let mut double = SparseCholesky::from_upper(&col_ptr, &row_idx, true, faer::Par::Seq).unwrap();
    double.factorize_upper(&col_ptr, &row_idx, &values).unwrap();
    double.solve_in_place(&mut exact);
    for par in [faer::Par::Seq, faer::Par::rayon(2)] {
        let mut single = SparseCholesky::from_upper(&col_ptr, &row_idx, true, par)
            .unwrap()
            .with_precision(FactorPrecision::Single);
        assert_eq!(single.precision(), FactorPrecision::Single);
        assert_eq!(
            single.is_tree_parallel(),
            par != faer::Par::Seq,
            "the tree survives the switch"
        );
        single.factorize_upper(&col_ptr, &row_idx, &values).unwrap();
        let mut x = b.clone();
        single.solve_in_place(&mut x);
        let err = rel_diff(&x, &exact);
        println!("grid, {par:?}: f32 solution {err:.2e} from the f64 one");
        // f32 round-off (6e-8) times this grid's condition number (about 30)
        assert!(err < 1e-5, "{par:?}: f32 solution {err:.2e} from the f64 one");
        assert!(err > 0.0, "{par:?}: the solve did run in f32");
        // and back to f64: round-off again
        let mut back = single.with_precision(FactorPrecision::Double);
        back.factorize_upper(&col_ptr, &row_idx, &values).unwrap();
        let mut x = b.clone();
        back.solve_in_place(&mut x);
        assert!(rel_diff(&x, &exact) < 1e-12, "{par:?}: f64 again");
    }
}

#[test]
fn single_precision_factors_report_an_indefinite_matrix() {
    let (col_ptr, row_idx, mut values) = grid_matrix(12, 8, 6);
    let c = (col_ptr.len() - 1) / 3;
    values[col_ptr[c + 1] as usize - 1] = -50.0;
    for par in [faer::Par::Seq, faer::Par::rayon(2)] {
        let mut single = SparseCholesky::from_upper(&col_ptr, &row_idx, true, par)
            .unwrap()
            .with_precision(FactorPrecision::Single);
        assert!(single.factorize_upper(&col_ptr, &row_idx, &values).is_err(), "{par:?}");
    }
}

#[test]
fn single_precision_factor_of_the_hand_hessian_gives_the_double_direction() {
    use handsim::body::{BodySettings, HandBody};
    use handsim::model::HandModel;
    use handsim::solver::{AssemblyBuffers, FillOrdering, HessianPattern};
    let model = HandModel::load("assets/hand".as_ref()).expect("shipped hand");
    let (_, state) = HandBody::new(&model, &BodySettings::default()).unwrap();
    let x = state.problem.mesh.vertices.clone();
    let pattern = HessianPattern::new(&state.problem.mesh, &state.problem.attachments, FillOrdering::Amd).unwrap();
    let mut buffers = AssemblyBuffers::default();
    state.problem.assemble(&x, &pattern, true, &mut buffers);
    let values = buffers.values();
    let n = pattern.n_dofs;
    let b: Vec<f64> = (0..n).map(|i| ((i * 13) % 7) as f64 - 3.0).collect();
    let mut double = SparseCholesky::new(&pattern, faer::Par::rayon(2)).unwrap();
    let mut single = SparseCholesky::new(&pattern, faer::Par::rayon(2))
        .unwrap()
        .with_precision(FactorPrecision::Single);
    double.factorize(&pattern, values).unwrap();
    single.factorize(&pattern, values).unwrap();
    let (mut xd, mut xs) = (b.clone(), b.clone());
    double.solve_in_place(&mut xd);
    single.solve_in_place(&mut xs);
    let err = rel_diff(&xs, &xd);
    let r = matvec(&pattern.col_ptr, &pattern.row_idx, values, &xs);
    let res = rel_diff(&r, &b);
    // 4.3e-6 and 1.6e-6 on the shipped hand; a Newton step at the runtime's tolerance needs far less
    println!("hand Hessian: f32 solution {err:.2e} from the f64 one, relative residual {res:.2e}");
    assert!(err < 1e-3, "f32 solution {err:.2e} from the f64 one");
    assert!(res < 1e-3, "f32 solution's relative residual {res:.2e}");
}
