//! The seed's straight-muscle experiment: when the insertions come 20 % closer,
//! the muscle buckles without a contraction strain and stays straight with it.

use handsim_lab::StraightMuscle;

#[test]
fn contraction_strain_keeps_the_muscle_straight() {
    let scene = StraightMuscle::default();
    let without = scene.run(false).unwrap();
    let with = scene.run(true).unwrap();
    for out in [&without, &with] {
        assert!(out.reports.iter().all(|r| r.converged && r.inverted_tets == 0));
    }
    // measured (default scene, 2304 tets): 27.0 mm without, about 1e-13 m with
    assert!(
        without.max_lateral_deflection > 0.1 * scene.r_max,
        "no buckling: {} m",
        without.max_lateral_deflection
    );
    assert!(
        with.max_lateral_deflection < 1e-6,
        "contracted muscle bent by {} m",
        with.max_lateral_deflection
    );
    let ratio = without.max_lateral_deflection / with.max_lateral_deflection.max(1e-15);
    assert!(ratio > 1e3, "ratio {ratio}");
    // both reach the prescribed shortening (ends held by springs)
    let target = scene.length * (1.0 - scene.shortening);
    assert!((with.final_length - target).abs() < 1e-4 * scene.length);
}

#[test]
fn damped_exact_newton_crosses_the_buckling_faster_than_projected_newton() {
    // Crossing the buckling saddle, per-element projection drops the negative
    // curvature of the compressed tets and projected Newton creeps; after it
    // stalls the solver switches to the exact Hessian damped by δ diag(|H|)
    // (NewtonSettings::stall_damping). Measured on the default scene: 111
    // Newton iterations over the 10 load steps, the worst step 43, against 133
    // and 65 without.
    let damped = StraightMuscle::default();
    let mut projected = StraightMuscle::default();
    projected.newton.stall_damping = 0.0;
    let (a, b) = (damped.run(false).unwrap(), projected.run(false).unwrap());
    for out in [&a, &b] {
        assert!(out.reports.iter().all(|r| r.converged && r.inverted_tets == 0));
    }
    let total = |o: &handsim_lab::StraightMuscleOutcome| o.reports.iter().map(|r| r.iterations).sum::<usize>();
    let worst = |o: &handsim_lab::StraightMuscleOutcome| o.reports.iter().map(|r| r.iterations).max().unwrap();
    println!(
        "damped: {} iterations (worst step {}), projected only: {} (worst {})",
        total(&a),
        worst(&a),
        total(&b),
        worst(&b)
    );
    assert!(
        a.reports.iter().any(|r| r.damped_steps > 0),
        "the stall was never detected"
    );
    assert!(worst(&a) < worst(&b), "worst step {} vs {}", worst(&a), worst(&b));
    assert!(total(&a) < total(&b), "{} vs {}", total(&a), total(&b));
    // both end buckled the same way
    assert!((a.max_lateral_deflection - b.max_lateral_deflection).abs() < 1e-3 * damped.r_max);
}
