//! Stability where methods fail:
//! the seed's straight muscle whose insertions come 20 % closer (supplementary
//! §1). The method that fails — no contraction degree of freedom, $F_p = I$ —
//! leaves the nearly incompressible muscle no way to shorten, and it bends
//! sideways; the seed's Eq. 2 fit (`fit::fit_contraction`: fiber field, 4
//! handles, bounded biharmonic basis) finds the contraction and the muscle
//! shortens straight. Both are measured on the same mesh from the same
//! imperfect start: the centre line's deviation from straight and its length
//! over the rest length.

use handsim_lab::StraightMuscle;

#[test]
fn without_the_contraction_dof_the_muscle_bends_with_eq2_it_contracts() {
    let scene = StraightMuscle::default();
    let ratio = 1.0 - scene.shortening;
    let bent = scene.run(false).unwrap();
    let fit = scene.fit_eq2(4).unwrap();
    let r = &fit.report;
    println!(
        "F_p = I: deviation {:.2} mm ({:.0} % of the belly radius), centre line {:.3} L, ends {:.3} L, {} load steps, {} tets",
        1e3 * bent.max_lateral_deflection,
        100.0 * bent.max_lateral_deflection / scene.r_max,
        bent.centerline_length / scene.length,
        bent.final_length / scene.length,
        bent.reports.len(),
        bent.n_tets
    );
    let (lo, hi) = r.contraction_range;
    println!(
        "Eq. 2:   deviation {:.2e} mm, centre line {:.3} L, ends {:.3} L, a in [{lo:.4}, {hi:.4}], {} iterations, {:.0} ms",
        1e3 * fit.max_lateral_deflection,
        fit.centerline_length / scene.length,
        fit.final_length / scene.length,
        r.iterations,
        1e3 * r.seconds.total
    );
    // both solves succeed and invert nothing: the difference is the shape
    assert!(bent.reports.iter().all(|r| r.converged && r.inverted_tets == 0));
    assert!(r.converged && r.inverted_tets == 0, "{r:?}");
    // both reach the prescribed end-to-end distance (ends held by springs)
    for ends in [bent.final_length, fit.final_length] {
        assert!((ends / scene.length - ratio).abs() < 0.01, "ends {ends} m");
    }
    // F_p = I bends: the centre line leaves the straight line by over 10 % of
    // the belly radius and keeps most of its rest length
    assert!(
        bent.max_lateral_deflection > 0.1 * scene.r_max,
        "deviation {} m",
        bent.max_lateral_deflection
    );
    assert!(
        bent.centerline_length / scene.length > 0.9,
        "centre line {} m",
        bent.centerline_length
    );
    // Eq. 2 contracts: straight within 1 % of the belly radius, its centre line
    // shortened to the length ratio, every tet's contraction near it
    assert!(
        fit.max_lateral_deflection < 0.01 * scene.r_max,
        "deviation {} m",
        fit.max_lateral_deflection
    );
    assert!(
        (fit.centerline_length / scene.length - ratio).abs() < 0.01,
        "centre line {} m",
        fit.centerline_length
    );
    assert!(
        (lo - ratio).abs() < 0.03 && (hi - ratio).abs() < 0.03,
        "a in [{lo}, {hi}]"
    );
    assert!(bent.max_lateral_deflection > 100.0 * fit.max_lateral_deflection);
}
