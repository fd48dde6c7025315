//! The hand in contact with rigid objects, on the shipped hand: prints every
//! frame's contact (force on the object, contact area, pressed skin points,
//! deepest skin point inside the object) and records the run to
//! `recordings/contact_<scene>.rrd` and `.mcap`.
//!
//! Run: `cargo run --release --example contact -- --scene press|grasp [OPTIONS]`
//! - `press`: a 24 × 24 mm block pressed 3 mm into the pad of the straight
//!   index finger (the fingertip pressed into a table), over 0.5 s, then
//!   held 0.3 s;
//! - `grasp`: the fingers and thumb close over 1 s around a fixed cylinder of
//!   40 mm diameter lying across the palm, each joint flexed until its bones
//!   are 3.5 mm of tissue from the cylinder, then hold 0.3 s;
//! - `hold`: a 40 mm wooden ball (700 kg/m³, 23 g) placed 0.1 mm above
//!   the open palm, gravity toward the back of the hand, held 1.5 s: rapier
//!   moves the ball under gravity and the skin's push;
//! - `push`: the hand held palm down 1 mm over a table (gravity toward the
//!   table); a 16 mm ball (1000 kg/m³, 2 g) lies on it against the radial
//!   side of the index fingertip, and the index abducts 15° over 0.6 s,
//!   pushing the ball across the table (rapier's contact between ball and
//!   table, friction 0.5; the skin's push from the finger);
//! - `pinch`, `fist`: no object: the tip pinch (thumb and index pads pressed
//!   together) and the full fist, 0.6 s each from the open hand, held 0.2 s;
//!   every frame's drawn skin is tested exactly for self-intersecting
//!   triangle pairs (`Runtime::skin_report`), printed beside the skin points
//!   in self-contact;
//! - `--no-record`, `--out DIR` (default `recordings`), `--model DIR`
//!   (default `assets/hand`), `--fps F` (default 30).
//!
//! Open the recording with `rerun recordings/contact_press.rrd`.

use std::path::PathBuf;

use clap::{Parser, ValueEnum};
use handsim::model::HandModel;
use handsim::record::{Recorder, RecordingSettings};
use handsim::runtime::{Keyframe, Motion, Object, ObjectMotion, ObjectShape, Runtime, RuntimeSettings};
use handsim::skeleton::{Digit, Dof, Pose, Segment};
use nalgebra::{Isometry3, Point3, Vector3};

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Scene {
    Press,
    Grasp,
    Hold,
    Push,
    Pinch,
    Fist,
}

#[derive(Parser)]
#[command(about = "The hand in contact with rigid objects")]
struct Args {
    /// Which scene.
    #[arg(long, value_enum, default_value = "press")]
    scene: Scene,
    /// Do not record.
    #[arg(long)]
    no_record: bool,
    /// Recording folder.
    #[arg(long, default_value = "recordings")]
    out: PathBuf,
    /// Model folder.
    #[arg(long, default_value = "assets/hand")]
    model: PathBuf,
    /// Frames per second.
    #[arg(long, default_value_t = 30.0)]
    fps: f64,
    /// Play the scene's motion without its objects (the cost of contact,
    /// side by side).
    #[arg(long)]
    without_objects: bool,
}

const MM: f64 = 1e-3;

/// The skin's rest vertices (the envelope's surface).
fn skin_points(model: &HandModel) -> Vec<Vector3<f64>> {
    let Some(skin) = model.organ("skin") else {
        return Vec::new();
    };
    let mut ids: Vec<u32> = skin.surface.iter().flatten().copied().collect();
    ids.sort_unstable();
    ids.dedup();
    ids.iter().map(|&v| skin.mesh.vertices[v as usize]).collect()
}

/// The press: where the index pad is, and a block moving 3 mm into it.
fn press(model: &HandModel) -> (Object, Motion) {
    let sk = &model.skeleton;
    let rest = sk.rest_transforms();
    let distal = sk.find(Some(Digit::Index), Segment::Distal).expect("an index finger");
    let t = rest[distal.id.0 as usize];
    let base = t * Point3::origin();
    let tip = t * Point3::new(0.0, distal.length, 0.0);
    let centre = (base.coords + tip.coords) / 2.0;
    // the pad: the most palmar skin over the distal phalanx
    let pad = skin_points(model)
        .into_iter()
        .filter(|p| (p.x - centre.x).abs() < 6.0 * MM && p.y > base.y && p.y < tip.y)
        .map(|p| p.z)
        .fold(f64::NEG_INFINITY, f64::max);
    let half = [12.0 * MM, 12.0 * MM, 5.0 * MM];
    let at = |z_face: f64| Isometry3::translation(centre.x, centre.y, z_face + half[2]);
    let keys = vec![
        (0.0, at(pad + 1.0 * MM)),
        (0.5, at(pad - 3.0 * MM)),
        (0.8, at(pad - 3.0 * MM)),
    ];
    let block = Object {
        name: "table".into(),
        shape: ObjectShape::Cuboid { half_extents: half },
        pose: keys[0].1,
        motion: ObjectMotion::Kinematic(keys),
    };
    let motion = Motion::new(
        vec![
            Keyframe {
                time: 0.0,
                pose: Pose::default(),
            },
            Keyframe {
                time: 0.8,
                pose: Pose::default(),
            },
        ],
        Default::default(),
    )
    .expect("two keyframes");
    (block, motion)
}

/// Distance from point `p` to the segment `a`–`b`.
fn to_segment(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let ab = b - a;
    let u = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
    (p - (a + ab * u)).norm()
}

/// The grasp: a 40 mm cylinder across the palm, touching the palm's skin;
/// each finger closes joint by joint (MCP, then PIP, then DIP; the thumb's
/// MCP then IP) until one of its bones comes within `radius + bone radius +
/// tissue` of the cylinder's axis, so that no bone sweeps through it (the
/// bones are driven; the skin between a bone and the cylinder cannot stop
/// it). Returns the cylinder, the motion (open to that grasp over 1 s,
/// held 0.3 s) and the grasp pose.
fn grasp(model: &HandModel) -> (Object, Motion) {
    let sk = &model.skeleton;
    let radius = 20.0 * MM;
    let tissue = 3.5 * MM;
    let rest = sk.rest_transforms();
    let head = |d: Digit| {
        let b = sk.find(Some(d), Segment::Metacarpal).expect("metacarpals");
        (rest[b.id.0 as usize] * Point3::new(0.0, b.length, 0.0)).coords
    };
    // across the palm just proximal of the metacarpal heads, on the palm's skin
    let (index, little) = (head(Digit::Index), head(Digit::Little));
    let y = 0.5 * (index.y + little.y) - 12.0 * MM;
    let x_mid = 0.5 * (index.x + little.x);
    // from the little finger's side to the index's, with 12 mm to spare
    let half_length = 0.5 * (index.x - little.x) + 12.0 * MM;
    // the most palmar skin under the cylinder (the thenar and hypothenar
    // bulges included) at the neutral pose, the thumb's own skin left out
    let thumb_base = head(Digit::Thumb);
    let palm = skin_points(model)
        .into_iter()
        .filter(|p| (p.y - y).abs() < 5.0 * MM)
        .filter(|p| (p - thumb_base).norm() > 25.0 * MM)
        .filter(|p| (p.x - x_mid).abs() < half_length)
        .map(|p| p.z)
        .fold(f64::NEG_INFINITY, f64::max);
    let axis = Vector3::new(x_mid, y, palm + radius - 0.5 * MM);
    // a bone's clearance from the cylinder beyond `tissue` (its axis segment
    // against the cylinder's axis along x)
    let clear = |pose: &Pose, bones: &[usize]| {
        let x = sk.forward_kinematics(pose);
        bones.iter().all(|&i| {
            let b = &sk.bones[i];
            let (a, e) = (
                (x[i] * Point3::origin()).coords,
                (x[i] * Point3::new(0.0, b.length, 0.0)).coords,
            );
            let (a2, e2) = (Vector3::new(0.0, a.y, a.z), Vector3::new(0.0, e.y, e.z));
            let d = to_segment(&Vector3::new(0.0, axis.y, axis.z), &a2, &e2);
            d - radius - 0.5 * (b.radii.0 + b.radii.1) >= tissue
        })
    };
    let mut pose = Pose::default();
    pose.set(Dof::ThumbCmcAbduction, 15f64.to_radians())
        .set(Dof::ThumbCmcFlexion, 10f64.to_radians());
    for d in Digit::ALL {
        let dofs: Vec<Dof> = if d == Digit::Thumb {
            vec![Dof::ThumbMcpFlexion, Dof::ThumbIpFlexion]
        } else {
            vec![Dof::McpFlexion(d), Dof::PipFlexion(d), Dof::DipFlexion(d)]
        };
        let bones: Vec<usize> = sk
            .bones
            .iter()
            .filter(|b| b.digit == Some(d) && b.segment != Segment::Metacarpal)
            .map(|b| b.id.0 as usize)
            .collect();
        for dof in dofs {
            let (_, hi) = dof.limits();
            while pose.get(dof) < hi {
                let mut next = pose;
                next.set(dof, (pose.get(dof) + 0.5f64.to_radians()).min(hi));
                if !clear(&next, &bones) {
                    break;
                }
                pose = next;
            }
        }
    }
    let cylinder = Object {
        name: "cylinder".into(),
        shape: ObjectShape::Cylinder {
            radius,
            half_height: half_length,
        },
        pose: Isometry3::new(axis, Vector3::z() * std::f64::consts::FRAC_PI_2),
        motion: ObjectMotion::Fixed,
    };
    let keys = vec![
        Keyframe {
            time: 0.0,
            pose: Pose::default(),
        },
        Keyframe { time: 1.0, pose },
        Keyframe { time: 1.3, pose },
    ];
    (
        cylinder,
        Motion::new(keys, Default::default()).expect("keyframes ascend"),
    )
}

/// The hold: a ball over the middle of the palm, 0.1 mm above its skin.
fn hold(model: &HandModel) -> (Object, Motion) {
    let sk = &model.skeleton;
    let rest = sk.rest_transforms();
    let b = sk
        .find(Some(Digit::Middle), Segment::Metacarpal)
        .expect("a middle finger");
    let centre = (rest[b.id.0 as usize] * Point3::new(0.0, 0.6 * b.length, 0.0)).coords;
    let radius = 20.0 * MM;
    let palm = skin_points(model)
        .into_iter()
        .filter(|p| ((p.x - centre.x).powi(2) + (p.y - centre.y).powi(2)).sqrt() < radius)
        .map(|p| p.z)
        .fold(f64::NEG_INFINITY, f64::max);
    let at = Vector3::new(centre.x, centre.y, palm + radius + 0.1 * MM);
    eprintln!(
        "the ball's centre at ({:.1}, {:.1}, {:.1}) mm",
        at.x * 1e3,
        at.y * 1e3,
        at.z * 1e3
    );
    let ball = Object {
        name: "ball".into(),
        shape: ObjectShape::Ball { radius },
        pose: Isometry3::translation(at.x, at.y, at.z),
        motion: ObjectMotion::Dynamic { density: 700.0 },
    };
    let keys = vec![
        Keyframe {
            time: 0.0,
            pose: Pose::default(),
        },
        Keyframe {
            time: 1.5,
            pose: Pose::default(),
        },
    ];
    (ball, Motion::new(keys, Default::default()).expect("keyframes ascend"))
}

/// The push: a table under the palm-down hand, a ball on it beside the
/// index fingertip, the index abducting into it.
fn push(model: &HandModel) -> (Vec<Object>, Motion) {
    let sk = &model.skeleton;
    let rest = sk.rest_transforms();
    let b = sk.find(Some(Digit::Index), Segment::Distal).expect("an index finger");
    let t = rest[b.id.0 as usize];
    let (base, tip) = (t * Point3::origin(), t * Point3::new(0.0, b.length, 0.0));
    let skin = skin_points(model);
    // the table's top 1 mm below the lowest skin over it (the hand is palm
    // down: "below" is +z); it spans the index and the space radial of it
    let (x0, x1) = (base.x - 15.0 * MM, base.x + 70.0 * MM);
    let (y0, y1) = (base.y - 10.0 * MM, tip.y + 40.0 * MM);
    let lowest = skin
        .iter()
        .filter(|p| p.x > x0 && p.x < x1 && p.y > y0 && p.y < y1)
        .map(|p| p.z)
        .fold(f64::NEG_INFINITY, f64::max);
    let top = lowest + 1.0 * MM;
    let thickness = 10.0 * MM;
    let table = Object {
        name: "table".into(),
        shape: ObjectShape::Cuboid {
            half_extents: [0.5 * (x1 - x0), 0.5 * (y1 - y0), 0.5 * thickness],
        },
        pose: Isometry3::translation(0.5 * (x0 + x1), 0.5 * (y0 + y1), top + 0.5 * thickness),
        motion: ObjectMotion::Fixed,
    };
    // the ball on the table against the radial side of the fingertip
    let radius = 8.0 * MM;
    let y = 0.5 * (base.y + tip.y);
    let side = skin
        .iter()
        .filter(|p| (p.y - y).abs() < 3.0 * MM && (p.x - base.x).abs() < 15.0 * MM)
        .map(|p| p.x)
        .fold(f64::NEG_INFINITY, f64::max);
    eprintln!(
        "table top z {:.1} mm; fingertip side x {:.1} mm at y {:.1} mm; index axis x {:.1} z {:.1} mm",
        top * 1e3,
        side * 1e3,
        y * 1e3,
        base.x * 1e3,
        base.z * 1e3
    );
    let ball = Object {
        name: "ball".into(),
        shape: ObjectShape::Ball { radius },
        pose: Isometry3::translation(side + radius + 0.2 * MM, y, top - radius),
        motion: ObjectMotion::Dynamic { density: 1000.0 },
    };
    let mut spread = Pose::default();
    spread.set(Dof::McpAbduction(Digit::Index), 15f64.to_radians());
    let keys = vec![
        Keyframe {
            time: 0.0,
            pose: Pose::default(),
        },
        Keyframe {
            time: 0.2,
            pose: Pose::default(),
        },
        Keyframe {
            time: 0.8,
            pose: spread,
        },
        Keyframe {
            time: 1.2,
            pose: spread,
        },
    ];
    (
        vec![table, ball],
        Motion::new(keys, Default::default()).expect("keyframes ascend"),
    )
}

/// The tip pinch with the pads pressed together: the index of
/// [`Pose::pinch`], and the thumb placed by fingertip inverse kinematics so
/// that its tip lies `gap` from the index tip, on the line between them
/// (the pads' tissue, about 6 mm each, pressed by 1.5 mm).
fn pad_pinch(model: &HandModel) -> Pose {
    let sk = &model.skeleton;
    let start = Pose::pinch();
    let x = sk.forward_kinematics(&start);
    let tip = |d: Digit| {
        let b = sk
            .find(Some(d), Segment::Distal)
            .expect("every digit has a distal phalanx");
        (x[b.id.0 as usize] * Point3::new(0.0, b.length, 0.0)).coords
    };
    let (index, thumb) = (tip(Digit::Index), tip(Digit::Thumb));
    let gap = 10.5 * MM;
    let mut targets = handsim::skeleton::FingertipTargets::new();
    targets.set(Digit::Thumb, index + (thumb - index).normalize() * gap);
    let mut skeleton = handsim::skeleton::Skeleton::new(sk.clone());
    skeleton.set_pose(&start);
    let (pose, report) = skeleton.solve_fingertips(&targets, &Default::default());
    eprintln!(
        "pinch: thumb tip {:.1} mm from the index tip before, {report}",
        (thumb - index).norm() * 1e3
    );
    pose
}

/// Open hand to `pose` over 0.6 s, held 0.2 s.
fn to_pose(pose: Pose) -> (Vec<Object>, Motion) {
    let keys = vec![
        Keyframe {
            time: 0.0,
            pose: Pose::default(),
        },
        Keyframe { time: 0.6, pose },
        Keyframe { time: 0.8, pose },
    ];
    let motion = Motion::new(keys, handsim::runtime::Interpolation::Smoothstep).expect("keyframes ascend");
    (Vec::new(), motion)
}

fn one((object, motion): (Object, Motion)) -> (Vec<Object>, Motion) {
    (vec![object], motion)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let model = HandModel::load(&args.model)?;
    let (objects, motion) = match args.scene {
        Scene::Press => one(press(&model)),
        Scene::Grasp => one(grasp(&model)),
        Scene::Hold => one(hold(&model)),
        Scene::Push => push(&model),
        Scene::Pinch => to_pose(pad_pinch(&model)),
        Scene::Fist => to_pose(Pose::fist()),
    };
    let self_contact_only = matches!(args.scene, Scene::Pinch | Scene::Fist);
    let mut settings = RuntimeSettings {
        fps: args.fps,
        ..Default::default()
    };
    // the palm faces +z: holding, gravity pulls toward the back of the
    // hand; pushing, the hand is palm down and it pulls toward the palm
    settings.objects.gravity = match args.scene {
        Scene::Push => [0.0, 0.0, 9.81],
        _ => [0.0, 0.0, -9.81],
    };
    let mut runtime = Runtime::new(model, settings)?;
    let name = format!("contact_{}", format!("{:?}", args.scene).to_lowercase());
    if !args.without_objects {
        for object in objects {
            runtime.add_object(object)?;
        }
    }
    let frames = motion.frame_count(args.fps, std::path::Path::new(&name))?;
    runtime.play(motion);
    // Ctrl-C / SIGTERM: stop after the frame and finish the recordings
    let interrupt = handsim::record::Interrupt::install()?;
    let mut recorder = if args.no_record {
        None
    } else {
        std::fs::create_dir_all(&args.out)?;
        let files = RecordingSettings::files(&args.out, &name);
        Some(Recorder::files(runtime.scene(), &files)?)
    };
    if self_contact_only {
        println!("frame  time_s  skin_contacts  intersecting_pairs  folded  outside_max_mm  newton  step_ms  inverted");
    } else {
        println!("frame  time_s  net_N  normal_N  area_mm2  points  depth_mm  x_mm   z_mm  newton  step_ms  inverted");
    }
    let mut worst_pairs = 0usize;
    let mut peak = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0usize);
    let mut steps = Vec::with_capacity(frames);
    for _ in 0..frames {
        if let Some(signal) = interrupt.requested() {
            eprintln!("{}", signal.stopped_after(steps.len(), frames));
            break;
        }
        let frame = runtime.step()?;
        steps.push(frame.stats.seconds.total);
        if self_contact_only {
            let s = frame.stats;
            let (index, time) = (frame.index, frame.time);
            if let Some(r) = runtime.skin_report() {
                let outside = r.outside.iter().map(|o| o.1).fold(0.0f64, f64::max);
                worst_pairs = worst_pairs.max(r.intersecting);
                println!(
                    "{index:5}  {time:6.3}  {:13}  {:18}  {:6}  {:14.3}  {:6}  {:7.1}  {:8}",
                    s.skin_contacts,
                    r.intersecting,
                    r.folded,
                    outside * 1e3,
                    s.newton_iterations,
                    s.seconds.total * 1e3,
                    s.inverted_tets
                );
            }
            peak.4 = peak.4.max(s.inverted_tets);
            let frame = runtime.frame().expect("just stepped");
            if let Some(r) = recorder.as_mut() {
                r.record(frame)?;
            }
            continue;
        }
        // the object the scene is about: the ball when it has one
        let none = handsim::runtime::ObjectFrame {
            pose: glam::DAffine3::IDENTITY,
            force: glam::DVec3::ZERO,
            torque: glam::DVec3::ZERO,
            normal_force: 0.0,
            contact_points: Vec::new(),
            contact_area: 0.0,
            max_depth: 0.0,
        };
        let o = frame.objects.last().unwrap_or(&none);
        let s = frame.stats;
        println!(
            "{:5}  {:6.3}  {:5.2}  {:8.2}  {:8.1}  {:6}  {:8.3}  {:5.1}  {:5.1}  {:6}  {:7.1}  {:8}",
            frame.index,
            frame.time,
            o.force.length(),
            o.normal_force,
            o.contact_area * 1e6,
            o.contact_points.len(),
            o.max_depth * 1e3,
            o.pose.translation.x * 1e3,
            o.pose.translation.z * 1e3,
            s.newton_iterations,
            s.seconds.total * 1e3,
            s.inverted_tets
        );
        if std::env::var_os("HANDSIM_CONTACT_POINTS").is_some() {
            for p in &o.contact_points {
                eprintln!("  point {:.1} {:.1} {:.1} mm", p.x * 1e3, p.y * 1e3, p.z * 1e3);
            }
        }
        peak.0 = peak.0.max(o.force.length());
        peak.1 = peak.1.max(o.contact_area * 1e6);
        peak.2 = peak.2.max(o.max_depth * 1e3);
        peak.3 = peak.3.max(o.normal_force);
        peak.4 = peak.4.max(s.inverted_tets);
        if let Some(r) = recorder.as_mut() {
            r.record(frame)?;
        }
    }
    if !self_contact_only {
        println!(
            "peak: net force {:.2} N, normal force {:.2} N, contact area {:.1} mm², deepest skin point inside {:.3} mm, inverted tets {}",
            peak.0, peak.3, peak.1, peak.2, peak.4
        );
    }
    if self_contact_only {
        println!(
            "worst frame: {worst_pairs} intersecting skin triangle pairs; inverted tets at most {}",
            peak.4
        );
    }
    steps.sort_by(f64::total_cmp);
    println!(
        "step time: median {:.1} ms, max {:.1} ms over {} frames{}",
        steps.get(steps.len() / 2).copied().unwrap_or(0.0) * 1e3,
        steps.last().copied().unwrap_or(0.0) * 1e3,
        steps.len(),
        if args.without_objects {
            " (without the objects)"
        } else {
            ""
        }
    );
    if let Some(r) = recorder {
        let summary = r.finish()?;
        println!("recorded {} frames to {}", summary.frames, args.out.display());
    }
    if let Some(signal) = interrupt.requested() {
        std::process::exit(handsim::record::Interrupt::exit_code(signal).into());
    }
    Ok(())
}
