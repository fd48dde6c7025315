//! The bones in a rapier world: the only place the runtime's skeleton meets
//! rapier's pipeline.
//!
//! **What rapier does here.** The skeleton is one rapier multibody
//! ([`super::articulation`]): the pose sets its joint coordinates and
//! rapier's forward kinematics places the links, and the bone transforms
//! the tissue follows are read from those links. Every bone body carries a
//! collider (a capsule along the bone, the carpus a box; sensors, so the
//! bones never collide with each other), moved with its body. An app reads
//! the world through `crate::runtime::Runtime::skeleton_world`: the bodies
//! and colliders for its own queries (rays, intersections with its
//! objects), the bones' velocities, and the fingertip inverse kinematics
//! ([`SkeletonWorld::solve_fingertips`]).
//!
//! The world is not stepped: the joints are kinematic and the pose decides
//! everything. Each move gives the bodies the velocity of the move (the
//! transform's change over [`DEFAULT_STEP`]), what rapier would use for a
//! contact with a moving bone.

use nalgebra::{Isometry3, Vector3};
use rapier3d_f64::prelude::*;

use super::articulation::Articulation;
use super::ik::{self, FingertipTargets, IkReport, IkSettings};
use super::kinematics::HandSkeleton;
use super::pose::Pose;
use crate::math::{dvec3, vector3};

/// Time step of a move, s: the bodies' velocities are a move's change over
/// it. Default 1/30.
pub const DEFAULT_STEP: f64 = 1.0 / 30.0;

/// A rapier world holding the skeleton's multibody.
pub struct SkeletonWorld {
    world: PhysicsWorld,
    articulation: Articulation,
    /// The bone transforms after the last move.
    transforms: Vec<Isometry3<f64>>,
}

impl std::fmt::Debug for SkeletonWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SkeletonWorld")
            .field("bodies", &self.articulation.bodies().len())
            .finish()
    }
}

impl SkeletonWorld {
    /// The multibody of `skeleton` with a collider on every bone, in the
    /// neutral pose.
    pub fn new(skeleton: &HandSkeleton) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::ZERO;
        world.integration_parameters.dt = DEFAULT_STEP;
        let articulation = Articulation::build(
            skeleton,
            &mut world.bodies,
            &mut world.multibody_joints,
            Some(&mut world.colliders),
        );
        let mut this = Self {
            world,
            articulation,
            transforms: Vec::new(),
        };
        this.set_pose(&Pose::default());
        this.set_velocities(&this.transforms.clone());
        this
    }

    /// Sets the joint coordinates to `pose` (used as given: clamp first),
    /// places the bodies and their colliders by rapier's forward kinematics,
    /// and gives the bodies the velocity of the move.
    pub fn set_pose(&mut self, pose: &Pose) {
        let before = std::mem::take(&mut self.transforms);
        let PhysicsWorld {
            bodies,
            colliders,
            multibody_joints,
            ..
        } = &mut self.world;
        self.articulation.set_pose(pose, bodies, multibody_joints);
        bodies.propagate_modified_body_positions_to_colliders(colliders);
        self.transforms = self.articulation.transforms(multibody_joints, bodies);
        if before.len() == self.transforms.len() {
            self.set_velocities(&before);
        }
    }

    /// Each body's velocity: from its pose `before` to its pose now in one
    /// [`DEFAULT_STEP`] (the centre of mass's chord and the rotation vector).
    fn set_velocities(&mut self, before: &[Isometry3<f64>]) {
        for ((&h, a), b) in self.articulation.bodies().iter().zip(before).zip(&self.transforms) {
            let Some(body) = self.world.bodies.get_mut(h) else {
                continue;
            };
            if !body.is_dynamic() {
                continue;
            }
            let com = vector3(body.mass_properties().local_mprops.local_com);
            let linear = (b * nalgebra::Point3::from(com) - a * nalgebra::Point3::from(com)) / DEFAULT_STEP;
            let angular = (b.rotation * a.rotation.inverse()).scaled_axis() / DEFAULT_STEP;
            body.set_linvel(dvec3(&linear), false);
            body.set_angvel(dvec3(&angular), false);
        }
    }

    /// The pose that puts the targeted fingertips at `targets`, from `start`,
    /// within the joint limits (see [`super::ik`]). The world is not moved.
    pub fn solve_fingertips(
        &self,
        skeleton: &HandSkeleton,
        start: &Pose,
        targets: &FingertipTargets,
        settings: &IkSettings,
    ) -> (Pose, IkReport) {
        ik::solve(
            skeleton,
            &self.articulation,
            &self.world.multibody_joints,
            &self.world.bodies,
            start,
            targets,
            settings,
        )
    }

    /// The rapier world (bodies, colliders, multibody joints, the query
    /// pipeline's inputs).
    pub fn physics(&self) -> &PhysicsWorld {
        &self.world
    }

    /// The skeleton's multibody in that world.
    pub fn articulation(&self) -> &Articulation {
        &self.articulation
    }

    /// The body of every bone, in [`HandSkeleton::bones`] order.
    pub fn handles(&self) -> &[RigidBodyHandle] {
        self.articulation.bodies()
    }

    /// The world transform of every bone, read from rapier's links.
    pub fn bone_transforms(&self) -> &[Isometry3<f64>] {
        &self.transforms
    }

    /// Current transform of every body, as rapier's rigid bodies hold it.
    pub fn body_transforms(&self) -> Vec<Isometry3<f64>> {
        self.handles()
            .iter()
            .map(|&h| {
                self.world.bodies.get(h).map_or(Isometry3::identity(), |b| {
                    super::articulation::from_rapier(b.position())
                })
            })
            .collect()
    }

    /// Velocity of each bone frame's origin (its proximal joint centre), m/s,
    /// over the last move.
    pub fn body_velocities(&self) -> Vec<Vector3<f64>> {
        self.handles()
            .iter()
            .map(|&h| {
                self.world.bodies.get(h).map_or(Vector3::zeros(), |b| {
                    vector3(b.velocity_at_point(b.position().translation))
                })
            })
            .collect()
    }
}
