//! The seed's straight-muscle experiment (Zheng et al. 2022, supplementary §1):
//! a spindle-shaped muscle attached at both ends whose insertions move closer
//! by a fraction $s$ of its length.
//!
//! - Without a contraction strain ($F_p = I$) the nearly incompressible muscle
//!   cannot shorten without bulging, and it buckles sideways instead.
//! - With the contraction strain $F_p = R\,\mathrm{diag}(a,1,1)\,R^T$, $a = 1 - s$,
//!   along the fiber (the spindle axis), its rest length shortens with the
//!   insertions and it stays straight.
//!
//! - The seed's method ([`StraightMuscle::fit_eq2`]): the contraction is not
//!   prescribed but found by the Eq. 2 initial guess
//!   ([`handsim::fit::fit_contraction`]: fiber field, 4 handle tets, bounded
//!   biharmonic basis) with the insertions at their final place; it finds
//!   $a \approx 1 - s$ and the muscle stays straight.
//!
//! A real muscle is never perfectly straight: every run starts from the same
//! small lateral imperfection $\delta(z) = \epsilon L \sin(\pi z / L)$ that seeds the
//! buckling mode. The insertion moves in load steps, each a warm-started
//! quasistatic solve (the Eq. 2 fit takes the final place in one solve).
//!
//! Shape measures: the centre line is the polyline through the centroids of
//! the cross-section layers; its largest distance from the line through the
//! end centroids is the lateral deflection, its length over the rest length
//! $L$ the length ratio (about 1 for a muscle that bends instead of
//! shortening, $1 - s$ for one that contracts).

use nalgebra::Vector3;

use super::SceneError;
use handsim::fem::{Attachment, AttachmentSet, Material, PlasticStrain};
use handsim::fibers::{FiberSettings, automatic_handles, fiber_field};
use handsim::fit::{
    BbwSettings, ContractionProblem, ContractionReport, ContractionSettings, bounded_biharmonic_weights,
    fit_contraction,
};
use handsim::procedural::{StructuredMesh, spindle};
use handsim::solver::{NewtonReport, NewtonSettings, NewtonSolver, QuasistaticProblem, SolverError};

/// Parameters of the experiment (SI units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StraightMuscle {
    /// Muscle length, m. Default 0.12.
    pub length: f64,
    /// Belly radius, m. Default 0.012.
    pub r_max: f64,
    /// Tendon-end radius, m. Default 0.005.
    pub r_end: f64,
    /// Cells across the cross-section. Default 4.
    pub across: usize,
    /// Cells along the axis. Default 24.
    pub along: usize,
    /// Young's modulus, Pa. Default 50 kPa (relaxed skeletal muscle, order of magnitude).
    pub young: f64,
    /// Poisson ratio. Default 0.45 (nearly incompressible).
    pub poisson: f64,
    /// Attachment spring stiffness per end vertex, N/m. Default 100.
    pub stiffness: f64,
    /// Fraction of the length by which the insertions come closer. Default 0.2.
    pub shortening: f64,
    /// Load steps. Default 10.
    pub steps: usize,
    /// Imperfection amplitude as a fraction of the length. Default 1e-4.
    pub imperfection: f64,
    /// Newton settings. Default: the solver defaults with an iteration cap of
    /// 200, because the load step in which the muscle buckles first approaches
    /// the unstable straight equilibrium (a saddle) and then leaves it, which
    /// takes projected Newton 40–60 iterations.
    pub newton: NewtonSettings,
}

impl Default for StraightMuscle {
    fn default() -> Self {
        Self {
            length: 0.12,
            r_max: 0.012,
            r_end: 0.005,
            across: 4,
            along: 24,
            young: 5e4,
            poisson: 0.45,
            stiffness: 100.0,
            shortening: 0.2,
            steps: 10,
            imperfection: 1e-4,
            newton: NewtonSettings {
                max_iterations: 200,
                ..NewtonSettings::default()
            },
        }
    }
}

/// What one run produced.
#[derive(Clone, Debug)]
pub struct StraightMuscleOutcome {
    /// Whether the contraction strain was applied.
    pub contraction: bool,
    /// Largest distance of a cross-section centroid from the line through the end centroids, m.
    pub max_lateral_deflection: f64,
    /// Distance between the end-cap centroids at the end, m.
    pub final_length: f64,
    /// Length of the centre line (through the layer centroids) at the end, m.
    pub centerline_length: f64,
    /// Number of tets.
    pub n_tets: usize,
    /// Newton report of every load step.
    pub reports: Vec<NewtonReport>,
    /// Final positions.
    pub positions: Vec<Vector3<f64>>,
}

impl StraightMuscle {
    /// Runs the experiment with or without the contraction strain.
    pub fn run(&self, contraction: bool) -> Result<StraightMuscleOutcome, SolverError> {
        let mut run = self.start(contraction)?;
        while run.step()?.is_some() {}
        Ok(run.outcome())
    }

    /// Sets the experiment up for stepping (the muscle at rest, with the
    /// imperfection, no load step taken).
    pub fn start(&self, contraction: bool) -> Result<StraightMuscleRun, SolverError> {
        let grid = spindle(self.length, self.r_max, self.r_end, self.across, self.along)
            .map_err(|e| SolverError::Setup(format!("spindle mesh: {e}")))?;
        let material = Material::stable_neo_hookean(self.young, self.poisson)
            .map_err(|e| SolverError::Setup(format!("material: {e}")))?;
        let mut problem = QuasistaticProblem::new(grid.mesh.clone(), material);
        let origin = grid.layer(0);
        let insertion = grid.layer(self.along as u32);
        for &v in origin.iter().chain(&insertion) {
            let att = Attachment::vertex(&problem.mesh, v, self.stiffness, problem.mesh.vertices[v])
                .map_err(|e| SolverError::Setup(format!("attachment: {e}")))?;
            problem.attachments.attachments.push(att);
        }
        let n_origin = origin.len();
        let solver = NewtonSolver::new(&problem, self.newton)?;
        let x = self.imperfect(&grid);
        Ok(StraightMuscleRun {
            scene: *self,
            contraction,
            grid,
            problem,
            solver,
            insertion,
            n_origin,
            x,
            reports: Vec::with_capacity(self.steps),
        })
    }
}

/// What the seed's Eq. 2 fit of the straight muscle produced
/// ([`StraightMuscle::fit_eq2`]).
#[derive(Clone, Debug)]
pub struct StraightMuscleFit {
    /// Largest distance of a cross-section centroid from the line through the end centroids, m.
    pub max_lateral_deflection: f64,
    /// Distance between the end-cap centroids, m.
    pub final_length: f64,
    /// Length of the centre line (through the layer centroids), m.
    pub centerline_length: f64,
    /// (n_tets) the fitted contraction $a_t$ of every tet.
    pub contraction: Vec<f64>,
    /// The contraction of each handle, $\hat a$.
    pub handle_contraction: Vec<f64>,
    /// Number of tets.
    pub n_tets: usize,
    /// The fit's report (iterations, convergence, inverted tets, time).
    pub report: ContractionReport,
    /// The equilibrium positions, m.
    pub positions: Vec<Vector3<f64>>,
}

impl StraightMuscle {
    /// The seed's method: the Eq. 2 contraction fit ([`handsim::fit::fit_contraction`],
    /// default settings) with `handles` handle tets, the insertion at its
    /// final place (shortened by [`Self::shortening`]), from the imperfect
    /// rest shape, in one solve.
    pub fn fit_eq2(&self, handles: usize) -> Result<StraightMuscleFit, SceneError> {
        let grid = spindle(self.length, self.r_max, self.r_end, self.across, self.along)
            .map_err(|e| SceneError::Setup(format!("spindle mesh: {e}")))?;
        let along = self.along as u32;
        let fiber = fiber_field(
            &grid.mesh,
            &grid.layer(0),
            &grid.layer(along),
            &FiberSettings::default(),
        )?;
        let handle_tets = automatic_handles(&grid.mesh, &fiber, handles)?;
        let basis = bounded_biharmonic_weights(&grid.mesh, &handle_tets, &BbwSettings::default())?;
        let mut attachments = AttachmentSet::default();
        for k in [0, along] {
            let shift = if k == 0 { 0.0 } else { self.shortening * self.length };
            for v in grid.layer(k) {
                let target = grid.mesh.vertices[v] - Vector3::z() * shift;
                let att = Attachment::vertex(&grid.mesh, v, self.stiffness, target)
                    .map_err(|e| SceneError::Setup(format!("attachment: {e}")))?;
                attachments.attachments.push(att);
            }
        }
        let material = Material::stable_neo_hookean(self.young, self.poisson)
            .map_err(|e| SceneError::Setup(format!("material: {e}")))?;
        let problem = ContractionProblem {
            mesh: &grid.mesh,
            material,
            fiber: &fiber,
            attachments: &attachments,
        };
        let initial = self.imperfect(&grid);
        let fit = fit_contraction(&problem, &basis, &initial, &ContractionSettings::default())?;
        let (max_lateral_deflection, final_length, centerline_length) = centerline_deflection(&grid, &fit.positions);
        Ok(StraightMuscleFit {
            max_lateral_deflection,
            final_length,
            centerline_length,
            contraction: fit.contraction,
            handle_contraction: fit.params,
            n_tets: grid.mesh.n_tets(),
            report: fit.report,
            positions: fit.positions,
        })
    }

    /// The rest positions with the lateral imperfection (module docs), m.
    fn imperfect(&self, grid: &StructuredMesh) -> Vec<Vector3<f64>> {
        grid.mesh
            .vertices
            .iter()
            .map(|p| {
                p + Vector3::x() * (self.imperfection * self.length * (std::f64::consts::PI * p.z / self.length).sin())
            })
            .collect()
    }
}

/// One run of the experiment, stepped load step by load step (for recording
/// or inspecting every step).
#[derive(Debug)]
pub struct StraightMuscleRun {
    scene: StraightMuscle,
    contraction: bool,
    grid: StructuredMesh,
    problem: QuasistaticProblem,
    solver: NewtonSolver,
    insertion: Vec<usize>,
    n_origin: usize,
    /// (n_vertices) current positions, m.
    x: Vec<Vector3<f64>>,
    reports: Vec<NewtonReport>,
}

impl StraightMuscleRun {
    /// Takes the next load step: moves the insertion, updates the contraction
    /// strain and solves. `None` once all steps are done.
    pub fn step(&mut self) -> Result<Option<&NewtonReport>, SolverError> {
        let sc = &self.scene;
        let step = self.reports.len() + 1;
        if step > sc.steps {
            return Ok(None);
        }
        let s = sc.shortening * step as f64 / sc.steps as f64;
        let n_origin = self.n_origin;
        for (i, att) in self
            .problem
            .attachments
            .attachments
            .iter_mut()
            .enumerate()
            .skip(n_origin)
        {
            let rest = self.problem.mesh.vertices[self.insertion[i - n_origin]];
            att.target = rest - Vector3::z() * (s * sc.length);
        }
        if self.contraction {
            let strains = vec![PlasticStrain::contraction(&Vector3::z(), 1.0 - s); self.problem.mesh.n_tets()];
            self.problem
                .set_strains(&strains)
                .map_err(|e| SolverError::Setup(format!("strain: {e}")))?;
        }
        let report = self.solver.solve(&self.problem, &mut self.x)?;
        self.reports.push(report);
        Ok(self.reports.last())
    }

    /// The problem (mesh, current strains, attachments).
    pub fn problem(&self) -> &QuasistaticProblem {
        &self.problem
    }

    /// (n_vertices) current positions, m.
    pub fn positions(&self) -> &[Vector3<f64>] {
        &self.x
    }

    /// Load steps taken so far.
    pub fn steps_taken(&self) -> usize {
        self.reports.len()
    }

    /// What the run produced so far.
    pub fn outcome(&self) -> StraightMuscleOutcome {
        let (max_lateral_deflection, final_length, centerline_length) = centerline_deflection(&self.grid, &self.x);
        StraightMuscleOutcome {
            contraction: self.contraction,
            max_lateral_deflection,
            final_length,
            centerline_length,
            n_tets: self.problem.mesh.n_tets(),
            reports: self.reports.clone(),
            positions: self.x.clone(),
        }
    }
}

/// Largest distance of a layer centroid from the line through the two end
/// centroids, the distance between the end centroids, and the length of the
/// polyline through the layer centroids, m.
fn centerline_deflection(grid: &StructuredMesh, x: &[Vector3<f64>]) -> (f64, f64, f64) {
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
    let length = (1..=nz).map(|k| (centroid(k) - centroid(k - 1)).norm()).sum();
    (max, (b - a).norm(), length)
}
