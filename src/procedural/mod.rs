//! Procedurally generated meshes: structured bars and spindle-shaped muscles
//! (used by the straight-muscle experiment, tests and benchmarks), the
//! organs of the procedural hand as signed distance functions ([`organs`]),
//! the tendon groups' paths ([`tendons`]), meshed at a level of detail ([`hand`]), and the procedural hand as a
//! model ([`generate_hand`]).

pub mod bar;
pub mod generate;
pub mod hand;
pub mod organs;
pub mod tendons;

pub use bar::{StructuredMesh, box_grid, grid_mapped, spindle, tube};
pub use generate::{GenerateError, embed_render_surface, generate_hand, generate_hand_at};
