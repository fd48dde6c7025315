//! Scenes: a motion, the organs wanted and an error budget, simulated with
//! no more than the motion needs.
//!
//! A scene file is TOML:
//!
//! ```toml
//! # index_wave.toml
//! motion = "index_wave.csv"   # keyframes (CSV or JSON, as `handsim play --motion`), relative to
//!                             # this file; or "demo" for the built-in motion
//! organs = ["skin", "tendon_index_palmar", "tendon_index_dorsal"]   # in the output; default: all
//! error_budget_mm = 0.5       # skin mean error allowed at the held-out poses; default 0.5
//! margin_mm = 30              # tissue this close to a moving bone is simulated; default 30
//! model = "../assets/hand"    # level-0 model folder, relative to this file; default: the caller's
//! gravity = [0, 0, -9.81]     # m/s², hand frame, for dynamic objects; default none
//!
//! [[objects]]                 # rigid objects in contact with the skin (`super::scene_objects`)
//! name = "ball"
//! shape = "ball"
//! radius_mm = 20
//! position_mm = [0, 75, 40]
//! motion = "dynamic"
//! density = 700
//! ```
//!
//! What the runtime does with it ([`Runtime::from_scene`]):
//! 1. **Level of detail**: the cheapest level whose charted skin error
//!    ([`CHARTED_LEVELS`], from `lab/examples/speed_vs_accuracy.rs`) fits the
//!    budget; level 0 is the shipped model, a finer one is generated with
//!    ground-truth-transfer strains.
//! 2. **Moving joints**: the degrees of freedom whose angle changes between
//!    the motion's keyframes; the **moving bones** are the bones below them.
//! 3. **Organs simulated**: every tendon and muscle whose pose-space joints
//!    ([`crate::posespace::organ_dofs_with`], one neighbouring joint
//!    included) move, whole; of every other organ (the skin and fat among
//!    them), the vertices within `margin_mm` of a moving bone's rest surface.
//!    The rest is **frozen** ([`crate::solver::frozen`]) after the first frame,
//!    which is solved whole: frozen tissue keeps that equilibrium, posed with
//!    its (still) bones, and costs nothing.
//! 4. **Output**: only the organs wanted are built into the frames and
//!    recorded.
//! 5. **Objects**: put in the world before the first frame; a scene with
//!    objects is simulated whole (an object may touch tissue a motion leaves
//!    at rest, and frozen tissue would not give way).
//!
//! An index-finger motion therefore pays neither for the thumb nor for the
//! other fingers (`lab/examples/scene_speedup.rs` measures the speed-up and the
//! difference to the full hand on the index finger).

use std::path::{Path, PathBuf};

use super::{Motion, MotionError, Runtime, RuntimeError, RuntimeSettings};
use crate::body::{BodyState, HandBody};
use crate::model::anatomy::OrganKind;
use crate::model::bone_shape::bone_sdf;
use crate::model::{AssetError, HandModel};
use crate::posespace::{OrganDofRule, organ_dofs_with};
use crate::skeleton::{Dof, Pose};

/// The skin mean error of a level of detail, as charted.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChartedLevel {
    /// Level of detail.
    pub level: u8,
    /// Skin mean distance to the held-out scans with the runtime defaults, mm.
    pub skin_mean_mm: f64,
}

/// The levels of detail charted by `cargo run --release -p handsim-lab
/// --example speed_vs_accuracy` (`docs/speed_vs_accuracy.csv`: the default
/// row and the level-1 row), cheapest first.
pub const CHARTED_LEVELS: [ChartedLevel; 2] = [
    ChartedLevel {
        level: 0,
        skin_mean_mm: 0.152,
    },
    ChartedLevel {
        level: 1,
        skin_mean_mm: 0.112,
    },
];

/// Where a scene's motion comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum SceneMotion {
    /// The built-in motion ([`Motion::demo`]).
    Demo,
    /// A keyframe file.
    File(PathBuf),
}

/// A scene: what to play, what to show, how exact.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// The motion.
    pub motion: SceneMotion,
    /// Organs in the output (`None`: all).
    pub organs: Option<Vec<String>>,
    /// Skin mean error allowed, mm (> 0).
    pub error_budget_mm: f64,
    /// Tissue within this of a moving bone is simulated, mm (≥ 0).
    pub margin_mm: f64,
    /// The level-0 model folder (`None`: the caller's default).
    pub model: Option<PathBuf>,
    /// Gravity for the dynamic objects, m/s², hand frame (`None`: none).
    pub gravity: Option<[f64; 3]>,
    /// The rigid objects in contact with the skin.
    pub objects: Vec<super::Object>,
}

impl Default for Scene {
    fn default() -> Self {
        Self {
            motion: SceneMotion::Demo,
            organs: None,
            error_budget_mm: 0.5,
            margin_mm: 30.0,
            model: None,
            gravity: None,
            objects: Vec::new(),
        }
    }
}

/// Why a scene cannot be loaded or set up.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file cannot be read.
    #[error("{path}: {source}")]
    Io {
        /// The scene file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid TOML, or a key is unknown, missing or of the wrong type.
    #[error("{path}: {problem}")]
    Parse {
        /// The scene file.
        path: PathBuf,
        /// What is wrong, naming the key.
        problem: String,
    },
    /// The motion file is bad.
    #[error("scene {path}: motion: {source}")]
    Motion {
        /// The scene file.
        path: PathBuf,
        /// The motion's error.
        #[source]
        source: MotionError,
    },
    /// No charted level of detail fits the error budget.
    #[error(
        "no level of detail fits an error budget of {budget_mm} mm: the finest charted, level {level}, has {best_mm} mm"
    )]
    Budget {
        /// The budget, mm.
        budget_mm: f64,
        /// The finest charted level.
        level: u8,
        /// Its error, mm.
        best_mm: f64,
    },
    /// An organ named in `organs` is not in the model.
    #[error("organ '{name}' is not in the model (it has: {known})")]
    Organ {
        /// The unknown name.
        name: String,
        /// The model's organ names.
        known: String,
    },
    /// The model cannot be loaded.
    #[error(transparent)]
    Asset(#[from] AssetError),
    /// The model given is not at the level the error budget chose.
    #[error("the scene's error budget needs the level-{wanted} model; the model given is level {given}")]
    Level {
        /// The level the budget chose.
        wanted: u8,
        /// The model's level.
        given: u8,
    },
    /// The runtime cannot be set up.
    #[error(transparent)]
    Runtime(#[from] RuntimeError),
    /// An object cannot be put in the world.
    #[error(transparent)]
    Object(#[from] super::ObjectError),
}

impl Scene {
    /// The model folder the scene names, else `default` (the shipped level-0 model).
    pub fn model_folder<'a>(&'a self, default: &'a Path) -> &'a Path {
        self.model.as_deref().unwrap_or(default)
    }

    /// Reads a scene file; relative paths in it are relative to its folder.
    pub fn load(path: &Path) -> Result<Self, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses scene TOML; `path` names the file in errors and anchors its relative paths.
    pub fn parse(text: &str, path: &Path) -> Result<Self, SceneError> {
        let bad = |problem: String| SceneError::Parse {
            path: path.to_owned(),
            problem,
        };
        let doc: toml_edit::DocumentMut = text.parse().map_err(|e| bad(format!("not TOML: {e}")))?;
        let base = path.parent().unwrap_or(Path::new(""));
        let mut scene = Scene::default();
        for (key, item) in doc.iter() {
            let number = || {
                item.as_float()
                    .or_else(|| item.as_integer().map(|i| i as f64))
                    .ok_or_else(|| bad(format!("'{key}' must be a number")))
            };
            match key {
                "motion" => {
                    let m = item.as_str().ok_or_else(|| bad("'motion' must be a string".into()))?;
                    scene.motion = if m == "demo" {
                        SceneMotion::Demo
                    } else {
                        SceneMotion::File(base.join(m))
                    };
                }
                "organs" => {
                    let list = item
                        .as_array()
                        .ok_or_else(|| bad("'organs' must be an array of organ names".into()))?;
                    let names = list
                        .iter()
                        .map(|v| v.as_str().map(str::to_owned))
                        .collect::<Option<Vec<String>>>()
                        .ok_or_else(|| bad("'organs' must hold strings".into()))?;
                    scene.organs = Some(names);
                }
                "error_budget_mm" => scene.error_budget_mm = number()?,
                "margin_mm" => scene.margin_mm = number()?,
                "model" => {
                    let m = item.as_str().ok_or_else(|| bad("'model' must be a string".into()))?;
                    scene.model = Some(base.join(m));
                }
                "gravity" => scene.gravity = Some(super::scene_objects::gravity(item).map_err(bad)?),
                "objects" => scene.objects = super::scene_objects::objects(item, base).map_err(bad)?,
                other => {
                    return Err(bad(format!(
                        "unknown key '{other}' (known: motion, organs, error_budget_mm, margin_mm, model, gravity, objects)"
                    )));
                }
            }
        }
        if !(scene.error_budget_mm.is_finite() && scene.error_budget_mm > 0.0) {
            return Err(bad(format!(
                "'error_budget_mm' = {} must be positive",
                scene.error_budget_mm
            )));
        }
        if !(scene.margin_mm.is_finite() && scene.margin_mm >= 0.0) {
            return Err(bad(format!("'margin_mm' = {} must be at least 0", scene.margin_mm)));
        }
        Ok(scene)
    }

    /// The scene's motion, loaded.
    pub fn load_motion(&self, scene_path: &Path) -> Result<Motion, SceneError> {
        match &self.motion {
            SceneMotion::Demo => Ok(Motion::demo()),
            SceneMotion::File(f) => Motion::load(f).map_err(|source| SceneError::Motion {
                path: scene_path.to_owned(),
                source,
            }),
        }
    }

    /// The cheapest charted level of detail within the error budget.
    pub fn level(&self) -> Result<ChartedLevel, SceneError> {
        let finest = CHARTED_LEVELS[CHARTED_LEVELS.len() - 1];
        CHARTED_LEVELS
            .iter()
            .find(|l| l.skin_mean_mm <= self.error_budget_mm)
            .copied()
            .ok_or(SceneError::Budget {
                budget_mm: self.error_budget_mm,
                level: finest.level,
                best_mm: finest.skin_mean_mm,
            })
    }
}

/// The degrees of freedom whose angle changes between the keyframes of `motion`.
pub fn moving_dofs(motion: &Motion) -> Vec<Dof> {
    let first = motion.keyframes().first().map_or(Pose::default(), |k| k.pose);
    Dof::ALL
        .into_iter()
        .filter(|&d| {
            motion
                .keyframes()
                .iter()
                .any(|k| (k.pose.get(d) - first.get(d)).abs() > 1e-12)
        })
        .collect()
}

/// What a scene simulates.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenePlan {
    /// The level of detail chosen and its charted error.
    pub level: ChartedLevel,
    /// The moving degrees of freedom.
    pub moving: Vec<Dof>,
    /// Organs simulated whole (their joints move).
    pub whole: Vec<String>,
    /// (n_vertices) true where frozen after the first frame.
    pub frozen: Vec<bool>,
}

impl ScenePlan {
    /// Number of frozen vertices.
    pub fn n_frozen(&self) -> usize {
        self.frozen.iter().filter(|&&f| f).count()
    }
}

/// The vertices of `body` that stay frozen when only `moving` joints move:
/// see the module docs. Returns the mask and the organs simulated whole.
pub fn frozen_vertices(
    model: &HandModel,
    body: &HandBody,
    state: &BodyState,
    moving: &[Dof],
    margin: f64,
) -> (Vec<bool>, Vec<String>) {
    let sk = &model.skeleton;
    let rest = sk.rest_transforms();
    // a bone moves when its joint or any joint above it moves
    let own = |b: &crate::skeleton::Bone| {
        b.flexion.is_some_and(|d| moving.contains(&d)) || b.abduction.is_some_and(|(d, _)| moving.contains(&d))
    };
    let mut moves = vec![false; sk.bones.len()];
    for b in &sk.bones {
        let mut at = Some(b.id);
        while let Some(id) = at {
            let bone = &sk.bones[id.0 as usize];
            if own(bone) {
                moves[b.id.0 as usize] = true;
                break;
            }
            at = bone.parent;
        }
    }
    let sdfs: Vec<_> = sk
        .bones
        .iter()
        .filter(|b| moves[b.id.0 as usize])
        .map(|b| bone_sdf(b, &rest[b.id.0 as usize]))
        .collect();
    let near = |p: &nalgebra::Vector3<f64>| {
        use crate::mesher::sdf::Sdf;
        sdfs.iter().any(|s| s.distance(p) <= margin)
    };
    let rule = OrganDofRule { neighbour_joints: 1 };
    let mut frozen = vec![true; state.problem.mesh.n_vertices()];
    let mut whole = Vec::new();
    for slice in &body.organs {
        let affected = slice.kind != OrganKind::Envelope
            && model
                .organ(&slice.name)
                .and_then(|o| organ_dofs_with(sk, o, &rule).ok())
                .is_some_and(|dofs| dofs.iter().any(|d| moving.contains(d)));
        if affected {
            whole.push(slice.name.clone());
        }
        for v in slice.vertices.clone() {
            frozen[v] = !(affected || near(&state.problem.mesh.vertices[v]));
        }
    }
    (frozen, whole)
}

impl Runtime {
    /// A runtime for `scene` (read from `scene_path`) on `model`, playing the
    /// scene's motion, with the plan of what it simulates. `model` must be
    /// at the level of detail the scene's error budget chooses
    /// ([`Scene::level`]; level 0 is the model folder [`Scene::model_folder`],
    /// finer levels the generated model with ground-truth strains). The
    /// first step solves the whole hand; from the second on only the plan's
    /// free vertices.
    pub fn from_scene(
        scene: &Scene,
        scene_path: &Path,
        model: HandModel,
        settings: RuntimeSettings,
    ) -> Result<(Self, ScenePlan), SceneError> {
        let level = scene.level()?;
        let motion = scene.load_motion(scene_path)?;
        if model.level_of_detail != level.level {
            return Err(SceneError::Level {
                wanted: level.level,
                given: model.level_of_detail,
            });
        }
        if let Some(wanted) = &scene.organs
            && let Some(name) = wanted.iter().find(|n| model.organ(n).is_none())
        {
            return Err(SceneError::Organ {
                name: name.clone(),
                known: model
                    .organs
                    .iter()
                    .map(|o| o.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        let mut settings = settings;
        if let Some(g) = scene.gravity {
            settings.objects.gravity = g;
        }
        let mut runtime = Runtime::new(model, settings)?;
        let moving = moving_dofs(&motion);
        let (frozen, whole) = frozen_vertices(
            &runtime.model,
            runtime.body(),
            runtime.body_state(),
            &moving,
            scene.margin_mm * 1e-3,
        );
        if let Some(wanted) = &scene.organs {
            runtime.retain_organs(|name| wanted.iter().any(|w| w == name));
        }
        for object in &scene.objects {
            runtime.add_object(object.clone())?;
        }
        // with objects, nothing is frozen (module docs)
        let frozen = if scene.objects.is_empty() {
            runtime.freeze_after_first_step(frozen.clone());
            frozen
        } else {
            vec![false; frozen.len()]
        };
        runtime.play(motion);
        Ok((
            runtime,
            ScenePlan {
                level,
                moving,
                whole,
                frozen,
            },
        ))
    }
}
