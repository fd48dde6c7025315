//! Stability where methods fail:
//! extrapolation in pose space. On the shipped model's pose space
//! (`assets/hand`, ground-truth strains: volume preserving, $\det F_p = 1$),
//! the log-Euclidean blend (ours) and the linear blend are pushed:
//! - to poses at and beyond the joint limits and 20 seeded random poses up to
//!   half a range of motion past them (a short soak; `examples/stability_table`
//!   runs 10,000): with our convex pose weights both stay SPD and within the
//!   examples' eigenvalue range, but the linear blend swells the
//!   determinants while log-Euclidean keeps them at 1;
//! - by the weights of an affine scheme that extrapolates 10× past the fist:
//!   linear blending leaves the SPD cone, log-Euclidean stays SPD and volume
//!   preserving (but extreme), and the per-tet clamp bounds both; one muscle
//!   solved with those strains;
//! - to the solve: one runtime step of the level-0 hand at a pose past the
//!   limits and opposite to every example, then one with the linear blend.

use handsim::fem::PlasticStrain;
use handsim::model::HandModel;
use handsim::posespace::{
    Blend, ClampRange, HandPoseSpace, HandPoseSpaceSettings, InterpolationSettings, StrainSource,
};
use handsim::runtime::{Runtime, RuntimeSettings};
use handsim::skeleton::Pose;
use handsim::solver::NewtonSettings;
use handsim_lab::extrapolation::{
    FieldStats, StrainAudit, adducted_beyond_limits, blend_with_weights, extrapolating_weights, far_poses, limit_poses,
    solve_muscle,
};

/// The level-0 hand with the ground-truth-transfer pose space: its example
/// strains are volume-preserving contractions, whose volume the tests follow
/// through the blends (the shipped hand's fitted strains are general SPD
/// fields with larger ratios).
fn transfer_hand() -> HandModel {
    handsim::groundtruth::shipped_model(0).unwrap()
}

fn space(model: &HandModel, blend: Blend, clamp: ClampRange) -> HandPoseSpace {
    let settings = HandPoseSpaceSettings {
        interpolation: InterpolationSettings {
            blend,
            clamp,
            ..Default::default()
        },
        ..Default::default()
    };
    HandPoseSpace::new(model, &settings).unwrap()
}

/// Only an SPD guard: eigenvalues outside [1e-3, 1e3] are clamped (and counted).
const GUARD: ClampRange = ClampRange::Fixed { lo: 1e-3, hi: 1e3 };

fn show(what: &str, s: &FieldStats) {
    println!(
        "{what}: non-SPD {}, clamped {}, ratio {:.3} before / {:.3} after clamping, det in [{:.6}, {:.6}], {} tets outside their examples' det range",
        s.non_spd, s.clamped, s.max_eigenvalue_ratio, s.output_max_ratio, s.det_range.0, s.det_range.1, s.det_outside
    );
}

#[test]
fn at_and_beyond_the_joint_limits_both_blends_stay_bounded_and_log_euclidean_keeps_volume() {
    let model = transfer_hand();
    let audit = StrainAudit::new(&model).unwrap();
    let mut poses: Vec<(String, Pose)> = limit_poses().into_iter().map(|p| (p.name, p.pose)).collect();
    poses.extend(
        far_poses(7, 20)
            .into_iter()
            .enumerate()
            .map(|(i, p)| (format!("far_{i}"), p)),
    );
    let mut out = vec![PlasticStrain::IDENTITY; model.n_tets()];
    let mut total = Vec::new();
    for blend in [Blend::LogEuclidean, Blend::Linear] {
        let space = space(&model, blend, ClampRange::PerTet);
        let mut all = FieldStats::EMPTY;
        for (name, pose) in &poses {
            let report = space.strains(pose, &mut out).unwrap();
            let s = audit.audit(&out, &report);
            show(&format!("{blend:?} {name}"), &s);
            all = all.merge(s);
        }
        show(&format!("{blend:?}, all {} poses", poses.len()), &all);
        // convex weights: SPD, nothing to clamp, no ratio beyond the examples'
        assert_eq!(all.non_spd, 0, "{blend:?}");
        assert_eq!(all.clamped, 0, "{blend:?}");
        assert!(all.max_eigenvalue_ratio.is_finite());
        assert!(
            all.max_eigenvalue_ratio <= audit.example_max_ratio() * (1.0 + 1e-9),
            "{blend:?}: {all:?}"
        );
        total.push(all);
    }
    let (log, linear) = (total[0], total[1]);
    // log-Euclidean: det F_p = exp(Σ w log det) stays at the examples' 1
    // (up to their f32 storage)
    assert_eq!(log.det_outside, 0);
    assert!(log.det_range.0 > 1.0 - 1e-6 && log.det_range.1 < 1.0 + 1e-6, "{log:?}");
    // linear: blending volume-preserving strains swells them (measured: by up
    // to 1.4 % over these poses, in nearly every muscle tet of every pose)
    assert!(linear.det_outside > 1000, "{linear:?}");
    assert!(linear.det_range.1 > 1.0 + 1e-3, "{linear:?}");
    assert!(linear.det_range.0 > 1.0 - 1e-6, "never below: {linear:?}");
}

#[test]
fn extrapolating_weights_take_linear_blending_out_of_the_spd_cone_not_log_euclidean() {
    let model = transfer_hand();
    let audit = StrainAudit::new(&model).unwrap();
    let examples = &model.pose_space.as_ref().unwrap().examples;
    assert_eq!(
        (examples[0].name.as_str(), examples[1].name.as_str()),
        ("neutral", "fist")
    );
    // 10× past the fist along neutral -> fist
    let weights = extrapolating_weights(examples.len(), 0, 1, 10.0);
    let mut fields = Vec::new();
    for (blend, clamp, name) in [
        (Blend::Linear, GUARD, "linear, SPD guard only"),
        (Blend::LogEuclidean, GUARD, "log-Euclidean, SPD guard only"),
        (Blend::Linear, ClampRange::PerTet, "linear, per-tet clamp"),
        (
            Blend::LogEuclidean,
            ClampRange::PerTet,
            "log-Euclidean, per-tet clamp (ours)",
        ),
    ] {
        let space = space(&model, blend, clamp);
        let mut out = vec![PlasticStrain::IDENTITY; model.n_tets()];
        let report = blend_with_weights(&space, &weights, &mut out).unwrap();
        let s = audit.audit(&out, &report);
        show(name, &s);
        fields.push((name, space, out, s));
    }
    let (linear, log) = (&fields[0].3, &fields[1].3);
    // linear: eigenvalues <= 0 (caught by the guard, counted), ratio unbounded
    // (measured: 3624 tets)
    assert!(linear.clamped > 100, "{linear:?}");
    assert!(linear.max_eigenvalue_ratio.is_infinite());
    assert!(linear.det_range.0 < 0.01, "{linear:?}");
    // log-Euclidean: SPD without the guard, still volume preserving, but
    // extreme (measured ratio 20.0; the examples' is 1.43)
    assert_eq!(log.clamped, 0, "{log:?}");
    assert!(log.max_eigenvalue_ratio.is_finite() && log.max_eigenvalue_ratio > 10.0);
    assert!(log.det_range.0 > 1.0 - 1e-5 && log.det_range.1 < 1.0 + 1e-5, "{log:?}");
    // the per-tet clamp bounds both: every eigenvalue within the range its
    // tet has over the examples (the ratio of the range's ends may exceed
    // any one example's: measured 1.445 against 1.429)
    for (name, space, out, s) in &fields[2..] {
        assert_eq!(s.non_spd, 0);
        assert!(s.clamped > 0);
        assert!(s.output_max_ratio < 1.5, "{name}: {s:?}");
        for organ in 0..model.organs.len() {
            let Some(interp) = space.interpolator(organ) else {
                continue;
            };
            for (t, strain) in out[space.organ_tets(organ)].iter().enumerate() {
                let (lo, hi) = interp.eigenvalue_range(t).unwrap();
                let e = strain.eigenvalues();
                assert!(
                    e[0] >= lo * (1.0 - 1e-9) && e[2] <= hi * (1.0 + 1e-9),
                    "{name}: tet {t} of organ {organ}"
                );
            }
        }
    }
    // to the solve: lumbrical_2 attached to its bones in the fist, with each field
    let organ = model.organs.iter().position(|o| o.name == "lumbrical_2").unwrap();
    let tets = fields[0].1.organ_tets(organ);
    let settings = NewtonSettings {
        max_iterations: 200,
        ..Default::default()
    };
    let reports: Vec<_> = fields
        .iter()
        .map(|(name, _, out, _)| {
            let r = solve_muscle(&model, organ, &examples[1].pose, &out[tets.clone()], settings).unwrap();
            println!("lumbrical_2, {name}: {r}");
            r
        })
        .collect();
    let ours = &reports[3];
    assert!(ours.converged && ours.inverted_tets == 0, "{ours}");
    assert!(reports[1].converged && reports[1].inverted_tets == 0, "{}", reports[1]);
    // the linear field's near-zero fiber stretches cost an order of magnitude
    // more energy than the log field's (measured 0.41 J vs 0.040 J, and 2
    // inverted tets)
    assert!(
        reports[0].energy > 3.0 * reports[1].energy,
        "{} vs {}",
        reports[0],
        reports[1]
    );
}

#[test]
fn a_runtime_step_beyond_the_joint_limits_converges_with_either_blend() {
    let model = transfer_hand();
    let linear = space(&model, Blend::Linear, ClampRange::PerTet);
    let example_ratio = StrainAudit::new(&model).unwrap().example_max_ratio();
    let mut runtime = Runtime::new(model, RuntimeSettings::default()).unwrap();
    runtime.set_pose(adducted_beyond_limits());
    for blend in ["log-Euclidean", "linear"] {
        if blend == "linear" {
            runtime.set_strain_source(Box::new(linear.clone()));
        }
        let frame = runtime.step().unwrap();
        let s = frame.stats;
        println!(
            "{blend}: {} joints clamped, strain ratio {:.4}, {}",
            s.clamped_joints, s.max_strain_ratio, frame.report
        );
        // four MCP flexions and three abductions past their limits
        assert_eq!(s.clamped_joints, 7);
        assert!(s.converged, "{blend}: {}", frame.report);
        assert!(s.residual.is_finite() && s.energy.is_finite());
        // no NaN anywhere in the solved body
        assert!(runtime.positions().iter().all(|p| p.iter().all(|v| v.is_finite())));
        assert_eq!(s.inverted_tets, 0, "{blend}");
        assert_eq!(s.clamped_strains, 0, "{blend}");
        assert!(s.max_strain_ratio <= example_ratio * (1.0 + 1e-9));
    }
}
