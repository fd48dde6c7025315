//! Spatial smoothness of a per-tet field: the umbrella Laplacian of the
//! tets' face-adjacency graph and the regularizers of the strain fit.
//!
//! For a per-tet value $\theta_e$ (each of the six log-strain coordinates
//! separately),
//! $$(L\theta)_e = \theta_e - \frac{1}{|N(e)|}\sum_{f \in N(e)} \theta_f,$$
//! with $N(e)$ the tets sharing a face with $e$ (a tet without neighbours has
//! a zero row). Constant fields are its null space; on a regular mesh so are
//! linear ones to first order, so a uniform or slowly varying strain is not
//! penalized, only its curvature and tet-to-tet noise. The regularizer of the
//! fit (Wang et al. 2021, §5) is the volume-weighted
//! $$R(\theta) = \frac{\lambda_s}{2} \sum_e v_e \sum_k \omega_k\, (L\theta_{\cdot k})_e^2 +
//! \frac{\gamma}{2} \sum_e v_e \sum_k \omega_k\, (\theta_{ek} - \theta^0_{ek})^2,$$
//! $v_e = V_e / \sum V$ the volume fractions and $\omega$ the Frobenius weights of
//! [`crate::fit::strain::log_strain::FROBENIUS_WEIGHTS`], so both terms are integrals of
//! squared Frobenius norms of $\log F_p$ over the organ (mesh independent).
//! Its gradient is $\lambda_s L^T V \Omega L \theta + \gamma V \Omega (\theta - \theta^0)$
//! and its Hessian the same operator without $\theta$, applied by
//! [`Smoothness::apply_hessian`].
//!
//! # References
//! - Wang, B., Matcuk, G., Barbič, J. (2021). Modeling of personalized anatomy using plastic strains. ACM TOG 40(2).
//! - Taubin, G. (1995). A signal processing approach to fair surface design. SIGGRAPH (umbrella operator).

use crate::fem::Tet4Mesh;
use crate::fem::topology::Adjacency;
use crate::fit::strain::log_strain::FROBENIUS_WEIGHTS;

/// The regularizer $R$ of the module docs on one mesh.
#[derive(Clone, Debug)]
pub struct Smoothness {
    /// (n_tets + 1) offsets into `neighbors`.
    offsets: Vec<usize>,
    /// Face neighbours of every tet.
    neighbors: Vec<u32>,
    /// (n_tets) volume fractions $v_e$ (sum 1).
    pub volume_fractions: Vec<f64>,
    /// $\lambda_s$ (m² when the data term is a mean squared distance).
    pub smoothness: f64,
    /// $\gamma$, same unit.
    pub anchor: f64,
}

impl Smoothness {
    /// The regularizer of `mesh` with weights $\lambda_s$ = `smoothness` and
    /// $\gamma$ = `anchor`.
    pub fn new(mesh: &Tet4Mesh, smoothness: f64, anchor: f64) -> Self {
        let adjacency = Adjacency::new(mesh.n_vertices(), &mesh.tets);
        let mut offsets = vec![0];
        let mut neighbors = Vec::new();
        for t in 0..mesh.n_tets() {
            neighbors.extend(adjacency.tet_neighbors(t).into_iter().flatten());
            offsets.push(neighbors.len());
        }
        let total = mesh.total_volume();
        Self {
            offsets,
            neighbors,
            volume_fractions: mesh.volumes.iter().map(|v| v / total).collect(),
            smoothness,
            anchor,
        }
    }

    /// Number of tets.
    pub fn n_tets(&self) -> usize {
        self.volume_fractions.len()
    }

    /// $L\theta$ for a (6 n_tets) field.
    pub fn laplacian(&self, theta: &[f64]) -> Vec<f64> {
        let mut out = theta.to_vec();
        for e in 0..self.n_tets() {
            let nb = &self.neighbors[self.offsets[e]..self.offsets[e + 1]];
            if nb.is_empty() {
                out[6 * e..6 * e + 6].fill(0.0);
                continue;
            }
            let w = 1.0 / nb.len() as f64;
            for &f in nb {
                for k in 0..6 {
                    out[6 * e + k] -= w * theta[6 * f as usize + k];
                }
            }
        }
        out
    }

    /// Adds $L^T y$ to `out`.
    fn add_laplacian_transpose(&self, y: &[f64], out: &mut [f64]) {
        for e in 0..self.n_tets() {
            let nb = &self.neighbors[self.offsets[e]..self.offsets[e + 1]];
            if nb.is_empty() {
                continue;
            }
            let w = 1.0 / nb.len() as f64;
            for k in 0..6 {
                out[6 * e + k] += y[6 * e + k];
            }
            for &f in nb {
                for k in 0..6 {
                    out[6 * f as usize + k] -= w * y[6 * e + k];
                }
            }
        }
    }

    /// $V\Omega$ applied to `y` in place.
    fn weigh(&self, y: &mut [f64]) {
        for (e, v) in self.volume_fractions.iter().enumerate() {
            for k in 0..6 {
                y[6 * e + k] *= v * FROBENIUS_WEIGHTS[k];
            }
        }
    }

    /// $R(\theta)$ with the anchor $\theta^0$ = `anchor_at`.
    pub fn value(&self, theta: &[f64], anchor_at: &[f64]) -> f64 {
        let lt = self.laplacian(theta);
        let mut r = 0.0;
        for (e, v) in self.volume_fractions.iter().enumerate() {
            for k in 0..6 {
                let i = 6 * e + k;
                let d = theta[i] - anchor_at[i];
                r += v * FROBENIUS_WEIGHTS[k] * (self.smoothness * lt[i] * lt[i] + self.anchor * d * d);
            }
        }
        0.5 * r
    }

    /// $\nabla R(\theta)$.
    pub fn gradient(&self, theta: &[f64], anchor_at: &[f64]) -> Vec<f64> {
        let d: Vec<f64> = theta.iter().zip(anchor_at).map(|(a, b)| a - b).collect();
        let mut out = vec![0.0; theta.len()];
        self.add_hessian_parts(theta, &d, &mut out);
        out
    }

    /// $\nabla^2 R\, v$ (the regularizer is quadratic).
    pub fn apply_hessian(&self, v: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; v.len()];
        self.add_hessian_parts(v, v, &mut out);
        out
    }

    /// $\lambda_s L^T V\Omega L a + \gamma V\Omega b$ added to `out`.
    fn add_hessian_parts(&self, a: &[f64], b: &[f64], out: &mut [f64]) {
        if self.smoothness != 0.0 {
            let mut la = self.laplacian(a);
            self.weigh(&mut la);
            la.iter_mut().for_each(|x| *x *= self.smoothness);
            self.add_laplacian_transpose(&la, out);
        }
        if self.anchor != 0.0 {
            let mut wb = b.to_vec();
            self.weigh(&mut wb);
            for (o, x) in out.iter_mut().zip(wb) {
                *o += self.anchor * x;
            }
        }
    }

    /// The damping metric $V\Omega$ applied to `v` (used by the
    /// Levenberg–Marquardt term of the fit).
    pub fn apply_metric(&self, v: &[f64]) -> Vec<f64> {
        let mut out = v.to_vec();
        self.weigh(&mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedural::box_grid;
    use nalgebra::Vector3;

    #[test]
    fn constants_are_free_and_the_gradient_and_hessian_are_consistent() {
        let grid = box_grid(Vector3::new(0.01, 0.01, 0.02), [2, 2, 3]).unwrap();
        let r = Smoothness::new(&grid.mesh, 0.7, 0.2);
        let n = 6 * grid.mesh.n_tets();
        let constant: Vec<f64> = (0..n).map(|i| [0.1, -0.2, 0.05, 0.3, 0.0, -0.1][i % 6]).collect();
        assert!(r.laplacian(&constant).iter().all(|v| v.abs() < 1e-14));
        let theta: Vec<f64> = (0..n).map(|i| ((i * 37 % 11) as f64 - 5.0) * 0.01).collect();
        let anchor: Vec<f64> = (0..n).map(|i| ((i * 13 % 7) as f64 - 3.0) * 0.01).collect();
        let dir: Vec<f64> = (0..n).map(|i| ((i * 29 % 5) as f64 - 2.0) * 0.1).collect();
        let g = r.gradient(&theta, &anchor);
        let h = 1e-6;
        let shifted = |s: f64| -> Vec<f64> { theta.iter().zip(&dir).map(|(a, d)| a + s * d).collect() };
        let fd = (r.value(&shifted(h), &anchor) - r.value(&shifted(-h), &anchor)) / (2.0 * h);
        let an: f64 = g.iter().zip(&dir).map(|(a, b)| a * b).sum();
        assert!((fd - an).abs() < 1e-8 * an.abs().max(1e-12), "{fd} vs {an}");
        // Hessian: gradient difference along dir
        let hv = r.apply_hessian(&dir);
        let gp = r.gradient(&shifted(1.0), &anchor);
        for i in 0..n {
            assert!((gp[i] - g[i] - hv[i]).abs() < 1e-12);
        }
    }
}
