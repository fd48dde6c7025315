//! Sparse markers against a dense pose-space pull: the seed's Eq. 5 for one
//! pose (supplementary §2.1, [`super::marker_fit`]) against our per-pose
//! fit to the dense scan ([`handsim::fit::fit_strains`]; the pose-space
//! smoothness then comes from interpolating the fitted fields, which
//! reproduces each at its example pose).
//!
//! A spindle muscle (default 30 mm long, 10 mm thick at the belly, as
//! `tests/fit_strain.rs`) is tied at both end layers. Its true strain in
//! pose $k$ is a contraction along the axis, $a(u) = 1 - 0.25\sin\pi u -
//! 0.1\,x/r_{max}$ ($u = z/L$; stronger on the $+x$ side, so it also bends), with
//! the cross-section growing by $a^{-1/2}(1 + 0.1 \sin\pi u)$; the "scan" is
//! its equilibrium. The blend of the neighbouring poses, $\bar s_k$, is the
//! symmetric contraction $a(u) = 1 - 0.1\sin\pi u$ (cross-section $a^{-1/2}$):
//! a smooth field whose shape does not meet the scan. The $M$ markers
//! (default 8) are surface vertices of the belly chosen by farthest-point
//! sampling of the rest positions from the vertex nearest $(r_{max}, 0, L/2)$,
//! with their scan positions as targets (exact material correspondences,
//! the most favourable markers can be).
//!
//! **Measures** (surface vertices $i$, their surface-edge neighbours $N(i)$):
//! - *roughness*: $\rho_i = |d_i - \frac{1}{|N(i)|}\sum_{j \in N(i)} d_j|$, the
//!   umbrella Laplacian (Taubin 1995) of the signed distance
//!   $d_i = (x_i - c_i)\cdot n_i$ of each surface vertex to the scan's surface
//!   ($c_i$ its closest point there, $n_i$ the scan's normal). It is zero on
//!   the scan, small for a smooth miss (a shape that follows $\bar s_k$) and
//!   large for a bump, and it ignores sliding along the surface (which a
//!   scan cannot see); reported as its largest value near the markers
//!   (surface vertices within two surface edges of one) and elsewhere;
//! - *scan error away from markers*: the largest distance to the scan's
//!   surface of the surface vertices more than two edges from every marker
//!   (where the markers are sparse), and the mean over all;
//! - *marker miss*: the largest distance of a marker's target $t_m$ to the
//!   fitted surface (a marker is a point of the scanned surface; our fit
//!   matches surfaces, and lets material points slide along them).
//!
//! # References
//! - Zheng, M., Wang, B., Huang, J., Barbič, J. (2022). Simulation of hand anatomy using medical imaging. ACM TOG 41(6), supplementary material §2.1.
//! - Taubin, G. (1995). A signal processing approach to fair surface design. SIGGRAPH.

use std::f64::consts::PI;
use std::time::Instant;

use nalgebra::Vector3;

use super::SceneError;
use super::marker_fit::{Marker, MarkerFitSettings, fit_to_markers};
use handsim::fem::topology::boundary_faces;
use handsim::fem::{Attachment, Material, PlasticStrain};
use handsim::fit::{StrainFitSettings, fit_strains};
use handsim::geometry::{SurfaceError, TargetSurface};
use handsim::procedural::{StructuredMesh, spindle};
use handsim::solver::{NewtonSettings, NewtonSolver, QuasistaticProblem};

/// Parameters of the scene (SI units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SparseMarkers {
    /// Muscle length $L$, m. Default 0.03.
    pub length: f64,
    /// Belly radius $r_{max}$, m. Default 0.005.
    pub r_max: f64,
    /// End radius, m. Default 0.0025.
    pub r_end: f64,
    /// Cells across and along. Default (3, 12).
    pub cells: (usize, usize),
    /// Markers $M$. Default 8.
    pub markers: usize,
    /// Young's modulus, Pa. Default 50 kPa.
    pub young: f64,
    /// Poisson ratio. Default 0.45.
    pub poisson: f64,
    /// Tie stiffness per end vertex, N/m. Default 2000.
    pub stiffness: f64,
    /// Our fit's settings. Default [`StrainFitSettings::default`].
    pub fit: StrainFitSettings,
    /// Newton settings of the scan's and the start's equilibria. Default:
    /// tolerance 1e-10, 100 iterations.
    pub newton: NewtonSettings,
}

impl Default for SparseMarkers {
    fn default() -> Self {
        Self {
            length: 0.03,
            r_max: 0.005,
            r_end: 0.0025,
            cells: (3, 12),
            markers: 8,
            young: 5e4,
            poisson: 0.45,
            stiffness: 2000.0,
            fit: StrainFitSettings::default(),
            newton: NewtonSettings {
                tolerance: 1e-10,
                max_iterations: 100,
                ..NewtonSettings::default()
            },
        }
    }
}

/// The muscle, its scan, the blend and the markers.
#[derive(Clone, Debug)]
pub struct MarkerScene {
    /// The spindle at rest.
    pub grid: StructuredMesh,
    /// Its boundary faces.
    pub faces: Vec<[u32; 3]>,
    /// The problem with the ties (strains set by each fit).
    pub problem: QuasistaticProblem,
    /// (n_vertices) the scan: the equilibrium under the true strains, m.
    pub scan: Vec<Vector3<f64>>,
    /// The scan's surface.
    pub target: TargetSurface,
    /// (n_tets) the neighbours' blend $\bar s_k$.
    pub blend: Vec<PlasticStrain>,
    /// (n_vertices) the equilibrium under the blend (the start of both fits), m.
    pub blend_shape: Vec<Vector3<f64>>,
    /// The markers.
    pub markers: Vec<Marker>,
    /// Surface vertices (ascending) and their surface-edge neighbours.
    pub surface: Vec<(usize, Vec<usize>)>,
    /// (n_vertices) whether a vertex is within two surface edges of a marker.
    pub near_marker: Vec<bool>,
}

/// The measures of one fit (module docs), m.
#[derive(Clone, Debug)]
pub struct MarkerOutcome {
    /// (n_vertices) the fitted equilibrium, m.
    pub positions: Vec<Vector3<f64>>,
    /// Largest marker miss, m.
    pub marker_miss: f64,
    /// Largest roughness near the markers and elsewhere, m.
    pub roughness: (f64, f64),
    /// Largest distance to the scan of the surface vertices away from the markers, m.
    pub far_error: f64,
    /// Surface vertices to the scan, all of them.
    pub error: SurfaceError,
    /// Inverted tets at the fitted equilibrium.
    pub inverted_tets: usize,
    /// Smallest and largest eigenvalue of the fitted strains.
    pub stretch: (f64, f64),
    /// Largest per-tet eigenvalue ratio of the fitted strains.
    pub max_ratio: f64,
    /// Whether the fit converged, and its steps (Eq. 5) or correspondence
    /// updates (ours); `None` for the blend itself.
    pub converged: Option<(bool, usize)>,
    /// Wall time, s.
    pub seconds: f64,
}

impl SparseMarkers {
    /// The true strain of pose $k$ and the neighbours' blend at a tet centroid `c`.
    fn strains_at(&self, c: &Vector3<f64>) -> (PlasticStrain, PlasticStrain) {
        let s = (PI * c.z / self.length).sin();
        let a = 1.0 - 0.25 * s - 0.1 * c.x / self.r_max;
        let truth = PlasticStrain::fiber_strain(&Vector3::z(), a, a.powf(-0.5) * (1.0 + 0.1 * s));
        let b = 1.0 - 0.1 * s;
        (truth, PlasticStrain::fiber_strain(&Vector3::z(), b, b.powf(-0.5)))
    }

    /// Builds the scene: the scan, the blend's equilibrium and the markers.
    pub fn setup(&self) -> Result<MarkerScene, SceneError> {
        let (across, along) = self.cells;
        let grid = spindle(self.length, self.r_max, self.r_end, across, along)
            .map_err(|e| SceneError::Setup(e.to_string()))?;
        let faces = boundary_faces(&grid.mesh.tets);
        let material =
            Material::stable_neo_hookean(self.young, self.poisson).map_err(|e| SceneError::Setup(e.to_string()))?;
        let mut problem = QuasistaticProblem::new(grid.mesh.clone(), material);
        for v in grid.layer(0).into_iter().chain(grid.layer(along as u32)) {
            let spring = Attachment::vertex(&problem.mesh, v, self.stiffness, problem.mesh.vertices[v])
                .map_err(|e| SceneError::Setup(e.to_string()))?;
            problem.attachments.attachments.push(spring);
        }
        let (truth, blend): (Vec<_>, Vec<_>) = (0..grid.mesh.n_tets())
            .map(|t| self.strains_at(&grid.mesh.centroid(t)))
            .unzip();
        let mut solver = NewtonSolver::new(&problem, self.newton)?;
        let mut equilibrium = |problem: &mut QuasistaticProblem, s: &[PlasticStrain]| {
            problem.set_strains(s)?;
            let mut x = problem.mesh.vertices.clone();
            let r = solver.solve(problem, &mut x)?;
            if r.converged {
                Ok(x)
            } else {
                Err(SceneError::Setup(format!("equilibrium did not converge: {r}")))
            }
        };
        let scan = equilibrium(&mut problem, &truth)?;
        let blend_shape = equilibrium(&mut problem, &blend)?;
        let target = TargetSurface::from_faces(&scan, &faces);
        let surface = surface_neighbours(grid.mesh.n_vertices(), &faces);
        // markers: farthest-point sampling over the belly's surface vertices
        let rest = &grid.mesh.vertices;
        let belly: Vec<usize> = surface
            .iter()
            .map(|(v, _)| *v)
            .filter(|&v| (2..=(along as u32).saturating_sub(2)).contains(&grid.grid[v][2]))
            .collect();
        let seed = Vector3::new(self.r_max, 0.0, 0.5 * self.length);
        let mut chosen: Vec<usize> = belly
            .iter()
            .copied()
            .min_by(|&a, &b| (rest[a] - seed).norm().total_cmp(&(rest[b] - seed).norm()))
            .into_iter()
            .collect();
        while chosen.len() < self.markers.min(belly.len()) {
            let far = |v: usize| {
                chosen
                    .iter()
                    .map(|&c| (rest[v] - rest[c]).norm())
                    .fold(f64::INFINITY, f64::min)
            };
            let next = belly.iter().copied().max_by(|&a, &b| far(a).total_cmp(&far(b)));
            chosen.extend(next);
        }
        let markers = chosen
            .iter()
            .map(|&v| Marker {
                vertex: v,
                target: scan[v],
            })
            .collect();
        let near_marker = within_two_edges(grid.mesh.n_vertices(), &surface, &chosen);
        Ok(MarkerScene {
            grid,
            faces,
            problem,
            scan,
            target,
            blend,
            blend_shape,
            markers,
            surface,
            near_marker,
        })
    }

    /// The seed's Eq. 5 with weights `alpha` and `gamma`, from the blend.
    pub fn eq5(&self, scene: &MarkerScene, alpha: f64, gamma: f64) -> Result<MarkerOutcome, SceneError> {
        let clock = Instant::now();
        let mut problem = scene.problem.clone();
        let settings = MarkerFitSettings {
            alpha,
            gamma,
            ..MarkerFitSettings::default()
        };
        let fit = fit_to_markers(
            &mut problem,
            &scene.markers,
            &scene.blend,
            &scene.blend_shape,
            &settings,
        )?;
        let converged = Some((fit.converged, fit.steps));
        Ok(measure(scene, &problem, fit.positions, &fit.strains, converged, clock))
    }

    /// The blend's own equilibrium, measured (the start of both fits).
    pub fn blend(&self, scene: &MarkerScene) -> MarkerOutcome {
        let clock = Instant::now();
        measure(
            scene,
            &scene.problem,
            scene.blend_shape.clone(),
            &scene.blend,
            None,
            clock,
        )
    }

    /// Our dense per-pose fit to the scan's surface, from the blend.
    pub fn ours(&self, scene: &MarkerScene) -> Result<MarkerOutcome, SceneError> {
        let clock = Instant::now();
        let mut problem = scene.problem.clone();
        let fit = fit_strains(
            &mut problem,
            &scene.faces,
            &scene.target,
            &scene.blend,
            &scene.blend_shape,
            &self.fit,
        )?;
        let converged = Some((fit.report.converged, fit.report.outer_iterations));
        Ok(measure(scene, &problem, fit.positions, &fit.strains, converged, clock))
    }
}

/// The measures of the module docs for positions `x` and strains `strains`.
pub fn measure(
    scene: &MarkerScene,
    problem: &QuasistaticProblem,
    x: Vec<Vector3<f64>>,
    strains: &[PlasticStrain],
    converged: Option<(bool, usize)>,
    clock: Instant,
) -> MarkerOutcome {
    let points: Vec<Vector3<f64>> = scene.surface.iter().map(|(v, _)| x[*v]).collect();
    let closest = scene.target.closest_all(&points);
    // signed distance to the scan of every surface vertex (0 for other vertices)
    let mut signed = vec![0.0; x.len()];
    for ((v, _), c) in scene.surface.iter().zip(&closest) {
        signed[*v] = (x[*v] - c.point).dot(&c.normal);
    }
    let (mut near, mut far, mut far_error) = (0.0f64, 0.0f64, 0.0f64);
    for ((v, nb), c) in scene.surface.iter().zip(&closest) {
        let mean = nb.iter().map(|&j| signed[j]).sum::<f64>() / nb.len().max(1) as f64;
        let rho = (signed[*v] - mean).abs();
        if scene.near_marker[*v] {
            near = near.max(rho);
        } else {
            far = far.max(rho);
            far_error = far_error.max(c.distance);
        }
    }
    let fitted = TargetSurface::from_faces(&x, &scene.faces);
    let d: Vec<f64> = closest.iter().map(|c| c.distance).collect();
    MarkerOutcome {
        marker_miss: scene
            .markers
            .iter()
            .map(|m| fitted.closest(&m.target).distance)
            .fold(0.0, f64::max),
        roughness: (near, far),
        far_error,
        error: SurfaceError::of(&d),
        inverted_tets: problem.count_inverted(&x),
        stretch: strains.iter().fold((f64::INFINITY, 0.0f64), |(a, b), s| {
            let e = s.eigenvalues();
            (a.min(e[0]), b.max(e[2]))
        }),
        max_ratio: strains.iter().fold(1.0f64, |r, s| {
            let e = s.eigenvalues();
            r.max(e[2] / e[0])
        }),
        converged,
        positions: x,
        seconds: clock.elapsed().as_secs_f64(),
    }
}

/// Surface vertices (ascending) with their neighbours along the faces' edges.
fn surface_neighbours(n_vertices: usize, faces: &[[u32; 3]]) -> Vec<(usize, Vec<usize>)> {
    let mut nb: Vec<Vec<usize>> = vec![Vec::new(); n_vertices];
    for f in faces {
        for k in 0..3 {
            let (a, b) = (f[k] as usize, f[(k + 1) % 3] as usize);
            nb[a].push(b);
            nb[b].push(a);
        }
    }
    nb.into_iter()
        .enumerate()
        .filter(|(_, n)| !n.is_empty())
        .map(|(v, mut n)| {
            n.sort_unstable();
            n.dedup();
            (v, n)
        })
        .collect()
}

/// Whether each vertex is within two surface edges of one of `seeds`.
fn within_two_edges(n_vertices: usize, surface: &[(usize, Vec<usize>)], seeds: &[usize]) -> Vec<bool> {
    let mut neighbours: Vec<&[usize]> = vec![&[]; n_vertices];
    for (v, nb) in surface {
        neighbours[*v] = nb;
    }
    let mut near = vec![false; n_vertices];
    let mut ring: Vec<usize> = seeds.to_vec();
    for &s in seeds {
        near[s] = true;
    }
    for _ in 0..2 {
        let next: Vec<usize> = ring.iter().flat_map(|&v| neighbours[v].iter().copied()).collect();
        ring.clear();
        for v in next {
            if !near[v] {
                near[v] = true;
                ring.push(v);
            }
        }
    }
    near
}
