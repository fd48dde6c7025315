//! The linear-FEM operators on the vertices of a tet mesh that the fiber
//! field and the bounded biharmonic weights are built from.
//!
//! With the piecewise-linear hat functions $\varphi_i$ (one per vertex), whose
//! gradient in tet $t$ is constant,
//! $$\nabla\varphi_k\big|_t = D_m^{-T} e_k \;(k = 1, 2, 3),\qquad
//! \nabla\varphi_0\big|_t = -\textstyle\sum_{k=1}^3 \nabla\varphi_k\big|_t,$$
//! the **stiffness Laplacian** is
//! $$K_{ij} = \int \nabla\varphi_i \cdot \nabla\varphi_j\, dV = \sum_{t \ni i, j} V_t\, \nabla\varphi_i \cdot \nabla\varphi_j,$$
//! the 3-D cotangent Laplacian $K_{ij} = -\frac{1}{6}\sum_{t \ni ij} \ell_{kl} \cot\theta_{kl}$
//! (the sum over the tets around edge $ij$ of the length of the opposite edge
//! $kl$ times the cotangent of the dihedral angle at it). $K$ is symmetric
//! positive semi-definite, and its null space is the constants on each
//! connected piece (the sign convention is the positive one, $u^T K u = \int
//! |\nabla u|^2$). Units: metres ($V\,|\nabla\varphi|^2$).
//!
//! The **lumped mass** (vertex volume) is $m_i = \sum_{t \ni i} V_t / 4$ (m³),
//! and the **biharmonic operator** is $Q = K M^{-1} K$: $w^T Q w$ discretizes
//! $\int (\Delta w)^2\, dV$ with natural (Neumann) boundary conditions
//! (Jacobson et al. 2011, §3; Botsch & Sorkine 2008). $Q$ couples vertices up
//! to two rings apart.
//!
//! Matrices are stored as [`SymmetricCsr`]: both triangles, rows sorted, the
//! diagonal always present.
//!
//! # References
//! - Jacobson, A., Baran, I., Popović, J., Sorkine, O. (2011). Bounded biharmonic weights for real-time deformation. ACM TOG 30(4).
//! - Botsch, M., Sorkine, O. (2008). On linear variational surface deformation methods. IEEE TVCG 14(1).
//! - Sifakis, E., Barbič, J. (2012). FEM simulation of 3D deformable solids. SIGGRAPH Course Notes.

use nalgebra::{Matrix3x4, Vector3};

use crate::fem::Tet4Mesh;
use crate::fem::topology::Adjacency;

/// A symmetric sparse matrix with both triangles stored row by row (CSR),
/// columns sorted within each row and every diagonal entry present.
#[derive(Clone, Debug, PartialEq)]
pub struct SymmetricCsr {
    /// (n + 1) offsets into `cols` and `values`.
    pub offsets: Vec<usize>,
    /// (nnz) column of each entry, ascending within a row.
    pub cols: Vec<u32>,
    /// (nnz) values.
    pub values: Vec<f64>,
}

impl SymmetricCsr {
    /// A zero matrix with the pattern of `rows` (each row's columns, any order;
    /// the diagonal is added).
    pub fn zeros_with_pattern(rows: impl IntoIterator<Item = Vec<u32>>) -> Self {
        let mut offsets = vec![0];
        let mut cols = Vec::new();
        for (i, mut row) in rows.into_iter().enumerate() {
            row.push(i as u32);
            row.sort_unstable();
            row.dedup();
            cols.extend_from_slice(&row);
            offsets.push(cols.len());
        }
        let values = vec![0.0; cols.len()];
        Self { offsets, cols, values }
    }

    /// Number of rows (= columns).
    pub fn n(&self) -> usize {
        self.offsets.len() - 1
    }

    /// Stored entries (both triangles).
    pub fn nnz(&self) -> usize {
        self.cols.len()
    }

    /// Columns and values of row `i`.
    pub fn row(&self, i: usize) -> (&[u32], &[f64]) {
        let r = self.offsets[i]..self.offsets[i + 1];
        (&self.cols[r.clone()], &self.values[r])
    }

    /// Position of entry (i, j) in `values`, if stored.
    pub fn position(&self, i: usize, j: usize) -> Option<usize> {
        let start = self.offsets[i];
        self.cols[start..self.offsets[i + 1]]
            .binary_search(&(j as u32))
            .ok()
            .map(|k| start + k)
    }

    /// Entry (i, j) (0 where not stored).
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.position(i, j).map_or(0.0, |p| self.values[p])
    }

    /// The product $A x$.
    pub fn mul(&self, x: &[f64]) -> Vec<f64> {
        (0..self.n())
            .map(|i| {
                let (cols, vals) = self.row(i);
                cols.iter().zip(vals).map(|(&j, &a)| a * x[j as usize]).sum()
            })
            .collect()
    }

    /// The quadratic form $x^T A x$.
    pub fn quadratic_form(&self, x: &[f64]) -> f64 {
        self.mul(x).iter().zip(x).map(|(a, b)| a * b).sum()
    }

    /// Largest diagonal entry.
    pub fn max_diagonal(&self) -> f64 {
        (0..self.n()).map(|i| self.get(i, i)).fold(0.0, f64::max)
    }
}

/// Gradients of the four hat functions in tet `t` (columns), 1/m.
pub fn hat_gradients(mesh: &Tet4Mesh, t: usize) -> Matrix3x4<f64> {
    // rows of Dm⁻¹ are ∇φ₁..∇φ₃
    let g = mesh.dm_inv[t].transpose();
    let (g1, g2, g3) = (g.column(0), g.column(1), g.column(2));
    Matrix3x4::from_columns(&[-(g1 + g2 + g3), g1.into(), g2.into(), g3.into()])
}

/// Gradient in tet `t` of the piecewise-linear field with vertex values `u`.
pub fn tet_gradient(mesh: &Tet4Mesh, t: usize, u: &[f64]) -> Vector3<f64> {
    let tet = mesh.tets[t];
    let du = Vector3::new(
        u[tet[1] as usize] - u[tet[0] as usize],
        u[tet[2] as usize] - u[tet[0] as usize],
        u[tet[3] as usize] - u[tet[0] as usize],
    );
    mesh.dm_inv[t].transpose() * du
}

/// The stiffness (cotangent) Laplacian $K$ of the module docs, m.
pub fn stiffness_laplacian(mesh: &Tet4Mesh) -> SymmetricCsr {
    let adjacency = Adjacency::new(mesh.n_vertices(), &mesh.tets);
    let mut k =
        SymmetricCsr::zeros_with_pattern((0..mesh.n_vertices()).map(|v| adjacency.vertex_neighbors(v).to_vec()));
    for (t, tet) in mesh.tets.iter().enumerate() {
        let g = hat_gradients(mesh, t);
        let volume = mesh.volumes[t];
        for a in 0..4 {
            for b in 0..4 {
                let p = k
                    .position(tet[a] as usize, tet[b] as usize)
                    .expect("the pattern holds every pair of vertices of a tet");
                k.values[p] += volume * g.column(a).dot(&g.column(b));
            }
        }
    }
    k
}

/// Lumped vertex masses $m_i = \sum_{t \ni i} V_t / 4$, m³ (0 for an unused vertex).
pub fn lumped_mass(mesh: &Tet4Mesh) -> Vec<f64> {
    let mut m = vec![0.0; mesh.n_vertices()];
    for (tet, &volume) in mesh.tets.iter().zip(&mesh.volumes) {
        for &v in tet {
            m[v as usize] += 0.25 * volume;
        }
    }
    m
}

/// The biharmonic operator $Q = K M^{-1} K$ (1/m), from the stiffness
/// Laplacian `k` and the lumped masses `mass`. Vertices of zero mass (unused)
/// are left out of the inner sum (their rows of $K$ are zero).
pub fn biharmonic(k: &SymmetricCsr, mass: &[f64]) -> SymmetricCsr {
    let n = k.n();
    let mut acc = vec![0.0; n];
    let mut touched = vec![false; n];
    let mut offsets = vec![0];
    let mut cols: Vec<u32> = Vec::new();
    let mut values = Vec::new();
    let mut row_cols: Vec<u32> = Vec::new();
    for i in 0..n {
        row_cols.clear();
        row_cols.push(i as u32);
        touched[i] = true;
        let (ki, kv) = k.row(i);
        for (&m, &k_im) in ki.iter().zip(kv) {
            let m = m as usize;
            if mass[m] <= 0.0 {
                continue;
            }
            let scale = k_im / mass[m];
            let (mj, mv) = k.row(m);
            for (&j, &k_mj) in mj.iter().zip(mv) {
                if !touched[j as usize] {
                    touched[j as usize] = true;
                    row_cols.push(j);
                }
                acc[j as usize] += scale * k_mj;
            }
        }
        row_cols.sort_unstable();
        for &j in &row_cols {
            cols.push(j);
            values.push(acc[j as usize]);
            acc[j as usize] = 0.0;
            touched[j as usize] = false;
        }
        offsets.push(cols.len());
    }
    SymmetricCsr { offsets, cols, values }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedural::box_grid;

    #[test]
    fn laplacian_rows_sum_to_zero_and_it_reproduces_the_dirichlet_energy_of_a_linear_field() {
        let grid = box_grid(Vector3::new(0.02, 0.01, 0.03), [2, 1, 3]).unwrap();
        let mesh = &grid.mesh;
        let k = stiffness_laplacian(mesh);
        for i in 0..k.n() {
            let s: f64 = k.row(i).1.iter().sum();
            assert!(s.abs() < 1e-12 * k.get(i, i), "row {i} sums to {s}");
        }
        // u = a·x: ∫|∇u|² = |a|² V
        let a = Vector3::new(3.0, -1.0, 2.0);
        let u: Vec<f64> = mesh.vertices.iter().map(|p| a.dot(p)).collect();
        let energy = k.quadratic_form(&u);
        let exact = a.norm_squared() * mesh.total_volume();
        assert!((energy - exact).abs() < 1e-12 * exact, "{energy} vs {exact}");
        // symmetric
        for i in 0..k.n() {
            for &j in k.row(i).0 {
                assert_eq!(k.get(i, j as usize), k.get(j as usize, i));
            }
        }
    }

    #[test]
    fn biharmonic_matches_the_dense_product() {
        let grid = box_grid(Vector3::new(0.02, 0.01, 0.01), [2, 1, 1]).unwrap();
        let mesh = &grid.mesh;
        let k = stiffness_laplacian(mesh);
        let m = lumped_mass(mesh);
        let q = biharmonic(&k, &m);
        let n = k.n();
        let kd = nalgebra::DMatrix::from_fn(n, n, |i, j| k.get(i, j));
        let minv = nalgebra::DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(n, m.iter().map(|x| 1.0 / x)));
        let qd = &kd * minv * &kd;
        let scale = qd.amax();
        for i in 0..n {
            for j in 0..n {
                assert!((q.get(i, j) - qd[(i, j)]).abs() <= 1e-12 * scale, "({i}, {j})");
            }
        }
        assert!((m.iter().sum::<f64>() - mesh.total_volume()).abs() < 1e-15);
        // gradient of a linear field is exact
        let a = Vector3::new(1.0, 2.0, -0.5);
        let u: Vec<f64> = mesh.vertices.iter().map(|p| a.dot(p)).collect();
        for t in 0..mesh.n_tets() {
            assert!((tet_gradient(mesh, t, &u) - a).norm() < 1e-12);
        }
    }
}
