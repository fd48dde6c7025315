//! Folded and self-intersecting triangles (module docs of [`super`]).

use std::collections::HashMap;

use nalgebra::Vector3;

use super::unit_normal;
use crate::geometry::TriSurface;

/// The triangles of `surface` that are folded: whose normal points against
/// the mean normal of their edge neighbours (module docs). Degenerate
/// triangles (zero area) are not counted.
pub fn folded_triangles(surface: &TriSurface) -> Vec<usize> {
    let x = &surface.vertices;
    let tris = &surface.triangles;
    let normals: Vec<Vector3<f64>> = tris.iter().map(|t| unit_normal(x, t)).collect();
    let mut by_edge: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
    for (i, t) in tris.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            by_edge.entry((a.min(b), a.max(b))).or_default().push(i);
        }
    }
    (0..tris.len())
        .filter(|&i| {
            let t = tris[i];
            let mut sum = Vector3::zeros();
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                for &j in by_edge.get(&(a.min(b), a.max(b))).into_iter().flatten() {
                    if j != i {
                        sum += normals[j];
                    }
                }
            }
            normals[i] != Vector3::zeros() && sum != Vector3::zeros() && normals[i].dot(&sum) < 0.0
        })
        .collect()
}

/// The pairs of triangles of `surface` that share no vertex and intersect
/// (module docs), as (lower index, higher index), ascending.
pub fn self_intersections(surface: &TriSurface) -> Vec<(usize, usize)> {
    let x = &surface.vertices;
    let tris = &surface.triangles;
    if tris.is_empty() {
        return Vec::new();
    }
    let corner = |t: &[u32; 3]| t.map(|v| x.get(v as usize).copied().unwrap_or_default());
    let boxes: Vec<(Vector3<f64>, Vector3<f64>)> = tris
        .iter()
        .map(|t| {
            let p = corner(t);
            (p[0].inf(&p[1]).inf(&p[2]), p[0].sup(&p[1]).sup(&p[2]))
        })
        .collect();
    // cells about twice the mean triangle size
    let size: f64 = boxes.iter().map(|(lo, hi)| (hi - lo).max()).sum::<f64>() / tris.len() as f64;
    let cell = (2.0 * size).max(1e-9);
    let key = |p: &Vector3<f64>| p.map(|c| (c / cell).floor() as i64);
    let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
    for (i, (lo, hi)) in boxes.iter().enumerate() {
        let (a, b) = (key(lo), key(hi));
        for cx in a.x..=b.x {
            for cy in a.y..=b.y {
                for cz in a.z..=b.z {
                    grid.entry([cx, cy, cz]).or_default().push(i as u32);
                }
            }
        }
    }
    let mut pairs = Vec::new();
    for members in grid.values() {
        for (k, &i) in members.iter().enumerate() {
            for &j in &members[k + 1..] {
                let (i, j) = (i.min(j) as usize, i.max(j) as usize);
                let (bi, bj) = (&boxes[i], &boxes[j]);
                let overlap = (0..3).all(|d| bi.0[d] <= bj.1[d] && bj.0[d] <= bi.1[d]);
                if !overlap || tris[i].iter().any(|v| tris[j].contains(v)) {
                    continue;
                }
                if triangles_intersect(&corner(&tris[i]), &corner(&tris[j])) {
                    pairs.push((i, j));
                }
            }
        }
    }
    pairs.sort_unstable();
    pairs.dedup();
    pairs
}

/// Whether two triangles intersect: an edge of one crosses the other
/// (general position; coplanar overlaps are not detected).
pub fn triangles_intersect(a: &[Vector3<f64>; 3], b: &[Vector3<f64>; 3]) -> bool {
    (0..3).any(|k| segment_crosses_triangle(&a[k], &a[(k + 1) % 3], b))
        || (0..3).any(|k| segment_crosses_triangle(&b[k], &b[(k + 1) % 3], a))
}

/// Whether the segment from `p` to `q` crosses triangle `t`.
fn segment_crosses_triangle(p: &Vector3<f64>, q: &Vector3<f64>, t: &[Vector3<f64>; 3]) -> bool {
    crate::geometry::closest::ray_triangle(p, &(q - p), &t[0], &t[1], &t[2]).is_some_and(|(along, _)| along <= 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::SurfaceTopology;
    use crate::geometry::skin::fixtures::octahedron;
    #[test]
    fn a_flipped_triangle_is_misoriented_and_folded() {
        let mut s = octahedron();
        assert!(folded_triangles(&s).is_empty());
        s.triangles[0] = [0, 4, 2];
        assert_eq!(SurfaceTopology::of(&s).misoriented_edges, 3);
        assert_eq!(folded_triangles(&s), vec![0]);
    }

    #[test]
    fn crossing_triangles_are_found_and_touching_ones_are_not() {
        let a = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(0.0, 1.0, 0.0),
        ];
        let through = [
            Vector3::new(0.2, 0.2, -1.0),
            Vector3::new(0.2, 0.2, 1.0),
            Vector3::new(0.3, 0.9, 0.0),
        ];
        let above = [
            Vector3::new(0.2, 0.2, 0.1),
            Vector3::new(0.2, 0.2, 1.0),
            Vector3::new(0.3, 0.9, 0.5),
        ];
        assert!(triangles_intersect(&a, &through));
        assert!(!triangles_intersect(&a, &above));
        // an octahedron and a copy pushed halfway into it
        let mut s = octahedron();
        assert!(self_intersections(&s).is_empty());
        let n = s.vertices.len() as u32;
        let copy: Vec<Vector3<f64>> = s.vertices.iter().map(|v| v + Vector3::new(0.9, 0.1, 0.05)).collect();
        s.vertices.extend(copy);
        let tris = s.triangles.clone();
        s.triangles.extend(tris.iter().map(|t| t.map(|v| v + n)));
        assert!(!self_intersections(&s).is_empty());
    }
}
