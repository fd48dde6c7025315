//! A fit whose target needs rotation: a straight bar of soft tissue whose
//! "scan" is the same bar bent by 90°. The seed's geometric shape-modeling
//! method (supplementary §2.2, [`super::geometric_fit`]) against the
//! plastic-strain fit ([`handsim::fit::fit_strains`]) on the same data.
//!
//! The bar, $w \times w \times \ell$ (default 12 × 12 × 55 mm), has a proximal
//! leg $z \le z_0$ and a distal leg $z \ge z_1$, each of length
//! [`BentBar::leg`], tied to a bone (as a muscle or tendon end is), and a free
//! section between them that wraps around a joint. The target is the bending
//! map $\Phi$ of the rest shape: with $u = x - w/2$ the offset from the centre
//! line in the bending plane and $\rho$ the centre-line radius,
//! $$\Phi(x, y, z) = \begin{cases}
//! (x, y, z) & z \le z_0\\
//! \big(\tfrac w2 + \rho - (\rho - u)\cos\varphi,\ y,\ z_0 + (\rho - u)\sin\varphi\big),\ \varphi = \tfrac{z - z_0}{\rho} & z_0 < z < z_1\\
//! \Phi(x, y, z_1) + (z - z_1)(\sin\Theta, 0, \cos\Theta) & z \ge z_1,
//! \end{cases}$$
//! $z_1 = z_0 + \rho\,\Theta$, so the distal leg is rotated rigidly by the bend
//! angle $\Theta$ and the free section is stretched along the bar by
//! $(\rho - u)/\rho \in [1 - \frac{w}{2\rho}, 1 + \frac{w}{2\rho}]$ (0.7 to 1.3 by
//! default): an exact rest shape for plastic strains of that range, reached
//! only if the fit lets each tet rotate.
//!
//! Both methods get the same data: the target surface (the boundary of
//! $\Phi$ of the rest mesh, dense correspondences both ways), the legs' vertices
//! tied to their places $\Phi(X)$, and the same start: the equilibrium with
//! $F_p = I$ (the legs' springs at their places, Newton started from $\Phi$ of
//! the rest shape).
//! - **Geometric** (Eq. 7): positions by the Laplacian of $F$ and the
//!   correspondences, then strains by polar decomposition.
//! - **Ours**: the plastic-strain fit (stable neo-Hookean equilibrium,
//!   log-strain parameters, adjoint Gauss–Newton), whose strains are SPD by
//!   construction and whose equilibrium inverts no tet.
//!
//! # References
//! - Zheng, M., Wang, B., Huang, J., Barbič, J. (2022). Simulation of hand anatomy using medical imaging. ACM TOG 41(6), supplementary material §2.2.
//! - Wang, B., Matcuk, G., Barbič, J. (2021). Modeling of personalized anatomy using plastic strains. ACM TOG 40(2).

use std::time::Instant;

use nalgebra::{Matrix3, Vector3};

use super::SceneError;
use super::geometric_fit::{GeometricSettings, StrainRange, geometric_shape_fit};
use handsim::fem::topology::boundary_faces;
use handsim::fem::{Attachment, Material};
use handsim::fit::{StrainFitSettings, fit_strains};
use handsim::geometry::{SurfaceError, TargetSurface, symmetric_error};
use handsim::procedural::{StructuredMesh, box_grid};
use handsim::solver::{NewtonReport, NewtonSettings, NewtonSolver, QuasistaticProblem};

/// Parameters of the scene (SI units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BentBar {
    /// Side of the square cross-section $w$, m. Default 0.012.
    pub width: f64,
    /// Centre-line radius of the bend $\rho$, m. Default 0.02.
    pub radius: f64,
    /// Bend angle $\Theta$, rad. Default $\pi/2$.
    pub angle: f64,
    /// Length of each tied leg, m. Default 0.012.
    pub leg: f64,
    /// Cells across the cross-section (cubes; the count along follows). Default 3.
    pub across: usize,
    /// Young's modulus, Pa. Default 50 kPa.
    pub young: f64,
    /// Poisson ratio. Default 0.45.
    pub poisson: f64,
    /// Tie stiffness per vertex, N/m. Default 2000.
    pub stiffness: f64,
    /// The geometric fit's settings.
    pub geometric: GeometricSettings,
    /// Our fit's settings. Default: [`StrainFitSettings::default`] (stretches
    /// allowed in [1/3, 3], so that the measured range is the fit's own).
    pub fit: StrainFitSettings,
    /// Newton settings of the start's equilibrium. Default: tolerance 1e-8,
    /// 100 iterations.
    pub newton: NewtonSettings,
}

impl Default for BentBar {
    fn default() -> Self {
        Self {
            width: 0.012,
            radius: 0.02,
            angle: std::f64::consts::FRAC_PI_2,
            leg: 0.012,
            across: 3,
            young: 5e4,
            poisson: 0.45,
            stiffness: 2000.0,
            geometric: GeometricSettings::default(),
            fit: StrainFitSettings::default(),
            newton: NewtonSettings {
                tolerance: 1e-8,
                max_iterations: 100,
                ..NewtonSettings::default()
            },
        }
    }
}

/// The mesh, the target and the shared start.
#[derive(Clone, Debug)]
pub struct BentBarSetup {
    /// The bar at rest.
    pub grid: StructuredMesh,
    /// Its boundary faces.
    pub faces: Vec<[u32; 3]>,
    /// The bent bar's surface.
    pub target: TargetSurface,
    /// Tied vertices and their places.
    pub ties: Vec<(usize, Vector3<f64>)>,
    /// The problem (stable neo-Hookean, the ties as springs, $F_p = I$).
    pub problem: QuasistaticProblem,
    /// (n_vertices) the start: the equilibrium with $F_p = I$, m.
    pub start: Vec<Vector3<f64>>,
    /// Its solve.
    pub start_report: NewtonReport,
}

/// What one method produced.
#[derive(Clone, Debug)]
pub struct BentBarOutcome {
    /// (n_vertices) the fitted positions, m.
    pub positions: Vec<Vector3<f64>>,
    /// (n_tets) the strains (the polar factors, or our fitted $F_p$).
    pub strains: Vec<Matrix3<f64>>,
    /// Tets with $\det F \le 0$ at the fitted positions.
    pub inverted_tets: usize,
    /// Eigenvalues of the strains.
    pub range: StrainRange,
    /// Surface error both ways (fitted surface to target, target to fitted surface).
    pub error: (SurfaceError, SurfaceError),
    /// Our fit: whether it converged, and its correspondence updates; the
    /// geometric fit: `None` (a fixed number of linear solves).
    pub converged: Option<(bool, usize)>,
    /// Wall time, s.
    pub seconds: f64,
}

impl BentBar {
    /// Distance along the bar from the start of the bend to its end, $\rho\Theta$, m.
    pub fn bend_length(&self) -> f64 {
        self.radius * self.angle
    }

    /// Rest length of the bar, m.
    pub fn length(&self) -> f64 {
        2.0 * self.leg + self.bend_length()
    }

    /// The bending map $\Phi$ of the module docs.
    pub fn bend(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let (z0, z1) = (self.leg, self.leg + self.bend_length());
        let u = p.x - 0.5 * self.width;
        let at = |phi: f64| {
            Vector3::new(
                0.5 * self.width + self.radius - (self.radius - u) * phi.cos(),
                p.y,
                z0 + (self.radius - u) * phi.sin(),
            )
        };
        if p.z <= z0 {
            *p
        } else if p.z < z1 {
            at((p.z - z0) / self.radius)
        } else {
            at(self.angle) + (p.z - z1) * Vector3::new(self.angle.sin(), 0.0, self.angle.cos())
        }
    }

    /// Builds the mesh, the target, the ties and the start.
    pub fn setup(&self) -> Result<BentBarSetup, SceneError> {
        let cell = self.width / self.across.max(1) as f64;
        let along = (self.length() / cell).round().max(1.0) as usize;
        let grid = box_grid(
            Vector3::new(self.width, self.width, self.length()),
            [self.across, self.across, along],
        )
        .map_err(|e| SceneError::Setup(e.to_string()))?;
        let faces = boundary_faces(&grid.mesh.tets);
        let bent: Vec<Vector3<f64>> = grid.mesh.vertices.iter().map(|p| self.bend(p)).collect();
        let target = TargetSurface::from_faces(&bent, &faces);
        let tol = 1e-9 * self.length();
        let (z0, z1) = (self.leg + tol, self.length() - self.leg - tol);
        let ties: Vec<(usize, Vector3<f64>)> = (0..grid.mesh.n_vertices())
            .filter(|&v| {
                let z = grid.mesh.vertices[v].z;
                z <= z0 || z >= z1
            })
            .map(|v| (v, bent[v]))
            .collect();
        let material =
            Material::stable_neo_hookean(self.young, self.poisson).map_err(|e| SceneError::Setup(e.to_string()))?;
        let mut problem = QuasistaticProblem::new(grid.mesh.clone(), material);
        for &(v, y) in &ties {
            let spring = Attachment::vertex(&problem.mesh, v, self.stiffness, y)
                .map_err(|e| SceneError::Setup(e.to_string()))?;
            problem.attachments.attachments.push(spring);
        }
        let mut solver = NewtonSolver::new(&problem, self.newton)?;
        let mut start = bent;
        let start_report = solver.solve(&problem, &mut start)?;
        Ok(BentBarSetup {
            grid,
            faces,
            target,
            ties,
            problem,
            start,
            start_report,
        })
    }

    /// The seed's geometric method (Eq. 7) from the shared start.
    pub fn geometric(&self, setup: &BentBarSetup) -> Result<BentBarOutcome, SceneError> {
        let clock = Instant::now();
        let fit = geometric_shape_fit(
            &setup.grid.mesh,
            &setup.faces,
            &setup.target,
            &setup.ties,
            &setup.start,
            &self.geometric,
        )?;
        Ok(outcome(setup, fit.positions, fit.strains, None, clock))
    }

    /// Our plastic-strain fit from the shared start (identity strains).
    pub fn ours(&self, setup: &BentBarSetup) -> Result<BentBarOutcome, SceneError> {
        let clock = Instant::now();
        let mut problem = setup.problem.clone();
        let identity = vec![handsim::fem::PlasticStrain::IDENTITY; problem.mesh.n_tets()];
        let fit = fit_strains(
            &mut problem,
            &setup.faces,
            &setup.target,
            &identity,
            &setup.start,
            &self.fit,
        )?;
        let strains = fit.strains.iter().map(|s| s.to_matrix()).collect();
        let converged = Some((fit.report.converged, fit.report.outer_iterations));
        Ok(outcome(setup, fit.positions, strains, converged, clock))
    }
}

fn outcome(
    setup: &BentBarSetup,
    positions: Vec<Vector3<f64>>,
    strains: Vec<Matrix3<f64>>,
    converged: Option<(bool, usize)>,
    clock: Instant,
) -> BentBarOutcome {
    BentBarOutcome {
        inverted_tets: setup.problem.count_inverted(&positions),
        range: StrainRange::of(&strains),
        error: symmetric_error(&positions, &setup.faces, &setup.target),
        positions,
        strains,
        converged,
        seconds: clock.elapsed().as_secs_f64(),
    }
}
