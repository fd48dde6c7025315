//! Inverted and collapsing starts: the material stability case.
//!
//! St. Venant–Kirchhoff, $\psi = \mu\|E\|^2 + \frac{\lambda}{2}(\mathrm{tr}\,E)^2$ with
//! $E = \frac12(F^TF - I)$, sees $F$ only through $F^TF$, so a reflected tet
//! ($F = \mathrm{diag}(1, 1, -1)$) has zero energy and an inverted region can be
//! a stable equilibrium; under compression its stress softens and the tet
//! collapses through zero volume (Irving et al. 2004). Stable neo-Hookean
//! penalizes $(\det F - \alpha)^2$, which is large for $\det F < 0$, and pushes
//! inverted tets back (Smith et al. 2018). Each start is solved with both
//! (same Lamé parameters, same springs, same projected Newton):
//! - [`InvertedStart::MirroredBlock`]: a 1 cm cube (4³ cells) with its
//!   bottom face held at rest, started mirrored through that face
//!   ($z \to -z$, every tet inverted);
//! - [`InvertedStart::FlippedMuscle`]: the straight muscle's spindle
//!   ([`super::StraightMuscle`] geometry) with both ends held at rest and the
//!   cross-sections of its middle five layers mirrored ($x \to -x$), which
//!   inverts the tets in and beside them;
//! - [`InvertedStart::CompressedBlock`]: the cube started at rest, its
//!   bottom face held and its top face pulled to half its height (no tet
//!   inverted at the start).
//!
//! Springs are zero-rest-length, $k = $ [`InversionScene::stiffness`]
//! $\cdot\,\mu \bar h$ ($\bar h$ the cube root of the mean tet volume).
//!
//! # References
//! - Irving, G., Teran, J., Fedkiw, R. (2004). Invertible finite elements for robust simulation of large deformation. SCA.
//! - Smith, B., de Goes, F., Kim, T. (2018). Stable neo-Hookean flesh simulation. ACM TOG 37(2).

use nalgebra::Vector3;

use handsim::fem::mesh::signed_volume;
use handsim::fem::{Attachment, LameParams, Material, MaterialKind};
use handsim::procedural::{StructuredMesh, box_grid, spindle};
use handsim::solver::{NewtonReport, NewtonSettings, NewtonSolver, QuasistaticProblem, SolverError};

use super::StraightMuscle;

/// The starting configurations (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InvertedStart {
    /// A cube mirrored through its held bottom face: every tet inverted.
    MirroredBlock,
    /// The straight muscle with five layers of cross-sections mirrored.
    FlippedMuscle,
    /// A cube at rest whose top face is pulled to half its height.
    CompressedBlock,
}

impl InvertedStart {
    /// All starts, in table order.
    pub const ALL: [Self; 3] = [Self::MirroredBlock, Self::FlippedMuscle, Self::CompressedBlock];

    /// A short name, e.g. `mirrored block`.
    pub fn name(self) -> &'static str {
        match self {
            Self::MirroredBlock => "mirrored block",
            Self::FlippedMuscle => "muscle, 5 layers flipped",
            Self::CompressedBlock => "block compressed to 50 %",
        }
    }
}

/// Parameters of the scene (SI units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InversionScene {
    /// Young's modulus, Pa. Default 50 kPa.
    pub young: f64,
    /// Poisson ratio. Default 0.45 (the hand's muscles and fat).
    pub poisson: f64,
    /// Spring stiffness as a multiple of $\mu \bar h$ (dimensionless). Default 50.
    pub stiffness: f64,
    /// Newton settings. Default: the solver's, with an iteration cap of 200.
    pub newton: NewtonSettings,
}

impl Default for InversionScene {
    fn default() -> Self {
        Self {
            young: 5e4,
            poisson: 0.45,
            stiffness: 50.0,
            newton: NewtonSettings {
                max_iterations: 200,
                ..NewtonSettings::default()
            },
        }
    }
}

/// What one solve produced.
#[derive(Clone, Debug)]
pub struct InversionOutcome {
    /// The start.
    pub start: InvertedStart,
    /// The material.
    pub material: MaterialKind,
    /// Number of tets.
    pub n_tets: usize,
    /// Tets with $\det F \le 0$ at the start.
    pub inverted_start: usize,
    /// Tets with $\det F \le 0$ at the end.
    pub inverted_end: usize,
    /// Smallest $\det F$ (volume ratio) at the end.
    pub min_volume_ratio: f64,
    /// The solve.
    pub report: NewtonReport,
}

/// Side of the cube, m.
const BLOCK: f64 = 0.01;

impl InversionScene {
    /// Solves `start` with the energy density `kind`.
    pub fn run(&self, start: InvertedStart, kind: MaterialKind) -> Result<InversionOutcome, SolverError> {
        let lame = LameParams::from_young_poisson(self.young, self.poisson)
            .map_err(|e| SolverError::Setup(format!("material: {e}")))?;
        let material = Material {
            kind,
            lame,
            density: handsim::fem::material::SOFT_TISSUE_DENSITY,
        };
        let Setup {
            grid,
            held,
            start: x0,
            squash,
        } = setup(start)?;
        let mesh = &grid.mesh;
        let mut problem = QuasistaticProblem::new(mesh.clone(), material);
        let h = (mesh.total_volume() / mesh.n_tets().max(1) as f64).cbrt();
        let k = self.stiffness * lame.mu * h;
        for &v in &held {
            let p = mesh.vertices[v];
            // the top face (compressed block) is pulled to `squash` of its height
            let target = Vector3::new(p.x, p.y, p.z * squash);
            let att =
                Attachment::vertex(mesh, v, k, target).map_err(|e| SolverError::Setup(format!("attachment: {e}")))?;
            problem.attachments.attachments.push(att);
        }
        let mut solver = NewtonSolver::new(&problem, self.newton)?;
        let mut x = x0;
        let inverted_start = problem.count_inverted(&x);
        let report = solver.solve(&problem, &mut x)?;
        let min_volume_ratio = mesh
            .tets
            .iter()
            .zip(&mesh.volumes)
            .map(|(t, v)| signed_volume(&x, t) / v)
            .fold(f64::INFINITY, f64::min);
        Ok(InversionOutcome {
            start,
            material: kind,
            n_tets: mesh.n_tets(),
            inverted_start,
            inverted_end: report.inverted_tets,
            min_volume_ratio,
            report,
        })
    }
}

/// A start: the mesh, its held vertices, the starting positions (m) and the
/// fraction of its height the held top face is pulled to.
struct Setup {
    grid: StructuredMesh,
    held: Vec<usize>,
    start: Vec<Vector3<f64>>,
    squash: f64,
}

fn setup(start: InvertedStart) -> Result<Setup, SolverError> {
    Ok(match start {
        InvertedStart::MirroredBlock => {
            let grid = block()?;
            Setup {
                held: grid.layer(0),
                start: grid
                    .mesh
                    .vertices
                    .iter()
                    .map(|p| Vector3::new(p.x, p.y, -p.z))
                    .collect(),
                squash: 1.0,
                grid,
            }
        }
        InvertedStart::CompressedBlock => {
            let grid = block()?;
            Setup {
                held: grid
                    .layer(0)
                    .into_iter()
                    .chain(grid.layer(grid.cells[2] as u32))
                    .collect(),
                start: grid.mesh.vertices.clone(),
                squash: 0.5,
                grid,
            }
        }
        InvertedStart::FlippedMuscle => {
            let m = StraightMuscle::default();
            let grid = spindle(m.length, m.r_max, m.r_end, m.across, m.along)
                .map_err(|e| SolverError::Setup(format!("spindle mesh: {e}")))?;
            let mid = m.along as u32 / 2;
            let flipped = |k: u32| k + 2 >= mid && k <= mid + 2;
            Setup {
                held: grid.layer(0).into_iter().chain(grid.layer(m.along as u32)).collect(),
                start: grid
                    .mesh
                    .vertices
                    .iter()
                    .zip(&grid.grid)
                    .map(|(p, g)| {
                        if flipped(g[2]) {
                            Vector3::new(-p.x, p.y, p.z)
                        } else {
                            *p
                        }
                    })
                    .collect(),
                squash: 1.0,
                grid,
            }
        }
    })
}

/// The 1 cm cube of 4³ cells.
fn block() -> Result<StructuredMesh, SolverError> {
    box_grid(Vector3::new(BLOCK, BLOCK, BLOCK), [4, 4, 4]).map_err(|e| SolverError::Setup(format!("block mesh: {e}")))
}
