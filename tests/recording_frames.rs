//! Frames, surfaces and the recorder without any file format: surface
//! re-indexing, the strain colour scalar (zero for rigid motions, exact for a
//! uniform stretch), outward normals, frame checks, the writer thread's order
//! and error handling, and the hand's frame builder on the level-0 hand.

mod recording_common;

use std::sync::{Arc, Mutex};

use handsim::body::{BodySettings, HandBody};
use handsim::fem::topology::boundary_faces;
use handsim::model::OrganKind;
use handsim::procedural::box_grid;
use handsim::record::{RecordError, Recorder, RecorderSettings, Sink, check_frame, organ_path};
use handsim::runtime::output::hand::HandFrameBuilder;
use handsim::runtime::output::surface::SurfaceMap;
use handsim::runtime::{Frame, SceneDescription};
use handsim::skeleton::{Pose, Skeleton};
use handsim::solver::QuasistaticProblem;
use nalgebra::{Rotation3, Vector3};

fn box_problem() -> QuasistaticProblem {
    let grid = box_grid(Vector3::new(0.02, 0.03, 0.01), [3, 4, 2]).unwrap();
    QuasistaticProblem::new(
        grid.mesh,
        handsim::fem::Material::stable_neo_hookean(1e4, 0.45).unwrap(),
    )
}

#[test]
fn surface_is_reindexed_to_surface_vertices() {
    let p = box_problem();
    let faces = boundary_faces(&p.mesh.tets);
    let map = SurfaceMap::new("box", OrganKind::Muscle, &p, 0..p.mesh.n_tets(), faces.iter().copied());
    assert_eq!(map.triangles.len(), faces.len());
    // a 3x4x2 grid of cells has 4*5*3 = 60 vertices, (3-1)*(4-1)*(2-1) = 6 of them interior
    assert_eq!(map.n_vertices(), p.mesh.n_vertices() - 6);
    let mut used = vec![false; map.n_vertices()];
    for t in &map.triangles {
        for &v in t {
            used[v as usize] = true;
        }
    }
    assert!(used.iter().all(|&u| u), "every surface vertex is on a triangle");
    for (t, f) in map.triangles.iter().zip(&faces) {
        for k in 0..3 {
            assert_eq!(
                map.vertices[t[k] as usize], f[k],
                "re-indexing keeps the triangle's vertices"
            );
        }
    }
    assert!(map.vertices.windows(2).all(|w| w[0] < w[1]));
}

#[test]
fn strain_is_zero_for_rigid_motion_and_exact_for_uniform_stretch() {
    let p = box_problem();
    let map = SurfaceMap::new(
        "box",
        OrganKind::Muscle,
        &p,
        0..p.mesh.n_tets(),
        boundary_faces(&p.mesh.tets),
    );
    let r = Rotation3::from_euler_angles(0.3, -0.7, 1.1);
    let rigid: Vec<_> = p
        .mesh
        .vertices
        .iter()
        .map(|v| r * v + Vector3::new(0.1, -0.2, 0.05))
        .collect();
    let f = map.frame(&p, &rigid, &[], Vector3::zeros());
    assert_eq!(f.strain.len(), map.n_vertices());
    let max = f.strain.iter().fold(0f32, |a, &b| a.max(b));
    assert!(max < 1e-5, "rigid motion strain {max}");
    let stretched: Vec<_> = p
        .mesh
        .vertices
        .iter()
        .map(|v| Vector3::new(v.x, 1.1 * v.y, v.z))
        .collect();
    let f = map.frame(&p, &stretched, &[], Vector3::new(0.0, 0.0, 1.0));
    for s in &f.strain {
        assert!((s - 0.1).abs() < 1e-5, "uniform 10 % stretch gives {s}");
    }
    // positions carry the display offset; normals are unit and point outward
    let centre = Vector3::new(0.01, 0.0165, 0.005 + 1.0);
    for (pos, n) in f.positions.iter().zip(&f.normals) {
        let (pos, n) = (
            handsim::math::vector3(pos.as_dvec3()),
            handsim::math::vector3(n.as_dvec3()),
        );
        assert!((n.norm() - 1.0).abs() < 1e-5);
        assert!(n.dot(&(pos - centre)) > 0.0, "normal {n:?} at {pos:?} points inward");
    }
}

#[test]
fn inverted_tets_show_as_strained() {
    let p = box_problem();
    let map = SurfaceMap::new(
        "box",
        OrganKind::Muscle,
        &p,
        0..p.mesh.n_tets(),
        boundary_faces(&p.mesh.tets),
    );
    // mirror the box: every tet inverted, singular values (1, 1, -1)
    let mirrored: Vec<_> = p.mesh.vertices.iter().map(|v| Vector3::new(-v.x, v.y, v.z)).collect();
    let f = map.frame(&p, &mirrored, &[], Vector3::zeros());
    for s in &f.strain {
        assert!(
            (s - 2.0).abs() < 1e-5,
            "a mirrored tet has strain |(-1) - 1| = 2, got {s}"
        );
    }
}

#[test]
fn frames_that_do_not_fit_the_scene_are_rejected() {
    let syn = recording_common::synthetic();
    let good = syn.frame(1);
    assert!(check_frame(&good, &syn.scene).is_ok());
    let mut f = good.clone();
    f.organs.pop();
    assert!(matches!(
        check_frame(&f, &syn.scene),
        Err(RecordError::Frame { index: 1, .. })
    ));
    let mut f = good.clone();
    f.organs[0].positions.pop();
    let err = check_frame(&f, &syn.scene).unwrap_err().to_string();
    assert!(err.contains("skin"), "{err}");
    let mut f = good.clone();
    f.bones.push(f.bones[0]);
    assert!(check_frame(&f, &syn.scene).is_err());
    let mut f = good;
    f.sim_time = f64::NAN;
    assert!(check_frame(&f, &syn.scene).is_err());
}

/// A sink that remembers what it was given and can fail on one frame.
struct Probe {
    log: Arc<Mutex<Vec<String>>>,
    fail_at: Option<u64>,
}

impl Sink for Probe {
    fn name(&self) -> &str {
        "probe"
    }
    fn begin(&mut self, scene: &SceneDescription) -> Result<(), RecordError> {
        self.log.lock().unwrap().push(format!("begin {}", scene.name));
        Ok(())
    }
    fn frame(&mut self, _: &SceneDescription, frame: &Frame) -> Result<(), RecordError> {
        if Some(frame.index) == self.fail_at {
            return Err(RecordError::Encode {
                what: "probe".into(),
                message: format!("fails at {}", frame.index),
            });
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
        self.log.lock().unwrap().push(format!("frame {}", frame.index));
        Ok(())
    }
    fn finish(&mut self) -> Result<Option<u64>, RecordError> {
        self.log.lock().unwrap().push("finish".into());
        Ok(Some(7))
    }
}

#[test]
fn recorder_writes_every_frame_in_order_on_its_thread() {
    let syn = recording_common::synthetic();
    let log = Arc::new(Mutex::new(Vec::new()));
    let sink = Probe {
        log: Arc::clone(&log),
        fail_at: None,
    };
    let mut rec = Recorder::new(syn.scene.clone(), vec![Box::new(sink)], RecorderSettings { queue: 1 });
    for i in 0..6 {
        rec.record(&syn.frame(i)).unwrap();
    }
    // a frame that does not fit is refused on the caller's thread and not sent
    let mut bad = syn.frame(6);
    bad.tendons.clear();
    assert!(rec.record(&bad).is_err());
    let summary = rec.finish().unwrap();
    assert_eq!(summary.frames, 6);
    assert_eq!(summary.sinks.len(), 1);
    assert_eq!(summary.sinks[0].bytes, Some(7));
    assert!(
        summary.sinks[0].seconds >= 0.012,
        "six 2 ms frames: {}",
        summary.sinks[0].seconds
    );
    assert!(summary.blocked_seconds <= summary.record_seconds);
    let log = log.lock().unwrap();
    let expected: Vec<String> = std::iter::once("begin handsim_test_synthetic".to_string())
        .chain((0..6).map(|i| format!("frame {i}")))
        .chain(std::iter::once("finish".to_string()))
        .collect();
    assert_eq!(*log, expected);
}

#[test]
fn a_failing_sink_stops_the_recording_and_reports_its_error() {
    let syn = recording_common::synthetic();
    let log = Arc::new(Mutex::new(Vec::new()));
    let sink = Probe {
        log: Arc::clone(&log),
        fail_at: Some(2),
    };
    let mut rec = Recorder::new(syn.scene.clone(), vec![Box::new(sink)], RecorderSettings { queue: 1 });
    let mut first_error = None;
    for i in 0..20 {
        if let Err(e) = rec.record(&syn.frame(i)) {
            first_error = Some((i, e));
            break;
        }
    }
    let (at, err) = first_error.expect("the sink error reaches the caller");
    assert!(at >= 2, "frame {at}");
    assert!(err.to_string().contains("fails at 2"), "{err}");
    // the sink was still finished, so what it wrote is closed properly
    assert_eq!(log.lock().unwrap().last().map(String::as_str), Some("finish"));
    assert!(rec.finish().is_err());
}

#[test]
fn hand_frames_describe_the_level0_hand() {
    let model = handsim::procedural::generate_hand(0).unwrap();
    let (body, state) = HandBody::new(&model, &BodySettings::default()).unwrap();
    let builder = HandFrameBuilder::new(&model, &body, &state.problem);
    let scene = builder.scene();
    assert_eq!(scene.bones.len(), model.skeleton.bones.len());
    assert_eq!(scene.organs.len(), model.organs.len());
    let n_tendons = model.organs.iter().filter(|o| o.kind == OrganKind::Tendon).count();
    assert_eq!(n_tendons, 10);
    assert_eq!(scene.tendons.len(), n_tendons);
    assert_eq!(scene.metadata.get("level_of_detail").map(String::as_str), Some("0"));
    let paths: Vec<String> = (0..scene.organs.len()).map(|i| organ_path(scene, i)).collect();
    assert_eq!(paths.iter().filter(|p| *p == "skin").count(), 1);
    assert!(paths.iter().any(|p| p.starts_with("muscles/")));
    assert!(paths.iter().any(|p| p.starts_with("tendons/")));

    let mut skeleton = Skeleton::new(model.skeleton.clone());
    let x = state.problem.mesh.vertices.clone();
    let frame = builder.frame(skeleton.transforms(), &state.problem, &x);
    check_frame(&frame, scene).unwrap();
    let max = frame.organs.iter().flat_map(|o| &o.strain).fold(0f32, |a, &b| a.max(b));
    assert!(max < 1e-6, "rest pose strain {max}");
    for line in &frame.tendons {
        assert!(line.len() >= 10, "a tendon centreline has {} points", line.len());
        let length: f32 = line.windows(2).map(|w| w[1].distance(w[0])).sum();
        assert!(length > 0.05 && length < 0.4, "centreline length {length} m");
    }
    // fiber arrows on every muscle, 3 mm long at rest, in the muscle's direction
    let n_muscles = model.organs.iter().filter(|o| o.kind == OrganKind::Muscle).count();
    assert_eq!(scene.fibers.len(), n_muscles);
    for (name, arrows) in scene.fibers.iter().zip(&frame.fibers) {
        assert!(arrows.vectors.len() >= 5, "{name}: {} arrows", arrows.vectors.len());
        for v in &arrows.vectors {
            let length = v.length();
            assert!((length - 3e-3).abs() < 1e-6, "{name}: rest arrow {length} m");
        }
    }
    // the bone transforms are the skeleton's, so a posed frame carries the pose
    skeleton.set_pose(&Pose::fist());
    let posed = builder.frame(skeleton.transforms(), &state.problem, &x);
    let transforms: Vec<_> = skeleton.transforms().iter().map(handsim::math::daffine3).collect();
    assert_eq!(posed.bones, transforms);
    assert_ne!(posed.bones, frame.bones);
}

#[test]
fn file_sinks_follow_the_cargo_features() {
    let dir = std::env::temp_dir().join(format!("handsim-file-sinks-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (rrd, mcap) = (dir.join("a.rrd"), dir.join("a.mcap"));
    let rerun = handsim::record::file_sinks(Some(&rrd), None);
    let mcap_only = handsim::record::file_sinks(None, Some(&mcap));
    assert_eq!(rerun.is_ok(), cfg!(feature = "rerun"));
    assert_eq!(mcap_only.is_ok(), cfg!(feature = "mcap"));
    if let Err(e) = &rerun {
        assert!(
            matches!(e, RecordError::FeatureDisabled { feature: "rerun", .. }),
            "{e}"
        );
    }
    if let Err(e) = &mcap_only {
        assert!(matches!(e, RecordError::FeatureDisabled { feature: "mcap", .. }), "{e}");
    }
    assert_eq!(handsim::record::file_sinks(None, None).unwrap().len(), 0);
    drop((rerun, mcap_only));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Records the synthetic scene to `sinks` and returns the error, which a
/// full disk must give.
#[cfg(any(feature = "mcap", feature = "rerun"))]
fn full_disk_error(sinks: Vec<Box<dyn handsim::record::Sink>>) -> String {
    let syn = recording_common::synthetic();
    let mut rec = handsim::record::Recorder::new(syn.scene.clone(), sinks, Default::default());
    for i in 0..50 {
        if let Err(e) = rec.record(&syn.frame(i)) {
            return e.to_string();
        }
    }
    rec.finish().expect_err("writing to /dev/full must fail").to_string()
}

#[test]
#[cfg(any(feature = "mcap", feature = "rerun"))]
fn a_full_disk_names_the_file() {
    let full = std::path::Path::new("/dev/full");
    if !full.exists() {
        return;
    }
    #[cfg(feature = "mcap")]
    {
        let sink = handsim::record::mcap_sink::McapSink::create(full).unwrap();
        let e = full_disk_error(vec![Box::new(sink)]);
        assert!(e.contains("/dev/full") && e.contains("No space left"), "{e}");
    }
    #[cfg(feature = "rerun")]
    {
        use handsim::record::rerun_sink::{RerunSink, RerunTarget};
        let sink = RerunSink::new(RerunTarget::File(full.to_path_buf()));
        let e = full_disk_error(vec![Box::new(sink)]);
        assert!(e.contains("/dev/full"), "{e}");
    }
}
