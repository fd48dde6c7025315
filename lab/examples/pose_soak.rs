//! Random poses soak: does the tissue stay valid on any pose inside the
//! joint limits, reached from any other?
//!
//! Run: `cargo run --release -p handsim-lab --example pose_soak [-- OPTIONS]`
//! - `--poses N` (default 100): random poses, each joint uniform within
//!   `--spread S` (default 1.2) times its half range around the middle of its
//!   range (so past the limits at times: the runtime clamps them);
//! - `--apart SECONDS` (default 0.1): the poses' spacing in time at 30 fps
//!   (the motion interpolates between them); `--jumps`: one pose per frame
//!   (every frame a jump to an unrelated pose);
//! - `--seed K` (default 1); `--model DIR` (default `assets/hand`);
//! - `--motion FILE`: play this motion file (CSV or JSON; `demo`: the
//!   built-in demo) instead of the random poses, with the same report;
//! - `--csv FILE`: one row per frame, with the pose it reached (degrees);
//! - `--self-contact C`, `--under-skin C`, `--sheath-fat MM`,
//!   `--max-substeps N`: the runtime's settings of those names;
//! - `--where-inverted`: each inverted tet of a failed frame, its organ,
//!   centroid, nearest bone axis and rest volume, and what holds each of its
//!   corners (bone pins, sheath springs, ties, contact planes; "free");
//! - `--isolate` (not with `--motion`): after the soak, which joints make each failed pose fail:
//!   from a fresh runtime, a ramp of `--ramp N` frames (default 10) from the
//!   neutral pose to the failed pose, then to it with one joint at a time
//!   held at its neutral angle (the ramps' inverted tets, per joint).
//!
//! Prints per frame the pose index, the step time, the Newton iterations, the
//! pose substeps the runtime took (`StepStats::substeps`), the inverted tets
//! and whether the frame failed; at the end the totals: frames, frames with
//! inverted tets, not converged, substeps, and the median and max step time.

use std::io::Write;
use std::path::PathBuf;

use clap::Parser;
use handsim::model::HandModel;
use handsim::runtime::{Interpolation, Keyframe, Motion, Runtime, RuntimeSettings};
use handsim::skeleton::{Dof, Pose};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[derive(Parser)]
struct Args {
    #[arg(long, default_value_t = 100)]
    poses: usize,
    #[arg(long, default_value_t = 1.2)]
    spread: f64,
    #[arg(long, default_value_t = 0.1)]
    apart: f64,
    #[arg(long)]
    jumps: bool,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long, default_value = "assets/hand")]
    model: PathBuf,
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Play this motion file (CSV or JSON keyframes) instead of random poses.
    #[arg(long)]
    motion: Option<PathBuf>,
    /// The skin's self-contact stiffness (BodySettings::self_contact; default the runtime's).
    #[arg(long)]
    self_contact: Option<f64>,
    /// The skin–tendon contact stiffness (BodySettings::under_skin; default the runtime's).
    #[arg(long)]
    under_skin: Option<f64>,
    /// How far around a tendon the fat follows its sheath, mm
    /// (BodySettings::sheath_fat; default the runtime's).
    #[arg(long)]
    sheath_fat: Option<f64>,
    /// RuntimeSettings::max_substeps (default the runtime's).
    #[arg(long)]
    max_substeps: Option<usize>,
    /// For every inverted tet of a failed frame, print its organ, its
    /// centroid (hand frame, mm) and the nearest bone axis with the distance.
    #[arg(long)]
    where_inverted: bool,
    /// After the soak, ramp from the neutral pose to each failed pose, and to
    /// it with one joint at a time at neutral: which joints make it fail.
    #[arg(long, conflicts_with = "motion")]
    isolate: bool,
    /// Frames of each `--isolate` ramp.
    #[arg(long, default_value_t = 10)]
    ramp: usize,
}

/// Each inverted tet's organ, centroid (mm) and nearest bone axis (name, mm).
fn inverted_tets(runtime: &Runtime) -> Vec<String> {
    let (x, mesh) = (runtime.positions(), &runtime.body_state().problem.mesh);
    let bones = &runtime.model().skeleton.bones;
    let Some(frame) = runtime.frame() else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for organ in &runtime.body().organs {
        for t in &mesh.tets[organ.tets.clone()] {
            if handsim::fem::mesh::signed_volume(x, t) > 0.0 {
                continue;
            }
            let c = t.iter().map(|&v| x[v as usize]).sum::<nalgebra::Vector3<f64>>() / 4.0;
            let c = glam::DVec3::new(c.x, c.y, c.z);
            let (name, d) = bones
                .iter()
                .zip(&frame.bones)
                .map(|(b, tf)| {
                    let (p0, p1) = (
                        tf.translation,
                        tf.transform_point3(glam::DVec3::new(0.0, b.length, 0.0)),
                    );
                    let axis = p1 - p0;
                    let s = ((c - p0).dot(axis) / axis.length_squared().max(1e-12)).clamp(0.0, 1.0);
                    (b.name.as_str(), (c - (p0 + axis * s)).length())
                })
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap_or(("-", 0.0));
            out.push(format!(
                "{} tet at ({:.1}, {:.1}, {:.1}) mm, {:.1} mm from the {name} axis; rest volume {:.2} mm³",
                organ.name,
                c.x * 1e3,
                c.y * 1e3,
                c.z * 1e3,
                d * 1e3,
                handsim::fem::mesh::signed_volume(&mesh.vertices, t) * 1e9
            ));
            // what holds each corner: the springs on it that are on
            for &v in t {
                let atts = &runtime.body_state().problem.attachments.attachments;
                let on: Vec<String> = atts
                    .iter()
                    .filter(|a| a.stiffness > 0.0 && a.vertices[..a.len as usize].contains(&v))
                    .map(|a| {
                        let kind = match (a.normal.is_some(), a.slide.is_some(), a.len) {
                            (true, _, _) => "contact",
                            (false, true, _) => "sheath",
                            (false, false, 1) => "pin",
                            (false, false, 4) => "embedded point",
                            (false, false, _) => "tie",
                        };
                        format!("{kind} k {:.0}", a.stiffness)
                    })
                    .collect();
                let (r, p) = (mesh.vertices[v as usize], x[v as usize]);
                out.push(format!(
                    "    corner {v}: rest ({:.1}, {:.1}, {:.1}) moved {:.1} mm; {}",
                    r.x * 1e3,
                    r.y * 1e3,
                    r.z * 1e3,
                    (p - r).norm() * 1e3,
                    if on.is_empty() {
                        "free".to_string()
                    } else {
                        on.join(", ")
                    }
                ));
            }
        }
    }
    out
}

/// A random pose: every joint uniform within `spread` half ranges of its middle.
fn random_pose(rng: &mut ChaCha8Rng, spread: f64) -> Pose {
    let mut pose = Pose::default();
    for dof in Dof::ALL {
        let (lo, hi) = dof.limits();
        let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
        pose.set(dof, mid + spread * half * rng.random_range(-1.0..=1.0));
    }
    pose
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let fps = 30.0;
    let apart = if args.jumps { 1.0 / fps } else { args.apart };
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let mut keyframes = vec![Keyframe {
        time: 0.0,
        pose: Pose::default(),
    }];
    for k in 1..=args.poses {
        keyframes.push(Keyframe {
            time: k as f64 * apart,
            pose: random_pose(&mut rng, args.spread),
        });
    }
    let poses: Vec<Pose> = keyframes.iter().map(|k| k.pose).collect();
    let (motion, source) = match &args.motion {
        Some(path) if path.as_os_str() == "demo" => (Motion::demo(), "the demo".to_string()),
        Some(path) => (Motion::load(path)?, path.display().to_string()),
        None => (Motion::new(keyframes, Interpolation::Linear)?, "the soak".to_string()),
    };
    let frames = motion.frame_count(fps, std::path::Path::new(&source))?;
    let model = HandModel::load(&args.model)?;
    let mut settings = RuntimeSettings {
        fps,
        ..RuntimeSettings::default()
    };
    if let Some(c) = args.self_contact {
        settings.body.self_contact = c;
    }
    if let Some(c) = args.under_skin {
        settings.body.under_skin = c;
    }
    if let Some(mm) = args.sheath_fat {
        settings.body.sheath_fat = mm * 1e-3;
    }
    if let Some(n) = args.max_substeps {
        settings.max_substeps = n;
    }
    let mut runtime = Runtime::new(model.clone(), settings.clone())?;
    runtime.play(motion);
    if args.motion.is_some() {
        println!(
            "{source}: {frames} frames at {fps} fps on {} tets",
            runtime.body_state().problem.mesh.n_tets()
        );
    } else {
        println!(
            "{} random poses (seed {}, spread {} half ranges), {}, {frames} frames at {fps} fps on {} tets",
            args.poses,
            args.seed,
            args.spread,
            if args.jumps {
                "one frame apart (jumps)".to_string()
            } else {
                format!("{apart} s apart")
            },
            runtime.body_state().problem.mesh.n_tets()
        );
    }
    let mut csv = match &args.csv {
        Some(p) => {
            let mut f = std::io::BufWriter::new(std::fs::File::create(p)?);
            let dofs: Vec<String> = Dof::ALL.iter().map(|d| format!("{}_deg", d.name())).collect();
            writeln!(
                f,
                "frame,pose,step_ms,newton,substeps,inverted_tets,converged,residual,{}",
                dofs.join(",")
            )?;
            Some(f)
        }
        None => None,
    };
    println!("frame  pose  step_ms  newton  substeps  inverted  converged");
    let mut steps = Vec::with_capacity(frames);
    let mut failed_poses = Vec::new();
    let (mut inverted_frames, mut failed, mut substeps, mut max_substeps) = (0, 0, 0, 0);
    for f in 0..frames {
        let s = runtime.step()?.stats;
        let pose = (f as f64 / fps / apart).floor() as usize;
        steps.push(s.seconds.total);
        inverted_frames += usize::from(s.inverted_tets > 0);
        failed += usize::from(!s.converged);
        if !s.converged && failed_poses.last() != Some(&pose) {
            failed_poses.push(pose);
        }
        substeps += s.substeps;
        max_substeps = max_substeps.max(s.substeps);
        if s.inverted_tets > 0 || !s.converged || s.substeps > 1 || f % 30 == 0 {
            let organs = if s.inverted_tets > 0 {
                let inverted = runtime
                    .body()
                    .inverted_per_organ(runtime.body_state(), runtime.positions());
                let list: Vec<String> = inverted
                    .iter()
                    .filter(|(_, n)| *n > 0)
                    .map(|(o, n)| format!("{o} {n}"))
                    .collect();
                format!("  ({})", list.join(", "))
            } else {
                String::new()
            };
            println!(
                "{f:5}  {pose:4}  {:7.1}  {:6}  {:8}  {:8}  {}{organs}",
                s.seconds.total * 1e3,
                s.newton_iterations,
                s.substeps,
                s.inverted_tets,
                s.converged
            );
        }
        if args.where_inverted && s.inverted_tets > 0 {
            for line in inverted_tets(&runtime) {
                println!("         {line}");
            }
        }
        if let Some(w) = csv.as_mut() {
            let angles: Vec<String> = runtime
                .frame()
                .map(|fr| {
                    Dof::ALL
                        .iter()
                        .map(|&d| format!("{:.2}", fr.pose.get(d).to_degrees()))
                        .collect()
                })
                .unwrap_or_default();
            writeln!(
                w,
                "{f},{pose},{:.3},{},{},{},{},{:e},{}",
                s.seconds.total * 1e3,
                s.newton_iterations,
                s.substeps,
                s.inverted_tets,
                s.converged,
                s.residual,
                angles.join(",")
            )?;
        }
    }
    steps.sort_by(f64::total_cmp);
    println!(
        "total: {frames} frames, {inverted_frames} with inverted tets, {failed} failed, {substeps} pose substeps (at most {max_substeps} in a frame); step median {:.1} ms, max {:.1} ms",
        steps[(steps.len() - 1) / 2] * 1e3,
        steps[steps.len() - 1] * 1e3
    );
    if args.isolate {
        isolate(&model, &settings, &poses, &failed_poses, args.ramp)?;
    }
    Ok(())
}

/// The inverted tets at the end of a ramp of `frames` frames from the
/// neutral pose to `pose`, on a fresh runtime.
fn ramp_to(
    model: &HandModel,
    settings: &RuntimeSettings,
    pose: Pose,
    frames: usize,
) -> Result<usize, Box<dyn std::error::Error>> {
    let mut runtime = Runtime::new(model.clone(), settings.clone())?;
    let end = frames as f64 / settings.fps;
    runtime.play(Motion::new(
        vec![
            Keyframe {
                time: 0.0,
                pose: Pose::default(),
            },
            Keyframe { time: end, pose },
        ],
        Interpolation::Linear,
    )?);
    let mut inverted = 0;
    for _ in 0..=frames {
        inverted = runtime.step()?.stats.inverted_tets;
    }
    Ok(inverted)
}

/// For each failed pose: the inverted tets after a ramp to it, and after a
/// ramp to it with each joint in turn at its neutral angle (clamped into
/// its limits).
fn isolate(
    model: &HandModel,
    settings: &RuntimeSettings,
    poses: &[Pose],
    failed: &[usize],
    frames: usize,
) -> Result<(), Box<dyn std::error::Error>> {
    println!(
        "\nwhich joints make each failed pose fail ({frames}-frame ramps from the neutral pose; inverted tets at the end)"
    );
    for &p in failed {
        let Some(&pose) = poses.get(p) else { continue };
        let angles: Vec<String> = Dof::ALL
            .iter()
            .map(|&d| format!("{d:?} {:.0}", pose.get(d).to_degrees()))
            .collect();
        println!("pose {p}: {}", angles.join(", "));
        let whole = ramp_to(model, settings, pose, frames)?;
        println!("  the whole pose: {whole} inverted");
        if whole == 0 {
            continue;
        }
        let mut culprits = Vec::new();
        for d in Dof::ALL {
            let (lo, hi) = d.limits();
            let mut variant = pose;
            variant.set(d, 0.0_f64.clamp(lo, hi));
            if variant == pose {
                continue;
            }
            let n = ramp_to(model, settings, variant, frames)?;
            println!("  {d:?} at neutral: {n} inverted");
            if n == 0 {
                culprits.push(format!("{d:?}"));
            }
        }
        println!(
            "  valid with one joint at neutral: {}",
            if culprits.is_empty() {
                "none".to_string()
            } else {
                culprits.join(", ")
            }
        );
    }
    Ok(())
}
