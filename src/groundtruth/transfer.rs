//! Ground-truth transfer: the per-pose strain assets of a model filled with
//! the ground truth at the example poses, evaluated on the model's own mesh
//! (until fitting replaces them with fitted strains).

use super::GroundTruthField;
use crate::model::{PoseSpaceAssets, StrainOrigin, StrainStorage};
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
