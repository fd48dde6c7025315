//! Surface-only views of a tet mesh for the frames: an organ's boundary
//! triangles re-indexed to its surface vertices, and per frame their
//! positions, area-weighted normals and the elastic strain magnitude
//! $\|F_e - R_e\|_F$ (see [`super`]) averaged from the surface vertices' tets,
//! weighted by rest volume.
//!
//! Only the tets that touch the surface are evaluated (one 3×3 SVD each, in
//! parallel), so building a frame costs a fraction of a Newton iteration.
//!
//! An organ with a render surface ([`crate::model::render_surface`]) is
//! drawn by that surface instead ([`SurfaceMap::embedded`]): its vertices
//! follow their carrying tets and take those tets' strain.

use std::ops::Range;

use nalgebra::{Isometry3, Matrix3, Vector3};
use rayon::prelude::*;

use crate::fem::element::TetElement;
use crate::fem::mesh::Tet4;
use crate::fem::topology::surface_vertex_normals;
use crate::math::vec3;
use crate::model::{EmbeddedSurface, OrganKind};
use crate::posespace::sym3::eigenvalues;
use crate::runtime::{OrganFrame, OrganSurface};
use crate::solver::QuasistaticProblem;

/// Elastic strain magnitude $\|F_e - R_e\|_F = (\sum_i (\sigma_i - 1)^2)^{1/2}$ of one tet
/// at positions `x` (rotation-variant singular values: an inverted tet has $\sigma_3 < 0$).
/// The singular values are the square roots of the closed-form eigenvalues
/// of $F^T F$ (Smith 1961; no SVD: this colours every surface tet of every
/// frame), the smallest negated where $\det F < 0$.
pub fn elastic_strain(element: &TetElement, x: &[Vector3<f64>], tet: &Tet4) -> f64 {
    let f: Matrix3<f64> = element.deformation_gradient(x, tet);
    let c = f.transpose() * f;
    let [lo, mid, hi] = eigenvalues(&[c[(0, 0)], c[(1, 1)], c[(2, 2)], c[(0, 1)], c[(0, 2)], c[(1, 2)]]);
    let smallest = lo.max(0.0).sqrt() * if f.determinant() < 0.0 { -1.0 } else { 1.0 };
    [smallest, mid.max(0.0).sqrt(), hi.max(0.0).sqrt()]
        .iter()
        .map(|s| (s - 1.0) * (s - 1.0))
        .sum::<f64>()
        .sqrt()
}

/// One organ's surface in a (possibly combined) tet mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct SurfaceMap {
    /// Organ name.
    pub name: String,
    /// Tissue.
    pub kind: OrganKind,
    /// (n_surface) mesh index of each surface vertex, ascending.
    pub vertices: Vec<u32>,
    /// Boundary triangles, indices into `vertices`.
    pub triangles: Vec<[u32; 3]>,
    /// Tets touching the surface (mesh indices).
    tets: Vec<u32>,
    /// CSR over surface vertices: `(index into tets, rest volume)` of each vertex's tets.
    offsets: Vec<u32>,
    incident: Vec<(u32, f64)>,
    /// A render surface instead of the boundary: the embedding and the
    /// organ's first tet in the mesh.
    embedding: Option<(EmbeddedSurface, usize)>,
}

impl SurfaceMap {
    /// The surface of the organ whose tets are `tet_range` of `problem`'s
    /// mesh; `triangles` are its boundary triangles in mesh vertex indices.
    /// Triangles with a vertex outside the mesh are dropped.
    pub fn new(
        name: impl Into<String>,
        kind: OrganKind,
        problem: &QuasistaticProblem,
        tet_range: Range<usize>,
        triangles: impl IntoIterator<Item = [u32; 3]>,
    ) -> Self {
        let mesh = &problem.mesh;
        let n = mesh.n_vertices();
        let triangles: Vec<[u32; 3]> = triangles
            .into_iter()
            .filter(|t| t.iter().all(|&v| (v as usize) < n))
            .collect();
        let mut vertices: Vec<u32> = triangles.iter().flatten().copied().collect();
        vertices.sort_unstable();
        vertices.dedup();
        let mut local = vec![u32::MAX; n];
        for (i, &v) in vertices.iter().enumerate() {
            local[v as usize] = i as u32;
        }
        let triangles = triangles.iter().map(|t| t.map(|v| local[v as usize])).collect();
        // tets touching the surface and, per surface vertex, its tets
        let mut per_vertex: Vec<Vec<(u32, f64)>> = vec![Vec::new(); vertices.len()];
        let mut tets = Vec::new();
        for e in tet_range.clone().filter(|&e| e < mesh.n_tets()) {
            let mut used = false;
            for &v in &mesh.tets[e] {
                let l = local[v as usize];
                if l != u32::MAX {
                    per_vertex[l as usize].push((tets.len() as u32, mesh.volumes[e]));
                    used = true;
                }
            }
            if used {
                tets.push(e as u32);
            }
        }
        let mut offsets = Vec::with_capacity(vertices.len() + 1);
        offsets.push(0u32);
        let mut incident = Vec::new();
        for list in per_vertex {
            incident.extend(list);
            offsets.push(incident.len() as u32);
        }
        Self {
            name: name.into(),
            kind,
            vertices,
            triangles,
            tets,
            offsets,
            incident,
            embedding: None,
        }
    }

    /// The render surface `embedded` of an organ whose tets start at
    /// `first_tet` of the frames' mesh.
    pub fn embedded(name: impl Into<String>, kind: OrganKind, embedded: &EmbeddedSurface, first_tet: usize) -> Self {
        let mut tets: Vec<u32> = embedded.tets.iter().map(|&t| t + first_tet as u32).collect();
        tets.sort_unstable();
        tets.dedup();
        let incident: Vec<(u32, f64)> = embedded
            .tets
            .iter()
            .map(|&t| (tets.binary_search(&(t + first_tet as u32)).unwrap_or(0) as u32, 1.0))
            .collect();
        Self {
            name: name.into(),
            kind,
            vertices: Vec::new(),
            triangles: embedded.surface.triangles.clone(),
            tets,
            offsets: (0..=embedded.n_vertices() as u32).collect(),
            incident,
            embedding: Some((embedded.clone(), first_tet)),
        }
    }

    /// Number of surface vertices.
    pub fn n_vertices(&self) -> usize {
        self.offsets.len() - 1
    }

    /// The static description of this surface.
    pub fn description(&self) -> OrganSurface {
        OrganSurface {
            name: self.name.clone(),
            kind: self.kind,
            n_vertices: self.n_vertices(),
            triangles: self.triangles.clone(),
        }
    }

    /// Positions (displaced by `offset`), normals and strain of the surface at
    /// mesh positions `x`, with the bones at `bones` (hand from bone; they
    /// carry their share of an embedded surface outside the mesh,
    /// [`crate::model::render_carry`]; empty: the mesh alone).
    pub fn frame(
        &self,
        problem: &QuasistaticProblem,
        x: &[Vector3<f64>],
        bones: &[Isometry3<f64>],
        offset: Vector3<f64>,
    ) -> OrganFrame {
        let elements = problem.elements();
        let strain_per_tet: Vec<f64> = self
            .tets
            .par_iter()
            .map(|&e| elastic_strain(&elements[e as usize], x, &problem.mesh.tets[e as usize]))
            .collect();
        let pos: Vec<Vector3<f64>> = match &self.embedding {
            Some((e, first_tet)) => e
                .posed_positions_in(x, &problem.mesh, *first_tet, bones)
                .into_iter()
                .map(|p| p + offset)
                .collect(),
            None => self.vertices.iter().map(|&v| x[v as usize] + offset).collect(),
        };
        let normals = surface_vertex_normals(&pos, &self.triangles);
        let strain = (0..self.n_vertices())
            .map(|i| {
                let list = &self.incident[self.offsets[i] as usize..self.offsets[i + 1] as usize];
                let (s, w) = list.iter().fold((0.0, 0.0), |(s, w), &(t, vol)| {
                    (s + vol * strain_per_tet[t as usize], w + vol)
                });
                if w > 0.0 { (s / w) as f32 } else { 0.0 }
            })
            .collect();
        OrganFrame {
            positions: pos.iter().map(vec3).collect(),
            normals: normals.iter().map(vec3).collect(),
            strain,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fem::PlasticStrain;
    use crate::fem::svd3::rotation_variant_svd;

    #[test]
    fn elastic_strain_matches_the_svd_for_stretched_sheared_and_inverted_tets() {
        let x: Vec<Vector3<f64>> = vec![Vector3::zeros(), Vector3::x(), Vector3::y(), Vector3::z()];
        let tet: Tet4 = [0, 1, 2, 3];
        let element = TetElement::new(&Matrix3::identity(), 1.0 / 6.0, &PlasticStrain::IDENTITY);
        let mut seed = 7u64;
        let mut rand = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut cases: Vec<Matrix3<f64>> = (0..200)
            .map(|_| Matrix3::identity() + Matrix3::from_fn(|_, _| rand()))
            .collect();
        cases.push(Matrix3::identity());
        cases.push(Matrix3::from_diagonal(&Vector3::new(1.2, 0.9, -0.5)));
        cases.push(Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 1.0 + 1e-9)));
        for f in cases {
            let moved: Vec<Vector3<f64>> = x.iter().map(|p| f * p).collect();
            let (_, sigma, _) = rotation_variant_svd(&f);
            let expected = sigma.map(|s| (s - 1.0) * (s - 1.0)).sum().sqrt();
            let got = elastic_strain(&element, &moved, &tet);
            assert!(
                (got - expected).abs() < 1e-7 * (1.0 + expected),
                "F = {f}: {got} against {expected}"
            );
        }
    }
}
