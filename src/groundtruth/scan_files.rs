//! Scan folders on disk: the format `handsim scans` writes and `handsim fit
//! --scans` reads ([`ScanFolder`]).
//!
//! ```text
//! scans.json            index (ScanIndex): level of detail, frames, organs with
//!                       their vertex offsets, poses with their angles (radians),
//!                       files and solver reports
//! topology/<organ>.obj  each organ's boundary surface at rest: fixes the vertex
//!                       order and the triangles of the compact form
//! <pose>.npy            (n, 3) float32 posed surface vertices of every organ,
//!                       metres, hand frame, organs concatenated at their offsets
//! <pose>/<organ>.obj    instead of <pose>.npy with `--obj`: one posed surface per organ
//! ```
//!
//! A reader needs nothing else: the posed surface of an organ is its
//! topology's triangles on the rows `offset .. offset + vertices` of the
//! pose's array. [`ScanFolder::add`] writes one pose and rewrites the index
//! (through a temporary file and a rename, so an interrupted run leaves the
//! previous index), which is how `handsim fit` caches the scans it simulates.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::scans::{ScanReport, ScannedOrgan, save_scan_npy, save_scan_obj};
use crate::model::{AssetError, TriSurface, read_json, read_npy_matrix, read_obj, write_json};
use crate::skeleton::{Dof, NamedPose, Pose};

/// Format name of `scans.json`.
pub const SCAN_FORMAT: &str = "handsim-scans";
/// Version of `scans.json` this build writes and reads.
pub const SCAN_VERSION: u32 = 1;

/// `scans.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScanIndex {
    /// Always [`SCAN_FORMAT`].
    pub format: String,
    /// [`SCAN_VERSION`].
    pub version: u32,
    /// Level of detail of the reference simulation.
    pub level_of_detail: u8,
    /// Frames from the neutral pose to each scanned pose.
    pub frames: usize,
    /// Where the strains of the reference simulation come from (text).
    pub strains: String,
    /// What the surface files hold (text).
    pub surfaces: String,
    /// Organs in order, with their rows in the per-pose arrays.
    pub organs: Vec<ScanOrganEntry>,
    /// Scanned poses.
    pub poses: Vec<ScanPoseEntry>,
}

/// One organ of a scan folder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScanOrganEntry {
    /// Organ name.
    pub name: String,
    /// Its rest surface, relative to the folder.
    pub topology: String,
    /// First row of its vertices in a pose's array.
    pub offset: usize,
    /// Its surface vertices.
    pub vertices: usize,
}

/// One scanned pose.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScanPoseEntry {
    /// Pose name.
    pub name: String,
    /// `example` or `validation`.
    pub set: String,
    /// Every joint angle, radians.
    pub angles: BTreeMap<String, f64>,
    /// `<pose>.npy`, or the folder `<pose>` of OBJ surfaces.
    pub file: String,
    /// Newton iterations of the reference simulation over all frames.
    pub newton_iterations: usize,
    /// Whether its last frame converged.
    pub converged: bool,
    /// Its last residual (∞-norm), N.
    pub residual_inf: f64,
    /// Inverted tets at the end.
    pub inverted_tets: usize,
    /// Wall time, s.
    pub seconds: f64,
}

/// A cached scan's rest surface may differ from the hand's by this much, m
/// (the OBJ's printed precision), and still be the same hand's.
const STALE_REST_TOLERANCE: f64 = 1e-7;

/// A scan folder: its index and the organs' rest topology.
#[derive(Clone, Debug)]
pub struct ScanFolder {
    /// The folder.
    pub dir: PathBuf,
    /// `scans.json`.
    pub index: ScanIndex,
    /// Whether the poses are OBJ folders (else one npy per pose).
    pub obj: bool,
}

impl ScanFolder {
    /// A new, empty scan folder `dir` for organs with the rest surfaces
    /// `rest` (their topology is written now, unless `obj`).
    pub fn create(
        dir: &Path,
        level_of_detail: u8,
        frames: usize,
        rest: &[ScannedOrgan],
        obj: bool,
    ) -> Result<Self, AssetError> {
        let mut organs = Vec::with_capacity(rest.len());
        let mut offset = 0;
        for o in rest {
            organs.push(ScanOrganEntry {
                name: o.name.clone(),
                topology: format!("topology/{}.obj", o.name),
                offset,
                vertices: o.surface.vertices.len(),
            });
            offset += o.surface.vertices.len();
        }
        if obj {
            mkdir(dir)?;
        } else {
            save_scan_obj(&dir.join("topology"), rest)?;
        }
        let folder = Self {
            dir: dir.to_path_buf(),
            index: ScanIndex {
                format: SCAN_FORMAT.into(),
                version: SCAN_VERSION,
                level_of_detail,
                frames,
                strains: "ground truth (handsim::groundtruth), evaluated at every frame".into(),
                surfaces: if obj {
                    "<file>/<organ>.obj: posed surfaces, metres, hand frame".into()
                } else {
                    "<file>: (n, 3) float32 posed surface vertices, metres, hand frame, organs concatenated at their offsets in the vertex order of topology/<organ>.obj".into()
                },
                organs,
                poses: Vec::new(),
            },
            obj,
        };
        folder.write_index()?;
        Ok(folder)
    }

    /// Reads the index of the scan folder `dir` and checks it (format,
    /// version, organ offsets, unique pose names, known joints, finite angles).
    pub fn load(dir: &Path) -> Result<Self, AssetError> {
        let path = dir.join("scans.json");
        let index: ScanIndex = read_json(&path)?;
        if index.format != SCAN_FORMAT {
            return Err(invalid(
                &path,
                "format",
                format!("expected '{SCAN_FORMAT}', found '{}'", index.format),
            ));
        }
        if index.version != SCAN_VERSION {
            return Err(AssetError::Version {
                path,
                found: index.version.to_string(),
                supported: SCAN_VERSION.to_string(),
            });
        }
        let mut offset = 0;
        for (i, o) in index.organs.iter().enumerate() {
            if o.offset != offset {
                return Err(invalid(
                    &path,
                    &format!("organs[{i}] ({})", o.name),
                    format!("offset {} where the organs before end at {offset}", o.offset),
                ));
            }
            offset += o.vertices;
        }
        for (i, p) in index.poses.iter().enumerate() {
            let item = format!("poses[{i}] ({})", p.name);
            if index.poses[..i].iter().any(|q| q.name == p.name) {
                return Err(invalid(&path, &item, "pose listed twice".into()));
            }
            pose_from_angles(&path, &item, &p.angles)?;
        }
        let obj = index.surfaces.starts_with("<file>/");
        Ok(Self {
            dir: dir.to_path_buf(),
            index,
            obj,
        })
    }

    /// The folder's scan `dir` if it has an index, else a new empty one
    /// (as [`Self::create`]); an existing index must be of level
    /// `level_of_detail` and list the organs of `rest`.
    pub fn open_or_create(
        dir: &Path,
        level_of_detail: u8,
        frames: usize,
        rest: &[ScannedOrgan],
    ) -> Result<Self, AssetError> {
        if !dir.join("scans.json").exists() {
            return Self::create(dir, level_of_detail, frames, rest, false);
        }
        let folder = Self::load(dir)?;
        let path = dir.join("scans.json");
        if folder.index.level_of_detail != level_of_detail || folder.index.frames != frames {
            return Err(invalid(
                &path,
                "level_of_detail",
                format!(
                    "the cached scans are of level {} with {} frames, level {level_of_detail} with {frames} frames were asked for (remove the folder or pass another)",
                    folder.index.level_of_detail, folder.index.frames
                ),
            ));
        }
        let names: Vec<&str> = folder.index.organs.iter().map(|o| o.name.as_str()).collect();
        let wanted: Vec<&str> = rest.iter().map(|o| o.name.as_str()).collect();
        if names != wanted {
            return Err(invalid(&path, "organs", "the organs differ from the hand's".into()));
        }
        // the same hand: every organ's rest surface as the cache has it
        // (a cache made before the hand changed would fit stale targets)
        for (o, r) in folder.index.organs.iter().zip(rest) {
            let topology_path = dir.join(&o.topology);
            let stale = |what: String| {
                invalid(
                    &path,
                    "organs",
                    format!(
                        "the cached scans were made on another hand: organ '{}' {what} (remove the folder or pass another)",
                        o.name
                    ),
                )
            };
            if o.vertices != r.surface.vertices.len() {
                return Err(stale(format!(
                    "has {} rest surface vertices, the hand's has {}",
                    o.vertices,
                    r.surface.vertices.len()
                )));
            }
            if topology_path.exists() {
                let cached = read_obj(&topology_path)?;
                let moved = cached
                    .vertices
                    .iter()
                    .zip(&r.surface.vertices)
                    .map(|(a, b)| (a - b).norm())
                    .fold(0.0, f64::max);
                if cached.vertices.len() != r.surface.vertices.len() || moved > STALE_REST_TOLERANCE {
                    return Err(stale(format!("is {:.3} mm from the hand's at rest", moved * 1e3)));
                }
            }
        }
        Ok(folder)
    }

    /// The names of the scanned poses.
    pub fn pose_names(&self) -> Vec<&str> {
        self.index.poses.iter().map(|p| p.name.as_str()).collect()
    }

    /// The scanned pose `name`, `None` if the folder does not have it.
    pub fn entry(&self, name: &str) -> Option<&ScanPoseEntry> {
        self.index.poses.iter().find(|p| p.name == name)
    }

    /// Reads the scan of pose `name`: the pose and every organ's posed surface.
    pub fn read_pose(&self, name: &str) -> Result<(NamedPose, Vec<ScannedOrgan>), AssetError> {
        let index_path = self.dir.join("scans.json");
        let entry = self.entry(name).ok_or_else(|| AssetError::Missing {
            path: index_path.clone(),
            item: format!("scan of pose '{name}'"),
        })?;
        let pose = NamedPose::new(
            &entry.name,
            pose_from_angles(&index_path, &format!("pose '{name}'"), &entry.angles)?,
        );
        let mut organs = Vec::with_capacity(self.index.organs.len());
        if self.obj {
            for o in &self.index.organs {
                organs.push(ScannedOrgan {
                    name: o.name.clone(),
                    surface: read_obj(&self.dir.join(&entry.file).join(format!("{}.obj", o.name)))?,
                });
            }
            return Ok((pose, organs));
        }
        let path = self.dir.join(&entry.file);
        let (rows, data) = read_npy_matrix::<f32>(&path, Some(3))?;
        let total: usize = self.index.organs.iter().map(|o| o.vertices).sum();
        if rows != total {
            return Err(AssetError::Npy {
                path,
                problem: format!("{rows} rows, but the organs of scans.json have {total} surface vertices"),
            });
        }
        for o in &self.index.organs {
            let topology_path = self.dir.join(&o.topology);
            let topology = read_obj(&topology_path)?;
            if topology.vertices.len() != o.vertices {
                return Err(invalid(
                    &topology_path,
                    "vertices",
                    format!("{} vertices, scans.json says {}", topology.vertices.len(), o.vertices),
                ));
            }
            let rows = &data[3 * o.offset..3 * (o.offset + o.vertices)];
            if let Some(r) = rows.iter().position(|v| !v.is_finite()) {
                return Err(AssetError::NonFinite {
                    path: path.clone(),
                    item: "vertex (row)".into(),
                    index: o.offset + r / 3,
                });
            }
            organs.push(ScannedOrgan {
                name: o.name.clone(),
                surface: TriSurface {
                    vertices: rows
                        .chunks_exact(3)
                        .map(|p| nalgebra::Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64))
                        .collect(),
                    triangles: topology.triangles,
                },
            });
        }
        Ok((pose, organs))
    }

    /// Writes the scan `organs` of `pose` (from set `set`: `example` or
    /// `validation`; its simulation's `report`) and adds it to the index,
    /// replacing an entry of the same name.
    pub fn add(
        &mut self,
        set: &str,
        pose: &NamedPose,
        organs: &[ScannedOrgan],
        report: &ScanReport,
    ) -> Result<(), AssetError> {
        let index_path = self.dir.join("scans.json");
        let names: Vec<&str> = self.index.organs.iter().map(|o| o.name.as_str()).collect();
        if organs.iter().map(|o| o.name.as_str()).ne(names.iter().copied()) {
            return Err(invalid(
                &index_path,
                "organs",
                format!("the scan of '{}' has other organs than the folder", pose.name),
            ));
        }
        let file = if self.obj {
            save_scan_obj(&self.dir.join(&pose.name), organs)?;
            pose.name.clone()
        } else {
            let file = format!("{}.npy", pose.name);
            save_scan_npy(&self.dir.join(&file), organs)?;
            file
        };
        let entry = ScanPoseEntry {
            name: pose.name.clone(),
            set: set.into(),
            angles: Dof::ALL.iter().map(|d| (d.name(), pose.pose.get(*d))).collect(),
            file,
            newton_iterations: report.newton_iterations,
            converged: report.converged,
            residual_inf: report.residual_inf,
            inverted_tets: report.inverted_tets,
            seconds: report.seconds,
        };
        match self.index.poses.iter_mut().find(|p| p.name == pose.name) {
            Some(p) => *p = entry,
            None => self.index.poses.push(entry),
        }
        self.write_index()
    }

    /// Writes `scans.json` through a temporary file and a rename.
    fn write_index(&self) -> Result<(), AssetError> {
        let path = self.dir.join("scans.json");
        let tmp = self.dir.join(format!("scans.json.{}.tmp", std::process::id()));
        write_json(&tmp, &self.index)?;
        std::fs::rename(&tmp, &path).map_err(|source| AssetError::Io { path, source })
    }
}

fn mkdir(dir: &Path) -> Result<(), AssetError> {
    std::fs::create_dir_all(dir).map_err(|source| AssetError::Io {
        path: dir.to_path_buf(),
        source,
    })
}

fn pose_from_angles(path: &Path, item: &str, angles: &BTreeMap<String, f64>) -> Result<Pose, AssetError> {
    let mut pose = Pose::default();
    for (name, &a) in angles {
        let dof = Dof::from_name(name).ok_or_else(|| invalid(path, item, format!("unknown joint '{name}'")))?;
        if !a.is_finite() {
            return Err(invalid(path, item, format!("joint '{name}' has a non-finite angle")));
        }
        pose.set(dof, a);
    }
    Ok(pose)
}

fn invalid(path: &Path, item: &str, problem: String) -> AssetError {
    AssetError::Invalid {
        path: path.to_path_buf(),
        item: item.to_string(),
        problem,
    }
}
