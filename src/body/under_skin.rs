//! The tendons stay under the skin: contact between the skin and the
//! tendons that run beneath it (organ against organ), on by default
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
//! under the skin. $\delta_v = \min(\delta, c^{rest} - s)$ keeps
//! the rest shape an equilibrium, free of contact, where a tendon lies
//! closer under the skin at rest (or outside it): such a tendon may come
//! [`REST_SLACK`] $s$ nearer before the skin pushes. Only the points with
//! the other surface within [`REACH_AT_REST`] at rest carry a spring. Every spring acts on one vertex or one skin triangle's
//! corners, so the Hessian's pattern does not change with the contact set.
//!
//! # References
//! - McAdams, A., Zhu, Y., Selle, A., Empey, M., Tamstorf, R., Teran, J.,
//!   Sifakis, E. (2011). Efficient elasticity for character skinning with
//!   contact and collisions. ACM TOG 30(4), 37.

use nalgebra::Vector3;
use rayon::prelude::*;

use super::BodySettings;
use super::skin_samples::{Sample, search_in_reach, skin_samples};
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

/// A point gets a spring only where the other surface lies within this of
/// it at rest, m: tissue moves a few millimetres against the tendons under
/// it, so the skin far from every tendon (most of it) is never searched
/// (5 mm; on the shipped hand 3,376 of the 8,777 skin points and 799 tendon
/// vertices keep one; at 10 mm, 6,190 and 994, for the same Newton
/// iterations on the main job).
const REACH_AT_REST: f64 = 5e-3;

/// How much nearer than at rest a tendon may come to the skin before the
/// skin pushes, where it lies nearer than the gap at rest, m: the rest shape
/// is an equilibrium, and a contact that touches at rest would switch on
/// and off with every small motion (at $100\mu\bar h$ the main job takes
/// 632 Newton iterations without slack, 519 at 0.2 mm and 386 without the
/// contact; 0.5 mm saves more, 462, but lets a middle extensor vertex out of
/// the drawn skin by up to 0.6 mm in 17 of `skin_cover`'s 500 frames;
/// 0.2 mm).
const REST_SLACK: f64 = 0.2e-3;

/// How far the planes lie apart for a pair whose clearance at rest was
/// `rest`: the gap, or less where the tendon lay nearer at rest (module
/// docs), m.
fn plane_depth(gap: f64, rest: f64) -> f64 {
    gap.min(rest - REST_SLACK)
}

/// What one side found: the other surface's point and normal there, and
/// this side's signed clearance (positive: the skin over the tendon) and
/// the distance between the two.
type Under = (Vector3<f64>, Vector3<f64>, f64, f64);

impl UnderSkin {
    /// Springs of `stiffness` on every point of the skin `skin` and every
    /// vertex of the tendon surfaces `tendons` whose corners `free` admits
    /// and that have the other surface within [`REACH_AT_REST`], pushed
    /// onto `atts`, for the body at rest `x`.
    pub fn new(
        skin: Vec<[u32; 3]>,
        tendons: Vec<[u32; 3]>,
        x: &[Vector3<f64>],
        free: impl Fn(usize) -> bool + Copy,
        stiffness: f64,
        atts: &mut Vec<Attachment>,
    ) -> Self {
        let spring = |sample: Sample| Spring {
            attachment: usize::MAX,
            sample,
            stiffness,
            rest: f64::INFINITY,
        };
        let skin_springs = skin_samples(&skin, x, free)
            .into_iter()
            .map(|(s, _)| spring(s))
            .collect();
        let mut vertices: Vec<u32> = tendons.iter().flatten().copied().collect();
        vertices.sort_unstable();
        vertices.dedup();
        let tendon_springs = vertices
            .into_iter()
            .filter(|&v| free(v as usize))
            .map(|v| {
                spring(Sample {
                    corners: [v; 3],
                    weights: [1.0, 0.0, 0.0],
                    len: 1,
                })
            })
            .collect();
        let mut this = Self {
            skin,
            tendons,
            skin_springs,
            tendon_springs,
        };
        // only the points with the other surface within reach at rest get a
        // spring, with their rest clearance
        let (on_skin, on_tendons) = this.find(x, REACH_AT_REST, None);
        let keep = |springs: Vec<Spring>, hits: Vec<Option<Under>>, atts: &mut Vec<Attachment>| -> Vec<Spring> {
            springs
                .into_iter()
                .zip(hits)
                .filter_map(|(s, hit)| {
                    let (_, _, rest, _) = hit?;
                    atts.push(s.sample.attachment(x));
                    Some(Spring {
                        attachment: atts.len() - 1,
                        rest,
                        ..s
                    })
                })
                .collect()
        };
        this.skin_springs = keep(std::mem::take(&mut this.skin_springs), on_skin, atts);
        this.tendon_springs = keep(std::mem::take(&mut this.tendon_springs), on_tendons, atts);
        this
    }

    /// For every skin spring, the tendon surface under it within `margin`;
    /// for every tendon spring, the skin over it; where `look` is given
    /// (one flag per spring, the skin's then the tendons'), only for the
    /// springs it flags.
    fn find(&self, x: &[Vector3<f64>], margin: f64, look: Option<&[bool]>) -> (Vec<Option<Under>>, Vec<Option<Under>>) {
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
        let n_skin = self.skin_springs.len();
        let find = |springs: &[Spring], first: usize, own: &TargetSurface, other: &TargetSurface, over: bool| {
            springs
                .par_iter()
                .enumerate()
                .map(|(i, s)| {
                    if look.is_some_and(|l| !l[first + i]) {
                        return None;
                    }
                    let p = s.sample.at(x);
                    let normal: Vector3<f64> = (0..s.sample.len as usize)
                        .map(|a| own.normals[s.sample.corners[a] as usize] * s.sample.weights[a])
                        .sum();
                    let hit = other.closest_where(&p, margin, |_| true)?;
                    // one surface's outer side under the other: the normals agree
                    let gap = hit.normal.dot(&(p - hit.point));
                    let clearance = if over { -gap } else { gap };
                    (normal.dot(&hit.normal) > 0.0).then_some((hit.point, hit.normal, clearance, hit.distance))
                })
                .collect::<Vec<Option<Under>>>()
        };
        let on_skin = find(&self.skin_springs, 0, &skin, &tendons, false);
        let on_tendons = find(&self.tendon_springs, n_skin, &tendons, &skin, true);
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
    /// the margin under the skin. `reach` and `frame_start` bound the
    /// searches as for the skin's self-contact
    /// ([`super::skin_samples::search_in_reach`]).
    pub fn place(
        &self,
        settings: &BodySettings,
        atts: &mut [Attachment],
        x: &[Vector3<f64>],
        reach: &mut Vec<bool>,
        frame_start: bool,
    ) -> usize {
        let n_skin = self.skin_springs.len();
        let n = n_skin + self.tendon_springs.len();
        let mut on_skin = search_in_reach(
            settings.self_contact_margin,
            reach,
            frame_start,
            n,
            |u: &Under| u.3,
            |radius, look| {
                let (mut hits, on_tendons) = self.find(x, radius, look);
                hits.extend(on_tendons);
                hits
            },
        );
        let on_tendons = on_skin.split_off(n_skin);
        let depth = |rest: f64| plane_depth(settings.under_skin_gap, rest);
        for (s, hit) in self.skin_springs.iter().zip(on_skin) {
            let att = &mut atts[s.attachment];
            match hit {
                Some((q, n, c, _)) => {
                    att.normal = Some(n);
                    att.target = q + n * (0.5 * (c + depth(s.rest)));
                    att.stiffness = s.stiffness;
                }
                None => att.stiffness = 0.0,
            }
        }
        let mut near = 0;
        for (s, hit) in self.tendon_springs.iter().zip(on_tendons) {
            let att = &mut atts[s.attachment];
            match hit {
                Some((q, n, c, _)) => {
                    att.normal = Some(-n);
                    att.target = q - n * (0.5 * (c + depth(s.rest)));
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
        let (rest, skin, tendons) = layers(2.8e-3);
        let mut atts = Vec::new();
        let c = UnderSkin::new(skin, tendons, &rest, |_| true, 10.0, &mut atts);
        assert_eq!(c.attachments(), 0..atts.len());
        assert_eq!(
            atts.len(),
            4 + 5 + 2 + 4,
            "skin vertices, edge midpoints and centroids, and tendon vertices"
        );
        // the tendon pushed up to 0.2 mm under the skin (it lay 2.8 mm under at rest)
        let (mut x, _, _) = layers(0.2e-3);
        c.place(&settings, &mut atts, &x, &mut Vec::new(), false);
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
        assert!(1.2 * gap < settings.self_contact_margin);
        for v in 4..8 {
            x[v].z = -1.2 * gap;
        }
        assert_eq!(c.place(&settings, &mut atts, &x, &mut Vec::new(), false), 4);
        assert!(atts.iter().all(|a| a.energy(&x) == 0.0));
    }

    #[test]
    fn a_tendon_nearer_than_the_gap_at_rest_keeps_its_rest_depth() {
        let settings = BodySettings::default();
        let (rest, skin, tendons) = layers(0.1e-3);
        let mut atts = Vec::new();
        let c = UnderSkin::new(skin, tendons, &rest, |_| true, 10.0, &mut atts);
        c.place(&settings, &mut atts, &rest, &mut Vec::new(), false);
        assert!(atts.iter().all(|a| a.stiffness > 0.0 && a.energy(&rest) == 0.0));
    }

    #[test]
    fn surfaces_that_do_not_lie_one_under_the_other_are_left_alone() {
        let settings = BodySettings::default();
        // the tendon square turned over (normal -z): skin facing skin, not a tendon under skin
        let (rest, skin, _) = layers(1e-3);
        let flipped = vec![[4, 6, 5], [4, 7, 6]];
        let mut atts = Vec::new();
        let c = UnderSkin::new(skin, flipped, &rest, |_| true, 10.0, &mut atts);
        assert_eq!(c.place(&settings, &mut atts, &rest, &mut Vec::new(), false), 0);
        assert!(atts.is_empty(), "{} springs", atts.len());
        // nor do surfaces beyond reach at rest
        let (rest, skin, tendons) = layers(REACH_AT_REST * 1.01);
        let c = UnderSkin::new(skin, tendons, &rest, |_| true, 10.0, &mut atts);
        assert_eq!(c.place(&settings, &mut atts, &rest, &mut Vec::new(), false), 0);
        assert!(atts.is_empty(), "{} springs", atts.len());
    }

    #[test]
    fn a_tendon_nearer_than_the_gap_at_rest_may_come_the_slack_nearer_before_the_skin_pushes() {
        let settings = BodySettings::default();
        let rest_depth = 1e-3;
        assert!(rest_depth < settings.under_skin_gap);
        let (rest, skin, tendons) = layers(rest_depth);
        let mut atts = Vec::new();
        let c = UnderSkin::new(skin, tendons, &rest, |_| true, 10.0, &mut atts);
        let pressed = |depth: f64, atts: &mut Vec<Attachment>| {
            let (x, _, _) = layers(depth);
            c.place(&settings, atts, &x, &mut Vec::new(), false);
            atts.iter().filter(|a| a.energy(&x) > 0.0).count()
        };
        assert_eq!(pressed(rest_depth, &mut atts), 0);
        assert_eq!(pressed(rest_depth - 0.9 * REST_SLACK, &mut atts), 0);
        assert_eq!(pressed(rest_depth - 1.1 * REST_SLACK, &mut atts), atts.len());
    }

    #[test]
    fn the_frame_start_finds_the_tendons_within_reach_and_the_later_placements_look_only_there() {
        let settings = BodySettings::default();
        let margin = settings.self_contact_margin;
        let (rest, skin, tendons) = layers(1.5 * margin);
        let mut atts = Vec::new();
        let c = UnderSkin::new(skin, tendons, &rest, |_| true, 10.0, &mut atts);
        let mut reach = Vec::new();
        // beyond the margin but within twice it: found, no plane yet
        assert_eq!(c.place(&settings, &mut atts, &rest, &mut reach, true), 0);
        assert_eq!(reach.len(), atts.len());
        assert!(reach.iter().all(|&r| r));
        assert!(atts.iter().all(|a| a.stiffness == 0.0));
        // nearer within the frame: the planes, as a search everywhere finds them
        let (x, _, _) = layers(0.5 * margin);
        assert_eq!(c.place(&settings, &mut atts, &x, &mut reach, false), 4);
        let everywhere = atts.clone();
        c.place(&settings, &mut atts, &x, &mut Vec::new(), false);
        assert_eq!(atts, everywhere);
        // beyond twice the margin at the frame's start: the later placements look nowhere
        let (far, _, _) = layers(2.5 * margin);
        c.place(&settings, &mut atts, &far, &mut reach, true);
        assert!(reach.iter().all(|&r| !r));
        assert_eq!(c.place(&settings, &mut atts, &x, &mut reach, false), 0);
        assert!(atts.iter().all(|a| a.stiffness == 0.0));
    }
}
