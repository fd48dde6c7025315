//! Fill-reducing orderings of the mesh vertices for the sparse Cholesky
//! factorization of the Hessian.
//!
//! The Hessian has a 3×3 block per pair of vertices that share a tet, so the
//! orderings here act on the vertex graph and keep each vertex's three DOFs
//! together (DOF $3v + i$ goes to $3\pi(v) + i$), which lets the supernodal
//! factorization use dense 3-column blocks.
//!
//! - [`FillOrdering::Amd`]: faer's approximate minimum degree on the full DOF matrix.
//! - [`FillOrdering::VertexAmd`]: AMD on the vertex graph, expanded to blocks.
//! - [`FillOrdering::NestedDissection`]: geometric nested dissection: split the
//!   vertex set at the median of its longest bounding-box axis, take the
//!   vertices of one half that touch the other as the separator, order both
//!   halves recursively and the separator last (George 1973; for slender,
//!   finger-like meshes the separators are cross-sections).
//! - [`FillOrdering::ReverseCuthillMcKee`]: breadth-first levels from a
//!   pseudo-peripheral vertex, reversed (George & Liu 1981): on slender meshes
//!   the levels are cross-sections and the factor is a band whose width is one
//!   cross-section, less fill than nested dissection or AMD there.
//!
//! # References
//! - George, A., Liu, J. W. H. (1981). Computer Solution of Large Sparse Positive Definite Systems. Prentice-Hall.
//! - George, A. (1973). Nested dissection of a regular finite element mesh. SIAM J. Numer. Anal. 10(2).
//! - Amestoy, P., Davis, T., Duff, I. (1996). An approximate minimum degree ordering algorithm. SIAM J. Matrix Anal. Appl. 17(4).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::SymbolicSparseColMatRef;
use faer::sparse::linalg::amd;
use nalgebra::Vector3;

/// Which fill-reducing ordering the solver uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FillOrdering {
    /// faer's AMD on the scalar (DOF) matrix.
    Amd,
    /// AMD on the vertex graph, 3×3 blocks kept together.
    VertexAmd,
    /// Geometric nested dissection on the vertex graph, blocks kept together.
    NestedDissection,
    /// Reverse Cuthill–McKee on the vertex graph, blocks kept together: a
    /// bandwidth-reducing ordering, the least fill on slender (finger- and
    /// muscle-like) meshes, whose fronts are their cross-sections (`cargo
    /// bench --bench solver`; `docs/performance.md`).
    ReverseCuthillMcKee,
    /// Whichever of [`FillOrdering::Amd`] and
    /// [`FillOrdering::ReverseCuthillMcKee`] gives less fill (decided by the
    /// solver from both symbolic analyses; the default).
    #[default]
    Auto,
}

impl std::str::FromStr for FillOrdering {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "amd" => Ok(Self::Amd),
            "vertex-amd" => Ok(Self::VertexAmd),
            "nd" | "nested-dissection" => Ok(Self::NestedDissection),
            "rcm" => Ok(Self::ReverseCuthillMcKee),
            "auto" => Ok(Self::Auto),
            _ => Err(format!("unknown ordering '{s}' (auto, amd, vertex-amd, nd, rcm)")),
        }
    }
}

/// Vertex adjacency in CSR form (sorted, no self loops).
#[derive(Clone, Debug)]
pub struct VertexGraph {
    /// (n_vertices + 1) offsets into `neighbors`.
    pub offsets: Vec<u32>,
    /// Concatenated neighbour lists.
    pub neighbors: Vec<u32>,
}

impl VertexGraph {
    /// Graph in which every pair of vertices within one group is connected.
    pub fn from_groups<'a>(n_vertices: usize, groups: impl Iterator<Item = &'a [u32]> + Clone) -> Self {
        let mut pairs: Vec<(u32, u32)> = Vec::new();
        for g in groups {
            for (a, &u) in g.iter().enumerate() {
                for &v in &g[a + 1..] {
                    if u != v {
                        pairs.push((u, v));
                        pairs.push((v, u));
                    }
                }
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        let mut offsets = vec![0u32; n_vertices + 1];
        for &(u, _) in &pairs {
            offsets[u as usize + 1] += 1;
        }
        for i in 0..n_vertices {
            offsets[i + 1] += offsets[i];
        }
        Self {
            offsets,
            neighbors: pairs.into_iter().map(|(_, v)| v).collect(),
        }
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.offsets.len() - 1
    }

    /// True when there are no vertices.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Neighbours of `v`.
    #[inline]
    pub fn neighbors(&self, v: usize) -> &[u32] {
        &self.neighbors[self.offsets[v] as usize..self.offsets[v + 1] as usize]
    }
}

/// Vertex permutation `perm[v]` = position of vertex `v` in elimination order,
/// or `None` for [`FillOrdering::Amd`] (faer orders the DOFs itself).
/// [`FillOrdering::Auto`] is resolved by the solver; here it means AMD.
pub fn vertex_permutation(ordering: FillOrdering, graph: &VertexGraph, positions: &[Vector3<f64>]) -> Option<Vec<u32>> {
    match ordering {
        FillOrdering::Amd | FillOrdering::Auto => None,
        FillOrdering::VertexAmd => Some(vertex_amd(graph)),
        FillOrdering::NestedDissection => Some(nested_dissection(graph, positions)),
        FillOrdering::ReverseCuthillMcKee => Some(reverse_cuthill_mckee(graph)),
    }
}

/// Breadth-first levels from `start`; returns (visit order, last level's vertices, number of levels).
fn bfs(
    graph: &VertexGraph,
    start: usize,
    mark: &mut [u32],
    stamp: u32,
    sort_by_degree: bool,
) -> (Vec<u32>, Vec<u32>, usize) {
    let mut order = vec![start as u32];
    mark[start] = stamp;
    let mut level_start = 0;
    let mut last_level = vec![start as u32];
    let mut n_levels = 0;
    while level_start < order.len() {
        let level_end = order.len();
        n_levels += 1;
        for idx in level_start..level_end {
            let v = order[idx] as usize;
            let first_new = order.len();
            for &u in graph.neighbors(v) {
                if mark[u as usize] != stamp {
                    mark[u as usize] = stamp;
                    order.push(u);
                }
            }
            if sort_by_degree {
                order[first_new..].sort_by_key(|&u| (graph.neighbors(u as usize).len(), u));
            }
        }
        if order.len() > level_end {
            last_level = order[level_end..].to_vec();
        }
        level_start = level_end;
    }
    (order, last_level, n_levels)
}

/// Reverse Cuthill–McKee (George & Liu 1981) with a pseudo-peripheral start
/// per connected piece.
fn reverse_cuthill_mckee(graph: &VertexGraph) -> Vec<u32> {
    let n = graph.len();
    let mut mark = vec![0u32; n];
    let mut placed = vec![false; n];
    let mut order: Vec<u32> = Vec::with_capacity(n);
    let mut stamp = 0u32;
    for seed in 0..n {
        if placed[seed] {
            continue;
        }
        // pseudo-peripheral vertex: repeat BFS from a min-degree vertex of the last level
        let mut start = seed;
        let mut depth = 0usize;
        for _ in 0..4 {
            stamp += 1;
            let (visit, last, ecc) = bfs(graph, start, &mut mark, stamp, false);
            if ecc <= depth || visit.len() == 1 {
                break;
            }
            depth = ecc;
            start = last
                .iter()
                .copied()
                .min_by_key(|&u| graph.neighbors(u as usize).len())
                .unwrap_or(start as u32) as usize;
        }
        stamp += 1;
        let (visit, _, _) = bfs(graph, start, &mut mark, stamp, true);
        for &v in &visit {
            placed[v as usize] = true;
        }
        order.extend(visit);
    }
    order.reverse();
    let mut perm = vec![0u32; n];
    for (pos, &v) in order.iter().enumerate() {
        perm[v as usize] = pos as u32;
    }
    perm
}

fn vertex_amd(graph: &VertexGraph) -> Vec<u32> {
    let n = graph.len();
    // upper triangle (row < col) plus diagonal, column-major
    let mut col_ptr = vec![0u32; n + 1];
    let mut row_idx = Vec::new();
    for v in 0..n {
        row_idx.extend(graph.neighbors(v).iter().copied().filter(|&u| (u as usize) < v));
        row_idx.push(v as u32);
        col_ptr[v + 1] = row_idx.len() as u32;
    }
    let sym = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
    let mut fwd = vec![0u32; n];
    let mut inv = vec![0u32; n];
    let mut mem = MemBuffer::new(amd::order_scratch::<u32>(n, row_idx.len()));
    match amd::order(
        &mut fwd,
        &mut inv,
        sym,
        amd::Control::default(),
        MemStack::new(&mut mem),
    ) {
        // fwd[i] = vertex eliminated i-th; inv[v] = its position
        Ok(_) => inv,
        Err(_) => (0..n as u32).collect(),
    }
}

/// Leaves of the dissection with at most this many vertices are not split.
const ND_LEAF: usize = 24;

fn nested_dissection(graph: &VertexGraph, positions: &[Vector3<f64>]) -> Vec<u32> {
    let n = graph.len();
    let mut order: Vec<u32> = Vec::with_capacity(n);
    // side[v]: which part of the current split v is in (reused scratch)
    let mut side = vec![u8::MAX; n];
    // Iterative post-order: (set, separator-pending) frames.
    enum Frame {
        Split(Vec<u32>),
        Emit(Vec<u32>),
    }
    let mut frames = vec![Frame::Split((0..n as u32).collect())];
    while let Some(frame) = frames.pop() {
        match frame {
            Frame::Emit(sep) => order.extend(sep),
            Frame::Split(set) => {
                if set.len() <= ND_LEAF {
                    order.extend(set);
                    continue;
                }
                let (left, right, sep) = bisect(&set, graph, positions, &mut side);
                // processed in reverse push order: left, right, then separator
                frames.push(Frame::Emit(sep));
                frames.push(Frame::Split(right));
                frames.push(Frame::Split(left));
            }
        }
    }
    let mut perm = vec![0u32; n];
    for (pos, &v) in order.iter().enumerate() {
        perm[v as usize] = pos as u32;
    }
    perm
}

/// Splits `set` at the median of its longest axis; the separator is the
/// smaller of the two one-sided boundaries.
fn bisect(
    set: &[u32],
    graph: &VertexGraph,
    positions: &[Vector3<f64>],
    side: &mut [u8],
) -> (Vec<u32>, Vec<u32>, Vec<u32>) {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for &v in set {
        lo = lo.inf(&positions[v as usize]);
        hi = hi.sup(&positions[v as usize]);
    }
    let axis = (hi - lo).imax();
    let mut sorted: Vec<u32> = set.to_vec();
    sorted.sort_unstable_by(|&a, &b| positions[a as usize][axis].total_cmp(&positions[b as usize][axis]));
    // split at the median *value*, so that vertices on one plane (structured
    // meshes) stay on one side and the separator is a single cross-section
    let median = positions[sorted[sorted.len() / 2] as usize][axis];
    let mut mid = sorted.partition_point(|&v| positions[v as usize][axis] < median);
    if mid == 0 {
        mid = sorted.len() / 2;
    }
    for (i, &v) in sorted.iter().enumerate() {
        side[v as usize] = u8::from(i >= mid);
    }
    let touches_other = |v: u32, s: u8, side: &[u8]| {
        graph.neighbors(v as usize).iter().any(|&u| {
            let su = side[u as usize];
            su != u8::MAX && su != s
        })
    };
    let boundary_left: Vec<u32> = sorted[..mid]
        .iter()
        .copied()
        .filter(|&v| touches_other(v, 0, side))
        .collect();
    let boundary_right: Vec<u32> = sorted[mid..]
        .iter()
        .copied()
        .filter(|&v| touches_other(v, 1, side))
        .collect();
    let sep = if boundary_left.len() <= boundary_right.len() {
        boundary_left
    } else {
        boundary_right
    };
    for &v in &sep {
        side[v as usize] = 2;
    }
    let mut left = Vec::with_capacity(mid);
    let mut right = Vec::with_capacity(set.len() - mid);
    for &v in &sorted {
        match side[v as usize] {
            0 => left.push(v),
            1 => right.push(v),
            _ => {}
        }
    }
    // reset scratch for the recursion
    for &v in set {
        side[v as usize] = u8::MAX;
    }
    (left, right, sep)
}
