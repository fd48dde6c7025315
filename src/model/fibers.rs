//! Muscle fiber fields stored with the model (manifest: a muscle organ's
//! `fibers` entry, [`super::manifest::FiberEntry`]).
//!
//! A muscle's fiber field is the harmonic coordinate $u$ of a Laplace
//! equation between its origin ($u = 0$) and insertion ($u = 1$) and the
//! normalized gradient $f_t = \nabla u|_t / \|\nabla u|_t\|$ per tet
//! ([`crate::fit::fiber`], after Saito et al. 2015 and the seed's
//! supplementary §1). Its *handle tets* span the contraction subspace
//! ([`crate::fit::handles`], [`crate::fit::bbw`]). `handsim generate` writes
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
use super::hand::Organ;
use super::manifest::FiberEntry;
use super::{read_npy_matrix, write_npy};
use crate::fem::Tet4Mesh;
use crate::fit::handles::{DEFAULT_HANDLES, automatic_handles, check_handles};
use crate::fit::{FiberField, MusclePoseSettings, SetupFailure, organ_fiber_field};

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

impl MuscleFibers {
    /// The fiber field of muscle `organ` with the fitter's default settings
    /// ([`MusclePoseSettings::default`]) and the automatic handles.
    pub fn compute(organ: &Organ) -> Result<Self, SetupFailure> {
        let field = organ_fiber_field(organ, &MusclePoseSettings::default().fiber)?;
        let handles = automatic_handles(&organ.mesh, &field, DEFAULT_HANDLES)?;
        Ok(Self {
            coordinate: field.coordinate,
            directions: field.fibers,
            handles,
        })
    }

    /// The fiber field with its frames (as [`crate::fit::fiber_field`]
    /// builds them from the same fibers).
    pub fn field(&self, mesh: &Tet4Mesh) -> FiberField {
        FiberField::from_parts(mesh, self.coordinate.clone(), self.directions.clone())
    }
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
    let cpath = dir.join(&entry.coordinate);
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
    let dpath = dir.join(&entry.directions);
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
