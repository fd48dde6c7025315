//! Ties between organs: muscles embedded in the fat/skin envelope.
//!
//! The procedural organs overlap: the envelope fills the hand around the
//! bones, and the muscles lie inside it. Every boundary vertex $x_v$ of a muscle
//! is tied to the envelope point it coincides with at rest, embedded in the
//! envelope tet that contains it (barycentric weights $w_a$):
//! $$E_{\mathrm{tie}} = \frac{k}{2}\,\Bigl\lVert x_v - \sum_{a=1}^{4} w_a x_a \Bigr\rVert^2,
//! \qquad k = c\,\mu_{\mathrm{muscle}}\,\bar h_{\mathrm{muscle}},$$
//! so the muscle moves with the fat around it and pushes the skin out when it
//! bulges. A muscle vertex that no
//! envelope tet contains (it pokes out of the envelope or into a bone) is left
//! untied and counted.

use std::collections::BTreeSet;

use super::OrganSlice;
use crate::fem::{Attachment, TetLocator};
use crate::model::Organ;
use crate::model::anatomy::OrganKind;
use crate::solver::{ProblemError, QuasistaticProblem};

/// Barycentric slack for "inside the envelope tet": the two meshes approximate the same
/// bone surfaces differently, so a muscle vertex on a bone may lie just outside the envelope mesh.
const INSIDE_TOLERANCE: f64 = 0.25;

/// What [`tie_muscles_to_envelope`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CouplingReport {
    /// Muscle boundary vertices tied to the envelope.
    pub tied: usize,
    /// Muscle boundary vertices outside every envelope tet (left free).
    pub outside: usize,
}

/// Ties every boundary vertex of every muscle to the envelope (see the module
/// docs); `factor` is $c$. Adds the ties to `problem`'s attachments.
pub fn tie_muscles_to_envelope(
    problem: &mut QuasistaticProblem,
    slices: &[OrganSlice],
    organs: &[Organ],
    factor: f64,
) -> Result<CouplingReport, ProblemError> {
    let mut report = CouplingReport::default();
    let Some(env) = slices.iter().find(|s| s.kind == OrganKind::Envelope) else {
        return Ok(report);
    };
    let env_tets = &problem.mesh.tets[env.tets.clone()];
    let locator = TetLocator::new(&problem.mesh.vertices, env_tets);
    let mut ties = Vec::new();
    for (slice, organ) in slices.iter().zip(organs) {
        if slice.kind != OrganKind::Muscle {
            continue;
        }
        let k = factor * organ.material.lame.mu * super::mean_edge(&organ.mesh);
        let boundary: BTreeSet<u32> = organ.surface.iter().flatten().copied().collect();
        for &local in &boundary {
            let v = slice.vertices.start + local as usize;
            let p = problem.mesh.vertices[v];
            match locator.locate(&problem.mesh.vertices, env_tets, &p, INSIDE_TOLERANCE) {
                Some((t, _)) => {
                    ties.push(Attachment::tie(&problem.mesh, v, env.tets.start + t, k)?);
                    report.tied += 1;
                }
                None => report.outside += 1,
            }
        }
    }
    problem.attachments.attachments.extend(ties);
    Ok(report)
}
