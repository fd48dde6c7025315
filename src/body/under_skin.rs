//! The tendons stay under the skin: contact between the skin and the
//! tendons that run beneath it (organ against organ). Off by default
//! ([`super::BodySettings::under_skin`]).
//!
//! Over a flexed knuckle the extensor tendons take the chord across the
//! joint while the skin, soft and coarse, is drawn over the bone; without
//! contact between them the tendon passes out through the skin (on the
//! shipped hand, extensor vertices up to 2.4 mm outside the drawn skin in 74
//! of 500 test frames). The tendon and the envelope overlap in space (the
//! envelope's lattice is not cut around the tendons), so nothing else keeps
//! them apart.
//!
//! **Method.** The mid-plane penalty of the skin's self-contact
//! ([`super::self_contact`], after McAdams et al. 2011) between two surfaces
//! that lie one under the other rather than face to face: every skin point
//! ([`super::skin_samples`]) and every free tendon surface vertex carries a
//! unilateral plane spring ([`crate::fem::Attachment::contact`]). When the
//! planes are placed (with the other contact planes), a skin point whose
//! nearest tendon surface within the margin turns its outer side to it
//! (the two outward normals agree) gets the plane halfway between, moved
//! out by half the gap $\delta$: $t = q + n\,\tfrac12(c + \delta_v)$ with
//! $q, n$ the tendon's nearest point and normal and $c = n^T(p - q)$ the
//! skin's clearance over it; a tendon vertex under skin gets the mirror
//! plane, so both stop at the same plane, the tendon at least $\delta_v$
//! under the skin. $\delta_v = \min(\delta, c^{rest})$ keeps the rest shape
//! an equilibrium where a tendon lies closer under the skin at rest
//! (or outside it). Every spring acts on one vertex or one skin triangle's
//! corners, so the Hessian's pattern does not change with the contact set.
//!
//! # References
//! - McAdams, A., Zhu, Y., Selle, A., Empey, M., Tamstorf, R., Teran, J.,
//!   Sifakis, E. (2011). Efficient elasticity for character skinning with
//!   contact and collisions. ACM TOG 30(4), 37.

use nalgebra::Vector3;
use rayon::prelude::*;

use super::BodySettings;
use super::skin_samples::{Sample, skin_samples};
use crate::fem::Attachment;
use crate::geometry::TargetSurface;

/// One spring: its attachment, the point it acts on (a skin sample, or a
/// tendon vertex as a one-corner sample), its stiffness and its clearance
/// at rest (m; infinite where the other surface is out of reach).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Spring {
    attachment: usize,
    sample: Sample,
    stiffness: f64,
    rest: f64,
}

/// The contact between the skin and the tendons under it.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct UnderSkin {
    /// Skin triangles, combined ids, outward.
    skin: Vec<[u32; 3]>,
    /// Tendon surface triangles, combined ids, outward.
    tendons: Vec<[u32; 3]>,
    skin_springs: Vec<Spring>,
    tendon_springs: Vec<Spring>,
}

/// What one side found: the other surface's point and normal there, and
/// this side's signed clearance (positive: the skin over the tendon).
type Under = (Vector3<f64>, Vector3<f64>, f64);

impl UnderSkin {
    /// Springs of `stiffness` on every point of the skin `skin` and every
    /// vertex of the tendon surfaces `tendons` whose corners `free` admits,
    /// pushed onto `atts`, for the body at rest `x`.
    pub fn new(
        skin: Vec<[u32; 3]>,
        tendons: Vec<[u32; 3]>,
        x: &[Vector3<f64>],
        free: impl Fn(usize) -> bool + Copy,
        stiffness: f64,
        settings: &BodySettings,
        atts: &mut Vec<Attachment>,
    ) -> Self {
        let spring = |sample: Sample, atts: &mut Vec<Attachment>| {
            atts.push(sample.attachment(x));
            Spring {
                attachment: atts.len() - 1,
                sample,
                stiffness,
                rest: f64::INFINITY,
            }
        };
        let skin_springs = skin_samples(&skin, x, free)
            .into_iter()
            .map(|(s, _)| spring(s, atts))
            .collect();
        let mut vertices: Vec<u32> = tendons.iter().flatten().copied().collect();
        vertices.sort_unstable();
        vertices.dedup();
        let tendon_springs = vertices
            .into_iter()
            .filter(|&v| free(v as usize))
            .map(|v| {
                let s = Sample {
                    corners: [v; 3],
                    weights: [1.0, 0.0, 0.0],
                    len: 1,
                };
                spring(s, atts)
            })
            .collect();
        let mut this = Self {
            skin,
            tendons,
            skin_springs,
            tendon_springs,
        };
        let (on_skin, on_tendons) = this.find(x, settings.self_contact_margin);
        for (s, hit) in this.skin_springs.iter_mut().zip(on_skin) {
            s.rest = hit.map_or(f64::INFINITY, |h| h.2);
        }
        for (s, hit) in this.tendon_springs.iter_mut().zip(on_tendons) {
            s.rest = hit.map_or(f64::INFINITY, |h| h.2);
        }
        this
    }

    /// For every skin spring, the tendon surface under it within `margin`;
    /// for every tendon spring, the skin over it.
    fn find(&self, x: &[Vector3<f64>], margin: f64) -> (Vec<Option<Under>>, Vec<Option<Under>>) {
        if self.skin.is_empty() || self.tendons.is_empty() {
            return (
                vec![None; self.skin_springs.len()],
                vec![None; self.tendon_springs.len()],
            );
        }
        let skin = TargetSurface::from_mesh_faces(x, &self.skin);
        let tendons = TargetSurface::from_mesh_faces(x, &self.tendons);
        // the springs on `own`'s points against the `other` surface within
        // the margin, where it lies under (`over` false) or over the point;
        // the clearance is positive with the skin over the tendon
        let find = |springs: &[Spring], own: &TargetSurface, other: &TargetSurface, over: bool| -> Vec<Option<Under>> {
            springs
                .par_iter()
                .map(|s| {
                    let p = s.sample.at(x);
                    let normal: Vector3<f64> = (0..s.sample.len as usize)
                        .map(|a| own.normals[s.sample.corners[a] as usize] * s.sample.weights[a])
                        .sum();
                    let hit = other.closest_where(&p, margin, |_| true)?;
                    // one surface's outer side under the other: the normals agree
                    let gap = hit.normal.dot(&(p - hit.point));
                    (normal.dot(&hit.normal) > 0.0).then_some((hit.point, hit.normal, if over { -gap } else { gap }))
                })
                .collect()
        };
        let on_skin = find(&self.skin_springs, &skin, &tendons, false);
        let on_tendons = find(&self.tendon_springs, &tendons, &skin, true);
        (on_skin, on_tendons)
    }

    /// The springs' attachments: the skin's, then the tendons' (contiguous).
    #[cfg(test)]
    pub fn attachments(&self) -> std::ops::Range<usize> {
        let first = self
            .skin_springs
            .first()
            .or(self.tendon_springs.first())
            .map_or(0, |s| s.attachment);
        first..first + self.skin_springs.len() + self.tendon_springs.len()
    }

    /// Places every spring's plane for the body at `x` (module docs) and
    /// switches the others off; returns how many tendon vertices lie within
    /// the margin under the skin.
    pub fn place(&self, settings: &BodySettings, atts: &mut [Attachment], x: &[Vector3<f64>]) -> usize {
        let (on_skin, on_tendons) = self.find(x, settings.self_contact_margin);
        let gap = settings.under_skin_gap;
        for (s, hit) in self.skin_springs.iter().zip(on_skin) {
            let att = &mut atts[s.attachment];
            match hit {
                Some((q, n, c)) => {
                    att.normal = Some(n);
                    att.target = q + n * (0.5 * (c + gap.min(s.rest)));
                    att.stiffness = s.stiffness;
                }
                None => att.stiffness = 0.0,
            }
        }
        let mut near = 0;
        for (s, hit) in self.tendon_springs.iter().zip(on_tendons) {
            let att = &mut atts[s.attachment];
            match hit {
                Some((q, n, c)) => {
                    att.normal = Some(-n);
                    att.target = q - n * (0.5 * (c + gap.min(s.rest)));
                    att.stiffness = s.stiffness;
                    near += 1;
                }
                None => att.stiffness = 0.0,
            }
        }
        near
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A skin square (normal +z) at z = 0 and a tendon square (normal +z,
    /// its outer side up) `depth` below it, each two triangles.
    /// Positions, skin triangles, tendon triangles.
    type Layers = (Vec<Vector3<f64>>, Vec<[u32; 3]>, Vec<[u32; 3]>);

    fn layers(depth: f64) -> Layers {
        let s = 1e-2;
        let x = vec![
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(s, 0.0, 0.0),
            Vector3::new(s, s, 0.0),
            Vector3::new(0.0, s, 0.0),
            Vector3::new(0.0, 0.0, -depth),
            Vector3::new(s, 0.0, -depth),
            Vector3::new(s, s, -depth),
            Vector3::new(0.0, s, -depth),
        ];
        (x, vec![[0, 1, 2], [0, 2, 3]], vec![[4, 5, 6], [4, 6, 7]])
    }

    #[test]
    fn skin_and_tendon_meet_at_the_mid_plane_with_the_gap_between() {
        let settings = BodySettings::default();
        let (rest, skin, tendons) = layers(2e-3);
        let mut atts = Vec::new();
        let c = UnderSkin::new(skin, tendons, &rest, |_| true, 10.0, &settings, &mut atts);
        assert_eq!(c.attachments(), 0..atts.len());
        // the tendon pushed up to 0.2 mm under the skin (it lay 2 mm under at rest)
        let (mut x, _, _) = layers(0.2e-3);
        c.place(&settings, &mut atts, &x);
        let gap = settings.under_skin_gap;
        for a in &atts {
            assert!(a.stiffness > 0.0);
            let n = a.normal.unwrap();
            assert!((n.z.abs() - 1.0).abs() < 1e-12);
            // every plane is the mid-plane shifted by half the gap toward its own side
            let mid = -0.1e-3;
            let expect = if n.z > 0.0 { mid + 0.5 * gap } else { mid - 0.5 * gap };
            assert!((a.target.z - expect).abs() < 1e-12, "{} vs {expect}", a.target.z);
        }
        // pressed: both sides' springs push, each toward its own side
        let pressed = atts.iter().filter(|a| a.energy(&x) > 0.0).count();
        assert_eq!(pressed, atts.len());
        // apart by more than the gap (and within the margin): no force
        for v in 4..8 {
            x[v].z = -1.0e-3;
        }
        c.place(&settings, &mut atts, &x);
        assert!(atts.iter().all(|a| a.energy(&x) == 0.0));
    }

    #[test]
    fn a_tendon_nearer_than_the_gap_at_rest_keeps_its_rest_depth() {
        let settings = BodySettings::default();
        let (rest, skin, tendons) = layers(0.1e-3);
        let mut atts = Vec::new();
        let c = UnderSkin::new(skin, tendons, &rest, |_| true, 10.0, &settings, &mut atts);
        c.place(&settings, &mut atts, &rest);
        assert!(atts.iter().all(|a| a.stiffness > 0.0 && a.energy(&rest) == 0.0));
    }

    #[test]
    fn surfaces_that_do_not_lie_one_under_the_other_are_left_alone() {
        let settings = BodySettings::default();
        // the tendon square turned over (normal -z): skin facing skin, not a tendon under skin
        let (rest, skin, _) = layers(1e-3);
        let flipped = vec![[4, 6, 5], [4, 7, 6]];
        let mut atts = Vec::new();
        let c = UnderSkin::new(skin, flipped, &rest, |_| true, 10.0, &settings, &mut atts);
        assert_eq!(c.place(&settings, &mut atts, &rest), 0);
        assert!(atts.iter().all(|a| a.stiffness == 0.0));
    }
}
