//! Offline fitting of the per-pose plastic strains (SPEC §4; the seed's
//! supplementary §1). This part holds the muscle's **fiber field**, its
//! **contraction subspace** and the seed's **Eq. 2 initial guess**:
//!
//! 1. [`fiber`]: a Laplace equation $\Delta u = 0$ on the muscle's tet mesh
//!    with $u = 0$ at the origin and $u = 1$ at the insertion; the fiber per
//!    tet $f = \nabla u / \|\nabla u\|$ and the frame $R = [f, \cdot, \cdot]$
//!    of the contraction strain $F_p = R\,\mathrm{diag}(a,1,1)\,R^T$
//!    (Saito et al. 2015).
//! 2. [`handles`]: 3–4 handle tets spread along the fiber (or given).
//! 3. [`bbw`]: bounded biharmonic weights $\min w^T K M^{-1} K\, w$,
//!    $0 \le w \le 1$, one at a handle and zero at the others (Jacobson et
//!    al. 2011), by the active-set method of [`active_set`]: the basis $U$ of
//!    $a = U\hat a$.
//! 4. [`contraction`]: the initial guess of a muscle in an example pose, the
//!    seed's Eq. 2
//!    $\min_{\hat a, x} \|L U \hat a\|^2 + c_1 E_{el}(U\hat a, x) + c_2 E_{att}(x)$
//!    (and Eq. 1, one contraction per tet, for comparison) by Newton's method
//!    on the joint unknowns with the coupled Hessian
//!    ([`contraction_objective`], [`contraction_tet`], [`contraction_step`]),
//!    for the hand's muscles with the springs of [`muscle_pose`](mod@muscle_pose).
//!
//! The operators ([`operators`]: stiffness Laplacian, lumped mass,
//! biharmonic) and the Dirichlet-constrained sparse solves ([`dirichlet`],
//! faer Cholesky with one symbolic analysis) are shared.
//!
//! # References
//! - Zheng, M., Wang, B., Huang, J., Barbič, J. (2022). Simulation of hand anatomy using medical imaging. ACM TOG 41(6), supplementary material §1.
//! - Saito, S., Zhou, Z., Kavan, L. (2015). Computational bodybuilding: anatomically-based modeling of human bodies. ACM TOG 34(4).
//! - Jacobson, A., Baran, I., Popović, J., Sorkine, O. (2011). Bounded biharmonic weights for real-time deformation. ACM TOG 30(4).
//! - Wang, B., Matcuk, G., Barbič, J. (2021). Modeling of personalized anatomy using plastic strains. ACM TOG 40(2).

pub mod active_set;
pub mod bbw;
pub mod contraction;
mod contraction_newton;
pub mod contraction_objective;
pub mod contraction_step;
pub mod contraction_tet;
pub mod dirichlet;
pub mod error;
pub mod fiber;
pub mod handles;
pub mod muscle_pose;
pub mod operators;

pub use active_set::{ActiveSetReport, ActiveSetSettings};
pub use bbw::{BbwReport, BbwSettings, Biharmonic, ContractionBasis, bounded_biharmonic_weights};
pub use contraction::{
    ContractionFit, ContractionProblem, ContractionReport, ContractionSeconds, ContractionSettings, fit_contraction,
    fit_contraction_per_tet,
};
pub use contraction_objective::{ContractionObjective, ContractionSpace, ObjectiveParts, tet_laplacian};
pub use error::{BbwError, ContractionError, FiberError, HandleError, LinearSolveError, RegionRole};
pub use fiber::{EmptyRegion, FiberField, FiberReport, FiberSettings, fiber_field, organ_fiber_field, region_vertices};
pub use handles::{DEFAULT_HANDLES, automatic_handles, check_handles};
pub use muscle_pose::{MusclePose, MusclePoseSettings, posed_muscle};
