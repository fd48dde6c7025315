//! The two math libraries and every conversion between them.
//!
//! nalgebra is the numeric core (meshes, energies, Hessians, the solver, the
//! bone transforms read from rapier). glam is the math at the boundaries: it is
//! rapier's (its poses are a `DQuat` and a `DVec3`) and that of the apps a
//! runtime is embedded in (Bevy), so the frame an app reads
//! ([`crate::runtime::Frame`]) holds glam types: bone transforms as `DAffine3`
//! (f64: a finger's bones are millimetres apart in a scene of metres),
//! surfaces and paths as `Vec3` (f32, what a renderer uploads).

use glam::{DAffine3, DQuat, DVec3, Vec3};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

/// A point or vector in f32 (rounded).
pub fn vec3(v: &Vector3<f64>) -> Vec3 {
    Vec3::new(v.x as f32, v.y as f32, v.z as f32)
}

/// A point or vector in f64.
pub fn dvec3(v: &Vector3<f64>) -> DVec3 {
    DVec3::new(v.x, v.y, v.z)
}

/// A glam f64 vector in nalgebra.
pub fn vector3(v: DVec3) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// A unit quaternion in glam.
pub fn dquat(q: &UnitQuaternion<f64>) -> DQuat {
    let q = q.quaternion();
    DQuat::from_xyzw(q.i, q.j, q.k, q.w)
}

/// A glam quaternion in nalgebra (normalized).
pub fn unit_quaternion(q: DQuat) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(Quaternion::new(q.w, q.x, q.y, q.z))
}

/// A rigid transform as a glam affine map (its rotation matrix and translation).
pub fn daffine3(t: &Isometry3<f64>) -> DAffine3 {
    DAffine3::from_rotation_translation(dquat(&t.rotation), dvec3(&t.translation.vector))
}

/// The rotation of a rigid affine map (`matrix3` a rotation) as a quaternion.
pub fn rotation_of(a: &DAffine3) -> DQuat {
    DQuat::from_mat3(&a.matrix3)
}

/// A rigid glam pose (rotation, translation) in nalgebra.
pub fn isometry3(rotation: DQuat, translation: DVec3) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(translation.x, translation.y, translation.z),
        unit_quaternion(rotation),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rigid_transform_survives_the_round_trips() {
        let t = Isometry3::from_parts(
            Translation3::new(0.01, -0.02, 0.3),
            UnitQuaternion::from_euler_angles(0.3, -1.2, 2.5),
        );
        let a = daffine3(&t);
        let p = Vector3::new(0.004, 0.05, -0.01);
        let moved = a.transform_point3(dvec3(&p));
        assert!((vector3(moved) - (t * nalgebra::Point3::from(p)).coords).norm() < 1e-15);
        let back = isometry3(rotation_of(&a), a.translation);
        assert!(back.rotation.angle_to(&t.rotation) < 1e-12);
        assert!((back.translation.vector - t.translation.vector).norm() == 0.0);
    }
}
