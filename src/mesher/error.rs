//! Errors of the mesher, each naming what is wrong (the setting, the point, the
//! count) so that a caller can fix its input.

use nalgebra::Vector3;

use crate::fem::MeshError;

/// Why [`stuff`](super::stuff) produced no mesh.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum MesherError {
    /// Refinement's longest-edge propagation did not end within its bound of
    /// passes (a guard against a defect; it ends on every valid mesh).
    #[error("refinement did not end after {passes} propagation passes")]
    RefinementDidNotEnd {
        /// The bound.
        passes: usize,
    },
    /// A setting is out of range (the message names it and its value).
    #[error("invalid mesher settings: {0}")]
    InvalidSettings(String),
    /// The SDF's bounding box is not finite.
    #[error("SDF bounds are not finite: min {lo:?}, max {hi:?}")]
    InvalidBounds {
        /// Lower corner, metres.
        lo: Vector3<f64>,
        /// Upper corner, metres.
        hi: Vector3<f64>,
    },
    /// The lattice over the SDF's bounds would exceed the cell cap (memory
    /// protection: about 16 bytes per cell before output).
    #[error("lattice of {cells} cells at spacing {spacing:e} m exceeds the cap of {max_cells} cells")]
    TooManyCells {
        /// Cells the lattice would have.
        cells: u128,
        /// The cap ([`StuffingSettings::max_cells`](super::StuffingSettings::max_cells)).
        max_cells: usize,
        /// Lattice spacing, metres.
        spacing: f64,
    },
    /// The SDF returned NaN or an infinity.
    #[error("SDF value {value} at point ({}, {}, {}) m is not finite", point.x, point.y, point.z)]
    NonFiniteDistance {
        /// Where it was evaluated, metres.
        point: Vector3<f64>,
        /// What it returned.
        value: f64,
    },
    /// The SDF is negative at a lattice point outside its own bounds: the
    /// bounds do not contain the volume, and the mesh would be clipped.
    #[error(
        "SDF is negative ({value:e}) at ({}, {}, {}) m, outside its bounds: the bounds must contain the volume",
        point.x,
        point.y,
        point.z
    )]
    OutsideBounds {
        /// The lattice point, metres.
        point: Vector3<f64>,
        /// The SDF value there.
        value: f64,
    },
    /// The volume has no interior that this lattice resolves (the SDF is
    /// non-negative at every lattice point, or the bounds are empty).
    #[error("empty mesh: the SDF has no interior at lattice spacing {spacing:e} m")]
    Empty {
        /// Lattice spacing, metres.
        spacing: f64,
    },
    /// The produced mesh failed validation (a bug or a degenerate input).
    #[error("mesh validation failed: {0}")]
    Mesh(#[from] MeshError),
}
