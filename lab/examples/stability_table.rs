//! The stability table: every case in
//! which a known method fails, with that method and ours side by side —
//! inverted tets, the largest plastic-strain eigenvalue ratio, whether the
//! solve converged, and the case's own measure.
//!
//! Run: `cargo run --release -p handsim-lab --no-default-features --example stability_table [-- SOAK_POSES [--no-hand]]`
//!
//! - **straight muscle** (`scenes::straight_muscle`): insertions 20 % closer;
//!   $F_p = I$ against the seed's Eq. 2 contraction fit.
//! - **extrapolation** (`scenes::extrapolation`, the level-0 hand with the
//!   ground-truth-transfer pose space, whose examples are volume-preserving):
//!   linear against log-Euclidean blending at the limit poses and at
//!   SOAK_POSES (default 10,000) seeded random poses up to half a range past
//!   the limits (strain level); under affine weights 10× past the fist, with
//!   only an SPD guard and with the per-tet clamp, each also solved on
//!   `lumbrical_2`; and one runtime step of the level-0 hand past the limits.
//! - **large jump** (`scenes::hinge`): a joint flexed 90° in one frame, by
//!   undamped Newton and by the line search, from the previous frame and
//!   from the carried start, against nine frames; and the level-0 hand's
//!   fingers flexed at the MCP in one runtime frame (`--no-hand` skips the
//!   hand rows, about a minute on two cores).
//! - **inversion** (`scenes::inversion`): St. Venant–Kirchhoff against
//!   stable neo-Hookean from a mirrored block, a muscle with five layers
//!   flipped, and a block compressed to half its height.
//! - **target needs rotation** (`scenes::bent_bar`): a bar fitted to its
//!   own shape bent 90° and 180°; the seed's geometric shape-modeling
//!   method (supplementary §2.2, Eq. 7) against the plastic-strain fit.
//! - **sparse markers** (`scenes::sparse_markers`): the seed's Eq. 5 for
//!   one pose (sparse markers, a dense pull γ toward the neighbours' blend)
//!   with α > γ and α < γ, against our dense per-pose fit.
//!
//! "inverted" is start → end for the inversion cases and the most during a
//! solve / at the end for the jumps; "—" where a row is strain-level only.
//! The strain ratio is $\lambda_{max}/\lambda_{min}$ of the plastic strains
//! used (before the clamp where one acts: then "before → after").

use std::time::Instant;

use handsim::fem::{MaterialKind, PlasticStrain};
use handsim::model::HandModel;
use handsim::posespace::{
    Blend, ClampRange, HandPoseSpace, HandPoseSpaceSettings, InterpolationSettings, StrainSource,
};
use handsim::runtime::{Runtime, RuntimeSettings};
use handsim::skeleton::{Digit, Dof, Pose};
use handsim::solver::{NewtonReport, NewtonSettings};
use handsim_lab::extrapolation::{
    FieldStats, StrainAudit, adducted_beyond_limits, blend_with_weights, extrapolating_weights, far_poses, limit_poses,
    solve_muscle,
};
use handsim_lab::{
    BentBar, HingeJoint, InversionScene, InvertedStart, JumpMethod, MarkerOutcome, SparseMarkers, StraightMuscle,
};

/// One row of the table.
struct Row {
    case: String,
    method: String,
    inverted: String,
    ratio: String,
    converged: String,
    measure: String,
    seconds: f64,
}

fn converged(r: &NewtonReport) -> String {
    format!("{} ({} it)", if r.converged { "yes" } else { "**no**" }, r.iterations)
}

fn ratio_before_after(s: &FieldStats) -> String {
    if s.clamped > 0 {
        format!("{:.3} → {:.3}", s.max_eigenvalue_ratio, s.output_max_ratio)
    } else {
        format!("{:.3}", s.output_max_ratio)
    }
}

/// The determinant range and counters of `s`, merged over `poses` fields.
fn field_measure(s: &FieldStats, poses: usize) -> String {
    let tets = if poses > 1 {
        format!("tets (summed over the {poses} poses)")
    } else {
        "tets".into()
    };
    format!(
        "det F_p in [{:.4}, {:.4}] (examples: 1), outside its tet's example range in {} {tets}; {} non-SPD, {} clamped",
        s.det_range.0, s.det_range.1, s.det_outside, s.non_spd, s.clamped
    )
}

fn space(model: &HandModel, blend: Blend, clamp: ClampRange) -> Result<HandPoseSpace, Box<dyn std::error::Error>> {
    let settings = HandPoseSpaceSettings {
        interpolation: InterpolationSettings {
            blend,
            clamp,
            ..Default::default()
        },
        ..Default::default()
    };
    Ok(HandPoseSpace::new(model, &settings)?)
}

fn blend_name(b: Blend) -> &'static str {
    match b {
        Blend::LogEuclidean => "log-Euclidean (ours)",
        Blend::Linear => "linear",
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let soak: usize = args.iter().find_map(|a| a.parse().ok()).unwrap_or(10_000);
    let hand = !args.iter().any(|a| a == "--no-hand");
    let mut rows = Vec::new();
    straight_muscle(&mut rows)?;
    extrapolation(&mut rows, soak, hand)?;
    jumps(&mut rows, hand)?;
    inversion(&mut rows)?;
    bent_bar(&mut rows)?;
    sparse_markers(&mut rows)?;
    println!("| case | method | inverted tets | max strain eigenvalue ratio | converged? | measure | time |");
    println!("|---|---|---|---|---|---|---|");
    for r in &rows {
        println!(
            "| {} | {} | {} | {} | {} | {} | {:.2} s |",
            r.case, r.method, r.inverted, r.ratio, r.converged, r.measure, r.seconds
        );
    }
    Ok(())
}

fn straight_muscle(rows: &mut Vec<Row>) -> Result<(), Box<dyn std::error::Error>> {
    let scene = StraightMuscle::default();
    let case = "straight muscle, insertions 20 % closer";
    let t = Instant::now();
    let bent = scene.run(false)?;
    rows.push(Row {
        case: case.into(),
        method: format!("F_p = I, no contraction DOF ({} load steps)", scene.steps),
        inverted: format!(
            "0 → {} of {}",
            bent.reports.last().map_or(0, |r| r.inverted_tets),
            bent.n_tets
        ),
        ratio: "1.000".into(),
        converged: if bent.reports.iter().all(|r| r.converged) {
            format!("yes ({} it)", bent.reports.iter().map(|r| r.iterations).sum::<usize>())
        } else {
            "**no**".into()
        },
        measure: format!(
            "bends: centre line {:.2} mm off straight ({:.0} % of the belly radius), length {:.3} L",
            1e3 * bent.max_lateral_deflection,
            100.0 * bent.max_lateral_deflection / scene.r_max,
            bent.centerline_length / scene.length
        ),
        seconds: t.elapsed().as_secs_f64(),
    });
    let t = Instant::now();
    let fit = scene.fit_eq2(4)?;
    let r = &fit.report;
    let (lo, hi) = r.contraction_range;
    rows.push(Row {
        case: case.into(),
        method: "Eq. 2 contraction fit, 4 handles (ours)".into(),
        inverted: format!("0 → {} of {}", r.inverted_tets, fit.n_tets),
        ratio: format!("{:.3}", (1.0 / lo).max(hi)),
        converged: format!("{} ({} it)", if r.converged { "yes" } else { "**no**" }, r.iterations),
        measure: format!(
            "contracts: centre line {:.3} mm off straight, length {:.3} L, a in [{lo:.3}, {hi:.3}]",
            1e3 * fit.max_lateral_deflection,
            fit.centerline_length / scene.length
        ),
        seconds: t.elapsed().as_secs_f64(),
    });
    Ok(())
}

fn extrapolation(rows: &mut Vec<Row>, soak: usize, hand: bool) -> Result<(), Box<dyn std::error::Error>> {
    let model = handsim::groundtruth::shipped_model(0)?;
    let audit = StrainAudit::new(&model)?;
    let mut out = vec![PlasticStrain::IDENTITY; model.n_tets()];
    let limits = limit_poses();
    let far = far_poses(7, soak);
    for (case, poses) in [
        (
            format!("pose weights: {} poses at and past the joint limits", limits.len()),
            limits.iter().map(|p| p.pose).collect::<Vec<Pose>>(),
        ),
        (
            format!("pose weights: {soak} random poses up to half a range past the limits"),
            far,
        ),
    ] {
        for blend in [Blend::Linear, Blend::LogEuclidean] {
            let space = space(&model, blend, ClampRange::PerTet)?;
            let t = Instant::now();
            let mut all = FieldStats::EMPTY;
            for pose in &poses {
                let report = space.strains(pose, &mut out)?;
                all = all.merge(audit.audit(&out, &report));
            }
            rows.push(Row {
                case: case.clone(),
                method: blend_name(blend).into(),
                inverted: "—".into(),
                ratio: ratio_before_after(&all),
                converged: "—".into(),
                measure: field_measure(&all, poses.len()),
                seconds: t.elapsed().as_secs_f64(),
            });
        }
    }
    // affine extrapolation 10× past the fist, strain level and on one muscle
    let examples = &model.pose_space.as_ref().ok_or("no pose space")?.examples;
    let weights = extrapolating_weights(examples.len(), 0, 1, 10.0);
    let organ = model
        .organs
        .iter()
        .position(|o| o.name == "lumbrical_2")
        .ok_or("no lumbrical_2")?;
    let settings = NewtonSettings {
        max_iterations: 200,
        ..Default::default()
    };
    for (blend, clamp, clamp_name) in [
        (
            Blend::Linear,
            ClampRange::Fixed { lo: 1e-3, hi: 1e3 },
            "SPD guard [1e-3, 1e3]",
        ),
        (
            Blend::LogEuclidean,
            ClampRange::Fixed { lo: 1e-3, hi: 1e3 },
            "SPD guard [1e-3, 1e3]",
        ),
        (Blend::Linear, ClampRange::PerTet, "per-tet clamp"),
        (Blend::LogEuclidean, ClampRange::PerTet, "per-tet clamp"),
    ] {
        let space = space(&model, blend, clamp)?;
        let t = Instant::now();
        let report = blend_with_weights(&space, &weights, &mut out)?;
        let stats = audit.audit(&out, &report);
        let solve = solve_muscle(
            &model,
            organ,
            &examples[1].pose,
            &out[space.organ_tets(organ)],
            settings,
        )?;
        rows.push(Row {
            case: "affine weights 10× past the fist (strains; lumbrical_2 solved in the fist)".into(),
            method: format!("{}, {clamp_name}", blend_name(blend)),
            inverted: format!("{}", solve.inverted_tets),
            ratio: ratio_before_after(&stats),
            converged: converged(&solve),
            measure: format!(
                "{}; lumbrical_2 energy {:.3e} J",
                field_measure(&stats, 1),
                solve.energy
            ),
            seconds: t.elapsed().as_secs_f64(),
        });
    }
    if hand {
        let linear = space(&model, Blend::Linear, ClampRange::PerTet)?;
        let mut runtime = Runtime::new(model, RuntimeSettings::default())?;
        runtime.set_pose(adducted_beyond_limits());
        for blend in [Blend::LogEuclidean, Blend::Linear] {
            if blend == Blend::Linear {
                runtime.set_strain_source(Box::new(linear.clone()));
            }
            let t = Instant::now();
            let frame = runtime.step()?;
            let s = frame.stats;
            rows.push(Row {
                case: "level-0 hand, one runtime step past the limits (fingers adducted 30°, hyperextended 30°)".into(),
                method: format!(
                    "{}{}",
                    blend_name(blend),
                    if blend == Blend::Linear {
                        ", from the log solution"
                    } else {
                        ""
                    }
                ),
                inverted: format!("{}", s.inverted_tets),
                ratio: format!("{:.3}", s.max_strain_ratio),
                converged: converged(&frame.report),
                measure: format!(
                    "{} joints clamped, {} strains clamped, energy {:.4e} J",
                    s.clamped_joints, s.clamped_strains, s.energy
                ),
                seconds: t.elapsed().as_secs_f64(),
            });
        }
    }
    Ok(())
}

fn jumps(rows: &mut Vec<Row>, hand: bool) -> Result<(), Box<dyn std::error::Error>> {
    let scene = HingeJoint::default();
    let t = Instant::now();
    let reference = scene.run(9, JumpMethod::RUNTIME)?;
    let reference_seconds = t.elapsed().as_secs_f64();
    let case = format!(
        "joint flexed 90° in one frame (bar of {} tets, ν = {})",
        reference.n_tets, scene.poisson
    );
    for (method, frames) in [
        (
            JumpMethod {
                line_search: false,
                carry: false,
            },
            1,
        ),
        (
            JumpMethod {
                line_search: false,
                carry: true,
            },
            1,
        ),
        (
            JumpMethod {
                line_search: true,
                carry: false,
            },
            1,
        ),
        (JumpMethod::RUNTIME, 1),
        (JumpMethod::RUNTIME, 9),
    ] {
        let t = Instant::now();
        let o = if frames == 9 {
            reference.clone()
        } else {
            scene.run(frames, method)?
        };
        let seconds = if frames == 9 {
            reference_seconds
        } else {
            t.elapsed().as_secs_f64()
        };
        let far = o
            .positions
            .iter()
            .zip(&reference.positions)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        rows.push(Row {
            case: case.clone(),
            method: format!(
                "{}{}{}",
                method.name(),
                if method == JumpMethod::RUNTIME && frames == 1 {
                    " (ours)"
                } else {
                    ""
                },
                if frames > 1 {
                    format!(", {frames} frames (reference)")
                } else {
                    String::new()
                }
            ),
            inverted: format!("{} / {}", o.max_inverted, o.inverted_end),
            ratio: "1.000".into(),
            converged: format!("{} ({} it)", if o.converged { "yes" } else { "**no**" }, o.iterations),
            measure: match &o.failed {
                Some(e) => format!("failed: {e}"),
                None => format!(
                    "energy {:.4e} J ({:+.2e} vs reference), {:.2e} m from the reference",
                    o.energy,
                    o.energy / reference.energy - 1.0,
                    far
                ),
            },
            seconds,
        });
    }
    if hand {
        let model = handsim::groundtruth::shipped_model(0)?;
        let mcp = |degrees: f64, fingers: &[Digit]| {
            let mut p = Pose::default();
            for &d in fingers {
                p.set(Dof::McpFlexion(d), degrees.to_radians());
            }
            p
        };
        for (name, pose, frames) in [
            ("all MCPs 45°", mcp(45.0, &Digit::FINGERS), 1),
            ("index MCP 90°", mcp(90.0, &[Digit::Index]), 1),
            ("index MCP 90°", mcp(90.0, &[Digit::Index]), 6),
            ("all MCPs 90°", mcp(90.0, &Digit::FINGERS), 1),
            ("all MCPs 90°", mcp(90.0, &Digit::FINGERS), 6),
        ] {
            let mut runtime = Runtime::new(model.clone(), RuntimeSettings::default())?;
            let t = Instant::now();
            let mut iterations = 0;
            let mut all_converged = true;
            let mut max_inverted = 0;
            for f in 1..=frames {
                runtime.set_pose(Pose::lerp(&Pose::default(), &pose, f as f64 / frames as f64));
                let s = runtime.step()?.stats;
                iterations += s.newton_iterations;
                all_converged &= s.converged;
                max_inverted = max_inverted.max(s.inverted_tets);
            }
            let s = runtime.frame().ok_or("no frame")?.stats;
            rows.push(Row {
                case: format!("level-0 hand, neutral → {name}"),
                method: format!(
                    "runtime (line search + carry), {frames} frame{}",
                    if frames > 1 { "s" } else { "" }
                ),
                inverted: format!("{max_inverted} / {}", s.inverted_tets),
                ratio: format!("{:.3}", s.max_strain_ratio),
                converged: format!("{} ({iterations} it)", if all_converged { "yes" } else { "**no**" }),
                measure: format!("energy {:.4e} J, final residual {:.1e}", s.energy, s.residual),
                seconds: t.elapsed().as_secs_f64(),
            });
        }
    }
    Ok(())
}

fn inversion(rows: &mut Vec<Row>) -> Result<(), Box<dyn std::error::Error>> {
    let scene = InversionScene::default();
    for start in InvertedStart::ALL {
        for kind in [MaterialKind::StVenantKirchhoff, MaterialKind::StableNeoHookean] {
            let t = Instant::now();
            let o = scene.run(start, kind)?;
            rows.push(Row {
                case: format!("inversion: {}", start.name()),
                method: match kind {
                    MaterialKind::StVenantKirchhoff => "St. Venant–Kirchhoff".into(),
                    MaterialKind::StableNeoHookean => "stable neo-Hookean (ours)".into(),
                },
                inverted: format!("{} → {} of {}", o.inverted_start, o.inverted_end, o.n_tets),
                ratio: "1.000".into(),
                converged: converged(&o.report),
                measure: format!("smallest det F {:.3}", o.min_volume_ratio),
                seconds: t.elapsed().as_secs_f64(),
            });
        }
    }
    Ok(())
}

fn fit_converged(c: Option<(bool, usize)>, unit: &str) -> String {
    match c {
        Some((ok, n)) => format!("{} ({n} {unit})", if ok { "yes" } else { "**no**" }),
        None => "—".into(),
    }
}

fn ratio(r: f64) -> String {
    if r.is_finite() {
        format!("{r:.3}")
    } else {
        "**∞** (not SPD)".into()
    }
}

fn bent_bar(rows: &mut Vec<Row>) -> Result<(), Box<dyn std::error::Error>> {
    for degrees in [90.0f64, 180.0] {
        let scene = BentBar {
            angle: degrees.to_radians(),
            ..BentBar::default()
        };
        let t = Instant::now();
        let setup = scene.setup()?;
        let setup_seconds = t.elapsed().as_secs_f64();
        let n = setup.grid.mesh.n_tets();
        let case = format!("fit to the bar bent {degrees}° ({n} tets; stretches 0.7–1.3 needed)");
        for geometric in [true, false] {
            let o = if geometric {
                scene.geometric(&setup)?
            } else {
                scene.ours(&setup)?
            };
            rows.push(Row {
                case: case.clone(),
                method: if geometric {
                    format!(
                        "geometric, Eq. 7 (‖L F‖² + α E_MI, α = {:.0e}/m², polar strains)",
                        scene.geometric.alpha
                    )
                } else {
                    "plastic-strain fit (ours)".into()
                },
                inverted: format!("{} of {n}", o.inverted_tets),
                ratio: ratio(o.range.max_ratio),
                converged: if geometric {
                    format!("— ({} linear solves)", scene.geometric.iterations)
                } else {
                    fit_converged(o.converged, "correspondence updates")
                },
                measure: format!(
                    "strain eigenvalues in [{:.3}, {:.3}], {} tets outside [1/2, 2]; surface error mean {:.3} mm",
                    o.range.min,
                    o.range.max,
                    o.range.outside_half_to_two,
                    1e3 * o.error.0.mean
                ),
                seconds: o.seconds + setup_seconds,
            });
        }
    }
    Ok(())
}

fn sparse_markers(rows: &mut Vec<Row>) -> Result<(), Box<dyn std::error::Error>> {
    let scene = SparseMarkers::default();
    let t = Instant::now();
    let setup = scene.setup()?;
    let setup_seconds = t.elapsed().as_secs_f64();
    let case = format!(
        "spindle muscle, {} sparse markers on its scan ({} tets)",
        setup.markers.len(),
        setup.grid.mesh.n_tets()
    );
    let mut row = |method: String, o: &MarkerOutcome, unit: &str| {
        rows.push(Row {
            case: case.clone(),
            method,
            inverted: format!("{}", o.inverted_tets),
            ratio: format!("{:.3}", o.max_ratio),
            converged: fit_converged(o.converged, unit),
            measure: format!(
                "markers missed by up to {:.3} mm; roughness {:.3} mm near them, {:.3} mm elsewhere; scan error away from them up to {:.3} mm (mean {:.3} mm)",
                1e3 * o.marker_miss,
                1e3 * o.roughness.0,
                1e3 * o.roughness.1,
                1e3 * o.far_error,
                1e3 * o.error.mean
            ),
            seconds: o.seconds + setup_seconds,
        });
    };
    row("neighbours' blend s̄ alone (the start)".into(), &scene.blend(&setup), "");
    for (alpha, gamma) in [(100.0, 1.0), (0.01, 1.0)] {
        let o = scene.eq5(&setup, alpha, gamma)?;
        let sign = if alpha > gamma { ">" } else { "<" };
        row(format!("Eq. 5, α = {alpha} {sign} γ = {gamma}"), &o, "steps");
    }
    row(
        "dense per-pose fit (ours; interpolated in pose space)".into(),
        &scene.ours(&setup)?,
        "correspondence updates",
    );
    Ok(())
}
