//! When the runtime tries the exact Hessian: the default (from the second
//! Newton step of every frame on, retried after every step that lowered the
//! residual) against the solver's own rule (below a relative residual of
//! 1e-2, retried only a decade below a rejection), on the first frames of the
//! built-in motion with the shipped hand and its pose-space strains.
//!
//! Run: `cargo run --release -p handsim-lab --example runtime_exact [-- FRAMES [REPEATS]]`
//! (default 40 frames, 3 repeats). The two settings alternate, REPEATS runs
//! each; prints per setting the median step time over all its runs, the
//! Newton iterations, factorizations, PCG steps, exact steps and rejections
//! per run (the same every run: the runtime is deterministic), frames not
//! converged, the most inverted tets in a frame, and the largest vertex distance between the two settings'
//! frames.

use handsim::model::HandModel;
use handsim::runtime::{Motion, Runtime, RuntimeSettings};
use handsim::solver::NewtonSettings;
use nalgebra::Vector3;

struct Run {
    seconds: Vec<f64>,
    positions: Vec<Vec<Vector3<f64>>>,
    counts: [usize; 6],
    max_inverted: usize,
}

fn play(model: &HandModel, settings: &RuntimeSettings, frames: usize) -> Result<Run, Box<dyn std::error::Error>> {
    let mut runtime = Runtime::new(model.clone(), settings.clone())?;
    runtime.play(Motion::demo());
    let mut run = Run {
        seconds: Vec::new(),
        positions: Vec::new(),
        counts: [0; 6],
        max_inverted: 0,
    };
    for _ in 0..frames {
        let frame = runtime.step()?;
        let r = &frame.report;
        run.seconds.push(frame.stats.seconds.total);
        for (c, v) in run.counts.iter_mut().zip([
            r.iterations,
            r.factorizations,
            r.pcg_steps,
            r.exact_hessian_steps,
            r.exact_hessian_rejections,
            usize::from(!r.converged),
        ]) {
            *c += v;
        }
        run.max_inverted = run.max_inverted.max(r.inverted_tets);
        run.positions.push(runtime.positions().to_vec());
    }
    Ok(run)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let frames: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(40);
    let repeats: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(3);
    let model = HandModel::load("assets/hand".as_ref())?;
    let default = RuntimeSettings::default();
    let solver_rule = RuntimeSettings {
        newton: NewtonSettings {
            exact_hessian_below: NewtonSettings::default().exact_hessian_below,
            exact_hessian_retry: NewtonSettings::default().exact_hessian_retry,
            ..default.newton
        },
        ..default.clone()
    };
    let settings = [
        ("default (exact from step 2, retry 1)", default),
        ("exact below 1e-2, retry 0.1", solver_rule),
    ];
    let mut seconds: Vec<Vec<f64>> = vec![Vec::new(); settings.len()];
    let mut last: Vec<Option<Run>> = settings.iter().map(|_| None).collect();
    for rep in 0..repeats {
        for (i, (name, s)) in settings.iter().enumerate() {
            let run = play(&model, s, frames)?;
            eprintln!("run {} of {repeats}: {name}: {} iterations", rep + 1, run.counts[0]);
            seconds[i].extend(&run.seconds);
            last[i] = Some(run);
        }
    }
    println!("level-0 hand (assets/hand), first {frames} frames of the demo motion, {repeats} alternating runs each");
    println!(
        "| setting | median step ms | Newton iterations | factorizations | PCG steps | exact steps | exact rejected | not converged | inverted tets (max) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for (i, (name, _)) in settings.iter().enumerate() {
        let c = last[i].as_ref().map_or([0; 6], |r| r.counts);
        let inverted = last[i].as_ref().map_or(0, |r| r.max_inverted);
        println!(
            "| {name} | {:.1} | {} | {} | {} | {} | {} | {} | {inverted} |",
            1e3 * median(&mut seconds[i]),
            c[0],
            c[1],
            c[2],
            c[3],
            c[4],
            c[5]
        );
    }
    if let (Some(a), Some(b)) = (&last[0], &last[1]) {
        let mut max = 0.0f64;
        let mut p99 = 0.0f64;
        for (fa, fb) in a.positions.iter().zip(&b.positions) {
            let mut d: Vec<f64> = fa.iter().zip(fb).map(|(x, y)| (x - y).norm()).collect();
            d.sort_by(f64::total_cmp);
            max = max.max(*d.last().unwrap_or(&0.0));
            p99 = p99.max(d[(d.len() - 1) * 99 / 100]);
        }
        println!(
            "largest vertex distance between the two over all frames: {:.1} µm (largest per-frame 99th percentile {:.1} µm)",
            max * 1e6,
            p99 * 1e6
        );
    }
    Ok(())
}
