//! Grading a tet mesh to a sizing field: conforming longest-edge bisection,
//! with the new surface vertices moved onto the isosurface.
//!
//! Isosurface stuffing fills a volume with one lattice spacing $h$; tissue
//! thinner than about $h$ is not resolved (over the phalanges of a hand the
//! fat is 2–4 mm, the palm's bulk 10–20 mm). [`refine`] grades a stuffed
//! mesh: given a sizing field $s(x)$ (the wanted edge length, metres), every
//! tet whose longest edge exceeds $s$ at any of its corners and its centroid
//! is bisected at the midpoint $m$ of its longest edge $ab$:
//! $(a, b, c, d) \to (m, b, c, d),\ (a, m, c, d)$, which keeps the
//! orientation. Every other tet that holds $ab$ is bisected at $m$ too, so
//! the mesh stays conforming (no hanging vertices); when $ab$ is not such a
//! tet's own longest edge, that edge is bisected first (Rivara's
//! longest-edge propagation, which ends because it only climbs to longer
//! edges). Rounds repeat until no tet is too long.
//!
//! Longest-edge bisection keeps the shapes of the stuffing's tets: a body-
//! centred cubic lattice's tet (a Sommerville tetrahedron) bisected at its
//! longest edge gives tets of a few similarity classes only, so the interior
//! quality is bounded whatever the depth (Arnold, Mukherjee and Pouly 2000
//! show the bound for their marked-edge variant; the minimum dihedral angle
//! of the result is measured and reported by [`refine`]). The alternative,
//! graded isosurface stuffing on an octree (Labelle and Shewchuk 2007), gives
//! the same kind of mesh with proven angle bounds but a second, octree
//! lattice and its transition stencils; bisection grades the mesh the
//! stuffing already made, with the stencils and the warp it already has, in
//! one small pass.
//!
//! A midpoint of a boundary edge lies on the chord of the surface, off it by
//! the sagitta. Each is moved onto the isosurface (a Newton step along the
//! finite-difference gradient of the SDF, repeated), as far as the tets
//! around it keep at least [`SNAP_KEEP`] of their volume (halving the move
//! until they do), so that a finer mesh follows the surface closer, not only
//! its chords.
//!
//! # References
//! - Rivara, M.-C. (1991). Local modification of meshes for adaptive and/or
//!   multigrid finite-element methods. J. Comput. Appl. Math. 36(1).
//! - Arnold, D.N., Mukherjee, A., Pouly, L. (2000). Locally adapted
//!   tetrahedral meshes using bisection. SIAM J. Sci. Comput. 22(2).
//! - Labelle, F., Shewchuk, J.R. (2007). Isosurface stuffing: fast
//!   tetrahedral meshes with good dihedral angles. ACM TOG 26(3).

use std::collections::{HashMap, HashSet};

use nalgebra::Vector3;

use super::{MesherError, Sdf};
use crate::fem::mesh::signed_volume;
use crate::fem::{Tet4, Tet4Mesh};

/// A snapped surface vertex leaves each tet around it at least this share
/// of its volume before the move.
pub const SNAP_KEEP: f64 = 0.5;

/// Bound on the propagation passes of one round (a guard; longest-edge
/// propagation ends long before).
const MAX_PASSES: usize = 500;

/// What [`refine`] does.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefineSettings {
    /// Rounds of marking and bisection at most (each bisects every too-long
    /// tet once, and what conformity needs).
    pub max_rounds: usize,
    /// No edge shorter than this is bisected, m.
    pub min_edge: f64,
    /// Move the new boundary vertices onto the isosurface.
    pub snap: bool,
}

impl Default for RefineSettings {
    fn default() -> Self {
        Self {
            max_rounds: 12,
            min_edge: 1e-3,
            snap: true,
        }
    }
}

/// What [`refine`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RefineStats {
    /// Rounds run.
    pub rounds: usize,
    /// Tets bisected.
    pub bisections: usize,
    /// New boundary vertices moved onto the surface (fully or in part).
    pub snapped: usize,
    /// New boundary vertices left where they were (any move would crush a tet).
    pub not_snapped: usize,
}

/// An edge as its two vertices, smaller first.
fn edge(a: u32, b: u32) -> (u32, u32) {
    if a < b { (a, b) } else { (b, a) }
}

/// The tet's longest edge as local corner indices; ties go to the edge of
/// the smallest vertex pair, so that every tet sharing an edge sees the same
/// order.
fn longest(t: &Tet4, x: &[Vector3<f64>]) -> (usize, usize) {
    const PAIRS: [(usize, usize); 6] = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)];
    let key = |&(i, j): &(usize, usize)| {
        let l = (x[t[i] as usize] - x[t[j] as usize]).norm_squared();
        (l, std::cmp::Reverse(edge(t[i], t[j])))
    };
    PAIRS
        .into_iter()
        .max_by(|p, q| {
            let (a, b) = (key(p), key(q));
            a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))
        })
        .unwrap_or((0, 1))
}

fn edges(t: &Tet4) -> [(u32, u32); 6] {
    [
        edge(t[0], t[1]),
        edge(t[0], t[2]),
        edge(t[0], t[3]),
        edge(t[1], t[2]),
        edge(t[1], t[3]),
        edge(t[2], t[3]),
    ]
}

/// Bisects every tet holding an edge of `split` (and what conformity needs:
/// module docs); returns the bisections made.
fn bisect(
    x: &mut Vec<Vector3<f64>>,
    tets: &mut Vec<Tet4>,
    mut split: HashSet<(u32, u32)>,
    midpoints: &mut HashMap<(u32, u32), u32>,
) -> Result<usize, MesherError> {
    let mut made = 0;
    for _ in 0..MAX_PASSES {
        let mut changed = false;
        let mut next = Vec::with_capacity(tets.len() + tets.len() / 4);
        for t in tets.iter() {
            if !edges(t).iter().any(|e| split.contains(e)) {
                next.push(*t);
                continue;
            }
            changed = true;
            let (i, j) = longest(t, x);
            let e = edge(t[i], t[j]);
            if !split.contains(&e) {
                split.insert(e);
                next.push(*t);
                continue;
            }
            let m = *midpoints.entry(e).or_insert_with(|| {
                x.push((x[e.0 as usize] + x[e.1 as usize]) * 0.5);
                (x.len() - 1) as u32
            });
            let (mut c1, mut c2) = (*t, *t);
            c1[i] = m;
            c2[j] = m;
            next.push(c1);
            next.push(c2);
            made += 1;
        }
        *tets = next;
        if !changed {
            return Ok(made);
        }
    }
    Err(MesherError::RefinementDidNotEnd { passes: MAX_PASSES })
}

/// A point on the isosurface near `p`: Newton steps along the central
/// difference gradient of `sdf`.
fn onto_surface(sdf: &dyn Sdf, p: &Vector3<f64>, h: f64) -> Vector3<f64> {
    let mut q = *p;
    for _ in 0..4 {
        let f = sdf.distance(&q);
        if f.abs() < 1e-3 * h {
            break;
        }
        let d = h * 1e-2;
        let g = Vector3::new(
            sdf.distance(&(q + Vector3::x() * d)) - sdf.distance(&(q - Vector3::x() * d)),
            sdf.distance(&(q + Vector3::y() * d)) - sdf.distance(&(q - Vector3::y() * d)),
            sdf.distance(&(q + Vector3::z() * d)) - sdf.distance(&(q - Vector3::z() * d)),
        ) / (2.0 * d);
        let g2 = g.norm_squared();
        if g2 < 1e-12 {
            break;
        }
        q -= g * (f / g2);
    }
    q
}

/// Grades `mesh` (positively oriented tets) to the edge lengths `size` (m)
/// by conforming longest-edge bisection, and moves the new boundary vertices
/// onto `sdf`'s isosurface (module docs). The original vertices keep their
/// indices; new ones follow.
///
/// # Errors
/// [`MesherError::RefinementDidNotEnd`] if the propagation does not end (a
/// guard), [`MesherError::Mesh`] if the result is not a valid mesh.
pub fn refine(
    mesh: &Tet4Mesh,
    sdf: &dyn Sdf,
    size: &(dyn Fn(&Vector3<f64>) -> f64 + Sync),
    settings: &RefineSettings,
) -> Result<(Tet4Mesh, RefineStats), MesherError> {
    let mut x = mesh.vertices.clone();
    let mut tets = mesh.tets.clone();
    let mut midpoints: HashMap<(u32, u32), u32> = HashMap::new();
    let mut stats = RefineStats::default();
    let min2 = settings.min_edge * settings.min_edge;
    for _ in 0..settings.max_rounds {
        // the tets too long for the field anywhere on them
        let split: HashSet<(u32, u32)> = {
            use rayon::prelude::*;
            tets.par_iter()
                .filter_map(|t| {
                    let (i, j) = longest(t, &x);
                    let l2 = (x[t[i] as usize] - x[t[j] as usize]).norm_squared();
                    if l2 <= min2 {
                        return None;
                    }
                    let corners = t.map(|v| x[v as usize]);
                    let centroid = corners.iter().sum::<Vector3<f64>>() / 4.0;
                    let s = corners
                        .iter()
                        .chain(std::iter::once(&centroid))
                        .map(size)
                        .fold(f64::INFINITY, f64::min);
                    (l2 > s * s).then(|| edge(t[i], t[j]))
                })
                .collect()
        };
        if split.is_empty() {
            break;
        }
        stats.rounds += 1;
        stats.bisections += bisect(&mut x, &mut tets, split, &mut midpoints)?;
    }
    if settings.snap && x.len() > mesh.vertices.len() {
        snap(&mut x, &tets, mesh.vertices.len(), sdf, &mut stats);
    }
    Ok((Tet4Mesh::new(x, tets)?, stats))
}

/// Moves the boundary vertices from index `first_new` on onto the surface,
/// as far as the tets around them allow (module docs).
fn snap(x: &mut [Vector3<f64>], tets: &[Tet4], first_new: usize, sdf: &dyn Sdf, stats: &mut RefineStats) {
    let faces = crate::fem::topology::boundary_faces(tets);
    let mut on_boundary = vec![false; x.len()];
    for f in &faces {
        for &v in f {
            on_boundary[v as usize] = true;
        }
    }
    let mut around: Vec<Vec<u32>> = vec![Vec::new(); x.len()];
    for (k, t) in tets.iter().enumerate() {
        for &v in t {
            if on_boundary[v as usize] && v as usize >= first_new {
                around[v as usize].push(k as u32);
            }
        }
    }
    for v in first_new..x.len() {
        if !on_boundary[v] || around[v].is_empty() {
            continue;
        }
        let p = x[v];
        let h = around[v]
            .iter()
            .map(|&k| signed_volume(x, &tets[k as usize]).abs().cbrt())
            .fold(0.0, f64::max)
            .max(1e-6);
        let target = onto_surface(sdf, &p, h);
        let before: Vec<f64> = around[v].iter().map(|&k| signed_volume(x, &tets[k as usize])).collect();
        let mut step = 1.0;
        let mut moved = false;
        for _ in 0..4 {
            x[v] = p + (target - p) * step;
            let ok = around[v]
                .iter()
                .zip(&before)
                .all(|(&k, &v0)| signed_volume(x, &tets[k as usize]) >= SNAP_KEEP * v0);
            if ok {
                moved = step > 0.0 && (target - p).norm() > 0.0;
                break;
            }
            step *= 0.5;
            x[v] = p;
        }
        if moved {
            stats.snapped += 1;
        } else {
            x[v] = p;
            stats.not_snapped += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fem::topology::{boundary_faces, enclosed_volume, surface_components};
    use crate::mesher::{MeshQuality, Sphere, StuffingSettings, stuff};

    fn sphere() -> (Sphere, Tet4Mesh) {
        let s = Sphere::new(Vector3::zeros(), 0.02);
        let m = stuff(&s, &StuffingSettings::with_spacing(0.008)).expect("stuffs").mesh;
        (s, m)
    }

    /// Conforming: the boundary is one closed surface around all the volume
    /// (a hanging vertex leaves faces seen from one tet inside the mesh).
    fn assert_conforming(m: &Tet4Mesh) {
        let faces = boundary_faces(&m.tets);
        let total: f64 = m.volumes.iter().sum();
        assert!((enclosed_volume(&m.vertices, &faces) - total).abs() < 1e-9 * total.max(1e-12) + 1e-15);
        assert!(
            surface_components(&faces).iter().all(|&c| c == 0),
            "one boundary surface"
        );
    }

    #[test]
    fn uniform_refinement_conforms_keeps_volume_and_quality() {
        let (s, m) = sphere();
        let q0 = MeshQuality::of(&m);
        let settings = RefineSettings {
            snap: false,
            ..Default::default()
        };
        let (r, stats) = refine(&m, &s, &|_| 0.004, &settings).expect("refines");
        assert!(stats.bisections > 0 && r.tets.len() > 4 * m.tets.len(), "{stats:?}");
        assert_conforming(&r);
        let (v0, v1): (f64, f64) = (m.volumes.iter().sum(), r.volumes.iter().sum());
        assert!((v0 - v1).abs() < 1e-12, "bisection keeps the volume: {v0} vs {v1}");
        let q1 = MeshQuality::of(&r);
        assert!(r.volumes.iter().all(|&v| v > 0.0));
        // the stuffing's worst angle, give or take what bisection can do to a cut tet
        assert!(q1.min_dihedral_deg > 0.5 * q0.min_dihedral_deg, "{q0} -> {q1}");
        let longest_edge = r
            .tets
            .iter()
            .map(|t| {
                let (i, j) = longest(t, &r.vertices);
                (r.vertices[t[i] as usize] - r.vertices[t[j] as usize]).norm()
            })
            .fold(0.0, f64::max);
        assert!(longest_edge <= 0.004 + 1e-12, "{longest_edge}");
    }

    #[test]
    fn snapping_brings_the_volume_closer_to_the_sphere() {
        let (s, m) = sphere();
        let exact = 4.0 / 3.0 * std::f64::consts::PI * 0.02f64.powi(3);
        let chords = refine(
            &m,
            &s,
            &|_| 0.003,
            &RefineSettings {
                snap: false,
                ..Default::default()
            },
        )
        .expect("refines")
        .0;
        let (snapped, stats) = refine(&m, &s, &|_| 0.003, &RefineSettings::default()).expect("refines");
        assert!(stats.snapped > 0, "{stats:?}");
        assert_conforming(&snapped);
        let err = |m: &Tet4Mesh| (m.volumes.iter().sum::<f64>() - exact).abs() / exact;
        assert!(
            err(&snapped) < 0.5 * err(&chords),
            "{} vs {}",
            err(&snapped),
            err(&chords)
        );
        assert!(snapped.volumes.iter().all(|&v| v > 0.0));
    }

    #[test]
    fn graded_refinement_refines_only_where_the_field_asks() {
        let (s, m) = sphere();
        // fine on the +x side only
        let size = |p: &Vector3<f64>| if p.x > 0.01 { 0.002 } else { 0.1 };
        let (r, _) = refine(&m, &s, &size, &RefineSettings::default()).expect("refines");
        assert_conforming(&r);
        let count = |m: &Tet4Mesh, f: &dyn Fn(f64) -> bool| {
            m.tets
                .iter()
                .filter(|t| f(t.iter().map(|&v| m.vertices[v as usize].x).sum::<f64>() / 4.0))
                .count()
        };
        let (fine0, fine1) = (count(&m, &|x| x > 0.012), count(&r, &|x| x > 0.012));
        let (far0, far1) = (count(&m, &|x| x < -0.01), count(&r, &|x| x < -0.01));
        assert!(fine1 > 8 * fine0, "{fine0} -> {fine1}");
        assert!(far1 < 2 * far0.max(1), "{far0} -> {far1}");
    }
}
