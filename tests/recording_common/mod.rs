//! Shared helpers of the recording tests: a small synthetic scene (two bones,
//! a skin box around a muscle spindle with fibers along it, one tendon line,
//! the step statistics) whose frames
//! stretch the tissue and turn the distal bone, and the Python tools that read
//! recordings back (`HANDSIM_PYTHON`, set up by `scripts/test.sh`).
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

/// The Python packages that the checks with the real tools import.
pub const PY_PACKAGES: &str = "rerun-sdk==0.36.3, mcap, mcap-protobuf-support and protobuf";

/// The opt-out: with `HANDSIM_SKIP_REAL_TOOLS=1` the checks with the real
/// tools are skipped, installed or not (one line on stderr each).
pub const SKIP_VAR: &str = "HANDSIM_SKIP_REAL_TOOLS";

/// The Python with [`PY_PACKAGES`] that reads recordings back:
/// `HANDSIM_PYTHON`, else `python3`. The one place that decides whether a
/// check with the real tools runs: `None` (skip, with a one-line notice) only
/// when the user opted out with `HANDSIM_SKIP_REAL_TOOLS=1`; without the
/// opt-out, a Python without the packages (or a rerun-sdk other than 0.36.3)
/// fails the test with a message that says how to get them
/// (`bash scripts/test.sh` sets them up).
pub fn python_tools() -> Option<PathBuf> {
    // straight to stderr, past the test harness's output capture, so that it shows
    use std::io::Write;
    if std::env::var_os(SKIP_VAR).is_some_and(|v| v == "1") {
        let _ = writeln!(
            std::io::stderr(),
            "skipping the checks with the real tools ({SKIP_VAR}=1; `bash scripts/test.sh` runs them)"
        );
        return None;
    }
    let from_env = std::env::var_os("HANDSIM_PYTHON");
    let python = PathBuf::from(from_env.clone().unwrap_or_else(|| "python3".into()));
    let check = "import rerun, mcap, mcap_protobuf, google.protobuf, importlib.metadata as m; \
                 v = m.version('rerun-sdk'); assert v == '0.36.3', f'rerun-sdk {v}, not 0.36.3'";
    let why = match Command::new(&python).args(["-c", check]).output() {
        Ok(o) if o.status.success() => return Some(python),
        Ok(o) => String::from_utf8_lossy(&o.stderr)
            .lines()
            .rev()
            .find(|l| !l.trim().is_empty())
            .unwrap_or("it failed")
            .trim()
            .to_owned(),
        Err(e) => format!("cannot run it: {e}"),
    };
    let which = match from_env {
        Some(_) => format!("HANDSIM_PYTHON={}", python.display()),
        None => "python3 (HANDSIM_PYTHON is not set)".to_owned(),
    };
    panic!(
        "this check reads the recording back with the real rerun and MCAP tools: a Python with {PY_PACKAGES}. \
         {which} lacks them ({why}).\n\
         Run the tests with `bash scripts/test.sh` (it installs them into a venv, ~/.cache/handsim-venv, once), \
         or set HANDSIM_PYTHON to a python that has them; to skip these checks, set {SKIP_VAR}=1."
    );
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

/// The `rerun` executable of the Python package itself (not its Python
/// launcher script: killing that would leave the real `rerun` running).
pub fn rerun_binary(python: &Path) -> PathBuf {
    let out = run(
        python,
        &[
            "-c",
            "import os, rerun_cli; print(os.path.join(os.path.dirname(rerun_cli.__file__), 'rerun'))",
        ],
    );
    let path = PathBuf::from(out.trim());
    assert!(path.is_file(), "no rerun executable at {}", path.display());
    path
}
