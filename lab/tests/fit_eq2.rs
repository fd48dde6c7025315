//! The seed's Eq. 2 initial guess (and Eq. 1 for comparison):
//! finite-difference checks of the contraction derivatives of one tet
//! (material level) and of the assembled coupled gradient and Hessian of the
//! whole objective, in the subspace and per tet; the straight muscle whose
//! insertions come 20 % closer, where the fit recovers the length ratio as
//! the contraction and the muscle stays straight while with a = 1 it buckles;
//! a box constraint that holds the contraction; a fixed point at rest; and a
//! shipped muscle in the fist (quadratic convergence at the end).

#[path = "../../tests/common/mod.rs"]
mod common;

use common::*;
use handsim::fem::element::{TetElement, energy_strain_gradient};
use handsim::fem::{Attachment, AttachmentSet, Material, PlasticStrain, Tet4Mesh};
use handsim::fibers::{FiberField, FiberSettings, automatic_handles, fiber_field, organ_fiber_field};
use handsim::fit::contraction::tet::{ContractionTetRest, contraction_derivatives, contraction_energy};
use handsim::fit::{
    BbwSettings, ContractionBasis, ContractionProblem, ContractionSettings, ContractionSpace, MusclePoseSettings,
    bounded_biharmonic_weights, fit_contraction, fit_contraction_per_tet, posed_muscle,
};
use handsim::procedural::{StructuredMesh, spindle};
use handsim::skeleton::Pose;
use handsim_lab::StraightMuscle;
use nalgebra::{DVector, SVector, Vector3};
use rand::Rng;

fn unit_tet() -> Tet4Mesh {
    Tet4Mesh::new(
        vec![
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(0.01, 0.0, 0.0),
            Vector3::new(0.002, 0.011, 0.0),
            Vector3::new(0.001, 0.003, 0.009),
        ],
        vec![[0, 1, 2, 3]],
    )
    .unwrap()
}

#[test]
fn tet_contraction_derivatives_match_finite_differences() {
    let mesh = unit_tet();
    let t = mesh.tets[0];
    let mut rng = rng(61);
    for m in [snh(), stvk()] {
        for trial in 0..20 {
            let fiber = Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0)).normalize();
            let a = rng.random_range(0.6..1.5);
            let mut x = jitter(&mesh.vertices, &mut rng, 0.003);
            if trial % 5 == 4 {
                // inverted
                x[3] -= Vector3::new(0.0, 0.0, 0.015);
            }
            let rest = ContractionTetRest {
                dm_inv: &mesh.dm_inv[0],
                volume: mesh.volumes[0],
                fiber: &fiber,
            };
            let d = contraction_derivatives(&m, &rest, a, &x, &t);
            // the runtime's tet with the strain R diag(a,1,1) Rᵀ
            let strain = PlasticStrain::contraction(&fiber, a);
            let el = TetElement::new(&mesh.dm_inv[0], mesh.volumes[0], &strain);
            let (e, g) = el.energy_gradient(&m, &x, &t);
            assert!(rel_err(d.energy, e, 1e-12) < 1e-11, "energy {} vs {e}", d.energy);
            assert!(rel_err(contraction_energy(&m, &rest, a, &x, &t), e, 1e-12) < 1e-11);
            assert!((d.grad_x - g).amax() <= 1e-10 * g.amax().max(1e-9));
            // ∂E/∂a against the six-parameter strain gradient: dp/da = [f0², f1², f2², f0f1, f0f2, f1f2]
            let dpda = SVector::<f64, 6>::from([
                fiber.x * fiber.x,
                fiber.y * fiber.y,
                fiber.z * fiber.z,
                fiber.x * fiber.y,
                fiber.x * fiber.z,
                fiber.y * fiber.z,
            ]);
            // the storage order's off-diagonal parameters appear twice in F_p
            let six = energy_strain_gradient(&m, &mesh.dm_inv[0], mesh.volumes[0], &strain, &x, &t);
            let chain = (0..6).map(|k| six[k] * dpda[k]).sum::<f64>();
            let scale = m.lame.mu * mesh.volumes[0];
            assert!((d.grad_a - chain).abs() < 1e-9 * scale, "{} vs {chain}", d.grad_a);
            // in a
            let h = 1e-6;
            let at = |a: f64| contraction_derivatives(&m, &rest, a, &x, &t);
            let (plus, minus) = (at(a + h), at(a - h));
            let fd_grad = (plus.energy - minus.energy) / (2.0 * h);
            assert!(
                (d.grad_a - fd_grad).abs() < 1e-6 * scale,
                "∂E/∂a {} vs {fd_grad}",
                d.grad_a
            );
            let fd_aa = (plus.grad_a - minus.grad_a) / (2.0 * h);
            assert!(
                (d.hess_aa - fd_aa).abs() < 1e-5 * scale,
                "∂²E/∂a² {} vs {fd_aa}",
                d.hess_aa
            );
            let fd_xa = (plus.grad_x - minus.grad_x) / (2.0 * h);
            let force = m.lame.mu * mesh.volumes[0].powf(2.0 / 3.0);
            assert!((d.hess_xa - fd_xa).amax() < 1e-5 * force, "∂/∂a ∂E/∂x");
            // and the mixed derivative the other way round: ∂/∂x ∂E/∂a
            let hx = 1e-8;
            for k in 0..12 {
                let mut xp = x.clone();
                xp[k / 3][k % 3] += hx;
                let mut xm = x.clone();
                xm[k / 3][k % 3] -= hx;
                let fd = (contraction_derivatives(&m, &rest, a, &xp, &t).grad_a
                    - contraction_derivatives(&m, &rest, a, &xm, &t).grad_a)
                    / (2.0 * hx);
                assert!(
                    (d.hess_xa[k] - fd).abs() < 1e-5 * force,
                    "∂/∂x_{k} ∂E/∂a {} vs {fd}",
                    d.hess_xa[k]
                );
            }
        }
    }
}

/// A spindle with its fiber field, 3 handles and springs at both ends, the
/// insertion moved by `shift` (m).
fn small_muscle(across: usize, along: usize, handles: usize, stiffness: f64, shift: Vector3<f64>) -> Muscle {
    let grid = spindle(0.06, 0.008, 0.004, across, along).unwrap();
    let fiber = fiber_field(
        &grid.mesh,
        &grid.layer(0),
        &grid.layer(along as u32),
        &FiberSettings::default(),
    )
    .unwrap();
    let handles = automatic_handles(&grid.mesh, &fiber, handles).unwrap();
    let basis = bounded_biharmonic_weights(&grid.mesh, &handles, &BbwSettings::default()).unwrap();
    let mut attachments = AttachmentSet::default();
    for k in [0, along as u32] {
        for v in grid.layer(k) {
            let p = grid.mesh.vertices[v];
            let target = if k == 0 { p } else { p + shift };
            attachments
                .attachments
                .push(Attachment::vertex(&grid.mesh, v, stiffness, target).unwrap());
        }
    }
    Muscle {
        grid,
        fiber,
        basis,
        attachments,
        material: Material::stable_neo_hookean(5e4, 0.45).unwrap(),
    }
}

struct Muscle {
    grid: StructuredMesh,
    fiber: FiberField,
    basis: ContractionBasis,
    attachments: AttachmentSet,
    material: Material,
}

impl Muscle {
    fn problem(&self) -> ContractionProblem<'_> {
        ContractionProblem {
            mesh: &self.grid.mesh,
            material: self.material,
            fiber: &self.fiber,
            attachments: &self.attachments,
        }
    }
}

#[test]
fn assembled_gradient_and_coupled_hessian_match_finite_differences() {
    let muscle = small_muscle(1, 6, 2, 80.0, Vector3::new(0.002, 0.0, -0.01));
    let mesh = &muscle.grid.mesh;
    let n3 = 3 * mesh.n_vertices();
    let mut rng = rng(62);
    let x = jitter(&mesh.vertices, &mut rng, 0.0015);
    let settings = ContractionSettings {
        smoothness: 3.0,
        ..ContractionSettings::default()
    };
    for space in [
        ContractionSpace::Subspace(muscle.basis.tet_weights.clone()),
        ContractionSpace::PerTet,
    ] {
        let mut obj = muscle.problem().objective(space, &settings).unwrap();
        let np = obj.n_params();
        let p: Vec<f64> = (0..np).map(|_| rng.random_range(0.75..1.2)).collect();
        let parts = obj.assemble(&p, &x, false).unwrap();
        let total = obj.energy(&p, &x).total();
        assert!(
            rel_err(parts.total(), total, 1e-12) < 1e-10,
            "{} vs {total}",
            parts.total()
        );
        assert!(parts.smoothness > 0.0 && parts.elastic > 0.0 && parts.attachment > 0.0);
        let grad: Vec<f64> = obj
            .gradient_x()
            .iter()
            .flat_map(|g| [g.x, g.y, g.z])
            .chain(obj.gradient_p().iter().copied())
            .collect();
        let hessian = obj.hessian_dense();
        // central differences in every unknown (x in m, p dimensionless)
        let perturbed = |obj: &mut handsim::fit::ContractionObjective, k: usize, h: f64| {
            let (mut xs, mut ps) = (x.clone(), p.clone());
            if k < n3 {
                xs[k / 3][k % 3] += h;
            } else {
                ps[k - n3] += h;
            }
            let e = obj.energy(&ps, &xs).total();
            obj.assemble(&ps, &xs, false).unwrap();
            let g: Vec<f64> = obj
                .gradient_x()
                .iter()
                .flat_map(|g| [g.x, g.y, g.z])
                .chain(obj.gradient_p().iter().copied())
                .collect();
            (e, DVector::from_vec(g))
        };
        let g_scale = grad.iter().fold(0.0f64, |m, g| m.max(g.abs()));
        let h_scale = hessian.amax();
        for k in 0..n3 + np {
            let h = if k < n3 { 1e-8 } else { 1e-6 };
            let (ep, gp) = perturbed(&mut obj, k, h);
            let (em, gm) = perturbed(&mut obj, k, -h);
            let fd = (ep - em) / (2.0 * h);
            assert!(
                (grad[k] - fd).abs() < 1e-6 * g_scale,
                "gradient {k}: {} vs {fd}",
                grad[k]
            );
            let column = (gp - gm) / (2.0 * h);
            let err = (hessian.column(k) - &column).amax();
            assert!(
                err < 1e-6 * h_scale,
                "Hessian column {k} off by {err:e} (scale {h_scale:e})"
            );
        }
        // symmetric
        assert!((&hessian - hessian.transpose()).amax() < 1e-12 * h_scale);
    }
}

/// Largest distance of a layer centroid from the line through the end
/// centroids, and the distance between the end centroids.
fn centreline(grid: &StructuredMesh, x: &[Vector3<f64>]) -> (f64, f64) {
    let nz = grid.cells[2] as u32;
    let centroid = |k: u32| {
        let layer = grid.layer(k);
        layer.iter().fold(Vector3::zeros(), |acc, &v| acc + x[v]) / layer.len() as f64
    };
    let (a, b) = (centroid(0), centroid(nz));
    let axis = (b - a).normalize();
    let max = (0..=nz)
        .map(|k| {
            let d = centroid(k) - a;
            (d - axis * d.dot(&axis)).norm()
        })
        .fold(0.0, f64::max);
    (max, (b - a).norm())
}

#[test]
fn straight_muscle_contracts_by_the_length_ratio_and_stays_straight() {
    // the seed's straight muscle, coarser: insertions 20 % closer
    let scene = StraightMuscle {
        across: 2,
        along: 12,
        ..StraightMuscle::default()
    };
    let grid = spindle(scene.length, scene.r_max, scene.r_end, scene.across, scene.along).unwrap();
    let along = scene.along as u32;
    let fiber = fiber_field(
        &grid.mesh,
        &grid.layer(0),
        &grid.layer(along),
        &FiberSettings::default(),
    )
    .unwrap();
    let handles = automatic_handles(&grid.mesh, &fiber, 4).unwrap();
    let basis = bounded_biharmonic_weights(&grid.mesh, &handles, &BbwSettings::default()).unwrap();
    let mut attachments = AttachmentSet::default();
    for k in [0, along] {
        for v in grid.layer(k) {
            let p = grid.mesh.vertices[v];
            let shift = if k == 0 { 0.0 } else { scene.shortening * scene.length };
            let target = p - Vector3::z() * shift;
            attachments
                .attachments
                .push(Attachment::vertex(&grid.mesh, v, scene.stiffness, target).unwrap());
        }
    }
    let material = Material::stable_neo_hookean(scene.young, scene.poisson).unwrap();
    let problem = ContractionProblem {
        mesh: &grid.mesh,
        material,
        fiber: &fiber,
        attachments: &attachments,
    };
    // the scene's imperfection
    let initial: Vec<Vector3<f64>> = grid
        .mesh
        .vertices
        .iter()
        .map(|p| {
            p + Vector3::x() * (scene.imperfection * scene.length * (std::f64::consts::PI * p.z / scene.length).sin())
        })
        .collect();
    let settings = ContractionSettings::default();
    let ratio = 1.0 - scene.shortening;
    let eq2 = fit_contraction(&problem, &basis, &initial, &settings).unwrap();
    let eq1 = fit_contraction_per_tet(&problem, &initial, &settings).unwrap();
    let without = scene.run(false).unwrap();
    let (bent, _) = (without.max_lateral_deflection, without.final_length);
    for (name, fit) in [("Eq. 2", &eq2), ("Eq. 1", &eq1)] {
        let r = &fit.report;
        assert!(r.converged && r.inverted_tets == 0, "{name}: {r:?}");
        let (deflection, length) = centreline(&grid, &fit.positions);
        // every tet within 2 % of the length ratio (measured: within 1.8 % for
        // Eq. 1 and 0.7 % for Eq. 2; the fibers bend slightly near the ends)
        let (lo, hi) = r.contraction_range;
        assert!(
            (lo - ratio).abs() < 0.02 * ratio && (hi - ratio).abs() < 0.02 * ratio,
            "{name}: contraction in [{lo}, {hi}], length ratio {ratio}"
        );
        assert!((length / scene.length - ratio).abs() < 0.01, "{name}: length {length}");
        // straight: centre line within 1 % of the belly radius (a = 1 buckles by over 10 %)
        assert!(deflection < 0.01 * scene.r_max, "{name}: bent by {deflection} m");
        assert!(bent > 0.1 * scene.r_max, "a = 1 did not buckle: {bent} m");
        println!(
            "{name}: {} iterations, {:.1} ms, a in [{lo:.4}, {hi:.4}], deflection {deflection:.2e} m (a = 1: {bent:.2e} m), attachment residual {:.2e} m",
            r.iterations,
            1e3 * r.seconds.total,
            r.attachment_residual_max
        );
    }
    assert_eq!(eq2.params.len(), 4);
    for a in &eq2.params {
        assert!((a - ratio).abs() < 0.01 * ratio, "handle contraction {a}");
    }
}

#[test]
fn a_bound_holds_the_contraction_at_the_box() {
    // the insertion 20 % closer, but the contraction may not go below 0.9
    let muscle = small_muscle(1, 8, 3, 80.0, Vector3::new(0.0, 0.0, -0.012));
    let settings = ContractionSettings {
        contraction_bounds: (0.9, 10.0),
        ..ContractionSettings::default()
    };
    let x = muscle.grid.mesh.vertices.clone();
    let fit = fit_contraction(&muscle.problem(), &muscle.basis, &x, &settings).unwrap();
    let r = &fit.report;
    assert!(r.converged, "{r:?}");
    assert_eq!(r.params_at_bounds, 3);
    assert!(r.clamped_steps >= 1);
    assert!(fit.params.iter().all(|&a| a == 0.9), "{:?}", fit.params);
    // free: the contraction goes below the bound
    let free = fit_contraction(&muscle.problem(), &muscle.basis, &x, &ContractionSettings::default()).unwrap();
    assert!(free.report.converged && free.report.params_at_bounds == 0);
    assert!(free.params.iter().all(|&a| a < 0.85), "{:?}", free.params);
}

#[test]
fn the_rest_state_is_a_fixed_point() {
    let muscle = small_muscle(1, 6, 3, 80.0, Vector3::zeros());
    let settings = ContractionSettings::default();
    let x = muscle.grid.mesh.vertices.clone();
    let fit = fit_contraction(&muscle.problem(), &muscle.basis, &x, &settings).unwrap();
    assert!(fit.report.converged);
    assert_eq!(fit.report.iterations, 0);
    assert!(fit.params.iter().all(|&a| a == 1.0));
}

#[test]
fn a_shipped_muscle_in_the_fist_converges_without_inverting() {
    let model = handsim::procedural::generate_hand(0).unwrap();
    let organ = model.organ("lumbrical_2").unwrap();
    let pose_settings = MusclePoseSettings::default();
    let fiber = organ_fiber_field(organ, &pose_settings.fiber).unwrap();
    let handles = automatic_handles(&organ.mesh, &fiber, 4).unwrap();
    let basis = bounded_biharmonic_weights(&organ.mesh, &handles, &BbwSettings::default()).unwrap();
    let posed = posed_muscle(organ, &fiber, &model.skeleton, &Pose::fist(), &pose_settings).unwrap();
    let problem = ContractionProblem {
        mesh: &organ.mesh,
        material: organ.material,
        fiber: &fiber,
        attachments: &posed.attachments,
    };
    let fit = fit_contraction(&problem, &basis, &posed.initial, &ContractionSettings::default()).unwrap();
    let r = &fit.report;
    assert!(r.converged, "{r:?}");
    assert_eq!(r.inverted_tets, 0);
    assert!(r.attachment_residual_max < 1e-3, "{r:?}");
    // Newton's fast convergence at the end (exact x–x block): to a tight
    // tolerance, the last step gains over 10⁴ (measured 5e-7 → 1e-12)
    let tight = ContractionSettings {
        tolerance: 1e-11,
        ..ContractionSettings::default()
    };
    let fit = fit_contraction(&problem, &basis, &posed.initial, &tight).unwrap();
    let h = &fit.report.residual_history;
    assert!(fit.report.converged, "{h:?}");
    assert!(h[h.len() - 1] < 1e-4 * h[h.len() - 2], "{h:?}");
    println!(
        "lumbrical_2 in the fist: {} iterations, {:.1} ms, â = {:?}, attachment residual {:.3} mm",
        r.iterations,
        1e3 * r.seconds.total,
        fit.params,
        1e3 * r.attachment_residual_max
    );
}
