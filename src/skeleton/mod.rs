//! The skeleton: 20 rigid bones of a right hand, a rapier multibody posed
//! in reduced coordinates (rapier's forward kinematics), with fingertip
//! inverse kinematics.
//!
//! [`HandSkeleton`] is the static model (bones, joint offsets, degrees of
//! freedom, limits); [`Skeleton`] adds the per-step state: the current pose
//! and the rapier world that holds the bones. See [`anatomy`] for the hand
//! frame (x radial, y distal, z palmar) and the sources of the proportions.

pub mod anatomy;
pub mod articulation;
pub mod bone_mesh;
pub mod ik;
pub mod kinematics;
mod named_poses;
pub mod pose;
pub mod world;

pub use anatomy::Digit;
pub use articulation::Articulation;
pub use bone_mesh::{BoneSurface, bone_surface};
pub use ik::{DigitIk, FingertipTargets, IkReport, IkSettings};
pub use kinematics::{Bone, BoneId, HandSkeleton, Segment};
pub use named_poses::NamedPose;
pub use pose::{ClampReport, Dof, N_DOFS, Pose, PoseError};
pub use world::SkeletonWorld;

use nalgebra::Isometry3;

/// A posed skeleton: the static bones, the current (clamped) pose, and the
/// bones as a rapier multibody.
#[derive(Debug)]
pub struct Skeleton {
    /// The static bone model.
    pub model: HandSkeleton,
    pose: Pose,
    world: SkeletonWorld,
}

impl Skeleton {
    /// The skeleton in the neutral pose.
    pub fn new(model: HandSkeleton) -> Self {
        let world = SkeletonWorld::new(&model);
        Self {
            model,
            pose: Pose::default(),
            world,
        }
    }

    /// Sets the pose: clamps it to the joint limits and sets the multibody's
    /// joint coordinates; rapier places the bones. Returns what was clamped.
    pub fn set_pose(&mut self, pose: &Pose) -> ClampReport {
        let (clamped, report) = pose.clamped();
        self.pose = clamped;
        self.world.set_pose(&clamped);
        report
    }

    /// The current (clamped) pose.
    pub fn pose(&self) -> &Pose {
        &self.pose
    }

    /// (n_bones) world transforms of the bones at the current pose, read
    /// from rapier's multibody links.
    pub fn transforms(&self) -> &[Isometry3<f64>] {
        self.world.bone_transforms()
    }

    /// The pose that puts the targeted fingertips at `targets` (hand frame,
    /// m), starting from the current pose, within the joint limits; the
    /// skeleton is not moved ([`ik`]).
    pub fn solve_fingertips(&self, targets: &FingertipTargets, settings: &IkSettings) -> (Pose, IkReport) {
        self.world.solve_fingertips(&self.model, &self.pose, targets, settings)
    }

    /// The rapier world of the bones.
    pub fn world(&self) -> &SkeletonWorld {
        &self.world
    }
}
