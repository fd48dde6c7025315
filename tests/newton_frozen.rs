//! Frozen vertices (`solver::frozen`): the restricted gradient and Hessian are
//! the whole problem's free rows and columns, the factorization shrinks, and a
//! solve with part of an equilibrium frozen finds the same equilibrium.

mod common;

use common::*;
use handsim::fem::PlasticStrain;
use handsim::solver::{AssemblyBuffers, FillOrdering, HessianPattern, NewtonSettings, NewtonSolver, SolverError};
use nalgebra::Vector3;

/// Freezes the vertices in the bar's lower half (z below 2 cm).
fn lower_half(mesh: &handsim::fem::Tet4Mesh) -> Vec<bool> {
    mesh.vertices.iter().map(|p| p.z < 0.02 - 1e-9).collect()
}

#[test]
fn restricted_gradient_and_hessian_are_the_free_block_of_the_full_ones() {
    let (_, mut problem) = small_bar([2, 2, 6], Vector3::new(0.002, 0.001, 0.004));
    problem
        .set_strains(&vec![
            PlasticStrain::contraction(&Vector3::z(), 0.9);
            problem.mesh.n_tets()
        ])
        .unwrap();
    let x = jitter(&problem.mesh.vertices, &mut rng(7), 0.0008);
    let full_pattern = HessianPattern::new(&problem.mesh, &problem.attachments, FillOrdering::Amd).unwrap();
    let mut full = AssemblyBuffers::default();
    let e_full = problem.assemble(&x, &full_pattern, true, &mut full);
    let h_full = full_pattern.to_dense(full.values());

    let mask = lower_half(&problem.mesh);
    problem.set_frozen(Some(mask.clone())).unwrap();
    let frozen = problem.frozen().unwrap();
    assert!(frozen.count() > 0 && frozen.active_tets().len() < problem.mesh.n_tets());
    let pattern =
        HessianPattern::with_frozen(&problem.mesh, &problem.attachments, Some(&mask), FillOrdering::Amd).unwrap();
    assert!(
        pattern.nnz() < full_pattern.nnz(),
        "{} vs {}",
        pattern.nnz(),
        full_pattern.nnz()
    );
    let mut restricted = AssemblyBuffers::default();
    let e = problem.assemble(&x, &pattern, true, &mut restricted);
    let h = pattern.to_dense(restricted.values());
    let n = problem.mesh.n_vertices();
    let scale = h_full.amax();
    for u in 0..n {
        for v in 0..n {
            for i in 0..3 {
                for k in 0..3 {
                    let (r, c) = (3 * u + i, 3 * v + k);
                    let expected = match (mask[u], mask[v]) {
                        (false, false) => h_full[(r, c)],
                        _ if r == c => 1.0,
                        _ => 0.0,
                    };
                    assert!(
                        (h[(r, c)] - expected).abs() <= 1e-12 * scale,
                        "H[{r},{c}] = {} vs {expected} (frozen {} {})",
                        h[(r, c)],
                        mask[u],
                        mask[v]
                    );
                }
            }
        }
    }
    for (v, (g, gf)) in restricted.gradient().iter().zip(full.gradient()).enumerate() {
        let expected = if mask[v] { Vector3::zeros() } else { *gf };
        assert!(
            (g - expected).norm() <= 1e-12 * gf.norm().max(1e-9),
            "gradient of vertex {v}: {g:?} vs {expected:?}"
        );
    }
    // the energy leaves out the all-frozen tets: a constant, so differences agree
    let mut y = x.clone();
    for (p, _) in y.iter_mut().zip(&mask).filter(|(_, m)| !**m) {
        p.z += 1e-4;
    }
    let d_restricted = problem.energy(&y) - e;
    problem.set_frozen(None).unwrap();
    let d_full = problem.energy(&y) - e_full;
    assert!(
        (d_restricted - d_full).abs() <= 1e-9 * d_full.abs().max(1e-12),
        "{d_restricted} vs {d_full}"
    );
}

#[test]
fn freezing_part_of_an_equilibrium_solves_to_the_same_equilibrium_with_a_smaller_factor() {
    let (_, mut problem) = small_bar([2, 2, 8], Vector3::new(0.003, 0.0, 0.006));
    let settings = NewtonSettings {
        tolerance: 1e-10,
        ..Default::default()
    };
    let mut x = problem.mesh.vertices.clone();
    let mut full = NewtonSolver::new(&problem, settings).unwrap();
    assert!(full.solve(&problem, &mut x).unwrap().converged);
    let equilibrium = x.clone();

    let mask = lower_half(&problem.mesh);
    problem.set_frozen(Some(mask.clone())).unwrap();
    // the old solver was built for another frozen set
    assert!(matches!(full.solve(&problem, &mut x), Err(SolverError::Topology(_))));
    let mut solver = NewtonSolver::new(&problem, settings).unwrap();
    assert!(
        solver.factor_nnz() < full.factor_nnz(),
        "{} vs {}",
        solver.factor_nnz(),
        full.factor_nnz()
    );
    // disturb the free vertices only; the frozen ones stay where the equilibrium has them
    let mut start = jitter(&equilibrium, &mut rng(3), 0.0005);
    for ((s, e), m) in start.iter_mut().zip(&equilibrium).zip(&mask) {
        if *m {
            *s = *e;
        }
    }
    let report = solver.solve(&problem, &mut start).unwrap();
    assert!(report.converged, "{report}");
    let worst = start
        .iter()
        .zip(&equilibrium)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "{worst} m from the full solve's equilibrium");
    for ((s, e), m) in start.iter().zip(&equilibrium).zip(&mask) {
        if *m {
            assert_eq!(s, e, "a frozen vertex moved");
        }
    }
}

#[test]
fn a_frozen_mask_of_the_wrong_length_is_a_typed_error() {
    let (_, mut problem) = small_bar([1, 1, 2], Vector3::zeros());
    let err = problem.set_frozen(Some(vec![false; 3])).unwrap_err();
    assert!(err.to_string().contains("frozen flags"), "{err}");
    assert!(problem.frozen().is_none());
}
