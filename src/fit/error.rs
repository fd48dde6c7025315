//! Errors of the offline fit: each names the item and carries the numbers.

/// A sparse solve of the fit failed.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum LinearSolveError {
    /// The symbolic Cholesky analysis failed (out of memory, index overflow).
    #[error("symbolic Cholesky analysis failed: {0}")]
    Symbolic(String),
    /// The Dirichlet-reduced matrix is not positive definite: some piece of
    /// the mesh has no fixed vertex.
    #[error(
        "the Dirichlet-reduced system is not positive definite (pivot {pivot}): a piece of the mesh has no fixed vertex"
    )]
    NotPositiveDefinite {
        /// Failing pivot (in faer's permuted order).
        pivot: usize,
    },
}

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

/// Why a handle set is unusable.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum HandleError {
    /// No handles.
    #[error("no handles given")]
    Empty,
    /// A handle tet the mesh does not have.
    #[error("handle tet {tet} is out of range (the mesh has {n_tets} tets)")]
    OutOfRange {
        /// The tet.
        tet: usize,
        /// Tets in the mesh.
        n_tets: usize,
    },
    /// Two handles share a vertex, so their constraints (1 at one, 0 at the
    /// other) contradict.
    #[error("handle tets {a} and {b} share vertex {vertex}")]
    SharedVertex {
        /// First handle tet.
        a: usize,
        /// Second handle tet.
        b: usize,
        /// The shared vertex.
        vertex: usize,
    },
    /// Automatic selection found no tet for a quantile that shares no vertex
    /// with the handles before it.
    #[error("no handle tet found near Laplace-volume quantile {quantile:.3} that shares no vertex with the others")]
    NoCandidate {
        /// The quantile.
        quantile: f64,
    },
}

/// Why bounded biharmonic weights could not be computed.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum BbwError {
    /// The handles are unusable.
    #[error("handles: {0}")]
    Handles(#[from] HandleError),
    /// A connected piece of the mesh has no handle, so its weights are undefined.
    #[error("mesh piece {component} ({tets} tets) holds no handle")]
    Disconnected {
        /// Component label ([`crate::fem::topology::components`]).
        component: usize,
        /// Tets in that piece.
        tets: usize,
    },
    /// The active set kept changing.
    #[error(
        "active set for handle {handle} not converged after {iterations} iterations ({changes} vertices changed in the last)"
    )]
    NotConverged {
        /// Index of the handle (column of U).
        handle: usize,
        /// Iterations done.
        iterations: usize,
        /// Vertices whose state changed in the last iteration.
        changes: usize,
    },
    /// All weights vanish at a vertex, so they cannot be normalized.
    #[error("every weight is zero at vertex {vertex}: cannot normalize to a partition of unity")]
    ZeroSum {
        /// The vertex.
        vertex: usize,
    },
    /// A sparse solve failed.
    #[error("biharmonic solve: {0}")]
    Solve(#[from] LinearSolveError),
}

/// Why a contraction fit (the seed's Eq. 1 / Eq. 2) could not run.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ContractionError {
    /// An input has the wrong length.
    #[error("expected {expected} {what}, got {got}")]
    Count {
        /// What was given.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// The quasistatic problem rejected the strains or the attachments.
    #[error("problem: {0}")]
    Problem(#[from] crate::solver::ProblemError),
    /// An attachment cannot enter the Hessian pattern.
    #[error("pattern: {0}")]
    Pattern(#[from] crate::solver::PatternError),
    /// The symbolic Cholesky analysis failed.
    #[error("symbolic Cholesky analysis failed: {0}")]
    Symbolic(String),
    /// Even the largest diagonal shift did not make the Hessian factorizable.
    #[error("Cholesky factorization failed at (permuted) pivot {index} after {retries} diagonal shifts")]
    Factorization {
        /// Permuted index of the failing pivot.
        index: usize,
        /// Shifts tried.
        retries: usize,
    },
    /// The starting contraction lies outside the bounds.
    #[error("the starting contraction {value} lies outside the bounds [{min}, {max}]")]
    StartOutOfBounds {
        /// The starting value.
        value: f64,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// The objective or its gradient became NaN or infinite.
    #[error("non-finite {0} during the fit")]
    NonFinite(&'static str),
}

/// Why a plastic-strain fit could not run.
#[derive(Debug, thiserror::Error)]
pub enum StrainFitError {
    /// A per-tet array has the wrong length.
    #[error("expected {expected} {what}, got {got}")]
    Count {
        /// What was given.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// The target surface has no triangle, or the organ no boundary face.
    #[error("the {0} surface is empty")]
    EmptySurface(&'static str),
    /// The organ has no vertex to tie to a bone, so its equilibrium is not unique.
    #[error("organ '{organ}' has no vertex in an attachment region: its equilibrium is undetermined")]
    NoAttachment {
        /// The organ.
        organ: String,
    },
    /// An attachment region could not be found on the mesh.
    #[error("attachment regions of organ '{organ}': {source}")]
    Region {
        /// The organ.
        organ: String,
        /// Why.
        #[source]
        source: FiberError,
    },
    /// The equilibrium under the starting strains did not converge.
    #[error(
        "the equilibrium under the starting strains did not converge (residual {residual:.3e} after {iterations} Newton iterations)"
    )]
    StartNotConverged {
        /// Relative residual reached.
        residual: f64,
        /// Newton iterations.
        iterations: usize,
    },
    /// The problem could not be set up (mesh, strain, attachment).
    #[error(transparent)]
    Problem(#[from] crate::solver::ProblemError),
    /// The Newton solver or the Hessian factorization failed.
    #[error(transparent)]
    Solver(#[from] crate::solver::SolverError),
}

impl From<crate::fem::attachment::AttachmentError> for StrainFitError {
    fn from(e: crate::fem::attachment::AttachmentError) -> Self {
        Self::Problem(e.into())
    }
}
