//! Pose-space interpolation of plastic strains: each organ's strain
//! field at any pose, from its fields at the example poses.
//!
//! For an organ with example poses $q_k$ and example strain fields
//! $F_{p,k}$ (one SPD 3×3 matrix per tet), at pose $q$:
//! 1. **Joints** ([`organ_dofs()`]): only the degrees of freedom that affect the
//!    organ count — a muscle's spanned joints, a tendon group's digit, every
//!    joint for the envelope. Examples that coincide in those joints are
//!    merged into one node $g$ (the strains of its members are averaged).
//! 2. **Weights** ([`PoseWeights`]): a Gaussian-localized Shepard partition of
//!    unity over the nodes, in joint angles scaled by their ranges of motion:
//!    $$W_g(q) = \frac{u_g}{\sum_h u_h},\qquad u_g = \frac{e^{-d_g^2/2\sigma^2}}{d_g^2},\qquad d_g = \|S P (q - q_g)\|,$$
//!    with $W_g \in \[0,1\]$, $\sum_g W_g = 1$, $W_g(q_h) = \delta_{gh}$, smooth, and
//!    tending to the nearest example far outside the examples.
//! 3. **Blend** ([`StrainInterpolator`]), per tet: log-Euclidean by default,
//!    $$F_p(q) = \exp\Big(\sum_g W_g(q)\,\overline{\log F_{p}}_{g}\Big),$$
//!    which is SPD for any weights and reproduces each example exactly at its
//!    own pose; or linear, $F_p(q) = \sum_g W_g(q)\,\overline{F_{p}}_{g}$
//!    ([`Blend`]). Logs are computed once, when the interpolator is built.
//! 4. **Clamp**: the blended eigenvalues are clamped to the range seen in the
//!    examples ([`ClampRange`], per tet by default) and the clamped tets are
//!    counted in a [`StrainReport`], with the largest eigenvalue ratio seen.
//!
//! 5. **The whole hand** ([`HandPoseSpace`]): one interpolator per organ
//!    with strain assets, built from a loaded model, as the runtime's
//!    [`StrainSource`].
//!
//! ```
//! use handsim::fem::PlasticStrain;
//! use handsim::posespace::{InterpolationSettings, PoseWeightParams, PoseWeights, StrainInterpolator};
//! use handsim::skeleton::{Digit, Dof, Pose};
//! use nalgebra::Vector3;
//!
//! let dofs = [Dof::McpFlexion(Digit::Index), Dof::PipFlexion(Digit::Index)];
//! let examples = [Pose::default(), Pose::fist()];
//! let fields = vec![
//!     vec![PlasticStrain::IDENTITY; 3],
//!     vec![PlasticStrain::contraction(&Vector3::y(), 0.8); 3],
//! ];
//! let weights = PoseWeights::new(&examples, &dofs, &PoseWeightParams::default())?;
//! let interp = StrainInterpolator::new(weights, &fields, InterpolationSettings::default())?;
//! let mut strains = vec![PlasticStrain::IDENTITY; 3];
//! let report = interp.interpolate(&Pose::lerp(&examples[0], &examples[1], 0.5), &mut strains)?;
//! let stretch = strains[0].eigenvalues()[0]; // along the fiber, between 0.8 and 1
//! assert!(stretch > 0.8 && stretch < 1.0 && report.clamped_tets == 0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # References
//! - Arsigny, V., Fillard, P., Pennec, X., Ayache, N. (2006). Log-Euclidean metrics for fast and simple calculus on diffusion tensors. MRM 56(2).
//! - Shepard, D. (1968). A two-dimensional interpolation function for irregularly-spaced data. Proc. 23rd ACM National Conference.
//! - Lewis, J. P., Cordner, M., Fong, N. (2000). Pose space deformation. SIGGRAPH.
//! - Zheng, M., Wang, B., Huang, J., Barbič, J. (2022). Simulation of hand anatomy using medical imaging. ACM TOG 41(6).

pub mod error;
pub mod hand;
pub mod interpolator;
pub mod organ_joints;
pub mod source;
pub(crate) mod sym3;
mod tet_strain;
pub mod weights;

pub use error::PoseSpaceError;
pub use hand::{HandPoseSpace, HandPoseSpaceSettings};
pub use interpolator::{Blend, ClampRange, InterpolationSettings, StrainInterpolator, StrainReport};
pub use organ_joints::{OrganAnatomy, OrganDofRule, organ_dofs, organ_dofs_with};
pub use source::{IdentityStrains, StrainSource};
pub use weights::{PoseWeightParams, PoseWeights};
