//! Motion keyframes: CSV and JSON round trips, every loading error with its
//! place, and interpolation exact at the keyframes.

use std::path::Path;

use handsim::runtime::{Interpolation, Keyframe, Location, Motion, MotionError};
use handsim::skeleton::{Digit, Dof, Pose};

fn file() -> &'static Path {
    Path::new("test.motion")
}

fn close(a: &Motion, b: &Motion) -> bool {
    a.interpolation == b.interpolation
        && a.keyframes().len() == b.keyframes().len()
        && a.keyframes().iter().zip(b.keyframes()).all(|(p, q)| {
            p.time == q.time
                && p.pose
                    .angles
                    .iter()
                    .zip(&q.pose.angles)
                    .all(|(x, y)| (x - y).abs() < 1e-12)
        })
}

#[test]
fn csv_parses_degrees_and_skips_comments() {
    let text = "# a comment\n\ntime, index_mcp_flexion ,thumb_ip_flexion\n0,0,0\n0.5, 45, 10\n1.0,90,-5\n";
    let m = Motion::parse_csv(text, file()).unwrap();
    assert_eq!(m.keyframes().len(), 3);
    assert_eq!(m.interpolation, Interpolation::Linear);
    let k = &m.keyframes()[1];
    assert_eq!(k.time, 0.5);
    assert_eq!(k.pose.get(Dof::McpFlexion(Digit::Index)), 45f64.to_radians());
    assert_eq!(k.pose.get(Dof::ThumbIpFlexion), 10f64.to_radians());
    assert_eq!(k.pose.get(Dof::PipFlexion(Digit::Index)), 0.0);
    assert_eq!(m.keyframes()[2].pose.get(Dof::ThumbIpFlexion), (-5f64).to_radians());
}

#[test]
fn csv_and_json_round_trip() {
    let demo = Motion::demo();
    let csv = Motion::parse_csv(&demo.to_csv(), file()).unwrap();
    // CSV keeps no interpolation
    let mut expected = demo.clone();
    expected.interpolation = Interpolation::Linear;
    assert!(close(&csv, &expected));
    let json = Motion::parse_json(&demo.to_json(), file()).unwrap();
    assert!(close(&json, &demo));
    assert_eq!(json.interpolation, Interpolation::Smoothstep);
    // and through files, by extension
    let dir = std::env::temp_dir().join(format!("handsim-motion-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for ext in ["csv", "json"] {
        let path = dir.join(format!("demo.{ext}"));
        demo.save(&path).unwrap();
        let back = Motion::load(&path).unwrap();
        assert_eq!(back.keyframes().len(), demo.keyframes().len(), "{ext}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn json_parses_partial_poses_and_interpolation() {
    let text = r#"{ "interpolation": "smoothstep", "keyframes": [
        { "time": 0.0, "pose": {} },
        { "time": 2.0, "pose": { "middle_pip_flexion": 60 } } ] }"#;
    let m = Motion::parse_json(text, file()).unwrap();
    assert_eq!(m.interpolation, Interpolation::Smoothstep);
    assert_eq!(
        m.keyframes()[1].pose.get(Dof::PipFlexion(Digit::Middle)),
        60f64.to_radians()
    );
    // smoothstep at the middle of a segment is the midpoint, and slower near the ends
    let mid = m.pose_at(1.0).get(Dof::PipFlexion(Digit::Middle));
    assert!((mid - 30f64.to_radians()).abs() < 1e-12);
    let early = m.pose_at(0.2).get(Dof::PipFlexion(Digit::Middle));
    assert!(early < 0.1 * 60f64.to_radians(), "{early}");
}

fn csv_err(text: &str) -> MotionError {
    Motion::parse_csv(text, file()).unwrap_err()
}

fn json_err(text: &str) -> MotionError {
    Motion::parse_json(text, file()).unwrap_err()
}

#[test]
fn csv_errors_name_the_line_and_the_problem() {
    match csv_err("time,index_mcp_flexion,wrist_flexion\n0,0,0\n") {
        MotionError::UnknownDof { location, name, .. } => {
            assert_eq!((location, name.as_str()), (Location::Line(1), "wrist_flexion"))
        }
        e => panic!("{e}"),
    }
    match csv_err("time,index_mcp_flexion,index_mcp_flexion\n") {
        MotionError::DuplicateDof { name, .. } => assert_eq!(name, "index_mcp_flexion"),
        e => panic!("{e}"),
    }
    match csv_err("t,index_mcp_flexion\n0,0\n") {
        MotionError::Header { found, .. } => assert_eq!(found, "t"),
        e => panic!("{e}"),
    }
    match csv_err("time,index_mcp_flexion\n0,0\n# c\n1,10,3\n") {
        MotionError::FieldCount {
            location,
            expected,
            got,
            ..
        } => assert_eq!((location, expected, got), (Location::Line(4), 2, 3)),
        e => panic!("{e}"),
    }
    match csv_err("time,index_mcp_flexion\n0,abc\n") {
        MotionError::Number {
            location, field, text, ..
        } => assert_eq!(
            (location, field.as_str(), text.as_str()),
            (Location::Line(2), "index_mcp_flexion", "abc")
        ),
        e => panic!("{e}"),
    }
    match csv_err("time,index_mcp_flexion\n0,0\n1,NaN\n") {
        MotionError::NonFinite { location, field, .. } => {
            assert_eq!((location, field.as_str()), (Location::Line(3), "index_mcp_flexion"))
        }
        e => panic!("{e}"),
    }
    match csv_err("time,index_mcp_flexion\n0,0\n1,10\n1,20\n") {
        MotionError::TimeNotIncreasing {
            location,
            time,
            previous,
            ..
        } => assert_eq!((location, time, previous), (Location::Line(4), 1.0, 1.0)),
        e => panic!("{e}"),
    }
    assert!(matches!(csv_err("# only a comment\n"), MotionError::Empty { .. }));
    assert!(matches!(csv_err("time,index_mcp_flexion\n"), MotionError::Empty { .. }));
    // the message names the file and the line
    let msg = csv_err("time,index_mcp_flexion\n0,x\n").to_string();
    assert!(msg.contains("test.motion") && msg.contains("line 2"), "{msg}");
}

#[test]
fn json_errors_name_the_keyframe_and_the_problem() {
    match json_err(r#"{"keyframes": [{"time": 0, "pose": {}}, {"time": 1, "pose": {"pinky_mcp_flexion": 3}}]}"#) {
        MotionError::UnknownDof { location, name, .. } => {
            assert_eq!((location, name.as_str()), (Location::Keyframe(1), "pinky_mcp_flexion"))
        }
        e => panic!("{e}"),
    }
    match json_err(r#"{"keyframes": [{"time": 0.5}, {"time": 0.25}]}"#) {
        MotionError::TimeNotIncreasing { location, .. } => assert_eq!(location, Location::Keyframe(1)),
        e => panic!("{e}"),
    }
    assert!(matches!(json_err(r#"{"keyframes": []}"#), MotionError::Empty { .. }));
    match json_err("{\"keyframes\": [\n{\"time\": \"soon\"}]}") {
        MotionError::Json { line, .. } => assert_eq!(line, 2),
        e => panic!("{e}"),
    }
    assert!(matches!(
        json_err(r#"{"keyframes": [{"time": 0}], "interpolation": "cubic"}"#),
        MotionError::Json { .. }
    ));
    // JSON has no NaN, but a motion built in code can
    let mut pose = Pose::default();
    pose.set(Dof::ThumbCmcFlexion, f64::NAN);
    match Motion::new(vec![Keyframe { time: 0.0, pose }], Interpolation::Linear) {
        Err(MotionError::NonFinite { location, field, .. }) => {
            assert_eq!((location, field.as_str()), (Location::Keyframe(0), "thumb_cmc_flexion"))
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn load_rejects_unknown_extensions_and_missing_files() {
    assert!(matches!(
        Motion::load(Path::new("motion.txt")),
        Err(MotionError::Format { .. })
    ));
    assert!(matches!(
        Motion::load(Path::new("/nonexistent/motion.csv")),
        Err(MotionError::Io { .. })
    ));
}

#[test]
fn interpolation_is_exact_at_keys_and_holds_outside() {
    for interpolation in [Interpolation::Linear, Interpolation::Smoothstep] {
        let mut m = Motion::demo();
        m.interpolation = interpolation;
        for k in m.keyframes() {
            assert_eq!(m.pose_at(k.time), k.pose, "{interpolation:?} at {}", k.time);
        }
        assert_eq!(m.pose_at(-1.0), m.keyframes()[0].pose);
        assert_eq!(m.pose_at(m.end() + 1.0), m.keyframes().last().unwrap().pose);
    }
    // linear is linear between keys
    let a = Pose::default();
    let b = Pose::fist();
    let m = Motion::new(
        vec![Keyframe { time: 1.0, pose: a }, Keyframe { time: 3.0, pose: b }],
        Interpolation::Linear,
    )
    .unwrap();
    let q = m.pose_at(1.5);
    for i in 0..q.angles.len() {
        assert!((q.angles[i] - 0.25 * b.angles[i]).abs() < 1e-15);
    }
}

#[test]
fn demo_motion_visits_the_named_poses() {
    let m = Motion::demo();
    let poses: Vec<Pose> = m.keyframes().iter().map(|k| k.pose).collect();
    for target in [Pose::pinch(), Pose::spread(), Pose::thumb_opposition()] {
        assert!(poses.contains(&target));
    }
    assert_eq!(poses[0], Pose::default());
    assert_eq!(*poses.last().unwrap(), Pose::default());
    // the demo poses are inside the joint limits
    for p in &poses {
        assert_eq!(p.clamped().1.count(), 0);
    }
    assert!((m.end() - 4.9).abs() < 1e-9);
    assert_eq!(m.frames(30.0), 148);
}

#[test]
fn a_byte_order_mark_is_not_part_of_the_header() {
    let m = Motion::parse_csv("\u{feff}time,index_mcp_flexion\n0,0\n1,30\n", file()).unwrap();
    assert_eq!(m.keyframes().len(), 2);
    let m = Motion::parse_json("\u{feff}{\"keyframes\": [{\"time\": 0}]}", file()).unwrap();
    assert_eq!(m.keyframes().len(), 1);
}

#[test]
fn a_joint_named_twice_in_a_json_keyframe_is_refused() {
    let e = json_err(r#"{"keyframes": [{"time": 0, "pose": {"index_mcp_flexion": 10, "index_mcp_flexion": 20}}]}"#);
    assert!(
        matches!(&e, MotionError::DuplicateDof { name, location: Location::Keyframe(0), .. } if name == "index_mcp_flexion"),
        "{e}"
    );
}

#[test]
fn frame_counts_are_checked_before_anything_is_allocated() {
    let ending_at = |t: f64| {
        Motion::new(
            vec![
                Keyframe {
                    time: 0.0,
                    pose: Pose::default(),
                },
                Keyframe {
                    time: t,
                    pose: Pose::default(),
                },
            ],
            Interpolation::Linear,
        )
        .unwrap()
    };
    assert_eq!(ending_at(1.0).frame_count(30.0, file()).unwrap(), 31);
    for (end, fps) in [(1e9, 30.0), (1e308, 30.0), (10.0, 1e6)] {
        let e = ending_at(end).frame_count(fps, file()).unwrap_err();
        assert!(
            matches!(e, MotionError::TooManyFrames { .. } | MotionError::FrameRate { .. }),
            "{end} s at {fps}: {e}"
        );
        assert!(e.to_string().contains("test.motion"), "{e}");
    }
    let e = ending_at(1.0).frame_count(1e300, file()).unwrap_err();
    assert!(matches!(e, MotionError::FrameRate { .. }), "{e}");
    for fps in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(ending_at(1.0).frame_count(fps, file()).is_err(), "{fps}");
    }
    // the saturating count does not wrap to 0
    assert_eq!(ending_at(1e308).frames(30.0), usize::MAX);
}
