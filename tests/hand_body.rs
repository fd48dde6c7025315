//! The combined hand body: all organs posed together on the bones.

use handsim::body::{BodySettings, HandBody};
use handsim::skeleton::{Digit, Dof, Pose, Skeleton};
use handsim::solver::{NewtonSettings, NewtonSolver};

#[test]
fn small_index_flexion_reaches_equilibrium_and_moves_its_tendons() {
    let model = handsim::procedural::generate_hand(0).unwrap();
    let (body, mut state) = HandBody::new(&model, &BodySettings::default()).unwrap();
    assert_eq!(body.organs.len(), model.organs.len());
    assert_eq!(body.tendon_ends.len(), 10);
    assert!(body.tendon_ends.iter().all(|e| !e.vertices.is_empty()));
    let mut skeleton = Skeleton::new(model.skeleton.clone());
    let settings = NewtonSettings::default();
    let mut solver = NewtonSolver::new(&state.problem, settings).unwrap();
    let mut x = state.problem.mesh.vertices.clone();
    // the neutral pose is the rest state
    let rest = body.solve(&mut state, &mut solver, &mut x).unwrap();
    assert!(rest.converged && rest.iterations == 0, "{rest}");
    let mut pose = Pose::default();
    pose.set(Dof::McpFlexion(Digit::Index), 20f64.to_radians());
    skeleton.set_pose(&pose);
    // a 20° jump in one frame: re-seat the tendons in their sheaths once more
    // after the first solve (the sheath assignment follows the solution)
    for _ in 0..2 {
        body.move_bones(&mut state, skeleton.transforms(), &mut x);
        let report = body.solve(&mut state, &mut solver, &mut x).unwrap();
        assert!(report.converged, "{report}");
        assert_eq!(report.inverted_tets, 0, "{report}");
    }
    // past the wrist the sheath goes on, fixed to the carpals: every tendon's
    // proximal end, in the forearm stump, lies on the line of its last
    // segment, however far it slid along it (a free end swung as a soft mode)
    let paths = body.sheath_paths(skeleton.transforms());
    for (end, path) in body.tendon_ends.iter().zip(&paths) {
        let n = path.points.len();
        let (a, b) = (path.points[n - 2], path.points[n - 1]);
        assert!(b.y < -5e-3, "{}: the sheath path ends at y = {} m", end.name, b.y);
        let t = (b - a).normalize();
        for &v in &end.vertices {
            let r = x[v] - b;
            let across = (r - t * r.dot(&t)).norm();
            assert!(
                across < 2.5e-3,
                "{}: vertex {v} is {across} m off its sheath line",
                end.name
            );
        }
    }
    let exc: std::collections::HashMap<String, f64> = body.tendon_excursions(&state, &x).into_iter().collect();
    // flexion pulls the palmar (flexor) group out proximally, draws the dorsal one in
    assert!(exc["tendon_index_palmar"] < -1e-3, "{exc:?}");
    assert!(exc["tendon_index_dorsal"] > 0.0, "{exc:?}");
    // the other fingers' tendons barely move
    assert!(
        exc["tendon_ring_palmar"].abs() < 0.2 * exc["tendon_index_palmar"].abs(),
        "{exc:?}"
    );
}

#[test]
fn index_flexor_excursion_over_mcp_flexion_matches_its_moment_arm() {
    // Ketchum et al. (1978), at full extension: the index flexors' moment
    // arms at the MCP are 10.1 mm (FDP) to 12.1 mm (FDS). The body's
    // excursion slope over the first 30° of MCP flexion lies within 10 % of
    // that range (10.3 mm; the tissue holds the tendon back a little in the
    // first frame). Flexed on to 90°, the sheath's corner bowstrings (the
    // path shortens by 2 r tan(θ/2) and the fillet's share, not r θ; 21.7 mm
    // where a constant moment arm would give 16.2 mm): the excursion lies
    // between r θ and that bound, both for the slope r.
    let model = handsim::procedural::generate_hand(0).unwrap();
    let (body, mut state) = HandBody::new(&model, &BodySettings::default()).unwrap();
    let mut skeleton = Skeleton::new(model.skeleton.clone());
    let mut solver = NewtonSolver::new(&state.problem, NewtonSettings::default()).unwrap();
    let mut x = state.problem.mesh.vertices.clone();
    let frames = 6;
    let step = std::f64::consts::FRAC_PI_2 / frames as f64;
    let mut slope = 0.0;
    for f in 1..=frames {
        let mut pose = Pose::default();
        pose.set(Dof::McpFlexion(Digit::Index), step * f as f64);
        skeleton.set_pose(&pose);
        body.move_bones(&mut state, skeleton.transforms(), &mut x);
        let report = body.solve(&mut state, &mut solver, &mut x).unwrap();
        assert!(report.converged && report.inverted_tets == 0, "frame {f}: {report}");
        if f == 2 {
            let exc: std::collections::HashMap<String, f64> = body.tendon_excursions(&state, &x).into_iter().collect();
            slope = -exc["tendon_index_palmar"] / (2.0 * step);
        }
    }
    assert!(
        (0.9 * 10.1e-3..=1.1 * 12.1e-3).contains(&slope),
        "index flexor moment arm over MCP 0-30°: {:.2} mm, not within 10 % of Ketchum's 10.1-12.1 mm",
        slope * 1e3
    );
    let exc: std::collections::HashMap<String, f64> = body.tendon_excursions(&state, &x).into_iter().collect();
    let got = -exc["tendon_index_palmar"];
    let theta = std::f64::consts::FRAC_PI_2;
    let fillet = 2.0 * 2.2e-3 * (2.0 * (theta / 2.0).tan() - theta);
    let (lo, hi) = (slope * theta, 2.0 * slope * (theta / 2.0).tan() + fillet);
    assert!(
        got > 0.95 * lo && got < 1.05 * hi,
        "index flexor excursion over MCP 0-90°: {:.1} mm, outside {:.1}-{:.1} mm",
        got * 1e3,
        lo * 1e3,
        hi * 1e3
    );
}

/// Tissue may sit this far inside a bone (the organ meshes and the bone
/// capsules approximate the same surfaces differently; at rest the deepest
/// vertex is 0.4 mm in).
const BONE_TOLERANCE: f64 = 1.0e-3;
/// A sheathed tendon vertex may sit this far from its sheath, across the tendon.
const SHEATH_TOLERANCE: f64 = 1.5e-3;

/// Poses the level-0 hand from the neutral pose to `target` in `frames`
/// frames, checking every frame, and then the final state.
fn pose_and_check(target: &Pose, frames: usize) {
    let model = handsim::procedural::generate_hand(0).unwrap();
    let (body, mut state) = HandBody::new(&model, &BodySettings::default()).unwrap();
    let mut skeleton = Skeleton::new(model.skeleton.clone());
    let settings = NewtonSettings {
        max_iterations: 100,
        ..Default::default()
    };
    let mut solver = NewtonSolver::new(&state.problem, settings).unwrap();
    let mut x = state.problem.mesh.vertices.clone();
    for f in 1..=frames {
        skeleton.set_pose(&Pose::lerp(&Pose::default(), target, f as f64 / frames as f64));
        body.move_bones(&mut state, skeleton.transforms(), &mut x);
        let report = body.solve(&mut state, &mut solver, &mut x).unwrap();
        assert!(report.converged, "frame {f}: {report}");
        if report.inverted_tets > 0 {
            let organs: Vec<_> = body
                .inverted_per_organ(&state, &x)
                .into_iter()
                .filter(|o| o.1 > 0)
                .collect();
            panic!("frame {f}: inverted tets {organs:?}: {report}");
        }
    }
    for p in body.bone_penetration(&model.skeleton, skeleton.transforms(), &x, BONE_TOLERANCE) {
        assert_eq!(
            p.beyond,
            0,
            "{}: {} vertices deeper than {} mm inside a bone (deepest {:.2} mm)",
            p.organ,
            p.beyond,
            BONE_TOLERANCE * 1e3,
            p.max_depth * 1e3
        );
    }
    for (name, d) in body.sheath_deviation(&state, &x) {
        assert!(d < SHEATH_TOLERANCE, "{name} is {:.2} mm off its sheath", d * 1e3);
    }
}

// The three acceptance checks of the posed hand, at level 0 (`cargo run
// --release --example pose_hand -- 30 0 fist`, `-- 10 0 extension`, `-- 10 0
// opposition` print the iterations, the deepest vertices and the sheath
// deviations). The fist converges every frame and no tet inverts; it passes
// since the fat is nearly incompressible (nu 0.48; at 0.45 fat tets at the
// PIP creases invert) and the contact plane lies 0.25 mm under the bone
// surface, or at a vertex's rest depth (at 0.5 mm the skin ends 1.5 mm
// inside). The opposition converges every frame and no tet inverts; it
// passes since positive CMC abduction carries the thumb metacarpal palmarly
// (the other way it turns the thumb metacarpal into the index metacarpal and
// tets invert) and thenar origin vertices on the thumb metacarpal's surface
// are tied to it, not to the carpus (tied to the carpus, one ends 1.4 mm
// inside the metacarpal).

#[test]
fn full_fist_reaches_equilibrium_without_inverted_tets_or_tissue_in_bone() {
    pose_and_check(&Pose::fist(), 30);
}

#[test]
fn full_extension_reaches_equilibrium_without_inverted_tets_or_tissue_in_bone() {
    pose_and_check(&Pose::extension(), 10);
}

#[test]
fn thumb_opposition_reaches_equilibrium_without_inverted_tets_or_tissue_in_bone() {
    pose_and_check(&Pose::thumb_opposition(), 10);
}

#[test]
fn envelope_vertices_inside_the_bones_move_with_them_exactly() {
    let model = handsim::procedural::generate_hand(0).unwrap();
    let (body, mut state) = HandBody::new(&model, &BodySettings::default()).unwrap();
    // the bones are embedded in the envelope: some of its vertices lie in them
    assert!(body.n_prescribed() > 100, "{} prescribed", body.n_prescribed());
    let frozen = state
        .problem
        .frozen()
        .expect("the embedded vertices are frozen")
        .mask()
        .to_vec();
    assert_eq!(frozen.iter().filter(|&&f| f).count(), body.n_prescribed());
    // a scene's own frozen set keeps them frozen
    let merged = body.frozen_with(Some(vec![false; frozen.len()])).unwrap();
    assert_eq!(merged, frozen);
    let mut skeleton = Skeleton::new(model.skeleton.clone());
    let mut pose = Pose::default();
    pose.set(Dof::McpFlexion(Digit::Middle), 30f64.to_radians());
    pose.set(Dof::PipFlexion(Digit::Middle), 30f64.to_radians());
    skeleton.set_pose(&pose);
    let mut solver = NewtonSolver::new(&state.problem, NewtonSettings::default()).unwrap();
    let mut x = state.problem.mesh.vertices.clone();
    body.move_bones(&mut state, skeleton.transforms(), &mut x);
    let report = body.solve(&mut state, &mut solver, &mut x).unwrap();
    assert!(report.converged && report.inverted_tets == 0, "{report}");
    // each frozen vertex is where a rigid motion of one bone takes its rest position
    let rest = model.skeleton.rest_transforms();
    let sdfs = handsim::model::bone_shape::bone_sdfs(&model.skeleton, &rest);
    for (v, _) in frozen.iter().enumerate().filter(|(_, f)| **f) {
        let p = state.problem.mesh.vertices[v];
        let (b, d) = sdfs
            .iter()
            .enumerate()
            .map(|(b, s)| (b, handsim::mesher::Sdf::distance(s.as_ref(), &p)))
            .fold((0, f64::INFINITY), |a, c| if c.1 < a.1 { c } else { a });
        // (or in the forearm's end, held by the carpus)
        let b = if d < 0.0 { b } else { 0 };
        let moved = skeleton.transforms()[b] * rest[b].inverse() * nalgebra::Point3::from(p);
        assert!(
            (moved.coords - x[v]).norm() < 1e-12,
            "vertex {v} does not move with bone {b}"
        );
    }
}
