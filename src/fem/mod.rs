//! Finite elements: tet meshes, hyperelastic materials, plastic strains, and the
//! per-element energy, gradient and projected Hessian.
//!
//! The elastic energy of tet $e$ with plastic strain $F_{p,e}$ (SPD) is
//! $$E_e(x) = V_e \det(F_{p,e})\, \psi\!\left(F(x)\, F_{p,e}^{-1}\right),$$
//! with $V_e$ the neutral rest volume and $\psi$ a hyperelastic energy density.
//!
//! # References
//! - Smith, B., de Goes, F., Kim, T. (2018). Stable neo-Hookean flesh simulation. ACM TOG 37(2).
//! - Smith, B., de Goes, F., Kim, T. (2019). Analytic eigensystems for isotropic distortion energies. ACM TOG 38(1).
//! - Wang, B., Matcuk, G., Barbič, J. (2021). Modeling of personalized anatomy using plastic strains. ACM TOG 40(2).

pub mod attachment;
pub mod element;
pub mod error;
pub mod locate;
pub mod material;
pub mod mesh;
pub mod mesh_io;
pub mod operators;
pub mod snh;
pub mod spd;
pub mod stvk;
pub mod svd3;
pub mod topology;

pub use attachment::{Attachment, AttachmentSet, MAX_ATTACHMENT_VERTICES};
pub use element::TetElement;
pub use error::{MeshError, MeshFileError};
pub use locate::TetLocator;
pub use material::{LameParams, Material, MaterialKind};
pub use mesh::{MeshReport, Tet4, Tet4Mesh};
pub use spd::PlasticStrain;
