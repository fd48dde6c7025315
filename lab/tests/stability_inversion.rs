//! Stability where methods fail: the
//! material under inversion. St. Venant–Kirchhoff sees $F$ only through
//! $F^TF$, so a reflected tet costs nothing and a compressed one collapses;
//! stable neo-Hookean pushes inverted tets back. Each start of
//! `scenes::inversion` is solved with both materials (same Lamé parameters,
//! springs and solver) and the inverted tets are counted at the start and
//! the end.

use handsim::fem::MaterialKind;
use handsim_lab::{InversionOutcome, InversionScene, InvertedStart};

fn both(start: InvertedStart) -> (InversionOutcome, InversionOutcome) {
    let scene = InversionScene::default();
    let snh = scene.run(start, MaterialKind::StableNeoHookean).unwrap();
    let stvk = scene.run(start, MaterialKind::StVenantKirchhoff).unwrap();
    for o in [&snh, &stvk] {
        println!(
            "{} / {:?}: inverted {} -> {} of {}, smallest det F {:.3}, {}",
            start.name(),
            o.material,
            o.inverted_start,
            o.inverted_end,
            o.n_tets,
            o.min_volume_ratio,
            o.report
        );
    }
    (snh, stvk)
}

#[test]
fn stable_neo_hookean_recovers_a_mirrored_block_stvk_stays_inverted() {
    let (snh, stvk) = both(InvertedStart::MirroredBlock);
    assert_eq!(snh.inverted_start, snh.n_tets);
    // SNH: back to rest, every tet
    assert!(snh.report.converged, "{}", snh.report);
    assert_eq!(snh.inverted_end, 0);
    assert!((snh.min_volume_ratio - 1.0).abs() < 1e-6, "{}", snh.min_volume_ratio);
    // StVK: the reflection has zero energy and satisfies the springs, so
    // Newton stops at once with every tet still inverted
    assert!(stvk.report.converged && stvk.report.iterations == 0, "{}", stvk.report);
    assert_eq!(stvk.inverted_end, stvk.n_tets);
}

#[test]
fn stable_neo_hookean_recovers_a_flipped_muscle_stvk_settles_inverted() {
    let (snh, stvk) = both(InvertedStart::FlippedMuscle);
    assert!(snh.inverted_start > snh.n_tets / 10, "{}", snh.inverted_start);
    assert_eq!(stvk.inverted_start, snh.inverted_start);
    assert!(snh.report.converged, "{}", snh.report);
    assert_eq!(snh.inverted_end, 0);
    // StVK converges too — to an equilibrium with most of the flipped tets
    // still inverted (measured: 436 of the 480)
    assert!(stvk.report.converged, "{}", stvk.report);
    assert!(
        stvk.inverted_end > stvk.inverted_start / 2,
        "{} of {} still inverted",
        stvk.inverted_end,
        stvk.inverted_start
    );
}

#[test]
fn stvk_collapses_under_compression_stable_neo_hookean_does_not() {
    let (snh, stvk) = both(InvertedStart::CompressedBlock);
    assert_eq!(snh.inverted_start, 0);
    assert!(snh.report.converged, "{}", snh.report);
    assert_eq!(snh.inverted_end, 0);
    assert!(snh.min_volume_ratio > 0.3, "{}", snh.min_volume_ratio);
    // StVK snaps through zero volume (measured: 96 of 384 tets inverted)
    assert!(stvk.inverted_end > 0, "{}", stvk.report);
    assert!(stvk.min_volume_ratio < 0.0);
}
