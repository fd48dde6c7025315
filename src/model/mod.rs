//! The hand model: assets on disk and their validation.
//!
//! This is the low-level file layer: each format module reads and writes one kind of
//! file and checks what the format itself can check (syntax, types, shapes, finite
//! values, index ranges), failing with an [`AssetError`] that names the file, the item and
//! the problem. It never panics on a bad file.
//!
//! - [`npy`]: NumPy `.npy` arrays (`numpy.lib.format` versions 1.0–3.0 read, 1.0 written),
//!   typed by [`NpyElement`], with helpers for points and index rows;
//! - [`obj`]: triangle surfaces ([`TriSurface`]) as Wavefront OBJ (read and write) and
//!   ASCII PLY (write);
//! - [`json`]: serde types as JSON files (pretty, deterministic);
//! - [`error`]: the error type, [`AssetError`];
//! - [`manifest`] and [`hand`]: the hand model's asset folder (manifest + arrays +
//!   surfaces), [`HandModel::save`] and the validating
//!   [`HandModel::load`];
//! - [`pose_space`]: the per-pose strain assets ([`PoseSpaceAssets`]);
//! - [`fibers`]: the muscles' fiber fields and handle tets ([`MuscleFibers`]);
//! - [`render_surface`]: the skin's finer render surface embedded in the envelope ([`EmbeddedSurface`]);
//!   [`render_carry`]: the bones' share in carrying the part of it outside the coarse mesh.

pub mod anatomy;
pub mod bone_shape;
pub mod error;
pub mod fibers;
mod file;
pub mod hand;
mod hand_entries;
pub mod json;
pub mod manifest;
pub mod npy;
mod npy_header;
pub mod obj;
pub mod pose_space;
pub mod render_carry;
pub mod render_surface;
pub mod skin_check;
pub mod skinning;

pub use crate::geometry::TriSurface;
pub use anatomy::{BoneRegion, OrganKind, Side, TendonGroup};
pub use error::AssetError;
pub use fibers::MuscleFibers;
pub use hand::{HandModel, Organ, organ_surface};
pub use json::{read_json, write_json};
pub use npy::{NpyArray, NpyElement, parse_npy, read_index_rows, read_npy, read_npy_matrix, read_points, write_npy};
pub use obj::{parse_obj, read_obj, write_obj, write_ply_ascii};
pub use pose_space::{PoseSpaceAssets, StrainOrigin, StrainStorage};
pub use render_surface::EmbeddedSurface;
