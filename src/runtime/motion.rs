//! Joint-angle keyframes with time, interpolated into a pose at any time.
//!
//! A [`Motion`] is a list of keyframes $(t_k, q_k)$ with strictly increasing
//! times (seconds) and poses $q_k$ (joint angles, radians inside the crate,
//! **degrees in the files**). Between two keyframes the pose is
//! $$q(t) = (1 - s)\,q_k + s\,q_{k+1},\qquad u = \frac{t - t_k}{t_{k+1} - t_k},$$
//! with $s = u$ for [`Interpolation::Linear`] (the default: linear in joint
//! angles, piecewise constant joint velocity) or $s = u^2 (3 - 2u)$ for
//! [`Interpolation::Smoothstep`] (every joint eases in and out of each
//! keyframe: zero velocity at the keys, so a hold is reached smoothly).
//! Both are exact at the keyframes ($s = 0$ gives $q_k$ bit for bit). Before
//! the first keyframe the pose is the first keyframe's, after the last the
//! last's (held). The pose is not clamped here; the runtime clamps it to the
//! joint limits and counts what it clamped.
//!
//! ## File formats
//! Degrees of freedom are named as in [`Dof::name`]: `thumb_cmc_flexion`,
//! `thumb_cmc_abduction`, `thumb_mcp_flexion`, `thumb_ip_flexion`, and for
//! each finger `index|middle|ring|little` the joints
//! `<finger>_mcp_flexion`, `<finger>_mcp_abduction`, `<finger>_pip_flexion`,
//! `<finger>_dip_flexion`. Angles are in degrees, times in seconds.
//!
//! **CSV** (`.csv`): a header `time,<dof>,<dof>,...` naming any subset of the
//! degrees of freedom (each at most once; the others stay at 0), then one row
//! per keyframe. Blank lines and lines starting with `#` are skipped.
//! ```text
//! # open -> fist in one second
//! time,index_mcp_flexion,index_pip_flexion
//! 0.0,0,0
//! 1.0,90,100
//! ```
//! **JSON** (`.json`): `{"interpolation": "linear" | "smoothstep"` (optional,
//! default linear)`, "keyframes": [{"time": s, "pose": {"<dof>": deg, ...}}, ...]}`;
//! a keyframe's unnamed joints are 0.
//! ```text
//! { "interpolation": "smoothstep",
//!   "keyframes": [ { "time": 0.0, "pose": {} },
//!                  { "time": 1.0, "pose": { "index_mcp_flexion": 90, "index_pip_flexion": 100 } } ] }
//! ```
//! Loading fails with a [`MotionError`] that names the file, the line (CSV) or
//! keyframe (JSON) and the problem: unknown or repeated degree of freedom, a
//! field that is not a number, a non-finite number, a row with the wrong
//! number of fields, times not strictly increasing, no keyframes.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::skeleton::Pose;

mod files;

/// How poses are blended between keyframes (module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Interpolation {
    /// $s = u$: linear in joint angles. Default.
    #[default]
    Linear,
    /// $s = u^2(3 - 2u)$: eases in and out of every keyframe.
    Smoothstep,
}

impl Interpolation {
    /// The blend factor $s$ at the fraction $u \in [0, 1]$ of a segment.
    pub fn blend(self, u: f64) -> f64 {
        match self {
            Interpolation::Linear => u,
            Interpolation::Smoothstep => u * u * (3.0 - 2.0 * u),
        }
    }
}

/// One keyframe.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Keyframe {
    /// Time, s.
    pub time: f64,
    /// Joint angles, radians.
    pub pose: Pose,
}

/// Where in a motion file a problem is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Location {
    /// 1-based line of a CSV file.
    Line(usize),
    /// 0-based keyframe of a JSON file (or of a motion built in code).
    Keyframe(usize),
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::Line(l) => write!(f, "line {l}"),
            Location::Keyframe(k) => write!(f, "keyframe {k}"),
        }
    }
}

/// Why a motion cannot be loaded or built. Every variant names the file
/// (`<code>` for a motion built in code) and, where it applies, the place.
#[derive(Debug, thiserror::Error)]
pub enum MotionError {
    /// The file could not be read or written.
    #[error("{}: {source}", .file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The file's extension is neither `.csv` nor `.json`.
    #[error("{}: unknown motion format (expected a .csv or .json file)", .file.display())]
    Format {
        /// The file.
        file: PathBuf,
    },
    /// The JSON is malformed or does not have the documented shape.
    #[error("{}:{line}:{column}: {message}", .file.display())]
    Json {
        /// The file.
        file: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What serde_json said.
        message: String,
    },
    /// The CSV header does not start with `time`.
    #[error("{}: {location}: the header must start with 'time', found '{found}'", .file.display())]
    Header {
        /// The file.
        file: PathBuf,
        /// The header line.
        location: Location,
        /// Its first field.
        found: String,
    },
    /// A degree of freedom that does not exist.
    #[error("{}: {location}: unknown degree of freedom '{name}' (known: thumb_cmc_flexion, index_mcp_flexion, ...; see handsim::skeleton::Dof::name)", .file.display())]
    UnknownDof {
        /// The file.
        file: PathBuf,
        /// Where it is named.
        location: Location,
        /// The name.
        name: String,
    },
    /// A degree of freedom named twice.
    #[error("{}: {location}: degree of freedom '{name}' appears twice", .file.display())]
    DuplicateDof {
        /// The file.
        file: PathBuf,
        /// Where.
        location: Location,
        /// The name.
        name: String,
    },
    /// A CSV row with a different number of fields than the header.
    #[error("{}: {location}: {got} fields, the header has {expected}", .file.display())]
    FieldCount {
        /// The file.
        file: PathBuf,
        /// The row.
        location: Location,
        /// Fields in the header.
        expected: usize,
        /// Fields in the row.
        got: usize,
    },
    /// A field that is not a number.
    #[error("{}: {location}: {field} is not a number: '{text}'", .file.display())]
    Number {
        /// The file.
        file: PathBuf,
        /// Where.
        location: Location,
        /// `time` or the degree of freedom.
        field: String,
        /// The text found.
        text: String,
    },
    /// A NaN or infinite time or angle.
    #[error("{}: {location}: {field} is not finite", .file.display())]
    NonFinite {
        /// The file.
        file: PathBuf,
        /// Where.
        location: Location,
        /// `time` or the degree of freedom.
        field: String,
    },
    /// A keyframe not later than the one before.
    #[error("{}: {location}: time {time} s is not after the previous keyframe's {previous} s (times must increase strictly)", .file.display())]
    TimeNotIncreasing {
        /// The file.
        file: PathBuf,
        /// The keyframe.
        location: Location,
        /// Its time, s.
        time: f64,
        /// The previous keyframe's time, s.
        previous: f64,
    },
    /// No keyframes at all.
    #[error("{}: the motion has no keyframes", .file.display())]
    Empty {
        /// The file.
        file: PathBuf,
    },
    /// The frame rate is not finite, not positive or above [`Motion::MAX_FPS`].
    #[error("{}: {fps} frames per second: the frame rate must be above 0 and at most {max}", .file.display(), max = Motion::MAX_FPS)]
    FrameRate {
        /// The file.
        file: PathBuf,
        /// The rate asked for.
        fps: f64,
    },
    /// Playing the motion would take more than [`Motion::MAX_FRAMES`] frames.
    #[error("{}: the motion ends at {end} s: at {fps} frames per second that is {frames:.3e} frames, more than the limit of {max} (shorten the motion or lower the frame rate)", .file.display(), max = Motion::MAX_FRAMES)]
    TooManyFrames {
        /// The file.
        file: PathBuf,
        /// The last keyframe's time, s.
        end: f64,
        /// The frame rate.
        fps: f64,
        /// The frames it would take.
        frames: f64,
    },
}

/// Joint-angle keyframes and how to blend between them (module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    keyframes: Vec<Keyframe>,
    /// Blend between keyframes. Default linear.
    pub interpolation: Interpolation,
}

fn code() -> PathBuf {
    PathBuf::from("<code>")
}

impl Motion {
    /// A motion through `keyframes` (times strictly increasing, everything
    /// finite, at least one keyframe).
    pub fn new(keyframes: Vec<Keyframe>, interpolation: Interpolation) -> Result<Self, MotionError> {
        Self::validated(keyframes, interpolation, &code(), Location::Keyframe)
    }

    fn validated(
        keyframes: Vec<Keyframe>,
        interpolation: Interpolation,
        file: &Path,
        location: impl Fn(usize) -> Location,
    ) -> Result<Self, MotionError> {
        if keyframes.is_empty() {
            return Err(MotionError::Empty { file: file.into() });
        }
        for (k, key) in keyframes.iter().enumerate() {
            let non_finite = |field: String| MotionError::NonFinite {
                file: file.into(),
                location: location(k),
                field,
            };
            if !key.time.is_finite() {
                return Err(non_finite("time".into()));
            }
            if let Some((name, _)) = key.pose.named().find(|(_, a)| !a.is_finite()) {
                return Err(non_finite(name));
            }
            if k > 0 && key.time <= keyframes[k - 1].time {
                return Err(MotionError::TimeNotIncreasing {
                    file: file.into(),
                    location: location(k),
                    time: key.time,
                    previous: keyframes[k - 1].time,
                });
            }
        }
        Ok(Self {
            keyframes,
            interpolation,
        })
    }

    /// The keyframes.
    pub fn keyframes(&self) -> &[Keyframe] {
        &self.keyframes
    }

    /// Time of the first keyframe, s.
    pub fn start(&self) -> f64 {
        self.keyframes[0].time
    }

    /// Time of the last keyframe, s.
    pub fn end(&self) -> f64 {
        self.keyframes[self.keyframes.len() - 1].time
    }

    /// The most frames [`Self::frame_count`] accepts: about 9 hours at 30
    /// frames per second, days of solving at the whole hand's frame time.
    pub const MAX_FRAMES: usize = 1_000_000;

    /// The highest frame rate [`Self::frame_count`] accepts, frames per second.
    pub const MAX_FPS: f64 = 10_000.0;

    /// Frames that play the motion from time 0 to its last keyframe at `fps`
    /// frames per second, both ends included (saturating; see
    /// [`Self::frame_count`] for the checked count).
    pub fn frames(&self, fps: f64) -> usize {
        ((self.end().max(0.0) * fps).round() as usize).saturating_add(1)
    }

    /// [`Self::frames`], checked before anything is allocated for them: the
    /// rate must be finite, above 0 and at most [`Self::MAX_FPS`], and the
    /// count at most [`Self::MAX_FRAMES`]; `file` names the motion in the error.
    pub fn frame_count(&self, fps: f64, file: &Path) -> Result<usize, MotionError> {
        if !(fps.is_finite() && fps > 0.0 && fps <= Self::MAX_FPS) {
            return Err(MotionError::FrameRate { file: file.into(), fps });
        }
        let frames = (self.end().max(0.0) * fps).round() + 1.0;
        if frames > Self::MAX_FRAMES as f64 {
            return Err(MotionError::TooManyFrames {
                file: file.into(),
                end: self.end(),
                fps,
                frames,
            });
        }
        Ok(frames as usize)
    }

    /// The pose at time `t`, s (module docs); exact at the keyframes.
    pub fn pose_at(&self, t: f64) -> Pose {
        let keys = &self.keyframes;
        // first keyframe later than t
        let next = keys.partition_point(|k| k.time <= t);
        if next == 0 {
            return keys[0].pose;
        }
        if next == keys.len() {
            return keys[keys.len() - 1].pose;
        }
        let (a, b) = (&keys[next - 1], &keys[next]);
        let u = (t - a.time) / (b.time - a.time);
        if u == 0.0 {
            return a.pose;
        }
        Pose::lerp(&a.pose, &b.pose, self.interpolation.blend(u))
    }

    /// The built-in demonstration motion, 4.9 s: open (neutral) → fist → open →
    /// pinch ([`Pose::pinch`]) → open → spread ([`Pose::spread`]) → thumb
    /// opposition ([`Pose::thumb_opposition`]) → open. Each move takes 0.6 s
    /// with smoothstep easing and each pose is held 0.1 s; the fist is
    /// [`Pose::fist`] at 85 % (the last 15 % of the full fist, with every
    /// flexion at its limit, is where the level-0 body needs the most Newton
    /// iterations).
    pub fn demo() -> Self {
        let open = Pose::default();
        let fist = Pose::lerp(&open, &Pose::fist(), 0.85);
        let sequence = [
            open,
            fist,
            open,
            Pose::pinch(),
            open,
            Pose::spread(),
            Pose::thumb_opposition(),
            open,
        ];
        let (travel, hold) = (0.6, 0.1);
        let mut keyframes = Vec::new();
        let mut t = 0.0;
        for (i, pose) in sequence.into_iter().enumerate() {
            if i > 0 {
                t += travel;
            }
            keyframes.push(Keyframe { time: t, pose });
            if i + 1 < sequence.len() {
                t += hold;
                keyframes.push(Keyframe { time: t, pose });
            }
        }
        Self {
            keyframes,
            interpolation: Interpolation::Smoothstep,
        }
    }
}
