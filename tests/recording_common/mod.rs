//! Shared helpers of the recording tests: a small synthetic scene (two bones,
//! a skin box around a muscle spindle with fibers along it, one tendon line,
//! the step statistics) whose frames
//! stretch the tissue and turn the distal bone, and the Python tools that read
//! recordings back (`HANDSIM_PYTHON`, set up by `.ci/run`).
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

use handsim::fem::Material;
use handsim::fem::topology::boundary_faces;
use handsim::model::OrganKind;
use handsim::procedural::{box_grid, spindle};
use handsim::runtime::output::fibers::FiberSamples;
use handsim::runtime::output::surface::SurfaceMap;
use handsim::runtime::{BoneMesh, Frame, SceneDescription, StepSeconds, StepStats};
use handsim::solver::QuasistaticProblem;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// Bones of the synthetic scene.
pub const BONES: [&str; 2] = ["proximal", "distal"];

/// A small scene and the problems its organs come from.
pub struct Synthetic {
    pub scene: SceneDescription,
    problems: Vec<QuasistaticProblem>,
    maps: Vec<SurfaceMap>,
    /// The spindle's fibers (along y).
    pub fibers: FiberSamples,
}

fn cube(size: f32) -> BoneMesh {
    let v = |x: f32, y: f32, z: f32| glam::Vec3::new(x, y, z) * size;
    let vertices = vec![
        v(0., 0., 0.),
        v(1., 0., 0.),
        v(1., 1., 0.),
        v(0., 1., 0.),
        v(0., 0., 1.),
        v(1., 0., 1.),
        v(1., 1., 1.),
        v(0., 1., 1.),
    ];
    let triangles = vec![
        [0, 2, 1],
        [0, 3, 2],
        [4, 5, 6],
        [4, 6, 7],
        [0, 1, 5],
        [0, 5, 4],
        [1, 2, 6],
        [1, 6, 5],
        [2, 3, 7],
        [2, 7, 6],
        [3, 0, 4],
        [3, 4, 7],
    ];
    BoneMesh {
        name: String::new(),
        vertices,
        triangles,
    }
}

/// The synthetic scene.
pub fn synthetic() -> Synthetic {
    let material = Material::stable_neo_hookean(1e4, 0.45).unwrap();
    let skin = box_grid(Vector3::new(0.02, 0.06, 0.02), [2, 4, 2]).unwrap().mesh;
    let muscle = spindle(0.05, 0.006, 0.003, 2, 4).unwrap().mesh;
    let problems = vec![
        QuasistaticProblem::new(skin, material),
        QuasistaticProblem::new(muscle, material),
    ];
    let maps: Vec<SurfaceMap> = problems
        .iter()
        .zip([("skin", OrganKind::Envelope), ("belly", OrganKind::Muscle)])
        .map(|(p, (name, kind))| SurfaceMap::new(name, kind, p, 0..p.mesh.n_tets(), boundary_faces(&p.mesh.tets)))
        .collect();
    let mut scene = SceneDescription::new("handsim_test_synthetic");
    scene.bones = BONES
        .iter()
        .map(|n| BoneMesh {
            name: n.to_string(),
            ..cube(0.01)
        })
        .collect();
    scene.organs = maps.iter().map(SurfaceMap::description).collect();
    scene.tendons = vec!["flexor".into()];
    let along = vec![Vector3::y(); problems[1].mesh.n_tets()];
    let fibers = FiberSamples::new("belly", &problems[1].mesh, 0, &along);
    scene.fibers = vec!["belly".into()];
    scene.metadata.insert("model".into(), "synthetic test scene".into());
    Synthetic {
        scene,
        problems,
        maps,
        fibers,
    }
}

impl Synthetic {
    /// Bone transforms of frame `i`: the proximal bone at rest, the distal one
    /// 30 mm further along y and turned by 0.1·i rad about x.
    pub fn bones(i: u64) -> Vec<Isometry3<f64>> {
        vec![
            Isometry3::identity(),
            Isometry3::from_parts(
                Translation3::new(0.0, 0.03, 0.0),
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.1 * i as f64),
            ),
        ]
    }

    /// Frame `i`: the tissue stretched by 2·i % along y, sim time i/30 s.
    pub fn frame(&self, i: u64) -> Frame {
        let stretch = 1.0 + 0.02 * i as f64;
        let positions: Vec<Vec<Vector3<f64>>> = self
            .problems
            .iter()
            .map(|p| {
                p.mesh
                    .vertices
                    .iter()
                    .map(|v| Vector3::new(v.x, v.y * stretch, v.z))
                    .collect()
            })
            .collect();
        let organs = self
            .problems
            .iter()
            .zip(&self.maps)
            .zip(&positions)
            .map(|((p, m), x)| m.frame(p, x, &[], Vector3::zeros()))
            .collect();
        let fibers = vec![self.fibers.arrows(&self.problems[1].mesh, &positions[1])];
        let tendon = (0..5)
            .map(|k| glam::Vec3::new(0.0, 0.01 * k as f32 * stretch as f32, 0.012))
            .collect();
        Frame {
            index: i,
            time: i as f64 / 30.0,
            sim_time: i as f64 / 30.0,
            bones: Self::bones(i).iter().map(handsim::math::daffine3).collect(),
            organs,
            tendons: vec![tendon],
            fibers,
            stats: StepStats {
                frame: i,
                time: i as f64 / 30.0,
                newton_iterations: 3 + i as usize,
                converged: true,
                residual: 1e-7,
                seconds: StepSeconds {
                    total: 0.01 * i as f64,
                    ..StepSeconds::default()
                },
                energy: 0.5 * i as f64,
                ..StepStats::default()
            },
            ..Frame::default()
        }
    }
}

/// The Python with rerun-sdk, mcap and mcap-protobuf-support: `HANDSIM_PYTHON`,
/// else `python3`. Without them: panics when `CI` is set, otherwise prints how
/// to install them and returns `None` (the test then checks nothing more).
pub fn python_tools() -> Option<PathBuf> {
    let python = PathBuf::from(std::env::var_os("HANDSIM_PYTHON").unwrap_or_else(|| "python3".into()));
    let ok = Command::new(&python)
        .args(["-c", "import rerun, mcap, mcap_protobuf, google.protobuf"])
        .output()
        .is_ok_and(|o| o.status.success());
    if ok {
        return Some(python);
    }
    let msg = format!(
        "the recording tests need Python with rerun-sdk==0.36.3, mcap, mcap-protobuf-support and protobuf \
         ({} has not). Run .ci/run once, or: python3 -m venv ~/.cache/handsim-venv && \
         ~/.cache/handsim-venv/bin/pip install rerun-sdk==0.36.3 mcap mcap-protobuf-support protobuf && \
         export HANDSIM_PYTHON=~/.cache/handsim-venv/bin/python",
        python.display()
    );
    if std::env::var_os("CI").is_some() {
        panic!("{msg}");
    }
    // straight to stderr, past the test harness's output capture, so that it shows
    use std::io::Write;
    let bang = "!".repeat(76);
    let _ = writeln!(
        std::io::stderr(),
        "\n{bang}\n!!! SKIPPING the checks with the real tools: {msg}\n{bang}\n"
    );
    None
}

/// Runs `python args...`; returns stdout, panics with stderr on failure.
pub fn run(python: &Path, args: &[&str]) -> String {
    let out = Command::new(python).args(args).output().expect("run python");
    assert!(
        out.status.success(),
        "{} {:?} failed ({}):\n{}\n{}",
        python.display(),
        args,
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Runs one of the scripts in `tests/py/` and parses its JSON output.
pub fn run_script(python: &Path, script: &str, args: &[&str]) -> serde_json::Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/py").join(script);
    let path = path.to_string_lossy().into_owned();
    let mut all = vec![path.as_str()];
    all.extend_from_slice(args);
    let out = run(python, &all);
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{script}: not JSON ({e}):\n{out}"))
}

/// Runs the `rerun` command of the Python package (`python -m rerun ARGS`), analytics off.
pub fn rerun_cli(python: &Path, args: &[&str]) -> String {
    let _ = Command::new(python)
        .args(["-m", "rerun", "analytics", "disable"])
        .output();
    let mut all = vec!["-m", "rerun"];
    all.extend_from_slice(args);
    run(python, &all)
}
