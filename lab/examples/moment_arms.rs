//! The tendon groups' moment arms: for each digit's flexion joints, the
//! slope of each of its two tendon groups' excursion against the joint angle,
//! $r = \mathrm{d}L / \mathrm{d}\theta$, measured on the whole body (the
//! runtime's solve) by flexing that one joint from 0° to `--degrees` (default
//! 30°) in `--frames` frames from the neutral pose, with every other joint at
//! rest. A flexor (palmar) group slides out of the hand as its joint flexes,
//! an extensor (dorsal) group into it; both are printed as positive moment
//! arms, the flexor's on the flexion side and the extensor's on the other.
//!
//! Beside each, the moment arm of the group's sheath path alone (the path
//! the body holds the tendon on, its length change over the same flexion:
//! `tests/tendon_paths.rs` checks these): the difference is what the
//! tissue's elasticity adds.
//!
//! The reference printed beside the index finger's palmar group is Ketchum et
//! al. (1978), the index FDP at full extension: MCP 10.1 mm, PIP 9.8 mm, DIP
//! 6.5 mm (FDS: MCP 12.1 mm, PIP 8.3 mm), as tabulated in Brand and
//! Hollister, Clinical Mechanics of the Hand.
//!
//! Run: `cargo run --release -p handsim-lab --example moment_arms [-- --model DIR] [--degrees D] [--frames N]`.

use std::path::PathBuf;

use clap::Parser;
use handsim::body::sheath::SheathPath;
use handsim::model::HandModel;
use handsim::model::anatomy::Side;
use handsim::runtime::{Keyframe, Motion, Runtime, RuntimeSettings};
use handsim::skeleton::{Digit, Dof, Pose};

#[derive(Parser)]
#[command(about = "Each tendon group's excursion slope per joint, against the cadaver reference")]
struct Args {
    /// Hand asset folder.
    #[arg(long, default_value = "assets/hand")]
    model: PathBuf,
    /// Flexion of the joint, degrees.
    #[arg(long, default_value_t = 30.0)]
    degrees: f64,
    /// Frames from 0 to that angle.
    #[arg(long, default_value_t = 6)]
    frames: usize,
}

/// Ketchum et al. (1978), index FDP and FDS at full extension, mm (module docs).
fn reference(digit: Digit, joint: &str) -> Option<&'static str> {
    match (digit, joint) {
        (Digit::Index, "MCP") => Some("10.1 (FDP) – 12.1 (FDS)"),
        (Digit::Index, "PIP") => Some("8.3 (FDS) – 9.8 (FDP)"),
        (Digit::Index, "DIP") => Some("6.5 (FDP)"),
        _ => None,
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let model = HandModel::load(&args.model)?;
    let theta = args.degrees.to_radians();
    println!(
        "moment arm r = dL/dθ (mm) of each digit's tendon groups, joint flexed 0 → {}° in {} frames, whole body",
        args.degrees, args.frames
    );
    println!(
        "| digit | joint | palmar group | palmar path | dorsal group | dorsal path | reference, index flexors (Ketchum 1978) |"
    );
    println!("|---|---|---|---|---|---|---|");
    let rest = model.skeleton.rest_transforms();
    // the excursion of a group's sheath path alone over the flexion
    let path_arm = |digit: Digit, side: Side, pose: &Pose| -> String {
        let Some(group) = model
            .organs
            .iter()
            .filter_map(|o| o.tendon.as_ref())
            .find(|t| t.digit == digit && t.side == side)
        else {
            return "-".into();
        };
        let path = SheathPath::new(&model.skeleton, &rest, &group.centreline, 2.0 * group.radius);
        let posed = model.skeleton.forward_kinematics(pose);
        let shortening = path.shortening(&rest, &posed);
        let sign = if side == Side::Palmar { 1.0 } else { -1.0 };
        format!("{:.1}", sign * shortening / theta * 1e3)
    };
    for digit in Digit::ALL {
        let joints: Vec<(&str, Dof)> = if digit == Digit::Thumb {
            vec![("MCP", Dof::ThumbMcpFlexion), ("IP", Dof::ThumbIpFlexion)]
        } else {
            vec![
                ("MCP", Dof::McpFlexion(digit)),
                ("PIP", Dof::PipFlexion(digit)),
                ("DIP", Dof::DipFlexion(digit)),
            ]
        };
        for (name, dof) in joints {
            let mut pose = Pose::default();
            pose.set(dof, theta);
            let mut runtime = Runtime::new(model.clone(), RuntimeSettings::default())?;
            runtime.play(Motion::new(
                vec![
                    Keyframe {
                        time: 0.0,
                        pose: Pose::default(),
                    },
                    Keyframe {
                        time: args.frames.max(1) as f64 / 30.0,
                        pose,
                    },
                ],
                Default::default(),
            )?);
            for _ in 0..=args.frames {
                let _ = runtime.step()?;
            }
            let exc = runtime.tendon_excursions();
            let of = |side: &str| {
                let key = format!("tendon_{}_{side}", digit.name());
                exc.iter().find(|(n, _)| *n == key).map(|(_, e)| e)
            };
            // excursion: how far the proximal end moved into the hand; a flexor slides out
            // (an extensor's moment arm is on the extension side: its sign flipped)
            let arm =
                |e: Option<&f64>, sign: f64| e.map_or("-".to_string(), |e| format!("{:.1}", -sign * e / theta * 1e3));
            println!(
                "| {} | {name} | {} | {} | {} | {} | {} |",
                digit.name(),
                arm(of("palmar"), 1.0),
                path_arm(digit, Side::Palmar, &pose),
                arm(of("dorsal"), -1.0),
                path_arm(digit, Side::Dorsal, &pose),
                reference(digit, name).unwrap_or_default()
            );
        }
    }
    Ok(())
}
