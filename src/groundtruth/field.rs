//! The ground-truth plastic strain field of every organ at any pose (the
//! formula and its constants are in the [module docs](super)).

use std::ops::Range;

use nalgebra::Vector3;

use crate::fem::PlasticStrain;
use crate::fibers::FiberError;
use crate::fibers::field::{EmptyRegion, FiberSettings, organ_fiber_field};
use crate::model::HandModel;
use crate::model::anatomy::OrganKind;
use crate::posespace::{PoseSpaceError, StrainReport, StrainSource, organ_dofs};
use crate::skeleton::{Dof, Pose};

/// How a muscle's contraction depends on the joints it spans.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MuscleLaw {
    /// Largest contraction $c_m$ (dimensionless, in [0, 0.5)): the fiber stretch
    /// stays in $[1 - c_m, 1 + c_m]$.
    pub max_contraction: f64,
    /// Gain $g$ of every flexion joint (per range of motion; positive: the
    /// muscle shortens when the joint flexes).
    pub flexion_gain: f64,
    /// Gain $g$ of every abduction joint (per range of motion; positive: the
    /// muscle shortens for positive abduction, see [`Dof::McpAbduction`]).
    pub abduction_gain: f64,
}

impl MuscleLaw {
    /// The law of the procedural muscle called `name` (by its name's prefix):
    ///
    /// | muscle | $c_m$ | flexion gain | abduction gain | why |
    /// |---|---|---|---|---|
    /// | `thenar` | 0.22 | 1.5 | 1.0 | flexes and abducts the thumb |
    /// | `adductor_pollicis` | 0.20 | 1.0 | −1.5 | adducts the thumb |
    /// | `hypothenar` | 0.20 | 1.5 | 0.8 | flexes and abducts the little finger |
    /// | `dorsal_interosseous_1`, `_2`, `_4` | 0.15 | 0.5 | 1.5 | abduct away from the middle finger (the 2nd: the middle finger radially) |
    /// | `dorsal_interosseous_3` | 0.15 | 0.5 | −1.5 | pulls the middle finger ulnarly |
    /// | `palmar_interosseous_*` | 0.12 | 0.5 | −1.5 | adduct toward the middle finger |
    /// | `lumbrical_*` | 0.18 | 1.5 | 0.3 | flex the MCP |
    /// | any other muscle | 0.15 | 1.0 | 0.5 | |
    ///
    /// A law's gains apply to every joint the muscle spans: the first dorsal
    /// interosseous, which arises from the thumb's and the index's
    /// metacarpals, shortens with the thumb's CMC flexion and abduction as
    /// well as with the index MCP's (a simplification of the synthetic truth).
    pub fn for_muscle(name: &str) -> Self {
        let law = |c, f, a| Self {
            max_contraction: c,
            flexion_gain: f,
            abduction_gain: a,
        };
        match name {
            "thenar" => law(0.22, 1.5, 1.0),
            "adductor_pollicis" => law(0.20, 1.0, -1.5),
            "hypothenar" => law(0.20, 1.5, 0.8),
            "dorsal_interosseous_3" => law(0.15, 0.5, -1.5),
            n if n.starts_with("dorsal_interosseous") => law(0.15, 0.5, 1.5),
            n if n.starts_with("palmar_interosseous") => law(0.12, 0.5, -1.5),
            n if n.starts_with("lumbrical") => law(0.18, 1.5, 0.3),
            _ => law(0.15, 1.0, 0.5),
        }
    }

    /// The gain of joint `dof`.
    pub fn gain(&self, dof: Dof) -> f64 {
        match dof {
            Dof::ThumbCmcAbduction | Dof::McpAbduction(_) => self.abduction_gain,
            _ => self.flexion_gain,
        }
    }
}

/// Settings of the ground-truth field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GroundTruthSettings {
    /// Fiber fields of the muscles. Default: [`FiberSettings::default`] with
    /// [`EmptyRegion::Nearest`] of depth 3 mm (procedural muscles stop short
    /// of their insertion bone at the coarse levels of detail).
    pub fiber: FiberSettings,
    /// $\beta_0$: the contraction at the muscle's ends relative to mid-belly
    /// (dimensionless, in [0, 1]). Default 0.5.
    pub belly_floor: f64,
}

impl Default for GroundTruthSettings {
    fn default() -> Self {
        Self {
            fiber: FiberSettings {
                empty_region: EmptyRegion::Nearest { depth: 3e-3 },
                ..FiberSettings::default()
            },
            belly_floor: 0.5,
        }
    }
}

/// Why the ground truth could not be built.
#[derive(Debug, thiserror::Error)]
pub enum GroundTruthError {
    /// A muscle's fiber field failed.
    #[error("fiber field of muscle '{organ}': {source}")]
    Fiber {
        /// The muscle.
        organ: String,
        /// Why.
        #[source]
        source: FiberError,
    },
    /// A muscle's joints could not be found.
    #[error("joints of muscle '{organ}': {source}")]
    Joints {
        /// The muscle.
        organ: String,
        /// Why.
        #[source]
        source: PoseSpaceError,
    },
    /// A parameter is out of range.
    #[error("invalid ground-truth parameter {name} = {value}: {requirement}")]
    InvalidParameter {
        /// Name.
        name: &'static str,
        /// Value.
        value: f64,
        /// What it must satisfy.
        requirement: &'static str,
    },
}

/// One muscle's precomputed part of the field.
#[derive(Clone, Debug)]
struct MuscleTruth {
    /// (m) joints and their weights $g_{m,j} / r_j$, 1/rad.
    joints: Vec<(Dof, f64)>,
    /// $c_m$.
    max_contraction: f64,
    /// (n_tets) unit fibers.
    fibers: Vec<Vector3<f64>>,
    /// (n_tets) $\beta(u_t)$.
    belly: Vec<f64>,
}

/// The ground-truth field of a model's organs: static data (fibers and laws
/// precomputed), evaluated at any pose.
#[derive(Clone, Debug)]
pub struct GroundTruthField {
    /// (n_organs) model order: `None` for identity organs (tendons, envelope).
    muscles: Vec<Option<MuscleTruth>>,
    /// (n_organs) the organ's tets in the whole body's tet order.
    ranges: Vec<Range<usize>>,
    names: Vec<String>,
}

impl GroundTruthField {
    /// The field of `model` with the laws of [`MuscleLaw::for_muscle`].
    pub fn new(model: &HandModel, settings: &GroundTruthSettings) -> Result<Self, GroundTruthError> {
        Self::with_laws(model, settings, MuscleLaw::for_muscle)
    }

    /// The field of `model` with the muscle laws `law(name)`.
    pub fn with_laws(
        model: &HandModel,
        settings: &GroundTruthSettings,
        law: impl Fn(&str) -> MuscleLaw,
    ) -> Result<Self, GroundTruthError> {
        let b0 = settings.belly_floor;
        if !(0.0..=1.0).contains(&b0) {
            return Err(GroundTruthError::InvalidParameter {
                name: "belly_floor",
                value: b0,
                requirement: "in [0, 1]",
            });
        }
        let mut muscles = Vec::with_capacity(model.organs.len());
        let mut ranges = Vec::with_capacity(model.organs.len());
        let mut start = 0;
        for organ in &model.organs {
            let n = organ.mesh.n_tets();
            ranges.push(start..start + n);
            start += n;
            if organ.kind != OrganKind::Muscle {
                muscles.push(None);
                continue;
            }
            let law = law(&organ.name);
            if !(0.0..0.5).contains(&law.max_contraction) {
                return Err(GroundTruthError::InvalidParameter {
                    name: "max_contraction",
                    value: law.max_contraction,
                    requirement: "in [0, 0.5)",
                });
            }
            let dofs = organ_dofs(&model.skeleton, organ).map_err(|source| GroundTruthError::Joints {
                organ: organ.name.clone(),
                source,
            })?;
            let field = organ_fiber_field(organ, &settings.fiber).map_err(|source| GroundTruthError::Fiber {
                organ: organ.name.clone(),
                source,
            })?;
            let joints = dofs
                .iter()
                .map(|&d| {
                    let (lo, hi) = d.limits();
                    (d, law.gain(d) / (hi - lo))
                })
                .collect();
            let belly = (0..n)
                .map(|t| {
                    let u = field.tet_coordinate(&organ.mesh, t).clamp(0.0, 1.0);
                    b0 + (1.0 - b0) * (std::f64::consts::PI * u).sin()
                })
                .collect();
            muscles.push(Some(MuscleTruth {
                joints,
                max_contraction: law.max_contraction,
                fibers: field.fibers,
                belly,
            }));
        }
        Ok(Self {
            muscles,
            ranges,
            names: model.organs.iter().map(|o| o.name.clone()).collect(),
        })
    }

    /// Number of organs.
    pub fn n_organs(&self) -> usize {
        self.ranges.len()
    }

    /// Tets of the whole body.
    pub fn n_tets(&self) -> usize {
        self.ranges.last().map_or(0, |r| r.end)
    }

    /// Organ `organ`'s tets in the whole body's tet order.
    pub fn organ_range(&self, organ: usize) -> Range<usize> {
        self.ranges[organ].clone()
    }

    /// Whether organ `organ` is identity in every pose (tendons, envelope).
    pub fn is_identity(&self, organ: usize) -> bool {
        self.muscles[organ].is_none()
    }

    /// Name of organ `organ`.
    pub fn organ_name(&self, organ: usize) -> &str {
        &self.names[organ]
    }

    /// The joints of muscle `organ` and their weights $g_{m,j}/r_j$ (1/rad);
    /// empty for identity organs.
    pub fn joints(&self, organ: usize) -> Vec<(Dof, f64)> {
        self.muscles[organ].as_ref().map_or(Vec::new(), |m| m.joints.clone())
    }

    /// $\tanh x_m(q)$ of muscle `organ` at `pose` (0 for identity organs).
    pub fn activation(&self, organ: usize, pose: &Pose) -> f64 {
        self.muscles[organ].as_ref().map_or(0.0, |m| activation(m, pose))
    }

    /// Writes organ `organ`'s strains at `pose` into `out` (its n_tets).
    ///
    /// # Panics
    /// If `out` is not the organ's length.
    pub fn organ_strains_into(&self, organ: usize, pose: &Pose, out: &mut [PlasticStrain]) {
        assert_eq!(out.len(), self.ranges[organ].len(), "one strain per tet of the organ");
        let Some(m) = &self.muscles[organ] else {
            out.fill(PlasticStrain::IDENTITY);
            return;
        };
        let s = activation(m, pose);
        for ((o, f), beta) in out.iter_mut().zip(&m.fibers).zip(&m.belly) {
            let a = 1.0 - m.max_contraction * beta * s;
            *o = PlasticStrain::fiber_strain(f, a, a.powf(-0.5));
        }
    }

    /// Organ `organ`'s strains at `pose` (its n_tets).
    pub fn organ_strains(&self, organ: usize, pose: &Pose) -> Vec<PlasticStrain> {
        let mut out = vec![PlasticStrain::IDENTITY; self.ranges[organ].len()];
        self.organ_strains_into(organ, pose, &mut out);
        out
    }

    /// The whole body's strains at `pose` (organs concatenated in model order).
    pub fn body_strains(&self, pose: &Pose) -> Vec<PlasticStrain> {
        let mut out = vec![PlasticStrain::IDENTITY; self.n_tets()];
        for (i, r) in self.ranges.iter().enumerate() {
            self.organ_strains_into(i, pose, &mut out[r.clone()]);
        }
        out
    }
}

fn activation(m: &MuscleTruth, pose: &Pose) -> f64 {
    m.joints.iter().map(|&(d, w)| w * pose.get(d)).sum::<f64>().tanh()
}

/// The ground truth as a strain source: for benchmarks that measure the
/// error of interpolation alone (the "oracle" runtime). Never the default.
impl StrainSource for GroundTruthField {
    fn strains(&self, pose: &Pose, out: &mut [PlasticStrain]) -> Result<StrainReport, PoseSpaceError> {
        if out.len() != self.n_tets() {
            return Err(PoseSpaceError::LengthMismatch {
                what: "strain output buffer (body tets)".into(),
                expected: self.n_tets(),
                got: out.len(),
            });
        }
        let mut ratio: f64 = 1.0;
        for (i, r) in self.ranges.iter().enumerate() {
            self.organ_strains_into(i, pose, &mut out[r.clone()]);
            if let Some(m) = &self.muscles[i] {
                let s = activation(m, pose);
                for beta in &m.belly {
                    let a = 1.0 - m.max_contraction * beta * s;
                    let b = a.powf(-0.5);
                    ratio = ratio.max(a.max(b) / a.min(b));
                }
            }
        }
        Ok(StrainReport {
            clamped_tets: 0,
            max_eigenvalue_ratio: ratio,
        })
    }
}
