//! Rigid objects in the hand's world: rapier bodies with a collider each,
//! fixed, moved by a script (kinematic) or moved by rapier under gravity and
//! the skin's push (dynamic). The skin is in contact with them
//! ([`crate::body::object_contact`]); each frame reports what the skin does
//! to every object ([`ObjectFrame`]).
//!
//! A step with objects, inside [`super::Runtime::step`]:
//! 1. each kinematic object is placed at its script's pose at the clock
//!    (keyframes, linear in position, spherical in rotation);
//! 2. the skin's contact planes are placed against every object's collider
//!    and the tissue is solved with them;
//! 3. the skin's force and torque on each object are summed from the pressed
//!    contact springs; a dynamic object gets them as an external force and
//!    rapier steps the world by one frame (gravity −9.81 m/s² along the
//!    world's `gravity` direction, [`ObjectSettings`]), in sub-steps.
//!
//! The coupling of a dynamic object is explicit (the skin's force of the
//! frame's solve drives the object's next step), which is stable while the
//! object is heavy against the skin's contact stiffness over a sub-step;
//! the sub-steps ([`ObjectSettings::substeps`]) keep it so for objects of a
//! few tens of grams.

use glam::{DAffine3, DVec3, Vec3};
use nalgebra::{Isometry3, Translation3, Vector3};
use rapier3d_f64::parry::shape::{SharedShape, TriMeshFlags};
use rapier3d_f64::prelude::*;

use crate::math::{daffine3, dvec3, vec3, vector3};
use crate::skeleton::articulation::{from_rapier, to_rapier};

/// The shape of an object, in its own frame, m.
#[derive(Clone, Debug, PartialEq)]
pub enum ObjectShape {
    /// A ball about the origin.
    Ball {
        /// Radius, m.
        radius: f64,
    },
    /// A box about the origin.
    Cuboid {
        /// Half the edge lengths along x, y, z, m.
        half_extents: [f64; 3],
    },
    /// A cylinder along the local y axis, centred on the origin.
    Cylinder {
        /// Radius, m.
        radius: f64,
        /// Half its height, m.
        half_height: f64,
    },
    /// A capsule along the local y axis, centred on the origin.
    Capsule {
        /// Radius, m.
        radius: f64,
        /// Half the length of its axis segment, m.
        half_height: f64,
    },
    /// A closed, outward-oriented triangle mesh.
    TriMesh {
        /// Vertices, m.
        vertices: Vec<[f64; 3]>,
        /// Triangles (counter-clockwise seen from outside).
        triangles: Vec<[u32; 3]>,
    },
}

/// How an object moves.
#[derive(Clone, Debug, PartialEq)]
pub enum ObjectMotion {
    /// It stays where it was put.
    Fixed,
    /// It follows keyframes `(time s, pose)`, ascending in time, held before
    /// the first and after the last.
    Kinematic(Vec<(f64, Isometry3<f64>)>),
    /// rapier moves it under gravity and the skin's push.
    Dynamic {
        /// Density, kg/m³.
        density: f64,
    },
}

/// A rigid object to put in the world.
#[derive(Clone, Debug, PartialEq)]
pub struct Object {
    /// Its name (the entity path of a recording: `objects/<name>`).
    pub name: String,
    /// Its shape.
    pub shape: ObjectShape,
    /// Its pose at time 0, hand frame (for a kinematic object, the first
    /// keyframe's is used).
    pub pose: Isometry3<f64>,
    /// How it moves.
    pub motion: ObjectMotion,
}

/// An object that cannot be built.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[error("object '{name}': {problem}")]
pub struct ObjectError {
    /// The object's name.
    pub name: String,
    /// What is wrong.
    pub problem: String,
}

/// Settings of the world the objects live in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectSettings {
    /// Gravity, m/s², hand frame. Default `(0, 0, 0)`: the hand frame has no
    /// up; a scene says where gravity points.
    pub gravity: [f64; 3],
    /// rapier sub-steps per frame for dynamic objects. Default 20.
    pub substeps: usize,
}

impl Default for ObjectSettings {
    fn default() -> Self {
        Self {
            gravity: [0.0; 3],
            substeps: 20,
        }
    }
}

impl Object {
    /// Checks the numbers: positive finite sizes and density, finite poses,
    /// keyframes ascending, a mesh with triangles whose indices exist.
    pub fn validate(&self) -> Result<(), ObjectError> {
        let bad = |problem: String| ObjectError {
            name: self.name.clone(),
            problem,
        };
        let positive = |what: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(bad(format!("{what} must be positive and finite, found {v}")))
            }
        };
        if self.name.is_empty() || self.name.contains('/') {
            return Err(bad("the name must be non-empty and without '/'".into()));
        }
        match &self.shape {
            ObjectShape::Ball { radius } => positive("radius", *radius)?,
            ObjectShape::Cuboid { half_extents } => {
                for h in half_extents {
                    positive("half extent", *h)?;
                }
            }
            ObjectShape::Cylinder { radius, half_height } | ObjectShape::Capsule { radius, half_height } => {
                positive("radius", *radius)?;
                positive("half height", *half_height)?;
            }
            ObjectShape::TriMesh { vertices, triangles } => {
                if triangles.is_empty() {
                    return Err(bad("the mesh has no triangles".into()));
                }
                if let Some(v) = vertices.iter().position(|v| v.iter().any(|c| !c.is_finite())) {
                    return Err(bad(format!("mesh vertex {v} is not finite")));
                }
                if let Some(t) = triangles
                    .iter()
                    .position(|t| t.iter().any(|&i| i as usize >= vertices.len()))
                {
                    return Err(bad(format!(
                        "mesh triangle {t} names a vertex beyond the {} vertices",
                        vertices.len()
                    )));
                }
            }
        }
        let finite_pose = |p: &Isometry3<f64>| {
            p.translation.vector.iter().all(|v| v.is_finite()) && p.rotation.coords.iter().all(|v| v.is_finite())
        };
        if !finite_pose(&self.pose) {
            return Err(bad("the pose is not finite".into()));
        }
        match &self.motion {
            ObjectMotion::Fixed => {}
            ObjectMotion::Kinematic(keys) => {
                if keys.is_empty() {
                    return Err(bad("a kinematic object needs at least one keyframe".into()));
                }
                if let Some(k) = keys.iter().position(|(t, p)| !t.is_finite() || !finite_pose(p)) {
                    return Err(bad(format!("keyframe {k} is not finite")));
                }
                if let Some(k) = keys.windows(2).position(|w| w[1].0 <= w[0].0) {
                    return Err(bad(format!("keyframe {} is not later than keyframe {k}", k + 1)));
                }
            }
            ObjectMotion::Dynamic { density } => positive("density", *density)?,
        }
        Ok(())
    }

    /// The collider's shape.
    pub fn collider_shape(&self) -> Result<SharedShape, ObjectError> {
        self.validate()?;
        Ok(match &self.shape {
            ObjectShape::Ball { radius } => SharedShape::ball(*radius),
            ObjectShape::Cuboid { half_extents: h } => SharedShape::cuboid(h[0], h[1], h[2]),
            ObjectShape::Cylinder { radius, half_height } => SharedShape::cylinder(*half_height, *radius),
            ObjectShape::Capsule { radius, half_height } => SharedShape::capsule_y(*half_height, *radius),
            ObjectShape::TriMesh { vertices, triangles } => {
                let v = vertices.iter().map(|p| Vector::new(p[0], p[1], p[2])).collect();
                SharedShape::trimesh_with_flags(v, triangles.clone(), TriMeshFlags::ORIENTED).map_err(|e| {
                    ObjectError {
                        name: self.name.clone(),
                        problem: format!("the mesh is not usable: {e}"),
                    }
                })?
            }
        })
    }

    /// The pose of a kinematic object at `time` (others: `None`).
    pub fn scripted_pose(&self, time: f64) -> Option<Isometry3<f64>> {
        let ObjectMotion::Kinematic(keys) = &self.motion else {
            return None;
        };
        let first = keys.first()?;
        if time <= first.0 {
            return Some(first.1);
        }
        let after = keys.iter().position(|(t, _)| *t > time);
        let Some(k) = after else {
            return keys.last().map(|k| k.1);
        };
        let ((t0, a), (t1, b)) = (keys[k - 1], keys[k]);
        let u = (time - t0) / (t1 - t0);
        let translation = a.translation.vector.lerp(&b.translation.vector, u);
        let rotation = a.rotation.slerp(&b.rotation, u);
        Some(Isometry3::from_parts(Translation3::from(translation), rotation))
    }
}

/// One object's part of a frame.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectFrame {
    /// World from object.
    pub pose: DAffine3,
    /// The skin's force on the object, N.
    pub force: DVec3,
    /// Its torque about the object's origin, N m.
    pub torque: DVec3,
    /// The sum of the pressed skin points' force magnitudes, N (the
    /// grip's normal force; a wrap grasp's net force cancels).
    pub normal_force: f64,
    /// The skin points pressed against it, m.
    pub contact_points: Vec<Vec3>,
    /// The pressed points' share of the skin's area, m².
    pub contact_area: f64,
    /// The deepest skin point inside the object, m.
    pub max_depth: f64,
}

/// A drawable triangulation of `shape` (its own frame), f32.
pub fn shape_mesh(shape: &ObjectShape) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    use rapier3d_f64::parry::shape::{Ball, Capsule, Cuboid, Cylinder};
    const SUBDIVISIONS: u32 = 32;
    let (v, t): (Vec<Vector>, Vec<[u32; 3]>) = match shape {
        ObjectShape::Ball { radius } => Ball::new(*radius).to_trimesh(SUBDIVISIONS, SUBDIVISIONS / 2),
        ObjectShape::Cuboid { half_extents: h } => Cuboid::new(Vector::new(h[0], h[1], h[2])).to_trimesh(),
        ObjectShape::Cylinder { radius, half_height } => Cylinder::new(*half_height, *radius).to_trimesh(SUBDIVISIONS),
        ObjectShape::Capsule { radius, half_height } => {
            Capsule::new_y(*half_height, *radius).to_trimesh(SUBDIVISIONS, SUBDIVISIONS / 2)
        }
        ObjectShape::TriMesh { vertices, triangles } => (
            vertices.iter().map(|p| Vector::new(p[0], p[1], p[2])).collect(),
            triangles.clone(),
        ),
    };
    (v.iter().map(|p| vec3(&vector3(*p))).collect(), t)
}

/// The objects in the world: their rapier bodies and what they are.
#[derive(Debug, Default)]
pub(super) struct Objects {
    pub objects: Vec<Object>,
    pub handles: Vec<RigidBodyHandle>,
    pub shapes: Vec<SharedShape>,
}

impl Objects {
    /// Puts `object` in `world`.
    pub fn insert(&mut self, world: &mut PhysicsWorld, object: Object) -> Result<usize, ObjectError> {
        let shape = object.collider_shape()?;
        if self.objects.iter().any(|o| o.name == object.name) {
            return Err(ObjectError {
                name: object.name,
                problem: "another object has this name".into(),
            });
        }
        let pose = object.scripted_pose(0.0).unwrap_or(object.pose);
        let body = match object.motion {
            ObjectMotion::Fixed => RigidBodyBuilder::fixed(),
            ObjectMotion::Kinematic(_) => RigidBodyBuilder::kinematic_position_based(),
            ObjectMotion::Dynamic { .. } => RigidBodyBuilder::dynamic().can_sleep(false),
        }
        .pose(to_rapier(&pose))
        .build();
        let handle = world.bodies.insert(body);
        let density = match object.motion {
            ObjectMotion::Dynamic { density } => density,
            _ => 1000.0,
        };
        let collider = ColliderBuilder::new(shape.clone()).density(density).build();
        world.colliders.insert_with_parent(collider, handle, &mut world.bodies);
        self.objects.push(object);
        self.handles.push(handle);
        self.shapes.push(shape);
        Ok(self.objects.len() - 1)
    }

    /// Moves the kinematic objects to their scripts' poses at `time`.
    pub fn script(&self, world: &mut PhysicsWorld, time: f64) {
        for (o, &h) in self.objects.iter().zip(&self.handles) {
            if let (Some(pose), Some(body)) = (o.scripted_pose(time), world.bodies.get_mut(h)) {
                body.set_position(to_rapier(&pose), true);
            }
        }
        world
            .bodies
            .propagate_modified_body_positions_to_colliders(&mut world.colliders);
    }

    /// The pose of every object now.
    pub fn poses(&self, world: &PhysicsWorld) -> Vec<Isometry3<f64>> {
        self.handles
            .iter()
            .map(|&h| {
                world
                    .bodies
                    .get(h)
                    .map_or(Isometry3::identity(), |b| from_rapier(b.position()))
            })
            .collect()
    }

    /// Applies the skin's `forces` and `torques` to the dynamic objects and
    /// steps the world by `dt` in `settings.substeps` steps.
    pub fn step_dynamic(
        &self,
        world: &mut PhysicsWorld,
        forces: &[(Vector3<f64>, Vector3<f64>)],
        dt: f64,
        settings: &ObjectSettings,
    ) {
        let dynamic = self
            .objects
            .iter()
            .any(|o| matches!(o.motion, ObjectMotion::Dynamic { .. }));
        if !dynamic {
            return;
        }
        for ((o, &h), (f, torque)) in self.objects.iter().zip(&self.handles).zip(forces) {
            let (ObjectMotion::Dynamic { .. }, Some(body)) = (&o.motion, world.bodies.get_mut(h)) else {
                continue;
            };
            body.reset_forces(false);
            body.reset_torques(false);
            // the torque is about the object's origin; rapier's force acts at the centre of mass
            let com = vector3(body.center_of_mass());
            let origin = body.position().translation;
            let about_com = torque + (vector3(origin) - com).cross(f);
            body.add_force(dvec3(f), true);
            body.add_torque(dvec3(&about_com), true);
        }
        let n = settings.substeps.max(1);
        world.gravity = Vector::new(settings.gravity[0], settings.gravity[1], settings.gravity[2]);
        world.integration_parameters.dt = dt / n as f64;
        for _ in 0..n {
            world.step();
        }
    }
}

/// A frame's object part from the contact reports.
pub(super) fn object_frames(
    poses: &[Isometry3<f64>],
    reports: &[crate::body::object_contact::ObjectContactReport],
) -> Vec<ObjectFrame> {
    poses
        .iter()
        .zip(reports)
        .map(|(p, r)| ObjectFrame {
            pose: daffine3(p),
            force: dvec3(&r.force),
            torque: dvec3(&r.torque),
            normal_force: r.normal_force,
            contact_points: r.points.iter().map(vec3).collect(),
            contact_area: r.area,
            max_depth: r.max_depth,
        })
        .collect()
}
