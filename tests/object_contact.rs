//! Rigid objects against the skin on the level-0 hand: a block pressed into
//! the index pad (the skin stays out of it, the force grows with the
//! indentation and points away from the hand, the frame reports it), the
//! objects' validation, a ball at rest on the palm under gravity (dynamic),
//! and a recording with an object in both formats, read back with the real
//! tools.

mod common;
mod recording_common;

use handsim::mesher::{Cuboid, Sdf};
use handsim::model::HandModel;
use handsim::runtime::{Object, ObjectError, ObjectMotion, ObjectShape, Runtime, RuntimeSettings};
use handsim::skeleton::{Digit, Segment};
use nalgebra::{Isometry3, Point3, Vector3};

const MM: f64 = 1e-3;

fn model() -> HandModel {
    handsim::procedural::generate_hand(0).expect("level 0 generates")
}

/// The most palmar skin over the index distal phalanx, and the phalanx's
/// middle (x, y), at rest.
fn index_pad(model: &HandModel) -> (f64, f64, f64) {
    let sk = &model.skeleton;
    let rest = sk.rest_transforms();
    let b = sk.find(Some(Digit::Index), Segment::Distal).unwrap();
    let t = rest[b.id.0 as usize];
    let (base, tip) = (t * Point3::origin(), t * Point3::new(0.0, b.length, 0.0));
    let (x, y) = (0.5 * (base.x + tip.x), 0.5 * (base.y + tip.y));
    let skin = model.organ("skin").unwrap();
    let z = skin
        .surface
        .iter()
        .flatten()
        .map(|&v| skin.mesh.vertices[v as usize])
        .filter(|p| (p.x - x).abs() < 6.0 * MM && p.y > base.y && p.y < tip.y)
        .map(|p| p.z)
        .fold(f64::NEG_INFINITY, f64::max);
    (x, y, z)
}

/// The block's half extents, m.
const HALF: [f64; 3] = [12.0 * MM, 12.0 * MM, 5.0 * MM];

fn block(name: &str, keys: Vec<(f64, Isometry3<f64>)>) -> Object {
    Object {
        name: name.into(),
        shape: ObjectShape::Cuboid { half_extents: HALF },
        pose: keys[0].1,
        motion: ObjectMotion::Kinematic(keys),
    }
}

#[test]
fn a_block_pressed_into_the_pad_is_held_off_and_pushed_back() {
    let model = model();
    let (x, y, pad) = index_pad(&model);
    let at = |face: f64| Isometry3::translation(x, y, face + 5.0 * MM);
    // 1 mm clear, then 2 mm into the pad over 0.4 s (10 fps)
    let keys = vec![(0.0, at(pad + 1.0 * MM)), (0.4, at(pad - 2.0 * MM))];
    let settings = RuntimeSettings {
        fps: 10.0,
        ..Default::default()
    };
    let mut runtime = Runtime::new(model, settings).unwrap();
    assert_eq!(runtime.add_object(block("table", keys)).unwrap(), 0);
    assert_eq!(runtime.scene().objects.len(), 1);
    assert!(!runtime.scene().objects[0].triangles.is_empty());
    let mut forces = Vec::new();
    for _ in 0..5 {
        let frame = runtime.step().unwrap();
        let s = frame.stats;
        assert!(s.converged, "frame {}: {}", frame.index, frame.report);
        assert_eq!(s.inverted_tets, 0, "frame {}", frame.index);
        let o = &frame.objects[0];
        // the skin stays out of the block: at most the 0.1 mm the issue allows
        assert!(
            o.max_depth < 0.1 * MM,
            "frame {}: {} mm inside",
            frame.index,
            o.max_depth * 1e3
        );
        assert!((s.object_depth - o.max_depth).abs() < 1e-15);
        assert_eq!(s.object_contacts, o.contact_points.len());
        forces.push(o.force);
        if o.contact_points.is_empty() {
            assert_eq!(o.force.length(), 0.0);
            assert_eq!(o.contact_area, 0.0);
        } else {
            // a flat press: the net force is the normal force, palmar (+z, away from the finger)
            assert!(o.force.z > 0.0, "{}", o.force);
            assert!(o.force.z > 0.9 * o.force.length());
            assert!((o.normal_force - o.force.length()).abs() < 0.1 * o.normal_force);
            assert!(o.contact_area > 0.0);
            // the pressed points lie on the block (within the gap and the
            // penalty): on its face, or where the pad wraps round an edge, on
            // a side
            for p in &o.contact_points {
                let local = p.as_dvec3() - o.pose.translation;
                let off = Cuboid::new(Vector3::zeros(), Vector3::from(HALF))
                    .distance(&Vector3::new(local.x, local.y, local.z));
                assert!(
                    off.abs() < 0.3 * MM,
                    "a pressed point {} mm off the block, at ({:.2}, {:.2}, {:.2}) mm from its centre",
                    off * 1e3,
                    local.x * 1e3,
                    local.y * 1e3,
                    local.z * 1e3
                );
            }
        }
    }
    // no contact while the block is clear; then it grows with the indentation
    assert_eq!(forces[0].length(), 0.0);
    let last = forces.last().unwrap().length();
    assert!(last > 0.5, "{last} N at 2 mm");
    for w in forces[1..].windows(2) {
        assert!(w[1].z >= w[0].z - 1e-9, "{} then {}", w[0].z, w[1].z);
    }
}

#[test]
fn objects_are_validated_and_named_once() {
    let mut runtime = Runtime::new(model(), RuntimeSettings::default()).unwrap();
    let ball = |name: &str, radius: f64| Object {
        name: name.into(),
        shape: ObjectShape::Ball { radius },
        pose: Isometry3::translation(0.0, 0.0, 0.1),
        motion: ObjectMotion::Fixed,
    };
    let problem = |e: ObjectError| e.to_string();
    assert!(problem(runtime.add_object(ball("b", -1.0)).unwrap_err()).contains("radius must be positive"));
    assert!(problem(runtime.add_object(ball("b", f64::NAN)).unwrap_err()).contains("radius"));
    assert!(problem(runtime.add_object(ball("a/b", 0.01)).unwrap_err()).contains("name"));
    assert_eq!(runtime.add_object(ball("b", 0.01)).unwrap(), 0);
    assert!(problem(runtime.add_object(ball("b", 0.01)).unwrap_err()).contains("another object has this name"));
    let keys = vec![(0.5, Isometry3::identity()), (0.5, Isometry3::identity())];
    let e = runtime.add_object(block("k", keys)).unwrap_err();
    assert!(e.to_string().contains("not later"), "{e}");
    let mesh = Object {
        name: "mesh".into(),
        shape: ObjectShape::TriMesh {
            vertices: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            triangles: vec![[0, 1, 3]],
        },
        pose: Isometry3::identity(),
        motion: ObjectMotion::Fixed,
    };
    let e = runtime.add_object(mesh).unwrap_err();
    assert!(e.to_string().contains("beyond the 3 vertices"), "{e}");
    let dynamic = Object {
        motion: ObjectMotion::Dynamic { density: 0.0 },
        ..ball("d", 0.01)
    };
    assert!(runtime.add_object(dynamic).unwrap_err().to_string().contains("density"));
    // what was refused left nothing behind
    assert_eq!(runtime.scene().objects.len(), 1);
    let frame = runtime.step().unwrap();
    assert_eq!(frame.objects.len(), 1);
    assert_eq!(frame.objects[0].contact_points.len(), 0, "the ball is 10 cm away");
}

#[test]
fn a_ball_placed_on_the_palm_comes_to_rest_on_it_under_gravity() {
    let model = model();
    let sk = &model.skeleton;
    let rest = sk.rest_transforms();
    let b = sk.find(Some(Digit::Middle), Segment::Metacarpal).unwrap();
    let centre = (rest[b.id.0 as usize] * Point3::new(0.0, 0.6 * b.length, 0.0)).coords;
    let radius = 20.0 * MM;
    let skin = model.organ("skin").unwrap();
    let palm = skin
        .surface
        .iter()
        .flatten()
        .map(|&v| skin.mesh.vertices[v as usize])
        .filter(|p| ((p.x - centre.x).powi(2) + (p.y - centre.y).powi(2)).sqrt() < radius)
        .map(|p| p.z)
        .fold(f64::NEG_INFINITY, f64::max);
    let start = palm + radius + 0.1 * MM;
    let mut settings = RuntimeSettings::default();
    settings.objects.gravity = [0.0, 0.0, -9.81];
    let mut runtime = Runtime::new(model, settings).unwrap();
    runtime
        .add_object(Object {
            name: "ball".into(),
            shape: ObjectShape::Ball { radius },
            pose: Isometry3::translation(centre.x, centre.y, start),
            motion: ObjectMotion::Dynamic { density: 700.0 },
        })
        .unwrap();
    let weight = 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3) * 700.0 * 9.81;
    let mut late = Vec::new();
    for f in 0..30 {
        let frame = runtime.step().unwrap();
        assert!(frame.stats.converged, "frame {f}: {}", frame.report);
        assert_eq!(frame.stats.inverted_tets, 0, "frame {f}");
        let o = &frame.objects[0];
        assert!(o.max_depth < 0.1 * MM, "frame {f}: {} mm inside", o.max_depth * 1e3);
        // it sinks into the soft palm (3 mm on level 0) but neither falls
        // through the hand nor flies off
        let z = o.pose.translation.z;
        assert!(
            (z - start).abs() < 5.0 * MM,
            "frame {f}: the ball is {} mm from where it was put",
            (z - start) * 1e3
        );
        if f >= 20 {
            late.push(o.force.z);
        }
    }
    // at rest the skin carries the ball's weight
    let mean = late.iter().sum::<f64>() / late.len() as f64;
    assert!(
        (mean - weight).abs() < 0.25 * weight,
        "the skin holds {mean:.3} N of the ball's {weight:.3} N"
    );
    let world = runtime.objects_world();
    let v = world.bodies.iter().next().map(|(_, b)| b.linvel().length()).unwrap();
    assert!(v < 0.01, "the ball still moves at {v} m/s");
}

#[cfg(all(feature = "rerun", feature = "mcap"))]
#[test]
fn an_object_and_its_contact_are_in_both_recordings() {
    use handsim::record::{Recorder, RecordingSettings};
    let model = model();
    let (x, y, pad) = index_pad(&model);
    let at = |face: f64| Isometry3::translation(x, y, face + 5.0 * MM);
    let keys = vec![(0.0, at(pad - 1.0 * MM)), (0.1, at(pad - 1.5 * MM))];
    let settings = RuntimeSettings {
        fps: 10.0,
        ..Default::default()
    };
    let mut runtime = Runtime::new(model, settings).unwrap();
    runtime.add_object(block("table", keys)).unwrap();
    let dir = common::TempDir::new("object-recording");
    let files = RecordingSettings::files(&dir.path(""), "press");
    let mut recorder = Recorder::files(runtime.scene(), &files).unwrap();
    for _ in 0..2 {
        let frame = runtime.step().unwrap();
        assert!(!frame.objects[0].contact_points.is_empty());
        recorder.record(frame).unwrap();
    }
    recorder.finish().unwrap();
    let Some(python) = recording_common::python_tools() else {
        return;
    };
    let mcap = files.mcap.as_ref().unwrap().to_string_lossy().into_owned();
    let out = recording_common::run_script(&python, "check_mcap.py", &["indexed", &mcap]);
    assert_eq!(out["channels"]["/hand/objects"]["count"], 1);
    let mesh = &out["messages"]["/hand/objects"][0]["entities"][0];
    assert_eq!(mesh["id"], "objects/table");
    assert_eq!(mesh["frame_id"], "object_table");
    assert_eq!(mesh["triangles"][0]["indices"], 36);
    assert_eq!(out["channels"]["/objects"]["count"], 2);
    let contact = &out["messages"]["/objects"][1]["objects"][0];
    assert_eq!(contact["name"], "table");
    assert!(contact["force_n"][2].as_f64().unwrap() > 0.0, "{contact}");
    assert!(contact["contact_area_m2"].as_f64().unwrap() > 0.0);
    assert!(!contact["contact_points_m"].as_array().unwrap().is_empty());
    let tf = &out["messages"]["/tf"][1]["children"];
    assert!(tf.as_array().unwrap().iter().any(|c| c == "object_table"), "{tf}");
    let rrd = files.rrd.as_ref().unwrap().to_string_lossy().into_owned();
    let out = recording_common::run_script(&python, "check_rrd.py", &[&rrd]);
    let entities = &out["entities"];
    let table = &entities["/hand/objects/table"];
    assert!(
        table["static"]
            .as_array()
            .unwrap()
            .iter()
            .any(|c| c == "Mesh3D:vertex_positions"),
        "{table}"
    );
    assert_eq!(
        table["temporal"]["Transform3D:translation"]["frames"],
        serde_json::json!([0, 1])
    );
    let points = &entities["/hand/contacts/table/points"]["temporal"]["Points3D:positions"];
    assert!(points["rows"][1].as_u64().unwrap() > 0, "{points}");
    assert!(
        entities["/hand/contacts/table/force"]["temporal"]["Arrows3D:vectors"]["frames"] == serde_json::json!([0, 1])
    );
    assert!(entities.get("/stats/objects/table/normal_force_n").is_some());
}
