//! `handsim fit`: the job list and its shards, the
//! scan folders it reads, the merge of shard outputs (equal to an unsharded
//! run, and a typed error for every way shard outputs can be wrong), and the
//! fitted model it writes (manifest says fitted, loads and validates).
//!
//! To stay fast the fitting tests use a small level-0 model whose pose space
//! has one example pose (neutral) and strains for two small muscles only,
//! and a level-1 scan of the neutral pose (the reference simulation does not
//! move there, so it takes a second): the fits still have work to do, as the
//! level-0 meshes of those muscles differ from the level-1 ones.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use handsim::fit::{FitJobError, FitPlan, FitReport, MergeError, Shard, read_shards};
use handsim::groundtruth::{ScanFolder, ScanReport, ScannedOrgan};
use handsim::model::{HandModel, StrainOrigin, TriSurface};
use handsim::skeleton::{NamedPose, Pose};
use nalgebra::Vector3;

/// The two muscles the fitting tests fit (360 and 333 tets at level 0; both
/// meshes differ from the level-1 ones, so there is something to fit at neutral).
const MUSCLES: [&str; 2] = ["adductor_pollicis", "dorsal_interosseous_1"];

fn handsim(args: &[&dyn AsRef<std::ffi::OsStr>]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_handsim"))
        .args(args.iter().map(|a| a.as_ref()))
        .output()
        .unwrap()
}

fn ok(out: Output) -> String {
    let text = format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "{text}");
    text
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("handsim-fit-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Folders made once for the fitting tests.
struct Fixture {
    /// The small model.
    model: PathBuf,
    /// Its neutral scan at level 1.
    scans: PathBuf,
    /// An unsharded fit of both muscles (written to another folder).
    whole: PathBuf,
    /// The outputs of shards 0/2 and 1/2 (one job each).
    parts: PathBuf,
    /// Their merge.
    merged: PathBuf,
    /// The unsharded fit with scans simulated by `handsim fit` itself.
    simulated: PathBuf,
}

fn fixture() -> &'static Fixture {
    static FIXTURE: OnceLock<Fixture> = OnceLock::new();
    FIXTURE.get_or_init(|| {
        let root = temp("fixture");
        let model = root.join("model");
        let mut hand = handsim::groundtruth::shipped_model(0).unwrap();
        let ps = hand.pose_space.as_mut().unwrap();
        ps.examples.truncate(1); // neutral
        for (o, organ) in hand.organs.iter().enumerate() {
            if MUSCLES.contains(&organ.name.as_str()) {
                ps.strains[o].as_mut().unwrap().truncate(1);
                ps.field_origins[o].as_mut().unwrap().truncate(1);
            } else {
                ps.strains[o] = None;
                ps.field_origins[o] = None;
            }
        }
        hand.save(&model).unwrap();
        let scans = root.join("scans");
        ok(handsim(&[
            &"scans", &"--lod", &"1", &"--only", &"neutral", &"--out", &scans,
        ]));
        let select: Vec<&dyn AsRef<std::ffi::OsStr>> =
            vec![&"--scans", &scans, &"--organ", &MUSCLES[0], &"--organ", &MUSCLES[1]];
        let whole = root.join("whole");
        let mut args: Vec<&dyn AsRef<std::ffi::OsStr>> = vec![&"fit", &model, &"--out", &whole];
        args.extend(select.iter().copied());
        ok(handsim(&args));
        let parts = root.join("parts");
        for shard in ["0/2", "1/2"] {
            // on one thread each: the results do not depend on the thread count
            let mut args: Vec<&dyn AsRef<std::ffi::OsStr>> = vec![
                &"fit",
                &model,
                &"--shard",
                &shard,
                &"--partial-out",
                &parts,
                &"--threads",
                &"1",
            ];
            args.extend(select.iter().copied());
            ok(handsim(&args));
        }
        let merged = root.join("merged");
        ok(handsim(&[&"fit", &model, &"--merge", &parts, &"--out", &merged]));
        // the same fit, simulating its own scan of the neutral pose
        let simulated = root.join("simulated");
        let cache = root.join("cache");
        ok(handsim(&[
            &"fit",
            &model,
            &"--organ",
            &MUSCLES[0],
            &"--organ",
            &MUSCLES[1],
            &"--scan-cache",
            &cache,
            &"--out",
            &simulated,
        ]));
        Fixture {
            model,
            scans,
            whole,
            parts,
            merged,
            simulated,
        }
    })
}

#[test]
fn shards_partition_the_jobs() {
    let model = handsim::procedural::generate_hand(0).unwrap();
    let plan = FitPlan::new(&model, &[], &[]).unwrap();
    // 14 muscles x 10 example poses, each (muscle, pose) in one job: a job
    // holds the poses that the muscle's pose space cannot tell apart
    assert_eq!(FitPlan::fields_of(&plan.jobs), 140);
    let mut fields: Vec<(usize, usize)> = plan
        .jobs
        .iter()
        .flat_map(|j| j.poses.iter().map(move |&p| (j.organ, p)))
        .collect();
    fields.sort_unstable();
    fields.dedup();
    assert_eq!(fields.len(), 140);
    assert!(plan.jobs.len() < 140, "{} jobs: no pose shares a node", plan.jobs.len());
    // pose-major
    assert_eq!(plan.jobs[0].pose_names[0], "neutral");
    assert!(
        plan.jobs
            .windows(2)
            .all(|w| (w[0].pose(), w[0].organ) < (w[1].pose(), w[1].organ))
    );
    assert_eq!(plan.left_at_identity.len(), 11, "the envelope and the 10 tendon groups");
    for n in [1, 2, 3, 7, 8, 14, 139, 140, 200] {
        let mut union = Vec::new();
        for i in 0..n {
            let jobs = plan.shard(Shard::new(i, n).unwrap());
            let expected = plan.jobs.len() / n;
            assert!(
                jobs.len() == expected || jobs.len() == expected + 1,
                "{i}/{n}: {} jobs",
                jobs.len()
            );
            union.extend_from_slice(jobs);
        }
        // disjoint and complete, in order
        assert_eq!(union, plan.jobs, "{n} shards");
    }
    // the last of 8 shards needs few poses
    assert!(plan.poses_of(plan.shard(Shard::new(7, 8).unwrap())).len() <= 3);
    // parsing
    assert_eq!("2/8".parse::<Shard>().unwrap(), Shard::new(2, 8).unwrap());
    for bad in ["8/8", "0/0", "a/2", "3", "-1/2"] {
        assert!(matches!(bad.parse::<Shard>(), Err(FitJobError::BadShard(_))), "{bad}");
    }
    // selections
    let sel = FitPlan::new(&model, &["thenar".into()], &["fist".into(), "pinch".into()]).unwrap();
    assert_eq!(sel.jobs.len(), 2);
    // a pose brings its node: the thenar does not see the fingers' hook
    let hook = FitPlan::new(&model, &["thenar".into()], &["hook".into()]).unwrap();
    assert_eq!(hook.jobs.len(), 1);
    assert_eq!(hook.jobs[0].pose_names, ["neutral", "hook"]);
    assert!(matches!(
        FitPlan::new(&model, &["nope".into()], &[]),
        Err(FitJobError::UnknownOrgan { .. })
    ));
    assert!(matches!(
        FitPlan::new(&model, &["skin".into()], &[]),
        Err(FitJobError::NotFitted { .. })
    ));
    assert!(matches!(
        FitPlan::new(&model, &[], &["nope".into()]),
        Err(FitJobError::UnknownPose { .. })
    ));
}

#[test]
fn scan_folders_round_trip() {
    let dir = temp("scan-folder");
    let square = |z: f64| TriSurface {
        vertices: vec![
            Vector3::new(0.0, 0.0, z),
            Vector3::new(1.0, 0.0, z),
            Vector3::new(0.0, 1.0, z),
            Vector3::new(1.0, 1.0, z),
        ],
        triangles: vec![[0, 1, 2], [1, 3, 2]],
    };
    let organs = |z: f64| {
        vec![
            ScannedOrgan {
                name: "a".into(),
                surface: square(z),
            },
            ScannedOrgan {
                name: "b".into(),
                surface: square(2.0 * z),
            },
        ]
    };
    let mut folder = ScanFolder::create(&dir, 1, 4, &organs(0.0), false).unwrap();
    let pose = NamedPose::new("fist", Pose::fist());
    let report = ScanReport {
        pose: "fist".into(),
        newton_iterations: 3,
        converged: true,
        residual_inf: 0.0,
        inverted_tets: 0,
        seconds: 0.1,
    };
    folder.add("example", &pose, &organs(0.5), &report).unwrap();
    let back = ScanFolder::load(&dir).unwrap();
    assert_eq!(back.pose_names(), ["fist"]);
    let (p, o) = back.read_pose("fist").unwrap();
    assert_eq!(p, pose);
    assert_eq!(o[1].surface, square(1.0));
    assert!(back.read_pose("pinch").is_err());
    // reopening as a cache keeps the poses; another level is refused
    assert_eq!(
        ScanFolder::open_or_create(&dir, 1, 4, &organs(0.0))
            .unwrap()
            .pose_names(),
        ["fist"]
    );
    assert!(ScanFolder::open_or_create(&dir, 2, 4, &organs(0.0)).is_err());
    // ...and so are scans of another hand: an organ moved at rest, or remeshed
    let err = ScanFolder::open_or_create(&dir, 1, 4, &organs(1e-4))
        .unwrap_err()
        .to_string();
    assert!(err.contains("another hand") && err.contains("'a'"), "{err}");
    let mut remeshed = organs(0.0);
    remeshed[1].surface.vertices.push(Vector3::new(0.0, 0.0, 1.0));
    let err = ScanFolder::open_or_create(&dir, 1, 4, &remeshed)
        .unwrap_err()
        .to_string();
    assert!(err.contains("another hand") && err.contains("'b'"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The strain files of `organ` in the model folder `dir`, as bytes.
fn strain_bytes(dir: &Path, organ: &str) -> Vec<u8> {
    std::fs::read(dir.join(format!("pose_space/{organ}/neutral.npy"))).unwrap()
}

#[test]
fn merged_shards_equal_an_unsharded_run_and_scans_simulated_alike() {
    let f = fixture();
    for organ in MUSCLES {
        assert_eq!(
            strain_bytes(&f.whole, organ),
            strain_bytes(&f.merged, organ),
            "{organ}: merged shards differ from the unsharded run"
        );
        assert_eq!(
            strain_bytes(&f.whole, organ),
            strain_bytes(&f.simulated, organ),
            "{organ}: the fit to its own simulated scans differs from the fit to `handsim scans`' folder"
        );
        assert_ne!(
            strain_bytes(&f.model, organ),
            strain_bytes(&f.whole, organ),
            "{organ}: the fit changed nothing"
        );
    }
    let report = |dir: &Path| -> FitReport {
        serde_json::from_str(&std::fs::read_to_string(dir.join("fit_report.json")).unwrap()).unwrap()
    };
    let (whole, merged) = (report(&f.whole), report(&f.merged));
    assert_eq!(merged.shards, 2);
    assert_eq!(whole.jobs.len(), 2);
    for (a, b) in whole.jobs.iter().zip(&merged.jobs) {
        assert_eq!((a.after, a.steps), (b.after, b.steps));
    }
}

#[test]
fn the_fitted_manifest_says_fitted_and_loads() {
    let f = fixture();
    for dir in [&f.whole, &f.merged] {
        let model = HandModel::load(dir).unwrap();
        let ps = model.pose_space.as_ref().unwrap();
        // every stored field was fitted, so the section says so
        assert_eq!(ps.origin, StrainOrigin::Fitted);
        let manifest = std::fs::read_to_string(dir.join("manifest.json")).unwrap();
        assert!(manifest.contains(r#""source": "fitted""#), "{manifest}");
        let report: FitReport =
            serde_json::from_str(&std::fs::read_to_string(dir.join("fit_report.json")).unwrap()).unwrap();
        assert!(report.failed.is_empty());
        for job in &report.jobs {
            assert!(
                job.start == "eq2" || job.start.starts_with("identity (closer"),
                "{}",
                job.start
            );
            assert!(
                job.after.mean_mm() < job.before.mean_mm(),
                "{}: {} -> {} mm",
                job.organ,
                job.before.mean_mm(),
                job.after.mean_mm()
            );
        }
        ok(handsim(&[&"check", dir]));
    }
    // everything but the pose space is left byte for byte (a whole save would
    // round the materials' Young's moduli and Poisson ratios anew)
    for file in [
        "bones/carpus.obj",
        "organs/thenar/vertices.npy",
        "organs/thenar/tets.npy",
    ] {
        assert_eq!(
            std::fs::read(f.model.join(file)).unwrap(),
            std::fs::read(f.whole.join(file)).unwrap(),
            "{file}"
        );
    }
    let without_pose_space = |dir: &Path| {
        let mut m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
        m.as_object_mut().unwrap().remove("pose_space");
        m
    };
    assert_eq!(without_pose_space(&f.model), without_pose_space(&f.whole));
    assert_eq!(without_pose_space(&f.model), without_pose_space(&f.merged));
    // a partial fit marks only the fitted fields
    let partial = temp("partial");
    ok(handsim(&[
        &"fit",
        &f.model,
        &"--scans",
        &f.scans,
        &"--organ",
        &MUSCLES[0],
        &"--out",
        &partial,
    ]));
    let model = HandModel::load(&partial).unwrap();
    let ps = model.pose_space.as_ref().unwrap();
    let o = |name: &str| model.organs.iter().position(|x| x.name == name).unwrap();
    assert_eq!(ps.origin, StrainOrigin::GroundTruthTransfer);
    assert_eq!(ps.field_origin(o(MUSCLES[0]), 0), StrainOrigin::Fitted);
    assert_eq!(ps.field_origin(o(MUSCLES[1]), 0), StrainOrigin::GroundTruthTransfer);
    std::fs::remove_dir_all(&partial).ok();
}

/// A copy of the shard outputs to break.
fn broken_copy(name: &str) -> PathBuf {
    let dir = temp(name);
    let src = &fixture().parts;
    copy_dir(src, &dir);
    dir
}

fn copy_dir(src: &Path, dst: &Path) {
    std::fs::create_dir_all(dst).unwrap();
    for e in std::fs::read_dir(src).unwrap() {
        let e = e.unwrap();
        let to = dst.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &to);
        } else {
            std::fs::copy(e.path(), to).unwrap();
        }
    }
}

fn edit_json(path: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    edit(&mut v);
    std::fs::write(path, serde_json::to_string_pretty(&v).unwrap()).unwrap();
}

#[test]
fn merge_errors_are_typed() {
    let f = fixture();
    let model = HandModel::load(&f.model).unwrap();
    assert!(read_shards(&model, std::slice::from_ref(&f.parts)).is_ok());
    // a missing shard
    let dir = broken_copy("missing-shard");
    std::fs::remove_file(dir.join("shard-1-of-2.json")).unwrap();
    match read_shards(&model, std::slice::from_ref(&dir)) {
        Err(MergeError::MissingShard { index: 1, count: 2 }) => {}
        other => panic!("{other:?}"),
    }
    // no shard at all
    let empty = temp("no-shard");
    assert!(matches!(
        read_shards(&model, std::slice::from_ref(&empty)),
        Err(MergeError::NoShards { .. })
    ));
    // the same shard twice (the folder merged with its copy)
    let copy = broken_copy("copy");
    assert!(matches!(
        read_shards(&model, &[f.parts.clone(), copy.clone()]),
        Err(MergeError::DuplicateShard { index: 0, .. })
    ));
    // a job in two shards
    let dup = broken_copy("duplicate-job");
    let first_job =
        serde_json::from_str::<serde_json::Value>(&std::fs::read_to_string(dup.join("shard-0-of-2.json")).unwrap())
            .unwrap()["jobs"][0]
            .clone();
    edit_json(&dup.join("shard-1-of-2.json"), |v| {
        v["jobs"].as_array_mut().unwrap().push(first_job)
    });
    match read_shards(&model, std::slice::from_ref(&dup)) {
        Err(MergeError::DuplicateJob { job, .. }) => assert!(job.contains(MUSCLES[0]), "{job}"),
        other => panic!("{other:?}"),
    }
    // another model
    let mut other = model.clone();
    other.organs[0].mesh.vertices[0].x += 1e-6;
    match read_shards(&other, std::slice::from_ref(&f.parts)) {
        Err(MergeError::WrongModel { file, .. }) => assert!(file.ends_with("shard-0-of-2.json"), "{file:?}"),
        other => panic!("{other:?}"),
    }
    // shards run with other settings
    let settings = broken_copy("settings");
    edit_json(&settings.join("shard-1-of-2.json"), |v| v["settings"] = "other".into());
    assert!(matches!(
        read_shards(&model, std::slice::from_ref(&settings)),
        Err(MergeError::Inconsistent { .. })
    ));
    // a job's strain file lost
    let lost = broken_copy("lost-job");
    let npy = lost.join(format!("{}/neutral.npy", MUSCLES[1]));
    std::fs::remove_file(&npy).unwrap();
    match read_shards(&model, std::slice::from_ref(&lost)) {
        Err(MergeError::MissingJob { file, .. }) => assert_eq!(file, npy),
        other => panic!("{other:?}"),
    }
    // a strain file with the wrong number of rows names the file
    let rows = broken_copy("rows");
    let npy = rows.join(format!("{}/neutral.npy", MUSCLES[0]));
    handsim::model::write_npy(&npy, &[1, 6], &[1f32, 1.0, 1.0, 0.0, 0.0, 0.0]).unwrap();
    match read_shards(&model, std::slice::from_ref(&rows)) {
        Err(MergeError::Asset(e)) => assert_eq!(e.path(), npy),
        other => panic!("{other:?}"),
    }
    // the command line reports them and fails
    let out = handsim(&[&"fit", &f.model, &"--merge", &dir, &"--out", &temp("cli-merge")]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("shard 1/2 is missing"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for d in [dir, empty, copy, dup, settings, lost, rows] {
        std::fs::remove_dir_all(d).ok();
    }
}

#[test]
fn bad_selections_fail_with_a_message() {
    let f = fixture();
    for (args, message) in [
        (vec!["--organ", "skin"], "only muscles are fitted"),
        (vec!["--pose", "nope"], "no example pose 'nope'"),
        (vec!["--shard", "2/2", "--partial-out", "x"], "bad shard"),
    ] {
        let mut a: Vec<&dyn AsRef<std::ffi::OsStr>> = vec![&"fit", &f.model, &"--scans", &f.scans];
        a.extend(args.iter().map(|s| s as &dyn AsRef<std::ffi::OsStr>));
        let out = handsim(&a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(message), "{args:?}: {err}");
    }
}
