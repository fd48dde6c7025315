//! Synthetic scans: each organ's surface at an example or validation pose,
//! from a reference simulation of the ground-truth strains.
//!
//! For a pose $q$, the whole hand ([`HandBody`]) starts at rest in the
//! neutral pose and goes to $q$ in [`ScanSettings::frames`] frames; frame
//! $f$ sets the bones to $q_f = \tfrac{f}{n} q$ and every tet's plastic
//! strain to the ground truth $F_p(q_f)$ ([`GroundTruthField`]), and solves
//! the quasistatic equilibrium warm-started from the previous frame
//! ([`HandBody::solve`]). The scan is the last frame's positions: each
//! organ's boundary surface. Run it on a finer level of detail than the
//! shipped one, so the level of detail's error is part of the measured
//! accuracy.
//!
//! On disk (`handsim scans`), compact by default: `topology/<organ>.obj`
//! once (the organ's boundary surface at rest, which fixes the vertex order
//! and the triangles) and per pose `<pose>.npy`, an (n, 3) float32 array of
//! the posed surface vertices of every organ, concatenated in model order
//! (offsets in `scans.json`). With `--obj`, `<pose>/<organ>.obj` instead.

use std::path::Path;
use std::time::Instant;

use super::GroundTruthField;
use crate::body::{BodySettings, HandBody};
use crate::model::{AssetError, HandModel, TriSurface, write_obj};
use crate::skeleton::{NamedPose, Pose, Skeleton};
use crate::solver::{NewtonSettings, NewtonSolver, ProblemError, SolverError};

/// Settings of a synthetic scan.
#[derive(Clone, Debug)]
pub struct ScanSettings {
    /// Frames from the neutral pose to the scanned pose. Default 4.
    pub frames: usize,
    /// The body's coupling and contact settings. Default [`BodySettings::default`].
    pub body: BodySettings,
    /// Newton settings. Default [`NewtonSettings::default`] with 100 iterations at most.
    pub newton: NewtonSettings,
}

impl Default for ScanSettings {
    fn default() -> Self {
        Self {
            frames: 4,
            body: BodySettings::default(),
            newton: NewtonSettings {
                max_iterations: 100,
                ..Default::default()
            },
        }
    }
}

/// What one scan's simulation did.
#[derive(Clone, Debug, PartialEq)]
pub struct ScanReport {
    /// Pose name.
    pub pose: String,
    /// Newton iterations over all frames.
    pub newton_iterations: usize,
    /// Whether the last frame converged.
    pub converged: bool,
    /// Last frame's residual (∞-norm, N).
    pub residual_inf: f64,
    /// Inverted tets at the end.
    pub inverted_tets: usize,
    /// Wall time, s.
    pub seconds: f64,
}

/// Why a scan failed.
#[derive(Debug, thiserror::Error)]
pub enum ScanError {
    /// The body could not be built or given its strains.
    #[error("scan of '{pose}': {source}")]
    Problem {
        /// The pose.
        pose: String,
        /// Why.
        #[source]
        source: ProblemError,
    },
    /// The solver failed.
    #[error("scan of '{pose}': {source}")]
    Solver {
        /// The pose.
        pose: String,
        /// Why.
        #[source]
        source: SolverError,
    },
    /// A surface could not be written.
    #[error(transparent)]
    Asset(#[from] AssetError),
}

/// One organ's scanned surface.
#[derive(Clone, Debug)]
pub struct ScannedOrgan {
    /// Organ name.
    pub name: String,
    /// Its boundary surface at the pose (only its own vertices), m.
    pub surface: TriSurface,
}

/// Simulates `model` (with `field`, its ground truth) from the neutral pose
/// to `pose` and returns every organ's surface there.
pub fn simulate_scan(
    model: &HandModel,
    field: &GroundTruthField,
    pose: &NamedPose,
    settings: &ScanSettings,
) -> Result<(Vec<ScannedOrgan>, ScanReport), ScanError> {
    let start = Instant::now();
    let problem = |source| ScanError::Problem {
        pose: pose.name.clone(),
        source,
    };
    let (body, mut state) = HandBody::new(model, &settings.body).map_err(problem)?;
    let mut solver = NewtonSolver::new(&state.problem, settings.newton).map_err(|source| ScanError::Solver {
        pose: pose.name.clone(),
        source,
    })?;
    let mut skeleton = Skeleton::new(model.skeleton.clone());
    let mut x = state.problem.mesh.vertices.clone();
    let frames = settings.frames.max(1);
    let mut iterations = 0;
    let mut last = None;
    for f in 1..=frames {
        let q = Pose::lerp(&Pose::default(), &pose.pose, f as f64 / frames as f64);
        state.problem.set_strains(&field.body_strains(&q)).map_err(problem)?;
        skeleton.set_pose(&q);
        body.move_bones(&mut state, skeleton.transforms(), &mut x);
        let report = body
            .solve(&mut state, &mut solver, &mut x)
            .map_err(|source| ScanError::Solver {
                pose: pose.name.clone(),
                source,
            })?;
        iterations += report.iterations;
        last = Some(report);
    }
    let last = last.expect("at least one frame");
    let organs = model
        .organs
        .iter()
        .zip(&body.organs)
        .map(|(o, slice)| ScannedOrgan {
            name: o.name.clone(),
            surface: o.posed_display_surface(&x[slice.vertices.clone()], skeleton.transforms()),
        })
        .collect();
    let inverted_tets = body.inverted_per_organ(&state, &x).iter().map(|(_, n)| n).sum();
    Ok((
        organs,
        ScanReport {
            pose: pose.name.clone(),
            newton_iterations: iterations,
            converged: last.converged,
            residual_inf: last.residual_inf,
            inverted_tets,
            seconds: start.elapsed().as_secs_f64(),
        },
    ))
}

/// Writes `organs` as `dir/<organ>.obj`.
pub fn save_scan_obj(dir: &Path, organs: &[ScannedOrgan]) -> Result<(), AssetError> {
    std::fs::create_dir_all(dir).map_err(|source| AssetError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    for o in organs {
        write_obj(&dir.join(format!("{}.obj", o.name)), &o.surface)?;
    }
    Ok(())
}

/// Every organ's surface at rest ([`crate::model::Organ::display_surface`]:
/// its boundary, the topology of the scans, or its render surface).
pub fn rest_surfaces(model: &HandModel) -> Vec<ScannedOrgan> {
    model
        .organs
        .iter()
        .map(|o| ScannedOrgan {
            name: o.name.clone(),
            surface: o.display_surface(&o.mesh.vertices),
        })
        .collect()
}

/// Writes the posed surface vertices of `organs` as one (n, 3) float32
/// array `path` (organs concatenated in order).
pub fn save_scan_npy(path: &Path, organs: &[ScannedOrgan]) -> Result<(), AssetError> {
    let flat: Vec<f32> = organs
        .iter()
        .flat_map(|o| o.surface.vertices.iter())
        .flat_map(|v| [v.x as f32, v.y as f32, v.z as f32])
        .collect();
    crate::model::write_npy(path, &[flat.len() / 3, 3], &flat)
}
