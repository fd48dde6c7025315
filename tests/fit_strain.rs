//! The full plastic-strain fit (`fit::strain`): finite-difference checks
//! of every derivative it uses (the element gradient with respect to the
//! log-strain parameters, its assembly, the equilibrium's shape change and
//! the adjoint gradient of the whole objective with the equilibrium
//! re-solved), and a fit on a spindle muscle that recovers the surface of a
//! known strain field.
//!
//! The "scan" of the fit test is the equilibrium surface under the known
//! strain on the **same mesh** (so the fit can reach it exactly; the
//! shipped-organ benchmark `lab/examples/fit_strain.rs` also fits against the
//! hand body's scans).

mod common;

use common::*;
use handsim::fem::element::{TetElement, gradient_strain_derivative};
use handsim::fem::{Attachment, Material, PlasticStrain};
use handsim::fit::{
    EquilibriumSensitivity, LogStrain, Smoothness, StrainFitSettings, SurfaceObjective, fit_strains,
    fit_strains_to_all, log_parameters, strains_from_log,
};
use handsim::geometry::{TargetSurface, symmetric_error};
use handsim::procedural::{StructuredMesh, spindle};
use handsim::solver::{NewtonSettings, NewtonSolver, QuasistaticProblem};
use nalgebra::Vector3;
use rand::Rng;

const LENGTH: f64 = 0.03;
const R_MAX: f64 = 0.005;

/// A 30 mm spindle muscle (E = 50 kPa, ν = 0.45) tied at both end layers;
/// the insertion's targets moved 3 mm closer and 2 mm sideways (the "pose").
fn spindle_scene(across: usize, along: usize) -> (StructuredMesh, QuasistaticProblem) {
    let grid = spindle(LENGTH, R_MAX, 0.0025, across, along).unwrap();
    let material = Material::stable_neo_hookean(5e4, 0.45).unwrap();
    let mut problem = QuasistaticProblem::new(grid.mesh.clone(), material);
    for k in [0, along as u32] {
        for v in grid.layer(k) {
            let rest = problem.mesh.vertices[v];
            let target = if k == 0 {
                rest
            } else {
                rest + Vector3::new(0.002, 0.0, -0.003)
            };
            let att = Attachment::vertex(&problem.mesh, v, 2000.0, target).unwrap();
            problem.attachments.attachments.push(att);
        }
    }
    (grid, problem)
}

/// The known strain: a mid-belly contraction along the axis (up to 25 %,
/// stronger on the +x side, so the muscle also bends) with the cross-section
/// bulging by volume preservation and growing by up to 10 % more, and a
/// shear.
fn known_strains(problem: &QuasistaticProblem) -> Vec<PlasticStrain> {
    let mesh = &problem.mesh;
    mesh.tets
        .iter()
        .map(|t| {
            let c = t.iter().map(|&v| mesh.vertices[v as usize]).sum::<Vector3<f64>>() / 4.0;
            let u = c.z / LENGTH;
            let a = 1.0 - 0.25 * (std::f64::consts::PI * u).sin() - 0.1 * c.x / R_MAX;
            let b = a.powf(-0.5) * (1.0 + 0.1 * (std::f64::consts::PI * u).sin());
            let s = PlasticStrain::fiber_strain(&Vector3::z(), a, b);
            let mut l = LogStrain::from_strain(&s);
            l.0[4] += 0.08 * (std::f64::consts::PI * u).sin();
            l.to_strain()
        })
        .collect()
}

fn random_log_field(n_tets: usize, rng: &mut rand_chacha::ChaCha8Rng, amount: f64) -> Vec<f64> {
    (0..6 * n_tets).map(|_| rng.random_range(-amount..amount)).collect()
}

fn tight_newton() -> NewtonSettings {
    NewtonSettings {
        tolerance: 1e-11,
        max_iterations: 100,
        ..NewtonSettings::default()
    }
}

/// Solves the equilibrium of `problem` under log-strains `theta` from `x`.
fn equilibrium(
    problem: &mut QuasistaticProblem,
    solver: &mut NewtonSolver,
    theta: &[f64],
    x: &[Vector3<f64>],
) -> Vec<Vector3<f64>> {
    problem.set_strains(&strains_from_log(theta)).unwrap();
    let mut out = x.to_vec();
    let report = solver.solve(problem, &mut out).unwrap();
    assert!(report.converged, "{report}");
    out
}

#[test]
fn element_force_derivative_wrt_log_strain_matches_finite_differences() {
    let (_, problem) = spindle_scene(2, 4);
    let mesh = &problem.mesh;
    let mut rng = rng(61);
    let material = *problem.material(0);
    for e in [0, 7, 20] {
        let t = mesh.tets[e];
        let x = jitter(&mesh.vertices, &mut rng, 5e-4);
        let theta: [f64; 6] = std::array::from_fn(|_| rng.random_range(-0.2..0.2));
        let (strain, jac) = LogStrain(theta).strain_and_jacobian();
        let block = gradient_strain_derivative(&material, &mesh.dm_inv[e], mesh.volumes[e], &strain, &x, &t) * jac;
        let h = 1e-6;
        for k in 0..6 {
            let grad = |s: f64| {
                let mut th = theta;
                th[k] += s;
                let el = TetElement::new(&mesh.dm_inv[e], mesh.volumes[e], &LogStrain(th).to_strain());
                el.energy_gradient(&material, &x, &t).1
            };
            let fd = (grad(h) - grad(-h)) / (2.0 * h);
            let scale = fd.amax().max(block.column(k).amax());
            for r in 0..12 {
                assert!(
                    (fd[r] - block[(r, k)]).abs() <= 1e-6 * scale,
                    "tet {e} row {r} parameter {k}: fd {} vs {}",
                    fd[r],
                    block[(r, k)]
                );
            }
        }
    }
}

#[test]
fn assembled_strain_derivative_matches_finite_differences_and_its_transpose() {
    let (_, mut problem) = spindle_scene(2, 5);
    let mut rng = rng(62);
    let n = problem.mesh.n_tets();
    let theta = random_log_field(n, &mut rng, 0.15);
    let x = jitter(&problem.mesh.vertices, &mut rng, 4e-4);
    problem.set_strains(&strains_from_log(&theta)).unwrap();
    let solver = NewtonSolver::new(&problem, NewtonSettings::default()).unwrap();
    let mut sens = EquilibriumSensitivity::new(&problem, solver.pattern()).unwrap();
    sens.linearize(&problem, &x, &theta).unwrap();
    let v = random_log_field(n, &mut rng, 1.0);
    let gv = sens.apply_strain_derivative(&v);
    let h = 1e-6;
    let grad_at = |problem: &mut QuasistaticProblem, s: f64| {
        let th: Vec<f64> = theta.iter().zip(&v).map(|(a, b)| a + s * b).collect();
        problem.set_strains(&strains_from_log(&th)).unwrap();
        let mut g = vec![Vector3::zeros(); x.len()];
        problem.energy_gradient(&x, &mut g);
        g
    };
    let (gp, gm) = (grad_at(&mut problem, h), grad_at(&mut problem, -h));
    let scale = gv.iter().map(|g| g.amax()).fold(0.0, f64::max);
    for i in 0..x.len() {
        let fd = (gp[i] - gm[i]) / (2.0 * h);
        assert!(
            (fd - gv[i]).amax() <= 1e-6 * scale,
            "vertex {i}: fd {fd:?} vs {:?}",
            gv[i]
        );
    }
    // wᵀ (G v) = (Gᵀ w)ᵀ v
    let w = jitter(&vec![Vector3::zeros(); x.len()], &mut rng, 1.0);
    let lhs: f64 = w.iter().zip(&gv).map(|(a, b)| a.dot(b)).sum();
    let rhs: f64 = sens
        .apply_strain_derivative_transpose(&w)
        .iter()
        .zip(&v)
        .map(|(a, b)| a * b)
        .sum();
    assert!(rel_err(lhs, rhs, 1e-30) < 1e-12, "{lhs} vs {rhs}");
}

#[test]
fn equilibrium_shape_change_matches_finite_differences() {
    let (_, mut problem) = spindle_scene(2, 6);
    let mut rng = rng(63);
    let n = problem.mesh.n_tets();
    let theta = random_log_field(n, &mut rng, 0.1);
    let mut solver = NewtonSolver::new(&problem, tight_newton()).unwrap();
    let rest = problem.mesh.vertices.clone();
    let x = equilibrium(&mut problem, &mut solver, &theta, &rest);
    let mut sens = EquilibriumSensitivity::new(&problem, solver.pattern()).unwrap();
    sens.linearize(&problem, &x, &theta).unwrap();
    assert!(
        !sens.projected,
        "the exact Hessian is positive definite at this stable equilibrium"
    );
    let v = random_log_field(n, &mut rng, 1.0);
    let dx = sens.shape_change(&v);
    let h = 1e-5;
    let shifted = |s: f64| -> Vec<f64> { theta.iter().zip(&v).map(|(a, b)| a + s * b).collect() };
    let xp = equilibrium(&mut problem, &mut solver, &shifted(h), &x);
    let xm = equilibrium(&mut problem, &mut solver, &shifted(-h), &x);
    let scale = dx.iter().map(|d| d.amax()).fold(0.0, f64::max);
    let worst = (0..x.len())
        .map(|i| ((xp[i] - xm[i]) / (2.0 * h) - dx[i]).amax())
        .fold(0.0, f64::max);
    assert!(worst <= 1e-5 * scale, "worst {worst:e} against scale {scale:e}");
}

#[test]
fn adjoint_gradient_of_the_fit_objective_matches_finite_differences() {
    let (_, mut problem) = spindle_scene(3, 6);
    let mut rng = rng(64);
    let n = problem.mesh.n_tets();
    let faces = handsim::fem::topology::boundary_faces(&problem.mesh.tets);
    let mut solver = NewtonSolver::new(&problem, tight_newton()).unwrap();
    let rest = problem.mesh.vertices.clone();
    // the target: the equilibrium surface under the known strain
    let known = log_parameters(&known_strains(&problem));
    let scan = equilibrium(&mut problem, &mut solver, &known, &rest);
    let target = TargetSurface::from_faces(&scan, &faces);
    // the objective at a random field, correspondences fixed at its equilibrium
    let theta = random_log_field(n, &mut rng, 0.05);
    let theta0 = random_log_field(n, &mut rng, 0.05);
    let x = equilibrium(&mut problem, &mut solver, &theta, &scan);
    let mut data = SurfaceObjective::new(&rest, &faces, 0.1, 0.5);
    let (error, _) = data.update(&x, &target);
    assert!(error.mean > 1e-5, "the fit has something to do: {error}");
    let smoothness = Smoothness::new(&problem.mesh, 1e-6, 1e-7);
    let objective = |x: &[Vector3<f64>], th: &[f64]| data.value(x) + smoothness.value(th, &theta0);
    let mut sens = EquilibriumSensitivity::new(&problem, solver.pattern()).unwrap();
    sens.linearize(&problem, &x, &theta).unwrap();
    let mut grad = sens.adjoint_gradient(&data.gradient(&x));
    for (g, r) in grad.iter_mut().zip(smoothness.gradient(&theta, &theta0)) {
        *g += r;
    }
    for trial in 0..3 {
        let v = if trial == 0 {
            grad.clone()
        } else {
            random_log_field(n, &mut rng, 1.0)
        };
        let vn = v.iter().map(|a| a * a).sum::<f64>().sqrt();
        let h = 1e-4 / vn;
        let shifted = |s: f64| -> Vec<f64> { theta.iter().zip(&v).map(|(a, b)| a + s * b).collect() };
        let jp = objective(&equilibrium(&mut problem, &mut solver, &shifted(h), &x), &shifted(h));
        let jm = objective(&equilibrium(&mut problem, &mut solver, &shifted(-h), &x), &shifted(-h));
        let fd = (jp - jm) / (2.0 * h);
        let an: f64 = grad.iter().zip(&v).map(|(a, b)| a * b).sum();
        assert!(
            rel_err(an, fd, 1e-30) < 1e-5,
            "direction {trial}: adjoint {an:e} vs fd {fd:e}"
        );
    }
}

#[test]
fn fit_recovers_the_surface_of_a_known_strain_on_a_spindle() {
    // 3 × 3 × 10 cells: 540 tets, 30 mm long, 10 mm thick at the belly
    let (_, mut problem) = spindle_scene(3, 10);
    let faces = handsim::fem::topology::boundary_faces(&problem.mesh.tets);
    let mut solver = NewtonSolver::new(&problem, tight_newton()).unwrap();
    let rest = problem.mesh.vertices.clone();
    let known = log_parameters(&known_strains(&problem));
    let scan = equilibrium(&mut problem, &mut solver, &known, &rest);
    let target = TargetSurface::from_faces(&scan, &faces);
    // start: identity strains, their equilibrium at the pose
    let identity = vec![PlasticStrain::IDENTITY; problem.mesh.n_tets()];
    let start = equilibrium(&mut problem, &mut solver, &log_parameters(&identity), &rest);
    let settings = StrainFitSettings::default();
    let fit = fit_strains(&mut problem, &faces, &target, &identity, &start, &settings).unwrap();
    let r = &fit.report;
    println!(
        "spindle fit: {} tets, {} outer / {} steps / {} CG / {} Newton iterations, {:.2} s; error {} -> {}",
        problem.mesh.n_tets(),
        r.outer_iterations,
        r.steps,
        r.cg_iterations,
        r.newton_iterations,
        r.seconds.total,
        r.error_before,
        r.error_after
    );
    println!(
        "target to organ: {} -> {}",
        r.reverse_error_before, r.reverse_error_after
    );
    for h in &r.history {
        println!(
            "  organ to target {} | target to organ {} | J {:.3e}",
            h.error, h.reverse_error, h.objective
        );
    }
    assert!(
        r.error_before.mean > 0.3e-3,
        "identity is far from the scan: {}",
        r.error_before
    );
    // the fitted equilibrium matches the scan both ways (mean < 0.05 mm, max < 0.15 mm on a
    // 30 mm organ; what is left is the faceting of 12 vertices around the belly sliding
    // against the scan's) and its strains are SPD
    let (to_scan, from_scan) = symmetric_error(&fit.positions, &faces, &target);
    for e in [r.error_after, r.reverse_error_after, to_scan, from_scan] {
        assert!(e.mean < 0.05e-3 && e.max < 0.15e-3, "surface error after the fit: {e}");
    }
    assert!(fit.strains.iter().all(|s| s.is_spd()));
    assert_eq!(r.inverted_tets, 0);
    assert_eq!(r.projected_hessians, 0);
    // the fitted strains are an equilibrium: re-solving from rest at the pose gives the same shape
    let mut x = fit.positions.clone();
    let check = solver.solve(&problem, &mut x).unwrap();
    assert!(check.converged && check.iterations <= 1, "{check}");
}

/// Fitting one strain field to several scans at once (a muscle at the
/// example poses its pose space cannot tell apart): twice the same scan is
/// the same fit as once, and two different scans give a shape between them,
/// with the pooled errors the means of each scan's.
#[test]
fn a_fit_to_several_scans_at_once_lands_between_them() {
    let (_, mut problem) = spindle_scene(2, 8);
    let faces = handsim::fem::topology::boundary_faces(&problem.mesh.tets);
    let mut solver = NewtonSolver::new(&problem, tight_newton()).unwrap();
    let rest = problem.mesh.vertices.clone();
    let known = log_parameters(&known_strains(&problem));
    let half: Vec<f64> = known.iter().map(|v| 0.2 * v).collect();
    let x_half = equilibrium(&mut problem, &mut solver, &half, &rest);
    let targets = [
        TargetSurface::from_faces(&equilibrium(&mut problem, &mut solver, &known, &rest), &faces),
        TargetSurface::from_faces(&x_half, &faces),
    ];
    let identity = vec![PlasticStrain::IDENTITY; problem.mesh.n_tets()];
    let start = equilibrium(&mut problem, &mut solver, &log_parameters(&identity), &rest);
    let settings = StrainFitSettings::default();
    let once = fit_strains(&mut problem, &faces, &targets[0], &identity, &start, &settings).unwrap();
    let twice = fit_strains_to_all(
        &mut problem,
        &faces,
        &[targets[0].clone(), targets[0].clone()],
        &identity,
        &start,
        &settings,
        |_| {},
    )
    .unwrap();
    let gap = |a: &[Vector3<f64>], b: &[Vector3<f64>]| a.iter().zip(b).map(|(p, q)| (p - q).norm()).fold(0.0, f64::max);
    // (not bit for bit: the terms are summed in another order, and the fit's
    // line searches and CG iterations amplify the rounding a little)
    assert!(
        gap(&once.positions, &twice.positions) < 1e-6,
        "{} m",
        gap(&once.positions, &twice.positions)
    );
    let both = fit_strains_to_all(&mut problem, &faces, &targets, &identity, &start, &settings, |_| {}).unwrap();
    let each: Vec<_> = targets
        .iter()
        .map(|t| symmetric_error(&both.positions, &faces, t))
        .collect();
    let r = &both.report;
    assert!((r.error_after.mean - 0.5 * (each[0].0.mean + each[1].0.mean)).abs() < 1e-12);
    assert!((r.reverse_error_after.max - each[0].1.max.max(each[1].1.max)).abs() < 1e-12);
    // the scans are apart; the joint fit is nearer to each than they are to each other
    let apart = symmetric_error(&x_half, &faces, &targets[0]).0.mean;
    assert!(apart > 0.2e-3, "{apart} m");
    for (a, b) in &each {
        assert!(a.mean < apart && b.mean < apart, "{a} | {b} vs {apart} m apart");
    }
}

#[test]
fn a_shipped_muscle_tied_to_its_posed_bones_fits_its_ground_truth_equilibrium() {
    use handsim::fibers::EmptyRegion;
    use handsim::fit::{AttachedOrgan, AttachedOrganSettings};
    use handsim::groundtruth::{GroundTruthField, GroundTruthSettings, example_poses};
    let model = handsim::procedural::generate_hand(0).unwrap();
    let field = GroundTruthField::new(&model, &GroundTruthSettings::default()).unwrap();
    let index = model.organs.iter().position(|o| o.name == "lumbrical_2").unwrap();
    let organ = &model.organs[index];
    // the body's rule ties only the origin ball (the insertion ball misses the coarse mesh);
    // the default ties the cap nearest to the insertion as well
    let body_rule = AttachedOrganSettings {
        empty_region: EmptyRegion::Fail,
        ..AttachedOrganSettings::default()
    };
    let free_end = AttachedOrgan::new(organ, &model.skeleton, &body_rule).unwrap();
    assert!(free_end.tied[0] > 0 && free_end.tied[1] == 0, "{:?}", free_end.tied);
    let mut scene = AttachedOrgan::new(organ, &model.skeleton, &AttachedOrganSettings::default()).unwrap();
    assert!(scene.tied[0] > 0 && scene.tied[1] > 0, "{:?}", scene.tied);
    let pose = example_poses().into_iter().find(|p| p.name == "point").unwrap();
    let settings = StrainFitSettings::default();
    let mut solver = NewtonSolver::new(&scene.problem, settings.newton).unwrap();
    // the "scan": the muscle's equilibrium under the ground truth, same mesh and ties
    let mut truth = scene.problem.mesh.vertices.clone();
    let (_, converged) = scene
        .solve_to_pose(
            &mut solver,
            &model.skeleton,
            &pose.pose,
            4,
            |_, q| field.organ_strains(index, q),
            &mut truth,
        )
        .unwrap();
    assert!(converged);
    let target = TargetSurface::from_faces(&truth, &scene.surface);
    let identity = vec![PlasticStrain::IDENTITY; organ.mesh.n_tets()];
    let mut start = scene.problem.mesh.vertices.clone();
    scene
        .solve_to_pose(
            &mut solver,
            &model.skeleton,
            &pose.pose,
            4,
            |_, _| identity.clone(),
            &mut start,
        )
        .unwrap();
    let fit = fit_strains(
        &mut scene.problem,
        &scene.surface,
        &target,
        &identity,
        &start,
        &settings,
    )
    .unwrap();
    let r = &fit.report;
    println!(
        "lumbrical_2 at 'point': {} -> {} ({} outer, {} steps, {:.2} s)",
        r.error_before, r.error_after, r.outer_iterations, r.steps, r.seconds.total
    );
    assert!(r.error_before.mean > 0.05e-3, "{}", r.error_before);
    assert!(
        r.error_after.mean < 0.01e-3 && r.reverse_error_after.mean < 0.01e-3,
        "{}",
        r.error_after
    );
    assert!(
        r.error_after.max < 0.05e-3 && r.reverse_error_after.max < 0.05e-3,
        "{}",
        r.error_after
    );
    assert_eq!(r.tets_at_bound, 0);
}
