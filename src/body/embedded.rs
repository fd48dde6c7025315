//! The envelope's vertices embedded in the bones: the bones lie inside the
//! fat (the envelope fills the whole hand, McAdams et al. 2011), and its
//! vertices inside a bone's shaft, or in the envelope's origin regions (the
//! forearm's end), move with that bone exactly. They are Dirichlet
//! conditions, frozen out of the solve ([`crate::solver::frozen`]) together
//! with whatever a scene freezes ([`HandBody::frozen_with`]), and put where
//! their bone takes them before each solve ([`HandBody::place_prescribed`]).
//!
//! # References
//! - McAdams, A., Zhu, Y., Selle, A., Empey, M., Tamstorf, R., Teran, J., Sifakis, E. (2011). Efficient elasticity for character skinning with contact and collisions. ACM TOG 30(4).

use nalgebra::{Isometry3, Point3, Vector3};

use super::HandBody;
use crate::skeleton::BoneId;

/// How far beyond a joint's articular ball an envelope vertex inside a bone
/// is still left free, m: both bones of the joint turn about its centre, so
/// the tissue in and just around the ball belongs to neither (1 mm).
pub(super) const JOINT_BALL_MARGIN: f64 = 1e-3;

/// A vertex that moves with a bone exactly (a Dirichlet condition).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Prescribed {
    pub vertex: usize,
    pub bone: BoneId,
    /// Its rest position in the bone's frame, m.
    pub local: Vector3<f64>,
}

impl HandBody {
    /// `mask` (one flag per vertex of the body's problem, true where frozen;
    /// `None`: nothing) with the vertices the bones move exactly frozen as
    /// well: what [`crate::solver::QuasistaticProblem::set_frozen`] gets for this body, so
    /// that a scene's frozen tissue does not free them. `None` when nothing
    /// is frozen.
    pub fn frozen_with(&self, mask: Option<Vec<bool>>) -> Option<Vec<bool>> {
        if self.prescribed.is_empty() {
            return mask;
        }
        let n = self.organs.last().map_or(0, |o| o.vertices.end);
        let mut m = mask.unwrap_or_else(|| vec![false; n]);
        for p in &self.prescribed {
            if let Some(f) = m.get_mut(p.vertex) {
                *f = true;
            }
        }
        Some(m)
    }

    /// How many envelope vertices the bones move exactly
    /// ([`super::BodySettings::prescribe_embedded`]).
    pub fn n_prescribed(&self) -> usize {
        self.prescribed.len()
    }

    /// Puts every vertex the bones move exactly where its bone at
    /// `transforms` takes it.
    pub(super) fn place_prescribed(&self, transforms: &[Isometry3<f64>], x: &mut [Vector3<f64>]) {
        for p in &self.prescribed {
            if let (Some(t), Some(v)) = (transforms.get(p.bone.0 as usize), x.get_mut(p.vertex)) {
                *v = (t * Point3::from(p.local)).coords;
            }
        }
    }
}
