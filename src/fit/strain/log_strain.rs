//! The parameters of the plastic-strain fit: the matrix logarithm of each
//! tet's plastic strain, so that every strain the optimizer visits is
//! symmetric positive definite.
//!
//! Per tet, $\theta \in \mathbb R^6$ holds the symmetric matrix
//! $S = \log F_p$ in the storage order of [`PlasticStrain`]
//! (`[xx, yy, zz, xy, xz, yz]`), and
//! $$F_p(\theta) = \exp S(\theta) = Q\, e^{\Lambda} Q^T \qquad (S = Q \Lambda Q^T),$$
//! which is SPD for every $\theta$: no step of the optimizer can leave the
//! SPD cone, and $\theta = 0$ is the identity. Its derivative along a
//! symmetric direction $E$ is the Daleckii–Krein formula
//! $$\mathrm{D}\exp(S)(E) = Q\,\big(\Phi \circ (Q^T E Q)\big)\,Q^T,\qquad
//! \Phi_{ij} = \frac{e^{\lambda_i} - e^{\lambda_j}}{\lambda_i - \lambda_j}
//! = e^{(\lambda_i + \lambda_j)/2}\,\frac{\sinh \delta}{\delta},\ \delta = \tfrac{\lambda_i - \lambda_j}{2}$$
//! ($\Phi_{ii} = e^{\lambda_i}$), evaluated in the stable $\sinh$ form. The
//! 6×6 [`LogStrain::jacobian`] has column $j$ equal to the storage
//! coordinates of $\mathrm{D}\exp(S)(E_j)$ with $E_j$ = [`PlasticStrain::basis`]`(j)`,
//! so a change $d\theta$ moves the stored strain by $J\,d\theta$.
//!
//! The Frobenius norm of $S$ in these coordinates is
//! $\|S\|_F^2 = \sum_k \omega_k \theta_k^2$ with $\omega = (1,1,1,2,2,2)$
//! ([`FROBENIUS_WEIGHTS`]); the fit's regularizers use it so that they do not
//! depend on the orientation of the coordinate axes.
//!
//! Extreme strains are kept out by clamping the eigenvalues of $S$ into
//! $[\ln \sigma_{min}, \ln \sigma_{max}]$ after each step
//! ([`LogStrain::clamp`]); the fit counts how often that happened.
//!
//! # References
//! - Arsigny, V., Fillard, P., Pennec, X., Ayache, N. (2006). Log-Euclidean metrics for fast and simple calculus on diffusion tensors. MRM 56(2).
//! - Higham, N. (2008). Functions of Matrices: Theory and Computation, SIAM, §3.1 (Daleckii–Krein).
//! - Wang, B., Matcuk, G., Barbič, J. (2021). Modeling of personalized anatomy using plastic strains. ACM TOG 40(2).

use nalgebra::{Matrix3, SMatrix, SymmetricEigen, Vector3};

use crate::fem::PlasticStrain;

/// Frobenius weights of the six storage coordinates of a symmetric matrix:
/// off-diagonal entries appear twice in the matrix.
pub const FROBENIUS_WEIGHTS: [f64; 6] = [1.0, 1.0, 1.0, 2.0, 2.0, 2.0];

/// The logarithm of a plastic strain, $S = \log F_p$, as six numbers in
/// [`PlasticStrain`]'s storage order (dimensionless).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LogStrain(pub [f64; 6]);

impl LogStrain {
    /// $\log F_p$ of an SPD strain.
    pub fn from_strain(strain: &PlasticStrain) -> Self {
        Self(PlasticStrain::from_matrix(&strain.log()).0)
    }

    /// $F_p = \exp S$, always SPD.
    pub fn to_strain(&self) -> PlasticStrain {
        PlasticStrain::exp(&self.matrix())
    }

    /// $S$ as a symmetric matrix.
    pub fn matrix(&self) -> Matrix3<f64> {
        PlasticStrain(self.0).to_matrix()
    }

    /// The 6×6 derivative of the stored $F_p$ with respect to $\theta$ (module docs).
    pub fn jacobian(&self) -> SMatrix<f64, 6, 6> {
        self.strain_and_jacobian().1
    }

    /// $\exp$ and its Jacobian together (one eigendecomposition).
    pub fn strain_and_jacobian(&self) -> (PlasticStrain, SMatrix<f64, 6, 6>) {
        let eig = SymmetricEigen::new(self.matrix());
        let q = eig.eigenvectors;
        let l = eig.eigenvalues;
        let phi = Matrix3::from_fn(|i, j| divided_exp(l[i], l[j]));
        let mut out = SMatrix::<f64, 6, 6>::zeros();
        for j in 0..6 {
            let e = q.transpose() * PlasticStrain::basis(j) * q;
            let d = q * e.component_mul(&phi) * q.transpose();
            let p = PlasticStrain::from_matrix(&d).0;
            for k in 0..6 {
                out[(k, j)] = p[k];
            }
        }
        let strain = PlasticStrain::from_matrix(&(q * Matrix3::from_diagonal(&l.map(f64::exp)) * q.transpose()));
        (strain, out)
    }

    /// Clamps the eigenvalues of $S$ into `[lo, hi]` (natural logarithms of
    /// the smallest and largest allowed stretch); returns whether anything
    /// changed.
    pub fn clamp(&mut self, lo: f64, hi: f64) -> bool {
        let eig = SymmetricEigen::new(self.matrix());
        let mut changed = false;
        let vals: Vector3<f64> = eig.eigenvalues.map(|v| {
            let c = if v.is_finite() { v.clamp(lo, hi) } else { 0.0 };
            changed |= c != v;
            c
        });
        if changed {
            let q = eig.eigenvectors;
            self.0 = PlasticStrain::from_matrix(&(q * Matrix3::from_diagonal(&vals) * q.transpose())).0;
        }
        changed
    }

    /// Squared Frobenius norm $\|S\|_F^2$.
    pub fn frobenius_squared(&self) -> f64 {
        self.0.iter().zip(FROBENIUS_WEIGHTS).map(|(v, w)| w * v * v).sum()
    }
}

/// $(e^a - e^b)/(a - b)$, with its limit $e^a$ at $a = b$, in the stable form
/// $e^{(a+b)/2} \sinh(\delta)/\delta$, $\delta = (a - b)/2$.
#[inline]
fn divided_exp(a: f64, b: f64) -> f64 {
    let d = 0.5 * (a - b);
    let sinhc = if d.abs() < 1e-4 {
        1.0 + d * d / 6.0
    } else {
        d.sinh() / d
    };
    (0.5 * (a + b)).exp() * sinhc
}

/// The log-parameters of a strain field: (6 n_tets), tet `e`'s six at `6e..6e+6`.
pub fn log_parameters(strains: &[PlasticStrain]) -> Vec<f64> {
    strains.iter().flat_map(|s| LogStrain::from_strain(s).0).collect()
}

/// The strains of log-parameters `theta` (6 n_tets).
pub fn strains_from_log(theta: &[f64]) -> Vec<PlasticStrain> {
    theta.chunks_exact(6).map(|c| log_strain(c).to_strain()).collect()
}

/// Tet `e`'s [`LogStrain`] from a flat parameter slice of six.
#[inline]
pub fn log_strain(six: &[f64]) -> LogStrain {
    LogStrain([six[0], six[1], six[2], six[3], six[4], six[5]])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_log_round_trip_and_identity() {
        let s = PlasticStrain([1.2, 0.85, 1.05, 0.1, -0.05, 0.2]);
        let back = LogStrain::from_strain(&s).to_strain();
        for k in 0..6 {
            assert!((back.0[k] - s.0[k]).abs() < 1e-12);
        }
        assert_eq!(LogStrain::default().to_strain(), PlasticStrain::IDENTITY);
    }

    #[test]
    fn jacobian_matches_finite_differences_also_with_repeated_eigenvalues() {
        for theta in [
            [0.2, -0.1, 0.05, 0.03, -0.07, 0.11],
            [0.1, 0.1, 0.1, 0.0, 0.0, 0.0],
            [0.0; 6],
            [0.3, 0.3, -0.2, 0.0, 0.0, 1e-7],
        ] {
            let l = LogStrain(theta);
            let j = l.jacobian();
            let h = 1e-6;
            for c in 0..6 {
                let (mut p, mut m) = (theta, theta);
                p[c] += h;
                m[c] -= h;
                let (sp, sm) = (LogStrain(p).to_strain(), LogStrain(m).to_strain());
                for k in 0..6 {
                    let fd = (sp.0[k] - sm.0[k]) / (2.0 * h);
                    assert!(
                        (fd - j[(k, c)]).abs() < 1e-8,
                        "theta {theta:?} ({k}, {c}): {fd} vs {}",
                        j[(k, c)]
                    );
                }
            }
        }
    }

    #[test]
    fn clamp_bounds_the_stretches() {
        let mut l = LogStrain([2.0, -3.0, 0.1, 0.0, 0.0, 0.0]);
        assert!(l.clamp(-1.0, 1.0));
        let e = l.to_strain().eigenvalues();
        assert!((e[0] - (-1f64).exp()).abs() < 1e-12 && (e[2] - 1f64.exp()).abs() < 1e-12);
        assert!(!l.clamp(-1.0, 1.0));
    }
}
