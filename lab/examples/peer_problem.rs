//! The handsim side of the peer benchmark (`lab/peers/run.sh`): one
//! quasistatic problem written to a folder of `.npy` files, and handsim's
//! projected Newton solve of it, timed.
//!
//! The problem: a spindle-shaped muscle (length 120 mm, belly radius 12 mm,
//! ends 5 mm; 10×10 cells across, 60 along, six tets a cell: 36 000 tets,
//! 7 381 vertices) of stable neo-Hookean tissue, E = 50 kPa, ν = 0.45, with a
//! contraction strain whose fibers fan out across the belly,
//! $$F_p = a\, f f^T + a^{-0.4}\,(I - f f^T),\quad a = 1 - 0.3\sin(\pi z/L)\,(1 + 0.5\,x/r_{max}),
//! \quad f = (\sin\theta, 0, \cos\theta),\ \theta = 0.25\,x/r_{max},$$
//! evaluated at each tet's rest centroid (so $\det F_p = a^{0.2} \ne 1$ and
//! $F_p$ is a full symmetric matrix), and both end caps held by zero-rest-length
//! springs of 1000 N/m per vertex: the origin's to their rest places, the
//! insertion's to their rest places turned 20° about the axis, moved 18 mm
//! (15 %) towards the origin and 6 mm sideways (+x). The solve starts at the
//! rest shape and stops when $\|g\|_\infty / f_{ref} \le 10^{-6}$, the solver's
//! own residual and default tolerance ($f_{ref} = \overline{\mu V_e^{2/3}}$).
//!
//! - `write DIR` writes the problem: `rest_vertices.npy` (n, 3) m,
//!   `tets.npy` (m, 4) uint32, `plastic_strains.npy` (m, 3, 3),
//!   `pinned.npy` (p,) uint32 and `pinned_targets.npy` (p, 3) m, and
//!   `problem.json` (E, ν, μ, λ, stiffness, tolerance, $f_{ref}$, sizes). It
//!   also writes a check configuration and what handsim computes there for
//!   the elastic energy alone (no springs): `check_x.npy`, `check_grad.npy`
//!   (n, 3) N, `check_v.npy`, `check_hv_exact.npy` and
//!   `check_hv_projected.npy` (3n,) (Hessian times `check_v`, vertex-major
//!   DOFs) and the energy in `check.json`, so that the peer can show that its
//!   energy is the same function before anything is timed.
//! - `solve DIR ROUND` reads the problem back from DIR (so both solvers see
//!   the same bits), solves it once from rest, and writes
//!   `handsim_x.npy` (n, 3) and `handsim_round_ROUND.json` (seconds per
//!   stage, iterations, residuals).
//!
//! Run: `cargo run --release -p handsim-lab --no-default-features --example peer_problem -- write DIR`,
//! then `... -- solve DIR 0`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use handsim::fem::{Attachment, Material, PlasticStrain, Tet4Mesh};
use handsim::model::{read_index_rows, read_json, read_npy, read_points, write_json, write_npy};
use handsim::procedural::spindle;
use handsim::solver::{
    AssemblyBuffers, FillOrdering, HessianPattern, NewtonSettings, NewtonSolver, QuasistaticProblem,
};
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

/// Muscle length, m.
const LENGTH: f64 = 0.12;
/// Belly radius, m.
const R_MAX: f64 = 0.012;
/// End radius, m.
const R_END: f64 = 0.005;
/// Cells across the cross-section and along the axis.
const ACROSS: usize = 10;
const ALONG: usize = 60;
/// Young's modulus, Pa, and Poisson ratio.
const YOUNG: f64 = 5e4;
const POISSON: f64 = 0.45;
/// Spring stiffness per end vertex, N/m.
const STIFFNESS: f64 = 1e3;
/// Insertion motion: towards the origin (m), sideways along +x (m), turn about the axis (rad).
const SHORTENING: f64 = 0.15 * LENGTH;
const LATERAL: f64 = 0.006;
const TWIST: f64 = 20.0 * std::f64::consts::PI / 180.0;
/// Newton iteration cap (the default, 50, is not the point here).
const MAX_ITERATIONS: usize = 200;

/// `problem.json`: everything that is not an array.
#[derive(Serialize, Deserialize)]
struct ProblemFile {
    description: String,
    energy: String,
    young_pa: f64,
    poisson: f64,
    mu_pa: f64,
    lambda_pa: f64,
    spring_stiffness_n_per_m: f64,
    tolerance: f64,
    residual: String,
    force_scale_n: f64,
    n_vertices: usize,
    n_tets: usize,
    n_pinned: usize,
}

/// `handsim_round_R.json`: one timed solve.
#[derive(Serialize)]
struct RoundFile {
    round: usize,
    threads: usize,
    converged: bool,
    iterations: usize,
    residual: f64,
    energy_j: f64,
    setup_s: f64,
    solve_s: f64,
    per_iteration_s: f64,
    assembly_s: f64,
    factorization_s: f64,
    triangular_solve_s: f64,
    line_search_s: f64,
    exact_hessian_steps: usize,
    exact_hessian_rejections: usize,
    damped_steps: usize,
    inverted_tets: usize,
    factor_nnz: usize,
    residual_history: Vec<f64>,
}

/// The contraction strain at rest point `c`.
fn plastic_strain(c: &Vector3<f64>) -> Matrix3<f64> {
    let s = c.x / R_MAX;
    let a = 1.0 - 0.3 * (std::f64::consts::PI * c.z / LENGTH).sin() * (1.0 + 0.5 * s);
    let theta = 0.25 * s;
    let f = Vector3::new(theta.sin(), 0.0, theta.cos());
    let ff = f * f.transpose();
    ff * a + (Matrix3::identity() - ff) * a.powf(-0.4)
}

/// Where the insertion's rest point `p` is pulled to.
fn insertion_target(p: &Vector3<f64>) -> Vector3<f64> {
    let axis = Vector3::new(0.0, 0.0, LENGTH);
    let turned = Rotation3::from_axis_angle(&Vector3::z_axis(), TWIST) * (p - axis) + axis;
    turned + Vector3::new(LATERAL, 0.0, -SHORTENING)
}

fn write(dir: &Path) -> Result<(), Box<dyn std::error::Error>> {
    std::fs::create_dir_all(dir)?;
    let grid = spindle(LENGTH, R_MAX, R_END, ACROSS, ALONG)?;
    let mesh = &grid.mesh;
    let strains: Vec<Matrix3<f64>> = mesh
        .tets
        .iter()
        .map(|t| plastic_strain(&(t.iter().map(|&v| mesh.vertices[v as usize]).sum::<Vector3<f64>>() / 4.0)))
        .collect();
    let origin = grid.layer(0);
    let insertion = grid.layer(ALONG as u32);
    let pinned: Vec<u32> = origin.iter().chain(&insertion).map(|&v| v as u32).collect();
    let targets: Vec<Vector3<f64>> = origin
        .iter()
        .map(|&v| mesh.vertices[v])
        .chain(insertion.iter().map(|&v| insertion_target(&mesh.vertices[v])))
        .collect();
    let flat = |v: &[Vector3<f64>]| v.iter().flat_map(|p| [p.x, p.y, p.z]).collect::<Vec<f64>>();
    let nv = mesh.n_vertices();
    write_npy(&dir.join("rest_vertices.npy"), &[nv, 3], &flat(&mesh.vertices))?;
    let tets: Vec<u32> = mesh.tets.iter().flatten().copied().collect();
    write_npy(&dir.join("tets.npy"), &[mesh.n_tets(), 4], &tets)?;
    // row-major 3×3 (symmetric, so the order does not matter)
    let fp: Vec<f64> = strains.iter().flat_map(|m| m.transpose().as_slice().to_vec()).collect();
    write_npy(&dir.join("plastic_strains.npy"), &[mesh.n_tets(), 3, 3], &fp)?;
    write_npy(&dir.join("pinned.npy"), &[pinned.len()], &pinned)?;
    write_npy(&dir.join("pinned_targets.npy"), &[pinned.len(), 3], &flat(&targets))?;
    let material = Material::stable_neo_hookean(YOUNG, POISSON)?;
    let problem = load(dir, material, STIFFNESS)?;
    let info = ProblemFile {
        description: format!(
            "spindle muscle L = {LENGTH} m, r = {R_END}..{R_MAX} m, {ACROSS}x{ACROSS}x{ALONG} cells x 6 tets; \
             contraction Fp = a f f^T + a^-0.4 (I - f f^T) per tet; end caps on springs, insertion turned \
             {:.0} deg, moved {SHORTENING} m towards the origin and {LATERAL} m along +x; solve from rest",
            TWIST.to_degrees()
        ),
        energy: "E(x) = sum_e V_e det(Fp_e) psi(Ds_e Dm_e^-1 Fp_e^-1) + sum_pinned k/2 |x_v - t_v|^2, \
                 psi(F) = mu/2 (|F|^2 - 3) + lambda'/2 (det F - alpha)^2 - mu^2/(2 lambda'), \
                 lambda' = lambda + mu, alpha = 1 + mu/lambda'"
            .into(),
        young_pa: YOUNG,
        poisson: POISSON,
        mu_pa: material.lame.mu,
        lambda_pa: material.lame.lambda,
        spring_stiffness_n_per_m: STIFFNESS,
        tolerance: NewtonSettings::default().tolerance,
        residual: "max_i |dE/dx_i| / force_scale_n, force_scale_n = mean_e mu V_e^(2/3)".into(),
        force_scale_n: problem.force_scale(),
        n_vertices: nv,
        n_tets: mesh.n_tets(),
        n_pinned: pinned.len(),
    };
    write_json(&dir.join("problem.json"), &info)?;
    write_check(dir, &problem)?;
    println!(
        "wrote {}: {} tets, {} vertices, {} pinned, f_ref {:.4e} N",
        dir.display(),
        info.n_tets,
        info.n_vertices,
        info.n_pinned,
        info.force_scale_n
    );
    Ok(())
}

/// Reads the problem's arrays back from `dir`; springs of `stiffness` (N/m).
fn load(dir: &Path, material: Material, stiffness: f64) -> Result<QuasistaticProblem, Box<dyn std::error::Error>> {
    let vertices = read_points(&dir.join("rest_vertices.npy"))?;
    let nv = vertices.len();
    let tets = read_index_rows::<4>(&dir.join("tets.npy"), nv)?;
    let mesh = Tet4Mesh::new(vertices, tets)?;
    let fp = read_npy::<f64>(&dir.join("plastic_strains.npy"))?;
    if fp.shape != [mesh.n_tets(), 3, 3] {
        return Err(format!("plastic_strains.npy has shape {:?}", fp.shape).into());
    }
    let strains: Vec<PlasticStrain> = fp
        .data
        .chunks_exact(9)
        .map(|m| PlasticStrain::from_matrix(&Matrix3::from_row_slice(m)))
        .collect();
    let pinned = read_npy::<u32>(&dir.join("pinned.npy"))?.data;
    let targets = read_points(&dir.join("pinned_targets.npy"))?;
    if pinned.len() != targets.len() || pinned.iter().any(|&v| v as usize >= nv) {
        return Err("pinned.npy and pinned_targets.npy do not match the mesh".into());
    }
    let mut problem = QuasistaticProblem::new(mesh, material);
    problem.set_strains(&strains)?;
    for (&v, t) in pinned.iter().zip(&targets) {
        let att = Attachment::vertex(&problem.mesh, v as usize, stiffness, *t)?;
        problem.attachments.attachments.push(att);
    }
    Ok(problem)
}

/// handsim's elastic energy, gradient and Hessian-vector products at a check
/// configuration between rest and the targets, with a deterministic wiggle
/// (0.3 mm) so that no symmetry hides an error.
fn write_check(dir: &Path, problem: &QuasistaticProblem) -> Result<(), Box<dyn std::error::Error>> {
    let mut elastic = problem.clone();
    elastic.attachments = Default::default();
    let x: Vec<Vector3<f64>> = elastic
        .mesh
        .vertices
        .iter()
        .enumerate()
        .map(|(v, p)| {
            let s = p.z / LENGTH;
            let wiggle = Vector3::new(
                (v as f64 * 0.731).sin(),
                (v as f64 * 1.317).sin(),
                (v as f64 * 0.173).sin(),
            );
            p + (insertion_target(p) - p) * s + wiggle * 3e-4
        })
        .collect();
    let pattern = HessianPattern::new(&elastic.mesh, &elastic.attachments, FillOrdering::Amd)?;
    let n = pattern.n_dofs;
    let v_flat: Vec<f64> = (0..n).map(|i| (0.37 * i as f64).sin()).collect();
    let mut buffers = AssemblyBuffers::default();
    let mut products = Vec::new();
    let mut energy = 0.0;
    let mut grad = Vec::new();
    for project in [false, true] {
        energy = elastic.assemble(&x, &pattern, project, &mut buffers);
        grad = buffers.gradient().to_vec();
        products.push(upper_times(&pattern, buffers.values(), &v_flat));
    }
    let flat = |v: &[Vector3<f64>]| v.iter().flat_map(|p| [p.x, p.y, p.z]).collect::<Vec<f64>>();
    write_npy(&dir.join("check_x.npy"), &[x.len(), 3], &flat(&x))?;
    write_npy(&dir.join("check_grad.npy"), &[x.len(), 3], &flat(&grad))?;
    write_npy(&dir.join("check_v.npy"), &[n], &v_flat)?;
    write_npy(&dir.join("check_hv_exact.npy"), &[n], &products[0])?;
    write_npy(&dir.join("check_hv_projected.npy"), &[n], &products[1])?;
    write_json(
        &dir.join("check.json"),
        &serde_json::json!({ "elastic_energy_j": energy, "inverted_tets": elastic.count_inverted(&x) }),
    )?;
    Ok(())
}

/// $H v$ for the symmetric matrix whose upper triangle `values` holds in
/// `pattern`'s permuted order; `v` and the result in vertex-major DOF order.
fn upper_times(pattern: &HessianPattern, values: &[f64], v: &[f64]) -> Vec<f64> {
    let n = pattern.n_dofs;
    let mut original = vec![0usize; n];
    for vert in 0..pattern.vertex_perm.len() {
        for i in 0..3 {
            original[pattern.dof(vert, i)] = 3 * vert + i;
        }
    }
    let mut out = vec![0.0; n];
    for col in 0..n {
        let c = original[col];
        for k in pattern.col_ptr[col] as usize..pattern.col_ptr[col + 1] as usize {
            let r = original[pattern.row_idx[k] as usize];
            out[r] += values[k] * v[c];
            if r != c {
                out[c] += values[k] * v[r];
            }
        }
    }
    out
}

fn solve(dir: &Path, round: usize) -> Result<(), Box<dyn std::error::Error>> {
    let info: ProblemFile = read_json(&dir.join("problem.json"))?;
    let material = Material::stable_neo_hookean(info.young_pa, info.poisson)?;
    let problem = load(dir, material, info.spring_stiffness_n_per_m)?;
    let settings = NewtonSettings {
        max_iterations: MAX_ITERATIONS,
        ..NewtonSettings::default()
    };
    let t = Instant::now();
    let mut solver = NewtonSolver::new(&problem, settings)?;
    let setup_s = t.elapsed().as_secs_f64();
    let mut x = problem.mesh.vertices.clone();
    let report = solver.solve(&problem, &mut x)?;
    println!("handsim round {round}: {report}");
    let s = report.seconds;
    let flat: Vec<f64> = x.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    write_npy(&dir.join("handsim_x.npy"), &[x.len(), 3], &flat)?;
    let record = RoundFile {
        round,
        threads: rayon::current_num_threads(),
        converged: report.converged,
        iterations: report.iterations,
        residual: report.residual,
        energy_j: report.energy,
        setup_s,
        solve_s: s.total,
        per_iteration_s: s.total / report.iterations.max(1) as f64,
        assembly_s: s.assembly,
        factorization_s: s.factorization,
        triangular_solve_s: s.solve,
        line_search_s: s.line_search,
        exact_hessian_steps: report.exact_hessian_steps,
        exact_hessian_rejections: report.exact_hessian_rejections,
        damped_steps: report.damped_steps,
        inverted_tets: report.inverted_tets,
        factor_nnz: solver.factor_nnz(),
        residual_history: report.residual_history.clone(),
    };
    write_json(&dir.join(format!("handsim_round_{round}.json")), &record)?;
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: peer_problem write DIR | peer_problem solve DIR ROUND";
    match args.iter().map(String::as_str).collect::<Vec<_>>().as_slice() {
        ["write", dir] => write(&PathBuf::from(dir)),
        ["solve", dir, round] => solve(&PathBuf::from(dir), round.parse()?),
        _ => Err(usage.into()),
    }
}
