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
//! The **full plastic-strain fit** (SPEC §4.4, after Wang, Matcuk, Barbič
//! 2021) starts from any SPD strain field (identity, or the Eq. 2
//! contraction guess) and fits all six strain parameters of every tet so
//! that the organ's static equilibrium matches a scanned surface:
//! $$\min_\theta\ \tfrac12 \sum_i w_i \|x^*_i(\theta) - c_i\|^2_{M_i} +
//! \tfrac{\lambda_s}{2}\|L\theta\|^2_V + \tfrac{\gamma}{2}\|\theta - \theta^0\|_V^2
//! \quad\text{s.t.}\quad \nabla_x E(x^*, \exp\theta) = 0,$$
//! with $\theta_e = \log F_{p,e}$ (SPD by construction, [`log_strain`]),
//! closest points $c_i$ re-computed in an outer loop ([`correspondence`],
//! [`objective`]), the tet umbrella Laplacian $L$ ([`smoothness`]), the
//! equilibrium enforced exactly by the adjoint method ([`adjoint`]), and
//! Gauss–Newton/Levenberg–Marquardt steps by matrix-free conjugate gradients
//! with a line search that re-solves the equilibrium ([`strain_fit`]). The
//! scene is one organ tied to the posed bones ([`attached_organ`]).
//!
//! **`handsim fit`** (SPEC §4.5) fits every (muscle, example pose) of a
//! model: [`jobs`] (the job list, selections and shards), [`job_run`] (one
//! job: Eq. 2, then the full strain fit against the scan), [`job_runner`]
//! (the scan targets and the jobs in parallel), [`fit_output`] (a shard's
//! outputs), [`merge`] (merging shards, writing the fitted strains into the
//! pose space) and [`fit_report`] (`fit_report.json`).
//!
//! # References
//! - Zheng, M., Wang, B., Huang, J., Barbič, J. (2022). Simulation of hand anatomy using medical imaging. ACM TOG 41(6), supplementary material §1.
//! - Saito, S., Zhou, Z., Kavan, L. (2015). Computational bodybuilding: anatomically-based modeling of human bodies. ACM TOG 34(4).
//! - Jacobson, A., Baran, I., Popović, J., Sorkine, O. (2011). Bounded biharmonic weights for real-time deformation. ACM TOG 30(4).
//! - Wang, B., Matcuk, G., Barbič, J. (2021). Modeling of personalized anatomy using plastic strains. ACM TOG 40(2).

pub mod active_set;
pub mod adjoint;
pub mod attached_organ;
pub mod bbw;
pub mod contraction;
mod contraction_newton;
pub mod contraction_objective;
pub mod contraction_step;
pub mod contraction_tet;
pub mod correspondence;
pub mod dirichlet;
pub mod error;
pub mod fiber;
pub mod fit_output;
pub mod fit_report;
pub mod handles;
pub mod job_error;
pub mod job_run;
pub mod job_runner;
pub mod jobs;
pub mod log_strain;
pub mod merge;
pub mod muscle_pose;
pub mod objective;
pub mod operators;
pub mod smoothness;
pub mod strain_fit;
pub mod strain_fit_report;

pub use active_set::{ActiveSetReport, ActiveSetSettings};
pub use adjoint::EquilibriumSensitivity;
pub use attached_organ::{AttachedOrgan, AttachedOrganSettings};
pub use bbw::{BbwReport, BbwSettings, Biharmonic, ContractionBasis, bounded_biharmonic_weights};
pub use contraction::{
    ContractionFit, ContractionProblem, ContractionReport, ContractionSeconds, ContractionSettings, fit_contraction,
    fit_contraction_per_tet,
};
pub use contraction_objective::{ContractionObjective, ContractionSpace, ObjectiveParts, tet_laplacian};
pub use correspondence::{ClosestPoint, SurfaceError, TargetSurface, symmetric_error};
pub use error::{BbwError, ContractionError, FiberError, HandleError, LinearSolveError, RegionRole, StrainFitError};
pub use fiber::{EmptyRegion, FiberField, FiberReport, FiberSettings, fiber_field, organ_fiber_field, region_vertices};
pub use fit_output::{FitOutcome, JobName, JobRecord, ShardRecord, model_fingerprint, write_shard};
pub use fit_report::{FailedJob, FitReport, FitSummary, UnfittedOrgan};
pub use handles::{DEFAULT_HANDLES, automatic_handles, check_handles};
pub use job_error::{FitJobError, JobFailure, MergeError, SetupFailure};
pub use job_run::{
    Eq2Summary, FitSettings, FitStart, JobReport, JobResult, JobSeconds, OrganSetup, SurfaceErrorMm, run_job,
};
pub use job_runner::{FitEvent, ScanSource, ScanTargets, on_workers, run_jobs};
pub use jobs::{FitJob, FitPlan, Shard, model_example_poses};
pub use log_strain::{LogStrain, log_parameters, strains_from_log};
pub use merge::{MergedShards, apply_fits, read_shards};
pub use muscle_pose::{MusclePose, MusclePoseSettings, posed_muscle};
pub use objective::SurfaceObjective;
pub use smoothness::Smoothness;
pub use strain_fit::{
    OuterIteration, StrainFit, StrainFitReport, StrainFitSeconds, StrainFitSettings, fit_strains, fit_strains_to_all,
    fit_strains_with,
};
