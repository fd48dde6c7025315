//! Tet meshing of volumes given as signed distance functions.
//!
//! A volume is described by an SDF $f$ ([`Sdf`]: negative inside, metres), built
//! from primitives (spheres, boxes, capsules, tapered capsules, ellipsoids, or a
//! closure) and combinators (union, intersection, difference, smooth union,
//! offset, rigid transform) in [`sdf`]. [`stuff`] fills $\{f < 0\}$ with
//! tetrahedra by *isosurface stuffing* on a body-centred cubic lattice of
//! spacing $h$ ([`stuffing`]): interior tets are the lattice's own (dihedral
//! angles 60° and 90°), tets at the surface are cut by stencils after lattice
//! points near the surface are warped onto it, which bounds every dihedral
//! angle between about 10.7° and 164.8°. [`quality`] measures a mesh (dihedral
//! angles, radius ratio).
//!
//! The spacing $h$ is the level of detail: the mesh has about $12 V / h^3$
//! tets for a volume $V$; its surface vertices lie on $f = 0$ (to a relative
//! root tolerance) and its volume converges to the exact one as $O(h^2)$ for
//! smooth surfaces. Features thinner than about $h$ are not resolved.
//!
//! ```
//! use handsim::mesher::{Capsule, SdfExt, Sphere, StuffingSettings, stuff};
//! use nalgebra::Vector3;
//!
//! // a finger-like shape: two phalanges blended at the joint, metres
//! let proximal = Capsule::new(Vector3::zeros(), Vector3::new(0.0, 0.0, 0.04), 0.009);
//! let middle = Capsule::new(Vector3::new(0.0, 0.0, 0.04), Vector3::new(0.0, 0.01, 0.065), 0.008);
//! let finger = proximal.smooth_union(middle, 0.004);
//! let out = stuff(&finger, &StuffingSettings::with_spacing(0.003))?;
//! assert!(out.quality.min_dihedral_deg > 10.0);
//! println!("{}", out.quality);
//! # let _ = Sphere::new(Vector3::zeros(), 1.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # References
//! - Labelle, F., Shewchuk, J. R. (2007). Isosurface stuffing: fast tetrahedral
//!   meshes with good dihedral angles. *ACM TOG* 26(3).
//! - Quílez, I. Distance functions (iquilezles.org/articles/distfunctions).
//! - Shewchuk, J. R. (2002). What is a good linear finite element?

mod csg;
pub mod error;
mod lattice;
pub mod quality;
pub mod refine;
pub mod sdf;
mod stencils;
pub mod stuffing;

pub use error::MesherError;
pub use quality::MeshQuality;
pub use refine::{RefineSettings, RefineStats, refine};
pub use sdf::{
    BoxSdf, Capsule, Cuboid, Difference, Ellipsoid, Intersection, Offset, RoundCone, Sdf, SdfExt, SdfFn, SmoothUnion,
    Sphere, Transformed, Union, smooth_min, union_all,
};
pub use stuffing::{ALPHA_LONG, ALPHA_SHORT, StuffedMesh, StuffingSettings, StuffingStats, stuff};
