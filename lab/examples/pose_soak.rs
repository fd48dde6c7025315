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
//! - `--csv FILE`: one row per frame;
//! - `--self-contact C`, `--max-substeps N`: the runtime's settings of those names.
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
    /// The skin's self-contact stiffness (BodySettings::self_contact; default the runtime's).
    #[arg(long)]
    self_contact: Option<f64>,
    /// RuntimeSettings::max_substeps (default the runtime's).
    #[arg(long)]
    max_substeps: Option<usize>,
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
    let motion = Motion::new(keyframes, Interpolation::Linear)?;
    let frames = motion.frame_count(fps, std::path::Path::new("the soak"))?;
    let model = HandModel::load(&args.model)?;
    let mut settings = RuntimeSettings {
        fps,
        ..RuntimeSettings::default()
    };
    if let Some(c) = args.self_contact {
        settings.body.self_contact = c;
    }
    if let Some(n) = args.max_substeps {
        settings.max_substeps = n;
    }
    let mut runtime = Runtime::new(model, settings)?;
    runtime.play(motion);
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
    let mut csv = match &args.csv {
        Some(p) => {
            let mut f = std::io::BufWriter::new(std::fs::File::create(p)?);
            writeln!(f, "frame,pose,step_ms,newton,substeps,inverted_tets,converged,residual")?;
            Some(f)
        }
        None => None,
    };
    println!("frame  pose  step_ms  newton  substeps  inverted  converged");
    let mut steps = Vec::with_capacity(frames);
    let (mut inverted_frames, mut failed, mut substeps, mut max_substeps) = (0, 0, 0, 0);
    for f in 0..frames {
        let s = runtime.step()?.stats;
        let pose = (f as f64 / fps / apart).floor() as usize;
        steps.push(s.seconds.total);
        inverted_frames += usize::from(s.inverted_tets > 0);
        failed += usize::from(!s.converged);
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
        if let Some(w) = csv.as_mut() {
            writeln!(
                w,
                "{f},{pose},{:.3},{},{},{},{},{:e}",
                s.seconds.total * 1e3,
                s.newton_iterations,
                s.substeps,
                s.inverted_tets,
                s.converged,
                s.residual
            )?;
        }
    }
    steps.sort_by(f64::total_cmp);
    println!(
        "total: {frames} frames, {inverted_frames} with inverted tets, {failed} failed, {substeps} pose substeps (at most {max_substeps} in a frame); step median {:.1} ms, max {:.1} ms",
        steps[(steps.len() - 1) / 2] * 1e3,
        steps[steps.len() - 1] * 1e3
    );
    Ok(())
}
