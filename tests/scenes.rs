//! Scenes (`runtime::scene`): the file format and its typed errors, the level
//! of detail from the error budget, which tissue an index-finger motion
//! simulates, and that the scene's index finger follows the full hand's.

mod common;

use std::path::Path;

use common::TempDir;
use handsim::model::HandModel;
use handsim::runtime::scene::{CHARTED_LEVELS, frozen_vertices, moving_dofs};
use handsim::runtime::{Motion, Runtime, RuntimeSettings, Scene, SceneError, SceneMotion};
use handsim::skeleton::{Digit, Dof};

#[test]
fn scene_files_parse_with_defaults_and_relative_paths() {
    let scene = Scene::parse(
        "motion = \"wave.csv\"\nerror_budget_mm = 0.3\n",
        Path::new("/data/s/scene.toml"),
    )
    .unwrap();
    assert_eq!(scene.motion, SceneMotion::File("/data/s/wave.csv".into()));
    assert_eq!(scene.error_budget_mm, 0.3);
    assert_eq!(scene.margin_mm, Scene::default().margin_mm);
    assert_eq!(scene.organs, None);
    let demo = Scene::parse(
        "motion = \"demo\"\norgans = [\"skin\"]\nmargin_mm = 5\nmodel = \"../hand\"",
        Path::new("a/b.toml"),
    )
    .unwrap();
    assert_eq!(demo.motion, SceneMotion::Demo);
    assert_eq!(demo.organs, Some(vec!["skin".to_string()]));
    assert_eq!(demo.margin_mm, 5.0);
    assert_eq!(demo.model, Some(Path::new("a/../hand").to_owned()));
}

#[test]
fn bad_scene_files_give_errors_naming_the_file_and_the_key() {
    let path = Path::new("bad.toml");
    for (text, expected) in [
        ("motion = [", "not TOML"),
        ("motoin = \"demo\"", "unknown key 'motoin'"),
        ("motion = 3", "'motion' must be a string"),
        ("organs = \"skin\"", "'organs' must be an array"),
        ("organs = [1]", "'organs' must hold strings"),
        ("error_budget_mm = -1", "'error_budget_mm' = -1 must be positive"),
        ("error_budget_mm = \"x\"", "'error_budget_mm' must be a number"),
        ("margin_mm = -2.5", "'margin_mm' = -2.5 must be at least 0"),
    ] {
        let err = Scene::parse(text, path).unwrap_err();
        assert!(matches!(err, SceneError::Parse { .. }), "{text}: {err:?}");
        let msg = err.to_string();
        assert!(msg.starts_with("bad.toml: ") && msg.contains(expected), "{text}: {msg}");
    }
    let err = Scene::load(Path::new("/nonexistent/scene.toml")).unwrap_err();
    assert!(
        matches!(err, SceneError::Io { .. }) && err.to_string().contains("/nonexistent/scene.toml"),
        "{err}"
    );
    let dir = TempDir::new("scene_motion");
    let scene_path = dir.write("s.toml", "motion = \"missing.csv\"");
    let scene = Scene::load(&scene_path).unwrap();
    let err = scene.load_motion(&scene_path).unwrap_err();
    assert!(
        matches!(err, SceneError::Motion { .. }) && err.to_string().contains("missing.csv"),
        "{err}"
    );
}

#[test]
fn the_budget_picks_the_cheapest_charted_level_that_fits() {
    let pick = |b: f64| {
        Scene {
            error_budget_mm: b,
            ..Scene::default()
        }
        .level()
    };
    assert_eq!(pick(0.5).unwrap().level, 0);
    assert_eq!(pick(CHARTED_LEVELS[0].skin_mean_mm).unwrap().level, 0);
    assert_eq!(pick(0.12).unwrap().level, 1);
    let err = pick(0.05).unwrap_err();
    assert!(matches!(err, SceneError::Budget { level: 1, .. }), "{err:?}");
    assert!(err.to_string().contains("0.05 mm"), "{err}");
}

fn index_wave() -> Motion {
    Motion::load(Path::new("assets/scenes/index_wave.csv")).unwrap()
}

#[test]
fn an_index_finger_motion_simulates_the_index_finger_and_not_the_thumb() {
    let moving = moving_dofs(&index_wave());
    assert_eq!(
        moving,
        vec![
            Dof::McpFlexion(Digit::Index),
            Dof::PipFlexion(Digit::Index),
            Dof::DipFlexion(Digit::Index)
        ]
    );
    assert!(moving_dofs(&Motion::demo()).len() > 10);
    let model = HandModel::load(Path::new("assets/hand")).unwrap();
    let runtime = Runtime::new(model.clone(), RuntimeSettings::default()).unwrap();
    let body = runtime.body();
    let (frozen, whole) = frozen_vertices(&model, body, runtime.body_state(), &moving, 0.03);
    for name in ["tendon_index_palmar", "tendon_index_dorsal", "lumbrical_1"] {
        assert!(whole.iter().any(|w| w == name), "{name} not simulated whole: {whole:?}");
    }
    for name in [
        "tendon_thumb_palmar",
        "thenar",
        "tendon_little_palmar",
        "lumbrical_4",
        "hypothenar",
    ] {
        assert!(!whole.iter().any(|w| w == name), "{name} simulated: {whole:?}");
        let slice = body.organs.iter().find(|o| o.name == name).unwrap();
        assert!(slice.vertices.clone().all(|v| frozen[v]), "{name} has free vertices");
    }
    let skin = body.organs.iter().find(|o| o.name == "skin").unwrap();
    let free_skin = skin.vertices.clone().filter(|&v| !frozen[v]).count();
    assert!(
        free_skin > 0 && free_skin < skin.vertices.len() / 2,
        "{free_skin} of {} skin vertices free",
        skin.vertices.len()
    );
    // no joint moves: nothing to simulate
    let (all, none) = frozen_vertices(&model, body, runtime.body_state(), &[], 0.03);
    assert!(all.iter().all(|&f| f) && none.is_empty());
}

#[test]
fn the_index_finger_scene_follows_the_full_hand_on_the_index_finger() {
    let scene_path = Path::new("assets/scenes/index_wave.toml");
    let scene = Scene::load(scene_path).unwrap();
    let (mut runtime, plan) = Runtime::from_scene(
        &scene,
        scene_path,
        HandModel::load(scene.model_folder(Path::new("assets/hand"))).unwrap(),
        RuntimeSettings::default(),
    )
    .unwrap();
    assert_eq!(plan.level.level, 0);
    assert!(
        plan.n_frozen() > plan.frozen.len() / 2,
        "{} of {} frozen",
        plan.n_frozen(),
        plan.frozen.len()
    );
    let names: Vec<&str> = runtime.scene().organs.iter().map(|o| o.name.as_str()).collect();
    assert_eq!(names.len(), scene.organs.as_ref().unwrap().len(), "{names:?}");
    let model = runtime.model().clone();
    let mut full = Runtime::new(model, RuntimeSettings::default()).unwrap();
    full.play(index_wave());
    let tip = |r: &Runtime| {
        let o = r
            .body()
            .organs
            .iter()
            .find(|o| o.name == "tendon_index_palmar")
            .unwrap();
        o.vertices.clone().map(|v| r.positions()[v]).collect::<Vec<_>>()
    };
    // frame 0 solves the whole hand; the steps after it only the free tissue, with a smaller factor
    runtime.step().unwrap();
    full.step().unwrap();
    let whole_factor = full.factor_nnz();
    for _ in 0..5 {
        runtime.step().unwrap();
        full.step().unwrap();
    }
    assert!(
        runtime.factor_nnz() * 3 < whole_factor,
        "{} vs {whole_factor}",
        runtime.factor_nnz()
    );
    assert!(runtime.frame().unwrap().stats.converged);
    let worst = tip(&runtime)
        .iter()
        .zip(tip(&full))
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    assert!(
        worst < 0.3e-3,
        "index flexor tendon {:.3} mm from the full hand's",
        worst * 1e3
    );
    let moved = tip(&runtime)
        .iter()
        .zip(&runtime.body_state().problem.mesh.vertices)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    assert!(moved > 2e-3, "the index finger hardly moved: {:.2} mm", moved * 1e3);
}

#[test]
fn a_scene_file_puts_its_objects_in_the_world() {
    let scene_path = Path::new("assets/scenes/ball_in_palm.toml");
    let scene = Scene::load(scene_path).unwrap();
    assert_eq!(scene.objects.len(), 1);
    assert_eq!(scene.gravity, Some([0.0, 0.0, -9.81]));
    let (mut runtime, plan) = Runtime::from_scene(
        &scene,
        scene_path,
        HandModel::load(scene.model_folder(Path::new("assets/hand"))).unwrap(),
        RuntimeSettings::default(),
    )
    .unwrap();
    // a scene with objects is simulated whole
    assert_eq!(plan.n_frozen(), 0);
    assert_eq!(runtime.settings().objects.gravity, [0.0, 0.0, -9.81]);
    assert_eq!(runtime.scene().objects[0].name, "ball");
    let start = scene.objects[0].pose.translation.z;
    for _ in 0..3 {
        let frame = runtime.step().unwrap();
        assert!(
            frame.stats.converged && frame.stats.inverted_tets == 0,
            "{}",
            frame.report
        );
        assert_eq!(frame.objects.len(), 1);
    }
    // the ball came down onto the palm and the skin pushes it back
    let frame = runtime.frame().unwrap();
    assert!(frame.objects[0].pose.translation.z < start);
    assert!(frame.objects[0].force.z > 0.0, "{}", frame.objects[0].force);
    // a bad object names the file, the object and the key
    let bad = Scene::parse(
        "motion = \"demo\"\n[[objects]]\nname = \"b\"\nshape = \"ball\"\n",
        Path::new("bad.toml"),
    )
    .unwrap_err()
    .to_string();
    assert!(
        bad.contains("bad.toml") && bad.contains("objects[0]") && bad.contains("radius_mm"),
        "{bad}"
    );
}
