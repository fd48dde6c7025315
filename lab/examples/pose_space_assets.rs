//! Times the ground truth and the per-pose strain assets at a level of
//! detail: the ground-truth field (fiber fields), the transfer to the
//! example poses, save and load of the asset folder, building the hand's
//! pose space, and one evaluation of the body's strains; then prints, at
//! every held-out validation pose, how far the interpolated strains are from
//! the ground truth (largest and mean Frobenius distance over the muscles'
//! tets), for the log-Euclidean and the linear blend.
//!
//! Run: `cargo run --release -p handsim-lab --no-default-features --example pose_space_assets [-- LOD]`.

use std::time::Instant;

use handsim::fem::PlasticStrain;
use handsim::groundtruth::{
    GroundTruthField, GroundTruthSettings, example_poses, ground_truth_transfer, validation_poses,
};
use handsim::model::{HandModel, StrainStorage};
use handsim::posespace::{Blend, HandPoseSpace, HandPoseSpaceSettings, InterpolationSettings, StrainSource};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let lod: u8 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(0);
    let t = Instant::now();
    let mut model = handsim::procedural::generate_hand(lod)?;
    println!(
        "level {lod}: {} tets, meshed in {:.2} s",
        model.n_tets(),
        t.elapsed().as_secs_f64()
    );
    let t = Instant::now();
    let gt = GroundTruthField::new(&model, &GroundTruthSettings::default())?;
    println!("ground-truth field (fiber fields): {:.3} s", t.elapsed().as_secs_f64());
    let t = Instant::now();
    model.pose_space = Some(ground_truth_transfer(&gt, &example_poses(), StrainStorage::Float32));
    println!(
        "transfer to {} example poses: {:.3} s",
        example_poses().len(),
        t.elapsed().as_secs_f64()
    );
    let dir = std::env::temp_dir().join(format!("handsim-pose-space-assets-{}", std::process::id()));
    let t = Instant::now();
    model.save(&dir)?;
    println!("save: {:.3} s", t.elapsed().as_secs_f64());
    let t = Instant::now();
    let model = HandModel::load(&dir)?;
    println!("load (validating): {:.3} s", t.elapsed().as_secs_f64());
    let bytes: u64 = walk(&dir.join("pose_space"));
    println!(
        "pose_space/ on disk: {:.2} MB; whole folder {:.2} MB",
        bytes as f64 / 1e6,
        walk(&dir) as f64 / 1e6
    );
    std::fs::remove_dir_all(&dir).ok();
    let muscle: Vec<usize> = (0..gt.n_organs())
        .filter(|&i| !gt.is_identity(i))
        .flat_map(|i| gt.organ_range(i))
        .collect();
    for blend in [Blend::LogEuclidean, Blend::Linear] {
        let settings = HandPoseSpaceSettings {
            interpolation: InterpolationSettings {
                blend,
                ..Default::default()
            },
            ..Default::default()
        };
        let t = Instant::now();
        let space = HandPoseSpace::new(&model, &settings)?;
        println!("\n{blend:?}: pose space built in {:.3} s", t.elapsed().as_secs_f64());
        let mut out = vec![PlasticStrain::IDENTITY; space.n_tets()];
        let mut times = Vec::new();
        println!("| validation pose | max ‖ΔF_p‖_F | mean ‖ΔF_p‖_F (muscle tets) | identity's max | clamped |");
        println!("|---|---|---|---|---|");
        for v in validation_poses() {
            let t = Instant::now();
            let report = space.strains(&v.pose, &mut out)?;
            times.push(t.elapsed().as_secs_f64());
            let truth = gt.body_strains(&v.pose);
            let d: Vec<f64> = muscle.iter().map(|&t| frob(&out[t], &truth[t])).collect();
            let base = muscle
                .iter()
                .map(|&t| frob(&PlasticStrain::IDENTITY, &truth[t]))
                .fold(0.0, f64::max);
            println!(
                "| {} | {:.4} | {:.4} | {:.4} | {} |",
                v.name,
                d.iter().copied().fold(0.0, f64::max),
                d.iter().sum::<f64>() / d.len() as f64,
                base,
                report.clamped_tets
            );
        }
        times.sort_by(f64::total_cmp);
        println!(
            "strains of the whole body: median {:.3} ms",
            times[times.len() / 2] * 1e3
        );
    }
    Ok(())
}

fn frob(a: &PlasticStrain, b: &PlasticStrain) -> f64 {
    (a.to_matrix() - b.to_matrix()).norm()
}

fn walk(dir: &std::path::Path) -> u64 {
    std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| {
            let p = e.path();
            if p.is_dir() {
                walk(&p)
            } else {
                e.metadata().map_or(0, |m| m.len())
            }
        })
        .sum()
}
