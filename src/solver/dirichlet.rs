//! Sparse SPD solves with Dirichlet (fixed-value) constraints, one symbolic
//! analysis for any set of fixed vertices.
//!
//! To minimize $\tfrac12 x^T A x$ with $x_i = \bar x_i$ fixed on a set $C$, the
//! free values solve $A_{FF}\, x_F = -A_{FC}\, \bar x_C$. Instead of extracting
//! $A_{FF}$ (whose pattern changes with $C$), the solver keeps the full
//! pattern and replaces each fixed row and column by the diagonal entry
//! $A_{ii}$ alone, with right-hand side $A_{ii} \bar x_i$:
//! $$\begin{pmatrix} A_{FF} & 0 \\ 0 & D_{CC} \end{pmatrix}
//! \begin{pmatrix} x_F \\ x_C \end{pmatrix} =
//! \begin{pmatrix} -A_{FC} \bar x_C \\ D_{CC} \bar x_C \end{pmatrix}.$$
//! The matrix is symmetric positive definite whenever $A_{FF}$ is (for the
//! Laplacian and biharmonic operators: when every connected piece of the mesh
//! has a fixed vertex), and the sparsity pattern never changes, so the
//! symbolic Cholesky analysis (faer, AMD ordering, through
//! [`SparseCholesky::from_upper`]) is done once and each new constraint set
//! costs one numeric factorization — what the active-set iterations of the
//! bounded biharmonic weights need.

use faer::Par;

use super::cholesky::SparseCholesky;
use crate::fem::operators::SymmetricCsr;

/// A Dirichlet-constrained sparse solve failed.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum LinearSolveError {
    /// The symbolic Cholesky analysis failed (out of memory, index overflow).
    #[error("symbolic Cholesky analysis failed: {0}")]
    Symbolic(String),
    /// The Dirichlet-reduced matrix is not positive definite: some piece of
    /// the mesh has no fixed vertex.
    #[error(
        "the Dirichlet-reduced system is not positive definite (pivot {pivot}): a piece of the mesh has no fixed vertex"
    )]
    NotPositiveDefinite {
        /// Failing pivot (in faer's permuted order).
        pivot: usize,
    },
}

/// A reusable Dirichlet solver for one symmetric matrix.
pub struct DirichletSolver {
    matrix: SymmetricCsr,
    /// (n + 1) column offsets of the upper triangle (CSC).
    col_ptr: Vec<u32>,
    /// Row indices of the upper triangle, sorted within each column.
    row_idx: Vec<u32>,
    /// Position in `matrix.values` of each upper-triangle entry.
    source: Vec<u32>,
    /// Upper-triangle values of the current system.
    values: Vec<f64>,
    cholesky: SparseCholesky,
    /// Numeric factorizations done so far.
    pub factorizations: usize,
}

impl std::fmt::Debug for DirichletSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DirichletSolver")
            .field("n", &self.matrix.n())
            .field("nnz", &self.matrix.nnz())
            .field("factor_nnz", &self.cholesky.factor_nnz())
            .field("factorizations", &self.factorizations)
            .finish()
    }
}

impl DirichletSolver {
    /// Symbolic analysis of `matrix` (once).
    pub fn new(matrix: SymmetricCsr) -> Result<Self, LinearSolveError> {
        let n = matrix.n();
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::new();
        let mut source = Vec::new();
        col_ptr.push(0u32);
        // column j of the upper triangle = row j's entries with i ≤ j (symmetry)
        for j in 0..n {
            for p in matrix.offsets[j]..matrix.offsets[j + 1] {
                let i = matrix.cols[p];
                if i as usize <= j {
                    row_idx.push(i);
                    source.push(p as u32);
                }
            }
            col_ptr.push(row_idx.len() as u32);
        }
        let cholesky = SparseCholesky::from_upper(&col_ptr, &row_idx, true, Par::Seq)
            .map_err(|e| LinearSolveError::Symbolic(e.0))?;
        let values = vec![0.0; row_idx.len()];
        Ok(Self {
            matrix,
            col_ptr,
            row_idx,
            source,
            values,
            cholesky,
            factorizations: 0,
        })
    }

    /// The matrix $A$.
    pub fn matrix(&self) -> &SymmetricCsr {
        &self.matrix
    }

    /// Stored values of the Cholesky factor (its fill).
    pub fn factor_nnz(&self) -> usize {
        self.cholesky.factor_nnz()
    }

    /// Minimizes $\tfrac12 x^T A x$ subject to $x_i = $ `fixed[i]` where that
    /// is `Some`; returns $x$ (fixed entries exactly their values). Fails when
    /// the reduced matrix is not positive definite (a piece of the mesh with no
    /// fixed vertex).
    pub fn solve(&mut self, fixed: &[Option<f64>]) -> Result<Vec<f64>, LinearSolveError> {
        let n = self.matrix.n();
        assert_eq!(fixed.len(), n, "one constraint slot per unknown");
        let a = &self.matrix;
        let diagonal = |i: usize| {
            let d = a.get(i, i);
            if d > 0.0 { d } else { 1.0 }
        };
        for j in 0..n {
            for p in self.col_ptr[j] as usize..self.col_ptr[j + 1] as usize {
                let i = self.row_idx[p] as usize;
                self.values[p] = if i == j {
                    if fixed[i].is_some() {
                        diagonal(i)
                    } else {
                        a.values[self.source[p] as usize]
                    }
                } else if fixed[i].is_some() || fixed[j].is_some() {
                    0.0
                } else {
                    a.values[self.source[p] as usize]
                };
            }
        }
        let mut rhs = vec![0.0; n];
        for i in 0..n {
            rhs[i] = match fixed[i] {
                Some(v) => diagonal(i) * v,
                None => {
                    let (cols, vals) = a.row(i);
                    -cols
                        .iter()
                        .zip(vals)
                        .filter_map(|(&j, &aij)| fixed[j as usize].map(|v| aij * v))
                        .sum::<f64>()
                }
            };
        }
        self.cholesky
            .factorize_upper(&self.col_ptr, &self.row_idx, &self.values)
            .map_err(|pivot| LinearSolveError::NotPositiveDefinite { pivot })?;
        self.factorizations += 1;
        self.cholesky.solve_in_place(&mut rhs);
        for (x, f) in rhs.iter_mut().zip(fixed) {
            if let Some(v) = f {
                *x = *v;
            }
        }
        Ok(rhs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fem::operators::stiffness_laplacian;
    use crate::procedural::box_grid;
    use nalgebra::Vector3;

    #[test]
    fn reproduces_a_linear_field_from_its_boundary_values_and_matches_a_dense_solve() {
        let grid = box_grid(Vector3::new(0.02, 0.02, 0.04), [2, 2, 4]).unwrap();
        let mesh = &grid.mesh;
        let k = stiffness_laplacian(mesh);
        let mut solver = DirichletSolver::new(k.clone()).unwrap();
        // linear fields are harmonic: fixing the ends to a linear function reproduces it
        let exact: Vec<f64> = mesh.vertices.iter().map(|p| 5.0 * p.z + 1.0).collect();
        let fixed: Vec<Option<f64>> = (0..mesh.n_vertices())
            .map(|v| (grid.grid[v][2] == 0 || grid.grid[v][2] == 4).then_some(exact[v]))
            .collect();
        let x = solver.solve(&fixed).unwrap();
        for v in 0..mesh.n_vertices() {
            assert!((x[v] - exact[v]).abs() < 1e-12, "vertex {v}: {} vs {}", x[v], exact[v]);
        }
        // an arbitrary constraint set against the dense reduced solve
        let fixed: Vec<Option<f64>> = (0..mesh.n_vertices())
            .map(|v| match v % 7 {
                0 => Some(1.0),
                3 => Some(-0.5),
                _ => None,
            })
            .collect();
        let x = solver.solve(&fixed).unwrap();
        let free: Vec<usize> = (0..mesh.n_vertices()).filter(|&v| fixed[v].is_none()).collect();
        let a = nalgebra::DMatrix::from_fn(free.len(), free.len(), |r, c| k.get(free[r], free[c]));
        let b = nalgebra::DVector::from_fn(free.len(), |r, _| {
            -(0..mesh.n_vertices())
                .filter_map(|j| fixed[j].map(|v| k.get(free[r], j) * v))
                .sum::<f64>()
        });
        let dense = a.cholesky().unwrap().solve(&b);
        for (r, &v) in free.iter().enumerate() {
            assert!((x[v] - dense[r]).abs() < 1e-10, "vertex {v}");
        }
        assert_eq!(solver.factorizations, 2);
    }
}
