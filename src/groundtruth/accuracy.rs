//! Accuracy against the synthetic scans: how far the runtime's organ
//! surfaces at a pose lie from the ground-truth scan of that pose (what the
//! accuracy harness, `cargo run --release -p handsim-lab --example
//! pose_space_accuracy`, measures).
//!
//! [`runtime_surfaces`] drives a [`Runtime`] from the neutral pose to the pose
//! along the same path as [`super::simulate_scan`] (frame $f$ of $n$ at
//! $\tfrac{f}{n} q$), with any [`StrainSource`]: the model's pose space
//! (log-Euclidean or linear), or the ground truth itself evaluated on the
//! runtime's mesh (which isolates the level of detail's share of the error).
//! [`organ_errors`] compares two sets of organ surfaces by name with the
//! symmetric [`surface_error`]: the distances of every vertex of each
//! surface to the other surface (closest points of
//! [`crate::geometry::TargetSurface`]), their mean and maximum (a discrete
//! Hausdorff distance); the surfaces need not share vertices (a runtime mesh
//! against a finer scan). [`skin_only`] keeps of the fat/skin envelope only
//! its outer surface, the skin. An organ with a render surface
//! ([`crate::model::render_surface`]) is measured by it, as it is drawn.

use super::scans::ScannedOrgan;
use crate::geometry::{SurfaceError, TargetSurface};
use crate::mesher::sdf::Sdf;
use crate::model::anatomy::OrganKind;
use crate::model::bone_shape::bone_sdfs;
use crate::model::{HandModel, TriSurface};
use crate::posespace::StrainSource;
use crate::runtime::{Runtime, RuntimeError, RuntimeSettings};
use crate::skeleton::{NamedPose, Pose};

/// What driving the runtime to a pose did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RuntimeRun {
    /// Newton iterations over all frames.
    pub newton_iterations: usize,
    /// Whether every frame converged.
    pub converged: bool,
    /// Step wall times, s (one per frame).
    pub step_seconds: Vec<f64>,
    /// Inverted tets at the end.
    pub inverted_tets: usize,
    /// Strains clamped by the source, summed over the frames.
    pub clamped_strains: usize,
    /// The drawn skin at the end: whether it is whole and what shows
    /// through it (`None` for a model without an envelope).
    pub skin: Option<crate::model::skin_check::SkinReport>,
}

/// One organ's error against its scan.
#[derive(Clone, Debug, PartialEq)]
pub struct OrganError {
    /// Organ name.
    pub name: String,
    /// Symmetric surface error, m.
    pub error: SurfaceError,
}

/// Runs `model` with `source` from the neutral pose to `pose` in `frames`
/// frames and returns every organ's surface there.
pub fn runtime_surfaces(
    model: &HandModel,
    source: Box<dyn StrainSource>,
    pose: &NamedPose,
    frames: usize,
    settings: &RuntimeSettings,
) -> Result<(Vec<ScannedOrgan>, RuntimeRun), RuntimeError> {
    let mut runtime = Runtime::new(model.clone(), settings.clone())?;
    runtime.set_strain_source(source);
    let frames = frames.max(1);
    let mut run = RuntimeRun {
        converged: true,
        ..Default::default()
    };
    // one pose source for the whole move (frame f - 1 at time (f - 1) / fps
    // takes the pose f / frames of the way), so that the runtime sees one
    // motion and extrapolates its warm starts (RuntimeSettings::extrapolate)
    let (target, fps) = (pose.pose, settings.fps);
    runtime.set_pose_source(Box::new(move |t: f64| {
        let f = (t * fps).round() + 1.0;
        Pose::lerp(&Pose::default(), &target, (f / frames as f64).min(1.0))
    }));
    for _ in 1..=frames {
        let frame = runtime.step()?;
        let s = frame.stats;
        run.newton_iterations += s.newton_iterations;
        run.converged &= s.converged;
        run.step_seconds.push(s.seconds.total);
        run.inverted_tets = s.inverted_tets;
        run.clamped_strains += s.clamped_strains;
    }
    let x = runtime.positions();
    let bones = runtime.bone_transforms();
    run.skin = runtime.skin_report();
    let organs = model
        .organs
        .iter()
        .zip(&runtime.body().organs)
        .map(|(o, slice)| ScannedOrgan {
            name: o.name.clone(),
            surface: o.posed_display_surface(&x[slice.vertices.clone()], bones),
        })
        .collect();
    Ok((organs, run))
}

/// The symmetric error between surfaces `a` and `b` (module docs): mean and
/// rms over the vertices of both, max of both. Infinite if either is empty.
pub fn surface_error(a: &TriSurface, b: &TriSurface) -> SurfaceError {
    if a.triangles.is_empty() || b.triangles.is_empty() {
        return SurfaceError {
            mean: f64::INFINITY,
            max: f64::INFINITY,
            rms: f64::INFINITY,
            p99: f64::INFINITY,
        };
    }
    let (ta, tb) = (TargetSurface::new(a.clone()), TargetSurface::new(b.clone()));
    let mut d: Vec<f64> = tb.closest_all(&a.vertices).iter().map(|c| c.distance).collect();
    d.extend(ta.closest_all(&b.vertices).iter().map(|c| c.distance));
    SurfaceError::of(&d)
}

/// The error of every organ of `simulated` that `scan` also has (matched by
/// name, in `simulated`'s order).
pub fn organ_errors(simulated: &[ScannedOrgan], scan: &[ScannedOrgan]) -> Vec<OrganError> {
    simulated
        .iter()
        .filter_map(|o| {
            let s = scan.iter().find(|s| s.name == o.name)?;
            Some(OrganError {
                name: o.name.clone(),
                error: surface_error(&o.surface, &s.surface),
            })
        })
        .collect()
}

/// Replaces the envelope's surface in `organs` (surfaces of `model`'s organs,
/// in its order, as [`runtime_surfaces`] and [`super::simulate_scan`] give
/// them) by its skin: the triangles whose vertices all lie farther than
/// `margin` from every bone at rest. The rest are the walls of the bones'
/// holes, which a scan of the skin does not see.
pub fn skin_only(organs: &mut [ScannedOrgan], model: &HandModel, margin: f64) {
    let rest = model.skeleton.rest_transforms();
    let bones = bone_sdfs(&model.skeleton, &rest);
    for (organ, out) in model.organs.iter().zip(organs.iter_mut()) {
        if organ.kind != OrganKind::Envelope {
            continue;
        }
        let at_rest = organ.display_surface(&organ.mesh.vertices);
        let skin: Vec<bool> = at_rest
            .vertices
            .iter()
            .map(|p| bones.iter().all(|b| b.distance(p) > margin))
            .collect();
        let mut index = vec![u32::MAX; skin.len()];
        let mut vertices = Vec::new();
        let mut triangles = Vec::new();
        for t in at_rest.triangles.iter().filter(|t| t.iter().all(|&v| skin[v as usize])) {
            triangles.push(t.map(|v| {
                let v = v as usize;
                if index[v] == u32::MAX {
                    index[v] = vertices.len() as u32;
                    vertices.push(out.surface.vertices[v]);
                }
                index[v]
            }));
        }
        out.surface = TriSurface { vertices, triangles };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn grid(n: usize, z: f64) -> TriSurface {
        let vertices = (0..=n)
            .flat_map(|j| (0..=n).map(move |i| Vector3::new(i as f64 / n as f64, j as f64 / n as f64, z)))
            .collect();
        let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
        let triangles = (0..n)
            .flat_map(|j| {
                (0..n).flat_map(move |i| {
                    [
                        [id(i, j), id(i + 1, j), id(i + 1, j + 1)],
                        [id(i, j), id(i + 1, j + 1), id(i, j + 1)],
                    ]
                })
            })
            .collect();
        TriSurface { vertices, triangles }
    }

    #[test]
    fn parallel_planes_are_their_gap_apart_both_ways() {
        let e = surface_error(&grid(5, 0.0), &grid(7, 0.25));
        assert!((e.mean - 0.25).abs() < 1e-12 && (e.max - 0.25).abs() < 1e-12, "{e:?}");
        assert!((e.p99 - 0.25).abs() < 1e-12, "{e:?}");
        let same = surface_error(&grid(5, 0.0), &grid(5, 0.0));
        assert!(same.mean < 1e-15 && same.max < 1e-15, "{same:?}");
        // a small patch against a big one: the big one's far vertices count
        let mut small = grid(2, 0.0);
        small.vertices.iter_mut().for_each(|v| *v *= 0.5);
        let e = surface_error(&small, &grid(4, 0.0));
        assert!((e.max - (0.5f64.powi(2) * 2.0).sqrt()).abs() < 1e-12, "{e:?}");
        let empty = TriSurface {
            vertices: Vec::new(),
            triangles: Vec::new(),
        };
        assert!(surface_error(&empty, &grid(2, 0.0)).mean.is_infinite());
    }
}
