//! Shared helpers for the integration tests.
#![allow(dead_code)]

use handsim::fem::{Attachment, Material};
use handsim::procedural::{StructuredMesh, box_grid};
use handsim::solver::{NewtonReport, NewtonSettings, NewtonSolver, QuasistaticProblem};
use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A random deformation gradient near the identity with entries perturbed by
/// up to `spread`; with `invert` the first column is flipped so det F < 0.
pub fn random_f(rng: &mut ChaCha8Rng, spread: f64, invert: bool) -> Matrix3<f64> {
    let mut f = Matrix3::identity() + Matrix3::from_fn(|_, _| rng.random_range(-spread..spread));
    if invert {
        f.column_mut(0).neg_mut();
    }
    f
}

pub fn snh() -> Material {
    Material::stable_neo_hookean(1e4, 0.45).unwrap()
}

pub fn stvk() -> Material {
    Material::stvk(1e4, 0.3).unwrap()
}

/// Relative error `|a - b| / max(|b|, floor)`.
pub fn rel_err(a: f64, b: f64, floor: f64) -> f64 {
    (a - b).abs() / b.abs().max(floor)
}

/// A small bar (0.04 × 0.01 × 0.01 m) with its x = 0 end attached at rest and
/// its far end attached to targets moved by `shift`.
pub fn small_bar(cells: [usize; 3], shift: Vector3<f64>) -> (StructuredMesh, QuasistaticProblem) {
    let grid = box_grid(Vector3::new(0.01, 0.01, 0.04), cells).unwrap();
    let mut problem = QuasistaticProblem::new(grid.mesh.clone(), snh());
    let nz = cells[2] as u32;
    for k in [0, nz] {
        for v in grid.layer(k) {
            let rest = problem.mesh.vertices[v];
            let target = if k == 0 { rest } else { rest + shift };
            let att = Attachment::vertex(&problem.mesh, v, 50.0, target).unwrap();
            problem.attachments.attachments.push(att);
        }
    }
    (grid, problem)
}

/// Random positions: rest positions jittered by up to `amount` metres.
pub fn jitter(rest: &[Vector3<f64>], rng: &mut ChaCha8Rng, amount: f64) -> Vec<Vector3<f64>> {
    rest.iter()
        .map(|p| p + Vector3::from_fn(|_, _| rng.random_range(-amount..amount)))
        .collect()
}

/// A fresh directory under the system temp dir, removed on drop.
pub struct TempDir(pub std::path::PathBuf);

impl TempDir {
    /// A new empty directory named after the test binary, the process and `name`.
    pub fn new(name: &str) -> Self {
        use std::sync::atomic::{AtomicUsize, Ordering};
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let dir = std::env::temp_dir().join(format!(
            "handsim-test-{}-{}-{}-{name}",
            env!("CARGO_CRATE_NAME"),
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&dir).expect("create temp dir");
        Self(dir)
    }

    /// Path of `file` in this directory.
    pub fn path(&self, file: &str) -> std::path::PathBuf {
        self.0.join(file)
    }

    /// Writes `bytes` to `file` in this directory and returns its path.
    pub fn write(&self, file: &str, bytes: impl AsRef<[u8]>) -> std::path::PathBuf {
        let path = self.path(file);
        std::fs::write(&path, bytes).expect("write test file");
        path
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A solve's positions and report.
pub type Solved = (Vec<Vector3<f64>>, NewtonReport);

/// A bar whose far end is moved along a bend over 8 frames, solved
/// warm-started frame to frame by one solver with `settings`; returns the
/// problem, the solver and each frame's positions and report.
pub fn bend_frames(settings: NewtonSettings) -> (QuasistaticProblem, NewtonSolver, Vec<Solved>) {
    let (grid, mut problem) = small_bar([2, 2, 8], Vector3::zeros());
    let mut solver = NewtonSolver::new(&problem, settings).unwrap();
    let far = grid.layer(grid.cells[2] as u32);
    let rest: Vec<Vector3<f64>> = far.iter().map(|&v| problem.mesh.vertices[v]).collect();
    let n_att = problem.attachments.len();
    let mut x = problem.mesh.vertices.clone();
    let mut out = Vec::new();
    for f in 1..=8 {
        let t = f as f64 / 8.0;
        let shift = Vector3::new(0.008 * t, 0.002 * t * t, 0.004 * t);
        for (att, p) in problem.attachments.attachments[n_att - far.len()..]
            .iter_mut()
            .zip(&rest)
        {
            att.target = p + shift;
        }
        let report = solver.solve(&problem, &mut x).unwrap();
        out.push((x.clone(), report));
    }
    (problem, solver, out)
}
