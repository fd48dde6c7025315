//! Stability where methods fail: the
//! seed's abandoned geometric shape-modeling fit (supplementary §2.2, Eq. 7:
//! positions by $\|L F(x)\|^2 + \alpha E_{MI}$, strains by polar
//! decomposition) against our plastic-strain fit, on a bar whose target is
//! the same bar bent around a joint (`scenes::bent_bar`). Both get the same
//! target surface, ties and start, and both match the surface to a few
//! hundredths of a millimetre; what differs is the strains. The Laplacian of
//! $F$ does not tell a rotation from a shear or a collapse: at 90° the
//! geometric method's strains leave [1/2, 2] (the bend itself needs 0.7 to
//! 1.3), at 180° it inverts tets; ours inverts none and its strains stay in
//! [1/2, 2].

use handsim_lab::{BentBar, BentBarOutcome};

fn both(degrees: f64) -> (BentBarOutcome, BentBarOutcome, usize) {
    let scene = BentBar {
        angle: degrees.to_radians(),
        ..BentBar::default()
    };
    let setup = scene.setup().unwrap();
    assert!(setup.start_report.converged, "{}", setup.start_report);
    assert_eq!(setup.problem.count_inverted(&setup.start), 0);
    let geometric = scene.geometric(&setup).unwrap();
    let ours = scene.ours(&setup).unwrap();
    for (name, o) in [("geometric", &geometric), ("ours", &ours)] {
        println!(
            "{degrees}° {name}: inverted {} of {}, strain eigenvalues [{:.4}, {:.4}], {} tets outside [1/2, 2], max ratio {:.3}, error {} | {}, {:.2} s",
            o.inverted_tets,
            setup.grid.mesh.n_tets(),
            o.range.min,
            o.range.max,
            o.range.outside_half_to_two,
            o.range.max_ratio,
            o.error.0,
            o.error.1,
            o.seconds
        );
    }
    (geometric, ours, setup.grid.mesh.n_tets())
}

/// Ours: no inverted tet, SPD strains within [1/2, 2], the surface matched.
fn assert_ours_is_stable(ours: &BentBarOutcome) {
    assert_eq!(ours.inverted_tets, 0);
    assert_eq!(ours.range.non_spd, 0);
    assert!(ours.range.min >= 0.5 && ours.range.max <= 2.0, "{:?}", ours.range);
    assert!(
        ours.error.0.mean < 0.05e-3 && ours.error.1.mean < 0.05e-3,
        "{:?}",
        ours.error
    );
    assert!(ours.converged.is_some_and(|(c, _)| c), "{:?}", ours.converged);
}

#[test]
fn at_90_degrees_the_geometric_fit_leaves_half_to_two_ours_does_not() {
    let (geometric, ours, _) = both(90.0);
    // the geometric fit matches the surface as well (not a failure to fit) ...
    assert!(geometric.error.0.mean < 0.05e-3, "{:?}", geometric.error);
    // ... with strains far outside the bend's own range (measured: down to 0.24)
    assert!(geometric.range.min < 0.5, "{:?}", geometric.range);
    assert!(geometric.range.outside_half_to_two > 0, "{:?}", geometric.range);
    assert!(geometric.range.max_ratio > 3.0, "{:?}", geometric.range);
    assert_ours_is_stable(&ours);
    assert!(ours.range.max_ratio < 2.0, "{:?}", ours.range);
}

#[test]
fn at_180_degrees_the_geometric_fit_inverts_tets_ours_inverts_none() {
    let (geometric, ours, n_tets) = both(180.0);
    // measured: 24 inverted tets, each with a negative polar-strain eigenvalue
    assert!(geometric.inverted_tets > 0, "{} of {n_tets}", geometric.inverted_tets);
    assert!(
        geometric.range.non_spd > 0 && geometric.range.min <= 0.0,
        "{:?}",
        geometric.range
    );
    assert!(geometric.range.max_ratio.is_infinite());
    assert_ours_is_stable(&ours);
}
