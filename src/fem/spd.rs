//! Plastic strains: symmetric positive definite (SPD) 3×3 matrices stored as six
//! numbers, and the SPD helpers the rest of the crate needs.
//!
//! A plastic strain $F_p$ redefines the rest shape of a tet: the elastic part of
//! the deformation is $F_e = F F_p^{-1}$ and the tet energy is
//! $V \det(F_p)\, \psi(F_e)$ (Wang, Matcuk, Barbič 2021).
//!
//! Storage order of the six parameters $p$:
//! $F_p = \begin{pmatrix} p_0 & p_3 & p_4 \\ p_3 & p_1 & p_5 \\ p_4 & p_5 & p_2 \end{pmatrix}$,
//! i.e. `[xx, yy, zz, xy, xz, yz]`. The derivative basis used by
//! [`PlasticStrain::basis`] is $E_k = \partial F_p / \partial p_k$.
//!
//! Muscle contraction along a fiber $f$ (unit) with local frame $R = [f, \cdot, \cdot]$:
//! $F_p = R\,\mathrm{diag}(a, 1, 1)\,R^T = I + (a - 1) f f^T$
//! (Saito, Zhou, Kavan 2015).
//!
//! The matrix logarithm and exponential of SPD matrices are taken through the
//! symmetric eigendecomposition $S = Q \Lambda Q^T$:
//! $\log S = Q \log\Lambda\, Q^T$, $\exp X = Q \exp\Lambda\, Q^T$ (Arsigny et al. 2006,
//! log-Euclidean metrics).
//!
//! # References
//! - Wang, B., Matcuk, G., Barbič, J. (2021). Modeling of personalized anatomy using plastic strains. ACM TOG 40(2).
//! - Saito, S., Zhou, Z., Kavan, L. (2015). Computational bodybuilding. ACM TOG 34(4).
//! - Arsigny, V., Fillard, P., Pennec, X., Ayache, N. (2006). Log-Euclidean metrics for fast and simple calculus on diffusion tensors. MRM 56(2).

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

/// Why a six-vector is not a valid plastic strain.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum SpdError {
    /// A component is NaN or infinite.
    #[error("plastic strain has a non-finite component")]
    NonFinite,
    /// The matrix is not positive definite.
    #[error("plastic strain is not positive definite (smallest eigenvalue {min_eigenvalue:e})")]
    NotPositiveDefinite {
        /// Its smallest eigenvalue.
        min_eigenvalue: f64,
    },
}

/// A symmetric 3×3 matrix stored as `[xx, yy, zz, xy, xz, yz]`; as a plastic
/// strain it must be positive definite (see [`PlasticStrain::validate`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlasticStrain(pub [f64; 6]);

impl Default for PlasticStrain {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl PlasticStrain {
    /// No plastic deformation.
    pub const IDENTITY: Self = Self([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]);

    /// The symmetric part of `m`.
    pub fn from_matrix(m: &Matrix3<f64>) -> Self {
        Self([
            m[(0, 0)],
            m[(1, 1)],
            m[(2, 2)],
            0.5 * (m[(0, 1)] + m[(1, 0)]),
            0.5 * (m[(0, 2)] + m[(2, 0)]),
            0.5 * (m[(1, 2)] + m[(2, 1)]),
        ])
    }

    /// As a full symmetric matrix.
    #[inline]
    pub fn to_matrix(&self) -> Matrix3<f64> {
        let p = &self.0;
        Matrix3::new(p[0], p[3], p[4], p[3], p[1], p[5], p[4], p[5], p[2])
    }

    /// $\partial F_p / \partial p_k$ for the storage order above.
    pub fn basis(k: usize) -> Matrix3<f64> {
        let mut p = [0.0; 6];
        p[k] = 1.0;
        PlasticStrain(p).to_matrix()
    }

    /// Contraction strain $R\,\mathrm{diag}(a,1,1)\,R^T = I + (a-1) f f^T$ along
    /// the fiber `fiber` (normalized here; a zero fiber gives the identity).
    pub fn contraction(fiber: &Vector3<f64>, a: f64) -> Self {
        Self::fiber_strain(fiber, a, 1.0)
    }

    /// $R\,\mathrm{diag}(a,b,b)\,R^T = b I + (a-b) f f^T$: stretch `a` along the
    /// fiber and `b` across it (a bulge when `b > 1`).
    pub fn fiber_strain(fiber: &Vector3<f64>, a: f64, b: f64) -> Self {
        let n = fiber.norm();
        if n == 0.0 || !n.is_finite() {
            return Self::from_matrix(&(Matrix3::identity() * b));
        }
        let f = fiber / n;
        Self::from_matrix(&(Matrix3::identity() * b + (f * f.transpose()) * (a - b)))
    }

    /// Eigenvalues, ascending.
    pub fn eigenvalues(&self) -> Vector3<f64> {
        let mut e = SymmetricEigen::new(self.to_matrix()).eigenvalues;
        e.as_mut_slice().sort_by(f64::total_cmp);
        e
    }

    /// Checks that the strain is finite and positive definite: Sylvester's
    /// criterion (the three leading principal minors positive), and only
    /// where that fails the eigenvalues, to report the smallest (the runtime
    /// validates every tet's strain every frame).
    pub fn validate(&self) -> Result<(), SpdError> {
        if !self.0.iter().all(|v| v.is_finite()) {
            return Err(SpdError::NonFinite);
        }
        let [a, b, c, ab, ac, bc] = self.0;
        let minor2 = a * b - ab * ab;
        let det = a * (b * c - bc * bc) - ab * (ab * c - bc * ac) + ac * (ab * bc - b * ac);
        if a > 0.0 && minor2 > 0.0 && det > 0.0 {
            return Ok(());
        }
        let min_eigenvalue = self.eigenvalues()[0];
        if min_eigenvalue <= 0.0 {
            return Err(SpdError::NotPositiveDefinite { min_eigenvalue });
        }
        Ok(())
    }

    /// The plastic stretches an asset may hold: every eigenvalue within
    /// `[1/MAX_STRETCH, MAX_STRETCH]`. The fitter's own bound is narrower
    /// (`fit::strain::StrainFitSettings::stretch_range`, 1/3 to 3 by
    /// default); a stretch beyond 4 is no tissue and makes the solve fail.
    pub const MAX_STRETCH: f64 = 4.0;

    /// The eigenvalues (ascending) when one lies outside
    /// `[1/MAX_STRETCH, MAX_STRETCH]`, `None` when all are inside. A valid
    /// (SPD) strain is assumed. Cheap for strains near the identity: the
    /// exact eigenvalues are computed only when the bounds
    /// $\lambda_{max} \le \mathrm{tr}$ and $\lambda_{min} \ge 4\det/\mathrm{tr}^2$ do not settle it.
    pub fn beyond_stretch_bound(&self) -> Option<[f64; 3]> {
        let [a, b, c, ab, ac, bc] = self.0;
        let tr = a + b + c;
        let det = a * (b * c - bc * bc) - ab * (ab * c - bc * ac) + ac * (ab * bc - b * ac);
        let (lo, hi) = (1.0 / Self::MAX_STRETCH, Self::MAX_STRETCH);
        if tr <= hi && 4.0 * det / (tr * tr) >= lo {
            return None;
        }
        let e = self.eigenvalues();
        (e[0] < lo || e[2] > hi).then_some([e[0], e[1], e[2]])
    }

    /// True when finite and positive definite.
    pub fn is_spd(&self) -> bool {
        self.validate().is_ok()
    }

    /// Clamps the eigenvalues into `[lo, hi]` (with `0 < lo <= hi`); returns the
    /// clamped strain and whether anything changed.
    pub fn clamp_eigenvalues(&self, lo: f64, hi: f64) -> (Self, bool) {
        let eig = SymmetricEigen::new(self.to_matrix());
        let mut clamped = false;
        let vals = eig.eigenvalues.map(|v| {
            let c = if v.is_nan() { 1.0 } else { v.clamp(lo, hi) };
            clamped |= c != v;
            c
        });
        if !clamped {
            return (*self, false);
        }
        (Self::from_eigen(&eig.eigenvectors, &vals), true)
    }

    /// Matrix logarithm (a symmetric matrix, not SPD in general). Requires SPD
    /// input; non-positive eigenvalues are clamped to `f64::MIN_POSITIVE` first.
    pub fn log(&self) -> Matrix3<f64> {
        let eig = SymmetricEigen::new(self.to_matrix());
        let vals = eig.eigenvalues.map(|v| v.max(f64::MIN_POSITIVE).ln());
        Self::from_eigen(&eig.eigenvectors, &vals).to_matrix()
    }

    /// Matrix exponential of a symmetric matrix (its symmetric part is used):
    /// always SPD.
    pub fn exp(sym: &Matrix3<f64>) -> Self {
        let s = Self::from_matrix(sym).to_matrix();
        let eig = SymmetricEigen::new(s);
        Self::from_eigen(&eig.eigenvectors, &eig.eigenvalues.map(f64::exp))
    }

    /// Inverse (assumes SPD).
    pub fn inverse(&self) -> Matrix3<f64> {
        let m = self.to_matrix();
        m.try_inverse().unwrap_or_else(Matrix3::identity)
    }

    /// Determinant.
    pub fn determinant(&self) -> f64 {
        self.to_matrix().determinant()
    }

    fn from_eigen(q: &Matrix3<f64>, vals: &Vector3<f64>) -> Self {
        Self::from_matrix(&(q * Matrix3::from_diagonal(vals) * q.transpose()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contraction_has_a_along_fiber_and_one_across() {
        let f = Vector3::new(1.0, 2.0, 2.0);
        let s = PlasticStrain::contraction(&f, 0.7).to_matrix();
        let u = f.normalize();
        assert!((s * u - u * 0.7).norm() < 1e-14);
        let w = u.cross(&Vector3::x()).normalize();
        assert!((s * w - w).norm() < 1e-14);
    }

    #[test]
    fn log_exp_round_trip() {
        let s = PlasticStrain([1.3, 0.8, 1.1, 0.1, -0.2, 0.05]);
        assert!(s.is_spd());
        let back = PlasticStrain::exp(&s.log());
        for k in 0..6 {
            assert!((back.0[k] - s.0[k]).abs() < 1e-12, "{back:?} vs {s:?}");
        }
    }

    #[test]
    fn clamp_limits_eigenvalues_and_reports() {
        let s = PlasticStrain([5.0, 0.01, 1.0, 0.0, 0.0, 0.0]);
        let (c, changed) = s.clamp_eigenvalues(0.1, 2.0);
        assert!(changed);
        let e = c.eigenvalues();
        assert!((e[0] - 0.1).abs() < 1e-12 && (e[2] - 2.0).abs() < 1e-12);
        let (same, changed) = PlasticStrain::IDENTITY.clamp_eigenvalues(0.1, 2.0);
        assert!(!changed && same == PlasticStrain::IDENTITY);
    }

    #[test]
    fn validate_rejects_indefinite_and_nan() {
        assert!(matches!(
            PlasticStrain([1.0, -1.0, 1.0, 0.0, 0.0, 0.0]).validate(),
            Err(SpdError::NotPositiveDefinite { .. })
        ));
        assert_eq!(
            PlasticStrain([f64::NAN, 1.0, 1.0, 0.0, 0.0, 0.0]).validate(),
            Err(SpdError::NonFinite)
        );
    }
}
