//! Tree-parallel triangular solves with the factor of a [`TreeCholesky`].
//!
//! $A = P^T L L^T P$: the solve of $A x = b$ permutes $b$, solves $L y = P b$
//! forward and $L^T z = y$ backward, and permutes back. Supernode $s$
//! (columns $J_s$, off-diagonal rows $R_s$, which are rows of its ancestors)
//! does, forward and in elimination order,
//! $$y_{J_s} \leftarrow L_{J_s J_s}^{-1} y_{J_s},\qquad y_{R_s} \leftarrow y_{R_s} - L_{R_s J_s}\, y_{J_s},$$
//! and backward, in reverse order,
//! $$z_{J_s} \leftarrow L_{J_s J_s}^{-T}\,\bigl(z_{J_s} - L_{R_s J_s}^T z_{R_s}\bigr).$$
//! The factorization's split of the elimination tree serves here too: the two
//! workers' subtrees are independent but for the updates that the forward
//! pass sends to the rows of the top supernodes (their common ancestors).
//! So the second worker adds those into a buffer of its own, which is
//! subtracted after both, in a fixed order (the result does not depend on
//! timing); then the top runs alone. Backward, the top runs first and the
//! subtrees after it, each reading only its own and the top's rows.
//! The solve reads the whole factor twice and is bound by memory
//! bandwidth, which two cores share better than one uses (`docs/performance.md`).

use super::{FactorScalar, Tree, TreeCholesky};

/// Per-solve scratch, in the factor's scalar.
#[derive(Debug)]
pub(super) struct SolveScratch<S> {
    /// The permuted right-hand side and solution.
    x: Vec<S>,
    /// The second worker's forward updates of the top rows.
    top_updates: Vec<S>,
    /// Per worker: a supernode's off-diagonal part of a product.
    tmp: [Vec<S>; 2],
}

impl<S> Default for SolveScratch<S> {
    fn default() -> Self {
        Self {
            x: Vec::new(),
            top_updates: Vec::new(),
            tmp: [Vec::new(), Vec::new()],
        }
    }
}

/// The solution vector, shared by the two workers, who write disjoint rows
/// (and read only rows no one writes meanwhile).
#[derive(Clone, Copy)]
struct Shared<S>(*mut S, usize);
// SAFETY: see `TreeCholesky::solve_in_place`.
unsafe impl<S: Send> Send for Shared<S> {}
unsafe impl<S: Sync> Sync for Shared<S> {}

impl<S: FactorScalar> Shared<S> {
    /// SAFETY: `i` is in bounds and no one else accesses it meanwhile.
    unsafe fn get(self, i: usize) -> S {
        debug_assert!(i < self.1);
        unsafe { *self.0.add(i) }
    }

    /// SAFETY: as for [`Shared::get`].
    unsafe fn sub(self, i: usize, v: S) {
        debug_assert!(i < self.1);
        unsafe { *self.0.add(i) -= v }
    }

    /// SAFETY: as for [`Shared::get`], for `range`.
    unsafe fn slice_mut<'a>(self, range: std::ops::Range<usize>) -> &'a mut [S] {
        debug_assert!(range.end <= self.1);
        unsafe { std::slice::from_raw_parts_mut(self.0.add(range.start), range.len()) }
    }
}

impl<S: FactorScalar> TreeCholesky<S> {
    /// Solves $A x = b$ in place (`rhs` is $b$, then $x$) with the factor
    /// `l_values` of the last [`TreeCholesky::factorize`]; `perm` is the
    /// symbolic analysis's fill-reducing permutation (forward, inverse), as
    /// faer applies it. The solve runs in `S` (`rhs` rounded on the way in).
    pub fn solve_in_place(&mut self, perm: Option<(&[u32], &[u32])>, l_values: &[S], rhs: &mut [f64]) {
        let n = self.n;
        assert_eq!(rhs.len(), n, "right-hand side of the wrong length");
        let tree = Tree {
            supernodes: &self.supernodes,
            row_idx: &self.row_idx,
            a_entries: &self.a_entries,
        };
        let scratch = &mut self.solve_scratch;
        let zero = S::from_f64(0.0);
        scratch.x.resize(n, zero);
        scratch.top_updates.clear();
        scratch.top_updates.resize(n, zero);
        match perm {
            Some((fwd, _)) => {
                for (x, &f) in scratch.x.iter_mut().zip(fwd) {
                    *x = S::from_f64(rhs[f as usize]);
                }
            }
            None => {
                for (x, &r) in scratch.x.iter_mut().zip(rhs.iter()) {
                    *x = S::from_f64(r);
                }
            }
        }
        let x = Shared(scratch.x.as_mut_ptr(), n);
        let updates = Shared(scratch.top_updates.as_mut_ptr(), n);
        let [t0, t1] = &mut scratch.tmp;
        let (workers, top, in_top) = (&self.workers, &self.top, &self.in_top);
        // SAFETY (both passes): the workers' supernodes are disjoint whole
        // subtrees. Forward, each writes its own supernodes' rows and its
        // ancestors' rows, which are its own or the top's; the second worker
        // sends the top's to its own buffer, so only the first writes those.
        // Backward, each writes its own rows and reads its ancestors', which
        // are its own or the top's, final by then.
        std::thread::scope(|scope| {
            let other = scope.spawn(|| unsafe { forward(tree, &workers[1], l_values, x, Some((updates, in_top)), t1) });
            unsafe { forward(tree, &workers[0], l_values, x, None, t0) };
            other.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        });
        for &s in top {
            let node = &self.supernodes[s as usize];
            for i in node.start..node.end {
                scratch.x[i] -= scratch.top_updates[i];
            }
        }
        let x = Shared(scratch.x.as_mut_ptr(), n);
        unsafe { forward(tree, top, l_values, x, None, t0) };
        unsafe { backward(tree, top, l_values, x, t0) };
        std::thread::scope(|scope| {
            let other = scope.spawn(|| unsafe { backward(tree, &workers[1], l_values, x, t1) });
            unsafe { backward(tree, &workers[0], l_values, x, t0) };
            other.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        });
        match perm {
            Some((_, inv)) => {
                for (r, &i) in rhs.iter_mut().zip(inv) {
                    *r = scratch.x[i as usize].to_f64();
                }
            }
            None => {
                for (r, &x) in rhs.iter_mut().zip(scratch.x.iter()) {
                    *r = x.to_f64();
                }
            }
        }
    }
}

/// The forward pass over the supernodes `list` (in order). With
/// `top_updates`, the updates of the rows that `in_top` marks go to that
/// buffer (added, to be subtracted later) instead of `x`.
///
/// SAFETY: see [`TreeCholesky::solve_in_place`].
unsafe fn forward<S: FactorScalar>(
    tree: Tree<'_>,
    list: &[u32],
    l: &[S],
    x: Shared<S>,
    top_updates: Option<(Shared<S>, &[bool])>,
    tmp: &mut Vec<S>,
) {
    for &s in list {
        let node = &tree.supernodes[s as usize];
        let ncols = node.end - node.start;
        let rows = &tree.row_idx[node.rows.clone()];
        let nrows = ncols + rows.len();
        let ls = &l[node.values.clone()];
        let xj = unsafe { x.slice_mut(node.start..node.end) };
        // L_JJ y_J = x_J, column by column
        for k in 0..ncols {
            let col = &ls[k * nrows..k * nrows + ncols];
            let v = xj[k] / col[k];
            xj[k] = v;
            for i in k + 1..ncols {
                xj[i] -= col[i] * v;
            }
        }
        // tmp = L_RJ y_J
        tmp.clear();
        tmp.resize(rows.len(), S::from_f64(0.0));
        for (k, &v) in xj.iter().enumerate() {
            let col = &ls[k * nrows + ncols..(k + 1) * nrows];
            for (t, &c) in tmp.iter_mut().zip(col) {
                *t += c * v;
            }
        }
        match top_updates {
            Some((buffer, in_top)) => {
                for (&r, &t) in rows.iter().zip(tmp.iter()) {
                    let r = r as usize;
                    if in_top[r] {
                        unsafe { buffer.sub(r, S::from_f64(0.0) - t) };
                    } else {
                        unsafe { x.sub(r, t) };
                    }
                }
            }
            None => {
                for (&r, &t) in rows.iter().zip(tmp.iter()) {
                    unsafe { x.sub(r as usize, t) };
                }
            }
        }
    }
}

/// The backward pass over the supernodes `list` (in reverse order).
///
/// SAFETY: see [`TreeCholesky::solve_in_place`].
unsafe fn backward<S: FactorScalar>(tree: Tree<'_>, list: &[u32], l: &[S], x: Shared<S>, tmp: &mut Vec<S>) {
    for &s in list.iter().rev() {
        let node = &tree.supernodes[s as usize];
        let ncols = node.end - node.start;
        let rows = &tree.row_idx[node.rows.clone()];
        let nrows = ncols + rows.len();
        let ls = &l[node.values.clone()];
        tmp.clear();
        tmp.extend(rows.iter().map(|&r| unsafe { x.get(r as usize) }));
        let xj = unsafe { x.slice_mut(node.start..node.end) };
        // z_J - L_RJ^T z_R
        for (k, v) in xj.iter_mut().enumerate() {
            let col = &ls[k * nrows + ncols..(k + 1) * nrows];
            *v -= dot(col, tmp);
        }
        // L_JJ^T z_J = that, last column first
        for k in (0..ncols).rev() {
            let col = &ls[k * nrows..k * nrows + ncols];
            let d = dot(&col[k + 1..], &xj[k + 1..]);
            xj[k] = (xj[k] - d) / col[k];
        }
    }
}

/// $a \cdot b$ over the shorter of the two, with four partial sums (which
/// the compiler keeps in vector registers; one running sum would wait on
/// each addition).
#[inline]
fn dot<S: FactorScalar>(a: &[S], b: &[S]) -> S {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [S::from_f64(0.0); 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut tail = S::from_f64(0.0);
    for (&x, &y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}
