//! Which vertex is held by what: the rules that tie each organ's vertices to
//! the bones, freeze them into a bone, or seat them in a tendon's sheath
//! (the list in [`super`]'s docs), and the springs they become.
//!
//! [`TieRules::organ`] decides for every vertex of one organ at rest; then
//! [`TieRules::attach`] turns the decisions into attachments of the combined
//! problem whose targets are fixed in a bone's frame ([`BoneTie`]), on a
//! posed sheath path ([`SheathTie`]) or are Dirichlet conditions
//! ([`Prescribed`]). Every step moves them with the bones
//! ([`super::HandBody::move_bones`]) and re-seats the sheathed ones
//! ([`reseat`]).

use nalgebra::{Isometry3, Point3, Vector3};

use super::BodySettings;
use super::embedded::{JOINT_BALL_MARGIN, Prescribed};
use super::sheath::{self, SheathPath, point_segment_distance};
use crate::fem::Attachment;
use crate::mesher::sdf::BoxSdf;
use crate::model::anatomy::{BoneRegion, OrganKind, TendonGroup, region_tie_bone};
use crate::model::bone_shape::JOINT_BALL;
use crate::model::{HandModel, Organ};
use crate::skeleton::BoneId;
use crate::solver::{ProblemError, QuasistaticProblem};

/// A spring whose target is fixed in a bone frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct BoneTie {
    pub attachment: usize,
    pub bone: BoneId,
    /// Target in the bone's frame, m.
    pub local: Vector3<f64>,
}

/// A tendon vertex held in the sheaths along its group's centreline.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct SheathTie {
    pub attachment: usize,
    pub vertex: usize,
    /// Index of the group's path in `HandBody::sheath_paths`.
    pub line: usize,
    /// Rest offset of the vertex from the sheath path (hand frame).
    pub offset: Vector3<f64>,
}

/// The attachments the rules made, by kind.
pub(super) struct Ties {
    pub ties: Vec<BoneTie>,
    pub sheaths: Vec<SheathTie>,
    /// Envelope vertices embedded in a bone, moved with it exactly.
    pub prescribed: Vec<Prescribed>,
}

/// The per-vertex decisions, organ by organ, in combined-mesh vertex ids.
pub(super) struct TieRules<'a> {
    settings: &'a BodySettings,
    bone_sdfs: &'a [BoxSdf],
    /// Joint centres (the proximal end of every moving bone) and their radii.
    joints: Vec<(Vector3<f64>, f64)>,
    /// Every tendon group, in organ order (the order of the sheath paths).
    tendons: Vec<&'a TendonGroup>,
    /// (vertex, bone, stiffness): held by a spring to a point of the bone.
    springs: Vec<(usize, BoneId, f64)>,
    /// (vertex, bone): moved with the bone exactly.
    embedded: Vec<(usize, BoneId)>,
    /// (vertex, path, stiffness): seated in a tendon group's sheath.
    sheath_springs: Vec<(usize, usize, f64)>,
}

impl<'a> TieRules<'a> {
    /// No decision yet, for `model` with its bones at `rest` (`bone_sdfs`).
    pub fn new(
        model: &'a HandModel,
        rest: &[Isometry3<f64>],
        bone_sdfs: &'a [BoxSdf],
        settings: &'a BodySettings,
    ) -> Self {
        let joints = model
            .skeleton
            .bones
            .iter()
            .filter(|b| b.flexion.is_some())
            .map(|b| (rest[b.id.0 as usize].translation.vector, b.radii.0))
            .collect();
        let tendons = model
            .organs
            .iter()
            .filter(|o| o.kind == OrganKind::Tendon)
            .filter_map(|o| o.tendon.as_ref())
            .collect();
        Self {
            settings,
            bone_sdfs,
            joints,
            tendons,
            springs: Vec::new(),
            embedded: Vec::new(),
            sheath_springs: Vec::new(),
        }
    }

    /// Every tendon group, in organ order.
    pub fn tendons(&self) -> &[&'a TendonGroup] {
        &self.tendons
    }

    /// Decides for every vertex of `organ`, whose vertices start at `v0` in
    /// the combined mesh; a tendon group's own sheath path is `path`. The
    /// springs' stiffness is $c\,\mu\,\bar h$ of the organ (`h` its mean edge).
    pub fn organ(&mut self, organ: &Organ, v0: usize, path: usize, h: f64) {
        let settings = self.settings;
        let k = |c: f64| c * organ.material.lame.mu * h;
        let bone_sdfs = self.bone_sdfs;
        let in_region =
            |p: &Vector3<f64>, regions: &[BoneRegion]| region_tie_bone(regions, p, bone_sdfs, settings.on_bone);
        for (i, p) in organ.mesh.vertices.iter().enumerate() {
            let v = v0 + i;
            match organ.kind {
                OrganKind::Envelope => {
                    let (bone, d) = bone_sdfs
                        .iter()
                        .enumerate()
                        .map(|(b, s)| (b, s.distance(p)))
                        .fold((0, f64::INFINITY), |acc, x| if x.1 < acc.1 { x } else { acc });
                    // tissue over a joint is not tied: it must be free to move around the
                    // joint as it flexes (the capsule, not the cartilage, holds it)
                    let near_joint = self
                        .joints
                        .iter()
                        .any(|(c, r)| (p - c).norm() < settings.joint_free * r);
                    // inside a bone's shaft (outside the joints' articular balls) is bone
                    let in_joint = self
                        .joints
                        .iter()
                        .any(|(c, r)| (p - c).norm() < JOINT_BALL * r + JOINT_BALL_MARGIN);
                    if let (Some(b), true) = (in_region(p, &organ.origin), settings.prescribe_embedded) {
                        // the envelope's own origin (the forearm's end, on the carpus)
                        self.embedded.push((v, b));
                    } else if d < 0.0 && !in_joint && settings.prescribe_embedded {
                        self.embedded.push((v, BoneId(bone as u16)));
                    } else if d < settings.on_bone && !near_joint {
                        self.springs.push((v, BoneId(bone as u16), k(settings.bone_tie)));
                    } else if let Some(line) = self.tendons.iter().position(|t| in_tendon(p, t, settings.sheath_fat)) {
                        // the fat a tendon runs through moves with its sheath
                        self.sheath_springs.push((v, line, k(settings.sheath)));
                    }
                }
                OrganKind::Muscle => {
                    // (a muscle end that its balls miss is held only by the
                    // envelope: tying its nearest cap to the bone instead, up to
                    // 25 mm away, inverted muscle tets from frame 7 of the fist)
                    if let Some(b) = in_region(p, &organ.origin).or_else(|| in_region(p, &organ.insertion)) {
                        self.springs.push((v, b, k(settings.bone_tie)));
                    }
                }
                OrganKind::Tendon => {
                    if let Some(b) = in_region(p, &organ.insertion) {
                        self.springs.push((v, b, k(settings.bone_tie)));
                    } else if let Some(t) = &organ.tendon {
                        // nearest centreline segment: its sheath bone and direction
                        let (seg, _) = t
                            .centreline
                            .windows(2)
                            .enumerate()
                            .map(|(s, w)| (s, point_segment_distance(p, &w[0].0, &w[1].0)))
                            .fold((0, f64::INFINITY), |acc, x| if x.1 < acc.1 { x } else { acc });
                        if sheathed(t, seg) {
                            self.sheath_springs.push((v, path, k(settings.sheath)));
                        }
                    }
                }
            }
        }
    }

    /// The decisions as attachments of `problem` (pushed in the order bone
    /// springs, then sheath springs), their targets in the bones' frames at
    /// `rest` and on the `sheath_paths` at rest.
    pub fn attach(
        self,
        problem: &mut QuasistaticProblem,
        rest: &[Isometry3<f64>],
        sheath_paths: &[SheathPath],
    ) -> Result<Ties, ProblemError> {
        let mut ties = Vec::with_capacity(self.springs.len());
        for (v, bone, k) in self.springs {
            let target = problem.mesh.vertices[v];
            let att = Attachment::vertex(&problem.mesh, v, k, target)?;
            ties.push(BoneTie {
                attachment: problem.attachments.len(),
                bone,
                local: rest[bone.0 as usize]
                    .inverse_transform_point(&Point3::from(target))
                    .coords,
            });
            problem.attachments.attachments.push(att);
        }
        let mut sheaths = Vec::with_capacity(self.sheath_springs.len());
        let rest_paths: Vec<_> = sheath_paths.iter().map(|p| p.posed(rest, rest)).collect();
        for (v, line, k) in self.sheath_springs {
            let target = problem.mesh.vertices[v];
            let att = Attachment::vertex(&problem.mesh, v, k, target)?;
            let offset = rest_paths[line]
                .nearest(&target)
                .map_or(Vector3::zeros(), |(_, c, _)| target - c);
            sheaths.push(SheathTie {
                attachment: problem.attachments.len(),
                vertex: v,
                line,
                offset,
            });
            problem.attachments.attachments.push(att);
        }
        let prescribed = self
            .embedded
            .into_iter()
            .map(|(vertex, bone)| Prescribed {
                vertex,
                bone,
                local: rest[bone.0 as usize]
                    .inverse_transform_point(&Point3::from(problem.mesh.vertices[vertex]))
                    .coords,
            })
            .collect();
        Ok(Ties {
            ties,
            sheaths,
            prescribed,
        })
    }
}

/// Re-seats every sheathed vertex on the posed path segment nearest to it at `x`.
pub(super) fn reseat(sheaths: &[SheathTie], posed: &[sheath::PosedPath], atts: &mut [Attachment], x: &[Vector3<f64>]) {
    use rayon::prelude::*;
    // the seats in parallel (a nearest-point search along the path each), then set
    let seats: Vec<_> = sheaths
        .par_iter()
        .map(|sh| posed[sh.line].seat(&x[sh.vertex], &sh.offset))
        .collect();
    for (sh, seat) in sheaths.iter().zip(seats) {
        if let Some((target, slide)) = seat {
            let att = &mut atts[sh.attachment];
            att.target = target;
            att.slide = Some(slide);
        }
    }
}

/// Whether a sheath holds centreline segment `seg` of tendon group `t`: not
/// on the insertion bone (past the wrist the carpals hold it,
/// [`sheath::WRIST_SHEATH`]). Between the
/// insertion and the last joint the tendon is left to the tissue around it:
/// as that joint flexes, the sheath path leaves the bone within
/// $(r + \rho)\tan(\theta/2)$ of the joint (see [`sheath`]), which on the short
/// distal phalanx reaches the insertion, and sheath springs there pull
/// against the insertion ties until the tendon tets invert.
fn sheathed(t: &TendonGroup, seg: usize) -> bool {
    let insertion = t.centreline.first().and_then(|c| c.1);
    let (a, b) = (t.centreline[seg].1, t.centreline[seg + 1].1);
    a != insertion && b != insertion
}

/// True when `p` lies inside the tube of tendon group `t`, grown by
/// `margin`, where a sheath holds it.
fn in_tendon(p: &Vector3<f64>, t: &TendonGroup, margin: f64) -> bool {
    t.centreline
        .windows(2)
        .enumerate()
        .any(|(i, w)| sheathed(t, i) && point_segment_distance(p, &w[0].0, &w[1].0) <= t.radius + margin)
}
