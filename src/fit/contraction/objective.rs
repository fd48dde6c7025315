//! The objective of the contraction fit (the seed's Eq. 1 and Eq. 2) over
//! the contraction parameters $p$ and the vertex positions $x$, its
//! gradient, and its Hessian blocks:
//! $$J(p, x) = w\,\|L\,a(p)\|^2 + E_{el}(a(p), x) + E_{att}(x),\qquad
//! a(p) = U p \text{ (Eq. 2, } p = \hat a) \quad\text{or}\quad a(p) = p \text{ (Eq. 1)}.$$
//!
//! - $E_{el} = \sum_t V_t a_t\, \psi(F_t F_{p,t}^{-1})$ ([`crate::fit::contraction::tet`]);
//! - $E_{att} = \sum_s \frac{k_s}{2}\|p_s(x) - t_s\|^2$ ([`crate::fem::AttachmentSet`]);
//! - $L$ is the **face-adjacency graph Laplacian of the tets**,
//!   $(L a)_t = \sum_{s \sim t} (a_t - a_s)$ over the (up to four) tets $s$ sharing
//!   a face with $t$ ([`tet_laplacian`]): dimensionless, zero on constants,
//!   so a uniform contraction costs nothing; $w$ (J) is its weight.
//!
//! With $G = (LU)^T(LU)$ ($h \times h$, dense) for Eq. 2 or $G = L^2$ (sparse)
//! for Eq. 1 and the per-tet derivatives $g_{a,t}$, $h_{xa,t}$, $h_{aa,t}$ of
//! [`crate::fit::contraction::tet`]:
//! $$\nabla_p J = U^T g_a + 2 w G p,\qquad
//! \nabla^2_{pp} J = U^T \mathrm{diag}(h_{aa}) U + 2 w G,\qquad
//! \nabla^2_{xp} J = \textstyle\sum_t h_{xa,t}\, U_{t,:},$$
//! and $\nabla_x J$, $\nabla^2_{xx} J$ are those of the quasistatic problem with
//! the strains $F_{p,t} = I + (a_t - 1) f_t f_t^T$, assembled by
//! [`QuasistaticProblem::assemble`] into its [`HessianPattern`] — per-tet
//! projected to PSD exactly as the runtime solver does, or exact.

use nalgebra::{DMatrix, DVector, Vector3};
use rayon::prelude::*;

use crate::fem::operators::{SymmetricCsr, biharmonic};
use crate::fem::topology::Adjacency;
use crate::fem::{AttachmentSet, Material, PlasticStrain, Tet4Mesh};
use crate::fit::contraction::tet::{ContractionTetRest, TetContraction, contraction_derivatives, contraction_energy};
use crate::fit::error::ContractionError;
use crate::solver::{AssemblyBuffers, FillOrdering, HessianPattern, QuasistaticProblem};

/// The contraction unknowns.
#[derive(Clone, Debug, PartialEq)]
pub enum ContractionSpace {
    /// Eq. 2: $a = U\hat a$ with $U$ (n_tets × n_handles), e.g.
    /// [`crate::fit::ContractionBasis::tet_weights`].
    Subspace(DMatrix<f64>),
    /// Eq. 1: one contraction per tet.
    PerTet,
}

/// The smoothness operator $G$.
#[derive(Clone, Debug)]
pub(crate) enum Gram {
    Dense(DMatrix<f64>),
    Sparse(SymmetricCsr),
}

/// The three terms of the objective, J.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ObjectiveParts {
    /// $w\|L a\|^2$.
    pub smoothness: f64,
    /// $E_{el}$ (infinite when a contraction is not positive).
    pub elastic: f64,
    /// $E_{att}$.
    pub attachment: f64,
}

impl ObjectiveParts {
    /// The objective $J$.
    pub fn total(&self) -> f64 {
        self.smoothness + self.elastic + self.attachment
    }
}

/// The face-adjacency graph Laplacian of the tets (see the module docs).
pub fn tet_laplacian(mesh: &Tet4Mesh) -> SymmetricCsr {
    let adjacency = Adjacency::new(mesh.n_vertices(), &mesh.tets);
    let neighbours = |t: usize| adjacency.tet_neighbors(t).into_iter().flatten();
    let mut l = SymmetricCsr::zeros_with_pattern((0..mesh.n_tets()).map(|t| neighbours(t).collect()));
    for t in 0..mesh.n_tets() {
        for s in neighbours(t) {
            let p = l.position(t, s as usize).expect("pattern holds the neighbours");
            l.values[p] = -1.0;
            let d = l.position(t, t).expect("pattern holds the diagonal");
            l.values[d] += 1.0;
        }
    }
    l
}

/// Tets per chunk of the deterministic parallel energy sum.
const CHUNK: usize = 1024;

/// The objective of one muscle in one pose (see the module docs).
#[derive(Debug)]
pub struct ContractionObjective {
    /// Rest mesh, material, attachments and the current strains.
    pub(crate) problem: QuasistaticProblem,
    /// (n_tets) unit fibers.
    fibers: Vec<Vector3<f64>>,
    pub(crate) space: ContractionSpace,
    /// Weight $w$ of the smoothness term, J.
    smoothness: f64,
    pub(crate) gram: Gram,
    pub(crate) pattern: HessianPattern,
    pub(crate) buffers: AssemblyBuffers,
    /// (n_tets) derivatives at the last assembly.
    pub(crate) tets: Vec<TetContraction>,
    /// (n_params) gradient $\nabla_p J$ at the last assembly.
    grad_p: Vec<f64>,
    /// (n_params) $\mu \sum_t U_{tj} V_t$, J: the scale of $\partial J/\partial p_j$.
    pub(crate) param_scale: Vec<f64>,
}

impl ContractionObjective {
    /// Sets the objective up: `fibers` (n_tets, unit), `attachments` with
    /// their targets in the pose, smoothness weight `smoothness` ($w$, J).
    pub fn new(
        mesh: &Tet4Mesh,
        material: Material,
        fibers: &[Vector3<f64>],
        attachments: &AttachmentSet,
        space: ContractionSpace,
        smoothness: f64,
        ordering: FillOrdering,
    ) -> Result<Self, ContractionError> {
        let n_tets = mesh.n_tets();
        if fibers.len() != n_tets {
            return Err(ContractionError::Count {
                what: "fibers",
                expected: n_tets,
                got: fibers.len(),
            });
        }
        let l = tet_laplacian(mesh);
        let mu = material.lame.mu;
        let (gram, param_scale) = match &space {
            ContractionSpace::Subspace(u) => {
                if u.nrows() != n_tets || u.ncols() == 0 {
                    return Err(ContractionError::Count {
                        what: "rows of the basis U",
                        expected: n_tets,
                        got: u.nrows(),
                    });
                }
                let mut lu = DMatrix::zeros(n_tets, u.ncols());
                for j in 0..u.ncols() {
                    let column: Vec<f64> = u.column(j).iter().copied().collect();
                    lu.set_column(j, &DVector::from_vec(l.mul(&column)));
                }
                let scale: Vec<f64> = (0..u.ncols())
                    .map(|j| mu * u.column(j).iter().zip(&mesh.volumes).map(|(w, v)| w * v).sum::<f64>())
                    .collect();
                (Gram::Dense(lu.transpose() * lu), scale)
            }
            ContractionSpace::PerTet => (
                Gram::Sparse(biharmonic(&l, &vec![1.0; n_tets])),
                mesh.volumes.iter().map(|v| mu * v).collect(),
            ),
        };
        let mut problem = QuasistaticProblem::new(mesh.clone(), material);
        problem.attachments = attachments.clone();
        let pattern = HessianPattern::new(mesh, attachments, ordering)?;
        let n_params = param_scale.len();
        Ok(Self {
            problem,
            fibers: fibers.to_vec(),
            space,
            smoothness,
            gram,
            pattern,
            buffers: AssemblyBuffers::default(),
            tets: Vec::new(),
            grad_p: vec![0.0; n_params],
            param_scale,
        })
    }

    /// Number of contraction parameters (handles, or tets).
    pub fn n_params(&self) -> usize {
        self.param_scale.len()
    }

    /// Weight $w$ of the smoothness term, J.
    pub fn smoothness_weight(&self) -> f64 {
        self.smoothness
    }

    /// The quasistatic problem (mesh, material, attachments, last strains).
    pub fn problem(&self) -> &QuasistaticProblem {
        &self.problem
    }

    /// (n_tets) contractions $a(p)$.
    pub fn contraction(&self, p: &[f64]) -> Vec<f64> {
        match &self.space {
            ContractionSpace::Subspace(u) => (u * DVector::from_column_slice(p)).iter().copied().collect(),
            ContractionSpace::PerTet => p.to_vec(),
        }
    }

    /// $G p$.
    fn gram_times(&self, p: &[f64]) -> Vec<f64> {
        match &self.gram {
            Gram::Dense(g) => (g * DVector::from_column_slice(p)).iter().copied().collect(),
            Gram::Sparse(g) => g.mul(p),
        }
    }

    fn rest(&self, t: usize) -> ContractionTetRest<'_> {
        let mesh = &self.problem.mesh;
        ContractionTetRest {
            dm_inv: &mesh.dm_inv[t],
            volume: mesh.volumes[t],
            fiber: &self.fibers[t],
        }
    }

    /// The objective's terms at $(p, x)$; the elastic term is infinite when a
    /// contraction is not positive.
    pub fn energy(&self, p: &[f64], x: &[Vector3<f64>]) -> ObjectiveParts {
        let a = self.contraction(p);
        let smoothness = self.smoothness * dot(p, &self.gram_times(p));
        let material = *self.problem.material(0);
        let tets = &self.problem.mesh.tets;
        let elastic = if a.iter().any(|&a| a <= 0.0) {
            f64::INFINITY
        } else {
            let parts: Vec<f64> = (0..tets.len().div_ceil(CHUNK))
                .into_par_iter()
                .map(|c| {
                    (c * CHUNK..((c + 1) * CHUNK).min(tets.len()))
                        .map(|t| contraction_energy(&material, &self.rest(t), a[t], x, &tets[t]))
                        .sum::<f64>()
                })
                .collect();
            parts.iter().sum()
        };
        ObjectiveParts {
            smoothness,
            elastic,
            attachment: self.problem.attachments.energy(x),
        }
    }

    /// Assembles the gradient and the Hessian blocks at $(p, x)$, the $x$–$x$
    /// block projected when `project`; returns the terms. Every contraction
    /// must be positive.
    pub fn assemble(
        &mut self,
        p: &[f64],
        x: &[Vector3<f64>],
        project: bool,
    ) -> Result<ObjectiveParts, ContractionError> {
        let a = self.contraction(p);
        let strains: Vec<PlasticStrain> = self
            .fibers
            .iter()
            .zip(&a)
            .map(|(f, &a)| PlasticStrain::contraction(f, a))
            .collect();
        self.problem.set_strains(&strains)?;
        let total = self.problem.assemble(x, &self.pattern, project, &mut self.buffers);
        let material = *self.problem.material(0);
        let tets = &self.problem.mesh.tets;
        let derivatives: Vec<TetContraction> = (0..tets.len())
            .into_par_iter()
            .map(|t| contraction_derivatives(&material, &self.rest(t), a[t], x, &tets[t]))
            .collect();
        self.tets = derivatives;
        let g_a: Vec<f64> = self.tets.iter().map(|d| d.grad_a).collect();
        let gp = self.gram_times(p);
        let smoothness = self.smoothness * dot(p, &gp);
        let reduced = match &self.space {
            ContractionSpace::Subspace(u) => (u.transpose() * DVector::from_vec(g_a)).iter().copied().collect(),
            ContractionSpace::PerTet => g_a,
        };
        self.grad_p = reduced
            .iter()
            .zip(&gp)
            .map(|(g, s)| g + 2.0 * self.smoothness * s)
            .collect();
        let attachment = self.problem.attachments.energy(x);
        let parts = ObjectiveParts {
            smoothness,
            elastic: total - attachment,
            attachment,
        };
        if !parts.total().is_finite() || self.grad_p.iter().any(|g| !g.is_finite()) {
            return Err(ContractionError::NonFinite("objective or gradient"));
        }
        Ok(parts)
    }

    /// (n_vertices) $\nabla_x J$ at the last assembly, N.
    pub fn gradient_x(&self) -> &[Vector3<f64>] {
        self.buffers.gradient()
    }

    /// (n_params) $\nabla_p J$ at the last assembly, J.
    pub fn gradient_p(&self) -> &[f64] {
        &self.grad_p
    }

    /// $\nabla^2_{pp} J$ at the last assembly (n_params²: for the subspace and
    /// for tests).
    pub fn hessian_pp_dense(&self) -> DMatrix<f64> {
        let w2 = 2.0 * self.smoothness;
        match (&self.space, &self.gram) {
            (ContractionSpace::Subspace(u), Gram::Dense(g)) => {
                let d = DVector::from_iterator(self.tets.len(), self.tets.iter().map(|t| t.hess_aa));
                let du = DMatrix::from_fn(u.nrows(), u.ncols(), |t, j| d[t] * u[(t, j)]);
                u.transpose() * du + g * w2
            }
            (_, gram) => {
                let n = self.n_params();
                let mut h = DMatrix::from_fn(n, n, |i, j| match gram {
                    Gram::Sparse(g) => w2 * g.get(i, j),
                    Gram::Dense(g) => w2 * g[(i, j)],
                });
                for (t, d) in self.tets.iter().enumerate() {
                    h[(t, t)] += d.hess_aa;
                }
                h
            }
        }
    }

    /// The whole Hessian $\nabla^2 J$ at the last assembly, dense, unknowns
    /// ordered $(x, p)$ with $x$ in the original order `[x0, y0, z0, x1, ...]`
    /// (tests and small meshes only).
    pub fn hessian_dense(&self) -> DMatrix<f64> {
        let n3 = 3 * self.problem.mesh.n_vertices();
        let np = self.n_params();
        let mut h = DMatrix::zeros(n3 + np, n3 + np);
        h.view_mut((0, 0), (n3, n3))
            .copy_from(&self.pattern.to_dense(self.buffers.values()));
        h.view_mut((n3, n3), (np, np)).copy_from(&self.hessian_pp_dense());
        for (t, (tet, d)) in self.problem.mesh.tets.iter().zip(&self.tets).enumerate() {
            for (k, &v) in tet.iter().enumerate() {
                for i in 0..3 {
                    let row = 3 * v as usize + i;
                    let value = d.hess_xa[3 * k + i];
                    match &self.space {
                        ContractionSpace::Subspace(u) => {
                            for j in 0..np {
                                h[(row, n3 + j)] += value * u[(t, j)];
                                h[(n3 + j, row)] += value * u[(t, j)];
                            }
                        }
                        ContractionSpace::PerTet => {
                            h[(row, n3 + t)] += value;
                            h[(n3 + t, row)] += value;
                        }
                    }
                }
            }
        }
        h
    }
}

/// The dot product of two equal-length slices.
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
