//! The model loader with an arbitrary manifest.json beside the shipped
//! hand's files (linked into a temporary folder once).
#![no_main]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;

fn folder() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("handsim-fuzz-manifest-{}", std::process::id()));
        let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/hand");
        std::fs::create_dir_all(&dir).unwrap();
        for sub in ["bones", "organs", "pose_space"] {
            std::os::unix::fs::symlink(shipped.join(sub), dir.join(sub)).unwrap();
        }
        dir
    })
}

fuzz_target!(|data: &[u8]| {
    let dir = folder();
    std::fs::write(dir.join("manifest.json"), data).unwrap();
    let _ = handsim::model::HandModel::load_with_warnings(dir);
});
