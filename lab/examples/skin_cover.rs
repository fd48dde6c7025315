//! Does the drawn skin hold the anatomy? For every frame of the demo motion
//! and of a move from the neutral pose to each acceptance, example and
//! held-out pose, this checks the skin as it is drawn (the envelope's render
//! surface, posed as in a recording) and what lies outside it, with the
//! check `handsim check` makes at rest ([`SkinReport::posed`]):
//!
//! - the skin's topology at rest (holes and the area to cap them, boundary,
//!   non-manifold and misoriented edges, non-manifold vertices);
//! - per frame, the skin's folded triangles and its self-intersecting
//!   triangle pairs;
//! - per frame and per organ class (bones, muscles, tendons), the surface
//!   vertices farther than 0.2 mm ([`OUTSIDE_TOLERANCE`]) outside the skin
//!   and the deepest, by the exact signed distance to the skin, confirmed by
//!   the winding number where the skin intersects itself.
//!
//! It prints one row per motion (the worst frame of each figure), the
//! totals, and per organ the frames it showed through in; `--csv FILE`
//! writes every frame. `--drag` measures instead how far
//! the index finger's tip pinch drags the tissue of the middle finger, whose
//! bones do not move: the envelope vertices whose nearest bone at rest is a
//! middle-finger phalanx, their largest and mean displacement at the end of
//! the move (the simulation mesh and the drawn skin), by distance from the
//! web (the proximal phalanx's base).
//!
//! Run: `cargo run --release -p handsim-lab --example skin_cover [-- --model DIR | --lod L]
//! [--poses demo,acceptance,examples,validation] [--frames N] [--csv FILE]`.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;

use clap::Parser;
use handsim::groundtruth::{example_poses, validation_poses};
use handsim::model::HandModel;
use handsim::model::anatomy::OrganKind;
use handsim::model::skin_check::{CLASSES, OUTSIDE_TOLERANCE, SkinReport};
use handsim::runtime::{Keyframe, Motion, Runtime, RuntimeSettings};
use handsim::skeleton::{NamedPose, Pose};
use nalgebra::Vector3;

#[derive(Parser)]
#[command(about = "Whether the drawn skin is whole and holds the bones, muscles and tendons, frame by frame")]
struct Args {
    /// Hand asset folder.
    #[arg(long, default_value = "assets/hand", conflicts_with = "lod")]
    model: PathBuf,
    /// Generate the model at this level of detail instead (render surface and ground-truth pose space).
    #[arg(long)]
    lod: Option<u8>,
    /// Which motions: demo, acceptance (fist, extension, thumb opposition), examples, validation.
    #[arg(long, value_delimiter = ',', default_value = "demo,acceptance,examples,validation")]
    poses: Vec<String>,
    /// Frames from the neutral pose to each pose (30 fps).
    #[arg(long, default_value_t = 15)]
    frames: usize,
    /// Envelope vertices this far beyond a tendon's tube follow its sheath, mm
    /// (`BodySettings::sheath_fat`; default: the body's).
    #[arg(long)]
    sheath_fat: Option<f64>,
    /// Skin self-contact stiffness, as a multiple of the envelope's μ h̄
    /// (`BodySettings::self_contact`; 0: off; default: the body's).
    #[arg(long)]
    self_contact: Option<f64>,
    /// Skin–tendon contact stiffness, as a multiple of the envelope's μ h̄
    /// (`BodySettings::under_skin`; 0: off; default: the body's).
    #[arg(long)]
    under_skin: Option<f64>,
    /// Gap of the skin self-contact planes, mm (`BodySettings::self_contact_gap`).
    #[arg(long)]
    self_contact_gap: Option<f64>,
    /// Radius of a skin point's own neighbourhood along the skin, which its
    /// self-contact leaves alone, mm (`BodySettings::self_contact_exclusion`).
    #[arg(long)]
    self_contact_exclusion: Option<f64>,
    /// How far a tendon stays under the skin, mm (`BodySettings::under_skin_gap`).
    #[arg(long)]
    under_skin_gap: Option<f64>,
    /// Measure how far the tip pinch drags the middle finger's tissue instead.
    #[arg(long)]
    drag: bool,
    /// Write every frame's figures to this CSV file.
    #[arg(long)]
    csv: Option<PathBuf>,
}

/// The worst of each figure over frames, and per organ the frames it showed
/// through in.
#[derive(Clone, Debug, Default)]
struct Worst {
    folded: usize,
    intersecting: usize,
    /// Per class ([`CLASSES`]): vertices outside, deepest (m).
    outside: [(usize, f64); 3],
    /// The deepest point outside, and its depth (m).
    deepest: Option<(Vector3<f64>, f64)>,
    /// Per organ (tendon groups and muscles by name, "bones" for the
    /// skeleton): frames with a vertex outside, most vertices outside in a
    /// frame, deepest (m).
    organs: BTreeMap<String, (usize, usize, f64)>,
}

impl Worst {
    /// One frame's figures (its organs seen outside in that one frame).
    fn of(r: &SkinReport) -> Self {
        Self {
            folded: r.folded,
            intersecting: r.intersecting,
            outside: r.outside,
            deepest: r.deepest,
            organs: r
                .organs
                .iter()
                .map(|o| (o.name.clone(), (1, o.count, o.deepest)))
                .collect(),
        }
    }

    fn add(&mut self, r: &SkinReport) {
        self.merge(&Self::of(r));
    }

    fn merge(&mut self, o: &Worst) {
        self.folded = self.folded.max(o.folded);
        self.intersecting = self.intersecting.max(o.intersecting);
        if let Some((p, d)) = o.deepest
            && self.deepest.is_none_or(|(_, e)| d > e)
        {
            self.deepest = Some((p, d));
        }
        for (a, b) in self.outside.iter_mut().zip(&o.outside) {
            a.0 = a.0.max(b.0);
            a.1 = a.1.max(b.1);
        }
        for (name, &(frames, count, depth)) in &o.organs {
            let e = self.organs.entry(name.clone()).or_default();
            e.0 += frames;
            e.1 = e.1.max(count);
            e.2 = e.2.max(depth);
        }
    }
}

/// The drawn skin and what lies outside it, at the runtime's state.
fn check(runtime: &Runtime) -> Result<SkinReport, String> {
    runtime
        .skin_report()
        .ok_or_else(|| "the model has no envelope".to_string())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let model = match args.lod {
        Some(l) => handsim::groundtruth::shipped_model(l)?,
        None => HandModel::load(&args.model)?,
    };
    let mut settings = RuntimeSettings::default();
    if let Some(mm) = args.sheath_fat {
        settings.body.sheath_fat = mm * 1e-3;
    }
    if let Some(c) = args.self_contact {
        settings.body.self_contact = c;
    }
    if let Some(c) = args.under_skin {
        settings.body.under_skin = c;
    }
    if let Some(mm) = args.under_skin_gap {
        settings.body.under_skin_gap = mm * 1e-3;
    }
    if let Some(mm) = args.self_contact_exclusion {
        settings.body.self_contact_exclusion = mm * 1e-3;
    }
    if let Some(mm) = args.self_contact_gap {
        settings.body.self_contact_gap = mm * 1e-3;
    }
    if args.drag {
        return drag(&model, &settings, args.frames);
    }
    let runtime = Runtime::new(model.clone(), settings.clone())?;
    let rest = check(&runtime)?;
    println!("drawn skin at rest: {}", rest.topology);
    println!(
        "  closed 2-manifold: {}; folded triangles {}; self-intersecting pairs {}",
        rest.topology.is_closed_manifold(),
        rest.folded,
        rest.intersecting
    );
    // the motions
    let mut motions: Vec<(String, Motion, usize)> = Vec::new();
    let to = |pose: &Pose| -> Result<Motion, Box<dyn std::error::Error>> {
        let n = args.frames.max(1) as f64;
        Ok(Motion::new(
            vec![
                Keyframe {
                    time: 0.0,
                    pose: Pose::default(),
                },
                Keyframe {
                    time: n / 30.0,
                    pose: *pose,
                },
            ],
            Default::default(),
        )?)
    };
    let named =
        |list: Vec<NamedPose>, motions: &mut Vec<(String, Motion, usize)>| -> Result<(), Box<dyn std::error::Error>> {
            for p in list {
                motions.push((p.name.clone(), to(&p.pose)?, args.frames + 1));
            }
            Ok(())
        };
    for which in &args.poses {
        match which.as_str() {
            "demo" => {
                let m = Motion::demo();
                let n = m.frames(30.0);
                motions.push(("demo".into(), m, n));
            }
            "acceptance" => named(
                vec![
                    NamedPose::new("fist", Pose::fist()),
                    NamedPose::new("extension", Pose::extension()),
                    NamedPose::new("thumb_opposition", Pose::thumb_opposition()),
                ],
                &mut motions,
            )?,
            "examples" => named(example_poses(), &mut motions)?,
            "validation" => named(validation_poses(), &mut motions)?,
            other => {
                return Err(format!("unknown motion set '{other}' (demo, acceptance, examples, validation)").into());
            }
        }
    }
    let mut csv = match &args.csv {
        Some(p) => {
            let mut f = std::io::BufWriter::new(std::fs::File::create(p)?);
            writeln!(
                f,
                "motion,frame,folded,intersecting,bones_outside,bones_deepest_mm,muscles_outside,muscles_deepest_mm,tendons_outside,tendons_deepest_mm"
            )?;
            Some(f)
        }
        None => None,
    };
    println!(
        "\nper motion, the worst frame of each figure (vertices > {:.2} mm outside the skin / deepest, mm):",
        OUTSIDE_TOLERANCE * 1e3
    );
    println!(
        "| motion | frames | folded skin triangles | intersecting pairs | bones | muscles | tendons | deepest point (mm) |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let row = |name: &str, frames: usize, c: &Worst| {
        let o = |k: usize| format!("{} / {:.2}", c.outside[k].0, c.outside[k].1 * 1e3);
        let at = c.deepest.map_or("-".to_string(), |(p, _)| {
            format!("({:.1}, {:.1}, {:.1})", p.x * 1e3, p.y * 1e3, p.z * 1e3)
        });
        println!(
            "| {name} | {frames} | {} | {} | {} | {} | {} | {at} |",
            c.folded,
            c.intersecting,
            o(0),
            o(1),
            o(2)
        );
    };
    let mut total = Worst::default();
    total.add(&rest);
    row("rest", 1, &total);
    let mut frames_total = 0;
    let mut frames_bad = 0;
    // frames with: a self-intersection, an organ outside, folds above 0.1 %
    let mut frames_by = [0usize; 3];
    for (name, motion, frames) in motions {
        // each motion from the neutral pose at rest
        let mut runtime = Runtime::new(model.clone(), settings.clone())?;
        runtime.play(motion);
        let mut worst = Worst::default();
        for f in 0..frames {
            let _ = runtime.step()?;
            let c = check(&runtime)?;
            frames_bad += usize::from(!c.is_whole());
            frames_by[0] += usize::from(c.intersecting > 0);
            frames_by[1] += usize::from(c.outside.iter().any(|o| o.0 > 0));
            frames_by[2] += usize::from(c.folded as f64 > 1e-3 * c.topology.triangles as f64);
            if let Some(w) = csv.as_mut() {
                writeln!(
                    w,
                    "{name},{f},{},{},{},{:.4},{},{:.4},{},{:.4}",
                    c.folded,
                    c.intersecting,
                    c.outside[0].0,
                    c.outside[0].1 * 1e3,
                    c.outside[1].0,
                    c.outside[1].1 * 1e3,
                    c.outside[2].0,
                    c.outside[2].1 * 1e3
                )?;
            }
            worst.add(&c);
        }
        frames_total += frames;
        row(&name, frames, &worst);
        total.merge(&worst);
        std::io::stdout().flush()?;
    }
    row("all", frames_total, &total);
    if !total.organs.is_empty() {
        println!(
            "\nper organ, over every frame (vertices > {:.2} mm outside the skin):",
            OUTSIDE_TOLERANCE * 1e3
        );
        println!("| organ | frames | most vertices in a frame | deepest (mm) |");
        println!("|---|---|---|---|");
        for (name, (frames, count, depth)) in &total.organs {
            println!("| {name} | {frames} | {count} | {:.2} |", depth * 1e3);
        }
    }
    println!(
        "\n{frames_bad} of {frames_total} frames miss a target (a skin self-intersection, a {} vertex more than {:.2} mm outside, or more than 0.1 % of the {} skin triangles folded)",
        CLASSES.join("/"),
        OUTSIDE_TOLERANCE * 1e3,
        rest.topology.triangles
    );
    println!(
        "frames with skin self-intersections {}, with an organ outside {}, with more than 0.1 % folded {}",
        frames_by[0], frames_by[1], frames_by[2]
    );
    if let Some(mut w) = csv {
        w.flush()?;
    }
    Ok(())
}

/// The tip pinch's drag on the middle finger's tissue (module docs).
fn drag(model: &HandModel, settings: &RuntimeSettings, frames: usize) -> Result<(), Box<dyn std::error::Error>> {
    use handsim::mesher::Sdf;
    use handsim::skeleton::{Digit, Segment};
    let sk = &model.skeleton;
    let rest = sk.rest_transforms();
    let sdfs = handsim::model::bone_shape::bone_sdfs(sk, &rest);
    let middle: Vec<usize> = [Segment::Proximal, Segment::Middle, Segment::Distal]
        .iter()
        .filter_map(|&g| sk.find(Some(Digit::Middle), g))
        .map(|b| b.id.0 as usize)
        .collect();
    let base = rest[middle[0]].translation.vector;
    let mut runtime = Runtime::new(model.clone(), settings.clone())?;
    let motion = Motion::new(
        vec![
            Keyframe {
                time: 0.0,
                pose: Pose::default(),
            },
            Keyframe {
                time: frames.max(1) as f64 / 30.0,
                pose: Pose::pinch(),
            },
        ],
        Default::default(),
    )?;
    runtime.play(motion);
    for _ in 0..=frames {
        let _ = runtime.step()?;
    }
    let body = runtime.body();
    let Some(env) = body.organs.iter().find(|o| o.kind == OrganKind::Envelope) else {
        return Err("the model has no envelope".into());
    };
    let x0 = &runtime.body_state().problem.mesh.vertices;
    let x = runtime.positions();
    // (distance from the web, displacement), m
    let mut moved: Vec<(f64, f64)> = Vec::new();
    for v in env.vertices.clone() {
        let p = x0[v];
        let nearest = (0..sdfs.len())
            .min_by(|&a, &b| sdfs[a].distance(&p).total_cmp(&sdfs[b].distance(&p)))
            .unwrap_or(0);
        if middle.contains(&nearest) {
            moved.push(((p - base).norm(), (x[v] - p).norm()));
        }
    }
    println!(
        "tip pinch in {frames} frames: {} envelope vertices around the middle finger's phalanges (whose bones do not move)",
        moved.len()
    );
    println!("| from the web | vertices | mean displacement | largest |");
    println!("|---|---|---|---|");
    for (lo, hi) in [(0.0, 15e-3), (15e-3, 30e-3), (30e-3, 45e-3), (45e-3, 1.0)] {
        let band: Vec<f64> = moved
            .iter()
            .filter(|(d, _)| *d >= lo && *d < hi)
            .map(|(_, m)| *m)
            .collect();
        if band.is_empty() {
            continue;
        }
        let mean = band.iter().sum::<f64>() / band.len() as f64;
        let max = band.iter().copied().fold(0.0, f64::max);
        println!(
            "| {:.0}–{} mm | {} | {:.2} mm | {:.2} mm |",
            lo * 1e3,
            if hi < 1.0 {
                format!("{:.0}", hi * 1e3)
            } else {
                "…".into()
            },
            band.len(),
            mean * 1e3,
            max * 1e3
        );
    }
    Ok(())
}
