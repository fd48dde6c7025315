//! The bones as rapier rigid bodies: the only module that touches rapier's
//! types.
//!
//! **What rapier does here.** The transforms the tissue follows come from
//! the skeleton's own forward kinematics
//! ([`super::HandSkeleton::forward_kinematics`], nalgebra, exact). rapier
//! mirrors them for the app around the simulation: every bone is a
//! kinematic position-based body with a collider (a capsule, the carpus a
//! box; sensors, so the bones do not collide with each other), and each
//! step hands the body its transform with `set_next_kinematic_position` and
//! steps the pipeline once, so rapier moves the bodies exactly there and
//! derives their velocities (a motor would lag the prescribed angles by
//! 1e-2 to 1 rad). An app reads the world through
//! `crate::runtime::Runtime::skeleton_world`: the bodies and colliders for
//! its own queries (rays, intersections with its objects) and the bones'
//! velocities. Nothing in the simulation reads the world back.

use nalgebra::{Isometry3, Vector3};
use rapier3d_f64::prelude::*;

use super::kinematics::HandSkeleton;
use crate::math::{dquat, dvec3, isometry3, vector3};

/// Time step used when moving the kinematic bodies, s (rapier derives body
/// velocities from it). Default 1/30.
pub const DEFAULT_STEP: f64 = 1.0 / 30.0;

/// A rapier world holding one kinematic body per bone.
pub struct SkeletonWorld {
    world: PhysicsWorld,
    handles: Vec<RigidBodyHandle>,
}

impl std::fmt::Debug for SkeletonWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SkeletonWorld")
            .field("bodies", &self.handles.len())
            .finish()
    }
}

fn to_rapier(t: &Isometry3<f64>) -> Pose {
    Pose::from_parts(dvec3(&t.translation.vector), dquat(&t.rotation))
}

fn from_rapier(p: &Pose) -> Isometry3<f64> {
    isometry3(p.rotation, p.translation)
}

impl SkeletonWorld {
    /// Bodies for every bone, placed at `transforms` (one per bone).
    pub fn new(skeleton: &HandSkeleton, transforms: &[Isometry3<f64>]) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::ZERO;
        world.integration_parameters.dt = DEFAULT_STEP;
        let mut handles = Vec::with_capacity(skeleton.len());
        for (bone, t) in skeleton.bones.iter().zip(transforms) {
            let body = RigidBodyBuilder::kinematic_position_based().pose(to_rapier(t)).build();
            let handle = world.bodies.insert(body);
            let radius = 0.5 * (bone.radii.0 + bone.radii.1);
            let collider = if bone.length > 2.0 * radius {
                let half = 0.5 * bone.length - radius;
                ColliderBuilder::capsule_y(half, radius).translation(Vector::new(0.0, 0.5 * bone.length, 0.0))
            } else {
                let e = super::anatomy::CARPUS_HALF_EXTENTS_MM;
                ColliderBuilder::cuboid(e[0] * 1e-3, e[1] * 1e-3, e[2] * 1e-3)
            };
            world
                .colliders
                .insert_with_parent(collider.sensor(true).build(), handle, &mut world.bodies);
            handles.push(handle);
        }
        Self { world, handles }
    }

    /// Moves every body to its transform (one per bone) and steps the world once.
    pub fn move_bodies(&mut self, transforms: &[Isometry3<f64>]) {
        for (&h, t) in self.handles.iter().zip(transforms) {
            if let Some(body) = self.world.bodies.get_mut(h) {
                body.set_next_kinematic_position(to_rapier(t));
            }
        }
        self.world.step();
    }

    /// The rapier world (bodies, colliders, the query pipeline's inputs).
    pub fn physics(&self) -> &PhysicsWorld {
        &self.world
    }

    /// The body of every bone, in [`HandSkeleton::bones`] order.
    pub fn handles(&self) -> &[RigidBodyHandle] {
        &self.handles
    }

    /// Current transform of every body, as rapier holds it.
    pub fn body_transforms(&self) -> Vec<Isometry3<f64>> {
        self.handles
            .iter()
            .map(|&h| {
                self.world
                    .bodies
                    .get(h)
                    .map_or(Isometry3::identity(), |b| from_rapier(b.position()))
            })
            .collect()
    }

    /// Velocity of each bone frame's origin (its proximal joint centre), m/s,
    /// as rapier derived it from the last move.
    pub fn body_velocities(&self) -> Vec<Vector3<f64>> {
        self.handles
            .iter()
            .map(|&h| {
                self.world.bodies.get(h).map_or(Vector3::zeros(), |b| {
                    vector3(b.velocity_at_point(b.position().translation))
                })
            })
            .collect()
    }
}
