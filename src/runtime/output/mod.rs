//! Building the frames: the posed hand's surfaces, tendon centrelines and
//! fiber arrows from the solved positions ([`HandFrameBuilder`]), and the
//! surface of any tet mesh ([`SurfaceMap`]).
//!
//! ## The colour scalar
//! Per tet, the elastic strain magnitude
//! $$\varepsilon_e = \|F_e - R_e\|_F = \Big(\sum_{i=1}^3 (\sigma_i - 1)^2\Big)^{1/2},$$
//! with $F_e = F F_p^{-1}$ the elastic deformation gradient (the plastic
//! strain removed), $F_e = U \Sigma V^T$ its rotation-variant SVD
//! ($\sigma_3 < 0$ for an inverted tet, which therefore shows as strongly
//! strained) and $R_e = U V^T$ its rotation. It is zero for any rigid motion
//! and about the engineering strain for small strains. Surface vertices get
//! the volume-weighted mean over their tets ([`surface::SurfaceMap`]). The
//! colour blends each tissue's own colour toward a highlight over
//! $0 \le \varepsilon \le$ [`super::SceneDescription::strain_range`] (see
//! `crate::record::colormap`), so anatomy stays recognizable and strain hot spots stand out.
//!

pub mod fibers;
pub mod hand;
pub mod surface;

pub use fibers::FiberSamples;
pub use hand::HandFrameBuilder;
pub use surface::{SurfaceMap, elastic_strain};
