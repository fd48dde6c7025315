//! Distances between surfaces: how far a simulated organ surface lies from
//! its scan.
//!
//! [`SurfaceDistance`] answers "how far is point $p$ from the triangle
//! surface $S$": $d(p, S) = \min_{T \in S} \|p - \mathrm{cp}_T(p)\|$, with
//! $\mathrm{cp}_T$ the closest point of triangle $T$ (Ericson 2005, §5.1.5),
//! through a bounding-volume hierarchy of the triangles' boxes (median
//! splits, branch and bound). [`surface_error`] is the symmetric error of two
//! surfaces: the distances of every vertex of each surface to the other
//! surface, their mean and maximum (a discrete Hausdorff distance). The two
//! surfaces need not share vertices or triangles (a runtime mesh against a
//! finer scan).
//!
//! # References
//! - Ericson, C. (2005). Real-Time Collision Detection, §5.1.5 (closest point on a triangle).

use nalgebra::Vector3;

use crate::model::TriSurface;

/// The closest point to `p` on the triangle `(a, b, c)` (Ericson 2005, §5.1.5).
pub fn closest_point_on_triangle(
    p: &Vector3<f64>,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    c: &Vector3<f64>,
) -> Vector3<f64> {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return *a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return *b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return *c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
}

#[derive(Clone, Copy, Debug)]
struct Aabb {
    lo: Vector3<f64>,
    hi: Vector3<f64>,
}

impl Aabb {
    fn empty() -> Self {
        Self {
            lo: Vector3::repeat(f64::INFINITY),
            hi: Vector3::repeat(f64::NEG_INFINITY),
        }
    }
    fn grow(&mut self, p: &Vector3<f64>) {
        self.lo = self.lo.inf(p);
        self.hi = self.hi.sup(p);
    }
    fn union(&self, o: &Aabb) -> Aabb {
        Aabb {
            lo: self.lo.inf(&o.lo),
            hi: self.hi.sup(&o.hi),
        }
    }
    /// Squared distance from `p` to the box (0 inside).
    fn distance2(&self, p: &Vector3<f64>) -> f64 {
        let d = (self.lo - p).sup(&(p - self.hi)).sup(&Vector3::zeros());
        d.norm_squared()
    }
}

#[derive(Clone, Debug)]
enum Node {
    Leaf { bounds: Aabb, first: u32, count: u32 },
    Inner { bounds: Aabb, left: u32, right: u32 },
}

impl Node {
    fn bounds(&self) -> &Aabb {
        match self {
            Node::Leaf { bounds, .. } | Node::Inner { bounds, .. } => bounds,
        }
    }
}

const LEAF_SIZE: usize = 4;

/// Point-to-surface distance queries on one triangle surface.
#[derive(Clone, Debug)]
pub struct SurfaceDistance {
    vertices: Vec<Vector3<f64>>,
    triangles: Vec<[u32; 3]>,
    nodes: Vec<Node>,
}

impl SurfaceDistance {
    /// The hierarchy of `surface`'s triangles.
    pub fn new(surface: &TriSurface) -> Self {
        let mut s = Self {
            vertices: surface.vertices.clone(),
            triangles: surface.triangles.clone(),
            nodes: Vec::new(),
        };
        if !s.triangles.is_empty() {
            let n = s.triangles.len();
            s.build(0, n);
        }
        s
    }

    fn tri_bounds(&self, t: &[u32; 3]) -> Aabb {
        let mut b = Aabb::empty();
        t.iter().for_each(|&v| b.grow(&self.vertices[v as usize]));
        b
    }

    fn centroid(&self, t: &[u32; 3]) -> Vector3<f64> {
        t.iter().map(|&v| self.vertices[v as usize]).sum::<Vector3<f64>>() / 3.0
    }

    /// Builds the node of triangles `first..first + count`; returns its index.
    fn build(&mut self, first: usize, count: usize) -> u32 {
        let bounds = self.triangles[first..first + count]
            .iter()
            .fold(Aabb::empty(), |b, t| b.union(&self.tri_bounds(t)));
        let index = self.nodes.len() as u32;
        if count <= LEAF_SIZE {
            self.nodes.push(Node::Leaf {
                bounds,
                first: first as u32,
                count: count as u32,
            });
            return index;
        }
        let extent = bounds.hi - bounds.lo;
        let axis = extent.imax();
        let mut tris = std::mem::take(&mut self.triangles);
        tris[first..first + count].sort_by(|a, b| self.centroid(a)[axis].total_cmp(&self.centroid(b)[axis]));
        self.triangles = tris;
        self.nodes.push(Node::Leaf {
            bounds,
            first: 0,
            count: 0,
        });
        let half = count / 2;
        let left = self.build(first, half);
        let right = self.build(first + half, count - half);
        self.nodes[index as usize] = Node::Inner { bounds, left, right };
        index
    }

    /// The distance from `p` to the surface (infinite for an empty surface).
    pub fn distance(&self, p: &Vector3<f64>) -> f64 {
        if self.nodes.is_empty() {
            return f64::INFINITY;
        }
        let mut best = f64::INFINITY;
        let mut stack = vec![0u32];
        while let Some(i) = stack.pop() {
            let node = &self.nodes[i as usize];
            if node.bounds().distance2(p) >= best {
                continue;
            }
            match node {
                Node::Leaf { first, count, .. } => {
                    for t in &self.triangles[*first as usize..(*first + *count) as usize] {
                        let [a, b, c] = t.map(|v| self.vertices[v as usize]);
                        best = best.min((closest_point_on_triangle(p, &a, &b, &c) - p).norm_squared());
                    }
                }
                Node::Inner { left, right, .. } => {
                    // nearer child last, so it is searched first
                    let (dl, dr) = (
                        self.nodes[*left as usize].bounds().distance2(p),
                        self.nodes[*right as usize].bounds().distance2(p),
                    );
                    if dl < dr {
                        stack.extend([*right, *left]);
                    } else {
                        stack.extend([*left, *right]);
                    }
                }
            }
        }
        best.sqrt()
    }
}

/// The error between two surfaces, m.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SurfaceError {
    /// Mean over the vertices of both surfaces of the distance to the other surface.
    pub mean: f64,
    /// Largest such distance (a discrete Hausdorff distance).
    pub max: f64,
}

/// The symmetric error between surfaces `a` and `b` (module docs).
pub fn surface_error(a: &TriSurface, b: &TriSurface) -> SurfaceError {
    let (da, db) = (SurfaceDistance::new(a), SurfaceDistance::new(b));
    let mut sum = 0.0;
    let mut max = 0.0f64;
    for d in a
        .vertices
        .iter()
        .map(|p| db.distance(p))
        .chain(b.vertices.iter().map(|p| da.distance(p)))
    {
        sum += d;
        max = max.max(d);
    }
    let n = a.vertices.len() + b.vertices.len();
    SurfaceError {
        mean: if n > 0 { sum / n as f64 } else { 0.0 },
        max,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: usize, z: f64) -> TriSurface {
        let mut vertices = Vec::new();
        let mut triangles = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                vertices.push(Vector3::new(i as f64 / n as f64, j as f64 / n as f64, z));
            }
        }
        let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
        for j in 0..n {
            for i in 0..n {
                triangles.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                triangles.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        TriSurface { vertices, triangles }
    }

    #[test]
    fn the_hierarchy_agrees_with_brute_force() {
        let s = grid(9, 0.0);
        let d = SurfaceDistance::new(&s);
        for k in 0..200 {
            let t = k as f64;
            let p = Vector3::new((t * 0.37).sin() * 1.5, (t * 0.91).cos() * 1.5, (t * 0.13).sin());
            let brute = s
                .triangles
                .iter()
                .map(|t| {
                    let [a, b, c] = t.map(|v| s.vertices[v as usize]);
                    (closest_point_on_triangle(&p, &a, &b, &c) - p).norm()
                })
                .fold(f64::INFINITY, f64::min);
            assert!(
                (d.distance(&p) - brute).abs() < 1e-12,
                "{p:?}: {} vs {brute}",
                d.distance(&p)
            );
        }
    }

    #[test]
    fn parallel_planes_are_their_gap_apart() {
        let e = surface_error(&grid(5, 0.0), &grid(7, 0.25));
        assert!((e.mean - 0.25).abs() < 1e-12 && (e.max - 0.25).abs() < 1e-12, "{e:?}");
        let same = surface_error(&grid(5, 0.0), &grid(5, 0.0));
        assert_eq!(same, SurfaceError { mean: 0.0, max: 0.0 });
    }

    #[test]
    fn closest_point_regions() {
        let (a, b, c) = (Vector3::zeros(), Vector3::x(), Vector3::y());
        assert_eq!(closest_point_on_triangle(&Vector3::new(-1.0, -1.0, 0.0), &a, &b, &c), a);
        assert_eq!(closest_point_on_triangle(&Vector3::new(2.0, -0.5, 0.0), &a, &b, &c), b);
        let edge = closest_point_on_triangle(&Vector3::new(1.0, 1.0, 0.0), &a, &b, &c);
        assert!((edge - Vector3::new(0.5, 0.5, 0.0)).norm() < 1e-12);
        let inside = closest_point_on_triangle(&Vector3::new(0.2, 0.3, 0.7), &a, &b, &c);
        assert!((inside - Vector3::new(0.2, 0.3, 0.0)).norm() < 1e-12);
    }
}
