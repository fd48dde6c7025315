//! Recordings are never lost: `handsim play` writes its files under
//! temporary names and renames them into place when finished, so a bad
//! motion leaves an earlier recording intact; a second run on the same files
//! is refused; SIGINT stops the run after a frame with both files finished;
//! after SIGKILL, `handsim recover` turns the partial files into files the
//! ordinary seeking readers and `rerun rrd verify` accept.

mod recording_common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use recording_common::{python_tools, rerun_cli, run_script};

fn out_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("handsim-safety-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn model() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/hand")
        .display()
        .to_string()
}

/// A motion of `seconds` (index MCP 0 → 60°).
fn motion(dir: &Path, seconds: f64) -> PathBuf {
    let path = dir.join("m.csv");
    std::fs::write(&path, format!("time,index_mcp_flexion\n0,0\n{seconds},60\n")).unwrap();
    path
}

fn play(motion: &Path, out: &Path) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_handsim"));
    cmd.args(["play", "--model", &model(), "--motion"])
        .arg(motion)
        .arg("--out")
        .arg(out);
    cmd
}

fn text(out: &Output) -> String {
    format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// The partial files of a running play in `dir`.
fn partials(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with(".partial"))
        .collect();
    v.sort();
    v
}

/// Waits until the run's partial MCAP file holds a few frames (about 200 kB
/// each on the shipped hand).
fn wait_for_frames(child: &mut Child, dir: &Path) {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("play ended early: {status}");
        }
        let mcap = partials(dir)
            .into_iter()
            .find(|p| p.to_string_lossy().contains(".mcap."));
        if mcap.is_some_and(|p| std::fs::metadata(p).is_ok_and(|m| m.len() > 1_500_000)) {
            return;
        }
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "no frames recorded in 300 s"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// A `play` of a 30 s motion in `dir`, left running once a few frames are recorded.
fn running_play(dir: &Path, output: fn() -> Stdio) -> Child {
    let m = motion(dir, 30.0);
    let mut child = play(&m, dir).stdout(output()).stderr(output()).spawn().unwrap();
    wait_for_frames(&mut child, dir);
    child
}

/// `rerun rrd verify` accepts `rrd`, the seeking MCAP reader reads `mcap`;
/// returns the MCAP's frames (its `/tf` messages), at least 2.
fn readable(python: &Path, rrd: &Path, mcap: &Path) -> (u64, serde_json::Value) {
    let verify = rerun_cli(python, &["rrd", "verify", &rrd.display().to_string()]);
    assert!(
        verify.contains("verified without error") || verify.is_empty(),
        "{verify}"
    );
    let out = run_script(python, "check_mcap.py", &["indexed", &mcap.display().to_string()]);
    let frames = out["channels"]["/tf"]["count"].as_u64().unwrap();
    assert!(frames >= 2, "{out}");
    (frames, out)
}

#[test]
fn a_bad_motion_leaves_the_earlier_recording_intact() {
    let dir = out_dir("bad-motion");
    for ext in ["rrd", "mcap"] {
        std::fs::write(dir.join(format!("m.{ext}")), b"an earlier recording").unwrap();
    }
    let bad = dir.join("m.csv");
    std::fs::write(&bad, "time,index_mcp_flexion\n0,0\n1,not a number\n").unwrap();
    let out = play(&bad, &dir).output().unwrap();
    assert!(!out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("not a number"), "{}", text(&out));
    for ext in ["rrd", "mcap"] {
        assert_eq!(
            std::fs::read(dir.join(format!("m.{ext}"))).unwrap(),
            b"an earlier recording"
        );
    }
    assert!(partials(&dir).is_empty(), "{:?}", partials(&dir));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_second_writer_of_the_same_files_is_refused() {
    let dir = out_dir("lock");
    let m = motion(&dir, 0.1);
    // a running recorder of OUT/m.rrd (this test process holds its lock)
    let held = handsim::record::files::OutputFiles::acquire(&[&dir.join("m.rrd")]).unwrap();
    let out = play(&m, &dir).output().unwrap();
    assert!(!out.status.success(), "{}", text(&out));
    let t = text(&out);
    assert!(
        t.contains(&format!(
            "{} is being written by another running handsim",
            dir.join("m.rrd").display()
        )),
        "{t}"
    );
    assert!(!dir.join("m.mcap").exists() && !dir.join("m.rrd").exists());
    drop(held);
    // once it ends, the run goes through
    let out = play(&m, &dir).output().unwrap();
    assert!(out.status.success(), "{}", text(&out));
    assert!(dir.join("m.mcap").exists() && dir.join("m.rrd").exists());
    assert!(partials(&dir).is_empty(), "{:?}", partials(&dir));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sigint_stops_after_a_frame_with_finished_files() {
    let Some(python) = python_tools() else { return };
    let dir = out_dir("sigint");
    let child = running_play(&dir, Stdio::piped);
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let out = child.wait_with_output().unwrap();
    let t = text(&out);
    assert_eq!(out.status.code(), Some(130), "{t}");
    assert!(t.contains("interrupted (SIGINT) after"), "{t}");
    assert!(partials(&dir).is_empty(), "{:?}", partials(&dir));
    let (frames, _) = readable(&python, &dir.join("m.rrd"), &dir.join("m.mcap"));
    assert!(t.contains(&format!("recorded {frames} frames with mcap")), "{t}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn after_sigkill_the_frames_are_recovered_for_the_ordinary_readers() {
    let Some(python) = python_tools() else { return };
    let dir = out_dir("sigkill");
    let mut child = running_play(&dir, Stdio::null);
    child.kill().unwrap();
    child.wait().unwrap();
    let left = partials(&dir);
    assert_eq!(left.len(), 2, "{left:?}");
    let find = |ext: &str| {
        left.iter()
            .find(|p| p.to_string_lossy().contains(&format!(".{ext}.")))
            .unwrap()
    };
    // the partial files are what the ordinary seeking tools reject
    let unverified = Command::new(&python)
        .args(["-m", "rerun", "rrd", "verify"])
        .arg(find("rrd"))
        .output()
        .unwrap();
    assert!(!unverified.status.success(), "{}", text(&unverified));
    for ext in ["rrd", "mcap"] {
        let out = Command::new(env!("CARGO_BIN_EXE_handsim"))
            .arg("recover")
            .arg(find(ext))
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", text(&out));
        assert!(dir.join(format!("m.recovered.{ext}")).exists(), "{}", text(&out));
        // never overwritten
        let again = Command::new(env!("CARGO_BIN_EXE_handsim"))
            .arg("recover")
            .arg(find(ext))
            .output()
            .unwrap();
        assert!(
            !again.status.success() && text(&again).contains("exists"),
            "{}",
            text(&again)
        );
    }
    let (frames, mcap) = readable(&python, &dir.join("m.recovered.rrd"), &dir.join("m.recovered.mcap"));
    assert!(mcap["metadata"]["model"].is_object(), "{mcap}");
    assert_eq!(mcap["channels"]["/stats"]["count"].as_u64(), Some(frames), "{mcap}");
    std::fs::remove_dir_all(&dir).unwrap();
}
