//! The runtime, driven through every example pose of the shipped hand,
//! reproduces the example-pose equilibrium shapes: at each example
//! pose, the strains it interpolates are the example's stored strains, and
//! the shape it solved for is the equilibrium of those strains.
//!
//! For each example (in order, from the neutral pose, a few frames per
//! move), the reference is built independently of the runtime's strain path:
//! a [`HandBody`] with the stored example strains, the bones at the example
//! pose and the runtime's attachments (ties, sheath seats and contact planes
//! as the runtime placed them), solved to a tight tolerance from the
//! runtime's shape with exact Newton steps from the second step on (as the
//! runtime solves). The runtime's shape must already be that equilibrium
//! within the runtime's tolerance, so the tight solve moves it by at most a
//! few tens of micrometres. The runtime here solves to 1e-3, not its
//! default 1e-2: at 1e-2 the fist stops at a residual of 7.5e-3 with the
//! palmar skin of the little finger 0.84 mm short of its equilibrium along
//! a soft mode (the other examples at most 63 µm); at 1e-3 every example is
//! within the 100 µm the test allows. This needs the envelope's loose
//! pieces tied (`body::pieces`) and the forearm stump's end held (a piece
//! turning about one edge, or a free stump, is a soft mode: `cargo run
//! --release -p handsim-lab --example soft_modes`).
//!
//! The runtime here factors in `f64` ([`FactorPrecision::Double`]), not in
//! the default `f32`: where a solve stops under the tolerance depends on its
//! Newton path, and the factor's precision changes the path after these
//! jumps between example poses. With the `f32` factor the tight solve moves
//! nine of the ten examples as with `f64` (to 0.02 µm), but the key pinch's
//! last solve takes another path and stops at a residual of 7.2e-3 instead
//! of 6.9e-4, 129 µm from its tight equilibrium instead of 33 µm: the
//! tolerance's slack along a soft mode, not the factor's error. The two
//! precisions are compared on a smooth motion in `tests/runtime.rs`.

use handsim::body::HandBody;
use handsim::model::HandModel;
use handsim::runtime::{Runtime, RuntimeSettings};
use handsim::skeleton::{Pose, Skeleton};
use handsim::solver::{FactorPrecision, NewtonSettings, NewtonSolver};

const FRAMES_PER_MOVE: usize = 3;
/// How far the tight solve may move a vertex from the runtime's shape, m.
const SHAPE_TOLERANCE: f64 = 0.1e-3;

#[test]
fn a_sequence_through_the_example_poses_reproduces_their_equilibrium_shapes() {
    let model = HandModel::load("assets/hand".as_ref()).expect("the shipped hand loads");
    let assets = model.pose_space.clone().expect("the shipped hand has per-pose strains");
    let mut settings = RuntimeSettings::default();
    settings.newton.factor_precision = FactorPrecision::Double;
    settings.newton.tolerance = 1e-3;
    let mut runtime = Runtime::new(model.clone(), settings.clone()).expect("runtime");
    let (reference, mut reference_state) = HandBody::new(&model, &settings.body).expect("body");
    let mut solver = NewtonSolver::new(
        &reference_state.problem,
        NewtonSettings {
            tolerance: 1e-8,
            max_iterations: 100,
            exact_hessian_below: f64::INFINITY,
            exact_hessian_retry: 1.0,
            ..Default::default()
        },
    )
    .expect("solver");
    let mut skeleton = Skeleton::new(model.skeleton.clone());
    let mut previous = Pose::default();
    let mut failures = Vec::new();
    for (e, example) in assets.examples.iter().enumerate() {
        for f in 1..=FRAMES_PER_MOVE {
            runtime.set_pose(Pose::lerp(&previous, &example.pose, f as f64 / FRAMES_PER_MOVE as f64));
            runtime.step().expect("step");
        }
        previous = example.pose;
        let stats = runtime.frame().expect("a frame").stats;
        // the stored strains of this example, body order
        let strains = assets.example_strains(&model.organs, e);
        reference_state.problem.set_strains(&strains).expect("valid strains");
        // the bones are at the example pose
        skeleton.set_pose(&example.pose);
        let bones = runtime.bone_transforms();
        let bone_error = bones
            .iter()
            .zip(skeleton.transforms())
            .map(|(a, b)| (a.translation.vector - b.translation.vector).norm() + a.rotation.angle_to(&b.rotation))
            .fold(0.0, f64::max);
        assert!(
            bone_error < 1e-9,
            "{}: bones off the example pose by {bone_error:e}",
            example.name
        );
        // the same attachments (bone ties, sheath seats, contact planes) as the runtime
        reference_state
            .problem
            .attachments
            .clone_from(&runtime.body_state().problem.attachments);
        let mut x = runtime.positions().to_vec();
        let start = x.clone();
        let start_energy = reference_state.problem.energy(&x);
        let report = solver.solve(&reference_state.problem, &mut x).expect("reference solve");
        let (far, moved) = x
            .iter()
            .zip(&start)
            .map(|(a, b)| (a - b).norm())
            .enumerate()
            .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        let far_organ = reference
            .organs
            .iter()
            .find(|o| o.vertices.contains(&far))
            .map_or("?", |o| o.name.as_str());
        println!(
            "{:16} runtime: {} iterations, converged {}, residual {:.1e}, clamped strains {}; reference: {} iterations, initial residual {:.1e}; moved {:.2} µm (vertex {far}, {far_organ}), energy change {:.1e} J",
            example.name,
            stats.newton_iterations,
            stats.converged,
            stats.residual,
            stats.clamped_strains,
            report.iterations,
            report.residual_history[0],
            moved * 1e6,
            report.energy - start_energy
        );
        let reproduced = stats.converged && report.converged && moved <= SHAPE_TOLERANCE && stats.clamped_strains == 0;
        if !reproduced {
            failures.push(example.name.clone());
        }
    }
    assert!(failures.is_empty(), "examples not reproduced: {failures:?}");
}
