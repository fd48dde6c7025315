//! Poses the level-0 hand from open toward a fist over a few frames, solving
//! all organs together each frame (as `examples/pose_hand.rs` does), and
//! records every frame, the neutral one included, to
//! `recordings/hand_pose.rrd` and `recordings/hand_pose.mcap`.
//!
//! Run: `cargo run --release --example record_hand [-- FRAMES [FRACTION]] [--no-record] [--spawn]`:
//! FRAMES solved frames (default 6) reaching FRACTION of the fist pose
//! (default 0.5). `--no-record` or `HANDSIM_RECORD=0` solves the same frames
//! without recording (to measure the overhead); `--spawn` streams to a newly
//! spawned rerun viewer instead of the `.rrd` file (the `rerun` command on
//! PATH). Open the file with
//! `rerun recordings/hand_pose.rrd`.

use std::path::Path;
use std::time::Instant;

use handsim::body::{BodySettings, BodyState, HandBody};
use handsim::record::{Recorder, RecorderSettings, file_sinks};
use handsim::runtime::output::HandFrameBuilder;
use handsim::runtime::{Frame, StepStats};
use handsim::skeleton::{Pose, Skeleton};
use handsim::solver::{NewtonReport, NewtonSettings, NewtonSolver};
use nalgebra::Vector3;

/// Simulated time per frame, s (a 30 fps pose sequence).
const FRAME_SECONDS: f64 = 1.0 / 30.0;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let record = !std::env::args().any(|a| a == "--no-record")
        && !std::env::var("HANDSIM_RECORD").is_ok_and(|v| matches!(v.as_str(), "0" | "off" | "false" | "no"));
    let frames: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(6);
    let fraction: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(0.5);
    let model = handsim::procedural::generate_hand(0)?;
    let (body, mut state) = HandBody::new(&model, &BodySettings::default())?;
    println!(
        "hand at level of detail 0: {} organs, {} tets, {} vertices; {frames} frames to {:.0} % of the fist, recording {}",
        body.organs.len(),
        state.problem.mesh.n_tets(),
        state.problem.mesh.n_vertices(),
        fraction * 100.0,
        if record { "on" } else { "off" }
    );
    let mut skeleton = Skeleton::new(model.skeleton.clone());
    let settings = NewtonSettings {
        max_iterations: 100,
        ..Default::default()
    };
    let mut solver = NewtonSolver::new(&state.problem, settings)?;
    let mut x = state.problem.mesh.vertices.clone();
    let target = Pose::lerp(&Pose::default(), &Pose::fist(), fraction);

    let t = Instant::now();
    let builder = HandFrameBuilder::new(&model, &body, &state.problem);
    let setup_seconds = t.elapsed().as_secs_f64();
    let mut recorder = if record {
        let dir = Path::new("recordings");
        std::fs::create_dir_all(dir)?;
        let spawn = std::env::args().any(|a| a == "--spawn");
        #[cfg_attr(not(feature = "rerun"), allow(unused_mut))]
        let mut sinks = file_sinks(
            (cfg!(feature = "rerun") && !spawn)
                .then(|| dir.join("hand_pose.rrd"))
                .as_deref(),
            cfg!(feature = "mcap").then(|| dir.join("hand_pose.mcap")).as_deref(),
        )?;
        #[cfg(feature = "rerun")]
        if spawn {
            use handsim::record::rerun_sink::{RerunSink, RerunTarget};
            sinks.push(Box::new(RerunSink::new(RerunTarget::Spawn)));
        }
        #[cfg(not(feature = "rerun"))]
        if spawn {
            return Err("--spawn needs the cargo feature 'rerun'".into());
        }
        Some(Recorder::new(
            builder.scene().clone(),
            sinks,
            RecorderSettings::default(),
        ))
    } else {
        None
    };
    let (mut build_seconds, mut solve_seconds) = (0.0, 0.0);
    let mut record_frame =
        |f: usize, skeleton: &Skeleton, state: &BodyState, x: &[Vector3<f64>], report: &NewtonReport| {
            if let Some(rec) = recorder.as_mut() {
                let t = Instant::now();
                let time = f as f64 * FRAME_SECONDS;
                let frame = Frame {
                    index: f as u64,
                    time,
                    sim_time: time,
                    pose: *skeleton.pose(),
                    stats: StepStats::from_report(f as u64, time, report),
                    report: report.clone(),
                    ..builder.frame(skeleton.transforms(), &state.problem, x)
                };
                build_seconds += t.elapsed().as_secs_f64();
                rec.record(&frame)
            } else {
                Ok(())
            }
        };
    record_frame(0, &skeleton, &state, &x, &NewtonReport::default())?;
    for f in 1..=frames {
        let t = Instant::now();
        let pose = Pose::lerp(&Pose::default(), &target, f as f64 / frames as f64);
        skeleton.set_pose(&pose);
        body.move_bones(&mut state, skeleton.transforms(), &mut x);
        let report = body.solve(&mut state, &mut solver, &mut x)?;
        solve_seconds += t.elapsed().as_secs_f64();
        println!("frame {f:2}: {report}");
        record_frame(f, &skeleton, &state, &x, &report)?;
    }
    println!(
        "posing and solving: {:.1} ms per frame (mean of {frames})",
        solve_seconds * 1e3 / frames as f64
    );
    if let Some(rec) = recorder {
        let summary = rec.finish()?;
        let n = summary.frames as f64;
        println!(
            "recorded {} frames; on the simulation thread: scene description {:.1} ms once, building a frame {:.1} ms, handing it over {:.3} ms (blocked {:.1} ms in all)",
            summary.frames,
            setup_seconds * 1e3,
            build_seconds * 1e3 / n,
            summary.record_seconds * 1e3 / n,
            summary.blocked_seconds * 1e3
        );
        for s in &summary.sinks {
            println!(
                "  {}: {:.1} ms per frame on the writer thread, {} bytes",
                s.name,
                s.seconds * 1e3 / n,
                s.bytes.map_or("?".into(), |b| b.to_string())
            );
        }
    }
    Ok(())
}
