//! What `handsim fit` writes for a shard (`--partial-out DIR`; several
//! shards may share DIR), merged by [`super::merge`]:
//! ```text
//! <organ>/<pose>.npy          (n_tets, 6) float32 fitted strains, the manifest's strain layout
//!                             (<pose>: the first example pose of the job's node)
//! <organ>/<pose>.json         JobRecord: the model fingerprint, the job's report or its failure
//! shard-<i>-of-<n>.json       ShardRecord, written last (the shard finished): the model
//!                             fingerprint, the whole selection, this shard's jobs, the
//!                             scan source and the settings
//! ```
//! The fingerprint ([`model_fingerprint`]) is a hash of what the strains
//! depend on, so that a merge can refuse outputs made for another model.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::error::FitJobError;
use super::plan::{FitJob, Shard};
use super::run::JobReport;
use crate::fem::PlasticStrain;
use crate::model::{AssetError, HandModel, write_json, write_npy};
use crate::skeleton::{Dof, NamedPose};

/// Format name of a job record.
pub const JOB_FORMAT: &str = "handsim-fit-job";
/// Format name of a shard record.
pub const SHARD_FORMAT: &str = "handsim-fit-shard";
/// Format name of `fit_report.json`.
pub const REPORT_FORMAT: &str = "handsim-fit-report";
/// Version of the three formats.
pub const FIT_FORMAT_VERSION: u32 = 1;

/// A job by name.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct JobName {
    /// Organ.
    pub organ: String,
    /// The example poses of its node.
    pub poses: Vec<String>,
}

impl From<&FitJob> for JobName {
    fn from(j: &FitJob) -> Self {
        Self {
            organ: j.organ_name.clone(),
            poses: j.pose_names.clone(),
        }
    }
}

impl std::fmt::Display for JobName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} @ {}", self.organ, self.poses.join("+"))
    }
}

/// `<organ>/<pose>.json` of a shard output.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JobRecord {
    /// [`JOB_FORMAT`].
    pub format: String,
    /// [`FIT_FORMAT_VERSION`].
    pub version: u32,
    /// [`model_fingerprint`] of the model fitted.
    pub model: String,
    /// The job.
    pub job: JobName,
    /// The strain file, relative to the output folder (absent if the job failed).
    pub strains: Option<String>,
    /// What the job did (absent if it failed).
    pub report: Option<JobReport>,
    /// Why it failed.
    pub failure: Option<String>,
}

/// `shard-<i>-of-<n>.json` of a shard output.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShardRecord {
    /// [`SHARD_FORMAT`].
    pub format: String,
    /// [`FIT_FORMAT_VERSION`].
    pub version: u32,
    /// [`model_fingerprint`] of the model fitted.
    pub model: String,
    /// 0-based shard index.
    pub index: usize,
    /// Shards in the split.
    pub count: usize,
    /// Every job of the selection (all shards), in order.
    pub selection: Vec<JobName>,
    /// This shard's jobs.
    pub jobs: Vec<JobName>,
    /// Where the scans came from.
    pub scans: String,
    /// The fit settings.
    pub settings: String,
    /// Rayon threads.
    pub threads: usize,
    /// Wall time of the shard, s.
    pub seconds: f64,
}

/// A job's outcome: its strains and report, or why it failed.
#[derive(Clone, Debug)]
pub struct FitOutcome {
    /// The job.
    pub job: FitJob,
    /// (n_tets) strains and the report, or the failure.
    pub result: Result<(Vec<PlasticStrain>, JobReport), String>,
}

impl FitOutcome {
    /// Outcomes of jobs run in this process.
    pub fn from_results(jobs: &[FitJob], results: Vec<Result<super::run::JobResult, FitJobError>>) -> Vec<FitOutcome> {
        jobs.iter()
            .zip(results)
            .map(|(job, r)| FitOutcome {
                job: job.clone(),
                result: r.map(|r| (r.strains, r.report)).map_err(|e| e.to_string()),
            })
            .collect()
    }
}

/// A hash (FNV-1a, 64 bit) of `model`'s organs (names, kinds, materials,
/// rest vertices, tets) and of its example poses `poses` (names, angles):
/// what a shard's strains depend on. Stable across builds and machines.
pub fn model_fingerprint(model: &HandModel, poses: &[NamedPose]) -> String {
    let mut h = Fnv(0xcbf2_9ce4_8422_2325);
    for o in &model.organs {
        h.bytes(o.name.as_bytes());
        h.bytes(format!("{:?}", o.kind).as_bytes());
        h.f64(o.material.lame.mu);
        h.f64(o.material.lame.lambda);
        for v in &o.mesh.vertices {
            h.f64(v.x);
            h.f64(v.y);
            h.f64(v.z);
        }
        for t in &o.mesh.tets {
            for i in t {
                h.bytes(&i.to_le_bytes());
            }
        }
    }
    for p in poses {
        h.bytes(p.name.as_bytes());
        for d in Dof::ALL {
            h.f64(p.pose.get(d));
        }
    }
    format!("fnv1a64:{:016x}", h.0)
}

struct Fnv(u64);

impl Fnv {
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
        // a separator, so that ("ab", "c") and ("a", "bc") differ
        self.0 ^= 0xff;
        self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
    }

    fn f64(&mut self, v: f64) {
        self.bytes(&v.to_bits().to_le_bytes());
    }
}

/// The strain file (relative), its path and the record's path of `job` in `dir`:
/// `<organ>/<first pose of the node>.npy` and `.json`.
pub(crate) fn job_paths(dir: &Path, job: &JobName) -> (String, PathBuf, PathBuf) {
    let first = job.poses.first().map_or("", String::as_str);
    let file = format!("{}/{first}.npy", job.organ);
    (
        file.clone(),
        dir.join(&file),
        dir.join(format!("{}/{first}.json", job.organ)),
    )
}

/// Writes the outcomes of shard `shard` of `plan` under `dir`, the shard
/// record last; returns the record's path.
pub fn write_shard(
    dir: &Path,
    shard: Shard,
    outcomes: &[FitOutcome],
    record: ShardRecord,
) -> Result<PathBuf, AssetError> {
    for o in outcomes {
        let name = JobName::from(&o.job);
        let (file, npy, json) = job_paths(dir, &name);
        let folder = npy.parent().expect("a file in a folder");
        std::fs::create_dir_all(folder).map_err(|source| AssetError::Io {
            path: folder.to_path_buf(),
            source,
        })?;
        let (strains, report, failure) = match &o.result {
            Ok((strains, report)) => {
                let flat: Vec<f32> = strains.iter().flat_map(|s| s.0).map(|v| v as f32).collect();
                write_npy(&npy, &[strains.len(), 6], &flat)?;
                (Some(file), Some(report.clone()), None)
            }
            Err(e) => (None, None, Some(e.clone())),
        };
        write_json(
            &json,
            &JobRecord {
                format: JOB_FORMAT.into(),
                version: FIT_FORMAT_VERSION,
                model: record.model.clone(),
                job: name,
                strains,
                report,
                failure,
            },
        )?;
    }
    let path = dir.join(format!("{}.json", shard.tag()));
    write_json(&path, &record)?;
    Ok(path)
}
