//! Why a fiber field or a handle set could not be made: each names the item
//! and carries the numbers.

use crate::solver::dirichlet::LinearSolveError;

/// The two ends of a muscle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RegionRole {
    /// The origin region (Laplace value 0).
    Origin,
    /// The insertion region (Laplace value 1).
    Insertion,
}

impl std::fmt::Display for RegionRole {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Origin => "origin",
            Self::Insertion => "insertion",
        })
    }
}

/// Why a fiber field could not be computed.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum FiberError {
    /// A region has no vertex.
    #[error("the {role} region holds no vertex of the mesh")]
    EmptyRegion {
        /// Which region.
        role: RegionRole,
    },
    /// An organ's region balls hold no vertex (or too few).
    #[error(
        "the organ's {role} region(s) hold {vertices} vertices, too few; the nearest vertex is {gap:.3e} m outside the nearest ball"
    )]
    RegionMissesMesh {
        /// Which region.
        role: RegionRole,
        /// Vertices inside the balls.
        vertices: usize,
        /// Distance of the nearest vertex outside the nearest region ball, m
        /// (negative: inside).
        gap: f64,
    },
    /// A region lists a vertex the mesh does not have.
    #[error("the {role} region lists vertex {vertex}, the mesh has {n_vertices}")]
    VertexOutOfRange {
        /// Which region.
        role: RegionRole,
        /// The vertex.
        vertex: usize,
        /// Vertices in the mesh.
        n_vertices: usize,
    },
    /// A vertex is in both regions.
    #[error("vertex {vertex} is in both the origin and the insertion region")]
    OverlappingRegions {
        /// The vertex.
        vertex: usize,
    },
    /// A connected piece of the mesh misses one of the regions, so the Laplace
    /// value is constant (or undefined) on it and has no gradient.
    #[error("mesh piece {component} ({tets} tets) touches no {missing} vertex: its fiber direction is undefined")]
    Disconnected {
        /// Component label ([`crate::fem::topology::components`]).
        component: usize,
        /// Tets in that piece.
        tets: usize,
        /// The region it does not reach.
        missing: RegionRole,
    },
    /// The Laplace solve failed.
    #[error("Laplace solve: {0}")]
    Solve(#[from] LinearSolveError),
}
