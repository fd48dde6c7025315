//! The procedural right hand as a [`HandModel`]: the skeleton, every organ
//! meshed at a level of detail, the muscles' fiber fields, and the envelope's
//! finer render surface.

use nalgebra::Vector3;

use super::hand::{LevelOfDetail, MAX_LEVEL, mesh_organs};
use super::organs::hand_organs;
use crate::fem::locate::TetLocator;
use crate::fem::topology::boundary_faces;
use crate::fibers::{FiberSettings, MuscleFibersError, muscle_fibers};
use crate::geometry::{TriSurface, split_non_manifold};
use crate::model::organ_surface;
use crate::model::{EmbeddedSurface, HandModel, Organ, OrganKind};
use crate::skeleton::HandSkeleton;

/// Why the procedural hand could not be generated.
#[derive(Debug, thiserror::Error)]
pub enum GenerateError {
    /// No such level.
    #[error("level of detail {0} does not exist (0..={MAX_LEVEL})")]
    Level(u8),
    /// The mesher failed on an organ.
    #[error("meshing organ '{0}': {1}")]
    Mesh(String, crate::mesher::MesherError),
    /// A muscle's fiber field or handles could not be built.
    #[error("fiber field of muscle '{0}': {1}")]
    Fibers(String, MuscleFibersError),
}

/// Generates the procedural right hand at level of detail `level`
/// (deterministic), without pose-space assets (every strain identity) and
/// without a render surface ([`embed_render_surface`]).
pub fn generate_hand(level: u8) -> Result<HandModel, GenerateError> {
    generate_hand_at(level, &LevelOfDetail::level(level).ok_or(GenerateError::Level(level))?)
}

/// [`generate_hand`] at the mesh resolutions `lod` (for instance a level
/// with its envelope graded: [`LevelOfDetail::envelope_min_edge`]), recorded
/// as level `level`.
pub fn generate_hand_at(level: u8, lod: &LevelOfDetail) -> Result<HandModel, GenerateError> {
    let skeleton = HandSkeleton::procedural_right_hand();
    let specs = hand_organs(&skeleton);
    let meshes = mesh_organs(&specs, lod).map_err(|(name, e)| GenerateError::Mesh(name, e))?;
    let mut organs: Vec<Organ> = specs
        .into_iter()
        .zip(meshes)
        .map(|(spec, m)| Organ {
            surface: organ_surface(spec.kind, &m.mesh),
            name: spec.name,
            kind: spec.kind,
            material: spec.material,
            mesh: m.mesh,
            origin: spec.origin,
            insertion: spec.insertion,
            tendon: spec.tendon,
            fibers: None,
            render_surface: None,
        })
        .collect();
    for organ in organs.iter_mut().filter(|o| o.kind == OrganKind::Muscle) {
        let fibers = muscle_fibers(organ, &FiberSettings::hand_muscle())
            .map_err(|e| GenerateError::Fibers(organ.name.clone(), e))?;
        organ.fibers = Some(fibers);
    }
    Ok(HandModel {
        skeleton,
        organs,
        level_of_detail: level,
        pose_space: None,
    })
}

/// How far the two sheets of the skin are moved apart where they touch, m.
pub const SHEET_INSET: f64 = 0.05e-3;

/// Gives the envelope of `model` the render surface of its boundary meshed
/// one level finer ([`crate::model::render_surface`]; nothing at
/// [`MAX_LEVEL`]).
pub fn embed_render_surface(model: &mut HandModel) -> Result<(), GenerateError> {
    let Some(finer) = LevelOfDetail::level(model.level_of_detail + 1) else {
        return Ok(());
    };
    let skeleton = HandSkeleton::procedural_right_hand();
    let specs: Vec<_> = hand_organs(&skeleton)
        .into_iter()
        .filter(|s| s.kind == OrganKind::Envelope)
        .map(|mut s| {
            // the whole volume: its boundary is the skin alone
            s.embedded.clear();
            s
        })
        .collect();
    let meshes = mesh_organs(&specs, &finer).map_err(|(name, e)| GenerateError::Mesh(name, e))?;
    for m in meshes {
        if let Some(organ) = model.organs.iter_mut().find(|o| o.name == m.name) {
            // where the lattice pinches between two fingers the boundary
            // touches itself at an edge or a vertex: cut apart there
            let boundary = TriSurface::compact(&m.mesh.vertices, &boundary_faces(&m.mesh.tets));
            let (surface, _) = split_non_manifold(&boundary, SHEET_INSET);
            // carried only through the finer volume (within a tenth of a tet)
            let fine = TetLocator::new(&m.mesh.vertices, &m.mesh.tets);
            let inside = |p: &Vector3<f64>| fine.locate(&m.mesh.vertices, &m.mesh.tets, p, 0.1).is_some();
            organ.render_surface =
                Some(EmbeddedSurface::embed_within(&organ.mesh, surface, inside).with_bones(&model.skeleton));
        }
    }
    Ok(())
}
