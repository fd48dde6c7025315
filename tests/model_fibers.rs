//! The muscles' fiber fields stored with the model (`handsim::model::fibers`):
//! what `generate` stores is exactly what the fitter would compute, the fitter
//! uses what is stored (handles included, so a manifest can override them),
//! and a bad fiber file or handle list is a typed error naming the file.

mod common;

use std::path::Path;
use std::sync::OnceLock;

use handsim::fibers::{DEFAULT_HANDLES, automatic_handles, organ_fiber_field};
use handsim::fit::{FitSettings, MusclePoseSettings, OrganSetup};
use handsim::model::anatomy::OrganKind;
use handsim::model::{AssetError, HandModel, write_npy};

fn shipped() -> &'static HandModel {
    static M: OnceLock<HandModel> = OnceLock::new();
    M.get_or_init(|| HandModel::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hand")).unwrap())
}

/// The shipped model saved to a fresh folder, edited by `edit`, then loaded.
fn edited(name: &str, edit: impl FnOnce(&Path)) -> (common::TempDir, Result<HandModel, AssetError>) {
    let dir = common::TempDir::new(name);
    shipped().save(&dir.0).unwrap();
    edit(&dir.0);
    let loaded = HandModel::load(&dir.0);
    (dir, loaded)
}

fn replace_in_manifest(dir: &Path, from: &str, to: &str) {
    let path = dir.join("manifest.json");
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains(from), "manifest has no '{from}'");
    std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
}

#[test]
fn stored_fibers_are_the_fitters_own_and_survive_a_round_trip() {
    let model = shipped();
    let muscles: Vec<_> = model.organs.iter().filter(|o| o.kind == OrganKind::Muscle).collect();
    assert_eq!(muscles.len(), 14);
    for organ in &muscles {
        let stored = organ
            .fibers
            .as_ref()
            .unwrap_or_else(|| panic!("{} has no fibers", organ.name));
        let computed = organ_fiber_field(organ, &MusclePoseSettings::default().fiber).unwrap();
        // bit for bit, so a fit from the stored field is the fit from the computed one
        let field = handsim::fibers::FiberField::from_stored(stored, &organ.mesh);
        assert_eq!(field.coordinate, computed.coordinate, "{}", organ.name);
        assert_eq!(field.fibers, computed.fibers, "{}", organ.name);
        assert_eq!(field.frames, computed.frames, "{}", organ.name);
        assert_eq!(field.reference_axis, computed.reference_axis, "{}", organ.name);
        let handles = automatic_handles(&organ.mesh, &computed, DEFAULT_HANDLES).unwrap();
        assert_eq!(stored.handles, handles, "{}", organ.name);
        assert!(stored.directions.iter().all(|f| (f.norm() - 1.0).abs() < 1e-12));
    }
    assert!(
        model
            .organs
            .iter()
            .all(|o| (o.kind == OrganKind::Muscle) == o.fibers.is_some())
    );
    let (_dir, back) = edited("round-trip", |_| {});
    let back = back.unwrap();
    for (a, b) in back.organs.iter().zip(&model.organs) {
        assert_eq!(a.fibers, b.fibers, "{}", a.name);
    }
}

#[test]
fn the_fitter_uses_the_handles_of_the_manifest() {
    let organ = shipped().organ("lumbrical_2").unwrap();
    let handles = &organ.fibers.as_ref().unwrap().handles;
    let setup = OrganSetup::new(organ, &FitSettings::default()).unwrap();
    assert_eq!(&setup.basis.handles, handles);
    // an edited list: the first and last automatic handles only
    let first_and_last = format!("[{}, {}]", handles[0], handles[handles.len() - 1]);
    let list = |h: &[usize]| {
        format!(
            "\"handles\": [\n          {}\n        ]",
            h.iter().map(usize::to_string).collect::<Vec<_>>().join(",\n          ")
        )
    };
    let (_dir, loaded) = edited("override", |d| {
        replace_in_manifest(d, &list(handles), &format!("\"handles\": {first_and_last}"))
    });
    let loaded = loaded.unwrap();
    let organ = loaded.organ("lumbrical_2").unwrap();
    let setup = OrganSetup::new(organ, &FitSettings::default()).unwrap();
    assert_eq!(setup.basis.handles, vec![handles[0], handles[handles.len() - 1]]);
    assert_eq!(setup.basis.tet_weights.ncols(), 2);
}

#[test]
fn bad_fiber_files_and_handles_are_typed_errors() {
    let folder = "organs/lumbrical_2";
    let n_tets = shipped().organ("lumbrical_2").unwrap().mesh.n_tets();
    let expect = |name: &str, edit: &dyn Fn(&Path), file: &str, words: &[&str]| {
        let (_dir, loaded) = edited(name, edit);
        let err = loaded.expect_err(name);
        let text = err.to_string();
        assert!(text.contains(file), "{name}: '{text}' does not name {file}");
        for w in words {
            assert!(text.contains(w), "{name}: '{text}' does not say '{w}'");
        }
    };
    // too few rows
    expect(
        "rows",
        &|d| {
            write_npy(
                &d.join(format!("{folder}/fibers.npy")),
                &[2, 3],
                &[1.0f64, 0., 0., 0., 1., 0.],
            )
            .unwrap()
        },
        "fibers.npy",
        &["2 rows", &format!("{n_tets} tets")],
    );
    // not unit length
    expect(
        "length",
        &|d| {
            let data: Vec<f64> = (0..n_tets).flat_map(|_| [0.5, 0.0, 0.0]).collect();
            write_npy(&d.join(format!("{folder}/fibers.npy")), &[n_tets, 3], &data).unwrap()
        },
        "fibers.npy",
        &["fiber of tet 0", "length 0.5"],
    );
    // a NaN
    expect(
        "nan",
        &|d| {
            let mut data: Vec<f64> = (0..n_tets).flat_map(|_| [1.0, 0.0, 0.0]).collect();
            data[3 * 7 + 1] = f64::NAN;
            write_npy(&d.join(format!("{folder}/fibers.npy")), &[n_tets, 3], &data).unwrap()
        },
        "fibers.npy",
        &["7"],
    );
    // the coordinate file of the wrong length
    expect(
        "coordinate",
        &|d| {
            write_npy(
                &d.join(format!("{folder}/fiber_coordinate.npy")),
                &[3],
                &[0.0f64, 0.5, 1.0],
            )
            .unwrap()
        },
        "fiber_coordinate.npy",
        &["3 values"],
    );
    // a handle past the mesh
    let handles = shipped()
        .organ("lumbrical_2")
        .unwrap()
        .fibers
        .as_ref()
        .unwrap()
        .handles
        .clone();
    expect(
        "handle",
        &|d| {
            replace_in_manifest(
                d,
                &format!("\"handles\": [\n          {},", handles[0]),
                &format!("\"handles\": [\n          {n_tets},"),
            )
        },
        "manifest.json",
        &["lumbrical_2", "fibers.handles", "out of range"],
    );
    // fibers in a version-2 manifest
    expect(
        "version",
        &|d| replace_in_manifest(d, "\"version\": 3", "\"version\": 2"),
        "manifest.json",
        &["fibers", "version 3"],
    );
}
