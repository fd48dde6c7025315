//! Sensitivities of a static equilibrium to the plastic strains, and the
//! adjoint gradient of any objective of the equilibrium shape.
//!
//! With $g(x, \theta) = \partial E / \partial x$ the gradient of the total
//! energy (minus the forces) and $\theta$ the log-strain parameters
//! ([`crate::fit::strain::log_strain()`]), the equilibrium $x^*(\theta)$ solves
//! $g(x^*, \theta) = 0$. Differentiating,
//! $$H\, \frac{dx^*}{d\theta} = -G, \qquad H = \frac{\partial g}{\partial x},\quad
//! G = \frac{\partial g}{\partial \theta},$$
//! so for an objective $J(x^*(\theta), \theta)$ the **adjoint method** gives
//! $$\frac{dJ}{d\theta} = \frac{\partial J}{\partial \theta} - G^T \lambda,\qquad
//! H \lambda = \frac{\partial J}{\partial x},$$
//! one sparse solve for the whole gradient, whatever the number of
//! parameters. $G$ is block sparse: tet $e$'s parameters move only the
//! gradient at its four vertices, by the 12×6 block
//! $G_e = \frac{\partial g_e}{\partial p}\, \frac{\partial p}{\partial \theta_e}$,
//! the derivative of the element gradient with respect to the stored strain
//! $p$ ([`crate::fem::element::gradient_strain_derivative`]) times the
//! Jacobian of the exponential ([`crate::fit::strain::log_strain::LogStrain::jacobian`]).
//!
//! $H$ is the **exact** Hessian at the equilibrium (elastic plus springs),
//! assembled into the Newton solver's pattern and factored once per
//! linearization with the project's [`SparseCholesky`] (symbolic analysis
//! once). At a stable equilibrium it is positive definite; where its
//! factorization fails (near a buckling point) the PSD-projected Hessian is
//! used instead, which makes the gradient approximate; that is counted
//! ([`EquilibriumSensitivity::projected`]).
//!
//! The same factorization gives the linearized shape change
//! $\delta x = -H^{-1} G\, \delta\theta$ ([`EquilibriumSensitivity::shape_change`]),
//! from which the fit builds its Gauss–Newton products.
//!
//! # References
//! - Wang, B., Matcuk, G., Barbič, J. (2021). Modeling of personalized anatomy using plastic strains. ACM TOG 40(2), §5 (adjoint).
//! - Plessix, R.-E. (2006). A review of the adjoint-state method for computing the gradient of a functional. Geophys. J. Int. 167(2).

use faer::Par;
use nalgebra::{SMatrix, SVector, Vector3};
use rayon::prelude::*;

use crate::fem::element::gradient_strain_derivative;
use crate::fit::strain::log_strain::log_strain;
use crate::solver::cholesky::SparseCholesky;
use crate::solver::{AssemblyBuffers, HessianPattern, QuasistaticProblem, SolverError};

/// The linearization of one equilibrium: the factored Hessian and the strain
/// blocks $G_e$.
pub struct EquilibriumSensitivity {
    pattern: HessianPattern,
    cholesky: SparseCholesky,
    buffers: AssemblyBuffers,
    /// (n_tets) $G_e$, 12×6: rows the tet's four vertices × xyz, columns $\theta_e$.
    blocks: Vec<SMatrix<f64, 12, 6>>,
    /// (n_tets) the tets' vertices.
    tets: Vec<[u32; 4]>,
    n_vertices: usize,
    scratch: Vec<f64>,
    /// Whether the last linearization had to use the projected Hessian.
    pub projected: bool,
    /// Linearizations done.
    pub linearizations: usize,
}

impl std::fmt::Debug for EquilibriumSensitivity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EquilibriumSensitivity")
            .field("n_tets", &self.tets.len())
            .field("factor_nnz", &self.cholesky.factor_nnz())
            .field("projected", &self.projected)
            .finish()
    }
}

impl EquilibriumSensitivity {
    /// Symbolic analysis for `problem` with the Newton solver's `pattern`.
    pub fn new(problem: &QuasistaticProblem, pattern: &HessianPattern) -> Result<Self, SolverError> {
        let cholesky = SparseCholesky::new(pattern, Par::Seq)?;
        Ok(Self {
            pattern: pattern.clone(),
            cholesky,
            buffers: AssemblyBuffers::default(),
            blocks: Vec::new(),
            tets: problem.mesh.tets.clone(),
            n_vertices: problem.mesh.n_vertices(),
            scratch: vec![0.0; pattern.n_dofs],
            projected: false,
            linearizations: 0,
        })
    }

    /// Linearizes at the equilibrium `x` of `problem`, whose strains are
    /// $\exp$ of the log-parameters `theta` (6 n_tets): factors $H$ and
    /// computes every $G_e$.
    pub fn linearize(
        &mut self,
        problem: &QuasistaticProblem,
        x: &[Vector3<f64>],
        theta: &[f64],
    ) -> Result<(), SolverError> {
        problem.assemble(x, &self.pattern, false, &mut self.buffers);
        self.projected = self
            .cholesky
            .factorize_unshifted(&self.pattern, self.buffers.values())
            .is_err();
        if self.projected {
            problem.assemble(x, &self.pattern, true, &mut self.buffers);
            self.cholesky.factorize(&self.pattern, self.buffers.values())?;
        }
        let mesh = &problem.mesh;
        self.blocks = (0..mesh.n_tets())
            .into_par_iter()
            .map(|e| {
                let (strain, jac) = log_strain(&theta[6 * e..6 * e + 6]).strain_and_jacobian();
                let dg_dp = gradient_strain_derivative(
                    problem.material(e),
                    &mesh.dm_inv[e],
                    mesh.volumes[e],
                    &strain,
                    x,
                    &mesh.tets[e],
                );
                dg_dp * jac
            })
            .collect();
        self.linearizations += 1;
        Ok(())
    }

    /// $H^{-1} r$ for a per-vertex right-hand side.
    pub fn solve(&mut self, rhs: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
        self.pattern.to_permuted(rhs, &mut self.scratch);
        self.cholesky.solve_in_place(&mut self.scratch);
        let mut out = vec![Vector3::zeros(); self.n_vertices];
        self.pattern.from_permuted(&self.scratch, &mut out);
        out
    }

    /// $G v$: the change of the energy gradient (per vertex, N) for a change
    /// `v` (6 n_tets) of the log-parameters, at fixed positions.
    pub fn apply_strain_derivative(&self, v: &[f64]) -> Vec<Vector3<f64>> {
        let mut out = vec![Vector3::zeros(); self.n_vertices];
        for (e, (block, tet)) in self.blocks.iter().zip(&self.tets).enumerate() {
            let ve = SVector::<f64, 6>::from_column_slice(&v[6 * e..6 * e + 6]);
            let g = block * ve;
            for a in 0..4 {
                out[tet[a] as usize] += Vector3::new(g[3 * a], g[3 * a + 1], g[3 * a + 2]);
            }
        }
        out
    }

    /// $G^T w$ (6 n_tets) for a per-vertex `w`.
    pub fn apply_strain_derivative_transpose(&self, w: &[Vector3<f64>]) -> Vec<f64> {
        let mut out = vec![0.0; 6 * self.tets.len()];
        out.par_chunks_mut(6)
            .zip(self.blocks.par_iter().zip(self.tets.par_iter()))
            .for_each(|(o, (block, tet))| {
                let mut we = SVector::<f64, 12>::zeros();
                for a in 0..4 {
                    let wa = w[tet[a] as usize];
                    we[3 * a] = wa.x;
                    we[3 * a + 1] = wa.y;
                    we[3 * a + 2] = wa.z;
                }
                let r = block.transpose() * we;
                o.copy_from_slice(r.as_slice());
            });
        out
    }

    /// The linearized equilibrium change $\delta x = -H^{-1} G\,\delta\theta$ (m).
    pub fn shape_change(&mut self, dtheta: &[f64]) -> Vec<Vector3<f64>> {
        let gv = self.apply_strain_derivative(dtheta);
        let mut dx = self.solve(&gv);
        dx.iter_mut().for_each(|d| *d = -*d);
        dx
    }

    /// The adjoint part of $dJ/d\theta$: $-G^T H^{-1}\, \partial J/\partial x$.
    pub fn adjoint_gradient(&mut self, dj_dx: &[Vector3<f64>]) -> Vec<f64> {
        let lambda = self.solve(dj_dx);
        let mut out = self.apply_strain_derivative_transpose(&lambda);
        out.iter_mut().for_each(|o| *o = -*o);
        out
    }

    /// The transpose of [`Self::shape_change`]: $-G^T H^{-1} w$ (same as
    /// [`Self::adjoint_gradient`]; named for the Gauss–Newton products).
    pub fn shape_change_transpose(&mut self, w: &[Vector3<f64>]) -> Vec<f64> {
        self.adjoint_gradient(w)
    }
}
