//! One organ's plastic strain field as a function of the pose.
//!
//! With node weights $W_g(q)$ ([`PoseWeights`]) and each node's mean example
//! strain, per tet:
//! - [`Blend::LogEuclidean`] (default):
//!   $F_p(q) = \exp\big(\sum_g W_g(q)\, \bar L_g\big)$,
//!   $\bar L_g = \frac{1}{|g|}\sum_{k \in g} \log F_{p,k}$ (Arsigny et al. 2006);
//! - [`Blend::Linear`]: $F_p(q) = \sum_g W_g(q)\, \bar F_g$,
//!   $\bar F_g = \frac{1}{|g|}\sum_{k \in g} F_{p,k}$.
//!
//! The logs (or the strains, for the linear blend) are validated, averaged
//! per node and stored once, tet-major, at construction.
//!
//! # Clamping
//! After blending, the eigenvalues are clamped into the range of the examples
//! ([`ClampRange`]; per tet by default: the smallest and largest eigenvalue
//! that tet has in any example), and the clamped tets are counted in the
//! [`StrainReport`]. With the convex weights of [`PoseWeights`] neither blend
//! can leave that range — by the Rayleigh quotient,
//! $\lambda_{min}(\sum_g W_g A_g) \ge \sum_g W_g \lambda_{min}(A_g)$ for $W_g \ge 0$,
//! $\sum W_g = 1$, and likewise for $\lambda_{max}$ — so with pose weights the
//! clamp is a safety net and the counter stays at zero up to rounding
//! ([`InterpolationSettings::clamp_tolerance`]). It acts for caller weights
//! that extrapolate ([`StrainInterpolator::interpolate_with_weights`] accepts
//! negative weights) and for a [`ClampRange::Fixed`] range narrower than the
//! examples. For the log-Euclidean blend the clamp is applied to the
//! eigenvalues of the blended log (before the exponential). Most tets take
//! a fast path (closed-form eigenvalues clearly inside the range, and a Padé
//! exponential; see the private `tet_strain` and `sym3` modules); only tets
//! near or past a bound pay for a Jacobi eigendecomposition.
//!
//! The output is always SPD: the exponential of a symmetric matrix is, and
//! the linear blend's eigenvalues are clamped to a positive range.
//!
//! # References
//! - Arsigny, V., Fillard, P., Pennec, X., Ayache, N. (2006). Log-Euclidean metrics for fast and simple calculus on diffusion tensors. MRM 56(2).

use rayon::prelude::*;

use super::PoseSpaceError;
use super::tet_strain::{finish_linear, finish_log, from_eigen};
use super::weights::{PoseWeights, check_len};
use crate::fem::PlasticStrain;
use crate::fem::spd::SpdError;
use crate::fem::svd3::symmetric_eigen3;
use crate::skeleton::Pose;

/// How example strains are blended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Blend {
    /// $\exp(\sum_g W_g \log F_{p,g})$: SPD for any weights, determinants
    /// blend geometrically (no swelling between examples). The default.
    #[default]
    LogEuclidean,
    /// $\sum_g W_g F_{p,g}$: kept for comparison; it swells between
    /// examples and can leave the SPD cone under extrapolating weights.
    Linear,
}

/// Which eigenvalue range the blended strains are clamped to.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum ClampRange {
    /// Each tet to the smallest and largest eigenvalue it has in any example.
    /// The default.
    #[default]
    PerTet,
    /// Every tet to the smallest and largest eigenvalue of any tet in any example.
    Global,
    /// A given range of eigenvalues (dimensionless stretch), `0 < lo <= hi`.
    Fixed {
        /// Smallest allowed eigenvalue.
        lo: f64,
        /// Largest allowed eigenvalue.
        hi: f64,
    },
}

/// Settings of a [`StrainInterpolator`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InterpolationSettings {
    /// Blend. Default [`Blend::LogEuclidean`].
    pub blend: Blend,
    /// Clamp range. Default [`ClampRange::PerTet`].
    pub clamp: ClampRange,
    /// Relative slack (dimensionless, ≥ 0): an eigenvalue counts as out of
    /// range, and is clamped, only beyond $[lo\,e^{-tol}, hi\,e^{tol}]$, so that
    /// rounding at the range ends is not reported. Default 1e-9.
    pub clamp_tolerance: f64,
}

impl Default for InterpolationSettings {
    fn default() -> Self {
        Self {
            blend: Blend::LogEuclidean,
            clamp: ClampRange::PerTet,
            clamp_tolerance: 1e-9,
        }
    }
}

/// What one interpolation produced.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct StrainReport {
    /// Tets whose blended strain had an eigenvalue out of range (and was clamped).
    pub clamped_tets: usize,
    /// Largest ratio $\lambda_{max} / \lambda_{min}$ of a blended strain, before
    /// clamping (1 for isotropic strains; infinite if a linear blend with
    /// negative weights lost definiteness). 0 for an empty field.
    pub max_eigenvalue_ratio: f64,
}

impl StrainReport {
    fn merge(self, other: Self) -> Self {
        Self {
            clamped_tets: self.clamped_tets + other.clamped_tets,
            max_eigenvalue_ratio: self.max_eigenvalue_ratio.max(other.max_eigenvalue_ratio),
        }
    }
}

/// Tets per rayon task.
const CHUNK: usize = 1024;
/// Up to this many nodes, the weights live on the stack.
const INLINE_NODES: usize = 64;

/// An organ's plastic strains as a function of the pose: static model data.
#[derive(Clone, Debug)]
pub struct StrainInterpolator {
    weights: PoseWeights,
    settings: InterpolationSettings,
    n_tets: usize,
    /// (n_tets × n_nodes) per tet, per node: the mean log strain
    /// (log-Euclidean) or mean strain (linear), symmetric, `[xx, yy, zz, xy, xz, yz]`.
    coords: Vec<[f64; 6]>,
    /// (n_tets for PerTet, else 1) allowed eigenvalue range [lo, hi]; in log
    /// space for the log-Euclidean blend.
    bounds: Vec<[f64; 2]>,
    /// Largest λmax/λmin of any example strain.
    example_max_ratio: f64,
}

/// One tet over all its examples: eigenvalue range and largest eigenvalue ratio.
struct TetExamples {
    lo: f64,
    hi: f64,
    max_ratio: f64,
}

impl StrainInterpolator {
    /// Precomputes the interpolator from `examples[k]`, the strain field
    /// (n_tets) of example pose `k` of `weights`. Every strain must be
    /// finite and SPD; every field the same length.
    pub fn new<S: AsRef<[PlasticStrain]> + Sync>(
        weights: PoseWeights,
        examples: &[S],
        settings: InterpolationSettings,
    ) -> Result<Self, PoseSpaceError> {
        check_len(
            "strain fields (one per example pose)",
            weights.n_examples(),
            examples.len(),
        )?;
        if !(settings.clamp_tolerance >= 0.0 && settings.clamp_tolerance.is_finite()) {
            return Err(PoseSpaceError::InvalidParameter {
                name: "clamp_tolerance",
                value: settings.clamp_tolerance,
                requirement: "finite and >= 0",
            });
        }
        if let ClampRange::Fixed { lo, hi } = settings.clamp
            && !(lo > 0.0 && lo <= hi && hi.is_finite())
        {
            return Err(PoseSpaceError::InvalidParameter {
                name: "ClampRange::Fixed lo",
                value: lo,
                requirement: "0 < lo <= hi, both finite",
            });
        }
        let n_tets = examples.first().map_or(0, |e| e.as_ref().len());
        for (k, e) in examples.iter().enumerate() {
            check_len(&format!("strain field of example {k} (tets)"), n_tets, e.as_ref().len())?;
        }
        let n_nodes = weights.n_nodes();
        let log = settings.blend == Blend::LogEuclidean;
        let mut coords = vec![[0.0; 6]; n_tets * n_nodes];
        let mut per_tet: Vec<Option<TetExamples>> = (0..n_tets).map(|_| None).collect();
        // validate, transform and average in parallel; report the first bad strain by (tet, example)
        let first_error = coords
            .par_chunks_mut(n_nodes)
            .zip(per_tet.par_iter_mut())
            .enumerate()
            .filter_map(
                |(t, (tet_coords, info))| match tet_examples(&weights, examples, t, log, tet_coords) {
                    Ok(e) => {
                        *info = Some(e);
                        None
                    }
                    Err(e) => Some(e),
                },
            )
            .min_by_key(|&(t, k, _)| (t, k));
        if let Some((tet, example, source)) = first_error {
            return Err(PoseSpaceError::NonSpdExample { example, tet, source });
        }
        let per_tet: Vec<TetExamples> = per_tet.into_iter().flatten().collect();
        let to_space = |v: f64| if log { v.ln() } else { v };
        let bounds = match settings.clamp {
            ClampRange::PerTet => per_tet.iter().map(|e| [to_space(e.lo), to_space(e.hi)]).collect(),
            ClampRange::Global => {
                let lo = per_tet.iter().map(|e| e.lo).fold(f64::INFINITY, f64::min);
                let hi = per_tet.iter().map(|e| e.hi).fold(f64::NEG_INFINITY, f64::max);
                vec![[to_space(lo), to_space(hi)]]
            }
            ClampRange::Fixed { lo, hi } => vec![[to_space(lo), to_space(hi)]],
        };
        let example_max_ratio = per_tet.iter().map(|e| e.max_ratio).fold(0.0, f64::max);
        Ok(Self {
            weights,
            settings,
            n_tets,
            coords,
            bounds,
            example_max_ratio,
        })
    }

    /// The pose weights.
    pub fn weights(&self) -> &PoseWeights {
        &self.weights
    }

    /// The settings.
    pub fn settings(&self) -> &InterpolationSettings {
        &self.settings
    }

    /// Number of tets of the field.
    pub fn n_tets(&self) -> usize {
        self.n_tets
    }

    /// Largest eigenvalue ratio $\lambda_{max}/\lambda_{min}$ of any example strain.
    pub fn example_max_eigenvalue_ratio(&self) -> f64 {
        self.example_max_ratio
    }

    /// The eigenvalue range tet `tet` is clamped to, `(lo, hi)`; `None` past the last tet.
    pub fn eigenvalue_range(&self, tet: usize) -> Option<(f64, f64)> {
        if tet >= self.n_tets {
            return None;
        }
        let [lo, hi] = self.bounds[if self.bounds.len() == 1 { 0 } else { tet }];
        Some(match self.settings.blend {
            Blend::LogEuclidean => (lo.exp(), hi.exp()),
            Blend::Linear => (lo, hi),
        })
    }

    /// Writes the strains at `pose` into `out` (length [`Self::n_tets`]).
    /// Allocates nothing for up to 64 distinct example poses.
    pub fn interpolate(&self, pose: &Pose, out: &mut [PlasticStrain]) -> Result<StrainReport, PoseSpaceError> {
        check_len("strain output buffer (tets)", self.n_tets, out.len())?;
        let n = self.weights.n_nodes();
        let mut inline = [0.0; INLINE_NODES];
        let mut heap = Vec::new();
        let w = if n <= INLINE_NODES {
            &mut inline[..n]
        } else {
            heap.resize(n, 0.0);
            &mut heap[..]
        };
        self.weights.node_weights(pose, w)?;
        Ok(self.blend(w, out))
    }

    /// Writes the strains for caller-given example weights (length
    /// n_examples; any finite values, e.g. an extrapolating scheme's negative
    /// weights; duplicates' weights are summed onto their node) into `out`.
    pub fn interpolate_with_weights(
        &self,
        example_weights: &[f64],
        out: &mut [PlasticStrain],
    ) -> Result<StrainReport, PoseSpaceError> {
        check_len("example weights", self.weights.n_examples(), example_weights.len())?;
        check_len("strain output buffer (tets)", self.n_tets, out.len())?;
        if let Some((index, &value)) = example_weights.iter().enumerate().find(|(_, w)| !w.is_finite()) {
            return Err(PoseSpaceError::NonFiniteWeight { index, value });
        }
        let mut w = vec![0.0; self.weights.n_nodes()];
        for (k, &g) in self.weights.node_of().iter().enumerate() {
            w[g] += example_weights[k];
        }
        Ok(self.blend(&w, out))
    }

    fn blend(&self, w: &[f64], out: &mut [PlasticStrain]) -> StrainReport {
        let n = w.len();
        if n == 0 || self.n_tets == 0 {
            return StrainReport::default();
        }
        let tol = match self.settings.blend {
            Blend::LogEuclidean => self.settings.clamp_tolerance,
            Blend::Linear => self.settings.clamp_tolerance.exp(),
        };
        let per_tet = self.bounds.len() > 1;
        out.par_chunks_mut(CHUNK)
            .enumerate()
            .map(|(c, chunk)| {
                let mut report = StrainReport::default();
                for (i, o) in chunk.iter_mut().enumerate() {
                    let t = c * CHUNK + i;
                    let coords = &self.coords[t * n..(t + 1) * n];
                    let mut s = [0.0; 6];
                    for (wg, cg) in w.iter().zip(coords) {
                        for j in 0..6 {
                            s[j] += wg * cg[j];
                        }
                    }
                    let [lo, hi] = self.bounds[if per_tet { t } else { 0 }];
                    let (strain, clamped, ratio) = match self.settings.blend {
                        Blend::LogEuclidean => finish_log(&s, lo, hi, tol),
                        Blend::Linear => finish_linear(&s, lo, hi, tol),
                    };
                    *o = strain;
                    report.clamped_tets += clamped as usize;
                    report.max_eigenvalue_ratio = report.max_eigenvalue_ratio.max(ratio);
                }
                report
            })
            .reduce(StrainReport::default, StrainReport::merge)
    }
}

/// One tet over all examples: validates each strain, writes the per-node mean
/// of its log (or itself) into `out` (n_nodes), and returns its eigenvalue
/// range; on failure `(tet, example, why)`.
fn tet_examples<S: AsRef<[PlasticStrain]>>(
    weights: &PoseWeights,
    examples: &[S],
    t: usize,
    log: bool,
    out: &mut [[f64; 6]],
) -> Result<TetExamples, (usize, usize, SpdError)> {
    let mut info = TetExamples {
        lo: f64::INFINITY,
        hi: 0.0,
        max_ratio: 0.0,
    };
    out.fill([0.0; 6]);
    let sizes = weights.node_sizes();
    for (k, field) in examples.iter().enumerate() {
        let s = field.as_ref()[t];
        if !s.0.iter().all(|v| v.is_finite()) {
            return Err((t, k, SpdError::NonFinite));
        }
        let (vals, vecs) = symmetric_eigen3(&s.to_matrix());
        let (lo, hi) = (vals.min(), vals.max());
        if lo <= 0.0 || lo.is_nan() {
            return Err((t, k, SpdError::NotPositiveDefinite { min_eigenvalue: lo }));
        }
        info.lo = info.lo.min(lo);
        info.hi = info.hi.max(hi);
        info.max_ratio = info.max_ratio.max(hi / lo);
        let c = if log {
            from_eigen(&vecs, &vals.map(f64::ln)).0
        } else {
            s.0
        };
        let g = weights.node_of()[k];
        let scale = 1.0 / sizes[g] as f64;
        for j in 0..6 {
            out[g][j] += scale * c[j];
        }
    }
    Ok(info)
}
