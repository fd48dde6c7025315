//! The static description of a runtime's frames: the bone meshes, the
//! organs' surface topology, the tendon and fiber names, the model's
//! metadata and a viewpoint.

use std::collections::BTreeMap;

use glam::Vec3;

use crate::model::OrganKind;

/// A bone's surface, in the bone's own frame.
#[derive(Clone, Debug, PartialEq)]
pub struct BoneMesh {
    /// Bone name (an entity / frame name).
    pub name: String,
    /// Vertices in the bone frame, m.
    pub vertices: Vec<Vec3>,
    /// Outward triangles.
    pub triangles: Vec<[u32; 3]>,
}

/// An organ's boundary surface, re-indexed to its surface vertices only.
#[derive(Clone, Debug, PartialEq)]
pub struct OrganSurface {
    /// Organ name.
    pub name: String,
    /// Tissue (decides the entity folder and the colour).
    pub kind: OrganKind,
    /// Number of surface vertices (the length of every per-frame array).
    pub n_vertices: usize,
    /// Outward triangles, indices into the surface vertices.
    pub triangles: Vec<[u32; 3]>,
}

/// A rigid object's surface, in the object's own frame.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectMesh {
    /// Object name (an entity / frame name).
    pub name: String,
    /// Vertices in the object frame, m.
    pub vertices: Vec<Vec3>,
    /// Outward triangles.
    pub triangles: Vec<[u32; 3]>,
}

/// A viewpoint for the 3D views (world coordinates, m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position.
    pub position: Vec3,
    /// Point looked at (the orbit centre).
    pub look_target: Vec3,
    /// Up direction.
    pub up: Vec3,
}

/// The static part of the frames: what a recording logs once, before the
/// first frame, and what names the frames' arrays.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneDescription {
    /// Recording / application name (rerun application id). E.g. `handsim_hand_pose`.
    pub name: String,
    /// First entity-path component for the anatomy. Default `hand`.
    pub root: String,
    /// Bones and their meshes.
    pub bones: Vec<BoneMesh>,
    /// Organs and their surface topology.
    pub organs: Vec<OrganSurface>,
    /// Tendon groups that carry a centreline polyline per frame.
    pub tendons: Vec<String>,
    /// Muscles that carry fiber arrows per frame ([`super::output::FiberSamples`]).
    pub fibers: Vec<String>,
    /// Colour scalar value that maps to full highlight (`crate::record::colormap`). Default 0.3.
    pub strain_range: f32,
    /// Free-form model description (level of detail, counts, units, frame...).
    pub metadata: BTreeMap<String, String>,
    /// Where the 3D views look from (`None`: the viewer's default). Default `None`.
    pub camera: Option<Camera>,
    /// The rigid objects in the world and their meshes
    /// ([`super::Runtime::add_object`]). Default none.
    pub objects: Vec<ObjectMesh>,
}

impl SceneDescription {
    /// An empty scene called `name` with root `hand`, strain range 0.3.
    pub fn new(name: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            root: "hand".into(),
            bones: Vec::new(),
            organs: Vec::new(),
            tendons: Vec::new(),
            fibers: Vec::new(),
            strain_range: 0.3,
            metadata: BTreeMap::new(),
            camera: None,
            objects: Vec::new(),
        }
    }
}
