//! Bounded biharmonic weights (Jacobson et al. 2011) over a muscle's handle
//! tets: the basis $U$ of the contraction subspace $a = U\hat a$ of the seed's
//! Eq. 2 (supplementary §1).
//!
//! For each handle $j$ of $n$, the vertex weights $w_j$ solve
//! $$\min_{w_j}\; w_j^T Q\, w_j,\qquad Q = K M^{-1} K,$$
//! $$\text{s.t.}\quad w_j = 1 \text{ on the vertices of handle } j,\quad
//! w_j = 0 \text{ on the vertices of the other handles},\quad 0 \le w_j \le 1,$$
//! with $K$ the stiffness Laplacian and $M$ the lumped mass of
//! [`crate::fem::operators`] ($w^T Q w \approx \int (\Delta w)^2$ with natural
//! boundary conditions). Each is a box-constrained QP solved by the
//! primal–dual active-set method of [`crate::fit::contraction::active_set`] until its active
//! set stops changing; one symbolic Cholesky analysis of $Q$ serves every
//! iteration of every handle.
//!
//! **Partition of unity.** The paper's constraint $\sum_j w_j = 1$ couples
//! the $n$ problems into one; as in libigl's `bbw` (whose default,
//! `partition_unity = false`, optimizes the weights separately, and whose
//! tutorial then normalizes the rows), the weights are solved one by one
//! without it and then normalized per vertex,
//! $w_j \leftarrow w_j / \sum_k w_k$ ([`BbwSettings::normalize`], on by
//! default). Without the bounds the weights would sum to one exactly (the sum
//! solves the problem with every handle at 1, whose minimizer is the constant
//! 1); with them the sum is near one ([`BbwReport::partition_error`], the
//! largest deviation before normalizing). Normalizing keeps $0 \le w \le 1$
//! and the handle values (their sums are exactly 1).
//!
//! **Per tet.** The weights are computed per vertex and averaged over each
//! tet's four vertices: $U_{tj} = \frac14 \sum_{v \in t} w_j(v)$, so
//! $U_{hj} = \delta_{hj}$ at the handle tets exactly and rows of $U$ sum to one
//! after normalization. A handle's constraint holds on its four vertices, so
//! handles must not share a vertex ([`crate::model::fibers::check_handles`]).
//!
//! # References
//! - Jacobson, A., Baran, I., Popović, J., Sorkine, O. (2011). Bounded biharmonic weights for real-time deformation. ACM TOG 30(4).
//! - Jacobson, A., Panozzo, D., et al. libigl: `igl::bbw`, `igl::active_set`, `igl::normalize_row_sums`.
//! - Zheng, M., Wang, B., Huang, J., Barbič, J. (2022). Simulation of hand anatomy using medical imaging, supplementary material §1.

use std::time::Instant;

use nalgebra::DMatrix;

use crate::fem::Tet4Mesh;
use crate::fem::operators::{SymmetricCsr, biharmonic, lumped_mass, stiffness_laplacian};
use crate::fem::topology::components;
use crate::fit::contraction::active_set::{ActiveSetError, ActiveSetReport, ActiveSetSettings, minimize_in_box};
use crate::fit::error::BbwError;
use crate::model::fibers::check_handles;
use crate::solver::dirichlet::DirichletSolver;
use crate::solver::dirichlet::LinearSolveError;

/// Settings of the bounded biharmonic weights.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BbwSettings {
    /// The active-set method. Default: [`ActiveSetSettings::default`].
    pub active_set: ActiveSetSettings,
    /// Normalize the weights to a partition of unity. Default true.
    pub normalize: bool,
}

impl Default for BbwSettings {
    fn default() -> Self {
        Self {
            active_set: ActiveSetSettings::default(),
            normalize: true,
        }
    }
}

/// What the weight computation did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BbwReport {
    /// (n_handles) the active-set solve of each handle's weights.
    pub handles: Vec<ActiveSetReport>,
    /// (n_handles) biharmonic energy $w_j^T Q w_j$ of each handle's weights
    /// before normalization, 1/m.
    pub energies: Vec<f64>,
    /// Largest $|\sum_j w_j - 1|$ over the vertices before normalization.
    pub partition_error: f64,
    /// Stored entries of $Q$.
    pub operator_nnz: usize,
    /// Stored values of its Cholesky factor.
    pub factor_nnz: usize,
    /// Wall time, s.
    pub seconds: f64,
}

impl BbwReport {
    /// Active-set iterations summed over the handles.
    pub fn total_iterations(&self) -> usize {
        self.handles.iter().map(|h| h.iterations).sum()
    }
}

/// The contraction subspace of one muscle.
#[derive(Clone, Debug, PartialEq)]
pub struct ContractionBasis {
    /// (n_handles) the handle tets.
    pub handles: Vec<usize>,
    /// (n_vertices × n_handles) vertex weights.
    pub vertex_weights: DMatrix<f64>,
    /// (n_tets × n_handles) $U$: per-tet weights, $a = U \hat a$.
    pub tet_weights: DMatrix<f64>,
    /// What the computation did.
    pub report: BbwReport,
}

impl ContractionBasis {
    /// Number of handles (columns of $U$).
    pub fn n_handles(&self) -> usize {
        self.handles.len()
    }

    /// Per-tet contractions $a = U \hat a$ for the handle values `a_hat`.
    pub fn contraction(&self, a_hat: &[f64]) -> Vec<f64> {
        assert_eq!(a_hat.len(), self.n_handles(), "one value per handle");
        (&self.tet_weights * nalgebra::DVector::from_column_slice(a_hat))
            .iter()
            .copied()
            .collect()
    }
}

/// The biharmonic operator of a mesh with its reusable Dirichlet solver.
#[derive(Debug)]
pub struct Biharmonic {
    solver: DirichletSolver,
    used: Vec<bool>,
}

impl Biharmonic {
    /// Builds $Q = K M^{-1} K$ and its symbolic factorization.
    pub fn new(mesh: &Tet4Mesh) -> Result<Self, LinearSolveError> {
        let q = biharmonic(&stiffness_laplacian(mesh), &lumped_mass(mesh));
        let mut used = vec![false; mesh.n_vertices()];
        for tet in &mesh.tets {
            for &v in tet {
                used[v as usize] = true;
            }
        }
        Ok(Self {
            solver: DirichletSolver::new(q)?,
            used,
        })
    }

    /// The operator $Q$, 1/m.
    pub fn operator(&self) -> &SymmetricCsr {
        self.solver.matrix()
    }

    /// Biharmonic energy $w^T Q w$ of vertex values `w`, 1/m.
    pub fn energy(&self, w: &[f64]) -> f64 {
        self.operator().quadratic_form(w)
    }

    /// The constraints of handle `j`: 1 on its vertices, 0 on the other
    /// handles' and on unused vertices.
    fn constraints(&self, mesh: &Tet4Mesh, handles: &[usize], j: usize) -> Vec<Option<f64>> {
        let mut fixed: Vec<Option<f64>> = self.used.iter().map(|&u| (!u).then_some(0.0)).collect();
        for (k, &h) in handles.iter().enumerate() {
            for &v in &mesh.tets[h] {
                fixed[v as usize] = Some(if k == j { 1.0 } else { 0.0 });
            }
        }
        fixed
    }

    /// The unconstrained biharmonic weights of handle `j` (no bounds): the
    /// comparison for the bounded ones.
    pub fn unconstrained(
        &mut self,
        mesh: &Tet4Mesh,
        handles: &[usize],
        j: usize,
    ) -> Result<Vec<f64>, LinearSolveError> {
        let fixed = self.constraints(mesh, handles, j);
        self.solver.solve(&fixed)
    }

    /// The bounded biharmonic weights of handle `j`, before normalization.
    pub fn bounded(
        &mut self,
        mesh: &Tet4Mesh,
        handles: &[usize],
        j: usize,
        settings: &ActiveSetSettings,
    ) -> Result<(Vec<f64>, ActiveSetReport), ActiveSetError> {
        let fixed = self.constraints(mesh, handles, j);
        minimize_in_box(&mut self.solver, &fixed, 0.0, 1.0, settings)
    }
}

/// Per-tet weights: the mean of each tet's four vertex rows.
pub fn tet_weights_from_vertices(mesh: &Tet4Mesh, vertex_weights: &DMatrix<f64>) -> DMatrix<f64> {
    DMatrix::from_fn(mesh.n_tets(), vertex_weights.ncols(), |t, j| {
        mesh.tets[t]
            .iter()
            .map(|&v| vertex_weights[(v as usize, j)])
            .sum::<f64>()
            / 4.0
    })
}

/// The bounded biharmonic weights of `handles` (tets) on `mesh` (see the
/// module docs): the contraction basis $U$.
///
/// Fails on a bad handle list, a piece of the mesh without a handle, an active
/// set that does not settle within the cap, or (normalizing) a vertex where
/// every weight is zero.
pub fn bounded_biharmonic_weights(
    mesh: &Tet4Mesh,
    handles: &[usize],
    settings: &BbwSettings,
) -> Result<ContractionBasis, BbwError> {
    let start = Instant::now();
    check_handles(mesh, handles)?;
    check_pieces(mesh, handles)?;
    let mut op = Biharmonic::new(mesh)?;
    let n = mesh.n_vertices();
    let mut vertex_weights = DMatrix::zeros(n, handles.len());
    let mut report = BbwReport {
        operator_nnz: op.operator().nnz(),
        factor_nnz: op.solver.factor_nnz(),
        ..BbwReport::default()
    };
    for j in 0..handles.len() {
        let (w, r) = op
            .bounded(mesh, handles, j, &settings.active_set)
            .map_err(|e| match e {
                ActiveSetError::NotConverged { iterations, changes } => BbwError::NotConverged {
                    handle: j,
                    iterations,
                    changes,
                },
                ActiveSetError::Solve(e) => BbwError::Solve(e),
            })?;
        report.energies.push(op.energy(&w));
        report.handles.push(r);
        vertex_weights.set_column(j, &nalgebra::DVector::from_vec(w));
    }
    for v in (0..n).filter(|&v| op.used[v]) {
        let sum: f64 = vertex_weights.row(v).sum();
        report.partition_error = report.partition_error.max((sum - 1.0).abs());
        if settings.normalize {
            if sum <= 0.0 {
                return Err(BbwError::ZeroSum { vertex: v });
            }
            vertex_weights.row_mut(v).scale_mut(1.0 / sum);
        }
    }
    let tet_weights = tet_weights_from_vertices(mesh, &vertex_weights);
    report.seconds = start.elapsed().as_secs_f64();
    Ok(ContractionBasis {
        handles: handles.to_vec(),
        vertex_weights,
        tet_weights,
        report,
    })
}

/// Every connected piece must hold a handle.
fn check_pieces(mesh: &Tet4Mesh, handles: &[usize]) -> Result<(), BbwError> {
    let labels = components(mesh.n_vertices(), &mesh.tets);
    let n_pieces = labels.iter().max().map_or(0, |&m| m as usize + 1);
    let mut has = vec![false; n_pieces];
    for &h in handles {
        has[labels[h] as usize] = true;
    }
    if let Some(component) = has.iter().position(|h| !h) {
        let tets = labels.iter().filter(|&&l| l as usize == component).count();
        return Err(BbwError::Disconnected { component, tets });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedural::box_grid;
    use nalgebra::Vector3;

    #[test]
    fn two_handles_on_a_bar_give_complementary_monotone_weights() {
        let grid = box_grid(Vector3::new(0.01, 0.01, 0.06), [1, 1, 12]).unwrap();
        let mesh = &grid.mesh;
        let (first, last) = (0, mesh.n_tets() - 1);
        let basis = bounded_biharmonic_weights(mesh, &[first, last], &BbwSettings::default()).unwrap();
        let u = &basis.tet_weights;
        assert_eq!(
            (u[(first, 0)], u[(first, 1)], u[(last, 0)], u[(last, 1)]),
            (1.0, 0.0, 0.0, 1.0)
        );
        for t in 0..mesh.n_tets() {
            assert!((u[(t, 0)] + u[(t, 1)] - 1.0).abs() < 1e-12);
        }
        // the weight of the first handle falls along the bar (cell by cell)
        let cell_mean = |k: usize| (6 * k..6 * k + 6).map(|t| u[(t, 0)]).sum::<f64>() / 6.0;
        for k in 1..12 {
            assert!(cell_mean(k) <= cell_mean(k - 1) + 1e-9, "cell {k}");
        }
        assert_eq!(basis.contraction(&[0.5, 1.0])[first], 0.5);
    }

    #[test]
    fn a_piece_without_a_handle_is_an_error() {
        let a = box_grid(Vector3::new(0.01, 0.01, 0.02), [1, 1, 2]).unwrap();
        let n = a.mesh.n_vertices() as u32;
        let mut vertices = a.mesh.vertices.clone();
        vertices.extend(a.mesh.vertices.iter().map(|p| p + Vector3::new(0.05, 0.0, 0.0)));
        let mut tets = a.mesh.tets.clone();
        tets.extend(a.mesh.tets.iter().map(|t| t.map(|v| v + n)));
        let mesh = Tet4Mesh::new(vertices, tets).unwrap();
        assert_eq!(
            bounded_biharmonic_weights(&mesh, &[0], &BbwSettings::default()),
            Err(BbwError::Disconnected { component: 1, tets: 12 })
        );
    }
}
