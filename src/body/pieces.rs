//! Ties that hold an organ's loose pieces to the rest of it.
//!
//! Where an organ is thinner than its mesh spacing (the fat over a knuckle,
//! between bone and skin), isosurface stuffing can leave a piece of it joined
//! to the rest only at an edge or a vertex: its tets share no face with the
//! rest. Such a piece turns freely about that edge, a mode of zero energy
//! (`cargo run --release -p handsim-lab --example soft_modes` finds such
//! modes: untied, the shipped level-0 envelope's 24-tet piece on the thumb
//! has an exact-Hessian eigenvalue of $10^{-13}$ N/m, so its equilibrium is
//! not defined, and the exact Hessian at a stable rest pose factorizes as
//! indefinite). The tissue itself is continuous: the gap is the mesh's, not
//! the anatomy's.
//!
//! So every vertex $x_v$ of a piece (a face-connected component of the
//! organ's tets other than its largest) that the piece does not share with
//! the rest is tied to the tet of the tissue next to the piece (the tets of
//! the rest within two vertex rings of where the piece joins it) that it
//! lies deepest in, by the affine map of that tet at rest (barycentric
//! weights $w_a$, extrapolated up to one tet height outside it, `REACH`):
//! $$E = \frac{k}{2}\Bigl\lVert x_v - \sum_{a=1}^{4} w_a x_a \Bigr\rVert^2,
//! \qquad k = c\,\mu\,\bar h,$$
//! the same tie that holds the muscles in the envelope ([`super::coupling`]),
//! zero at rest and invariant to rigid motions, so the piece moves as the
//! tissue next to it deforms. Searching only next to the piece matters: on
//! the level-0 envelope a piece on the side of the index fingertip lies
//! deeper (in barycentric units) in a tet of the middle finger, across the
//! gap between them, than in any index tet, and a tie there would glue the
//! two fingers' skins together (7 mm of skin error when they spread).

use std::collections::BTreeSet;
use std::ops::Range;

use super::OrganSlice;
use nalgebra::Vector3;

use crate::fem::attachment::barycentric;
use crate::fem::topology::face_components;
use crate::fem::{Attachment, Tet4};
use crate::model::Organ;
use crate::solver::{ProblemError, QuasistaticProblem};

/// How far outside a tet (in barycentric units: 1 is about one tet height)
/// a piece's vertex may be tied to it.
const REACH: f64 = 1.0;

/// What [`tie_loose_pieces`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PieceReport {
    /// Pieces found (face-connected components besides each organ's largest).
    pub pieces: usize,
    /// Their tets.
    pub tets: usize,
    /// Piece vertices tied to the rest of their organ.
    pub tied: usize,
    /// Piece vertices that no tet of the rest reaches (left as they were).
    pub unreached: usize,
    /// Pieces none of whose vertices could be tied (still loose).
    pub loose: usize,
}

/// Ties the loose pieces of every organ to the rest of it (module docs);
/// `factor` is $c$. Adds the ties to `problem`'s attachments.
pub fn tie_loose_pieces(
    problem: &mut QuasistaticProblem,
    slices: &[OrganSlice],
    organs: &[Organ],
    factor: f64,
) -> Result<PieceReport, ProblemError> {
    let mut report = PieceReport::default();
    for (slice, organ) in slices.iter().zip(organs) {
        let k = factor * organ.material.lame.mu * super::mean_edge(&organ.mesh);
        let r = tie_pieces(problem, slice.tets.clone(), k)?;
        report.pieces += r.pieces;
        report.tets += r.tets;
        report.tied += r.tied;
        report.unreached += r.unreached;
        report.loose += r.loose;
    }
    Ok(report)
}

/// Ties the loose pieces among the tets `tets` of `problem`'s mesh (one
/// organ) to the rest of them with springs of stiffness `k` (N/m).
pub fn tie_pieces(problem: &mut QuasistaticProblem, tets: Range<usize>, k: f64) -> Result<PieceReport, ProblemError> {
    let first = tets.start;
    let tets = &problem.mesh.tets[tets];
    let label = face_components(tets);
    let n_pieces = label.iter().copied().max().unwrap_or(0);
    let mut report = PieceReport {
        pieces: n_pieces,
        tets: label.iter().filter(|&&l| l > 0).count(),
        ..Default::default()
    };
    let mut ties = Vec::new();
    for piece in 1..=n_pieces {
        // the rest of the organ, and the vertices the piece shares with it
        let rest_index: Vec<usize> = (0..tets.len()).filter(|&i| label[i] != piece).collect();
        let rest: Vec<Tet4> = rest_index.iter().map(|&i| tets[i]).collect();
        let shared: BTreeSet<u32> = rest.iter().flatten().copied().collect();
        let mine: BTreeSet<u32> = tets
            .iter()
            .zip(&label)
            .filter(|(_, l)| **l == piece)
            .flat_map(|(t, _)| *t)
            .collect();
        // its own vertices, and those where it joins the rest
        let (hinge, own): (BTreeSet<u32>, BTreeSet<u32>) = mine.iter().partition(|v| shared.contains(v));
        // only the tissue next to the piece: the tets of the rest within two
        // vertex rings of the vertices it shares (a tet across a gap, on
        // another finger, may reach farther in barycentric units)
        let ring = |seeds: &BTreeSet<u32>| -> BTreeSet<u32> {
            rest.iter()
                .filter(|t| t.iter().any(|v| seeds.contains(v)))
                .flatten()
                .copied()
                .collect()
        };
        let near = ring(&ring(&hinge));
        let candidates: Vec<usize> = (0..rest.len())
            .filter(|&i| rest[i].iter().all(|v| near.contains(v)))
            .collect();
        let near_tets: Vec<Tet4> = candidates.iter().map(|&i| rest[i]).collect();
        let before = ties.len();
        for &v in &own {
            match deepest_tet(&problem.mesh.vertices, &near_tets, &problem.mesh.vertices[v as usize]) {
                Some(t) => {
                    let t = rest_index[candidates[t]];
                    ties.push(Attachment::tie(&problem.mesh, v as usize, first + t, k)?);
                    report.tied += 1;
                }
                None => report.unreached += 1,
            }
        }
        report.loose += usize::from(ties.len() == before);
    }
    problem.attachments.attachments.extend(ties);
    Ok(report)
}

/// The tet of `tets` in which `p` lies deepest (largest smallest barycentric
/// coordinate), if that is at least $-$[`REACH`]. A search over every tet
/// (pieces are few and small), skipping those whose centroid is farther from
/// `p` than the reach allows.
fn deepest_tet(x: &[Vector3<f64>], tets: &[Tet4], p: &Vector3<f64>) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (i, t) in tets.iter().enumerate() {
        let c = t.iter().map(|&v| x[v as usize]).sum::<Vector3<f64>>() / 4.0;
        let r = t.iter().map(|&v| (x[v as usize] - c).norm()).fold(0.0, f64::max);
        // barycentric coordinates >= -REACH lie within the tet scaled by 1 + 4 REACH about c
        if (p - c).norm() > (1.0 + 4.0 * REACH) * r {
            continue;
        }
        let depth = barycentric(x, t, p).into_iter().fold(f64::INFINITY, f64::min);
        if depth >= -REACH && best.is_none_or(|b| depth > b.1) {
            best = Some((i, depth));
        }
    }
    best.map(|b| b.0)
}
