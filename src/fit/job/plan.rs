//! The jobs of `handsim fit`: one per (muscle, example pose) of a
//! hand model, which of them a selection keeps, and the slice of them one
//! shard runs.
//!
//! **Jobs.** Every muscle of the model at every example pose of its pose
//! space (or of [`crate::groundtruth::example_poses`] for a model without
//! one), grouped as the runtime's pose space groups them: example poses
//! with the same angles in the joints a muscle spans
//! ([`crate::posespace::organ_dofs_with`], merged by
//! [`crate::posespace::PoseWeights`] with the default settings of
//! [`crate::posespace::HandPoseSpace`]) are one *node* of its pose space,
//! and the runtime blends the mean of their strains there. So one job fits
//! one strain field per (muscle, node) to the scans of all its poses at once
//! ([`crate::fit::fit_strains_to_all`]) and stores it for each of them: what the
//! runtime interpolates at an example pose is then the stored field. (Fitted
//! one pose at a time, the fields of one node differed by up to 2.4 in
//! $\|\log F_p\|_F$ on the shipped hand: their scans differ through the rest
//! of the hand, which the muscle's pose space does not see.) The fat/skin
//! envelope and the tendon groups are not fitted: the ground truth is the
//! identity there ([`crate::groundtruth`]), so their strains stay the
//! identity and their shape is the elastic solve's
//! ([`FitPlan::left_at_identity`] says so in the report). The jobs are in
//! **pose-major order** (by the first pose of their node, then organs in
//! model order).
//!
//! **Shards.** Shard $i$ of $n$ ([`Shard`], written `i/n`, $0 \le i < n$, the
//! numbering of a batch scheduler's job array, e.g. SLURM's
//! `$SLURM_ARRAY_TASK_ID` with `--array=0-(n-1)`) runs the contiguous block
//! of jobs $[\lfloor iN/n \rfloor, \lfloor (i+1)N/n \rfloor)$ of the $N$ selected
//! jobs. The blocks partition the jobs (disjoint, union all; sizes differ by
//! at most one) and depend only on the selection, so every shard computes the
//! same split without talking to the others. Contiguous blocks of the
//! pose-major order, rather than every $n$-th job, let a shard that simulates
//! its own scans simulate about $10/n + 1$ poses instead of all ten.

use std::ops::Range;
use std::str::FromStr;

use super::error::FitJobError;
use crate::model::HandModel;
use crate::model::anatomy::OrganKind;
use crate::posespace::{OrganDofRule, PoseWeightParams, PoseWeights, organ_dofs_with};
use crate::skeleton::{NamedPose, Pose};

/// One fit: a muscle at one node of its pose space (one or more example
/// poses it cannot tell apart).
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct FitJob {
    /// Index of the organ in the model.
    pub organ: usize,
    /// Its name.
    pub organ_name: String,
    /// Indices of the node's example poses in the model's pose space, ascending.
    pub poses: Vec<usize>,
    /// Their names.
    pub pose_names: Vec<String>,
}

impl FitJob {
    /// The node's first example pose (the scene of the fit).
    pub fn pose(&self) -> usize {
        self.poses[0]
    }

    /// Its poses' names joined with `+`.
    pub fn poses_label(&self) -> String {
        self.pose_names.join("+")
    }
}

impl std::fmt::Display for FitJob {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} @ {}", self.organ_name, self.poses_label())
    }
}

/// The selected jobs of a model.
#[derive(Clone, Debug, PartialEq)]
pub struct FitPlan {
    /// The example poses (the model's, in order).
    pub poses: Vec<NamedPose>,
    /// The selected jobs, pose-major.
    pub jobs: Vec<FitJob>,
    /// Organs not fitted, with the reason (every non-muscle organ).
    pub left_at_identity: Vec<(String, String)>,
}

/// The model's example poses: its pose space's, else the ground truth's.
pub fn model_example_poses(model: &HandModel) -> Vec<NamedPose> {
    match &model.pose_space {
        Some(ps) => ps.examples.clone(),
        None => crate::groundtruth::example_poses(),
    }
}

impl FitPlan {
    /// The jobs of `model`: every muscle named in `organs` (all muscles if
    /// empty) at every node that holds an example pose named in `poses` (all
    /// if empty; a pose brings the whole node, so that the node's fields
    /// stay one). Names that the model does not have, and organs that are
    /// not muscles, are errors.
    pub fn new(model: &HandModel, organs: &[String], poses: &[String]) -> Result<Self, FitJobError> {
        let examples = model_example_poses(model);
        for name in organs {
            let organ = model.organ(name).ok_or_else(|| FitJobError::UnknownOrgan {
                name: name.clone(),
                known: model.organs.iter().map(|o| o.name.clone()).collect(),
            })?;
            if organ.kind != OrganKind::Muscle {
                return Err(FitJobError::NotFitted {
                    organ: name.clone(),
                    kind: format!("{:?}", organ.kind).to_lowercase(),
                });
            }
        }
        for name in poses {
            if !examples.iter().any(|e| &e.name == name) {
                return Err(FitJobError::UnknownPose {
                    name: name.clone(),
                    known: examples.iter().map(|e| e.name.clone()).collect(),
                });
            }
        }
        let example_poses: Vec<_> = examples.iter().map(|e| e.pose).collect();
        let mut jobs = Vec::new();
        for (o, organ) in model.organs.iter().enumerate() {
            if organ.kind != OrganKind::Muscle || (!organs.is_empty() && !organs.contains(&organ.name)) {
                continue;
            }
            let node_of = pose_space_nodes(model, o, &example_poses)?;
            let n_nodes = node_of.iter().max().map_or(0, |m| m + 1);
            for g in 0..n_nodes {
                let members: Vec<usize> = (0..examples.len()).filter(|&k| node_of[k] == g).collect();
                if !poses.is_empty() && !members.iter().any(|&k| poses.contains(&examples[k].name)) {
                    continue;
                }
                jobs.push(FitJob {
                    organ: o,
                    organ_name: organ.name.clone(),
                    pose_names: members.iter().map(|&k| examples[k].name.clone()).collect(),
                    poses: members,
                });
            }
        }
        jobs.sort_by_key(|j| (j.pose(), j.organ));
        let left_at_identity = model
            .organs
            .iter()
            .filter(|o| o.kind != OrganKind::Muscle)
            .map(|o| {
                (
                    o.name.clone(),
                    format!(
                        "{}: the ground truth is the identity strain there, its shape is the elastic solve's",
                        format!("{:?}", o.kind).to_lowercase()
                    ),
                )
            })
            .collect();
        Ok(Self {
            poses: examples,
            jobs,
            left_at_identity,
        })
    }

    /// The jobs of shard `shard`.
    pub fn shard(&self, shard: Shard) -> &[FitJob] {
        &self.jobs[shard.range(self.jobs.len())]
    }

    /// The example poses that `jobs` need, in example order.
    pub fn poses_of(&self, jobs: &[FitJob]) -> Vec<NamedPose> {
        self.poses
            .iter()
            .enumerate()
            .filter(|(p, _)| jobs.iter().any(|j| j.poses.contains(p)))
            .map(|(_, pose)| pose.clone())
            .collect()
    }

    /// The (organ, example pose) fields that `jobs` fit.
    pub fn fields_of(jobs: &[FitJob]) -> usize {
        jobs.iter().map(|j| j.poses.len()).sum()
    }
}

/// (n_examples) the pose-space node of each example pose for organ `organ`
/// of `model`, as the runtime's [`crate::posespace::HandPoseSpace`] with its
/// default settings groups them.
pub fn pose_space_nodes(model: &HandModel, organ: usize, examples: &[Pose]) -> Result<Vec<usize>, FitJobError> {
    let dofs = organ_dofs_with(&model.skeleton, &model.organs[organ], &OrganDofRule::default())?;
    let weights = PoseWeights::new(examples, &dofs, &PoseWeightParams::default())?;
    Ok(weights.node_of().to_vec())
}

/// Shard `index` of `count` (0-based; module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Shard {
    /// 0-based index, below `count`.
    pub index: usize,
    /// Number of shards, at least 1.
    pub count: usize,
}

impl Shard {
    /// The whole job list as one shard, `0/1`.
    pub const WHOLE: Self = Self { index: 0, count: 1 };

    /// Shard `index` of `count`.
    pub fn new(index: usize, count: usize) -> Result<Self, FitJobError> {
        if count == 0 || index >= count {
            return Err(FitJobError::BadShard(format!(
                "{index}/{count}: need 0 <= i < n (i is 0-based, as a job array's task id)"
            )));
        }
        Ok(Self { index, count })
    }

    /// The jobs of this shard among `n_jobs`: $[\lfloor iN/n \rfloor, \lfloor (i+1)N/n \rfloor)$.
    pub fn range(&self, n_jobs: usize) -> Range<usize> {
        (self.index * n_jobs / self.count)..((self.index + 1) * n_jobs / self.count)
    }

    /// The file-name tag `shard-<i>-of-<n>`.
    pub fn tag(&self) -> String {
        format!("shard-{}-of-{}", self.index, self.count)
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = FitJobError;

    /// Parses `i/n`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || FitJobError::BadShard(format!("'{s}': expected i/n, e.g. 0/8"));
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let i: usize = i.trim().parse().map_err(|_| bad())?;
        let n: usize = n.trim().parse().map_err(|_| bad())?;
        Self::new(i, n)
    }
}
