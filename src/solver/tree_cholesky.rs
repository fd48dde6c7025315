//! Tree-parallel numeric supernodal Cholesky factorization on faer's symbolic
//! analysis, for machines with few cores.
//!
//! faer's supernodal $LL^T$ is left-looking and visits the supernodes one after
//! another; with `Par::rayon` it parallelizes only inside each dense update,
//! which on the hand's Hessian (2,700 supernodes, median width 6) costs more in
//! dispatch than it gains. Here the parallelism is the elimination tree's
//! instead (Liu 1990; the subtree-to-core mapping of Geist & Ng 1989): the
//! subtrees below a small "top" set of supernodes are independent, since a
//! supernode is updated only by its descendants, so they are dealt to two
//! workers by work (longest first), each factoring its subtrees in the same
//! left-looking way, and the top supernodes, the largest dense blocks, are then
//! factored after them. Every dense kernel is faer's, sequential: with faer's
//! parallel kernels in the top the factorization is slower, and so is the
//! rayon-parallel work after it (the strain interpolation takes 0.60 s
//! against 0.40 s on 40 frames of the demo). The second worker is a scoped
//! thread of its own (about 50 µs to start, against 20 ms of work), so the
//! factorization does not depend on what rayon's pool is doing.
//!
//! For every supernode $s$ with columns $J_s$ and off-diagonal rows $R_s$
//! (the symbolic analysis gives both), in elimination order:
//! $$L_{J_s \cup R_s,\,J_s} \leftarrow A_{J_s \cup R_s,\,J_s} -
//!   \sum_{d \prec s} L_{J_s \cup R_s,\,J_d}\,L_{J_s,\,J_d}^T,\qquad
//!   L_{J_s J_s} \leftarrow \mathrm{chol}(L_{J_s J_s}),\qquad
//!   L_{R_s J_s} \leftarrow L_{R_s J_s} L_{J_s J_s}^{-T},$$
//! the sum over the descendants $d$ whose rows meet $J_s$. The values are laid
//! out exactly as faer lays them out, so faer's triangular solves could use
//! them as they are; the result equals faer's sequential factor up to the
//! order of floating-point sums (tested). The triangular solves split the
//! same way (`solve`: the subtrees in parallel, the top alone).
//!
//! # References
//! - Liu, J. W. H. (1990). The role of elimination trees in sparse factorization. SIAM J. Matrix Anal. Appl. 11(1).
//! - Geist, G. A., Ng, E. (1989). Task scheduling for parallel sparse Cholesky factorization. Int. J. Parallel Program. 18(4).
//! - Ng, E., Peyton, B. (1993). Block sparse Cholesky algorithms on advanced uniprocessor computers. SIAM J. Sci. Comput. 14(5).

use std::ops::Range;

mod solve;

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::{LltError, LltRegularization, cholesky_in_place, cholesky_in_place_scratch};
use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::prelude::{Reborrow, ReborrowMut};
use faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky;
use faer::sparse::linalg::cholesky::{SymbolicCholesky, SymbolicCholeskyRaw};
use faer::traits::RealField;
use faer::{Accum, MatMut, MatRef, Par};

/// The scalar a factor is stored and computed in: `f64`, or `f32` for a
/// factor that only has to give Newton a direction
/// ([`super::cholesky::FactorPrecision`]). The matrix and the right-hand
/// sides stay `f64`; they are rounded on the way in and widened on the way
/// out.
pub trait FactorScalar: RealField + Copy + Send + Sync + 'static {
    /// `v` rounded to this type.
    fn from_f64(v: f64) -> Self;
    /// `self` widened to `f64`.
    fn to_f64(self) -> f64;
    /// `values` as this type without a copy, where it is `f64`.
    fn as_own(values: &[f64]) -> Option<&[Self]>;
    /// `values` as this type without a copy, where it is `f64`.
    fn as_own_mut(values: &mut [f64]) -> Option<&mut [Self]>;
}

impl FactorScalar for f64 {
    #[inline(always)]
    fn from_f64(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    fn as_own(values: &[f64]) -> Option<&[Self]> {
        Some(values)
    }
    fn as_own_mut(values: &mut [f64]) -> Option<&mut [Self]> {
        Some(values)
    }
}

impl FactorScalar for f32 {
    #[inline(always)]
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    fn as_own(_: &[f64]) -> Option<&[Self]> {
        None
    }
    fn as_own_mut(_: &mut [f64]) -> Option<&mut [Self]> {
        None
    }
}

/// Dense updates with fewer multiply-adds than this are done by a plain loop
/// (faer's matmul dispatch costs more than the work below it).
const SMALL_UPDATE: usize = 2048;

/// The most top supernodes tried when balancing the two workers.
const MAX_TOP_EXPANSIONS: usize = 256;

/// One supernode's shape.
#[derive(Clone, Debug)]
struct Supernode {
    /// First column.
    start: usize,
    /// Past-the-last column.
    end: usize,
    /// Its off-diagonal row indices, `row_idx[rows]`.
    rows: Range<usize>,
    /// Its values, `l_values[values]` (column-major, `end - start` columns of
    /// `end - start + rows.len()` rows).
    values: Range<usize>,
    /// Descendants that update it: (supernode, first of its rows at or after `start`,
    /// how many of its rows fall in `start..end`).
    updates: Vec<(u32, u32, u32)>,
    /// Its entries of $A$: `a_entries[entries]`.
    entries: Range<usize>,
}

/// The tree-parallel factorization of one symbolic analysis (see the module
/// docs), computing a factor of scalar `S`.
pub struct TreeCholesky<S: FactorScalar = f64> {
    n: usize,
    supernodes: Vec<Supernode>,
    row_idx: Vec<u32>,
    /// (index into the values of $A$, index into the factor's values), grouped by supernode.
    a_entries: Vec<(u32, u32)>,
    /// Supernodes of each worker (increasing, whole subtrees).
    workers: [Vec<u32>; 2],
    /// Supernodes factored after both workers (increasing).
    top: Vec<u32>,
    /// Estimated work (multiply-adds) of each worker's share and of the top.
    work: [f64; 3],
    /// Per column (factor order): whether its supernode is in the top.
    in_top: Vec<bool>,
    scratch: [Workspace<S>; 2],
    solve_scratch: solve::SolveScratch<S>,
}

impl<S: FactorScalar> std::fmt::Debug for TreeCholesky<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TreeCholesky")
            .field("n", &self.n)
            .field("supernodes", &self.supernodes.len())
            .field("top", &self.top.len())
            .field("work", &self.work)
            .finish()
    }
}

/// Per-worker scratch.
struct Workspace<S> {
    /// Global row → local row in the current supernode.
    local: Vec<u32>,
    /// Local rows of one update.
    update_rows: Vec<u32>,
    /// The dense product of one update.
    product: Vec<S>,
    mem: MemBuffer,
}

impl<S: FactorScalar> Workspace<S> {
    fn new(n: usize, max_cols: usize, max_product: usize) -> Option<Self> {
        let req: StackReq = cholesky_in_place_scratch::<S>(max_cols, Par::Seq, Default::default());
        Some(Self {
            local: vec![u32::MAX; n],
            update_rows: Vec::new(),
            product: vec![S::from_f64(0.0); max_product],
            mem: MemBuffer::try_new(req).ok()?,
        })
    }
}

impl<S: FactorScalar> TreeCholesky<S> {
    /// Prepares the tree-parallel factorization of the matrix whose upper
    /// triangle has the CSC pattern `col_ptr`, `row_idx` (in the order the
    /// values are given to [`TreeCholesky::factorize`]) and whose symbolic
    /// analysis is `symbolic`. `None` when the analysis is simplicial, or the
    /// tree has no two independent subtrees worth a core each.
    pub fn new(symbolic: &SymbolicCholesky<u32>, col_ptr: &[u32], row_idx: &[u32]) -> Option<Self> {
        let SymbolicCholeskyRaw::Supernodal(sn) = symbolic.raw() else {
            return None;
        };
        let n = sn.nrows();
        let ns = sn.n_supernodes();
        if ns < 2 {
            return None;
        }
        let mut supernodes = shapes(sn);
        let mut super_of = vec![0u32; n];
        for (s, node) in supernodes.iter().enumerate() {
            super_of[node.start..node.end].fill(s as u32);
        }
        let factor_rows: Vec<u32> = sn.row_idx().to_vec();
        // descendants that update each supernode, in increasing order
        for d in 0..ns {
            let rows = &factor_rows[supernodes[d].rows.clone()];
            let mut i = 0;
            while i < rows.len() {
                let s = super_of[rows[i] as usize] as usize;
                let mut j = i;
                while j < rows.len() && (rows[j] as usize) < supernodes[s].end {
                    j += 1;
                }
                supernodes[s].updates.push((d as u32, i as u32, (j - i) as u32));
                i = j;
            }
        }
        // the entries of A: permuted to the factor's order, lower triangle
        let perm = symbolic.perm();
        let inv = |i: usize| perm.map_or(i, |p| p.arrays().1[i] as usize);
        let mut by_super: Vec<(u32, u32, u32)> = Vec::with_capacity(row_idx.len());
        for c in 0..n {
            for k in col_ptr[c] as usize..col_ptr[c + 1] as usize {
                let (pi, pj) = (inv(row_idx[k] as usize), inv(c));
                let (row, col) = (pi.max(pj), pi.min(pj));
                let s = super_of[col] as usize;
                let node = &supernodes[s];
                let local = if row < node.end {
                    row - node.start
                } else {
                    let r = &factor_rows[node.rows.clone()];
                    node.end - node.start + r.binary_search(&(row as u32)).ok()?
                };
                let nrows = node.end - node.start + node.rows.len();
                let at = node.values.start + (col - node.start) * nrows + local;
                by_super.push((s as u32, u32::try_from(k).ok()?, u32::try_from(at).ok()?));
            }
        }
        by_super.sort_unstable();
        let mut a_entries = Vec::with_capacity(by_super.len());
        let mut next = 0;
        for (s, node) in supernodes.iter_mut().enumerate() {
            let begin = a_entries.len();
            while next < by_super.len() && by_super[next].0 as usize == s {
                a_entries.push((by_super[next].1, by_super[next].2));
                next += 1;
            }
            node.entries = begin..a_entries.len();
        }
        let Split { workers, top, work } = split(&supernodes, &super_of, &factor_rows)?;
        let max_cols = supernodes.iter().map(|s| s.end - s.start).max().unwrap_or(0);
        let max_product = supernodes
            .iter()
            .flat_map(|s| {
                s.updates.iter().map(|&(d, first, mid)| {
                    let m = supernodes[d as usize].rows.len() - first as usize;
                    m * mid as usize
                })
            })
            .max()
            .unwrap_or(0);
        let scratch = [
            Workspace::new(n, max_cols, max_product)?,
            Workspace::new(n, max_cols, max_product)?,
        ];
        let mut in_top = vec![false; n];
        for &s in &top {
            let node = &supernodes[s as usize];
            in_top[node.start..node.end].fill(true);
        }
        Some(Self {
            n,
            supernodes,
            row_idx: factor_rows,
            a_entries,
            workers,
            top,
            work,
            in_top,
            scratch,
            solve_scratch: solve::SolveScratch::default(),
        })
    }

    /// The same analysis computing a factor of scalar `T` instead (`None`
    /// when its scratch cannot be allocated).
    pub fn with_scalar<T: FactorScalar>(self) -> Option<TreeCholesky<T>> {
        let max_cols = self.supernodes.iter().map(|s| s.end - s.start).max().unwrap_or(0);
        let max_product = self.scratch[0].product.len();
        let workspace = || Workspace::new(self.n, max_cols, max_product);
        Some(TreeCholesky {
            scratch: [workspace()?, workspace()?],
            solve_scratch: solve::SolveScratch::default(),
            n: self.n,
            supernodes: self.supernodes,
            row_idx: self.row_idx,
            a_entries: self.a_entries,
            workers: self.workers,
            top: self.top,
            work: self.work,
            in_top: self.in_top,
        })
    }

    /// Numeric factorization of the matrix with the pattern given to
    /// [`TreeCholesky::new`] and `values`, into `l_values` (faer's layout;
    /// each value of the matrix rounded to `S` as it is gathered).
    /// `Err(pivot)` (a permuted index) when it is not positive definite.
    pub fn factorize(&mut self, values: &[f64], l_values: &mut [S]) -> Result<(), usize> {
        let tree = Tree {
            supernodes: &self.supernodes,
            row_idx: &self.row_idx,
            a_entries: &self.a_entries,
        };
        let factor = SharedFactor(l_values.as_mut_ptr(), l_values.len());
        let [w0, w1] = &mut self.scratch;
        let (workers, top) = (&self.workers, &self.top);
        // SAFETY: the two workers' supernodes are disjoint whole subtrees, so
        // each writes only its own supernodes' values and reads only those of
        // its own descendants (see `split`); the top runs after both, alone.
        let (r0, r1) = std::thread::scope(|scope| {
            let other = scope.spawn(|| unsafe { factor_all(tree, &workers[1], values, factor, w1) });
            let r0 = unsafe { factor_all(tree, &workers[0], values, factor, w0) };
            // a panic in the worker is a bug here, not a pivot: pass it on
            (
                r0,
                other.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic)),
            )
        });
        r0?;
        r1?;
        unsafe { factor_all(tree, top, values, factor, w0) }
    }
}

/// The parts of a [`TreeCholesky`] a worker reads.
#[derive(Clone, Copy)]
struct Tree<'a> {
    supernodes: &'a [Supernode],
    row_idx: &'a [u32],
    a_entries: &'a [(u32, u32)],
}

/// Factors the supernodes `list` in order.
///
/// SAFETY: as for [`factor_supernode`], for each of them.
unsafe fn factor_all<S: FactorScalar>(
    tree: Tree<'_>,
    list: &[u32],
    values: &[f64],
    factor: SharedFactor<S>,
    w: &mut Workspace<S>,
) -> Result<(), usize> {
    for &s in list {
        unsafe { factor_supernode(tree, s as usize, values, factor, w)? };
    }
    Ok(())
}

/// The factor's values, shared by the two workers, who write disjoint parts.
#[derive(Clone, Copy)]
struct SharedFactor<S>(*mut S, usize);
// SAFETY: see `TreeCholesky::factorize`: the workers touch disjoint supernodes.
unsafe impl<S: Send> Send for SharedFactor<S> {}
unsafe impl<S: Sync> Sync for SharedFactor<S> {}

impl<S> SharedFactor<S> {
    /// SAFETY: `range` lies in the buffer and no one else writes it meanwhile.
    unsafe fn slice_mut<'a>(self, range: Range<usize>) -> &'a mut [S] {
        debug_assert!(range.end <= self.1);
        unsafe { std::slice::from_raw_parts_mut(self.0.add(range.start), range.len()) }
    }

    /// SAFETY: `range` lies in the buffer and no one writes it meanwhile.
    unsafe fn slice<'a>(self, range: Range<usize>) -> &'a [S] {
        debug_assert!(range.end <= self.1);
        unsafe { std::slice::from_raw_parts(self.0.add(range.start), range.len()) }
    }
}

/// Assembles, updates and factors supernode `s` (the module docs' three steps).
///
/// SAFETY: every descendant of `s` is factored, and no one else reads or
/// writes `s`'s values or writes a descendant's meanwhile.
unsafe fn factor_supernode<S: FactorScalar>(
    tree: Tree<'_>,
    s: usize,
    values: &[f64],
    factor: SharedFactor<S>,
    w: &mut Workspace<S>,
) -> Result<(), usize> {
    let node = &tree.supernodes[s];
    let ncols = node.end - node.start;
    let s_rows = &tree.row_idx[node.rows.clone()];
    let nrows = ncols + s_rows.len();
    let ls = unsafe { factor.slice_mut(node.values.clone()) };
    ls.fill(S::from_f64(0.0));
    let base = node.values.start;
    for &(k, at) in &tree.a_entries[node.entries.clone()] {
        ls[at as usize - base] += S::from_f64(values[k as usize]);
    }
    for (i, &r) in s_rows.iter().enumerate() {
        w.local[r as usize] = (ncols + i) as u32;
    }
    for &(d, first, mid) in &node.updates {
        let dn = &tree.supernodes[d as usize];
        let d_ncols = dn.end - dn.start;
        let d_rows = &tree.row_idx[dn.rows.clone()];
        let d_nrows = d_ncols + d_rows.len();
        let ld = unsafe { factor.slice(dn.values.clone()) };
        let (first, mid) = (first as usize, mid as usize);
        let m = d_rows.len() - first;
        w.update_rows.clear();
        w.update_rows.extend(d_rows[first..].iter().map(|&r| {
            let r = r as usize;
            if r < node.end {
                (r - node.start) as u32
            } else {
                w.local[r]
            }
        }));
        let rows = &w.update_rows;
        let product = &mut w.product[..m * mid];
        if m * mid * d_ncols < SMALL_UPDATE {
            // product = L_below L_across^T, column j from row j down (the
            // lower triangle), the inner loop along a contiguous column
            product.fill(S::from_f64(0.0));
            for k in 0..d_ncols {
                let colk = &ld[k * d_nrows + d_ncols + first..][..m];
                for j in 0..mid {
                    let a = colk[j];
                    let pj = &mut product[j * m..(j + 1) * m];
                    for (p, &c) in pj[j..].iter_mut().zip(&colk[j..]) {
                        *p += c * a;
                    }
                }
            }
        } else {
            let ld = MatRef::from_column_major_slice(ld, d_nrows, d_ncols);
            let below = ld.subrows(d_ncols + first, m);
            let across = below.subrows(0, mid);
            matmul(
                MatMut::from_column_major_slice_mut(product, m, mid),
                Accum::Replace,
                below,
                across.transpose(),
                S::from_f64(1.0),
                Par::Seq,
            );
        }
        for j in 0..mid {
            let col = rows[j] as usize * nrows;
            let pcol = &product[j * m..(j + 1) * m];
            for i in j..m {
                ls[col + rows[i] as usize] -= pcol[i];
            }
        }
    }
    for &r in s_rows {
        w.local[r as usize] = u32::MAX;
    }
    let mut lmat = MatMut::from_column_major_slice_mut(ls, nrows, ncols);
    let (mut top, mut bottom) = lmat.rb_mut().split_at_row_mut(ncols);
    let stack = MemStack::new(&mut w.mem);
    match cholesky_in_place(
        top.rb_mut(),
        LltRegularization::default(),
        Par::Seq,
        stack,
        Default::default(),
    ) {
        Ok(_) => {}
        Err(LltError::NonPositivePivot { index }) => return Err(node.start + index),
    }
    solve_lower_triangular_in_place(top.rb(), bottom.rb_mut().transpose_mut(), Par::Seq);
    Ok(())
}

/// Supernode shapes from faer's symbolic analysis (no updates, no entries yet).
fn shapes(sn: &SymbolicSupernodalCholesky<u32>) -> Vec<Supernode> {
    let begin = sn.supernode_begin();
    let end = sn.supernode_end();
    let cpr = sn.col_ptr_for_row_idx();
    let cpv = sn.col_ptr_for_val();
    (0..sn.n_supernodes())
        .map(|s| Supernode {
            start: begin[s] as usize,
            end: end[s] as usize,
            rows: cpr[s] as usize..cpr[s + 1] as usize,
            values: cpv[s] as usize..cpv[s + 1] as usize,
            updates: Vec::new(),
            entries: 0..0,
        })
        .collect()
}

/// Deals the elimination tree to two workers and a top (see the module docs):
/// starting from the roots, the heaviest pending subtree is moved to the top
/// (its children become pending) while that lowers the estimated time, top
/// work plus the larger worker's, with the pending subtrees dealt longest
/// first. `None` when no split beats one worker by 10 %.
fn split(supernodes: &[Supernode], super_of: &[u32], rows: &[u32]) -> Option<Split> {
    let ns = supernodes.len();
    let mut parent = vec![u32::MAX; ns];
    let mut own = vec![0.0f64; ns];
    for (s, node) in supernodes.iter().enumerate() {
        let c = (node.end - node.start) as f64;
        let r = node.rows.len() as f64;
        own[s] = c * c * c / 3.0 + r * c * c + r * r * c / 2.0;
        if let Some(&first) = rows[node.rows.clone()].first() {
            parent[s] = super_of[first as usize];
        }
    }
    // supernodes are in elimination order: a parent comes after its children
    let mut subtree = own.clone();
    let mut children: Vec<Vec<u32>> = vec![Vec::new(); ns];
    for s in 0..ns {
        let p = parent[s];
        if p != u32::MAX {
            if (p as usize) <= s {
                return None;
            }
            subtree[p as usize] += subtree[s];
            children[p as usize].push(s as u32);
        }
    }
    let total: f64 = own.iter().sum();
    let mut pending: Vec<u32> = (0..ns as u32).filter(|&s| parent[s as usize] == u32::MAX).collect();
    let mut top: Vec<u32> = Vec::new();
    let mut top_work = 0.0;
    let mut best: Option<Split> = None;
    let mut best_estimate = f64::INFINITY;
    for _ in 0..MAX_TOP_EXPANSIONS {
        pending.sort_by(|&a, &b| subtree[b as usize].total_cmp(&subtree[a as usize]).then(a.cmp(&b)));
        let mut bins: [Vec<u32>; 2] = [Vec::new(), Vec::new()];
        let mut load = [0.0f64; 2];
        for &p in &pending {
            let i = usize::from(load[1] < load[0]);
            bins[i].push(p);
            load[i] += subtree[p as usize];
        }
        let estimate = top_work + load[0].max(load[1]);
        if estimate < best_estimate {
            best_estimate = estimate;
            best = Some(Split {
                workers: bins,
                top: top.clone(),
                work: [load[0], load[1], top_work],
            });
        }
        if pending.is_empty() {
            break;
        }
        let heaviest = pending.remove(0);
        top.push(heaviest);
        top_work += own[heaviest as usize];
        pending.extend(children[heaviest as usize].iter().copied());
    }
    let mut best = best?;
    if best_estimate > 0.9 * total {
        return None;
    }
    best.top.sort_unstable();
    // every supernode of the subtrees below `roots`, in elimination order
    let expand = |roots: &[u32]| -> Vec<u32> {
        let mut v: Vec<u32> = Vec::new();
        let mut stack: Vec<u32> = roots.to_vec();
        while let Some(s) = stack.pop() {
            v.push(s);
            stack.extend(children[s as usize].iter().copied());
        }
        v.sort_unstable();
        v
    };
    best.workers = [expand(&best.workers[0]), expand(&best.workers[1])];
    Some(best)
}

/// How [`split`] deals the tree.
struct Split {
    /// Each worker's supernodes (while splitting: its subtree roots).
    workers: [Vec<u32>; 2],
    /// The supernodes factored after both workers.
    top: Vec<u32>,
    /// Estimated work of the two workers and of the top.
    work: [f64; 3],
}
