//! Is a triangle surface a whole skin? Its topology (boundary edges, holes,
//! non-manifold edges and vertices, orientation), its folds and
//! self-intersections, and which points lie outside it.
//!
//! - **Topology** ([`SurfaceTopology::of`]): an edge used by one triangle is
//!   a boundary edge, by three or more a non-manifold edge; an edge used
//!   twice in the same direction breaks the orientation. The boundary edges
//!   chain into loops, the **holes**; a hole's cap area is that of the fan
//!   from its rim's centroid. A vertex whose triangles form more than one fan
//!   around it (two cones touching at a tip) is non-manifold. A closed,
//!   consistently oriented 2-manifold has none of these.
//! - **Folds** ([`folded_triangles`]): a triangle whose unit normal points
//!   against the mean unit normal of its edge neighbours, i.e. the surface
//!   turns back on itself across its edges.
//! - **Self-intersections** ([`self_intersections`]): pairs of triangles that
//!   share no vertex and intersect, found through a uniform grid over the
//!   triangles' bounding boxes; two triangles in general position intersect
//!   exactly when an edge of one crosses the other (Möller 1997 tests the
//!   same with interval overlaps), and each edge–triangle crossing is the
//!   Möller–Trumbore segment test.
//! - **Outside** ([`SignedDistance`]): the signed distance of a point to a
//!   closed, outward-oriented surface, positive outside: the closest point
//!   (the bounding-volume hierarchy of [`TargetSurface`](crate::geometry::TargetSurface)) and the sign of
//!   the angle-weighted pseudo-normal of the closest feature (face, edge or
//!   vertex), which is exact for a closed 2-manifold (Bærentzen and Aanæs
//!   2005); where the surface intersects itself (a fingertip pressed into
//!   the palm) the generalized winding number tells whether a point is
//!   outside every part of it ([`SignedDistance::winding_number`]).
//!
//! [`split_non_manifold`] cuts a surface apart where two sheets touch.
//!
//! # References
//! - Guéziec, A., Taubin, G., Lazarus, F., Horn, B. (2001). Cutting and stitching: converting sets of polygons to manifold surfaces. IEEE TVCG 7(2).
//! - Jacobson, A., Kavan, L., Sorkine-Hornung, O. (2013). Robust inside-outside segmentation using generalized winding numbers. ACM TOG 32(4).
//! - Van Oosterom, A., Strackee, J. (1983). The solid angle of a plane triangle. IEEE Trans. Biomed. Eng. 30(2).
//! - Bærentzen, J. A., Aanæs, H. (2005). Signed distance computation using the angle weighted pseudonormal. IEEE TVCG 11(3).
//! - Möller, T. (1997). A fast triangle-triangle intersection test. Journal of Graphics Tools 2(2).
//! - Möller, T., Trumbore, B. (1997). Fast, minimum storage ray-triangle intersection. Journal of Graphics Tools 2(1).

mod folds;
mod inside;
mod topology;

pub use folds::{folded_triangles, self_intersections, triangles_intersect};
pub use inside::{SignedDistance, winding_number};
pub use topology::{SurfaceTopology, split_non_manifold};

use nalgebra::Vector3;

fn triangle_area(x: &[Vector3<f64>], t: &[u32; 3]) -> f64 {
    let [a, b, c] = t.map(|v| x.get(v as usize).copied().unwrap_or_default());
    0.5 * (b - a).cross(&(c - a)).norm()
}

fn unit_normal(x: &[Vector3<f64>], t: &[u32; 3]) -> Vector3<f64> {
    let [a, b, c] = t.map(|v| x.get(v as usize).copied().unwrap_or_default());
    (b - a).cross(&(c - a)).try_normalize(0.0).unwrap_or_default()
}

#[cfg(test)]
mod fixtures {
    use super::super::TriSurface;
    use nalgebra::Vector3;

    /// A closed octahedron, outward triangles.
    pub(super) fn octahedron() -> TriSurface {
        let vertices = vec![
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(-1.0, 0.0, 0.0),
            Vector3::new(0.0, 1.0, 0.0),
            Vector3::new(0.0, -1.0, 0.0),
            Vector3::new(0.0, 0.0, 1.0),
            Vector3::new(0.0, 0.0, -1.0),
        ];
        let triangles = vec![
            [0, 2, 4],
            [2, 1, 4],
            [1, 3, 4],
            [3, 0, 4],
            [2, 0, 5],
            [1, 2, 5],
            [3, 1, 5],
            [0, 3, 5],
        ];
        TriSurface { vertices, triangles }
    }
}
