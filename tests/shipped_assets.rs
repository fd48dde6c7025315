//! The committed `assets/hand` is the procedural hand that `handsim generate
//! --lod 0` writes, with the per-pose strains that `handsim fit assets/hand`
//! fitted to the level-1 scans: everything but the strain fields must match
//! the generator (a change to the procedural hand that forgets to regenerate
//! and refit it fails here), and the strain fields must be the fitted ones
//! of this mesh and these example poses (`fit_report.json` says for which).

use std::path::Path;

use handsim::fit::{FitReport, model_fingerprint};
use handsim::model::{HandModel, StrainOrigin, read_json};

#[test]
fn shipped_hand_matches_the_generator() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hand");
    let shipped = HandModel::load(&dir).unwrap_or_else(|e| panic!("loading {}: {e}", dir.display()));
    let generated = handsim::groundtruth::shipped_model(0).unwrap();
    assert_eq!(shipped.level_of_detail, 0);
    assert_eq!(shipped.skeleton, generated.skeleton);
    assert_eq!(shipped.organs.len(), generated.organs.len());
    for (s, g) in shipped.organs.iter().zip(&generated.organs) {
        assert_eq!(s.name, g.name);
        assert_eq!(
            s.mesh.tets, g.mesh.tets,
            "{}: tets differ: run `handsim generate --lod 0` and `handsim fit assets/hand`",
            s.name
        );
        assert_eq!(
            s.mesh.vertices, g.mesh.vertices,
            "{}: vertices differ: run `handsim generate --lod 0` and `handsim fit assets/hand`",
            s.name
        );
        assert_eq!(s.surface, g.surface, "{}", s.name);
        assert_eq!(
            s.fibers, g.fibers,
            "{}: fibers differ: run `handsim generate --lod 0` and `handsim fit assets/hand`",
            s.name
        );
    }
    // it ships the per-pose strains the runtime interpolates: the generator's
    // example poses and organs, every field fitted (loading validated them)
    let pose_space = shipped
        .pose_space
        .as_ref()
        .expect("assets/hand has a pose-space section");
    let expected = generated.pose_space.as_ref().unwrap();
    assert_eq!(pose_space.examples, expected.examples);
    for (o, organ) in shipped.organs.iter().enumerate() {
        assert_eq!(
            pose_space.strains[o].is_some(),
            expected.strains[o].is_some(),
            "{}",
            organ.name
        );
        for k in 0..pose_space.examples.len() {
            if pose_space.strains[o].is_some() {
                assert_eq!(
                    pose_space.field_origin(o, k),
                    StrainOrigin::Fitted,
                    "{} at {}: not fitted: run `handsim fit assets/hand`",
                    organ.name,
                    pose_space.examples[k].name
                );
            }
        }
    }
    assert_eq!(pose_space.origin, StrainOrigin::Fitted);
    // the fit report: made for this mesh and these poses, every job fitted
    let report: FitReport = read_json(&dir.join("fit_report.json")).unwrap();
    assert_eq!(
        report.model,
        model_fingerprint(&shipped, &pose_space.examples),
        "fit_report.json was made for another model: run `handsim fit assets/hand`"
    );
    assert!(report.failed.is_empty(), "{:?}", report.failed);
    let stored = expected.strains.iter().filter(|s| s.is_some()).count() * expected.examples.len();
    assert_eq!(report.summary.fields, stored);
    // a job's field is stored at every pose of its node
    for job in &report.jobs {
        let o = shipped.organs.iter().position(|x| x.name == job.organ).unwrap();
        let fields = pose_space.strains[o].as_ref().unwrap();
        let k = |p: &str| pose_space.examples.iter().position(|e| e.name == p).unwrap();
        for p in &job.poses[1..] {
            assert_eq!(fields[k(p)], fields[k(&job.poses[0])], "{} at {p}", job.organ);
        }
    }
    // what the fit reached (README): under 0.3 mm mean over the fields
    assert!(
        report.summary.after_mean_mm < 0.3,
        "{} mm",
        report.summary.after_mean_mm
    );
    // the shipped folder stays small (under 10 MB), without the scans
    // `handsim fit` caches in assets/hand/scans (ignored by git)
    let bytes: u64 = walk(&dir);
    assert!(bytes < 10 << 20, "assets/hand is {bytes} bytes");
}

fn walk(dir: &Path) -> u64 {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            let m = e.metadata().unwrap();
            if m.is_dir() {
                if e.file_name() == "scans" { 0 } else { walk(&e.path()) }
            } else {
                m.len()
            }
        })
        .sum()
}

/// The shipped hand's drawn skin is whole at rest: one closed, outward
/// 2-manifold without holes, self-intersections or more than 0.1 % folded
/// triangles, and no bone, muscle or tendon vertex more than 0.2 mm outside.
#[test]
fn shipped_skin_is_whole_and_holds_the_anatomy_at_rest() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hand");
    let model = HandModel::load(&dir).unwrap_or_else(|e| panic!("loading {}: {e}", dir.display()));
    let skin = handsim::model::skin_check::SkinReport::of(&model).expect("the hand has an envelope");
    assert!(skin.topology.is_closed_manifold(), "{skin}");
    assert_eq!((skin.topology.holes, skin.intersecting), (0, 0), "{skin}");
    assert!(skin.is_whole(), "{skin}");
    // it encloses the hand: a positive volume about that of the tissue and bones
    let s = model.organs[0].display_surface(&model.organs[0].mesh.vertices);
    let volume = handsim::fem::topology::enclosed_volume(&s.vertices, &s.triangles);
    let tissue = model.organs[0].mesh.total_volume();
    assert!(
        volume > 0.0 && (volume / tissue - 1.0).abs() < 0.1,
        "skin encloses {volume} m³, the envelope's tets {tissue} m³"
    );
}
