//! How the runtime's Newton tolerance trades accuracy for time: plays the
//! first frames of the built-in motion ([`Motion::demo`]) once per tolerance
//! and compares every frame's positions with those of the tightest tolerance
//! (the first given; default 1e-6, the solver's default).
//!
//! Run: `cargo run --release -p handsim-lab --example runtime_tolerance [-- FRAMES [TOL...]]`
//! (default 40 frames: open → fist → open; tolerances 1e-6 1e-5 1e-4 1e-3).
//! Prints, per tolerance, the median and max step time, the Newton
//! iterations, and distances to the reference over all frames, in µm: the
//! largest vertex distance (and the organ it is in), the largest per-frame
//! 99th percentile and the largest per-frame median over the vertices.

use handsim::runtime::{Motion, Runtime, RuntimeSettings, StatsSummary};
use nalgebra::Vector3;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let frames: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(40);
    let mut tolerances: Vec<f64> = args.iter().skip(1).filter_map(|s| s.parse().ok()).collect();
    if tolerances.is_empty() {
        tolerances = vec![1e-6, 1e-5, 1e-4, 1e-3];
    }
    let model = handsim::procedural::generate_hand(0)?;
    let mut reference: Vec<Vec<Vector3<f64>>> = Vec::new();
    println!("level 0, {frames} frames of the demo motion at 30 fps");
    println!(
        "| tolerance | median step ms | max step ms | median iterations | max iterations | total iterations | not converged | max distance µm (organ) | p99 µm | median µm |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (i, &tol) in tolerances.iter().enumerate() {
        let mut settings = RuntimeSettings::default();
        settings.newton.tolerance = tol;
        let mut runtime = Runtime::new(model.clone(), settings)?;
        runtime.play(Motion::demo());
        let mut stats = Vec::new();
        // (max, organ of the max, p99, median) per frame
        let mut distances: Vec<(f64, String, f64, f64)> = Vec::new();
        for f in 0..frames {
            stats.push(runtime.step()?.stats);
            let x = runtime.positions();
            if i == 0 {
                reference.push(x.to_vec());
            } else {
                let d: Vec<f64> = x.iter().zip(&reference[f]).map(|(a, b)| (a - b).norm()).collect();
                let (arg, max) = d
                    .iter()
                    .enumerate()
                    .fold((0, 0.0), |acc, (i, &v)| if v > acc.1 { (i, v) } else { acc });
                let organ = runtime
                    .body()
                    .organs
                    .iter()
                    .find(|o| o.vertices.contains(&arg))
                    .map_or(String::new(), |o| o.name.clone());
                let mut sorted = d.clone();
                sorted.sort_by(f64::total_cmp);
                let q = |p: f64| sorted[((sorted.len() - 1) as f64 * p) as usize];
                distances.push((max, organ, q(0.99), q(0.5)));
            }
        }
        let s = StatsSummary::new(&stats);
        let worst = distances.iter().fold(
            (0.0, String::new()),
            |acc, d| if d.0 > acc.0 { (d.0, d.1.clone()) } else { acc },
        );
        let p99 = distances.iter().map(|d| d.2).fold(0.0, f64::max);
        let median = distances.iter().map(|d| d.3).fold(0.0, f64::max);
        println!(
            "| {tol:.0e} | {:.1} | {:.1} | {} | {} | {} | {} | {:.1} ({}) | {:.1} | {:.2} |",
            s.step_seconds.0 * 1e3,
            s.step_seconds.1 * 1e3,
            s.iterations.0,
            s.iterations.1,
            s.total_iterations,
            s.not_converged,
            worst.0 * 1e6,
            worst.1,
            p99 * 1e6,
            median * 1e6
        );
    }
    Ok(())
}
