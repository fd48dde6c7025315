//! Procedurally generated meshes: structured bars and spindle-shaped muscles
//! (used by the straight-muscle experiment, tests and benchmarks), and the
//! organs of the procedural hand as signed distance functions ([`organs`]).

pub mod bar;
pub mod bone_shape;
pub mod hand;
pub mod organs;

pub use bar::{StructuredMesh, box_grid, grid_mapped, spindle, tube};
