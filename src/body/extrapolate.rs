//! The extrapolated warm start of a frame in a sequence.
//!
//! Carrying the tissue with the bones ([`crate::model::skinning`]) puts the bone ties on
//! their targets, but not the rest of the tissue on its new equilibrium. Along
//! a smooth motion what Newton then adds, the *correction*
//! $c_n = x_n - C_n(x_{n-1})$ (the solution minus its carried start), changes
//! slowly, so the next frame starts from
//! $$x^0_{n+1} = C_{n+1}(x_n) + \beta\, R_{n+1} c_n,\qquad \beta \in \{1, \tfrac12, 0\},$$
//! where $R_{n+1}$ turns each vertex's correction with the rotations of its
//! carrying bones ([`crate::model::skinning::CarryWeights::carry_vectors`]), and $\beta$ is
//! the largest that lowers the energy ([`super::HandBody::extrapolate`]): a
//! first-order predictor of the quasistatic path with a safeguard, as in the
//! predictor step of a continuation method (Allgower & Georg 2003, §2.2).
//!
//! # References
//! - Allgower, E. L., Georg, K. (2003). Introduction to Numerical Continuation Methods. SIAM Classics in Applied Mathematics 45.

use nalgebra::{Isometry3, Vector3};

use super::{BodyState, HandBody};

impl HandBody {
    /// Turns the displacements `d` (one per vertex) as [`Self::move_bones`]
    /// to `transforms` will carry the tissue (the rotations of the blended
    /// bone increments, [`crate::model::skinning::CarryWeights::carry_vectors`]); call it
    /// before that `move_bones`. Leaves `d` as it is without carry weights.
    pub fn carry_displacements(&self, state: &BodyState, transforms: &[Isometry3<f64>], d: &mut [Vector3<f64>]) {
        if self.settings.carry && state.transforms.len() == transforms.len() && self.carry.len() == d.len() {
            self.carry.carry_vectors(&state.transforms, transforms, d);
        }
    }

    /// Adds the largest of $\beta \in \{1, \tfrac12\}$ times `correction`
    /// to the carried warm start `x` (after [`Self::move_bones`]) that lowers
    /// the energy, with the tendons re-seated and the contact planes placed
    /// for the moved tissue, and returns that $\beta$ (0: neither did; `x`
    /// and the seats are as they were).
    pub fn extrapolate(&self, state: &mut BodyState, x: &mut [Vector3<f64>], correction: &[Vector3<f64>]) -> f64 {
        let e0 = state.problem.energy(x);
        let mut trial = x.to_vec();
        for beta in [1.0, 0.5] {
            for ((t, p), d) in trial.iter_mut().zip(x.iter()).zip(correction) {
                *t = p + beta * d;
            }
            self.refresh_seats(state, &trial, false);
            if state.problem.energy(&trial) < e0 {
                x.copy_from_slice(&trial);
                return beta;
            }
        }
        self.refresh_seats(state, x, false);
        0.0
    }
}

/// The last frame's correction, kept between the frames of a sequence.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Extrapolation {
    /// (n_vertices, or empty: none yet) the last solve's correction, m.
    correction: Vec<Vector3<f64>>,
    /// (n_vertices) this frame's carried start, m.
    carried: Vec<Vector3<f64>>,
}

impl Extrapolation {
    /// Forgets the correction (a jump in the pose or the strains: the next
    /// frame starts from its carried start alone).
    pub fn reset(&mut self) {
        self.correction.clear();
    }

    /// The warm start of the next solve: [`HandBody::move_bones`] to
    /// `transforms`, then the last correction added where it lowers the
    /// energy. Returns $\beta$ (0 without a correction).
    pub fn start(
        &mut self,
        body: &HandBody,
        state: &mut BodyState,
        transforms: &[Isometry3<f64>],
        x: &mut [Vector3<f64>],
    ) -> f64 {
        let have = self.correction.len() == x.len();
        if have {
            body.carry_displacements(state, transforms, &mut self.correction);
        }
        body.move_bones(state, transforms, x);
        self.carried.clear();
        self.carried.extend_from_slice(x);
        if have {
            body.extrapolate(state, x, &self.correction)
        } else {
            0.0
        }
    }

    /// Keeps the correction of the solve that ended at `x` (call after the
    /// solve that [`Self::start`] started).
    pub fn finish(&mut self, x: &[Vector3<f64>]) {
        self.correction.clear();
        if self.carried.len() == x.len() {
            self.correction.extend(x.iter().zip(&self.carried).map(|(a, b)| a - b));
        }
    }
}
