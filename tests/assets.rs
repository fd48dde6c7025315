//! The hand asset folder: generate → save → load round trip, deterministic
//! output, and the specific typed error for each kind of corrupted file.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use handsim::model::{AssetError, HandModel, write_npy};

fn model() -> &'static HandModel {
    static M: OnceLock<HandModel> = OnceLock::new();
    M.get_or_init(|| handsim::procedural::generate_hand(0).expect("generate"))
}

fn temp(name: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("handsim-assets-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    p
}

fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((p.strip_prefix(dir).unwrap().to_path_buf(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn save_load_round_trip_is_exact() {
    let m = model();
    let dir = temp("round-trip");
    m.save(&dir).unwrap();
    let back = HandModel::load(&dir).unwrap();
    assert_eq!(back.skeleton.len(), m.skeleton.len());
    for (a, b) in m.skeleton.bones.iter().zip(&back.skeleton.bones) {
        assert_eq!(
            (
                &a.name,
                a.digit,
                a.segment,
                a.parent,
                a.flexion,
                a.abduction,
                a.length,
                a.radii
            ),
            (
                &b.name,
                b.digit,
                b.segment,
                b.parent,
                b.flexion,
                b.abduction,
                b.length,
                b.radii
            )
        );
        assert!((a.offset.translation.vector - b.offset.translation.vector).norm() == 0.0);
        assert!(a.offset.rotation.angle_to(&b.offset.rotation) < 1e-15);
    }
    assert_eq!(back.organs.len(), m.organs.len());
    for (a, b) in m.organs.iter().zip(&back.organs) {
        assert_eq!(a.name, b.name);
        assert_eq!(a.kind, b.kind);
        assert_eq!(a.mesh.vertices, b.mesh.vertices, "{}", a.name);
        assert_eq!(a.mesh.tets, b.mesh.tets, "{}", a.name);
        assert_eq!(a.surface, b.surface, "{}", a.name);
        assert_eq!(a.origin, b.origin);
        assert_eq!(a.insertion, b.insertion);
        assert_eq!(a.tendon, b.tendon);
        assert!((a.material.lame.mu - b.material.lame.mu).abs() < 1e-9 * a.material.lame.mu);
        assert!((a.material.lame.lambda - b.material.lame.lambda).abs() < 1e-9 * a.material.lame.lambda);
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn generation_is_deterministic() {
    let (d1, d2) = (temp("det-1"), temp("det-2"));
    model().save(&d1).unwrap();
    handsim::procedural::generate_hand(0).unwrap().save(&d2).unwrap();
    let (f1, f2) = (files(&d1), files(&d2));
    assert_eq!(f1.len(), f2.len());
    for ((p1, b1), (p2, b2)) in f1.iter().zip(&f2) {
        assert_eq!(p1, p2);
        assert!(b1 == b2, "{} differs between two generations", p1.display());
    }
    let total: usize = f1.iter().map(|(_, b)| b.len()).sum();
    assert!(total < 10 << 20, "assets are {total} bytes");
    std::fs::remove_dir_all(&d1).ok();
    std::fs::remove_dir_all(&d2).ok();
}

/// Saves the model, applies `corrupt`, loads, returns the error.
fn corrupted(name: &str, corrupt: impl FnOnce(&Path)) -> AssetError {
    let dir = temp(name);
    model().save(&dir).unwrap();
    corrupt(&dir);
    let err = HandModel::load(&dir).expect_err("corrupted assets must not load");
    std::fs::remove_dir_all(&dir).ok();
    err
}

fn edit_manifest(dir: &Path, from: &str, to: &str) {
    let p = dir.join("manifest.json");
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(text.contains(from), "manifest has no '{from}'");
    std::fs::write(&p, text.replacen(from, to, 1)).unwrap();
}

#[test]
fn each_corruption_gives_its_typed_error() {
    let skin = |d: &Path, f: &str| d.join("organs/skin").join(f);
    // truncated array
    let e = corrupted("truncated", |d| {
        let p = skin(d, "vertices.npy");
        let bytes = std::fs::read(&p).unwrap();
        std::fs::write(&p, &bytes[..bytes.len() - 17]).unwrap();
    });
    assert!(
        matches!(&e, AssetError::Npy { path, .. } if path.ends_with("skin/vertices.npy")),
        "{e}"
    );
    // NaN coordinate
    let e = corrupted("nan", |d| {
        let m = model().organ("skin").unwrap();
        let mut flat: Vec<f64> = m.mesh.vertices.iter().flat_map(|v| [v.x, v.y, v.z]).collect();
        flat[3 * 7 + 1] = f64::NAN;
        write_npy(&skin(d, "vertices.npy"), &[m.mesh.n_vertices(), 3], &flat).unwrap();
    });
    assert!(matches!(&e, AssetError::NonFinite { index: 7, .. }), "{e}");
    // index out of range
    let e = corrupted("index", |d| {
        let m = model().organ("skin").unwrap();
        let mut idx: Vec<u32> = m.mesh.tets.iter().flatten().copied().collect();
        idx[4 * 3 + 2] = 9_999_999;
        write_npy(&skin(d, "tets.npy"), &[m.mesh.n_tets(), 4], &idx).unwrap();
    });
    assert!(
        matches!(
            &e,
            AssetError::IndexOutOfRange {
                index: 3,
                value: 9_999_999,
                ..
            }
        ),
        "{e}"
    );
    // an inverted tet
    let e = corrupted("inverted", |d| {
        let m = model().organ("skin").unwrap();
        let mut idx: Vec<u32> = m.mesh.tets.iter().flatten().copied().collect();
        idx.swap(4 * 5, 4 * 5 + 1);
        write_npy(&skin(d, "tets.npy"), &[m.mesh.n_tets(), 4], &idx).unwrap();
    });
    assert!(
        matches!(&e, AssetError::Invalid { problem, .. } if problem.contains("tet 5 is inverted")),
        "{e}"
    );
    // wrong version
    let e = corrupted("version", |d| edit_manifest(d, "\"version\": 3", "\"version\": 99"));
    assert!(matches!(&e, AssetError::Version { found, .. } if found == "99"), "{e}");
    // missing file
    let e = corrupted("missing", |d| std::fs::remove_file(skin(d, "tets.npy")).unwrap());
    assert!(
        matches!(&e, AssetError::Io { path, .. } if path.ends_with("skin/tets.npy")),
        "{e}"
    );
    // unknown bone name in a region
    let e = corrupted("bone", |d| {
        edit_manifest(d, "\"bone\": \"carpus\"", "\"bone\": \"wrist\"")
    });
    assert!(
        matches!(&e, AssetError::Invalid { item, problem, .. } if item.contains("origin") && problem.contains("wrist")),
        "{e}"
    );
    // unknown degree of freedom
    let e = corrupted("dof", |d| {
        edit_manifest(d, "\"flexion\": \"index_pip_flexion\"", "\"flexion\": \"index_knee\"")
    });
    assert!(
        matches!(&e, AssetError::Invalid { problem, .. } if problem.contains("index_knee")),
        "{e}"
    );
    // an abduction axis the multibody cannot turn about
    let e = corrupted("abduction_sign", |d| {
        edit_manifest(d, "\"abduction_sign\": -1.0", "\"abduction_sign\": -0.5")
    });
    assert!(
        matches!(&e, AssetError::Invalid { item, problem, .. } if item.contains("bones[") && problem.contains("abduction_sign")),
        "{e}"
    );
    // a bad material
    let e = corrupted("material", |d| {
        edit_manifest(d, "\"poisson\": 0.48", "\"poisson\": 0.7")
    });
    assert!(
        matches!(&e, AssetError::Invalid { item, .. } if item.contains("material")),
        "{e}"
    );
    // broken JSON
    let e = corrupted("json", |d| {
        std::fs::write(d.join("manifest.json"), "{ \"format\": ").unwrap()
    });
    assert!(matches!(&e, AssetError::Json { .. }), "{e}");
    // every message names a file
    assert!(e.to_string().contains("manifest.json"));
}
