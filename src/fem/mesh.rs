//! Linear tetrahedral meshes (`Tet4`): rest positions, connectivity, and the
//! per-element rest quantities every energy needs.
//!
//! For a tet with vertices $x_0..x_3$ the shape matrix is
//! $D = [x_1 - x_0,\; x_2 - x_0,\; x_3 - x_0]$ and the deformation gradient of a
//! deformed configuration is $F = D_s D_m^{-1}$, with $D_m$ the rest shape matrix.
//! The rest volume is $V = \det(D_m)/6$, and a valid rest tet is positively
//! oriented ($V > 0$).
//!
//! Construction validates the input ([`Tet4Mesh::new`]): every index is in
//! range, every coordinate finite, every tet has positive volume; unused
//! vertices and disconnected pieces do not fail but are reported in a
//! [`MeshReport`].
//!
//! # References
//! - Sifakis, E., Barbič, J. (2012). *FEM simulation of 3D deformable solids: a
//!   practitioner's guide to theory, discretization and model reduction.*
//!   SIGGRAPH Course Notes.

use nalgebra::{Matrix3, Vector3};

use super::error::MeshError;

/// One linear tetrahedron: four vertex indices, positively oriented.
pub type Tet4 = [u32; 4];

/// A validated tetrahedral mesh in its rest (neutral) configuration.
///
/// Units: metres. Never mutated by a simulation step; deformed positions live in
/// the solver state.
#[derive(Clone, Debug)]
pub struct Tet4Mesh {
    /// (n_vertices) rest positions, metres.
    pub vertices: Vec<Vector3<f64>>,
    /// (n_tets) vertex indices, positively oriented.
    pub tets: Vec<Tet4>,
    /// (n_tets) inverse rest shape matrices $D_m^{-1}$, 1/metres.
    pub dm_inv: Vec<Matrix3<f64>>,
    /// (n_tets) rest volumes, cubic metres.
    pub volumes: Vec<f64>,
}

/// What validation found that is not an error.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshReport {
    /// Vertices referenced by no tet (they get no stiffness: a warning).
    pub unused_vertices: Vec<usize>,
    /// Number of connected pieces (tets connected through shared vertices).
    pub components: usize,
    /// Number of face-connected pieces (tets connected through shared
    /// faces, [`super::topology::face_components`]): more than `components`
    /// when pieces hang on the rest by an edge or a vertex.
    pub face_components: usize,
    /// Smallest rest tet volume, cubic metres.
    pub min_volume: f64,
    /// Largest rest tet volume, cubic metres.
    pub max_volume: f64,
}

impl MeshReport {
    /// Human-readable warnings (unused vertices, disconnected pieces).
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        if !self.unused_vertices.is_empty() {
            w.push(format!(
                "{} unused vertices (first: {})",
                self.unused_vertices.len(),
                self.unused_vertices[0]
            ));
        }
        if self.components > 1 {
            w.push(format!("mesh has {} disconnected pieces", self.components));
        }
        if self.face_components > self.components {
            w.push(format!(
                "{} pieces joined to the rest only at an edge or a vertex (they turn freely unless tied, as the hand body ties them)",
                self.face_components - self.components
            ));
        }
        w
    }
}

/// Relative volume below which a tet counts as degenerate: $|6V| \le \epsilon\, \ell_{max}^3$.
pub const DEGENERATE_RELATIVE_VOLUME: f64 = 1e-12;

/// Shape matrix $[x_1 - x_0, x_2 - x_0, x_3 - x_0]$ of a tet.
#[inline]
pub fn shape_matrix(x: &[Vector3<f64>], tet: &Tet4) -> Matrix3<f64> {
    let x0 = x[tet[0] as usize];
    Matrix3::from_columns(&[
        x[tet[1] as usize] - x0,
        x[tet[2] as usize] - x0,
        x[tet[3] as usize] - x0,
    ])
}

/// Signed volume of a tet in configuration `x`.
#[inline]
pub fn signed_volume(x: &[Vector3<f64>], tet: &Tet4) -> f64 {
    shape_matrix(x, tet).determinant() / 6.0
}

impl Tet4Mesh {
    /// Builds and validates a mesh. Fails on out-of-range indices, repeated
    /// vertices within a tet, non-finite coordinates, and degenerate or inverted
    /// rest tets; see [`Tet4Mesh::check`] for what is reported without failing.
    pub fn new(vertices: Vec<Vector3<f64>>, tets: Vec<Tet4>) -> Result<Self, MeshError> {
        Self::check(&vertices, &tets)?;
        let mut dm_inv = Vec::with_capacity(tets.len());
        let mut volumes = Vec::with_capacity(tets.len());
        for tet in &tets {
            let dm = shape_matrix(&vertices, tet);
            volumes.push(dm.determinant() / 6.0);
            // check() guarantees det > 0, so the inverse exists.
            dm_inv.push(dm.try_inverse().unwrap_or_else(Matrix3::zeros));
        }
        Ok(Self {
            vertices,
            tets,
            dm_inv,
            volumes,
        })
    }

    /// Validates vertices and tets without building a mesh; returns what is
    /// worth a warning.
    pub fn check(vertices: &[Vector3<f64>], tets: &[Tet4]) -> Result<MeshReport, MeshError> {
        if let Some((vertex, _)) = vertices
            .iter()
            .enumerate()
            .find(|(_, v)| !v.iter().all(|c| c.is_finite()))
        {
            return Err(MeshError::NonFiniteVertex { vertex });
        }
        if tets.is_empty() {
            return Err(MeshError::Empty);
        }
        let n = vertices.len();
        let mut used = vec![false; n];
        let (mut min_volume, mut max_volume) = (f64::INFINITY, 0.0f64);
        for (t, tet) in tets.iter().enumerate() {
            for &v in tet {
                if v as usize >= n {
                    return Err(MeshError::IndexOutOfRange {
                        tet: t,
                        vertex: v as usize,
                        n_vertices: n,
                    });
                }
                used[v as usize] = true;
            }
            for a in 0..4 {
                for b in a + 1..4 {
                    if tet[a] == tet[b] {
                        return Err(MeshError::RepeatedVertex {
                            tet: t,
                            vertex: tet[a] as usize,
                        });
                    }
                }
            }
            let volume = signed_volume(vertices, tet);
            let longest = longest_edge(vertices, tet);
            if volume.abs() * 6.0 <= DEGENERATE_RELATIVE_VOLUME * longest.powi(3) {
                return Err(MeshError::DegenerateTet { tet: t, volume });
            }
            if volume < 0.0 {
                return Err(MeshError::InvertedTet { tet: t, volume });
            }
            min_volume = min_volume.min(volume);
            max_volume = max_volume.max(volume);
        }
        let unused_vertices = (0..n).filter(|&v| !used[v]).collect();
        Ok(MeshReport {
            unused_vertices,
            components: super::topology::count_components(n, tets),
            face_components: super::topology::face_components(tets)
                .into_iter()
                .max()
                .map_or(0, |l| l + 1),
            min_volume,
            max_volume,
        })
    }

    /// Number of vertices.
    pub fn n_vertices(&self) -> usize {
        self.vertices.len()
    }

    /// Number of tets.
    pub fn n_tets(&self) -> usize {
        self.tets.len()
    }

    /// Total rest volume, cubic metres.
    pub fn total_volume(&self) -> f64 {
        self.volumes.iter().sum()
    }

    /// Validation report of this (already valid) mesh.
    pub fn report(&self) -> MeshReport {
        Self::check(&self.vertices, &self.tets).unwrap_or_default()
    }

    /// Positions as a flat vector `[x0, y0, z0, x1, ...]` (length 3·n_vertices).
    pub fn flat_positions(&self) -> Vec<f64> {
        self.vertices.iter().flat_map(|v| [v.x, v.y, v.z]).collect()
    }

    /// Rest centroid of tet `t`, m.
    pub fn centroid(&self, t: usize) -> Vector3<f64> {
        self.tets[t]
            .iter()
            .map(|&v| self.vertices[v as usize])
            .sum::<Vector3<f64>>()
            / 4.0
    }

    /// Axis-aligned bounding box (min, max).
    pub fn bounding_box(&self) -> (Vector3<f64>, Vector3<f64>) {
        bounding_box(&self.vertices)
    }
}

/// Axis-aligned bounding box (min, max) of a point set.
pub fn bounding_box(points: &[Vector3<f64>]) -> (Vector3<f64>, Vector3<f64>) {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for p in points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    (lo, hi)
}

fn longest_edge(x: &[Vector3<f64>], tet: &Tet4) -> f64 {
    let mut l: f64 = 0.0;
    for a in 0..4 {
        for b in a + 1..4 {
            l = l.max((x[tet[a] as usize] - x[tet[b] as usize]).norm());
        }
    }
    l
}
