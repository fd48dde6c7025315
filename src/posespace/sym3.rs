//! Fast kernels for symmetric 3×3 matrices in the six-number storage of
//! [`PlasticStrain`] (`[xx, yy, zz, xy, xz, yz]`): closed-form eigenvalues and
//! the matrix exponential, used on the fast path of the per-tet blend (a full
//! Jacobi eigendecomposition is several times slower and is kept for the tets
//! that need clamping).
//!
//! **Eigenvalues** (Smith 1961): with $q = \mathrm{tr}A/3$,
//! $p = \sqrt{\mathrm{tr}((A-qI)^2)/6}$, $B = (A - qI)/p$ and
//! $\varphi = \arccos(\det B / 2)/3$, the eigenvalues are
//! $q + 2p\cos(\varphi + 2\pi j/3)$, $j = 0, 1, 2$. Near a repeated eigenvalue
//! $\arccos$ amplifies rounding: the error is about $\sqrt{\epsilon}\,p \approx 10^{-8} p$
//! (not $\epsilon$), which [`EIGENVALUE_GUARD`] covers.
//!
//! **Exponential**: $e^{A} = e^{q} e^{A - qI}$ (the shift commutes), then
//! scaling and squaring with the [6/6] Padé approximant,
//! $e^{X} \approx (V - U)^{-1}(V + U)$, $U = X(c_1 I + c_3 X^2 + c_5 X^4)$,
//! $V = c_0 I + c_2 X^2 + c_4 X^4 + c_6 X^6$, for $\|X\|_F \le 1/2$ (truncation
//! error below $10^{-16}$) (Higham 2005).
//!
//! # References
//! - Smith, O. K. (1961). Eigenvalues of a symmetric 3 × 3 matrix. Comm. ACM 4(4):168.
//! - Higham, N. J. (2005). The scaling and squaring method for the matrix exponential revisited. SIAM J. Matrix Anal. Appl. 26(4).

use nalgebra::Matrix3;

use crate::fem::PlasticStrain;

/// Relative accuracy the closed-form eigenvalues are trusted to: an
/// eigenvalue within `EIGENVALUE_GUARD × (1 + max |λ|)` of a clamp bound is
/// decided by the full eigendecomposition instead.
pub(super) const EIGENVALUE_GUARD: f64 = 1e-6;

/// Eigenvalues of the symmetric matrix `s`, ascending (closed form).
pub(crate) fn eigenvalues(s: &[f64; 6]) -> [f64; 3] {
    let [a, b, c, d, e, f] = *s;
    let p1 = d * d + e * e + f * f;
    if p1 == 0.0 {
        let mut v = [a, b, c];
        v.sort_by(f64::total_cmp);
        return v;
    }
    let q = (a + b + c) / 3.0;
    let (a, b, c) = (a - q, b - q, c - q);
    let p = ((a * a + b * b + c * c + 2.0 * p1) / 6.0).sqrt();
    let (a, b, c, d, e, f) = (a / p, b / p, c / p, d / p, e / p, f / p);
    let det = a * (b * c - f * f) - d * (d * c - f * e) + e * (d * f - b * e);
    let phi = (0.5 * det).clamp(-1.0, 1.0).acos() / 3.0;
    let hi = q + 2.0 * p * phi.cos();
    let lo = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    [lo, 3.0 * q - hi - lo, hi]
}

/// Matrix exponential of the symmetric matrix `s` (always SPD for finite
/// input); `None` when it is not finite (overflow).
pub(super) fn exp(s: &[f64; 6]) -> Option<PlasticStrain> {
    const C: [f64; 7] = [
        1.0,
        0.5,
        5.0 / 44.0,
        1.0 / 66.0,
        1.0 / 792.0,
        1.0 / 15840.0,
        1.0 / 665280.0,
    ];
    let q = (s[0] + s[1] + s[2]) / 3.0;
    let mut x = PlasticStrain(*s).to_matrix() - Matrix3::identity() * q;
    let norm = x.norm();
    let squarings = if norm > 0.5 {
        ((norm / 0.5).log2().ceil() as i32).min(1000)
    } else {
        0
    };
    x *= 0.5f64.powi(squarings);
    let i = Matrix3::identity();
    let x2 = x * x;
    let x4 = x2 * x2;
    let x6 = x4 * x2;
    let u = x * (i * C[1] + x2 * C[3] + x4 * C[5]);
    let v = i * C[0] + x2 * C[2] + x4 * C[4] + x6 * C[6];
    let mut r = (v - u).try_inverse()? * (v + u);
    for _ in 0..squarings {
        r = r * r;
    }
    let out = PlasticStrain::from_matrix(&(r * q.exp()));
    out.0.iter().all(|v| v.is_finite()).then_some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fem::svd3::symmetric_eigen3;
    use nalgebra::{Rotation3, Vector3};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Random symmetric matrices R diag(e) R^T, with repeated eigenvalues in a third of them.
    fn samples(spread: f64) -> Vec<[f64; 6]> {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        (0..2000)
            .map(|i| {
                let r = Rotation3::from_euler_angles(
                    rng.random_range(-3.0..3.0),
                    rng.random_range(-1.5..1.5),
                    rng.random_range(-3.0..3.0),
                )
                .into_inner();
                let mut e = Vector3::from_fn(|_, _| rng.random_range(-spread..spread));
                if i % 3 == 0 {
                    e[2] = e[1];
                }
                PlasticStrain::from_matrix(&(r * Matrix3::from_diagonal(&e) * r.transpose())).0
            })
            .collect()
    }

    #[test]
    fn closed_form_eigenvalues_match_jacobi_within_the_guard() {
        for spread in [0.5, 3.0] {
            for s in samples(spread) {
                let (v, _) = symmetric_eigen3(&PlasticStrain(s).to_matrix());
                let mut v: Vec<f64> = v.iter().copied().collect();
                v.sort_by(f64::total_cmp);
                let fast = eigenvalues(&s);
                let scale = 1.0 + v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                for j in 0..3 {
                    assert!(
                        (fast[j] - v[j]).abs() < 0.01 * EIGENVALUE_GUARD * scale,
                        "{fast:?} vs {v:?}"
                    );
                }
            }
        }
        assert_eq!(eigenvalues(&[2.0, -1.0, 0.5, 0.0, 0.0, 0.0]), [-1.0, 0.5, 2.0]);
    }

    #[test]
    fn pade_exponential_matches_the_eigen_exponential() {
        for spread in [0.3, 4.0] {
            for s in samples(spread) {
                let want = PlasticStrain::exp(&PlasticStrain(s).to_matrix()).to_matrix();
                let got = exp(&s).unwrap().to_matrix();
                assert!((got - want).norm() <= 1e-13 * want.norm(), "{got} vs {want}");
            }
        }
        assert_eq!(exp(&[0.0; 6]).unwrap(), PlasticStrain::IDENTITY);
        assert!(exp(&[800.0, 0.0, 0.0, 0.0, 0.0, 0.0]).is_none());
    }
}
