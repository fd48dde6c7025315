//! Holes, non-manifold edges and vertices, orientation, and cutting a
//! surface apart where two sheets touch (module docs of [`super`]).

use std::collections::{BTreeMap, HashMap};

use nalgebra::Vector3;

use super::{triangle_area, unit_normal};
use crate::geometry::TriSurface;

/// The topology of a triangle surface (module docs).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SurfaceTopology {
    /// Triangles.
    pub triangles: usize,
    /// Edges used by one triangle.
    pub boundary_edges: usize,
    /// Edges used by three or more triangles.
    pub non_manifold_edges: usize,
    /// Vertices whose triangles form more than one fan (or that lie on a
    /// non-manifold edge).
    pub non_manifold_vertices: usize,
    /// Edges used twice in the same direction (inconsistent orientation).
    pub misoriented_edges: usize,
    /// Loops of boundary edges.
    pub holes: usize,
    /// Area of the caps that would close the holes, m².
    pub hole_area: f64,
    /// Edge-connected components.
    pub components: usize,
    /// Area of the surface, m².
    pub area: f64,
}

impl SurfaceTopology {
    /// The topology of `surface`.
    pub fn of(surface: &TriSurface) -> Self {
        let x = &surface.vertices;
        let tris = &surface.triangles;
        // directed edge uses per undirected edge
        let mut edges: BTreeMap<(u32, u32), (usize, usize)> = BTreeMap::new();
        for t in tris {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let e = edges.entry((a.min(b), a.max(b))).or_insert((0, 0));
                if a < b {
                    e.0 += 1;
                } else {
                    e.1 += 1;
                }
            }
        }
        let mut out = Self {
            triangles: tris.len(),
            components: crate::fem::topology::surface_components(tris)
                .into_iter()
                .max()
                .map_or(0, |m| m + 1),
            area: tris.iter().map(|t| triangle_area(x, t)).sum(),
            ..Self::default()
        };
        let mut odd_vertex = vec![false; x.len()];
        // boundary edges, directed as their triangle uses them
        let mut rim: HashMap<u32, Vec<u32>> = HashMap::new();
        for (&(a, b), &(ab, ba)) in &edges {
            match ab + ba {
                1 => {
                    out.boundary_edges += 1;
                    let (from, to) = if ab == 1 { (a, b) } else { (b, a) };
                    rim.entry(from).or_default().push(to);
                }
                2 if ab != 1 => out.misoriented_edges += 1,
                2 => {}
                _ => {
                    out.non_manifold_edges += 1;
                    for v in [a, b] {
                        if let Some(o) = odd_vertex.get_mut(v as usize) {
                            *o = true;
                        }
                    }
                }
            }
        }
        // fans around each vertex: triangles joined through an edge at the vertex
        let mut around: HashMap<u32, Vec<usize>> = HashMap::new();
        for (i, t) in tris.iter().enumerate() {
            for &v in t {
                around.entry(v).or_default().push(i);
            }
        }
        for (&v, ts) in &around {
            if fans(v, ts, tris) > 1
                && let Some(o) = odd_vertex.get_mut(v as usize)
            {
                *o = true;
            }
        }
        out.non_manifold_vertices = odd_vertex.iter().filter(|&&o| o).count();
        // walk the rims into loops
        let mut used: HashMap<(u32, u32), bool> = HashMap::new();
        for (&from, tos) in &rim {
            for &to in tos {
                if used.contains_key(&(from, to)) {
                    continue;
                }
                let mut loop_vertices = vec![from];
                let (mut a, mut b) = (from, to);
                while used.insert((a, b), true).is_none() {
                    loop_vertices.push(b);
                    let Some(next) = rim
                        .get(&b)
                        .and_then(|n| n.iter().find(|&&c| !used.contains_key(&(b, c))))
                    else {
                        break;
                    };
                    (a, b) = (b, *next);
                }
                let _ = a;
                out.holes += 1;
                out.hole_area += cap_area(x, &loop_vertices);
            }
        }
        out
    }

    /// True for a closed, consistently oriented 2-manifold in one piece.
    pub fn is_closed_manifold(&self) -> bool {
        self.triangles > 0
            && self.boundary_edges == 0
            && self.non_manifold_edges == 0
            && self.non_manifold_vertices == 0
            && self.misoriented_edges == 0
            && self.components == 1
    }
}

impl std::fmt::Display for SurfaceTopology {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} triangles in {} piece(s), {:.0} mm²: {} holes ({} boundary edges, {:.1} mm² to cap), {} non-manifold edges, {} non-manifold vertices, {} misoriented edges",
            self.triangles,
            self.components,
            self.area * 1e6,
            self.holes,
            self.boundary_edges,
            self.hole_area * 1e6,
            self.non_manifold_edges,
            self.non_manifold_vertices,
            self.misoriented_edges
        )
    }
}

/// `surface` (closed, outward) made a 2-manifold where it is not: at a
/// vertex whose triangles form more than one fan when joined only through
/// its manifold edges and, at a non-manifold edge, between the two
/// triangles that bound one solid wedge (two sheets that touch at the
/// vertex or along the edge), every fan
/// gets its own copy of the vertex, moved `inset` (m) inward along the fan's
/// mean normal so that the sheets no longer touch (cutting the surface apart
/// there, as Guéziec et al. 2001 do). Returns the surface and how many
/// vertices were split.
pub fn split_non_manifold(surface: &TriSurface, inset: f64) -> (TriSurface, usize) {
    let mut out = surface.clone();
    let tris = &surface.triangles;
    let mut uses: HashMap<(u32, u32), usize> = HashMap::new();
    for t in tris {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            *uses.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    // at a non-manifold edge, the triangles that bound one solid wedge
    let wedges = wedge_pairs(surface, &uses);
    let joins = |a: u32, b: u32, ti: usize, tj: usize| {
        let e = (a.min(b), a.max(b));
        uses.get(&e) == Some(&2) || wedges.contains(&(ti.min(tj), ti.max(tj)))
    };
    let mut around: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    for (i, t) in tris.iter().enumerate() {
        for &v in t {
            around.entry(v).or_default().push(i);
        }
    }
    let mut split = 0;
    for (&v, ts) in &around {
        let label = fan_labels(v, ts, tris, &joins);
        let n = label.iter().max().map_or(0, |m| m + 1);
        if n < 2 {
            continue;
        }
        split += 1;
        let p = surface.vertices[v as usize];
        for fan in 0..n {
            let members: Vec<usize> = ts
                .iter()
                .zip(&label)
                .filter(|(_, l)| **l == fan)
                .map(|(t, _)| *t)
                .collect();
            let normal = members
                .iter()
                .map(|&t| unit_normal(&surface.vertices, &tris[t]))
                .sum::<Vector3<f64>>()
                .try_normalize(0.0)
                .unwrap_or_default();
            let index = if fan == 0 {
                v
            } else {
                out.vertices.push(p);
                (out.vertices.len() - 1) as u32
            };
            out.vertices[index as usize] = p - inset * normal;
            for t in members {
                for w in out.triangles[t].iter_mut().filter(|w| **w == v) {
                    *w = index;
                }
            }
        }
    }
    (out, split)
}

/// At every edge used by more than two triangles, the pairs of triangles
/// (lower index first) that bound one solid wedge around it: sorted by angle
/// about the edge, a triangle whose inside (behind its normal) faces the
/// next one pairs with it when the next one's inside faces back.
fn wedge_pairs(surface: &TriSurface, uses: &HashMap<(u32, u32), usize>) -> std::collections::HashSet<(usize, usize)> {
    let x = &surface.vertices;
    let mut at: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
    for (i, t) in surface.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let e = (a.min(b), a.max(b));
            if uses.get(&e).is_some_and(|&n| n > 2) {
                at.entry(e).or_default().push(i);
            }
        }
    }
    let mut pairs = std::collections::HashSet::new();
    for ((a, b), ts) in at {
        let (pa, pb) = (x[a as usize], x[b as usize]);
        let u = (pb - pa).try_normalize(0.0).unwrap_or_default();
        let e1 = u
            .cross(&Vector3::x())
            .try_normalize(1e-9)
            .unwrap_or_else(|| u.cross(&Vector3::y()).normalize());
        let e2 = u.cross(&e1);
        // (angle, triangle, inside toward increasing angle)
        let mut fan: Vec<(f64, usize, bool)> = ts
            .iter()
            .map(|&t| {
                let c = surface.triangles[t]
                    .iter()
                    .copied()
                    .find(|&w| w != a && w != b)
                    .unwrap_or(a);
                let d = x[c as usize] - pa;
                let d = d - u * d.dot(&u);
                let n = unit_normal(x, &surface.triangles[t]);
                (d.dot(&e2).atan2(d.dot(&e1)), t, n.dot(&u.cross(&d)) < 0.0)
            })
            .collect();
        fan.sort_by(|p, q| p.0.total_cmp(&q.0));
        for k in 0..fan.len() {
            let (this, next) = (fan[k], fan[(k + 1) % fan.len()]);
            if this.2 && !next.2 {
                pairs.insert((this.1.min(next.1), this.1.max(next.1)));
            }
        }
    }
    pairs
}

/// Per triangle of `ts` (all holding vertex `v`), the fan it belongs to
/// around `v`: triangles `i`, `j` sharing the edge `v`–`w` are joined when
/// `joins(v, w, i, j)`.
fn fan_labels(v: u32, ts: &[usize], tris: &[[u32; 3]], joins: &dyn Fn(u32, u32, usize, usize) -> bool) -> Vec<usize> {
    let mut parent: Vec<usize> = (0..ts.len()).collect();
    fn root(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    let others = |t: &[u32; 3]| -> [u32; 2] {
        let k = t.iter().position(|&w| w == v).unwrap_or(0);
        [t[(k + 1) % 3], t[(k + 2) % 3]]
    };
    for i in 0..ts.len() {
        for j in i + 1..ts.len() {
            let (a, b) = (others(&tris[ts[i]]), others(&tris[ts[j]]));
            if a.iter().any(|w| b.contains(w) && joins(v, *w, ts[i], ts[j])) {
                let (ri, rj) = (root(&mut parent, i), root(&mut parent, j));
                parent[ri] = rj;
            }
        }
    }
    let mut label = vec![usize::MAX; ts.len()];
    let mut names: HashMap<usize, usize> = HashMap::new();
    for (i, l) in label.iter_mut().enumerate() {
        let r = root(&mut parent, i);
        let next = names.len();
        *l = *names.entry(r).or_insert(next);
    }
    label
}

/// Number of fans the triangles `ts` (all holding vertex `v`) form around `v`.
fn fans(v: u32, ts: &[usize], tris: &[[u32; 3]]) -> usize {
    fan_labels(v, ts, tris, &|_, _, _, _| true)
        .into_iter()
        .max()
        .map_or(0, |m| m + 1)
}

/// Area of the fan from the centroid of a closed loop of vertices.
fn cap_area(x: &[Vector3<f64>], ring: &[u32]) -> f64 {
    let p: Vec<Vector3<f64>> = ring.iter().filter_map(|&v| x.get(v as usize).copied()).collect();
    if p.len() < 3 {
        return 0.0;
    }
    let c = p.iter().sum::<Vector3<f64>>() / p.len() as f64;
    p.iter()
        .zip(p.iter().cycle().skip(1))
        .map(|(a, b)| 0.5 * (a - c).cross(&(b - c)).norm())
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::skin::fixtures::octahedron;

    #[test]
    fn a_closed_surface_is_a_closed_manifold() {
        let t = SurfaceTopology::of(&octahedron());
        assert!(t.is_closed_manifold(), "{t}");
        assert_eq!(t.holes, 0);
    }

    #[test]
    fn a_missing_triangle_is_one_hole_of_its_area() {
        let mut s = octahedron();
        s.triangles.remove(0);
        let t = SurfaceTopology::of(&s);
        assert_eq!((t.holes, t.boundary_edges), (1, 3), "{t}");
        // the cap of a triangle's rim from its centroid has the triangle's area
        let face = 0.5 * (2f64).sqrt() * (2f64).sqrt() * (3f64).sqrt() / 2.0;
        assert!((t.hole_area - face).abs() < 1e-12, "{} vs {face}", t.hole_area);
        assert!(!t.is_closed_manifold());
    }

    #[test]
    fn two_cones_touching_at_a_tip_make_a_non_manifold_vertex() {
        let mut s = octahedron();
        // a second octahedron sharing vertex 0
        let shift = Vector3::new(2.0, 0.0, 0.0);
        let base = s.vertices.len() as u32;
        let copy: Vec<Vector3<f64>> = s.vertices.iter().map(|v| v + shift).collect();
        s.vertices.extend(copy);
        let tris: Vec<[u32; 3]> = s.triangles.clone();
        for t in tris {
            // its vertex 1 (at x = 1 after the shift) becomes vertex 0
            s.triangles.push(t.map(|v| if v == 1 { 0 } else { v + base }));
        }
        let t = SurfaceTopology::of(&s);
        assert_eq!(t.non_manifold_vertices, 1, "{t}");
        assert_eq!((t.boundary_edges, t.non_manifold_edges), (0, 0));
    }

    #[test]
    fn splitting_separates_sheets_that_touch() {
        // two octahedra sharing a vertex, and two sharing an edge
        for shared in [1usize, 2] {
            let mut s = octahedron();
            let base = s.vertices.len() as u32;
            // the copy's vertices 1 (and 2, moved onto 0's and 2's places) are the shared ones
            let copy: Vec<Vector3<f64>> = s.vertices.iter().map(|v| v + Vector3::new(2.0, 0.0, 0.0)).collect();
            s.vertices.extend(copy);
            let tris = s.triangles.clone();
            for t in tris {
                s.triangles.push(t.map(|v| match (v, shared) {
                    (1, _) => 0,
                    (2, 2) => 2,
                    _ => v + base,
                }));
            }
            let before = SurfaceTopology::of(&s);
            assert!(!before.is_closed_manifold());
            let (m, split) = split_non_manifold(&s, 1e-3);
            let after = SurfaceTopology::of(&m);
            assert_eq!(split, shared, "{after}");
            assert_eq!(
                (
                    after.non_manifold_edges,
                    after.non_manifold_vertices,
                    after.boundary_edges
                ),
                (0, 0, 0),
                "{after}"
            );
            assert_eq!(after.components, 2);
        }
    }
}
