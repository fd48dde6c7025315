//! Merging shard outputs of `handsim fit` ([`super::output`]) and
//! writing fitted strains into a model's pose space.
//!
//! **Merge** ([`read_shards`]) reads the shard records of one or more folders
//! and checks, with a [`MergeError`] naming the file and the problem: that
//! there is one, that each was made for this model (its fingerprint,
//! [`model_fingerprint`]: a hash of the organs' meshes and materials and of
//! the example poses), that they agree on the split, the selection, the scans
//! and the settings, that every shard of the split is there once, that each
//! lists exactly its slice of the selection and no job twice, and that every
//! listed job has its files (the strains are validated as the model loader
//! validates them: rows, finite, SPD).
//!
//! **Applying** ([`apply_fits`]) writes each job's fitted field into the
//! model's pose space at every example pose of its node, with origin
//! [`StrainOrigin::Fitted`] (rounded to its storage);
//! fields of failed or unselected jobs keep what they had (and their origin),
//! and the section's `source` becomes `fitted` once every stored field is.

use std::path::{Path, PathBuf};

use super::error::MergeError;
use super::output::{
    FIT_FORMAT_VERSION, FitOutcome, JOB_FORMAT, JobName, JobRecord, SHARD_FORMAT, ShardRecord, job_paths,
    model_fingerprint,
};
use super::plan::{FitJob, Shard};
use crate::fem::PlasticStrain;
use crate::model::{AssetError, HandModel, PoseSpaceAssets, StrainOrigin, StrainStorage, read_json, read_npy_matrix};
use crate::skeleton::NamedPose;

/// What [`read_shards`] found besides the outcomes.
#[derive(Clone, Debug)]
pub struct MergedShards {
    /// The outcomes of every job of the selection, in selection order.
    pub outcomes: Vec<FitOutcome>,
    /// The shard records, by index.
    pub records: Vec<(PathBuf, ShardRecord)>,
}

/// Reads and checks the shard outputs in `dirs` for `model` (module docs).
pub fn read_shards(model: &HandModel, dirs: &[PathBuf]) -> Result<MergedShards, MergeError> {
    let poses = super::plan::model_example_poses(model);
    let fingerprint = model_fingerprint(model, &poses);
    let mut records: Vec<(PathBuf, ShardRecord)> = Vec::new();
    for dir in dirs {
        let entries = std::fs::read_dir(dir).map_err(|source| AssetError::Io {
            path: dir.clone(),
            source,
        })?;
        let mut paths: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with("shard-") && n.ends_with(".json"))
            })
            .collect();
        paths.sort();
        for path in paths {
            let record: ShardRecord = read_json(&path)?;
            check_format(&path, &record.format, SHARD_FORMAT, record.version)?;
            records.push((path, record));
        }
    }
    let Some((first_path, first)) = records.first().cloned() else {
        return Err(MergeError::NoShards { dirs: dirs.to_vec() });
    };
    let count = first.count;
    let mut by_index: Vec<Option<usize>> = vec![None; count];
    for (k, (path, r)) in records.iter().enumerate() {
        if r.model != fingerprint {
            return Err(MergeError::WrongModel {
                file: path.clone(),
                expected: fingerprint.clone(),
                found: r.model.clone(),
            });
        }
        let same = |item: &str, expected: String, found: String| {
            if expected == found {
                Ok(())
            } else {
                Err(MergeError::Inconsistent {
                    file: path.clone(),
                    item: item.into(),
                    expected,
                    found,
                })
            }
        };
        same("the number of shards", count.to_string(), r.count.to_string())?;
        same("the selection", summarize(&first.selection), summarize(&r.selection))?;
        if r.selection != first.selection {
            return Err(MergeError::Inconsistent {
                file: path.clone(),
                item: "the selection".into(),
                expected: format!("the selection of {}", first_path.display()),
                found: "another order or other jobs".into(),
            });
        }
        same("the scan source", first.scans.clone(), r.scans.clone())?;
        same("the settings", first.settings.clone(), r.settings.clone())?;
        if r.index >= count {
            return Err(MergeError::Inconsistent {
                file: path.clone(),
                item: "the shard index".into(),
                expected: format!("below {count}"),
                found: r.index.to_string(),
            });
        }
        if let Some(other) = by_index[r.index].replace(k) {
            return Err(MergeError::DuplicateShard {
                index: r.index,
                count,
                first: records[other].0.clone(),
                second: path.clone(),
            });
        }
    }
    if let Some(index) = by_index.iter().position(Option::is_none) {
        return Err(MergeError::MissingShard { index, count });
    }
    // every job once, each shard exactly its slice
    let selection = &first.selection;
    let mut owner: Vec<Option<usize>> = vec![None; selection.len()];
    for (path, r) in &records {
        let slice = &selection[Shard { index: r.index, count }.range(selection.len())];
        for job in &r.jobs {
            let Some(s) = selection.iter().position(|j| j == job) else {
                return Err(MergeError::UnexpectedJob {
                    job: job.to_string(),
                    file: path.clone(),
                    shard: format!("{}/{count}", r.index),
                });
            };
            if let Some(other) = owner[s].replace(r.index) {
                return Err(MergeError::DuplicateJob {
                    job: job.to_string(),
                    first: records[by_index[other].expect("every shard is there")].0.clone(),
                    second: path.clone(),
                });
            }
            if !slice.contains(job) {
                return Err(MergeError::UnexpectedJob {
                    job: job.to_string(),
                    file: path.clone(),
                    shard: format!("{}/{count}", r.index),
                });
            }
        }
        if let Some(job) = slice.iter().find(|j| !r.jobs.contains(j)) {
            return Err(MergeError::MissingJob {
                job: job.to_string(),
                file: path.clone(),
            });
        }
    }
    // the outcomes, in selection order
    let mut outcomes = Vec::with_capacity(selection.len());
    for (s, name) in selection.iter().enumerate() {
        let (path, _) = &records[by_index[owner[s].expect("checked above")].expect("every shard is there")];
        let dir = path.parent().expect("a file in a folder");
        let job = resolve(model, &poses, name, path)?;
        let (_, npy, json) = job_paths(dir, name);
        if !json.exists() {
            return Err(MergeError::MissingJob {
                job: name.to_string(),
                file: json,
            });
        }
        let record: JobRecord = read_json(&json)?;
        check_format(&json, &record.format, JOB_FORMAT, record.version)?;
        if record.model != fingerprint {
            return Err(MergeError::WrongModel {
                file: json,
                expected: fingerprint.clone(),
                found: record.model,
            });
        }
        if &record.job != name {
            return Err(MergeError::Inconsistent {
                file: json,
                item: "the job".into(),
                expected: name.to_string(),
                found: record.job.to_string(),
            });
        }
        let result = match (record.report, record.failure) {
            (Some(report), None) => {
                if !npy.exists() {
                    return Err(MergeError::MissingJob {
                        job: name.to_string(),
                        file: npy,
                    });
                }
                Ok((read_strains(&npy, model.organs[job.organ].mesh.n_tets())?, report))
            }
            (_, Some(failure)) => Err(failure),
            (None, None) => {
                return Err(MergeError::Asset(AssetError::Missing {
                    path: json,
                    item: "report or failure".into(),
                }));
            }
        };
        outcomes.push(FitOutcome { job, result });
    }
    records.sort_by_key(|(_, r)| r.index);
    Ok(MergedShards { outcomes, records })
}

fn summarize(jobs: &[JobName]) -> String {
    match (jobs.first(), jobs.last()) {
        (Some(a), Some(b)) => format!("{} jobs ({a} .. {b})", jobs.len()),
        _ => "no jobs".into(),
    }
}

fn check_format(path: &Path, format: &str, expected: &str, version: u32) -> Result<(), MergeError> {
    if format != expected {
        return Err(MergeError::Asset(AssetError::Invalid {
            path: path.to_path_buf(),
            item: "format".into(),
            problem: format!("expected '{expected}', found '{format}'"),
        }));
    }
    if version != FIT_FORMAT_VERSION {
        return Err(MergeError::Asset(AssetError::Version {
            path: path.to_path_buf(),
            found: version.to_string(),
            supported: FIT_FORMAT_VERSION.to_string(),
        }));
    }
    Ok(())
}

/// The job `name` of `model`.
fn resolve(model: &HandModel, poses: &[NamedPose], name: &JobName, file: &Path) -> Result<FitJob, MergeError> {
    let bad = |what: &str| MergeError::Inconsistent {
        file: file.to_path_buf(),
        item: format!("job {name}"),
        expected: format!("a {what} of the model"),
        found: "none of that name".into(),
    };
    Ok(FitJob {
        organ: model
            .organs
            .iter()
            .position(|o| o.name == name.organ)
            .ok_or_else(|| bad("organ"))?,
        organ_name: name.organ.clone(),
        poses: name
            .poses
            .iter()
            .map(|n| {
                poses
                    .iter()
                    .position(|p| &p.name == n)
                    .ok_or_else(|| bad("example pose"))
            })
            .collect::<Result<_, _>>()?,
        pose_names: name.poses.clone(),
    })
}

/// Reads an (n_tets, 6) float32 strain file and checks every row (finite, SPD).
fn read_strains(path: &Path, n_tets: usize) -> Result<Vec<PlasticStrain>, AssetError> {
    let (rows, data) = read_npy_matrix::<f32>(path, Some(6))?;
    if rows != n_tets {
        return Err(AssetError::Npy {
            path: path.to_path_buf(),
            problem: format!("strain array has {rows} rows, but the organ has {n_tets} tets"),
        });
    }
    data.chunks_exact(6)
        .enumerate()
        .map(|(t, r)| {
            let s = PlasticStrain(std::array::from_fn(|k| r[k] as f64));
            match s.validate() {
                Ok(()) => Ok(s),
                Err(crate::fem::spd::SpdError::NonFinite) => Err(AssetError::NonFinite {
                    path: path.to_path_buf(),
                    item: "strain (tet)".into(),
                    index: t,
                }),
                Err(crate::fem::spd::SpdError::NotPositiveDefinite { min_eigenvalue }) => Err(AssetError::NotSpd {
                    path: path.to_path_buf(),
                    item: "strain (tet)".into(),
                    index: t,
                    min_eigenvalue,
                }),
            }
        })
        .collect()
}

/// Writes the fitted fields of `outcomes` into `model`'s pose space (module
/// docs); a model without one gets one with the example poses `poses`,
/// which needs every example pose of each fitted organ.
pub fn apply_fits(model: &mut HandModel, poses: &[NamedPose], outcomes: &[FitOutcome]) -> Result<(), MergeError> {
    let n_organs = model.organs.len();
    if model.pose_space.is_none() {
        for o in outcomes {
            let complete = (0..poses.len()).all(|p| {
                outcomes
                    .iter()
                    .any(|x| x.job.organ == o.job.organ && x.job.poses.contains(&p) && x.result.is_ok())
            });
            if !complete {
                return Err(MergeError::PartialWithoutPoseSpace {
                    organ: o.job.organ_name.clone(),
                });
            }
        }
        model.pose_space = Some(PoseSpaceAssets {
            origin: StrainOrigin::Fitted,
            field_origins: vec![None; n_organs],
            storage: StrainStorage::Float32,
            examples: poses.to_vec(),
            strains: vec![None; n_organs],
        });
    }
    let ps = model.pose_space.as_mut().expect("set above");
    let n_examples = ps.examples.len();
    ps.strains.resize(n_organs, None);
    let section = ps.origin;
    ps.field_origins.resize(n_organs, None);
    for (o, origins) in ps.field_origins.iter_mut().enumerate() {
        if origins.is_none() {
            *origins = ps.strains[o].as_ref().map(|f| vec![section; f.len()]);
        }
    }
    for outcome in outcomes {
        let Ok((strains, _)) = &outcome.result else { continue };
        let o = outcome.job.organ;
        let n_tets = model.organs[o].mesh.n_tets();
        let fields = ps.strains[o].get_or_insert_with(|| vec![vec![PlasticStrain::IDENTITY; n_tets]; n_examples]);
        let origins = ps.field_origins[o].get_or_insert_with(|| vec![section; n_examples]);
        let mut s = strains.clone();
        ps.storage.round(&mut s);
        for &p in &outcome.job.poses {
            fields[p].clone_from(&s);
            origins[p] = StrainOrigin::Fitted;
        }
    }
    if ps
        .field_origins
        .iter()
        .flatten()
        .flatten()
        .all(|&o| o == StrainOrigin::Fitted)
    {
        ps.origin = StrainOrigin::Fitted;
    }
    Ok(())
}
