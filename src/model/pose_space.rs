//! The model's per-pose strain assets (manifest section `pose_space`, see
//! [`super::manifest`]): the example poses and, per organ, one plastic
//! strain field per example pose.
//!
//! Loading validates the section completely: the source and dtype names,
//! every example pose (unique name, every joint named once, known, finite
//! and within its limits), every organ (known, listed once) and every strain
//! file (one per example pose and no other, the organ's tet count of rows,
//! six columns, finite, positive definite). A failure is an [`AssetError`]
//! naming the file, the item and the problem.

use std::collections::BTreeMap;
use std::path::Path;

use super::error::AssetError;
use super::hand::Organ;
use super::manifest::{ExamplePoseEntry, OrganStrainsEntry, PoseSpaceEntry, StrainFileEntry};
use super::{read_npy_matrix, write_npy};
use crate::fem::PlasticStrain;
use crate::fem::spd::SpdError;
use crate::skeleton::{Dof, NamedPose, Pose};

/// Where a model's per-pose strains come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StrainOrigin {
    /// The synthetic ground truth at the example poses, evaluated on this
    /// mesh ([`crate::groundtruth`]); manifest `"ground-truth transfer"`.
    GroundTruthTransfer,
    /// Fitted to the scans by `handsim fit` ([`crate::fit`]); manifest `"fitted"`.
    Fitted,
}

impl StrainOrigin {
    /// Every origin.
    pub const ALL: [Self; 2] = [Self::GroundTruthTransfer, Self::Fitted];

    /// The manifest's name.
    pub fn name(self) -> &'static str {
        match self {
            Self::GroundTruthTransfer => "ground-truth transfer",
            Self::Fitted => "fitted",
        }
    }

    /// The origin of the manifest's name `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|o| o.name() == name)
    }
}

/// Element type of the strain files.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum StrainStorage {
    /// `float32`: half the size; strains are rounded to f32 before saving
    /// (relative error about 6e-8). The default.
    #[default]
    Float32,
    /// `float64`.
    Float64,
}

impl StrainStorage {
    /// The manifest's name (the NumPy dtype name).
    pub fn name(self) -> &'static str {
        match self {
            Self::Float32 => "float32",
            Self::Float64 => "float64",
        }
    }

    /// Rounds `strains` to this storage's precision, in place.
    pub fn round(self, strains: &mut [PlasticStrain]) {
        if self == Self::Float32 {
            for s in strains {
                s.0 = s.0.map(|v| v as f32 as f64);
            }
        }
    }
}

/// The pose space of a model: static data.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseSpaceAssets {
    /// Where the strains come from: the manifest's `source`, the origin of
    /// every field unless [`Self::field_origins`] says otherwise.
    pub origin: StrainOrigin,
    /// (n_organs, model order) per organ with strains: the origin of each
    /// example's field (a file whose origin differs from [`Self::origin`]
    /// carries its own `source` in the manifest); `None` where `strains` is
    /// `None`. Same shape as `strains`.
    pub field_origins: Vec<Option<Vec<StrainOrigin>>>,
    /// How the strain files store them.
    pub storage: StrainStorage,
    /// The example poses (unique names).
    pub examples: Vec<NamedPose>,
    /// (n_organs, model order) per organ: `None` when its strain is the
    /// identity in every example pose, else (n_examples) fields of (its
    /// n_tets) strains.
    pub strains: Vec<Option<Vec<Vec<PlasticStrain>>>>,
}

const LAYOUT: &str = "(n_tets, 6) per organ and example pose: [xx, yy, zz, xy, xz, yz] of the symmetric positive definite plastic strain F_p of each tet, in the organ's tet order";

impl PoseSpaceAssets {
    /// Example pose names.
    pub fn example_names(&self) -> Vec<&str> {
        self.examples.iter().map(|e| e.name.as_str()).collect()
    }

    /// Example poses.
    pub fn example_poses(&self) -> Vec<Pose> {
        self.examples.iter().map(|e| e.pose).collect()
    }

    /// Every tet's strain at example `example`, organ after organ in model
    /// order (the order of the combined body, `body::HandBody`): the
    /// stored field, or the identity for an organ without strains.
    /// `organs` gives each organ's tet count.
    pub fn example_strains(&self, organs: &[super::Organ], example: usize) -> Vec<PlasticStrain> {
        organs
            .iter()
            .zip(&self.strains)
            .flat_map(|(o, s)| match s {
                Some(fields) => fields[example].clone(),
                None => vec![PlasticStrain::IDENTITY; o.mesh.n_tets()],
            })
            .collect()
    }

    /// `origin` for every field of `strains` (the `field_origins` of assets
    /// whose strains all come from one place).
    pub fn uniform_origins(
        strains: &[Option<Vec<Vec<PlasticStrain>>>],
        origin: StrainOrigin,
    ) -> Vec<Option<Vec<StrainOrigin>>> {
        strains
            .iter()
            .map(|s| s.as_ref().map(|fields| vec![origin; fields.len()]))
            .collect()
    }

    /// Where the field of organ `organ` (model order) at example `example` comes
    /// from: [`Self::field_origins`], else [`Self::origin`].
    pub fn field_origin(&self, organ: usize, example: usize) -> StrainOrigin {
        self.field_origins
            .get(organ)
            .and_then(|o| o.as_ref())
            .and_then(|o| o.get(example))
            .copied()
            .unwrap_or(self.origin)
    }
}

/// Writes the strain files of `ps` under `dir` and returns the manifest section.
pub(crate) fn save(dir: &Path, ps: &PoseSpaceAssets, organs: &[Organ]) -> Result<PoseSpaceEntry, AssetError> {
    let manifest = dir.join("manifest.json");
    if ps.strains.len() != organs.len() {
        return Err(invalid(
            &manifest,
            "pose_space.strains",
            format!("{} organ entries for {} organs", ps.strains.len(), organs.len()),
        ));
    }
    let mut strains = Vec::new();
    for (o, (organ, fields)) in organs.iter().zip(&ps.strains).enumerate() {
        let Some(fields) = fields else { continue };
        let folder = format!("pose_space/{}", organ.name);
        std::fs::create_dir_all(dir.join(&folder)).map_err(|source| AssetError::Io {
            path: dir.join(&folder),
            source,
        })?;
        if fields.len() != ps.examples.len() {
            return Err(invalid(
                &manifest,
                &format!("pose_space.strains ({})", organ.name),
                format!("{} fields for {} example poses", fields.len(), ps.examples.len()),
            ));
        }
        let mut entries = Vec::new();
        for (k, (example, field)) in ps.examples.iter().zip(fields).enumerate() {
            let file = format!("{folder}/{}.npy", example.name);
            let path = dir.join(&file);
            let flat = field.iter().flat_map(|s| s.0);
            match ps.storage {
                StrainStorage::Float32 => {
                    write_npy(&path, &[field.len(), 6], &flat.map(|v| v as f32).collect::<Vec<_>>())?
                }
                StrainStorage::Float64 => write_npy(&path, &[field.len(), 6], &flat.collect::<Vec<_>>())?,
            }
            let origin = ps.field_origin(o, k);
            entries.push(StrainFileEntry {
                pose: example.name.clone(),
                file,
                source: (origin != ps.origin).then(|| origin.name().to_string()),
            });
        }
        strains.push(OrganStrainsEntry {
            organ: organ.name.clone(),
            fields: entries,
        });
    }
    Ok(PoseSpaceEntry {
        source: ps.origin.name().into(),
        strain_dtype: ps.storage.name().into(),
        strain_layout: LAYOUT.into(),
        unlisted_organs: "identity".into(),
        example_poses: ps
            .examples
            .iter()
            .map(|e| ExamplePoseEntry {
                name: e.name.clone(),
                angles: Dof::ALL.iter().map(|&d| (d.name(), e.pose.get(d))).collect(),
            })
            .collect(),
        strains,
    })
}

/// Reads and validates the section `e` of the manifest `manifest` in `dir`
/// for the model's `organs`.
pub(crate) fn load(
    dir: &Path,
    manifest: &Path,
    e: &PoseSpaceEntry,
    organs: &[Organ],
) -> Result<PoseSpaceAssets, AssetError> {
    let origin = parse_origin(manifest, "pose_space.source", &e.source)?;
    let storage = [StrainStorage::Float32, StrainStorage::Float64]
        .into_iter()
        .find(|s| s.name() == e.strain_dtype)
        .ok_or_else(|| {
            invalid(
                manifest,
                "pose_space.strain_dtype",
                format!("unknown dtype '{}' (known: float32, float64)", e.strain_dtype),
            )
        })?;
    if e.unlisted_organs != "identity" {
        return Err(invalid(
            manifest,
            "pose_space.unlisted_organs",
            format!("must be 'identity', found '{}'", e.unlisted_organs),
        ));
    }
    if e.example_poses.is_empty() {
        return Err(invalid(manifest, "pose_space.example_poses", "no example poses".into()));
    }
    let mut examples: Vec<NamedPose> = Vec::with_capacity(e.example_poses.len());
    for (k, p) in e.example_poses.iter().enumerate() {
        let item = format!("pose_space.example_poses[{k}] ({})", p.name);
        if p.name.is_empty() || examples.iter().any(|x| x.name == p.name) {
            return Err(invalid(manifest, &item, "empty or duplicate pose name".into()));
        }
        examples.push(NamedPose {
            name: p.name.clone(),
            pose: pose_from_angles(manifest, &item, &p.angles)?,
        });
    }
    let mut strains: Vec<Option<Vec<Vec<PlasticStrain>>>> = vec![None; organs.len()];
    let mut field_origins: Vec<Option<Vec<StrainOrigin>>> = vec![None; organs.len()];
    for (i, s) in e.strains.iter().enumerate() {
        let item = format!("pose_space.strains[{i}] ({})", s.organ);
        let o = organs
            .iter()
            .position(|o| o.name == s.organ)
            .ok_or_else(|| invalid(manifest, &item, format!("unknown organ '{}'", s.organ)))?;
        if strains[o].is_some() {
            return Err(invalid(manifest, &item, "organ listed twice".into()));
        }
        let mut files: Vec<Option<&str>> = vec![None; examples.len()];
        let mut origins = vec![origin; examples.len()];
        for f in &s.fields {
            let k = examples
                .iter()
                .position(|x| x.name == f.pose)
                .ok_or_else(|| invalid(manifest, &item, format!("unknown example pose '{}'", f.pose)))?;
            if files[k].replace(&f.file).is_some() {
                return Err(invalid(manifest, &item, format!("pose '{}' listed twice", f.pose)));
            }
            if let Some(source) = &f.source {
                origins[k] = parse_origin(manifest, &format!("{item}: source of pose '{}'", f.pose), source)?;
            }
        }
        let mut fields = Vec::with_capacity(examples.len());
        for (k, file) in files.iter().enumerate() {
            let file = file.ok_or_else(|| AssetError::Missing {
                path: manifest.to_path_buf(),
                item: format!("{item}: strain file for example pose '{}'", examples[k].name),
            })?;
            let path = super::hand_entries::inside(dir, manifest, &format!("{item}: strain file"), file)?;
            fields.push(read_strains(&path, storage, organs[o].mesh.n_tets())?);
        }
        strains[o] = Some(fields);
        field_origins[o] = Some(origins);
    }
    Ok(PoseSpaceAssets {
        origin,
        field_origins,
        storage,
        examples,
        strains,
    })
}

fn parse_origin(manifest: &Path, item: &str, name: &str) -> Result<StrainOrigin, AssetError> {
    StrainOrigin::from_name(name).ok_or_else(|| {
        invalid(
            manifest,
            item,
            format!("unknown source '{name}' (known: 'ground-truth transfer', 'fitted')"),
        )
    })
}

fn pose_from_angles(manifest: &Path, item: &str, angles: &BTreeMap<String, f64>) -> Result<Pose, AssetError> {
    let mut pose = Pose::default();
    for (name, &a) in angles {
        let dof = Dof::from_name(name).ok_or_else(|| invalid(manifest, item, format!("unknown joint '{name}'")))?;
        if !a.is_finite() {
            return Err(invalid(
                manifest,
                item,
                format!("joint '{name}' has a non-finite angle"),
            ));
        }
        let (lo, hi) = dof.limits();
        if !(lo - 1e-9..=hi + 1e-9).contains(&a) {
            return Err(invalid(
                manifest,
                item,
                format!(
                    "joint '{name}' at {:.2}° is outside its limits [{:.2}°, {:.2}°]",
                    a.to_degrees(),
                    lo.to_degrees(),
                    hi.to_degrees()
                ),
            ));
        }
        pose.set(dof, a);
    }
    if let Some(d) = Dof::ALL.iter().find(|d| !angles.contains_key(&d.name())) {
        return Err(AssetError::Missing {
            path: manifest.to_path_buf(),
            item: format!("{item}: angle of joint '{}'", d.name()),
        });
    }
    Ok(pose)
}

/// Reads an (n_tets, 6) strain file of element type `storage` and checks every row.
fn read_strains(path: &Path, storage: StrainStorage, n_tets: usize) -> Result<Vec<PlasticStrain>, AssetError> {
    let (rows, data): (usize, Vec<f64>) = match storage {
        StrainStorage::Float32 => {
            let (r, d) = read_npy_matrix::<f32>(path, Some(6))?;
            (r, d.into_iter().map(f64::from).collect())
        }
        StrainStorage::Float64 => read_npy_matrix::<f64>(path, Some(6))?,
    };
    if rows != n_tets {
        return Err(AssetError::Npy {
            path: path.to_path_buf(),
            problem: format!("strain array has {rows} rows, but the organ has {n_tets} tets"),
        });
    }
    let mut out = Vec::with_capacity(rows);
    for (t, row) in data.chunks_exact(6).enumerate() {
        let s = PlasticStrain([row[0], row[1], row[2], row[3], row[4], row[5]]);
        match s.validate() {
            Ok(()) => {
                if let Some(e) = s.beyond_stretch_bound() {
                    return Err(invalid(
                        path,
                        &format!("strain (tet {t})"),
                        format!(
                            "eigenvalues {:.3e}, {:.3e}, {:.3e}: a plastic stretch outside [1/{m}, {m}] (PlasticStrain::MAX_STRETCH) is no tissue",
                            e[0],
                            e[1],
                            e[2],
                            m = PlasticStrain::MAX_STRETCH
                        ),
                    ));
                }
                out.push(s)
            }
            Err(SpdError::NonFinite) => {
                return Err(AssetError::NonFinite {
                    path: path.to_path_buf(),
                    item: "strain (tet)".into(),
                    index: t,
                });
            }
            Err(SpdError::NotPositiveDefinite { min_eigenvalue }) => {
                return Err(AssetError::NotSpd {
                    path: path.to_path_buf(),
                    item: "strain (tet)".into(),
                    index: t,
                    min_eigenvalue,
                });
            }
        }
    }
    Ok(out)
}

fn invalid(path: &Path, item: &str, problem: String) -> AssetError {
    AssetError::Invalid {
        path: path.to_path_buf(),
        item: item.to_string(),
        problem,
    }
}
