//! The seed's abandoned geometric shape-modeling fit (Zheng et al. 2022,
//! supplementary §2.2, Eq. 7 for one pose), reproduced so that the
//! stability table can run it beside the plastic-strain fit.
//!
//! The unknowns are the positions $x$ of the tet mesh; the deformation
//! gradient of tet $e$ is linear in them,
//! $F_e(x) = \sum_{a=0}^{3} x_{t_a} \otimes \nabla\varphi_a\big|_e = (G x)_e$
//! ($\nabla\varphi_a$ the hat-function gradients of
//! [`handsim::fem::operators::hat_gradients`]; the seed writes
//! $F = G(x - \bar x)$, which differs by the constant $I$ that the Laplacian
//! below annihilates), and the fit minimizes
//! $$E(x) = \frac12 \sum_e v_e\, \|(L F(x))_e\|_F^2 +
//! \frac{\alpha}{2} \sum_i w_i\, \|p_i(x) - c_i\|^2 +
//! \frac{\alpha\kappa}{2} \sum_{j \in T} \frac{1}{|T|}\, \|x_j - y_j\|^2,$$
//! - $L$ the umbrella Laplacian of the tets' face-adjacency graph
//!   ([`handsim::fit::Smoothness`]: $(LF)_e = F_e - \frac{1}{|N(e)|}\sum_{f\in N(e)} F_f$),
//!   $v_e$ the volume fractions: the Laplacian of the deformation gradient
//!   of Sumner & Popović 2004 and Saito et al. 2015;
//! - $E_{MI}$ the **dense** correspondences, both ways, as the strain fit
//!   uses them ([`handsim::fit::SurfaceObjective`] with the point-to-point
//!   metric, $\tau = 1$): every surface vertex to its closest point $c_i$ on
//!   the target, and every target vertex to its closest point $p_i$ on the
//!   current surface, with area weights $w_i$ summing to 1 ($E_{MI}$ is half a
//!   mean squared distance, m², so $\alpha$ is in 1/m²);
//! - the tied vertices $T$ (the bones' attachments) pulled to their targets
//!   $y_j$ with the weight $\alpha\kappa$ ($\kappa$ = [`GeometricSettings::tie_weight`]).
//!
//! For fixed correspondences $E$ is quadratic and separates into the three
//! coordinates, which share one sparse SPD matrix
//! $A = \sum_e v_e\, B_e^T B_e + \alpha \sum_i w_i\, \beta_i \beta_i^T + \ldots$
//! ($B_e$ the 3 × n rows of $(L\,G)_e$ for one coordinate, $\beta_i$ the
//! barycentric weights of $p_i$): one Cholesky factorization and three solves
//! per correspondence set. Correspondences are re-computed
//! [`GeometricSettings::iterations`] times (ICP, Besl & McKay 1992).
//!
//! The **plastic strain** of each tet is the symmetric factor of the polar
//! decomposition $F = R S$ with $R$ a proper rotation (the seed: "the
//! symmetric matrix of the polar decomposition"):
//! $S = V \Sigma V^T$ from the rotation-variant SVD $F = U \Sigma V^T$
//! ([`handsim::fem::svd3::rotation_variant_svd`]), whose last singular value is
//! negative exactly when $\det F < 0$. An inverted tet therefore gets a
//! strain with a negative eigenvalue: not SPD, not a rest shape.
//!
//! Nothing in $E$ sees $\det F$: the energy is rotation variant (a rotated
//! tet and a sheared or collapsed one cost alike), which is why the seed
//! found that "this method cannot handle rotations well, leading to a large
//! amount of inverted tetrahedra".
//!
//! # References
//! - Zheng, M., Wang, B., Huang, J., Barbič, J. (2022). Simulation of hand anatomy using medical imaging. ACM TOG 41(6), supplementary material §2.2.
//! - Sumner, R., Popović, J. (2004). Deformation transfer for triangle meshes. ACM TOG 23(3).
//! - Saito, S., Zhou, Z., Kavan, L. (2015). Computational bodybuilding. ACM TOG 34(4).
//! - Besl, P., McKay, N. (1992). A method for registration of 3-D shapes. IEEE PAMI 14(2).

use std::collections::HashMap;

use faer::Par;
use nalgebra::{Matrix3, Vector3};

use super::SceneError;
use handsim::fem::Tet4Mesh;
use handsim::fem::mesh::shape_matrix;
use handsim::fem::operators::hat_gradients;
use handsim::fem::svd3::rotation_variant_svd;
use handsim::fem::topology::Adjacency;
use handsim::fit::strain::objective::SurfaceObjective;
use handsim::geometry::{SurfaceError, TargetSurface};
use handsim::solver::cholesky::SparseCholesky;
use handsim::solver::dirichlet::LinearSolveError;

/// Settings of the geometric fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GeometricSettings {
    /// $\alpha$, the weight of the correspondences, 1/m². Default 1e8: a
    /// 0.1 mm mean distance costs as much as a unit of squared Laplacian of
    /// $F$ (a data-dominated fit; smaller values leave the surface off the
    /// target).
    pub alpha: f64,
    /// $\kappa$, the ties' weight relative to the whole data term. Default 10.
    pub tie_weight: f64,
    /// $\rho$, the share of the target-to-surface correspondences. Default
    /// 0.5 (as the strain fit's default).
    pub reverse_share: f64,
    /// Correspondence updates (each one linear solve). Default 6.
    pub iterations: usize,
}

impl Default for GeometricSettings {
    fn default() -> Self {
        Self {
            alpha: 1e8,
            tie_weight: 10.0,
            reverse_share: 0.5,
            iterations: 6,
        }
    }
}

/// What the geometric fit produced.
#[derive(Clone, Debug)]
pub struct GeometricFit {
    /// (n_vertices) the fitted positions, m.
    pub positions: Vec<Vector3<f64>>,
    /// (n_tets) the polar strains $S$ (module docs), symmetric, SPD only where $\det F > 0$.
    pub strains: Vec<Matrix3<f64>>,
    /// Surface error (surface vertices to the target) after each solve.
    pub history: Vec<SurfaceError>,
}

/// The Eq. 7 fit of `mesh` (rest positions) to `target`: the boundary
/// `faces`, the `ties` (vertex, target position) and the positions `start`
/// from which the first correspondences are found.
pub fn geometric_shape_fit(
    mesh: &Tet4Mesh,
    faces: &[[u32; 3]],
    target: &TargetSurface,
    ties: &[(usize, Vector3<f64>)],
    start: &[Vector3<f64>],
    settings: &GeometricSettings,
) -> Result<GeometricFit, SceneError> {
    let n = mesh.n_vertices();
    if faces.is_empty() || target.surface.triangles.is_empty() {
        return Err(SceneError::Setup("the organ or the target surface is empty".into()));
    }
    if start.len() != n || ties.iter().any(|(v, _)| *v >= n) {
        return Err(SceneError::Setup(format!(
            "expected {n} start positions and tied vertices below {n}, got {} positions",
            start.len()
        )));
    }
    let smooth = laplacian_of_gradient(mesh);
    let mut data = SurfaceObjective::new(&mesh.vertices, faces, 1.0, settings.reverse_share);
    let mut x = start.to_vec();
    let mut history = Vec::new();
    for _ in 0..settings.iterations.max(1) {
        data.update(&x, target);
        let mut a = smooth.clone();
        let mut rhs = vec![Vector3::zeros(); n];
        let mut add_point = |vertices: &[usize], beta: &[f64], weight: f64, c: &Vector3<f64>| {
            for (&i, &bi) in vertices.iter().zip(beta) {
                rhs[i] += c * (weight * bi);
                for (&j, &bj) in vertices.iter().zip(beta) {
                    if i <= j {
                        *a.entry((i as u32, j as u32)).or_insert(0.0) += weight * bi * bj;
                    }
                }
            }
        };
        for t in &data.terms {
            // a vertex term repeats its index with weights (1, 0, 0)
            let k = if t.vertices[1] == t.vertices[0] && t.barycentric[1] == 0.0 {
                1
            } else {
                3
            };
            add_point(
                &t.vertices[..k],
                &t.barycentric[..k],
                settings.alpha * t.weight,
                &t.target,
            );
        }
        let tie = settings.alpha * settings.tie_weight / ties.len().max(1) as f64;
        for (v, y) in ties {
            add_point(&[*v], &[1.0], tie, y);
        }
        x = solve_upper(n, &a, &rhs)?;
        history.push(target.error(&data.surface_points(&x)));
    }
    let strains = polar_strains(mesh, &x)?;
    Ok(GeometricFit {
        positions: x,
        strains,
        history,
    })
}

/// The upper triangle of $\sum_e v_e B_e^T B_e$ (module docs), keyed (row ≤ column).
fn laplacian_of_gradient(mesh: &Tet4Mesh) -> HashMap<(u32, u32), f64> {
    let adjacency = Adjacency::new(mesh.n_vertices(), &mesh.tets);
    let total = mesh.total_volume();
    let mut a = HashMap::new();
    let mut row: Vec<(u32, Vector3<f64>)> = Vec::new();
    for e in 0..mesh.n_tets() {
        let neighbours: Vec<u32> = adjacency.tet_neighbors(e).into_iter().flatten().collect();
        if neighbours.is_empty() {
            continue;
        }
        row.clear();
        let push = |t: usize, scale: f64, row: &mut Vec<(u32, Vector3<f64>)>| {
            let g = hat_gradients(mesh, t);
            for (k, &v) in mesh.tets[t].iter().enumerate() {
                let c = g.column(k) * scale;
                match row.iter_mut().find(|(w, _)| *w == v) {
                    Some((_, acc)) => *acc += c,
                    None => row.push((v, c)),
                }
            }
        };
        push(e, 1.0, &mut row);
        let w = 1.0 / neighbours.len() as f64;
        for &f in &neighbours {
            push(f as usize, -w, &mut row);
        }
        let volume = mesh.volumes[e] / total;
        for (i, gi) in &row {
            for (j, gj) in &row {
                if i <= j {
                    *a.entry((*i, *j)).or_insert(0.0) += volume * gi.dot(gj);
                }
            }
        }
    }
    a
}

/// Solves $A x = b$ for the three coordinates, $A$ given by its upper triangle.
fn solve_upper(
    n: usize,
    upper: &HashMap<(u32, u32), f64>,
    rhs: &[Vector3<f64>],
) -> Result<Vec<Vector3<f64>>, LinearSolveError> {
    let mut entries: Vec<((u32, u32), f64)> = upper.iter().map(|(&k, &v)| (k, v)).collect();
    // column-major order of the upper triangle: by column, then row
    entries.sort_unstable_by_key(|&((i, j), _)| (j, i));
    let mut col_ptr = vec![0u32; n + 1];
    let mut row_idx = Vec::with_capacity(entries.len());
    let mut values = Vec::with_capacity(entries.len());
    for ((i, j), v) in entries {
        col_ptr[j as usize + 1] += 1;
        row_idx.push(i);
        values.push(v);
    }
    for j in 0..n {
        col_ptr[j + 1] += col_ptr[j];
    }
    let mut cholesky =
        SparseCholesky::from_upper(&col_ptr, &row_idx, true, Par::Seq).map_err(|e| LinearSolveError::Symbolic(e.0))?;
    cholesky
        .factorize_upper(&col_ptr, &row_idx, &values)
        .map_err(|pivot| LinearSolveError::NotPositiveDefinite { pivot })?;
    let mut x = vec![Vector3::zeros(); n];
    for c in 0..3 {
        let mut b: Vec<f64> = rhs.iter().map(|r| r[c]).collect();
        cholesky.solve_in_place(&mut b);
        for (xi, bi) in x.iter_mut().zip(b) {
            xi[c] = bi;
        }
    }
    Ok(x)
}

/// The symmetric polar factor $S = V\Sigma V^T$ of every tet's $F$ at `x`
/// (module docs; a negative eigenvalue where the tet is inverted). `x` has
/// one position per vertex.
pub fn polar_strains(mesh: &Tet4Mesh, x: &[Vector3<f64>]) -> Result<Vec<Matrix3<f64>>, SceneError> {
    if x.len() != mesh.n_vertices() {
        return Err(SceneError::Setup(format!(
            "expected {} positions, got {}",
            mesh.n_vertices(),
            x.len()
        )));
    }
    Ok(mesh
        .tets
        .iter()
        .zip(&mesh.dm_inv)
        .map(|(tet, dm_inv)| {
            let f = shape_matrix(x, tet) * dm_inv;
            let (_, sigma, v) = rotation_variant_svd(&f);
            v * Matrix3::from_diagonal(&sigma) * v.transpose()
        })
        .collect())
}

/// Eigenvalue statistics of a strain field (symmetric matrices, SPD or not).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StrainRange {
    /// Smallest eigenvalue over all tets.
    pub min: f64,
    /// Largest eigenvalue over all tets.
    pub max: f64,
    /// Largest per-tet ratio $\lambda_{max}/\lambda_{min}$ ($\infty$ where a tet is not SPD).
    pub max_ratio: f64,
    /// Tets whose strain is not positive definite.
    pub non_spd: usize,
    /// Tets with an eigenvalue outside [1/2, 2].
    pub outside_half_to_two: usize,
}

impl StrainRange {
    /// Of the symmetric matrices `strains`.
    pub fn of(strains: &[Matrix3<f64>]) -> Self {
        let mut r = Self {
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            max_ratio: 1.0,
            non_spd: 0,
            outside_half_to_two: 0,
        };
        for s in strains {
            let e = s.symmetric_eigenvalues();
            let (lo, hi) = (e.min(), e.max());
            r.min = r.min.min(lo);
            r.max = r.max.max(hi);
            if lo > 0.0 {
                r.max_ratio = r.max_ratio.max(hi / lo);
            } else {
                r.non_spd += 1;
                r.max_ratio = f64::INFINITY;
            }
            if lo < 0.5 || hi > 2.0 {
                r.outside_half_to_two += 1;
            }
        }
        r
    }
}
