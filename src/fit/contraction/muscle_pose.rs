//! A hand muscle in an example pose, as the contraction fit
//! ([`crate::fit::contraction`]) needs it: zero-rest-length springs from its
//! attachment vertices to where the bones carry them, and a starting guess of
//! its vertex positions.
//!
//! **Attachment vertices** are those of the origin and the insertion of the
//! fiber field ([`crate::fibers::organ_fiber_field`], with the same
//! [`FiberSettings`]: the vertices inside the region balls, or the nearest cap
//! of the muscle where the balls miss it). Each follows one bone: the bone of
//! the ball that holds it, or else of the ball whose surface is nearest. With
//! the bone's rest and posed transforms $T_b^0, T_b$ (forward kinematics of
//! the neutral and of the clamped pose), the target of rest point $X$ is
//! $M_b X$, $M_b = T_b (T_b^0)^{-1}$, and the spring stiffness is
//! $k = $ [`MusclePoseSettings::stiffness`] $\cdot\, \mu \bar h$ (N/m, $\bar h$ the mean
//! edge length), the rule of the hand body's bone ties
//! ([`crate::body::BodySettings::bone_tie`]).
//!
//! **Starting guess**: every vertex blended between the motions of the origin
//! and the insertion bones nearest to it by its Laplace coordinate $u$
//! (0 at the origin, 1 at the insertion): $x_0 = (1 - u) M_o X + u M_i X$
//! (linear blend skinning with the harmonic weight), which puts the attached
//! vertices on their targets.

use nalgebra::{Isometry3, Point3, Vector3};

use crate::body::mean_edge;
use crate::fem::{Attachment, AttachmentSet};
use crate::fibers::field::{FiberField, FiberSettings, organ_region};
use crate::fibers::{FiberError, RegionRole};
use crate::model::Organ;
use crate::model::anatomy::BoneRegion;
use crate::skeleton::{BoneId, HandSkeleton, Pose};

/// Settings of a muscle's attachments in a pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MusclePoseSettings {
    /// Which vertices attach (as for the fiber field). Default:
    /// [`FiberSettings::hand_muscle`].
    pub fiber: FiberSettings,
    /// Spring stiffness as a multiple of $\mu \bar h$ (dimensionless). Default 50.
    pub stiffness: f64,
}

impl Default for MusclePoseSettings {
    fn default() -> Self {
        Self {
            fiber: FiberSettings::hand_muscle(),
            stiffness: 50.0,
        }
    }
}

/// A muscle's attachments in one pose.
#[derive(Clone, Debug)]
pub struct MusclePose {
    /// The springs, origin vertices first (targets in the pose).
    pub attachments: AttachmentSet,
    /// (n_attachments) the vertex and the bone of each spring.
    pub attached: Vec<(usize, BoneId)>,
    /// Springs of the origin (the first ones).
    pub n_origin: usize,
    /// (n_vertices) the starting guess, m.
    pub initial: Vec<Vector3<f64>>,
}

/// The bone of the region holding `p`, else of the region whose ball surface is nearest.
fn region_bone(regions: &[BoneRegion], p: &Vector3<f64>) -> Option<BoneId> {
    regions
        .iter()
        .find(|r| (p - r.centre).norm() <= r.radius)
        .or_else(|| {
            regions
                .iter()
                .min_by(|a, b| ((p - a.centre).norm() - a.radius).total_cmp(&((p - b.centre).norm() - b.radius)))
        })
        .map(|r| r.bone)
}

/// The attachments and the starting guess of muscle `organ` (with its fiber
/// field `fiber`) in `pose` (see the module docs).
pub fn posed_muscle(
    organ: &Organ,
    fiber: &FiberField,
    skeleton: &HandSkeleton,
    pose: &Pose,
    settings: &MusclePoseSettings,
) -> Result<MusclePose, FiberError> {
    let mesh = &organ.mesh;
    let rest = skeleton.rest_transforms();
    let posed = skeleton.forward_kinematics(&pose.clamped().0);
    let motion = |b: BoneId| -> Isometry3<f64> { posed[b.0 as usize] * rest[b.0 as usize].inverse() };
    let carry = |b: BoneId, p: &Vector3<f64>| (motion(b) * Point3::from(*p)).coords;
    let k = settings.stiffness * organ.material.lame.mu * mean_edge(mesh);
    let mut attachments = AttachmentSet::default();
    let mut attached = Vec::new();
    let mut n_origin = 0;
    for (role, regions) in [
        (RegionRole::Origin, &organ.origin),
        (RegionRole::Insertion, &organ.insertion),
    ] {
        let (vertices, _) = organ_region(mesh, regions, role, &settings.fiber)?;
        for v in vertices {
            let p = mesh.vertices[v];
            let bone = region_bone(regions, &p).ok_or(FiberError::EmptyRegion { role })?;
            let att = Attachment::vertex(mesh, v, k, carry(bone, &p)).expect("a mesh vertex and a valid stiffness");
            attachments.attachments.push(att);
            attached.push((v, bone));
        }
        if role == RegionRole::Origin {
            n_origin = attached.len();
        }
    }
    let initial = mesh
        .vertices
        .iter()
        .enumerate()
        .map(|(v, p)| {
            let u = fiber.coordinate[v].clamp(0.0, 1.0);
            match (region_bone(&organ.origin, p), region_bone(&organ.insertion, p)) {
                (Some(o), Some(i)) => carry(o, p) * (1.0 - u) + carry(i, p) * u,
                _ => *p,
            }
        })
        .collect();
    Ok(MusclePose {
        attachments,
        attached,
        n_origin,
        initial,
    })
}
