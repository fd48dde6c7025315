//! Geometry of triangle surfaces: the surface type ([`TriSurface`]), the
//! closest point of a triangle and of a surface (a bounding-volume hierarchy
//! over its triangles), and the distance between two surfaces
//! ([`SurfaceError`], [`symmetric_error`]); whether a surface is a whole
//! skin and what lies outside it ([`skin`]).
//!
//! The model's render surface, the fitting's correspondences and the
//! accuracy measurements against scans all use these.

pub mod closest;
pub mod skin;
pub mod surface;

pub use closest::{
    ClosestPoint, SurfaceError, TargetSurface, closest_on_triangle, symmetric_error, vertex_area_weights,
};
pub use skin::{SignedDistance, SurfaceTopology, folded_triangles, self_intersections, split_non_manifold};
pub use surface::TriSurface;
