//! `handsim fit`: every (muscle, example pose) of a model fitted against its
//! scan, sharded for a cluster.
//!
//! - [`plan`], the job list, selections and shards;
//! - [`run`], one job (Eq. 2, then the full strain fit against the scan);
//! - [`runner`], the scan targets and the jobs in parallel;
//! - [`output`], a shard's outputs;
//! - [`merge`], merging shards, writing the fitted strains into the pose space;
//! - [`report`], the report, `fit_report.json`;
//! - [`error`], why a job, a plan or a merge failed.

pub mod error;
pub mod merge;
pub mod output;
pub mod plan;
pub mod report;
pub mod run;
pub mod runner;
