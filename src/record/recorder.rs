//! The recorder: frames go over a bounded channel to a writer thread that owns
//! the sinks, so the simulation thread only checks a frame and copies it.
//!
//! The channel holds [`RecorderSettings::queue`] frames; when the writer falls
//! behind by more than that, [`Recorder::record`] blocks (backpressure: memory
//! stays bounded), and the time it blocked is reported in
//! [`RecordingSummary::blocked_seconds`]. The first sink error stops the
//! thread: every sink is still finished (so what was written stays readable),
//! and the error is returned by the next [`Recorder::record`] or by
//! [`Recorder::finish`].
//!
//! A recorder of files ([`Recorder::files`]) writes each under a temporary
//! name and renames it into place in [`Recorder::finish`], under a lock
//! ([`super::files`]): an existing recording is replaced only by a finished
//! one, and two runs never write one file.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;
use std::time::Instant;

use super::files::OutputFiles;
use super::{RecordError, RecordingSettings, Sink, check_frame, file_sinks};
use crate::runtime::{Frame, SceneDescription};

/// Recorder settings.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RecorderSettings {
    /// Frames that may wait for the writer thread before `record` blocks. Default 4.
    pub queue: usize,
}

impl Default for RecorderSettings {
    fn default() -> Self {
        Self { queue: 4 }
    }
}

/// What one sink wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct SinkSummary {
    /// Sink name.
    pub name: String,
    /// Bytes written, where the sink knows (files).
    pub bytes: Option<u64>,
    /// Writer-thread seconds spent in this sink (scene, frames and finish).
    pub seconds: f64,
}

/// What a finished recording wrote.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RecordingSummary {
    /// Frames written.
    pub frames: u64,
    /// Per sink.
    pub sinks: Vec<SinkSummary>,
    /// Seconds the simulation thread spent in [`Recorder::record`] (checks,
    /// hand-over, waiting for a full queue).
    pub record_seconds: f64,
    /// Of those, seconds blocked on a full queue.
    pub blocked_seconds: f64,
    /// The files renamed into place ([`Recorder::files`]; empty for other sinks).
    pub files: Vec<PathBuf>,
}

type WriterResult = Result<RecordingSummary, RecordError>;

/// Records frames to sinks on a writer thread.
#[derive(Debug)]
pub struct Recorder {
    scene: Arc<SceneDescription>,
    tx: Option<SyncSender<Box<Frame>>>,
    handle: Option<JoinHandle<WriterResult>>,
    record_seconds: f64,
    blocked_seconds: f64,
    /// The files being written ([`Self::files`]).
    output: Option<OutputFiles>,
    /// Frames handed to the writer.
    sent: u64,
}

impl Recorder {
    /// Starts the writer thread, which logs `scene` to every sink first.
    pub fn new(scene: SceneDescription, sinks: Vec<Box<dyn Sink>>, settings: RecorderSettings) -> Self {
        let scene = Arc::new(scene);
        let (tx, rx) = sync_channel(settings.queue.max(1));
        let thread_scene = Arc::clone(&scene);
        let handle = std::thread::Builder::new()
            .name("handsim-recorder".into())
            .spawn(move || write_all(&thread_scene, sinks, rx));
        let (tx, handle) = match handle {
            Ok(h) => (Some(tx), Some(h)),
            Err(_) => (None, None),
        };
        Self {
            scene,
            tx,
            handle,
            record_seconds: 0.0,
            blocked_seconds: 0.0,
            output: None,
            sent: 0,
        }
    }

    /// A recorder of `scene` to the files of `files`, named `files.name`.
    /// Each file is locked and written under a temporary name
    /// (`NAME.EXT.<pid>.partial`) until [`Self::finish`] renames it into
    /// place; [`RecordError::Busy`] when another recorder is writing one of them.
    pub fn files(scene: &SceneDescription, files: &RecordingSettings) -> Result<Self, RecordError> {
        let (output, sinks) = partial_sinks(files)?;
        let mut recorder = Self::named(scene, files, sinks);
        recorder.output = Some(output);
        Ok(recorder)
    }

    /// [`Self::files`] and the `extra` sink too (a live viewer's,
    /// [`super::LiveViewer::sink`]); `None` when there is nothing to write to.
    pub fn files_and(
        scene: &SceneDescription,
        files: &RecordingSettings,
        extra: Option<Box<dyn Sink>>,
    ) -> Result<Option<Self>, RecordError> {
        let (output, mut sinks) = partial_sinks(files)?;
        sinks.extend(extra);
        Ok((!sinks.is_empty()).then(|| {
            let mut recorder = Self::named(scene, files, sinks);
            recorder.output = Some(output);
            recorder
        }))
    }

    /// A recorder of `scene`, named `files.name`, to `sinks`.
    fn named(scene: &SceneDescription, files: &RecordingSettings, sinks: Vec<Box<dyn Sink>>) -> Self {
        let mut scene = scene.clone();
        scene.name.clone_from(&files.name);
        Self::new(scene, sinks, files.recorder)
    }

    /// The scene being recorded.
    pub fn scene(&self) -> &SceneDescription {
        &self.scene
    }

    /// Checks `frame` against the scene and hands a copy to the writer thread
    /// (blocks while the queue is full). Returns the writer's error if it has stopped.
    pub fn record(&mut self, frame: &Frame) -> Result<(), RecordError> {
        let start = Instant::now();
        check_frame(frame, &self.scene)?;
        let Some(tx) = &self.tx else {
            return Err(self.stopped());
        };
        let frame = Box::new(frame.clone());
        let result = match tx.try_send(frame) {
            Ok(()) => Ok(()),
            Err(std::sync::mpsc::TrySendError::Full(frame)) => {
                let wait = Instant::now();
                let r = tx.send(frame).map_err(|_| ());
                self.blocked_seconds += wait.elapsed().as_secs_f64();
                r
            }
            Err(std::sync::mpsc::TrySendError::Disconnected(_)) => Err(()),
        };
        self.record_seconds += start.elapsed().as_secs_f64();
        self.sent += u64::from(result.is_ok());
        result.map_err(|()| self.stopped())
    }

    /// Waits for the writer to write every frame and close the sinks, then
    /// renames the files into place. On an error the files in place are
    /// untouched and the error names the partial files that hold the frames
    /// written so far ([`RecordError::Unfinished`]).
    pub fn finish(mut self) -> Result<RecordingSummary, RecordError> {
        self.tx = None;
        let joined = self.join();
        let output = self.output.take();
        let mut summary = match (joined, output) {
            (Ok(summary), None) => summary,
            (Ok(mut summary), Some(output)) => {
                summary.files = output.commit()?;
                summary
            }
            (Err(e), None) => return Err(e),
            (Err(e), Some(output)) => return Err(unfinished(e, &output)),
        };
        summary.record_seconds = self.record_seconds;
        summary.blocked_seconds = self.blocked_seconds;
        Ok(summary)
    }

    /// Closes the sinks without renaming the files into place (a run that
    /// failed): the files in place are untouched, and the partial files,
    /// returned, hold the frames written so far (removed, and none returned,
    /// when no frame was recorded).
    pub fn abandon(mut self) -> Vec<PathBuf> {
        self.close_unfinished()
    }

    /// Joins the writer and keeps the partial files if they hold a frame.
    fn close_unfinished(&mut self) -> Vec<PathBuf> {
        self.tx = None;
        let _ = self.join();
        let Some(output) = self.output.take() else {
            return Vec::new();
        };
        let partials = output.partials();
        if self.sent > 0 {
            return partials;
        }
        for p in &partials {
            let _ = std::fs::remove_file(p);
        }
        Vec::new()
    }

    /// The writer stopped: join it and return its error (naming the partial files).
    fn stopped(&mut self) -> RecordError {
        self.tx = None;
        let e = match self.join() {
            Err(e) => e,
            Ok(_) => RecordError::WriterStopped("it ended early without an error".into()),
        };
        match &self.output {
            Some(output) => unfinished(e, output),
            None => e,
        }
    }

    fn join(&mut self) -> WriterResult {
        let Some(handle) = self.handle.take() else {
            return Err(RecordError::WriterStopped(
                "no writer thread (could not start, or already joined)".into(),
            ));
        };
        match handle.join() {
            Ok(r) => r,
            Err(_) => Err(RecordError::WriterStopped("the writer thread panicked".into())),
        }
    }
}

/// Sinks writing the partial files of `files`, and the locked files.
fn partial_sinks(files: &RecordingSettings) -> Result<(OutputFiles, Vec<Box<dyn Sink>>), RecordError> {
    let destinations: Vec<&std::path::Path> = [files.rrd.as_deref(), files.mcap.as_deref()]
        .into_iter()
        .flatten()
        .collect();
    let output = OutputFiles::acquire(&destinations)?;
    let partial = |d: Option<&std::path::Path>| d.and_then(|d| output.partial(d)).map(|p| p.to_path_buf());
    let (rrd, mcap) = (partial(files.rrd.as_deref()), partial(files.mcap.as_deref()));
    let sinks = file_sinks(rrd.as_deref(), mcap.as_deref())?;
    Ok((output, sinks))
}

/// `error`, with the partial files that keep what was written.
fn unfinished(error: RecordError, output: &OutputFiles) -> RecordError {
    let partials = output.partials();
    if partials.is_empty() {
        return error;
    }
    RecordError::Unfinished {
        partials: partials
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", "),
        source: Box::new(error),
    }
}

impl Drop for Recorder {
    /// Closes the sinks; files are not renamed into place but kept as partial
    /// files if they hold a frame (errors are dropped: call
    /// [`Recorder::finish`] to see them).
    fn drop(&mut self) {
        self.close_unfinished();
    }
}

/// One sink operation, timed by the writer thread.
type SinkOp<'a> = dyn FnMut(&mut Box<dyn Sink>) -> Result<(), RecordError> + 'a;

/// The writer thread: the scene, every frame, then finish every sink.
fn write_all(scene: &SceneDescription, mut sinks: Vec<Box<dyn Sink>>, rx: Receiver<Box<Frame>>) -> WriterResult {
    let mut seconds = vec![0.0; sinks.len()];
    let mut timed = |i: usize, sink: &mut Box<dyn Sink>, f: &mut SinkOp| {
        let t = Instant::now();
        let r = f(sink);
        seconds[i] += t.elapsed().as_secs_f64();
        r
    };
    let mut error = None;
    for (i, sink) in sinks.iter_mut().enumerate() {
        if let Err(e) = timed(i, sink, &mut |s| s.begin(scene)) {
            error = Some(e);
            break;
        }
    }
    let mut frames = 0;
    if error.is_none() {
        'frames: for frame in rx.iter() {
            for (i, sink) in sinks.iter_mut().enumerate() {
                if let Err(e) = timed(i, sink, &mut |s| s.frame(scene, &frame)) {
                    error = Some(e);
                    break 'frames;
                }
            }
            frames += 1;
        }
    }
    let mut out = Vec::with_capacity(sinks.len());
    for (i, sink) in sinks.iter_mut().enumerate() {
        let t = Instant::now();
        let r = sink.finish();
        seconds[i] += t.elapsed().as_secs_f64();
        match r {
            Ok(bytes) => out.push(SinkSummary {
                name: sink.name().to_string(),
                bytes,
                seconds: seconds[i],
            }),
            Err(e) => {
                error.get_or_insert(e);
            }
        }
    }
    match error {
        Some(e) => Err(e),
        None => Ok(RecordingSummary {
            frames,
            sinks: out,
            ..Default::default()
        }),
    }
}
