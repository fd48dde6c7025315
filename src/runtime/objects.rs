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
//!    contact springs;
//! 4. with a dynamic object, the frame's time is split into
//!    [`ObjectSettings::coupling`] rounds: in each, the dynamic objects get
//!    the skin's last force and torque as external forces, rapier steps the
//!    world through the round (gravity [`ObjectSettings::gravity`], rapier's
//!    own contacts between the objects, in [`ObjectSettings::substeps`]
//!    steps), and the tissue is solved again against the moved objects.
//!
//! Within a round the skin's force is taken as linear in the object's
//! motion, $f(v) = f_0 - h K v$ over the round of length $h$, with $K$ the
//! skin's contact stiffness against the object (the secant of the last two
//! rounds' force against the object's motion), and the object's velocity
//! implicit in it: $(m + h^2 K)\,v_1 = m v_0 + h (f_0 + m g)$. An explicit
//! force (constant through the round) bounces a light object off the stiff
//! contact and gains energy each bounce: a 23 g ball dropped 1 mm onto the
//! palm left at 4 N and flew 0.2 m. The quasistatic skin does not
//! dissipate, so the dynamic objects also carry rapier's damping
//! ([`ObjectSettings::damping`]).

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
    /// Coupling rounds per frame with a dynamic object: the frame's time is
    /// split into this many intervals; in each, rapier moves the dynamic
    /// objects under the skin's last force and the tissue is solved again
    /// against them. Default 4.
    pub coupling: usize,
    /// rapier steps per coupling round. Default 5.
    pub substeps: usize,
    /// Linear and angular damping of the dynamic objects, 1/s (rapier's):
    /// the quasistatic skin stores the energy of a bounce without losing
    /// any, and this is what dissipates it. Default 5.
    pub damping: f64,
}

impl Default for ObjectSettings {
    fn default() -> Self {
        Self {
            gravity: [0.0; 3],
            coupling: 4,
            substeps: 5,
            damping: 5.0,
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

/// The objects: their rapier world, their bodies and what they are.
///
/// The objects have a rapier world of their own, beside the skeleton's:
/// rapier's pipeline does not step a multibody whose joints are all
/// kinematic and never stepped (its augmented mass is never built), and the
/// bones touch the objects only through the skin.
pub(super) struct Objects {
    pub world: PhysicsWorld,
    pub objects: Vec<Object>,
    pub handles: Vec<RigidBodyHandle>,
    pub shapes: Vec<SharedShape>,
    /// Per object: the skin's contact stiffness against it, N/m (the
    /// secant of the last rounds, [`INITIAL_STIFFNESS`] at first).
    stiffness: Vec<f64>,
    /// Per object: its centre of mass and the skin's force on it at the last round.
    last: Vec<Option<(Vector3<f64>, Vector3<f64>)>>,
}

/// The skin's contact stiffness against a dynamic object before the
/// rounds have measured it, N/m (a fingertip pad pressed 1–3 mm: about
/// 1 N/mm).
const INITIAL_STIFFNESS: f64 = 1000.0;
/// The range the measured stiffness is kept in, N/m.
const MIN_STIFFNESS: f64 = 50.0;
const MAX_STIFFNESS: f64 = 1e6;

impl Default for Objects {
    fn default() -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::ZERO;
        Self {
            world,
            objects: Vec::new(),
            handles: Vec::new(),
            shapes: Vec::new(),
            stiffness: Vec::new(),
            last: Vec::new(),
        }
    }
}

impl std::fmt::Debug for Objects {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Objects")
            .field("objects", &self.objects)
            .finish_non_exhaustive()
    }
}

impl Objects {
    /// Puts `object` in `world`.
    pub fn insert(&mut self, object: Object, damping: f64) -> Result<usize, ObjectError> {
        let world = &mut self.world;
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
            ObjectMotion::Dynamic { .. } => RigidBodyBuilder::dynamic()
                .can_sleep(false)
                .linear_damping(damping)
                .angular_damping(damping),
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
        self.stiffness.push(INITIAL_STIFFNESS);
        self.last.push(None);
        Ok(self.objects.len() - 1)
    }

    /// Moves the kinematic objects to their scripts' poses at `time`.
    pub fn script(&mut self, time: f64) {
        let world = &mut self.world;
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
    pub fn poses(&self) -> Vec<Isometry3<f64>> {
        let world = &self.world;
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

    /// The objects' shapes at `poses`, as the skin's contact takes them.
    pub fn contact_objects(&self, poses: &[Isometry3<f64>]) -> Vec<crate::body::ContactObject> {
        self.shapes
            .iter()
            .zip(poses)
            .map(|(shape, pose)| crate::body::ContactObject {
                shape: shape.clone(),
                pose: *pose,
            })
            .collect()
    }

    /// Whether any object is dynamic.
    pub fn any_dynamic(&self) -> bool {
        self.objects
            .iter()
            .any(|o| matches!(o.motion, ObjectMotion::Dynamic { .. }))
    }

    /// Applies the skin's `forces` and `torques` to the dynamic objects and
    /// steps the world by `dt` in `settings.substeps` steps.
    pub fn step_dynamic(&mut self, forces: &[(Vector3<f64>, Vector3<f64>)], dt: f64, settings: &ObjectSettings) {
        if !self.any_dynamic() {
            return;
        }
        let world = &mut self.world;
        let gravity = Vector3::from(settings.gravity);
        for (i, ((o, &h), (f, torque))) in self.objects.iter().zip(&self.handles).zip(forces).enumerate() {
            let (ObjectMotion::Dynamic { .. }, Some(body)) = (&o.motion, world.bodies.get_mut(h)) else {
                continue;
            };
            let com = vector3(body.center_of_mass());
            // the skin's stiffness against this object: the secant of the
            // last two rounds' force against the centre's motion
            if let Some((p0, f0)) = self.last[i] {
                let dp = com - p0;
                if dp.norm() > 1e-9 && f.norm() > 0.0 && f0.norm() > 0.0 {
                    let secant = -(f - f0).dot(&dp) / dp.norm_squared();
                    if secant.is_finite() && secant > 0.0 {
                        self.stiffness[i] = secant.clamp(MIN_STIFFNESS, MAX_STIFFNESS);
                    }
                }
            }
            self.last[i] = Some((com, *f));
            // implicit in the skin's stiffness K (module docs):
            // (m + dt² K) v₁ = m v₀ + dt (f + m g); the skin's force applied
            // is f − dt K v₁
            let m = body.mass();
            let k = if f.norm() > 0.0 { self.stiffness[i] } else { 0.0 };
            let v0 = vector3(body.linvel());
            let v1 = (v0 * m + (f + gravity * m) * dt) / (m + dt * dt * k);
            let applied = f - v1 * (dt * k);
            body.reset_forces(false);
            body.reset_torques(false);
            // the torque is about the object's origin; rapier's force acts at the centre of mass
            let origin = body.position().translation;
            let about_com = torque + (vector3(origin) - com).cross(f);
            body.add_force(dvec3(&applied), true);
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
