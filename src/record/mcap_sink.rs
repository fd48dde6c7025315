//! The MCAP sink: a recording as an MCAP file with Foxglove protobuf schemas,
//! for Foxglove (everything) and rerun ≥ 0.30 (the bone transforms).
//!
//! Channels (with `ROOT` = [`SceneDescription::root`]):
//! - `/tf`, `foxglove.FrameTransforms`: per frame, `ROOT` → `<bone>` for every bone;
//! - `/ROOT/bones`, `foxglove.SceneUpdate`: once, one entity per bone, its
//!   triangle list in the bone's frame (`frame_locked`, so it moves with `/tf`);
//! - `/ROOT/organs`, `foxglove.SceneUpdate`: per frame, one entity per organ
//!   (id = its rerun entity path, e.g. `muscles/fdi`), an indexed triangle list
//!   with per-vertex strain colours in frame `ROOT`;
//! - `/ROOT/tendons`, `foxglove.SceneUpdate`: per frame, a line strip per tendon group;
//! - `/ROOT/fibers`, `foxglove.SceneUpdate` (when the scene has fibers): per
//!   frame, a line list per muscle (id `muscles/<organ>/fibers`), one segment
//!   per fiber arrow, tail to head ([`crate::runtime::output::FiberSamples`]);
//! - with objects in the world: `/tf` also holds `ROOT` → `object_<name>`;
//!   `/ROOT/objects`, `foxglove.SceneUpdate`: once, each object's mesh in its
//!   frame (`frame_locked`); `/objects`, JSON (`handsim.ObjectContact`): per
//!   frame, each object's force and torque from the skin, contact area,
//!   deepest skin point inside and the pressed skin points;
//! - `/stats`, JSON (`handsim.StepStats`, JSON schema): per frame
//!   `{"frame", "sim_time", "stats": {<quantity>: value}}`
//!   ([`crate::runtime::StepStats::named`]).
//!
//! A metadata record `model` holds [`SceneDescription::metadata`]. Message
//! times (log and publish) are the simulated time in nanoseconds.
//!
//! **Interrupted runs.** The file is chunked (zstd, [`ZSTD_LEVEL`]) and indexed; after every
//! frame the current chunk is closed and the file flushed, so a process killed
//! mid-recording leaves a file whose every completed frame can be read by a
//! streaming reader (the summary and footer are missing; a partial last chunk
//! is lost). A frame larger than [`CHUNK_SIZE`] spans several chunks.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use foxglove::Encode;
use foxglove::messages::line_primitive::Type as LineType;
use foxglove::messages::{
    Color, FrameTransform, FrameTransforms, KeyValuePair, LinePrimitive, Point3, Pose, Quaternion, SceneEntity,
    SceneUpdate, Timestamp, TriangleListPrimitive, Vector3,
};
use mcap::records::{MessageHeader, Metadata};
use mcap::{WriteOptions, Writer};

use super::colormap::{self, BONE, CENTRELINE, FIBER, OBJECT};
use super::{RecordError, Sink, organ_path};
use crate::math::rotation_of;
use crate::runtime::{Frame, SceneDescription};

/// Target uncompressed chunk size, bytes (a frame also closes its chunk). 4 MiB.
pub const CHUNK_SIZE: u64 = 4 << 20;

/// The chunks' zstd level: 1, the fastest. On the hand animation's first 60
/// frames it takes 5.5–5.7 ms a frame on the writer thread against 8.5–8.9 ms
/// at zstd's default (3), for a file 1.2 % larger.
pub const ZSTD_LEVEL: u32 = 1;

/// The JSON schema of the `/objects` messages.
const OBJECTS_SCHEMA: &str = r#"{"title":"handsim.ObjectContact","type":"object","properties":{"frame":{"type":"integer"},"sim_time":{"type":"number"},"objects":{"type":"array","items":{"type":"object","properties":{"name":{"type":"string"},"force_n":{"type":"array"},"torque_nm":{"type":"array"},"normal_force_n":{"type":"number"},"contact_area_m2":{"type":"number"},"max_depth_m":{"type":"number"},"contact_points_m":{"type":"array"}}}}}}"#;

/// The TF frame of an object.
fn object_frame(name: &str) -> String {
    format!("object_{name}")
}

/// The JSON schema of the `/stats` messages.
const STATS_SCHEMA: &str = r#"{"title":"handsim.StepStats","type":"object","properties":{"frame":{"type":"integer"},"sim_time":{"type":"number"},"stats":{"type":"object","additionalProperties":{"type":"number"}}}}"#;

#[derive(Clone, Copy, Debug, Default)]
struct Channels {
    tf: u16,
    bones: u16,
    organs: u16,
    tendons: u16,
    fibers: Option<u16>,
    stats: u16,
    /// `/ROOT/objects` (meshes, once) and `/objects` (the contact, per frame).
    objects: Option<(u16, u16)>,
}

/// Writes a recording to an MCAP file.
pub struct McapSink {
    path: PathBuf,
    writer: Option<Writer<BufWriter<File>>>,
    channels: Channels,
    sequence: u32,
}

impl std::fmt::Debug for McapSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapSink")
            .field("path", &self.path)
            .field("open", &self.writer.is_some())
            .field("sequence", &self.sequence)
            .finish()
    }
}

fn encode<T: Encode>(msg: &T, what: &str) -> Result<Vec<u8>, RecordError> {
    let mut buf = Vec::with_capacity(msg.encoded_len().unwrap_or(256));
    msg.encode(&mut buf).map_err(|e| RecordError::Encode {
        what: what.into(),
        message: e.to_string(),
    })?;
    Ok(buf)
}

fn nanos(sim_time: f64) -> u64 {
    (sim_time.max(0.0) * 1e9).round() as u64
}

fn timestamp(ns: u64) -> Option<Timestamp> {
    Some(Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32))
}

fn colour(c: colormap::Rgba) -> Color {
    let [r, g, b, a] = colormap::to_unit(c);
    Color { r, g, b, a }
}

fn point(p: &glam::Vec3) -> Point3 {
    Point3 {
        x: p.x as f64,
        y: p.y as f64,
        z: p.z as f64,
    }
}

fn identity_pose() -> Option<Pose> {
    Some(Pose {
        position: Some(Vector3 { x: 0.0, y: 0.0, z: 0.0 }),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }),
    })
}

impl McapSink {
    /// Creates (truncates) the file at `path`.
    pub fn create(path: &Path) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|source| RecordError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let writer = WriteOptions::new()
            .profile("")
            .library(format!("handsim {}", env!("CARGO_PKG_VERSION")))
            .chunk_size(Some(CHUNK_SIZE))
            .compression_level(ZSTD_LEVEL)
            .create(BufWriter::new(file))?;
        Ok(Self {
            path: path.to_path_buf(),
            writer: Some(writer),
            channels: Channels::default(),
            sequence: 0,
        })
    }

    fn writer(&mut self) -> Result<&mut Writer<BufWriter<File>>, RecordError> {
        self.writer
            .as_mut()
            .ok_or_else(|| RecordError::WriterStopped("mcap sink used after finish".into()))
    }

    fn write(&mut self, channel_id: u16, time: u64, data: &[u8]) -> Result<(), RecordError> {
        let header = MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: time,
            publish_time: time,
        };
        self.sequence = self.sequence.wrapping_add(1);
        self.writer()?.write_to_known_channel(&header, data)?;
        Ok(())
    }

    fn foxglove_channel<T: Encode>(&mut self, topic: &str) -> Result<u16, RecordError> {
        let schema = T::get_schema().ok_or_else(|| RecordError::Encode {
            what: topic.into(),
            message: "the Foxglove type has no schema".into(),
        })?;
        let w = self.writer()?;
        let id = w.add_schema(&schema.name, &schema.encoding, &schema.data)?;
        Ok(w.add_channel(id, topic, &T::get_message_encoding(), &BTreeMap::new())?)
    }
}

impl Sink for McapSink {
    fn name(&self) -> &str {
        "mcap"
    }

    fn begin(&mut self, scene: &SceneDescription) -> Result<(), RecordError> {
        let r = self.begin_scene(scene);
        r.map_err(|e| at_path(&self.path, e))
    }

    fn frame(&mut self, scene: &SceneDescription, frame: &Frame) -> Result<(), RecordError> {
        let r = self.write_frame(scene, frame);
        r.map_err(|e| at_path(&self.path, e))
    }

    fn finish(&mut self) -> Result<Option<u64>, RecordError> {
        let r = self.close();
        r.map_err(|e| at_path(&self.path, e))
    }
}

/// An MCAP writer's error, naming the file (a full disk shows here).
fn at_path(path: &Path, e: RecordError) -> RecordError {
    match e {
        RecordError::Mcap(mcap::McapError::Io(source)) => RecordError::Io {
            path: path.to_path_buf(),
            source,
        },
        RecordError::Mcap(e) => RecordError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::other(format!("MCAP: {e}")),
        },
        other => other,
    }
}

impl McapSink {
    fn begin_scene(&mut self, scene: &SceneDescription) -> Result<(), RecordError> {
        let root = &scene.root;
        self.channels.tf = self.foxglove_channel::<FrameTransforms>("/tf")?;
        self.channels.bones = self.foxglove_channel::<SceneUpdate>(&format!("/{root}/bones"))?;
        self.channels.organs = self.foxglove_channel::<SceneUpdate>(&format!("/{root}/organs"))?;
        self.channels.tendons = self.foxglove_channel::<SceneUpdate>(&format!("/{root}/tendons"))?;
        if !scene.fibers.is_empty() {
            self.channels.fibers = Some(self.foxglove_channel::<SceneUpdate>(&format!("/{root}/fibers"))?);
        }
        let object_meshes = if scene.objects.is_empty() {
            None
        } else {
            Some(self.foxglove_channel::<SceneUpdate>(&format!("/{root}/objects"))?)
        };
        let w = self.writer()?;
        if let Some(meshes) = object_meshes {
            let schema = w.add_schema("handsim.ObjectContact", "jsonschema", OBJECTS_SCHEMA.as_bytes())?;
            let contact = w.add_channel(schema, "/objects", "json", &BTreeMap::new())?;
            self.channels.objects = Some((meshes, contact));
        }
        let w = self.writer()?;
        let stats_schema = w.add_schema("handsim.StepStats", "jsonschema", STATS_SCHEMA.as_bytes())?;
        let stats = w.add_channel(stats_schema, "/stats", "json", &BTreeMap::new())?;
        let mut metadata = scene.metadata.clone();
        metadata.insert("scene".into(), scene.name.clone());
        metadata.insert("root_frame".into(), root.clone());
        metadata.insert(
            "bone_frames".into(),
            scene
                .bones
                .iter()
                .map(|b| b.name.as_str())
                .collect::<Vec<_>>()
                .join(","),
        );
        metadata.insert(
            "organ_entities".into(),
            (0..scene.organs.len())
                .map(|i| organ_path(scene, i))
                .collect::<Vec<_>>()
                .join(","),
        );
        metadata.insert("tendon_groups".into(), scene.tendons.join(","));
        metadata.insert("fiber_muscles".into(), scene.fibers.join(","));
        metadata.insert(
            "colour".into(),
            format!(
                "per-vertex elastic strain |F_e - R_e|_F, tissue colour to highlight over 0..{}",
                scene.strain_range
            ),
        );
        w.write_metadata(&Metadata {
            name: "model".into(),
            metadata,
        })?;
        self.channels.stats = stats;
        let bones = SceneUpdate {
            deletions: Vec::new(),
            entities: scene
                .bones
                .iter()
                .map(|b| SceneEntity {
                    timestamp: timestamp(0),
                    frame_id: b.name.clone(),
                    id: format!("bones/{}", b.name),
                    frame_locked: true,
                    triangles: vec![TriangleListPrimitive {
                        pose: identity_pose(),
                        points: b.vertices.iter().map(point).collect(),
                        color: Some(colour(BONE)),
                        colors: Vec::new(),
                        indices: b.triangles.iter().flatten().copied().collect(),
                    }],
                    ..Default::default()
                })
                .collect(),
        };
        let data = encode(&bones, "bone scene update")?;
        self.write(self.channels.bones, 0, &data)?;
        if let Some((meshes, _)) = self.channels.objects {
            let objects = SceneUpdate {
                deletions: Vec::new(),
                entities: scene
                    .objects
                    .iter()
                    .map(|o| SceneEntity {
                        timestamp: timestamp(0),
                        frame_id: object_frame(&o.name),
                        id: format!("objects/{}", o.name),
                        frame_locked: true,
                        triangles: vec![TriangleListPrimitive {
                            pose: identity_pose(),
                            points: o.vertices.iter().map(point).collect(),
                            color: Some(colour(OBJECT)),
                            colors: Vec::new(),
                            indices: o.triangles.iter().flatten().copied().collect(),
                        }],
                        ..Default::default()
                    })
                    .collect(),
            };
            let data = encode(&objects, "object scene update")?;
            self.write(meshes, 0, &data)?;
        }
        self.writer()?.flush()?;
        Ok(())
    }

    fn write_frame(&mut self, scene: &SceneDescription, frame: &Frame) -> Result<(), RecordError> {
        let t = nanos(frame.sim_time);
        let root = &scene.root;
        let tf = FrameTransforms {
            transforms: scene
                .bones
                .iter()
                .map(|b| b.name.clone())
                .zip(&frame.bones)
                .chain(
                    scene
                        .objects
                        .iter()
                        .map(|o| object_frame(&o.name))
                        .zip(frame.objects.iter().map(|o| &o.pose)),
                )
                .map(|(name, iso)| {
                    let v = iso.translation;
                    let q = rotation_of(iso);
                    FrameTransform {
                        timestamp: timestamp(t),
                        parent_frame_id: root.clone(),
                        child_frame_id: name,
                        translation: Some(Vector3 { x: v.x, y: v.y, z: v.z }),
                        rotation: Some(Quaternion {
                            x: q.x,
                            y: q.y,
                            z: q.z,
                            w: q.w,
                        }),
                    }
                })
                .collect(),
        };
        let data = encode(&tf, "frame transforms")?;
        self.write(self.channels.tf, t, &data)?;
        let organs = SceneUpdate {
            deletions: Vec::new(),
            entities: scene
                .organs
                .iter()
                .zip(&frame.organs)
                .enumerate()
                .map(|(i, (o, f))| SceneEntity {
                    timestamp: timestamp(t),
                    frame_id: root.clone(),
                    id: organ_path(scene, i),
                    metadata: vec![KeyValuePair {
                        key: "organ".into(),
                        value: o.name.clone(),
                    }],
                    triangles: vec![TriangleListPrimitive {
                        pose: identity_pose(),
                        points: f.positions.iter().map(point).collect(),
                        color: None,
                        colors: f
                            .strain
                            .iter()
                            .map(|&s| colour(colormap::strain_colour(o.kind, s, scene.strain_range)))
                            .collect(),
                        indices: o.triangles.iter().flatten().copied().collect(),
                    }],
                    ..Default::default()
                })
                .collect(),
        };
        let data = encode(&organs, "organ scene update")?;
        self.write(self.channels.organs, t, &data)?;
        // one entity of one line primitive per item, in frame ROOT
        let lines = |id: String, kind: LineType, thickness: f64, points: Vec<Point3>, rgba| SceneEntity {
            timestamp: timestamp(t),
            frame_id: root.clone(),
            id,
            lines: vec![LinePrimitive {
                r#type: kind as i32,
                pose: identity_pose(),
                thickness,
                scale_invariant: false,
                points,
                color: Some(colour(rgba)),
                colors: Vec::new(),
                indices: Vec::new(),
            }],
            ..Default::default()
        };
        if !scene.tendons.is_empty() {
            let tendons = SceneUpdate {
                deletions: Vec::new(),
                entities: scene
                    .tendons
                    .iter()
                    .zip(&frame.tendons)
                    .map(|(name, line)| {
                        lines(
                            format!("tendons/{name}/centreline"),
                            LineType::LineStrip,
                            0.0012,
                            line.iter().map(point).collect(),
                            CENTRELINE,
                        )
                    })
                    .collect(),
            };
            let data = encode(&tendons, "tendon scene update")?;
            self.write(self.channels.tendons, t, &data)?;
        }
        if let Some(channel) = self.channels.fibers {
            let fibers = SceneUpdate {
                deletions: Vec::new(),
                entities: scene
                    .fibers
                    .iter()
                    .zip(&frame.fibers)
                    .map(|(name, arrows)| {
                        let segments = arrows
                            .origins
                            .iter()
                            .zip(&arrows.vectors)
                            .flat_map(|(o, v)| [*o, *o + *v])
                            .map(|p| point(&p))
                            .collect();
                        lines(
                            format!("muscles/{name}/fibers"),
                            LineType::LineList,
                            0.0004,
                            segments,
                            FIBER,
                        )
                    })
                    .collect(),
            };
            let data = encode(&fibers, "fiber scene update")?;
            self.write(channel, t, &data)?;
        }
        let named: serde_json::Map<String, serde_json::Value> = frame
            .stats
            .named()
            .iter()
            .map(|(k, v)| (k.to_string(), serde_json::json!(v)))
            .collect();
        let stats = serde_json::json!({"frame": frame.index, "sim_time": frame.sim_time, "stats": named});
        let data = serde_json::to_vec(&stats).map_err(|e| RecordError::Encode {
            what: "stats".into(),
            message: e.to_string(),
        })?;
        self.write(self.channels.stats, t, &data)?;
        if let Some((_, contact)) = self.channels.objects {
            let objects: Vec<serde_json::Value> = scene
                .objects
                .iter()
                .zip(&frame.objects)
                .map(|(o, f)| {
                    serde_json::json!({
                        "name": o.name,
                        "force_n": f.force.to_array(),
                        "torque_nm": f.torque.to_array(),
                        "normal_force_n": f.normal_force,
                        "contact_area_m2": f.contact_area,
                        "max_depth_m": f.max_depth,
                        "contact_points_m": f.contact_points.iter().map(|p| p.to_array()).collect::<Vec<_>>(),
                    })
                })
                .collect();
            let msg = serde_json::json!({"frame": frame.index, "sim_time": frame.sim_time, "objects": objects});
            let data = serde_json::to_vec(&msg).map_err(|e| RecordError::Encode {
                what: "object contact".into(),
                message: e.to_string(),
            })?;
            self.write(contact, t, &data)?;
        }
        // close the chunk: everything up to this frame survives an interrupted run
        self.writer()?.flush()?;
        Ok(())
    }

    fn close(&mut self) -> Result<Option<u64>, RecordError> {
        let Some(mut w) = self.writer.take() else {
            return Ok(None);
        };
        w.finish()?;
        let mut inner = w.into_inner();
        std::io::Write::flush(&mut inner).map_err(|source| RecordError::Io {
            path: self.path.clone(),
            source,
        })?;
        drop(inner);
        Ok(std::fs::metadata(&self.path).ok().map(|m| m.len()))
    }
}
