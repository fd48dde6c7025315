//! The sparsity pattern of the global Hessian, built once per mesh (and
//! attachment topology) and filled every Newton iteration.
//!
//! The matrix is stored as the upper triangle, column by column (CSC), in the
//! permuted DOF order of a [`FillOrdering`]: DOF $3v+i$ lives at row/column
//! $3\pi(v)+i$. Column $3\pi(v)+k$ holds first the 3-row blocks of the
//! vertices $u$ adjacent to $v$ with $\pi(u) < \pi(v)$ (sorted by $\pi(u)$), then
//! rows $3\pi(v) .. 3\pi(v)+k$ of the diagonal block. A tet therefore needs only
//! the rank of each of its six vertex pairs within the higher vertex's list to
//! find where its 78 upper-triangle entries go.

use nalgebra::Vector3;

use super::frozen::FrozenVertices;
use super::ordering::{FillOrdering, VertexGraph, vertex_permutation};
use crate::fem::attachment::MAX_ATTACHMENT_VERTICES;
use crate::fem::{AttachmentSet, Tet4Mesh};

/// Local vertex pairs of a tet, in the order of the rank arrays.
pub const TET_PAIRS: [(usize, usize); 6] = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)];

/// Vertex pairs (a < b) of an attachment with [`MAX_ATTACHMENT_VERTICES`] slots.
pub const ATTACHMENT_PAIRS: usize = MAX_ATTACHMENT_VERTICES * (MAX_ATTACHMENT_VERTICES - 1) / 2;

/// Index of the local pair (a, b), a < b, of an attachment (row-major upper triangle).
#[inline]
pub fn attachment_pair(a: usize, b: usize) -> usize {
    debug_assert!(a < b && b < MAX_ATTACHMENT_VERTICES);
    a * (2 * MAX_ATTACHMENT_VERTICES - a - 1) / 2 + (b - a - 1)
}

/// Upper-triangular CSC pattern of the Hessian with scatter maps.
#[derive(Clone, Debug)]
pub struct HessianPattern {
    /// Number of DOFs (3 per vertex).
    pub n_dofs: usize,
    /// (n_vertices) position of each vertex in the permuted order.
    pub vertex_perm: Vec<u32>,
    /// Whether faer should compute its own (AMD) ordering on top.
    pub faer_amd: bool,
    /// (n_dofs + 1) column offsets.
    pub col_ptr: Vec<u32>,
    /// (nnz) row indices, sorted within each column.
    pub row_idx: Vec<u32>,
    /// (n_vertices) number of lower neighbours of each vertex (by original id).
    pub n_lower: Vec<u32>,
    /// (n_tets) rank of the lower vertex in the higher vertex's lower list, per [`TET_PAIRS`].
    pub tet_ranks: Vec<[u32; 6]>,
    /// (n_attachments) same for the vertex pairs of each attachment.
    pub attachment_ranks: Vec<[u32; ATTACHMENT_PAIRS]>,
    /// (n_dofs) position of each diagonal entry in `row_idx` (by permuted DOF).
    pub diagonal: Vec<u32>,
    /// (n_attachments) the vertices each attachment spans (topology check).
    attachment_vertices: Vec<Vec<u32>>,
    /// The frozen vertices it was built for ([`super::frozen`]): they couple
    /// to nothing (topology check).
    frozen: Option<Vec<bool>>,
}

/// An attachment that cannot enter the Hessian pattern.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum PatternError {
    /// Attachment `index` has a length outside 1..=4 or a vertex past the mesh.
    #[error("attachment {index} has a bad length or a vertex index past the mesh's {n_vertices} vertices")]
    Attachment {
        /// The attachment.
        index: usize,
        /// Vertices in the mesh.
        n_vertices: usize,
    },
}

impl HessianPattern {
    /// Builds the pattern for a mesh and the topology of its attachments;
    /// fails on an attachment with a bad vertex index or length.
    pub fn new(mesh: &Tet4Mesh, attachments: &AttachmentSet, ordering: FillOrdering) -> Result<Self, PatternError> {
        Self::with_frozen(mesh, attachments, None, ordering)
    }

    /// The pattern of the free vertices only ([`super::frozen`]): a vertex
    /// flagged in `frozen` keeps its diagonal block and couples to nothing, so
    /// the factorization does not see it. `frozen` has one flag per vertex
    /// (the caller checks; [`crate::solver::QuasistaticProblem::set_frozen`]).
    pub fn with_frozen(
        mesh: &Tet4Mesh,
        attachments: &AttachmentSet,
        frozen: Option<&[bool]>,
        ordering: FillOrdering,
    ) -> Result<Self, PatternError> {
        let n = mesh.n_vertices();
        for (index, att) in attachments.attachments.iter().enumerate() {
            let len = att.len as usize;
            if !(1..=MAX_ATTACHMENT_VERTICES).contains(&len) || att.vertices[..len].iter().any(|&v| v as usize >= n) {
                return Err(PatternError::Attachment { index, n_vertices: n });
            }
        }
        let groups = mesh
            .tets
            .iter()
            .map(|t| &t[..])
            .chain(attachments.attachments.iter().map(|a| &a.vertices[..a.len as usize]));
        let graph = match frozen {
            None => VertexGraph::from_groups(n, groups),
            Some(f) => {
                let free: Vec<Vec<u32>> = groups
                    .map(|g| g.iter().copied().filter(|&v| !f[v as usize]).collect())
                    .collect();
                VertexGraph::from_groups(n, free.iter().map(|g| &g[..]))
            }
        };
        let perm = vertex_permutation(ordering, &graph, &mesh.vertices);
        let faer_amd = perm.is_none();
        let vertex_perm = perm.unwrap_or_else(|| (0..n as u32).collect());
        let mut pattern = Self::from_graph(&graph, vertex_perm, faer_amd, mesh, attachments);
        pattern.frozen = frozen.map(<[bool]>::to_vec);
        Ok(pattern)
    }

    /// Checks that `mesh`, `attachments` and `frozen` have the topology this
    /// pattern was built for (tet and vertex counts, attachment vertices, the
    /// frozen vertices).
    pub fn check_topology(
        &self,
        mesh: &Tet4Mesh,
        attachments: &AttachmentSet,
        frozen: Option<&FrozenVertices>,
    ) -> Result<(), String> {
        if mesh.n_vertices() != self.vertex_perm.len() || mesh.n_tets() != self.tet_ranks.len() {
            return Err(format!(
                "mesh has {} vertices and {} tets, the solver was built for {} and {}",
                mesh.n_vertices(),
                mesh.n_tets(),
                self.vertex_perm.len(),
                self.tet_ranks.len()
            ));
        }
        if frozen.map(FrozenVertices::mask) != self.frozen.as_deref() {
            return Err("the frozen vertices changed since the solver was built".into());
        }
        if attachments.len() != self.attachment_vertices.len() {
            return Err(format!(
                "{} attachments, the solver was built for {}",
                attachments.len(),
                self.attachment_vertices.len()
            ));
        }
        for (i, (att, built)) in attachments
            .attachments
            .iter()
            .zip(&self.attachment_vertices)
            .enumerate()
        {
            if &att.vertices[..att.len as usize] != built.as_slice() {
                return Err(format!("attachment {i} now spans other vertices"));
            }
        }
        Ok(())
    }
    fn from_graph(
        graph: &VertexGraph,
        vertex_perm: Vec<u32>,
        faer_amd: bool,
        mesh: &Tet4Mesh,
        attachments: &AttachmentSet,
    ) -> Self {
        let n = graph.len();
        let mut inverse = vec![0u32; n];
        for (v, &p) in vertex_perm.iter().enumerate() {
            inverse[p as usize] = v as u32;
        }
        // lower lists sorted by permuted index, per vertex
        let mut lower: Vec<Vec<u32>> = vec![Vec::new(); n];
        for v in 0..n {
            let pv = vertex_perm[v];
            let mut l: Vec<u32> = graph
                .neighbors(v)
                .iter()
                .map(|&u| vertex_perm[u as usize])
                .filter(|&pu| pu < pv)
                .collect();
            l.sort_unstable();
            lower[v] = l;
        }
        let n_dofs = 3 * n;
        let mut col_ptr = Vec::with_capacity(n_dofs + 1);
        let mut row_idx = Vec::new();
        let mut diagonal = vec![0u32; n_dofs];
        col_ptr.push(0u32);
        for pv in 0..n as u32 {
            let v = inverse[pv as usize] as usize;
            for k in 0..3u32 {
                for &pu in &lower[v] {
                    row_idx.extend([3 * pu, 3 * pu + 1, 3 * pu + 2]);
                }
                for i in 0..=k {
                    row_idx.push(3 * pv + i);
                }
                diagonal[(3 * pv + k) as usize] = (row_idx.len() - 1) as u32;
                col_ptr.push(row_idx.len() as u32);
            }
        }
        let rank = |a: u32, b: u32| -> u32 {
            // rank of the lower of (a, b) in the higher's lower list
            let (pa, pb) = (vertex_perm[a as usize], vertex_perm[b as usize]);
            let (lo, hi) = if pa < pb { (pa, b) } else { (pb, a) };
            if a == b {
                return 0;
            }
            lower[hi as usize].binary_search(&lo).map(|r| r as u32).unwrap_or(0)
        };
        let tet_ranks = mesh
            .tets
            .iter()
            .map(|t| TET_PAIRS.map(|(a, b)| rank(t[a], t[b])))
            .collect();
        let attachment_ranks = attachments
            .attachments
            .iter()
            .map(|att| {
                let mut ranks = [0u32; ATTACHMENT_PAIRS];
                let len = att.len as usize;
                for a in 0..len {
                    for b in a + 1..len {
                        ranks[attachment_pair(a, b)] = rank(att.vertices[a], att.vertices[b]);
                    }
                }
                ranks
            })
            .collect();
        let n_lower = lower.iter().map(|l| l.len() as u32).collect();
        Self {
            n_dofs,
            vertex_perm,
            faer_amd,
            col_ptr,
            row_idx,
            n_lower,
            tet_ranks,
            attachment_ranks,
            diagonal,
            attachment_vertices: attachments
                .attachments
                .iter()
                .map(|a| a.vertices[..a.len as usize].to_vec())
                .collect(),
            frozen: None,
        }
    }

    /// Number of stored (upper-triangle) entries.
    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    /// Position in the value array of entry (DOF `i` of vertex `a`, DOF `k` of
    /// vertex `b`), where `rank` is the pair's rank (ignored when `a == b`).
    /// Returns `None` for the strictly-lower half of a diagonal block.
    #[inline]
    pub fn entry(&self, a: u32, i: usize, b: u32, k: usize, rank: u32) -> Option<usize> {
        let (pa, pb) = (self.vertex_perm[a as usize], self.vertex_perm[b as usize]);
        if a == b {
            if i > k {
                return None;
            }
            let col = 3 * pb as usize + k;
            return Some(self.col_ptr[col] as usize + 3 * self.n_lower[b as usize] as usize + i);
        }
        // the column belongs to the higher vertex
        let (row_vertex_i, col_vertex, col_k) = if pa < pb { (i, b, k) } else { (k, a, i) };
        let pc = self.vertex_perm[col_vertex as usize] as usize;
        Some(self.col_ptr[3 * pc + col_k] as usize + 3 * rank as usize + row_vertex_i)
    }

    /// Permuted index of DOF `i` of vertex `v`.
    #[inline]
    pub fn dof(&self, v: usize, i: usize) -> usize {
        3 * self.vertex_perm[v] as usize + i
    }

    /// Scatters per-vertex vectors into permuted flat order.
    pub fn to_permuted(&self, x: &[Vector3<f64>], out: &mut [f64]) {
        for (v, xv) in x.iter().enumerate() {
            let p = 3 * self.vertex_perm[v] as usize;
            out[p..p + 3].copy_from_slice(xv.as_slice());
        }
    }

    /// Gathers permuted flat order back into per-vertex vectors.
    pub fn from_permuted(&self, flat: &[f64], out: &mut [Vector3<f64>]) {
        for (v, xv) in out.iter_mut().enumerate() {
            let p = 3 * self.vertex_perm[v] as usize;
            *xv = Vector3::new(flat[p], flat[p + 1], flat[p + 2]);
        }
    }
}

impl HessianPattern {
    /// The full symmetric matrix in original DOF order (for tests and small
    /// systems only: O(n²) memory).
    pub fn to_dense(&self, values: &[f64]) -> nalgebra::DMatrix<f64> {
        let n = self.n_dofs;
        let mut inverse = vec![0usize; n];
        for v in 0..self.vertex_perm.len() {
            for i in 0..3 {
                inverse[self.dof(v, i)] = 3 * v + i;
            }
        }
        let mut m = nalgebra::DMatrix::zeros(n, n);
        for col in 0..n {
            let range = self.col_ptr[col] as usize..self.col_ptr[col + 1] as usize;
            for (&row, &value) in self.row_idx[range.clone()].iter().zip(&values[range]) {
                let (r, c) = (inverse[row as usize], inverse[col]);
                m[(r, c)] = value;
                m[(c, r)] = value;
            }
        }
        m
    }
}
