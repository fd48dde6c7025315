//! The seed's Eq. 2 initial guess (and Eq. 1 for comparison) for every muscle
//! of the hand at every example pose: a markdown table per (muscle, pose) and
//! the median and largest time per muscle per pose.
//!
//! Run: `cargo run --release -p handsim-lab --no-default-features --example fit_eq2 [-- LOD [HANDLES [REPEATS]]]`
//!
//! Per muscle, the fiber field, the automatic handles and the bounded
//! biharmonic basis are computed once (their time is printed, not counted);
//! per pose, the attachments follow the bones
//! ([`handsim::fit::posed_muscle`]) and both fits start from the same
//! skinned guess. Times are the fastest of REPEATS runs (default 1: the
//! machine is shared) and include each fit's setup (objective, pattern,
//! symbolic analysis). "res" is the attachment residual (largest distance of
//! an attached vertex from its target), "inv" the inverted tets at the end,
//! "iters" Newton iterations (a star: not converged); a range marked "at a
//! bound" has parameters held at the box of the projected Newton. Where a
//! pose does not move a muscle's bones (the neutral pose, and e.g. the
//! interossei in thumb opposition) the start is the solution (0 iterations);
//! the summary gives those poses apart.

use std::time::Instant;

use handsim::fibers::{automatic_handles, organ_fiber_field};
use handsim::fit::{
    BbwSettings, ContractionFit, ContractionProblem, ContractionSettings, MusclePoseSettings,
    bounded_biharmonic_weights, fit_contraction, fit_contraction_per_tet, posed_muscle,
};
use handsim::groundtruth::example_poses;
use handsim::model::anatomy::OrganKind;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let lod: u8 = args.next().and_then(|s| s.parse().ok()).unwrap_or(0);
    let n_handles: usize = args
        .next()
        .and_then(|s| s.parse().ok())
        .unwrap_or(handsim::fibers::DEFAULT_HANDLES);
    let repeats: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(1).max(1);
    let model = handsim::procedural::generate_hand(lod)?;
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
            let posed = posed_muscle(organ, &fiber, &model.skeleton, &named.pose, &pose_settings)?;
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
                moving: eq2.report.iterations > 0,
                eq2: Summary::of(&eq2),
                eq1: Summary::of(&eq1),
            });
        }
    }
    println!();
    println!(
        "fiber fields, handles and bases of all muscles: {:.0} ms (not counted below)",
        prep * 1e3
    );
    println!();
    println!(
        "Per muscle, over the poses in which its bones move (the others start at the solution), \
         and over all fits; time ratio: total Eq. 1 time / total Eq. 2 time."
    );
    println!();
    println!(
        "| muscle | poses | Eq. 2 median ms | Eq. 2 max ms | Eq. 2 median iters | Eq. 2 max iters | \
         Eq. 1 median ms | Eq. 1 max ms | Eq. 1 median iters | Eq. 1 max iters | Eq. 1 / Eq. 2 time |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let mut muscles: Vec<&str> = rows.iter().map(|r| r.muscle.as_str()).collect();
    muscles.dedup();
    for m in muscles.iter().copied().chain(["all moving", "all"]) {
        let sel: Vec<&Row> = rows
            .iter()
            .filter(|r| match m {
                "all" => true,
                "all moving" => r.moving,
                _ => r.muscle == m && r.moving,
            })
            .collect();
        if sel.is_empty() {
            continue;
        }
        let col = |f: &dyn Fn(&Row) -> f64| median_max(sel.iter().map(|r| f(r)).collect());
        let (t2, t2max) = col(&|r| r.eq2.ms);
        let (t1, t1max) = col(&|r| r.eq1.ms);
        let (i2, i2max) = col(&|r| r.eq2.iterations as f64);
        let (i1, i1max) = col(&|r| r.eq1.iterations as f64);
        let total2: f64 = sel.iter().map(|r| r.eq2.ms).sum();
        let total1: f64 = sel.iter().map(|r| r.eq1.ms).sum();
        println!(
            "| {m} | {} | {t2:.1} | {t2max:.1} | {i2} | {i2max} | {t1:.1} | {t1max:.1} | {i1} | {i1max} | {:.2} |",
            sel.len(),
            total1 / total2
        );
    }
    let count = |f: &dyn Fn(&Row) -> bool| rows.iter().filter(|r| f(r)).count();
    let split =
        |f: &dyn Fn(&handsim::fit::ContractionSeconds) -> f64| -> f64 { rows.iter().map(|r| f(&r.eq2.seconds)).sum() };
    println!();
    println!(
        "Eq. 2 time split over all fits: setup {:.0} ms, assembly {:.0} ms, direction {:.0} ms, line search {:.0} ms, total {:.0} ms",
        1e3 * split(&|s| s.setup),
        1e3 * split(&|s| s.assembly),
        1e3 * split(&|s| s.direction),
        1e3 * split(&|s| s.line_search),
        1e3 * split(&|s| s.total),
    );
    println!();
    println!(
        "{} fits per equation; not converged: Eq. 2 {}, Eq. 1 {}; with parameters at a bound: Eq. 2 {}, Eq. 1 {}; \
         with inverted tets: Eq. 2 {}, Eq. 1 {}; largest attachment residual: Eq. 2 {:.3} mm, Eq. 1 {:.3} mm",
        rows.len(),
        count(&|r| !r.eq2.converged),
        count(&|r| !r.eq1.converged),
        count(&|r| r.eq2.at_bounds > 0),
        count(&|r| r.eq1.at_bounds > 0),
        count(&|r| r.eq2.inverted > 0),
        count(&|r| r.eq1.inverted > 0),
        rows.iter().map(|r| r.eq2.residual_mm).fold(0.0, f64::max),
        rows.iter().map(|r| r.eq1.residual_mm).fold(0.0, f64::max),
    );
    Ok(())
}

struct Row {
    muscle: String,
    /// The bones moved the attachments (the start was not the solution).
    moving: bool,
    eq2: Summary,
    eq1: Summary,
}

struct Summary {
    ms: f64,
    seconds: handsim::fit::ContractionSeconds,
    at_bounds: usize,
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
            seconds: r.seconds,
            at_bounds: r.params_at_bounds,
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
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &a| {
                (lo.min(a), hi.max(a))
            })
    };
    format!(
        "{}{} | {:.1} | {:.3} | {lo:.3}–{hi:.3}{} | {}",
        r.iterations,
        if r.converged { "" } else { "*" },
        1e3 * r.seconds.total,
        1e3 * r.attachment_residual_max,
        if r.params_at_bounds > 0 {
            format!(" ({} at a bound)", r.params_at_bounds)
        } else {
            String::new()
        },
        r.inverted_tets
    )
}

/// Median and largest value.
fn median_max(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let median = if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    };
    (median, v[n - 1])
}
