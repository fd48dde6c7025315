//! Embedding the runtime with a custom pose source: a closure of time that
//! waves the index finger (MCP flexion $45°(1 - \cos 2\pi t)/2$ at 1 Hz) and
//! abducts the thumb, on the level-0 hand, without a recorder. It reads the
//! frame after every step: the index fingertip bone's position, the skin's
//! surface, the tendon excursions and the step statistics.
//!
//! Run: `cargo run --release --example embed [-- FRAMES]` (default 10).

use handsim::runtime::{Runtime, RuntimeSettings, StatsSummary};
use handsim::skeleton::{Digit, Dof, Pose};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let frames: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(10);
    let mut runtime = Runtime::new(handsim::procedural::generate_hand(0)?, RuntimeSettings::default())?;
    // any `FnMut(f64) -> Pose + Send` is a pose source; angles in radians
    runtime.set_pose_source(Box::new(|t: f64| {
        let wave = 0.5 * (1.0 - (2.0 * std::f64::consts::PI * t).cos());
        let mut pose = Pose::default();
        pose.set(Dof::McpFlexion(Digit::Index), 45f64.to_radians() * wave)
            .set(Dof::ThumbCmcAbduction, 15f64.to_radians() * wave);
        pose
    }));
    let tip = runtime
        .model()
        .skeleton
        .bones
        .iter()
        .position(|b| b.name == "index_distal_phalanx")
        .ok_or("no index distal phalanx")?;
    let skin = runtime
        .scene()
        .organs
        .iter()
        .position(|o| o.kind == handsim::model::OrganKind::Envelope)
        .ok_or("no skin")?;
    let mut stats = Vec::new();
    for _ in 0..frames {
        let frame = runtime.step()?;
        let s = frame.stats;
        let p = frame.bones[tip].translation; // glam::DAffine3, m
        let palmar = frame.organs[skin]
            .positions
            .iter()
            .map(|v| v.z)
            .fold(f32::NEG_INFINITY, f32::max);
        println!(
            "t {:.3} s: index DIP joint at ({:6.1}, {:6.1}, {:6.1}) mm, skin reaches z = {:5.1} mm palmar; {} Newton iterations, {:.0} ms",
            s.time,
            p.x * 1e3,
            p.y * 1e3,
            p.z * 1e3,
            palmar * 1e3,
            s.newton_iterations,
            s.seconds.total * 1e3
        );
        stats.push(s);
    }
    for (name, excursion) in runtime.tendon_excursions().iter().take(4) {
        println!("tendon {name}: excursion {:.2} mm", excursion * 1e3);
    }
    println!("{}", StatsSummary::new(&stats));
    Ok(())
}
