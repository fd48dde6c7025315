//! The seed's Eq. 2 initial guess (and Eq. 1 for comparison) for every muscle
//! of the hand at every example pose: a markdown table per (muscle, pose) and
//! the median and largest time per muscle per pose.
//!
//! Run: `cargo run --release --no-default-features --example fit_eq2 [-- LOD [HANDLES [REPEATS]]]`
//!
//! Per muscle, the fiber field, the automatic handles and the bounded
//! biharmonic basis are computed once (their time is printed, not counted);
//! per pose, the attachments follow the bones
//! ([`handsim::fit::muscle_pose`]) and both fits start from the same
//! skinned guess. Times are the fastest of REPEATS runs (default 1: the
//! machine is shared) and include each fit's setup (objective, pattern,
//! symbolic analysis). "res" is the attachment residual (largest distance of
//! an attached vertex from its target), "inv" the inverted tets at the end,
//! "iters" Newton iterations (a star: not converged). For the neutral pose
//! the start is the solution (0 iterations).

use std::time::Instant;

use handsim::fit::{
    BbwSettings, ContractionFit, ContractionProblem, ContractionSettings, MusclePoseSettings, automatic_handles,
    bounded_biharmonic_weights, fit_contraction, fit_contraction_per_tet, muscle_pose, organ_fiber_field,
};
use handsim::groundtruth::example_poses;
use handsim::model::HandModel;
use handsim::procedural::organs::OrganKind;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let lod: u8 = args.next().and_then(|s| s.parse().ok()).unwrap_or(0);
    let n_handles: usize = args
        .next()
        .and_then(|s| s.parse().ok())
        .unwrap_or(handsim::fit::DEFAULT_HANDLES);
    let repeats: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(1).max(1);
    let model = HandModel::generate(lod)?;
    let poses = example_poses();
    let pose_settings = MusclePoseSettings::default();
    let settings = ContractionSettings::default();
    println!(
        "hand level {lod}, {n_handles} handles per muscle, {} example poses, times: fastest of {repeats}, threads: {}",
        poses.len(),
        rayon::current_num_threads()
    );
    println!();
    println!(
        "| muscle | pose | tets | handles | Eq. 2 iters | Eq. 2 ms | Eq. 2 res mm | â range | Eq. 2 inv | \
         Eq. 1 iters | Eq. 1 ms | Eq. 1 res mm | a range (Eq. 1) | Eq. 1 inv |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut rows: Vec<Row> = Vec::new();
    let mut prep = 0.0;
    for organ in model.organs.iter().filter(|o| o.kind == OrganKind::Muscle) {
        let t = Instant::now();
        let fiber = organ_fiber_field(organ, &pose_settings.fiber)?;
        let handles = automatic_handles(&organ.mesh, &fiber, n_handles)?;
        let basis = bounded_biharmonic_weights(&organ.mesh, &handles, &BbwSettings::default())?;
        prep += t.elapsed().as_secs_f64();
        for named in &poses {
            let posed = muscle_pose(organ, &fiber, &model.skeleton, &named.pose, &pose_settings)?;
            let problem = ContractionProblem {
                mesh: &organ.mesh,
                material: organ.material,
                fiber: &fiber,
                attachments: &posed.attachments,
            };
            let eq2 = fastest(repeats, || fit_contraction(&problem, &basis, &posed.initial, &settings))?;
            let eq1 = fastest(repeats, || fit_contraction_per_tet(&problem, &posed.initial, &settings))?;
            println!(
                "| {} | {} | {} | {} | {} | {} |",
                organ.name,
                named.name,
                organ.mesh.n_tets(),
                handles.len(),
                cells(&eq2),
                cells(&eq1)
            );
            rows.push(Row {
                muscle: organ.name.clone(),
                eq2: Summary::of(&eq2),
                eq1: Summary::of(&eq1),
            });
        }
    }
    println!();
    println!("fiber fields, handles and bases of all muscles: {:.0} ms (not counted below)", prep * 1e3);
    println!();
    println!("| muscle | Eq. 2 median ms | Eq. 2 max ms | Eq. 2 median iters | Eq. 1 median ms | Eq. 1 max ms | Eq. 1 median iters | Eq. 1 / Eq. 2 time |");
    println!("|---|---|---|---|---|---|---|---|");
    let mut muscles: Vec<&str> = rows.iter().map(|r| r.muscle.as_str()).collect();
    muscles.dedup();
    for m in muscles.iter().copied().chain(["all"]) {
        let sel: Vec<&Row> = rows.iter().filter(|r| m == "all" || r.muscle == m).collect();
        let col = |f: &dyn Fn(&Row) -> f64| median_max(sel.iter().map(|r| f(r)).collect());
        let (t2, t2max) = col(&|r| r.eq2.ms);
        let (t1, t1max) = col(&|r| r.eq1.ms);
        let (i2, _) = col(&|r| r.eq2.iterations as f64);
        let (i1, _) = col(&|r| r.eq1.iterations as f64);
        let total2: f64 = sel.iter().map(|r| r.eq2.ms).sum();
        let total1: f64 = sel.iter().map(|r| r.eq1.ms).sum();
        println!(
            "| {m} | {t2:.1} | {t2max:.1} | {i2} | {t1:.1} | {t1max:.1} | {i1} | {:.2} |",
            total1 / total2
        );
    }
    let count = |f: &dyn Fn(&Row) -> bool| rows.iter().filter(|r| f(r)).count();
    println!();
    println!(
        "{} fits per equation; not converged: Eq. 2 {}, Eq. 1 {}; with inverted tets: Eq. 2 {}, Eq. 1 {}; \
         largest attachment residual: Eq. 2 {:.3} mm, Eq. 1 {:.3} mm",
        rows.len(),
        count(&|r| !r.eq2.converged),
        count(&|r| !r.eq1.converged),
        count(&|r| r.eq2.inverted > 0),
        count(&|r| r.eq1.inverted > 0),
        rows.iter().map(|r| r.eq2.residual_mm).fold(0.0, f64::max),
        rows.iter().map(|r| r.eq1.residual_mm).fold(0.0, f64::max),
    );
    Ok(())
}

struct Row {
    muscle: String,
    eq2: Summary,
    eq1: Summary,
}

struct Summary {
    ms: f64,
    iterations: usize,
    converged: bool,
    inverted: usize,
    residual_mm: f64,
}

impl Summary {
    fn of(fit: &ContractionFit) -> Self {
        let r = &fit.report;
        Self {
            ms: 1e3 * r.seconds.total,
            iterations: r.iterations,
            converged: r.converged,
            inverted: r.inverted_tets,
            residual_mm: 1e3 * r.attachment_residual_max,
        }
    }
}

/// The fit with the shortest total time of `repeats` runs.
fn fastest<E>(repeats: usize, mut run: impl FnMut() -> Result<ContractionFit, E>) -> Result<ContractionFit, E> {
    let mut best = run()?;
    for _ in 1..repeats {
        let next = run()?;
        if next.report.seconds.total < best.report.seconds.total {
            best = next;
        }
    }
    Ok(best)
}

/// The table cells of one fit: iterations, ms, residual, range, inverted.
fn cells(fit: &ContractionFit) -> String {
    let r = &fit.report;
    let (lo, hi) = if fit.params.len() == fit.contraction.len() {
        r.contraction_range
    } else {
        fit.params
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &a| (lo.min(a), hi.max(a)))
    };
    format!(
        "{}{} | {:.1} | {:.3} | {lo:.3}–{hi:.3} | {}",
        r.iterations,
        if r.converged { "" } else { "*" },
        1e3 * r.seconds.total,
        1e3 * r.attachment_residual_max,
        r.inverted_tets
    )
}

/// Median and largest value.
fn median_max(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let median = if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) };
    (median, v[n - 1])
}
