//! Meshing the procedural hand's organs at a level of detail.
//!
//! The envelope and the muscles are filled by isosurface stuffing
//! ([`crate::mesher::stuff`]) of their SDFs ([`super::organs`]) with a lattice
//! spacing per tissue. Tendon groups, 3–4.4 mm thick and 10–20 cm long, are
//! swept tubes along their centrelines ([`super::tube`]): a few cells across,
//! layers every few millimetres, which resolves them with a fraction of the
//! tets a lattice fine enough for their thickness would need, and gives them
//! explicit cross-section layers for the sheath constraints. A level may
//! grade the envelope ([`LevelOfDetail::envelope_min_edge`]): its stuffed
//! lattice refined by bisection at the skin around the joints.

use nalgebra::Vector3;
use rayon::prelude::*;

use super::organs::OrganSpec;
use super::tube;
use crate::fem::Tet4Mesh;
use crate::mesher::{BoxSdf, MeshQuality, MesherError, RefineSettings, Sdf, StuffingSettings, refine, stuff};
use crate::model::anatomy::OrganKind;

/// Mesh resolution per tissue.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LevelOfDetail {
    /// Envelope (fat/skin) lattice spacing, m.
    pub envelope: f64,
    /// Muscle lattice spacing, m.
    pub muscle: f64,
    /// Tendon layer spacing along the centreline, m.
    pub tendon: f64,
    /// Tendon cells across the cross-section.
    pub tendon_across: usize,
    /// The envelope's grading: its lattice is refined at the skin around the
    /// digits' joints ([`envelope_sizing`], [`crate::mesher::refine()`]) down
    /// to this edge length, m; `None` keeps the lattice.
    pub envelope_min_edge: Option<f64>,
}

/// How deep under the skin the graded envelope is finer, m.
pub const GRADED_DEPTH: f64 = 4.0e-3;

/// The graded envelope's wanted edge length at `p`, m: `min_edge` within
/// [`GRADED_DEPTH`] of the skin inside one of the organ's graded balls (the
/// digits' joints, where the skin wraps a flexed joint), the lattice spacing
/// `max_edge` elsewhere.
pub fn envelope_sizing(envelope: &OrganSpec, p: &Vector3<f64>, min_edge: f64, max_edge: f64) -> f64 {
    let near_joint = envelope.graded.iter().any(|(c, r)| (p - c).norm() < *r);
    if near_joint && -envelope.sdf.distance(p) < GRADED_DEPTH {
        min_edge
    } else {
        max_edge
    }
}

/// Highest level of detail offered by [`LevelOfDetail::level`].
pub const MAX_LEVEL: u8 = 3;

impl LevelOfDetail {
    /// Level 0 (coarsest: the shipped hand, for animation and tests) to
    /// [`MAX_LEVEL`] (finest). Level 0 meshes the fat at 7.5 mm (the bones
    /// are embedded in it, so its skin stays closed over tissue thinner than
    /// a cell, and the skin is drawn from the next level's surface), the
    /// muscles at 4.5 mm, tendons one cell across with 3 mm layers, short
    /// enough to wrap a flexed joint; from level 1 on each level divides the
    /// spacings by about 1.4 (about 2.5× the tets; measured with `cargo
    /// bench --bench organs`).
    pub fn level(n: u8) -> Option<Self> {
        if n > MAX_LEVEL {
            return None;
        }
        if n == 0 {
            return Some(Self {
                envelope: 7.5e-3,
                muscle: 4.5e-3,
                tendon: 3e-3,
                tendon_across: 1,
                envelope_min_edge: None,
            });
        }
        let f = std::f64::consts::SQRT_2.powi(1 - n as i32);
        Some(Self {
            envelope: 5e-3 * f,
            muscle: 3e-3 * f,
            tendon: 4e-3 * f,
            tendon_across: if n < 3 { 2 } else { 3 },
            envelope_min_edge: None,
        })
    }
}

/// An organ's tet mesh.
#[derive(Debug)]
pub struct OrganMesh {
    /// Its name.
    pub name: String,
    /// Its kind.
    pub kind: OrganKind,
    /// The mesh, neutral pose.
    pub mesh: Tet4Mesh,
    /// Element quality.
    pub quality: MeshQuality,
    /// Seconds the mesher took.
    pub seconds: f64,
}

/// Meshes every organ (in parallel, results in the order of `organs`).
pub fn mesh_organs(organs: &[OrganSpec], lod: &LevelOfDetail) -> Result<Vec<OrganMesh>, (String, MesherError)> {
    organs
        .par_iter()
        .map(|o| {
            let t = std::time::Instant::now();
            let (mesh, quality) = match (&o.tendon, o.kind) {
                (Some(tendon), OrganKind::Tendon) => {
                    let line: Vec<_> = tendon.centreline.iter().map(|p| p.0).collect();
                    let length: f64 = line.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
                    let along = (length / lod.tendon).ceil().max(1.0) as usize;
                    let grid = tube(&line, tendon.radius, lod.tendon_across, along)
                        .map_err(|e| (o.name.clone(), MesherError::from(e)))?;
                    let quality = MeshQuality::of(&grid.mesh);
                    (grid.mesh, quality)
                }
                _ => {
                    let spacing = if o.kind == OrganKind::Envelope {
                        lod.envelope
                    } else {
                        lod.muscle.min(o.feature_size)
                    };
                    let out =
                        stuff(&o.sdf, &StuffingSettings::with_spacing(spacing)).map_err(|e| (o.name.clone(), e))?;
                    let graded = match (o.kind, lod.envelope_min_edge) {
                        (OrganKind::Envelope, Some(min_edge)) => {
                            let size = |p: &Vector3<f64>| envelope_sizing(o, p, min_edge, spacing);
                            let (mesh, _) = refine(&out.mesh, &o.sdf, &size, &RefineSettings::default())
                                .map_err(|e| (o.name.clone(), e))?;
                            Some(mesh)
                        }
                        _ => None,
                    };
                    let kept = if o.kind == OrganKind::Muscle {
                        // cutting the bones out can split off a sliver: keep the main piece
                        Some(largest_piece(&out.mesh))
                    } else if !o.embedded.is_empty() {
                        Some(without_embedded(graded.as_ref().unwrap_or(&out.mesh), &o.embedded))
                    } else {
                        graded.map(Ok)
                    };
                    match kept.transpose().map_err(|e| (o.name.clone(), MesherError::from(e)))? {
                        Some(mesh) => {
                            let quality = MeshQuality::of(&mesh);
                            (mesh, quality)
                        }
                        None => (out.mesh, out.quality),
                    }
                }
            };
            Ok(OrganMesh {
                name: o.name.clone(),
                kind: o.kind,
                mesh,
                quality,
                seconds: t.elapsed().as_secs_f64(),
            })
        })
        .collect()
}

/// `mesh` without the tets whose four vertices all lie inside one of
/// `solids` (vertices renumbered in their original order).
pub fn without_embedded(mesh: &Tet4Mesh, solids: &[BoxSdf]) -> Result<Tet4Mesh, crate::fem::MeshError> {
    // per vertex, the solids it is inside, as a bit set (at most 64 solids are told apart)
    let inside: Vec<u64> = mesh
        .vertices
        .iter()
        .map(|p| {
            solids
                .iter()
                .take(64)
                .enumerate()
                .filter(|(_, s)| s.distance(p) < 0.0)
                .fold(0u64, |acc, (i, _)| acc | (1 << i))
        })
        .collect();
    let keep: Vec<bool> = mesh
        .tets
        .iter()
        .map(|t| t.iter().fold(u64::MAX, |acc, &v| acc & inside[v as usize]) == 0)
        .collect();
    sub_mesh(mesh, &keep)
}

/// The tets of `mesh` marked in `keep` and the vertices they use, renumbered
/// in their original order.
fn sub_mesh(mesh: &Tet4Mesh, keep: &[bool]) -> Result<Tet4Mesh, crate::fem::MeshError> {
    let mut used = vec![false; mesh.n_vertices()];
    for (t, _) in mesh.tets.iter().zip(keep).filter(|(_, k)| **k) {
        for &v in t {
            used[v as usize] = true;
        }
    }
    let mut index = vec![u32::MAX; mesh.n_vertices()];
    let mut vertices = Vec::new();
    for (v, p) in mesh.vertices.iter().enumerate() {
        if used[v] {
            index[v] = vertices.len() as u32;
            vertices.push(*p);
        }
    }
    let tets = mesh
        .tets
        .iter()
        .zip(keep)
        .filter(|(_, k)| **k)
        .map(|(t, _)| t.map(|v| index[v as usize]))
        .collect();
    Tet4Mesh::new(vertices, tets)
}

/// The connected piece of `mesh` with the most tets (the mesh itself when it
/// is one piece), vertices renumbered in their original order.
pub fn largest_piece(mesh: &Tet4Mesh) -> Result<Tet4Mesh, crate::fem::MeshError> {
    // one label per tet
    let label = crate::fem::topology::components(mesh.n_vertices(), &mesh.tets);
    let mut count = std::collections::BTreeMap::new();
    for &l in &label {
        *count.entry(l).or_insert(0usize) += 1;
    }
    if count.len() <= 1 {
        return Ok(mesh.clone());
    }
    let main = count
        .iter()
        .max_by_key(|(l, n)| (**n, std::cmp::Reverse(**l)))
        .map_or(0, |(l, _)| *l);
    let keep: Vec<bool> = label.iter().map(|&l| l == main).collect();
    sub_mesh(mesh, &keep)
}
