//! The hand animation: plays the built-in motion ([`Motion::demo`]: open →
//! fist → open → pinch → open → spread → thumb opposition → open, 4.9 s at
//! 30 fps) on the shipped hand model, records every frame to
//! `recordings/hand_animation.rrd` and `recordings/hand_animation.mcap`, and
//! prints a statistics summary.
//!
//! Run: `cargo run --release --example hand_animation [-- OPTIONS]`
//! - `--frames N` or `--seconds S`: how much of the motion to play (default all of it);
//! - `--fps F`: frames per second (default 30);
//! - `--no-record`: solve without recording; `--out DIR` (default `recordings`);
//! - `--spawn` or `--connect [URL]` (cargo feature `rerun`; without it they
//!   are refused with an error): also stream the run live to a new rerun
//!   viewer (the `rerun` executable on PATH, `pip install rerun-sdk==0.36.3`)
//!   or to a running one (default `rerun+http://127.0.0.1:9876/proxy`); the
//!   files are still written (not with `--no-record`);
//! - `--model DIR` (default `assets/hand`; if it is missing, the level-0
//!   model is generated) or `--lod L` (generate level L);
//! - `--tolerance T`: Newton tolerance (default [`RuntimeSettings::TOLERANCE`]);
//! - `--contact-rounds N`: contact re-placements after each converged solve
//!   (default the runtime's: 0);
//! - `--reuse on|off`: keep the Cholesky factor across Newton steps and
//!   frames and solve by PCG with it (`NewtonSettings::reuse`; default: the
//!   runtime's, off); `--reuse-tolerance ETA`, `--reuse-exact-tolerance ETA`,
//!   `--reuse-cg N`: the PCG tolerances (projected; exact and damped steps)
//!   and iteration cap;
//! - `--factorization-threads N`: threads of the numeric Cholesky (default 2:
//!   the tree-parallel factorization; 1: faer's sequential one);
//! - `--refresh-steps N`: Newton steps after which the sheaths are re-seated
//!   and the contact planes re-placed (`BodySettings::refresh_steps`; default 1);
//! - `--exact-first on|off`: try the exact Hessian at a solve's first step
//!   after a solve that ended on exact steps (`NewtonSettings::exact_first`;
//!   default: the runtime's, off);
//! - `--pieces C`: tie the organs' loose pieces (joined to the rest only at
//!   an edge or a vertex) to the rest with $C \mu \bar h$
//!   (`BodySettings::pieces`; default 5; 0: not tied);
//! - `--extrapolate on|off`: add the last frame's correction to the warm
//!   start (`RuntimeSettings::extrapolate`; default on);
//! - `--per-frame`: print every frame's statistics (with `HANDSIM_HISTORY=1`,
//!   every Newton residual).
//!
//! Ctrl-C (or SIGTERM) stops it after the current frame with both files
//! finished (exit status 130, or 143); the files are written under temporary
//! names and replace earlier recordings only when finished (`handsim::record::files`).
//!
//! Open the recording with `rerun recordings/hand_animation.rrd`.

use std::path::PathBuf;
use std::time::Instant;

use clap::Parser;
use handsim::model::HandModel;
use handsim::record::{Interrupt, LiveViewer, Recorder, RecordingSettings};
use handsim::runtime::{Motion, Runtime, RuntimeSettings, StatsSummary};
use handsim::solver::FactorPrecision;
use indicatif::{ProgressBar, ProgressStyle};

#[derive(Parser)]
#[command(about = "Plays the built-in hand motion and records it")]
struct Args {
    /// Frames to play (default: the whole motion).
    #[arg(long, conflicts_with = "seconds")]
    frames: Option<usize>,
    /// Seconds of the motion to play (default: all of it).
    #[arg(long)]
    seconds: Option<f64>,
    /// Frames per second.
    #[arg(long, default_value_t = 30.0)]
    fps: f64,
    /// Do not record.
    #[arg(long)]
    no_record: bool,
    /// Folder for the recordings.
    #[arg(long, default_value = "recordings")]
    out: PathBuf,
    /// Also stream the run live to a new rerun viewer (`rerun` on PATH:
    /// `pip install rerun-sdk==0.36.3`; a viewer already listening on port
    /// 9876 is used instead). The files are still written.
    #[arg(long, conflicts_with = "connect")]
    spawn: bool,
    /// Also stream the run live to a running rerun viewer at URL (default
    /// rerun+http://127.0.0.1:9876/proxy). The files are still written.
    #[arg(long, value_name = "URL")]
    connect: Option<Option<String>>,
    /// Hand asset folder.
    #[arg(long, conflicts_with = "lod")]
    model: Option<PathBuf>,
    /// Generate the model at this level of detail instead of loading it.
    #[arg(long)]
    lod: Option<u8>,
    /// Newton tolerance (relative residual).
    #[arg(long, default_value_t = RuntimeSettings::TOLERANCE)]
    tolerance: f64,
    /// Contact rounds after each converged solve (default: the runtime's, 0).
    #[arg(long)]
    contact_rounds: Option<usize>,
    /// Skin self-contact stiffness, a multiple of the envelope's μ h̄ (default: the body's, 50; 0: off).
    #[arg(long)]
    self_contact: Option<f64>,
    /// Skin–tendon contact stiffness, a multiple of the envelope's μ h̄
    /// (`BodySettings::under_skin`; 0: off; default: the body's).
    #[arg(long)]
    under_skin: Option<f64>,
    /// Reuse the Cholesky factor (default: the solver's default).
    #[arg(long)]
    reuse: Option<Toggle>,
    /// PCG relative tolerance of factor reuse (default: the solver's).
    #[arg(long)]
    reuse_tolerance: Option<f64>,
    /// PCG relative tolerance of exact and damped steps (default: the solver's).
    #[arg(long)]
    reuse_exact_tolerance: Option<f64>,
    /// PCG iterations before refactorizing (default: the solver's).
    #[arg(long)]
    reuse_cg: Option<usize>,
    /// Threads of the numeric Cholesky factorization (default: the solver's, 2: tree-parallel; 1: faer's sequential).
    #[arg(long)]
    factorization_threads: Option<usize>,
    /// Scalar of the Cholesky factor (default: the runtime's, single).
    #[arg(long)]
    factor_precision: Option<Precision>,
    /// Extrapolate the warm start from the last frame's correction (default: the runtime's, on).
    #[arg(long)]
    extrapolate: Option<Toggle>,
    /// Newton steps after which the sheaths are re-seated (default: the body's, 1).
    #[arg(long)]
    refresh_steps: Option<usize>,
    /// Chord steps while the residual is at most this many times the
    /// tolerance (default: the runtime's, 0: none).
    #[arg(long)]
    chord_window: Option<f64>,
    /// Try the exact Hessian below this relative residual (default: the
    /// runtime's, from the second step of every solve).
    #[arg(long)]
    exact_below: Option<f64>,
    /// Try the exact Hessian at a solve's first step when the last solve
    /// ended on exact steps (default: the runtime's, off).
    #[arg(long)]
    exact_first: Option<Toggle>,
    /// Ties of the organs' loose pieces, as a multiple of their μ h̄ (default: the body's, 5; 0: none).
    #[arg(long)]
    pieces: Option<f64>,
    /// Print every frame's statistics.
    #[arg(long)]
    per_frame: bool,
}

#[derive(Clone, Copy, PartialEq, clap::ValueEnum)]
enum Precision {
    Single,
    Double,
}

#[derive(Clone, Copy, PartialEq, clap::ValueEnum)]
enum Toggle {
    On,
    Off,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    // the live viewer first, so that one that cannot be had is reported before the model loads
    let viewer = LiveViewer {
        spawn: args.spawn,
        connect: args.connect.clone(),
    };
    if let Some(flag) = viewer.flag() {
        eprintln!("{flag}: {}", viewer.describe());
    }
    let live = viewer.sink().unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(1)
    });
    let t = Instant::now();
    let default_dir = PathBuf::from("assets/hand");
    let model = match (&args.model, args.lod) {
        (Some(dir), _) => HandModel::load(dir)?,
        (None, Some(lod)) => handsim::procedural::generate_hand(lod)?,
        (None, None) if default_dir.join("manifest.json").exists() => HandModel::load(&default_dir)?,
        (None, None) => {
            println!(
                "{} has no model (no manifest.json): generating the level-0 hand instead",
                default_dir.display()
            );
            handsim::procedural::generate_hand(0)?
        }
    };
    let mut settings = RuntimeSettings {
        fps: args.fps,
        ..Default::default()
    };
    settings.newton.tolerance = args.tolerance;
    if let Some(n) = args.refresh_steps {
        settings.body.refresh_steps = n;
    }
    if let Some(e) = args.extrapolate {
        settings.extrapolate = e == Toggle::On;
    }
    if let Some(r) = args.reuse {
        settings.newton.reuse.enabled = r == Toggle::On;
    }
    if let Some(t) = args.reuse_tolerance {
        settings.newton.reuse.tolerance = t;
    }
    if let Some(t) = args.reuse_exact_tolerance {
        settings.newton.reuse.exact_tolerance = t;
    }
    if let Some(n) = args.reuse_cg {
        settings.newton.reuse.max_iterations = n;
    }
    if let Some(n) = args.factorization_threads {
        settings.newton.factorization_threads = n;
    }
    if let Some(p) = args.factor_precision {
        settings.newton.factor_precision = match p {
            Precision::Single => FactorPrecision::Single,
            Precision::Double => FactorPrecision::Double,
        };
    }
    if let Some(r) = args.exact_below {
        settings.newton.exact_hessian_below = r;
    }
    if let Some(e) = args.exact_first {
        settings.newton.exact_first = e == Toggle::On;
    }
    if let Some(w) = args.chord_window {
        settings.newton.chord_window = w;
    }
    if let Some(c) = args.pieces {
        settings.body.pieces = c;
    }
    if let Some(r) = args.contact_rounds {
        settings.body.contact_rounds = r;
    }
    if let Some(c) = args.under_skin {
        settings.body.under_skin = c;
    }
    if let Some(c) = args.self_contact {
        settings.body.self_contact = c;
    }
    // the files (none with --no-record) and, with --spawn or --connect, a live viewer
    let files = if args.no_record {
        RecordingSettings {
            name: "handsim_hand_animation".into(),
            ..RecordingSettings::default()
        }
    } else {
        std::fs::create_dir_all(&args.out)?;
        RecordingSettings::files(&args.out, "hand_animation")
    };
    let mut recording: Vec<String> = [&files.rrd, &files.mcap]
        .into_iter()
        .flatten()
        .map(|p| p.display().to_string())
        .collect();
    if let Some(url) = viewer.url() {
        recording.push(format!("the rerun viewer at {url}"));
    }
    let mut runtime = Runtime::new(model, settings)?;
    let motion = Motion::demo();
    let code = std::path::Path::new("the demo motion");
    let frames = match (args.frames, args.seconds) {
        (Some(n), _) => n,
        (None, Some(s)) if s.is_finite() && s >= 0.0 => {
            // the frame rate is checked with the motion's frame count
            motion.frame_count(args.fps, code)?;
            (s * args.fps).round().min(usize::MAX as f64) as usize
        }
        (None, Some(s)) => return Err(format!("--seconds {s}: not a finite, non-negative duration").into()),
        (None, None) => motion.frame_count(args.fps, code)?,
    };
    if frames > Motion::MAX_FRAMES {
        return Err(format!("--frames {frames}: more than the limit of {}", Motion::MAX_FRAMES).into());
    }
    // Ctrl-C / SIGTERM from here on: stop after the frame and finish the recordings
    let interrupt = Interrupt::install()?;
    let mut recorder = Recorder::files_and(runtime.scene(), &files, live)?;
    println!(
        "hand at level of detail {}: {} organs, {} tets, {} vertices (set up in {:.1} s); {frames} frames at {} fps, Newton tolerance {:.0e}, factor reuse {}, extrapolation {}, recording {}",
        runtime.model().level_of_detail,
        runtime.body().organs.len(),
        runtime.body_state().problem.mesh.n_tets(),
        runtime.body_state().problem.mesh.n_vertices(),
        t.elapsed().as_secs_f64(),
        args.fps,
        args.tolerance,
        match runtime.settings().newton.reuse {
            r if r.enabled => format!(
                "on (PCG to {:.0e}, exact steps {:.0e}, at most {} iterations)",
                r.tolerance, r.exact_tolerance, r.max_iterations
            ),
            _ => "off".into(),
        },
        if runtime.settings().extrapolate { "on" } else { "off" },
        match recording.split_last() {
            None => "off".into(),
            Some((last, [])) => last.clone(),
            Some((last, rest)) => format!("{} and {last}", rest.join(", ")),
        }
    );
    runtime.play(motion);

    let bar = ProgressBar::new(frames as u64);
    bar.set_style(ProgressStyle::with_template(
        "{bar:40} {pos}/{len} frames, {elapsed} elapsed, ETA {eta} {msg}",
    )?);
    let mut stats = Vec::with_capacity(frames);
    // a frame as the user pays for it: the step and handing it to the recorder
    let mut frame_seconds = Vec::with_capacity(frames);
    for _ in 0..frames {
        let start = Instant::now();
        let frame = runtime.step()?;
        if let Some(recorder) = recorder.as_mut() {
            recorder.record(frame)?;
        }
        frame_seconds.push(start.elapsed().as_secs_f64());
        let s = frame.stats;
        bar.set_message(format!(
            "t {:.2} s: {} iterations, {:.0} ms",
            s.time,
            s.newton_iterations,
            s.seconds.total * 1e3
        ));
        if args.per_frame {
            let line = format!(
                "frame {:3} t {:.3} s: {}; clamped joints {}, strains {}; extrapolation {}",
                s.frame, s.time, frame.report, s.clamped_joints, s.clamped_strains, s.extrapolation
            );
            let line = if std::env::var("HANDSIM_HISTORY").is_ok_and(|v| v == "1") {
                let h: Vec<String> = frame
                    .report
                    .residual_history
                    .iter()
                    .map(|r| format!("{r:.1e}"))
                    .collect();
                format!(
                    "{line}\n    residuals {} (exact steps {}, rejected {})",
                    h.join(" "),
                    frame.report.exact_hessian_steps,
                    frame.report.exact_hessian_rejections
                )
            } else {
                line
            };
            // a hidden bar (not a terminal) drops its println
            if bar.is_hidden() {
                println!("{line}");
            } else {
                bar.println(line);
            }
        }
        bar.inc(1);
        stats.push(s);
        if interrupt.requested().is_some() {
            break;
        }
    }
    bar.finish_and_clear();
    let stopped = interrupt.requested();
    if let Some(signal) = stopped {
        eprintln!("{}", signal.stopped_after(stats.len(), frames));
    }
    let frames = stats.len();
    println!("{}", StatsSummary::new(&stats));
    frame_seconds.sort_by(f64::total_cmp);
    if let (Some(median), Some(max)) = (frame_seconds.get((frames.max(1) - 1) / 2), frame_seconds.last()) {
        println!(
            "  frame         median {:.1} ms, max {:.1} ms (the step and handing the frame to the recorder)",
            median * 1e3,
            max * 1e3
        );
    }
    if let Some(recorder) = recorder {
        let summary = recorder.finish()?;
        for s in &summary.sinks {
            println!(
                "recorded {} frames with {}: {}, {:.1} ms per frame on the writer thread",
                summary.frames,
                s.name,
                s.bytes.map_or("streamed live".into(), |b| format!("{b} bytes")),
                s.seconds * 1e3 / summary.frames.max(1) as f64
            );
        }
    }
    if let Some(signal) = stopped {
        std::process::exit(Interrupt::exit_code(signal).into());
    }
    Ok(())
}
