//! The tendon groups' moment arms: for each digit's flexion joints, the
//! slope of each of its two tendon groups' excursion against the joint angle,
//! $r = \mathrm{d}L / \mathrm{d}\theta$, measured on the whole body (the
//! runtime's solve) by flexing that one joint from 0° to `--degrees` (default
//! 30°) in `--frames` frames from the neutral pose, with every other joint at
//! rest. A flexor (palmar) group slides out of the hand as its joint flexes
//! (a positive moment arm here), an extensor (dorsal) group into it.
//!
//! The reference printed beside the index finger's palmar group is Ketchum et
//! al. (1978), the index FDP at full extension: MCP 10.1 mm, PIP 9.8 mm, DIP
//! 6.5 mm (FDS: MCP 12.1 mm, PIP 8.3 mm), as tabulated in Brand and
//! Hollister, Clinical Mechanics of the Hand.
//!
//! Run: `cargo run --release -p handsim-lab --example moment_arms [-- --model DIR] [--degrees D] [--frames N]`.

use std::path::PathBuf;

use clap::Parser;
use handsim::model::HandModel;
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

/// Ketchum et al. (1978), index FDP at full extension, mm (module docs).
fn reference(digit: Digit, joint: &str) -> Option<f64> {
    match (digit, joint) {
        (Digit::Index, "MCP") => Some(10.1),
        (Digit::Index, "PIP") => Some(9.8),
        (Digit::Index, "DIP") => Some(6.5),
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
    println!("| digit | joint | palmar group | dorsal group | reference, index FDP (Ketchum 1978) |");
    println!("|---|---|---|---|---|");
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
            let arm = |e: Option<&f64>| e.map_or("-".to_string(), |e| format!("{:.1}", -e / theta * 1e3));
            println!(
                "| {} | {name} | {} | {} | {} |",
                digit.name(),
                arm(of("palmar")),
                arm(of("dorsal")),
                reference(digit, name).map_or(String::new(), |r| format!("{r:.1}"))
            );
        }
    }
    Ok(())
}
