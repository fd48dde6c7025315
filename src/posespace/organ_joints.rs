//! Which joints affect an organ: the degrees of freedom its pose-space
//! weights look at.
//!
//! The rule, by organ kind:
//! - **envelope** (fat/skin): every degree of freedom — it wraps every bone.
//! - **tendon group**: every degree of freedom of its digit (thumb: CMC
//!   flexion and abduction, MCP, IP; finger: MCP flexion and abduction, PIP,
//!   DIP). The group runs from the distal phalanx to beyond the wrist, so it
//!   crosses, and slides with, every joint of the digit. A tendon without
//!   tendon anatomy uses the digits of its attachment bones.
//! - **muscle**: the joints it spans. Let $B$ be the smallest subtree of the
//!   bone hierarchy that holds every origin and insertion bone (the union of
//!   the tree paths from each attachment bone up to their deepest common
//!   ancestor). A joint connects a bone $b$ to its parent; the muscle spans it
//!   when both $b$ and its parent are in $B$. With
//!   [`OrganDofRule::neighbour_joints`] $= n > 0$, $B$ is first grown by $n$
//!   steps along the tree (each step adds the parent and the children of every
//!   bone in $B$), which adds the joints next to the spanned ones (e.g. the
//!   PIP for a lumbrical, whose pull reaches it through the extensor hood).
//!
//! The default is $n = 0$: the synthetic ground truth ([`crate::groundtruth`]) makes each
//! muscle's contraction a function of the joints it spans, and a smaller
//! subspace gives the weights fewer, better-separated example positions.
//!
//! Fallbacks, so that an organ never silently loses pose dependence it might
//! have: an organ whose rule yields no joint because it has no attachments at
//! all (or a tendon without a digit) gets every degree of freedom. A muscle
//! attached to a single bone spans no joint and gets an empty list: its
//! strain is pose-independent and the interpolator keeps the mean of its
//! examples.
//!
//! The result is in pose-vector order ([`Dof::ALL`]), without repeats.

use super::PoseSpaceError;
use crate::model::Organ;
use crate::model::anatomy::{BoneRegion, OrganKind, TendonGroup};
use crate::skeleton::{BoneId, Digit, Dof, HandSkeleton};

/// How far beyond the spanned joints a muscle's degrees of freedom reach.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct OrganDofRule {
    /// Tree steps by which a muscle's bone set is grown before its joints are
    /// taken (0: only the joints between its origin and insertion bones).
    /// Default 0. Envelope and tendons ignore it.
    pub neighbour_joints: usize,
}

/// The parts of an organ that decide which joints affect it; borrowed from a
/// model [`Organ`] or a procedural organ (`crate::procedural::organs::OrganSpec`).
#[derive(Clone, Copy, Debug)]
pub struct OrganAnatomy<'a> {
    /// Tissue kind.
    pub kind: OrganKind,
    /// Origin regions (muscles).
    pub origin: &'a [BoneRegion],
    /// Insertion regions (muscles, tendons).
    pub insertion: &'a [BoneRegion],
    /// Tendon anatomy (tendon groups).
    pub tendon: Option<&'a TendonGroup>,
}

impl<'a> From<&'a Organ> for OrganAnatomy<'a> {
    fn from(o: &'a Organ) -> Self {
        Self {
            kind: o.kind,
            origin: &o.origin,
            insertion: &o.insertion,
            tendon: o.tendon.as_ref(),
        }
    }
}

/// The degrees of freedom that affect `organ`, by the default rule (see the
/// module docs), in pose-vector order.
pub fn organ_dofs<'a>(skeleton: &HandSkeleton, organ: impl Into<OrganAnatomy<'a>>) -> Result<Vec<Dof>, PoseSpaceError> {
    organ_dofs_with(skeleton, organ, &OrganDofRule::default())
}

/// The degrees of freedom that affect `organ` under `rule`, in pose-vector order.
pub fn organ_dofs_with<'a>(
    skeleton: &HandSkeleton,
    organ: impl Into<OrganAnatomy<'a>>,
    rule: &OrganDofRule,
) -> Result<Vec<Dof>, PoseSpaceError> {
    let organ = organ.into();
    let attachments: Vec<BoneId> = organ.origin.iter().chain(organ.insertion).map(|r| r.bone).collect();
    for &b in &attachments {
        check_bone(skeleton, b)?;
    }
    let mut in_set = vec![false; skeleton.len()];
    match organ.kind {
        OrganKind::Envelope => return Ok(Dof::ALL.to_vec()),
        OrganKind::Tendon => {
            let digits: Vec<Digit> = match organ.tendon {
                Some(t) => vec![t.digit],
                None => attachments
                    .iter()
                    .filter_map(|b| skeleton.bones[b.0 as usize].digit)
                    .collect(),
            };
            if digits.is_empty() {
                return Ok(Dof::ALL.to_vec());
            }
            let mut dofs = Vec::new();
            for bone in skeleton
                .bones
                .iter()
                .filter(|b| b.digit.is_some_and(|d| digits.contains(&d)))
            {
                dofs.extend(bone_dofs(bone));
            }
            return Ok(in_pose_order(dofs));
        }
        OrganKind::Muscle => {
            if attachments.is_empty() {
                return Ok(Dof::ALL.to_vec());
            }
            spanning_subtree(skeleton, &attachments, &mut in_set)?;
            for _ in 0..rule.neighbour_joints {
                grow(skeleton, &mut in_set);
            }
        }
    }
    let mut dofs = Vec::new();
    for bone in &skeleton.bones {
        let (i, parent) = (bone.id.0 as usize, bone.parent.map(|p| p.0 as usize));
        if i < in_set.len() && in_set[i] && parent.is_some_and(|p| p < in_set.len() && in_set[p]) {
            dofs.extend(bone_dofs(bone));
        }
    }
    Ok(in_pose_order(dofs))
}

fn bone_dofs(bone: &crate::skeleton::Bone) -> impl Iterator<Item = Dof> {
    bone.flexion.into_iter().chain(bone.abduction.map(|(d, _)| d))
}

fn in_pose_order(mut dofs: Vec<Dof>) -> Vec<Dof> {
    dofs.sort_by_key(|d| d.index());
    dofs.dedup();
    dofs
}

fn check_bone(skeleton: &HandSkeleton, b: BoneId) -> Result<(), PoseSpaceError> {
    if (b.0 as usize) < skeleton.len() {
        Ok(())
    } else {
        Err(PoseSpaceError::UnknownBone {
            bone: b.0,
            n_bones: skeleton.len(),
        })
    }
}

/// The bones from `b` up to the root, `b` first.
fn path_to_root(skeleton: &HandSkeleton, b: BoneId) -> Result<Vec<usize>, PoseSpaceError> {
    let mut path = vec![b.0 as usize];
    let mut cur = b;
    while let Some(p) = skeleton.bones[cur.0 as usize].parent {
        check_bone(skeleton, p).map_err(|_| PoseSpaceError::BrokenSkeleton { bone: b.0 })?;
        if path.len() > skeleton.len() {
            return Err(PoseSpaceError::BrokenSkeleton { bone: b.0 });
        }
        path.push(p.0 as usize);
        cur = p;
    }
    Ok(path)
}

/// Marks the smallest subtree holding every bone of `bones` (non-empty).
fn spanning_subtree(skeleton: &HandSkeleton, bones: &[BoneId], in_set: &mut [bool]) -> Result<(), PoseSpaceError> {
    let paths = bones
        .iter()
        .map(|&b| path_to_root(skeleton, b))
        .collect::<Result<Vec<_>, _>>()?;
    // the deepest common ancestor: the first bone of the first path that every path holds
    let common = paths[0].iter().copied().find(|a| paths.iter().all(|p| p.contains(a)));
    for path in &paths {
        for &b in path {
            in_set[b] = true;
            if Some(b) == common {
                break;
            }
        }
    }
    Ok(())
}

/// Adds the parent and the children of every bone in the set.
fn grow(skeleton: &HandSkeleton, in_set: &mut [bool]) {
    let before = in_set.to_vec();
    for bone in &skeleton.bones {
        let i = bone.id.0 as usize;
        let Some(p) = bone.parent.map(|p| p.0 as usize) else {
            continue;
        };
        if i >= in_set.len() || p >= in_set.len() {
            continue;
        }
        if before[i] {
            in_set[p] = true;
        }
        if before[p] {
            in_set[i] = true;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::procedural::organs::hand_organs;

    fn dofs_of(name: &str, rule: OrganDofRule) -> Vec<Dof> {
        let sk = HandSkeleton::procedural_right_hand();
        let organs = hand_organs(&sk);
        let organ = organs.iter().find(|o| o.name == name).expect("organ exists");
        organ_dofs_with(&sk, organ, &rule).expect("valid organ")
    }

    #[test]
    fn envelope_sees_every_joint() {
        assert_eq!(dofs_of("skin", OrganDofRule::default()), Dof::ALL.to_vec());
    }

    #[test]
    fn thenar_spans_the_thumb_cmc_and_mcp() {
        assert_eq!(
            dofs_of("thenar", OrganDofRule::default()),
            vec![Dof::ThumbCmcFlexion, Dof::ThumbCmcAbduction, Dof::ThumbMcpFlexion]
        );
    }

    #[test]
    fn adductor_pollicis_spans_from_the_middle_metacarpal_to_the_thumb() {
        // origin on the middle metacarpal, insertion on the thumb's proximal
        // phalanx: the path goes through the carpus, the middle metacarpal has
        // no joint of its own, so only the thumb's joints are spanned
        assert_eq!(
            dofs_of("adductor_pollicis", OrganDofRule::default()),
            vec![Dof::ThumbCmcFlexion, Dof::ThumbCmcAbduction, Dof::ThumbMcpFlexion]
        );
    }

    #[test]
    fn lumbrical_spans_its_mcp_and_a_neighbour_step_adds_the_pip() {
        use Digit::Index;
        assert_eq!(
            dofs_of("lumbrical_1", OrganDofRule::default()),
            vec![Dof::McpFlexion(Index), Dof::McpAbduction(Index)]
        );
        assert_eq!(
            dofs_of("lumbrical_1", OrganDofRule { neighbour_joints: 1 }),
            vec![Dof::McpFlexion(Index), Dof::McpAbduction(Index), Dof::PipFlexion(Index)]
        );
    }

    #[test]
    fn tendon_group_sees_the_joints_of_its_digit() {
        use Digit::Ring;
        assert_eq!(
            dofs_of("tendon_ring_palmar", OrganDofRule::default()),
            vec![
                Dof::McpFlexion(Ring),
                Dof::McpAbduction(Ring),
                Dof::PipFlexion(Ring),
                Dof::DipFlexion(Ring)
            ]
        );
        assert_eq!(
            dofs_of("tendon_thumb_dorsal", OrganDofRule::default()),
            vec![
                Dof::ThumbCmcFlexion,
                Dof::ThumbCmcAbduction,
                Dof::ThumbMcpFlexion,
                Dof::ThumbIpFlexion
            ]
        );
    }

    #[test]
    fn first_dorsal_interosseous_spans_the_thumb_cmc_and_the_index_mcp() {
        // it arises from the thumb's and the index's metacarpals
        use Digit::Index;
        assert_eq!(
            dofs_of("dorsal_interosseous_1", OrganDofRule::default()),
            vec![
                Dof::ThumbCmcFlexion,
                Dof::ThumbCmcAbduction,
                Dof::McpFlexion(Index),
                Dof::McpAbduction(Index)
            ]
        );
        // the second arises from the index and middle metacarpals, which do not
        // move: only its insertion's MCP
        assert_eq!(
            dofs_of("dorsal_interosseous_2", OrganDofRule::default()),
            vec![Dof::McpFlexion(Digit::Middle), Dof::McpAbduction(Digit::Middle)]
        );
    }

    #[test]
    fn every_procedural_muscle_spans_at_least_one_joint() {
        let sk = HandSkeleton::procedural_right_hand();
        for organ in hand_organs(&sk).iter().filter(|o| o.kind == OrganKind::Muscle) {
            let dofs = organ_dofs(&sk, organ).unwrap();
            assert!(!dofs.is_empty() && dofs.len() < 5, "{}: {dofs:?}", organ.name);
        }
    }

    #[test]
    fn unknown_bone_is_a_typed_error() {
        let sk = HandSkeleton::procedural_right_hand();
        let region = BoneRegion {
            bone: BoneId(99),
            centre: nalgebra::Vector3::zeros(),
            radius: 0.01,
        };
        let organ = OrganAnatomy {
            kind: OrganKind::Muscle,
            origin: std::slice::from_ref(&region),
            insertion: &[],
            tendon: None,
        };
        assert_eq!(
            organ_dofs(&sk, organ),
            Err(PoseSpaceError::UnknownBone { bone: 99, n_bones: 20 })
        );
    }

    #[test]
    fn muscle_without_attachments_falls_back_to_every_joint() {
        let sk = HandSkeleton::procedural_right_hand();
        let organ = OrganAnatomy {
            kind: OrganKind::Muscle,
            origin: &[],
            insertion: &[],
            tendon: None,
        };
        assert_eq!(organ_dofs(&sk, organ).unwrap(), Dof::ALL.to_vec());
    }
}
