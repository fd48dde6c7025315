//! Sparse Cholesky factorization of the Hessian with faer: the symbolic
//! analysis (elimination tree, supernodes, fill-reducing ordering) is done once
//! per [`HessianPattern`]; every Newton iteration reuses it for a numeric
//! factorization $H = L L^T$ into a preallocated buffer.
//!
//! A factorization that meets a non-positive pivot (the projected Hessian is
//! only semi-definite: e.g. a body with a free rigid mode) is retried with a
//! diagonal shift $H + \delta I$, $\delta$ growing tenfold per retry from
//! $10^{-10}\,\max_i H_{ii}$; every retry is counted.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LltRef, SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

use super::pattern::HessianPattern;
use super::tree_cholesky::TreeCholesky;

/// The symbolic analysis failed (out of memory, or an index overflow).
#[derive(Debug, thiserror::Error)]
#[error("symbolic Cholesky analysis failed: {0}")]
pub struct SymbolicError(pub String);

/// Factorization could not be made positive definite even with the largest shift.
#[derive(Debug, thiserror::Error, Clone, Copy, PartialEq)]
#[error(
    "Cholesky factorization failed: non-positive pivot at (permuted) index {index} after {retries} diagonal shifts"
)]
pub struct FactorizationError {
    /// Permuted index of the failing pivot.
    pub index: usize,
    /// Shifts tried.
    pub retries: usize,
}

/// What one (possibly retried) factorization did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FactorizationInfo {
    /// Number of shifted retries (0 when the first attempt succeeded).
    pub retries: usize,
    /// The diagonal shift finally used (0 when none).
    pub shift: f64,
}

/// Maximum number of shifted retries.
pub const MAX_SHIFT_RETRIES: usize = 12;

/// A reusable sparse Cholesky factorization for one pattern.
pub struct SparseCholesky {
    symbolic: SymbolicCholesky<u32>,
    l_values: Vec<f64>,
    shifted: Vec<f64>,
    mem: MemBuffer,
    /// The tree-parallel numeric factorization, used when `par` asks for
    /// threads and the elimination tree splits (see [`super::tree_cholesky`]);
    /// otherwise faer's sequential one.
    tree: Option<TreeCholesky>,
}

impl std::fmt::Debug for SparseCholesky {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SparseCholesky")
            .field("n", &self.symbolic.nrows())
            .field("factor_nnz", &self.l_values.len())
            .finish()
    }
}

impl SparseCholesky {
    /// Symbolic analysis of `pattern` (once per model); `par` as for [`SparseCholesky::from_upper`].
    pub fn new(pattern: &HessianPattern, par: Par) -> Result<Self, SymbolicError> {
        Self::from_upper(&pattern.col_ptr, &pattern.row_idx, pattern.faer_amd, par)
    }

    /// Symbolic analysis of any symmetric matrix given by the pattern of its
    /// upper triangle in CSC form: `col_ptr` (n + 1 offsets) and `row_idx`
    /// (rows sorted within each column, diagonal included), with faer's AMD
    /// ordering when `amd` (else the natural order). Used for the scalar
    /// (one DOF per vertex) Laplacian systems of the offline fit. A parallel
    /// `par` asks for the tree-parallel numeric factorization
    /// ([`super::tree_cholesky`]); `Par::Seq`, or a tree that does not split,
    /// gets faer's sequential one, and the solves follow the factorization.
    ///
    /// Panics if the pattern is not a valid CSC structure.
    pub fn from_upper(col_ptr: &[u32], row_idx: &[u32], amd: bool, par: Par) -> Result<Self, SymbolicError> {
        let n = col_ptr.len().saturating_sub(1);
        let sym = SymbolicSparseColMatRef::new_checked(n, n, col_ptr, None, row_idx);
        let ordering = if amd {
            SymmetricOrdering::Amd
        } else {
            SymmetricOrdering::Identity
        };
        let symbolic = factorize_symbolic_cholesky(sym, Side::Upper, ordering, CholeskySymbolicParams::default())
            .map_err(|e| SymbolicError(format!("{e:?}")))?;
        let req = StackReq::any_of(&[
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]);
        let mem = MemBuffer::try_new(req).map_err(|e| SymbolicError(format!("{e:?}")))?;
        let l_values = vec![0.0; symbolic.len_val()];
        let analysis = Self {
            symbolic,
            l_values,
            shifted: Vec::new(),
            mem,
            tree: None,
        };
        Ok(match par {
            Par::Seq => analysis,
            _ => analysis.tree_parallel(col_ptr, row_idx),
        })
    }

    /// Switches the numeric factorization to the tree-parallel one
    /// ([`super::tree_cholesky`]) for the pattern this analysis was made
    /// from, where its elimination tree splits; elsewhere it stays faer's
    /// sequential one (faer's own parallel factorization was slower than
    /// its sequential one on every mesh measured here: README, Speed).
    pub fn tree_parallel(mut self, col_ptr: &[u32], row_idx: &[u32]) -> Self {
        self.tree = TreeCholesky::new(&self.symbolic, col_ptr, row_idx);
        self
    }

    /// Whether the numeric factorization is the tree-parallel one
    /// ([`super::tree_cholesky`]; asked for by a parallel `par`, and used when
    /// the elimination tree splits).
    pub fn is_tree_parallel(&self) -> bool {
        self.tree.is_some()
    }

    /// The factor's values (faer's supernodal or simplicial layout).
    pub fn factor_values(&self) -> &[f64] {
        &self.l_values
    }

    /// Number of stored values of the factor $L$ (its fill).
    pub fn factor_nnz(&self) -> usize {
        self.l_values.len()
    }

    /// Numeric factorization of the matrix with `pattern` and `values`,
    /// retrying with a growing diagonal shift if needed.
    pub fn factorize(
        &mut self,
        pattern: &HessianPattern,
        values: &[f64],
    ) -> Result<FactorizationInfo, FactorizationError> {
        let n = pattern.n_dofs;
        let sym = SymbolicSparseColMatRef::new_checked(n, n, &pattern.col_ptr, None, &pattern.row_idx);
        let first = self.try_factorize(SparseColMatRef::new(sym, values));
        let index = match first {
            Ok(()) => return Ok(FactorizationInfo::default()),
            Err(index) => index,
        };
        let max_diag = pattern
            .diagonal
            .iter()
            .map(|&d| values[d as usize].abs())
            .fold(0.0f64, f64::max)
            .max(f64::MIN_POSITIVE);
        let mut shift = 1e-10 * max_diag;
        let mut last = index;
        for retry in 1..=MAX_SHIFT_RETRIES {
            self.shifted.clear();
            self.shifted.extend_from_slice(values);
            for &d in &pattern.diagonal {
                self.shifted[d as usize] += shift;
            }
            let shifted = std::mem::take(&mut self.shifted);
            let result = self.try_factorize(SparseColMatRef::new(sym, &shifted));
            self.shifted = shifted;
            match result {
                Ok(()) => {
                    return Ok(FactorizationInfo { retries: retry, shift });
                }
                Err(index) => last = index,
            }
            shift *= 10.0;
        }
        Err(FactorizationError {
            index: last,
            retries: MAX_SHIFT_RETRIES,
        })
    }

    /// Numeric factorization of $H + \delta\,\mathrm{diag}(|H|)$ (a shift
    /// scaled to each diagonal entry, so soft and stiff tissue are damped
    /// alike); `Err(pivot)` when it is not positive definite.
    pub fn factorize_scaled_shift(
        &mut self,
        pattern: &HessianPattern,
        values: &[f64],
        delta: f64,
    ) -> Result<(), usize> {
        let n = pattern.n_dofs;
        let sym = SymbolicSparseColMatRef::new_checked(n, n, &pattern.col_ptr, None, &pattern.row_idx);
        self.shifted.clear();
        self.shifted.extend_from_slice(values);
        for &d in &pattern.diagonal {
            self.shifted[d as usize] += delta * values[d as usize].abs();
        }
        let shifted = std::mem::take(&mut self.shifted);
        let result = self.try_factorize(SparseColMatRef::new(sym, &shifted));
        self.shifted = shifted;
        result
    }

    /// Numeric factorization without any shift; `Err(pivot)` when the matrix
    /// is not numerically positive definite.
    pub fn factorize_unshifted(&mut self, pattern: &HessianPattern, values: &[f64]) -> Result<(), usize> {
        let n = pattern.n_dofs;
        let sym = SymbolicSparseColMatRef::new_checked(n, n, &pattern.col_ptr, None, &pattern.row_idx);
        self.try_factorize(SparseColMatRef::new(sym, values))
    }

    /// Numeric factorization without any shift of a matrix with the upper
    /// triangular CSC pattern given to [`SparseCholesky::from_upper`];
    /// `Err(pivot)` when it is not numerically positive definite.
    pub fn factorize_upper(&mut self, col_ptr: &[u32], row_idx: &[u32], values: &[f64]) -> Result<(), usize> {
        let n = col_ptr.len().saturating_sub(1);
        let sym = SymbolicSparseColMatRef::new_checked(n, n, col_ptr, None, row_idx);
        self.try_factorize(SparseColMatRef::new(sym, values))
    }

    fn try_factorize(&mut self, a: SparseColMatRef<'_, u32, f64>) -> Result<(), usize> {
        if let Some(tree) = &mut self.tree {
            return tree.factorize(a.val(), &mut self.l_values);
        }
        let stack = MemStack::new(&mut self.mem);
        self.symbolic
            .factorize_numeric_llt(
                &mut self.l_values,
                a,
                Side::Upper,
                LltRegularization::default(),
                Par::Seq,
                stack,
                Default::default(),
            )
            .map(|_| ())
            .map_err(|e| match e {
                faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index } => index,
            })
    }

    /// Solves $H d = r$ in place (`rhs` in permuted DOF order) with the last
    /// factorization: tree-parallel where the factorization is
    /// ([`super::tree_cholesky`]), else faer's sequential solve.
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) {
        if let Some(tree) = self.tree.as_mut() {
            let perm = self.symbolic.perm().map(|p| p.arrays());
            tree.solve_in_place(perm, &self.l_values, rhs);
            return;
        }
        let n = rhs.len();
        let llt = LltRef::new(&self.symbolic, &self.l_values);
        let stack = MemStack::new(&mut self.mem);
        llt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(rhs, n, 1),
            Par::Seq,
            stack,
        );
    }
}
