//! The `handsim` binary: `check` validates a TetGen mesh and names the file
//! on errors; `play --spawn | --connect [URL]` streams to a live rerun viewer
//! besides the files (checked with a real, headless rerun server on the
//! loopback interface).

mod common;
mod recording_common;

use std::net::{Ipv4Addr, TcpListener};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use handsim::fem::mesh_io::write_tetgen;
use handsim::procedural::box_grid;
use nalgebra::Vector3;

#[test]
fn check_reports_a_valid_mesh_and_rejects_a_broken_one() {
    let dir = std::env::temp_dir().join(format!("handsim-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let stem = dir.join("bar");
    let grid = box_grid(Vector3::new(0.01, 0.01, 0.03), [1, 1, 3]).unwrap();
    write_tetgen(&grid.mesh, &stem).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_handsim"))
        .arg("check")
        .arg(&stem)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("16 vertices, 18 tets"), "{text}");
    // corrupt the element file: refer to a vertex that does not exist
    let ele = stem.with_extension("ele");
    let broken = std::fs::read_to_string(&ele).unwrap().replacen(" 0 ", " 99 ", 1);
    std::fs::write(&ele, broken).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_handsim"))
        .arg("check")
        .arg(stem.with_extension("node"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("bar.ele"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

fn handsim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_handsim")).args(args).output().unwrap()
}

fn text(out: &Output) -> String {
    format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// A port of 127.0.0.1 that nothing listens on (bound by the system, then freed).
fn free_port() -> u16 {
    TcpListener::bind((Ipv4Addr::LOCALHOST, 0))
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

#[test]
fn play_refuses_spawn_with_connect() {
    let out = handsim(&["play", "--motion", "m.csv", "--spawn", "--connect"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("cannot be used with"), "{}", text(&out));
}

/// `--connect URL` parses; with nothing listening there the run stops at
/// once (before the model loads) and says so.
#[test]
fn play_connect_to_a_port_without_a_viewer_fails_at_once() {
    let url = format!("rerun+http://127.0.0.1:{}/proxy", free_port());
    let start = Instant::now();
    let out = handsim(&[
        "play",
        "--motion",
        "no-such-motion.csv",
        "--no-record",
        "--connect",
        &url,
    ]);
    let all = text(&out);
    assert!(!out.status.success(), "{all}");
    if cfg!(feature = "rerun") {
        assert!(
            all.contains(&format!("--connect: no rerun viewer is listening at {url}")),
            "{all}"
        );
        assert!(start.elapsed() < Duration::from_secs(30), "{:?}", start.elapsed());
        let out = handsim(&["play", "--motion", "m.csv", "--connect", "http://x/"]);
        assert!(text(&out).contains("not a rerun viewer URL"), "{}", text(&out));
    } else {
        assert!(all.contains("without the `rerun` cargo feature"), "{all}");
    }
}

#[cfg(not(feature = "rerun"))]
#[test]
fn play_spawn_without_the_rerun_feature_is_refused() {
    let out = handsim(&["play", "--motion", "m.csv", "--spawn"]);
    assert!(!out.status.success());
    assert!(
        text(&out).contains(
            "--spawn streams to a rerun viewer, but this handsim was built without the `rerun` cargo feature"
        ),
        "{}",
        text(&out)
    );
}

/// The runs with a live viewer (feature `rerun`).
#[cfg(feature = "rerun")]
mod live {
    use std::net::{Ipv4Addr, TcpStream};
    use std::path::{Path, PathBuf};
    use std::process::{Command, Stdio};
    use std::time::{Duration, Instant};

    use super::{common, free_port, handsim, recording_common, text};

    fn listening(port: u16) -> bool {
        TcpStream::connect_timeout(&(Ipv4Addr::LOCALHOST, port).into(), Duration::from_millis(300)).is_ok()
    }

    /// Runs `cmd` with its output to `log`, killed after `limit`; returns its exit status and output.
    fn run_bounded(mut cmd: Command, log: &Path, limit: Duration) -> (std::process::ExitStatus, String) {
        let file = std::fs::File::create(log).unwrap();
        let mut child = cmd
            .stdin(Stdio::null())
            .stdout(file.try_clone().unwrap())
            .stderr(file)
            .spawn()
            .unwrap();
        let start = Instant::now();
        let status = loop {
            if let Some(status) = child.try_wait().unwrap() {
                break status;
            }
            if start.elapsed() > limit {
                let _ = child.kill();
                let _ = child.wait();
                panic!(
                    "{cmd:?} ran past {limit:?}:\n{}",
                    std::fs::read_to_string(log).unwrap_or_default()
                );
            }
            std::thread::sleep(Duration::from_millis(100));
        };
        (status, std::fs::read_to_string(log).unwrap_or_default())
    }

    /// A motion of two frames at 10 fps (the index finger bends by 10°).
    fn tiny_motion(dir: &common::TempDir) -> PathBuf {
        dir.write("tiny.csv", "time,index_mcp_flexion\n0,0\n0.1,10\n")
    }

    /// `handsim play` of [`tiny_motion`] on the shipped model with `extra` arguments; panics unless it succeeds.
    fn play_tiny(dir: &common::TempDir, extra: &[&str], env_path: Option<&std::ffi::OsStr>) -> String {
        let motion = tiny_motion(dir);
        let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hand");
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_handsim"));
        cmd.arg("play")
            .arg("--motion")
            .arg(&motion)
            .arg("--model")
            .arg(&model)
            .args(["--fps", "10", "--out"])
            .arg(dir.path("out"))
            .args(extra);
        if let Some(path) = env_path {
            cmd.env("PATH", path);
        }
        let (status, out) = run_bounded(cmd, &dir.path("handsim.log"), Duration::from_secs(300));
        assert!(status.success(), "handsim play {extra:?}: {status}\n{out}");
        out
    }

    /// Waits until `path` exists and has stopped growing (a streaming `rerun --save` writes as data comes).
    fn settled(path: &Path) {
        let start = Instant::now();
        let mut last = None;
        while start.elapsed() < Duration::from_secs(10) {
            std::thread::sleep(Duration::from_millis(500));
            let len = std::fs::metadata(path).map(|m| m.len()).ok();
            if len.is_some_and(|l| l > 0) && len == last {
                return;
            }
            last = len;
        }
    }

    /// Checks the live recording against the file written in the same run:
    /// the same application id, entities and frames of the skin.
    fn same_recording(python: &Path, live: &Path, file: &Path) {
        let read = |p: &Path| recording_common::run_script(python, "check_rrd.py", &[&p.to_string_lossy()]);
        let (live, file) = (read(live), read(file));
        assert_eq!(
            live["recordings"][0]["application_id"], "handsim_tiny",
            "{}",
            live["recordings"]
        );
        assert_eq!(live["recordings"], file["recordings"]);
        let entities = |v: &serde_json::Value| -> Vec<String> {
            let mut e: Vec<String> = v["entities"]
                .as_object()
                .unwrap()
                .keys()
                .filter(|k| !k.starts_with("/__"))
                .cloned()
                .collect();
            e.sort();
            e
        };
        assert!(
            entities(&file).iter().any(|e| e == "/hand/skin"),
            "{:?}",
            entities(&file)
        );
        assert_eq!(entities(&live), entities(&file));
        let skin = |v: &serde_json::Value| {
            v["entities"]["/hand/skin"]["temporal"]["Mesh3D:vertex_positions"]["frames"].clone()
        };
        assert_eq!(skin(&live), serde_json::json!([0, 1]));
        assert_eq!(skin(&live), skin(&file));
    }

    /// A headless rerun gRPC server on a free loopback port that saves what it
    /// receives (`rerun --bind 127.0.0.1 --port P --save FILE`), killed on drop.
    struct Server(std::process::Child);

    impl Drop for Server {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }

    /// `--connect URL` streams the run to a real (headless) rerun server on a
    /// loopback port, and the files are still written: the server saves the same
    /// recording as the .rrd file.
    #[test]
    fn play_connect_streams_live_to_a_rerun_server_and_writes_the_files() {
        let Some(python) = recording_common::python_tools() else {
            return;
        };
        let dir = common::TempDir::new("cli-connect");
        let port = free_port();
        let live = dir.path("live.rrd");
        let log = std::fs::File::create(dir.path("server.log")).unwrap();
        let server = Server(
            Command::new(recording_common::rerun_binary(&python))
                .args(["--bind", "127.0.0.1", "--port", &port.to_string(), "--save"])
                .arg(&live)
                .stdin(Stdio::null())
                .stdout(log.try_clone().unwrap())
                .stderr(log)
                .spawn()
                .unwrap(),
        );
        let start = Instant::now();
        while !listening(port) {
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "rerun --port {port} does not listen"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
        let url = format!("rerun+http://127.0.0.1:{port}/proxy");
        let out = play_tiny(&dir, &["--connect", &url], None);
        assert!(out.contains("recorded 2 frames with rerun: streamed live"), "{out}");
        for ext in ["rrd", "mcap"] {
            assert!(dir.path(&format!("out/tiny.{ext}")).is_file(), "no tiny.{ext}:\n{out}");
        }
        settled(&live);
        drop(server);
        same_recording(&python, &live, &dir.path("out/tiny.rrd"));
    }

    /// Everything on rerun's default port 9876, in one test so that the steps do
    /// not race: `--connect` without a URL means that port; `--spawn` without a
    /// `rerun` on PATH says how to get one; `--spawn` runs the `rerun` on PATH
    /// (here a wrapper that makes it a headless server saving to a file) and
    /// streams to it. Skipped when something else listens on 9876.
    #[test]
    fn play_spawn_and_bare_connect_use_the_default_port() {
        use std::io::Write;
        if listening(9876) {
            let _ = writeln!(
                std::io::stderr(),
                "skipping the default-port checks of --spawn/--connect: something listens on 127.0.0.1:9876"
            );
            return;
        }
        let out = handsim(&["play", "--motion", "m.csv", "--connect"]);
        assert!(
            text(&out).contains("no rerun viewer is listening at rerun+http://127.0.0.1:9876/proxy"),
            "{}",
            text(&out)
        );

        let dir = common::TempDir::new("cli-spawn");
        let empty = dir.path("empty-path");
        std::fs::create_dir_all(&empty).unwrap();
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_handsim"));
        cmd.args(["play", "--motion", "m.csv", "--spawn"]).env("PATH", &empty);
        let out = cmd.output().unwrap();
        assert!(!out.status.success());
        assert!(
            text(&out).contains("--spawn: there is no `rerun` executable on PATH"),
            "{}",
            text(&out)
        );
        assert!(text(&out).contains("pip install rerun-sdk==0.36.3"), "{}", text(&out));

        let Some(python) = recording_common::python_tools() else {
            return;
        };
        // rerun's spawn runs `rerun --version`, then `rerun --port=9876 ...` detached:
        // the wrapper makes the second a headless server that saves what it gets
        let bin = dir.path("bin");
        std::fs::create_dir_all(&bin).unwrap();
        let live = dir.path("live.rrd");
        let pid = dir.path("rerun.pid");
        let real = recording_common::rerun_binary(&python);
        let wrapper = bin.join("rerun");
        std::fs::write(
            &wrapper,
            format!(
                "#!/bin/sh\ncase \"$1\" in --version) exec '{real}' --version;; esac\necho $$ > '{pid}'\n\
             exec '{real}' --bind 127.0.0.1 --save '{live}' \"$@\" > '{log}' 2>&1\n",
                real = real.display(),
                pid = pid.display(),
                live = live.display(),
                log = dir.path("server.log").display()
            ),
        )
        .unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&wrapper, std::fs::Permissions::from_mode(0o755)).unwrap();
        let path = std::env::join_paths(
            std::iter::once(bin.clone()).chain(std::env::split_paths(&std::env::var_os("PATH").unwrap_or_default())),
        )
        .unwrap();
        /// Kills the spawned (detached) server by its id.
        struct Spawned(PathBuf);
        impl Drop for Spawned {
            fn drop(&mut self) {
                if let Ok(pid) = std::fs::read_to_string(&self.0) {
                    let _ = Command::new("kill").arg(pid.trim()).status();
                }
            }
        }
        let spawned = Spawned(pid.clone());
        let out = play_tiny(&dir, &["--spawn"], Some(&path));
        assert!(out.contains("recorded 2 frames with rerun: streamed live"), "{out}");
        assert!(pid.is_file(), "the wrapper was not run:\n{out}");
        settled(&live);
        drop(spawned);
        same_recording(&python, &live, &dir.path("out/tiny.rrd"));
    }
}
