//! One organ alone, tied to the bones: the scene of the plastic-strain fit
//! (Wang et al. 2021; the seed's $E_{att}$).
//!
//! The organ's energy is its elastic energy plus zero-rest-length springs
//! from the vertices of its attachment regions to points fixed in the frames
//! of the regions' bones,
//! $$E(x) = \sum_e V_e \det F_{p,e}\, \psi(F_e F_{p,e}^{-1}) +
//! \sum_{v \in \mathcal A} \frac{k}{2}\,\|x_v - T_{b(v)}(q)\, T_{b(v)}(0)^{-1} \bar x_v\|^2,$$
//! with $\bar x_v$ the rest position, $T_b(q)$ bone $b$'s transform at pose
//! $q$ and $k = c\,\mu\,\bar h$ (the rule and default $c = 50$ of the hand
//! body's bone ties, [`crate::body::BodySettings::bone_tie`]). The regions
//! are the organ's origin and insertion balls; a region that holds no vertex
//! (the procedural muscles stop short of their insertion bone at the coarse
//! levels) is replaced, when [`AttachedOrganSettings::empty_region`] says so,
//! by the cap of the mesh nearest to it ([`EmptyRegion::Nearest`], the rule of
//! the ground truth's fiber fields), or left free ([`EmptyRegion::Fail`]: the
//! organ then hangs from its other region, as in the hand body, where the
//! envelope holds that end). A region vertex that lies on another bone's
//! surface is tied to that bone, as in the hand body
//! ([`crate::model::anatomy::region_tie_bone`]).
//!
//! [`AttachedOrgan::solve_to_pose`] goes from the neutral pose to a pose $q$
//! in load steps $q_f = \tfrac{f}{n} q$, each a warm-started Newton solve with
//! the strains the caller gives for $q_f$.

use nalgebra::{Isometry3, Point3, Vector3};

use crate::fem::{Attachment, PlasticStrain};
use crate::fibers::RegionRole;
use crate::fibers::field::{EmptyRegion, FiberSettings, organ_region, region_vertices};
use crate::fit::error::StrainFitError;
use crate::model::Organ;
use crate::model::anatomy::{nearest_region, region_tie_bone};
use crate::model::bone_shape::bone_sdfs;
use crate::skeleton::{BoneId, HandSkeleton, Pose};
use crate::solver::{NewtonSolver, QuasistaticProblem};

/// How an organ is tied to its bones.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttachedOrganSettings {
    /// Tie stiffness as a multiple of the organ's $\mu \bar h$ (N/m per
    /// unit). Default 50, the hand body's bone ties.
    pub bone_tie: f64,
    /// A region that holds no vertex. Default [`EmptyRegion::Nearest`] with a
    /// 3 mm cap (as the ground truth's fiber fields).
    pub empty_region: EmptyRegion,
    /// A region vertex this close to another bone's surface is tied to that
    /// bone, m. Default 1e-4, the hand body's
    /// [`crate::body::BodySettings::on_bone`].
    pub on_bone: f64,
}

impl Default for AttachedOrganSettings {
    fn default() -> Self {
        Self {
            bone_tie: 50.0,
            empty_region: EmptyRegion::Nearest { depth: 3e-3 },
            on_bone: 1e-4,
        }
    }
}

/// A spring target fixed in a bone's frame.
#[derive(Clone, Copy, Debug, PartialEq)]
struct BoneTie {
    bone: BoneId,
    /// Target in the bone's frame, m.
    local: Vector3<f64>,
}

/// One organ tied to the bones (static topology; the targets move with the pose).
#[derive(Clone, Debug)]
pub struct AttachedOrgan {
    /// Organ name.
    pub name: String,
    /// The organ's quasistatic problem (its mesh, material, strains and ties).
    pub problem: QuasistaticProblem,
    /// Boundary triangles (outward), indices into the mesh vertices.
    pub surface: Vec<[u32; 3]>,
    /// Tied vertices of the origin and insertion regions.
    pub tied: [usize; 2],
    /// (n_attachments) the bone and local target of every spring.
    ties: Vec<BoneTie>,
}

impl AttachedOrgan {
    /// The organ `organ` of a hand with skeleton `skeleton`, tied at its
    /// origin and insertion regions.
    pub fn new(
        organ: &Organ,
        skeleton: &HandSkeleton,
        settings: &AttachedOrganSettings,
    ) -> Result<Self, StrainFitError> {
        let rest = skeleton.rest_transforms();
        let bone_sdfs = bone_sdfs(skeleton, &rest);
        let mut problem = QuasistaticProblem::new(organ.mesh.clone(), organ.material);
        let k = settings.bone_tie * organ.material.lame.mu * crate::body::mean_edge(&organ.mesh);
        let mut ties = Vec::new();
        let mut tied = [0; 2];
        let mut taken = vec![false; organ.mesh.n_vertices()];
        for (slot, (regions, role)) in [
            (&organ.origin, RegionRole::Origin),
            (&organ.insertion, RegionRole::Insertion),
        ]
        .into_iter()
        .enumerate()
        {
            if regions.is_empty() {
                continue;
            }
            let vertices = match settings.empty_region {
                EmptyRegion::Fail => region_vertices(&organ.mesh, regions),
                fallback => {
                    let fiber = FiberSettings {
                        empty_region: fallback,
                        ..FiberSettings::default()
                    };
                    organ_region(&organ.mesh, regions, role, &fiber)
                        .map_err(|source| StrainFitError::Region {
                            organ: organ.name.clone(),
                            source,
                        })?
                        .0
                }
            };
            for v in vertices {
                if std::mem::replace(&mut taken[v], true) {
                    continue;
                }
                let p = organ.mesh.vertices[v];
                // a fallback cap vertex lies outside the balls: its nearest region's bone
                let Some(bone) = region_tie_bone(regions, &p, &bone_sdfs, settings.on_bone)
                    .or_else(|| nearest_region(regions, &p).map(|r| r.bone))
                else {
                    continue;
                };
                let t = rest[bone.0 as usize];
                problem
                    .attachments
                    .attachments
                    .push(Attachment::vertex(&problem.mesh, v, k, p)?);
                ties.push(BoneTie {
                    bone,
                    local: t.inverse_transform_point(&Point3::from(p)).coords,
                });
                tied[slot] += 1;
            }
        }
        if ties.is_empty() {
            return Err(StrainFitError::NoAttachment {
                organ: organ.name.clone(),
            });
        }
        Ok(Self {
            name: organ.name.clone(),
            problem,
            surface: organ.surface.clone(),
            tied,
            ties,
        })
    }

    /// Moves the spring targets with the bones at `transforms` (one per bone).
    pub fn move_bones(&mut self, transforms: &[Isometry3<f64>]) {
        for (att, tie) in self.problem.attachments.attachments.iter_mut().zip(&self.ties) {
            att.target = (transforms[tie.bone.0 as usize] * Point3::from(tie.local)).coords;
        }
    }

    /// Moves the spring targets to pose `pose`.
    pub fn set_pose(&mut self, skeleton: &HandSkeleton, pose: &Pose) {
        self.move_bones(&skeleton.forward_kinematics(pose));
    }

    /// Goes from the positions `x` (the rest shape, or a previous solution
    /// at the neutral pose) to pose `pose` in `frames` load steps; in step
    /// $f$ the strains are `strains(f / frames, q_f)`. Returns the Newton
    /// iterations over all steps and whether the last step converged; `x`
    /// holds the equilibrium at `pose`.
    pub fn solve_to_pose(
        &mut self,
        solver: &mut NewtonSolver,
        skeleton: &HandSkeleton,
        pose: &Pose,
        frames: usize,
        mut strains: impl FnMut(f64, &Pose) -> Vec<PlasticStrain>,
        x: &mut [Vector3<f64>],
    ) -> Result<(usize, bool), StrainFitError> {
        let frames = frames.max(1);
        let mut iterations = 0;
        let mut converged = false;
        for f in 1..=frames {
            let t = f as f64 / frames as f64;
            let q = Pose::lerp(&Pose::default(), pose, t);
            self.problem.set_strains(&strains(t, &q))?;
            self.set_pose(skeleton, &q);
            let report = solver.solve(&self.problem, x)?;
            iterations += report.iterations;
            converged = report.converged;
        }
        Ok((iterations, converged))
    }
}
