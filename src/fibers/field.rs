//! Muscle fiber fields: the fiber direction per tet from a Laplace equation
//! between the muscle's origin and insertion (Saito et al. 2015; the seed,
//! supplementary §1), and the local frame $R$ of the contraction strain
//! $F_p = R\,\mathrm{diag}(a, 1, 1)\,R^T$.
//!
//! The harmonic coordinate $u$ solves, with the piecewise-linear (P1)
//! elements on the mesh vertices,
//! $$\Delta u = 0 \text{ in the muscle},\quad u = 0 \text{ on the origin vertices},\quad
//! u = 1 \text{ on the insertion vertices},\quad \partial u/\partial n = 0 \text{ elsewhere},$$
//! i.e. $K_{FF}\, u_F = -K_{FC}\, u_C$ with $K$ the stiffness (cotangent)
//! Laplacian of [`crate::fem::operators`] — a vertex-based Laplacian, the
//! Galerkin discretization of $\min \int |\nabla u|^2$ (one faer sparse
//! Cholesky solve). The fiber of tet $t$ is the normalized gradient of the P1
//! solution, which is constant per tet and points from origin to insertion:
//! $$f_t = \nabla u|_t \,/\, \|\nabla u|_t\|.$$
//!
//! Tets whose gradient vanishes (all four vertices inside one region, so all
//! fixed to the same value; below `min_gradient` of [`FiberSettings`]) take the
//! normalized sum of the fibers of the tets around them that have one, filled
//! in breadth-first from the tets with a gradient outward; they are counted
//! ([`FiberReport::filled_tets`]).
//!
//! **Frames.** $R_t = [f_t, b_t, f_t \times b_t]$ with
//! $b_t = (r - (r\cdot f_t) f_t) / \|\cdot\|$: the reference axis $r$ is the
//! coordinate axis least aligned with the muscle's volume-weighted mean fiber
//! (the first of axes tied to $10^{-9}$), one per muscle, so the frames vary smoothly with the fibers; a tet whose
//! fiber is within about 26° of $r$ ($|r \cdot f| > 0.9$) uses instead the
//! coordinate axis least aligned with its own fiber (counted). $R_t$ is
//! orthonormal with $\det R_t = +1$. The contraction strain depends only on
//! $f$: $R\,\mathrm{diag}(a,1,1)\,R^T = I + (a-1) f f^T$.
//!
//! Organ regions ([`BoneRegion`]: a ball on a bone) select the vertices
//! within their radius ([`region_vertices`]), the rule the hand body uses for
//! its bone ties.
//!
//! # References
//! - Saito, S., Zhou, Z., Kavan, L. (2015). Computational bodybuilding: anatomically-based modeling of human bodies. ACM TOG 34(4).
//! - Zheng, M., Wang, B., Huang, J., Barbič, J. (2022). Simulation of hand anatomy using medical imaging, supplementary material §1.

use std::time::Instant;

use nalgebra::{Matrix3, Vector3};

use super::error::{FiberError, RegionRole};
use crate::fem::operators::{stiffness_laplacian, tet_gradient};
use crate::fem::topology::{Adjacency, components};
use crate::fem::{PlasticStrain, Tet4Mesh};
use crate::model::anatomy::BoneRegion;
use crate::model::{MuscleFibers, Organ};
use crate::solver::dirichlet::DirichletSolver;

/// What [`organ_fiber_field`] does when an organ's region balls hold no
/// vertex (or fewer than [`FiberSettings::min_region_vertices`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum EmptyRegion {
    /// Fail with [`FiberError::RegionMissesMesh`] (the default).
    #[default]
    Fail,
    /// Take the end of the mesh nearest to the region: the vertices whose
    /// distance to the centre of the region nearest the mesh is at most the
    /// nearest vertex's plus `depth` (m), with any vertices the balls held.
    /// For procedural muscles that stop short of their insertion bone.
    Nearest {
        /// Depth of the cap, m.
        depth: f64,
    },
}

/// Settings of the fiber field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FiberSettings {
    /// A tet's gradient counts as vanishing below this times $1/\ell$, with
    /// $\ell$ the diagonal of the mesh's bounding box (a typical gradient of
    /// $u$ is $1/\ell$). Dimensionless. Default 1e-6.
    pub min_gradient: f64,
    /// An organ's regions ([`organ_fiber_field`] only) holding fewer vertices
    /// than this count as missing the mesh (a single vertex makes the
    /// Laplace value a point source). Default 1.
    pub min_region_vertices: usize,
    /// Organ regions that miss the mesh ([`organ_fiber_field`] only). Default [`EmptyRegion::Fail`].
    pub empty_region: EmptyRegion,
}

impl Default for FiberSettings {
    fn default() -> Self {
        Self {
            min_gradient: 1e-6,
            min_region_vertices: 1,
            empty_region: EmptyRegion::Fail,
        }
    }
}

impl FiberSettings {
    /// The settings for the hand's muscles (the generator's fibers, the
    /// fitting's attachments): regions of fewer than 3 vertices are replaced
    /// by the 3 mm cap nearest to them.
    pub fn hand_muscle() -> Self {
        Self {
            min_region_vertices: 3,
            empty_region: EmptyRegion::Nearest { depth: 3e-3 },
            ..Self::default()
        }
    }
}

/// What a fiber-field computation did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FiberReport {
    /// Vertices fixed to 0.
    pub origin_vertices: usize,
    /// Vertices fixed to 1.
    pub insertion_vertices: usize,
    /// Tets with a vanishing gradient whose fiber was filled in from their neighbours.
    pub filled_tets: usize,
    /// Tets whose frame used their own least-aligned axis instead of the muscle's.
    pub frame_fallbacks: usize,
    /// Smallest and largest Laplace value (0 and 1 when the discrete maximum
    /// principle holds; slightly outside on meshes with obtuse dihedral angles).
    pub coordinate_range: (f64, f64),
    /// Where [`EmptyRegion::Nearest`] replaced the origin: the distance of the
    /// nearest vertex outside the nearest region ball, m (negative: inside).
    pub origin_gap: Option<f64>,
    /// Where [`EmptyRegion::Nearest`] replaced the insertion: the gap, m, as for the origin.
    pub insertion_gap: Option<f64>,
    /// Wall time, s.
    pub seconds: f64,
}

/// A muscle's fiber field on its rest mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct FiberField {
    /// (n_vertices) Laplace value $u$: 0 at the origin, 1 at the insertion.
    pub coordinate: Vec<f64>,
    /// (n_tets) unit fiber direction, from origin towards insertion.
    pub fibers: Vec<Vector3<f64>>,
    /// (n_tets) local frames $R = [f, b, f \times b]$, orthonormal, right-handed.
    pub frames: Vec<Matrix3<f64>>,
    /// The muscle's reference axis $r$ of the frames (a coordinate axis).
    pub reference_axis: Vector3<f64>,
    /// What the computation did.
    pub report: FiberReport,
}

impl FiberField {
    /// Per-tet contraction strains $R\,\mathrm{diag}(a_t,1,1)\,R^T$ for the
    /// contractions `a` (one per tet, dimensionless; 1 is rest).
    pub fn contraction_strains(&self, a: &[f64]) -> Vec<PlasticStrain> {
        assert_eq!(a.len(), self.fibers.len(), "one contraction per tet");
        self.fibers
            .iter()
            .zip(a)
            .map(|(f, &a)| PlasticStrain::contraction(f, a))
            .collect()
    }

    /// The field of fibers stored with a model ([`MuscleFibers`]), with the
    /// frames that [`fiber_field`] builds from the same fibers.
    pub fn from_stored(stored: &MuscleFibers, mesh: &Tet4Mesh) -> Self {
        Self::from_parts(mesh, stored.coordinate.clone(), stored.directions.clone())
    }

    /// The field of a stored coordinate and fibers (e.g.
    /// [`crate::model::fibers::MuscleFibers`]) with the frames that
    /// [`fiber_field`] builds from them; the report holds the counts it can
    /// tell (coordinate range, frame fallbacks).
    pub fn from_parts(mesh: &Tet4Mesh, coordinate: Vec<f64>, fibers: Vec<Vector3<f64>>) -> Self {
        let (frames, reference_axis, frame_fallbacks) = fiber_frames(mesh, &fibers);
        let coordinate_range = coordinate
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &u| (a.min(u), b.max(u)));
        Self {
            coordinate,
            fibers,
            frames,
            reference_axis,
            report: FiberReport {
                frame_fallbacks,
                coordinate_range,
                ..FiberReport::default()
            },
        }
    }

    /// Laplace value of tet `t`: the mean of its vertices' values.
    pub fn tet_coordinate(&self, mesh: &Tet4Mesh, t: usize) -> f64 {
        mesh.tets[t].iter().map(|&v| self.coordinate[v as usize]).sum::<f64>() / 4.0
    }
}

/// The vertices within any of the balls of `regions` (the rule of the hand
/// body's bone ties), ascending.
pub fn region_vertices(mesh: &Tet4Mesh, regions: &[BoneRegion]) -> Vec<usize> {
    (0..mesh.n_vertices())
        .filter(|&v| regions.iter().any(|r| (mesh.vertices[v] - r.centre).norm() <= r.radius))
        .collect()
}

/// The vertices of one role's regions, with the fallback of `settings`; the
/// gap when the fallback was used.
pub(crate) fn organ_region(
    mesh: &Tet4Mesh,
    regions: &[BoneRegion],
    role: RegionRole,
    settings: &FiberSettings,
) -> Result<(Vec<usize>, Option<f64>), FiberError> {
    let inside = region_vertices(mesh, regions);
    if !inside.is_empty() && inside.len() >= settings.min_region_vertices {
        return Ok((inside, None));
    }
    // the region whose ball comes nearest to the mesh, and its nearest distance from the centre
    let nearest = regions
        .iter()
        .map(|r| {
            let d = mesh
                .vertices
                .iter()
                .map(|p| (p - r.centre).norm())
                .fold(f64::INFINITY, f64::min);
            (r, d)
        })
        .min_by(|a, b| (a.1 - a.0.radius).total_cmp(&(b.1 - b.0.radius)));
    let Some((region, d_min)) = nearest else {
        return Err(FiberError::EmptyRegion { role });
    };
    let gap = d_min - region.radius;
    match settings.empty_region {
        EmptyRegion::Fail => Err(FiberError::RegionMissesMesh {
            role,
            vertices: inside.len(),
            gap,
        }),
        EmptyRegion::Nearest { depth } => {
            // the cap, and whatever the balls held
            let mut cap: Vec<usize> = (0..mesh.n_vertices())
                .filter(|&v| (mesh.vertices[v] - region.centre).norm() <= d_min + depth)
                .chain(inside)
                .collect();
            cap.sort_unstable();
            cap.dedup();
            Ok((cap, Some(gap)))
        }
    }
}

/// The fiber field of a muscle organ from its origin and insertion
/// [`BoneRegion`]s ([`region_vertices`]; see [`EmptyRegion`] for regions that
/// miss the mesh).
pub fn organ_fiber_field(organ: &Organ, settings: &FiberSettings) -> Result<FiberField, FiberError> {
    let (origin, origin_gap) = organ_region(&organ.mesh, &organ.origin, RegionRole::Origin, settings)?;
    let (insertion, insertion_gap) = organ_region(&organ.mesh, &organ.insertion, RegionRole::Insertion, settings)?;
    let mut field = fiber_field(&organ.mesh, &origin, &insertion, settings)?;
    field.report.origin_gap = origin_gap;
    field.report.insertion_gap = insertion_gap;
    Ok(field)
}

/// The fiber field of `mesh` with Laplace value 0 at the `origin` vertices and
/// 1 at the `insertion` vertices (see the module docs). Vertices used by no
/// tet are fixed to 0 and affect nothing.
///
/// Fails when a region is empty or lists a vertex past the mesh, when a vertex
/// is in both, or when a connected piece of the mesh does not reach both
/// regions.
pub fn fiber_field(
    mesh: &Tet4Mesh,
    origin: &[usize],
    insertion: &[usize],
    settings: &FiberSettings,
) -> Result<FiberField, FiberError> {
    let start = Instant::now();
    let n = mesh.n_vertices();
    let mut fixed: Vec<Option<f64>> = vec![None; n];
    for (role, set, value) in [
        (RegionRole::Origin, origin, 0.0),
        (RegionRole::Insertion, insertion, 1.0),
    ] {
        if set.is_empty() {
            return Err(FiberError::EmptyRegion { role });
        }
        for &v in set {
            if v >= n {
                return Err(FiberError::VertexOutOfRange {
                    role,
                    vertex: v,
                    n_vertices: n,
                });
            }
            if fixed[v].is_some_and(|old| old != value) {
                return Err(FiberError::OverlappingRegions { vertex: v });
            }
            fixed[v] = Some(value);
        }
    }
    check_pieces(mesh, &fixed)?;
    let origin_vertices = fixed.iter().filter(|f| **f == Some(0.0)).count();
    let insertion_vertices = fixed.iter().filter(|f| **f == Some(1.0)).count();
    // unused vertices: fixed, so that the reduced matrix stays definite
    let mut used = vec![false; n];
    for tet in &mesh.tets {
        for &v in tet {
            used[v as usize] = true;
        }
    }
    for v in 0..n {
        if !used[v] && fixed[v].is_none() {
            fixed[v] = Some(0.0);
        }
    }
    let mut solver = DirichletSolver::new(stiffness_laplacian(mesh))?;
    let coordinate = solver.solve(&fixed)?;

    let (lo, hi) = mesh.bounding_box();
    let min_gradient = settings.min_gradient / (hi - lo).norm();
    let gradients: Vec<Option<Vector3<f64>>> = (0..mesh.n_tets())
        .map(|t| {
            let g = tet_gradient(mesh, t, &coordinate);
            (g.norm() > min_gradient).then(|| g.normalize())
        })
        .collect();
    let (fibers, filled_tets) = fill_vanishing(mesh, gradients);
    let (frames, reference_axis, frame_fallbacks) = fiber_frames(mesh, &fibers);
    let coordinate_range = coordinate
        .iter()
        .zip(&used)
        .filter(|(_, u)| **u)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (&u, _)| {
            (a.min(u), b.max(u))
        });
    let report = FiberReport {
        origin_vertices,
        insertion_vertices,
        filled_tets,
        frame_fallbacks,
        coordinate_range,
        origin_gap: None,
        insertion_gap: None,
        seconds: start.elapsed().as_secs_f64(),
    };
    Ok(FiberField {
        coordinate,
        fibers,
        frames,
        reference_axis,
        report,
    })
}

/// The frames of `fibers` (module docs), the reference axis and the number
/// of tets that fell back to their own least-aligned axis.
fn fiber_frames(mesh: &Tet4Mesh, fibers: &[Vector3<f64>]) -> (Vec<Matrix3<f64>>, Vector3<f64>, usize) {
    let mean = fibers
        .iter()
        .zip(&mesh.volumes)
        .fold(Vector3::zeros(), |acc, (f, &v)| acc + f * v);
    let reference_axis = least_aligned_axis(&mean);
    let mut frame_fallbacks = 0;
    let frames = fibers
        .iter()
        .map(|f| {
            let r = if reference_axis.dot(f).abs() > 0.9 {
                frame_fallbacks += 1;
                least_aligned_axis(f)
            } else {
                reference_axis
            };
            frame(f, &r)
        })
        .collect();
    (frames, reference_axis, frame_fallbacks)
}

/// Every connected piece must hold an origin (0) and an insertion (1) vertex.
fn check_pieces(mesh: &Tet4Mesh, fixed: &[Option<f64>]) -> Result<(), FiberError> {
    let labels = components(mesh.n_vertices(), &mesh.tets);
    let n_pieces = labels.iter().max().map_or(0, |&m| m as usize + 1);
    let mut tets = vec![0usize; n_pieces];
    let mut has = vec![[false; 2]; n_pieces];
    for (tet, &label) in mesh.tets.iter().zip(&labels) {
        tets[label as usize] += 1;
        for &v in tet {
            match fixed[v as usize] {
                Some(0.0) => has[label as usize][0] = true,
                Some(_) => has[label as usize][1] = true,
                None => {}
            }
        }
    }
    for (component, h) in has.iter().enumerate() {
        if let Some(missing) = [(h[0], RegionRole::Origin), (h[1], RegionRole::Insertion)]
            .into_iter()
            .find_map(|(ok, role)| (!ok).then_some(role))
        {
            return Err(FiberError::Disconnected {
                component,
                tets: tets[component],
                missing,
            });
        }
    }
    Ok(())
}

/// Fills the tets without a gradient from the tets around them (sharing a
/// vertex), breadth-first; returns the fibers and how many were filled.
/// Every piece has a tet with a gradient (both regions reach it), so every
/// tet is reached.
fn fill_vanishing(mesh: &Tet4Mesh, gradients: Vec<Option<Vector3<f64>>>) -> (Vec<Vector3<f64>>, usize) {
    let adjacency = Adjacency::new(mesh.n_vertices(), &mesh.tets);
    let mut fibers = gradients;
    let mut layer: Vec<usize> = (0..fibers.len()).filter(|&t| fibers[t].is_none()).collect();
    let filled = layer.len();
    let mut later: Vec<usize> = Vec::new();
    while !layer.is_empty() {
        // tets of this layer with an assigned neighbour, computed from the previous layers only
        let mut assigned = Vec::new();
        for &t in &layer {
            let mut sum = Vector3::zeros();
            let mut first = None;
            for &v in &mesh.tets[t] {
                for &s in adjacency.vertex_tets(v as usize) {
                    if let Some(f) = fibers[s as usize] {
                        sum += f;
                        first.get_or_insert(f);
                    }
                }
            }
            if let Some(f) = first {
                assigned.push((t, sum.try_normalize(0.0).unwrap_or(f)));
            } else {
                later.push(t);
            }
        }
        if assigned.is_empty() {
            // unreachable for meshes that passed check_pieces; keep the loop finite
            for t in later.drain(..) {
                fibers[t] = Some(Vector3::z());
            }
            break;
        }
        for (t, f) in assigned {
            fibers[t] = Some(f);
        }
        layer = std::mem::take(&mut later);
    }
    (
        fibers.into_iter().map(|f| f.unwrap_or_else(Vector3::z)).collect(),
        filled,
    )
}

/// The coordinate axis least aligned with `d`; of axes tied within
/// $10^{-9}\,\|d\|$ (a symmetric muscle), the first.
fn least_aligned_axis(d: &Vector3<f64>) -> Vector3<f64> {
    let min = d.abs().min();
    let k = (0..3).find(|&k| d[k].abs() <= min + 1e-9 * d.norm()).unwrap_or(0);
    Vector3::ith(k, 1.0)
}

/// $R = [f, b, f \times b]$, $b$ the unit part of `r` orthogonal to `f`.
fn frame(f: &Vector3<f64>, r: &Vector3<f64>) -> Matrix3<f64> {
    let b = (r - f * f.dot(r)).normalize();
    Matrix3::from_columns(&[*f, b, f.cross(&b)])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedural::box_grid;

    #[test]
    fn a_box_between_its_end_faces_has_the_linear_coordinate_and_axial_fibers() {
        let grid = box_grid(Vector3::new(0.01, 0.02, 0.05), [2, 2, 5]).unwrap();
        let mesh = &grid.mesh;
        let field = fiber_field(mesh, &grid.layer(0), &grid.layer(5), &FiberSettings::default()).unwrap();
        for (v, p) in mesh.vertices.iter().enumerate() {
            assert!((field.coordinate[v] - p.z / 0.05).abs() < 1e-12);
        }
        for f in &field.fibers {
            assert!((f - Vector3::z()).norm() < 1e-9, "{f}");
        }
        // least aligned with z: x (first of the ties)
        assert_eq!(field.reference_axis, Vector3::x());
        assert_eq!(field.report.filled_tets, 0);
        for r in &field.frames {
            assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-12);
            assert!((r.determinant() - 1.0).abs() < 1e-12);
        }
        // the strain is the seed's R diag(a,1,1) Rᵀ
        let a = vec![0.8; mesh.n_tets()];
        let s = field.contraction_strains(&a);
        let r = field.frames[0];
        let expected = r * Matrix3::from_diagonal(&Vector3::new(0.8, 1.0, 1.0)) * r.transpose();
        assert!((s[0].to_matrix() - expected).norm() < 1e-12);
    }

    #[test]
    fn tets_inside_a_region_take_their_neighbours_fibers() {
        let grid = box_grid(Vector3::new(0.01, 0.01, 0.05), [1, 1, 5]).unwrap();
        let mesh = &grid.mesh;
        // two layers at each end: the end cells' tets have no gradient
        let origin: Vec<usize> = grid.layer(0).into_iter().chain(grid.layer(1)).collect();
        let insertion: Vec<usize> = grid.layer(4).into_iter().chain(grid.layer(5)).collect();
        let field = fiber_field(mesh, &origin, &insertion, &FiberSettings::default()).unwrap();
        assert_eq!(field.report.filled_tets, 12);
        for f in &field.fibers {
            assert!((f - Vector3::z()).norm() < 1e-9, "{f}");
        }
    }

    #[test]
    fn bad_regions_are_typed_errors() {
        let grid = box_grid(Vector3::new(0.01, 0.01, 0.02), [1, 1, 2]).unwrap();
        let mesh = &grid.mesh;
        let s = FiberSettings::default();
        let ends = (grid.layer(0), grid.layer(2));
        assert_eq!(
            fiber_field(mesh, &[], &ends.1, &s),
            Err(FiberError::EmptyRegion {
                role: RegionRole::Origin
            })
        );
        assert_eq!(
            fiber_field(mesh, &ends.0, &[], &s),
            Err(FiberError::EmptyRegion {
                role: RegionRole::Insertion
            })
        );
        assert!(matches!(
            fiber_field(mesh, &ends.0, &[999], &s),
            Err(FiberError::VertexOutOfRange { vertex: 999, .. })
        ));
        let v = ends.0[0];
        assert_eq!(
            fiber_field(mesh, &ends.0, &[v], &s),
            Err(FiberError::OverlappingRegions { vertex: v })
        );
    }

    #[test]
    fn a_piece_that_misses_a_region_is_an_error() {
        // two boxes side by side, the regions only on the first
        let a = box_grid(Vector3::new(0.01, 0.01, 0.02), [1, 1, 2]).unwrap();
        let n = a.mesh.n_vertices() as u32;
        let mut vertices = a.mesh.vertices.clone();
        vertices.extend(a.mesh.vertices.iter().map(|p| p + Vector3::new(0.05, 0.0, 0.0)));
        let mut tets = a.mesh.tets.clone();
        tets.extend(a.mesh.tets.iter().map(|t| t.map(|v| v + n)));
        let mesh = Tet4Mesh::new(vertices, tets).unwrap();
        let err = fiber_field(&mesh, &a.layer(0), &a.layer(2), &FiberSettings::default()).unwrap_err();
        assert_eq!(
            err,
            FiberError::Disconnected {
                component: 1,
                tets: a.mesh.n_tets(),
                missing: RegionRole::Origin
            }
        );
    }
}
