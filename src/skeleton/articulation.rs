//! The skeleton as a rapier multibody in reduced coordinates: the one
//! forward kinematics of the runtime.
//!
//! **Links and joints.** Every bone is a rapier rigid body and a link of one
//! multibody rooted at the carpus (a fixed body at the hand frame's origin).
//! A bone's joint to its parent is a rapier multibody joint whose
//! coordinates are the pose's angles:
//! - one flexion DoF: a revolute joint about the bone's local x, anchored at
//!   the bone's neutral offset $O_b$ in the parent
//!   (`local_frame1` $= O_b$, `local_frame2` $= I$), so the bone's world
//!   transform is $T_{parent}\,O_b\,R_x(\theta)$;
//! - flexion and abduction (finger MCP, thumb CMC): rapier's multibody
//!   joints take 0, 1 or 3 free rotations, not 2 (its `MultibodyJoint`
//!   integrates two with `todo!()`), so the joint is two revolute joints in
//!   series through a massless link: abduction about $s\,z$ (`local_frame1`
//!   $= O_b Q_s$, `local_frame2` $= Q_s$, $Q_s$ turning x onto $s\,z$), then
//!   flexion about x. The product is $T_{parent}\,O_b\,R_z(s\,\phi)\,R_x(\theta)$,
//!   the joint of [`super::kinematics`];
//! - no DoF (the metacarpals on the carpus): a fixed joint at $O_b$.
//!
//! Each distal phalanx carries one more massless link fixed at its tip
//! ($+y$ by the bone's length): the fingertip, the point inverse kinematics
//! targets ([`super::ik`]).
//!
//! The joints are kinematic (`insert_kinematic`: rapier's dynamics never
//! changes their coordinates) and carry the pose's joint limits. Posing sets
//! each joint's coordinate ([`MultibodyJoint::apply_displacement`] by the
//! difference, exact for a single rotation), runs rapier's
//! `Multibody::forward_kinematics` and writes the link poses to the rigid
//! bodies. The transform a caller reads is the link's `local_to_world`.
//! [`super::HandSkeleton::forward_kinematics_reference`] composes the same
//! product directly in nalgebra; it is the test oracle (the two agree to
//! 1e-15).

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use rapier3d_f64::math::Jacobian;
use rapier3d_f64::prelude::*;

use super::kinematics::{Bone, HandSkeleton, Segment};
use super::pose::{Dof, N_DOFS, Pose};
use crate::math::{dquat, dvec3, isometry3, vector3};

/// Density of the bone colliders, kg/m³ (cortical and cancellous bone
/// together, about 1.9 g/cm³): gives the links a plausible mass for an app
/// that steps the world.
const BONE_DENSITY: f64 = 1900.0;
/// Mass of the massless links (abduction stage, fingertip), kg: rapier's
/// dynamic bodies want a positive one.
const LINK_MASS: f64 = 1e-6;
/// Principal inertia of those links, kg m².
const LINK_INERTIA: f64 = 1e-12;

/// The hand's bones as one rapier multibody (module docs). It holds handles
/// into the rigid-body and multibody-joint sets it was built in.
#[derive(Clone, Debug)]
pub struct Articulation {
    /// (n_bones) the rigid body of every bone.
    bodies: Vec<RigidBodyHandle>,
    /// (n_bones) every bone's multibody and link there (`None`: a root
    /// without children, a body of its own).
    links: Vec<Option<MultibodyLinkId>>,
    /// Per DoF: the link whose single revolute joint it is, if the skeleton
    /// has that DoF.
    dofs: [Option<MultibodyLinkId>; N_DOFS],
    /// (n_bones) the fingertip link fixed at the tip of a distal phalanx.
    tips: Vec<Option<MultibodyLinkId>>,
}

/// The rapier pose of an isometry.
pub(crate) fn to_rapier(t: &Isometry3<f64>) -> rapier3d_f64::math::Pose {
    rapier3d_f64::math::Pose::from_parts(dvec3(&t.translation.vector), dquat(&t.rotation))
}

/// An isometry of a rapier pose.
pub(crate) fn from_rapier(p: &rapier3d_f64::math::Pose) -> Isometry3<f64> {
    isometry3(p.rotation, p.translation)
}

fn massless_link(pose: &Isometry3<f64>) -> RigidBody {
    RigidBodyBuilder::dynamic()
        .pose(to_rapier(pose))
        .additional_mass_properties(MassProperties::new(
            Vector::ZERO,
            LINK_MASS,
            Vector::splat(LINK_INERTIA),
        ))
        .build()
}

fn revolute_x(frame1: &Isometry3<f64>, frame2: &Isometry3<f64>, dof: Dof) -> GenericJoint {
    let (lo, hi) = dof.limits();
    GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
        .local_frame1(to_rapier(frame1))
        .local_frame2(to_rapier(frame2))
        .limits(JointAxis::AngX, [lo, hi])
        .contacts_enabled(false)
        .build()
}

fn fixed(frame1: &Isometry3<f64>) -> GenericJoint {
    GenericJointBuilder::new(JointAxesMask::LOCKED_FIXED_AXES)
        .local_frame1(to_rapier(frame1))
        .contacts_enabled(false)
        .build()
}

/// $Q_s$: the rotation that turns the local x axis onto $s\,z$.
fn x_onto_z(sign: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -sign.signum() * std::f64::consts::FRAC_PI_2)
}

/// The bone's collider: a capsule along its axis, the carpus a box;
/// sensors, so the bones never collide with each other.
fn bone_collider(bone: &Bone) -> Collider {
    let radius = 0.5 * (bone.radii.0 + bone.radii.1);
    let shape = if bone.segment != Segment::Carpus && bone.length > 2.0 * radius {
        let half = 0.5 * bone.length - radius;
        ColliderBuilder::capsule_y(half, radius).translation(Vector::new(0.0, 0.5 * bone.length, 0.0))
    } else {
        let e = super::anatomy::CARPUS_HALF_EXTENTS_MM;
        let c = super::anatomy::CARPUS_CENTRE_MM;
        ColliderBuilder::cuboid(e[0] * 1e-3, e[1] * 1e-3, e[2] * 1e-3).translation(Vector::new(
            c[0] * 1e-3,
            c[1] * 1e-3,
            c[2] * 1e-3,
        ))
    };
    shape.sensor(true).density(BONE_DENSITY).build()
}

impl Articulation {
    /// Builds the multibody of `skeleton` in `bodies` and `joints`, in the
    /// neutral pose, and, with `colliders`, a sensor collider on every bone.
    ///
    /// `skeleton` lists parents before children (as [`HandSkeleton`]
    /// guarantees when built or loaded); every child is a fresh body, so
    /// rapier accepts every joint.
    pub fn build(
        skeleton: &HandSkeleton,
        bodies: &mut RigidBodySet,
        joints: &mut MultibodyJointSet,
        mut colliders: Option<&mut ColliderSet>,
    ) -> Self {
        let rest = skeleton.rest_transforms();
        let mut handles: Vec<RigidBodyHandle> = Vec::with_capacity(skeleton.len());
        let mut dof_bodies: Vec<(Dof, RigidBodyHandle)> = Vec::new();
        let mut tip_bodies: Vec<(usize, RigidBodyHandle)> = Vec::new();
        let insert = |joints: &mut MultibodyJointSet, parent, child, joint: GenericJoint| {
            let inserted = joints.insert_kinematic(parent, child, joint, false);
            debug_assert!(inserted.is_some(), "a fresh child body always takes its joint");
        };
        for (b, bone) in skeleton.bones.iter().enumerate() {
            let builder = match bone.parent {
                None => RigidBodyBuilder::fixed(),
                Some(_) => RigidBodyBuilder::dynamic(),
            };
            let handle = bodies.insert(builder.pose(to_rapier(&rest[b])).build());
            if let Some(colliders) = colliders.as_deref_mut() {
                colliders.insert_with_parent(bone_collider(bone), handle, bodies);
            }
            if let Some(parent) = bone.parent {
                let parent_handle = handles[parent.0 as usize];
                let parent_pose = rest[parent.0 as usize];
                match (bone.abduction, bone.flexion) {
                    (Some((abduction, sign)), flexion) => {
                        let q = Isometry3::from_parts(Default::default(), x_onto_z(sign));
                        let stage = bodies.insert(massless_link(&(parent_pose * bone.offset)));
                        insert(
                            joints,
                            parent_handle,
                            stage,
                            revolute_x(&(bone.offset * q), &q, abduction),
                        );
                        dof_bodies.push((abduction, stage));
                        let second = match flexion {
                            Some(f) => {
                                dof_bodies.push((f, handle));
                                revolute_x(&Isometry3::identity(), &Isometry3::identity(), f)
                            }
                            None => fixed(&Isometry3::identity()),
                        };
                        insert(joints, stage, handle, second);
                    }
                    (None, Some(f)) => {
                        insert(
                            joints,
                            parent_handle,
                            handle,
                            revolute_x(&bone.offset, &Isometry3::identity(), f),
                        );
                        dof_bodies.push((f, handle));
                    }
                    (None, None) => insert(joints, parent_handle, handle, fixed(&bone.offset)),
                }
            }
            if bone.segment == Segment::Distal {
                let at_tip = Isometry3::translation(0.0, bone.length, 0.0);
                let tip = bodies.insert(massless_link(&(rest[b] * at_tip)));
                insert(joints, handle, tip, fixed(&at_tip));
                tip_bodies.push((b, tip));
            }
            handles.push(handle);
        }
        let link_of = |h: RigidBodyHandle| joints.rigid_body_link(h).copied();
        let links = handles.iter().map(|&h| link_of(h)).collect();
        let mut dofs = [None; N_DOFS];
        for (dof, h) in dof_bodies {
            dofs[dof.index()] = link_of(h);
        }
        let mut tips = vec![None; handles.len()];
        for (b, h) in tip_bodies {
            tips[b] = link_of(h);
        }
        Self {
            bodies: handles,
            links,
            dofs,
            tips,
        }
    }

    /// The rigid body of every bone, in [`HandSkeleton::bones`] order.
    pub fn bodies(&self) -> &[RigidBodyHandle] {
        &self.bodies
    }

    /// The multibody and link of `bone` (`None`: a lone root body).
    pub fn link(&self, bone: usize) -> Option<MultibodyLinkId> {
        self.links.get(bone).copied().flatten()
    }

    /// The fingertip link of `bone` (a distal phalanx), if it has one.
    pub fn tip_link(&self, bone: usize) -> Option<MultibodyLinkId> {
        self.tips.get(bone).copied().flatten()
    }

    /// The multibody link of `dof`, if the skeleton has that DoF.
    pub fn dof_link(&self, dof: Dof) -> Option<MultibodyLinkId> {
        self.dofs[dof.index()]
    }

    /// Sets every joint coordinate to `pose` (used as given: clamp first),
    /// runs rapier's forward kinematics and moves the rigid bodies there.
    pub fn set_pose(&self, pose: &Pose, bodies: &mut RigidBodySet, joints: &mut MultibodyJointSet) {
        for dof in Dof::ALL {
            let Some(id) = self.dofs[dof.index()] else { continue };
            if let Some(link) = joints.get_multibody_mut(id.multibody).and_then(|m| m.link_mut(id.id)) {
                let now = link.joint.coords()[ANG_X_COORD];
                link.joint.apply_displacement(&[pose.get(dof) - now]);
            }
        }
        let mut roots: Vec<MultibodyIndex> = Vec::with_capacity(1);
        for id in self.links.iter().flatten() {
            if !roots.contains(&id.multibody) {
                roots.push(id.multibody);
            }
        }
        for mb in roots {
            if let Some(multibody) = joints.get_multibody_mut(mb) {
                multibody.forward_kinematics(bodies, false);
                multibody.update_rigid_bodies(bodies, true);
            }
        }
    }

    /// The current joint coordinate of every DoF the skeleton has (radians;
    /// the others 0).
    pub fn coordinates(&self, joints: &MultibodyJointSet) -> Pose {
        let mut pose = Pose::default();
        for dof in Dof::ALL {
            let link = self.dofs[dof.index()].and_then(|id| joints.get_multibody(id.multibody)?.link(id.id));
            if let Some(link) = link {
                pose.set(dof, link.joint.coords()[ANG_X_COORD]);
            }
        }
        pose
    }

    /// The world (hand-frame) transform of every bone as rapier's links hold
    /// it after the last [`Articulation::set_pose`].
    pub fn transforms(&self, joints: &MultibodyJointSet, bodies: &RigidBodySet) -> Vec<Isometry3<f64>> {
        self.bodies
            .iter()
            .zip(&self.links)
            .map(|(&h, id)| {
                let link = id.and_then(|id| joints.get_multibody(id.multibody)?.link(id.id));
                match link {
                    Some(l) => from_rapier(l.local_to_world()),
                    None => bodies
                        .get(h)
                        .map_or(Isometry3::identity(), |r| from_rapier(r.position())),
                }
            })
            .collect()
    }

    /// The fingertip of `bone` at the current coordinates plus
    /// `displacement` (generalized, in the multibody's DoF order), and, with
    /// `jacobian`, its 6 × n Jacobian (rapier's
    /// `Multibody::forward_kinematics_single_link`).
    pub(crate) fn tip_position(
        &self,
        bone: usize,
        joints: &MultibodyJointSet,
        bodies: &RigidBodySet,
        displacement: Option<&[f64]>,
        jacobian: Option<&mut Jacobian<f64>>,
    ) -> Option<Vector3<f64>> {
        let id = self.tip_link(bone)?;
        let mb = joints.get_multibody(id.multibody)?;
        let pose = mb.forward_kinematics_single_link(bodies, id.id, displacement, jacobian);
        Some(vector3(pose.translation))
    }
}

/// Index of the angular-x coordinate in a joint's spatial coordinates (the
/// revolute axis of every joint here).
const ANG_X_COORD: usize = 3;
