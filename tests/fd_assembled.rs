//! Assembled global energy, gradient and Hessian against finite differences;
//! parallel assembly against the serial gradient; PSD of the projected global
//! Hessian; attachments (vertex and embedded) against finite differences.

mod common;

use common::*;
use handsim::fem::{Attachment, PlasticStrain};
use handsim::solver::{AssemblyBuffers, FillOrdering, HessianPattern};
use nalgebra::Vector3;
use rand::Rng;

fn setup(seed: u64) -> (handsim::solver::QuasistaticProblem, Vec<Vector3<f64>>) {
    let (_, mut problem) = small_bar([2, 2, 3], Vector3::new(0.0, 0.003, -0.005));
    let mut rng = rng(seed);
    // an embedded attachment too, and gravity
    let p = Vector3::new(0.004, 0.006, 0.02);
    let tet = (0..problem.mesh.n_tets())
        .find(|&e| {
            let b = handsim::fem::attachment::barycentric(&problem.mesh.vertices, &problem.mesh.tets[e], &p);
            b.iter().all(|&w| w >= 0.0)
        })
        .unwrap();
    let att = Attachment::embedded(&problem.mesh, tet, &p, 80.0, p + Vector3::new(0.002, 0.0, 0.0)).unwrap();
    problem.attachments.attachments.push(att);
    // a sliding (sheath) spring on a vertex: free along (0.3, 0.1, 1)
    let sheath = Attachment::vertex(
        &problem.mesh,
        7,
        60.0,
        problem.mesh.vertices[7] + Vector3::new(0.001, -0.001, 0.002),
    )
    .unwrap()
    .sliding(Vector3::new(0.3, 0.1, 1.0));
    problem.attachments.attachments.push(sheath);
    // a tie of a far vertex to the embedded point (a 5-vertex attachment, off the tets' pattern)
    let far = problem.mesh.n_vertices() - 1;
    problem
        .attachments
        .attachments
        .push(Attachment::tie(&problem.mesh, far, tet, 40.0).unwrap());
    // a contact plane 3 mm into vertex 11 (pressed whatever the jitter)
    let n = Vector3::new(0.5, -0.2, 1.0).normalize();
    let contact = Attachment::vertex(&problem.mesh, 11, 90.0, problem.mesh.vertices[11] + n * 3e-3)
        .unwrap()
        .contact(n);
    problem.attachments.attachments.push(contact);
    problem.gravity = Some(Vector3::new(0.0, -9.81, 0.0));
    let strains: Vec<_> = (0..problem.mesh.n_tets())
        .map(|_| {
            PlasticStrain::contraction(
                &Vector3::new(rng.random_range(-1.0..1.0), 0.3, 1.0),
                rng.random_range(0.8..1.1),
            )
        })
        .collect();
    problem.set_strains(&strains).unwrap();
    let x = jitter(&problem.mesh.vertices, &mut rng, 0.0015);
    (problem, x)
}

#[test]
fn assembled_gradient_and_hessian_match_finite_differences() {
    let (problem, x) = setup(20);
    let n = problem.mesh.n_vertices();
    let mut grad = vec![Vector3::zeros(); n];
    problem.energy_gradient(&x, &mut grad);
    let pattern = HessianPattern::new(&problem.mesh, &problem.attachments, FillOrdering::NestedDissection).unwrap();
    let mut buffers = AssemblyBuffers::default();
    let e_assembled = problem.assemble(&x, &pattern, false, &mut buffers);
    assert!(rel_err(e_assembled, problem.energy(&x), 1e-30) < 1e-12);
    // parallel assembly gradient == serial gradient
    for v in 0..n {
        assert!((buffers.gradient()[v] - grad[v]).norm() < 1e-12 * (1.0 + grad[v].norm()));
    }
    let hess = pattern.to_dense(buffers.values());
    let gscale = grad.iter().map(|g| g.amax()).fold(0.0, f64::max);
    let hscale = hess.amax();
    let step = 1e-7;
    let mut gp = vec![Vector3::zeros(); n];
    let mut gm = vec![Vector3::zeros(); n];
    for d in 0..3 * n {
        let (v, i) = (d / 3, d % 3);
        let mut xp = x.clone();
        let mut xm = x.clone();
        xp[v][i] += step;
        xm[v][i] -= step;
        let fd_e = (problem.energy(&xp) - problem.energy(&xm)) / (2.0 * step);
        assert!(
            (grad[v][i] - fd_e).abs() < 1e-6 * gscale,
            "grad[{d}] {} vs fd {fd_e}",
            grad[v][i]
        );
        problem.energy_gradient(&xp, &mut gp);
        problem.energy_gradient(&xm, &mut gm);
        for r in 0..3 * n {
            let fd = (gp[r / 3][r % 3] - gm[r / 3][r % 3]) / (2.0 * step);
            assert!(
                (hess[(r, d)] - fd).abs() < 1e-5 * hscale,
                "H[{r},{d}] {} vs fd {fd}",
                hess[(r, d)]
            );
        }
    }
}

#[test]
fn projected_global_hessian_is_psd_for_random_and_inverted_states() {
    let (problem, mut x) = setup(21);
    let pattern = HessianPattern::new(&problem.mesh, &problem.attachments, FillOrdering::Amd).unwrap();
    let mut buffers = AssemblyBuffers::default();
    for trial in 0..3 {
        if trial == 2 {
            // flip a whole slab of vertices through the bar's axis plane
            for p in x.iter_mut().filter(|p| p.z > 0.015 && p.z < 0.03) {
                p.x = 0.01 - p.x;
            }
            assert!(problem.count_inverted(&x) > 0);
        }
        problem.assemble(&x, &pattern, true, &mut buffers);
        let h = pattern.to_dense(buffers.values());
        let min = h.clone().symmetric_eigen().eigenvalues.min();
        assert!(
            min > -1e-9 * h.amax(),
            "trial {trial}: projected Hessian eigenvalue {min}"
        );
        problem.assemble(&x, &pattern, false, &mut buffers);
        let exact_min = pattern.to_dense(buffers.values()).symmetric_eigen().eigenvalues.min();
        if trial == 2 {
            assert!(
                exact_min < 0.0,
                "the inverted state should have an indefinite exact Hessian"
            );
        }
        x = jitter(&x, &mut rng(30 + trial as u64), 0.002);
    }
}

#[test]
fn orderings_assemble_the_same_matrix() {
    let (problem, x) = setup(22);
    let mut dense = Vec::new();
    for ordering in [
        FillOrdering::Amd,
        FillOrdering::VertexAmd,
        FillOrdering::NestedDissection,
    ] {
        let pattern = HessianPattern::new(&problem.mesh, &problem.attachments, ordering).unwrap();
        let mut buffers = AssemblyBuffers::default();
        problem.assemble(&x, &pattern, true, &mut buffers);
        dense.push(pattern.to_dense(buffers.values()));
    }
    for d in &dense[1..] {
        assert!((d - &dense[0]).amax() < 1e-12 * dense[0].amax());
    }
}

#[test]
fn attachment_energy_gradient_hessian_match_finite_differences() {
    let (_, problem) = small_bar([1, 1, 2], Vector3::zeros());
    let mut rng = rng(23);
    let p = Vector3::new(0.003, 0.002, 0.01);
    let plain = Attachment::embedded(&problem.mesh, 3, &p, 120.0, Vector3::new(0.01, -0.002, 0.012)).unwrap();
    let sliding = plain.sliding(Vector3::new(1.0, -0.5, 0.2));
    // sliding along s: moving the target along s changes nothing
    let s_dir = sliding.slide.unwrap();
    let mut moved = sliding;
    moved.target += s_dir * 0.003;
    assert!((moved.energy(&problem.mesh.vertices) - sliding.energy(&problem.mesh.vertices)).abs() < 1e-15);
    // the material point is reproduced at rest
    assert!((plain.point(&problem.mesh.vertices) - p).norm() < 1e-15);
    // a tie of a vertex to a point embedded in a tet: zero at rest
    let tie = Attachment::tie(&problem.mesh, 0, 5, 80.0).unwrap();
    assert_eq!(tie.len, 5);
    assert!(tie.energy(&problem.mesh.vertices).abs() < 1e-20);
    // contact planes: one pressed into (g = -2 mm), one clear of (g = +2 mm) the material point
    let n = Vector3::new(0.2, 1.0, -0.3).normalize();
    let pressed = Attachment::embedded(&problem.mesh, 3, &p, 150.0, p + n * 2e-3)
        .unwrap()
        .contact(n);
    let clear = Attachment::embedded(&problem.mesh, 3, &p, 150.0, p - n * 2e-3)
        .unwrap()
        .contact(n);
    assert!(pressed.energy(&problem.mesh.vertices) > 0.0);
    assert_eq!(clear.energy(&problem.mesh.vertices), 0.0);
    for att in [plain, sliding, tie, pressed, clear] {
        let x = jitter(&problem.mesh.vertices, &mut rng, 0.0002);
        let mut grad = vec![Vector3::zeros(); x.len()];
        att.add_gradient(&x, &mut grad);
        let h = 1e-7;
        for slot in 0..att.len as usize {
            let v = att.vertices[slot] as usize;
            for i in 0..3 {
                let mut xp = x.clone();
                let mut xm = x.clone();
                xp[v][i] += h;
                xm[v][i] -= h;
                let fd = (att.energy(&xp) - att.energy(&xm)) / (2.0 * h);
                assert!((grad[v][i] - fd).abs() < 1e-7, "attachment grad {} vs {fd}", grad[v][i]);
                let mut gp = vec![Vector3::zeros(); x.len()];
                let mut gm = vec![Vector3::zeros(); x.len()];
                att.add_gradient(&xp, &mut gp);
                att.add_gradient(&xm, &mut gm);
                for other in 0..att.len as usize {
                    let u = att.vertices[other] as usize;
                    if att.vertices[..att.len as usize]
                        .iter()
                        .filter(|&&w| w as usize == u)
                        .count()
                        > 1
                    {
                        continue; // a repeated vertex: its blocks add up
                    }
                    let fd_h = (gp[u] - gm[u]) / (2.0 * h);
                    let block = att.hessian_block(&x, other, slot);
                    assert!(
                        (block.column(i) - fd_h).norm() < 1e-6,
                        "attachment Hessian block ({other},{slot})"
                    );
                }
            }
        }
    }
}
