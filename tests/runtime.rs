//! The runtime on the level-0 hand (the smallest level, ~25k tets; each frame
//! is about half a second in release): a short animation end to end (recorded
//! to a temporary folder when the sink features are on), determinism, the
//! counters of the step statistics, and the typed errors.
//!
//! The motions here run at 10 fps, so that each of the few frames moves the
//! joints by a few degrees (a real solve, not a trivial one).

use std::path::Path;

use handsim::fem::PlasticStrain;
use handsim::model::HandModel;
use handsim::posespace::{PoseSpaceError, StrainReport, StrainSource};
use handsim::record::{Recorder, RecordingSettings};
use handsim::runtime::{Motion, Runtime, RuntimeError, RuntimeSettings};
use handsim::skeleton::{Digit, Dof, Pose};

fn model() -> HandModel {
    handsim::procedural::generate_hand(0).expect("level 0 generates")
}

fn settings() -> RuntimeSettings {
    RuntimeSettings {
        fps: 10.0,
        ..Default::default()
    }
}

#[test]
fn short_animation_runs_end_to_end_with_stats_and_recording() {
    let dir = std::env::temp_dir().join(format!("handsim-runtime-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let files = RecordingSettings::files(&dir, "test_animation");
    let mut runtime = Runtime::new(model(), settings()).unwrap();
    let mut recorder = Recorder::files(runtime.scene(), &files).unwrap();
    assert!(runtime.frame().is_none());
    let motion = Motion::demo();
    runtime.play(motion.clone());
    let n_bones = runtime.model().skeleton.bones.len();
    let n_organs = runtime.scene().organs.len();
    let n_tendons = runtime.scene().tendons.len();
    let mut rest_z = Vec::new();
    for f in 0..5u64 {
        let frame = runtime.step().unwrap();
        if f == 0 {
            rest_z = frame.bones.iter().map(|t| t.translation.z).collect();
        }
        let s = frame.stats;
        assert_eq!(frame.index, f);
        assert_eq!(s.frame, f);
        assert!((s.time - f as f64 / 10.0).abs() < 1e-12);
        // the demo's poses are inside the joint limits, so the pose is the motion's
        assert_eq!(frame.pose, motion.pose_at(s.time));
        assert_eq!(frame.time, s.time);
        assert_eq!(s.clamped_joints, 0);
        assert!(s.converged, "frame {f}: {}", frame.report);
        assert!(s.residual.is_finite() && s.residual <= RuntimeSettings::TOLERANCE);
        assert!(s.energy.is_finite() && s.energy > -1e-12, "energy {}", s.energy);
        assert_eq!(s.inverted_tets, 0);
        assert_eq!(s.clamped_strains, 0);
        assert_eq!(s.max_strain_ratio, 1.0);
        if f >= 2 {
            // the demo holds the open hand until 0.1 s; then the fingers moved: Newton had work to do
            assert!(s.newton_iterations > 0, "frame {f}");
            assert!(s.energy > 0.0);
        }
        let t = &s.seconds;
        assert!(t.total > 0.0 && t.solve.total > 0.0 && t.frame > 0.0);
        assert!(t.total >= t.pose + t.strains + t.bones + t.solve.total + t.frame);
        assert_eq!(s.newton_iterations, frame.report.iterations);
        assert_eq!(frame.bones.len(), n_bones);
        assert_eq!(frame.organs.len(), n_organs);
        assert_eq!(frame.tendons.len(), n_tendons);
        for (o, d) in frame.organs.iter().zip(&runtime_scene_sizes(frame)) {
            assert_eq!(o.positions.len(), *d);
        }
        recorder.record(frame).unwrap();
    }
    assert_eq!(runtime.frames(), 5);
    // the index finger flexes toward the fist: its distal phalanx moved palmar (+z)
    let tip = runtime
        .model()
        .skeleton
        .bones
        .iter()
        .position(|b| b.name == "index_distal_phalanx")
        .expect("the index has a distal phalanx");
    let z = runtime.frame().unwrap().bones[tip].translation.z;
    assert!(
        z - rest_z[tip] > 1e-3,
        "index distal phalanx moved {} m palmar",
        z - rest_z[tip]
    );
    // the rapier world mirrors the bones the tissue followed, and the frame
    // (glam) holds the same transforms
    let rapier = runtime.skeleton_world().body_transforms();
    let frame = runtime.frame().unwrap();
    for ((r, t), a) in rapier.iter().zip(runtime.bone_transforms()).zip(&frame.bones) {
        assert!((r.translation.vector - t.translation.vector).norm() < 1e-9);
        assert!(r.rotation.angle_to(&t.rotation) < 1e-6);
        let p = nalgebra::Point3::new(0.01, 0.02, -0.005);
        let q = a.transform_point3(handsim::math::dvec3(&p.coords));
        assert!((handsim::math::vector3(q) - (t * p).coords).norm() < 1e-12);
    }
    let summary = recorder.finish().unwrap();
    assert_eq!(summary.frames, 5);
    for path in [&files.rrd, &files.mcap].into_iter().flatten() {
        let len = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
        assert!(len > 1000, "{} has {len} bytes", path.display());
    }
    std::fs::remove_dir_all(&dir).ok();
}

fn runtime_scene_sizes(frame: &handsim::runtime::Frame) -> Vec<usize> {
    frame.organs.iter().map(|o| o.normals.len()).collect()
}

#[test]
fn two_runs_give_bit_identical_frames() {
    let run = || {
        let mut runtime = Runtime::new(model(), settings()).unwrap();
        runtime.play(Motion::demo());
        let mut organs = Vec::new();
        for _ in 0..3 {
            organs.push(runtime.step().unwrap().organs.to_vec());
        }
        (
            runtime.positions().to_vec(),
            organs,
            runtime.frame().unwrap().report.clone(),
        )
    };
    let (xa, oa, ra) = run();
    let (xb, ob, rb) = run();
    assert!(ra.iterations > 0);
    assert_eq!(ra.iterations, rb.iterations);
    assert_eq!(ra.residual.to_bits(), rb.residual.to_bits());
    assert_eq!(xa.len(), xb.len());
    for (a, b) in xa.iter().zip(&xb) {
        for k in 0..3 {
            assert_eq!(a[k].to_bits(), b[k].to_bits());
        }
    }
    // f32 surfaces compared exactly too (PartialEq on the arrays)
    assert_eq!(oa, ob);
}

#[test]
fn the_single_precision_factor_gives_the_double_precision_shapes() {
    use handsim::solver::FactorPrecision;
    let run = |precision| {
        let mut settings = settings();
        settings.newton.factor_precision = precision;
        let mut runtime = Runtime::new(model(), settings).unwrap();
        runtime.play(Motion::demo());
        let mut iterations = 0;
        for _ in 0..4 {
            let frame = runtime.step().unwrap();
            assert!(frame.stats.converged, "{precision:?}: {}", frame.report);
            iterations += frame.report.iterations;
        }
        (runtime.positions().to_vec(), iterations)
    };
    assert_eq!(
        RuntimeSettings::default().newton.factor_precision,
        FactorPrecision::Single
    );
    let (xs, its_single) = run(FactorPrecision::Single);
    let (xd, its_double) = run(FactorPrecision::Double);
    let far = xs.iter().zip(&xd).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
    println!(
        "Newton iterations: f32 factor {its_single}, f64 factor {its_double}; shapes at most {:.2} µm apart",
        far * 1e6
    );
    assert!(far > 0.0, "the two precisions ran different factorizations");
    // 0.04 µm apart, the same 7 iterations either way
    assert!(far < 1e-6, "shapes {:.2} µm apart", far * 1e6);
    assert!(
        its_single <= its_double + 2,
        "{its_single} against {its_double} iterations"
    );
}

/// The extrapolated warm start ([`RuntimeSettings::extrapolate`]) on frames
/// 4–11 of the demo at 30 fps (the fingers closing toward the fist): the last
/// frame's correction lowers the start's energy on the moving frames, the
/// solve needs fewer Newton iterations than from the carried start alone, and
/// it ends nearer the seat-consistent equilibrium (the sheaths re-seated
/// after each of the first 40 Newton steps,
/// [`handsim::body::BodySettings::refresh_steps`]):
/// the seats fixed after the first step let the tendons slide less than the
/// joints ask, and a start that has already slid them lags less (0.28 mm
/// against 4.0 mm, summed over the ten groups),
/// and a tight solve with the runtime's attachments moves either last frame
/// by at most 0.1 mm (as in `tests/runtime_examples.rs`).
#[test]
fn the_extrapolated_warm_start_is_taken_saves_iterations_and_lets_the_tendons_slide() {
    let run = |extrapolate: bool, refresh_every_step: bool| {
        let mut settings = RuntimeSettings {
            extrapolate,
            ..Default::default()
        };
        if refresh_every_step {
            // re-seated until the seats settle (after every step they can cycle), then converged
            settings.body.refresh_steps = 40;
            settings.newton.tolerance = 1e-5;
            settings.newton.max_iterations = 200;
        }
        let mut runtime = Runtime::new(model(), settings).unwrap();
        runtime.play(Motion::demo());
        let (mut iterations, mut taken) = (0, 0);
        for f in 0..12 {
            let s = runtime.step().unwrap().stats;
            assert!(
                s.converged && s.inverted_tets == 0,
                "frame {f}: {}",
                runtime.frame().unwrap().report
            );
            if extrapolate && f >= 6 && s.extrapolation > 0.0 {
                taken += 1;
            }
            if !extrapolate {
                assert_eq!(s.extrapolation, 0.0);
            }
            if f >= 4 {
                iterations += s.newton_iterations;
            }
        }
        let excursions: Vec<f64> = runtime.tendon_excursions().iter().map(|e| e.1).collect();
        let tendons: Vec<bool> = (0..runtime.positions().len())
            .map(|v| {
                runtime
                    .body()
                    .organs
                    .iter()
                    .any(|o| o.vertices.contains(&v) && o.kind == handsim::model::anatomy::OrganKind::Tendon)
            })
            .collect();
        // how far a tight solve with the runtime's attachments moves its shape
        let (_, mut reference_state) = handsim::body::HandBody::new(runtime.model(), &runtime.settings().body).unwrap();
        reference_state
            .problem
            .attachments
            .clone_from(&runtime.body_state().problem.attachments);
        let tight = handsim::solver::NewtonSettings {
            tolerance: 1e-8,
            max_iterations: 100,
            exact_hessian_below: f64::INFINITY,
            exact_hessian_retry: 1.0,
            ..Default::default()
        };
        let mut solver = handsim::solver::NewtonSolver::new(&reference_state.problem, tight).unwrap();
        let mut x = runtime.positions().to_vec();
        assert!(solver.solve(&reference_state.problem, &mut x).unwrap().converged);
        let moved = x
            .iter()
            .zip(runtime.positions())
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        (
            iterations,
            taken,
            excursions,
            runtime.positions().to_vec(),
            tendons,
            moved,
        )
    };
    let (with, taken, on, x_on, tendon, moved_on) = run(true, false);
    let (without, _, off, _, _, moved_off) = run(false, false);
    let (_, _, reference, x_ref, _, _) = run(false, true);
    // the extrapolated solve is an equilibrium within the tolerance as well
    // (the same 100 µm that tests/runtime_examples.rs allows)
    assert!(
        moved_on <= 0.1e-3 && moved_off <= 0.1e-3,
        "a tight solve moves the last frame by {moved_on} m extrapolated, {moved_off} m carried only"
    );
    assert!(
        taken >= 5,
        "the correction was taken on {taken} of the 6 moving frames 6-11"
    );
    assert!(
        with < without,
        "{with} Newton iterations extrapolated, {without} carried only"
    );
    let lag = |e: &[f64]| e.iter().zip(&reference).map(|(a, b)| (a - b).abs()).sum::<f64>();
    let (lag_on, lag_off) = (lag(&on), lag(&off));
    assert!(
        lag_on < 0.5 * lag_off,
        "tendon excursions off the seat-consistent ones: {lag_on} m extrapolated, {lag_off} m carried only (summed over the groups)"
    );
    // the rest of the tissue is where the seat-consistent solve put it, to
    // within what the contact planes allow: they are placed where the
    // tissue is, so two paths to the same pose end at equilibria a few µm
    // apart (6.2 µm in the mean with the skin–tendon contact)
    let (sum, n) = x_on
        .iter()
        .zip(&x_ref)
        .zip(&tendon)
        .filter(|(_, t)| !**t)
        .fold((0.0, 0), |(s, n), ((a, b), _)| (s + (a - b).norm(), n + 1));
    assert!(
        sum / n as f64 <= 10e-6,
        "mean distance of the other tissue {} m",
        sum / n as f64
    );
    eprintln!(
        "frames 4-11: {with} Newton iterations extrapolated, {without} without; excursion lag {lag_on:.2e} vs {lag_off:.2e} m; other tissue {:.2e} m off",
        sum / n as f64
    );
}

/// Identity strains that report a fixed number of clamped tets.
struct CountingStrains(usize);

impl StrainSource for CountingStrains {
    fn strains(&self, _pose: &Pose, out: &mut [PlasticStrain]) -> Result<StrainReport, PoseSpaceError> {
        out.fill(PlasticStrain::IDENTITY);
        Ok(StrainReport {
            clamped_tets: self.0,
            max_eigenvalue_ratio: 1.5,
        })
    }
}

/// A strain source that gives a strain that is not positive definite.
struct BadStrains;

impl StrainSource for BadStrains {
    fn strains(&self, _pose: &Pose, out: &mut [PlasticStrain]) -> Result<StrainReport, PoseSpaceError> {
        out.fill(PlasticStrain::IDENTITY);
        out[3] = PlasticStrain([1.0, -1.0, 1.0, 0.0, 0.0, 0.0]);
        Ok(StrainReport {
            clamped_tets: 0,
            max_eigenvalue_ratio: 1.0,
        })
    }
}

#[test]
fn counters_report_clamped_joints_and_strains_and_bad_strains_are_typed_errors() {
    let mut runtime = Runtime::new(model(), settings()).unwrap();
    // a closure pose source: the index DIP 10° past its extension limit (0°)
    runtime.set_pose_source(Box::new(|_t: f64| {
        let mut p = Pose::default();
        p.set(Dof::DipFlexion(Digit::Index), -10f64.to_radians());
        p
    }));
    runtime.set_strain_source(Box::new(CountingStrains(7)));
    let frame = runtime.step().unwrap();
    let s = frame.stats;
    assert_eq!(s.clamped_joints, 1);
    assert_eq!(frame.clamp.clamped[0].0, Dof::DipFlexion(Digit::Index));
    assert_eq!(frame.pose.get(Dof::DipFlexion(Digit::Index)), 0.0);
    assert_eq!(s.clamped_strains, 7);
    assert_eq!(s.max_strain_ratio, 1.5);

    runtime.set_strain_source(Box::new(BadStrains));
    match runtime.step() {
        Err(RuntimeError::Strains { frame, .. }) => assert_eq!(frame, 1),
        other => panic!("expected a strain error, got {other:?}"),
    }
}

#[test]
fn bad_settings_and_missing_models_are_typed_errors() {
    let bad = RuntimeSettings {
        fps: 0.0,
        ..Default::default()
    };
    assert!(matches!(
        Runtime::new(model(), bad),
        Err(RuntimeError::Settings { name: "fps", .. })
    ));
    assert!(matches!(
        Runtime::load(Path::new("/nonexistent/hand")),
        Err(RuntimeError::Model(_))
    ));
}

#[test]
fn runtime_can_move_to_another_thread() {
    fn assert_send<T: Send>() {}
    assert_send::<Runtime>();
    assert_send::<Motion>();
}

/// The fingertip of `digit` in a frame's bones (glam, from rapier's links).
fn frame_fingertip(runtime: &Runtime, digit: Digit) -> nalgebra::Vector3<f64> {
    let sk = &runtime.model().skeleton;
    let b = sk.find(Some(digit), handsim::skeleton::Segment::Distal).unwrap();
    let t = runtime.frame().unwrap().bones[b.id.0 as usize];
    handsim::math::vector3(t.transform_point3(glam::DVec3::new(0.0, b.length, 0.0)))
}

#[test]
fn fingertip_targets_drive_the_hand() {
    use handsim::runtime::FingertipSource;
    use handsim::skeleton::FingertipTargets;
    let mut runtime = Runtime::new(model(), settings()).unwrap();
    let sk = runtime.model().skeleton.clone();
    // a reachable target: where a half-flexed index puts its tip
    let mut goal = Pose::default();
    goal.set(Dof::McpFlexion(Digit::Index), 0.4)
        .set(Dof::PipFlexion(Digit::Index), 0.5)
        .set(Dof::DipFlexion(Digit::Index), 0.3);
    let x = sk.forward_kinematics(&goal);
    let b = sk.find(Some(Digit::Index), handsim::skeleton::Segment::Distal).unwrap();
    let target = (x[b.id.0 as usize] * nalgebra::Point3::new(0.0, b.length, 0.0)).coords;
    let mut targets = FingertipTargets::new();
    targets.set(Digit::Index, target);
    let report = runtime.set_fingertip_targets(&targets);
    assert_eq!(report.unreached().count(), 0, "{report}");
    let frame = runtime.step().unwrap();
    assert!(
        frame.stats.converged && frame.stats.inverted_tets == 0,
        "{}",
        frame.report
    );
    let reached = frame_fingertip(&runtime, Digit::Index);
    assert!(
        (reached - target).norm() < 1e-5,
        "{} mm off",
        (reached - target).norm() * 1e3
    );
    // a stream of targets: where the middle finger curling at 1 rad/s
    // (MCP, PIP; the DIP at half that) puts its tip
    let m = sk
        .find(Some(Digit::Middle), handsim::skeleton::Segment::Distal)
        .unwrap();
    let (tip_bone, tip_length) = (m.id.0 as usize, m.length);
    let oracle = sk.clone();
    let path = move |t: f64| {
        let mut p = Pose::default();
        p.set(Dof::McpFlexion(Digit::Middle), t)
            .set(Dof::PipFlexion(Digit::Middle), t)
            .set(Dof::DipFlexion(Digit::Middle), 0.5 * t);
        (oracle.forward_kinematics_reference(&p)[tip_bone] * nalgebra::Point3::new(0.0, tip_length, 0.0)).coords
    };
    let path2 = path.clone();
    let source = FingertipSource::new(&sk, move |t| {
        let mut targets = FingertipTargets::new();
        targets.set(Digit::Middle, path2(t));
        targets
    });
    runtime.set_pose_source(Box::new(source));
    for _ in 0..3 {
        let frame = runtime.step().unwrap();
        assert!(
            frame.stats.converged && frame.stats.inverted_tets == 0,
            "{}",
            frame.report
        );
        let t = frame.time;
        let tip = frame_fingertip(&runtime, Digit::Middle);
        assert!(
            (tip - path(t)).norm() < 1e-5,
            "t {t}: middle fingertip {} mm off its target",
            (tip - path(t)).norm() * 1e3
        );
    }
}
