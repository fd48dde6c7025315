//! Mesh topology of linear tet meshes: the outward-oriented boundary surface,
//! vertex and face adjacency in compressed (CSR) form, connected components,
//! and area-weighted vertex normals of a triangle surface.
//!
//! Local faces follow [`TET_FACES`]: face `i` of a tet is the face opposite its
//! local vertex `i`, ordered so that for a positively oriented tet
//! ($\det[x_1 - x_0, x_2 - x_0, x_3 - x_0] > 0$) the normal
//! $(b - a) \times (c - a)$ of the face $[a, b, c]$ points out of the tet.
//!
//! None of these functions panics on inconsistent connectivity: a vertex index
//! at or beyond `n_vertices` extends the vertex range instead, and faces with
//! indices outside `positions` are skipped by [`surface_vertex_normals`].
//! Tet indices are stored as `u32`, like vertex indices.

use nalgebra::Vector3;

use super::mesh::Tet4;

/// Local vertices of the face opposite each local vertex, oriented outward for
/// a positively oriented tet: `TET_FACES[i]` is the face opposite vertex `i`.
///
/// For the reference tet $x_0 = 0$, $x_i = e_i$, face 0 is
/// $[e_1, e_2, e_3]$ with normal $(1, 1, 1)$, face 1 lies in the plane
/// $x = 0$ with normal $-e_1$, face 2 in $y = 0$ with normal $-e_2$, and face 3
/// in $z = 0$ with normal $-e_3$.
pub const TET_FACES: [[usize; 3]; 4] = [[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]];

/// The vertices of local face `local` (0..4) of `tet`, oriented outward.
#[inline]
fn face_vertices(tet: &Tet4, local: usize) -> [u32; 3] {
    let f = TET_FACES[local];
    [tet[f[0]], tet[f[1]], tet[f[2]]]
}

/// Every face of every tet as (sorted vertex key, `4 * tet + local`), sorted, so
/// that copies of the same face are adjacent and ties are broken
/// deterministically.
fn sorted_face_keys(tets: &[Tet4]) -> Vec<([u32; 3], usize)> {
    let mut faces = Vec::with_capacity(4 * tets.len());
    for (t, tet) in tets.iter().enumerate() {
        for local in 0..4 {
            let mut key = face_vertices(tet, local);
            key.sort_unstable();
            faces.push((key, 4 * t + local));
        }
    }
    faces.sort_unstable();
    faces
}

/// The boundary faces (faces that belong to exactly one tet), each with the
/// index of the tet it belongs to.
///
/// Faces are oriented as in [`boundary_faces`] and ordered by tet, then by local
/// face ([`TET_FACES`]). A face shared by three or more tets (non-manifold
/// input) is not a boundary face.
pub fn boundary_faces_with_tets(tets: &[Tet4]) -> Vec<([u32; 3], usize)> {
    let faces = sorted_face_keys(tets);
    let mut ids: Vec<usize> = faces
        .chunk_by(|a, b| a.0 == b.0)
        .filter(|group| group.len() == 1)
        .map(|group| group[0].1)
        .collect();
    ids.sort_unstable();
    ids.into_iter()
        .map(|id| (face_vertices(&tets[id / 4], id % 4), id / 4))
        .collect()
}

/// The boundary surface: faces that belong to exactly one tet, oriented so that
/// the normal $(b - a) \times (c - a)$ of `[a, b, c]` points out of the tet
/// (for positively oriented tets).
///
/// The order is deterministic: by tet, then by local face ([`TET_FACES`]). For
/// a valid mesh the result is a closed, consistently oriented triangle surface
/// whose enclosed signed volume $\sum a \cdot (b \times c) / 6$ equals the total
/// tet volume. Runs in $O(n \log n)$ for $n$ tets (sort of face keys).
pub fn boundary_faces(tets: &[Tet4]) -> Vec<[u32; 3]> {
    boundary_faces_with_tets(tets)
        .into_iter()
        .map(|(face, _)| face)
        .collect()
}

/// The number of vertices needed to hold every index: the larger of
/// `n_vertices` and one past the largest index in `tets`.
fn vertex_range(n_vertices: usize, tets: &[Tet4]) -> usize {
    tets.iter()
        .flatten()
        .map(|&v| v as usize + 1)
        .max()
        .map_or(n_vertices, |m| m.max(n_vertices))
}

/// Iterates over the distinct vertices of a tet (a repeated vertex once).
fn distinct_vertices(tet: &Tet4) -> impl Iterator<Item = u32> + '_ {
    tet.iter()
        .enumerate()
        .filter(|&(i, v)| !tet[..i].contains(v))
        .map(|(_, &v)| v)
}

/// Vertex and face adjacency of a tet mesh, in compressed sparse row form.
///
/// Built once with [`Adjacency::new`]; queries are slices into flat arrays.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Adjacency {
    /// (n_vertices + 1) offsets into `vertex_tets`.
    vertex_tet_offsets: Vec<usize>,
    /// Tets around each vertex, ascending.
    vertex_tets: Vec<u32>,
    /// (n_vertices + 1) offsets into `vertex_neighbors`.
    vertex_neighbor_offsets: Vec<usize>,
    /// Vertices sharing a tet with each vertex, ascending, without the vertex.
    vertex_neighbors: Vec<u32>,
    /// (n_tets) neighbour across the face opposite each local vertex.
    tet_neighbors: Vec<[Option<u32>; 4]>,
}

impl Adjacency {
    /// Builds the adjacency of `tets` over `n_vertices` vertices.
    ///
    /// A vertex index at or beyond `n_vertices` extends the vertex range rather
    /// than failing. Two tets are face neighbours when they share a face that
    /// no third tet shares (a face shared by three or more tets, which only
    /// non-manifold input has, gives no neighbours).
    pub fn new(n_vertices: usize, tets: &[Tet4]) -> Self {
        let n = vertex_range(n_vertices, tets);

        // vertex -> tets: counting sort by vertex, tets visited in order, so
        // each list is ascending.
        let mut vertex_tet_offsets = vec![0usize; n + 1];
        for tet in tets {
            for v in distinct_vertices(tet) {
                vertex_tet_offsets[v as usize + 1] += 1;
            }
        }
        for v in 0..n {
            vertex_tet_offsets[v + 1] += vertex_tet_offsets[v];
        }
        let mut next = vertex_tet_offsets.clone();
        let mut vertex_tets = vec![0u32; vertex_tet_offsets[n]];
        for (t, tet) in tets.iter().enumerate() {
            for v in distinct_vertices(tet) {
                let slot = &mut next[v as usize];
                vertex_tets[*slot] = t as u32;
                *slot += 1;
            }
        }

        // vertex -> vertices: union of the tets around each vertex.
        let mut vertex_neighbor_offsets = Vec::with_capacity(n + 1);
        vertex_neighbor_offsets.push(0);
        let mut vertex_neighbors = Vec::with_capacity(vertex_tets.len() * 3 / 2);
        let mut scratch = Vec::new();
        for v in 0..n {
            scratch.clear();
            for &t in &vertex_tets[vertex_tet_offsets[v]..vertex_tet_offsets[v + 1]] {
                scratch.extend(tets[t as usize].iter().copied().filter(|&w| w as usize != v));
            }
            scratch.sort_unstable();
            scratch.dedup();
            vertex_neighbors.extend_from_slice(&scratch);
            vertex_neighbor_offsets.push(vertex_neighbors.len());
        }

        // tet -> tets across faces: pairs of equal face keys.
        let mut tet_neighbors = vec![[None; 4]; tets.len()];
        for group in sorted_face_keys(tets).chunk_by(|a, b| a.0 == b.0) {
            if let [(_, a), (_, b)] = *group {
                tet_neighbors[a / 4][a % 4] = Some((b / 4) as u32);
                tet_neighbors[b / 4][b % 4] = Some((a / 4) as u32);
            }
        }

        Self {
            vertex_tet_offsets,
            vertex_tets,
            vertex_neighbor_offsets,
            vertex_neighbors,
            tet_neighbors,
        }
    }

    /// Number of vertices covered (at least the `n_vertices` given to
    /// [`Adjacency::new`]).
    pub fn n_vertices(&self) -> usize {
        self.vertex_tet_offsets.len().saturating_sub(1)
    }

    /// Number of tets.
    pub fn n_tets(&self) -> usize {
        self.tet_neighbors.len()
    }

    /// The tets that use vertex `v`, ascending; empty for an unused or
    /// out-of-range vertex.
    pub fn vertex_tets(&self, v: usize) -> &[u32] {
        csr_row(&self.vertex_tet_offsets, &self.vertex_tets, v)
    }

    /// The vertices that share a tet with vertex `v`, ascending, without `v`
    /// itself; empty for an unused or out-of-range vertex.
    pub fn vertex_neighbors(&self, v: usize) -> &[u32] {
        csr_row(&self.vertex_neighbor_offsets, &self.vertex_neighbors, v)
    }

    /// The neighbours of tet `t`: entry `i` is the tet across the face opposite
    /// local vertex `i` ([`TET_FACES`]`[i]`), or `None` on the boundary. All
    /// `None` for an out-of-range tet.
    pub fn tet_neighbors(&self, t: usize) -> [Option<u32>; 4] {
        self.tet_neighbors.get(t).copied().unwrap_or([None; 4])
    }
}

/// Row `row` of a CSR array, empty when out of range.
fn csr_row<'a>(offsets: &[usize], data: &'a [u32], row: usize) -> &'a [u32] {
    match (offsets.get(row), offsets.get(row + 1)) {
        (Some(&start), Some(&end)) => &data[start..end],
        _ => &[],
    }
}

/// Union-find root of `v`, with path halving.
fn find(parent: &mut [u32], mut v: u32) -> u32 {
    while parent[v as usize] != v {
        let grandparent = parent[parent[v as usize] as usize];
        parent[v as usize] = grandparent;
        v = grandparent;
    }
    v
}

/// A connected-component label per tet (tets sharing a vertex are connected).
///
/// Labels are `0..k` for `k` components, numbered in order of first appearance
/// in `tets` (tet 0 has label 0). A vertex index at or beyond `n_vertices`
/// extends the vertex range rather than failing.
pub fn components(n_vertices: usize, tets: &[Tet4]) -> Vec<u32> {
    let n = vertex_range(n_vertices, tets);
    // union by size over vertices
    let mut parent: Vec<u32> = (0..n as u32).collect();
    let mut size = vec![1u32; n];
    for tet in tets {
        for &v in &tet[1..] {
            let (a, b) = (find(&mut parent, tet[0]), find(&mut parent, v));
            if a != b {
                let (big, small) = if size[a as usize] >= size[b as usize] {
                    (a, b)
                } else {
                    (b, a)
                };
                parent[small as usize] = big;
                size[big as usize] += size[small as usize];
            }
        }
    }
    const UNLABELLED: u32 = u32::MAX;
    let mut label_of_root = vec![UNLABELLED; n];
    let mut n_labels = 0;
    tets.iter()
        .map(|tet| {
            let root = find(&mut parent, tet[0]) as usize;
            if label_of_root[root] == UNLABELLED {
                label_of_root[root] = n_labels;
                n_labels += 1;
            }
            label_of_root[root]
        })
        .collect()
}

/// Number of connected pieces (tets sharing a vertex are connected); unused
/// vertices are not counted. Equals the number of distinct labels of
/// [`components`].
pub fn count_components(n_vertices: usize, tets: &[Tet4]) -> usize {
    components(n_vertices, tets)
        .into_iter()
        .max()
        .map_or(0, |m| m as usize + 1)
}

/// The outer boundary of a solid that may hold cavities: the edge-connected
/// component of [`boundary_faces`] that encloses the largest volume (a
/// cavity's walls are a component of their own and enclose a negative
/// volume). The faces keep their orientation and order; empty for no tets.
pub fn outer_boundary_faces(vertices: &[Vector3<f64>], tets: &[Tet4]) -> Vec<[u32; 3]> {
    let faces = boundary_faces(tets);
    let label = surface_components(&faces);
    let n = label.iter().max().map_or(0, |m| m + 1);
    let mut volume = vec![0.0; n];
    for (f, &l) in faces.iter().zip(&label) {
        volume[l] += enclosed_volume(vertices, std::slice::from_ref(f));
    }
    let Some(outer) = (0..n).max_by(|&a, &b| volume[a].total_cmp(&volume[b]).then(b.cmp(&a))) else {
        return faces;
    };
    faces
        .into_iter()
        .zip(label)
        .filter(|(_, l)| *l == outer)
        .map(|(f, _)| f)
        .collect()
}

/// The signed volume a closed triangle surface encloses, $\sum a \cdot (b
/// \times c) / 6$ over its triangles `[a, b, c]` (positive for outward
/// triangles; a cavity's walls enclose a negative volume). Triangles with a
/// vertex index outside `x` are skipped.
pub fn enclosed_volume(x: &[Vector3<f64>], faces: &[[u32; 3]]) -> f64 {
    faces
        .iter()
        .filter_map(|f| {
            let [a, b, c] = [x.get(f[0] as usize)?, x.get(f[1] as usize)?, x.get(f[2] as usize)?];
            Some(a.dot(&b.cross(c)) / 6.0)
        })
        .sum()
}

/// The edge-connected components of a triangle surface (triangles sharing
/// an edge are connected): a label per triangle, numbered in the order of
/// each component's first triangle.
pub fn surface_components(faces: &[[u32; 3]]) -> Vec<usize> {
    let mut edges: Vec<((u32, u32), u32)> = Vec::with_capacity(3 * faces.len());
    for (i, f) in faces.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            edges.push(((a.min(b), a.max(b)), i as u32));
        }
    }
    edges.sort_unstable();
    let mut parent: Vec<u32> = (0..faces.len() as u32).collect();
    for pair in edges.windows(2) {
        if pair[0].0 == pair[1].0 {
            let a = find(&mut parent, pair[0].1);
            let b = find(&mut parent, pair[1].1);
            parent[a.max(b) as usize] = a.min(b);
        }
    }
    let mut label = vec![usize::MAX; faces.len()];
    let mut next = 0;
    (0..faces.len() as u32)
        .map(|t| {
            let r = find(&mut parent, t) as usize;
            if label[r] == usize::MAX {
                label[r] = next;
                next += 1;
            }
            label[r]
        })
        .collect()
}

/// The face-connected components of `tets` (tets sharing a face are
/// connected): a label per tet, the largest component labelled 0, then by
/// size (ties broken by the lowest tet index). A solid meshed in one piece
/// has one; more, within one vertex-connected piece ([`components`]), are
/// pieces joined to the rest only at edges or vertices, which turn freely
/// about them (`body::pieces` ties them).
pub fn face_components(tets: &[Tet4]) -> Vec<usize> {
    // union over tets that share a face; the root is the lowest tet index
    let mut parent: Vec<u32> = (0..tets.len() as u32).collect();
    for pair in sorted_face_keys(tets).windows(2) {
        if pair[0].0 == pair[1].0 {
            let a = find(&mut parent, (pair[0].1 / 4) as u32);
            let b = find(&mut parent, (pair[1].1 / 4) as u32);
            parent[a.max(b) as usize] = a.min(b);
        }
    }
    let roots: Vec<usize> = (0..tets.len() as u32).map(|t| find(&mut parent, t) as usize).collect();
    let mut sizes = vec![0usize; tets.len()];
    for &r in &roots {
        sizes[r] += 1;
    }
    // largest first, then by lowest tet
    let mut order: Vec<usize> = (0..tets.len()).filter(|&r| sizes[r] > 0).collect();
    order.sort_by(|&a, &b| sizes[b].cmp(&sizes[a]).then(a.cmp(&b)));
    let mut label = vec![0usize; tets.len()];
    for (l, &r) in order.iter().enumerate() {
        label[r] = l;
    }
    roots.iter().map(|&r| label[r]).collect()
}

/// Area-weighted, normalized vertex normals of a triangle surface.
///
/// Each face `[a, b, c]` adds $(b - a) \times (c - a)$ (twice its area times its
/// unit normal) to its three vertices; the sums are then normalized. A vertex
/// on no face, or whose contributions cancel, gets the zero vector. Faces with
/// a vertex index outside `positions` are skipped. The result has one entry per
/// position.
pub fn surface_vertex_normals(positions: &[Vector3<f64>], faces: &[[u32; 3]]) -> Vec<Vector3<f64>> {
    let mut normals = vec![Vector3::zeros(); positions.len()];
    for face in faces {
        let [Some(a), Some(b), Some(c)] = face.map(|v| positions.get(v as usize)) else {
            continue;
        };
        let weighted = (b - a).cross(&(c - a));
        for &v in face {
            normals[v as usize] += weighted;
        }
    }
    for n in &mut normals {
        *n = n.try_normalize(0.0).unwrap_or_else(Vector3::zeros);
    }
    normals
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesher::{Cuboid, SdfExt, StuffingSettings, stuff};

    #[test]
    fn the_outer_boundary_of_a_hollow_box_leaves_out_the_cavity() {
        let outer = Cuboid::new(Vector3::zeros(), Vector3::repeat(0.02));
        let cavity = Cuboid::new(Vector3::zeros(), Vector3::repeat(0.008));
        let mesh = stuff(&outer.difference(cavity), &StuffingSettings::with_spacing(0.004))
            .unwrap()
            .mesh;
        let all = boundary_faces(&mesh.tets);
        let labels = surface_components(&all);
        assert_eq!(labels.iter().max(), Some(&1), "the box and its cavity");
        let skin = outer_boundary_faces(&mesh.vertices, &mesh.tets);
        assert!(skin.len() < all.len());
        // the outer skin encloses the whole box, the cavity's walls a negative volume
        assert!((enclosed_volume(&mesh.vertices, &skin) - 0.04f64.powi(3)).abs() < 1e-9);
        let walls: Vec<[u32; 3]> = all.iter().filter(|f| !skin.contains(f)).copied().collect();
        assert!((enclosed_volume(&mesh.vertices, &walls) + 0.016f64.powi(3)).abs() < 1e-9);
    }
}
