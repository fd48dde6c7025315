//! The rerun sink: a recording as a rerun `.rrd` file, or streamed to a
//! spawned or already running viewer (rerun 0.36).
//!
//! Entities (with `ROOT` = [`SceneDescription::root`]):
//! - `ROOT/bones/<bone>`: the bone's `Mesh3D` in its own frame, static; a
//!   `Transform3D` (world from bone) every frame;
//! - `ROOT/skin`, `ROOT/muscles/<organ>`, `ROOT/tendons/<group>`: the organ
//!   surface's `Mesh3D` — triangle indices static, vertex positions, normals
//!   (the viewer does not compute them) and strain colours every frame;
//! - `ROOT/tendons/<group>/centreline`: `LineStrips3D` every frame;
//! - `ROOT/muscles/<organ>/fibers`: `Arrows3D` of the deformed fibers every
//!   frame ([`crate::runtime::output::FiberSamples`]);
//! - `stats/<quantity>`: `Scalars` of the step statistics
//!   ([`crate::runtime::StepStats::named`]: Newton iterations, residual,
//!   solve and step time in ms, energy, inverted tets, line-search stalls,
//!   clamped strains and joints, converged).
//!
//! Timelines: `frame` (sequence) and `sim_time` (duration, s). A blueprint is
//! sent first: the 3D view of everything, a second 3D view without the skin
//! (bones, muscles and tendons visible) when there is an envelope, and a row
//! of time-series plots; the 3D views look at the palm side with y (distal) up.

use std::path::PathBuf;

use rerun::blueprint::components::PanelState;
use rerun::blueprint::{
    Blueprint, BlueprintActivation, BlueprintPanel, ContainerLike, Horizontal, SelectionPanel, Spatial3DView,
    TimePanel, TimeSeriesView, Vertical,
};
use rerun::external::re_log_types::{ApplicationId, LogMsg, StoreKind};
use rerun::external::re_sdk_types::blueprint::archetypes::EyeControls3D;
use rerun::{Arrows3D, LineStrips3D, Mesh3D, Points3D, RecordingStream, RecordingStreamBuilder, Scalars, Transform3D};

use super::colormap::{self, BONE, CENTRELINE, CONTACT, FIBER, OBJECT};
use super::{RecordError, Sink, organ_path};
use crate::math::rotation_of;
use crate::model::OrganKind;
use crate::runtime::{Frame, SceneDescription};

/// Where the rerun data goes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RerunTarget {
    /// An `.rrd` file.
    File(PathBuf),
    /// Spawn a viewer (the `rerun` executable on PATH, `pip install rerun-sdk==0.36.3`) and stream to it.
    Spawn,
    /// Stream to a running viewer at this gRPC URL
    /// (`None`: the default, `rerun+http://127.0.0.1:9876/proxy`).
    Connect(Option<String>),
}

/// Why a live viewer is not ready to stream to ([`RerunTarget::ready`]).
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    /// There is no `rerun` executable on PATH to spawn.
    #[error(
        "there is no `rerun` executable on PATH to spawn the viewer with; it comes with the Python package \
         rerun-sdk==0.36.3: `pip install rerun-sdk==0.36.3`, or use the venv of `bash scripts/test.sh`: \
         export PATH=\"$HOME/.cache/handsim-venv/bin:$PATH\""
    )]
    NotOnPath,
    /// The viewer could not be started.
    #[error("could not spawn the rerun viewer: {0}")]
    Spawn(String),
    /// The spawned viewer is not listening.
    #[error(
        "the spawned rerun viewer is not listening on 127.0.0.1:{port} after {seconds} s: did it fail to start \
         (no display? its output is above)? Start a viewer yourself (`rerun`) and connect to it instead"
    )]
    NotListening {
        /// The port it was told to listen on.
        port: u16,
        /// How long it was waited for.
        seconds: u64,
    },
    /// The URL is not a rerun gRPC proxy URL.
    #[error("{url}: not a rerun viewer URL (rerun+http://HOST:PORT/proxy): {message}")]
    BadUrl {
        /// The URL.
        url: String,
        /// Why.
        message: String,
    },
    /// Nothing listens at the URL's address.
    #[error(
        "no rerun viewer is listening at {url} ({message}); start one there first (`rerun`, or `rerun --port PORT`)"
    )]
    Unreachable {
        /// The URL.
        url: String,
        /// The connection error.
        message: String,
    },
}

/// How long [`RerunTarget::ready`] waits for a spawned viewer to listen
/// after rerun's `spawn` has waited (about 6 s).
/// Length of the force arrow drawn on an object per newton of the skin's
/// push, m/N (1 N: a 1 mm arrow; a 60 N grip: 6 cm).
const FORCE_SCALE: f64 = 0.001;

const VIEWER_WAIT: std::time::Duration = std::time::Duration::from_secs(5);

impl RerunTarget {
    /// The target, checked before a long run so that a viewer that cannot be
    /// started or reached is reported at once (the rerun SDK itself retries
    /// in the background and reports it only when the stream is flushed):
    /// [`RerunTarget::Spawn`] starts the viewer now, as rerun's `spawn` does
    /// (or finds one already listening on rerun's default port, 9876), waits
    /// for it to listen, and becomes [`RerunTarget::Connect`] to it;
    /// [`RerunTarget::Connect`] checks that something accepts connections at
    /// the URL's host and port. [`RerunTarget::File`] is returned as it is.
    pub fn ready(self) -> Result<Self, ViewerError> {
        match self {
            RerunTarget::File(_) => Ok(self),
            RerunTarget::Spawn => {
                let start = std::time::Instant::now();
                let opts = rerun::SpawnOptions {
                    wait_for_bind: true,
                    ..Default::default()
                };
                let port = match rerun::spawn(&opts) {
                    Ok(info) => info.port,
                    Err(rerun::SpawnError::ExecutableNotFoundInPath { .. }) => return Err(ViewerError::NotOnPath),
                    Err(e) => return Err(ViewerError::Spawn(e.to_string())),
                };
                let url = format!("rerun+http://127.0.0.1:{port}/proxy");
                wait_for(&url, VIEWER_WAIT).map_err(|_| ViewerError::NotListening {
                    port,
                    seconds: start.elapsed().as_secs(),
                })?;
                Ok(RerunTarget::Connect(Some(url)))
            }
            RerunTarget::Connect(url) => {
                let shown = url.clone().unwrap_or_else(|| rerun::DEFAULT_CONNECT_URL.to_owned());
                wait_for(&shown, std::time::Duration::from_secs(2))?;
                Ok(RerunTarget::Connect(url))
            }
        }
    }
}

/// Waits up to `wait` for something to accept a TCP connection at the host and port of the gRPC `url`.
fn wait_for(url: &str, wait: std::time::Duration) -> Result<(), ViewerError> {
    use rerun::external::re_uri::RedapUri;
    use std::net::{TcpStream, ToSocketAddrs};
    let bad = |message: String| ViewerError::BadUrl {
        url: url.to_owned(),
        message,
    };
    let origin = match url.parse::<RedapUri>() {
        Ok(RedapUri::Proxy(uri)) => uri.origin,
        Ok(_) => return Err(bad("the path must be /proxy".into())),
        Err(e) => return Err(bad(e.to_string())),
    };
    let start = std::time::Instant::now();
    loop {
        let addrs = format!("{}:{}", origin.format_host(), origin.port)
            .to_socket_addrs()
            .map_err(|e| bad(e.to_string()))?;
        let mut last = "no address".to_owned();
        for addr in addrs {
            match TcpStream::connect_timeout(&addr, std::time::Duration::from_millis(500)) {
                Ok(_) => return Ok(()),
                Err(e) => last = e.to_string(),
            }
        }
        if start.elapsed() >= wait {
            return Err(ViewerError::Unreachable {
                url: url.to_owned(),
                message: last,
            });
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
    }
}

/// Statistics shown as plots in the blueprint (all of [`StepStats::named`](crate::runtime::StepStats::named) are logged).
/// Statistics shown as plots in the blueprint (all of [`crate::runtime::StepStats::named`] are logged).
pub const PLOTTED_STATS: [&str; 5] = ["newton_iterations", "residual", "step_ms", "energy", "inverted_tets"];

/// Writes a recording with the rerun SDK.
#[derive(Debug)]
pub struct RerunSink {
    target: RerunTarget,
    rec: Option<RecordingStream>,
}

impl RerunSink {
    /// A sink for `target`; the stream opens in [`Sink::begin`] (the application id is the scene name).
    pub fn new(target: RerunTarget) -> Self {
        Self { target, rec: None }
    }

    fn rec(&self) -> Result<&RecordingStream, RecordError> {
        self.rec
            .as_ref()
            .ok_or_else(|| RecordError::WriterStopped("rerun sink used before begin".into()))
    }
}

/// The viewer layout for `scene`, and the blueprint paths of its 3D views.
pub fn blueprint(scene: &SceneDescription) -> (Blueprint, Vec<String>) {
    let root = format!("/{}", scene.root);
    let mut views: Vec<ContainerLike> = vec![
        Spatial3DView::new(scene.root.as_str())
            .with_origin(root.as_str())
            .into(),
    ];
    if scene.organs.iter().any(|o| o.kind == OrganKind::Envelope) {
        views.push(
            Spatial3DView::new("bones, muscles, tendons")
                .with_origin(root.as_str())
                .with_contents(["$origin/**", "- $origin/skin/**"])
                .into(),
        );
    }
    let view_paths = views
        .iter()
        .filter_map(|v| match v {
            ContainerLike::View(v) => Some(v.blueprint_path().to_string()),
            _ => None,
        })
        .collect();
    let plots: Vec<ContainerLike> = PLOTTED_STATS
        .iter()
        .map(|s| TimeSeriesView::new(*s).with_origin(format!("/stats/{s}")).into())
        .collect();
    let layout =
        Vertical::new([Horizontal::new(views).into(), Horizontal::new(plots).into()]).with_row_shares([3.0, 1.0]);
    (
        Blueprint::new(layout)
            .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
            .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
            .with_time_panel(
                TimePanel::new()
                    .with_timeline("frame")
                    .with_state(PanelState::Collapsed),
            ),
        view_paths,
    )
}

/// Sends the blueprint of `scene` to `rec`, with the scene's camera in every 3D view.
///
/// rerun 0.36's Rust blueprint API has no setter for a 3D view's eye (Python's
/// `EyeControls3D` property), so the blueprint is rendered into a memory
/// stream first, the `EyeControls3D` of each view is logged into the same
/// blueprint store by hand, and everything is sent with one activation command.
fn send_blueprint(rec: &RecordingStream, scene: &SceneDescription) -> Result<(), RecordError> {
    let (bp, view_paths) = blueprint(scene);
    let Some(camera) = scene.camera else {
        bp.send(rec, BlueprintActivation::default())?;
        return Ok(());
    };
    let (mem, storage) = RecordingStreamBuilder::new(ApplicationId::new_or_unknown(scene.name.clone())).memory()?;
    bp.send(&mem, BlueprintActivation::default())?;
    mem.flush_blocking()
        .map_err(|e| RecordError::WriterStopped(format!("rerun flush: {e}")))?;
    let mut msgs = Vec::new();
    let mut activation = None;
    for msg in storage.take() {
        match msg {
            LogMsg::BlueprintActivationCommand(cmd) => activation = Some(cmd),
            m if m.store_id().kind() == StoreKind::Blueprint => msgs.push(m),
            _ => {}
        }
    }
    let Some(activation) = activation else {
        return Err(RecordError::WriterStopped(
            "the rerun blueprint has no activation command".into(),
        ));
    };
    let (eye, eye_storage) = RecordingStreamBuilder::new(ApplicationId::new_or_unknown(scene.name.clone()))
        .recording_id(activation.blueprint_id.recording_id().clone())
        .blueprint()
        .memory()?;
    eye.set_time_sequence("blueprint", 0);
    for path in &view_paths {
        eye.log(
            format!("{path}/EyeControls3D"),
            &EyeControls3D::new()
                .with_position(camera.position.to_array())
                .with_look_target(camera.look_target.to_array())
                .with_eye_up(camera.up.to_array()),
        )?;
    }
    eye.flush_blocking()
        .map_err(|e| RecordError::WriterStopped(format!("rerun flush: {e}")))?;
    for mut msg in eye_storage.take() {
        if let LogMsg::ArrowMsg(..) = msg {
            msg.set_store_id(activation.blueprint_id.clone());
            msgs.push(msg);
        }
    }
    rec.send_blueprint(msgs, activation);
    Ok(())
}

impl Sink for RerunSink {
    fn name(&self) -> &str {
        "rerun"
    }

    fn begin(&mut self, scene: &SceneDescription) -> Result<(), RecordError> {
        let builder = RecordingStreamBuilder::new(ApplicationId::new_or_unknown(scene.name.clone()));
        let rec = match &self.target {
            RerunTarget::File(path) => builder.save(path).map_err(|e| RecordError::Io {
                path: path.clone(),
                source: std::io::Error::other(e.to_string()),
            })?,
            RerunTarget::Spawn => builder.spawn()?,
            RerunTarget::Connect(None) => builder.connect_grpc()?,
            RerunTarget::Connect(Some(url)) => builder.connect_grpc_opts(url.as_str())?,
        };
        send_blueprint(&rec, scene)?;
        let root = &scene.root;
        // hand frame: x radial, y distal, z palmar (right-handed, y up)
        rec.log_static(root.as_str(), &rerun::ViewCoordinates::RIGHT_HAND_Y_UP())?;
        for bone in &scene.bones {
            rec.log_static(
                format!("{root}/bones/{}", bone.name),
                &Mesh3D::new(bone.vertices.iter().map(|v| v.to_array()))
                    .with_triangle_indices(bone.triangles.iter().copied())
                    .with_vertex_normals(bone_normals(&bone.vertices, &bone.triangles))
                    .with_albedo_factor(BONE),
            )?;
        }
        for object in &scene.objects {
            rec.log_static(
                format!("{root}/objects/{}", object.name),
                &Mesh3D::new(object.vertices.iter().map(|v| v.to_array()))
                    .with_triangle_indices(object.triangles.iter().copied())
                    .with_vertex_normals(bone_normals(&object.vertices, &object.triangles))
                    .with_albedo_factor(OBJECT),
            )?;
        }
        for (i, organ) in scene.organs.iter().enumerate() {
            rec.log_static(
                format!("{root}/{}", organ_path(scene, i)),
                &Mesh3D::update_fields().with_triangle_indices(organ.triangles.iter().copied()),
            )?;
        }
        let mut info = String::new();
        for (k, v) in &scene.metadata {
            info.push_str(&format!("- **{k}**: {v}\n"));
        }
        rec.log_static(
            "model",
            &rerun::TextDocument::new(format!("# {}\n\n{info}", scene.name))
                .with_media_type(rerun::MediaType::markdown()),
        )?;
        self.rec = Some(rec);
        Ok(())
    }

    fn frame(&mut self, scene: &SceneDescription, frame: &Frame) -> Result<(), RecordError> {
        let rec = self.rec()?;
        let root = &scene.root;
        rec.set_time_sequence("frame", frame.index as i64);
        rec.set_duration_secs("sim_time", frame.sim_time);
        for (bone, t) in scene.bones.iter().zip(&frame.bones) {
            let v = t.translation.as_vec3();
            let q = rotation_of(t).as_quat();
            rec.log(
                format!("{root}/bones/{}", bone.name),
                &Transform3D::from_translation_rotation(v.to_array(), rerun::Quaternion::from_xyzw(q.to_array())),
            )?;
        }
        for (i, (organ, data)) in scene.organs.iter().zip(&frame.organs).enumerate() {
            rec.log(
                format!("{root}/{}", organ_path(scene, i)),
                &Mesh3D::update_fields()
                    .with_vertex_positions(data.positions.iter().map(|p| p.to_array()))
                    .with_vertex_normals(data.normals.iter().map(|n| n.to_array()))
                    .with_vertex_colors(colormap::strain_colours(organ.kind, &data.strain, scene.strain_range)),
            )?;
        }
        for (name, line) in scene.tendons.iter().zip(&frame.tendons) {
            rec.log(
                format!("{root}/tendons/{name}/centreline"),
                &LineStrips3D::new([line.iter().map(|p| p.to_array()).collect::<Vec<_>>()])
                    .with_radii([0.0006f32])
                    .with_colors([CENTRELINE]),
            )?;
        }
        for (name, arrows) in scene.fibers.iter().zip(&frame.fibers) {
            rec.log(
                format!("{root}/muscles/{name}/fibers"),
                &Arrows3D::from_vectors(arrows.vectors.iter().map(|v| v.to_array()))
                    .with_origins(arrows.origins.iter().map(|o| o.to_array()))
                    .with_radii([0.0002f32])
                    .with_colors([FIBER]),
            )?;
        }
        for (object, data) in scene.objects.iter().zip(&frame.objects) {
            let v = data.pose.translation.as_vec3();
            let q = rotation_of(&data.pose).as_quat();
            rec.log(
                format!("{root}/objects/{}", object.name),
                &Transform3D::from_translation_rotation(v.to_array(), rerun::Quaternion::from_xyzw(q.to_array())),
            )?;
            // in the hand frame, beside the object (its entity moves with it)
            rec.log(
                format!("{root}/contacts/{}/points", object.name),
                &Points3D::new(data.contact_points.iter().map(|p| p.to_array()))
                    .with_radii([0.0006f32])
                    .with_colors([CONTACT]),
            )?;
            let force = (data.force * FORCE_SCALE).as_vec3();
            rec.log(
                format!("{root}/contacts/{}/force", object.name),
                &Arrows3D::from_vectors([force.to_array()])
                    .with_origins([v.to_array()])
                    .with_radii([0.0008f32])
                    .with_colors([CONTACT]),
            )?;
            rec.log(
                format!("stats/objects/{}/force_n", object.name),
                &Scalars::single(data.force.length()),
            )?;
            rec.log(
                format!("stats/objects/{}/normal_force_n", object.name),
                &Scalars::single(data.normal_force),
            )?;
            rec.log(
                format!("stats/objects/{}/contact_area_mm2", object.name),
                &Scalars::single(data.contact_area * 1e6),
            )?;
        }
        for (quantity, value) in frame.stats.named() {
            rec.log(format!("stats/{quantity}"), &Scalars::single(value))?;
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<Option<u64>, RecordError> {
        let Some(rec) = self.rec.take() else {
            return Ok(None);
        };
        rec.flush_blocking().map_err(|e| match &self.target {
            // a full disk shows here: name the file
            RerunTarget::File(path) => RecordError::Io {
                path: path.clone(),
                source: std::io::Error::other(format!("rerun could not write it: {e}")),
            },
            _ => RecordError::WriterStopped(format!("rerun flush: {e}")),
        })?;
        drop(rec);
        Ok(match &self.target {
            RerunTarget::File(path) => std::fs::metadata(path).ok().map(|m| m.len()),
            _ => None,
        })
    }
}

/// Area-weighted vertex normals of a small static mesh.
fn bone_normals(vertices: &[glam::Vec3], triangles: &[[u32; 3]]) -> Vec<[f32; 3]> {
    let pos: Vec<nalgebra::Vector3<f64>> = vertices.iter().map(|v| crate::math::vector3(v.as_dvec3())).collect();
    crate::fem::topology::surface_vertex_normals(&pos, triangles)
        .iter()
        .map(|n| [n.x as f32, n.y as f32, n.z as f32])
        .collect()
}
