//! The fuzz targets' inputs (`fuzz/corpus/<target>/`, the seeds, and
//! `fuzz/regressions/<target>/`, inputs that once crashed a target) fed to
//! the same loaders on every test run: none may panic, and each gives a
//! value or an error that names the file.

use std::path::{Path, PathBuf};

use handsim::model::{HandModel, parse_npy, parse_obj};
use handsim::runtime::Motion;

fn inputs(target: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    let mut out = Vec::new();
    for folder in ["corpus", "regressions"] {
        let Ok(entries) = std::fs::read_dir(root.join(folder).join(target)) else {
            continue;
        };
        for e in entries {
            let p = e.unwrap().path();
            if p.is_file() && p.file_name().is_some_and(|n| n != ".gitkeep") {
                let bytes = std::fs::read(&p).unwrap();
                out.push((p, bytes));
            }
        }
    }
    out.sort();
    assert!(!out.is_empty(), "no inputs for the fuzz target {target}");
    out
}

#[test]
fn npy_inputs() {
    let path = Path::new("fuzz.npy");
    for (p, bytes) in inputs("npy") {
        for e in [
            parse_npy::<f64>(path, &bytes).err(),
            parse_npy::<f32>(path, &bytes).err(),
            parse_npy::<u32>(path, &bytes).err(),
        ]
        .into_iter()
        .flatten()
        {
            assert!(e.to_string().contains("fuzz.npy"), "{}: {e}", p.display());
        }
    }
}

#[test]
fn obj_inputs() {
    for (p, bytes) in inputs("obj") {
        if let Err(e) = parse_obj(Path::new("fuzz.obj"), &bytes) {
            assert!(e.to_string().contains("fuzz.obj"), "{}: {e}", p.display());
        }
    }
}

#[test]
fn motion_inputs() {
    let path = Path::new("fuzz.motion");
    let mut parsed = 0;
    for (p, bytes) in inputs("motion") {
        let Ok(text) = std::str::from_utf8(&bytes) else {
            continue;
        };
        for m in [Motion::parse_csv(text, path), Motion::parse_json(text, path)] {
            match m {
                Ok(m) => {
                    parsed += 1;
                    let _ = m.frame_count(30.0, path);
                    let _ = m.pose_at(0.5 * (m.start() + m.end()));
                }
                Err(e) => assert!(e.to_string().contains("fuzz.motion"), "{}: {e}", p.display()),
            }
        }
    }
    assert!(parsed > 0, "no seed motion parses");
}

#[test]
fn manifest_inputs() {
    let dir = std::env::temp_dir().join(format!("handsim-fuzz-regressions-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    linked_model(&dir);
    for (p, bytes) in inputs("manifest") {
        std::fs::write(dir.join("manifest.json"), &bytes).unwrap();
        if let Err(e) = HandModel::load_with_warnings(&dir) {
            assert!(!e.to_string().is_empty(), "{}", p.display());
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A folder with the shipped hand's files (linked, not copied) and its own
/// `manifest.json`.
fn linked_model(to: &Path) {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hand");
    std::fs::create_dir_all(to).unwrap();
    for sub in ["bones", "organs", "pose_space"] {
        std::os::unix::fs::symlink(shipped.join(sub), to.join(sub)).unwrap();
    }
}
