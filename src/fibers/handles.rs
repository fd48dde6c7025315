//! Handle tets of a muscle's contraction subspace: chosen automatically,
//! spread along the fiber, or given by the caller (the seed selects 3–4 by
//! hand).
//!
//! **Automatic choice.** Let $u_t$ be the Laplace value of tet $t$ (the mean
//! of its vertices' values, [`super::field`]) and $q(u)$ the fraction of the
//! muscle's volume with $u_t \le u$. Handle $k$ of $n$ sits at the volume
//! quantile $q_k = (k + \tfrac12)/n$, so each handle governs about an equal
//! share of the muscle along its fiber (quantiles of the volume rather than of
//! $u$ itself, because $u$ crowds where the muscle is thin: its flux
//! $|\nabla u| \cdot$ area is constant along the muscle). Within the slab of
//! tets whose quantile is within $\pm 0.1/n$ of $q_k$, the handle is the tet
//! whose centroid is nearest the slab's volume-weighted centroid (a tet near
//! the muscle's centreline), skipping tets that share a vertex with an earlier
//! handle (whose constraints would contradict).
//!
//! Any list of tets with pairwise disjoint vertex sets can be given instead
//! ([`check_handles`](crate::model::fibers::check_handles)).

use nalgebra::Vector3;

use super::field::FiberField;
use crate::fem::Tet4Mesh;
use crate::model::fibers::HandleError;

/// Handles per muscle of the automatic choice (the seed uses 3–4).
pub const DEFAULT_HANDLES: usize = 4;

/// Half-width of the slab around each quantile, as a fraction of $1/n$.
const SLAB_HALF_WIDTH: f64 = 0.1;

/// `n` handle tets spread along the fiber of `field` (see the module docs),
/// in order from origin to insertion.
pub fn automatic_handles(mesh: &Tet4Mesh, field: &FiberField, n: usize) -> Result<Vec<usize>, HandleError> {
    if n == 0 {
        return Err(HandleError::Empty);
    }
    let n_tets = mesh.n_tets();
    let mut order: Vec<usize> = (0..n_tets).collect();
    let u: Vec<f64> = (0..n_tets).map(|t| field.tet_coordinate(mesh, t)).collect();
    order.sort_by(|&a, &b| u[a].total_cmp(&u[b]).then(a.cmp(&b)));
    // volume quantile at the middle of each tet's share
    let total = mesh.total_volume();
    let mut quantile = vec![0.0; n_tets];
    let mut below = 0.0;
    for &t in &order {
        quantile[t] = (below + 0.5 * mesh.volumes[t]) / total;
        below += mesh.volumes[t];
    }
    let half = SLAB_HALF_WIDTH / n as f64;
    let mut handles: Vec<usize> = Vec::with_capacity(n);
    for k in 0..n {
        let q = (k as f64 + 0.5) / n as f64;
        let mut slab: Vec<usize> = order
            .iter()
            .copied()
            .filter(|&t| (quantile[t] - q).abs() <= half)
            .collect();
        if slab.is_empty() {
            // a coarse mesh: the tet whose share holds the quantile
            slab.extend(
                order
                    .iter()
                    .copied()
                    .min_by(|&a, &b| (quantile[a] - q).abs().total_cmp(&(quantile[b] - q).abs())),
            );
        }
        let volume: f64 = slab.iter().map(|&t| mesh.volumes[t]).sum();
        let centre = slab
            .iter()
            .fold(Vector3::zeros(), |acc, &t| acc + mesh.centroid(t) * mesh.volumes[t])
            / volume;
        let shares_vertex = |t: usize| {
            handles
                .iter()
                .any(|&h| mesh.tets[t].iter().any(|v| mesh.tets[h].contains(v)))
        };
        let best = slab
            .iter()
            .copied()
            .filter(|&t| !shares_vertex(t))
            .min_by(|&a, &b| {
                (mesh.centroid(a) - centre)
                    .norm_squared()
                    .total_cmp(&(mesh.centroid(b) - centre).norm_squared())
                    .then(a.cmp(&b))
            })
            .ok_or(HandleError::NoCandidate { quantile: q })?;
        handles.push(best);
    }
    Ok(handles)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fibers::{FiberSettings, fiber_field};
    use crate::model::fibers::check_handles;
    use crate::procedural::box_grid;

    #[test]
    fn handles_sit_at_equal_volume_shares_along_a_box() {
        let grid = box_grid(Vector3::new(0.01, 0.01, 0.08), [2, 2, 16]).unwrap();
        let mesh = &grid.mesh;
        let field = fiber_field(mesh, &grid.layer(0), &grid.layer(16), &FiberSettings::default()).unwrap();
        let handles = automatic_handles(mesh, &field, 4).unwrap();
        check_handles(mesh, &handles).unwrap();
        for (k, &h) in handles.iter().enumerate() {
            let z = mesh.tets[h].iter().map(|&v| mesh.vertices[v as usize].z).sum::<f64>() / 4.0;
            let target = 0.08 * (k as f64 + 0.5) / 4.0;
            // within one cell (5 mm) of the quantile, and near the axis
            assert!((z - target).abs() < 0.005, "handle {k} at z = {z}, target {target}");
        }
    }

    #[test]
    fn bad_handle_lists_are_typed_errors() {
        let grid = box_grid(Vector3::new(0.01, 0.01, 0.02), [1, 1, 2]).unwrap();
        let mesh = &grid.mesh;
        assert_eq!(check_handles(mesh, &[]), Err(HandleError::Empty));
        assert_eq!(
            check_handles(mesh, &[0, 99]),
            Err(HandleError::OutOfRange { tet: 99, n_tets: 12 })
        );
        // tets 0 and 1 of a cube share its diagonal
        assert!(matches!(
            check_handles(mesh, &[0, 1]),
            Err(HandleError::SharedVertex { a: 0, b: 1, .. })
        ));
    }
}
