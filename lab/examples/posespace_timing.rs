//! Times pose-space strain interpolation on a synthetic organ: 50 000 tets,
//! 10 example poses over the index finger's four joints, random SPD example
//! strains; both blends. Also times building the interpolator (validation,
//! logs, per-node means) and the interpolation at the example poses themselves.
//!
//! `cargo run --release -p handsim-lab --no-default-features --example posespace_timing [n_tets] [n_examples]`
//! (`RAYON_NUM_THREADS=1` for one core).

use std::time::Instant;

use handsim::fem::PlasticStrain;
use handsim::posespace::{Blend, InterpolationSettings, PoseWeightParams, PoseWeights, StrainInterpolator};
use handsim::skeleton::{Digit, Dof, Pose};
use nalgebra::{Matrix3, Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let n_tets: usize = args.next().map_or(Ok(50_000), |a| a.parse())?;
    let n_examples: usize = args.next().map_or(Ok(10), |a| a.parse())?;
    let dofs = [
        Dof::McpFlexion(Digit::Index),
        Dof::McpAbduction(Digit::Index),
        Dof::PipFlexion(Digit::Index),
        Dof::DipFlexion(Digit::Index),
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let random_pose = |rng: &mut ChaCha8Rng| {
        let mut p = Pose::default();
        for d in dofs {
            let (lo, hi) = d.limits();
            p.set(d, rng.random_range(lo..hi));
        }
        p
    };
    let examples: Vec<Pose> = (0..n_examples).map(|_| random_pose(&mut rng)).collect();
    let fields: Vec<Vec<PlasticStrain>> = (0..n_examples)
        .map(|_| {
            (0..n_tets)
                .map(|_| {
                    let r = Rotation3::from_euler_angles(
                        rng.random::<f64>() * 6.0,
                        rng.random::<f64>() * 3.0,
                        rng.random::<f64>() * 6.0,
                    )
                    .into_inner();
                    let e = Vector3::from_fn(|_, _| rng.random_range(0.7..1.4));
                    PlasticStrain::from_matrix(&(r * Matrix3::from_diagonal(&e) * r.transpose()))
                })
                .collect()
        })
        .collect();
    let queries: Vec<Pose> = (0..60).map(|_| random_pose(&mut rng)).collect();
    println!(
        "{n_tets} tets x {n_examples} examples, {} rayon threads",
        rayon::current_num_threads()
    );
    for blend in [Blend::LogEuclidean, Blend::Linear] {
        let weights = PoseWeights::new(&examples, &dofs, &PoseWeightParams::default())?;
        let settings = InterpolationSettings {
            blend,
            ..Default::default()
        };
        let t0 = Instant::now();
        let interp = StrainInterpolator::new(weights, &fields, settings)?;
        let build = t0.elapsed().as_secs_f64() * 1e3;
        let mut out = vec![PlasticStrain::IDENTITY; n_tets];
        let mut times = Vec::new();
        let mut clamped = 0;
        for (i, q) in queries.iter().enumerate() {
            let t = Instant::now();
            let report = interp.interpolate(q, &mut out)?;
            if i >= 10 {
                // the first calls warm the caches and the thread pool
                times.push(t.elapsed().as_secs_f64() * 1e3);
            }
            clamped += report.clamped_tets;
        }
        // at the example poses themselves many tets sit on their own clamp
        // bound and take the slower, exact (Jacobi) path
        let mut at_examples = Vec::new();
        for q in &examples {
            let t = Instant::now();
            clamped += interp.interpolate(q, &mut out)?.clamped_tets;
            at_examples.push(t.elapsed().as_secs_f64() * 1e3);
        }
        at_examples.sort_by(f64::total_cmp);
        times.sort_by(f64::total_cmp);
        println!(
            "{blend:?}: build {build:.1} ms; interpolate median {:.2} ms, min {:.2} ms, max {:.2} ms over {} poses; {clamped} clamped tets",
            times[times.len() / 2],
            times[0],
            times[times.len() - 1],
            times.len()
        );
        println!(
            "{blend:?}: at the example poses median {:.2} ms",
            at_examples[at_examples.len() / 2]
        );
    }
    Ok(())
}
