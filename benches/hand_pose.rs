//! Posing the shipped (level-0) neutral-strain hand from rest to a full fist
//! in a 30-frame sequence, warm-started frame to frame: seconds and Newton
//! iterations per frame (median and max) at several Newton tolerances, and how
//! far each tolerance's final shape is from the tightest one's (the accuracy
//! a looser tolerance costs).
//!
//! Run: `cargo bench --bench hand_pose [-- FRAMES [TOLERANCES...] [--runtime [--no-extrapolate]] [--sequential-factorization]]`,
//! e.g. `cargo bench --bench hand_pose -- 30 1e-8 1e-6 1e-4 1e-3`. By
//! default the solver's and the body's own defaults (no factor reuse, two
//! contact rounds, the exact Hessian below a residual of 1e-2); with
//! `--runtime` the runtime's ([`RuntimeSettings::default`]: no factor
//! reuse, no contact rounds, the exact Hessian from the second step, the
//! extrapolated warm start; `--no-extrapolate` leaves that out) at each
//! tolerance. `--sequential-factorization` factors with faer on one thread
//! instead of the tree-parallel default (`solver::tree_cholesky`).

use std::time::Instant;

use handsim::body::extrapolate::Extrapolation;
use handsim::body::{BodySettings, HandBody};
use handsim::model::HandModel;
use handsim::runtime::RuntimeSettings;
use handsim::skeleton::{Pose, Skeleton};
use handsim::solver::{NewtonSettings, NewtonSolver};
use nalgebra::Vector3;

struct Run {
    tolerance: f64,
    seconds: Vec<f64>,
    iterations: Vec<usize>,
    not_converged: usize,
    inverted: usize,
    x: Vec<Vector3<f64>>,
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[s.len() / 2]
}

fn run(model: &HandModel, frames: usize, tolerance: f64, runtime: bool) -> Run {
    let extrapolate =
        runtime && RuntimeSettings::default().extrapolate && !std::env::args().any(|a| a == "--no-extrapolate");
    let (body_settings, settings) = if runtime {
        let r = RuntimeSettings::default();
        (r.body, NewtonSettings { tolerance, ..r.newton })
    } else {
        let s = NewtonSettings {
            tolerance,
            max_iterations: 100,
            ..Default::default()
        };
        (BodySettings::default(), s)
    };
    // faer's sequential factorization instead of the tree-parallel default, for comparison
    let settings = if std::env::args().any(|a| a == "--sequential-factorization") {
        NewtonSettings {
            factorization_threads: 1,
            ..settings
        }
    } else {
        settings
    };
    let (body, mut state) = HandBody::new(model, &body_settings).expect("body");
    let mut skeleton = Skeleton::new(model.skeleton.clone());
    let mut solver = NewtonSolver::new(&state.problem, settings).expect("solver");
    let mut x = state.problem.mesh.vertices.clone();
    let mut warm = Extrapolation::default();
    let mut out = Run {
        tolerance,
        seconds: Vec::new(),
        iterations: Vec::new(),
        not_converged: 0,
        inverted: 0,
        x: Vec::new(),
    };
    for f in 1..=frames {
        let t = Instant::now();
        skeleton.set_pose(&Pose::lerp(&Pose::default(), &Pose::fist(), f as f64 / frames as f64));
        if extrapolate {
            warm.start(&body, &mut state, skeleton.transforms(), &mut x);
        } else {
            body.move_bones(&mut state, skeleton.transforms(), &mut x);
        }
        let report = body.solve(&mut state, &mut solver, &mut x).expect("solve");
        warm.finish(&x);
        out.seconds.push(t.elapsed().as_secs_f64());
        out.iterations.push(report.iterations);
        out.not_converged += usize::from(!report.converged);
        out.inverted = out.inverted.max(report.inverted_tets);
        eprintln!("  tolerance {tolerance:.0e} frame {f:2}: {report}");
    }
    out.x = x;
    out
}

fn main() {
    let runtime = std::env::args().any(|a| a == "--runtime");
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let frames: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(30);
    let mut tolerances: Vec<f64> = args.iter().skip(1).filter_map(|s| s.parse().ok()).collect();
    if tolerances.is_empty() {
        tolerances = vec![1e-8, 1e-6, 1e-4, 1e-3];
    }
    let model = handsim::procedural::generate_hand(0).expect("level 0");
    println!(
        "level-0 hand, {} tets, rest -> fist in {frames} frames, {} threads, {} settings",
        model.n_tets(),
        rayon::current_num_threads(),
        if runtime {
            "the runtime's"
        } else {
            "the solver's and the body's default"
        }
    );
    let runs: Vec<Run> = tolerances.iter().map(|&t| run(&model, frames, t, runtime)).collect();
    let reference = runs
        .iter()
        .min_by(|a, b| a.tolerance.total_cmp(&b.tolerance))
        .expect("a run");
    println!();
    println!(
        "| tolerance | median ms/frame | max ms/frame | median its | max its | not converged | max inverted | final shape vs tolerance {:.0e}: mean / max mm |",
        reference.tolerance
    );
    println!("|---|---|---|---|---|---|---|---|");
    let (body, state) = HandBody::new(&model, &BodySettings::default()).expect("body");
    let mut farthest = Vec::new();
    for r in &runs {
        let d: Vec<f64> = r.x.iter().zip(&reference.x).map(|(a, b)| (a - b).norm()).collect();
        if let Some((v, &dv)) = d.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1))
            && dv > 0.0
        {
            let organ = body
                .organs
                .iter()
                .find(|o| o.vertices.contains(&v))
                .map_or("?", |o| o.name.as_str());
            let p = state.problem.mesh.vertices[v] * 1e3;
            farthest.push(format!(
                "tolerance {:.0e}: farthest at vertex {v} ({organ}, at rest ({:.1}, {:.1}, {:.1}) mm), {:.3} mm",
                r.tolerance,
                p.x,
                p.y,
                p.z,
                1e3 * dv
            ));
        }
        let mean = d.iter().sum::<f64>() / d.len() as f64;
        let max = d.iter().copied().fold(0.0, f64::max);
        let its: Vec<f64> = r.iterations.iter().map(|&i| i as f64).collect();
        println!(
            "| {:.0e} | {:.0} | {:.0} | {:.0} | {} | {} | {} | {:.4} / {:.4} |",
            r.tolerance,
            1e3 * median(&r.seconds),
            1e3 * r.seconds.iter().copied().fold(0.0, f64::max),
            median(&its),
            r.iterations.iter().max().unwrap_or(&0),
            r.not_converged,
            r.inverted,
            1e3 * mean,
            1e3 * max
        );
    }
    for line in farthest {
        println!("{line}");
    }
}
