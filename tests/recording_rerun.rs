//! The rerun sink checked with the real tools: a short synthetic recording
//! passes `rerun rrd verify`, and read back with the rerun Python SDK
//! (`tests/py/check_rrd.py`) it has the entity tree, the static meshes, one
//! row per frame of every per-frame component, the solver scalars, both
//! timelines and a blueprint.
#![cfg(feature = "rerun")]

mod common;
mod recording_common;

use handsim::record::rerun_sink::{RerunSink, RerunTarget};
use handsim::record::{Recorder, RecorderSettings};
use recording_common::{BONES, python_tools, rerun_cli, run_script, synthetic};
use serde_json::Value;

const FRAMES: u64 = 3;

#[test]
fn rrd_of_a_short_sequence_verifies_and_has_every_entity_and_frame() {
    let dir = common::TempDir::new("rerun");
    let path = dir.path("synthetic.rrd");
    let syn = synthetic();
    let sink = RerunSink::new(RerunTarget::File(path.clone()));
    let mut rec = Recorder::new(syn.scene.clone(), vec![Box::new(sink)], RecorderSettings::default());
    for i in 0..FRAMES {
        rec.record(&syn.frame(i)).unwrap();
    }
    let summary = rec.finish().unwrap();
    assert_eq!(summary.frames, FRAMES);
    let bytes = std::fs::metadata(&path).unwrap().len();
    assert_eq!(summary.sinks[0].bytes, Some(bytes));
    assert!(bytes > 1000);

    let Some(python) = python_tools() else { return };
    let p = path.to_string_lossy().into_owned();
    let verify = rerun_cli(&python, &["rrd", "verify", &p]);
    assert!(
        verify.contains("verified without error") || verify.is_empty(),
        "{verify}"
    );
    let stats = rerun_cli(&python, &["rrd", "stats", &p]);
    assert!(stats.contains("/hand/bones/proximal"), "{stats}");

    let out = run_script(&python, "check_rrd.py", &[&p]);
    assert_eq!(out["recordings"][0]["application_id"], "handsim_test_synthetic");
    assert_eq!(out["blueprints"], 1, "the blueprint is in the file");
    let ent = |path: &str| -> &Value {
        let e = &out["entities"][path];
        assert!(e.is_object(), "no entity {path} in {}", out["entities"]);
        e
    };
    let frames: Vec<u64> = (0..FRAMES).collect();
    let frames_of = |path: &str, comp: &str| -> Vec<u64> {
        serde_json::from_value(ent(path)["temporal"][comp]["frames"].clone())
            .unwrap_or_else(|e| panic!("{path} {comp}: {e}"))
    };
    let has_static = |path: &str, comp: &str| {
        ent(path)["static"]
            .as_array()
            .is_some_and(|a| a.iter().any(|c| c == comp))
    };
    for bone in BONES {
        let path = format!("/hand/bones/{bone}");
        assert!(has_static(&path, "Mesh3D:vertex_positions"));
        assert!(has_static(&path, "Mesh3D:triangle_indices"));
        assert!(has_static(&path, "Mesh3D:vertex_normals"));
        assert_eq!(frames_of(&path, "Transform3D:translation"), frames);
        assert_eq!(frames_of(&path, "Transform3D:quaternion"), frames);
    }
    // the distal bone sits 30 mm along y and turns by 0.1 rad per frame about x
    let t = &ent("/hand/bones/distal")["temporal"];
    let y = t["Transform3D:translation"]["rows"][2][0][1].as_f64().unwrap();
    assert!((y - 0.03).abs() < 1e-6, "{y}");
    let qx = t["Transform3D:quaternion"]["rows"][2][0][0].as_f64().unwrap();
    assert!((qx - (0.1f64).sin()).abs() < 1e-5, "rotation 0.2 rad about x: qx {qx}");

    for (i, path) in ["/hand/skin", "/hand/muscles/belly"].into_iter().enumerate() {
        let n = syn.scene.organs[i].n_vertices as u64;
        assert!(has_static(path, "Mesh3D:triangle_indices"), "{path}");
        for comp in [
            "Mesh3D:vertex_positions",
            "Mesh3D:vertex_normals",
            "Mesh3D:vertex_colors",
        ] {
            assert_eq!(frames_of(path, comp), frames, "{path} {comp}");
            let rows: Vec<u64> = serde_json::from_value(ent(path)["temporal"][comp]["rows"].clone()).unwrap();
            assert_eq!(
                rows,
                vec![n; FRAMES as usize],
                "{path} {comp}: one value per surface vertex"
            );
        }
    }
    assert_eq!(
        frames_of("/hand/tendons/flexor/centreline", "LineStrips3D:strips"),
        frames
    );
    // the fiber arrows: one per sampled spindle tet, every frame
    let path = "/hand/muscles/belly/fibers";
    for comp in ["Arrows3D:vectors", "Arrows3D:origins"] {
        assert_eq!(frames_of(path, comp), frames, "{comp}");
        let rows: Vec<u64> = serde_json::from_value(ent(path)["temporal"][comp]["rows"].clone()).unwrap();
        assert_eq!(rows, vec![syn.fibers.len() as u64; FRAMES as usize], "{comp}");
    }
    assert!(syn.fibers.len() >= 3, "{} fiber arrows", syn.fibers.len());
    let iterations: Vec<Vec<f64>> =
        serde_json::from_value(ent("/stats/newton_iterations")["temporal"]["Scalars:scalars"]["rows"].clone()).unwrap();
    assert_eq!(iterations, vec![vec![3.0], vec![4.0], vec![5.0]]);
    for s in [
        "residual",
        "solve_ms",
        "step_ms",
        "energy",
        "inverted_tets",
        "substeps",
        "skin_contacts",
        "line_search_stalls",
        "clamped_joints",
    ] {
        assert_eq!(frames_of(&format!("/stats/{s}"), "Scalars:scalars"), frames, "{s}");
    }
    // the sim_time timeline: frame i at i/30 s
    let t2 = out["sim_time_ns"]["2"].as_i64().unwrap();
    assert!((t2 - 66_666_667).abs() <= 1, "{t2}");
    assert!(has_static("/model", "TextDocument:text"));
}
