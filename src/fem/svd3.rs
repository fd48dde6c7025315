//! Fast rotation-variant SVD of 3×3 matrices: $F = U \Sigma V^T$ with
//! $U, V \in SO(3)$ and $\sigma_1 \ge \sigma_2 \ge |\sigma_3|$, $\sigma_3 < 0$ exactly
//! when $\det F < 0$ (Irving et al. 2004).
//!
//! Method (after McAdams et al. 2011): cyclic Jacobi rotations diagonalize
//! $F^T F = V \Sigma^2 V^T$; then a Gram–Schmidt QR of $B = F V = U \Sigma$ gives $U$ and
//! the signed singular values, which keeps $U$ a rotation and well defined when
//! $F$ is singular or singular values repeat. About ten times faster than a
//! general iterative SVD for the 3×3 case that every tet needs.
//!
//! # References
//! - McAdams, A., Selle, A., Tamstorf, R., Teran, J., Sifakis, E. (2011). Computing the singular value decomposition of 3×3 matrices with minimal branching and elementary floating point operations. Tech. report, UW-Madison.
//! - Irving, G., Teran, J., Fedkiw, R. (2004). Invertible finite elements for robust simulation of large deformation. SCA.

use nalgebra::{Matrix3, Vector3};

/// Maximum Jacobi sweeps (convergence is quadratic; 4–5 suffice in practice).
const MAX_SWEEPS: usize = 12;

/// Eigen-decomposition of a symmetric 3×3 matrix by cyclic Jacobi rotations:
/// returns (eigenvalues, eigenvectors as columns), unsorted.
pub fn symmetric_eigen3(m: &Matrix3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    let mut s = *m;
    let mut v = Matrix3::identity();
    let scale = s.norm_squared().max(f64::MIN_POSITIVE);
    for _ in 0..MAX_SWEEPS {
        let off = s[(0, 1)].powi(2) + s[(0, 2)].powi(2) + s[(1, 2)].powi(2);
        if off <= 1e-28 * scale {
            break;
        }
        for (p, q) in [(0usize, 1usize), (0, 2), (1, 2)] {
            let spq = s[(p, q)];
            if spq * spq <= 1e-34 * scale {
                continue;
            }
            let theta = (s[(q, q)] - s[(p, p)]) / (2.0 * spq);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let c = 1.0 / (t * t + 1.0).sqrt();
            let sn = t * c;
            // S <- J^T S J with J the rotation in the (p, q) plane
            for k in 0..3 {
                let (skp, skq) = (s[(k, p)], s[(k, q)]);
                s[(k, p)] = c * skp - sn * skq;
                s[(k, q)] = sn * skp + c * skq;
            }
            for k in 0..3 {
                let (spk, sqk) = (s[(p, k)], s[(q, k)]);
                s[(p, k)] = c * spk - sn * sqk;
                s[(q, k)] = sn * spk + c * sqk;
            }
            for k in 0..3 {
                let (vkp, vkq) = (v[(k, p)], v[(k, q)]);
                v[(k, p)] = c * vkp - sn * vkq;
                v[(k, q)] = sn * vkp + c * vkq;
            }
        }
    }
    (Vector3::new(s[(0, 0)], s[(1, 1)], s[(2, 2)]), v)
}

/// Eigen-decomposition of a symmetric 3×3 matrix in closed form (the
/// [`rotation_variant_svd`] of every tet of every assembly uses it): returns
/// (eigenvalues, eigenvectors as columns), unsorted.
///
/// The eigenvalues $\lambda_1 \ge \lambda_2 \ge \lambda_3$ come from the
/// trigonometric solution of the characteristic cubic (Smith 1961). Of them
/// the one farthest from the other two is computed accurately by it even
/// when the other two nearly coincide, and its eigenvector, the cross
/// product of two rows of $M - \lambda I$ (the largest of the three), is
/// well conditioned: its gap is at least half the spread. The other two
/// eigenvectors span the orthogonal complement; one exact Jacobi rotation
/// of the 2×2 matrix $M$ makes there gives them and their eigenvalues. So
/// the basis is orthonormal by construction and diagonalizes $M$ to
/// round-off relative to $\lVert M \rVert$, like converged Jacobi sweeps,
/// at a third of their cost (`cargo bench --bench kernel`). Falls back to
/// [`symmetric_eigen3`] if the cross products vanish (not seen on any
/// input; kept for safety).
///
/// # References
/// - Smith, O. K. (1961). Eigenvalues of a symmetric 3 × 3 matrix. Commun. ACM 4(4).
/// - Kopp, J. (2008). Efficient numerical diagonalization of hermitian 3 × 3 matrices. Int. J. Mod. Phys. C 19(3).
pub fn symmetric_eigen3_direct(m: &Matrix3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    eigenvectors3(m, eigenvalues3(m))
}

/// The eigenvalues of a symmetric 3×3 matrix in closed form (the first step
/// of [`symmetric_eigen3_direct`]), in decreasing order.
#[inline]
pub fn eigenvalues3(m: &Matrix3<f64>) -> [f64; 3] {
    let q = m.trace() / 3.0;
    let p1 = m[(0, 1)].powi(2) + m[(0, 2)].powi(2) + m[(1, 2)].powi(2);
    let p2 = (m[(0, 0)] - q).powi(2) + (m[(1, 1)] - q).powi(2) + (m[(2, 2)] - q).powi(2) + 2.0 * p1;
    if p2 <= 1e-30 * q * q || p2 < f64::MIN_POSITIVE {
        return [q; 3];
    }
    let p = (p2 / 6.0).sqrt();
    let b = (m - Matrix3::identity() * q) / p;
    let phi = (0.5 * b.determinant()).clamp(-1.0, 1.0).acos() / 3.0;
    // cos(phi + 2 pi / 3) = -(cos phi + sqrt(3) sin phi) / 2, phi in [0, pi / 3]
    let (cos, sin) = (phi.cos(), phi.sin());
    let l1 = q + 2.0 * p * cos;
    let l3 = q - p * (cos + 3f64.sqrt() * sin);
    [l1, 3.0 * q - l1 - l3, l3]
}

/// The eigenvectors of the symmetric `m` given its eigenvalues `l` from
/// [`eigenvalues3`] (the second step of [`symmetric_eigen3_direct`]):
/// (eigenvalues, eigenvectors as columns), unsorted.
pub fn eigenvectors3(m: &Matrix3<f64>, l: [f64; 3]) -> (Vector3<f64>, Matrix3<f64>) {
    let [l1, l2, l3] = l;
    if l1 == l3 {
        return (Vector3::from(l), Matrix3::identity());
    }
    let lambda = if l1 - l2 >= l2 - l3 { l1 } else { l3 };
    let a = m - Matrix3::identity() * lambda;
    let (r0, r1, r2) = (
        a.row(0).transpose().into_owned(),
        a.row(1).transpose().into_owned(),
        a.row(2).transpose().into_owned(),
    );
    let mut c = r0.cross(&r1);
    let mut n2 = c.norm_squared();
    for cand in [r0.cross(&r2), r1.cross(&r2)] {
        let m2 = cand.norm_squared();
        if m2 > n2 {
            (c, n2) = (cand, m2);
        }
    }
    // (NaN fails both tests too)
    if n2.is_nan() || n2 <= 1e-60 * a.norm_squared().powi(2) || !n2.is_finite() {
        return symmetric_eigen3(m);
    }
    let v = c / n2.sqrt();
    // an orthonormal basis of the complement, and M there
    let e = any_orthogonal(&v);
    let f = v.cross(&e);
    let (me, mf) = (m * e, m * f);
    let (app, apq, aqq) = (e.dot(&me), e.dot(&mf), f.dot(&mf));
    let (t, cs, sn) = if apq == 0.0 {
        (0.0, 1.0, 0.0)
    } else {
        let theta = (aqq - app) / (2.0 * apq);
        let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
        let cs = 1.0 / (t * t + 1.0).sqrt();
        (t, cs, t * cs)
    };
    let ep = e * cs - f * sn;
    let eq = e * sn + f * cs;
    (
        Vector3::new(v.dot(&(m * v)), app - t * apq, aqq + t * apq),
        Matrix3::from_columns(&[v, ep, eq]),
    )
}

/// Rotation-variant SVD: `(U, sigma, V)` with `F = U diag(sigma) V^T`,
/// `U`, `V` proper rotations, `sigma` sorted by decreasing magnitude and only
/// the last one possibly negative.
pub fn rotation_variant_svd(f: &Matrix3<f64>) -> (Matrix3<f64>, Vector3<f64>, Matrix3<f64>) {
    svd_from_gram_eigen(f, symmetric_eigen3_direct(&(f.transpose() * f)))
}

/// [`rotation_variant_svd`] of `f` given the eigen-decomposition of
/// $F^T F$ (eigenvalues, eigenvectors as columns; e.g. from
/// [`symmetric_eigen3_direct`], which a caller may need first).
pub fn svd_from_gram_eigen(
    f: &Matrix3<f64>,
    (eig, v0): (Vector3<f64>, Matrix3<f64>),
) -> (Matrix3<f64>, Vector3<f64>, Matrix3<f64>) {
    // sort descending
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig[b].total_cmp(&eig[a]));
    let mut v = Matrix3::from_columns(&[v0.column(order[0]), v0.column(order[1]), v0.column(order[2])]);
    if v.determinant() < 0.0 {
        v.column_mut(2).neg_mut();
    }
    let b = f * v;
    let (b0, b1, b2) = (
        b.column(0).into_owned(),
        b.column(1).into_owned(),
        b.column(2).into_owned(),
    );
    let n0 = b0.norm();
    let u0 = if n0 > 1e-300 { b0 / n0 } else { Vector3::x() };
    let r1 = b1 - u0 * u0.dot(&b1);
    let n1 = r1.norm();
    let u1 = if n1 > 1e-14 * n0.max(1e-300) {
        r1 / n1
    } else {
        any_orthogonal(&u0)
    };
    let u2 = u0.cross(&u1);
    let u = Matrix3::from_columns(&[u0, u1, u2]);
    let sigma = Vector3::new(n0, u1.dot(&b1), u2.dot(&b2));
    (u, sigma, v)
}

/// A unit vector orthogonal to the unit vector `a`.
fn any_orthogonal(a: &Vector3<f64>) -> Vector3<f64> {
    let e = if a.x.abs() < 0.6 { Vector3::x() } else { Vector3::y() };
    (e - a * a.dot(&e)).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(f: &Matrix3<f64>) {
        let (u, s, v) = rotation_variant_svd(f);
        let scale = f.norm().max(1.0);
        assert!(
            (u * Matrix3::from_diagonal(&s) * v.transpose() - f).norm() < 1e-12 * scale,
            "F = {f}, s = {s}"
        );
        assert!((u.transpose() * u - Matrix3::identity()).norm() < 1e-12);
        assert!((v.transpose() * v - Matrix3::identity()).norm() < 1e-12);
        assert!((u.determinant() - 1.0).abs() < 1e-12 && (v.determinant() - 1.0).abs() < 1e-12);
        assert!(s[0] >= s[1] - 1e-12 && s[1] >= s[2].abs() - 1e-12);
        assert_eq!(s[2] < 0.0, f.determinant() < 0.0 && f.determinant().abs() > 1e-14);
    }

    /// Deterministic pseudo-random numbers in [-0.5, 0.5) (an LCG from `seed`).
    fn uniform(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        }
    }

    /// The closed-form eigen-decomposition diagonalizes to round-off, with
    /// an orthonormal basis, on random, nearly repeated and repeated spectra.
    #[test]
    fn the_direct_eigen_decomposition_diagonalizes() {
        let mut rnd = uniform(11);
        let mut cases: Vec<Matrix3<f64>> = Vec::new();
        for i in 0..3000 {
            let r = nalgebra::Rotation3::from_euler_angles(7.0 * rnd(), 7.0 * rnd(), 7.0 * rnd()).into_inner();
            let spread = [1.0, 1e-3, 1e-6, 1e-9, 1e-12, 0.0][i % 6];
            let d = match i % 3 {
                // two nearly equal, or all three
                0 => Vector3::new(1.0, 1.0 + spread * rnd(), 2.0 + rnd()),
                1 => Vector3::new(1.0, 1.0 + spread * rnd(), 1.0 + spread * rnd()),
                _ => Vector3::new(rnd(), rnd(), rnd()) * 10.0,
            };
            cases.push(r * Matrix3::from_diagonal(&d) * r.transpose());
        }
        cases.push(Matrix3::zeros());
        cases.push(Matrix3::identity() * 3.0);
        cases.push(Matrix3::new(1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0));
        for m in &cases {
            let (vals, v) = symmetric_eigen3_direct(m);
            let scale = m.norm().max(1e-300);
            assert!((v.transpose() * v - Matrix3::identity()).norm() < 1e-13, "M = {m}");
            let d = v.transpose() * m * v;
            let off = d - Matrix3::from_diagonal(&d.diagonal());
            assert!(off.norm() < 1e-13 * scale, "M = {m}: off-diagonal {off}");
            assert!(
                (d.diagonal() - vals).norm() < 1e-13 * scale,
                "M = {m}: {vals} vs {}",
                d.diagonal()
            );
        }
    }

    #[test]
    fn reconstructs_random_inverted_and_degenerate_matrices() {
        let mut rnd = uniform(7);
        for i in 0..2000 {
            let mut f = Matrix3::identity() + Matrix3::from_fn(|_, _| 2.0 * rnd());
            if i % 2 == 0 {
                f.column_mut(0).neg_mut();
            }
            check(&f);
        }
        check(&Matrix3::identity());
        check(&Matrix3::zeros());
        check(&Matrix3::from_diagonal(&Vector3::new(2.0, 2.0, -2.0)));
        check(&Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)); // rank 2
        check(&Matrix3::new(1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0)); // rank 1
        let r = nalgebra::Rotation3::from_euler_angles(0.3, -1.2, 2.0).into_inner();
        check(&r);
        check(&(r * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0 + 1e-9, 1.0 - 1e-9))));
    }
}
