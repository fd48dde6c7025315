//! Frames of the posed hand: [`HandFrameBuilder`] turns a [`HandModel`], its
//! [`HandBody`], the bone transforms and the solved positions `x` into the
//! geometry of a [`Frame`], and describes the scene once.
//!
//! - Bones: [`bone_surface`] meshes in the bone frames; the frame's bone
//!   transforms are the skeleton's (world from bone).
//! - Organs: each organ's boundary triangles ([`crate::model::Organ::surface`])
//!   re-indexed to its surface vertices ([`SurfaceMap`]), with the elastic
//!   strain colour of [`super`]; the skin by its finer render surface where
//!   the model has one ([`crate::model::render_surface`]).
//! - Tendon centrelines: the *material* centreline of each tendon group. At
//!   build time every tendon vertex gets the arc length of its nearest point
//!   on the group's rest centreline, and the vertices are binned by it
//!   ([`HandFrameBuilder::CENTRELINE_STEP`] per bin); per frame the polyline
//!   is the mean deformed position of each bin, from the insertion to the
//!   wrist end. It follows the tendon as it slides through its sheaths.
//! - Muscle fibers: arrows of the deformed fiber on a thinned sample of each
//!   muscle's tets ([`FiberSamples`]), for muscles whose model stores fibers.

use glam::Vec3;
use nalgebra::{Isometry3, Vector3};
use rayon::prelude::*;

use super::fibers::FiberSamples;
use super::surface::SurfaceMap;
use crate::body::HandBody;
use crate::math::{daffine3, vec3};
use crate::model::{HandModel, OrganKind};
use crate::runtime::{BoneMesh, Camera, Frame, SceneDescription};
use crate::skeleton::bone_surface;
use crate::solver::QuasistaticProblem;

/// One tendon group's centreline bins.
#[derive(Clone, Debug, PartialEq)]
struct TendonBins {
    name: String,
    /// Combined-mesh vertices of each bin, insertion first; no empty bins.
    bins: Vec<Vec<u32>>,
}

/// Builds the scene description and the frames of a posed hand.
#[derive(Clone, Debug, PartialEq)]
pub struct HandFrameBuilder {
    scene: SceneDescription,
    surfaces: Vec<SurfaceMap>,
    tendons: Vec<TendonBins>,
    fibers: Vec<FiberSamples>,
}

/// Arc length of the point of `line` nearest to `p`.
fn arc_length(line: &[Vector3<f64>], cumulative: &[f64], p: &Vector3<f64>) -> f64 {
    let mut best = (f64::INFINITY, 0.0);
    for (i, w) in line.windows(2).enumerate() {
        let ab = w[1] - w[0];
        let t = ((p - w[0]).dot(&ab) / ab.norm_squared().max(f64::MIN_POSITIVE)).clamp(0.0, 1.0);
        let d = (p - (w[0] + ab * t)).norm();
        if d < best.0 {
            best = (d, cumulative[i] + t * ab.norm());
        }
    }
    best.1
}

impl HandFrameBuilder {
    /// Length of tendon material per centreline point, m. 2 mm.
    pub const CENTRELINE_STEP: f64 = 2e-3;

    /// Describes `model` as combined in `body`, whose problem (rest mesh) is
    /// `problem` (organs are matched by name).
    pub fn new(model: &HandModel, body: &HandBody, problem: &QuasistaticProblem) -> Self {
        let mut scene = SceneDescription::new("handsim_hand");
        // skin and tendons strain a lot while posing: full highlight at 50 %
        scene.strain_range = 0.5;
        scene.bones = model
            .skeleton
            .bones
            .iter()
            .map(|b| {
                let s = bone_surface(b);
                BoneMesh {
                    name: b.name.clone(),
                    vertices: s.vertices.iter().map(vec3).collect(),
                    triangles: s.triangles,
                }
            })
            .collect();
        let mut surfaces = Vec::new();
        let mut tendons = Vec::new();
        let mut fibers = Vec::new();
        for slice in &body.organs {
            let Some(organ) = model.organ(&slice.name) else {
                continue;
            };
            if let Some(f) = organ.fibers.as_ref().filter(|f| f.directions.len() == slice.tets.len()) {
                let samples = FiberSamples::new(&slice.name, &problem.mesh, slice.tets.start, &f.directions);
                if !samples.is_empty() {
                    scene.fibers.push(slice.name.clone());
                    fibers.push(samples);
                }
            }
            let v0 = slice.vertices.start as u32;
            surfaces.push(match &organ.render_surface {
                Some(r) if organ.mesh.n_tets() == slice.tets.len() => {
                    SurfaceMap::embedded(&slice.name, slice.kind, r, slice.tets.start)
                }
                _ => SurfaceMap::new(
                    &slice.name,
                    slice.kind,
                    problem,
                    slice.tets.clone(),
                    organ.surface.iter().map(|t| t.map(|v| v + v0)),
                ),
            });
            if let (OrganKind::Tendon, Some(group)) = (slice.kind, &organ.tendon) {
                let line: Vec<Vector3<f64>> = group.centreline.iter().map(|p| p.0).collect();
                if line.len() < 2 {
                    continue;
                }
                let mut cumulative = vec![0.0];
                for w in line.windows(2) {
                    cumulative.push(cumulative.last().copied().unwrap_or(0.0) + (w[1] - w[0]).norm());
                }
                let length = cumulative.last().copied().unwrap_or(0.0);
                let n_bins = ((length / Self::CENTRELINE_STEP).ceil() as usize).max(1);
                let mut bins = vec![Vec::new(); n_bins];
                for v in slice.vertices.clone() {
                    let s = arc_length(&line, &cumulative, &problem.mesh.vertices[v]);
                    let b = ((s / length.max(f64::MIN_POSITIVE)) * n_bins as f64) as usize;
                    bins[b.min(n_bins - 1)].push(v as u32);
                }
                bins.retain(|b| !b.is_empty());
                scene.tendons.push(slice.name.clone());
                tendons.push(TendonBins {
                    name: slice.name.clone(),
                    bins,
                });
            }
        }
        scene.organs = surfaces.iter().map(SurfaceMap::description).collect();
        let m = &mut scene.metadata;
        m.insert("model".into(), "handsim procedural right hand".into());
        m.insert("level_of_detail".into(), model.level_of_detail.to_string());
        m.insert("tets".into(), problem.mesh.n_tets().to_string());
        m.insert("vertices".into(), problem.mesh.n_vertices().to_string());
        m.insert(
            "surface_vertices".into(),
            surfaces.iter().map(|s| s.n_vertices()).sum::<usize>().to_string(),
        );
        m.insert("bones".into(), model.skeleton.bones.len().to_string());
        m.insert("organs".into(), body.organs.len().to_string());
        m.insert("units".into(), "SI: metres, seconds; strain dimensionless".into());
        m.insert(
            "frame".into(),
            "right hand; x radial (toward the thumb), y distal, z palmar".into(),
        );
        m.insert("generator".into(), format!("handsim {}", env!("CARGO_PKG_VERSION")));
        // look at the palm from a little to the radial side, fingers up
        let (lo, hi) = problem.mesh.bounding_box();
        let (c, size) = ((lo + hi) / 2.0, (hi - lo).max());
        scene.camera = Some(Camera {
            position: vec3(&(c + Vector3::new(0.3, -0.05, 0.85) * size)),
            look_target: vec3(&c),
            up: Vec3::Y,
        });
        Self {
            scene,
            surfaces,
            tendons,
            fibers,
        }
    }

    /// Keeps only the organs (surfaces, tendon centrelines, fiber arrows) for
    /// which `wanted(name)` holds: the frames leave the others out, unbuilt.
    pub fn retain_organs(&mut self, wanted: impl Fn(&str) -> bool) {
        self.surfaces.retain(|s| wanted(&s.name));
        self.tendons.retain(|t| wanted(&t.name));
        self.fibers.retain(|f| wanted(&f.name));
        self.scene.organs.retain(|o| wanted(&o.name));
        self.scene.tendons.retain(|t| wanted(t));
        self.scene.fibers.retain(|f| wanted(f));
        let n: usize = self.surfaces.iter().map(SurfaceMap::n_vertices).sum();
        self.scene.metadata.insert("surface_vertices".into(), n.to_string());
    }

    /// The scene description (what a recording logs once, e.g. with `crate::record::Recorder::new`).
    pub fn scene(&self) -> &SceneDescription {
        &self.scene
    }

    /// The scene description, to add to (the objects of the world).
    pub(crate) fn scene_mut(&mut self) -> &mut SceneDescription {
        &mut self.scene
    }

    /// The geometry of the frame at positions `x` of `problem` (the body's,
    /// [`crate::body::BodyState::problem`])
    /// with the bone transforms `bones` (world from bone, e.g.
    /// `Skeleton::transforms()`): bones, organ surfaces, tendon centrelines
    /// and fiber arrows. The caller fills in the rest (index, times, pose,
    /// statistics): [`crate::runtime::Runtime::step`] does.
    pub fn frame(&self, bones: &[Isometry3<f64>], problem: &QuasistaticProblem, x: &[Vector3<f64>]) -> Frame {
        // the organs in parallel (the skin's render surface is the largest part)
        let organs = self
            .surfaces
            .par_iter()
            .map(|s| s.frame(problem, x, bones, Vector3::zeros()))
            .collect();
        let tendons = self
            .tendons
            .iter()
            .map(|t| {
                t.bins
                    .iter()
                    .map(|bin| {
                        let sum = bin.iter().fold(Vector3::zeros(), |acc, &v| acc + x[v as usize]);
                        vec3(&(sum / bin.len() as f64))
                    })
                    .collect()
            })
            .collect();
        let fibers = self.fibers.iter().map(|f| f.arrows(&problem.mesh, x)).collect();
        Frame {
            bones: bones.iter().map(daffine3).collect(),
            organs,
            tendons,
            fibers,
            ..Frame::default()
        }
    }

    /// Names of the tendon groups with a centreline, in frame order.
    pub fn tendon_names(&self) -> impl Iterator<Item = &str> {
        self.tendons.iter().map(|t| t.name.as_str())
    }
}
