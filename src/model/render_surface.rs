//! The skin's render surface: a finer triangle surface embedded in the
//! envelope's tet mesh (manifest: the envelope organ's `render_surface`
//! entry, [`super::manifest::RenderSurfaceEntry`]).
//!
//! The simulation mesh of the fat/skin envelope is coarse (level 0: a
//! 6.5 mm lattice), and its boundary misses features thinner than a cell:
//! at rest it lies 0.69 mm from the level-1 surface on average and up to
//! 13.5 mm at the fingertips. The render surface is the envelope's boundary
//! meshed one level finer — the resolution of the scans, i.e. the skin of
//! the neutral-pose scan — and each of its vertices $p$ is carried by one
//! tet $t$ of the simulation mesh: with barycentric weights $w$ and a rest
//! offset $d$,
//! $$p(x) = \sum_{i=0}^{3} w_i\, x_{t_i} + R_t(x)\, d,\qquad \sum_i w_i = 1,\ w_i \ge 0,$$
//! where $R_t$ is the rotation of the tet's deformation gradient
//! $F_t = D_s D_m^{-1} = R_t S_t$ (polar decomposition, from the
//! rotation-variant SVD). A vertex inside the mesh takes the tet it is
//! deepest in ([`crate::fem::locate::TetLocator`]) and $d = 0$: it moves
//! with the tet affinely. A vertex outside (where the coarse boundary cuts
//! below the finer surface) takes the closest point $q$ of the mesh's
//! boundary, the boundary tet of that face with $q$'s weights, and the rest
//! offset $d = p - q$, which then turns with the tet but does not stretch
//! with it (an affine extrapolation would amplify the tet's stretch by the
//! distance, up to 13 mm at level 0). Either way the carrier must be
//! reached through the tissue: the segment from $p$ to the tet's centroid,
//! or to $q$, has to stay inside the finer volume that the surface bounds
//! ([`EmbeddedSurface::embed_within`]), else the next closest boundary
//! point is taken; where two fingers almost touch, the closest point of the
//! coarse mesh may lie on the neighbour finger, across the gap. At rest
//! $p(X) = p$ exactly. Posed, the bones take a share of a vertex outside
//! the mesh, the more the less tissue the mesh has under it
//! ([`super::render_carry`], [`EmbeddedSurface::posed_positions_in`]). This is
//! the embedding of a render mesh in a simulation cage (e.g. Sifakis and
//! Barbič 2012, §7), with rigid offsets for the part outside the cage.
//!
//! ```text
//! organs/<envelope>/render_surface.obj     rest render surface (m), outward triangles
//! organs/<envelope>/render_tets.npy        (n,) uint32 carrying tet of each vertex (the organ's tet order)
//! organs/<envelope>/render_weights.npy     (n, 4) float64 barycentric weights, rows sum to 1
//! organs/<envelope>/render_offsets.npy     (n, 3) float64 rest offsets d (m; 0 inside the mesh)
//! ```
//!
//! Loading checks that the four agree in length, the tets exist, the
//! weights are finite, within [0, 1] (to 1e-9) and sum to 1 (within 1e-9),
//! and the offsets are finite and shorter than [`MAX_OFFSET`].
//!
//! # References
//! - Sifakis, E., Barbič, J. (2012). FEM simulation of 3D deformable solids: a practitioner's guide to theory, discretization and model reduction. SIGGRAPH course notes.

use std::path::Path;

use nalgebra::{Isometry3, Vector3};

use super::error::AssetError;
use super::manifest::RenderSurfaceEntry;
use super::render_carry::BoneCarry;
use super::{TriSurface, read_npy_matrix, read_obj, write_npy, write_obj};
use crate::fem::Tet4Mesh;
use crate::fem::locate::TetLocator;
use crate::fem::mesh::shape_matrix;
use crate::fem::svd3::rotation_variant_svd;
use crate::fem::topology::boundary_faces_with_tets;
use crate::geometry::closest_on_triangle;
use crate::skeleton::HandSkeleton;

/// The longest rest offset a stored embedding may have, m (one that long
/// is a broken embedding, not a thin feature). 5 cm.
pub const MAX_OFFSET: f64 = 0.05;

/// Spacing of the samples along a carrying segment tested by
/// [`EmbeddedSurface::embed_within`], m.
pub const SEGMENT_STEP: f64 = 0.25e-3;

/// A triangle surface carried by a tet mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct EmbeddedSurface {
    /// Rest surface (vertices in the mesh's rest frame, outward triangles).
    pub surface: TriSurface,
    /// (n_vertices) the carrying tet of each surface vertex.
    pub tets: Vec<u32>,
    /// (n_vertices) its barycentric weights in that tet.
    pub weights: Vec<[f64; 4]>,
    /// (n_vertices) rest offsets from the weighted point, m (zero inside the mesh).
    pub offsets: Vec<Vector3<f64>>,
    /// The bones' share in carrying the vertices outside the mesh
    /// ([`super::render_carry`]; `None`: the mesh alone carries them).
    /// Derived from the offsets and the skeleton, not stored.
    pub bones: Option<BoneCarry>,
}

impl EmbeddedSurface {
    /// Embeds `surface` in `mesh` (module docs), every vertex by the tet it
    /// lies in or the closest boundary point of `mesh`.
    pub fn embed(mesh: &Tet4Mesh, surface: TriSurface) -> Self {
        Self::embed_within(mesh, surface, |_| true)
    }

    /// Embeds `surface`, the boundary of the volume that `inside` tells
    /// (e.g. the finer mesh the surface was taken from), in `mesh` (module
    /// docs), carrying each vertex $p$ only through that volume: the tet it
    /// lies in is taken when the segment from $p$ to the tet's centroid stays
    /// inside, else the closest boundary point $q$ of `mesh` whose segment
    /// $pq$ stays inside (sampled every [`SEGMENT_STEP`]; the closest point
    /// when none does). Where two fingers almost touch, the coarse mesh can
    /// be closer to $p$ across the gap, on the neighbour finger: by the
    /// segment test $p$ is carried by its own finger.
    pub fn embed_within(mesh: &Tet4Mesh, surface: TriSurface, inside: impl Fn(&Vector3<f64>) -> bool) -> Self {
        let locator = TetLocator::new(&mesh.vertices, &mesh.tets);
        let faces = boundary_faces_with_tets(&mesh.tets);
        let v = |i: u32| &mesh.vertices[i as usize];
        let through = |a: &Vector3<f64>, b: &Vector3<f64>| {
            let n = ((b - a).norm() / SEGMENT_STEP).ceil() as usize;
            (1..n).all(|k| inside(&a.lerp(b, k as f64 / n as f64)))
        };
        let n = surface.vertices.len();
        let (mut tets, mut weights, mut offsets) =
            (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
        for p in &surface.vertices {
            let contained = locator.locate(&mesh.vertices, &mesh.tets, p, 1e-9).filter(|(t, _)| {
                let c = mesh.tets[*t].iter().map(|&i| v(i)).sum::<Vector3<f64>>() / 4.0;
                through(p, &c)
            });
            let (t, w, d) = match contained {
                Some((t, w)) => (t, w.map(|x| x.max(0.0)), Vector3::zeros()),
                None => {
                    let mut near: Vec<_> = faces
                        .iter()
                        .map(|(f, t)| (closest_on_triangle(p, v(f[0]), v(f[1]), v(f[2])), *f, *t))
                        .collect();
                    near.sort_by(|a, b| (a.0.0 - p).norm_squared().total_cmp(&(b.0.0 - p).norm_squared()));
                    let (q, f, t) = near
                        .iter()
                        .find(|(q, _, _)| through(p, &q.0))
                        .or(near.first())
                        .copied()
                        .expect("a tet mesh has boundary faces");
                    // the face's barycentric weights on the tet's own vertices
                    let mut w = [0.0; 4];
                    for (k, &fv) in f.iter().enumerate() {
                        if let Some(i) = mesh.tets[t].iter().position(|&tv| tv == fv) {
                            w[i] += q.1[k];
                        }
                    }
                    (t, w, p - q.0)
                }
            };
            // renormalized, so a row sums to 1 to rounding
            let sum: f64 = w.iter().sum();
            tets.push(t as u32);
            weights.push(w.map(|x| x / sum));
            offsets.push(d);
        }
        Self {
            surface,
            tets,
            weights,
            offsets,
            bones: None,
        }
    }

    /// The same embedding with the vertices outside the mesh carried partly
    /// by the bones of `skeleton` ([`super::render_carry`]).
    pub fn with_bones(mut self, skeleton: &HandSkeleton) -> Self {
        self.bones = Some(BoneCarry::new(&self.surface.vertices, &self.offsets, skeleton));
        self
    }

    /// Number of surface vertices.
    pub fn n_vertices(&self) -> usize {
        self.tets.len()
    }

    /// The surface vertices at positions `x` of the carrying mesh (the
    /// organ's own vertex numbering).
    pub fn positions(&self, x: &[Vector3<f64>], mesh: &Tet4Mesh) -> Vec<Vector3<f64>> {
        self.positions_in(x, mesh, 0)
    }

    /// The surface vertices at positions `x` of a mesh that holds the
    /// carrying mesh's tets from tet `first_tet` on (e.g. a body that
    /// combines several organs).
    pub fn positions_in(&self, x: &[Vector3<f64>], mesh: &Tet4Mesh, first_tet: usize) -> Vec<Vector3<f64>> {
        self.tets
            .iter()
            .zip(&self.weights)
            .zip(&self.offsets)
            .map(|((&t, w), d)| {
                let t = first_tet + t as usize;
                let tet = &mesh.tets[t];
                let q: Vector3<f64> = (0..4).map(|i| x[tet[i] as usize] * w[i]).sum();
                if *d == Vector3::zeros() {
                    return q;
                }
                let f = shape_matrix(x, tet) * mesh.dm_inv[t];
                let (u, _, v) = rotation_variant_svd(&f);
                q + u * v.transpose() * d
            })
            .collect()
    }

    /// The surface vertices at positions `x` (as [`Self::positions_in`]) with
    /// the bones at posed transforms `bones` (hand from bone, the
    /// skeleton's order) taking their share of the vertices outside the
    /// mesh ([`super::render_carry`]; the mesh alone without
    /// [`Self::bones`], or when `bones` is not one transform per bone).
    pub fn posed_positions_in(
        &self,
        x: &[Vector3<f64>],
        mesh: &Tet4Mesh,
        first_tet: usize,
        bones: &[Isometry3<f64>],
    ) -> Vec<Vector3<f64>> {
        let mut p = self.positions_in(x, mesh, first_tet);
        if let Some(carry) = self
            .bones
            .as_ref()
            .filter(|c| c.n_bones() == bones.len() && c.len() == p.len())
        {
            carry.blend(&self.surface.vertices, bones, &mut p);
        }
        p
    }
}

/// Writes the render surface files into `dir/folder` and returns the entry.
pub(crate) fn save(dir: &Path, folder: &str, s: &EmbeddedSurface) -> Result<RenderSurfaceEntry, AssetError> {
    let entry = RenderSurfaceEntry {
        surface: format!("{folder}/render_surface.obj"),
        tets: format!("{folder}/render_tets.npy"),
        weights: format!("{folder}/render_weights.npy"),
        offsets: format!("{folder}/render_offsets.npy"),
    };
    write_obj(&dir.join(&entry.surface), &s.surface)?;
    write_npy(&dir.join(&entry.tets), &[s.tets.len()], &s.tets)?;
    let flat: Vec<f64> = s.weights.iter().flatten().copied().collect();
    write_npy(&dir.join(&entry.weights), &[s.weights.len(), 4], &flat)?;
    let flat: Vec<f64> = s.offsets.iter().flat_map(|d| [d.x, d.y, d.z]).collect();
    write_npy(&dir.join(&entry.offsets), &[s.offsets.len(), 3], &flat)?;
    Ok(entry)
}

/// Reads and validates the render surface of the organ with mesh `mesh`.
pub(crate) fn load(dir: &Path, entry: &RenderSurfaceEntry, mesh: &Tet4Mesh) -> Result<EmbeddedSurface, AssetError> {
    let invalid = |path: &Path, item: String, problem: String| AssetError::Invalid {
        path: path.to_path_buf(),
        item,
        problem,
    };
    let manifest = dir.join("manifest.json");
    let within =
        |rel: &str, what: &str| super::hand_entries::inside(dir, &manifest, &format!("render_surface.{what}"), rel);
    let spath = within(&entry.surface, "surface")?;
    let surface = read_obj(&spath)?;
    let n = surface.vertices.len();
    let tpath = within(&entry.tets, "tets")?;
    let (rows, tets) = read_npy_matrix::<u32>(&tpath, None)?;
    if rows != n {
        return Err(invalid(
            &tpath,
            "render_tets".into(),
            format!("{rows} tets for the {n} vertices of {}", entry.surface),
        ));
    }
    if let Some(v) = tets.iter().position(|&t| t as usize >= mesh.n_tets()) {
        return Err(invalid(
            &tpath,
            format!("vertex {v}"),
            format!("tet {} is past the organ's {} tets", tets[v], mesh.n_tets()),
        ));
    }
    let wpath = within(&entry.weights, "weights")?;
    let (rows, flat) = read_npy_matrix::<f64>(&wpath, Some(4))?;
    if rows != n {
        return Err(invalid(
            &wpath,
            "render_weights".into(),
            format!("{rows} rows for the {n} vertices of {}", entry.surface),
        ));
    }
    let mut weights = Vec::with_capacity(n);
    for (v, w) in flat.chunks_exact(4).enumerate() {
        let w = [w[0], w[1], w[2], w[3]];
        let sum: f64 = w.iter().sum();
        if w.iter().any(|x| !(-1e-9..=1.0 + 1e-9).contains(x)) || (sum - 1.0).abs() > 1e-9 {
            return Err(invalid(
                &wpath,
                format!("vertex {v}"),
                format!("weights {w:?} are not within [0, 1] or do not sum to 1"),
            ));
        }
        weights.push(w);
    }
    let opath = within(&entry.offsets, "offsets")?;
    let (rows, flat) = read_npy_matrix::<f64>(&opath, Some(3))?;
    if rows != n {
        return Err(invalid(
            &opath,
            "render_offsets".into(),
            format!("{rows} rows for the {n} vertices of {}", entry.surface),
        ));
    }
    let mut offsets = Vec::with_capacity(n);
    for (v, d) in flat.chunks_exact(3).enumerate() {
        let d = Vector3::new(d[0], d[1], d[2]);
        if !d.norm().is_finite() || d.norm() >= MAX_OFFSET {
            return Err(invalid(
                &opath,
                format!("vertex {v}"),
                format!(
                    "offset {:?} m is not finite or longer than {MAX_OFFSET} m",
                    d.as_slice()
                ),
            ));
        }
        offsets.push(d);
    }
    Ok(EmbeddedSurface {
        surface,
        tets,
        weights,
        offsets,
        bones: None,
    })
}
