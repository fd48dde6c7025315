//! Signed distance and winding number of a closed surface (module docs of
//! [`super`]).

use std::collections::HashMap;

use nalgebra::Vector3;

use super::unit_normal;
use crate::geometry::{TargetSurface, TriSurface};

/// Signed distances to a closed, outward-oriented triangle surface
/// (module docs): positive outside.
#[derive(Clone, Debug)]
pub struct SignedDistance {
    target: TargetSurface,
    /// Angle-weighted pseudo-normal per vertex.
    vertex_normals: Vec<Vector3<f64>>,
    /// Sum of the two unit face normals per edge.
    edge_normals: HashMap<(u32, u32), Vector3<f64>>,
    face_normals: Vec<Vector3<f64>>,
}

impl SignedDistance {
    /// Prepares `surface` for signed-distance queries.
    pub fn new(surface: TriSurface) -> Self {
        let x = &surface.vertices;
        let face_normals: Vec<Vector3<f64>> = surface.triangles.iter().map(|t| unit_normal(x, t)).collect();
        let mut vertex_normals = vec![Vector3::zeros(); x.len()];
        let mut edge_normals: HashMap<(u32, u32), Vector3<f64>> = HashMap::new();
        for (t, n) in surface.triangles.iter().zip(&face_normals) {
            for k in 0..3 {
                let (v, a, b) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
                let get = |i: u32| x.get(i as usize).copied().unwrap_or_default();
                let (ea, eb) = (get(a) - get(v), get(b) - get(v));
                let angle = ea.angle(&eb);
                if let Some(m) = vertex_normals.get_mut(v as usize) {
                    *m += angle * n;
                }
                *edge_normals.entry((v.min(a), v.max(a))).or_default() += n;
            }
        }
        Self {
            target: TargetSurface::new(surface),
            vertex_normals,
            edge_normals,
            face_normals,
        }
    }

    /// The surface.
    pub fn surface(&self) -> &TriSurface {
        &self.target.surface
    }

    /// The generalized winding number of the surface at `p` (Jacobson et
    /// al. 2013): the sum of the solid angles of its triangles seen from
    /// `p` over 4π (Van Oosterom and Strackee 1983), 1 inside a closed
    /// outward surface, 0 outside, 2 where two parts of a self-intersecting
    /// surface overlap. Exact, O(triangles): for the few points the signed
    /// distance finds outside.
    pub fn winding_number(&self, p: &Vector3<f64>) -> f64 {
        winding_number(&self.target.surface.vertices, &self.target.surface.triangles, p)
    }

    /// How far `p` lies outside the surface, m, when it lies outside every
    /// part of it: a positive signed distance confirmed by a winding number
    /// under 1/2 (a point inside one finger and pressed into the palm is
    /// inside); `None` inside.
    pub fn outside(&self, p: &Vector3<f64>) -> Option<f64> {
        let d = self.distance(p);
        (d > 0.0 && self.winding_number(p) < 0.5).then_some(d)
    }

    /// Signed distance of `p` to the surface, m: positive outside.
    pub fn distance(&self, p: &Vector3<f64>) -> f64 {
        let c = self.target.closest(p);
        let t = self.target.surface.triangles[c.triangle];
        let w = c.barycentric;
        let tiny = 1e-9;
        let zeros: Vec<usize> = (0..3).filter(|&k| w[k] <= tiny).collect();
        let normal = match zeros.len() {
            0 => self.face_normals[c.triangle],
            1 => {
                // on the edge opposite the zero weight
                let (a, b) = (t[(zeros[0] + 1) % 3], t[(zeros[0] + 2) % 3]);
                self.edge_normals
                    .get(&(a.min(b), a.max(b)))
                    .copied()
                    .unwrap_or(self.face_normals[c.triangle])
            }
            _ => {
                let k = (0..3).find(|k| !zeros.contains(k)).unwrap_or(0);
                self.vertex_normals[t[k] as usize]
            }
        };
        let d = p - c.point;
        if d.dot(&normal) >= 0.0 { c.distance } else { -c.distance }
    }
}

/// The generalized winding number at `p` of the triangles `triangles` of
/// the vertices `x` ([`SignedDistance::winding_number`]). A triangle that
/// has `p` as a corner adds nothing, so a point of the surface itself gets
/// about 1/2 from the rest of a smooth closed surface, and about 3/2 where
/// it lies inside another part of it.
pub fn winding_number(x: &[Vector3<f64>], triangles: &[[u32; 3]], p: &Vector3<f64>) -> f64 {
    let sum: f64 = triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|v| x.get(v as usize).copied().unwrap_or_default() - p);
            let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
            let num = a.dot(&b.cross(&c));
            let den = la * lb * lc + a.dot(&b) * lc + b.dot(&c) * la + c.dot(&a) * lb;
            2.0 * num.atan2(den)
        })
        .sum();
    sum / (4.0 * std::f64::consts::PI)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::skin::fixtures::octahedron;

    #[test]
    fn signed_distance_is_exact_outside_inside_and_on_edges_and_corners() {
        let sd = SignedDistance::new(octahedron());
        // the face x + y + z = 1 is at distance 1/sqrt(3) from the centre
        let r = 1.0 / 3f64.sqrt();
        assert!((sd.distance(&Vector3::zeros()) + r).abs() < 1e-12);
        assert!((sd.distance(&Vector3::new(1.0, 1.0, 1.0)) - (3f64.sqrt() - r)).abs() < 1e-12);
        // beyond a corner and beyond an edge: outside
        assert!((sd.distance(&Vector3::new(2.0, 0.0, 0.0)) - 1.0).abs() < 1e-12);
        assert!(sd.distance(&Vector3::new(1.0, 1.0, 0.0)) > 0.0);
        // just inside near a corner and an edge
        assert!(sd.distance(&Vector3::new(0.99, 0.0, 0.0)) < 0.0);
        assert!(sd.distance(&Vector3::new(0.49, 0.49, 0.0)) < 0.0);
        assert!((sd.winding_number(&Vector3::new(0.1, 0.2, 0.3)) - 1.0).abs() < 1e-12);
        assert!(sd.winding_number(&Vector3::new(0.6, 0.6, 0.0)).abs() < 1e-12);
        assert_eq!(
            sd.outside(&Vector3::new(2.0, 0.0, 0.0)),
            Some(sd.distance(&Vector3::new(2.0, 0.0, 0.0)))
        );
        assert_eq!(sd.outside(&Vector3::new(0.1, 0.2, 0.3)), None);
    }
}
