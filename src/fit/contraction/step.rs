//! The Newton direction of the contraction fit: the linear system
//! $$\begin{pmatrix} H_{xx} & H_{xp} \\ H_{px} & H_{pp} \end{pmatrix}
//! \begin{pmatrix} d_x \\ d_p \end{pmatrix} = -\begin{pmatrix} g_x \\ g_p \end{pmatrix}$$
//! of [`crate::fit::contraction::objective`](mod@crate::fit::contraction::objective), solved so that the matrix used is
//! positive definite (the step is then a descent direction).
//!
//! **Eq. 2 (few handles): Schur complement.** $H_{xx}$ (PSD-projected per tet,
//! plus the springs) is factorized once by the sparse Cholesky of the runtime
//! solver ([`SparseCholesky`], diagonal shifts if needed), and the $h$ columns
//! $Y = H_{xx}^{-1} H_{xp}$ and $y = H_{xx}^{-1} g_x$ are solved with it. The
//! small dense Schur complement $S = H_{pp} - H_{px} Y$ then gives
//! $S\, d_p = -(g_p - H_{px} y)$ and $d_x = -(y + Y d_p)$. The whole matrix is
//! positive definite iff $H_{xx}$ and $S$ are; where $S$ is not (its Cholesky
//! fails), its eigenvalues are replaced by their absolute values, floored at
//! $10^{-8}$ of the largest (counted: [`StepInfo::schur_modified`]).
//!
//! **Eq. 1 (one contraction per tet): one sparse factorization** of the whole
//! matrix, whose pattern is the Hessian pattern's upper triangle plus one
//! column per tet (its 12 vertex DOFs and the two-ring of $L^2$), ordered by
//! faer's AMD. Where the Cholesky meets a non-positive pivot, the contraction
//! diagonal is raised by $\delta\,\mu V_t$ (and the $x$ diagonal by
//! $10^{-4}\delta$ times its largest entry), $\delta = 10^{-6}, 10^{-5}, \dots$
//! (a Levenberg–Marquardt damping of the contractions; each retry counted);
//! the next iteration starts at a tenth of the shift that worked.
//! Raising it far enough always succeeds when $H_{xx}$ is definite, since then
//! the Schur complement onto $x$ becomes definite.
//!
//! Parameters held at a bound ([`crate::fit::contraction`]) are left out: their
//! rows and columns are replaced by the identity (scaled) and their step is 0.
//!
//! With the exact (unprojected) $H_{xx}$ neither fix is applied: an
//! indefinite exact Hessian is reported (`None`) and the caller falls back to
//! the projected one.

use faer::Par;
use nalgebra::{DMatrix, DVector, Vector3};

use crate::fit::contraction::objective::{ContractionObjective, ContractionSpace, Gram};
use crate::fit::error::ContractionError;
use crate::solver::cholesky::SparseCholesky;

/// What one direction solve needed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepInfo {
    /// Diagonal shifts of the factorization (retries).
    pub regularizations: usize,
    /// Whether the Schur complement had to be made definite (Eq. 2).
    pub schur_modified: bool,
}

/// Largest number of shifted retries of the joint factorization.
const MAX_RETRIES: usize = 12;

/// The direction solver bound to one objective's pattern.
pub(crate) enum StepSolver {
    Schur { cholesky: SparseCholesky },
    Joint(JointSystem),
}

impl std::fmt::Debug for StepSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Schur { cholesky } => f.debug_struct("Schur").field("cholesky", cholesky).finish(),
            Self::Joint(j) => f.debug_struct("Joint").field("nnz", &j.row_idx.len()).finish(),
        }
    }
}

impl StepSolver {
    /// The symbolic analyses (once per objective).
    pub fn new(objective: &ContractionObjective) -> Result<Self, ContractionError> {
        match objective.space {
            ContractionSpace::Subspace(_) => Ok(Self::Schur {
                cholesky: SparseCholesky::new(&objective.pattern, Par::Seq)
                    .map_err(|e| ContractionError::Symbolic(e.0))?,
            }),
            ContractionSpace::PerTet => Ok(Self::Joint(JointSystem::new(objective)?)),
        }
    }

    /// Stored values of the factor(s).
    pub fn factor_nnz(&self) -> usize {
        match self {
            Self::Schur { cholesky } => cholesky.factor_nnz(),
            Self::Joint(j) => j.cholesky.factor_nnz(),
        }
    }

    /// The Newton direction at the objective's last assembly into `dx`
    /// (n_vertices) and `dp` (n_params), with `dp` zero where `held`
    /// (n_params: parameters held at a bound); `exact`: the assembly was not
    /// projected, and `None` says that the matrix is not definite.
    pub fn direction(
        &mut self,
        objective: &ContractionObjective,
        exact: bool,
        held: &[bool],
        dx: &mut [Vector3<f64>],
        dp: &mut [f64],
    ) -> Result<Option<StepInfo>, ContractionError> {
        match self {
            Self::Schur { cholesky } => schur_direction(cholesky, objective, exact, held, dx, dp),
            Self::Joint(joint) => joint.direction(objective, exact, held, dx, dp),
        }
    }
}

fn schur_direction(
    cholesky: &mut SparseCholesky,
    obj: &ContractionObjective,
    exact: bool,
    held: &[bool],
    dx: &mut [Vector3<f64>],
    dp: &mut [f64],
) -> Result<Option<StepInfo>, ContractionError> {
    let ContractionSpace::Subspace(u) = &obj.space else {
        unreachable!("the Schur solver is built for the subspace")
    };
    let pattern = &obj.pattern;
    let mut info = StepInfo::default();
    if exact {
        if cholesky.factorize_unshifted(pattern, obj.buffers.values()).is_err() {
            return Ok(None);
        }
    } else {
        let f = cholesky
            .factorize(pattern, obj.buffers.values())
            .map_err(|e| ContractionError::Factorization {
                index: e.index,
                retries: e.retries,
            })?;
        info.regularizations = f.retries;
    }
    let n3 = pattern.n_dofs;
    let h = u.ncols();
    // B = H_xp (permuted rows), then Y = H_xx⁻¹ B
    let mut b = DMatrix::<f64>::zeros(n3, h);
    for (t, (tet, d)) in obj.problem.mesh.tets.iter().zip(&obj.tets).enumerate() {
        for (k, &v) in tet.iter().enumerate() {
            for i in 0..3 {
                let row = pattern.dof(v as usize, i);
                for j in 0..h {
                    b[(row, j)] += d.hess_xa[3 * k + i] * u[(t, j)];
                }
            }
        }
    }
    let mut y_b = b.clone();
    for j in 0..h {
        cholesky.solve_in_place(y_b.column_mut(j).as_mut_slice());
    }
    let mut g = vec![0.0; n3];
    pattern.to_permuted(obj.gradient_x(), &mut g);
    let mut y_g = g.clone();
    cholesky.solve_in_place(&mut y_g);
    let y_g = DVector::from_vec(y_g);
    let mut s = obj.hessian_pp_dense() - b.transpose() * &y_b;
    s = (&s + s.transpose()) * 0.5;
    let mut rhs = -(DVector::from_column_slice(obj.gradient_p()) - b.transpose() * &y_g);
    // held parameters: d_p = 0 (their rows and columns replaced by the identity)
    for j in (0..h).filter(|&j| held[j]) {
        s.row_mut(j).fill(0.0);
        s.column_mut(j).fill(0.0);
        s[(j, j)] = 1.0;
        rhs[j] = 0.0;
    }
    let step = match s.clone().cholesky() {
        Some(c) => c.solve(&rhs),
        None if exact => return Ok(None),
        None => {
            info.schur_modified = true;
            let eig = s.symmetric_eigen();
            let floor = 1e-8 * eig.eigenvalues.amax().max(f64::MIN_POSITIVE);
            let inv = eig.eigenvalues.map(|l| 1.0 / l.abs().max(floor));
            let q = &eig.eigenvectors;
            q * inv.component_mul(&(q.transpose() * rhs))
        }
    };
    dp.copy_from_slice(step.as_slice());
    let flat = -(y_g + y_b * step);
    pattern.from_permuted(flat.as_slice(), dx);
    Ok(Some(info))
}

/// Where an entry of a contraction column comes from.
#[derive(Clone, Copy)]
enum Slot {
    /// The local DOF (0..12) of the tet's $x$–$a$ column.
    X(usize),
    /// An entry of the smoothness list.
    Gram(usize),
}

/// The joint sparse system of Eq. 1.
pub(crate) struct JointSystem {
    col_ptr: Vec<u32>,
    row_idx: Vec<u32>,
    values: Vec<f64>,
    /// Entries of the $x$–$x$ block (the Hessian pattern's, first).
    nnz_x: usize,
    /// (n_tets) positions of the 12 $x$–$a_t$ entries.
    xa: Vec<[u32; 12]>,
    /// (n_tets) position of the $a_t$ diagonal.
    aa: Vec<u32>,
    /// Positions, values ($2 w G_{st}$) and tets $(s, t)$, $s \le t$, of the smoothness entries.
    gram: Vec<(u32, f64, u32, u32)>,
    /// The shift of the last factorization ($\delta$; 0: none).
    delta: f64,
    cholesky: SparseCholesky,
}

impl JointSystem {
    fn new(obj: &ContractionObjective) -> Result<Self, ContractionError> {
        let Gram::Sparse(g) = &obj.gram else {
            unreachable!("one contraction per tet has the sparse smoothness operator")
        };
        let pattern = &obj.pattern;
        let n3 = pattern.n_dofs;
        let mut col_ptr = pattern.col_ptr.clone();
        let mut row_idx = pattern.row_idx.clone();
        let nnz_x = row_idx.len();
        let (mut xa, mut aa, mut gram) = (Vec::new(), Vec::new(), Vec::new());
        let w2 = 2.0 * obj.smoothness_weight();
        for (t, tet) in obj.problem.mesh.tets.iter().enumerate() {
            let start = row_idx.len();
            let mut rows: Vec<(u32, Slot)> = Vec::with_capacity(32);
            for (k, &v) in tet.iter().enumerate() {
                for i in 0..3 {
                    rows.push((pattern.dof(v as usize, i) as u32, Slot::X(3 * k + i)));
                }
            }
            let (cols, vals) = g.row(t);
            for (&s, &value) in cols.iter().zip(vals) {
                if (s as usize) <= t {
                    rows.push(((n3 + s as usize) as u32, Slot::Gram(gram.len())));
                    gram.push((0, w2 * value, s, t as u32));
                }
            }
            rows.sort_by_key(|r| r.0);
            let mut slots = [0u32; 12];
            for (r, &(row, slot)) in rows.iter().enumerate() {
                let pos = (start + r) as u32;
                match slot {
                    Slot::X(local) => slots[local] = pos,
                    Slot::Gram(k) => gram[k].0 = pos,
                }
                if row as usize == n3 + t {
                    aa.push(pos);
                }
                row_idx.push(row);
            }
            xa.push(slots);
            col_ptr.push(row_idx.len() as u32);
        }
        let cholesky = SparseCholesky::from_upper(&col_ptr, &row_idx, true, Par::Seq)
            .map_err(|e| ContractionError::Symbolic(e.0))?;
        let values = vec![0.0; row_idx.len()];
        Ok(Self {
            col_ptr,
            row_idx,
            values,
            nnz_x,
            xa,
            aa,
            gram,
            delta: 0.0,
            cholesky,
        })
    }

    /// The matrix with the $a$ diagonal raised by `delta` $\mu V_t$ and the $x$
    /// diagonal by $10^{-4}$ `delta` times its largest entry; held contractions
    /// decoupled (their row and column the diagonal $\mu V_t$ alone).
    fn fill(&mut self, obj: &ContractionObjective, held: &[bool], delta: f64) {
        self.values[..self.nnz_x].copy_from_slice(obj.buffers.values());
        self.values[self.nnz_x..].fill(0.0);
        for &(pos, value, s, t) in &self.gram {
            if !(held[s as usize] || held[t as usize]) {
                self.values[pos as usize] += value;
            }
        }
        for (t, d) in obj.tets.iter().enumerate() {
            if held[t] {
                self.values[self.aa[t] as usize] = obj.param_scale[t];
                continue;
            }
            for (k, &pos) in self.xa[t].iter().enumerate() {
                self.values[pos as usize] += d.hess_xa[k];
            }
            self.values[self.aa[t] as usize] += d.hess_aa + delta * obj.param_scale[t];
        }
        if delta > 0.0 {
            let diagonal = &obj.pattern.diagonal;
            let max_x = diagonal
                .iter()
                .map(|&d| self.values[d as usize].abs())
                .fold(f64::MIN_POSITIVE, f64::max);
            for &d in diagonal {
                self.values[d as usize] += 1e-4 * delta * max_x;
            }
        }
    }

    fn direction(
        &mut self,
        obj: &ContractionObjective,
        exact: bool,
        held: &[bool],
        dx: &mut [Vector3<f64>],
        dp: &mut [f64],
    ) -> Result<Option<StepInfo>, ContractionError> {
        let mut info = StepInfo::default();
        // Levenberg–Marquardt-like: start a tenth below the last shift that worked
        let mut delta = if exact || self.delta < 1e-5 {
            0.0
        } else {
            0.1 * self.delta
        };
        loop {
            self.fill(obj, held, delta);
            match self
                .cholesky
                .factorize_upper(&self.col_ptr, &self.row_idx, &self.values)
            {
                Ok(()) => break,
                Err(_) if exact => return Ok(None),
                Err(index) if info.regularizations == MAX_RETRIES => {
                    return Err(ContractionError::Factorization {
                        index,
                        retries: MAX_RETRIES,
                    });
                }
                Err(_) => {
                    info.regularizations += 1;
                    delta = if delta == 0.0 { 1e-6 } else { 10.0 * delta };
                }
            }
        }
        if !exact {
            self.delta = delta;
        }
        let pattern = &obj.pattern;
        let n3 = pattern.n_dofs;
        let mut rhs = vec![0.0; n3 + dp.len()];
        pattern.to_permuted(obj.gradient_x(), &mut rhs[..n3]);
        rhs[n3..].copy_from_slice(obj.gradient_p());
        rhs.iter_mut().for_each(|r| *r = -*r);
        for (r, _) in rhs[n3..].iter_mut().zip(held).filter(|(_, h)| **h) {
            *r = 0.0;
        }
        self.cholesky.solve_in_place(&mut rhs);
        pattern.from_permuted(&rhs[..n3], dx);
        dp.copy_from_slice(&rhs[n3..]);
        Ok(Some(info))
    }
}
