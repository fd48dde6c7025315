//! Running `handsim fit`'s jobs on the local cores: the scan targets they
//! need ([`ScanSource`], [`ScanTargets`]) and the jobs themselves in
//! parallel ([`run_jobs`]), reporting what happens through [`FitEvent`]s.
//!
//! **Scans.** The targets are the organs' surfaces in the synthetic scans of
//! the example poses ([`crate::groundtruth::scans`]): read from a scan
//! folder (`handsim scans`, [`ScanSource::Folder`]), or simulated here with
//! the hidden ground truth on a finer level of detail
//! ([`ScanSource::Simulate`]; default: the model's level + 1), only for the
//! poses the jobs need, several poses in parallel, and cached in a scan
//! folder so that a second run (or the next shard on the same machine) reads
//! them instead.
//!
//! **Jobs.** First every selected muscle's fiber field and basis
//! ([`OrganSetup`]) in parallel, then every job in parallel (rayon: on the
//! current thread pool, so `--threads N` is a pool of N threads), each job
//! (and each scan simulation) on one thread of its own ([`on_workers`]). Results come back in job order and do not depend
//! on the number of threads or on the sharding.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use super::error::{FitJobError, JobFailure, SetupFailure};
use super::plan::FitJob;
use super::run::{FitSettings, JobReport, JobResult, OrganSetup, run_job};
use crate::fit::strain::OuterIteration;
use crate::geometry::TargetSurface;
use crate::groundtruth::{
    GroundTruthField, GroundTruthSettings, ScanFolder, ScanReport, ScanSettings, ScannedOrgan, rest_surfaces,
    simulate_scan,
};
use crate::model::HandModel;
use crate::skeleton::{Dof, NamedPose};

/// Where the scans come from.
#[derive(Clone, Debug, PartialEq)]
pub enum ScanSource {
    /// A scan folder written by `handsim scans`.
    Folder(PathBuf),
    /// Simulated with the ground truth on the procedural hand of level
    /// `level` in `frames` frames; cached in the scan folder `cache` (poses
    /// already there are read, not simulated).
    Simulate {
        /// Level of detail of the reference simulation.
        level: u8,
        /// Frames from the neutral pose.
        frames: usize,
        /// Cache folder.
        cache: Option<PathBuf>,
    },
}

impl ScanSource {
    /// A one-line description (recorded with shard outputs, which must agree to merge).
    pub fn describe(&self) -> String {
        match self {
            Self::Folder(dir) => format!("scan folder {}", dir.display()),
            Self::Simulate { level, frames, .. } => {
                format!("simulated with the ground truth at level of detail {level}, {frames} frames")
            }
        }
    }
}

/// Something that happened while fitting (for progress display).
#[derive(Clone, Copy, Debug)]
pub enum FitEvent<'a> {
    /// A scan simulation started.
    ScanStarted {
        /// Its pose.
        pose: &'a str,
    },
    /// A scan was read from the cache or the scan folder.
    ScanRead {
        /// Its pose.
        pose: &'a str,
    },
    /// A scan simulation finished.
    ScanFinished {
        /// What it did.
        report: &'a ScanReport,
    },
    /// A job started.
    JobStarted {
        /// The job.
        job: &'a FitJob,
    },
    /// A job's fit finished an outer iteration.
    JobIteration {
        /// The job.
        job: &'a FitJob,
        /// What the iteration did.
        iteration: &'a OuterIteration,
    },
    /// A job finished.
    JobFinished {
        /// The job.
        job: &'a FitJob,
        /// Its report, or why it failed.
        result: Result<&'a JobReport, &'a FitJobError>,
    },
}

/// The scanned organ surfaces of the poses the jobs need.
#[derive(Clone, Debug)]
pub struct ScanTargets {
    /// Where they come from.
    pub source: ScanSource,
    /// Per pose name, every organ's scanned surface.
    pub poses: BTreeMap<String, Vec<ScannedOrgan>>,
}

impl ScanTargets {
    /// The scans of `poses` for `model` from `source`.
    pub fn prepare(
        model: &HandModel,
        poses: &[NamedPose],
        source: &ScanSource,
        events: &(dyn Fn(FitEvent<'_>) + Sync),
    ) -> Result<Self, FitJobError> {
        let mut out = BTreeMap::new();
        match source {
            ScanSource::Folder(dir) => {
                let folder = ScanFolder::load(dir)?;
                for pose in poses {
                    if folder.entry(&pose.name).is_none() {
                        return Err(FitJobError::MissingScan {
                            pose: pose.name.clone(),
                            dir: dir.clone(),
                            has: folder.pose_names().into_iter().map(String::from).collect(),
                        });
                    }
                    let (scanned, organs) = folder.read_pose(&pose.name)?;
                    check_pose(pose, &scanned, dir)?;
                    events(FitEvent::ScanRead { pose: &pose.name });
                    out.insert(pose.name.clone(), organs);
                }
            }
            ScanSource::Simulate { level, frames, cache } => {
                let scan_model = crate::procedural::generate_hand(*level)?;
                let names = |m: &HandModel| m.organs.iter().map(|o| o.name.clone()).collect::<Vec<_>>();
                if names(&scan_model) != names(model) {
                    return Err(FitJobError::NoScanModel(format!(
                        "its organs are not those of the procedural hand of level {level}"
                    )));
                }
                let mut folder = cache
                    .as_ref()
                    .map(|dir| ScanFolder::open_or_create(dir, *level, *frames, &rest_surfaces(&scan_model)))
                    .transpose()?;
                let mut missing = Vec::new();
                for pose in poses {
                    match folder.as_ref().filter(|f| f.entry(&pose.name).is_some()) {
                        Some(f) => {
                            let (scanned, organs) = f.read_pose(&pose.name)?;
                            check_pose(pose, &scanned, &f.dir)?;
                            events(FitEvent::ScanRead { pose: &pose.name });
                            out.insert(pose.name.clone(), organs);
                        }
                        None => missing.push(pose),
                    }
                }
                if !missing.is_empty() {
                    let field = GroundTruthField::new(&scan_model, &GroundTruthSettings::default())?;
                    let settings = ScanSettings {
                        frames: *frames,
                        ..Default::default()
                    };
                    let folder_lock = Mutex::new(folder.as_mut());
                    let simulated = on_workers(&missing, |pose| -> Result<(String, Vec<ScannedOrgan>), FitJobError> {
                        events(FitEvent::ScanStarted { pose: &pose.name });
                        let (mut organs, report) = simulate_scan(&scan_model, &field, pose, &settings)?;
                        // as the scan folder stores them (float32), so that a run that simulates a
                        // scan and one that reads it from the cache fit the same target
                        for o in &mut organs {
                            for v in &mut o.surface.vertices {
                                *v = v.map(|c| c as f32 as f64);
                            }
                        }
                        if let Some(f) = folder_lock.lock().expect("scan cache lock").as_mut() {
                            f.add("example", pose, &organs, &report)?;
                        }
                        events(FitEvent::ScanFinished { report: &report });
                        Ok((pose.name.clone(), organs))
                    })
                    .into_iter()
                    .collect::<Result<Vec<_>, _>>()?;
                    out.extend(simulated);
                }
            }
        }
        Ok(Self {
            source: source.clone(),
            poses: out,
        })
    }

    /// The scanned surface of organ `organ` at pose `pose`.
    pub fn target(&self, organ: &str, pose: &str) -> Result<TargetSurface, FitJobError> {
        let missing = || FitJobError::MissingScanOrgan {
            organ: organ.into(),
            pose: pose.into(),
            dir: match &self.source {
                ScanSource::Folder(d) => d.clone(),
                ScanSource::Simulate { cache, .. } => cache.clone().unwrap_or_default(),
            },
        };
        let organs = self.poses.get(pose).ok_or_else(missing)?;
        let scanned = organs.iter().find(|o| o.name == organ).ok_or_else(missing)?;
        if scanned.surface.triangles.is_empty() {
            return Err(missing());
        }
        Ok(TargetSurface::new(scanned.surface.clone()))
    }
}

/// `f` of every item of `items`, in item order: on as many worker threads
/// as the current rayon pool has, each item on one thread (the worker's
/// own one-thread rayon pool; nothing else runs on it meanwhile).
///
/// The solvers' assembly splits the tets into one chunk per thread of the
/// pool it runs on, so its sums, and through them every fitted strain,
/// depend in the last bits on the number of threads, which the fit (an
/// ill-conditioned inverse problem) amplifies. With each job and each scan
/// on one thread, the results do not depend on `--threads` or on the
/// machine a shard ran on. (Nested in a rayon pool instead, a worker waiting
/// for its job's one-thread pool steals the next job, and all the jobs end
/// up running at once.)
pub fn on_workers<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let workers = rayon::current_num_threads().clamp(1, items.len().max(1));
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<R>>> = Mutex::new((0..items.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().ok();
                loop {
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    if k >= items.len() {
                        break;
                    }
                    let r = match &pool {
                        Some(pool) => pool.install(|| f(&items[k])),
                        None => f(&items[k]),
                    };
                    results.lock().expect("results lock")[k] = Some(r);
                }
            });
        }
    });
    results
        .into_inner()
        .expect("results lock")
        .into_iter()
        .map(|r| r.expect("every item ran"))
        .collect()
}

/// The scan of a pose must be the model's example pose of that name.
fn check_pose(model_pose: &NamedPose, scanned: &NamedPose, dir: &std::path::Path) -> Result<(), FitJobError> {
    for d in Dof::ALL {
        let (a, b) = (scanned.pose.get(d), model_pose.pose.get(d));
        if (a - b).abs() > 1e-9 {
            return Err(FitJobError::ScanPoseMismatch {
                pose: model_pose.name.clone(),
                joint: d.name(),
                scan: a,
                model: b,
                dir: dir.to_path_buf(),
            });
        }
    }
    Ok(())
}

/// Runs `jobs` of `model` (example poses `poses`, by the jobs' pose indices)
/// against `scans` in parallel ([`on_workers`]); one result per
/// job, in order. A failed job does not stop the others.
pub fn run_jobs(
    model: &HandModel,
    poses: &[NamedPose],
    jobs: &[FitJob],
    scans: &ScanTargets,
    settings: &FitSettings,
    events: &(dyn Fn(FitEvent<'_>) + Sync),
) -> Vec<Result<JobResult, FitJobError>> {
    // every muscle's setup first (once each), then the jobs
    let mut organs: Vec<usize> = jobs.iter().map(|j| j.organ).collect();
    organs.sort_unstable();
    organs.dedup();
    let setups: BTreeMap<usize, Result<OrganSetup, SetupFailure>> = organs
        .iter()
        .copied()
        .zip(on_workers(&organs, |&o| OrganSetup::new(&model.organs[o], settings)))
        .collect();
    // the first job of each muscle carries its setup time
    let mut first_of = BTreeMap::new();
    for (k, j) in jobs.iter().enumerate() {
        first_of.entry(j.organ).or_insert(k);
    }
    let indexed: Vec<(usize, &FitJob)> = jobs.iter().enumerate().collect();
    on_workers(&indexed, |&(k, job)| {
        events(FitEvent::JobStarted { job });
        let result = (|| {
            let setup = setups[&job.organ].as_ref().map_err(|e| FitJobError::Job {
                job: job.to_string(),
                source: JobFailure::Setup(e.clone()),
            })?;
            let targets = job
                .pose_names
                .iter()
                .map(|p| scans.target(&job.organ_name, p))
                .collect::<Result<Vec<_>, _>>()?;
            let member_poses: Vec<_> = job.poses.iter().map(|&p| poses[p].pose).collect();
            let mut result = run_job(model, job, &member_poses, setup, &targets, settings, |it| {
                events(FitEvent::JobIteration { job, iteration: it })
            })
            .map_err(|source| FitJobError::Job {
                job: job.to_string(),
                source,
            })?;
            if first_of[&job.organ] == k {
                result.report.seconds.setup = setup.seconds;
                result.report.seconds.total += setup.seconds;
            }
            Ok(result)
        })();
        events(FitEvent::JobFinished {
            job,
            result: result.as_ref().map(|r| &r.report),
        });
        result
    })
}
