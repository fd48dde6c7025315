//! Contact of the soft tissue with the bones: no tissue passes through bone.
//!
//! Every envelope, muscle and tendon vertex that is not tied to a bone
//! carries a unilateral contact spring ([`crate::fem::Attachment::contact`]).
//! Tendons need it too: under tension in a flexed finger a tendon takes the
//! chord across the joint, and its soft sheath springs alone let the palmar
//! tendons of the level-0 fist cut 2.4 mm into the middle phalanges (0.5 mm
//! with contact), and the opposed thumb metacarpal sweep 4 mm into the index
//! flexor tendon (0.9 mm with contact). A vertex within
//! [`super::BodySettings::contact_margin`] of a posed bone (its bone SDF $d$,
//! the bones including the articular balls of [`bone_sdf`](crate::model::bone_shape::bone_sdf)) gets the bone's
//! tangent plane $\delta_v$ below the closest surface point,
//! $t = x - (d + \delta_v)\,\nabla d$, $n = \nabla d$, with
//! $\delta_v = \max(\delta, d^{rest}_v)$: [`super::BodySettings::contact_depth`]
//! $\delta$, or deeper for a vertex that lies $d^{rest}_v$ inside the bones
//! at rest (the organ meshes and the bone capsules approximate the same
//! surfaces differently), so that the rest shape is an equilibrium; and
//! the stiffness $k = c\,\mu\,\bar h$ of its organ; the spring pushes it out
//! of the half-space behind that plane and leaves it free in front. Other
//! vertices' contact springs are switched off (stiffness 0). The planes are
//! placed in [`super::HandBody::move_bones`], again after each of the first
//! [`super::BodySettings::refresh_steps`] Newton steps of
//! [`super::HandBody::solve`], which linearizes the curved bone surface where
//! the tissue is, not where it was a frame ago, and once more where the
//! tissue ended ([`super::BodySettings::contact_rounds`]).
//!
//! On the level-0 fist (`cargo run --release --example pose_hand -- 15 0
//! fist` prints the deepest vertices; `HANDSIM_CONTACT=0` switches contact
//! off) contact keeps the skin from ending millimetres inside the bones, for
//! more Newton iterations; the depth it leaves at the default plane depth is
//! given under [`super::BodySettings::contact_depth`]. The joints' articular
//! balls keep the contact smooth: without them the tissue in the groove
//! between two rounded bone ends is pinched as the joint flexes, and Newton
//! needs several times the iterations.

use nalgebra::{Isometry3, Vector3};
use rayon::prelude::*;

use super::{BodySettings, OrganSlice, mean_edge};
use crate::fem::Attachment;
use crate::mesher::Sdf;
use crate::mesher::sdf::BoxSdf;
use crate::model::HandModel;
use crate::model::bone_shape::{bone_bounds, bone_sdfs};
use crate::skeleton::HandSkeleton;
use crate::solver::{ProblemError, QuasistaticProblem};

/// Step of the central differences for the SDF gradient, m.
const GRADIENT_STEP: f64 = 1e-5;

/// A vertex's contact spring.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct ContactSpring {
    pub attachment: usize,
    pub vertex: usize,
    /// Stiffness when in contact, N/m.
    pub stiffness: f64,
    /// How deep the vertex lies inside the bones at rest (0 when outside), m:
    /// its plane lies at least this deep, so that the rest shape is free of
    /// contact forces.
    pub rest_depth: f64,
}

/// A contact spring (off until [`place`] finds its vertex near a bone) on
/// every vertex of every organ that `free` admits, of stiffness
/// `c` $\mu\,\bar h$ of its organ, pushed onto `problem`'s attachments.
pub(super) fn springs(
    model: &HandModel,
    organs: &[OrganSlice],
    bone_sdfs: &[BoxSdf],
    free: impl Fn(usize) -> bool,
    c: f64,
    problem: &mut QuasistaticProblem,
) -> Result<Vec<ContactSpring>, ProblemError> {
    let mut contacts = Vec::new();
    for (organ, slice) in model.organs.iter().zip(organs) {
        let k = c * organ.material.lame.mu * mean_edge(&organ.mesh);
        for v in slice.vertices.clone().filter(|&v| free(v)) {
            let p = problem.mesh.vertices[v];
            let att = Attachment::vertex(&problem.mesh, v, 0.0, p)?.contact(Vector3::z());
            let rest_sdf = bone_sdfs.iter().map(|s| s.distance(&p)).fold(f64::INFINITY, f64::min);
            contacts.push(ContactSpring {
                attachment: problem.attachments.len(),
                vertex: v,
                stiffness: k,
                rest_depth: (-rest_sdf).max(0.0),
            });
            problem.attachments.attachments.push(att);
        }
    }
    Ok(contacts)
}

fn gradient(sdf: &dyn Sdf, p: &Vector3<f64>) -> Vector3<f64> {
    Vector3::from_fn(|k, _| {
        let mut a = *p;
        let mut b = *p;
        a[k] += GRADIENT_STEP;
        b[k] -= GRADIENT_STEP;
        (sdf.distance(&a) - sdf.distance(&b)) / (2.0 * GRADIENT_STEP)
    })
}

/// Slack of the bounding-ball test of [`place`], m: a bone whose ball is
/// farther than the contact margin plus this is not evaluated.
const CULL_SLACK: f64 = 1e-3;

/// Places the contact planes for the bones at `transforms` and the tissue at
/// `x` (see the module docs); returns how many vertices are near a bone.
pub(super) fn place(
    skeleton: &HandSkeleton,
    transforms: &[Isometry3<f64>],
    contacts: &[ContactSpring],
    settings: &BodySettings,
    atts: &mut [Attachment],
    x: &[Vector3<f64>],
) -> usize {
    if contacts.is_empty() || transforms.is_empty() {
        // contact off (`BodySettings::contact` 0): no bone SDFs to build on the per-frame path
        return 0;
    }
    let bones = bone_sdfs(skeleton, transforms);
    let margin = settings.contact_margin;
    // bones whose bounding ball lies farther than the margin (and a slack for
    // the SDFs' rounding) cannot be in contact: their distance is not needed
    let bounds: Vec<_> = skeleton
        .bones
        .iter()
        .map(|b| bone_bounds(b, &transforms[b.id.0 as usize]))
        .collect();
    let reach = margin + CULL_SLACK;
    // the nearest bone of every contact vertex, in parallel; the planes after
    let planes: Vec<Option<(Vector3<f64>, f64)>> = contacts
        .par_iter()
        .map(|c| {
            let p = x[c.vertex];
            let (bone, d) = bones
                .iter()
                .zip(&bounds)
                .enumerate()
                .filter(|(_, (_, bound))| bound.is_none_or(|(centre, r)| (p - centre).norm() - r < reach))
                .map(|(i, (s, _))| (i, s.distance(&p)))
                .fold((0, f64::INFINITY), |acc, v| if v.1 < acc.1 { v } else { acc });
            if d >= margin {
                return None;
            }
            gradient(bones[bone].as_ref(), &p).try_normalize(1e-12).map(|n| (n, d))
        })
        .collect();
    let mut near = 0;
    for (c, plane) in contacts.iter().zip(planes) {
        let att = &mut atts[c.attachment];
        match plane {
            Some((n, d)) => {
                let p = x[c.vertex];
                att.normal = Some(n);
                att.target = p - n * (d + settings.contact_depth.max(c.rest_depth));
                att.stiffness = c.stiffness;
                near += 1;
            }
            None => att.stiffness = 0.0,
        }
    }
    near
}
