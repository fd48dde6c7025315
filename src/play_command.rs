//! `handsim play` and `handsim recover` (part of the `handsim` binary, not
//! of the library): a motion or scene played on a hand model and recorded,
//! stopped cleanly by Ctrl-C or SIGTERM, with failed frames in the exit
//! status; and a killed run's partial recordings recovered.

use std::process::ExitCode;

/// Exit status of a run whose frames failed (see `--allow-failed-frames`).
pub(crate) const FAILED_FRAMES: u8 = 3;

/// Watching a run live in a rerun viewer, besides the files (cargo feature
/// `rerun`; without it the flags are refused with an error).
#[derive(clap::Args, Clone, Debug, Default)]
pub(crate) struct LiveArgs {
    /// Also stream the run live to a new rerun viewer (the `rerun` executable
    /// on PATH: `pip install rerun-sdk==0.36.3`; a viewer already listening
    /// on port 9876 is used instead). The files are still written.
    #[arg(long, conflicts_with = "connect")]
    spawn: bool,
    /// Also stream the run live to a running rerun viewer at URL (default
    /// rerun+http://127.0.0.1:9876/proxy, where `rerun` listens). The files
    /// are still written.
    #[arg(long, value_name = "URL")]
    connect: Option<Option<String>>,
}

impl LiveArgs {
    /// The live viewer's sink, ready before the model loads (`None`: no flag).
    fn sink(&self) -> Result<Option<Box<dyn handsim::record::Sink>>, handsim::record::RecordError> {
        let viewer = handsim::record::LiveViewer {
            spawn: self.spawn,
            connect: self.connect.clone(),
        };
        if let Some(flag) = viewer.flag() {
            eprintln!("{flag}: {}", viewer.describe());
        }
        viewer.sink()
    }
}

/// How a `play` run ended.
pub(crate) enum Played {
    /// Every frame was solved; `failed` of them failed.
    Done { failed: usize },
    /// A signal stopped it after a frame; the recordings hold the frames so far.
    Stopped(handsim::record::StopSignal),
}

pub(crate) fn recover(file: &std::path::Path, out: Option<&std::path::Path>) -> ExitCode {
    let out = out.map_or_else(|| handsim::record::recover::default_output(file), |p| p.to_path_buf());
    match handsim::record::recover(file, &out) {
        Ok(r) => {
            let what = match r.format {
                handsim::record::RecordingFormat::Rrd => "rerun log messages",
                handsim::record::RecordingFormat::Mcap => "MCAP messages",
            };
            println!(
                "recovered {} {what} of {} ({} bytes) into {}",
                r.messages,
                file.display(),
                r.input_bytes,
                r.output.display()
            );
            match &r.stopped {
                Some(why) => println!("  reading stopped at the first incomplete record: {why}"),
                None => println!("  the input ended cleanly"),
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn play(
    motion_file: Option<&std::path::Path>,
    scene_file: Option<&std::path::Path>,
    model_dir: Option<&std::path::Path>,
    out: &std::path::Path,
    no_record: bool,
    fps: f64,
    interpolation: Option<&str>,
    live: &LiveArgs,
) -> Result<Played, Box<dyn std::error::Error>> {
    use handsim::model::HandModel;
    use handsim::record::RecordingSettings;
    use handsim::runtime::{Interpolation, Motion, Runtime, RuntimeSettings, Scene, StatsSummary};
    let file = motion_file.or(scene_file).ok_or("give --motion or --scene")?;
    let live = live.sink()?;
    let settings = RuntimeSettings {
        fps,
        ..Default::default()
    };
    let stem = file.file_stem().and_then(|s| s.to_str()).unwrap_or("motion");
    let files = if no_record {
        RecordingSettings {
            name: format!("handsim_{stem}"),
            ..Default::default()
        }
    } else {
        std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
        RecordingSettings::files(out, stem)
    };
    let default_dir = std::path::Path::new("assets/hand");
    let (mut runtime, mut motion) = match scene_file {
        Some(path) => {
            let mut scene = Scene::load(path)?;
            if let Some(dir) = model_dir {
                // --model overrides the scene's model
                scene.model = Some(dir.to_owned());
            }
            let motion = scene.load_motion(path)?;
            let model = match scene.level()?.level {
                0 => HandModel::load(scene.model_folder(default_dir))?,
                level => handsim::groundtruth::shipped_model(level)?,
            };
            let (runtime, plan) = Runtime::from_scene(&scene, path, model, settings)?;
            eprintln!(
                "scene {}: level of detail {} (charted skin error {} mm, budget {} mm); moving joints {}; simulated whole: {}; {} of {} vertices frozen after the first frame",
                path.display(),
                plan.level.level,
                plan.level.skin_mean_mm,
                scene.error_budget_mm,
                plan.moving.iter().map(|d| d.name()).collect::<Vec<_>>().join(", "),
                if plan.whole.is_empty() {
                    "none".into()
                } else {
                    plan.whole.join(", ")
                },
                plan.n_frozen(),
                plan.frozen.len()
            );
            (runtime, motion)
        }
        None => {
            // the motion first: a bad file fails before the model loads
            let motion = Motion::load(file)?;
            let model = match model_dir {
                Some(dir) => HandModel::load(dir)?,
                None if default_dir.join("manifest.json").exists() => HandModel::load(default_dir)?,
                None => {
                    eprintln!("assets/hand has no model (no manifest.json): generating the level-0 hand instead");
                    handsim::procedural::generate_hand(0)?
                }
            };
            (Runtime::new(model, settings)?, motion)
        }
    };
    match interpolation {
        Some("linear") => motion.interpolation = Interpolation::Linear,
        Some("smoothstep") => motion.interpolation = Interpolation::Smoothstep,
        _ => {}
    }
    let frames = motion.frame_count(fps, file)?;
    eprintln!(
        "playing {} ({} keyframes, {:.2} s, {:?}): {frames} frames at {fps} fps on {} tets",
        file.display(),
        motion.keyframes().len(),
        motion.end(),
        motion.interpolation,
        runtime.body_state().problem.mesh.n_tets()
    );
    // the recorder starts once the runtime is built (a scene's runtime
    // records only the organs the scene keeps)
    // Ctrl-C / SIGTERM from here on: stop after the frame, finish the files
    let interrupt = handsim::record::Interrupt::install()?;
    let mut recorder = handsim::record::Recorder::files_and(runtime.scene(), &files, live)?;
    runtime.play(motion);
    let bar = indicatif::ProgressBar::new(frames as u64);
    bar.set_style(indicatif::ProgressStyle::with_template(
        "{bar:40} {pos}/{len} frames, {elapsed} elapsed, ETA {eta} {msg}",
    )?);
    let mut stats = Vec::with_capacity(frames);
    // after a signal, the frame being solved is the last
    while stats.len() < frames && interrupt.requested().is_none() {
        let frame = match runtime.step() {
            Ok(frame) => frame,
            Err(e) => return Err(abandon(recorder, e.into())),
        };
        if let Some(recorder) = recorder.as_mut() {
            recorder.record(frame)?;
        }
        let s = frame.stats;
        bar.set_message(format!(
            "{} iterations, {:.0} ms",
            s.newton_iterations,
            s.seconds.total * 1e3
        ));
        bar.inc(1);
        stats.push(s);
    }
    bar.finish_and_clear();
    let stopped = interrupt.requested();
    if let Some(signal) = stopped {
        eprintln!("{}", signal.stopped_after(stats.len(), frames));
    }
    let summary = StatsSummary::new(&stats);
    println!("{summary}");
    if let Some(recorder) = recorder {
        let summary = recorder.finish()?;
        for (s, file) in summary
            .sinks
            .iter()
            .zip(summary.files.iter().map(Some).chain(std::iter::repeat(None)))
        {
            println!(
                "recorded {} frames with {}: {}",
                summary.frames,
                s.name,
                match (s.bytes, file) {
                    (Some(b), Some(f)) => format!("{} ({b} bytes)", f.display()),
                    (Some(b), None) => format!("{b} bytes"),
                    (None, _) => "streamed live".into(),
                }
            );
        }
    }
    Ok(match stopped {
        Some(signal) => Played::Stopped(signal),
        None => Played::Done {
            failed: summary.not_converged,
        },
    })
}

/// A run that failed with `error`: the recorder's files are left as partial
/// files (the files in place untouched), which the error names.
fn abandon(
    recorder: Option<handsim::record::Recorder>,
    error: Box<dyn std::error::Error>,
) -> Box<dyn std::error::Error> {
    let Some(recorder) = recorder else {
        return error;
    };
    let kept = recorder.abandon();
    if kept.is_empty() {
        return error;
    }
    let kept: Vec<String> = kept.iter().map(|p| p.display().to_string()).collect();
    format!(
        "{error}\n  the recordings were not finished; the frames recorded before the error are in {} (see `handsim recover`)",
        kept.join(", ")
    )
    .into()
}
