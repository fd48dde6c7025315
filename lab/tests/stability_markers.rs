//! Stability where methods fail: the
//! seed's abandoned pose-space fit with sparse markers (supplementary §2.1,
//! Eq. 5 for one pose: $\|L s_k\|^2 + \alpha E_{MI} + \gamma\|s_k - \bar s_k\|^2$
//! under the equilibrium) against our per-pose fit to the dense scan, on a
//! spindle muscle whose scan the neighbours' blend $\bar s_k$ does not meet
//! (`scenes::sparse_markers`; the measures are defined there). With
//! $\alpha > \gamma$ the surface reaches the markers with bumps and follows
//! $\bar s_k$ elsewhere; with $\alpha < \gamma$ it misses the markers; the
//! dense fit matches the scan everywhere, markers included, without bumps.

use handsim_lab::{MarkerOutcome, SparseMarkers};

fn show(name: &str, o: &MarkerOutcome) {
    println!(
        "{name}: marker miss {:.4} mm, roughness near markers {:.4} mm / elsewhere {:.4} mm, scan error away from markers {:.4} mm, all {}, stretch [{:.3}, {:.3}], inverted {}, {:?}, {:.2} s",
        1e3 * o.marker_miss,
        1e3 * o.roughness.0,
        1e3 * o.roughness.1,
        1e3 * o.far_error,
        o.error,
        o.stretch.0,
        o.stretch.1,
        o.inverted_tets,
        o.converged,
        o.seconds
    );
}

#[test]
fn sparse_markers_with_a_dense_pull_bump_or_miss_the_dense_fit_does_neither() {
    let scene = SparseMarkers::default();
    let setup = scene.setup().unwrap();
    let blend = scene.blend(&setup);
    let high = scene.eq5(&setup, 100.0, 1.0).unwrap();
    let low = scene.eq5(&setup, 0.01, 1.0).unwrap();
    let ours = scene.ours(&setup).unwrap();
    for (name, o) in [
        ("blend", &blend),
        ("Eq. 5, alpha 100 > gamma 1", &high),
        ("Eq. 5, alpha 0.01 < gamma 1", &low),
        ("ours", &ours),
    ] {
        show(name, o);
    }
    // the blend's shape does not meet the scan: markers missed by over 0.5 mm
    assert!(blend.marker_miss > 0.5e-3 && blend.far_error > 0.5e-3, "{blend:?}");
    for o in [&high, &low] {
        assert!(o.converged.is_some_and(|(c, _)| c), "{:?}", o.converged);
        assert_eq!(o.inverted_tets, 0);
    }
    // α > γ: the markers are met, with bumps around them (several times the
    // roughness of the blend's smooth miss and of the surface away from
    // them), and away from them the surface still follows the blend
    assert!(high.marker_miss < 0.01e-3, "{} m", high.marker_miss);
    assert!(
        high.roughness.0 > 3.0 * blend.roughness.0,
        "{:?} vs {:?}",
        high.roughness,
        blend.roughness
    );
    assert!(high.roughness.0 > 3.0 * high.roughness.1, "{:?}", high.roughness);
    assert!(
        high.far_error > 0.8 * blend.far_error,
        "{} vs {} m",
        high.far_error,
        blend.far_error
    );
    // α < γ: the surface misses the markers
    assert!(low.marker_miss > 0.3 * blend.marker_miss, "{} m", low.marker_miss);
    // ours: the scan matched everywhere (markers included), no bumps, strains in [1/2, 2]
    assert!(ours.converged.is_some_and(|(c, _)| c), "{:?}", ours.converged);
    assert!(ours.marker_miss < 0.1e-3, "{} m", ours.marker_miss);
    assert!(ours.far_error < 0.1e-3 && ours.error.mean < 0.05e-3, "{ours:?}");
    assert!(ours.roughness.0 < 0.2 * high.roughness.0, "{:?}", ours.roughness);
    assert_eq!(ours.inverted_tets, 0);
    assert!(ours.stretch.0 >= 0.5 && ours.stretch.1 <= 2.0, "{:?}", ours.stretch);
}
