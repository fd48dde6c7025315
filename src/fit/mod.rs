//! Offline fitting of the per-pose plastic strains (the seed's
//! supplementary §1), in three parts. The muscles' fiber fields and handle
//! tets come from [`crate::fibers`].
//!
//! **[`contraction`]: the contraction subspace and the seed's Eq. 2 initial
//! guess.** Bounded biharmonic weights $\min w^T K M^{-1} K\, w$,
//! $0 \le w \le 1$, one at a handle and zero at the others (Jacobson et
//! al. 2011, [`contraction::bbw`], by the active-set method of
//! [`contraction::active_set`]) give the basis $U$ of $a = U\hat a$; the
//! initial guess of a muscle in an example pose solves Eq. 2
//! $\min_{\hat a, x} \|L U \hat a\|^2 + c_1 E_{el}(U\hat a, x) + c_2 E_{att}(x)$
//! (and Eq. 1, one contraction per tet, for comparison) by Newton's method
//! on the joint unknowns with the coupled Hessian, for the hand's muscles
//! with the springs of [`contraction::muscle_pose`].
//!
//! **[`strain`]: the full plastic-strain fit** (after Wang, Matcuk, Barbič
//! 2021) starts from any SPD strain field (identity, or the Eq. 2
//! contraction guess) and fits all six strain parameters of every tet so
//! that the organ's static equilibrium matches a scanned surface:
//! $$\min_\theta\ \tfrac12 \sum_i w_i \|x^*_i(\theta) - c_i\|^2_{M_i} +
//! \tfrac{\lambda_s}{2}\|L\theta\|^2_V + \tfrac{\gamma}{2}\|\theta - \theta^0\|_V^2
//! \quad\text{s.t.}\quad \nabla_x E(x^*, \exp\theta) = 0,$$
//! with $\theta_e = \log F_{p,e}$ (SPD by construction, [`strain::log_strain`]),
//! closest points $c_i$ re-computed in an outer loop ([`crate::geometry`],
//! [`strain::objective`]), the tet umbrella Laplacian $L$
//! ([`strain::smoothness`]), the equilibrium enforced exactly by the adjoint
//! method ([`strain::adjoint`]), and Gauss–Newton/Levenberg–Marquardt steps
//! by matrix-free conjugate gradients with a line search that re-solves the
//! equilibrium. The scene is one organ tied to the posed bones
//! ([`strain::attached_organ`]).
//!
//! **[`job`]: `handsim fit`** fits every (muscle, example pose) of a model
//! against its scan, in parallel and sharded for a cluster, and merges the
//! shards into the model's pose space.
//!
//! # References
//! - Zheng, M., Wang, B., Huang, J., Barbič, J. (2022). Simulation of hand anatomy using medical imaging. ACM TOG 41(6), supplementary material §1.
//! - Saito, S., Zhou, Z., Kavan, L. (2015). Computational bodybuilding: anatomically-based modeling of human bodies. ACM TOG 34(4).
//! - Jacobson, A., Baran, I., Popović, J., Sorkine, O. (2011). Bounded biharmonic weights for real-time deformation. ACM TOG 30(4).
//! - Wang, B., Matcuk, G., Barbič, J. (2021). Modeling of personalized anatomy using plastic strains. ACM TOG 40(2).

pub mod contraction;
pub mod error;
pub mod job;
pub mod strain;

pub use contraction::active_set::{ActiveSetReport, ActiveSetSettings};
pub use contraction::bbw::{BbwReport, BbwSettings, Biharmonic, ContractionBasis, bounded_biharmonic_weights};
pub use contraction::muscle_pose::{MusclePose, MusclePoseSettings, posed_muscle};
pub use contraction::objective::{ContractionObjective, ContractionSpace, ObjectiveParts, tet_laplacian};
pub use contraction::{
    ContractionFit, ContractionProblem, ContractionReport, ContractionSeconds, ContractionSettings, fit_contraction,
    fit_contraction_per_tet,
};
pub use error::{BbwError, ContractionError, StrainFitError};
pub use job::error::{FitJobError, JobFailure, MergeError, SetupFailure};
pub use job::merge::{MergedShards, apply_fits, read_shards};
pub use job::output::{FitOutcome, JobName, JobRecord, ShardRecord, model_fingerprint, write_shard};
pub use job::plan::{FitJob, FitPlan, Shard, model_example_poses};
pub use job::report::{FailedJob, FitReport, FitSummary, UnfittedOrgan};
pub use job::run::{
    Eq2Summary, FitSettings, FitStart, JobReport, JobResult, JobSeconds, OrganSetup, SurfaceErrorMm, run_job,
};
pub use job::runner::{FitEvent, ScanSource, ScanTargets, on_workers, run_jobs};
pub use strain::adjoint::EquilibriumSensitivity;
pub use strain::attached_organ::{AttachedOrgan, AttachedOrganSettings};
pub use strain::log_strain::{LogStrain, log_parameters, strains_from_log};
pub use strain::objective::SurfaceObjective;
pub use strain::smoothness::Smoothness;
pub use strain::{
    OuterIteration, StrainFit, StrainFitReport, StrainFitSeconds, StrainFitSettings, fit_strains, fit_strains_to_all,
    fit_strains_with,
};
