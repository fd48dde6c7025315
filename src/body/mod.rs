//! All organs of a hand model as one quasistatic body, attached to the bones.
//!
//! The organs' meshes are concatenated into one [`QuasistaticProblem`] (one
//! material per organ), so that one Newton solve finds the equilibrium of all
//! of them together. Springs tie tissue to bones; their targets are points
//! fixed in the bones' frames, moved with the bones every step:
//! - the envelope's vertices that lie in or on a bone (the bones are embedded
//!   in the envelope, which fills the whole hand), except near the joints,
//!   where the tissue must move around the joint as it flexes, and those in
//!   the envelope's origin regions (the forearm stump's end, on the carpus);
//!   the ones inside a bone or a region move with it exactly
//!   ([`BodySettings::prescribe_embedded`]);
//! - muscle vertices inside their origin and insertion regions;
//! - tendon vertices inside their insertion regions;
//! - every other tendon vertex whose centreline point runs in a bone's sheath:
//!   a *sliding* spring ([`crate::fem::Attachment::sliding`]) that holds it
//!   across the sheath and lets it slide along the tendon. The sheath path
//!   bends around each joint in an arc ([`sheath`]), and every step re-seats
//!   each tendon vertex in the posed path segment nearest to it, so tendon
//!   material slides past the joints. Past the wrist the sheath goes on
//!   straight, fixed to the carpals (the retinacula and the forearm hold a
//!   tendon on its line there), so a tendon slides in or out as the digits
//!   move; its **excursion** is how far its proximal end moved along its axis.
//!
//! Organs are coupled ([`coupling`]): every boundary vertex of a muscle is tied
//! ([`crate::fem::Attachment::tie`]) to the point of the envelope it lies in at
//! rest, so muscles stay inside the fat and their bulging shows on the skin.
//! Tendons are not tied to the envelope (they must slide through it); instead
//! the envelope's vertices inside a tendon's tube get the same sliding sheath
//! springs as the tendon (the fat the sheath runs through moves with it), so
//! tendon and envelope follow the same path around the joints.
//! An organ's pieces that its mesh joins to the rest only at an edge or a
//! vertex are tied to the rest ([`pieces`]), or they would turn freely.
//! The rules are in the `ties` module; [`checks`] measures what the ties are meant to ensure: tissue inside bones,
//! organs outside the envelope, tendons out of their sheaths.

pub mod checks;
pub mod contact;
pub mod coupling;
mod embedded;
pub mod extrapolate;
pub mod object_contact;
pub mod pieces;
pub mod self_contact;
pub mod settings;
pub mod sheath;
mod skin_samples;
mod skin_springs;
mod ties;
pub mod under_skin;

pub use object_contact::{ContactObject, ObjectContactReport};
pub use settings::BodySettings;

use std::collections::BTreeSet;
use std::ops::Range;

use nalgebra::{Isometry3, Point3, Vector3};

use embedded::Prescribed;
use sheath::SheathPath;
use ties::{BoneTie, SheathTie, TieRules, Ties, reseat};

use crate::fem::{Attachment, Tet4Mesh};
use crate::model::anatomy::{OrganKind, TendonGroup};
use crate::model::bone_shape::bone_sdfs;
use crate::model::skinning::CarryWeights;
use crate::model::{HandModel, Organ};
use crate::skeleton::HandSkeleton;
use crate::solver::{NewtonReport, NewtonSolver, ProblemError, QuasistaticProblem, SolverError};

/// Where an organ lives in the combined body.
#[derive(Clone, Debug, PartialEq)]
pub struct OrganSlice {
    /// Organ name.
    pub name: String,
    /// Tissue.
    pub kind: OrganKind,
    /// Its vertices in the combined mesh.
    pub vertices: Range<usize>,
    /// Its tets in the combined mesh.
    pub tets: Range<usize>,
}

/// The proximal end of a tendon group.
#[derive(Clone, Debug, PartialEq)]
pub struct TendonEnd {
    /// Organ name.
    pub name: String,
    /// Combined-mesh vertices of its proximal end.
    pub vertices: Vec<usize>,
    /// Unit direction of the tendon there (pointing proximally), rest.
    pub axis: Vector3<f64>,
}

impl TendonEnd {
    /// The proximal end of tendon group `t` of `organ` (its vertices from
    /// `v0` in the combined mesh): the vertices within `length` of the
    /// centreline's last point along the last segment.
    fn of(organ: &Organ, t: &TendonGroup, v0: usize, length: f64) -> Self {
        let n = t.centreline.len();
        let (end, before) = (t.centreline[n - 1].0, t.centreline[n - 2].0);
        let axis = (end - before).normalize();
        let vertices = organ
            .mesh
            .vertices
            .iter()
            .enumerate()
            .filter(|(_, p)| (end - *p).dot(&axis) < length)
            .map(|(i, _)| v0 + i)
            .collect();
        Self {
            name: organ.name.clone(),
            vertices,
            axis,
        }
    }
}

/// The combined body of a hand model, compiled once from it and never
/// changed by a step (the model half of [`HandBody::new`]; the per-step half
/// is [`BodyState`], as MuJoCo's `mjModel` and `mjData`).
#[derive(Clone, Debug)]
pub struct HandBody {
    /// Where each organ is.
    pub organs: Vec<OrganSlice>,
    /// Proximal ends of the tendon groups.
    pub tendon_ends: Vec<TendonEnd>,
    /// Muscle-to-envelope ties (indices of their attachments).
    pub couplings: Range<usize>,
    /// How many muscle vertices were tied to the envelope.
    pub coupling: coupling::CouplingReport,
    /// The organs' loose pieces and how they were tied ([`pieces`]).
    pub pieces: pieces::PieceReport,
    ties: Vec<BoneTie>,
    /// Envelope vertices embedded in a bone, moved with it exactly.
    prescribed: Vec<Prescribed>,
    sheaths: Vec<SheathTie>,
    /// Per tendon group: its sheath path.
    sheath_paths: Vec<SheathPath>,
    /// (n_bones) rest transforms of the bones.
    rest: Vec<Isometry3<f64>>,
    /// Tissue-on-bone contact springs.
    contacts: Vec<contact::ContactSpring>,
    /// Skin self-contact (`None`: off, [`BodySettings::self_contact`] 0).
    self_contact: Option<self_contact::SelfContact>,
    /// Skin against the tendons under it (`None`: off, [`BodySettings::under_skin`] 0).
    under_skin: Option<under_skin::UnderSkin>,
    /// Skin-on-object contact (`None`: off, [`BodySettings::object_contact`] 0).
    object_contact: Option<object_contact::ObjectContact>,
    /// Skinning weights of the warm start.
    carry: CarryWeights,
    skeleton: HandSkeleton,
    settings: BodySettings,
}

/// Everything a step changes in the body: the quasistatic problem at the
/// current step (its plastic strains, the attachment targets that follow the
/// bones, the tendons' sheath seats, the contact planes, the frozen
/// vertices) and the bones it was posed at.
#[derive(Clone, Debug)]
pub struct BodyState {
    /// The quasistatic problem of all organs (the rest mesh, materials and
    /// attachments, with this step's targets and strains).
    pub problem: QuasistaticProblem,
    /// (n_tendon_groups) the sheath paths posed at `transforms`.
    posed: Vec<sheath::PosedPath>,
    /// (n_bones) the bone transforms of the last [`HandBody::move_bones`].
    transforms: Vec<Isometry3<f64>>,
    /// Which contact springs had the other surface within reach at the last
    /// [`HandBody::move_bones`].
    reach: Reach,
    /// The rigid objects the skin is in contact with ([`object_contact`]).
    objects: Vec<ContactObject>,
}

impl BodyState {
    /// (n_bones) the bone transforms of the last [`HandBody::move_bones`]
    /// (world from bone; the rest transforms after [`HandBody::new`]).
    pub fn transforms(&self) -> &[Isometry3<f64>] {
        &self.transforms
    }

    /// Sets the bone transforms the next [`HandBody::move_bones`] carries the
    /// tissue from: those of an earlier state whose positions the caller has
    /// put back (the runtime's pose substeps).
    pub fn rewind_bones(&mut self, transforms: &[Isometry3<f64>]) {
        self.transforms.clear();
        self.transforms.extend_from_slice(transforms);
    }

    /// Sets the rigid objects the skin is in contact with from the next
    /// [`HandBody::move_bones`] on (shapes and poses, hand frame).
    pub fn set_objects(&mut self, objects: Vec<ContactObject>) {
        self.objects = objects;
    }

    /// The rigid objects the skin is in contact with.
    pub fn objects(&self) -> &[ContactObject] {
        &self.objects
    }
}

/// Which skin self-contact springs ([`self_contact::SelfContact::place`])
/// and skin–tendon springs ([`under_skin::UnderSkin::place`]) found the
/// other surface within reach at a frame's start: the later placements in
/// the frame search only those.
#[derive(Clone, Debug, Default)]
struct Reach {
    self_contact: Vec<bool>,
    under_skin: Vec<bool>,
}

/// What the contact planes are placed against: the bones and the objects.
struct Places<'a> {
    transforms: &'a [Isometry3<f64>],
    objects: &'a [ContactObject],
}

pub(crate) fn mean_edge(mesh: &Tet4Mesh) -> f64 {
    let sum: f64 = mesh.volumes.iter().map(|v| (6.0 * 2f64.sqrt() * v).cbrt()).sum();
    sum / mesh.n_tets().max(1) as f64
}

impl HandBody {
    /// Builds the combined body of `model` and its state at the neutral pose.
    pub fn new(model: &HandModel, settings: &BodySettings) -> Result<(Self, BodyState), ProblemError> {
        let sk = &model.skeleton;
        let rest = sk.rest_transforms();
        let bone_sdfs = bone_sdfs(sk, &rest);
        let mut rules = TieRules::new(model, &rest, &bone_sdfs, settings);
        let sheath_paths: Vec<SheathPath> = rules
            .tendons()
            .iter()
            .map(|t| SheathPath::new(sk, &rest, &t.centreline, 2.0 * t.radius))
            .collect();
        let mut vertices = Vec::new();
        let mut tets = Vec::new();
        let mut materials = Vec::new();
        let mut tet_material = Vec::new();
        let mut organs = Vec::new();
        let mut tendon_ends = Vec::new();
        for (oi, organ) in model.organs.iter().enumerate() {
            let v0 = vertices.len();
            let t0 = tets.len();
            vertices.extend(organ.mesh.vertices.iter().copied());
            tets.extend(organ.mesh.tets.iter().map(|t| t.map(|v| v + v0 as u32)));
            materials.push(organ.material);
            tet_material.extend(std::iter::repeat_n(oi as u16, organ.mesh.n_tets()));
            rules.organ(organ, v0, tendon_ends.len(), mean_edge(&organ.mesh));
            if let (OrganKind::Tendon, Some(t)) = (organ.kind, &organ.tendon) {
                tendon_ends.push(TendonEnd::of(organ, t, v0, settings.tendon_end));
            }
            organs.push(OrganSlice {
                name: organ.name.clone(),
                kind: organ.kind,
                vertices: v0..vertices.len(),
                tets: t0..tets.len(),
            });
        }
        let mesh = Tet4Mesh::new(vertices, tets)?;
        let mut problem = QuasistaticProblem::with_materials(mesh, materials, tet_material)?;
        let Ties {
            ties,
            sheaths,
            prescribed,
        } = rules.attach(&mut problem, &rest, &sheath_paths)?;
        let tied: BTreeSet<usize> = ties
            .iter()
            .map(|t| problem.attachments.attachments[t.attachment].vertices[0] as usize)
            .chain(prescribed.iter().map(|p| p.vertex))
            .collect();
        // tendons too: under tension in a flexed finger a tendon takes the
        // chord across the joint, and its soft sheath springs alone let it cut
        // 2.4 mm into the middle phalanx on the level-0 fist
        let contacts = if settings.contact > 0.0 {
            let free = |v| !tied.contains(&v);
            contact::springs(model, &organs, &bone_sdfs, free, settings.contact, &mut problem)?
        } else {
            Vec::new()
        };
        let (self_contact, under_skin, object_contact) = {
            let free = |v: usize| !tied.contains(&v);
            let QuasistaticProblem { mesh, attachments, .. } = &mut problem;
            skin_springs::skin_springs(
                model,
                &organs,
                settings,
                &mesh.vertices,
                free,
                &mut attachments.attachments,
            )
        };
        let c0 = problem.attachments.len();
        let coupling = coupling::tie_muscles_to_envelope(&mut problem, &organs, &model.organs, settings.coupling)?;
        let couplings = c0..problem.attachments.len();
        let pieces = if settings.pieces > 0.0 {
            pieces::tie_loose_pieces(&mut problem, &organs, &model.organs, settings.pieces)?
        } else {
            pieces::PieceReport::default()
        };
        let carry = if settings.carry {
            CarryWeights::new(&problem.mesh.vertices, &bone_sdfs)
        } else {
            CarryWeights::default()
        };
        let body = Self {
            organs,
            tendon_ends,
            couplings,
            coupling,
            pieces,
            ties,
            prescribed,
            sheaths,
            sheath_paths,
            rest,
            contacts,
            self_contact,
            under_skin,
            object_contact,
            carry,
            skeleton: sk.clone(),
            settings: *settings,
        };
        if !body.prescribed.is_empty() {
            problem.set_frozen(body.frozen_with(None))?;
        }
        let mut state = BodyState {
            problem,
            posed: Vec::new(),
            transforms: Vec::new(),
            reach: Reach::default(),
            objects: Vec::new(),
        };
        let mut x = state.problem.mesh.vertices.clone();
        let _ = body.move_bones(&mut state, &body.rest, &mut x);
        Ok((body, state))
    }

    /// Carries the tissue `x` with the bones from the last call's transforms to
    /// these ([`CarryWeights::carry`](crate::model::skinning::CarryWeights::carry), when [`BodySettings::carry`]: the warm start of the
    /// next solve), moves every tie's target with its bone, re-seats every
    /// tendon vertex in the sheath of the posed path segment nearest its
    /// position in `x`
    /// (the previous solution: tendon material that slides past a joint moves
    /// into the next bone's sheath), and places the contact planes of the
    /// vertices near a bone ([`contact`]). Returns how many vertices are in
    /// contact range. [`HandBody::solve`] repeats the re-seating and the
    /// contact planes after every Newton step.
    pub fn move_bones(&self, state: &mut BodyState, transforms: &[Isometry3<f64>], x: &mut [Vector3<f64>]) -> usize {
        if self.settings.carry && state.transforms.len() == transforms.len() && self.carry.len() == x.len() {
            self.carry.carry(&state.transforms, transforms, x);
        }
        state.posed = self
            .sheath_paths
            .iter()
            .map(|p| p.posed(&self.rest, transforms))
            .collect();
        state.transforms = transforms.to_vec();
        self.place_prescribed(transforms, x);
        for tie in &self.ties {
            let t = &transforms[tie.bone.0 as usize];
            let att = &mut state.problem.attachments.attachments[tie.attachment];
            att.target = (t * Point3::from(tie.local)).coords;
        }
        self.refresh_seats(state, x, true)
    }

    /// Re-seats every tendon vertex in its sheath and places the contact
    /// planes for the tissue at `x` (what [`Self::solve`] does after each of
    /// its first Newton steps). Returns how many vertices are in contact range.
    ///
    /// With `frame_start` (the first placement of a frame), the skin's
    /// self-contact looks for other skin within a wider reach and keeps
    /// which points found some; the placements after it in the same frame
    /// look only at those ([`self_contact::SelfContact::place`]).
    fn refresh_seats(&self, state: &mut BodyState, x: &[Vector3<f64>], frame_start: bool) -> usize {
        let atts = &mut state.problem.attachments.attachments;
        reseat(&self.sheaths, &state.posed, atts, x);
        let places = Places {
            transforms: &state.transforms,
            objects: &state.objects,
        };
        self.place_contacts(&places, atts, x, &mut state.reach, frame_start)
    }

    /// Places the tissue-on-bone contact planes ([`contact`]), the skin's
    /// self-contact planes ([`self_contact`]), the planes between the skin
    /// and the tendons under it ([`under_skin`]) and the skin's planes
    /// against the objects ([`object_contact`]) for the tissue at `x`; returns how
    /// many vertices are near a bone.
    fn place_contacts(
        &self,
        places: &Places<'_>,
        atts: &mut [Attachment],
        x: &[Vector3<f64>],
        reach: &mut Reach,
        frame_start: bool,
    ) -> usize {
        if let Some(c) = &self.self_contact {
            c.place(&self.settings, atts, x, &mut reach.self_contact, frame_start);
        }
        if let Some(c) = &self.under_skin {
            c.place(&self.settings, atts, x, &mut reach.under_skin, frame_start);
        }
        if let Some(c) = &self.object_contact {
            c.place(places.objects, &self.settings, atts, x);
        }
        contact::place(
            &self.skeleton,
            places.transforms,
            &self.contacts,
            &self.settings,
            atts,
            x,
        )
    }

    /// Re-places the contact planes and re-seats the sheaths for the tissue
    /// at `x`, the bones where they are: after the objects moved within a
    /// frame ([`BodyState::set_objects`]), before solving again.
    pub fn objects_moved(&self, state: &mut BodyState, x: &[Vector3<f64>]) {
        self.refresh_seats(state, x, false);
    }

    /// What the skin at `x` does to each of the state's objects: force,
    /// torque, pressed points, contact area, deepest point inside
    /// ([`object_contact`]). Empty without objects or with object contact off.
    pub fn object_reports(&self, state: &BodyState, x: &[Vector3<f64>]) -> Vec<ObjectContactReport> {
        match &self.object_contact {
            Some(c) => c.report(
                &state.objects,
                &self.settings,
                &state.problem.attachments.attachments,
                x,
            ),
            None => vec![ObjectContactReport::default(); state.objects.len()],
        }
    }

    /// Solves the equilibrium at the bones of the last
    /// [`HandBody::move_bones`], warm-started from `x`: every tendon vertex's
    /// sheath and every contact plane follow the tissue after the first
    /// [`BodySettings::refresh_steps`] Newton steps
    /// ([`NewtonSolver::solve_with`]), so the tendons end on their curved
    /// sheath paths and the tissue on the curved bone surfaces; once
    /// converged, the contact planes are re-placed where the tissue ended and
    /// the solve continues if they changed the equilibrium
    /// ([`BodySettings::contact_rounds`]).
    pub fn solve(
        &self,
        state: &mut BodyState,
        solver: &mut NewtonSolver,
        x: &mut [Vector3<f64>],
    ) -> Result<NewtonReport, SolverError> {
        // (a warm start may have moved them)
        self.place_prescribed(&state.transforms, x);
        let Self {
            sheaths,
            contacts,
            self_contact,
            settings,
            ..
        } = self;
        let BodyState {
            problem,
            posed,
            transforms,
            reach,
            objects,
        } = state;
        let places = Places { transforms, objects };
        let mut left = settings.refresh_steps;
        let mut report = solver.solve_with(problem, x, |problem, x| {
            if left > 0 {
                left -= 1;
                let atts = &mut problem.attachments.attachments;
                reseat(sheaths, posed, atts, x);
                self.place_contacts(&places, atts, x, reach, false);
            }
        })?;
        for _ in 0..settings.contact_rounds {
            let touching = self_contact.is_some()
                || self.under_skin.is_some()
                || (self.object_contact.is_some() && !places.objects.is_empty());
            if !report.converged || (contacts.is_empty() && !touching) {
                break;
            }
            self.place_contacts(&places, &mut problem.attachments.attachments, x, reach, false);
            let next = solver.solve(problem, x)?;
            let done = next.iterations == 0;
            report.continue_with(next);
            if done {
                break;
            }
        }
        Ok(report)
    }

    /// How many skin points press against other skin at `x`: the skin's
    /// self-contact springs ([`self_contact`]) in compression.
    pub fn skin_contacts(&self, state: &BodyState, x: &[Vector3<f64>]) -> usize {
        let range = self.self_contact.as_ref().map_or(0..0, |c| c.attachments());
        state.problem.attachments.attachments[range]
            .iter()
            .filter(|a| a.stiffness > 0.0 && a.energy(x) > 0.0)
            .count()
    }

    /// The sheath paths of the tendon groups with the bones at `transforms`
    /// (in the order of [`Self::tendon_ends`]).
    pub fn sheath_paths(&self, transforms: &[Isometry3<f64>]) -> Vec<sheath::PosedPath> {
        self.sheath_paths
            .iter()
            .map(|p| p.posed(&self.rest, transforms))
            .collect()
    }

    /// Inverted tets ($\det F \le 0$) of each organ at positions `x` of `state`'s mesh.
    pub fn inverted_per_organ(&self, state: &BodyState, x: &[Vector3<f64>]) -> Vec<(String, usize)> {
        self.organs
            .iter()
            .map(|o| {
                let n = state.problem.mesh.tets[o.tets.clone()]
                    .iter()
                    .filter(|t| crate::fem::mesh::signed_volume(x, t) <= 0.0)
                    .count();
                (o.name.clone(), n)
            })
            .collect()
    }

    /// Number of springs to bones (ties and sheaths).
    pub fn n_ties(&self) -> usize {
        self.ties.len() + self.sheaths.len()
    }

    /// Excursion of every tendon group at positions `x`: how far its proximal
    /// end moved distally (into the hand) along its axis, m (negative: out of
    /// the hand, proximally).
    pub fn tendon_excursions(&self, state: &BodyState, x: &[Vector3<f64>]) -> Vec<(String, f64)> {
        self.tendon_ends
            .iter()
            .map(|e| {
                let n = e.vertices.len().max(1) as f64;
                let d: f64 = e
                    .vertices
                    .iter()
                    .map(|&v| (x[v] - state.problem.mesh.vertices[v]).dot(&e.axis))
                    .sum::<f64>()
                    / n;
                (e.name.clone(), -d)
            })
            .collect()
    }
}
