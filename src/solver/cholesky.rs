//! Sparse Cholesky factorization of the Hessian with faer: the symbolic
//! analysis (elimination tree, supernodes, fill-reducing ordering) is done once
//! per [`HessianPattern`]; every Newton iteration reuses it for a numeric
//! factorization $H = L L^T$ into a preallocated buffer.
//!
//! A factorization that meets a non-positive pivot (the projected Hessian is
//! only semi-definite: e.g. a body with a free rigid mode) is retried with a
//! diagonal shift $H + \delta I$, $\delta$ growing tenfold per retry from
//! $10^{-10}\,\max_i H_{ii}$; every retry is counted.
//!
//! The factor is `f64` by default. [`FactorPrecision::Single`] computes and
//! stores it in `f32` instead, for solves whose result only has to be a
//! good direction (the runtime's Newton steps): the matrix is assembled in
//! `f64` and rounded as the factorization gathers it, the right-hand side is
//! rounded on the way in and the solution widened on the way out. By the
//! backward stability of Cholesky (Higham 2002, Thm. 10.3) the computed
//! solution solves $(H + \Delta H)\,\hat x = b$ with
//! $|\Delta H| \le c\,n\,u\,|L||L^T|$, $u = 2^{-24}$, a perturbation
//! relative to each entry, so the soft tissue is perturbed relative to its
//! own stiffness, not the tendons'. On the shipped hand's Hessian the `f32`
//! solution is within about $10^{-5}$ of the `f64` one, relative
//! (`tests/tree_cholesky.rs`), far inside what a Newton step at the runtime's tolerance of
//! $10^{-2}$ can tell apart, and the stopping test stays the `f64`
//! gradient.
//!
//! # References
//! - Higham, N. J. (2002). Accuracy and Stability of Numerical Algorithms, 2nd ed. SIAM. Ch. 10.
//! - Buttari, A., Dongarra, J., Langou, J., Langou, J., Luszczek, P., Kurzak, J. (2007). Mixed
//!   precision iterative refinement techniques for the solution of dense linear systems.
//!   Int. J. High Perform. Comput. Appl. 21(4).

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LltRef, SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

use super::pattern::HessianPattern;
use super::tree_cholesky::{FactorScalar, TreeCholesky};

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

/// The scalar the numeric factor is computed and stored in (module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FactorPrecision {
    /// `f64` (the default; the offline solves, whose results are assets).
    #[default]
    Double,
    /// `f32`: about a third less time per factorization and half the factor's
    /// memory and bandwidth; solutions good to about $10^{-5}$ relative on the
    /// hand (the runtime's default, [`crate::runtime::RuntimeSettings`]).
    Single,
}

/// The numeric factor in one precision, with what computes it: the
/// tree-parallel factorization where there is one, else faer's sequential
/// one.
struct Numeric<S: FactorScalar> {
    l_values: Vec<S>,
    tree: Option<TreeCholesky<S>>,
    /// The matrix rounded to `S`, for faer's sequential factorization
    /// (the tree rounds as it gathers); empty for `f64`.
    rounded: Vec<S>,
    /// The right-hand side in `S`, for faer's sequential solve (`f32` only).
    rhs: Vec<S>,
}

/// [`Numeric`] in the precision asked for.
enum Factor {
    Double(Numeric<f64>),
    Single(Numeric<f32>),
}

/// A reusable sparse Cholesky factorization for one pattern.
pub struct SparseCholesky {
    symbolic: SymbolicCholesky<u32>,
    factor: Factor,
    shifted: Vec<f64>,
    mem: MemBuffer,
}

impl std::fmt::Debug for SparseCholesky {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SparseCholesky")
            .field("n", &self.symbolic.nrows())
            .field("factor_nnz", &self.factor_nnz())
            .field("precision", &self.precision())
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
            symbolic.factorize_numeric_llt_scratch::<f32>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f32>(1, Par::Seq),
        ]);
        let mem = MemBuffer::try_new(req).map_err(|e| SymbolicError(format!("{e:?}")))?;
        let factor = Factor::Double(Numeric::new(symbolic.len_val(), None));
        let analysis = Self {
            symbolic,
            factor,
            shifted: Vec::new(),
            mem,
        };
        Ok(match par {
            Par::Seq => analysis,
            _ => analysis.tree_parallel(col_ptr, row_idx),
        })
    }

    /// Switches the numeric factorization to the tree-parallel one
    /// ([`super::tree_cholesky`]) for the pattern this analysis was made
    /// from, where its elimination tree splits; elsewhere it stays faer's
    /// sequential one (faer's own parallel factorization is slower than
    /// its sequential one on every mesh measured here: `docs/performance.md`).
    pub fn tree_parallel(mut self, col_ptr: &[u32], row_idx: &[u32]) -> Self {
        match &mut self.factor {
            Factor::Double(f) => f.tree = TreeCholesky::new(&self.symbolic, col_ptr, row_idx),
            Factor::Single(f) => f.tree = TreeCholesky::new(&self.symbolic, col_ptr, row_idx),
        }
        self
    }

    /// Switches the numeric factor to `precision` (module docs), keeping the
    /// tree-parallel factorization if there is one. The last factor is lost.
    pub fn with_precision(mut self, precision: FactorPrecision) -> Self {
        if precision == self.precision() {
            return self;
        }
        let len = self.symbolic.len_val();
        self.factor = match std::mem::replace(&mut self.factor, Factor::Double(Numeric::new(0, None))) {
            Factor::Double(f) => Factor::Single(Numeric::new(len, f.tree.and_then(TreeCholesky::with_scalar))),
            Factor::Single(f) => Factor::Double(Numeric::new(len, f.tree.and_then(TreeCholesky::with_scalar))),
        };
        self
    }

    /// The precision of the numeric factor.
    pub fn precision(&self) -> FactorPrecision {
        match self.factor {
            Factor::Double(_) => FactorPrecision::Double,
            Factor::Single(_) => FactorPrecision::Single,
        }
    }

    /// Whether the numeric factorization is the tree-parallel one
    /// ([`super::tree_cholesky`]; asked for by a parallel `par`, and used when
    /// the elimination tree splits).
    pub fn is_tree_parallel(&self) -> bool {
        match &self.factor {
            Factor::Double(f) => f.tree.is_some(),
            Factor::Single(f) => f.tree.is_some(),
        }
    }

    /// Number of stored values of the factor $L$ (its fill).
    pub fn factor_nnz(&self) -> usize {
        self.symbolic.len_val()
    }

    /// Numeric factorization of the matrix with `pattern` and `values`,
    /// retrying with a growing diagonal shift if needed.
    pub fn factorize(
        &mut self,
        pattern: &HessianPattern,
        values: &[f64],
    ) -> Result<FactorizationInfo, FactorizationError> {
        let first = self.try_factorize(&pattern.col_ptr, &pattern.row_idx, values);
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
            let result = self.try_factorize(&pattern.col_ptr, &pattern.row_idx, &shifted);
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
        self.shifted.clear();
        self.shifted.extend_from_slice(values);
        for &d in &pattern.diagonal {
            self.shifted[d as usize] += delta * values[d as usize].abs();
        }
        let shifted = std::mem::take(&mut self.shifted);
        let result = self.try_factorize(&pattern.col_ptr, &pattern.row_idx, &shifted);
        self.shifted = shifted;
        result
    }

    /// Numeric factorization without any shift; `Err(pivot)` when the matrix
    /// is not numerically positive definite.
    pub fn factorize_unshifted(&mut self, pattern: &HessianPattern, values: &[f64]) -> Result<(), usize> {
        self.try_factorize(&pattern.col_ptr, &pattern.row_idx, values)
    }

    /// Numeric factorization without any shift of a matrix with the upper
    /// triangular CSC pattern given to [`SparseCholesky::from_upper`];
    /// `Err(pivot)` when it is not numerically positive definite.
    pub fn factorize_upper(&mut self, col_ptr: &[u32], row_idx: &[u32], values: &[f64]) -> Result<(), usize> {
        self.try_factorize(col_ptr, row_idx, values)
    }

    /// The numeric factorization of the matrix with upper CSC pattern
    /// `col_ptr`, `row_idx` (that of the analysis) and `values`.
    fn try_factorize(&mut self, col_ptr: &[u32], row_idx: &[u32], values: &[f64]) -> Result<(), usize> {
        match &mut self.factor {
            Factor::Double(f) => f.factorize(&self.symbolic, &mut self.mem, col_ptr, row_idx, values),
            Factor::Single(f) => f.factorize(&self.symbolic, &mut self.mem, col_ptr, row_idx, values),
        }
    }

    /// Solves $H d = r$ in place (`rhs` in permuted DOF order) with the last
    /// factorization: tree-parallel where the factorization is
    /// ([`super::tree_cholesky`]), else faer's sequential solve.
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) {
        match &mut self.factor {
            Factor::Double(f) => f.solve_in_place(&self.symbolic, &mut self.mem, rhs),
            Factor::Single(f) => f.solve_in_place(&self.symbolic, &mut self.mem, rhs),
        }
    }
}

impl<S: FactorScalar> Numeric<S> {
    /// A factor of `len` values, computed by `tree` where there is one.
    fn new(len: usize, tree: Option<TreeCholesky<S>>) -> Self {
        Self {
            l_values: vec![S::from_f64(0.0); len],
            tree,
            rounded: Vec::new(),
            rhs: Vec::new(),
        }
    }

    fn factorize(
        &mut self,
        symbolic: &SymbolicCholesky<u32>,
        mem: &mut MemBuffer,
        col_ptr: &[u32],
        row_idx: &[u32],
        values: &[f64],
    ) -> Result<(), usize> {
        // the tree's gather was laid out from this pattern in `new`
        if let Some(tree) = &mut self.tree {
            return tree.factorize(values, &mut self.l_values);
        }
        // faer's sequential factorization takes the matrix in `S`, with its
        // pattern checked (linear in its size)
        let values: &[S] = match S::as_own(values) {
            Some(v) => v,
            None => {
                self.rounded.clear();
                self.rounded.extend(values.iter().map(|&v| S::from_f64(v)));
                &self.rounded
            }
        };
        let n = col_ptr.len().saturating_sub(1);
        let a = SparseColMatRef::new(
            SymbolicSparseColMatRef::new_checked(n, n, col_ptr, None, row_idx),
            values,
        );
        symbolic
            .factorize_numeric_llt(
                &mut self.l_values,
                a,
                Side::Upper,
                LltRegularization::default(),
                Par::Seq,
                MemStack::new(mem),
                Default::default(),
            )
            .map(|_| ())
            .map_err(|e| match e {
                faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index } => index,
            })
    }

    fn solve_in_place(&mut self, symbolic: &SymbolicCholesky<u32>, mem: &mut MemBuffer, rhs: &mut [f64]) {
        if let Some(tree) = self.tree.as_mut() {
            let perm = symbolic.perm().map(|p| p.arrays());
            tree.solve_in_place(perm, &self.l_values, rhs);
            return;
        }
        let n = rhs.len();
        let llt = LltRef::new(symbolic, &self.l_values);
        let solve = |x: &mut [S], mem: &mut MemBuffer| {
            llt.solve_in_place_with_conj(
                Conj::No,
                MatMut::from_column_major_slice_mut(x, n, 1),
                Par::Seq,
                MemStack::new(mem),
            );
        };
        match S::as_own_mut(rhs) {
            Some(x) => solve(x, mem),
            None => {
                self.rhs.clear();
                self.rhs.extend(rhs.iter().map(|&v| S::from_f64(v)));
                solve(&mut self.rhs, mem);
                for (r, &x) in rhs.iter_mut().zip(&self.rhs) {
                    *r = x.to_f64();
                }
            }
        }
    }
}
