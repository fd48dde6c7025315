//! Skin self-contact on the level-0 hand: in a fist the fingers press into
//! the palm and into each other, and the skin's contact keeps them apart.

use handsim::body::{BodySettings, HandBody};
use handsim::geometry::{TriSurface, self_intersections};
use handsim::model::anatomy::OrganKind;
use handsim::skeleton::{Pose, Skeleton};
use handsim::solver::{NewtonSettings, NewtonSolver};

/// Rest distance (m) beyond which two parts of the skin are different parts
/// of the hand (a fingertip and the palm, two fingers), not a crease.
const APART: f64 = 20e-3;

/// Poses the level-0 hand into a fist in `frames` frames with `settings`;
/// returns the simulated skin's intersecting triangle pairs in all, those
/// whose triangles lie more than [`APART`] apart at rest, and the most
/// inverted tets in a frame.
fn fist_intersections(settings: &BodySettings, frames: usize) -> (usize, usize, usize) {
    let model = handsim::procedural::generate_hand(0).unwrap();
    let (body, mut state) = HandBody::new(&model, settings).unwrap();
    let mut skeleton = Skeleton::new(model.skeleton.clone());
    let newton = NewtonSettings {
        max_iterations: 100,
        ..Default::default()
    };
    let mut solver = NewtonSolver::new(&state.problem, newton).unwrap();
    let mut x = state.problem.mesh.vertices.clone();
    let mut inverted = 0;
    for f in 1..=frames {
        skeleton.set_pose(&Pose::lerp(&Pose::default(), &Pose::fist(), f as f64 / frames as f64));
        body.move_bones(&mut state, skeleton.transforms(), &mut x);
        let report = body.solve(&mut state, &mut solver, &mut x).unwrap();
        assert!(report.converged, "frame {f}: {report}");
        inverted = inverted.max(report.inverted_tets);
    }
    let (i, envelope) = model
        .organs
        .iter()
        .enumerate()
        .find(|(_, o)| o.kind == OrganKind::Envelope)
        .unwrap();
    let skin = TriSurface {
        vertices: x[body.organs[i].vertices.clone()].to_vec(),
        triangles: envelope.surface.clone(),
    };
    let rest = &envelope.mesh.vertices;
    let centre = |t: usize| {
        envelope.surface[t]
            .iter()
            .map(|&v| rest[v as usize])
            .sum::<nalgebra::Vector3<f64>>()
            / 3.0
    };
    let pairs = self_intersections(&skin);
    let apart = pairs
        .iter()
        .filter(|(a, b)| (centre(*a) - centre(*b)).norm() > APART)
        .count();
    (pairs.len(), apart, inverted)
}

// Measured (`cargo test --release --test self_contact -- --nocapture`):
// without self-contact the fist's skin has 557 intersecting pairs, 343 of
// them between parts of the hand more than 20 mm apart at rest (fingertips
// in the palm, fingers in each other), and 2 tets invert in the last frame;
// with it, 115 and 46, and no tet inverts. What is left lies mostly within
// one finger, where its palmar skin folds at the flexed joints' creases.
#[test]
fn in_a_fist_the_skin_of_fingers_and_palm_does_not_pass_through_itself() {
    let on = fist_intersections(&BodySettings::default(), 16);
    let off = fist_intersections(
        &BodySettings {
            self_contact: 0.0,
            ..Default::default()
        },
        16,
    );
    eprintln!("intersecting pairs (all, parts apart, most inverted tets): with self-contact {on:?}, without {off:?}");
    // the check can fail: without contact the fingers pass into the palm
    assert!(off.1 > 100, "{off:?}");
    assert!(
        on.1 * 5 <= off.1,
        "parts apart: {} with self-contact, {} without",
        on.1,
        off.1
    );
    assert!(
        on.0 * 2 <= off.0,
        "all pairs: {} with self-contact, {} without",
        on.0,
        off.0
    );
    assert_eq!(on.2, 0, "inverted tets with self-contact");
}
