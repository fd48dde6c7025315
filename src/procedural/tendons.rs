//! The 10 tendon groups of the procedural hand (seed Table 1): per digit one
//! palmar (flexor) and one dorsal (extensor) group, each a tube of constant
//! radius along a centreline from its insertion on the distal phalanx,
//! proximally along the bones, through the carpal tunnel (palmar) or over the
//! dorsal wrist, to [`TENDON_END_MM`] in the forearm stump.
//!
//! # Where a path crosses a joint
//!
//! A tendon that crosses a joint at the distance $r$ from the joint's axis
//! slides by $\mathrm{d}L = r\,\mathrm{d}\theta$ as the joint turns by
//! $\mathrm{d}\theta$: $r$ is its moment arm (the body's sheath paths bend
//! around the joint so that this holds, see `body::sheath`). Along the shafts
//! the pulleys hold a tendon close to the bone ([`TENDON_CLEARANCE`] between
//! the tube and the bone); at the joints the palmar plates and the annular
//! pulleys over them hold the flexors farther off, and the extensor mechanism
//! lies on the joint capsule. So the centreline crosses each joint at its own
//! gap from the bone's surface there (the proximal bone's end radius),
//! [`PALMAR_JOINT_GAP_MM`] and [`DORSAL_JOINT_GAP_MM`]; the same gaps serve
//! every digit, so a larger joint gets a larger moment arm.
//!
//! The palmar gaps are set so that the index finger's palmar group, which
//! holds both the flexor digitorum profundus and superficialis, has moment
//! arms inside the cadaver measurements of Ketchum et al. (1978) at full
//! extension: MCP 10.1 mm (FDP) to 12.1 mm (FDS), PIP 8.3 mm (FDS) to 9.8 mm
//! (FDP), DIP 6.5 mm (FDP alone crosses it). The moment arms of the digital
//! flexors and extensors fall from the MCP to the DIP in cadaver
//! measurements; the dorsal gaps follow that: the extensor hood over the
//! metacarpal head, the central slip and the terminal tendon on the PIP's and
//! DIP's capsule. No numeric extensor reference is used.
//!
//! The corners of the polyline are cut (Chaikin 1974) so that a tube runs
//! smoothly; the crossing points are corrected for the cut, so that the
//! smoothed centreline crosses each joint at the gap stated.
//!
//! # References
//! - Ketchum, L.D. et al. (1978). J. Hand Surg. 3(6):571–578, index finger
//!   moment arms at full extension, as tabulated in Brand, P.W., Hollister,
//!   A.M., Clinical Mechanics of the Hand.
//! - Chaikin, G.M. (1974). An algorithm for high-speed curve generation.
//!   Computer Graphics and Image Processing 3(4).

use nalgebra::{Isometry3, Point3, Vector3};

use super::organs::{MM, OrganSpec, TENDON_YOUNG, at, bone, digit_chain, region};
use crate::fem::Material;
use crate::mesher::{BoxSdf, RoundCone, SdfExt, union_all};
use crate::model::anatomy::{OrganKind, Side, TendonGroup};
use crate::skeleton::{BoneId, Digit, HandSkeleton, Segment};

/// Gap between a tendon and the bone surface under it along the shafts, m
/// (the sheath wall and synovium; also keeps the smoothed tube clear of the
/// tapered bones).
pub const TENDON_CLEARANCE: f64 = 1.2e-3;

/// Where a palmar group's centreline crosses the MCP, PIP and DIP (the
/// thumb's MCP and IP take the first and the last), mm beyond the bone's
/// radius there: the palmar plates and the A1 and A3 pulleys hold the
/// flexors off the joint (module docs).
pub const PALMAR_JOINT_GAP_MM: [f64; 3] = [5.0, 4.6, 2.9];

/// Where a dorsal group's centreline crosses the MCP, PIP and DIP, mm beyond
/// the bone's radius: the extensor hood rides over the metacarpal head, and
/// the central slip and terminal tendon lie on the capsule of the PIP and
/// the DIP (the tube's radius and 0.3 mm).
pub const DORSAL_JOINT_GAP_MM: [f64; 3] = [2.0, 1.8, 1.8];

/// Where the tendon groups end proximally at rest, mm (the hand frame's y):
/// in the forearm stump, past the carpal sheath.
pub const TENDON_END_MM: f64 = -8.0;

/// Palmar and dorsal tube radii, m.
const PALMAR_RADIUS: f64 = 2.2 * MM;
const DORSAL_RADIUS: f64 = 1.5 * MM;

/// Rounds of the crossing correction (each leaves a tenth of the error).
const CROSSING_ROUNDS: usize = 6;

/// Corner cutting (Chaikin 1974): each pass replaces every interior corner by
/// two points at 1/4 and 3/4 of its edges; the end points stay. A point keeps
/// the sheath bone of the nearer original point.
fn chaikin(line: &[(Vector3<f64>, Option<BoneId>)], passes: usize) -> Vec<(Vector3<f64>, Option<BoneId>)> {
    let mut cur = line.to_vec();
    for _ in 0..passes {
        if cur.len() < 3 {
            break;
        }
        let mut next = vec![cur[0]];
        for w in cur.windows(2) {
            let (a, b) = (w[0], w[1]);
            next.push((a.0 * 0.75 + b.0 * 0.25, a.1));
            next.push((a.0 * 0.25 + b.0 * 0.75, b.1));
        }
        next.remove(1);
        next.pop();
        next.push(*cur.last().unwrap_or(&cur[0]));
        cur = next;
    }
    cur
}

/// Which of the gaps (MCP, PIP, DIP) serves the joint at the base of the
/// `k`-th bone of a digit's chain (`k` ≥ 1).
fn gap_slot(digit: Digit, k: usize) -> usize {
    match (digit, k) {
        (Digit::Thumb, 1) => 0,
        (Digit::Thumb, _) => 2,
        _ => (k - 1).min(2),
    }
}

/// The signed offset (palmar positive, m) at which `line` crosses the plane
/// $y = 0$ of bone `distal`'s frame (the joint at its base), or `None` if it
/// does not cross it.
fn crossing(line: &[(Vector3<f64>, Option<BoneId>)], frame: &Isometry3<f64>) -> Option<f64> {
    let to_local = frame.inverse();
    let local: Vec<Point3<f64>> = line.iter().map(|(p, _)| to_local * Point3::from(*p)).collect();
    local.windows(2).find_map(|w| {
        let (a, b) = (w[0], w[1]);
        (a.y >= 0.0 && b.y < 0.0).then(|| {
            let s = a.y / (a.y - b.y);
            a.z + s * (b.z - a.z)
        })
    })
}

/// A group's centreline, insertion first (module docs).
fn centreline(sk: &HandSkeleton, t: &[Isometry3<f64>], d: Digit, side: Side) -> Vec<(Vector3<f64>, Option<BoneId>)> {
    let chain = digit_chain(sk, d);
    let (sign, radius, gaps) = match side {
        Side::Palmar => (1.0, PALMAR_RADIUS, PALMAR_JOINT_GAP_MM),
        Side::Dorsal => (-1.0, DORSAL_RADIUS, DORSAL_JOINT_GAP_MM),
    };
    // the crossing of the joint at the base of chain[k] (k >= 1), on its
    // proximal bone's end: wanted, and as placed before the corner cutting
    let wanted: Vec<f64> = (1..chain.len())
        .map(|k| sign * (sk.bones[chain[k - 1].0 as usize].radii.1 + gaps[gap_slot(d, k)] * MM))
        .collect();
    let mut placed = wanted.clone();
    let build = |placed: &[f64]| {
        let mut line: Vec<(Vector3<f64>, Option<BoneId>)> = Vec::new();
        for (k, &b) in chain.iter().enumerate().rev() {
            let bone = &sk.bones[b.0 as usize];
            let (r0, r1) = bone.radii;
            let is_tip = k == chain.len() - 1;
            let y_hi = if is_tip { 0.35 * bone.length } else { bone.length };
            let n = 3;
            for j in 0..n {
                let y = y_hi * (1.0 - j as f64 / n as f64);
                let z = if j == 0 && !is_tip {
                    placed[k]
                } else {
                    let r = r1 + (r0 - r1) * (1.0 - y / bone.length.max(1e-9));
                    sign * (r + radius + TENDON_CLEARANCE)
                };
                line.push((at(t, b, 0.0, y, z), Some(b)));
            }
        }
        // through the carpal tunnel (palmar) or over the dorsal wrist, out of the hand
        let last = line.last().map_or(Vector3::zeros(), |p| p.0);
        let wrist_z = sign * 9.5 * MM;
        let lateral = 0.35 * last.x;
        line.push((Vector3::new(lateral, 2.0 * MM, wrist_z), Some(BoneId(0))));
        line.push((Vector3::new(lateral, TENDON_END_MM * MM, wrist_z), None));
        chaikin(&line, 2)
    };
    let mut line = build(&placed);
    for _ in 0..CROSSING_ROUNDS {
        for k in 1..chain.len() {
            if let Some(z) = crossing(&line, &t[chain[k].0 as usize]) {
                placed[k - 1] += wanted[k - 1] - z;
            }
        }
        line = build(&placed);
    }
    line
}

/// The 10 tendon groups (seed Table 1), neutral pose.
pub fn tendons(sk: &HandSkeleton) -> Vec<OrganSpec> {
    let t = sk.rest_transforms();
    let mut out = Vec::new();
    for d in Digit::ALL {
        for side in [Side::Palmar, Side::Dorsal] {
            let members: Vec<String> = match (d, side) {
                (Digit::Thumb, Side::Palmar) => vec!["flexor pollicis longus"],
                (Digit::Thumb, Side::Dorsal) => vec!["extensor pollicis longus"],
                (Digit::Index, Side::Dorsal) => vec!["extensor indicis", "extensor digitorum"],
                (Digit::Little, Side::Dorsal) => vec!["extensor digiti minimi"],
                (_, Side::Dorsal) => vec!["extensor digitorum"],
                (_, Side::Palmar) => vec!["flexor digitorum superficialis", "flexor digitorum profundus"],
            }
            .into_iter()
            .map(String::from)
            .collect();
            let radius = if side == Side::Palmar {
                PALMAR_RADIUS
            } else {
                DORSAL_RADIUS
            };
            let line = centreline(sk, &t, d, side);
            let segs: Vec<BoxSdf> = line
                .windows(2)
                .map(|w| RoundCone::new(w[0].0, w[1].0, radius, radius).boxed())
                .collect();
            // One insertion per group, on the distal phalanx: FDP, FPL and EPL
            // insert there, and so does the extensor mechanism's terminal tendon.
            // A merged group is one mesh, so tying it to two bones (FDS or the
            // central slip on the middle phalanx as well) would stretch or crush
            // the piece between the two insertions whenever the DIP flexes; the
            // members that insert on the middle phalanx follow the group.
            let insertion = vec![region(bone(sk, d, Segment::Distal), line[0].0, 3.0 * MM)];
            let name = format!(
                "tendon_{}_{}",
                d.name(),
                if side == Side::Palmar { "palmar" } else { "dorsal" }
            );
            out.push(OrganSpec {
                name,
                kind: OrganKind::Tendon,
                sdf: union_all(segs),
                material: Material::stable_neo_hookean(TENDON_YOUNG, 0.4).expect("valid constants"),
                origin: Vec::new(),
                insertion,
                tendon: Some(TendonGroup {
                    digit: d,
                    side,
                    members,
                    centreline: line,
                    radius,
                }),
                feature_size: radius,
                embedded: Vec::new(),
                graded: Vec::new(),
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smoothed_centrelines_cross_each_joint_at_its_gap() {
        let sk = HandSkeleton::procedural_right_hand();
        let t = sk.rest_transforms();
        for d in Digit::ALL {
            let chain = digit_chain(&sk, d);
            for side in [Side::Palmar, Side::Dorsal] {
                let line = centreline(&sk, &t, d, side);
                let (sign, gaps) = match side {
                    Side::Palmar => (1.0, PALMAR_JOINT_GAP_MM),
                    Side::Dorsal => (-1.0, DORSAL_JOINT_GAP_MM),
                };
                for k in 1..chain.len() {
                    let want = sign * (sk.bones[chain[k - 1].0 as usize].radii.1 + gaps[gap_slot(d, k)] * MM);
                    let got = crossing(&line, &t[chain[k].0 as usize]).expect("the path crosses every joint");
                    assert!(
                        (got - want).abs() < 0.02 * MM,
                        "{d:?} {side:?} joint {k}: {got} vs {want}"
                    );
                }
            }
        }
    }
}
