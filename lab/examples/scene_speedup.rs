//! The index-finger scene against the full hand: the same
//! motion (`assets/scenes/index_wave.csv`: the index MCP, PIP and DIP flex
//! to 60°, 70°, 40° and open again over 2 s) played once on the whole
//! level-0 hand and once per margin as the scene of
//! `assets/scenes/index_wave.toml` ([`handsim::runtime::scene`]: after the
//! first frame only the tissue within the margin of a moving bone, and the
//! index finger's tendons and muscles, are simulated).
//!
//! Prints per run: the median and max step time of the frames after the
//! first (the first solves the whole hand in both), Newton iterations, free
//! vertices and factor size, and the largest and mean distance of the skin
//! surface on the index finger (render-surface vertices nearest an index
//! phalanx at rest) and of the whole skin from the full-hand run, frame by
//! frame.
//!
//! Run: `cargo run --release -p handsim-lab --no-default-features --example scene_speedup [-- FRAMES [MARGIN_MM...]]`
//! (default: the whole motion, margins 10, 20 and 30 mm).

use std::path::Path;
use std::time::Instant;

use handsim::mesher::sdf::Sdf;
use handsim::model::HandModel;
use handsim::model::bone_shape::bone_sdf;
use handsim::runtime::{Motion, Runtime, RuntimeSettings, Scene};
use handsim::skeleton::Digit;

struct Run {
    label: String,
    step_ms: Vec<f64>,
    iterations: usize,
    free_vertices: usize,
    factor_nnz: usize,
    /// Per frame: the skin surface positions.
    skin: Vec<Vec<glam::Vec3>>,
}

fn play(label: String, mut runtime: Runtime, frames: usize) -> Result<Run, Box<dyn std::error::Error>> {
    let skin = runtime
        .scene()
        .organs
        .iter()
        .position(|o| o.name == "skin")
        .ok_or("no skin in the output")?;
    let mut run = Run {
        label,
        step_ms: Vec::new(),
        iterations: 0,
        free_vertices: 0,
        factor_nnz: 0,
        skin: Vec::new(),
    };
    for _ in 0..frames {
        let t = Instant::now();
        let frame = runtime.step()?;
        run.step_ms.push(t.elapsed().as_secs_f64() * 1e3);
        run.iterations += frame.stats.newton_iterations;
        run.skin.push(frame.organs[skin].positions.clone());
    }
    let problem = &runtime.body_state().problem;
    run.free_vertices = problem.mesh.n_vertices() - problem.frozen().map_or(0, |f| f.count());
    run.factor_nnz = runtime.factor_nnz();
    Ok(run)
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    if s.is_empty() { f64::NAN } else { s[s.len() / 2] }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let scene_path = Path::new("assets/scenes/index_wave.toml");
    let scene = Scene::load(scene_path)?;
    let motion: Motion = scene.load_motion(scene_path)?;
    let frames = args
        .first()
        .and_then(|a| a.parse().ok())
        .unwrap_or_else(|| motion.frames(30.0));
    let margins: Vec<f64> = match args.get(1..) {
        Some(m) if !m.is_empty() => m.iter().map(|s| s.parse()).collect::<Result<_, _>>()?,
        _ => vec![10.0, 20.0, 30.0],
    };
    let model_dir = Path::new("assets/hand");
    let model = HandModel::load(model_dir)?;
    eprintln!("level-0 hand, {frames} frames of {}", scene_path.display());

    // the skin surface vertices on the index finger: nearest bone an index phalanx at rest
    let rest = model.skeleton.rest_transforms();
    let sdfs: Vec<_> = model
        .skeleton
        .bones
        .iter()
        .map(|b| (b, bone_sdf(b, &rest[b.id.0 as usize])))
        .collect();

    let mut full = Runtime::new(model.clone(), RuntimeSettings::default())?;
    full.retain_organs(|n| scene.organs.as_ref().is_none_or(|o| o.iter().any(|w| w == n)));
    full.play(motion.clone());
    let full = play("full hand".into(), full, frames)?;
    let on_index: Vec<bool> = full.skin[0]
        .iter()
        .map(|p| {
            let p = nalgebra::Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            let (bone, _) = sdfs
                .iter()
                .map(|(b, s)| (*b, s.distance(&p)))
                .fold((sdfs[0].0, f64::INFINITY), |a, c| if c.1 < a.1 { c } else { a });
            bone.digit == Some(Digit::Index) && !bone.name.ends_with("metacarpal")
        })
        .collect();
    let n_index = on_index.iter().filter(|&&b| b).count();

    let mut runs = Vec::new();
    for &m in &margins {
        let scene = Scene {
            margin_mm: m,
            ..scene.clone()
        };
        let (runtime, plan) = Runtime::from_scene(
            &scene,
            scene_path,
            HandModel::load(scene.model_folder(model_dir))?,
            RuntimeSettings::default(),
        )?;
        eprintln!(
            "margin {m} mm: moving {:?}; whole: {}; {} of {} vertices frozen",
            plan.moving.iter().map(|d| d.name()).collect::<Vec<_>>(),
            plan.whole.join(", "),
            plan.n_frozen(),
            plan.frozen.len()
        );
        runs.push(play(format!("scene, margin {m} mm"), runtime, frames)?);
    }

    println!(
        "{frames} frames, {n_index} skin surface vertices on the index finger; times are of frames 1.. (frame 0 solves the whole hand in every run)"
    );
    println!(
        "| run | free vertices | factor nonzeros | median ms | max ms | speed-up (median) | Newton its | index finger skin: max / mean mm from full | whole skin: max mm from full |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let full_median = median(&full.step_ms[1..]);
    for r in std::iter::once(&full).chain(&runs) {
        let (mut max_index, mut sum_index, mut count, mut max_all) = (0f64, 0f64, 0usize, 0f64);
        for (a, b) in r.skin.iter().zip(&full.skin) {
            for (i, (p, q)) in a.iter().zip(b).enumerate() {
                let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt() as f64 * 1e3;
                max_all = max_all.max(d);
                if on_index[i] {
                    max_index = max_index.max(d);
                    sum_index += d;
                    count += 1;
                }
            }
        }
        let med = median(&r.step_ms[1..]);
        println!(
            "| {} | {} | {} | {:.1} | {:.1} | {:.2}× | {} | {:.4} / {:.4} | {:.3} |",
            r.label,
            r.free_vertices,
            r.factor_nnz,
            med,
            r.step_ms[1..].iter().copied().fold(0.0, f64::max),
            full_median / med,
            r.iterations,
            max_index,
            sum_index / count.max(1) as f64,
            max_all
        );
    }
    Ok(())
}
