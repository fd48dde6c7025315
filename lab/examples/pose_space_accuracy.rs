//! The accuracy harness of the pose space: at the held-out
//! validation poses, how far the runtime's organ surfaces lie from the
//! ground-truth scans, for log-Euclidean and linear interpolation of the
//! per-pose strains, and for the ground truth itself evaluated on the runtime
//! mesh (what is left is the level of detail's error).
//!
//! For every validation pose ([`validation_poses`]) it simulates the scan on
//! the finer level of detail ([`simulate_scan`] with the hidden
//! [`GroundTruthField`]), then drives the runtime model (`assets/hand`, or
//! `--lod L` generated) from the neutral pose to that pose along the same
//! path with each strain source, and prints per pose and source the
//! symmetric surface error ([`handsim::groundtruth::surface_error`]) of the skin
//! (the envelope's surface more than 1 mm from the bones at rest),
//! of the muscles and of the tendons (mean and max, mm), the Newton
//! iterations and the median step time, then the means over the poses. The
//! first row compares the two levels' rest surfaces (the meshing floor).
//!
//! Run: `cargo run --release -p handsim-lab --example pose_space_accuracy [-- OPTIONS]`
//! (about ten minutes on 2 cores): `--scan-lod L` (default 1), `--frames N`
//! (default 6), `--poses a,b` (default all), `--examples` (the example poses
//! instead: the runtime must reproduce them), `--csv FILE` (every organ's
//! errors), `--scans DIR` (read the scans from a scan folder, e.g. the cache
//! of `handsim fit`, instead of simulating them), `--worst N` (the skin
//! points farthest from the other surface, and how far each is from moving
//! rigidly with its nearest bone), `--scan-envelope` (the runtime's envelope
//! meshed as the scans', the ground-truth strains only). The summary gives
//! the skin's mean, 99th percentile and max.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use clap::Parser;
use handsim::groundtruth::{
    GroundTruthField, GroundTruthSettings, OrganError, ScanFolder, ScanSettings, ScannedOrgan, example_poses,
    organ_errors, rest_surfaces, runtime_surfaces, simulate_scan, skin_only, validation_poses,
};
use handsim::model::HandModel;
use handsim::model::anatomy::OrganKind;
use handsim::posespace::{Blend, HandPoseSpace, HandPoseSpaceSettings, InterpolationSettings, StrainSource};
use handsim::runtime::RuntimeSettings;

#[derive(Parser)]
#[command(about = "Runtime surfaces against the ground-truth scans at the held-out poses")]
struct Args {
    /// Level of detail of the scans.
    #[arg(long, default_value_t = 1)]
    scan_lod: u8,
    /// Runtime hand asset folder.
    #[arg(long, default_value = "assets/hand", conflicts_with = "lod")]
    model: PathBuf,
    /// Generate the runtime model at this level of detail instead.
    #[arg(long)]
    lod: Option<u8>,
    /// Frames from the neutral pose to each pose (scan and runtime).
    #[arg(long, default_value_t = 6)]
    frames: usize,
    /// Comma-separated pose names (default: all).
    #[arg(long, value_delimiter = ',')]
    poses: Vec<String>,
    /// Measure at the example poses instead of the validation poses.
    #[arg(long)]
    examples: bool,
    /// Write every organ's errors to this CSV file.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Read the scans from this scan folder (`handsim scans`, or the cache of
    /// `handsim fit`) instead of simulating them; pass the `--frames` they were made with.
    #[arg(long)]
    scans: Option<PathBuf>,
    /// Print the N skin points farthest from the other surface (each side),
    /// with where they are at rest and the nearest bone there.
    #[arg(long, default_value_t = 0)]
    worst: usize,
    /// Give the runtime the scans' own envelope mesh (the other organs at
    /// `--lod`, default 0) and only the ground-truth strains: how much of the
    /// skin's error the envelope's meshing makes.
    #[arg(long)]
    scan_envelope: bool,
    /// Skin self-contact stiffness, a multiple of the envelope's μ h̄
    /// (`BodySettings::self_contact`; 0: off; default: the body's).
    #[arg(long)]
    self_contact: Option<f64>,
}

/// Prints the `n` vertices of `sim` (skin, runtime) and of `scan` (skin, scan)
/// farthest from the other surface, located by their rest positions
/// (`rest_sim`, `rest_scan`: the same surfaces at rest, same vertex order).
fn print_worst(
    n: usize,
    model: &HandModel,
    pose: &handsim::skeleton::Pose,
    (sim, rest_sim): (&handsim::model::TriSurface, &handsim::model::TriSurface),
    (scan, rest_scan): (&handsim::model::TriSurface, &handsim::model::TriSurface),
) {
    use handsim::geometry::TargetSurface;
    use handsim::mesher::sdf::Sdf;
    let rest = model.skeleton.forward_kinematics(&handsim::skeleton::Pose::default());
    let posed = model.skeleton.forward_kinematics(pose);
    let bones: Vec<_> = model
        .skeleton
        .bones
        .iter()
        .map(|b| {
            (
                b.name.clone(),
                handsim::model::bone_shape::bone_sdf(b, &rest[b.id.0 as usize]),
            )
        })
        .collect();
    for (label, from, at_rest, to) in [("runtime", sim, rest_sim, scan), ("scan", scan, rest_scan, sim)] {
        let target = TargetSurface::new(to.clone());
        let closest = target.closest_all(&from.vertices);
        let mut d: Vec<(f64, usize)> = closest.iter().enumerate().map(|(i, c)| (c.distance, i)).collect();
        d.sort_by(|a, b| b.0.total_cmp(&a.0));
        for &(dist, i) in d.iter().take(n) {
            let p = at_rest.vertices[i];
            let (b, bone, bd) = bones
                .iter()
                .enumerate()
                .map(|(b, (name, sdf))| (b, name.as_str(), sdf.distance(&p)))
                .min_by(|a, b| a.2.total_cmp(&b.2))
                .unwrap_or((0, "-", 0.0));
            // where the point would be if it moved rigidly with that bone
            let rigid = posed[b] * rest[b].inverse() * nalgebra::Point3::from(p);
            let (x, c) = (from.vertices[i], &closest[i]);
            // the same material point on the other surface (both skins are the
            // level-1 boundary when the runtime draws its render surface)
            let same = if to.vertices.len() == from.vertices.len() {
                let y = to.vertices[i];
                format!(
                    "; the same point there at ({:6.1}, {:6.1}, {:6.1}), {:.2} mm away, {:.2} mm from rigid",
                    1e3 * y.x,
                    1e3 * y.y,
                    1e3 * y.z,
                    1e3 * (x - y).norm(),
                    1e3 * (y - rigid.coords).norm()
                )
            } else {
                String::new()
            };
            println!(
                "    {label:7} vertex {i:6} {:6.2} mm; at rest ({:7.1}, {:7.1}, {:7.1}) mm, {:5.1} mm from {bone}; posed ({:6.1}, {:6.1}, {:6.1}), {:.2} mm from rigid with the bone, {:+.2} along the other's normal{same}",
                1e3 * dist,
                1e3 * p.x,
                1e3 * p.y,
                1e3 * p.z,
                1e3 * bd,
                1e3 * x.x,
                1e3 * x.y,
                1e3 * x.z,
                1e3 * (x - rigid.coords).norm(),
                (x - c.point).normalize().dot(&c.normal)
            );
        }
    }
}

/// Mean of the means, max of the maxima and max of the 99th percentiles
/// over the organs of a kind, mm.
fn summarize(errors: &[OrganError], kinds: &[(String, OrganKind)], kind: OrganKind) -> (f64, f64, f64) {
    let of_kind: Vec<&OrganError> = errors
        .iter()
        .filter(|e| kinds.iter().any(|(n, k)| *n == e.name && *k == kind))
        .collect();
    let n = of_kind.len().max(1) as f64;
    (
        1e3 * of_kind.iter().map(|e| e.error.mean).sum::<f64>() / n,
        1e3 * of_kind.iter().map(|e| e.error.max).fold(0.0, f64::max),
        1e3 * of_kind.iter().map(|e| e.error.p99).fold(0.0, f64::max),
    )
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s.get(s.len() / 2).copied().unwrap_or(0.0)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let t = Instant::now();
    let fine = handsim::procedural::generate_hand(args.scan_lod)?;
    let model = match args.lod {
        _ if args.scan_envelope => {
            let mut m = handsim::procedural::generate_hand(args.lod.unwrap_or(0))?;
            for organ in m.organs.iter_mut().filter(|o| o.kind == OrganKind::Envelope) {
                if let Some(f) = fine.organ(&organ.name) {
                    *organ = f.clone();
                }
            }
            m
        }
        Some(l) => handsim::groundtruth::shipped_model(l)?,
        None => HandModel::load(&args.model)?,
    };
    let scan_folder = args.scans.as_deref().map(ScanFolder::load).transpose()?;
    if let Some(f) = &scan_folder
        && (f.index.level_of_detail != args.scan_lod || f.index.frames != args.frames)
    {
        return Err(format!(
            "--scans holds level-{} scans with {} frames: pass --scan-lod {} --frames {}",
            f.index.level_of_detail, f.index.frames, f.index.level_of_detail, f.index.frames
        )
        .into());
    }
    let gt_settings = GroundTruthSettings::default();
    let fine_field = GroundTruthField::new(&fine, &gt_settings)?;
    let runtime_tets: usize = model.organs.iter().map(|o| o.mesh.n_tets()).sum();
    let fine_tets: usize = fine.organs.iter().map(|o| o.mesh.n_tets()).sum();
    println!(
        "runtime model: {runtime_tets} tets; scans: level {} ({fine_tets} tets); {} frames from neutral; set up in {:.1} s",
        args.scan_lod,
        args.frames,
        t.elapsed().as_secs_f64()
    );
    let kinds: Vec<(String, OrganKind)> = model.organs.iter().map(|o| (o.name.clone(), o.kind)).collect();
    // the skin: the envelope's surface away from the bones
    let skin_margin = 1e-3;
    let poses: Vec<_> = if args.examples {
        example_poses()
    } else {
        validation_poses()
    }
    .into_iter()
    .filter(|p| args.poses.is_empty() || args.poses.contains(&p.name))
    .collect();
    if poses.is_empty() {
        return Err(format!("no pose named {:?}", args.poses).into());
    }
    let mut settings = RuntimeSettings::default();
    if let Some(c) = args.self_contact {
        settings.body.self_contact = c;
    }
    let scan_settings = ScanSettings {
        frames: args.frames,
        ..Default::default()
    };
    let pose_space = |blend| -> Result<Box<dyn StrainSource>, Box<dyn std::error::Error>> {
        let s = HandPoseSpaceSettings {
            interpolation: InterpolationSettings {
                blend,
                ..Default::default()
            },
            ..Default::default()
        };
        Ok(Box::new(HandPoseSpace::new(&model, &s)?))
    };
    let mut csv = match &args.csv {
        Some(p) => {
            let mut f = std::io::BufWriter::new(std::fs::File::create(p)?);
            writeln!(f, "pose,source,organ,kind,mean_mm,max_mm")?;
            Some(f)
        }
        None => None,
    };
    println!(
        "{:18} {:14} {:>17} {:>17} {:>17} {:>6} {:>9} {:>5}",
        "pose", "strains", "skin mean/max mm", "muscle mean/max", "tendon mean/max", "its", "median ms", "inv"
    );
    let row = |pose: &str, source: &str, errors: &[OrganError], its: usize, ms: f64, inverted: usize| {
        let (s, m, t) = (
            summarize(errors, &kinds, OrganKind::Envelope),
            summarize(errors, &kinds, OrganKind::Muscle),
            summarize(errors, &kinds, OrganKind::Tendon),
        );
        println!(
            "{pose:18} {source:14} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {its:>6} {ms:>9.0} {inverted:>5}",
            s.0, s.1, m.0, m.1, t.0, t.1
        );
        (s, m, t)
    };
    let (mut rest_model, mut rest_fine) = (rest_surfaces(&model), rest_surfaces(&fine));
    skin_only(&mut rest_model, &model, skin_margin);
    skin_only(&mut rest_fine, &fine, skin_margin);
    let rest = organ_errors(&rest_model, &rest_fine);
    row("(rest, meshing)", "-", &rest, 0, 0.0, 0);
    println!(
        "  (rest, meshing) skin 99th percentile {:.3} mm",
        summarize(&rest, &kinds, OrganKind::Envelope).2
    );
    let sources = ["log-Euclidean", "linear", "ground truth"];
    // per source: sums of skin mean, max of skin max
    let mut totals = vec![(0.0, 0.0f64, 0.0, 0.0f64); sources.len()];
    // per source: largest skin 99th percentile
    let mut skin_p99 = vec![0.0f64; sources.len()];
    for pose in &poses {
        let (mut scan, converged, residual, inverted) = match &scan_folder {
            Some(folder) => {
                let e = folder
                    .entry(&pose.name)
                    .ok_or(format!("no scan of '{}' in --scans", pose.name))?;
                (
                    folder.read_pose(&pose.name)?.1,
                    e.converged,
                    e.residual_inf,
                    e.inverted_tets,
                )
            }
            None => {
                let (scan, r) = simulate_scan(&fine, &fine_field, pose, &scan_settings)?;
                (scan, r.converged, r.residual_inf, r.inverted_tets)
            }
        };
        skin_only(&mut scan, &fine, skin_margin);
        if !converged || inverted > 0 {
            println!(
                "  warning: the scan of {} did not converge cleanly (residual {residual:.2e} N, {inverted} inverted tets)",
                pose.name
            );
        }
        for (i, name) in sources.iter().enumerate() {
            // the scans' envelope has no fitted strains: the ground truth only
            if args.scan_envelope && i < 2 {
                continue;
            }
            let source: Box<dyn StrainSource> = match i {
                0 => pose_space(Blend::LogEuclidean)?,
                1 => pose_space(Blend::Linear)?,
                _ => Box::new(GroundTruthField::new(&model, &gt_settings)?),
            };
            let (mut surfaces, run): (Vec<ScannedOrgan>, _) =
                runtime_surfaces(&model, source, pose, args.frames, &settings)?;
            skin_only(&mut surfaces, &model, skin_margin);
            let errors = organ_errors(&surfaces, &scan);
            if args.worst > 0 && i == 0 {
                let e = model.organs.iter().position(|o| o.kind == OrganKind::Envelope);
                if let Some(e) = e {
                    let f = fine
                        .organs
                        .iter()
                        .position(|o| o.name == model.organs[e].name)
                        .unwrap_or(e);
                    print_worst(
                        args.worst,
                        &model,
                        &pose.pose,
                        (&surfaces[e].surface, &rest_model[e].surface),
                        (&scan[f].surface, &rest_fine[f].surface),
                    );
                }
            }
            let (skin, muscle, _) = row(
                &pose.name,
                name,
                &errors,
                run.newton_iterations,
                1e3 * median(&run.step_seconds),
                run.inverted_tets,
            );
            totals[i].0 += skin.0;
            totals[i].1 = totals[i].1.max(skin.1);
            totals[i].2 += muscle.0;
            totals[i].3 = totals[i].3.max(muscle.1);
            skin_p99[i] = skin_p99[i].max(skin.2);
            if let Some(f) = csv.as_mut() {
                for e in &errors {
                    let kind = kinds.iter().find(|(n, _)| *n == e.name).map(|(_, k)| *k);
                    writeln!(
                        f,
                        "{},{name},{},{kind:?},{:.4},{:.4}",
                        pose.name,
                        e.name,
                        1e3 * e.error.mean,
                        1e3 * e.error.max
                    )?;
                }
            }
        }
    }
    println!(
        "over {} poses (mean of the skin means, max of the skin maxima and 99th percentiles; same for the muscles):",
        poses.len()
    );
    for (i, ((name, t), q)) in sources.iter().zip(&totals).zip(&skin_p99).enumerate() {
        if args.scan_envelope && i < 2 {
            continue;
        }
        let n = poses.len() as f64;
        println!(
            "  {name:14} skin mean {:.3} mm, 99th percentile {q:.3} mm, max {:.3} mm; muscles mean {:.3} mm, max {:.3} mm",
            t.0 / n,
            t.1,
            t.2 / n,
            t.3
        );
    }
    println!("total {:.0} s", t.elapsed().as_secs_f64());
    Ok(())
}
