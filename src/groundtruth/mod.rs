//! The synthetic ground truth: a hidden, pose-dependent plastic strain
//! field for every organ of the hand, the example poses in which "scans"
//! exist and the held-out validation poses, and the transfer of the ground
//! truth at the example poses to the shipped mesh (the per-pose strain
//! assets, until fitting writes fitted ones).
//!
//! **For tests and benchmarks only**: the runtime never reads this field; it
//! reads the per-pose strain assets of a model ([`crate::model::PoseSpaceAssets`])
//! through [`crate::posespace::HandPoseSpace`].
//!
//! # The field
//! For a **muscle** $m$ with the joints $D_m$ it spans
//! ([`crate::posespace::organ_dofs`]), at pose $q$ (angles $\theta_j$, rad) and
//! in tet $t$ with fiber $f_t$ and harmonic coordinate $u_t \in [0, 1]$ from
//! origin to insertion ([`crate::fibers::field`]):
//! $$x_m(q) = \sum_{j \in D_m} g_{m,j}\,\frac{\theta_j}{r_j},\qquad
//! \beta(u) = \beta_0 + (1 - \beta_0)\sin(\pi\,\mathrm{clamp}(u, 0, 1)),$$
//! $$a_t(q) = 1 - c_m\,\beta(u_t)\,\tanh x_m(q),\qquad b_t = a_t^{-1/2},\qquad
//! F_{p,t}(q) = R_t\,\mathrm{diag}(a_t, b_t, b_t)\,R_t^T = b_t I + (a_t - b_t) f_t f_t^T,$$
//! with $r_j$ the range of motion of joint $j$ (rad), $g_{m,j}$ the
//! muscle's gain for the kind of joint (flexion or abduction; the sign says
//! whether the muscle shortens or lengthens for positive angles) and $c_m$
//! its largest contraction ([`MuscleLaw`], [`MuscleLaw::for_muscle`]).
//! So $a \in [1 - c_m, 1 + c_m]$, $\det F_p = a b^2 = 1$ (the belly bulges
//! across the fiber as much as it shortens along it, volume preserving), the
//! contraction is strongest mid-belly ($\beta = 1$ at $u = 1/2$, $\beta_0 = $
//! [`GroundTruthSettings::belly_floor`] at the ends), saturates smoothly
//! (tanh) for large joint angles, and $F_p = I$ at the neutral pose (all
//! angles zero: the rest meshes are the neutral hand).
//!
//! **Tendons** and the **fat/skin envelope** are identity in every pose
//! (tendons are stiff and do not contract; the envelope's pose dependence is
//! left to the elastic solve). The per-pose assets therefore store only the
//! muscles.
//!
//! The field is defined per mesh through that mesh's own fiber field, a
//! discretization of the same continuous harmonic coordinate, so it can be
//! evaluated on any level of detail: "ground-truth transfer" is evaluation
//! on the shipped mesh.
//!
//! **Synthetic scans** ([`scans`]): the organs' surfaces at the example and
//! validation poses from a simulation of this field on a finer level of
//! detail (`handsim scans`), and their folders on disk ([`scan_files`]).
//!
//! **Accuracy** ([`accuracy`]): the symmetric distance between
//! the runtime's organ surfaces and the scans at the held-out poses.
//!
//! # References
//! - Saito, S., Zhou, Z., Kavan, L. (2015). Computational bodybuilding: anatomically-based modeling of human bodies. ACM TOG 34(4).
//! - Zheng, M., Wang, B., Huang, J., Barbič, J. (2022). Simulation of hand anatomy using medical imaging. ACM TOG 41(6).

pub mod accuracy;
pub mod field;
pub mod poses;
pub mod scan_files;
pub mod scans;
pub mod transfer;

pub use accuracy::{OrganError, RuntimeRun, organ_errors, runtime_surfaces, skin_only, surface_error};
pub use field::{GroundTruthError, GroundTruthField, GroundTruthSettings, MuscleLaw};
pub use poses::{example_poses, validation_poses};
pub use scan_files::{ScanFolder, ScanIndex, ScanOrganEntry, ScanPoseEntry};
pub use scans::{
    ScanError, ScanReport, ScanSettings, ScannedOrgan, rest_surfaces, save_scan_npy, save_scan_obj, simulate_scan,
};
pub use transfer::{ShippedModelError, ground_truth_transfer, shipped_model, shipped_model_at};
