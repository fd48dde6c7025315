//! The loader checks everything a model folder says, on the shipped hand
//! with one defect each: what `handsim check` and `handsim play` both read
//! (one loader, `HandModel::load`). Each case names the file, the item and
//! the problem.

use std::path::{Path, PathBuf};

use handsim::model::{AssetError, HandModel, read_npy_matrix, write_npy};
use serde_json::Value;

fn shipped() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hand")
}

fn copy(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let name = e.file_name();
        // the scans are not part of what loads
        if name == "scans" {
            continue;
        }
        if e.file_type().unwrap().is_dir() {
            copy(&e.path(), &to.join(&name));
        } else {
            std::fs::copy(e.path(), to.join(&name)).unwrap();
        }
    }
}

/// A copy of the shipped hand with `corrupt` applied.
fn folder(name: &str, corrupt: impl FnOnce(&Path)) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("handsim-validation-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    copy(&shipped(), &dir);
    corrupt(&dir);
    dir
}

/// The load error of the corrupted copy, as text.
fn load_error(name: &str, corrupt: impl FnOnce(&Path)) -> String {
    let dir = folder(name, corrupt);
    let e: AssetError = HandModel::load(&dir).expect_err("the corrupted model must not load");
    std::fs::remove_dir_all(&dir).ok();
    e.to_string()
}

fn edit(dir: &Path, f: impl FnOnce(&mut Value)) {
    let p = dir.join("manifest.json");
    let mut m: Value = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    f(&mut m);
    std::fs::write(&p, serde_json::to_string_pretty(&m).unwrap()).unwrap();
}

fn organ<'a>(m: &'a mut Value, name: &str) -> &'a mut Value {
    m["organs"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .find(|o| o["name"] == name)
        .unwrap()
}

#[test]
fn the_shipped_model_loads_without_warnings() {
    let (_, warnings) = HandModel::load_with_warnings(&shipped()).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
}

#[test]
fn an_extreme_but_spd_strain_is_refused_at_load() {
    let e = load_error("strain", |d| {
        let p = d.join("pose_space/thenar/neutral.npy");
        let (rows, mut data) = read_npy_matrix::<f32>(&p, Some(6)).unwrap();
        data[6 * 11] = 1e30;
        write_npy(&p, &[rows, 6], &data).unwrap();
    });
    assert!(
        e.contains("neutral.npy") && e.contains("tet 11") && e.contains("[1/4, 4]"),
        "{e}"
    );
}

#[test]
fn duplicate_organ_names_and_no_organs_are_refused() {
    let e = load_error("duplicate", |d| {
        edit(d, |m| organ(m, "thenar")["name"] = "hypothenar".into())
    });
    assert!(e.contains("duplicate organ name") && e.contains("hypothenar"), "{e}");
    let e = load_error("no-organs", |d| edit(d, |m| m["organs"] = Value::Array(vec![])));
    assert!(e.contains("no organs"), "{e}");
}

#[test]
fn organ_and_bone_surfaces_are_read_and_checked() {
    let e = load_error("empty-surface", |d| {
        std::fs::write(d.join("organs/thenar/surface.obj"), "# nothing\n").unwrap()
    });
    assert!(e.contains("thenar/surface.obj") && e.contains("no triangles"), "{e}");
    let e = load_error("surface-index", |d| {
        std::fs::write(
            d.join("organs/thenar/surface.obj"),
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n",
        )
        .unwrap()
    });
    assert!(e.contains("thenar/surface.obj"), "{e}");
    let e = load_error("empty-bone", |d| {
        std::fs::write(d.join("bones/index_middle_phalanx.obj"), "").unwrap()
    });
    assert!(
        e.contains("index_middle_phalanx.obj") && e.contains("no triangles"),
        "{e}"
    );
}

#[test]
fn joint_limits_lengths_and_radii_are_checked() {
    let e = load_error("limits", |d| {
        edit(d, |m| {
            m["dofs"][3]["min"] = 1.0.into();
            m["dofs"][3]["max"] = (-1.0).into();
        })
    });
    assert!(e.contains("dofs[3]") && e.contains("min <= max"), "{e}");
    let e = load_error("tendon-radius", |d| {
        edit(d, |m| {
            let t = m["organs"]
                .as_array_mut()
                .unwrap()
                .iter_mut()
                .find(|o| !o["tendon"].is_null())
                .unwrap();
            t["tendon"]["radius"] = (-0.001).into();
        })
    });
    assert!(e.contains("tendon") && e.contains("radius -0.001"), "{e}");
    let e = load_error("long-bone", |d| edit(d, |m| m["bones"][3]["length"] = 1e6.into()));
    assert!(e.contains("bones[3]") && e.contains("length 1000000 m"), "{e}");
    let e = load_error("far-vertex", |d| {
        let p = d.join("organs/thenar/vertices.npy");
        let (rows, mut data) = read_npy_matrix::<f64>(&p, Some(3)).unwrap();
        data[3 * 5] = 1e300;
        write_npy(&p, &[rows, 3], &data).unwrap();
    });
    assert!(
        e.contains("vertex 5") && e.contains("more than 1 m from the origin"),
        "{e}"
    );
}

#[test]
fn paths_stay_inside_the_model_folder() {
    for (name, path) in [("absolute", "/etc/passwd"), ("parent", "../../etc/passwd")] {
        let e = load_error(name, |d| edit(d, |m| organ(m, "thenar")["surface"] = path.into()));
        assert!(e.contains(path) && e.contains("inside the model folder"), "{e}");
    }
    let e = load_error("strain-path", |d| {
        edit(d, |m| {
            m["pose_space"]["strains"][0]["fields"][0]["file"] = "/etc/passwd".into()
        })
    });
    assert!(e.contains("inside the model folder"), "{e}");
}

#[test]
fn unknown_fields_and_unread_limits_are_warned_about() {
    let dir = folder("unknown", |d| {
        edit(d, |m| {
            m["colour"] = "pink".into();
            organ(m, "thenar")["stiffnes"] = 3.0.into();
            m["dofs"][0]["max"] = 0.1.into();
        })
    });
    let (_, warnings) = HandModel::load_with_warnings(&dir).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    let all = warnings.join("\n");
    assert_eq!(warnings.len(), 3, "{all}");
    assert!(all.contains("unknown field 'colour'"), "{all}");
    assert!(all.contains("unknown field 'organs[1].stiffnes'"), "{all}");
    assert!(all.contains("dofs[0] (thumb_cmc_flexion): joint limits"), "{all}");
}

#[test]
fn check_reports_a_folder_without_manifest_as_such() {
    let dir = std::env::temp_dir().join(format!("handsim-validation-empty-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_handsim"))
        .arg("check")
        .arg(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("missing manifest.json") && !err.contains(".node"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}
