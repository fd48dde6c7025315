//! The embeddable runtime: a hand model, a pose source and a strain source,
//! stepped frame by frame into bone transforms, organ surfaces, tendon paths
//! and statistics ([`Frame`]).
//!
//! One step ([`Runtime::step`]) is the pipeline of the paper's runtime
//! (Zheng et al. 2022, §3), in this order:
//! 1. the pose $q(t)$ of the [`PoseSource`] at the runtime's clock $t$
//!    ([`Motion`] keyframes, a fixed [`Pose`], or any closure of $t$);
//! 2. the skeleton clamps it to the joint limits (the clamped joints are
//!    counted) and sets the joint coordinates of its rapier multibody, whose
//!    forward kinematics places the bones
//!    ([`crate::skeleton::Skeleton::set_pose`]);
//! 3. the [`StrainSource`] gives every tet's plastic strain $F_p(q)$ (the
//!    pose space; clamped strains are counted) and the problem takes them;
//! 4. the attachment targets follow the bones and the tendons re-seat in
//!    their sheaths ([`HandBody::move_bones`]); the tissue is carried with
//!    the bones, and the last frame's correction of its carried start is
//!    added to this one's where it lowers the energy
//!    ([`RuntimeSettings::extrapolate`], [`HandBody::extrapolate`]);
//! 5. projected Newton finds the equilibrium $\min_x E(x)$ from that warm
//!    start ([`HandBody::solve`]); if it ends with inverted tets, the frame
//!    is solved again from its start along the joint-space path
//!    $q_{prev} + \tfrac{j}{n}(q - q_{prev})$, $j = 1..n$, for $n = 2, 4, \dots$
//!    up to [`RuntimeSettings::max_substeps`], until it ends valid
//!    ([`StepStats::substeps`]; a frame still inverted is not converged);
//! 6. the frame is built (surfaces, normals, strain colours, tendon
//!    centrelines, [`output`]) with the step's statistics.
//!
//! The clock advances by $1/\text{fps}$ per step (frame $n$ after the
//! restart is at $t = n/\text{fps}$); [`Runtime::play`] restarts it
//! at 0. A step is quasistatic, so the clock only decides the pose. Two runs
//! with the same model, settings, sources and rayon thread count give
//! bit-identical frames (assembly sums per-thread buffers in a fixed order).
//!
//! The frame is the runtime's output, in glam types ([`crate::math`]): an app
//! reads it, and a recorder ([`crate::record::Recorder`]) takes it as it is
//! (`recorder.record(runtime.step()?)`), with the [`SceneDescription`] of
//! [`Runtime::scene`] logged once.
//!
//! # References
//! - Zheng, M., Wang, B., Huang, J., Barbič, J. (2022). Simulation of hand anatomy using medical imaging. ACM TOG 41(6).

mod description;
mod fingertips;
mod frame;
pub mod motion;
pub mod objects;
pub mod output;
pub mod scene;
mod scene_objects;
mod settings;
pub mod stats;

use std::path::Path;
use std::time::Instant;

use nalgebra::Vector3;

pub use description::{BoneMesh, Camera, ObjectMesh, OrganSurface, SceneDescription};
pub use fingertips::FingertipSource;
pub use frame::{FiberArrows, Frame, OrganFrame, StepSeconds, StepStats};
pub use motion::{Interpolation, Keyframe, Location, Motion, MotionError};
pub use objects::{Object, ObjectError, ObjectFrame, ObjectMotion, ObjectSettings, ObjectShape};
pub use scene::{Scene, SceneError, SceneMotion, ScenePlan};
pub use settings::{RuntimeError, RuntimeSettings};
pub use stats::StatsSummary;

use crate::body::extrapolate::Extrapolation;
use crate::body::{BodyState, HandBody};
use crate::fem::PlasticStrain;
use crate::model::HandModel;
use crate::posespace::{IdentityStrains, StrainSource};
use crate::skeleton::{FingertipTargets, IkReport, IkSettings, Pose, Skeleton};
use crate::solver::{NewtonSettings, NewtonSolver};
use output::HandFrameBuilder;

/// Where the runtime gets the pose at each time.
pub trait PoseSource: Send {
    /// The joint angles (radians) at time `time`, s. Need not respect the
    /// joint limits: the runtime clamps.
    fn pose_at(&mut self, time: f64) -> Pose;
}

impl PoseSource for Motion {
    fn pose_at(&mut self, time: f64) -> Pose {
        Motion::pose_at(self, time)
    }
}

impl PoseSource for Pose {
    fn pose_at(&mut self, _time: f64) -> Pose {
        *self
    }
}

/// Any closure of the time is a pose source.
impl<F: FnMut(f64) -> Pose + Send> PoseSource for F {
    fn pose_at(&mut self, time: f64) -> Pose {
        self(time)
    }
}

/// Everything a step changes.
#[derive(Debug)]
struct SimState {
    /// The posed bones (current clamped pose, transforms, rapier world).
    skeleton: Skeleton,
    /// The body's per-step state: the problem with this step's strains and
    /// attachment targets, the posed sheaths.
    body: BodyState,
    /// Newton solver bound to the body's pattern (symbolic Cholesky reused).
    solver: NewtonSolver,
    /// (n_vertices) solved positions of the combined mesh, m; the next warm start.
    x: Vec<Vector3<f64>>,
    /// (n_tets) plastic strains of the last step, symmetric 3×3.
    strains: Vec<PlasticStrain>,
    /// Frames stepped so far (the next frame's index).
    frames: u64,
    /// The last solve's correction of its carried warm start
    /// ([`RuntimeSettings::extrapolate`]).
    warm: Extrapolation,
    /// The rigid objects of the world ([`objects`]).
    objects: objects::Objects,
    /// Frame index at which the clock was last restarted ([`Runtime::play`]):
    /// the next frame's time is `(frames - clock_start) / fps`, s.
    clock_start: u64,
    /// The positions and bone transforms a step starts from, kept for the
    /// pose substeps (buffers reused from step to step).
    start: (Vec<Vector3<f64>>, Vec<nalgebra::Isometry3<f64>>),
}

/// Freezes `mask` in `body`'s problem and rebuilds the solver for it.
fn freeze(
    compiled: &HandBody,
    body: &mut BodyState,
    solver: &mut NewtonSolver,
    mask: Option<Vec<bool>>,
    settings: NewtonSettings,
) -> Result<(), RuntimeError> {
    body.problem
        .set_frozen(compiled.frozen_with(mask))
        .map_err(RuntimeError::Body)?;
    *solver = NewtonSolver::new(&body.problem, settings).map_err(RuntimeError::Solver)?;
    Ok(())
}

/// The embeddable hand simulation (module docs).
pub struct Runtime {
    model: HandModel,
    /// The body compiled from the model (never changed by a step).
    body: HandBody,
    settings: RuntimeSettings,
    builder: HandFrameBuilder,
    poses: Box<dyn PoseSource>,
    strain_source: Box<dyn StrainSource>,
    state: SimState,
    last: Option<Frame>,
    /// Vertices to freeze once the next step is solved ([`Runtime::freeze_after_first_step`]).
    pending_freeze: Option<Vec<bool>>,
}

impl std::fmt::Debug for Runtime {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Runtime")
            .field("level_of_detail", &self.model.level_of_detail)
            .field("settings", &self.settings)
            .field("frames", &self.state.frames)
            .field("time", &self.time())
            .finish_non_exhaustive()
    }
}

impl Runtime {
    /// Loads the model in the asset folder `dir`, with default settings.
    pub fn load(dir: &Path) -> Result<Self, RuntimeError> {
        Self::load_with(dir, RuntimeSettings::default())
    }

    /// Loads the model in the asset folder `dir`.
    pub fn load_with(dir: &Path, settings: RuntimeSettings) -> Result<Self, RuntimeError> {
        Self::new(HandModel::load(dir)?, settings)
    }

    /// The runtime of `model` in the neutral pose, holding the neutral pose.
    /// Its strains are interpolated across pose space from the model's
    /// per-pose strain assets ([`crate::posespace::HandPoseSpace`],
    /// log-Euclidean) when it has them, and neutral ([`IdentityStrains`])
    /// otherwise; [`Runtime::set_strain_source`] replaces them.
    pub fn new(model: HandModel, settings: RuntimeSettings) -> Result<Self, RuntimeError> {
        if !(settings.fps.is_finite() && settings.fps > 0.0) {
            return Err(RuntimeError::Settings {
                name: "fps",
                value: settings.fps,
                requirement: "finite and positive",
            });
        }
        let (compiled, body) = HandBody::new(&model, &settings.body).map_err(RuntimeError::Body)?;
        let solver = NewtonSolver::new(&body.problem, settings.newton).map_err(RuntimeError::Solver)?;
        let builder = HandFrameBuilder::new(&model, &compiled, &body.problem);
        let strain_source: Box<dyn StrainSource> = match model.pose_space {
            Some(_) => Box::new(
                crate::posespace::HandPoseSpace::new(&model, &Default::default())
                    .map_err(|source| RuntimeError::StrainSource { frame: 0, source })?,
            ),
            None => Box::new(IdentityStrains),
        };
        let state = SimState {
            skeleton: Skeleton::new(model.skeleton.clone()),
            x: body.problem.mesh.vertices.clone(),
            strains: vec![PlasticStrain::IDENTITY; body.problem.mesh.n_tets()],
            body,
            solver,
            warm: Extrapolation::default(),
            frames: 0,
            objects: objects::Objects::default(),
            clock_start: 0,
            start: Default::default(),
        };
        Ok(Self {
            model,
            body: compiled,
            settings,
            builder,
            poses: Box::new(Pose::default()),
            strain_source,
            state,
            last: None,
            pending_freeze: None,
        })
    }

    /// Uses `source` for the plastic strains from the next step on.
    pub fn set_strain_source(&mut self, source: Box<dyn StrainSource>) {
        self.strain_source = source;
        self.state.warm.reset();
    }

    /// Freezes the vertices flagged in `mask` (one per vertex of
    /// [`Runtime::body`]'s mesh) where they are, or frees all (`None`), from
    /// the next step on ([`crate::solver::frozen`]): the solve then works on
    /// the free vertices only. Frozen tissue does not follow the bones; freeze
    /// only what the motion leaves at rest (see [`scene`]). The envelope's
    /// vertices in the bones stay frozen to them either way
    /// ([`crate::body::BodySettings::prescribe_embedded`]).
    pub fn freeze(&mut self, mask: Option<Vec<bool>>) -> Result<(), RuntimeError> {
        let SimState { body, solver, warm, .. } = &mut self.state;
        warm.reset();
        freeze(&self.body, body, solver, mask, self.settings.newton)
    }

    /// Freezes `mask` (as [`Runtime::freeze`]) once the next step is solved,
    /// so the frozen tissue keeps that step's equilibrium.
    pub fn freeze_after_first_step(&mut self, mask: Vec<bool>) {
        self.pending_freeze = Some(mask);
    }

    /// Stored values of the solver's Cholesky factor (its fill).
    pub fn factor_nnz(&self) -> usize {
        self.state.solver.factor_nnz()
    }

    /// Builds only the organs for which `wanted(name)` holds (the frames and
    /// [`Runtime::scene`] leave the others out); call before recording starts.
    pub fn retain_organs(&mut self, wanted: impl Fn(&str) -> bool) {
        self.builder.retain_organs(wanted);
    }

    /// Holds `pose` (radians) from the next step on.
    pub fn set_pose(&mut self, pose: Pose) {
        self.poses = Box::new(pose);
        self.state.warm.reset();
    }

    /// Puts a rigid object in the world from the next step on: a rapier
    /// body with the object's collider (in [`Runtime::objects_world`]), fixed, scripted or dynamic, in
    /// contact with the skin ([`objects`]). Add the objects before a
    /// recording begins: the scene description lists them. Returns the
    /// object's index in [`Frame::objects`].
    pub fn add_object(&mut self, object: Object) -> Result<usize, ObjectError> {
        let (vertices, triangles) = objects::shape_mesh(&object.shape);
        let name = object.name.clone();
        let index = self.state.objects.insert(object, self.settings.objects.damping)?;
        self.builder.scene_mut().objects.push(ObjectMesh {
            name,
            vertices,
            triangles,
        });
        Ok(index)
    }

    /// Holds, from the next step on, the pose whose fingertips reach
    /// `targets` (hand frame, m): solved by the skeleton's inverse
    /// kinematics from the current pose, within the joint limits; the
    /// digits without a target keep their angles. Returns which targets were
    /// reached and how far the others are. For a stream of targets, a
    /// [`FingertipSource`] solves them at every step.
    pub fn set_fingertip_targets(&mut self, targets: &FingertipTargets) -> IkReport {
        let (pose, report) = self.state.skeleton.solve_fingertips(targets, &IkSettings::default());
        self.set_pose(pose);
        report
    }

    /// Takes poses from `source` from the next step on (the clock keeps running).
    pub fn set_pose_source(&mut self, source: Box<dyn PoseSource>) {
        self.poses = source;
        self.state.warm.reset();
    }

    /// Plays `motion` from its time 0: sets it as the pose source and restarts the clock.
    pub fn play(&mut self, motion: Motion) {
        self.poses = Box::new(motion);
        self.state.warm.reset();
        self.state.clock_start = self.state.frames;
    }

    /// Advances one frame: the pipeline of the module docs. Returns the new frame.
    pub fn step(&mut self) -> Result<&Frame, RuntimeError> {
        let start = Instant::now();
        let lap = |since: &mut Instant| {
            let s = since.elapsed().as_secs_f64();
            *since = Instant::now();
            s
        };
        let mut since = start;
        let SimState {
            skeleton,
            body,
            solver,
            x,
            strains,
            warm,
            frames,
            objects,
            clock_start,
            start: (start_x, start_bones),
        } = &mut self.state;
        let frame = *frames;
        let time = (frame - *clock_start) as f64 / self.settings.fps;

        // the state this frame starts from, for the pose substeps
        let previous = *skeleton.pose();
        start_x.clone_from(x);
        start_bones.clear();
        start_bones.extend_from_slice(body.transforms());

        // 1–2. the pose at the clock, clamped to the joint limits; the bones follow
        let clamp = skeleton.set_pose(&self.poses.pose_at(time));
        let pose = *skeleton.pose();
        // the scripted objects at the clock; all of them in the skin's contact
        let object_poses = if objects.objects.is_empty() {
            Vec::new()
        } else {
            objects.script(time);
            let poses = objects.poses();
            body.set_objects(objects.contact_objects(&poses));
            poses
        };
        let pose_seconds = lap(&mut since);

        // 3. plastic strains from the pose space
        let strain_report = self
            .strain_source
            .strains(&pose, strains)
            .map_err(|source| RuntimeError::StrainSource { frame, source })?;
        body.problem
            .set_strains(strains)
            .map_err(|source| RuntimeError::Strains { frame, source })?;
        let strain_seconds = lap(&mut since);

        // 4. the tissue is carried with the bones (warm start), attachment targets
        //    follow them, tendons re-seat in their sheaths; the last frame's
        //    correction of its carried start, turned with the bones, is added
        //    where it lowers the energy
        let extrapolation = if self.settings.extrapolate {
            warm.start(&self.body, body, skeleton.transforms(), x)
        } else {
            self.body.move_bones(body, skeleton.transforms(), x);
            0.0
        };
        let bone_seconds = lap(&mut since);

        // 5. quasistatic equilibrium, warm started from the previous frame
        let mut report = self
            .body
            .solve(body, solver, x)
            .map_err(|source| RuntimeError::Solve { frame, source })?;
        // a solve that ends with inverted tets: again from the frame's start,
        // along the joint-space path to the pose in 2, 4, ... substeps
        let mut substeps = 1;
        if report.inverted_tets > 0 && self.settings.max_substeps > 1 && self.pending_freeze.is_none() {
            let mut n = 2;
            while n <= self.settings.max_substeps {
                x.copy_from_slice(start_x);
                body.rewind_bones(start_bones);
                for j in 1..=n {
                    let p = if j == n {
                        pose
                    } else {
                        Pose::lerp(&previous, &pose, j as f64 / n as f64)
                    };
                    skeleton.set_pose(&p);
                    self.strain_source
                        .strains(&p, strains)
                        .map_err(|source| RuntimeError::StrainSource { frame, source })?;
                    body.problem
                        .set_strains(strains)
                        .map_err(|source| RuntimeError::Strains { frame, source })?;
                    self.body.move_bones(body, skeleton.transforms(), x);
                    let next = self
                        .body
                        .solve(body, solver, x)
                        .map_err(|source| RuntimeError::Solve { frame, source })?;
                    report.continue_with(next);
                }
                substeps = n;
                if report.inverted_tets == 0 {
                    break;
                }
                n *= 2;
            }
            // the extrapolation's correction is not this path's
            warm.reset();
        } else {
            warm.finish(x);
        }
        if let Some(mask) = self.pending_freeze.take() {
            // a scene: from now on only the tissue the motion moves (and the
            // extrapolation must not move the frozen tissue)
            freeze(&self.body, body, solver, Some(mask), self.settings.newton)?;
            warm.reset();
        }
        // what the skin does to the objects; the dynamic ones move under it,
        // in rounds, the tissue solved again against them after each
        let mut object_reports = self.body.object_reports(body, x);
        let mut object_poses = object_poses;
        if objects.any_dynamic() {
            let rounds = self.settings.objects.coupling.max(1);
            let dt = 1.0 / (self.settings.fps * rounds as f64);
            for _ in 0..rounds {
                let forces: Vec<_> = object_reports.iter().map(|r| (r.force, r.torque)).collect();
                objects.step_dynamic(&forces, dt, &self.settings.objects);
                object_poses = objects.poses();
                body.set_objects(objects.contact_objects(&object_poses));
                self.body.objects_moved(body, x);
                let next = self
                    .body
                    .solve(body, solver, x)
                    .map_err(|source| RuntimeError::Solve { frame, source })?;
                report.continue_with(next);
                object_reports = self.body.object_reports(body, x);
            }
        }
        since = Instant::now();

        // 6. the frame: the surfaces and paths, with the step's statistics
        let geometry = self.builder.frame(skeleton.transforms(), &body.problem, x);
        let frame_seconds = lap(&mut since);
        let stats = StepStats {
            frame,
            time,
            seconds: StepSeconds {
                pose: pose_seconds,
                strains: strain_seconds,
                bones: bone_seconds,
                solve: report.seconds,
                frame: frame_seconds,
                total: start.elapsed().as_secs_f64(),
            },
            newton_iterations: report.iterations,
            residual: report.residual,
            converged: report.converged && report.inverted_tets == 0,
            energy: report.energy,
            clamped_joints: clamp.count(),
            clamped_strains: strain_report.clamped_tets,
            max_strain_ratio: strain_report.max_eigenvalue_ratio,
            line_search_stalls: report.line_search_stalls,
            inverted_tets: report.inverted_tets,
            substeps,
            skin_contacts: self.body.skin_contacts(body, x),
            object_contacts: object_reports.iter().map(|r| r.points.len()).sum(),
            object_depth: object_reports.iter().map(|r| r.max_depth).fold(0.0, f64::max),
            factorizations: report.factorizations,
            cg_iterations: report.cg_iterations,
            chord_steps: report.chord_steps,
            extrapolation,
        };
        *frames += 1;
        Ok(self.last.insert(Frame {
            index: frame,
            time,
            sim_time: frame as f64 / self.settings.fps,
            pose,
            clamp,
            stats,
            report,
            objects: objects::object_frames(&object_poses, &object_reports),
            ..geometry
        }))
    }

    /// The last step's frame (`None` before the first step).
    pub fn frame(&self) -> Option<&Frame> {
        self.last.as_ref()
    }

    /// The clock: time of the next step's pose, s.
    pub fn time(&self) -> f64 {
        (self.state.frames - self.state.clock_start) as f64 / self.settings.fps
    }

    /// Frames stepped so far.
    pub fn frames(&self) -> u64 {
        self.state.frames
    }

    /// (n_vertices) solved positions of all organs (the combined mesh of
    /// [`Runtime::body`]), m, full precision.
    pub fn positions(&self) -> &[Vector3<f64>] {
        &self.state.x
    }

    /// Excursion of every tendon group at the last solve, m ([`HandBody::tendon_excursions`]).
    pub fn tendon_excursions(&self) -> Vec<(String, f64)> {
        self.body.tendon_excursions(&self.state.body, &self.state.x)
    }

    /// The drawn skin at the last step: whether it is whole and what shows
    /// through it ([`crate::model::skin_check::SkinReport::posed`]; not part
    /// of a step, it costs about a tenth of a second on the shipped hand);
    /// `None` for a model without an envelope.
    pub fn skin_report(&self) -> Option<crate::model::skin_check::SkinReport> {
        let x = self.positions();
        let per_organ: Vec<&[nalgebra::Vector3<f64>]> =
            self.body.organs.iter().map(|s| &x[s.vertices.clone()]).collect();
        crate::model::skin_check::SkinReport::posed(&self.model, &per_organ, self.bone_transforms())
    }

    /// The static model.
    pub fn model(&self) -> &HandModel {
        &self.model
    }

    /// (n_bones) the bone transforms of the last step (world from bone), in
    /// f64 for numerical work; [`Frame::bones`] holds them for an app.
    pub fn bone_transforms(&self) -> &[nalgebra::Isometry3<f64>] {
        self.state.skeleton.transforms()
    }

    /// The rapier world of the bones: the skeleton's multibody, whose links
    /// give the bone transforms every step, with a collider on each bone:
    /// for an app's queries against the bones (ray casts, intersections, the
    /// bones' velocities) or its own bodies beside them.
    pub fn skeleton_world(&self) -> &crate::skeleton::SkeletonWorld {
        self.state.skeleton.world()
    }

    /// The rapier world of the objects ([`Runtime::add_object`]; bodies in
    /// the order of [`Frame::objects`]), for an app's queries or its own
    /// bodies beside them.
    pub fn objects_world(&self) -> &rapier3d_f64::prelude::PhysicsWorld {
        &self.state.objects.world
    }

    /// The combined body (organ slices, attachments).
    pub fn body(&self) -> &HandBody {
        &self.body
    }

    /// The body's state at the last step: its quasistatic problem (rest
    /// mesh, this step's strains and attachment targets) and posed sheaths.
    pub fn body_state(&self) -> &BodyState {
        &self.state.body
    }

    /// The settings it was built with.
    pub fn settings(&self) -> &RuntimeSettings {
        &self.settings
    }

    /// The static description of the frames: bone meshes, organ names,
    /// kinds and surface triangles, tendon names (the order of the frame's
    /// arrays); what a recording logs once.
    pub fn scene(&self) -> &SceneDescription {
        self.builder.scene()
    }
}
