//! Stability where methods fail:
//! large pose jumps. A joint flexed 90° in one frame (`scenes::hinge`: a bar
//! of nearly incompressible tissue over a hinge, one end tied to a fixed bone,
//! the other to the flexing bone) is solved by the runtime's method —
//! projected Newton with a line search, from the tissue carried with the
//! bone — and by undamped Newton, which takes every full step; the same
//! flexion in nine frames is the reference. On the shipped level-0 hand
//! (`assets/hand`, interpolated strains), every finger's MCP flexed 45° in
//! one runtime frame converges.

use std::path::Path;

use handsim::model::HandModel;
use handsim::runtime::{Runtime, RuntimeSettings};
use handsim::skeleton::{Digit, Dof, Pose};
use handsim_lab::{HingeJoint, HingeOutcome, JumpMethod};

fn print(o: &HingeOutcome) {
    println!(
        "{} in {} frame(s): converged {}, {} iterations, inverted at most {} during / {} at the end of {}, energy {:.4e} J{}",
        o.method.name(),
        o.frames,
        o.converged,
        o.iterations,
        o.max_inverted,
        o.inverted_end,
        o.n_tets,
        o.energy,
        o.failed.as_deref().map(|e| format!(" ({e})")).unwrap_or_default()
    );
}

#[test]
fn a_90_degree_jump_converges_with_line_search_and_blows_up_without() {
    let scene = HingeJoint::default();
    let reference = scene.run(9, JumpMethod::RUNTIME).unwrap();
    let ours = scene.run(1, JumpMethod::RUNTIME).unwrap();
    let uncarried = scene
        .run(
            1,
            JumpMethod {
                line_search: true,
                carry: false,
            },
        )
        .unwrap();
    let undamped = scene
        .run(
            1,
            JumpMethod {
                line_search: false,
                carry: true,
            },
        )
        .unwrap();
    for o in [&reference, &ours, &uncarried, &undamped] {
        print(o);
    }
    assert!(reference.converged && reference.max_inverted == 0);
    // ours: one frame converges, never inverts a tet, and reaches the
    // equilibrium of the nine-frame reference
    assert!(ours.converged, "{:?}", ours.reports);
    assert_eq!(ours.max_inverted, 0);
    assert!((ours.energy / reference.energy - 1.0).abs() < 1e-6);
    let far = ours
        .positions
        .iter()
        .zip(&reference.positions)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    assert!(far < 1e-6, "{far} m from the reference");
    // with the line search but without the carried start it still converges,
    // through inverted tets, to another (higher) equilibrium
    assert!(uncarried.converged && uncarried.inverted_end == 0);
    assert!(uncarried.max_inverted > 0);
    assert!(uncarried.energy > reference.energy * (1.0 + 1e-3));
    // undamped Newton from the same carried start blows up: the energy grows
    // by orders of magnitude and most tets invert
    assert!(!undamped.converged);
    assert!(
        undamped.failed.is_some() || undamped.energy > 1e6 * reference.energy,
        "energy {}",
        undamped.energy
    );
    assert!(undamped.max_inverted > undamped.n_tets / 4, "{}", undamped.max_inverted);
}

#[test]
fn the_hand_takes_a_45_degree_mcp_jump_in_one_runtime_frame() {
    let model = HandModel::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/hand")).unwrap();
    let mut runtime = Runtime::new(model, RuntimeSettings::default()).unwrap();
    let mut pose = Pose::default();
    for d in Digit::FINGERS {
        pose.set(Dof::McpFlexion(d), 45f64.to_radians());
    }
    runtime.set_pose(pose);
    let frame = runtime.step().unwrap();
    let s = frame.stats;
    println!("neutral -> MCP 45° in one frame: {}", frame.report);
    assert!(s.converged, "{}", frame.report);
    assert!(s.residual.is_finite() && s.energy.is_finite());
    assert_eq!(s.inverted_tets, 0);
    assert_eq!(s.line_search_stalls, 0);
}
