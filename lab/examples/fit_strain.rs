//! Benchmark of the full plastic-strain fit ([`handsim::fit::strain`]) on shipped organs:
//! for each (muscle, example pose), fit the per-tet strains of the muscle
//! alone, tied to the posed bones, starting from the identity, so that its
//! equilibrium matches a synthetic scan of that pose, and print iterations,
//! time, surface error before and after, and clamped strains.
//!
//! Two kinds of target ("scan"), both from the hidden ground-truth field
//! ([`handsim::groundtruth`]):
//! - `organ`: the muscle's own equilibrium under the ground-truth strains,
//!   on the same mesh and with the same ties as the fit (reachable exactly;
//!   measures the optimizer, and how close the fitted strains come to the
//!   truth).
//! - `scan`: the organ's surface in the synthetic scan of the whole hand
//!   ([`handsim::groundtruth::simulate_scan`]: all organs coupled, with
//!   contact) at level `--scan-level` (default: the fit's level + 1). The
//!   muscle is tied as the hand body ties it (origin and insertion balls
//!   only; the end the balls miss is free, held in the body by the envelope),
//!   and the fitted strains absorb what the envelope did. Also printed: the
//!   error of the muscle alone under the ground-truth strains ("truth"),
//!   the model error that the fit removes (in that row, "log dist" is the
//!   identity start's distance to the truth). With `--nearest-ties` the
//!   muscle is tied at the cap nearest a region its balls miss, as for the
//!   `organ` target.
//!
//! Tendons and the fat/skin envelope are left at identity (the ground truth
//! is identity there; their shape is the elastic solve's). The default
//! muscles are ones whose level-0 and level-1 meshes are the same (their
//! spacing is their feature size at both levels), so the scan at level 1
//! differs only by the finer hand around them; the level-0 thenar is
//! shorter than the level-1 one (51 vs 61 mm: a piece is lost where the
//! bones cut it), which no strain of the coarse mesh can make up.
//!
//! Measured at level 0 (2-core machine shared with other jobs, so times
//! vary 2–5×), from identity, default settings, fist and spread:
//! - `organ` target, all 6 muscles tried (lumbrical_2, dorsal and palmar
//!   interosseous, thenar, hypothenar, adductor pollicis): 0.017–0.77 mm
//!   mean before, 0.001–0.014 mm mean (max ≤ 0.14 mm) after, both ways, no
//!   clamped strain, 0.4–6 s per fit.
//! - `scan` target (level-1 hand scans, 20–60 s each): the three default
//!   muscles 0.010–0.56 mm mean before, 0.001–0.037 mm after (max ≤ 0.28 mm),
//!   where the organ alone under the true strains is off by 0.04–0.30 mm;
//!   lumbrical_2 at the fist needs stretches of 0.39–1.78 to do it. The
//!   muscles whose coarse mesh differs from the level-1 one end at
//!   0.13–0.16 mm (adductor pollicis, hypothenar) and 0.19/0.40 mm (thenar,
//!   fist/spread; its level-0 mesh is two pieces (328 and 76 tets) that share
//!   no face, only edges or vertices, and it is shorter than the level-1
//!   one), with strains at the stretch bounds.
//!
//! `cargo run --release -p handsim-lab --no-default-features --example fit_strain -- [--level L]
//! [--scan-level L] [--target organ|scan|both] [--organs a,b,..] [--poses p,q,..] [--nearest-ties]`

use std::time::Instant;

use handsim::fem::PlasticStrain;
use handsim::fibers::EmptyRegion;
use handsim::fit::{AttachedOrgan, AttachedOrganSettings, LogStrain, StrainFit, StrainFitSettings, fit_strains_with};
use handsim::geometry::{SurfaceError, TargetSurface, symmetric_error};
use handsim::groundtruth::{GroundTruthField, GroundTruthSettings, ScanSettings, example_poses, simulate_scan};
use handsim::skeleton::NamedPose;
use handsim::solver::{NewtonSettings, NewtonSolver};

struct Args {
    level: u8,
    scan_level: Option<u8>,
    targets: Vec<String>,
    organs: Vec<String>,
    poses: Vec<String>,
    /// Tie the cap nearest to a region that misses the mesh (also for the scan target).
    nearest_ties: bool,
}

fn parse() -> Result<Args, String> {
    let mut a = Args {
        level: 0,
        scan_level: None,
        targets: vec!["organ".into(), "scan".into()],
        organs: ["lumbrical_2", "dorsal_interosseous_3", "palmar_interosseous_1"]
            .map(String::from)
            .to_vec(),
        poses: ["fist", "spread"].map(String::from).to_vec(),
        nearest_ties: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value"));
        let list = |v: String| v.split(',').map(String::from).collect::<Vec<_>>();
        match flag.as_str() {
            "--level" => a.level = value()?.parse().map_err(|e| format!("--level: {e}"))?,
            "--scan-level" => a.scan_level = Some(value()?.parse().map_err(|e| format!("--scan-level: {e}"))?),
            "--target" => {
                a.targets = match value()?.as_str() {
                    "both" => vec!["organ".into(), "scan".into()],
                    t @ ("organ" | "scan") => vec![t.into()],
                    t => return Err(format!("unknown target '{t}' (organ, scan, both)")),
                }
            }
            "--organs" => a.organs = list(value()?),
            "--poses" => a.poses = list(value()?),
            "--nearest-ties" => a.nearest_ties = true,
            f => return Err(format!("unknown argument '{f}'")),
        }
    }
    Ok(a)
}

fn mm(e: &SurfaceError) -> String {
    format!("{:.3}/{:.3}", 1e3 * e.mean, 1e3 * e.max)
}

/// Mean Frobenius distance between the log-strains of two fields.
fn strain_distance(a: &[PlasticStrain], b: &[PlasticStrain]) -> f64 {
    let d: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| {
            let (lx, ly) = (LogStrain::from_strain(x), LogStrain::from_strain(y));
            (lx.matrix() - ly.matrix()).norm()
        })
        .sum();
    d / a.len().max(1) as f64
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = parse()?;
    let t = Instant::now();
    let model = handsim::procedural::generate_hand(args.level)?;
    let field = GroundTruthField::new(&model, &GroundTruthSettings::default())?;
    println!(
        "level {}: {} tets, model and ground truth in {:.2} s; {} rayon threads",
        args.level,
        model.n_tets(),
        t.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );
    let poses: Vec<NamedPose> = example_poses()
        .into_iter()
        .filter(|p| args.poses.contains(&p.name))
        .collect();
    let settings = StrainFitSettings::default();
    let newton = NewtonSettings {
        max_iterations: 200,
        ..settings.newton
    };
    // the whole-hand scans, once per pose
    let scan_level = args.scan_level.unwrap_or(args.level + 1);
    let mut scans = Vec::new();
    if args.targets.iter().any(|t| t == "scan") {
        let scan_model = handsim::procedural::generate_hand(scan_level)?;
        let scan_field = GroundTruthField::new(&scan_model, &GroundTruthSettings::default())?;
        for pose in &poses {
            let (organs, report) = simulate_scan(&scan_model, &scan_field, pose, &ScanSettings::default())?;
            println!(
                "scan of '{}' at level {scan_level}: {} Newton iterations, {}converged (residual {:.1e} N), {} inverted tets, {:.1} s",
                pose.name,
                report.newton_iterations,
                if report.converged { "" } else { "NOT " },
                report.residual_inf,
                report.inverted_tets,
                report.seconds
            );
            scans.push(organs);
        }
    }
    println!(
        "\nerrors in mm, mean/max: organ surface to target, then target to organ surface; \
         iterations: outer (correspondence updates) / Gauss-Newton steps / CG / Newton; \
         clamped: tets clamped at least once / at a bound at the end; \
         log dist: mean |log Fp - log Fp_truth|_F over the tets\n"
    );
    println!(
        "{:<22} {:<6} {:<10} {:>5} {:>17} {:>7} {:>25} {:>25} {:>7} {:>13} {:>8}",
        "organ", "target", "pose", "tets", "iterations", "time s", "before", "after", "clamped", "stretch", "log dist"
    );
    let mut summary: Vec<(String, f64, f64)> = Vec::new();
    for name in &args.organs {
        let Some(index) = model.organs.iter().position(|o| &o.name == name) else {
            println!("{name}: no such organ");
            continue;
        };
        let organ = &model.organs[index];
        for target_kind in &args.targets {
            let ties = AttachedOrganSettings {
                empty_region: if target_kind == "scan" && !args.nearest_ties {
                    EmptyRegion::Fail
                } else {
                    AttachedOrganSettings::default().empty_region
                },
                ..AttachedOrganSettings::default()
            };
            for (p, pose) in poses.iter().enumerate() {
                let mut scene = AttachedOrgan::new(organ, &model.skeleton, &ties)?;
                let mut solver = NewtonSolver::new(&scene.problem, newton)?;
                let truth = field.organ_strains(index, &pose.pose);
                // the ground-truth equilibrium of the organ alone
                let mut x_truth = scene.problem.mesh.vertices.clone();
                scene.solve_to_pose(
                    &mut solver,
                    &model.skeleton,
                    &pose.pose,
                    4,
                    |_, q| field.organ_strains(index, q),
                    &mut x_truth,
                )?;
                let target = if target_kind == "organ" {
                    TargetSurface::from_faces(&x_truth, &scene.surface)
                } else {
                    let Some(s) = scans[p].iter().find(|s| &s.name == name) else {
                        println!("{name}: not in the level-{scan_level} scan");
                        continue;
                    };
                    TargetSurface::new(s.surface.clone())
                };
                // start: identity strains, load-stepped to the pose
                let identity = vec![PlasticStrain::IDENTITY; organ.mesh.n_tets()];
                let mut start = scene.problem.mesh.vertices.clone();
                scene.solve_to_pose(
                    &mut solver,
                    &model.skeleton,
                    &pose.pose,
                    4,
                    |_, _| identity.clone(),
                    &mut start,
                )?;
                let t = Instant::now();
                let fit: StrainFit = fit_strains_with(
                    &mut scene.problem,
                    &scene.surface,
                    &target,
                    &identity,
                    &start,
                    &settings,
                    |_| {},
                )?;
                let seconds = t.elapsed().as_secs_f64();
                let r = &fit.report;
                println!(
                    "{:<22} {:<6} {:<10} {:>5} {:>17} {:>7.2} {:>25} {:>25} {:>7} {:>13} {:>8.4}",
                    name,
                    target_kind,
                    pose.name,
                    organ.mesh.n_tets(),
                    format!(
                        "{}/{}/{}/{}",
                        r.outer_iterations, r.steps, r.cg_iterations, r.newton_iterations
                    ),
                    seconds,
                    format!("{} | {}", mm(&r.error_before), mm(&r.reverse_error_before)),
                    format!("{} | {}", mm(&r.error_after), mm(&r.reverse_error_after)),
                    format!("{}/{}", r.clamped_tets, r.tets_at_bound),
                    format!("{:.3}-{:.3}", r.stretch_extremes.0, r.stretch_extremes.1),
                    strain_distance(&fit.strains, &truth),
                );
                if target_kind == "scan" {
                    let (a, b) = symmetric_error(&x_truth, &scene.surface, &target);
                    println!(
                        "{:<22} {:<6} {:<10} {:>5} {:>17} {:>7} {:>25} {:>25} {:>7} {:>13} {:>8.4}",
                        "",
                        "truth",
                        pose.name,
                        "",
                        "",
                        "",
                        "",
                        format!("{} | {}", mm(&a), mm(&b)),
                        "",
                        "",
                        strain_distance(&identity, &truth)
                    );
                }
                summary.push((
                    format!("{target_kind} {name} {}", pose.name),
                    r.error_after.mean,
                    seconds,
                ));
            }
        }
    }
    let n = summary.len().max(1) as f64;
    println!(
        "\n{} fits: mean of mean errors {:.4} mm, worst mean {:.4} mm, total fit time {:.1} s",
        summary.len(),
        1e3 * summary.iter().map(|s| s.1).sum::<f64>() / n,
        1e3 * summary.iter().map(|s| s.1).fold(0.0, f64::max),
        summary.iter().map(|s| s.2).sum::<f64>()
    );
    Ok(())
}
