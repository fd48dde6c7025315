//! Frozen vertices: a quasistatic problem solved only where it can change.
//!
//! A scene that moves one finger does not change the tissue far from it
//! (a scene models no more than it needs). Its
//! vertices there can be **frozen**: held where they are (Dirichlet
//! conditions), so that the solve has only the free vertices' degrees of
//! freedom. With the free set $\mathcal F$ and the frozen positions
//! $\bar x_{\bar{\mathcal F}}$, Newton minimizes
//! $$E(x_{\mathcal F}, \bar x_{\bar{\mathcal F}})$$
//! over $x_{\mathcal F}$ alone: the gradient and the Hessian are those of the
//! whole problem restricted to the free rows and columns.
//!
//! What that saves: tets whose four vertices are frozen contribute a constant
//! and are not evaluated at all (energy, gradient, Hessian); the Hessian
//! pattern ([`super::HessianPattern::with_frozen`]) has no entries coupling a
//! frozen vertex, whose 3×3 diagonal block is the identity, so the sparse
//! Cholesky factorization works on the free vertices only (a frozen vertex is
//! an isolated node of the elimination graph). Energies that the solver
//! reports leave out the constant of the all-frozen tets.

/// The frozen vertices of a problem and the tets that are still evaluated.
#[derive(Clone, Debug, PartialEq)]
pub struct FrozenVertices {
    /// (n_vertices) true where the vertex is frozen.
    mask: Vec<bool>,
    /// Tets with at least one free vertex, ascending.
    active_tets: Vec<u32>,
    frozen: usize,
}

impl FrozenVertices {
    /// The frozen set `mask` (one flag per vertex) of a mesh with `tets`.
    /// The caller checks the length.
    pub(crate) fn new(mask: Vec<bool>, tets: &[[u32; 4]]) -> Self {
        let active_tets = tets
            .iter()
            .enumerate()
            .filter(|(_, t)| t.iter().any(|&v| !mask[v as usize]))
            .map(|(e, _)| e as u32)
            .collect();
        let frozen = mask.iter().filter(|&&f| f).count();
        Self {
            mask,
            active_tets,
            frozen,
        }
    }

    /// One flag per vertex, true where frozen.
    pub fn mask(&self) -> &[bool] {
        &self.mask
    }

    /// Whether vertex `v` is frozen.
    #[inline]
    pub fn is_frozen(&self, v: u32) -> bool {
        self.mask[v as usize]
    }

    /// Number of frozen vertices.
    pub fn count(&self) -> usize {
        self.frozen
    }

    /// The tets with at least one free vertex (the only ones evaluated).
    pub fn active_tets(&self) -> &[u32] {
        &self.active_tets
    }
}
