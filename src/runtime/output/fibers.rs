//! Muscle fiber arrows of the frames: a thinned sample of a muscle's
//! tets, each drawn as the deformed fiber $F f$ at the deformed centroid.
//!
//! With $F = D_s D_m^{-1}$ the tet's deformation gradient and $f$ its rest
//! fiber ([`crate::model::MuscleFibers`]), the arrow is
//! $\ell\,F f$ with $\ell$ = [`FiberSamples::ARROW_LENGTH`]: it turns with
//! the tissue and shortens where the muscle contracts along its fiber. The
//! sample keeps a tet when its rest centroid is at least
//! [`FiberSamples::SPACING`] from every tet kept before it (tets in mesh
//! order: deterministic), so the arrows cover the muscle evenly at a few
//! hundred per muscle instead of one per tet.

use nalgebra::Vector3;

use crate::fem::Tet4Mesh;
use crate::fem::mesh::shape_matrix;
use crate::math::vec3;
use crate::runtime::FiberArrows;

/// One muscle's sampled tets.
#[derive(Clone, Debug, PartialEq)]
pub struct FiberSamples {
    /// Muscle name.
    pub name: String,
    /// Tets of the combined mesh.
    tets: Vec<u32>,
    /// Their rest fibers (unit).
    fibers: Vec<Vector3<f64>>,
}

impl FiberSamples {
    /// Smallest distance between two sampled rest centroids, m. 4 mm.
    pub const SPACING: f64 = 4e-3;
    /// Arrow length of an undeformed fiber, m. 3 mm.
    pub const ARROW_LENGTH: f64 = 3e-3;

    /// Samples muscle `name` whose tets start at `first_tet` of `mesh` (the
    /// combined mesh) and whose rest fibers per tet are `fibers`.
    pub fn new(name: &str, mesh: &Tet4Mesh, first_tet: usize, fibers: &[Vector3<f64>]) -> Self {
        let mut kept: Vec<Vector3<f64>> = Vec::new();
        let mut out = Self {
            name: name.to_string(),
            tets: Vec::new(),
            fibers: Vec::new(),
        };
        for (local, f) in fibers.iter().enumerate() {
            let t = first_tet + local;
            let c = mesh.centroid(t);
            if kept.iter().all(|k| (k - c).norm() >= Self::SPACING) {
                kept.push(c);
                out.tets.push(t as u32);
                out.fibers.push(*f);
            }
        }
        out
    }

    /// Number of arrows.
    pub fn len(&self) -> usize {
        self.tets.len()
    }

    /// Whether there is no arrow.
    pub fn is_empty(&self) -> bool {
        self.tets.is_empty()
    }

    /// The arrows at positions `x` of `mesh`.
    pub fn arrows(&self, mesh: &Tet4Mesh, x: &[Vector3<f64>]) -> FiberArrows {
        let mut arrows = FiberArrows {
            origins: Vec::with_capacity(self.tets.len()),
            vectors: Vec::with_capacity(self.tets.len()),
        };
        for (&t, f) in self.tets.iter().zip(&self.fibers) {
            let tet = &mesh.tets[t as usize];
            let deformation = shape_matrix(x, tet) * mesh.dm_inv[t as usize];
            let centre = tet.iter().map(|&v| x[v as usize]).sum::<Vector3<f64>>() / 4.0;
            let vector = deformation * f * Self::ARROW_LENGTH;
            // from the centroid, half behind and half ahead
            arrows.origins.push(vec3(&(centre - vector / 2.0)));
            arrows.vectors.push(vec3(&vector));
        }
        arrows
    }
}
