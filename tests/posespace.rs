//! Pose-space interpolation: exactness at the example poses, SPD
//! and range everywhere (also far outside the joint limits), weights that
//! form a partition of unity, continuity, duplicate examples, clamping, and
//! the typed errors.

use handsim::fem::PlasticStrain;
use handsim::fem::spd::SpdError;
use handsim::posespace::{
    Blend, ClampRange, InterpolationSettings, PoseSpaceError, PoseWeightParams, PoseWeights, StrainInterpolator,
    organ_dofs,
};
use handsim::procedural::organs::hand_organs;
use handsim::skeleton::{Digit, Dof, HandSkeleton, N_DOFS, Pose};
use nalgebra::{Matrix3, Rotation3, Vector3};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const N_TETS: usize = 40;

fn deg(d: f64) -> f64 {
    d.to_radians()
}

/// An example set like the grips of a hand MRI session: neutral, fist, extension, thumb
/// opposition, pinch, tripod, spread, hook, and a half fist.
fn example_poses() -> Vec<Pose> {
    use Digit::*;
    let mut pinch = Pose::thumb_opposition();
    pinch
        .set(Dof::McpFlexion(Index), deg(45.0))
        .set(Dof::PipFlexion(Index), deg(60.0))
        .set(Dof::DipFlexion(Index), deg(30.0));
    let mut tripod = pinch;
    tripod
        .set(Dof::McpFlexion(Middle), deg(45.0))
        .set(Dof::PipFlexion(Middle), deg(55.0))
        .set(Dof::DipFlexion(Middle), deg(25.0));
    let mut spread = Pose::default();
    for d in Digit::FINGERS {
        spread.set(Dof::McpAbduction(d), deg(if d == Middle { 0.0 } else { 15.0 }));
    }
    spread.set(Dof::ThumbCmcAbduction, deg(21.0));
    let mut hook = Pose::default();
    for d in Digit::FINGERS {
        hook.set(Dof::PipFlexion(d), deg(95.0))
            .set(Dof::DipFlexion(d), deg(70.0));
    }
    vec![
        Pose::default(),
        Pose::fist(),
        Pose::extension(),
        Pose::thumb_opposition(),
        pinch,
        tripod,
        spread,
        hook,
        Pose::lerp(&Pose::default(), &Pose::fist(), 0.5),
    ]
}

/// A random SPD strain R diag(e) R^T with eigenvalues in [0.6, 1.6].
fn random_strain(rng: &mut ChaCha8Rng) -> PlasticStrain {
    let r = Rotation3::from_euler_angles(
        rng.random_range(-3.0..3.0),
        rng.random_range(-1.5..1.5),
        rng.random_range(-3.0..3.0),
    )
    .into_inner();
    let e = Vector3::new(
        rng.random_range(0.6..1.6),
        rng.random_range(0.6..1.6),
        rng.random_range(0.6..1.6),
    );
    PlasticStrain::from_matrix(&(r * Matrix3::from_diagonal(&e) * r.transpose()))
}

fn random_fields(n_examples: usize, seed: u64) -> Vec<Vec<PlasticStrain>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n_examples)
        .map(|_| (0..N_TETS).map(|_| random_strain(&mut rng)).collect())
        .collect()
}

fn index_finger_dofs() -> Vec<Dof> {
    use Digit::Index;
    vec![
        Dof::McpFlexion(Index),
        Dof::McpAbduction(Index),
        Dof::PipFlexion(Index),
        Dof::DipFlexion(Index),
    ]
}

/// The index finger's examples, made distinct in its joints (the full set
/// has duplicates there: neutral, extension and opposition).
fn distinct_index_examples() -> Vec<Pose> {
    let all = example_poses();
    [0, 1, 4, 6, 7, 8].iter().map(|&i| all[i]).collect()
}

fn interpolator(examples: &[Pose], dofs: &[Dof], fields: &[Vec<PlasticStrain>], blend: Blend) -> StrainInterpolator {
    let weights = PoseWeights::new(examples, dofs, &PoseWeightParams::default()).unwrap();
    let settings = InterpolationSettings {
        blend,
        ..Default::default()
    };
    StrainInterpolator::new(weights, fields, settings).unwrap()
}

fn max_difference(a: &[PlasticStrain], b: &[PlasticStrain]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x.to_matrix() - y.to_matrix()).norm())
        .fold(0.0, f64::max)
}

fn eigen_ratio(s: &PlasticStrain) -> f64 {
    let e = s.eigenvalues();
    e[2] / e[0]
}

#[test]
fn exact_at_example_poses_for_both_blends() {
    let examples = distinct_index_examples();
    let fields = random_fields(examples.len(), 1);
    for (blend, tol) in [(Blend::LogEuclidean, 1e-12), (Blend::Linear, 0.0)] {
        let interp = interpolator(&examples, &index_finger_dofs(), &fields, blend);
        let mut out = vec![PlasticStrain::IDENTITY; N_TETS];
        for (k, pose) in examples.iter().enumerate() {
            // joints the organ does not see must not matter
            let mut q = *pose;
            q.set(Dof::ThumbIpFlexion, 1.3).set(Dof::McpFlexion(Digit::Ring), -0.7);
            let report = interp.interpolate(&q, &mut out).unwrap();
            let err = max_difference(&out, &fields[k]);
            assert!(err <= tol, "{blend:?}, example {k}: error {err:e}");
            assert_eq!(report.clamped_tets, 0, "{blend:?}, example {k}");
            let ratio = fields[k].iter().map(eigen_ratio).fold(0.0, f64::max);
            assert!(
                (report.max_eigenvalue_ratio - ratio).abs() < 1e-9 * ratio,
                "{} vs {ratio}",
                report.max_eigenvalue_ratio
            );
        }
    }
}

#[test]
fn log_euclidean_blend_is_geometric_and_linear_is_arithmetic() {
    // two isotropic examples a I and b I, halfway between them by symmetry
    let dof = Dof::McpFlexion(Digit::Index);
    let mut bent = Pose::default();
    bent.set(dof, 1.0);
    let (a, b) = (0.5, 2.0);
    let fields = vec![
        vec![PlasticStrain([a, a, a, 0.0, 0.0, 0.0])],
        vec![PlasticStrain([b, b, b, 0.0, 0.0, 0.0])],
    ];
    let examples = [Pose::default(), bent];
    let mut mid = Pose::default();
    mid.set(dof, 0.5);
    let mut out = [PlasticStrain::IDENTITY];
    interpolator(&examples, &[dof], &fields, Blend::LogEuclidean)
        .interpolate(&mid, &mut out)
        .unwrap();
    assert!((out[0].0[0] - (a * b).sqrt()).abs() < 1e-12, "{:?}", out[0]);
    interpolator(&examples, &[dof], &fields, Blend::Linear)
        .interpolate(&mid, &mut out)
        .unwrap();
    assert!((out[0].0[0] - 0.5 * (a + b)).abs() < 1e-12, "{:?}", out[0]);
}

/// Random poses: inside the joint limits, up to 1.5 ranges outside them, and
/// a few far away (±20 rad).
fn any_pose() -> impl Strategy<Value = Pose> {
    (
        proptest::collection::vec(-1.5..2.5f64, N_DOFS),
        prop::bool::weighted(0.1),
        -20.0..20.0f64,
    )
        .prop_map(|(u, far, far_angle)| {
            let mut p = Pose::default();
            for (i, d) in Dof::ALL.into_iter().enumerate() {
                let (lo, hi) = d.limits();
                p.set(d, lo + u[i] * (hi - lo));
            }
            if far {
                p.set(Dof::PipFlexion(Digit::Index), far_angle);
            }
            p
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn weights_form_a_partition_of_unity(q in any_pose()) {
        let examples = example_poses();
        for dofs in [index_finger_dofs(), Dof::ALL.to_vec(), vec![Dof::ThumbCmcAbduction]] {
            let w = PoseWeights::new(&examples, &dofs, &PoseWeightParams::default()).unwrap();
            let ws = w.weights_vec(&q).unwrap();
            let sum: f64 = ws.iter().sum();
            prop_assert!((sum - 1.0).abs() < 1e-12, "sum {sum}");
            prop_assert!(ws.iter().all(|&x| (0.0..=1.0).contains(&x)), "{ws:?}");
        }
    }

    #[test]
    fn strains_are_spd_and_within_the_example_range_everywhere(q in any_pose()) {
        let examples = distinct_index_examples();
        let fields = random_fields(examples.len(), 2);
        for blend in [Blend::LogEuclidean, Blend::Linear] {
            let interp = interpolator(&examples, &index_finger_dofs(), &fields, blend);
            let mut out = vec![PlasticStrain::IDENTITY; N_TETS];
            let report = interp.interpolate(&q, &mut out).unwrap();
            // convex weights never leave the range: nothing to clamp
            prop_assert_eq!(report.clamped_tets, 0);
            for (t, s) in out.iter().enumerate() {
                prop_assert!(s.is_spd(), "{blend:?} tet {t}: {s:?}");
                let e = s.eigenvalues();
                let lo = fields.iter().map(|f| f[t].eigenvalues()[0]).fold(f64::INFINITY, f64::min);
                let hi = fields.iter().map(|f| f[t].eigenvalues()[2]).fold(0.0, f64::max);
                prop_assert!(e[0] >= lo * (1.0 - 1e-9) && e[2] <= hi * (1.0 + 1e-9),
                    "{blend:?} tet {t}: {e:?} outside [{lo}, {hi}]");
            }
        }
    }
}

#[test]
fn small_pose_changes_give_proportionally_small_strain_changes() {
    // The strains are a smooth function of the pose: a step h in any joint
    // direction changes them by at most L h, and the change shrinks linearly
    // (or faster) with h. A discontinuous weight scheme (nearest example)
    // fails the shrinking; a scheme with a steep wall fails the bound.
    let examples = distinct_index_examples();
    let fields = random_fields(examples.len(), 3);
    let interp = interpolator(&examples, &index_finger_dofs(), &fields, Blend::LogEuclidean);
    // the largest strain difference between two examples bounds how far the strain can move
    let spread = (0..examples.len())
        .flat_map(|j| (0..examples.len()).map(move |k| (j, k)))
        .map(|(j, k)| max_difference(&fields[j], &fields[k]))
        .fold(0.0, f64::max);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let (mut base, mut near, mut nearer) = (vec![PlasticStrain::IDENTITY; N_TETS], vec![], vec![]);
    near.resize(N_TETS, PlasticStrain::IDENTITY);
    nearer.resize(N_TETS, PlasticStrain::IDENTITY);
    let mut worst_slope: f64 = 0.0;
    for _ in 0..300 {
        let mut q = Pose::default();
        for d in index_finger_dofs() {
            let (lo, hi) = d.limits();
            q.set(d, rng.random_range(lo..hi));
        }
        let dir: Vec<f64> = (0..4).map(|_| rng.random_range(-1.0..1.0)).collect();
        let norm = dir.iter().map(|x| x * x).sum::<f64>().sqrt();
        let step = |h: f64| {
            let mut p = q;
            for (d, x) in index_finger_dofs().into_iter().zip(&dir) {
                p.set(d, q.get(d) + h * x / norm);
            }
            p
        };
        interp.interpolate(&q, &mut base).unwrap();
        interp.interpolate(&step(1e-3), &mut near).unwrap();
        interp.interpolate(&step(1e-4), &mut nearer).unwrap();
        let (d3, d4) = (max_difference(&base, &near), max_difference(&base, &nearer));
        assert!(
            d4 <= 0.15 * d3 + 1e-13,
            "not shrinking linearly: {d3:e} at 1e-3 rad, {d4:e} at 1e-4 rad"
        );
        worst_slope = worst_slope.max(d3 / 1e-3);
    }
    // L: the full example spread over a tenth of a radian at the steepest
    let bound = spread / 0.1;
    assert!(worst_slope < bound, "slope {worst_slope} per rad, bound {bound}");
    println!("largest slope {worst_slope:.3}/rad (example spread {spread:.3}, bound {bound:.3}/rad)");
}

#[test]
fn duplicate_examples_in_the_organs_joints_are_merged() {
    // The little finger's tendons do not see the thumb or the index and middle
    // fingers: neutral, extension, thumb opposition, pinch and tripod coincide
    // in their joints.
    let sk = HandSkeleton::procedural_right_hand();
    let organs = hand_organs(&sk);
    let tendon = organs.iter().find(|o| o.name == "tendon_little_palmar").unwrap();
    let dofs = organ_dofs(&sk, tendon).unwrap();
    let examples = example_poses();
    let weights = PoseWeights::new(&examples, &dofs, &PoseWeightParams::default()).unwrap();
    let node = weights.node_of();
    let shared: Vec<usize> = (0..examples.len()).filter(|&k| node[k] == node[0]).collect();
    assert_eq!(shared, vec![0, 2, 3, 4, 5], "{node:?}");
    assert_eq!(weights.n_nodes(), examples.len() - 4);
    // at the shared pose the weight is shared equally
    let w = weights.weights_vec(&examples[3]).unwrap();
    for k in 0..examples.len() {
        let expect = if shared.contains(&k) { 0.2 } else { 0.0 };
        assert!((w[k] - expect).abs() < 1e-15, "{w:?}");
    }

    // strains that agree where the examples coincide: every example exact
    let mut fields = random_fields(examples.len(), 5);
    for &k in &shared {
        fields[k] = fields[0].clone();
    }
    let interp = StrainInterpolator::new(weights.clone(), &fields, InterpolationSettings::default()).unwrap();
    let mut out = vec![PlasticStrain::IDENTITY; N_TETS];
    for (k, pose) in examples.iter().enumerate() {
        interp.interpolate(pose, &mut out).unwrap();
        assert!(max_difference(&out, &fields[k]) < 1e-12, "example {k}");
    }

    // strains that disagree: the log-Euclidean mean of the duplicates
    let fields = random_fields(examples.len(), 6);
    let interp = StrainInterpolator::new(weights, &fields, InterpolationSettings::default()).unwrap();
    interp.interpolate(&examples[0], &mut out).unwrap();
    for t in 0..N_TETS {
        let sum = shared.iter().fold(Matrix3::zeros(), |s, &k| s + fields[k][t].log());
        let expect = PlasticStrain::exp(&(sum / shared.len() as f64));
        assert!((out[t].to_matrix() - expect.to_matrix()).norm() < 1e-12, "tet {t}");
    }
}

#[test]
fn every_procedural_organ_builds_on_a_realistic_example_set() {
    let sk = HandSkeleton::procedural_right_hand();
    let examples = example_poses();
    let mut merged = 0;
    for organ in hand_organs(&sk) {
        let dofs = organ_dofs(&sk, &organ).unwrap();
        let weights = PoseWeights::new(&examples, &dofs, &PoseWeightParams::default()).unwrap();
        merged += examples.len() - weights.n_nodes();
        for (k, pose) in examples.iter().enumerate() {
            let w = weights.weights_vec(pose).unwrap();
            let share = 1.0 / weights.node_sizes()[weights.node_of()[k]] as f64;
            assert!((w[k] - share).abs() < 1e-15, "{}: example {k}: {w:?}", organ.name);
        }
    }
    assert!(merged > 0, "the example set has duplicates in some organ's joints");
}

#[test]
fn clamping_counter_fires_for_a_narrower_fixed_range() {
    let examples = distinct_index_examples();
    let fields = random_fields(examples.len(), 7);
    let mut q = Pose::default();
    q.set(Dof::McpFlexion(Digit::Index), 0.6)
        .set(Dof::PipFlexion(Digit::Index), 0.9);
    let free = interpolator(&examples, &index_finger_dofs(), &fields, Blend::LogEuclidean);
    let mut unclamped = vec![PlasticStrain::IDENTITY; N_TETS];
    free.interpolate(&q, &mut unclamped).unwrap();
    let (lo, hi) = (0.9, 1.1);
    let expected = unclamped
        .iter()
        .filter(|s| {
            let e = s.eigenvalues();
            e[0] < lo || e[2] > hi
        })
        .count();
    assert!(expected > 0);
    for blend in [Blend::LogEuclidean, Blend::Linear] {
        let weights = PoseWeights::new(&examples, &index_finger_dofs(), &PoseWeightParams::default()).unwrap();
        let settings = InterpolationSettings {
            blend,
            clamp: ClampRange::Fixed { lo, hi },
            ..Default::default()
        };
        let interp = StrainInterpolator::new(weights, &fields, settings).unwrap();
        let mut out = vec![PlasticStrain::IDENTITY; N_TETS];
        let report = interp.interpolate(&q, &mut out).unwrap();
        if blend == Blend::LogEuclidean {
            assert_eq!(report.clamped_tets, expected);
        } else {
            assert!(report.clamped_tets > 0);
        }
        for s in &out {
            let e = s.eigenvalues();
            assert!(e[0] >= lo - 1e-12 && e[2] <= hi + 1e-12, "{blend:?}: {e:?}");
        }
    }
}

#[test]
fn clamping_counter_fires_for_extrapolating_weights_only() {
    let examples = distinct_index_examples();
    let fields = random_fields(examples.len(), 8);
    let n = examples.len();
    for blend in [Blend::LogEuclidean, Blend::Linear] {
        let interp = interpolator(&examples, &index_finger_dofs(), &fields, blend);
        let mut out = vec![PlasticStrain::IDENTITY; N_TETS];
        let mut w = vec![0.0; n];
        w[0] = 0.5;
        w[1] = 0.5;
        assert_eq!(interp.interpolate_with_weights(&w, &mut out).unwrap().clamped_tets, 0);
        // extrapolate far beyond example 1, away from example 0
        w[0] = -3.0;
        w[1] = 4.0;
        let report = interp.interpolate_with_weights(&w, &mut out).unwrap();
        assert!(report.clamped_tets > N_TETS / 2, "{blend:?}: {report:?}");
        for (t, s) in out.iter().enumerate() {
            assert!(s.is_spd(), "{blend:?} tet {t}");
            let (lo, hi) = interp.eigenvalue_range(t).unwrap();
            let e = s.eigenvalues();
            assert!(
                e[0] >= lo * (1.0 - 1e-12) && e[2] <= hi * (1.0 + 1e-12),
                "{blend:?} tet {t}"
            );
        }
    }
}

#[test]
fn bad_input_is_a_typed_error() {
    let examples = distinct_index_examples();
    let dofs = index_finger_dofs();
    let weights = || PoseWeights::new(&examples, &dofs, &PoseWeightParams::default()).unwrap();
    let settings = InterpolationSettings::default();
    let fields = random_fields(examples.len(), 9);

    assert_eq!(
        PoseWeights::new(&[], &dofs, &PoseWeightParams::default()),
        Err(PoseSpaceError::NoExamples)
    );
    let mut nan_pose = examples.clone();
    nan_pose[2].set(Dof::PipFlexion(Digit::Index), f64::NAN);
    assert_eq!(
        PoseWeights::new(&nan_pose, &dofs, &PoseWeightParams::default()),
        Err(PoseSpaceError::NonFiniteExamplePose {
            example: 2,
            dof: Dof::PipFlexion(Digit::Index)
        })
    );
    assert!(matches!(
        StrainInterpolator::new(weights(), &fields[1..], settings),
        Err(PoseSpaceError::LengthMismatch { .. })
    ));
    let mut short = fields.clone();
    short[3].pop();
    assert!(matches!(
        StrainInterpolator::new(weights(), &short, settings),
        Err(PoseSpaceError::LengthMismatch { expected: N_TETS, got, .. }) if got == N_TETS - 1
    ));
    let mut bad = fields.clone();
    bad[4][7] = PlasticStrain([1.0, -0.5, 1.0, 0.0, 0.0, 0.0]);
    bad[1][9] = PlasticStrain([1.0, 1.0, f64::NAN, 0.0, 0.0, 0.0]);
    assert!(matches!(
        StrainInterpolator::new(weights(), &bad, settings),
        Err(PoseSpaceError::NonSpdExample {
            example: 4,
            tet: 7,
            source: SpdError::NotPositiveDefinite { .. }
        })
    ));
    bad[4][7] = PlasticStrain::IDENTITY;
    assert_eq!(
        StrainInterpolator::new(weights(), &bad, settings).unwrap_err(),
        PoseSpaceError::NonSpdExample {
            example: 1,
            tet: 9,
            source: SpdError::NonFinite
        }
    );
    let fixed = InterpolationSettings {
        clamp: ClampRange::Fixed { lo: 2.0, hi: 1.0 },
        ..settings
    };
    assert!(matches!(
        StrainInterpolator::new(weights(), &fields, fixed),
        Err(PoseSpaceError::InvalidParameter { .. })
    ));

    let interp = StrainInterpolator::new(weights(), &fields, settings).unwrap();
    let mut out = vec![PlasticStrain::IDENTITY; N_TETS + 1];
    assert!(matches!(
        interp.interpolate(&Pose::default(), &mut out),
        Err(PoseSpaceError::LengthMismatch { .. })
    ));
    let mut out = vec![PlasticStrain::IDENTITY; N_TETS];
    let mut w = vec![0.0; examples.len()];
    w[2] = f64::INFINITY;
    assert!(matches!(
        interp.interpolate_with_weights(&w, &mut out),
        Err(PoseSpaceError::NonFiniteWeight { index: 2, .. })
    ));
    let mut q = Pose::default();
    q.set(Dof::DipFlexion(Digit::Index), f64::NAN);
    assert_eq!(
        interp.interpolate(&q, &mut out),
        Err(PoseSpaceError::NonFinitePose {
            dof: Dof::DipFlexion(Digit::Index)
        })
    );
}

#[test]
fn an_organ_that_sees_no_joint_keeps_the_mean_of_its_examples() {
    let examples = distinct_index_examples();
    let fields = random_fields(examples.len(), 10);
    let interp = interpolator(&examples, &[], &fields, Blend::LogEuclidean);
    assert_eq!(interp.weights().n_nodes(), 1);
    let mut a = vec![PlasticStrain::IDENTITY; N_TETS];
    let mut b = vec![PlasticStrain::IDENTITY; N_TETS];
    interp.interpolate(&Pose::default(), &mut a).unwrap();
    interp.interpolate(&Pose::fist(), &mut b).unwrap();
    assert_eq!(a, b);
    let n = examples.len() as f64;
    for t in 0..N_TETS {
        let mean = fields.iter().map(|f| f[t].log()).fold(Matrix3::zeros(), |s, l| s + l) / n;
        assert!((a[t].to_matrix() - PlasticStrain::exp(&mean).to_matrix()).norm() < 1e-12);
    }
}

#[test]
fn global_clamp_range_spans_every_tets_own_range() {
    let examples = distinct_index_examples();
    let fields = random_fields(examples.len(), 11);
    let per_tet = interpolator(&examples, &index_finger_dofs(), &fields, Blend::LogEuclidean);
    let weights = PoseWeights::new(&examples, &index_finger_dofs(), &PoseWeightParams::default()).unwrap();
    let settings = InterpolationSettings {
        clamp: ClampRange::Global,
        ..Default::default()
    };
    let global = StrainInterpolator::new(weights, &fields, settings).unwrap();
    let (glo, ghi) = global.eigenvalue_range(0).unwrap();
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for t in 0..N_TETS {
        let (a, b) = per_tet.eigenvalue_range(t).unwrap();
        assert!(a < b && glo <= a * (1.0 + 1e-14) && b <= ghi * (1.0 + 1e-14));
        assert_eq!(global.eigenvalue_range(t), Some((glo, ghi)));
        (lo, hi) = (lo.min(a), hi.max(b));
    }
    assert!((glo - lo).abs() < 1e-14 && (ghi - hi).abs() < 1e-14);
    assert_eq!(global.eigenvalue_range(N_TETS), None);
}
