//! One linear tet with a plastic strain: energy, gradient and (projected)
//! Hessian with respect to its four vertices, and derivatives with respect to
//! the six plastic parameters.
//!
//! With $B = D_m^{-1} F_p^{-1}$ and $W = V \det F_p$ the tet energy is
//! $E = W\,\psi(D_s B)$, $D_s = [x_1 - x_0, x_2 - x_0, x_3 - x_0]$.
//! Writing $b_a$ for the rows of the 4×3 matrix $\beta = [-\mathbf 1^T B;\ B]$,
//! $F = \sum_a x_a b_a^T$ and
//! $$\frac{\partial E}{\partial x_a} = W\, P\, b_a, \qquad
//! \frac{\partial^2 E}{\partial x_{a,i}\,\partial x_{b,k}} = W \sum_{j,l} b_{a,j}\, \frac{\partial P_{ij}}{\partial F_{kl}}\, b_{b,l}.$$
//! The projected Hessian uses the PSD-projected stress derivative, so it is PSD
//! whenever $W > 0$.
//!
//! Plastic parameter derivatives (offline fitting): for $F_p \to F_p + dF_p$,
//! $dQ = -Q\, dF_p\, Q$ with $Q = F_p^{-1}$, $dB = D_m^{-1} dQ$, $dW = W\,\mathrm{tr}(Q\, dF_p)$,
//! $dF = D_s\, dB$, and
//! $d(\partial E/\partial x_a) = dW\, P b_a + W\,(dP\, b_a + P\, db_a)$ with $dP = \frac{\partial P}{\partial F} : dF$.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use super::material::Material;
use super::mesh::{Tet4, shape_matrix};
use super::spd::PlasticStrain;

/// 12-vector: the gradient of a tet's energy, `[x0, y0, z0, x1, ...]`.
pub type Vec12 = SVector<f64, 12>;
/// 12×12 Hessian of a tet's energy.
pub type Mat12 = SMatrix<f64, 12, 12>;

/// Per-tet quantities that depend on the rest shape and the plastic strain
/// only (recomputed when the strain changes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TetElement {
    /// $B = D_m^{-1} F_p^{-1}$, 1/m.
    pub b: Matrix3<f64>,
    /// $W = V \det F_p$, m³.
    pub weight: f64,
}

impl TetElement {
    /// From the rest data of a tet and its plastic strain (assumed SPD).
    #[inline]
    pub fn new(dm_inv: &Matrix3<f64>, volume: f64, strain: &PlasticStrain) -> Self {
        let fp = strain.to_matrix();
        let q = fp.try_inverse().unwrap_or_else(Matrix3::identity);
        Self {
            b: dm_inv * q,
            weight: volume * fp.determinant(),
        }
    }

    /// Elastic deformation gradient $F_e = D_s B$.
    #[inline]
    pub fn deformation_gradient(&self, x: &[Vector3<f64>], tet: &Tet4) -> Matrix3<f64> {
        shape_matrix(x, tet) * self.b
    }

    /// Energy, J.
    #[inline]
    pub fn energy(&self, material: &Material, x: &[Vector3<f64>], tet: &Tet4) -> f64 {
        self.weight * material.energy_density(&self.deformation_gradient(x, tet))
    }

    /// Energy and gradient.
    #[inline]
    pub fn energy_gradient(&self, material: &Material, x: &[Vector3<f64>], tet: &Tet4) -> (f64, Vec12) {
        let f = self.deformation_gradient(x, tet);
        let e = material.energy_density(&f);
        let p = material.pk1(&f);
        (self.weight * e, self.gradient_from_stress(&p))
    }

    /// Energy, gradient and Hessian (projected to PSD when `project`).
    #[inline]
    pub fn energy_gradient_hessian(
        &self,
        material: &Material,
        x: &[Vector3<f64>],
        tet: &Tet4,
        project: bool,
    ) -> (f64, Vec12, Mat12) {
        let f = self.deformation_gradient(x, tet);
        let (e, p, dpdf) = material.energy_pk1_hessian(&f, project);
        let g = self.gradient_from_stress(&p);
        let h = self.hessian_from_stress_derivative(&dpdf);
        (self.weight * e, g, h)
    }

    /// The 4×3 matrix $\beta$ whose rows are $b_a$.
    #[inline]
    pub fn beta(&self) -> SMatrix<f64, 4, 3> {
        beta(&self.b)
    }

    /// $\partial E / \partial x$ from the stress $P$.
    #[inline]
    pub fn gradient_from_stress(&self, p: &Matrix3<f64>) -> Vec12 {
        // columns 1..3 of the gradient are W P B^T; vertex 0 is minus their sum
        let pbt = p * self.b.transpose() * self.weight;
        let mut g = Vec12::zeros();
        for c in 0..3 {
            for i in 0..3 {
                g[3 * (c + 1) + i] = pbt[(i, c)];
                g[i] -= pbt[(i, c)];
            }
        }
        g
    }

    /// $\partial^2 E / \partial x^2$ from the stress derivative $\partial P/\partial F$.
    ///
    /// The blocks of vertices 1–3 first, $H_{(a,i),(c,k)} = W \sum_j b_{a,j}
    /// M_{(i,j),c,k}$ with $M_{(i,j),c,k} = \sum_l \frac{\partial P_{ij}}{\partial
    /// F_{kl}} b_{c,l}$ (about 500 multiply-adds, the upper half mirrored);
    /// vertex 0's rows and columns are then minus the sums of the others',
    /// as $b_0 = -(b_1 + b_2 + b_3)$.
    #[inline]
    pub fn hessian_from_stress_derivative(&self, dpdf: &SMatrix<f64, 9, 9>) -> Mat12 {
        let b = &self.b;
        // m[r][3c + k], r = i + 3j the vec index of P_ij
        let mut m = [[0.0f64; 9]; 9];
        for (r, row) in m.iter_mut().enumerate() {
            for c in 0..3 {
                for k in 0..3 {
                    row[3 * c + k] =
                        dpdf[(r, k)] * b[(c, 0)] + dpdf[(r, k + 3)] * b[(c, 1)] + dpdf[(r, k + 6)] * b[(c, 2)];
                }
            }
        }
        let w = self.weight;
        let mut h = Mat12::zeros();
        for p in 0..9 {
            let (a, i) = (p / 3, p % 3);
            let (ba0, ba1, ba2) = (w * b[(a, 0)], w * b[(a, 1)], w * b[(a, 2)]);
            for q in p..9 {
                let v = ba0 * m[i][q] + ba1 * m[i + 3][q] + ba2 * m[i + 6][q];
                h[(3 + p, 3 + q)] = v;
                h[(3 + q, 3 + p)] = v;
            }
        }
        for i in 0..3 {
            for q in 3..12 {
                let v = -(h[(3 + i, q)] + h[(6 + i, q)] + h[(9 + i, q)]);
                h[(i, q)] = v;
                h[(q, i)] = v;
            }
        }
        for i in 0..3 {
            for k in i..3 {
                let v = -(h[(i, 3 + k)] + h[(i, 6 + k)] + h[(i, 9 + k)]);
                h[(i, k)] = v;
                h[(k, i)] = v;
            }
        }
        h
    }
}

/// Rows $b_0 = -\sum_c B_{c,:}$, $b_{c} = B_{c-1,:}$.
#[inline]
pub fn beta(b: &Matrix3<f64>) -> SMatrix<f64, 4, 3> {
    let mut m = SMatrix::<f64, 4, 3>::zeros();
    for c in 0..3 {
        for j in 0..3 {
            m[(c + 1, j)] = b[(c, j)];
            m[(0, j)] -= b[(c, j)];
        }
    }
    m
}

/// First variations of $B$ and $W$ along each plastic parameter $p_k$:
/// $dB_k = -D_m^{-1} Q E_k Q$, $dW_k = W\,\mathrm{tr}(Q E_k)$, $Q = F_p^{-1}$.
fn strain_variations(dm_inv: &Matrix3<f64>, strain: &PlasticStrain, weight: f64) -> [(Matrix3<f64>, f64); 6] {
    let q = strain.inverse();
    std::array::from_fn(|k| {
        let e = PlasticStrain::basis(k);
        (-(dm_inv * q * e * q), weight * (q * e).trace())
    })
}

/// $\partial E / \partial p$ (6-vector) for one tet: how the energy changes with
/// the plastic parameters (storage order of [`PlasticStrain`]).
pub fn energy_strain_gradient(
    material: &Material,
    dm_inv: &Matrix3<f64>,
    volume: f64,
    strain: &PlasticStrain,
    x: &[Vector3<f64>],
    tet: &Tet4,
) -> SVector<f64, 6> {
    let el = TetElement::new(dm_inv, volume, strain);
    let ds = shape_matrix(x, tet);
    let f = ds * el.b;
    let psi = material.energy_density(&f);
    let p = material.pk1(&f);
    let variations = strain_variations(dm_inv, strain, el.weight);
    SVector::<f64, 6>::from_fn(|k, _| {
        let (db, dw) = variations[k];
        dw * psi + el.weight * p.dot(&(ds * db))
    })
}

/// $\partial (\partial E/\partial x) / \partial p$: the 12×6 derivative of the
/// tet's gradient (minus its elastic forces) with respect to the six plastic
/// parameters.
pub fn gradient_strain_derivative(
    material: &Material,
    dm_inv: &Matrix3<f64>,
    volume: f64,
    strain: &PlasticStrain,
    x: &[Vector3<f64>],
    tet: &Tet4,
) -> SMatrix<f64, 12, 6> {
    let el = TetElement::new(dm_inv, volume, strain);
    let ds = shape_matrix(x, tet);
    let f = ds * el.b;
    let (_, p, dpdf) = material.energy_pk1_hessian(&f, false);
    let beta = el.beta();
    let mut out = SMatrix::<f64, 12, 6>::zeros();
    for (k, &(db, dw)) in strain_variations(dm_inv, strain, el.weight).iter().enumerate() {
        let df = ds * db;
        let dvec = dpdf * SVector::<f64, 9>::from_column_slice(df.as_slice());
        let dp = Matrix3::from_column_slice(dvec.as_slice());
        let dbeta = self::beta(&db);
        for a in 0..4 {
            let ba = beta.row(a).transpose();
            let dba = dbeta.row(a).transpose();
            let dg = p * ba * dw + (dp * ba + p * dba) * el.weight;
            for i in 0..3 {
                out[(3 * a + i, k)] = dg[i];
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The element Hessian against the formula of the module docs, term by term.
    #[test]
    fn hessian_from_stress_derivative_matches_the_definition() {
        let mut seed = 3u64;
        let mut rand = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for _ in 0..20 {
            let element = TetElement {
                b: Matrix3::identity() * 40.0 + Matrix3::from_fn(|_, _| 30.0 * rand()),
                weight: 1e-7 * (1.0 + rand()),
            };
            let a = SMatrix::<f64, 9, 9>::from_fn(|_, _| rand());
            let dpdf = a + a.transpose();
            let beta = element.beta();
            let h = element.hessian_from_stress_derivative(&dpdf);
            let scale = h.amax();
            for (va, vb, i, k) in
                (0..4).flat_map(|va| (0..4).flat_map(move |vb| (0..9).map(move |ik| (va, vb, ik / 3, ik % 3))))
            {
                let mut expected = 0.0;
                for j in 0..3 {
                    for l in 0..3 {
                        expected += element.weight * beta[(va, j)] * dpdf[(i + 3 * j, k + 3 * l)] * beta[(vb, l)];
                    }
                }
                let got = h[(3 * va + i, 3 * vb + k)];
                assert!(
                    (got - expected).abs() <= 1e-12 * scale,
                    "({va},{i}),({vb},{k}): {got} against {expected}"
                );
            }
        }
    }
}
