//! The seed's straight-muscle experiment: a spindle-shaped muscle whose
//! insertions come 20 % closer buckles sideways without a contraction strain and
//! shortens straight with one.
//!
//! Both runs are stepped together and every load step is recorded to
//! `recordings/straight_muscle.rrd` and `recordings/straight_muscle.mcap`
//! (the two muscles side by side, 80 mm apart along x, with the step
//! statistics of the contracting one; open with
//! `rerun recordings/straight_muscle.rrd`). `--no-record` or
//! `HANDSIM_RECORD=0` switches recording off.
//!
//! Run: `cargo run --release -p handsim-lab --example straight_muscle [-- --no-record]`

use std::path::Path;
use std::time::Instant;

use glam::Vec3;
use handsim::fem::topology::boundary_faces;
use handsim::model::OrganKind;
use handsim::record::{Recorder, RecorderSettings, file_sinks};
use handsim::runtime::output::SurfaceMap;
use handsim::runtime::{Camera, Frame, SceneDescription, StepStats};
use handsim_lab::StraightMuscle;
use nalgebra::Vector3;

/// Simulated time per load step in the recording, s.
const STEP_SECONDS: f64 = 0.1;

fn recording_enabled() -> bool {
    let off_arg = std::env::args().any(|a| a == "--no-record");
    let off_env = std::env::var("HANDSIM_RECORD").is_ok_and(|v| matches!(v.as_str(), "0" | "off" | "false" | "no"));
    !(off_arg || off_env)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scene = StraightMuscle::default();
    println!(
        "straight muscle: length {:.0} mm, belly radius {:.0} mm, insertions {:.0} % closer in {} load steps",
        scene.length * 1e3,
        scene.r_max * 1e3,
        scene.shortening * 100.0,
        scene.steps
    );
    let mut runs = [scene.start(false)?, scene.start(true)?];
    let names = ["no_contraction", "contraction"];
    let offsets = [Vector3::new(-0.04, 0.0, 0.0), Vector3::new(0.04, 0.0, 0.0)];
    let surfaces: Vec<SurfaceMap> = runs
        .iter()
        .zip(names)
        .map(|(r, name)| {
            let p = r.problem();
            SurfaceMap::new(
                name,
                OrganKind::Muscle,
                p,
                0..p.mesh.n_tets(),
                boundary_faces(&p.mesh.tets),
            )
        })
        .collect();
    let mut recorder = if recording_enabled() {
        let mut desc = SceneDescription::new("handsim_straight_muscle");
        desc.root = "straight_muscle".into();
        desc.organs = surfaces.iter().map(SurfaceMap::description).collect();
        desc.strain_range = 0.2;
        desc.metadata
            .insert("scene".into(), "straight muscle (seed, supplementary §1)".into());
        desc.metadata
            .insert("tets".into(), runs[0].problem().mesh.n_tets().to_string());
        desc.metadata.insert(
            "layout".into(),
            "no_contraction at x = -40 mm, contraction at x = +40 mm; muscle axis z, buckling along x".into(),
        );
        // look along +y at both muscles, their axis (z) up
        let c = Vec3::new(0.0, 0.0, (scene.length / 2.0) as f32);
        desc.camera = Some(Camera {
            position: Vec3::new(0.0, -0.3, c.z),
            look_target: c,
            up: Vec3::Z,
        });
        let dir = Path::new("recordings");
        std::fs::create_dir_all(dir)?;
        let sinks = file_sinks(
            cfg!(feature = "rerun")
                .then(|| dir.join("straight_muscle.rrd"))
                .as_deref(),
            cfg!(feature = "mcap")
                .then(|| dir.join("straight_muscle.mcap"))
                .as_deref(),
        )?;
        Some(Recorder::new(desc, sinks, RecorderSettings::default()))
    } else {
        None
    };
    let start = Instant::now();
    let mut build_seconds = 0.0;
    // the recorded statistics are the contracting muscle's (the second run)
    let record_frame = |index: u64, runs: &[handsim_lab::StraightMuscleRun; 2], stats: StepStats| Frame {
        index,
        time: index as f64 * STEP_SECONDS,
        sim_time: index as f64 * STEP_SECONDS,
        organs: surfaces
            .iter()
            .zip(runs.iter())
            .zip(offsets)
            .map(|((s, r), o)| s.frame(r.problem(), r.positions(), &[], o))
            .collect(),
        stats,
        ..Frame::default()
    };
    if let Some(rec) = recorder.as_mut() {
        let t = Instant::now();
        let frame = record_frame(0, &runs, StepStats::default());
        build_seconds += t.elapsed().as_secs_f64();
        rec.record(&frame)?;
    }
    for step in 1..=scene.steps {
        let time = step as f64 * STEP_SECONDS;
        let mut stats = StepStats::default();
        for run in &mut runs {
            if let Some(report) = run.step()? {
                stats = StepStats::from_report(step as u64, time, report);
            }
        }
        if let Some(rec) = recorder.as_mut() {
            let t = Instant::now();
            let frame = record_frame(step as u64, &runs, stats);
            build_seconds += t.elapsed().as_secs_f64();
            rec.record(&frame)?;
        }
    }
    let solve_seconds = start.elapsed().as_secs_f64();
    let mut deflections = Vec::new();
    for run in &runs {
        let out = run.outcome();
        println!(
            "\n{} contraction strain ({} tets):",
            if out.contraction { "with" } else { "without" },
            out.n_tets
        );
        for (i, r) in out.reports.iter().enumerate() {
            println!("  step {:2}: {r}", i + 1);
        }
        println!(
            "  max lateral deflection {:.3e} m, end-to-end length {:.2} mm",
            out.max_lateral_deflection,
            out.final_length * 1e3
        );
        deflections.push(out.max_lateral_deflection);
    }
    println!(
        "\ndeflection ratio without/with contraction: {:.1}",
        deflections[0] / deflections[1].max(f64::MIN_POSITIVE)
    );
    if let Some(rec) = recorder {
        let summary = rec.finish()?;
        println!(
            "\nrecorded {} frames in {:.2} s of stepping: building frames {:.1} ms, handing them over {:.2} ms (blocked {:.2} ms) on the simulation thread",
            summary.frames,
            solve_seconds,
            build_seconds * 1e3,
            (summary.record_seconds) * 1e3,
            summary.blocked_seconds * 1e3
        );
        for s in &summary.sinks {
            println!(
                "  {}: {:.1} ms on the writer thread, {} bytes",
                s.name,
                s.seconds * 1e3,
                s.bytes.map_or("?".into(), |b| b.to_string())
            );
        }
    } else {
        println!(
            "\n(recording off) {} load steps x 2 in {:.2} s",
            scene.steps, solve_seconds
        );
    }
    Ok(())
}
