//! The bones' volumes as signed distance functions: what the soft tissue is
//! kept out of (the body's contact planes and checks measure against them,
//! `body::contact`, `body::checks`; the procedural generator carves the
//! envelope and the muscles with them).

use nalgebra::{Isometry3, Point3, Vector3};

use crate::mesher::{BoxSdf, Ellipsoid, RoundCone, SdfExt, Sphere, union_all};
use crate::skeleton::{HandSkeleton, Segment};

/// Radius of the articular ball at a joint, as a multiple of the distal bone's
/// proximal radius.
pub const JOINT_BALL: f64 = 1.0;

const MM: f64 = 1e-3;

/// The volume of one bone placed at `t` (its world transform): a tapered
/// capsule, or the carpal ellipsoid. A bone that turns at its proximal joint
/// also carries the **articular ball** of that joint: a sphere of radius
/// [`JOINT_BALL`] $r_0$ about the joint centre. Both bones of the joint turn
/// about that centre, so the ball fits either bone in every pose; it fills the
/// groove between the two rounded bone ends (where the articular surfaces and
/// the joint capsule are), so that no soft tissue lies in the joint, where
/// flexion would pinch it between the bones.
pub fn bone_sdf(b: &crate::skeleton::Bone, t: &Isometry3<f64>) -> BoxSdf {
    if b.segment == Segment::Carpus {
        let e = crate::skeleton::anatomy::CARPUS_HALF_EXTENTS_MM.map(|v| v * MM);
        let c = Vector3::from(crate::skeleton::anatomy::CARPUS_CENTRE_MM) * MM;
        Ellipsoid::new((t * Point3::from(c)).coords, Vector3::from(e)).boxed()
    } else {
        let g = crate::skeleton::bone_mesh::JOINT_GAP;
        let (r0, r1) = b.radii;
        let p = |y: f64| (t * Point3::new(0.0, y, 0.0)).coords;
        let shaft = RoundCone::new(p(g + r0 * 0.6), p(b.length - g - r1 * 0.6), r0, r1);
        if b.flexion.is_some() {
            shaft.union(Sphere::new(p(0.0), JOINT_BALL * r0)).boxed()
        } else {
            shaft.boxed()
        }
    }
}

/// A ball (centre, radius) that holds the shape of [`bone_sdf`] posed at `t`,
/// so that the bone's distance from a point `p` is at least
/// $|p - c| - R$ (its round cones and ball are exact distances): the contact
/// search skips the bones farther than that. `None` for the carpus, whose
/// ellipsoid distance is only approximate.
pub fn bone_bounds(b: &crate::skeleton::Bone, t: &Isometry3<f64>) -> Option<(Vector3<f64>, f64)> {
    if b.segment == Segment::Carpus {
        return None;
    }
    let g = crate::skeleton::bone_mesh::JOINT_GAP;
    let (r0, r1) = b.radii;
    let half = 0.5 * b.length;
    let shaft = ((half - (g + r0 * 0.6)).abs() + r0).max((b.length - g - r1 * 0.6 - half).abs() + r1);
    let ball = half + JOINT_BALL * r0;
    Some(((t * Point3::new(0.0, half, 0.0)).coords, shaft.max(ball)))
}

/// The union of all bone volumes at rest (tapered capsules and the carpal
/// ellipsoid; the carpus is never moved, so its axis-aligned ellipsoid stays
/// exact), where the organs are built.
pub fn rest_bones_sdf(sk: &HandSkeleton) -> BoxSdf {
    union_all(bone_sdfs(sk, &sk.rest_transforms()))
}

/// Every bone's [`bone_sdf`] at its transform in `transforms` (hand from
/// bone, the skeleton's order), in the skeleton's order.
pub fn bone_sdfs(sk: &HandSkeleton, transforms: &[Isometry3<f64>]) -> Vec<BoxSdf> {
    sk.bones
        .iter()
        .map(|b| bone_sdf(b, &transforms[b.id.0 as usize]))
        .collect()
}
