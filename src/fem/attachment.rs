//! Attachments: zero-rest-length springs from a material point of a mesh to a
//! target point that the caller moves every step (in the hand body, a point
//! fixed in a bone's frame, [`crate::body`]).
//!
//! The material point is $p(x) = \sum_a w_a x_a$, either a single vertex
//! ($w = 1$) or a point embedded in a tet by its barycentric coordinates. A
//! *tie* between two organs is the same spring on the difference of two
//! material points, $p(x) = x_v - \sum_a w_a x_a$ (a vertex of one organ and a
//! point embedded in a tet of another, weights summing to 0), with target
//! $t = 0$. With stiffness $k$ (N/m) and target $t$:
//! $$E = \frac{k}{2}\,(p(x) - t)^T P\,(p(x) - t),\qquad \frac{\partial E}{\partial x_a} = k\, w_a P (p - t),\qquad
//! \frac{\partial^2 E}{\partial x_a \partial x_b} = k\, w_a w_b\, P,$$
//! with $P = I$ for an ordinary spring, and $P = I - s s^T$ for a *sliding*
//! spring that exerts no force along the unit direction $s$ (a tendon sheath or
//! pulley: the tendon slides freely along it and is held across it).
//!
//! A *contact* spring (a unilateral plane, [`Attachment::contact`]) pushes the
//! point out of the half-space behind a plane through $t$ with outward unit
//! normal $n$ and does nothing in front of it:
//! $E = \frac{k}{2}\min(0, g)^2$, $g = n^T(p(x) - t)$, with gradient
//! $k\,w_a \min(0, g)\, n$ and Hessian $k\,w_a w_b\, n n^T$ where $g < 0$ (0 elsewhere):
//! a $C^1$ penalty that keeps tissue out of bone.

use nalgebra::{Matrix3, Vector3};

use super::mesh::{Tet4, Tet4Mesh, shape_matrix};

/// Most vertices one attachment may span (two embedded points).
pub const MAX_ATTACHMENT_VERTICES: usize = 8;

/// One spring from an embedded material point to a target.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Attachment {
    /// Vertices spanning the material point (unused slots repeat the first and have weight 0).
    pub vertices: [u32; MAX_ATTACHMENT_VERTICES],
    /// Weights: barycentric (sum to 1) for a point, summing to 0 for a tie.
    pub weights: [f64; MAX_ATTACHMENT_VERTICES],
    /// Number of vertices used (1 for a vertex attachment, 4 for an embedded
    /// point, 5 for a tie of a vertex to an embedded point).
    pub len: u8,
    /// Stiffness $k$, N/m.
    pub stiffness: f64,
    /// Target position, m (moved by the caller between steps).
    pub target: Vector3<f64>,
    /// Unit direction of free sliding (`None`: an ordinary spring).
    pub slide: Option<Vector3<f64>>,
    /// Outward unit normal of a unilateral contact plane through the target
    /// (`None`: not a contact spring). Takes precedence over `slide`.
    pub normal: Option<Vector3<f64>>,
}

/// Why an attachment cannot be built.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum AttachmentError {
    /// The vertex or tet does not exist.
    #[error("attachment refers to {what} {index}, but the mesh has {count}")]
    OutOfRange {
        /// "vertex" or "tet".
        what: &'static str,
        /// The index given.
        index: usize,
        /// How many exist.
        count: usize,
    },
    /// The stiffness is negative or not finite.
    #[error("attachment stiffness must be non-negative and finite, got {0} N/m")]
    Stiffness(f64),
}

impl Attachment {
    /// A spring from vertex `vertex` to `target`.
    pub fn vertex(
        mesh: &Tet4Mesh,
        vertex: usize,
        stiffness: f64,
        target: Vector3<f64>,
    ) -> Result<Self, AttachmentError> {
        check_stiffness(stiffness)?;
        if vertex >= mesh.n_vertices() {
            return Err(AttachmentError::OutOfRange {
                what: "vertex",
                index: vertex,
                count: mesh.n_vertices(),
            });
        }
        let v = vertex as u32;
        let mut weights = [0.0; MAX_ATTACHMENT_VERTICES];
        weights[0] = 1.0;
        Ok(Self {
            vertices: [v; MAX_ATTACHMENT_VERTICES],
            weights,
            len: 1,
            stiffness,
            target,
            slide: None,
            normal: None,
        })
    }

    /// A spring from the point `point` (rest coordinates) embedded in tet `tet`
    /// to `target`. The point may lie outside the tet (the weights then
    /// extrapolate linearly).
    pub fn embedded(
        mesh: &Tet4Mesh,
        tet: usize,
        point: &Vector3<f64>,
        stiffness: f64,
        target: Vector3<f64>,
    ) -> Result<Self, AttachmentError> {
        check_stiffness(stiffness)?;
        let t = *mesh.tets.get(tet).ok_or(AttachmentError::OutOfRange {
            what: "tet",
            index: tet,
            count: mesh.n_tets(),
        })?;
        let mut vertices = [t[0]; MAX_ATTACHMENT_VERTICES];
        vertices[..4].copy_from_slice(&t);
        let mut weights = [0.0; MAX_ATTACHMENT_VERTICES];
        weights[..4].copy_from_slice(&barycentric(&mesh.vertices, &t, point));
        Ok(Self {
            vertices,
            weights,
            len: 4,
            stiffness,
            target,
            slide: None,
            normal: None,
        })
    }

    /// A tie of vertex `vertex` to the material point at its rest position
    /// embedded in tet `tet` (usually of another organ): the spring
    /// $\frac{k}{2}\lVert x_v - \sum_a w_a x_a \rVert^2$, zero at rest.
    pub fn tie(mesh: &Tet4Mesh, vertex: usize, tet: usize, stiffness: f64) -> Result<Self, AttachmentError> {
        let single = Self::vertex(mesh, vertex, stiffness, Vector3::zeros())?;
        let point = mesh.vertices[vertex];
        let embedded = Self::embedded(mesh, tet, &point, stiffness, Vector3::zeros())?;
        let mut out = single;
        for a in 0..4 {
            out.vertices[1 + a] = embedded.vertices[a];
            out.weights[1 + a] = -embedded.weights[a];
        }
        out.len = 5;
        Ok(out)
    }

    /// Current material point $p(x)$.
    #[inline]
    pub fn point(&self, x: &[Vector3<f64>]) -> Vector3<f64> {
        (0..self.len as usize).fold(Vector3::zeros(), |acc, a| {
            acc + x[self.vertices[a] as usize] * self.weights[a]
        })
    }

    /// The same spring made sliding along `direction` (normalized here; a zero
    /// direction leaves it an ordinary spring).
    pub fn sliding(mut self, direction: Vector3<f64>) -> Self {
        let n = direction.norm();
        self.slide = (n > 0.0 && n.is_finite()).then(|| direction / n);
        self
    }

    /// The same spring made a unilateral contact plane with outward `normal`
    /// (normalized here; a zero normal leaves it unchanged).
    pub fn contact(mut self, normal: Vector3<f64>) -> Self {
        let n = normal.norm();
        if n > 0.0 && n.is_finite() {
            self.normal = Some(normal / n);
        }
        self
    }

    /// $P$ at positions `x`: the identity, $I - s s^T$ for a sliding spring,
    /// $n n^T$ for a contact spring in contact and 0 out of contact.
    #[inline]
    pub fn projector(&self, x: &[Vector3<f64>]) -> Matrix3<f64> {
        if let Some(n) = self.normal {
            let g = n.dot(&(self.point(x) - self.target));
            return if g < 0.0 { n * n.transpose() } else { Matrix3::zeros() };
        }
        match self.slide {
            Some(s) => Matrix3::identity() - s * s.transpose(),
            None => Matrix3::identity(),
        }
    }

    /// The part of `r` the spring resists: $P r$ (for contact, $n \min(0, n^T r)$).
    #[inline]
    fn project(&self, r: Vector3<f64>) -> Vector3<f64> {
        if let Some(n) = self.normal {
            return n * n.dot(&r).min(0.0);
        }
        match self.slide {
            Some(s) => r - s * s.dot(&r),
            None => r,
        }
    }

    /// Energy, J.
    #[inline]
    pub fn energy(&self, x: &[Vector3<f64>]) -> f64 {
        0.5 * self.stiffness * self.project(self.point(x) - self.target).norm_squared()
    }

    /// Adds the gradient to `grad` (per-vertex 3-vectors).
    #[inline]
    pub fn add_gradient(&self, x: &[Vector3<f64>], grad: &mut [Vector3<f64>]) {
        let r = self.project(self.point(x) - self.target) * self.stiffness;
        for a in 0..self.len as usize {
            grad[self.vertices[a] as usize] += r * self.weights[a];
        }
    }

    /// The 3×3 Hessian block between local slots `a` and `b` at `x`: $k w_a w_b P$.
    #[inline]
    pub fn hessian_block(&self, x: &[Vector3<f64>], a: usize, b: usize) -> Matrix3<f64> {
        self.projector(x) * (self.stiffness * self.weights[a] * self.weights[b])
    }
}

fn check_stiffness(k: f64) -> Result<(), AttachmentError> {
    if k.is_finite() && k >= 0.0 {
        Ok(())
    } else {
        Err(AttachmentError::Stiffness(k))
    }
}

/// Barycentric coordinates of `p` in tet `t` (rest positions `x`).
pub fn barycentric(x: &[Vector3<f64>], t: &Tet4, p: &Vector3<f64>) -> [f64; 4] {
    let d = shape_matrix(x, t);
    let l = d
        .try_inverse()
        .map(|inv| inv * (p - x[t[0] as usize]))
        .unwrap_or_else(Vector3::zeros);
    [1.0 - l.x - l.y - l.z, l.x, l.y, l.z]
}

/// All attachments of one mesh. The set of springs (topology) is fixed once a
/// solver is built; targets and stiffnesses may change every step.
#[derive(Clone, Debug, Default)]
pub struct AttachmentSet {
    /// The springs.
    pub attachments: Vec<Attachment>,
}

impl AttachmentSet {
    /// Total attachment energy, J.
    pub fn energy(&self, x: &[Vector3<f64>]) -> f64 {
        self.attachments
            .iter()
            .filter(|a| a.stiffness != 0.0)
            .map(|a| a.energy(x))
            .sum()
    }

    /// Adds all attachment gradients to `grad`.
    pub fn add_gradient(&self, x: &[Vector3<f64>], grad: &mut [Vector3<f64>]) {
        for a in self.attachments.iter().filter(|a| a.stiffness != 0.0) {
            a.add_gradient(x, grad);
        }
    }

    /// Number of springs.
    pub fn len(&self) -> usize {
        self.attachments.len()
    }

    /// True when there are no springs.
    pub fn is_empty(&self) -> bool {
        self.attachments.is_empty()
    }
}
