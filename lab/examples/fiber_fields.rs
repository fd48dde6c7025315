//! Fiber fields and bounded biharmonic weights of the hand's muscles: per
//! muscle its tets, the Laplace solve's time, the handles, the active-set
//! iterations per handle and the weights' time, as a markdown table.
//!
//! Run: `cargo run --release -p handsim-lab --no-default-features --example fiber_fields [-- LOD [HANDLES [REPEATS]]]`
//!
//! Times are the fastest of REPEATS runs (default 5), as the benchmark
//! machine is shared.
//!
//! The procedural muscles stop short of their insertion regions (at level 0
//! the insertion balls hold no vertex, the hypothenar's one), so a region with
//! fewer than 3 vertices is replaced by the 3 mm cap of the muscle nearest
//! to it ([`EmptyRegion::Nearest`]); the "gap" column gives how far the ball
//! is from the muscle. "fiber∠axis" is the volume-weighted mean angle between
//! the fibers and the principal axis of the muscle's vertices, a sanity check
//! for these spindle-like muscles. "E_bbw / E_clamped" compares the
//! biharmonic energy of the bounded weights (before normalizing) with that of
//! the unconstrained biharmonic weights clamped to [0, 1], summed over handles.

use std::time::Instant;

use handsim::fibers::{EmptyRegion, FiberSettings, automatic_handles, organ_fiber_field};
use handsim::fit::{BbwSettings, Biharmonic, bounded_biharmonic_weights};
use handsim::model::anatomy::OrganKind;
use nalgebra::{Matrix3, Vector3};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let lod: u8 = args.next().and_then(|s| s.parse().ok()).unwrap_or(0);
    let n_handles: usize = args
        .next()
        .and_then(|s| s.parse().ok())
        .unwrap_or(handsim::fibers::DEFAULT_HANDLES);
    let repeats: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(5).max(1);
    let t = Instant::now();
    let model = handsim::procedural::generate_hand(lod)?;
    println!(
        "hand level {lod} generated in {:.2} s; {n_handles} handles per muscle; times: fastest of {repeats}",
        t.elapsed().as_secs_f64()
    );
    let fiber_settings = FiberSettings {
        min_region_vertices: 3,
        empty_region: EmptyRegion::Nearest { depth: 3e-3 },
        ..FiberSettings::default()
    };
    let bbw_settings = BbwSettings::default();
    println!(
        "| muscle | tets | verts | origin / insertion verts | insertion gap mm | filled tets | fiber∠axis ° | fiber ms | handles | \
         active-set iterations | Q nnz | factor nnz | partition error | E_bbw / E_clamped | bbw ms |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let (mut fiber_total, mut bbw_total) = (0.0, 0.0);
    for organ in model.organs.iter().filter(|o| o.kind == OrganKind::Muscle) {
        let mut field = organ_fiber_field(organ, &fiber_settings)?;
        let mut fiber_seconds = field.report.seconds;
        for _ in 1..repeats {
            field = organ_fiber_field(organ, &fiber_settings)?;
            fiber_seconds = fiber_seconds.min(field.report.seconds);
        }
        let handles = automatic_handles(&organ.mesh, &field, n_handles)?;
        let mut basis = bounded_biharmonic_weights(&organ.mesh, &handles, &bbw_settings)?;
        let mut bbw_seconds = basis.report.seconds;
        for _ in 1..repeats {
            basis = bounded_biharmonic_weights(&organ.mesh, &handles, &bbw_settings)?;
            bbw_seconds = bbw_seconds.min(basis.report.seconds);
        }
        // the comparison: unconstrained biharmonic weights clamped to [0, 1] (not timed)
        let mut op = Biharmonic::new(&organ.mesh)?;
        let mut clamped = 0.0;
        for j in 0..handles.len() {
            let w: Vec<f64> = op
                .unconstrained(&organ.mesh, &handles, j)?
                .into_iter()
                .map(|x| x.clamp(0.0, 1.0))
                .collect();
            clamped += op.energy(&w);
        }
        let axis = principal_axis(&organ.mesh.vertices);
        let angle = field
            .fibers
            .iter()
            .zip(&organ.mesh.volumes)
            .map(|(f, v)| f.dot(&axis).abs().min(1.0).acos().to_degrees() * v)
            .sum::<f64>()
            / organ.mesh.total_volume();
        let r = &basis.report;
        // iterations per handle; a star where the anti-cycling safeguard was needed
        let iterations: Vec<String> = r
            .handles
            .iter()
            .map(|h| format!("{}{}", h.iterations, if h.safeguarded { "*" } else { "" }))
            .collect();
        let gap = field
            .report
            .insertion_gap
            .map_or("—".to_string(), |g| format!("{:.1}", g * 1e3));
        println!(
            "| {} | {} | {} | {} / {} | {} | {} | {:.1} | {:.2} | {:?} | {} | {} | {} | {:.1e} | {:.3} | {:.1} |",
            organ.name,
            organ.mesh.n_tets(),
            organ.mesh.n_vertices(),
            field.report.origin_vertices,
            field.report.insertion_vertices,
            gap,
            field.report.filled_tets,
            angle,
            fiber_seconds * 1e3,
            handles,
            iterations.join("/"),
            r.operator_nnz,
            r.factor_nnz,
            r.partition_error,
            r.energies.iter().sum::<f64>() / clamped,
            bbw_seconds * 1e3,
        );
        fiber_total += fiber_seconds;
        bbw_total += bbw_seconds;
    }
    println!(
        "total: fiber fields {:.1} ms, bounded biharmonic weights {:.1} ms",
        fiber_total * 1e3,
        bbw_total * 1e3
    );
    Ok(())
}

/// Unit eigenvector of the largest eigenvalue of the points' covariance.
fn principal_axis(points: &[Vector3<f64>]) -> Vector3<f64> {
    let mean = points.iter().sum::<Vector3<f64>>() / points.len() as f64;
    let cov = points
        .iter()
        .fold(Matrix3::zeros(), |acc, p| acc + (p - mean) * (p - mean).transpose());
    let eig = cov.symmetric_eigen();
    eig.eigenvectors.column(eig.eigenvalues.imax()).into()
}
