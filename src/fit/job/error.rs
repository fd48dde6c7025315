//! Errors of `handsim fit`'s jobs ([`super::plan`], [`super::run`]) and of
//! merging shard outputs ([`super::output`]): each names the job, the file
//! and the problem.

use std::path::PathBuf;

use crate::fibers::FiberError;
use crate::fit::error::{BbwError, ContractionError, StrainFitError};
use crate::groundtruth::{GroundTruthError, ScanError};
use crate::model::AssetError;
use crate::model::fibers::HandleError;
use crate::procedural::GenerateError;

/// Why a muscle's fiber field or contraction basis could not be built.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum SetupFailure {
    /// The muscle's fiber field (the frames of its contraction).
    #[error("fiber field: {0}")]
    Fiber(#[from] FiberError),
    /// Its handle tets.
    #[error("handles: {0}")]
    Handles(#[from] HandleError),
    /// Its contraction basis.
    #[error("bounded biharmonic weights: {0}")]
    Bbw(#[from] BbwError),
}

/// Why one (organ, pose) fit failed.
#[derive(Debug, thiserror::Error)]
pub enum JobFailure {
    /// The muscle's fiber field or contraction basis.
    #[error(transparent)]
    Setup(#[from] SetupFailure),
    /// The Eq. 2 posed attachments.
    #[error("Eq. 2 attachments: {0}")]
    Attachments(#[from] FiberError),
    /// The Eq. 2 initial guess.
    #[error("Eq. 2 initial guess: {0}")]
    Contraction(#[from] ContractionError),
    /// The strain fit (or its scene, or its start).
    #[error("strain fit: {0}")]
    StrainFit(#[from] StrainFitError),
    /// The poses of a node move the muscle's ties differently, so one
    /// scene cannot stand for all of them.
    #[error(
        "example poses '{first}' and '{other}' place the muscle's ties {distance:.3e} m apart: they cannot share one fit"
    )]
    NodeScenesDiffer {
        /// The node's first pose.
        first: String,
        /// The pose that differs.
        other: String,
        /// The largest distance between the two poses' tie targets, m.
        distance: f64,
    },
}

/// Why `handsim fit` could not plan or run its jobs.
#[derive(Debug, thiserror::Error)]
pub enum FitJobError {
    /// `--organ` names no organ of the model.
    #[error("no organ '{name}' in the model (organs: {})", known.join(", "))]
    UnknownOrgan {
        /// The name given.
        name: String,
        /// The model's organs.
        known: Vec<String>,
    },
    /// `--organ` names an organ that is not fitted.
    #[error("organ '{organ}' is a {kind}: only muscles are fitted (the ground truth is the identity elsewhere)")]
    NotFitted {
        /// The organ.
        organ: String,
        /// Its kind.
        kind: String,
    },
    /// `--pose` names no example pose of the model.
    #[error("no example pose '{name}' in the model (example poses: {})", known.join(", "))]
    UnknownPose {
        /// The name given.
        name: String,
        /// The model's example poses.
        known: Vec<String>,
    },
    /// `--shard` is not `i/n` with `0 <= i < n`.
    #[error("bad shard {0}")]
    BadShard(String),
    /// A scan folder lacks a pose the jobs need.
    #[error("{}: no scan of example pose '{pose}' (it has: {})", dir.display(), has.join(", "))]
    MissingScan {
        /// The pose.
        pose: String,
        /// The scan folder.
        dir: PathBuf,
        /// The poses it has.
        has: Vec<String>,
    },
    /// A scan lacks an organ the jobs fit.
    #[error("{}: the scan of pose '{pose}' has no organ '{organ}'", dir.display())]
    MissingScanOrgan {
        /// The organ.
        organ: String,
        /// The pose.
        pose: String,
        /// Where the scans come from.
        dir: PathBuf,
    },
    /// A scan pose has other joint angles than the model's example pose of that name.
    #[error("{}: the scan of pose '{pose}' has joint '{joint}' at {scan:.6} rad, the model's example pose at {model:.6} rad", dir.display())]
    ScanPoseMismatch {
        /// The pose.
        pose: String,
        /// The first joint that differs.
        joint: String,
        /// Its angle in the scan, rad.
        scan: f64,
        /// Its angle in the model, rad.
        model: f64,
        /// The scan folder.
        dir: PathBuf,
    },
    /// The scans cannot be simulated for this model.
    #[error("cannot simulate scans for this model: {0} (pass --scans DIR with scans made by `handsim scans`)")]
    NoScanModel(String),
    /// The finer hand of the simulated scans could not be generated.
    #[error("the hand of the scans: {0}")]
    Generate(#[from] GenerateError),
    /// Its ground truth could not be built.
    #[error("the ground truth of the scans: {0}")]
    GroundTruth(#[from] GroundTruthError),
    /// A scan simulation failed.
    #[error(transparent)]
    Scan(#[from] ScanError),
    /// A file could not be read or written.
    #[error(transparent)]
    Asset(#[from] AssetError),
    /// A job failed.
    #[error("job {job}: {source}")]
    Job {
        /// `organ @ pose`.
        job: String,
        /// Why.
        #[source]
        source: JobFailure,
    },
    /// Merging failed.
    #[error(transparent)]
    Merge(#[from] MergeError),
    /// The pose-space nodes of a muscle could not be found.
    #[error("pose-space nodes: {0}")]
    PoseSpace(#[from] crate::posespace::PoseSpaceError),
}

/// Why shard outputs could not be merged.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    /// No shard record in the folders.
    #[error("no shard record (shard-<i>-of-<n>.json) in {}", dirs.iter().map(|d| d.display().to_string()).collect::<Vec<_>>().join(", "))]
    NoShards {
        /// The folders searched.
        dirs: Vec<PathBuf>,
    },
    /// A record was made for another model.
    #[error("{}: made for another model (fingerprint {found}, this model's is {expected})", file.display())]
    WrongModel {
        /// The record.
        file: PathBuf,
        /// This model's fingerprint.
        expected: String,
        /// The record's.
        found: String,
    },
    /// A record disagrees with the first shard's.
    #[error("{}: {item} is {found}, the other shards have {expected}", file.display())]
    Inconsistent {
        /// The record.
        file: PathBuf,
        /// What differs.
        item: String,
        /// The first shard's value.
        expected: String,
        /// This record's value.
        found: String,
    },
    /// A shard of the split has no record.
    #[error("shard {index}/{count} is missing (no shard-{index}-of-{count}.json in the merged folders)")]
    MissingShard {
        /// Its index.
        index: usize,
        /// Shards in the split.
        count: usize,
    },
    /// Two records of the same shard.
    #[error("shard {index}/{count} twice: {} and {}", first.display(), second.display())]
    DuplicateShard {
        /// Its index.
        index: usize,
        /// Shards in the split.
        count: usize,
        /// One record.
        first: PathBuf,
        /// The other.
        second: PathBuf,
    },
    /// Two shards ran the same job.
    #[error("job {job} is in two shards: {} and {}", first.display(), second.display())]
    DuplicateJob {
        /// `organ @ pose`.
        job: String,
        /// One shard's record.
        first: PathBuf,
        /// The other's.
        second: PathBuf,
    },
    /// A shard's record lists a job that is not in its slice of the selection.
    #[error("{}: lists job {job}, which is not in shard {shard}'s slice of the selection", file.display())]
    UnexpectedJob {
        /// `organ @ pose`.
        job: String,
        /// The record.
        file: PathBuf,
        /// The shard.
        shard: String,
    },
    /// A job of a shard has no result file.
    #[error("{}: missing (job {job})", file.display())]
    MissingJob {
        /// `organ @ pose`.
        job: String,
        /// The file that should be there.
        file: PathBuf,
    },
    /// The model has no pose space and the jobs do not cover every example
    /// pose of an organ, so its other fields are unknown.
    #[error("the model has no pose space and organ '{organ}' was fitted at only some example poses")]
    PartialWithoutPoseSpace {
        /// The organ.
        organ: String,
    },
    /// A file could not be read or written, or is invalid.
    #[error(transparent)]
    Asset(#[from] AssetError),
}
