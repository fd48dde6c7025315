//! Closest-point correspondences between an organ's simulated surface and a
//! target ("scanned") triangle surface, and the surface error.
//!
//! For a simulated surface vertex $x_i$ the correspondence is the closest
//! point $c_i = \arg\min_{c \in \mathcal S} \|x_i - c\|$ of the target surface
//! $\mathcal S$, found with a bounding-volume hierarchy over its triangles
//! (median splits, branch and bound) and the closest point of a triangle
//! (Ericson 2004, §5.1.5), together with the target's normal $n_i$ there
//! (area-weighted vertex normals interpolated barycentrically, so it varies
//! smoothly across edges).
//!
//! The **surface error** of a simulated surface is the distance
//! $d_i = \|x_i - c_i\|$ of each of its vertices to the target (mean and max,
//! metres). [`symmetric_error`] adds the other direction (the target's
//! vertices to the simulated surface), whose max is the Hausdorff distance
//! together with the first.
//!
//! # References
//! - Ericson, C. (2004). Real-Time Collision Detection. Morgan Kaufmann, §5.1.5 and §6.
//! - Besl, P., McKay, N. (1992). A method for registration of 3-D shapes. IEEE PAMI 14(2) (closest-point iteration).
//! - Chen, Y., Medioni, G. (1992). Object modelling by registration of multiple range images. IVC 10(3) (point-to-plane).

use nalgebra::Vector3;

use super::TriSurface;
use crate::fem::topology::surface_vertex_normals;

/// Triangles per BVH leaf.
const LEAF: usize = 4;

#[derive(Clone, Copy, Debug)]
struct Node {
    lo: Vector3<f64>,
    hi: Vector3<f64>,
    /// Leaf: its triangles are `order[start..start + count]`; inner node: `count` is 0.
    start: u32,
    count: u32,
    /// Children of an inner node.
    left: u32,
    right: u32,
}

/// A target surface prepared for closest-point queries.
#[derive(Clone, Debug)]
pub struct TargetSurface {
    /// The surface, m.
    pub surface: TriSurface,
    /// (n_vertices) unit area-weighted vertex normals.
    pub normals: Vec<Vector3<f64>>,
    nodes: Vec<Node>,
    /// Triangle order of the leaves.
    order: Vec<u32>,
}

/// The closest point of a target surface to a query point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClosestPoint {
    /// The point, m.
    pub point: Vector3<f64>,
    /// Unit surface normal there (interpolated vertex normals).
    pub normal: Vector3<f64>,
    /// Distance from the query, m.
    pub distance: f64,
    /// Triangle it lies on.
    pub triangle: usize,
    /// Its barycentric coordinates in that triangle.
    pub barycentric: [f64; 3],
}

/// Mean and largest distance of a set of points to a surface, m.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SurfaceError {
    /// Mean distance, m.
    pub mean: f64,
    /// Largest distance, m.
    pub max: f64,
    /// Root mean square distance, m.
    pub rms: f64,
    /// 99th percentile of the distances (the nearest-rank one), m: the max
    /// without its worst 1 %.
    pub p99: f64,
}

impl SurfaceError {
    /// Of the distances `d`.
    pub fn of(d: &[f64]) -> Self {
        let n = d.len().max(1) as f64;
        let mut rest = d.to_vec();
        let rank = ((0.99 * d.len() as f64).ceil() as usize).max(1) - 1;
        let p99 = if rest.is_empty() {
            0.0
        } else {
            *rest.select_nth_unstable_by(rank, f64::total_cmp).1
        };
        Self {
            mean: d.iter().sum::<f64>() / n,
            max: d.iter().copied().fold(0.0, f64::max),
            rms: (d.iter().map(|x| x * x).sum::<f64>() / n).sqrt(),
            p99,
        }
    }

    /// Of several surfaces together, each counting equally: the mean of the
    /// means, the largest maximum and 99th percentile, the root of the mean
    /// squared rms (one error gives itself back).
    pub fn pooled(errors: impl IntoIterator<Item = Self>) -> Self {
        let errors: Vec<Self> = errors.into_iter().collect();
        if let [one] = errors.as_slice() {
            return *one;
        }
        let n = errors.len().max(1) as f64;
        Self {
            mean: errors.iter().map(|e| e.mean).sum::<f64>() / n,
            max: errors.iter().map(|e| e.max).fold(0.0, f64::max),
            rms: (errors.iter().map(|e| e.rms * e.rms).sum::<f64>() / n).sqrt(),
            p99: errors.iter().map(|e| e.p99).fold(0.0, f64::max),
        }
    }
}

impl std::fmt::Display for SurfaceError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "mean {:.4} mm, max {:.4} mm", 1e3 * self.mean, 1e3 * self.max)
    }
}

impl TargetSurface {
    /// Builds the hierarchy of `surface` (which must have a triangle).
    pub fn new(surface: TriSurface) -> Self {
        let normals = surface_vertex_normals(&surface.vertices, &surface.triangles);
        let mut order: Vec<u32> = (0..surface.triangles.len() as u32).collect();
        let centroids: Vec<Vector3<f64>> = surface
            .triangles
            .iter()
            .map(|t| t.iter().map(|&v| surface.vertices[v as usize]).sum::<Vector3<f64>>() / 3.0)
            .collect();
        let mut nodes = Vec::new();
        let n = order.len();
        build(&surface, &centroids, &mut order, 0, n, &mut nodes);
        Self {
            surface,
            normals,
            nodes,
            order,
        }
    }

    /// A target made of the faces `faces` of the vertex set `x` (e.g. a
    /// simulated organ's boundary at positions `x`), with only the vertices
    /// the faces use (renumbered).
    pub fn from_faces(x: &[Vector3<f64>], faces: &[[u32; 3]]) -> Self {
        Self::new(TriSurface::compact(x, faces))
    }

    /// The same surface keeping every vertex of `x` and its numbering (the
    /// triangles of a closest point then name mesh vertices).
    pub fn from_mesh_faces(x: &[Vector3<f64>], faces: &[[u32; 3]]) -> Self {
        Self::new(TriSurface {
            vertices: x.to_vec(),
            triangles: faces.to_vec(),
        })
    }

    /// The closest point of the surface to `p`.
    pub fn closest(&self, p: &Vector3<f64>) -> ClosestPoint {
        self.closest_where(p, f64::INFINITY, |_| true)
            .expect("a target surface has a triangle")
    }

    /// The closest point to `p` on the triangles that `accept` (by index)
    /// and nearer than `radius`, if there is one: the branch and bound
    /// starts at `radius`, so a small radius visits few nodes.
    pub fn closest_where(&self, p: &Vector3<f64>, radius: f64, accept: impl Fn(usize) -> bool) -> Option<ClosestPoint> {
        let mut best = (radius * radius, Vector3::zeros(), usize::MAX, [0.0; 3]);
        let mut stack = vec![0u32];
        while let Some(i) = stack.pop() {
            let node = &self.nodes[i as usize];
            if box_distance_squared(p, &node.lo, &node.hi) >= best.0 {
                continue;
            }
            if node.count > 0 {
                for &t in &self.order[node.start as usize..(node.start + node.count) as usize] {
                    if !accept(t as usize) {
                        continue;
                    }
                    let [a, b, c] = self.surface.triangles[t as usize].map(|v| self.surface.vertices[v as usize]);
                    let (q, bary) = closest_on_triangle(p, &a, &b, &c);
                    let d2 = (p - q).norm_squared();
                    if d2 < best.0 {
                        best = (d2, q, t as usize, bary);
                    }
                }
            } else {
                // nearer child last (popped first)
                let (l, r) = (&self.nodes[node.left as usize], &self.nodes[node.right as usize]);
                let dl = box_distance_squared(p, &l.lo, &l.hi);
                let dr = box_distance_squared(p, &r.lo, &r.hi);
                if dl < dr {
                    stack.push(node.right);
                    stack.push(node.left);
                } else {
                    stack.push(node.left);
                    stack.push(node.right);
                }
            }
        }
        let (d2, point, triangle, bary) = best;
        if triangle == usize::MAX {
            return None;
        }
        let tri = self.surface.triangles[triangle];
        let normal = (0..3)
            .map(|k| self.normals[tri[k] as usize] * bary[k])
            .sum::<Vector3<f64>>()
            .try_normalize(0.0)
            .unwrap_or_else(|| {
                let [a, b, c] = tri.map(|v| self.surface.vertices[v as usize]);
                (b - a).cross(&(c - a)).normalize()
            });
        Some(ClosestPoint {
            point,
            normal,
            distance: d2.sqrt(),
            triangle,
            barycentric: bary,
        })
    }

    /// The winding number of the surface at `p` by a ray from `p` along
    /// `direction`: the crossings of outward triangles less the crossings
    /// of inward ones, found through the hierarchy (O(log n) for a ray that
    /// meets few triangles). For a closed surface it is the generalized
    /// winding number rounded ([`crate::geometry::skin::winding_number`],
    /// which costs every triangle), 2 where `p` lies inside two overlapping
    /// parts, as long as the ray meets no edge or vertex exactly.
    pub fn ray_winding(&self, p: &Vector3<f64>, direction: &Vector3<f64>) -> i32 {
        let inv = direction.map(|c| 1.0 / c);
        let mut sum = 0;
        let mut stack = vec![0u32];
        while let Some(i) = stack.pop() {
            let node = &self.nodes[i as usize];
            if !ray_meets_box(p, &inv, &node.lo, &node.hi) {
                continue;
            }
            if node.count > 0 {
                for &t in &self.order[node.start as usize..(node.start + node.count) as usize] {
                    let [a, b, c] = self.surface.triangles[t as usize].map(|v| self.surface.vertices[v as usize]);
                    if let Some((_, det)) = ray_triangle(p, direction, &a, &b, &c) {
                        sum += if det < 0.0 { 1 } else { -1 };
                    }
                }
            } else {
                stack.push(node.left);
                stack.push(node.right);
            }
        }
        sum
    }

    /// Closest points of every `points` (in parallel).
    pub fn closest_all(&self, points: &[Vector3<f64>]) -> Vec<ClosestPoint> {
        use rayon::prelude::*;
        points.par_iter().map(|p| self.closest(p)).collect()
    }

    /// Distance error of `points` to this surface.
    pub fn error(&self, points: &[Vector3<f64>]) -> SurfaceError {
        let d: Vec<f64> = self.closest_all(points).iter().map(|c| c.distance).collect();
        SurfaceError::of(&d)
    }
}

/// Errors both ways between the surface `faces` at positions `x` and
/// `target`: (`x`'s surface vertices to the target, the target's vertices
/// to `x`'s surface).
pub fn symmetric_error(x: &[Vector3<f64>], faces: &[[u32; 3]], target: &TargetSurface) -> (SurfaceError, SurfaceError) {
    let simulated = TargetSurface::from_faces(x, faces);
    (
        target.error(&simulated.surface.vertices),
        simulated.error(&target.surface.vertices),
    )
}

fn build(
    s: &TriSurface,
    centroids: &[Vector3<f64>],
    order: &mut [u32],
    start: usize,
    end: usize,
    nodes: &mut Vec<Node>,
) -> u32 {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for &t in &order[start..end] {
        for &v in &s.triangles[t as usize] {
            lo = lo.inf(&s.vertices[v as usize]);
            hi = hi.sup(&s.vertices[v as usize]);
        }
    }
    let index = nodes.len() as u32;
    nodes.push(Node {
        lo,
        hi,
        start: start as u32,
        count: (end - start) as u32,
        left: 0,
        right: 0,
    });
    if end - start <= LEAF {
        return index;
    }
    let extent = hi - lo;
    let axis = extent.imax();
    let mid = start + (end - start) / 2;
    order[start..end].select_nth_unstable_by(mid - start, |a, b| {
        centroids[*a as usize][axis].total_cmp(&centroids[*b as usize][axis])
    });
    let left = build(s, centroids, order, start, mid, nodes);
    let right = build(s, centroids, order, mid, end, nodes);
    let node = &mut nodes[index as usize];
    node.count = 0;
    node.left = left;
    node.right = right;
    index
}

/// Whether the ray from `p` with inverse direction `inv` meets the box (slabs).
#[inline]
fn ray_meets_box(p: &Vector3<f64>, inv: &Vector3<f64>, lo: &Vector3<f64>, hi: &Vector3<f64>) -> bool {
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for k in 0..3 {
        let (a, b) = ((lo[k] - p[k]) * inv[k], (hi[k] - p[k]) * inv[k]);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    t0 <= t1
}

/// Where the ray from `p` along `d` crosses triangle `abc` (Möller and
/// Trumbore 1997): the ray parameter $t \ge 0$ of the crossing ($p + t d$)
/// and the determinant $-d \cdot ((b - a) \times (c - a))$, negative where
/// the ray leaves through the triangle (along its normal, by its winding).
/// `None` when it misses, or runs parallel to the triangle's plane.
#[inline]
pub(crate) fn ray_triangle(
    p: &Vector3<f64>,
    d: &Vector3<f64>,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    c: &Vector3<f64>,
) -> Option<(f64, f64)> {
    let (e1, e2) = (b - a, c - a);
    let q = d.cross(&e2);
    let det = e1.dot(&q);
    if det.abs() <= 1e-12 * e1.norm() * e2.norm() * d.norm() {
        return None;
    }
    let s = p - a;
    let u = s.dot(&q) / det;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let r = s.cross(&e1);
    let v = d.dot(&r) / det;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = e2.dot(&r) / det;
    (t >= 0.0).then_some((t, det))
}

#[inline]
fn box_distance_squared(p: &Vector3<f64>, lo: &Vector3<f64>, hi: &Vector3<f64>) -> f64 {
    (0..3)
        .map(|k| {
            let d = (lo[k] - p[k]).max(0.0).max(p[k] - hi[k]);
            d * d
        })
        .sum()
}

/// Closest point of triangle `abc` to `p` and its barycentric coordinates
/// (Ericson 2004, §5.1.5).
pub fn closest_on_triangle(
    p: &Vector3<f64>,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    c: &Vector3<f64>,
) -> (Vector3<f64>, [f64; 3]) {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(&ap);
    let d2 = ac.dot(&ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (*a, [1.0, 0.0, 0.0]);
    }
    let bp = p - b;
    let d3 = ab.dot(&bp);
    let d4 = ac.dot(&bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (*b, [0.0, 1.0, 0.0]);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + ab * v, [1.0 - v, v, 0.0]);
    }
    let cp = p - c;
    let d5 = ab.dot(&cp);
    let d6 = ac.dot(&cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (*c, [0.0, 0.0, 1.0]);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + ac * w, [1.0 - w, 0.0, w]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, [0.0, 1.0 - w, w]);
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    (a + ab * v + ac * w, [1.0 - v - w, v, w])
}

/// Area weights of the vertices of `faces` at positions `x`: one third of
/// the area of every face around a vertex, normalized to sum 1 over the
/// surface vertices. Returns (surface vertices ascending, their weights).
pub fn vertex_area_weights(x: &[Vector3<f64>], faces: &[[u32; 3]]) -> (Vec<usize>, Vec<f64>) {
    let mut area = vec![0.0; x.len()];
    let mut on = vec![false; x.len()];
    for f in faces {
        let [a, b, c] = f.map(|v| x[v as usize]);
        let third = (b - a).cross(&(c - a)).norm() / 6.0;
        for &v in f {
            area[v as usize] += third;
            on[v as usize] = true;
        }
    }
    let vertices: Vec<usize> = (0..x.len()).filter(|&v| on[v]).collect();
    let total: f64 = vertices.iter().map(|&v| area[v]).sum();
    let weights = vertices.iter().map(|&v| area[v] / total).collect();
    (vertices, weights)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fem::topology::boundary_faces;
    use crate::procedural::box_grid;

    #[test]
    fn closest_points_match_brute_force_on_a_box() {
        let grid = box_grid(Vector3::new(0.02, 0.01, 0.03), [3, 2, 4]).unwrap();
        let faces = boundary_faces(&grid.mesh.tets);
        let target = TargetSurface::from_faces(&grid.mesh.vertices, &faces);
        for i in 0..200 {
            let f = i as f64;
            let p = Vector3::new(
                (f * 0.37).sin() * 0.03,
                (f * 0.71).cos() * 0.02,
                (f * 0.13).sin() * 0.04 + 0.015,
            );
            let fast = target.closest(&p);
            let brute = target
                .surface
                .triangles
                .iter()
                .map(|t| {
                    let [a, b, c] = t.map(|v| target.surface.vertices[v as usize]);
                    (p - closest_on_triangle(&p, &a, &b, &c).0).norm()
                })
                .fold(f64::INFINITY, f64::min);
            assert!((fast.distance - brute).abs() < 1e-15, "{} vs {brute}", fast.distance);
        }
        // inside, 1 mm below the face z = 0: distance 1 mm, normal -z
        let c = target.closest(&Vector3::new(0.01, 0.005, 0.001));
        assert!((c.distance - 0.001).abs() < 1e-15 && (c.normal + Vector3::z()).norm() < 1e-12);
        let (v, w) = vertex_area_weights(&grid.mesh.vertices, &faces);
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-14 && v.len() < grid.mesh.n_vertices());
    }

    #[test]
    fn the_99th_percentile_leaves_out_the_worst_one_in_a_hundred() {
        // 1, 2, ..., 200: the nearest-rank 99th percentile is the 198th
        let d: Vec<f64> = (1..=200).rev().map(f64::from).collect();
        let e = SurfaceError::of(&d);
        assert_eq!((e.max, e.p99), (200.0, 198.0));
        assert_eq!(SurfaceError::of(&[3.0]).p99, 3.0);
        assert_eq!(SurfaceError::of(&[]).p99, 0.0);
        // pooled: the largest of the percentiles
        let pooled = SurfaceError::pooled([e, SurfaceError::of(&[5.0])]);
        assert_eq!(pooled.p99, 198.0);
    }
}
