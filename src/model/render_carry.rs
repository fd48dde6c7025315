//! The bones' share in carrying the skin that the coarse mesh misses.
//!
//! A render-surface vertex $p$ outside the simulation mesh hangs at a rest
//! offset $d$ from the closest point $q$ of the mesh's boundary
//! ([`super::render_surface`]). Between $q$ and the nearest bone there is
//! tissue the mesh does have, of thickness $t = \max(0, \min_b \phi_b(q))$
//! ($\phi_b$ the bones' rest SDFs); between $q$ and $p$ tissue it does not,
//! of thickness $|d|$. The mesh's deformation at $q$ is evidence for the
//! missing tissue only in proportion to how much of the tissue under $p$ it
//! holds; the rest moves with the bones. So the vertex is drawn at
//! $$p(x) = (1 - \alpha)\,\Big(\sum_i w_i x_{t_i} + R_t d\Big) + \alpha \sum_b \beta_b\, T_b T_b^{0\,-1} p,
//! \qquad \alpha = \frac{|d|}{|d| + t},$$
//! with the linear-blend-skinning weights $\beta_b$ of [`super::skinning`]
//! (the nearest bones' surfaces, $\beta \propto (\phi_b + 2\,\text{mm})^{-2}$)
//! and $T_b$, $T_b^0$ the posed and rest bone transforms. Inside the mesh
//! ($d = 0$) $\alpha = 0$; where $q$ lies on a bone (the coarse envelope has
//! no tissue between the skin and the bone, as over the phalanges of the
//! level-0 fingers) $\alpha = 1$. At rest $p(X) = p$ either way.
//!
//! The rule is chosen at the 10 example poses over a cut-off
//! $\alpha = \min(1, |d|/3\,\text{mm})$ and $\alpha = d^2/(d^2+t^2)$
//! (`cargo run --release -p handsim-lab --example pose_space_accuracy --
//! --examples --frames 4 --scans assets/hand/scans`): with it the skin's
//! largest distance from the scans is 7.2 mm and its mean 0.229 mm, against
//! 11.2 and 0.242 mm with the coarse boundary point carrying alone; at the 9
//! held-out poses 6.28 and 0.267 mm. Carrying every vertex with the bones
//! alone is far worse (0.79 mm mean at the held-out poses): the simulation
//! carries the tissue the mesh has.
//!
//! # References
//! - Magnenat-Thalmann, N., Laperrière, R., Thalmann, D. (1988). Joint-dependent local deformations for hand animation and object grasping. Graphics Interface.

use nalgebra::{Isometry3, Point3, Vector3};

use super::skinning::CarryWeights;
use crate::mesher::sdf::Sdf;
use crate::model::bone_shape::bone_sdfs;
use crate::skeleton::HandSkeleton;

/// Per render vertex: its bones' skinning weights and their share $\alpha$.
#[derive(Clone, Debug, PartialEq)]
pub struct BoneCarry {
    weights: CarryWeights,
    /// (n_vertices) $\alpha$, in \[0, 1\].
    share: Vec<f64>,
    /// Inverse rest transforms of the bones, bone from hand.
    rest_inverse: Vec<Isometry3<f64>>,
}

impl BoneCarry {
    /// The carrying of render vertices at rest positions `vertices` with rest
    /// offsets `offsets` (zero inside the mesh) by the bones of `skeleton`.
    pub fn new(vertices: &[Vector3<f64>], offsets: &[Vector3<f64>], skeleton: &HandSkeleton) -> Self {
        let rest = skeleton.rest_transforms();
        let bones = bone_sdfs(skeleton, &rest);
        let share = vertices
            .iter()
            .zip(offsets)
            .map(|(p, d)| {
                let missing = d.norm();
                if missing == 0.0 {
                    return 0.0;
                }
                let q = p - d;
                let held = bones
                    .iter()
                    .map(|s| s.distance(&q))
                    .fold(f64::INFINITY, f64::min)
                    .max(0.0);
                missing / (missing + held)
            })
            .collect();
        Self {
            weights: CarryWeights::new(vertices, &bones),
            share,
            rest_inverse: rest.iter().map(Isometry3::inverse).collect(),
        }
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.share.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.share.is_empty()
    }

    /// The bones' share $\alpha$ of vertex `v`.
    pub fn share(&self, v: usize) -> f64 {
        self.share[v]
    }

    /// Number of bones the rest transforms were taken for.
    pub fn n_bones(&self) -> usize {
        self.rest_inverse.len()
    }

    /// Blends `sim` (the mesh-carried positions, one per vertex) toward the
    /// bones' motion of the rest positions `rest` at posed bone transforms
    /// `bones` (hand from bone, the skeleton's order).
    pub fn blend(&self, rest: &[Vector3<f64>], bones: &[Isometry3<f64>], sim: &mut [Vector3<f64>]) {
        let motion: Vec<Isometry3<f64>> = bones.iter().zip(&self.rest_inverse).map(|(t, r)| t * r).collect();
        for (v, p) in sim.iter_mut().enumerate() {
            let a = self.share[v];
            if a == 0.0 {
                continue;
            }
            let q = Point3::from(rest[v]);
            let skinned: Vector3<f64> = self
                .weights
                .of(v)
                .iter()
                .filter(|(_, w)| *w > 0.0)
                .map(|&(b, w)| w * (motion[b as usize] * q).coords)
                .sum();
            *p = *p * (1.0 - a) + skinned * a;
        }
    }
}
