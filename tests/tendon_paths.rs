//! The tendon groups' sheath paths against cadaver moment arms: each group's
//! moment arm $r = -\mathrm{d}L/\mathrm{d}\theta$ at each flexion joint,
//! from the length $L$ of its posed sheath path (the path a tendon of fixed
//! length slides on in the body) as that one joint flexes by 5° from the
//! neutral pose. The index finger's palmar group (FDS and FDP) lies inside
//! Ketchum et al. (1978)'s measurements at full extension: MCP 10.1 (FDP) to
//! 12.1 mm (FDS), PIP 8.3 (FDS) to 9.8 mm (FDP), DIP 6.5 mm (FDP); and
//! every group's moment arms fall from the MCP to the DIP, as the digital
//! flexors' and extensors' do in cadaver measurements.

use handsim::body::sheath::SheathPath;
use handsim::model::anatomy::Side;
use handsim::procedural::organs::tendons;
use handsim::skeleton::{Digit, Dof, HandSkeleton, Pose};

/// A group's moment arms (m) at its digit's flexion joints, proximal first.
type GroupArms = (Digit, Side, Vec<(&'static str, f64)>);

/// Moment arm (m) of each group at each of its digit's flexion joints,
/// proximal first.
fn moment_arms() -> Vec<GroupArms> {
    let sk = HandSkeleton::procedural_right_hand();
    let rest = sk.rest_transforms();
    let theta = 5f64.to_radians();
    let mut out = Vec::new();
    for organ in tendons(&sk) {
        let group = organ.tendon.expect("a tendon group");
        let path = SheathPath::new(&sk, &rest, &group.centreline, 2.0 * group.radius);
        let joints: Vec<(&str, Dof)> = if group.digit == Digit::Thumb {
            vec![("MCP", Dof::ThumbMcpFlexion), ("IP", Dof::ThumbIpFlexion)]
        } else {
            vec![
                ("MCP", Dof::McpFlexion(group.digit)),
                ("PIP", Dof::PipFlexion(group.digit)),
                ("DIP", Dof::DipFlexion(group.digit)),
            ]
        };
        let arms = joints
            .into_iter()
            .map(|(name, dof)| {
                let mut pose = Pose::default();
                pose.set(dof, theta);
                let posed = sk.forward_kinematics(&pose);
                // a flexor's path shortens on the inside of the bend, an extensor's lengthens
                let sign = if group.side == Side::Palmar { 1.0 } else { -1.0 };
                (name, sign * path.shortening(&rest, &posed) / theta)
            })
            .collect();
        out.push((group.digit, group.side, arms));
    }
    out
}

#[test]
fn index_flexor_moment_arms_lie_in_the_cadaver_range() {
    let all = moment_arms();
    for (d, side, arms) in &all {
        eprintln!(
            "{d:?} {side:?}: {:?}",
            arms.iter()
                .map(|(n, r)| format!("{n} {:.2} mm", r * 1e3))
                .collect::<Vec<_>>()
        );
    }
    let (_, _, index) = all
        .iter()
        .find(|(d, s, _)| *d == Digit::Index && *s == Side::Palmar)
        .expect("the index palmar group");
    let range = [("MCP", 10.1, 12.1), ("PIP", 8.3, 9.8), ("DIP", 6.2, 6.8)];
    for ((name, r), (joint, lo, hi)) in index.iter().zip(range) {
        assert_eq!(*name, joint);
        let mm = r * 1e3;
        assert!(
            (lo..=hi).contains(&mm),
            "index palmar {name}: {mm:.2} mm, outside {lo}–{hi} mm"
        );
    }
}

#[test]
fn moment_arms_fall_toward_the_fingertip() {
    for (d, side, arms) in moment_arms() {
        for w in arms.windows(2) {
            assert!(w[0].1 > 0.0 && w[1].1 > 0.0, "{d:?} {side:?}: {arms:?}");
            assert!(
                w[0].1 > w[1].1,
                "{d:?} {side:?}: {} {:.2} mm not above {} {:.2} mm",
                w[0].0,
                w[0].1 * 1e3,
                w[1].0,
                w[1].1 * 1e3
            );
        }
    }
}
