//! Linear-blend skinning of points by the bones (Magnenat-Thalmann et al.
//! 1988): each point moves with a blend of its nearest bones' rigid motions,
//! $$x_i \leftarrow \sum_b w_{ib}\, \Delta_b\, x_i,\qquad \Delta_b = T_b^{new} (T_b^{old})^{-1}.$$
//!
//! Two users: the body's warm start carries the tissue with the bones
//! between frames, which puts the ties on their targets and the rest of the
//! tissue close to its new equilibrium, so that Newton starts near its
//! quadratic phase (`body`); and the render surface's vertices outside the
//! simulation mesh take the bones' share of their motion
//! ([`super::render_carry`]).
//!
//! The weights are fixed at rest: for each vertex the [`CARRY_BONES`] bones
//! whose surfaces ([`crate::model::bone_shape::bone_sdf`]) are nearest, with
//! $w_{ib} \propto (d_{ib} + \epsilon)^{-2}$, $\epsilon = 2$ mm, normalized; bones
//! more than [`CARRY_REACH`] farther than the nearest get no weight.
//!
//! # References
//! - Magnenat-Thalmann, N., Laperrière, R., Thalmann, D. (1988). Joint-dependent local deformations for hand animation and object grasping. Graphics Interface.

use nalgebra::{Isometry3, Point3, Vector3};

use crate::mesher::sdf::Sdf;

/// Bones that carry a vertex.
pub const CARRY_BONES: usize = 3;
/// A bone this much farther from a vertex than its nearest bone does not carry it, m.
pub const CARRY_REACH: f64 = 10e-3;
const EPSILON: f64 = 2e-3;

/// Per vertex: up to [`CARRY_BONES`] (bone index, weight), weights summing to one.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CarryWeights {
    weights: Vec<[(u16, f64); CARRY_BONES]>,
}

impl CarryWeights {
    /// The weights of `vertices` (rest positions) for bones whose rest surfaces are `bones`.
    pub fn new<S: Sdf>(vertices: &[Vector3<f64>], bones: &[S]) -> Self {
        let weights = vertices
            .iter()
            .map(|p| {
                let mut near: Vec<(u16, f64)> = bones
                    .iter()
                    .enumerate()
                    .map(|(b, s)| (b as u16, s.distance(p).max(0.0)))
                    .collect();
                near.sort_by(|a, b| a.1.total_cmp(&b.1));
                let d0 = near.first().map_or(0.0, |n| n.1);
                let mut w = [(0u16, 0.0); CARRY_BONES];
                let mut sum = 0.0;
                for (slot, &(b, d)) in w.iter_mut().zip(near.iter().filter(|n| n.1 <= d0 + CARRY_REACH)) {
                    let wi = (d + EPSILON).powi(-2);
                    *slot = (b, wi);
                    sum += wi;
                }
                for slot in &mut w {
                    slot.1 /= sum;
                }
                w
            })
            .collect();
        Self { weights }
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.weights.len()
    }

    /// Whether there are no vertices.
    pub fn is_empty(&self) -> bool {
        self.weights.is_empty()
    }

    /// The (bone, weight) pairs of vertex `v` (zero weights included).
    pub fn of(&self, v: usize) -> &[(u16, f64); CARRY_BONES] {
        &self.weights[v]
    }

    /// Moves every vertex of `x` by the blend of its bones' increments from
    /// `old` to `new` bone transforms.
    pub fn carry(&self, old: &[Isometry3<f64>], new: &[Isometry3<f64>], x: &mut [Vector3<f64>]) {
        let delta: Vec<Isometry3<f64>> = old.iter().zip(new).map(|(o, n)| n * o.inverse()).collect();
        if delta
            .iter()
            .all(|d| d.translation.vector.norm() == 0.0 && d.rotation.angle() == 0.0)
        {
            return;
        }
        for (p, w) in x.iter_mut().zip(&self.weights) {
            let q = Point3::from(*p);
            *p = w
                .iter()
                .filter(|(_, wi)| *wi > 0.0)
                .map(|&(b, wi)| wi * (delta[b as usize] * q).coords)
                .sum();
        }
    }

    /// Turns every displacement of `d` (one per vertex) by the blend of its
    /// bones' rotations from `old` to `new` bone transforms: the linear part
    /// of [`Self::carry`], so that carrying $x + d$ gives carried $x$ plus
    /// this $d$.
    pub fn carry_vectors(&self, old: &[Isometry3<f64>], new: &[Isometry3<f64>], d: &mut [Vector3<f64>]) {
        let turn: Vec<_> = old
            .iter()
            .zip(new)
            .map(|(o, n)| n.rotation * o.rotation.inverse())
            .collect();
        for (v, w) in d.iter_mut().zip(&self.weights) {
            *v = w
                .iter()
                .filter(|(_, wi)| *wi > 0.0)
                .map(|&(b, wi)| wi * (turn[b as usize] * *v))
                .sum();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesher::sdf::Sphere;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn weights_sum_to_one_and_a_rigid_motion_of_all_bones_is_exact() {
        let bones = [
            Sphere::new(Vector3::new(0.0, 0.0, 0.0), 5e-3),
            Sphere::new(Vector3::new(0.02, 0.0, 0.0), 5e-3),
        ];
        let x0: Vec<Vector3<f64>> = (0..20).map(|i| Vector3::new(i as f64 * 1.5e-3, 6e-3, 0.0)).collect();
        let w = CarryWeights::new(&x0, &bones);
        for v in 0..w.len() {
            let s: f64 = w.of(v).iter().map(|p| p.1).sum();
            assert!((s - 1.0).abs() < 1e-12);
        }
        let old = [Isometry3::identity(); 2];
        let m = Isometry3::from_parts(
            Translation3::new(0.01, -0.02, 0.003),
            UnitQuaternion::from_euler_angles(0.3, -0.2, 0.5),
        );
        let mut x = x0.clone();
        w.carry(&old, &[m, m], &mut x);
        for (a, b) in x.iter().zip(&x0) {
            assert!((a - (m * Point3::from(*b)).coords).norm() < 1e-12);
        }
        // only the second bone moves: the vertex next to it follows it, the one at the first stays
        let mut x = x0.clone();
        w.carry(&old, &[Isometry3::identity(), m], &mut x);
        assert!((x[0] - x0[0]).norm() < 0.1 * (m * Point3::from(x0[0])).coords.metric_distance(&x0[0]));
        let last = x0.len() - 1;
        let moved = (m * Point3::from(x0[last])).coords;
        assert!((x[last] - moved).norm() < 0.1 * (moved - x0[last]).norm());
        // carrying x + d is carrying x plus the turned d
        let d: Vec<Vector3<f64>> = (0..x0.len())
            .map(|i| Vector3::new(1e-4, -2e-4 * i as f64, 3e-4))
            .collect();
        let new = [m, Isometry3::rotation(Vector3::new(0.0, 0.4, 0.1))];
        let (mut a, mut b, mut turned) = (x0.clone(), x0.clone(), d.clone());
        a.iter_mut().zip(&d).for_each(|(p, v)| *p += v);
        w.carry(&old, &new, &mut a);
        w.carry(&old, &new, &mut b);
        w.carry_vectors(&old, &new, &mut turned);
        for i in 0..x0.len() {
            assert!((a[i] - b[i] - turned[i]).norm() < 1e-15, "vertex {i}");
        }
    }
}
