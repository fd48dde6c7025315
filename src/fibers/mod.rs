//! Muscle fiber fields and handle tets, computed from an organ's rest mesh
//! and its origin and insertion regions.
//!
//! 1. [`field`]: a Laplace equation $\Delta u = 0$ on the muscle's tet mesh
//!    with $u = 0$ at the origin and $u = 1$ at the insertion; the fiber per
//!    tet $f = \nabla u / \|\nabla u\|$ and the frame $R = [f, \cdot, \cdot]$
//!    of the contraction strain $F_p = R\,\mathrm{diag}(a,1,1)\,R^T$
//!    (Saito et al. 2015).
//! 2. [`handles`]: 3–4 handle tets spread along the fiber (or given), which
//!    span the contraction subspace of the fitting.
//!
//! The generator stores both with every muscle ([`crate::model::MuscleFibers`],
//! [`muscle_fibers`]); the synthetic ground truth and the fitting read them.
//!
//! # References
//! - Saito, S., Zhou, Z., Kavan, L. (2015). Computational bodybuilding: anatomically-based modeling of human bodies. ACM TOG 34(4).
//! - Zheng, M., Wang, B., Huang, J., Barbič, J. (2022). Simulation of hand anatomy using medical imaging. ACM TOG 41(6), supplementary material §1.

pub mod error;
pub mod field;
pub mod handles;

pub use error::{FiberError, RegionRole};
pub use field::{EmptyRegion, FiberField, FiberReport, FiberSettings, fiber_field, organ_fiber_field, region_vertices};
pub use handles::{DEFAULT_HANDLES, automatic_handles};

use crate::model::fibers::HandleError;
use crate::model::{MuscleFibers, Organ};

/// Why a muscle's fibers could not be made.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum MuscleFibersError {
    /// The fiber field.
    #[error("fiber field: {0}")]
    Fiber(#[from] FiberError),
    /// The handle tets.
    #[error("handles: {0}")]
    Handles(#[from] HandleError),
}

/// The fiber field of muscle `organ` with `settings` and the
/// [`DEFAULT_HANDLES`] automatic handles, as stored with the model.
pub fn muscle_fibers(organ: &Organ, settings: &FiberSettings) -> Result<MuscleFibers, MuscleFibersError> {
    let field = organ_fiber_field(organ, settings)?;
    let handles = automatic_handles(&organ.mesh, &field, DEFAULT_HANDLES)?;
    Ok(MuscleFibers {
        coordinate: field.coordinate,
        directions: field.fibers,
        handles,
    })
}
