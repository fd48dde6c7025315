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

use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;
use std::time::Instant;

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
        }
    }

    /// A recorder of `scene` to the files of `files` (the MCAP file is
    /// created here, the `.rrd` when the writer starts), named `files.name`.
    pub fn files(scene: &SceneDescription, files: &RecordingSettings) -> Result<Self, RecordError> {
        let sinks = file_sinks(files.rrd.as_deref(), files.mcap.as_deref())?;
        Ok(Self::named(scene, files, sinks))
    }

    /// [`Self::files`] and the `extra` sink too (a live viewer's,
    /// [`super::LiveViewer::sink`]); `None` when there is nothing to write to.
    pub fn files_and(
        scene: &SceneDescription,
        files: &RecordingSettings,
        extra: Option<Box<dyn Sink>>,
    ) -> Result<Option<Self>, RecordError> {
        let mut sinks = file_sinks(files.rrd.as_deref(), files.mcap.as_deref())?;
        sinks.extend(extra);
        Ok((!sinks.is_empty()).then(|| Self::named(scene, files, sinks)))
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
        result.map_err(|()| self.stopped())
    }

    /// Waits for the writer to write every frame and close the sinks.
    pub fn finish(mut self) -> Result<RecordingSummary, RecordError> {
        self.tx = None;
        let mut summary = self.join()?;
        summary.record_seconds = self.record_seconds;
        summary.blocked_seconds = self.blocked_seconds;
        Ok(summary)
    }

    /// The writer stopped: join it and return its error.
    fn stopped(&mut self) -> RecordError {
        self.tx = None;
        match self.join() {
            Err(e) => e,
            Ok(_) => RecordError::WriterStopped("it ended early without an error".into()),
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

impl Drop for Recorder {
    /// Closes the sinks (errors are dropped: call [`Recorder::finish`] to see them).
    fn drop(&mut self) {
        self.tx = None;
        let _ = self.join();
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
