//! Recording: every simulated frame to rerun (`.rrd`, or a live viewer) and
//! to MCAP with Foxglove schemas, written on a thread of its own.
//!
//! A recording is a [`SceneDescription`] (logged once: bone meshes in their
//! bone frames, organ surface topology, tendon group names, model metadata)
//! followed by one [`Frame`] per step (bone transforms, organ surface
//! positions, normals and a colour scalar, tendon centrelines, solver
//! statistics). A [`Recorder`] hands each frame over a bounded channel to a
//! writer thread that owns the [`Sink`]s, so serialization, compression and
//! file IO stay off the simulation's hot path.
//!
//! ## The colour scalar
//! Per tet, the elastic strain magnitude
//! $$\varepsilon_e = \|F_e - R_e\|_F = \Big(\sum_{i=1}^3 (\sigma_i - 1)^2\Big)^{1/2},$$
//! with $F_e = F F_p^{-1}$ the elastic deformation gradient (the plastic
//! strain removed), $F_e = U \Sigma V^T$ its rotation-variant SVD
//! ($\sigma_3 < 0$ for an inverted tet, which therefore shows as strongly
//! strained) and $R_e = U V^T$ its rotation. It is zero for any rigid motion
//! and about the engineering strain for small strains. Surface vertices get
//! the volume-weighted mean over their tets ([`surface::SurfaceMap`]). The
//! colour blends each tissue's own colour toward a highlight over
//! $0 \le \varepsilon \le$ [`SceneDescription::strain_range`] (see
//! [`colormap`]), so anatomy stays recognizable and strain hot spots stand out.
//!
//! ## Where things go
//! - rerun ([`rerun_sink`], feature `rerun`): entities `ROOT/bones/<bone>`
//!   (static mesh + per-frame `Transform3D`), `ROOT/muscles/<organ>`,
//!   `ROOT/tendons/<group>` (+ `/centreline`), `ROOT/muscles/<organ>/fibers`
//!   (arrows, [`fibers`]), `ROOT/skin` (static triangle
//!   indices, per-frame positions, normals, colours), `stats/<quantity>/<solve>`
//!   scalars; timelines `frame` and `sim_time`; a blueprint with 3D views and
//!   solver plots. `ROOT` is [`SceneDescription::root`] (`hand`).
//! - MCAP ([`mcap_sink`], feature `mcap`): `/tf` (`foxglove.FrameTransforms`),
//!   `/ROOT/bones` (once) and `/ROOT/organs`, `/ROOT/tendons`, `/ROOT/fibers` per frame
//!   (`foxglove.SceneUpdate`), `/stats` (JSON), and a `model` metadata record;
//!   chunked, indexed, each frame closing a chunk.
//!
//! Frames for the hand come from [`hand::HandFrameBuilder`]; for any other
//! [`crate::solver::QuasistaticProblem`], from [`surface::SurfaceMap`]s.

pub mod colormap;
pub mod fibers;
pub mod hand;
#[cfg(feature = "mcap")]
pub mod mcap_sink;
mod recorder;
#[cfg(feature = "rerun")]
pub mod rerun_sink;
pub mod surface;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::Isometry3;

pub use crate::procedural::organs::OrganKind;
use crate::solver::NewtonReport;
pub use recorder::{Recorder, RecorderSettings, RecordingSummary, SinkSummary};

/// A bone's surface, in the bone's own frame.
#[derive(Clone, Debug, PartialEq)]
pub struct BoneMesh {
    /// Bone name (an entity / frame name).
    pub name: String,
    /// Vertices in the bone frame, m.
    pub vertices: Vec<[f32; 3]>,
    /// Outward triangles.
    pub triangles: Vec<[u32; 3]>,
}

/// An organ's boundary surface, re-indexed to its surface vertices only.
#[derive(Clone, Debug, PartialEq)]
pub struct OrganSurface {
    /// Organ name.
    pub name: String,
    /// Tissue (decides the entity folder and the colour).
    pub kind: OrganKind,
    /// Number of surface vertices (the length of every per-frame array).
    pub n_vertices: usize,
    /// Outward triangles, indices into the surface vertices.
    pub triangles: Vec<[u32; 3]>,
}

/// A viewpoint for the 3D views (world coordinates, m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position.
    pub position: [f32; 3],
    /// Point looked at (the orbit centre).
    pub look_target: [f32; 3],
    /// Up direction.
    pub up: [f32; 3],
}

/// What a recording logs once, before the first frame.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneDescription {
    /// Recording / application name (rerun application id). E.g. `handsim_hand_pose`.
    pub name: String,
    /// First entity-path component for the anatomy. Default `hand`.
    pub root: String,
    /// Bones and their meshes.
    pub bones: Vec<BoneMesh>,
    /// Organs and their surface topology.
    pub organs: Vec<OrganSurface>,
    /// Tendon groups that carry a centreline polyline per frame.
    pub tendons: Vec<String>,
    /// Muscles that carry fiber arrows per frame ([`fibers`]).
    pub fibers: Vec<String>,
    /// Names of the solves each frame reports statistics for (one line each in the plots).
    pub solves: Vec<String>,
    /// Colour scalar value that maps to full highlight (see [`colormap`]). Default 0.3.
    pub strain_range: f32,
    /// Free-form model description (level of detail, counts, units, frame...).
    pub metadata: BTreeMap<String, String>,
    /// Where the 3D views look from (`None`: the viewer's default). Default `None`.
    pub camera: Option<Camera>,
}

impl SceneDescription {
    /// An empty scene called `name` with root `hand`, strain range 0.3.
    pub fn new(name: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            root: "hand".into(),
            bones: Vec::new(),
            organs: Vec::new(),
            tendons: Vec::new(),
            fibers: Vec::new(),
            solves: Vec::new(),
            strain_range: 0.3,
            metadata: BTreeMap::new(),
            camera: None,
        }
    }

    /// Entity path of organ `i` relative to the root: `skin` for the only
    /// envelope (`skin/<name>` if there are several), `muscles/<name>`,
    /// `tendons/<name>`.
    pub fn organ_path(&self, i: usize) -> String {
        let o = &self.organs[i];
        match o.kind {
            OrganKind::Envelope => {
                if self.organs.iter().filter(|p| p.kind == OrganKind::Envelope).count() == 1 {
                    "skin".into()
                } else {
                    format!("skin/{}", o.name)
                }
            }
            OrganKind::Muscle => format!("muscles/{}", o.name),
            OrganKind::Tendon => format!("tendons/{}", o.name),
        }
    }
}

/// One organ's surface in one frame (arrays of [`OrganSurface::n_vertices`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OrganFrame {
    /// Surface vertex positions, m.
    pub positions: Vec<[f32; 3]>,
    /// Unit vertex normals (area-weighted).
    pub normals: Vec<[f32; 3]>,
    /// Colour scalar per surface vertex: the elastic strain magnitude (module docs).
    pub strain: Vec<f32>,
}

/// One muscle's fiber arrows in one frame ([`fibers`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FiberArrows {
    /// Arrow tails, m.
    pub origins: Vec<[f32; 3]>,
    /// Arrow vectors (tail to head), m.
    pub vectors: Vec<[f32; 3]>,
}

/// What one solve of a frame did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepStats {
    /// Newton iterations.
    pub newton_iterations: u32,
    /// Whether the tolerance was reached.
    pub converged: bool,
    /// Final relative residual $\|g\|_\infty / f_{ref}$.
    pub residual: f64,
    /// Wall-clock time of the solve, s.
    pub step_seconds: f64,
    /// Final total energy, J.
    pub energy: f64,
    /// Plastic strains clamped this step (0 where the caller does not clamp).
    pub clamped_strains: u32,
    /// Tets with $\det F \le 0$.
    pub inverted_tets: u32,
    /// Line searches that found no acceptable step.
    pub line_search_failures: u32,
}

impl StepStats {
    /// The statistics of a Newton report (`clamped_strains` 0).
    pub fn from_report(report: &NewtonReport) -> Self {
        let c = |v: usize| u32::try_from(v).unwrap_or(u32::MAX);
        Self {
            newton_iterations: c(report.iterations),
            converged: report.converged,
            residual: report.residual,
            step_seconds: report.seconds.total,
            energy: report.energy,
            clamped_strains: 0,
            inverted_tets: c(report.inverted_tets),
            line_search_failures: c(report.line_search_stalls),
        }
    }

    /// `(name, value)` of every statistic, in plot order; the names are the
    /// rerun entity names under `stats/` and the JSON keys of the MCAP stats.
    pub fn named(&self) -> [(&'static str, f64); 8] {
        [
            ("newton_iterations", self.newton_iterations as f64),
            ("residual", self.residual),
            ("step_ms", self.step_seconds * 1e3),
            ("energy", self.energy),
            ("inverted_tets", self.inverted_tets as f64),
            ("line_search_failures", self.line_search_failures as f64),
            ("clamped_strains", self.clamped_strains as f64),
            ("converged", if self.converged { 1.0 } else { 0.0 }),
        ]
    }
}

/// What one step produced.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Frame {
    /// Frame number (the `frame` timeline).
    pub index: u64,
    /// Simulated time, s (the `sim_time` timeline; quasistatic: the pose-sequence clock).
    pub sim_time: f64,
    /// (n_bones) world from bone transform, in [`SceneDescription::bones`] order.
    pub bones: Vec<Isometry3<f64>>,
    /// (n_organs) in [`SceneDescription::organs`] order.
    pub organs: Vec<OrganFrame>,
    /// (n_tendons) centreline polyline of each tendon group, m.
    pub tendons: Vec<Vec<[f32; 3]>>,
    /// (n_fibers) fiber arrows of each muscle in [`SceneDescription::fibers`].
    pub fibers: Vec<FiberArrows>,
    /// (n_solves) statistics of each solve, in [`SceneDescription::solves`] order.
    pub stats: Vec<StepStats>,
}

impl Frame {
    /// Checks that the frame fits `scene` (counts and array lengths).
    pub fn check(&self, scene: &SceneDescription) -> Result<(), RecordError> {
        let bad = |problem: String| {
            Err(RecordError::Frame {
                index: self.index,
                problem,
            })
        };
        let counts = [
            ("bone transforms", self.bones.len(), scene.bones.len()),
            ("organs", self.organs.len(), scene.organs.len()),
            ("tendon centrelines", self.tendons.len(), scene.tendons.len()),
            ("fiber arrow sets", self.fibers.len(), scene.fibers.len()),
            ("solve statistics", self.stats.len(), scene.solves.len()),
        ];
        for (what, got, expected) in counts {
            if got != expected {
                return bad(format!("{got} {what}, the scene has {expected}"));
            }
        }
        for (o, s) in self.organs.iter().zip(&scene.organs) {
            let n = s.n_vertices;
            if o.positions.len() != n || o.normals.len() != n || o.strain.len() != n {
                return bad(format!(
                    "organ '{}': {} positions, {} normals, {} strains; its surface has {n} vertices",
                    s.name,
                    o.positions.len(),
                    o.normals.len(),
                    o.strain.len()
                ));
            }
        }
        for (a, name) in self.fibers.iter().zip(&scene.fibers) {
            if a.origins.len() != a.vectors.len() {
                return bad(format!(
                    "fibers of '{name}': {} origins, {} vectors",
                    a.origins.len(),
                    a.vectors.len()
                ));
            }
        }
        if !self.sim_time.is_finite() {
            return bad(format!("sim_time {} is not finite", self.sim_time));
        }
        Ok(())
    }
}

/// Why a recording could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// A file could not be created or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        #[source]
        source: std::io::Error,
    },
    /// The rerun SDK refused (file sink, spawn, connection, blueprint).
    #[cfg(feature = "rerun")]
    #[error("rerun: {0}")]
    Rerun(#[from] rerun::RecordingStreamError),
    /// The MCAP writer failed.
    #[cfg(feature = "mcap")]
    #[error("mcap: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A message could not be encoded.
    #[error("encoding {what}: {message}")]
    Encode {
        /// The message.
        what: String,
        /// Why.
        message: String,
    },
    /// A frame does not fit the scene description.
    #[error("frame {index}: {problem}")]
    Frame {
        /// Its index.
        index: u64,
        /// What does not fit.
        problem: String,
    },
    /// The sink was asked for but its cargo feature is off.
    #[error("recording to {what} needs the cargo feature '{feature}'")]
    FeatureDisabled {
        /// The target asked for.
        what: String,
        /// The feature that provides it.
        feature: &'static str,
    },
    /// The writer thread stopped (after an earlier error, or it panicked).
    #[error("the recording thread stopped: {0}")]
    WriterStopped(String),
}

/// Where frames are written. Each sink is driven by the recorder's thread:
/// `begin` once, `frame` per frame, `finish` once (also after an error in
/// another sink).
pub trait Sink: Send {
    /// A short name for messages (`rerun`, `mcap`).
    fn name(&self) -> &str;
    /// Logs the static scene.
    fn begin(&mut self, scene: &SceneDescription) -> Result<(), RecordError>;
    /// Logs one frame.
    fn frame(&mut self, scene: &SceneDescription, frame: &Frame) -> Result<(), RecordError>;
    /// Flushes and closes; returns the bytes written, where known.
    fn finish(&mut self) -> Result<Option<u64>, RecordError>;
}

/// Sinks for the usual files: an `.rrd` (feature `rerun`) and an `.mcap`
/// (feature `mcap`); the MCAP file is created here, the `.rrd` when the
/// recorder starts. Asking for a file whose feature is off is an error.
pub fn file_sinks(rrd: Option<&Path>, mcap: Option<&Path>) -> Result<Vec<Box<dyn Sink>>, RecordError> {
    let mut sinks = Vec::new();
    if let Some(path) = rrd {
        sinks.push(rrd_sink(path)?);
    }
    if let Some(path) = mcap {
        sinks.push(mcap_sink(path)?);
    }
    Ok(sinks)
}

fn rrd_sink(path: &Path) -> Result<Box<dyn Sink>, RecordError> {
    #[cfg(feature = "rerun")]
    {
        Ok(Box::new(rerun_sink::RerunSink::new(rerun_sink::RerunTarget::File(
            path.to_path_buf(),
        ))))
    }
    #[cfg(not(feature = "rerun"))]
    {
        Err(RecordError::FeatureDisabled {
            what: path.display().to_string(),
            feature: "rerun",
        })
    }
}

fn mcap_sink(path: &Path) -> Result<Box<dyn Sink>, RecordError> {
    #[cfg(feature = "mcap")]
    {
        Ok(Box::new(mcap_sink::McapSink::create(path)?))
    }
    #[cfg(not(feature = "mcap"))]
    {
        Err(RecordError::FeatureDisabled {
            what: path.display().to_string(),
            feature: "mcap",
        })
    }
}
