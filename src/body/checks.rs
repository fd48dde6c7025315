//! Measurements of a posed body against what its constraints are meant to
//! ensure: no tissue inside a bone, muscles and tendons inside the
//! envelope, tendons in their sheaths. Tests and examples use them; none is
//! on the solver's hot path.

use nalgebra::{Isometry3, Vector3};

use super::{BodyState, HandBody};
use crate::fem::TetLocator;
use crate::model::anatomy::OrganKind;
use crate::model::bone_shape::bone_sdfs;
use crate::skeleton::HandSkeleton;

/// Barycentric slack for "inside the envelope".
const INSIDE_TOLERANCE: f64 = 1e-6;

/// Per organ: how deep its vertices are inside the bones.
#[derive(Clone, Debug, PartialEq)]
pub struct Penetration {
    /// Organ name.
    pub organ: String,
    /// Deepest vertex below a bone surface, m (0 when none is inside).
    pub max_depth: f64,
    /// Vertices deeper than the tolerance given.
    pub beyond: usize,
    /// The bones those vertices are in, with how many in each (most first).
    pub bones: Vec<(String, usize)>,
}

impl HandBody {
    /// How far each organ's vertices `x` are inside the bones of `skeleton` posed
    /// at `transforms`, beyond where they were at rest (the envelope's
    /// vertices embedded in the bones are left out: they belong there);
    /// `tolerance` (m) sets [`Penetration::beyond`].
    pub fn bone_penetration(
        &self,
        skeleton: &HandSkeleton,
        transforms: &[Isometry3<f64>],
        x: &[Vector3<f64>],
        tolerance: f64,
    ) -> Vec<Penetration> {
        let bones = bone_sdfs(skeleton, transforms);
        let embedded: std::collections::HashSet<usize> = self.prescribed.iter().map(|p| p.vertex).collect();
        let rest_depth: std::collections::HashMap<usize, f64> =
            self.contacts.iter().map(|c| (c.vertex, c.rest_depth)).collect();
        self.organs
            .iter()
            .map(|o| {
                let mut out = Penetration {
                    organ: o.name.clone(),
                    max_depth: 0.0,
                    beyond: 0,
                    bones: Vec::new(),
                };
                let mut per_bone = vec![0usize; bones.len()];
                for (v, p) in x[o.vertices.clone()]
                    .iter()
                    .enumerate()
                    .map(|(i, p)| (o.vertices.start + i, p))
                {
                    if embedded.contains(&v) {
                        continue;
                    }
                    let (bone, d) = bones
                        .iter()
                        .enumerate()
                        .map(|(i, s)| (i, s.distance(p)))
                        .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
                    let depth = (-d - rest_depth.get(&v).copied().unwrap_or(0.0)).max(0.0);
                    out.max_depth = out.max_depth.max(depth);
                    if depth > tolerance {
                        out.beyond += 1;
                        per_bone[bone] += 1;
                    }
                }
                let mut hit: Vec<(String, usize)> = per_bone
                    .iter()
                    .enumerate()
                    .filter(|(_, n)| **n > 0)
                    .map(|(b, n)| (skeleton.bones[b].name.clone(), *n))
                    .collect();
                hit.sort_by_key(|h| std::cmp::Reverse(h.1));
                out.bones = hit;
                out
            })
            .collect()
    }

    /// Per muscle and tendon: how many of its vertices that lie inside the
    /// envelope at rest are outside the envelope at `x`.
    pub fn outside_envelope(&self, state: &BodyState, x: &[Vector3<f64>]) -> Vec<(String, usize)> {
        let Some(env) = self.organs.iter().find(|o| o.kind == OrganKind::Envelope) else {
            return Vec::new();
        };
        let rest = &state.problem.mesh.vertices;
        let tets = &state.problem.mesh.tets[env.tets.clone()];
        let at_rest = TetLocator::new(rest, tets);
        let posed = TetLocator::new(x, tets);
        self.organs
            .iter()
            .filter(|o| o.kind != OrganKind::Envelope)
            .map(|o| {
                let n = o
                    .vertices
                    .clone()
                    .filter(|&v| {
                        at_rest.locate(rest, tets, &rest[v], INSIDE_TOLERANCE).is_some()
                            && posed.locate(x, tets, &x[v], INSIDE_TOLERANCE).is_none()
                    })
                    .count();
                (o.name.clone(), n)
            })
            .collect()
    }

    /// Per tendon group: the largest distance of a sheathed vertex from its
    /// sheath, across the tendon, m (call after [`HandBody::move_bones`] for
    /// the pose `x` was solved in).
    pub fn sheath_deviation(&self, state: &BodyState, x: &[Vector3<f64>]) -> Vec<(String, f64)> {
        self.organs
            .iter()
            .filter(|o| o.kind == OrganKind::Tendon)
            .map(|o| {
                let d = self
                    .sheaths
                    .iter()
                    .filter(|s| o.vertices.contains(&s.vertex))
                    .map(|s| {
                        let a = &state.problem.attachments.attachments[s.attachment];
                        let r = a.point(x) - a.target;
                        a.slide.map_or(r, |d| r - d * d.dot(&r)).norm()
                    })
                    .fold(0.0, f64::max);
                (o.name.clone(), d)
            })
            .collect()
    }
}
