//! Pose-space strains pushed past the examples: the extrapolation stability case.
//!
//! The runtime's strain of tet $t$ at pose $q$ blends the example strains
//! $F_{p,k}$ with the pose weights $W_k(q)$ ([`handsim::posespace`]). Where the
//! pose lies at or beyond the joint limits, or far from every example, the
//! blend is pushed; this module measures what each blend does there:
//! - **linear**, $\sum_k W_k F_{p,k}$: for convex weights its determinant
//!   *swells* — $\det(\sum_k W_k F_k) \ge \prod_k (\det F_k)^{W_k}$, with
//!   equality only for equal strains, so blending two volume-preserving
//!   strains ($\det = 1$) gives $\det > 1$ — and for extrapolating weights
//!   (some $W_k < 0$) it can leave the SPD cone (an eigenvalue $\le 0$);
//! - **log-Euclidean**, $\exp(\sum_k W_k \log F_{p,k})$: always SPD, with
//!   $\det = \exp(\sum_k W_k \log\det F_k)$, so convex weights keep every
//!   determinant within its examples' range (Arsigny et al. 2006).
//!
//! The per-tet clamp of the interpolator
//! ([`handsim::posespace::ClampRange::PerTet`]) bounds each eigenvalue by the
//! range its tet has over the examples, not the determinant: under
//! extrapolating weights it brings either blend back into that range, but
//! not back to the examples' volume (on the level-0 hand with ground-truth
//! transfer strains, 10× past the fist:
//! $\det F_p$ up to 1.13 where every example has 1). With the pose weights,
//! which never extrapolate, it does not act.
//!
//! [`StrainAudit`] measures a body's strain field against the model's
//! examples ([`FieldStats`]: non-SPD tets, clamped tets, the largest
//! eigenvalue ratio, the determinant range and the tets whose determinant
//! leaves its examples' range). The poses: [`limit_poses`] (every joint at
//! or past a limit), [`far_poses`] (seeded random poses up to half a range
//! of motion past the limits), and [`extrapolating_weights`], the weights of
//! an affine scheme that extrapolates along the segment between two
//! examples (what an RBF's negative lobes do far from the data; our
//! [`handsim::posespace::PoseWeights`] never extrapolate). [`solve_muscle`]
//! takes a strain field to the solve: one muscle of the hand, attached to
//! its posed bones, solved with those strains.
//!
//! # References
//! - Arsigny, V., Fillard, P., Pennec, X., Ayache, N. (2006). Log-Euclidean metrics for fast and simple calculus on diffusion tensors. MRM 56(2).
//! - Lewis, J. P., Cordner, M., Fong, N. (2000). Pose space deformation. SIGGRAPH.

use rayon::prelude::*;

use handsim::fem::PlasticStrain;
use handsim::fem::svd3::symmetric_eigen3;
use handsim::fibers::organ_fiber_field;
use handsim::fit::{MusclePoseSettings, posed_muscle};
use handsim::model::HandModel;
use handsim::posespace::{HandPoseSpace, StrainReport};
use handsim::skeleton::{Digit, Dof, NamedPose, Pose};
use handsim::solver::{NewtonReport, NewtonSettings, NewtonSolver, QuasistaticProblem};

use super::SceneError;

/// Relative slack on a tet's example determinant range before a
/// determinant counts as outside it (the strain assets are stored as f32).
pub const DET_TOLERANCE: f64 = 1e-6;

/// A strain field measured against the examples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FieldStats {
    /// Tets whose strain is not finite and SPD.
    pub non_spd: usize,
    /// Tets the interpolator clamped ([`StrainReport::clamped_tets`]).
    pub clamped: usize,
    /// Largest eigenvalue ratio before clamping ([`StrainReport::max_eigenvalue_ratio`];
    /// infinite where a linear blend left the SPD cone).
    pub max_eigenvalue_ratio: f64,
    /// Largest eigenvalue ratio of the strains as given (after clamping).
    pub output_max_ratio: f64,
    /// Smallest and largest $\det F_p$ of the field.
    pub det_range: (f64, f64),
    /// Tets whose $\det F_p$ lies outside the range of their own examples
    /// (by more than [`DET_TOLERANCE`], relative).
    pub det_outside: usize,
}

impl FieldStats {
    /// Worst of both (counts summed over fields, extremes kept).
    pub fn merge(self, other: Self) -> Self {
        Self {
            non_spd: self.non_spd + other.non_spd,
            clamped: self.clamped + other.clamped,
            max_eigenvalue_ratio: self.max_eigenvalue_ratio.max(other.max_eigenvalue_ratio),
            output_max_ratio: self.output_max_ratio.max(other.output_max_ratio),
            det_range: (
                self.det_range.0.min(other.det_range.0),
                self.det_range.1.max(other.det_range.1),
            ),
            det_outside: self.det_outside + other.det_outside,
        }
    }

    /// The neutral element of [`Self::merge`].
    pub const EMPTY: Self = Self {
        non_spd: 0,
        clamped: 0,
        max_eigenvalue_ratio: 0.0,
        output_max_ratio: 0.0,
        det_range: (f64::INFINITY, f64::NEG_INFINITY),
        det_outside: 0,
    };
}

/// The examples' strains of a model, reduced to what a field is measured against.
#[derive(Clone, Debug)]
pub struct StrainAudit {
    /// (n_tets) per body tet: smallest and largest $\det F_{p,k}$ over the
    /// examples ((1, 1) for organs without strains).
    det_range: Vec<(f64, f64)>,
    /// Largest eigenvalue ratio of any example strain.
    example_max_ratio: f64,
}

impl StrainAudit {
    /// From the model's pose-space assets ([`SceneError::Setup`] without them).
    pub fn new(model: &HandModel) -> Result<Self, SceneError> {
        let assets = model
            .pose_space
            .as_ref()
            .ok_or_else(|| SceneError::Setup("the model has no pose-space strains".into()))?;
        let mut det_range = Vec::with_capacity(model.n_tets());
        let mut example_max_ratio: f64 = 1.0;
        for (organ, fields) in model.organs.iter().zip(&assets.strains) {
            let n = organ.mesh.n_tets();
            match fields {
                None => det_range.extend(std::iter::repeat_n((1.0, 1.0), n)),
                Some(fields) => {
                    for t in 0..n {
                        let mut range = (f64::INFINITY, f64::NEG_INFINITY);
                        for field in fields {
                            let s = field[t];
                            let d = s.determinant();
                            range = (range.0.min(d), range.1.max(d));
                            let e = s.eigenvalues();
                            example_max_ratio = example_max_ratio.max(e[2] / e[0]);
                        }
                        det_range.push(range);
                    }
                }
            }
        }
        Ok(Self {
            det_range,
            example_max_ratio,
        })
    }

    /// Largest eigenvalue ratio $\lambda_{max}/\lambda_{min}$ of any example strain.
    pub fn example_max_ratio(&self) -> f64 {
        self.example_max_ratio
    }

    /// Measures `strains` (n_tets, the body's tets), as produced with `report`.
    pub fn audit(&self, strains: &[PlasticStrain], report: &StrainReport) -> FieldStats {
        let base = FieldStats {
            clamped: report.clamped_tets,
            max_eigenvalue_ratio: report.max_eigenvalue_ratio,
            ..FieldStats::EMPTY
        };
        strains
            .par_chunks(CHUNK)
            .zip(self.det_range.par_chunks(CHUNK))
            .map(|(strains, ranges)| {
                let mut stats = FieldStats::EMPTY;
                for (s, &(lo, hi)) in strains.iter().zip(ranges) {
                    let (min, max, d) = if *s == PlasticStrain::IDENTITY {
                        (1.0, 1.0, 1.0)
                    } else {
                        let (e, _) = symmetric_eigen3(&s.to_matrix());
                        (e.min(), e.max(), s.determinant())
                    };
                    if !(min > 0.0 && max.is_finite()) {
                        stats.non_spd += 1;
                        continue;
                    }
                    stats.output_max_ratio = stats.output_max_ratio.max(max / min);
                    stats.det_range = (stats.det_range.0.min(d), stats.det_range.1.max(d));
                    if d < lo * (1.0 - DET_TOLERANCE) || d > hi * (1.0 + DET_TOLERANCE) {
                        stats.det_outside += 1;
                    }
                }
                stats
            })
            .reduce(|| FieldStats::EMPTY, FieldStats::merge)
            .merge(base)
    }
}

/// Tets per rayon task of [`StrainAudit::audit`].
const CHUNK: usize = 2048;

/// Poses at and past the joint limits: every joint at its lower limit, at its
/// upper limit, half a range of motion below and above them, and the
/// fingers hyperextended and adducted past their limits
/// ([`adducted_beyond_limits`]).
pub fn limit_poses() -> Vec<NamedPose> {
    let at = |f: &dyn Fn(f64, f64) -> f64| {
        let mut p = Pose::default();
        for d in Dof::ALL {
            let (lo, hi) = d.limits();
            p.set(d, f(lo, hi));
        }
        p
    };
    vec![
        NamedPose::new("lower_limits", at(&|lo, _| lo)),
        NamedPose::new("upper_limits", at(&|_, hi| hi)),
        NamedPose::new("beyond_lower", at(&|lo, hi| lo - 0.5 * (hi - lo))),
        NamedPose::new("beyond_upper", at(&|lo, hi| hi + 0.5 * (hi - lo))),
        NamedPose::new("adducted_beyond", adducted_beyond_limits()),
    ]
}

/// The fingers hyperextended (MCP −30°, limit 0°) and the index, ring and
/// little fingers adducted toward the middle one by 30° (limit 15°): past
/// the limits, and on the side of neutral opposite to every example (the
/// examples only abduct). Clamped, the fingers are straight and adducted 15°.
pub fn adducted_beyond_limits() -> Pose {
    let mut p = Pose::default();
    for d in Digit::FINGERS {
        p.set(Dof::McpFlexion(d), (-30f64).to_radians());
        if d != Digit::Middle {
            p.set(Dof::McpAbduction(d), (-30f64).to_radians());
        }
    }
    p
}

/// `n` random poses (seeded, deterministic): every joint uniform in
/// $[\theta^{lo} - r/2,\ \theta^{hi} + r/2]$, $r$ its range of motion — far
/// from the examples and often past the limits.
pub fn far_poses(seed: u64, n: usize) -> Vec<Pose> {
    let mut state = seed;
    (0..n)
        .map(|_| {
            let mut p = Pose::default();
            for d in Dof::ALL {
                let (lo, hi) = d.limits();
                let r = hi - lo;
                p.set(d, lo - 0.5 * r + 2.0 * r * unit(&mut state));
            }
            p
        })
        .collect()
}

/// A uniform number in [0, 1) from the splitmix64 sequence.
fn unit(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// Weights (n_examples) of the affine extrapolation along the segment from
/// example `from` to example `to`: $W_{from} = 1 - t$, $W_{to} = t$, zero
/// elsewhere ($t > 1$ extrapolates past `to`).
pub fn extrapolating_weights(n_examples: usize, from: usize, to: usize, t: f64) -> Vec<f64> {
    let mut w = vec![0.0; n_examples];
    w[from] += 1.0 - t;
    w[to] += t;
    w
}

/// The body's strains for caller-given example `weights` (n_examples):
/// every organ with strains through its interpolator
/// ([`handsim::posespace::StrainInterpolator::interpolate_with_weights`], so
/// with its blend and clamp), identity elsewhere.
pub fn blend_with_weights(
    space: &HandPoseSpace,
    weights: &[f64],
    out: &mut [PlasticStrain],
) -> Result<StrainReport, SceneError> {
    let mut report = StrainReport::default();
    for organ in 0..space.organ_names().len() {
        let tets = space.organ_tets(organ);
        let slice = &mut out[tets];
        match space.interpolator(organ) {
            Some(interp) => {
                let r = interp.interpolate_with_weights(weights, slice)?;
                report.clamped_tets += r.clamped_tets;
                report.max_eigenvalue_ratio = report.max_eigenvalue_ratio.max(r.max_eigenvalue_ratio);
            }
            None => slice.fill(PlasticStrain::IDENTITY),
        }
    }
    Ok(report)
}

/// Solves muscle `organ` of `model` alone with the plastic `strains` (its
/// tets): attached to its bones in `pose` (clamped) by the springs of
/// [`handsim::fit::posed_muscle`] (default settings), from its skinned
/// starting guess, with `settings`.
pub fn solve_muscle(
    model: &HandModel,
    organ: usize,
    pose: &Pose,
    strains: &[PlasticStrain],
    settings: NewtonSettings,
) -> Result<NewtonReport, SceneError> {
    let organ = &model.organs[organ];
    let pose_settings = MusclePoseSettings::default();
    let fiber = organ_fiber_field(organ, &pose_settings.fiber)?;
    let posed = posed_muscle(organ, &fiber, &model.skeleton, pose, &pose_settings)?;
    let mut problem = QuasistaticProblem::new(organ.mesh.clone(), organ.material);
    problem.attachments = posed.attachments;
    problem.set_strains(strains)?;
    let mut solver = NewtonSolver::new(&problem, settings)?;
    let mut x = posed.initial;
    Ok(solver.solve(&problem, &mut x)?)
}
