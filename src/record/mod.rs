//! Recording: the runtime's frames to rerun (`.rrd`, or a live viewer) and
//! to MCAP with Foxglove schemas, written on a thread of its own.
//!
//! A recording is a [`SceneDescription`] (logged once: bone meshes in their
//! bone frames, organ surface topology, tendon group names, model metadata)
//! followed by one [`Frame`] per step (bone transforms, organ surface
//! positions, normals and a colour scalar, tendon centrelines, step
//! statistics), as the runtime gives them ([`crate::runtime::Runtime::step`],
//! [`crate::runtime::Runtime::scene`]). A [`Recorder`] hands each frame over
//! a bounded channel to a writer thread that owns the [`Sink`]s, so
//! serialization, compression and file IO stay off the simulation's hot path.
//!
//! ```no_run
//! use handsim::record::{Recorder, RecordingSettings};
//! use handsim::runtime::{Motion, Runtime};
//!
//! let mut runtime = Runtime::load("assets/hand".as_ref())?;
//! let files = RecordingSettings::files("recordings".as_ref(), "demo");
//! let mut recorder = Recorder::files(runtime.scene(), &files)?;
//! runtime.play(Motion::demo());
//! for _ in 0..30 {
//!     recorder.record(runtime.step()?)?;
//! }
//! let summary = recorder.finish()?; // waits until both files are complete
//! println!("{} frames", summary.frames);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! ## Where things go
//! - rerun ([`rerun_sink`], feature `rerun`): entities `ROOT/bones/<bone>`
//!   (static mesh + per-frame `Transform3D`), `ROOT/muscles/<organ>`,
//!   `ROOT/tendons/<group>` (+ `/centreline`), `ROOT/muscles/<organ>/fibers`
//!   (arrows), `ROOT/skin` (static triangle indices, per-frame positions,
//!   normals, colours), `stats/<quantity>` scalars
//!   ([`crate::runtime::StepStats::named`]); timelines `frame` and
//!   `sim_time`; a blueprint with 3D views and solver plots. `ROOT` is
//!   [`SceneDescription::root`] (`hand`).
//! - MCAP ([`mcap_sink`], feature `mcap`): `/tf` (`foxglove.FrameTransforms`),
//!   `/ROOT/bones` (once) and `/ROOT/organs`, `/ROOT/tendons`, `/ROOT/fibers` per frame
//!   (`foxglove.SceneUpdate`), `/stats` (JSON), and a `model` metadata record;
//!   chunked, indexed, each frame closing a chunk.
//!
//! The colours: [`colormap`] blends each tissue's colour toward a highlight
//! by the frame's strain scalar ([`crate::runtime::output`]).

pub mod colormap;
pub mod files;
pub mod interrupt;
#[cfg(feature = "mcap")]
pub mod mcap_sink;
mod recorder;
pub mod recover;
#[cfg(feature = "rerun")]
pub mod rerun_sink;

use std::path::{Path, PathBuf};

pub use interrupt::{Interrupt, StopSignal};
pub use recorder::{Recorder, RecorderSettings, RecordingSummary, SinkSummary};
pub use recover::{RecordingFormat, Recovered, recover};

use crate::model::OrganKind;
use crate::runtime::{Frame, SceneDescription};

/// Files to record to.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordingSettings {
    /// rerun `.rrd` file (feature `rerun`). Default none.
    pub rrd: Option<PathBuf>,
    /// MCAP file (feature `mcap`). Default none.
    pub mcap: Option<PathBuf>,
    /// Recording name (rerun application id). Default `handsim_hand`.
    pub name: String,
    /// Writer-thread queue.
    pub recorder: RecorderSettings,
}

impl Default for RecordingSettings {
    fn default() -> Self {
        Self {
            rrd: None,
            mcap: None,
            name: "handsim_hand".into(),
            recorder: RecorderSettings::default(),
        }
    }
}

impl RecordingSettings {
    /// `<dir>/<stem>.rrd` and `<dir>/<stem>.mcap`, each only where its cargo
    /// feature is on; the recording is named `handsim_<stem>`.
    pub fn files(dir: &Path, stem: &str) -> Self {
        Self {
            rrd: cfg!(feature = "rerun").then(|| dir.join(format!("{stem}.rrd"))),
            mcap: cfg!(feature = "mcap").then(|| dir.join(format!("{stem}.mcap"))),
            name: format!("handsim_{stem}"),
            recorder: RecorderSettings::default(),
        }
    }
}

/// A live rerun viewer to stream a run to, as a command line asks for it:
/// `--spawn` (start one) or `--connect [URL]` (a running one; `Some(None)`:
/// rerun's default URL, `rerun+http://127.0.0.1:9876/proxy`).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct LiveViewer {
    /// Start a viewer (the `rerun` executable on PATH).
    pub spawn: bool,
    /// Connect to a running viewer, at this URL or the default.
    pub connect: Option<Option<String>>,
}

impl LiveViewer {
    /// The flag asked for, `--spawn` or `--connect` (`None`: neither).
    pub fn flag(&self) -> Option<&'static str> {
        match (self.spawn, &self.connect) {
            (false, None) => None,
            (true, _) => Some("--spawn"),
            (false, Some(_)) => Some("--connect"),
        }
    }

    /// The URL `--connect` streams to (`None` for `--spawn` or neither).
    pub fn url(&self) -> Option<&str> {
        match &self.connect {
            Some(url) if !self.spawn => Some(url.as_deref().unwrap_or("rerun+http://127.0.0.1:9876/proxy")),
            _ => None,
        }
    }

    /// What [`Self::sink`] is about to do, for a progress line.
    pub fn describe(&self) -> String {
        match self.url() {
            Some(url) => format!("connecting to the rerun viewer at {url}"),
            None => "spawning a rerun viewer".into(),
        }
    }

    /// The sink that streams to the viewer, ready before a long run: spawned,
    /// or checked to be listening (`rerun_sink::RerunTarget::ready`), so that a
    /// viewer that cannot be had is reported at once. `None` when neither flag
    /// is set; [`RecordError::Viewer`], naming the flag, when the viewer
    /// cannot be started or reached or the cargo feature `rerun` is off.
    pub fn sink(&self) -> Result<Option<Box<dyn Sink>>, RecordError> {
        let Some(flag) = self.flag() else {
            return Ok(None);
        };
        #[cfg(feature = "rerun")]
        {
            use rerun_sink::{RerunSink, RerunTarget};
            let target = match &self.connect {
                Some(url) if !self.spawn => RerunTarget::Connect(url.clone()),
                _ => RerunTarget::Spawn,
            };
            match target.ready() {
                Ok(target) => Ok(Some(Box::new(RerunSink::new(target)))),
                Err(e) => Err(RecordError::Viewer(format!("{flag}: {e}"))),
            }
        }
        #[cfg(not(feature = "rerun"))]
        Err(RecordError::Viewer(format!(
            "{flag} streams to a rerun viewer, but this handsim was built without the `rerun` cargo feature \
             (build it with the default features)"
        )))
    }
}

/// Entity path of organ `i` of `scene` relative to the root: `skin` for the
/// only envelope (`skin/<name>` if there are several), `muscles/<name>`,
/// `tendons/<name>`.
pub fn organ_path(scene: &SceneDescription, i: usize) -> String {
    let o = &scene.organs[i];
    match o.kind {
        OrganKind::Envelope => {
            if scene.organs.iter().filter(|p| p.kind == OrganKind::Envelope).count() == 1 {
                "skin".into()
            } else {
                format!("skin/{}", o.name)
            }
        }
        OrganKind::Muscle => format!("muscles/{}", o.name),
        OrganKind::Tendon => format!("tendons/{}", o.name),
    }
}

/// Checks that `frame` fits `scene` (counts and array lengths, finite times).
pub fn check_frame(frame: &Frame, scene: &SceneDescription) -> Result<(), RecordError> {
    let bad = |problem: String| {
        Err(RecordError::Frame {
            index: frame.index,
            problem,
        })
    };
    let counts = [
        ("bone transforms", frame.bones.len(), scene.bones.len()),
        ("organs", frame.organs.len(), scene.organs.len()),
        ("tendon centrelines", frame.tendons.len(), scene.tendons.len()),
        ("fiber arrow sets", frame.fibers.len(), scene.fibers.len()),
        ("objects", frame.objects.len(), scene.objects.len()),
    ];
    for (what, got, expected) in counts {
        if got != expected {
            return bad(format!("{got} {what}, the scene has {expected}"));
        }
    }
    for (o, s) in frame.organs.iter().zip(&scene.organs) {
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
    for (a, name) in frame.fibers.iter().zip(&scene.fibers) {
        if a.origins.len() != a.vectors.len() {
            return bad(format!(
                "fibers of '{name}': {} origins, {} vectors",
                a.origins.len(),
                a.vectors.len()
            ));
        }
    }
    if !frame.sim_time.is_finite() {
        return bad(format!("sim_time {} is not finite", frame.sim_time));
    }
    Ok(())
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
    /// A live viewer cannot be had ([`LiveViewer::sink`]; the message names the flag).
    #[error("{0}")]
    Viewer(String),
    /// The writer thread stopped (after an earlier error, or it panicked).
    #[error("the recording thread stopped: {0}")]
    WriterStopped(String),
    /// Another running recorder holds the file's lock ([`files`]).
    #[error(
        "{path} is being written by another running handsim (it holds {lock}): wait for it to end, or record elsewhere"
    )]
    Busy {
        /// The recording file.
        path: PathBuf,
        /// Its lock file.
        lock: PathBuf,
    },
    /// A recording failed; the frames written before are in partial files.
    #[error("{source}; the recording was not finished: the frames written so far are in {partials}")]
    Unfinished {
        /// The partial files, comma-separated.
        partials: String,
        /// What failed.
        #[source]
        source: Box<RecordError>,
    },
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
