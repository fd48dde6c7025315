//! The points of the skin that carry contact springs: every vertex, edge
//! midpoint and triangle centroid of the simulated skin, $p = \sum_a w_a x_a$
//! over one triangle's corners (which share a tet, so a spring on them adds
//! nothing to the Hessian's pattern). The points between the vertices catch
//! an edge of a coarse triangle that crosses a surface while its vertices
//! stay clear.
//!
//! Each point stands for a share of the skin's area: a triangle of area $A$
//! gives $A/4$ to its centroid, $A/6$ to each edge midpoint (which has a
//! triangle on either side) and $A/12$ to each corner, so the shares sum to
//! the skin's area and a contact area is the sum of the pressed points'.

use std::collections::HashMap;

use nalgebra::Vector3;

use crate::fem::Attachment;
use crate::fem::attachment::MAX_ATTACHMENT_VERTICES;

/// A point of the skin, $p = \sum_a w_a x_a$ over `len` corners.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Sample {
    pub corners: [u32; 3],
    pub weights: [f64; 3],
    pub len: u8,
}

impl Sample {
    /// Its position in `x`.
    pub fn at(&self, x: &[Vector3<f64>]) -> Vector3<f64> {
        (0..self.len as usize)
            .map(|a| x[self.corners[a] as usize] * self.weights[a])
            .sum()
    }

    /// An attachment on its corners (stiffness 0: off), with a contact normal.
    pub fn attachment(&self, x: &[Vector3<f64>]) -> Attachment {
        let mut vertices = [self.corners[0]; MAX_ATTACHMENT_VERTICES];
        let mut weights = [0.0; MAX_ATTACHMENT_VERTICES];
        vertices[..3].copy_from_slice(&self.corners);
        weights[..3].copy_from_slice(&self.weights);
        Attachment {
            vertices,
            weights,
            len: self.len,
            stiffness: 0.0,
            target: self.at(x),
            slide: None,
            normal: Some(Vector3::z()),
        }
    }
}

/// The nearest other surface of each of `n` contact springs, as
/// `search(radius, look)` finds it (`look`: one flag per spring, which to
/// search; all where `None`), with `distance` of a hit. At a frame's start
/// (`frame_start`) it searches twice the margin and keeps in `reach` which
/// springs found something, then returns the hits within the margin; the
/// placements after it in the frame (the warm start's trials, the first
/// Newton steps) search only those, as the skin moves less than a margin
/// between them. A `reach` of another length (none yet) searches all.
pub(super) fn search_in_reach<T>(
    margin: f64,
    reach: &mut Vec<bool>,
    frame_start: bool,
    n: usize,
    distance: impl Fn(&T) -> f64,
    search: impl FnOnce(f64, Option<&[bool]>) -> Vec<Option<T>>,
) -> Vec<Option<T>> {
    if frame_start {
        let wide = search(2.0 * margin, None);
        reach.clear();
        reach.extend(wide.iter().map(Option::is_some));
        // within the margin: the same nearest point as a search there
        wide.into_iter().map(|h| h.filter(|h| distance(h) < margin)).collect()
    } else {
        search(margin, (reach.len() == n).then_some(&reach[..]))
    }
}

/// The skin's vertices (ascending), then its edges' midpoints, then its
/// triangles' centroids, each with its share of the area at `x`, keeping
/// the points whose corners `free` admits.
pub(super) fn skin_samples(
    triangles: &[[u32; 3]],
    x: &[Vector3<f64>],
    free: impl Fn(usize) -> bool,
) -> Vec<(Sample, f64)> {
    let mut vertex_area: HashMap<u32, f64> = HashMap::new();
    let mut edge_area: HashMap<(u32, u32), f64> = HashMap::new();
    let mut samples = Vec::new();
    let third = 1.0 / 3.0;
    let mut centroids = Vec::with_capacity(triangles.len());
    for &t in triangles {
        let [a, b, c] = t.map(|v| x[v as usize]);
        let area = 0.5 * (b - a).cross(&(c - a)).norm();
        for k in 0..3 {
            *vertex_area.entry(t[k]).or_default() += area / 12.0;
            let e = (t[k].min(t[(k + 1) % 3]), t[k].max(t[(k + 1) % 3]));
            *edge_area.entry(e).or_default() += area / 6.0;
        }
        centroids.push((
            Sample {
                corners: t,
                weights: [third; 3],
                len: 3,
            },
            area / 4.0,
        ));
    }
    let mut vertices: Vec<(u32, f64)> = vertex_area.into_iter().collect();
    vertices.sort_unstable_by_key(|v| v.0);
    let mut edges: Vec<((u32, u32), f64)> = edge_area.into_iter().collect();
    edges.sort_unstable_by_key(|e| e.0);
    samples.extend(vertices.into_iter().map(|(v, area)| {
        (
            Sample {
                corners: [v; 3],
                weights: [1.0, 0.0, 0.0],
                len: 1,
            },
            area,
        )
    }));
    samples.extend(edges.into_iter().map(|((a, b), area)| {
        (
            Sample {
                corners: [a, b, b],
                weights: [0.5, 0.5, 0.0],
                len: 2,
            },
            area,
        )
    }));
    samples.extend(centroids);
    samples.retain(|(s, _)| s.corners[..s.len as usize].iter().all(|&v| free(v as usize)));
    samples
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shares_sum_to_the_area_and_every_point_is_on_the_skin() {
        // a unit square of two triangles, and a third triangle off an edge
        let x = vec![
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(1.0, 1.0, 0.0),
            Vector3::new(0.0, 1.0, 0.0),
            Vector3::new(2.0, 0.0, 0.0),
        ];
        let triangles = [[0, 1, 2], [0, 2, 3], [1, 4, 2]];
        let samples = skin_samples(&triangles, &x, |_| true);
        // 5 vertices, 7 edges, 3 centroids
        assert_eq!(samples.len(), 5 + 7 + 3);
        let total: f64 = samples.iter().map(|s| s.1).sum();
        assert!((total - 1.5).abs() < 1e-15, "{total}");
        for (s, _) in &samples {
            let w: f64 = s.weights[..s.len as usize].iter().sum();
            assert!((w - 1.0).abs() < 1e-15);
            assert_eq!(s.attachment(&x).target, s.at(&x));
        }
        // a point on a vertex that is not free is left out
        let kept = skin_samples(&triangles, &x, |v| v != 4);
        assert_eq!(kept.len(), 15 - 1 - 2 - 1);
    }
}
