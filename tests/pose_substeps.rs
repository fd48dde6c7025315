//! Poses keep the tissue valid, or the frame says it failed: a frame whose
//! solve ends with inverted tets is solved again along the joint-space path
//! from the previous frame's pose in 2, 4, ... substeps
//! (`RuntimeSettings::max_substeps`), and a frame that still ends with
//! inverted tets is reported as not converged. A short version of the soak
//! benchmark (`cargo run --release -p handsim-lab --example pose_soak`), on
//! the shipped hand.

use std::path::Path;
use std::sync::OnceLock;

use handsim::model::HandModel;
use handsim::runtime::{Runtime, RuntimeSettings, StepStats};
use handsim::skeleton::{Dof, Pose};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn model() -> HandModel {
    static M: OnceLock<HandModel> = OnceLock::new();
    M.get_or_init(|| HandModel::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hand")).unwrap())
        .clone()
}

/// The soak's random pose: every joint uniform within 1.2 half ranges of its middle.
fn random_pose(rng: &mut ChaCha8Rng) -> Pose {
    let mut pose = Pose::default();
    for dof in Dof::ALL {
        let (lo, hi) = dof.limits();
        let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
        pose.set(dof, mid + 1.2 * half * rng.random_range(-1.0..=1.0));
    }
    pose
}

/// From the neutral frame, one frame's jump to `pose`.
fn jump(pose: Pose, max_substeps: usize) -> (StepStats, Vec<nalgebra::Vector3<f64>>) {
    let settings = RuntimeSettings {
        max_substeps,
        ..RuntimeSettings::default()
    };
    let mut runtime = Runtime::new(model(), settings).unwrap();
    runtime.step().unwrap();
    runtime.set_pose(pose);
    let stats = runtime.step().unwrap().stats;
    (stats, runtime.positions().to_vec())
}

#[test]
fn a_jump_that_inverts_tets_is_subdivided_until_it_does_not() {
    // the soak's first jump of seed 5 (`pose_soak -- --jumps --poses 1
    // --seed 5`): neutral to a pose past several limits
    let pose = random_pose(&mut ChaCha8Rng::seed_from_u64(5));
    let (once, _) = jump(pose, 1);
    assert!(
        once.inverted_tets > 0,
        "the jump in one solve no longer inverts tets: {once:?}"
    );
    assert!(!once.converged, "a frame with inverted tets is a failed frame");
    assert_eq!(once.substeps, 1);
    let (sub, _) = jump(pose, 8);
    assert_eq!(sub.inverted_tets, 0, "{sub:?}");
    assert!(sub.converged, "{sub:?}");
    assert!(sub.substeps >= 2 && sub.substeps.is_power_of_two(), "{}", sub.substeps);
}

#[test]
fn a_pose_past_the_limits_behaves_like_its_clamped_pose() {
    let mut past = Pose::default();
    let (lo, hi) = Dof::ThumbIpFlexion.limits();
    past.set(Dof::ThumbIpFlexion, lo - 0.4);
    past.set(Dof::McpFlexion(handsim::skeleton::Digit::Index), 3.0);
    let mut clamped = past;
    clamped.set(Dof::ThumbIpFlexion, lo);
    let (_, mcp_hi) = Dof::McpFlexion(handsim::skeleton::Digit::Index).limits();
    clamped.set(Dof::McpFlexion(handsim::skeleton::Digit::Index), mcp_hi);
    assert!(hi > lo);
    let (a, xa) = jump(past, 8);
    let (b, xb) = jump(clamped, 8);
    assert_eq!((a.clamped_joints, b.clamped_joints), (2, 0));
    assert_eq!(a.substeps, b.substeps);
    let d = xa.iter().zip(&xb).map(|(p, q)| (p - q).norm()).fold(0.0, f64::max);
    assert!(d < 1e-12, "the clamped and the past-limit pose differ by {d} m");
}

#[test]
fn a_short_soak_reports_every_frame_consistently() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut runtime = Runtime::new(model(), RuntimeSettings::default()).unwrap();
    let max = runtime.settings().max_substeps;
    for _ in 0..4 {
        runtime.set_pose(random_pose(&mut rng));
        let s = runtime.step().unwrap().stats;
        assert!(
            s.substeps >= 1 && s.substeps <= max && s.substeps.is_power_of_two(),
            "{s:?}"
        );
        // subdivision stops as soon as the frame is valid, or at the cap
        if s.substeps > 1 && s.substeps < max {
            assert_eq!(s.inverted_tets, 0, "{s:?}");
        }
        if s.inverted_tets > 0 {
            assert!(!s.converged, "{s:?}");
            assert_eq!(s.substeps, max, "{s:?}");
        }
        assert!(s.energy.is_finite() && s.residual.is_finite(), "{s:?}");
    }
}
