//! Skin self-contact: a finger's skin does not pass into its neighbour's,
//! nor a fingertip into the palm.
//!
//! **Method.** Penalty contact against the other surface's tangent plane,
//! detected again as the solve goes, after McAdams et al. (2011), who keep
//! the skin of skinned characters out of itself with penalty springs to the
//! closest point of the colliding surface, found once per step. Every skin
//! vertex $v$ (a vertex of the envelope's boundary that is not tied or
//! embedded) carries one unilateral plane spring
//! ([`crate::fem::Attachment::contact`], the same $C^1$ energy
//! $\frac{k}{2}\min(0, g)^2$ as the tissue-on-bone contact of
//! [`super::contact`], whose gradient and Hessian are finite-difference
//! tested with the assembly). When placed, its plane is the tangent plane of
//! the nearest skin point $q$ that is not $v$'s own neighbourhood and faces
//! it, moved out along that point's normal $n$ by the gap $\delta$:
//! $t = q + \delta_v\, n$, $g = n^T(x_v - t)$. Between two touching fingers
//! both sides carry planes, so each pushes the other.
//!
//! - *Own neighbourhood*: the skin within
//!   [`super::BodySettings::self_contact_exclusion`] of $v$ along the skin
//!   at rest (a geodesic ball, bounded Dijkstra on the skin's edges). Along
//!   the skin, a finger's side is far from its neighbour's (around the web)
//!   even where they are close in space.
//! - *Facing*: the vertex normal of $v$ and the skin normal at $q$ point
//!   against each other (a positive dot product is skin beside skin, as in
//!   a crease, not skin against skin).
//! - *Range*: only skin nearer than
//!   [`super::BodySettings::self_contact_margin`] is looked for (a BVH over
//!   the posed skin triangles, [`crate::geometry::TargetSurface`], branch and
//!   bound from that radius), and a vertex deeper than the margin behind the
//!   other skin is not found: the planes are placed at every frame's first
//!   Newton steps, from a state that was free of contact the frame before.
//! - *Rest*: the rest shape is an equilibrium. A vertex whose facing skin is
//!   nearer than $\delta$ at rest (deep in a web) gets its plane at its rest
//!   clearance, $\delta_v = \min(\delta, g_v^{rest})$.
//!
//! **Why this and not a barrier.** Incremental Potential Contact (Li et al.
//! 2020) couples the four vertices of every vertex–triangle pair in the
//! Hessian, so its sparsity pattern changes with the contact set and each
//! change redoes the symbolic analysis of the sparse Cholesky factor, and it
//! filters every line search by continuous collision detection. A plane
//! spring acts on one vertex: its Hessian is a diagonal block, present in the
//! pattern whatever the contact set, so a changing contact set costs the
//! detection alone (measured in `docs/performance.md`). The price is that a
//! contact between two moving surfaces is made consistent by re-placing the
//! planes (at the first Newton steps and the contact rounds of
//! [`super::HandBody::solve`]) rather than within one Newton solve, and that
//! a penalty leaves a small penetration under load, which the gap $\delta$
//! absorbs: the drawn skin, embedded in the simulated one, deviates from it
//! by a fraction of a millimetre.
//!
//! # References
//! - McAdams, A., Zhu, Y., Selle, A., Empey, M., Tamstorf, R., Teran, J.,
//!   Sifakis, E. (2011). Efficient elasticity for character skinning with
//!   contact and collisions. ACM TOG 30(4), 37.
//! - Li, M., Ferguson, Z., Schneider, T., Langlois, T., Zorin, D., Panozzo,
//!   D., Jiang, C., Kaufman, D. M. (2020). Incremental Potential Contact.
//!   ACM TOG 39(4), 49.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};

use nalgebra::Vector3;
use rayon::prelude::*;

use super::BodySettings;
use super::skin_samples::{Sample, search_in_reach, skin_samples};
use crate::fem::Attachment;
use crate::geometry::TargetSurface;

/// How far inside its own skin a point's winding number is taken, m: off
/// the surface, where the winding number is 1 inside and 2 inside two parts.
const INSIDE: f64 = 1e-6;

/// The direction of the rays that count the skin's winding number (any
/// direction; one that meets no mesh edge by construction).
const RAY: Vector3<f64> = Vector3::new(0.548_096_3, 0.831_253_9, -0.092_781_4);

/// One sample's contact spring.
#[derive(Clone, Copy, Debug, PartialEq)]
struct SelfSpring {
    attachment: usize,
    sample: Sample,
    /// Index of its first corner in [`SelfContact::skin`] (its own
    /// neighbourhood is that vertex's).
    ball: u32,
    /// Stiffness when in contact, N/m.
    stiffness: f64,
    /// Clearance to the facing skin at rest (infinite where none is within
    /// the margin), m: the gap is at most this.
    rest_gap: f64,
}

/// The skin's self-contact: its triangles, its springs and each vertex's
/// own neighbourhood.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct SelfContact {
    /// Skin triangles, combined-mesh vertex ids, outward.
    triangles: Vec<[u32; 3]>,
    /// The skin's vertices (combined ids, ascending).
    skin: Vec<u32>,
    springs: Vec<SelfSpring>,
    /// CSR over `skin`: the skin triangles (indices, ascending) with a
    /// vertex within the exclusion radius of each skin vertex at rest.
    near_offsets: Vec<u32>,
    near: Vec<u32>,
}

/// The facing skin of a point: its nearest point, the unit normal there,
/// the point's signed clearance in front of it and its distance, m.
type Facing = (Vector3<f64>, Vector3<f64>, f64, f64);

/// What one placement found.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SelfContactCount {
    /// Skin points with a plane (facing skin within the margin).
    pub near: usize,
    /// Of those, the points behind the other skin (penetrating it).
    pub behind: usize,
}

impl SelfContact {
    /// The self-contact of the skin `triangles` (combined-mesh ids) of the
    /// body at rest `x`: a spring of stiffness `stiffness` at every skin
    /// vertex, edge midpoint and triangle centroid whose corners `free`
    /// admits, pushed onto `atts`. The points between the vertices catch
    /// the edges of two coarse triangles that cross while their vertices
    /// stay clear. Each spring's corners share a tet (a skin triangle's
    /// face), so the springs add no entry to the Hessian's pattern.
    pub fn new(
        triangles: Vec<[u32; 3]>,
        x: &[Vector3<f64>],
        free: impl Fn(usize) -> bool,
        stiffness: f64,
        settings: &BodySettings,
        atts: &mut Vec<Attachment>,
    ) -> Self {
        let mut skin: Vec<u32> = triangles.iter().flatten().copied().collect();
        skin.sort_unstable();
        skin.dedup();
        let balls = geodesic_balls(&triangles, x, &skin, settings.self_contact_exclusion);
        let mut incident: HashMap<u32, Vec<u32>> = HashMap::new();
        for (i, t) in triangles.iter().enumerate() {
            for &v in t {
                incident.entry(v).or_default().push(i as u32);
            }
        }
        let mut near_offsets = vec![0u32];
        let mut near = Vec::new();
        for ball in balls {
            let mut own: Vec<u32> = ball.iter().flat_map(|v| incident[v].iter().copied()).collect();
            own.sort_unstable();
            own.dedup();
            near.extend(own);
            near_offsets.push(near.len() as u32);
        }
        let samples = skin_samples(&triangles, x, free);
        let mut this = Self {
            triangles,
            skin,
            springs: Vec::new(),
            near_offsets,
            near,
        };
        for (sample, _) in samples {
            let ball = this.skin.binary_search(&sample.corners[0]).unwrap_or_default() as u32;
            this.springs.push(SelfSpring {
                attachment: atts.len(),
                sample,
                ball,
                stiffness,
                rest_gap: f64::INFINITY,
            });
            atts.push(sample.attachment(x));
        }
        let rest = this.facing(x, settings.self_contact_margin, None);
        for (s, hit) in this.springs.iter_mut().zip(rest) {
            s.rest_gap = hit.map_or(f64::INFINITY, |(_, _, g, _)| g);
        }
        this
    }

    /// The springs' attachments (contiguous).
    pub fn attachments(&self) -> std::ops::Range<usize> {
        self.springs
            .first()
            .map_or(0..0, |s| s.attachment..s.attachment + self.springs.len())
    }

    /// The skin triangles within the exclusion radius of skin vertex `i`.
    fn own(&self, i: u32) -> &[u32] {
        let i = i as usize;
        &self.near[self.near_offsets[i] as usize..self.near_offsets[i + 1] as usize]
    }

    /// For every spring: the nearest facing skin point within `margin`, not
    /// in its own neighbourhood, as (point, normal, signed clearance).
    fn facing(&self, x: &[Vector3<f64>], margin: f64, look: Option<&[bool]>) -> Vec<Option<Facing>> {
        if self.springs.is_empty() {
            return Vec::new();
        }
        let skin = TargetSurface::from_mesh_faces(x, &self.triangles);
        self.springs
            .par_iter()
            .enumerate()
            .map(|(i, s)| {
                if look.is_some_and(|l| !l.get(i).copied().unwrap_or(true)) {
                    return None;
                }
                let sample = &s.sample;
                let p = sample.at(x);
                let own = self.own(s.ball);
                let normal: Vector3<f64> = (0..sample.len as usize)
                    .map(|a| skin.normals[sample.corners[a] as usize] * sample.weights[a])
                    .sum();
                let hit = skin.closest_where(&p, margin, |t| own.binary_search(&(t as u32)).is_err())?;
                if normal.dot(&hit.normal) >= 0.0 {
                    return None;
                }
                let g = hit.normal.dot(&(p - hit.point));
                // behind the other skin: a penetration only where the point,
                // just inside its own skin, lies inside another part of it too
                // (winding number 2, not 1); else the other skin is the far
                // side of the point's own finger, seen from inside
                if g < 0.0 && skin.ray_winding(&(p - normal * INSIDE), &RAY) < 2 {
                    return None;
                }
                Some((hit.point, hit.normal, g, hit.distance))
            })
            .collect()
    }

    /// Places every spring's plane for the skin at `x` (module docs) and
    /// switches the others off. `reach` and `frame_start` bound the
    /// searches ([`super::skin_samples::search_in_reach`]): at a frame's
    /// start twice the margin, then only the points that found skin there.
    pub fn place(
        &self,
        settings: &BodySettings,
        atts: &mut [Attachment],
        x: &[Vector3<f64>],
        reach: &mut Vec<bool>,
        frame_start: bool,
    ) -> SelfContactCount {
        let hits = search_in_reach(
            settings.self_contact_margin,
            reach,
            frame_start,
            self.springs.len(),
            |f: &Facing| f.3,
            |radius, look| self.facing(x, radius, look),
        );
        let mut count = SelfContactCount::default();
        for (s, hit) in self.springs.iter().zip(hits) {
            let att = &mut atts[s.attachment];
            match hit {
                Some((q, n, g, _)) => {
                    // the mid-plane: half the clearance there is and half the gap
                    att.normal = Some(n);
                    att.target = q + n * (0.5 * (g + settings.self_contact_gap.min(s.rest_gap)));
                    att.stiffness = s.stiffness;
                    count.near += 1;
                    count.behind += usize::from(g < 0.0);
                }
                None => att.stiffness = 0.0,
            }
        }
        count
    }
}

/// For each of `sources`: the vertices of the surface `triangles` within
/// `radius` of it along the surface's edges at positions `x` (bounded
/// Dijkstra), itself included, ascending.
fn geodesic_balls(triangles: &[[u32; 3]], x: &[Vector3<f64>], sources: &[u32], radius: f64) -> Vec<Vec<u32>> {
    let mut adjacency: HashMap<u32, Vec<u32>> = HashMap::new();
    for t in triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            adjacency.entry(a).or_default().push(b);
            adjacency.entry(b).or_default().push(a);
        }
    }
    for list in adjacency.values_mut() {
        list.sort_unstable();
        list.dedup();
    }
    sources
        .par_iter()
        .map(|&s| {
            // distances as integer nanometres keep the heap's order total
            let mut best: HashMap<u32, u64> = HashMap::from([(s, 0)]);
            let mut heap = BinaryHeap::from([Reverse((0u64, s))]);
            let limit = (radius * 1e9) as u64;
            while let Some(Reverse((d, v))) = heap.pop() {
                if best.get(&v).is_some_and(|&b| b < d) {
                    continue;
                }
                for &u in adjacency.get(&v).into_iter().flatten() {
                    let du = d + ((x[v as usize] - x[u as usize]).norm() * 1e9) as u64;
                    if du <= limit && best.get(&u).is_none_or(|&b| du < b) {
                        best.insert(u, du);
                        heap.push(Reverse((du, u)));
                    }
                }
            }
            let mut ball: Vec<u32> = best.into_keys().collect();
            ball.sort_unstable();
            ball
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::skin::winding_number;

    /// Two unit squares (two triangles each) facing each other `gap` apart
    /// along z, the lower one's normal +z, the upper one's −z.
    fn facing_squares(gap: f64) -> (Vec<Vector3<f64>>, Vec<[u32; 3]>) {
        let s = 1e-2;
        let x = vec![
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(s, 0.0, 0.0),
            Vector3::new(s, s, 0.0),
            Vector3::new(0.0, s, 0.0),
            Vector3::new(0.0, 0.0, gap),
            Vector3::new(s, 0.0, gap),
            Vector3::new(s, s, gap),
            Vector3::new(0.0, s, gap),
        ];
        let t = vec![[0, 1, 2], [0, 2, 3], [4, 6, 5], [4, 7, 6]];
        (x, t)
    }

    fn settings() -> BodySettings {
        BodySettings {
            self_contact_margin: 3e-3,
            self_contact_gap: 1e-3,
            self_contact_exclusion: 5e-3,
            ..BodySettings::default()
        }
    }

    /// A closed, outward box from `lo` to `hi`, its vertices numbered from `first`.
    fn closed_box(lo: Vector3<f64>, hi: Vector3<f64>, first: u32) -> (Vec<Vector3<f64>>, Vec<[u32; 3]>) {
        let x = (0..8)
            .map(|i| {
                Vector3::new(
                    [lo.x, hi.x][i & 1],
                    [lo.y, hi.y][(i >> 1) & 1],
                    [lo.z, hi.z][(i >> 2) & 1],
                )
            })
            .collect();
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let t = quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .map(|t: [u32; 3]| t.map(|v| v + first))
            .collect();
        (x, t)
    }

    /// Two 10 mm boxes, the upper one `gap` above the lower one.
    fn stacked(gap: f64) -> (Vec<Vector3<f64>>, Vec<[u32; 3]>) {
        let s = 1e-2;
        let (mut x, mut t) = closed_box(Vector3::zeros(), Vector3::repeat(s), 0);
        let (x2, t2) = closed_box(Vector3::new(0.0, 0.0, s + gap), Vector3::new(s, s, 2.0 * s + gap), 8);
        x.extend(x2);
        t.extend(t2);
        (x, t)
    }

    fn lowered(x: &[Vector3<f64>], dz: f64) -> Vec<Vector3<f64>> {
        x.iter()
            .enumerate()
            .map(|(i, p)| if i >= 8 { p + Vector3::new(0.0, 0.0, dz) } else { *p })
            .collect()
    }

    /// Whether a spring lies inside one of the facing faces of [`stacked`]
    /// (at rest `x`): a centroid or a diagonal's midpoint of the lower box's
    /// top or the upper box's bottom.
    fn facing(x: &[Vector3<f64>], s: &SelfSpring) -> bool {
        let corners = &s.sample.corners[..s.sample.len as usize];
        let on = |z: f64| corners.iter().all(|&v| (x[v as usize].z - z).abs() < 1e-12);
        let level = if s.sample.corners[0] < 8 { 1e-2 } else { x[8].z };
        let interior = match corners {
            [a, b] => (x[*a as usize] - x[*b as usize]).norm() > 1.2e-2,
            c => c.len() == 3,
        };
        on(level) && interior
    }

    #[test]
    fn the_ray_counts_the_winding_number_of_overlapping_boxes() {
        // two unit boxes overlapping by half
        let (mut x, mut t) = closed_box(Vector3::zeros(), Vector3::repeat(1.0), 0);
        let (x2, t2) = closed_box(Vector3::new(0.5, 0.0, 0.0), Vector3::new(1.5, 1.0, 1.0), 8);
        x.extend(x2);
        t.extend(t2);
        let skin = TargetSurface::from_mesh_faces(&x, &t);
        for (p, w) in [(0.25, 1), (0.75, 2), (1.25, 1), (2.0, 0), (-1.0, 0)] {
            let p = Vector3::new(p, 0.3, 0.6);
            assert_eq!(skin.ray_winding(&p, &RAY), w, "{p:?}");
            assert_eq!(skin.ray_winding(&p, &-RAY), w, "{p:?}, the other way");
            assert!((winding_number(&x, &t, &p) - w as f64).abs() < 1e-9, "{p:?}");
        }
    }

    #[test]
    fn geodesic_balls_follow_the_edges() {
        let (x, t) = facing_squares(1e-3);
        let balls = geodesic_balls(&t, &x, &[0, 4], 1.05e-2);
        // along the edges: the square's side (1 cm) but not its diagonal
        assert_eq!(balls[0], vec![0, 1, 3]);
        // never the other square, 1 mm away in space
        assert_eq!(balls[1], vec![4, 5, 7]);
        let all = geodesic_balls(&t, &x, &[0], 1.5e-2);
        assert_eq!(all[0], vec![0, 1, 2, 3]);
    }

    #[test]
    fn facing_skin_within_the_margin_gets_a_plane_that_pushes_apart() {
        // 8 mm apart at rest: out of range, no plane, rest gaps infinite
        let (rest, t) = stacked(8e-3);
        let mut atts = Vec::new();
        let c = SelfContact::new(t, &rest, |_| true, 100.0, &settings(), &mut atts);
        // every vertex, edge midpoint and triangle centroid of both boxes
        assert_eq!(c.attachments().len(), 2 * (8 + 18 + 12));
        assert!(c.springs.iter().all(|s| s.rest_gap.is_infinite()));
        assert_eq!(
            c.place(&settings(), &mut atts, &rest, &mut Vec::new(), true),
            SelfContactCount::default()
        );
        assert!(atts.iter().all(|a| a.stiffness == 0.0));
        // pressed to 0.5 mm apart: planes, none behind; then 0.5 mm into each other
        for (dz, through) in [(-7.5e-3, false), (-8.5e-3, true)] {
            let x = lowered(&rest, dz);
            let count = c.place(&settings(), &mut atts, &x, &mut Vec::new(), true);
            assert!(count.near >= 6, "dz {dz}: {count:?}");
            assert_eq!(count.behind > 0, through, "dz {dz}: {count:?}");
            for (s, a) in c.springs.iter().zip(&atts).filter(|(_, a)| a.stiffness > 0.0) {
                // the lower box's points are pushed down, the upper's up
                let lower = s.sample.corners[0] < 8;
                let n = a.normal.unwrap();
                assert!(if lower { n.z < 0.0 } else { n.z > 0.0 }, "{s:?}: {n:?}");
                assert_eq!(a.stiffness, 100.0);
            }
            // every point inside the two facing faces (their centroids and
            // diagonals' midpoints: at a box's corners the vertex normals
            // are no surface's) has a compressed spring (the gap is 1 mm)
            let pressed = c.springs.iter().zip(&atts).filter(|(s, _)| facing(&rest, s));
            assert_eq!(pressed.clone().count(), 2 * 3);
            for (s, a) in pressed {
                assert!(a.energy(&x) > 0.0, "dz {dz}: {s:?}");
            }
        }
    }

    #[test]
    fn the_far_side_of_a_thin_slab_is_not_contact() {
        // 2 mm thick, well within the margin, and outside a 1 mm own
        // neighbourhood: its two faces face each other from inside
        let (x, t) = closed_box(Vector3::zeros(), Vector3::new(1e-2, 1e-2, 2e-3), 0);
        let near = BodySettings {
            self_contact_exclusion: 1e-3,
            ..settings()
        };
        let mut atts = Vec::new();
        let c = SelfContact::new(t, &x, |_| true, 100.0, &near, &mut atts);
        assert_eq!(
            c.place(&near, &mut atts, &x, &mut Vec::new(), true),
            SelfContactCount::default()
        );
    }

    #[test]
    fn skin_beside_skin_and_the_own_neighbourhood_are_not_contact() {
        // two squares 1 mm apart, both facing +z: side by side, not facing
        let (x, mut t) = facing_squares(1e-3);
        t[2] = [4, 5, 6];
        t[3] = [4, 6, 7];
        let mut atts = Vec::new();
        let c = SelfContact::new(t, &x, |_| true, 100.0, &settings(), &mut atts);
        assert_eq!(c.place(&settings(), &mut atts, &x, &mut Vec::new(), true).near, 0);
        // facing, but within the exclusion radius along the skin: one strip
        // folded onto itself (a crease), its two halves joined by an edge
        let folded = vec![[0, 1, 2], [0, 2, 3], [4, 6, 5], [4, 7, 6], [0, 4, 1], [1, 4, 5]];
        let wide = BodySettings {
            self_contact_exclusion: 2.5e-2,
            ..settings()
        };
        let c = SelfContact::new(folded, &x, |_| true, 100.0, &wide, &mut atts);
        assert_eq!(c.place(&wide, &mut atts, &x, &mut Vec::new(), true).near, 0);
    }

    #[test]
    fn skin_nearer_than_the_gap_at_rest_keeps_its_rest_clearance() {
        let (x, t) = stacked(0.4e-3);
        let mut atts = Vec::new();
        let c = SelfContact::new(t, &x, |_| true, 100.0, &settings(), &mut atts);
        let near: Vec<_> = c.springs.iter().filter(|s| s.rest_gap.is_finite()).collect();
        assert!(
            near.len() >= 2 * 3
                && c.springs
                    .iter()
                    .filter(|s| facing(&x, s))
                    .all(|s| s.rest_gap.is_finite())
        );
        assert!(near.iter().all(|s| s.rest_gap > 0.0 && s.rest_gap < 1e-3));
        assert!(c.place(&settings(), &mut atts, &x, &mut Vec::new(), true).near >= near.len());
        // the rest shape is free of contact force
        assert!(atts.iter().all(|a| a.energy(&x) < 1e-24));
    }

    #[test]
    fn the_frame_start_finds_the_skin_within_reach_and_the_later_placements_look_only_there() {
        // 5 mm apart at the frame's start: beyond the 3 mm margin, within
        // twice it; each box is its own neighbourhood (35 mm along its edges)
        let (rest, t) = stacked(5e-3);
        let settings = || BodySettings {
            self_contact_exclusion: 35e-3,
            ..settings()
        };
        let mut atts = Vec::new();
        let c = SelfContact::new(t, &rest, |_| true, 100.0, &settings(), &mut atts);
        let mut reach = Vec::new();
        assert_eq!(c.place(&settings(), &mut atts, &rest, &mut reach, true).near, 0);
        assert_eq!(reach.len(), c.springs.len());
        let within: Vec<bool> = c.springs.iter().map(|s| facing(&rest, s)).collect();
        assert!(
            within.iter().zip(&reach).all(|(f, r)| !f || *r),
            "the facing faces are within reach"
        );
        // pressed together within the frame: the points within reach get their planes
        let x = lowered(&rest, -4.5e-3);
        let later = c.place(&settings(), &mut atts, &x, &mut reach, false);
        let everywhere = c.place(&settings(), &mut atts, &x, &mut Vec::new(), false);
        assert!(
            later.near >= 6 && later.near <= everywhere.near,
            "{later:?}, {everywhere:?}"
        );
        // a point out of reach gets no plane until the next frame's start
        reach.iter_mut().for_each(|r| *r = false);
        assert_eq!(c.place(&settings(), &mut atts, &x, &mut reach, false).near, 0);
        assert_eq!(c.place(&settings(), &mut atts, &x, &mut reach, true), everywhere);
    }
}
