//! The MCAP sink checked with the real tools: a short synthetic recording read
//! back with the Python `mcap` and `mcap-protobuf-support` packages
//! (`tests/py/check_mcap.py`) has the channels, schemas, message counts,
//! timestamps, chunk and metadata indexes, and its messages decode with the
//! Foxglove schemas; a file cut off mid-recording (bytes copied before
//! `finish`, and cut again inside the next frame's chunk) still yields every
//! completed frame; `rerun mcap convert` accepts the file and yields the bone
//! transforms.
#![cfg(feature = "mcap")]

mod common;
mod recording_common;

use std::path::Path;

use handsim::record::mcap_sink::McapSink;
use handsim::record::{Recorder, RecorderSettings, Sink};
use recording_common::{BONES, python_tools, rerun_cli, run_script, synthetic};
use serde_json::Value;

const FRAMES: u64 = 3;
const TOPICS: [&str; 6] = [
    "/tf",
    "/hand/bones",
    "/hand/organs",
    "/hand/tendons",
    "/hand/fibers",
    "/stats",
];

fn count(out: &Value, topic: &str) -> u64 {
    out["channels"][topic]["count"].as_u64().unwrap_or(0)
}

fn write_synthetic(path: &Path) {
    let syn = synthetic();
    let sink = McapSink::create(path).unwrap();
    let mut rec = Recorder::new(syn.scene.clone(), vec![Box::new(sink)], RecorderSettings::default());
    for i in 0..FRAMES {
        rec.record(&syn.frame(i)).unwrap();
    }
    let summary = rec.finish().unwrap();
    assert_eq!(summary.frames, FRAMES);
    assert_eq!(summary.sinks[0].bytes, Some(std::fs::metadata(path).unwrap().len()));
}

#[test]
fn mcap_reads_back_with_foxglove_schemas() {
    let dir = common::TempDir::new("mcap");
    let path = dir.path("synthetic.mcap");
    write_synthetic(&path);
    let Some(python) = python_tools() else { return };
    let p = path.to_string_lossy().into_owned();
    let out = run_script(&python, "check_mcap.py", &["indexed", &p]);
    let syn = synthetic();

    let schema = |t: &str| out["channels"][t]["schema"].as_str().unwrap_or("").to_string();
    assert_eq!(schema("/tf"), "foxglove.FrameTransforms");
    for t in ["/hand/bones", "/hand/organs", "/hand/tendons", "/hand/fibers"] {
        assert_eq!(schema(t), "foxglove.SceneUpdate", "{t}");
        assert_eq!(out["channels"][t]["message_encoding"], "protobuf");
        assert_eq!(out["channels"][t]["schema_encoding"], "protobuf");
    }
    assert_eq!(out["channels"]["/stats"]["message_encoding"], "json");
    assert_eq!(out["channels"]["/stats"]["schema_encoding"], "jsonschema");
    assert_eq!(out["channels"].as_object().unwrap().len(), TOPICS.len());
    for (t, n) in TOPICS.iter().zip([FRAMES, 1, FRAMES, FRAMES, FRAMES, FRAMES]) {
        assert_eq!(count(&out, t), n, "{t}");
        assert_eq!(out["statistics"]["channel_message_counts"][t], n, "{t}");
    }
    assert_eq!(out["statistics"]["message_count"], 5 * FRAMES + 1);
    // timestamps: simulated time, frame i at i/30 s
    let times: Vec<u64> = serde_json::from_value(out["channels"]["/tf"]["log_times"].clone()).unwrap();
    assert_eq!(times, vec![0, 33_333_333, 66_666_667]);
    assert_eq!(
        out["channels"]["/tf"]["publish_times"],
        out["channels"]["/tf"]["log_times"]
    );
    assert_eq!(out["statistics"]["message_end_time"], 66_666_667);
    // chunked (zstd), every chunk indexed, one chunk closed per frame at least
    assert!(
        out["chunk_indexes"].as_u64().unwrap() > FRAMES,
        "{}",
        out["chunk_indexes"]
    );
    assert_eq!(out["chunk_compression"], serde_json::json!(["zstd"]));
    // every chunk that holds messages has its message index (the first chunk holds only the
    // schema and channel records)
    assert!(out["chunks_with_message_indexes"].as_u64().unwrap() > FRAMES);
    assert_eq!(out["metadata_indexes"], 1);
    let model = &out["metadata"]["model"];
    assert_eq!(model["model"], "synthetic test scene");
    assert_eq!(model["bone_frames"], "proximal,distal");
    assert_eq!(model["organ_entities"], "skin,muscles/belly");
    assert_eq!(model["tendon_groups"], "flexor");
    assert_eq!(model["fiber_muscles"], "belly");
    assert!(out["library"].as_str().unwrap().starts_with("handsim"));

    // decoded Foxglove messages
    let tf = &out["messages"]["/tf"][2];
    assert_eq!(tf["children"], serde_json::json!(BONES));
    assert_eq!(tf["parents"], serde_json::json!(["hand"]));
    assert!((tf["translations"][1][1].as_f64().unwrap() - 0.03).abs() < 1e-12);
    assert!((tf["rotations"][1][0].as_f64().unwrap() - (0.1f64).sin()).abs() < 1e-12);
    assert_eq!(tf["stamp_ns"][0], 66_666_667);
    let bones = &out["messages"]["/hand/bones"][0]["entities"];
    for (i, b) in BONES.iter().enumerate() {
        assert_eq!(bones[i]["frame_id"], *b);
        assert_eq!(bones[i]["frame_locked"], true);
        assert_eq!(bones[i]["triangles"][0]["points"], 8);
        assert_eq!(bones[i]["triangles"][0]["indices"], 36);
    }
    for f in 0..FRAMES as usize {
        let organs = &out["messages"]["/hand/organs"][f]["entities"];
        for (i, id) in ["skin", "muscles/belly"].iter().enumerate() {
            let o = &syn.scene.organs[i];
            let tri = &organs[i]["triangles"][0];
            assert_eq!(organs[i]["id"], *id);
            assert_eq!(organs[i]["frame_id"], "hand");
            assert_eq!(tri["points"], o.n_vertices);
            assert_eq!(tri["colors"], o.n_vertices);
            assert_eq!(tri["indices"], 3 * o.triangles.len());
        }
        let line = &out["messages"]["/hand/tendons"][f]["entities"][0];
        assert_eq!(line["id"], "tendons/flexor/centreline");
        assert_eq!(line["lines"][0]["points"], 5);
        let fibers = &out["messages"]["/hand/fibers"][f]["entities"][0];
        assert_eq!(fibers["id"], "muscles/belly/fibers");
        assert_eq!(fibers["lines"][0]["points"], 2 * syn.fibers.len());
        let stats = &out["messages"]["/stats"][f];
        assert_eq!(stats["frame"], f);
        assert_eq!(stats["stats"]["newton_iterations"], 3.0 + f as f64);
        assert_eq!(stats["stats"]["converged"], 1.0);
    }
}

#[test]
fn an_interrupted_recording_keeps_its_completed_frames() {
    let dir = common::TempDir::new("mcap-cut");
    let path = dir.path("full.mcap");
    let syn = synthetic();
    let mut sink = McapSink::create(&path).unwrap();
    sink.begin(&syn.scene).unwrap();
    for i in 0..FRAMES {
        sink.frame(&syn.scene, &syn.frame(i)).unwrap();
    }
    // what a process killed now would leave behind
    let after = std::fs::read(&path).unwrap();
    sink.frame(&syn.scene, &syn.frame(FRAMES)).unwrap();
    let one_more = std::fs::read(&path).unwrap();
    sink.finish().unwrap();
    assert!(one_more.len() > after.len() && one_more.starts_with(&after));
    let cut_clean = dir.write("cut_clean.mcap", &after);
    // killed half-way through writing the next frame's chunk
    let cut_mid = dir.write(
        "cut_mid.mcap",
        &one_more[..after.len() + (one_more.len() - after.len()) / 2],
    );

    let Some(python) = python_tools() else { return };
    for (file, error) in [(&cut_clean, "clean"), (&cut_mid, "mid")] {
        let out = run_script(&python, "check_mcap.py", &["stream", &file.to_string_lossy()]);
        assert!(
            !out["error"].is_null(),
            "{error}: the file has no end, the reader must notice"
        );
        for (t, n) in TOPICS.iter().zip([FRAMES, 1, FRAMES, FRAMES, FRAMES, FRAMES]) {
            assert_eq!(count(&out, t), n, "{error} cut, {t}: every completed frame is readable");
        }
        assert_eq!(out["messages"]["/stats"][2]["frame"], 2);
        assert_eq!(out["metadata"]["model"]["model"], "synthetic test scene");
    }
    // the finished file reads to the end with the same streaming reader
    let out = run_script(&python, "check_mcap.py", &["stream", &path.to_string_lossy()]);
    assert!(out["error"].is_null(), "{}", out["error"]);
    assert_eq!(count(&out, "/tf"), FRAMES + 1);
}

#[test]
fn rerun_converts_the_mcap_and_shows_the_bone_transforms() {
    let dir = common::TempDir::new("mcap-rerun");
    let path = dir.path("synthetic.mcap");
    write_synthetic(&path);
    let Some(python) = python_tools() else { return };
    let p = path.to_string_lossy().into_owned();
    let rrd = dir.path("converted.rrd").to_string_lossy().into_owned();
    rerun_cli(&python, &["mcap", "check", &p]);
    rerun_cli(&python, &["mcap", "convert", &p, "-o", &rrd]);
    rerun_cli(&python, &["rrd", "verify", &rrd]);
    let out = run_script(&python, "check_rrd.py", &[&rrd]);
    // rerun turns foxglove.FrameTransforms into Transform3D rows on /tf, one per bone and
    // message, with the bone as the child frame of the root frame
    let tf = &out["entities"]["/tf"]["temporal"];
    let rows = |c: &str| -> Vec<Value> {
        serde_json::from_value(tf[c]["rows"].clone()).unwrap_or_else(|e| panic!("/tf {c}: {e}; {}", out["entities"]))
    };
    let children: Vec<String> = rows("Transform3D:child_frame")
        .iter()
        .map(|r| r[0].as_str().unwrap().to_string())
        .collect();
    let expected: Vec<String> = (0..FRAMES).flat_map(|_| BONES.map(String::from)).collect();
    assert_eq!(children, expected);
    assert!(rows("Transform3D:parent_frame").iter().all(|r| r[0] == "hand"));
    let translations = rows("Transform3D:translation");
    assert_eq!(translations.len(), 2 * FRAMES as usize);
    let y = translations[translations.len() - 1][0][1].as_f64().unwrap();
    assert!((y - 0.03).abs() < 1e-6, "distal bone at y = {y}");
    let quaternions = rows("Transform3D:quaternion");
    let qx = quaternions[quaternions.len() - 1][0][0].as_f64().unwrap();
    assert!((qx - (0.1f64).sin()).abs() < 1e-5, "{qx}");
    assert!(
        out["timelines"]
            .as_array()
            .unwrap()
            .iter()
            .any(|t| t == "message_log_time")
    );
}
