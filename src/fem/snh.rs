//! Stable neo-Hookean energy (Smith, de Goes, Kim 2018), in the form
//! $$\psi(F) = \frac{\mu}{2}\left(\|F\|_F^2 - 3\right) + \frac{\lambda'}{2}\left(J - \alpha\right)^2 - \frac{\mu^2}{2\lambda'},
//! \qquad \lambda' = \lambda + \mu,\quad \alpha = 1 + \frac{\mu}{\lambda'},\quad J = \det F,$$
//! whose last term makes $\psi(I) = 0$; with $\lambda' = \lambda + \mu$ the
//! linearization at $F = I$ equals linear elasticity with Lamé $(\mu, \lambda)$.
//!
//! Stress: $P = \mu F + \lambda' (J - \alpha)\, \partial J/\partial F$, with
//! $\partial J / \partial F = [f_1 \times f_2,\; f_2 \times f_0,\; f_0 \times f_1]$ for the
//! columns $f_i$ of $F$.
//!
//! Stress derivative: $\partial^2\psi/\partial F^2 = \mu I_9 + \lambda'\, g g^T + \lambda'(J-\alpha) H_J$,
//! $g = \mathrm{vec}(\partial J/\partial F)$, $H_J$ the (constant-structure) Hessian of $J$.
//!
//! # Analytic eigensystem (Smith, de Goes, Kim 2019)
//! With the rotation-variant SVD $F = U \Sigma V^T$ ($U, V \in SO(3)$, $\sigma_3$ may be
//! negative), the nine eigenpairs of the stress derivative are
//! - twist $Q = U T_{ij} V^T$, $T_{ij} = (e_i e_j^T - e_j e_i^T)/\sqrt2$: $\lambda = \mu + \lambda'(J-\alpha)\sigma_k$,
//! - flip $Q = U L_{ij} V^T$, $L_{ij} = (e_i e_j^T + e_j e_i^T)/\sqrt2$: $\lambda = \mu - \lambda'(J-\alpha)\sigma_k$,
//! - scaling $Q = U \mathrm{diag}(z) V^T$ for the eigenvectors $z$ of the 3×3
//!   $A_{ii} = \mu + \lambda' (J/\sigma_i)^2$, $A_{ij} = \sigma_k \lambda'(2J - \alpha)$,
//!
//! where $k$ is the index other than $i, j$. The projected derivative adds
//! $-\lambda\, \mathrm{vec}(Q)\mathrm{vec}(Q)^T$ for every negative eigenvalue, which is exact
//! and valid for inverted elements.
//!
//! # References
//! - Smith, B., de Goes, F., Kim, T. (2018). Stable neo-Hookean flesh simulation. ACM TOG 37(2):12.
//! - Smith, B., de Goes, F., Kim, T. (2019). Analytic eigensystems for isotropic distortion energies. ACM TOG 38(1):3.

use nalgebra::{Matrix3, SVector, Vector3};

use super::material::{LameParams, Mat9};

type Vec9 = SVector<f64, 9>;

#[inline]
fn lambda_alpha(lame: &LameParams) -> (f64, f64) {
    let lp = lame.lambda + lame.mu;
    (lp, 1.0 + lame.mu / lp)
}

/// $\partial \det F / \partial F$ (the cofactor matrix).
#[inline]
pub fn cofactor(f: &Matrix3<f64>) -> Matrix3<f64> {
    let (f0, f1, f2) = (f.column(0), f.column(1), f.column(2));
    Matrix3::from_columns(&[f1.cross(&f2), f2.cross(&f0), f0.cross(&f1)])
}

/// Energy density, J/m³.
#[inline]
pub fn energy(f: &Matrix3<f64>, lame: &LameParams) -> f64 {
    let (lp, alpha) = lambda_alpha(lame);
    let j = f.determinant();
    0.5 * lame.mu * (f.norm_squared() - 3.0) + 0.5 * lp * (j - alpha).powi(2) - 0.5 * lame.mu * lame.mu / lp
}

/// First Piola–Kirchhoff stress, Pa.
#[inline]
pub fn pk1(f: &Matrix3<f64>, lame: &LameParams) -> Matrix3<f64> {
    let (lp, alpha) = lambda_alpha(lame);
    f * lame.mu + cofactor(f) * (lp * (f.determinant() - alpha))
}

#[inline]
fn hat(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Exact (unprojected) stress derivative.
pub fn stress_derivative(f: &Matrix3<f64>, lame: &LameParams) -> Mat9 {
    let (lp, alpha) = lambda_alpha(lame);
    let j = f.determinant();
    let g = Vec9::from_column_slice(cofactor(f).as_slice());
    let mut h = Mat9::identity() * lame.mu + g * g.transpose() * lp;
    add_det_hessian(&mut h, f, lp * (j - alpha));
    h
}

/// Adds `s * H_J` to `h`, with $H_J = \partial^2 J / \partial F^2$.
#[inline]
fn add_det_hessian(h: &mut Mat9, f: &Matrix3<f64>, s: f64) {
    let c: [Vector3<f64>; 3] = [f.column(0).into(), f.column(1).into(), f.column(2).into()];
    // block (a, b) = d(dJ/df_a)/df_b
    let blocks = [(0, 1, -hat(&c[2])), (0, 2, hat(&c[1])), (1, 2, -hat(&c[0]))];
    for (a, b, m) in blocks {
        let m = m * s;
        for r in 0..3 {
            for q in 0..3 {
                h[(3 * a + r, 3 * b + q)] += m[(r, q)];
                h[(3 * b + q, 3 * a + r)] += m[(r, q)];
            }
        }
    }
}

pub use super::svd3::rotation_variant_svd;
use super::svd3::{eigenvalues3, eigenvectors3, svd_from_gram_eigen};

/// Energy, stress and stress derivative; `project` makes the derivative PSD
/// through the analytic eigensystem.
pub fn energy_pk1_hessian(f: &Matrix3<f64>, lame: &LameParams, project: bool) -> (f64, Matrix3<f64>, Mat9) {
    let (lp, alpha) = lambda_alpha(lame);
    let mu = lame.mu;
    let j = f.determinant();
    let cof = cofactor(f);
    let e = 0.5 * mu * (f.norm_squared() - 3.0) + 0.5 * lp * (j - alpha).powi(2) - 0.5 * mu * mu / lp;
    let p = f * mu + cof * (lp * (j - alpha));
    let g = Vec9::from_column_slice(cof.as_slice());
    let mut h = Mat9::identity() * mu + g * g.transpose() * lp;
    add_det_hessian(&mut h, f, lp * (j - alpha));
    if project {
        // the eigenvalues of F^T F serve the test, and the SVD after it
        let c = f.transpose() * f;
        let gram = eigenvalues3(&c);
        if may_be_indefinite(&gram, j, lame) {
            let (u, s, v) = svd_from_gram_eigen(f, eigenvectors3(&c, gram));
            for_each_eigenpair(&u, &s, &v, lame, |val| val < 0.0, |val, q| h.ger(-val, &q, &q, 1.0));
        }
    }
    (e, p, h)
}

/// The nine eigenpairs `(eigenvalue, vec(Q))` of the SNH stress derivative at `f`.
pub fn eigensystem(f: &Matrix3<f64>, lame: &LameParams) -> Vec<(f64, Vec9)> {
    let (u, s, v) = rotation_variant_svd(f);
    let mut out = Vec::with_capacity(9);
    for_each_eigenpair(&u, &s, &v, lame, |_| true, |val, q| out.push((val, q)));
    out
}

/// Calls `sink(eigenvalue, vec(Q))` for the analytic eigenpairs whose
/// eigenvalue passes `wanted` (the eigenvector is only built for those).
fn for_each_eigenpair(
    u: &Matrix3<f64>,
    s: &Vector3<f64>,
    v: &Matrix3<f64>,
    lame: &LameParams,
    wanted: impl Fn(f64) -> bool,
    mut sink: impl FnMut(f64, Vec9),
) {
    let (lp, alpha) = lambda_alpha(lame);
    let mu = lame.mu;
    let j = s[0] * s[1] * s[2];
    let c = lp * (j - alpha);
    let r = std::f64::consts::FRAC_1_SQRT_2;
    // pairs (i, j) with third index k
    for (i, jj, k) in [(0usize, 1usize, 2usize), (0, 2, 1), (1, 2, 0)] {
        let twist = mu + c * s[k];
        let flip = mu - c * s[k];
        if !(wanted(twist) || wanted(flip)) {
            continue;
        }
        // U (e_i e_j^T ± e_j e_i^T) V^T = u_i v_j^T ± u_j v_i^T
        let a = u.column(i) * v.column(jj).transpose();
        let b = u.column(jj) * v.column(i).transpose();
        if wanted(twist) {
            sink(twist, Vec9::from_column_slice((a - b).scale(r).as_slice()));
        }
        if wanted(flip) {
            sink(flip, Vec9::from_column_slice((a + b).scale(r).as_slice()));
        }
    }
    // scaling block
    let mut a = Matrix3::zeros();
    let prod_others = [s[1] * s[2], s[0] * s[2], s[0] * s[1]];
    for i in 0..3 {
        a[(i, i)] = mu + lp * prod_others[i] * prod_others[i];
    }
    let off = lp * (2.0 * j - alpha);
    a[(0, 1)] = s[2] * off;
    a[(1, 0)] = s[2] * off;
    a[(0, 2)] = s[1] * off;
    a[(2, 0)] = s[1] * off;
    a[(1, 2)] = s[0] * off;
    a[(2, 1)] = s[0] * off;
    // skip the eigendecomposition when A is positive definite and only
    // negative modes are wanted (Sylvester's criterion)
    let pd = a[(0, 0)] > 0.0 && a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(0, 1)] > 0.0 && a.determinant() > 0.0;
    if pd && !wanted(f64::MAX) {
        return;
    }
    let (vals, vecs) = super::svd3::symmetric_eigen3(&a);
    for m in 0..3 {
        if !wanted(vals[m]) {
            continue;
        }
        let z = vecs.column(m);
        let q = u * Matrix3::from_diagonal(&Vector3::new(z[0], z[1], z[2])) * v.transpose();
        sink(vals[m], Vec9::from_column_slice(q.as_slice()));
    }
}

/// Cheap test that skips the SVD for elements whose derivative is PSD: the
/// nine eigenvalues depend only on the signed singular values, the square
/// roots of the eigenvalues `e` of $F^T F$ in decreasing order (the
/// smallest signed as $J$). Conservative: any eigenvalue within a small
/// margin of zero sends the element down the exact path.
fn may_be_indefinite(e: &[f64; 3], j: f64, lame: &LameParams) -> bool {
    let s = Vector3::new(
        e[0].max(0.0).sqrt(),
        e[1].max(0.0).sqrt(),
        e[2].max(0.0).sqrt() * j.signum(),
    );
    let (lp, alpha) = lambda_alpha(lame);
    let mu = lame.mu;
    let margin = 1e-6 * mu;
    let cj = lp * (j - alpha);
    if (0..3).any(|k| mu + cj * s[k] < margin || mu - cj * s[k] < margin) {
        return true;
    }
    let prod_others = [s[1] * s[2], s[0] * s[2], s[0] * s[1]];
    let off = lp * (2.0 * j - alpha);
    let a = Matrix3::new(
        mu + lp * prod_others[0].powi(2),
        s[2] * off,
        s[1] * off,
        s[2] * off,
        mu + lp * prod_others[1].powi(2),
        s[0] * off,
        s[1] * off,
        s[0] * off,
        mu + lp * prod_others[2].powi(2),
    );
    // Sylvester's criterion with a relative margin
    let scale = a.amax();
    !(a[(0, 0)] > margin
        && a[(0, 0)] * a[(1, 1)] - a[(0, 1)].powi(2) > margin * scale
        && a.determinant() > margin * scale * scale)
}
