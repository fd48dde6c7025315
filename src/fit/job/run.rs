//! One job of `handsim fit` ([`super::plan`]): the strains of one muscle at
//! one node of its pose space (the example poses it cannot tell apart),
//! fitted to its scanned surfaces there.
//!
//! The stages, in order:
//! 1. once per muscle ([`OrganSetup`]): the fiber field, the handle tets and
//!    the bounded biharmonic basis $U$ of its contraction ([`crate::fibers`],
//!    [`crate::fibers::handles`], [`crate::fit::contraction::bbw`]);
//! 2. the seed's **Eq. 2 initial guess** at the pose ([`crate::fit::posed_muscle`],
//!    [`crate::fit::fit_contraction`]): per-tet contractions $a = U\hat a$, strains
//!    $F^0_p = R\,\mathrm{diag}(a, 1, 1)\,R^T$;
//! 3. the scene of the fit ([`crate::fit::AttachedOrgan`], tied as the hand body
//!    ties it by default: origin and insertion balls only) load-stepped from
//!    the neutral pose to the pose with the strains
//!    $\exp(t \log F^0_p)$, $t = f/n$ — once with the identity, for the error
//!    of the unfitted muscle, and once with $F^0_p$, the start of the fit;
//! 4. the **full per-tet strain fit** against the scans of the node's
//!    poses at once ([`crate::fit::fit_strains_to_all`]; the scene is the same
//!    for all of them, checked).
//!
//! By default ([`FitStart::Best`]) the fit starts from whichever of the two
//! equilibria is closer to the scan; where Eq. 2 fails or its equilibrium
//! does not converge, from the identity. The report says which, and why
//! ([`JobReport::start`]).

use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::error::{JobFailure, SetupFailure};
use super::plan::FitJob;
use crate::fem::PlasticStrain;
use crate::fibers::field::{EmptyRegion, FiberField, organ_fiber_field};
use crate::fibers::handles::{DEFAULT_HANDLES, automatic_handles};
use crate::fit::contraction::bbw::{BbwSettings, ContractionBasis, bounded_biharmonic_weights};
use crate::fit::contraction::muscle_pose::{MusclePoseSettings, posed_muscle};
use crate::fit::contraction::{ContractionProblem, ContractionSettings, fit_contraction};
use crate::fit::error::StrainFitError;
use crate::fit::strain::attached_organ::{AttachedOrgan, AttachedOrganSettings};
use crate::fit::strain::log_strain::{log_parameters, strains_from_log};
use crate::fit::strain::{OuterIteration, StrainFitSettings, fit_strains_to_all};
use crate::geometry::{SurfaceError, TargetSurface, symmetric_error};
use crate::model::{HandModel, Organ};
use crate::skeleton::Pose;
use crate::solver::{NewtonSettings, NewtonSolver};

/// Where a fit starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FitStart {
    /// The seed's Eq. 2 contraction guess, unless the identity's equilibrium
    /// is closer to the scan (the default). Eq. 2 contracts the muscle until
    /// its ends reach their bones; where the body leaves an end free (held
    /// only by the envelope, which the fit's scene does not have), that
    /// contraction moves the free end away, and on the shipped hand the
    /// identity is the closer start in about half the jobs.
    Best,
    /// The seed's Eq. 2 contraction guess (identity only where it fails).
    Eq2,
    /// The identity strain.
    Identity,
}

/// Settings of a job.
#[derive(Clone, Debug, PartialEq)]
pub struct FitSettings {
    /// Where the strain fit starts. Default [`FitStart::Best`].
    pub start: FitStart,
    /// The attachments of Eq. 2. Default [`MusclePoseSettings::default`].
    pub muscle_pose: MusclePoseSettings,
    /// Handle tets of the contraction basis, for a muscle whose fibers the
    /// model does not store (stored fibers bring their own handles, which
    /// the manifest may override). Default [`DEFAULT_HANDLES`].
    pub handles: usize,
    /// Bounded biharmonic weights. Default [`BbwSettings::default`].
    pub bbw: BbwSettings,
    /// The Eq. 2 solve. Default [`ContractionSettings::default`].
    pub contraction: ContractionSettings,
    /// The ties of the fit's scene. Default: as the hand body ties a muscle
    /// (origin and insertion balls only, [`EmptyRegion::Fail`]; an end that
    /// the balls miss is free, as it is held only by the envelope there).
    pub ties: AttachedOrganSettings,
    /// Load steps from the neutral pose to the pose. Default 4.
    pub load_steps: usize,
    /// Newton settings of the load steps. Default: the strain fit's, with
    /// 200 iterations at most.
    pub start_newton: NewtonSettings,
    /// The strain fit. Default [`StrainFitSettings::default`] with the
    /// stretch range (1/2, 2) instead of (1/3, 3): fitted with (1/3, 3), the
    /// shipped hand has hundreds of tets at a bound (up to about 20 per
    /// muscle), and the runtime does not converge at the thumb opposition
    /// within the three frames of `tests/runtime_examples.rs` (100 Newton
    /// iterations); with (1/2, 2) it converges there, for a slightly larger
    /// fitted surface error.
    pub strain: StrainFitSettings,
}

impl Default for FitSettings {
    fn default() -> Self {
        let strain = StrainFitSettings {
            stretch_range: (0.5, 2.0),
            ..StrainFitSettings::default()
        };
        Self {
            start: FitStart::Best,
            muscle_pose: MusclePoseSettings::default(),
            handles: DEFAULT_HANDLES,
            bbw: BbwSettings::default(),
            contraction: ContractionSettings::default(),
            ties: AttachedOrganSettings {
                empty_region: EmptyRegion::Fail,
                ..AttachedOrganSettings::default()
            },
            load_steps: 4,
            start_newton: NewtonSettings {
                max_iterations: 200,
                ..strain.newton
            },
            strain,
        }
    }
}

impl FitSettings {
    /// A one-line description (recorded with shard outputs, which must agree to merge).
    pub fn describe(&self) -> String {
        format!(
            "start {:?}; {} handles; ties {:?} x{}; {} load steps; strain fit: smoothness {:e}..{:e} m2, {} outer x {} inner, stretch {:.4}..{:.4}",
            self.start,
            self.handles,
            self.ties.empty_region,
            self.ties.bone_tie,
            self.load_steps,
            self.strain.initial_smoothness,
            self.strain.smoothness,
            self.strain.outer_iterations,
            self.strain.inner_iterations,
            self.strain.stretch_range.0,
            self.strain.stretch_range.1
        )
    }
}

/// What a muscle's jobs share: its fiber field and contraction basis.
#[derive(Clone, Debug)]
pub struct OrganSetup {
    /// The fiber field.
    pub fiber: FiberField,
    /// The contraction basis $U$.
    pub basis: ContractionBasis,
    /// Wall time to build them, s.
    pub seconds: f64,
}

impl OrganSetup {
    /// The setup of muscle `organ`: its stored fiber field and handles
    /// ([`crate::model::MuscleFibers`]) when the model has them, else
    /// computed with `settings`.
    pub fn new(organ: &Organ, settings: &FitSettings) -> Result<Self, SetupFailure> {
        let t = Instant::now();
        let (fiber, handles) = match &organ.fibers {
            Some(stored) => (
                crate::fibers::FiberField::from_stored(stored, &organ.mesh),
                stored.handles.clone(),
            ),
            None => {
                let fiber = organ_fiber_field(organ, &settings.muscle_pose.fiber)?;
                let handles = automatic_handles(&organ.mesh, &fiber, settings.handles)?;
                (fiber, handles)
            }
        };
        let basis = bounded_biharmonic_weights(&organ.mesh, &handles, &settings.bbw)?;
        Ok(Self {
            fiber,
            basis,
            seconds: t.elapsed().as_secs_f64(),
        })
    }
}

/// A surface error both ways, mm.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SurfaceErrorMm {
    /// Mean distance of the organ's surface vertices to the scan, mm.
    pub organ_to_scan_mean_mm: f64,
    /// Largest such distance, mm.
    pub organ_to_scan_max_mm: f64,
    /// Mean distance of the scan's vertices to the organ's surface, mm.
    pub scan_to_organ_mean_mm: f64,
    /// Largest such distance, mm.
    pub scan_to_organ_max_mm: f64,
}

impl SurfaceErrorMm {
    /// From the two directions (m).
    pub fn new(organ_to_scan: &SurfaceError, scan_to_organ: &SurfaceError) -> Self {
        Self {
            organ_to_scan_mean_mm: 1e3 * organ_to_scan.mean,
            organ_to_scan_max_mm: 1e3 * organ_to_scan.max,
            scan_to_organ_mean_mm: 1e3 * scan_to_organ.mean,
            scan_to_organ_max_mm: 1e3 * scan_to_organ.max,
        }
    }

    /// The mean of both directions' means (what the fit lowers), mm.
    pub fn mean_mm(&self) -> f64 {
        0.5 * (self.organ_to_scan_mean_mm + self.scan_to_organ_mean_mm)
    }

    /// The larger of both maxima (a discrete Hausdorff distance), mm.
    pub fn max_mm(&self) -> f64 {
        self.organ_to_scan_max_mm.max(self.scan_to_organ_max_mm)
    }
}

/// What the Eq. 2 initial guess did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Eq2Summary {
    /// Newton iterations.
    pub iterations: usize,
    /// Whether it converged.
    pub converged: bool,
    /// Smallest and largest tet contraction.
    pub contraction_range: [f64; 2],
    /// Parameters at a bound at the end.
    pub params_at_bounds: usize,
}

/// Wall-clock seconds of a job.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JobSeconds {
    /// The muscle's fiber field and basis, when this job built them (once per muscle and process), else 0.
    pub setup: f64,
    /// Eq. 2.
    pub eq2: f64,
    /// The load steps to the pose (identity and start).
    pub start: f64,
    /// The strain fit.
    pub fit: f64,
    /// The whole job.
    pub total: f64,
}

/// The surface errors of a job at one of its example poses.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MemberReport {
    /// Example pose.
    pub pose: String,
    /// Under the identity strain.
    pub identity: SurfaceErrorMm,
    /// At the start of the fit.
    pub before: SurfaceErrorMm,
    /// Of the fitted equilibrium.
    pub after: SurfaceErrorMm,
}

/// What a job did (a line of `fit_report.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JobReport {
    /// Organ.
    pub organ: String,
    /// The example poses of the node (one strain field for all).
    pub poses: Vec<String>,
    /// Its tets.
    pub tets: usize,
    /// Where the fit started: `eq2`, or `identity` (with the reason when Eq. 2 was asked for).
    pub start: String,
    /// Eq. 2, when it ran (at the node's first pose).
    pub eq2: Option<Eq2Summary>,
    /// Surface error of the muscle under the identity strain, pooled over the
    /// node's scans (mean of the means, largest maximum).
    pub identity: SurfaceErrorMm,
    /// Surface error at the start of the fit, pooled.
    pub before: SurfaceErrorMm,
    /// Surface error of the fitted equilibrium, pooled.
    pub after: SurfaceErrorMm,
    /// The same per example pose of the node.
    pub members: Vec<MemberReport>,
    /// Outer (correspondence) iterations.
    pub outer_iterations: usize,
    /// Accepted Gauss–Newton steps.
    pub steps: usize,
    /// Conjugate-gradient iterations.
    pub cg_iterations: usize,
    /// Newton iterations of the fit's equilibrium solves.
    pub newton_iterations: usize,
    /// Whether a stopping criterion (not the iteration cap) ended the fit.
    pub converged: bool,
    /// Tets whose strain was clamped by the stretch range at least once.
    pub clamped_tets: usize,
    /// Tets at a stretch bound at the end.
    pub tets_at_bound: usize,
    /// Smallest and largest eigenvalue of the fitted strains.
    pub stretch_range: [f64; 2],
    /// Inverted tets at the fitted equilibrium.
    pub inverted_tets: usize,
    /// Time split.
    pub seconds: JobSeconds,
}

/// A finished job: the fitted strains and the report.
#[derive(Clone, Debug)]
pub struct JobResult {
    /// The job.
    pub job: FitJob,
    /// (n_tets) fitted strains, SPD.
    pub strains: Vec<PlasticStrain>,
    /// What it did.
    pub report: JobReport,
}

/// Runs `job` of `model` (at its example poses `poses`, the node's members)
/// against the scanned surfaces `targets` of its organ there (one per pose),
/// with the organ's `setup`, calling `progress` after every outer iteration
/// of the fit. The scene is the first pose's; the others must tie the muscle
/// to the same places. The report's `seconds.setup` is 0 (the caller adds
/// the setup's time where this job built it).
pub fn run_job(
    model: &HandModel,
    job: &FitJob,
    poses: &[Pose],
    setup: &OrganSetup,
    targets: &[TargetSurface],
    settings: &FitSettings,
    progress: impl FnMut(&OuterIteration),
) -> Result<JobResult, JobFailure> {
    let clock = Instant::now();
    let organ = &model.organs[job.organ];
    let n_tets = organ.mesh.n_tets();
    let pose = &poses[0];
    let mut seconds = JobSeconds::default();
    let identity = vec![PlasticStrain::IDENTITY; n_tets];
    // 2. Eq. 2
    let t = Instant::now();
    let (mut initial, mut start, eq2) = match settings.start {
        FitStart::Identity => (identity.clone(), "identity".to_string(), None),
        FitStart::Eq2 | FitStart::Best => match eq2_guess(organ, pose, setup, model, settings) {
            Ok((strains, summary)) => (strains, "eq2".to_string(), Some(summary)),
            Err(e) => (identity.clone(), format!("identity (Eq. 2 failed: {e})"), None),
        },
    };
    seconds.eq2 = t.elapsed().as_secs_f64();
    // 3. the scene (the same for every pose of the node), load-stepped to the pose
    let t = Instant::now();
    let mut scene = AttachedOrgan::new(organ, &model.skeleton, &settings.ties)?;
    check_same_scene(&mut scene, model, job, poses)?;
    let mut solver = NewtonSolver::new(&scene.problem, settings.start_newton).map_err(StrainFitError::from)?;
    let rest = scene.problem.mesh.vertices.clone();
    let mut x_identity = rest.clone();
    scene.solve_to_pose(
        &mut solver,
        &model.skeleton,
        pose,
        settings.load_steps,
        |_, _| identity.clone(),
        &mut x_identity,
    )?;
    let identity_errors = member_errors(&x_identity, &scene.surface, targets);
    let mut x_start = x_identity.clone();
    if eq2.is_some() {
        let theta = log_parameters(&initial);
        let mut x = rest;
        let (_, converged) = scene.solve_to_pose(
            &mut solver,
            &model.skeleton,
            pose,
            settings.load_steps,
            |f, _| strains_from_log(&theta.iter().map(|v| v * f).collect::<Vec<_>>()),
            &mut x,
        )?;
        let eq2_errors = member_errors(&x, &scene.surface, targets);
        if !converged {
            initial = identity.clone();
            start = "identity (the Eq. 2 guess's equilibrium did not converge)".into();
        } else if settings.start == FitStart::Best && identity_errors.0.mean_mm() <= eq2_errors.0.mean_mm() {
            initial = identity.clone();
            start = format!(
                "identity (closer to the scan than Eq. 2: {:.3} vs {:.3} mm)",
                identity_errors.0.mean_mm(),
                eq2_errors.0.mean_mm()
            );
        } else {
            x_start = x;
        }
    }
    let start_errors = member_errors(&x_start, &scene.surface, targets);
    seconds.start = t.elapsed().as_secs_f64();
    // 4. the strain fit, against every scan of the node
    let t = Instant::now();
    let fit = fit_strains_to_all(
        &mut scene.problem,
        &scene.surface,
        targets,
        &initial,
        &x_start,
        &settings.strain,
        progress,
    )?;
    let after_errors = member_errors(&fit.positions, &scene.surface, targets);
    seconds.fit = t.elapsed().as_secs_f64();
    seconds.total = clock.elapsed().as_secs_f64();
    let r = &fit.report;
    let report = JobReport {
        organ: job.organ_name.clone(),
        poses: job.pose_names.clone(),
        tets: n_tets,
        start,
        eq2,
        identity: identity_errors.0,
        before: start_errors.0,
        after: after_errors.0,
        members: job
            .pose_names
            .iter()
            .enumerate()
            .map(|(m, p)| MemberReport {
                pose: p.clone(),
                identity: identity_errors.1[m],
                before: start_errors.1[m],
                after: after_errors.1[m],
            })
            .collect(),
        outer_iterations: r.outer_iterations,
        steps: r.steps,
        cg_iterations: r.cg_iterations,
        newton_iterations: r.newton_iterations,
        converged: r.converged,
        clamped_tets: r.clamped_tets,
        tets_at_bound: r.tets_at_bound,
        stretch_range: [r.stretch_extremes.0, r.stretch_extremes.1],
        inverted_tets: r.inverted_tets,
        seconds,
    };
    Ok(JobResult {
        job: job.clone(),
        strains: fit.strains,
        report,
    })
}

/// The pooled error of the organ at `x` against `targets` and each one's.
fn member_errors(
    x: &[nalgebra::Vector3<f64>],
    faces: &[[u32; 3]],
    targets: &[TargetSurface],
) -> (SurfaceErrorMm, Vec<SurfaceErrorMm>) {
    let each: Vec<(SurfaceError, SurfaceError)> = targets.iter().map(|t| symmetric_error(x, faces, t)).collect();
    (
        SurfaceErrorMm::new(
            &SurfaceError::pooled(each.iter().map(|e| e.0)),
            &SurfaceError::pooled(each.iter().map(|e| e.1)),
        ),
        each.iter().map(|(a, b)| SurfaceErrorMm::new(a, b)).collect(),
    )
}

/// Every pose of the node must move the scene's ties to the same places.
fn check_same_scene(
    scene: &mut AttachedOrgan,
    model: &HandModel,
    job: &FitJob,
    poses: &[Pose],
) -> Result<(), JobFailure> {
    let targets = |scene: &mut AttachedOrgan, pose: &Pose| -> Vec<nalgebra::Vector3<f64>> {
        scene.set_pose(&model.skeleton, pose);
        scene.problem.attachments.attachments.iter().map(|a| a.target).collect()
    };
    let first = targets(scene, &poses[0]);
    for (m, pose) in poses.iter().enumerate().skip(1) {
        let other = targets(scene, pose);
        let distance = first
            .iter()
            .zip(&other)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        if distance > 1e-9 {
            return Err(JobFailure::NodeScenesDiffer {
                first: job.pose_names[0].clone(),
                other: job.pose_names[m].clone(),
                distance,
            });
        }
    }
    Ok(())
}

/// The Eq. 2 contraction strains of `organ` at `pose`.
fn eq2_guess(
    organ: &Organ,
    pose: &Pose,
    setup: &OrganSetup,
    model: &HandModel,
    settings: &FitSettings,
) -> Result<(Vec<PlasticStrain>, Eq2Summary), JobFailure> {
    let posed = posed_muscle(organ, &setup.fiber, &model.skeleton, pose, &settings.muscle_pose)?;
    let problem = ContractionProblem {
        mesh: &organ.mesh,
        material: organ.material,
        fiber: &setup.fiber,
        attachments: &posed.attachments,
    };
    let fit = fit_contraction(&problem, &setup.basis, &posed.initial, &settings.contraction)?;
    let r = &fit.report;
    Ok((
        setup.fiber.contraction_strains(&fit.contraction),
        Eq2Summary {
            iterations: r.iterations,
            converged: r.converged,
            contraction_range: [r.contraction_range.0, r.contraction_range.1],
            params_at_bounds: r.params_at_bounds,
        },
    ))
}
