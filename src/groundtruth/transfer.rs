//! Ground-truth transfer: the per-pose strain assets of a model filled with
//! the ground truth at the example poses, evaluated on the model's own mesh
//! (until fitting replaces them with fitted strains), and the shipped model
//! made that way ([`shipped_model`]).

use super::{GroundTruthError, GroundTruthField, GroundTruthSettings, example_poses};
use crate::model::{HandModel, PoseSpaceAssets, StrainOrigin, StrainStorage};
use crate::procedural::{GenerateError, embed_render_surface};
use crate::skeleton::NamedPose;

/// The pose-space assets of `field`'s model at `examples`: one strain field
/// per example for every organ that is not identity (the muscles), `None`
/// for the others; values rounded to `storage` so that saving and loading
/// gives them back bit for bit.
pub fn ground_truth_transfer(
    field: &GroundTruthField,
    examples: &[NamedPose],
    storage: StrainStorage,
) -> PoseSpaceAssets {
    let strains = (0..field.n_organs())
        .map(|organ| {
            (!field.is_identity(organ)).then(|| {
                examples
                    .iter()
                    .map(|e| {
                        let mut s = field.organ_strains(organ, &e.pose);
                        storage.round(&mut s);
                        s
                    })
                    .collect()
            })
        })
        .collect::<Vec<_>>();
    PoseSpaceAssets {
        origin: StrainOrigin::GroundTruthTransfer,
        field_origins: PoseSpaceAssets::uniform_origins(&strains, StrainOrigin::GroundTruthTransfer),
        storage,
        examples: examples.to_vec(),
        strains,
    }
}

/// Why the model with ground-truth pose-space assets could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ShippedModelError {
    /// The procedural hand.
    #[error(transparent)]
    Generate(#[from] GenerateError),
    /// Its ground truth.
    #[error("ground truth: {0}")]
    GroundTruth(#[from] GroundTruthError),
}

/// The model `handsim generate` ships: the procedural hand at `level`
/// ([`crate::procedural::generate_hand`]) with the envelope's render surface and the pose-space
/// assets by ground-truth transfer at the [`example_poses`], stored as
/// float32 (deterministic).
pub fn shipped_model(level: u8) -> Result<HandModel, ShippedModelError> {
    let lod =
        crate::procedural::hand::LevelOfDetail::level(level).ok_or(crate::procedural::GenerateError::Level(level))?;
    shipped_model_at(level, &lod)
}

/// [`shipped_model`] at the mesh resolutions `lod`, recorded as level `level`.
pub fn shipped_model_at(
    level: u8,
    lod: &crate::procedural::hand::LevelOfDetail,
) -> Result<HandModel, ShippedModelError> {
    let mut model = crate::procedural::generate_hand_at(level, lod)?;
    embed_render_surface(&mut model)?;
    let field = GroundTruthField::new(&model, &GroundTruthSettings::default())?;
    model.pose_space = Some(ground_truth_transfer(&field, &example_poses(), StrainStorage::Float32));
    Ok(model)
}
