//! The objective of the plastic-strain fit for fixed correspondences.
//!
//! The data term is a sum over correspondence terms $i$, each a point
//! $p_i(x) = \sum_k \beta_{ik} x_{v_{ik}}$ of the organ's surface (a
//! vertex, or a point of a triangle) with a target point $c_i$ and the target
//! surface's normal $n_i$ there ([`crate::geometry`]):
//! $$J(\theta) = \underbrace{\frac12 \sum_i w_i\, (p_i - c_i)^T M_i\, (p_i - c_i)}_{J_{data}(x^*(\theta))} +
//! R(\theta),\qquad M_i = \tau I + (1 - \tau)\, n_i n_i^T,$$
//! with $x = x^*(\theta)$ the equilibrium and $R$ the smoothness regularizer
//! ([`crate::fit::strain::smoothness`]). The terms go both ways:
//! - **forward**: every surface vertex of the organ to its closest point on
//!   the target (weights: the vertices' rest areas, summing to $1 - \rho$);
//! - **reverse**: every target vertex $c_i$ to its closest point $p_i$ on the
//!   organ's current surface, held at fixed barycentric coordinates
//!   (weights: the target's vertex areas, summing to $\rho$ =
//!   [`SurfaceObjective::reverse_share`]).
//!
//! The forward terms alone put every organ vertex on the target but let the
//! surface slide along it and leave parts of the target uncovered between
//! them (a vertex-inscribed surface whose triangles cut the target's curved
//! parts as chords); the reverse terms make the target's vertices lie on the
//! organ's surface too, so the two surfaces match both ways (a symmetric,
//! chamfer-like distance). $\tau = 1$ is the point-to-point distance of
//! ICP (Besl & McKay 1992); $\tau \to 0$ the point-to-plane distance (Chen &
//! Medioni 1992), which lets the surface slide along the target (the scan
//! says where the surface is, not where each material point went) and
//! converges in far fewer correspondence updates; the small $\tau$ keeps
//! the tangential directions determined. $J_{data}$ is half an area-weighted
//! mean squared distance (m²), so the weights of $R$ are in m².
//!
//! With the correspondences (targets, triangles and barycentric coordinates)
//! fixed, $J_{data}$ is quadratic in $x$: its gradient is
//! $\partial J/\partial x_v = \sum_i \beta_{iv}\, w_i M_i (p_i - c_i)$ and its
//! Hessian $\sum_i w_i \beta_i M_i \beta_i^T$ (the Gauss–Newton matrix of the fit).

use nalgebra::Vector3;

use crate::geometry::{SurfaceError, TargetSurface, vertex_area_weights};

/// One correspondence: a point of the organ's surface and its target.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceTerm {
    /// Mesh vertices spanning the point (a vertex repeats its index).
    pub vertices: [usize; 3],
    /// Barycentric weights $\beta$ of the point.
    pub barycentric: [f64; 3],
    /// Weight $w_i$ (dimensionless).
    pub weight: f64,
    /// Target point $c_i$, m.
    pub target: Vector3<f64>,
    /// Unit target normal $n_i$.
    pub normal: Vector3<f64>,
}

impl SurfaceTerm {
    /// $p_i(x)$.
    #[inline]
    pub fn point(&self, x: &[Vector3<f64>]) -> Vector3<f64> {
        (0..3).map(|k| x[self.vertices[k]] * self.barycentric[k]).sum()
    }
}

/// $J_{data}$ of the module docs for one organ surface.
#[derive(Clone, Debug)]
pub struct SurfaceObjective {
    /// Boundary triangles of the organ (mesh vertex indices).
    pub faces: Vec<[u32; 3]>,
    /// Surface vertices (mesh indices), ascending.
    pub vertices: Vec<usize>,
    /// (surface vertices) rest area weights, summing to 1.
    pub vertex_weights: Vec<f64>,
    /// The current correspondences (forward terms first).
    pub terms: Vec<SurfaceTerm>,
    /// $\tau \in [0, 1]$.
    pub tangential_weight: f64,
    /// $\rho \in [0, 1)$, the share of the reverse terms.
    pub reverse_share: f64,
    n_vertices: usize,
}

impl SurfaceObjective {
    /// For the boundary `faces` of a mesh with rest positions `x` (the
    /// weights are the areas at `x`); no correspondences until
    /// [`Self::update`].
    pub fn new(x: &[Vector3<f64>], faces: &[[u32; 3]], tangential_weight: f64, reverse_share: f64) -> Self {
        let (vertices, vertex_weights) = vertex_area_weights(x, faces);
        Self {
            faces: faces.to_vec(),
            vertices,
            vertex_weights,
            terms: Vec::new(),
            tangential_weight: tangential_weight.clamp(0.0, 1.0),
            reverse_share: reverse_share.clamp(0.0, 0.99),
            n_vertices: x.len(),
        }
    }

    /// The surface vertices' positions in `x`.
    pub fn surface_points(&self, x: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
        self.vertices.iter().map(|&v| x[v]).collect()
    }

    /// Re-computes the correspondences for the organ at positions `x`: the
    /// closest points of `target` to its surface vertices, and (when
    /// $\rho > 0$) the closest points of its surface to the target's
    /// vertices. Returns the errors of the two directions (organ to target,
    /// target to organ).
    pub fn update(&mut self, x: &[Vector3<f64>], target: &TargetSurface) -> (SurfaceError, SurfaceError) {
        self.update_all(x, std::slice::from_ref(target))
    }

    /// [`Self::update`] for several targets at once (scans of one organ that
    /// its strain field must match together): the terms of each target with
    /// weights $1/n$, so that $J_{data}$ is the mean of the targets' data
    /// terms. Returns the pooled errors: the mean of the targets' means, the
    /// largest maximum, the root of the mean of the squared rms.
    pub fn update_all(&mut self, x: &[Vector3<f64>], targets: &[TargetSurface]) -> (SurfaceError, SurfaceError) {
        self.terms.clear();
        let scale = 1.0 / targets.len().max(1) as f64;
        let errors: Vec<(SurfaceError, SurfaceError)> = targets.iter().map(|t| self.add_terms(x, t, scale)).collect();
        (
            SurfaceError::pooled(errors.iter().map(|e| e.0)),
            SurfaceError::pooled(errors.iter().map(|e| e.1)),
        )
    }

    /// Adds the terms of `target`, their weights scaled by `scale`; returns
    /// the errors of the two directions.
    fn add_terms(&mut self, x: &[Vector3<f64>], target: &TargetSurface, scale: f64) -> (SurfaceError, SurfaceError) {
        let forward = target.closest_all(&self.surface_points(x));
        let share = 1.0 - self.reverse_share;
        self.terms.extend(
            self.vertices
                .iter()
                .zip(&self.vertex_weights)
                .zip(&forward)
                .map(|((&v, &w), c)| SurfaceTerm {
                    vertices: [v; 3],
                    barycentric: [1.0, 0.0, 0.0],
                    weight: share * w * scale,
                    target: c.point,
                    normal: c.normal,
                }),
        );
        let to_target = SurfaceError::of(&forward.iter().map(|c| c.distance).collect::<Vec<_>>());
        let organ = TargetSurface::from_mesh_faces(x, &self.faces);
        let (scan_vertices, scan_weights) = vertex_area_weights(&target.surface.vertices, &target.surface.triangles);
        let points: Vec<Vector3<f64>> = scan_vertices.iter().map(|&v| target.surface.vertices[v]).collect();
        let reverse = organ.closest_all(&points);
        if self.reverse_share > 0.0 {
            for ((&v, &w), c) in scan_vertices.iter().zip(&scan_weights).zip(&reverse) {
                let tri = self.faces[c.triangle];
                self.terms.push(SurfaceTerm {
                    vertices: tri.map(|i| i as usize),
                    barycentric: c.barycentric,
                    weight: self.reverse_share * w * scale,
                    target: target.surface.vertices[v],
                    normal: target.normals[v],
                });
            }
        }
        let from_target = SurfaceError::of(&reverse.iter().map(|c| c.distance).collect::<Vec<_>>());
        (to_target, from_target)
    }

    /// $M_i u$.
    #[inline]
    fn metric(&self, term: &SurfaceTerm, u: &Vector3<f64>) -> Vector3<f64> {
        let n = &term.normal;
        u * self.tangential_weight + n * ((1.0 - self.tangential_weight) * n.dot(u))
    }

    /// $J_{data}(x)$, m².
    pub fn value(&self, x: &[Vector3<f64>]) -> f64 {
        self.terms
            .iter()
            .map(|t| {
                let d = t.point(x) - t.target;
                0.5 * t.weight * d.dot(&self.metric(t, &d))
            })
            .sum()
    }

    /// $\partial J_{data}/\partial x$ (per mesh vertex, m).
    pub fn gradient(&self, x: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
        let mut out = vec![Vector3::zeros(); self.n_vertices];
        for t in &self.terms {
            let r = self.metric(t, &(t.point(x) - t.target)) * t.weight;
            for k in 0..3 {
                out[t.vertices[k]] += r * t.barycentric[k];
            }
        }
        out
    }

    /// The Hessian in $x$ applied to `dx`: $\sum_i w_i \beta_i M_i \beta_i^T \delta x$.
    pub fn apply_hessian(&self, dx: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
        let mut out = vec![Vector3::zeros(); self.n_vertices];
        for t in &self.terms {
            let r = self.metric(t, &t.point(dx)) * t.weight;
            for k in 0..3 {
                out[t.vertices[k]] += r * t.barycentric[k];
            }
        }
        out
    }
}
