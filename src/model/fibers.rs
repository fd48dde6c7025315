//! Muscle fiber fields stored with the model (manifest: a muscle organ's
//! `fibers` entry, [`super::manifest::FiberEntry`]).
//!
//! A muscle's fiber field is the harmonic coordinate $u$ of a Laplace
//! equation between its origin ($u = 0$) and insertion ($u = 1$) and the
//! normalized gradient $f_t = \nabla u|_t / \|\nabla u|_t\|$ per tet
//! ([`crate::fibers`], after Saito et al. 2015 and the seed's
//! supplementary §1). Its *handle tets* span the contraction subspace
//! ([`crate::fibers::handles`], [`crate::fit::contraction::bbw`]). `handsim generate` writes
//! both for every muscle; `handsim fit` and the recordings (fiber arrows)
//! read them from the folder:
//!
//! ```text
//! organs/<muscle>/fiber_coordinate.npy  (n_vertices,) float64 Laplace value u
//! organs/<muscle>/fibers.npy            (n_tets, 3) float64 unit fiber per tet, origin -> insertion
//! manifest: organs[i].fibers.handles    tet indices of the handle tets (edit to override)
//! ```
//!
//! The handles in the manifest are the automatic choice (4, spread along the
//! fiber at equal volume shares) unless a user edits them: any list of tets
//! with pairwise disjoint vertex sets is accepted, and the fitter uses it.
//! Loading checks the shapes against the organ's mesh, that every value is
//! finite, that every fiber has unit length (within 1e-6) and the handles.

use std::path::Path;

use nalgebra::Vector3;

use super::error::AssetError;
use super::manifest::FiberEntry;
use super::{read_npy_matrix, write_npy};
use crate::fem::Tet4Mesh;

/// How far from unit length a stored fiber may be.
const UNIT_TOLERANCE: f64 = 1e-6;

/// A muscle's fiber field and handle tets, as stored with the model.
#[derive(Clone, Debug, PartialEq)]
pub struct MuscleFibers {
    /// (n_vertices) Laplace value $u$: 0 at the origin, 1 at the insertion.
    pub coordinate: Vec<f64>,
    /// (n_tets) unit fiber direction, from origin towards insertion.
    pub directions: Vec<Vector3<f64>>,
    /// Handle tets of the contraction subspace.
    pub handles: Vec<usize>,
}

/// Why a handle set is unusable.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum HandleError {
    /// No handles.
    #[error("no handles given")]
    Empty,
    /// A handle tet the mesh does not have.
    #[error("handle tet {tet} is out of range (the mesh has {n_tets} tets)")]
    OutOfRange {
        /// The tet.
        tet: usize,
        /// Tets in the mesh.
        n_tets: usize,
    },
    /// Two handles share a vertex, so their constraints (1 at one, 0 at the
    /// other) contradict.
    #[error("handle tets {a} and {b} share vertex {vertex}")]
    SharedVertex {
        /// First handle tet.
        a: usize,
        /// Second handle tet.
        b: usize,
        /// The shared vertex.
        vertex: usize,
    },
    /// Automatic selection found no tet for a quantile that shares no vertex
    /// with the handles before it.
    #[error("no handle tet found near Laplace-volume quantile {quantile:.3} that shares no vertex with the others")]
    NoCandidate {
        /// The quantile.
        quantile: f64,
    },
}

/// Checks a handle list: at least one, all in range, no two sharing a vertex
/// (which also rules out repeats).
pub fn check_handles(mesh: &Tet4Mesh, handles: &[usize]) -> Result<(), HandleError> {
    if handles.is_empty() {
        return Err(HandleError::Empty);
    }
    let n_tets = mesh.n_tets();
    if let Some(&tet) = handles.iter().find(|&&t| t >= n_tets) {
        return Err(HandleError::OutOfRange { tet, n_tets });
    }
    for (i, &a) in handles.iter().enumerate() {
        for &b in &handles[i + 1..] {
            if let Some(&vertex) = mesh.tets[a].iter().find(|v| mesh.tets[b].contains(v)) {
                return Err(HandleError::SharedVertex {
                    a,
                    b,
                    vertex: vertex as usize,
                });
            }
        }
    }
    Ok(())
}

/// Writes the fiber files of `organ` into `dir/folder` and returns the entry.
pub(crate) fn save(dir: &Path, folder: &str, fibers: &MuscleFibers) -> Result<FiberEntry, AssetError> {
    let entry = FiberEntry {
        coordinate: format!("{folder}/fiber_coordinate.npy"),
        directions: format!("{folder}/fibers.npy"),
        handles: fibers.handles.clone(),
    };
    write_npy(
        &dir.join(&entry.coordinate),
        &[fibers.coordinate.len()],
        &fibers.coordinate,
    )?;
    let flat: Vec<f64> = fibers.directions.iter().flat_map(|f| [f.x, f.y, f.z]).collect();
    write_npy(&dir.join(&entry.directions), &[fibers.directions.len(), 3], &flat)?;
    Ok(entry)
}

/// Reads and validates the fiber files of the organ with rest mesh `mesh`;
/// `manifest` and `item` name the manifest and the organ in errors.
pub(crate) fn load(
    dir: &Path,
    manifest: &Path,
    item: &str,
    entry: &FiberEntry,
    mesh: &Tet4Mesh,
) -> Result<MuscleFibers, AssetError> {
    let invalid = |path: &Path, item: &str, problem: String| AssetError::Invalid {
        path: path.to_path_buf(),
        item: item.to_string(),
        problem,
    };
    let non_finite = |path: &Path, item: &str, index: usize| AssetError::NonFinite {
        path: path.to_path_buf(),
        item: item.to_string(),
        index,
    };
    let cpath = super::hand_entries::inside(dir, manifest, &format!("{item}.fibers.coordinate"), &entry.coordinate)?;
    let (rows, coordinate) = read_npy_matrix::<f64>(&cpath, None)?;
    if rows != mesh.n_vertices() {
        return Err(invalid(
            &cpath,
            "fiber_coordinate",
            format!("{rows} values, the organ has {} vertices", mesh.n_vertices()),
        ));
    }
    if let Some(index) = coordinate.iter().position(|u| !u.is_finite()) {
        return Err(non_finite(&cpath, "fiber_coordinate", index));
    }
    let dpath = super::hand_entries::inside(dir, manifest, &format!("{item}.fibers.directions"), &entry.directions)?;
    let (rows, flat) = read_npy_matrix::<f64>(&dpath, Some(3))?;
    if rows != mesh.n_tets() {
        return Err(invalid(
            &dpath,
            "fibers",
            format!("{rows} rows, the organ has {} tets", mesh.n_tets()),
        ));
    }
    let mut directions = Vec::with_capacity(rows);
    for (t, c) in flat.chunks_exact(3).enumerate() {
        let f = Vector3::new(c[0], c[1], c[2]);
        if !(f.x.is_finite() && f.y.is_finite() && f.z.is_finite()) {
            return Err(non_finite(&dpath, "fiber", t));
        }
        if (f.norm() - 1.0).abs() > UNIT_TOLERANCE {
            return Err(invalid(
                &dpath,
                &format!("fiber of tet {t}"),
                format!("length {} is not 1", f.norm()),
            ));
        }
        directions.push(f);
    }
    check_handles(mesh, &entry.handles)
        .map_err(|e| invalid(manifest, &format!("{item}.fibers.handles"), e.to_string()))?;
    Ok(MuscleFibers {
        coordinate,
        directions,
        handles: entry.handles.clone(),
    })
}
