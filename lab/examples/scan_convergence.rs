//! Have the synthetic scans converged with the mesh? The ground-truth
//! simulation of two successive levels of detail (two scan folders written
//! by `handsim scans --lod N` and `--lod N+1` with the same frames and
//! poses) compared pose by pose: the symmetric surface error between the two
//! levels' skin (the envelope's surface more than 1 mm from the bones, as
//! the accuracy benchmarks measure it) and their muscles, beside the two
//! levels' skin at rest (what meshing alone leaves between them).
//!
//! The criterion: the scans of level N have converged for a runtime target
//! when the distance to level N+1 is well under it, a fifth of the held-out
//! targets (skin mean 0.2 mm, 99th percentile 1 mm, max 2 mm): mean 0.04,
//! 99th percentile 0.2, max 0.4 mm.
//!
//! Run: `cargo run --release -p handsim-lab --example scan_convergence -- --coarse DIR1 --fine DIR2`.

use std::path::PathBuf;

use clap::Parser;
use handsim::groundtruth::{ScanFolder, organ_errors, rest_surfaces, skin_only};
use handsim::model::anatomy::OrganKind;

#[derive(Parser)]
#[command(about = "The skin and muscle distance between the scans of two successive levels of detail")]
struct Args {
    /// Scans of level N.
    #[arg(long)]
    coarse: PathBuf,
    /// Scans of level N + 1 (the same poses and frames).
    #[arg(long)]
    fine: PathBuf,
}

/// A fifth of the held-out skin targets, mm (module docs).
const CONVERGED_MM: [f64; 3] = [0.04, 0.2, 0.4];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let (coarse, fine) = (ScanFolder::load(&args.coarse)?, ScanFolder::load(&args.fine)?);
    let (lc, lf) = (coarse.index.level_of_detail, fine.index.level_of_detail);
    if lf != lc + 1 || coarse.index.frames != fine.index.frames {
        return Err(format!(
            "--coarse holds level {lc} with {} frames, --fine level {lf} with {} frames: pass successive levels with the same frames",
            coarse.index.frames, fine.index.frames
        )
        .into());
    }
    let (mc, mf) = (
        handsim::procedural::generate_hand(lc)?,
        handsim::procedural::generate_hand(lf)?,
    );
    println!(
        "scans of level {lc} against level {lf} ({} frames), mm",
        coarse.index.frames
    );
    println!("| pose | skin mean | skin 99th percentile | skin max | muscles mean |");
    println!("|---|---|---|---|---|");
    // the two levels at rest: what meshing alone leaves between them
    let (mut ra, mut rb) = (rest_surfaces(&mc), rest_surfaces(&mf));
    skin_only(&mut ra, &mc, 1e-3);
    skin_only(&mut rb, &mf, 1e-3);
    let rest_skin = organ_errors(&ra, &rb)
        .into_iter()
        .find(|e| mc.organ(&e.name).map(|o| o.kind) == Some(OrganKind::Envelope))
        .ok_or("no skin in the model")?;
    println!(
        "| (rest, meshing only) | {:.3} | {:.3} | {:.3} | |",
        rest_skin.error.mean * 1e3,
        rest_skin.error.p99 * 1e3,
        rest_skin.error.max * 1e3
    );
    let mut worst = [0f64; 4];
    let mut n = 0;
    for name in coarse.pose_names() {
        if fine.entry(name).is_none() {
            eprintln!("{name}: not in {}, skipped", args.fine.display());
            continue;
        }
        let (_, mut a) = coarse.read_pose(name)?;
        let (_, mut b) = fine.read_pose(name)?;
        skin_only(&mut a, &mc, 1e-3);
        skin_only(&mut b, &mf, 1e-3);
        let errors = organ_errors(&a, &b);
        let kind = |e: &&handsim::groundtruth::OrganError| mc.organ(&e.name).map(|o| o.kind);
        let skin = errors
            .iter()
            .find(|e| kind(e) == Some(OrganKind::Envelope))
            .ok_or("no skin in the scans")?;
        let muscles: Vec<f64> = errors
            .iter()
            .filter(|e| kind(e) == Some(OrganKind::Muscle))
            .map(|e| e.error.mean)
            .collect();
        let muscle_mean = muscles.iter().sum::<f64>() / muscles.len().max(1) as f64;
        let row = [skin.error.mean, skin.error.p99, skin.error.max, muscle_mean].map(|v| v * 1e3);
        println!(
            "| {name} | {:.3} | {:.3} | {:.3} | {:.3} |",
            row[0], row[1], row[2], row[3]
        );
        for (w, r) in worst.iter_mut().zip(row) {
            *w = w.max(r);
        }
        n += 1;
    }
    let converged = worst.iter().zip(CONVERGED_MM).all(|(w, c)| *w <= c);
    println!(
        "\nworst of {n} poses: skin mean {:.3}, 99th percentile {:.3}, max {:.3} mm, muscles mean {:.3} mm; converged (skin within {:?} mm): {converged}",
        worst[0], worst[1], worst[2], worst[3], CONVERGED_MM
    );
    Ok(())
}
