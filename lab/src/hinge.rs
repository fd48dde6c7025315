//! A finger joint flexed in one frame: the large-jump stability case.
//!
//! A bar of soft tissue (default 12 × 12 × 72 mm, nearly incompressible)
//! spans a hinge. Its proximal part is tied to a fixed bone and its distal
//! part to a bone that flexes by the angle $\theta$ about the hinge axis
//! (the $x$ axis through the bar's centre); the middle section of length
//! $2h$ is free and bends. Each tied vertex has a zero-rest-length spring to
//! its rest position carried by its bone,
//! $t = c + R_x(\theta)\,(X - c)$ for the distal bone, with stiffness
//! $k = $ [`HingeJoint::stiffness`] $\cdot\,\mu \bar h$ as the hand's bone ties.
//!
//! The flexion is applied in `frames` equal steps, each a quasistatic solve
//! warm started from the previous frame — one frame is a jump of the whole
//! angle. How a frame starts and steps is the [`JumpMethod`]:
//! - **carry** (as [`handsim::body::HandBody::move_bones`]): before the solve
//!   every vertex moves with the bone increment blended by its place along
//!   the free section, $x \leftarrow (1 - s)\,x + s\,(c + \Delta R\,(x - c))$,
//!   $s = \mathrm{clamp}((z - z_0)/(z_1 - z_0), 0, 1)$, so the solve starts near
//!   the new equilibrium; without it the solve starts from the previous
//!   frame, the distal springs stretched by the whole jump;
//! - **line search**: projected Newton with Armijo backtracking (the
//!   runtime's solver), or undamped Newton (every full step taken,
//!   [`NewtonSettings::line_search`] off) — the method known to blow up on
//!   large steps.
//!
//! Tets inverted during a solve are counted after every accepted Newton step.
//!
//! # References
//! - Teran, J., Sifakis, E., Irving, G., Fedkiw, R. (2005). Robust quasistatic finite elements and flesh simulation. SCA.
//! - Nocedal, J., Wright, S. (2006). Numerical Optimization, 2nd ed., §3.1.

use nalgebra::{Point3, Rotation3, Vector3};

use handsim::fem::{Attachment, Material};
use handsim::procedural::{StructuredMesh, box_grid};
use handsim::solver::{NewtonReport, NewtonSettings, NewtonSolver, QuasistaticProblem, SolverError};

/// Parameters of the scene (SI units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HingeJoint {
    /// Side of the square cross-section, m. Default 0.012.
    pub width: f64,
    /// Length of the bar, m. Default 0.072.
    pub length: f64,
    /// Half-length $h$ of the free section around the hinge, m. Default 0.012.
    pub free: f64,
    /// Cells along x, y, z (z along the bar). Default [3, 3, 18].
    pub cells: [usize; 3],
    /// Young's modulus, Pa. Default 20 kPa (fat and relaxed muscle, order of magnitude).
    pub young: f64,
    /// Poisson ratio. Default 0.49 (nearly incompressible soft tissue; at the
    /// hand's 0.45 undamped Newton also converges on this scene).
    pub poisson: f64,
    /// Bone-tie stiffness as a multiple of $\mu \bar h$ (dimensionless). Default 50.
    pub stiffness: f64,
    /// Flexion, rad. Default $\pi/2$ (90°).
    pub angle: f64,
    /// Newton settings (the line search is set by the [`JumpMethod`]).
    /// Default: the solver's, with an iteration cap of 200.
    pub newton: NewtonSettings,
}

impl Default for HingeJoint {
    fn default() -> Self {
        Self {
            width: 0.012,
            length: 0.072,
            free: 0.012,
            cells: [3, 3, 18],
            young: 2e4,
            poisson: 0.49,
            stiffness: 50.0,
            angle: std::f64::consts::FRAC_PI_2,
            newton: NewtonSettings {
                max_iterations: 200,
                ..NewtonSettings::default()
            },
        }
    }
}

/// How a frame starts and how Newton steps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct JumpMethod {
    /// Backtracking line search (true) or undamped full Newton steps (false).
    pub line_search: bool,
    /// Carry the tissue with the bone increment before the solve (true) or
    /// start from the previous frame (false).
    pub carry: bool,
}

impl JumpMethod {
    /// The runtime's method: line search and carried warm start.
    pub const RUNTIME: Self = Self {
        line_search: true,
        carry: true,
    };

    /// A short name, e.g. `line search + carry`.
    pub fn name(&self) -> String {
        format!(
            "{} + {}",
            if self.line_search {
                "line search"
            } else {
                "undamped Newton"
            },
            if self.carry { "carry" } else { "previous frame" }
        )
    }
}

/// What a run produced.
#[derive(Clone, Debug)]
pub struct HingeOutcome {
    /// The method.
    pub method: JumpMethod,
    /// Frames the flexion was cut into.
    pub frames: usize,
    /// Whether every frame's solve reached the tolerance.
    pub converged: bool,
    /// Whether a solve failed outright (non-finite energy, unfactorizable Hessian).
    pub failed: Option<String>,
    /// Newton iterations over all frames.
    pub iterations: usize,
    /// Most tets inverted after any accepted Newton step (or at a frame's start).
    pub max_inverted: usize,
    /// Tets inverted at the end.
    pub inverted_end: usize,
    /// Final energy, J.
    pub energy: f64,
    /// Number of tets.
    pub n_tets: usize,
    /// Newton report of every frame.
    pub reports: Vec<NewtonReport>,
    /// Final positions, m.
    pub positions: Vec<Vector3<f64>>,
}

impl HingeJoint {
    /// Flexes the joint by [`Self::angle`] in `frames` equal steps with `method`.
    pub fn run(&self, frames: usize, method: JumpMethod) -> Result<HingeOutcome, SolverError> {
        let (w, l, h) = (self.width, self.length, self.free);
        let grid: StructuredMesh =
            box_grid(Vector3::new(w, w, l), self.cells).map_err(|e| SolverError::Setup(format!("bar mesh: {e}")))?;
        let material = Material::stable_neo_hookean(self.young, self.poisson)
            .map_err(|e| SolverError::Setup(format!("material: {e}")))?;
        let mut problem = QuasistaticProblem::new(grid.mesh.clone(), material);
        let centre = Point3::new(w / 2.0, w / 2.0, l / 2.0);
        let (z0, z1) = (l / 2.0 - h, l / 2.0 + h);
        let k = self.stiffness * material.lame.mu * (l / self.cells[2].max(1) as f64);
        // (n_distal) attachment index and rest position of the distal bone's ties
        let mut distal = Vec::new();
        for (v, p) in grid.mesh.vertices.iter().enumerate() {
            if p.z <= z0 || p.z >= z1 {
                let att = Attachment::vertex(&problem.mesh, v, k, *p)
                    .map_err(|e| SolverError::Setup(format!("attachment: {e}")))?;
                if p.z >= z1 {
                    distal.push((problem.attachments.attachments.len(), *p));
                }
                problem.attachments.attachments.push(att);
            }
        }
        let settings = NewtonSettings {
            line_search: method.line_search,
            ..self.newton
        };
        let mut solver = NewtonSolver::new(&problem, settings)?;
        let mut x = grid.mesh.vertices.clone();
        let mut out = HingeOutcome {
            method,
            frames,
            converged: true,
            failed: None,
            iterations: 0,
            max_inverted: 0,
            inverted_end: 0,
            energy: 0.0,
            n_tets: grid.mesh.n_tets(),
            reports: Vec::with_capacity(frames),
            positions: Vec::new(),
        };
        let frames = frames.max(1);
        let mut previous = 0.0;
        for f in 1..=frames {
            let angle = self.angle * f as f64 / frames as f64;
            let bone = Rotation3::from_axis_angle(&Vector3::x_axis(), angle);
            for &(a, rest) in &distal {
                problem.attachments.attachments[a].target = (centre + bone * (Point3::from(rest) - centre)).coords;
            }
            if method.carry {
                let step = Rotation3::from_axis_angle(&Vector3::x_axis(), angle - previous);
                for (xv, rest) in x.iter_mut().zip(&grid.mesh.vertices) {
                    let s = ((rest.z - z0) / (z1 - z0)).clamp(0.0, 1.0);
                    let moved = (centre + step * (Point3::from(*xv) - centre)).coords;
                    *xv = *xv * (1.0 - s) + moved * s;
                }
            }
            previous = angle;
            let mut max_inverted = problem.count_inverted(&x);
            let solved = solver.solve_with(&mut problem, &mut x, |p, x| {
                max_inverted = max_inverted.max(p.count_inverted(x));
            });
            out.max_inverted = out.max_inverted.max(max_inverted);
            match solved {
                Ok(report) => {
                    out.converged &= report.converged;
                    out.iterations += report.iterations;
                    out.energy = report.energy;
                    out.reports.push(report);
                }
                Err(e @ (SolverError::NonFinite(_) | SolverError::Factorization(_))) => {
                    out.converged = false;
                    out.failed = Some(e.to_string());
                    break;
                }
                Err(e) => return Err(e),
            }
        }
        out.inverted_end = problem.count_inverted(&x);
        out.positions = x;
        Ok(out)
    }
}
