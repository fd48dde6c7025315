//! The synthetic ground truth and the per-pose strain assets:
//! the ground-truth field (SPD, volume preserving, identity at the neutral
//! pose and for tendons and the envelope, smooth in the pose), the example
//! and validation pose sets, the asset round trip, the specific typed error
//! of every corrupted pose-space asset, and the whole hand's pose space
//! (exact at the example poses, SPD everywhere).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use handsim::fem::PlasticStrain;
use handsim::groundtruth::{GroundTruthField, GroundTruthSettings, example_poses, validation_poses};
use handsim::model::anatomy::OrganKind;
use handsim::model::{AssetError, HandModel, StrainOrigin, StrainStorage, write_npy};
use handsim::posespace::{
    Blend, HandPoseSpace, HandPoseSpaceSettings, InterpolationSettings, PoseSpaceError, StrainSource,
};
use handsim::skeleton::{Dof, N_DOFS, Pose};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The level-0 model with its pose-space assets, and its ground truth.
fn model() -> &'static (HandModel, GroundTruthField) {
    static M: OnceLock<(HandModel, GroundTruthField)> = OnceLock::new();
    M.get_or_init(|| {
        let m = handsim::groundtruth::shipped_model(0).expect("generate");
        let gt = GroundTruthField::new(&m, &GroundTruthSettings::default()).expect("ground truth");
        (m, gt)
    })
}

fn temp(name: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("handsim-gt-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    p
}

/// A pose with every angle uniform in [lo - margin·range, hi + margin·range].
fn random_pose(rng: &mut ChaCha8Rng, margin: f64) -> Pose {
    let mut p = Pose::default();
    for d in Dof::ALL {
        let (lo, hi) = d.limits();
        let r = hi - lo;
        p.set(d, rng.random_range(lo - margin * r..=hi + margin * r));
    }
    p
}

fn max_diff(a: &[PlasticStrain], b: &[PlasticStrain]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| x.0.iter().zip(y.0).map(|(u, v)| (u - v).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn ground_truth_is_spd_and_volume_preserving_everywhere_and_identity_at_neutral() {
    let (_, gt) = model();
    let neutral = gt.body_strains(&Pose::default());
    assert!(
        neutral.iter().all(|s| *s == PlasticStrain::IDENTITY),
        "identity at neutral"
    );
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let poses: Vec<Pose> = example_poses()
        .into_iter()
        .chain(validation_poses())
        .map(|p| p.pose)
        .chain((0..10).map(|_| random_pose(&mut rng, 0.5)))
        .collect();
    for pose in &poses {
        for (t, s) in gt.body_strains(pose).iter().enumerate() {
            assert!(s.is_spd(), "tet {t}: {s:?}");
            let det = s.to_matrix().determinant();
            assert!((det - 1.0).abs() < 1e-12, "tet {t}: det {det}");
            let e = s.eigenvalues();
            // a in [1 - c, 1 + c] with c <= 0.22, b = a^{-1/2} in between
            assert!(e[0] >= 1.0 - 0.22 - 1e-12 && e[2] <= 1.0 + 0.22 + 1e-12, "{e:?}");
        }
    }
}

#[test]
fn only_muscles_deform_and_they_contract_mid_belly_in_the_fist() {
    let (m, gt) = model();
    let fist = Pose::fist();
    for (i, organ) in m.organs.iter().enumerate() {
        let s = gt.organ_strains(i, &fist);
        if organ.kind != OrganKind::Muscle {
            assert!(
                gt.is_identity(i) && s.iter().all(|s| *s == PlasticStrain::IDENTITY),
                "{}",
                organ.name
            );
            continue;
        }
        assert!(!gt.is_identity(i));
        // every muscle is deformed somewhere in some example pose
        let moved = example_poses().iter().any(|p| gt.activation(i, &p.pose).abs() > 0.1);
        assert!(moved, "{} never activated", organ.name);
    }
    // the flexors shorten in the fist, most in mid-belly (min eigenvalue is along the fiber)
    for name in ["thenar", "hypothenar", "lumbrical_2"] {
        let i = m.organs.iter().position(|o| o.name == name).unwrap();
        assert!(gt.activation(i, &fist) > 0.5, "{name}");
        let a: Vec<f64> = gt.organ_strains(i, &fist).iter().map(|s| s.eigenvalues()[0]).collect();
        let (lo, hi) = a
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(l, h), &v| (l.min(v), h.max(v)));
        assert!(lo < 0.9 && hi - lo > 0.03, "{name}: fiber stretch {lo}..{hi}");
    }
}

#[test]
fn ground_truth_is_smooth_in_the_pose() {
    let (_, gt) = model();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let h = 1e-4;
    for _ in 0..10 {
        let q = random_pose(&mut rng, 0.0);
        let mut q2 = q;
        for a in &mut q2.angles {
            *a += h * rng.random_range(-1.0..=1.0);
        }
        // |dF/dθ| <= c·β·|g|/r_min·(1 + 1/2 a^{-3/2}) < 2 per rad and joint; at most 4 joints
        let d = max_diff(&gt.body_strains(&q), &gt.body_strains(&q2));
        assert!(d <= 8.0 * h, "jump {d:e} for a pose change of {h:e} rad");
        // and really pose dependent
        assert!(
            max_diff(&gt.body_strains(&q), &gt.body_strains(&Pose::default())) > 1e-3,
            "{q:?}"
        );
    }
}

#[test]
fn example_and_validation_poses_are_disjoint_named_and_within_limits() {
    let ex = example_poses();
    let val = validation_poses();
    assert!((8..=12).contains(&ex.len()) && val.len() >= 8);
    assert_eq!(ex[0].pose, Pose::default(), "neutral first");
    let all: Vec<_> = ex.iter().chain(&val).collect();
    for (i, a) in all.iter().enumerate() {
        assert_eq!(a.pose.clamped().1.count(), 0, "{} outside the joint limits", a.name);
        for b in &all[i + 1..] {
            assert_ne!(a.name, b.name);
            let d = (0..N_DOFS)
                .map(|k| (a.pose.angles[k] - b.pose.angles[k]).abs())
                .fold(0.0, f64::max);
            assert!(d > 2f64.to_radians(), "{} and {} are the same pose", a.name, b.name);
        }
    }
}

#[test]
fn transferred_assets_are_the_ground_truth_and_round_trip_exactly() {
    let (m, gt) = model();
    let ps = m.pose_space.as_ref().expect("pose space");
    assert_eq!(ps.origin, StrainOrigin::GroundTruthTransfer);
    assert_eq!(ps.storage, StrainStorage::Float32);
    assert_eq!(ps.examples, example_poses());
    for (i, fields) in ps.strains.iter().enumerate() {
        assert_eq!(fields.is_some(), !gt.is_identity(i), "{}", m.organs[i].name);
        for (k, f) in fields.iter().flatten().enumerate() {
            assert!(max_diff(f, &gt.organ_strains(i, &ps.examples[k].pose)) < 1e-7);
        }
    }
    let dir = temp("round-trip");
    m.save(&dir).unwrap();
    let back = HandModel::load(&dir).unwrap();
    assert_eq!(
        back.pose_space.as_ref(),
        Some(ps),
        "identical strains and poses after save and load"
    );
    // float64 storage round-trips too
    let mut m64 = m.clone();
    let mut ps64 = handsim::groundtruth::ground_truth_transfer(gt, &example_poses(), StrainStorage::Float64);
    ps64.strains.truncate(m.organs.len());
    m64.pose_space = Some(ps64);
    let dir64 = temp("round-trip-64");
    m64.save(&dir64).unwrap();
    assert_eq!(HandModel::load(&dir64).unwrap().pose_space, m64.pose_space);
    std::fs::remove_dir_all(&dir).ok();
    std::fs::remove_dir_all(&dir64).ok();
}

#[test]
fn version_1_folders_without_a_pose_space_still_load() {
    let (m, _) = model();
    let dir = temp("v1");
    let mut plain = without_version_3_parts(m);
    plain.pose_space = None;
    plain.save(&dir).unwrap();
    edit_manifest(&dir, "\"version\": 3", "\"version\": 1");
    let back = HandModel::load(&dir).unwrap();
    assert!(back.pose_space.is_none());
    assert_eq!(back.n_tets(), m.n_tets());
    std::fs::remove_dir_all(&dir).ok();
}

/// `m` without what needs manifest version 3 (fiber fields, render surfaces).
fn without_version_3_parts(m: &HandModel) -> HandModel {
    let mut plain = m.clone();
    for o in &mut plain.organs {
        o.fibers = None;
        o.render_surface = None;
    }
    plain
}

// ---- corruption cases ----

fn base_dir() -> &'static Path {
    static D: OnceLock<PathBuf> = OnceLock::new();
    D.get_or_init(|| {
        let d = temp("base");
        model().0.save(&d).unwrap();
        d
    })
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let p = e.unwrap().path();
        let q = to.join(p.file_name().unwrap());
        if p.is_dir() {
            copy_dir(&p, &q);
        } else {
            std::fs::copy(&p, &q).unwrap();
        }
    }
}

/// Copies the saved model, applies `corrupt`, loads, returns the error.
fn corrupted(name: &str, corrupt: impl FnOnce(&Path)) -> AssetError {
    let dir = temp(name);
    copy_dir(base_dir(), &dir);
    corrupt(&dir);
    let err = HandModel::load(&dir).expect_err("corrupted assets must not load");
    std::fs::remove_dir_all(&dir).ok();
    err
}

fn edit_manifest(dir: &Path, from: &str, to: &str) {
    let p = dir.join("manifest.json");
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(text.contains(from), "manifest has no '{from}'");
    std::fs::write(&p, text.replacen(from, to, 1)).unwrap();
}

/// Edits the manifest as JSON.
fn edit_json(dir: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let p = dir.join("manifest.json");
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    edit(&mut v["pose_space"]);
    std::fs::write(&p, serde_json::to_string_pretty(&v).unwrap()).unwrap();
}

const THENAR_PINCH: &str = "pose_space/thenar/pinch.npy";

fn thenar_tets() -> usize {
    model().0.organ("thenar").unwrap().mesh.n_tets()
}

/// Rewrites the thenar's pinch strains with row `row` set to `value`.
fn write_thenar_row(dir: &Path, row: usize, value: [f32; 6]) {
    let n = thenar_tets();
    let mut data = vec![0f32; n * 6];
    for r in data.chunks_exact_mut(6) {
        r.copy_from_slice(&[1.0, 1.0, 1.0, 0.0, 0.0, 0.0]);
    }
    data[row * 6..row * 6 + 6].copy_from_slice(&value);
    write_npy(&dir.join(THENAR_PINCH), &[n, 6], &data).unwrap();
}

#[test]
fn nan_strain_is_non_finite_naming_file_and_tet() {
    let e = corrupted("nan", |d| write_thenar_row(d, 7, [1.0, f32::NAN, 1.0, 0.0, 0.0, 0.0]));
    assert!(
        matches!(&e, AssetError::NonFinite { path, item, index: 7 } if path.ends_with(THENAR_PINCH) && item.contains("strain")),
        "{e}"
    );
}

#[test]
fn indefinite_strain_is_not_spd_naming_file_and_tet() {
    let e = corrupted("not-spd", |d| write_thenar_row(d, 3, [1.0, 1.0, 1.0, 2.0, 0.0, 0.0]));
    match &e {
        AssetError::NotSpd {
            path,
            index: 3,
            min_eigenvalue,
            ..
        } => {
            assert!(path.ends_with(THENAR_PINCH));
            assert!((min_eigenvalue + 1.0).abs() < 1e-6, "{min_eigenvalue}");
        }
        other => panic!("{other}"),
    }
    // a zero eigenvalue is not positive definite either
    let e = corrupted("singular", |d| write_thenar_row(d, 0, [1.0, 1.0, 0.0, 0.0, 0.0, 0.0]));
    assert!(matches!(&e, AssetError::NotSpd { index: 0, .. }), "{e}");
}

#[test]
fn strain_file_of_the_wrong_shape_dtype_or_length_is_an_npy_error() {
    let n = thenar_tets();
    let e = corrupted("columns", |d| {
        write_npy(&d.join(THENAR_PINCH), &[n, 5], &vec![1f32; n * 5]).unwrap()
    });
    assert!(
        matches!(&e, AssetError::Npy { path, problem } if path.ends_with(THENAR_PINCH) && problem.contains("shape")),
        "{e}"
    );
    let e = corrupted("rows", |d| {
        write_npy(&d.join(THENAR_PINCH), &[n - 1, 6], &vec![1f32; (n - 1) * 6]).unwrap()
    });
    assert!(
        matches!(&e, AssetError::Npy { problem, .. } if problem.contains("rows") && problem.contains(&n.to_string())),
        "{e}"
    );
    let e = corrupted("dtype", |d| {
        write_npy(&d.join(THENAR_PINCH), &[n, 6], &vec![1f64; n * 6]).unwrap()
    });
    assert!(
        matches!(&e, AssetError::Npy { problem, .. } if problem.contains("float32") || problem.contains("<f4")),
        "{e}"
    );
    let e = corrupted("file-missing", |d| std::fs::remove_file(d.join(THENAR_PINCH)).unwrap());
    assert!(
        matches!(&e, AssetError::Io { path, .. } if path.ends_with(THENAR_PINCH)),
        "{e}"
    );
}

#[test]
fn unknown_or_missing_pose_and_unknown_or_repeated_organ_are_named() {
    let e = corrupted("unknown-pose", |d| {
        edit_json(d, |ps| ps["strains"][0]["fields"][1]["pose"] = "karate_chop".into())
    });
    assert!(
        matches!(&e, AssetError::Invalid { item, problem, .. }
        if item.contains("pose_space.strains[0]") && problem.contains("unknown example pose 'karate_chop'")),
        "{e}"
    );
    let e = corrupted("missing-pose", |d| {
        edit_json(d, |ps| {
            ps["strains"][2]["fields"].as_array_mut().unwrap().remove(4);
        })
    });
    assert!(
        matches!(&e, AssetError::Missing { item, .. } if item.contains("pose_space.strains[2]") && item.contains("'pinch'")),
        "{e}"
    );
    let e = corrupted("unknown-organ", |d| {
        edit_json(d, |ps| ps["strains"][1]["organ"] = "biceps".into())
    });
    assert!(
        matches!(&e, AssetError::Invalid { item, problem, .. } if item.contains("strains[1]") && problem.contains("unknown organ 'biceps'")),
        "{e}"
    );
    let e = corrupted("repeated-organ", |d| {
        edit_json(d, |ps| ps["strains"][1]["organ"] = "thenar".into())
    });
    assert!(
        matches!(&e, AssetError::Invalid { problem, .. } if problem.contains("twice")),
        "{e}"
    );
    let e = corrupted("repeated-pose", |d| {
        edit_json(d, |ps| ps["strains"][0]["fields"][1]["pose"] = "neutral".into())
    });
    assert!(
        matches!(&e, AssetError::Invalid { problem, .. } if problem.contains("'neutral' listed twice")),
        "{e}"
    );
}

#[test]
fn bad_example_poses_are_named() {
    let e = corrupted("unknown-joint", |d| {
        edit_json(d, |ps| {
            let angles = ps["example_poses"][3]["angles"].as_object_mut().unwrap();
            let v = angles.remove("index_pip_flexion").unwrap();
            angles.insert("index_pop_flexion".into(), v);
        })
    });
    assert!(
        matches!(&e, AssetError::Invalid { item, problem, .. }
        if item.contains("example_poses[3] (thumb_opposition)") && problem.contains("unknown joint 'index_pop_flexion'")),
        "{e}"
    );
    let e = corrupted("missing-joint", |d| {
        edit_json(d, |ps| {
            ps["example_poses"][1]["angles"]
                .as_object_mut()
                .unwrap()
                .remove("ring_dip_flexion");
        })
    });
    assert!(
        matches!(&e, AssetError::Missing { item, .. } if item.contains("(fist)") && item.contains("ring_dip_flexion")),
        "{e}"
    );
    let e = corrupted("out-of-limits", |d| {
        edit_json(d, |ps| {
            ps["example_poses"][1]["angles"]["index_mcp_flexion"] = 3.0.into()
        })
    });
    assert!(
        matches!(&e, AssetError::Invalid { problem, .. } if problem.contains("outside its limits")),
        "{e}"
    );
    let e = corrupted("duplicate-name", |d| {
        edit_json(d, |ps| ps["example_poses"][2]["name"] = "fist".into())
    });
    assert!(
        matches!(&e, AssetError::Invalid { item, problem, .. } if item.contains("example_poses[2]") && problem.contains("duplicate")),
        "{e}"
    );
    let e = corrupted("no-poses", |d| {
        edit_json(d, |ps| ps["example_poses"] = serde_json::json!([]))
    });
    assert!(
        matches!(&e, AssetError::Invalid { item, .. } if item == "pose_space.example_poses"),
        "{e}"
    );
}

#[test]
fn bad_section_fields_and_versions_are_named() {
    let e = corrupted("source", |d| edit_json(d, |ps| ps["source"] = "guessed".into()));
    assert!(
        matches!(&e, AssetError::Invalid { item, problem, .. } if item == "pose_space.source" && problem.contains("guessed")),
        "{e}"
    );
    let e = corrupted("dtype-name", |d| {
        edit_json(d, |ps| ps["strain_dtype"] = "float16".into())
    });
    assert!(
        matches!(&e, AssetError::Invalid { item, .. } if item == "pose_space.strain_dtype"),
        "{e}"
    );
    let e = corrupted("unlisted", |d| edit_json(d, |ps| ps["unlisted_organs"] = "zero".into()));
    assert!(
        matches!(&e, AssetError::Invalid { item, .. } if item == "pose_space.unlisted_organs"),
        "{e}"
    );
    let e = {
        let dir = temp("v1-with-pose-space");
        without_version_3_parts(&model().0).save(&dir).unwrap();
        edit_manifest(&dir, "\"version\": 3", "\"version\": 1");
        let e = HandModel::load(&dir).expect_err("a version-1 manifest with a pose space");
        std::fs::remove_dir_all(&dir).ok();
        e
    };
    assert!(
        matches!(&e, AssetError::Invalid { item, problem, .. } if item == "pose_space" && problem.contains("version 2")),
        "{e}"
    );
    let e = corrupted("v4", |d| edit_manifest(d, "\"version\": 3", "\"version\": 4"));
    assert!(
        matches!(&e, AssetError::Version { found, supported, .. } if found == "4" && supported == "1, 2, 3"),
        "{e}"
    );
}

// ---- the whole hand's pose space ----

fn pose_space(blend: Blend) -> HandPoseSpace {
    let settings = HandPoseSpaceSettings {
        interpolation: InterpolationSettings {
            blend,
            ..Default::default()
        },
        ..Default::default()
    };
    HandPoseSpace::new(&model().0, &settings).expect("pose space")
}

#[test]
fn hand_pose_space_is_exact_at_the_example_poses() {
    let (m, gt) = model();
    for blend in [Blend::LogEuclidean, Blend::Linear] {
        let space = pose_space(blend);
        assert_eq!(space.n_tets(), m.n_tets());
        let mut out = vec![PlasticStrain::IDENTITY; space.n_tets()];
        for e in example_poses() {
            let report = space.strains(&e.pose, &mut out).unwrap();
            assert_eq!(report.clamped_tets, 0);
            let d = max_diff(&out, &gt.body_strains(&e.pose));
            assert!(d < 1e-6, "{blend:?} at {}: {d:e}", e.name);
        }
    }
}

#[test]
fn hand_pose_space_is_spd_everywhere_and_beats_the_identity_at_held_out_poses() {
    let (_, gt) = model();
    let space = pose_space(Blend::LogEuclidean);
    let mut out = vec![PlasticStrain::IDENTITY; space.n_tets()];
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let poses: Vec<Pose> = validation_poses()
        .into_iter()
        .map(|p| p.pose)
        .chain((0..8).map(|_| random_pose(&mut rng, 0.5)))
        .collect();
    for pose in &poses {
        let report = space.strains(pose, &mut out).unwrap();
        assert!(out.iter().all(PlasticStrain::is_spd));
        assert!(report.max_eigenvalue_ratio < 2.0, "{report:?}");
    }
    // interpolation carries information: at the held-out poses it is closer to
    // the ground truth than the neutral (identity) strains are
    let identity = vec![PlasticStrain::IDENTITY; space.n_tets()];
    for v in validation_poses() {
        space.strains(&v.pose, &mut out).unwrap();
        let truth = gt.body_strains(&v.pose);
        let (err, base) = (max_diff(&out, &truth), max_diff(&identity, &truth));
        assert!(
            err < base,
            "{}: interpolation error {err:.3} vs identity {base:.3}",
            v.name
        );
    }
    // wrong buffer length is a typed error
    let mut short = vec![PlasticStrain::IDENTITY; 3];
    assert!(matches!(
        space.strains(&Pose::default(), &mut short),
        Err(PoseSpaceError::LengthMismatch { .. })
    ));
}

#[test]
fn hand_pose_space_needs_pose_space_assets() {
    let mut plain = model().0.clone();
    plain.pose_space = None;
    assert!(matches!(
        HandPoseSpace::new(&plain, &HandPoseSpaceSettings::default()),
        Err(PoseSpaceError::NoExamples)
    ));
}

// ---- synthetic scans ----

#[test]
fn a_scan_moves_the_surfaces_with_the_pose_and_keeps_their_topology() {
    use handsim::groundtruth::{ScanSettings, rest_surfaces, simulate_scan};
    let (m, gt) = model();
    let pose = validation_poses().into_iter().find(|p| p.name == "relaxed").unwrap();
    let settings = ScanSettings {
        frames: 2,
        ..Default::default()
    };
    let (organs, report) = simulate_scan(m, gt, &pose, &settings).unwrap();
    assert!(report.converged, "{report:?}");
    let rest = rest_surfaces(m);
    assert_eq!(organs.len(), m.organs.len());
    for (o, r) in organs.iter().zip(&rest) {
        assert_eq!(o.name, r.name);
        assert_eq!(o.surface.triangles, r.surface.triangles);
        assert!(o.surface.vertices.iter().all(|v| v.iter().all(|c| c.is_finite())));
    }
    let moved = |name: &str| {
        let i = m.organs.iter().position(|o| o.name == name).unwrap();
        organs[i]
            .surface
            .vertices
            .iter()
            .zip(&rest[i].surface.vertices)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max)
    };
    // fingers flexed 20-30°: the fingertip skin moves by centimetres, the
    // lumbricals (spanning the flexed MCPs) by millimetres
    assert!(moved("skin") > 0.01, "skin moved {:.4} m", moved("skin"));
    assert!(
        moved("lumbrical_2") > 1e-3,
        "lumbrical moved {:.4} m",
        moved("lumbrical_2")
    );
}
