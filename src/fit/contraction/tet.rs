//! The elastic energy of one muscle tet as a function of its four vertices
//! and of its contraction $a$, with the derivatives the contraction fit
//! ([`crate::fit::contraction`]) needs.
//!
//! With the fiber $f$ (unit) of the tet, the contraction strain is
//! $F_p = R\,\mathrm{diag}(a,1,1)\,R^T = I + (a-1) f f^T$, so
//! $\det F_p = a$ and $F_p^{-1} = I + (c-1) f f^T$, $c = 1/a$. With the total
//! deformation gradient $F = D_s D_m^{-1}$ and its fiber stretch vector
//! $v = F f$, the elastic part and the energy are
//! $$F_e = F F_p^{-1} = F + (c - 1)\, v f^T,\qquad E(x, a) = V a\, \psi(F_e) = W \psi(F_e),$$
//! the energy of [`crate::fem::TetElement`] for the strain
//! [`crate::fem::PlasticStrain::contraction`]. With $P = \partial\psi/\partial F$
//! and $\mathbb{C} = \partial P/\partial F$ (exact, not projected) at $F_e$, and
//! $Q = \partial F_e/\partial a = -c^2\, v f^T$:
//! $$\frac{\partial E}{\partial a} = V \psi + W\, P : Q = V\left(\psi - c\, v^T P f\right),$$
//! $$\frac{\partial^2 E}{\partial a^2} = 2 V\, P : Q + W\, Q : \mathbb{C} : Q + W\, P : \frac{\partial Q}{\partial a}
//!   = W\, Q : \mathbb{C} : Q$$
//! (the first and last terms cancel, as $\partial Q/\partial a = 2 c^3 v f^T$), and,
//! with $B = D_m^{-1} F_p^{-1}$ and $\partial E/\partial D_s = W P B^T$,
//! $$\frac{\partial}{\partial a}\frac{\partial E}{\partial D_s}
//!   = \left(V P (I - f f^T) + W\, \mathbb{C} : Q\right) B^T,$$
//! using $\partial B^T/\partial a = -c f f^T B^T$; the vertex gradient follows
//! from $\partial E/\partial D_s$ as in [`crate::fem::element`] (vertex 0 takes
//! minus the sum of the other three columns).
//!
//! $E$ grows like $1/a$ as $a \to 0^+$ (the fiber column of $F_e$ and
//! $\det F_e = \det F / a$ blow up), so the energy itself keeps the
//! contraction positive along a line search.
//!
//! # References
//! - Saito, S., Zhou, Z., Kavan, L. (2015). Computational bodybuilding: anatomically-based modeling of human bodies. ACM TOG 34(4).
//! - Smith, B., de Goes, F., Kim, T. (2018). Stable neo-Hookean flesh simulation. ACM TOG 37(2).

use nalgebra::{Matrix3, SVector, Vector3};

use crate::fem::Material;
use crate::fem::element::{TetElement, Vec12};
use crate::fem::mesh::{Tet4, shape_matrix};

/// The contraction-dependent derivatives of one tet's elastic energy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TetContraction {
    /// Energy $E$, J.
    pub energy: f64,
    /// $\partial E/\partial a$, J.
    pub grad_a: f64,
    /// $\partial E/\partial x$ (`[x0, y0, z0, x1, ...]`), N.
    pub grad_x: Vec12,
    /// $\partial^2 E/\partial x\,\partial a$, N.
    pub hess_xa: Vec12,
    /// $\partial^2 E/\partial a^2$ (exact: may be negative), J.
    pub hess_aa: f64,
}

/// The rest data of one tet and its fiber.
#[derive(Clone, Copy, Debug)]
pub struct ContractionTetRest<'a> {
    /// $D_m^{-1}$, 1/m.
    pub dm_inv: &'a Matrix3<f64>,
    /// Rest volume $V$, m³.
    pub volume: f64,
    /// Unit fiber $f$.
    pub fiber: &'a Vector3<f64>,
}

/// $F_e$ and $v = F f$ at contraction `a`.
#[inline]
fn elastic_gradient(
    rest: &ContractionTetRest<'_>,
    a: f64,
    x: &[Vector3<f64>],
    tet: &Tet4,
) -> (Matrix3<f64>, Vector3<f64>) {
    let f = shape_matrix(x, tet) * rest.dm_inv;
    let v = f * rest.fiber;
    (f + v * rest.fiber.transpose() * (1.0 / a - 1.0), v)
}

/// The tet's elastic energy $V a\, \psi(F_e)$, J (see the module docs).
#[inline]
pub fn contraction_energy(
    material: &Material,
    rest: &ContractionTetRest<'_>,
    a: f64,
    x: &[Vector3<f64>],
    tet: &Tet4,
) -> f64 {
    let (fe, _) = elastic_gradient(rest, a, x, tet);
    rest.volume * a * material.energy_density(&fe)
}

/// Energy and its first and second derivatives in $a$ and the mixed
/// derivative (see the module docs); the $x$–$x$ block is
/// [`TetElement::energy_gradient_hessian`] with the contraction strain.
#[allow(non_snake_case)]
pub fn contraction_derivatives(
    material: &Material,
    rest: &ContractionTetRest<'_>,
    a: f64,
    x: &[Vector3<f64>],
    tet: &Tet4,
) -> TetContraction {
    let (fe, v) = elastic_gradient(rest, a, x, tet);
    let f = rest.fiber;
    let c = 1.0 / a;
    let V = rest.volume;
    let W = V * a;
    let (psi, P, C) = material.energy_pk1_hessian(&fe, false);
    let Q = v * f.transpose() * (-c * c);
    let q = SVector::<f64, 9>::from_column_slice(Q.as_slice());
    let cq = C * q;
    let dP = Matrix3::from_column_slice(cq.as_slice());
    let Fp_inv = Matrix3::identity() + f * f.transpose() * (c - 1.0);
    let element = TetElement {
        b: rest.dm_inv * Fp_inv,
        weight: W,
    };
    let X = P * (Matrix3::identity() - f * f.transpose()) * V + dP * W;
    TetContraction {
        energy: W * psi,
        grad_a: V * (psi - c * v.dot(&(P * f))),
        grad_x: element.gradient_from_stress(&P),
        hess_xa: element.gradient_from_stress(&(X / W)),
        hess_aa: W * q.dot(&cq),
    }
}
