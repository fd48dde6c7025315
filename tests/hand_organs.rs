//! The procedural hand's organs: the required anatomy (the named organs, the
//! ten tendon groups on their sides, origins and insertions on different
//! bones, fat softer than muscle and tendon stiffer), and valid,
//! connected, good-quality meshes at the coarsest level of detail.

use handsim::mesher::Sdf;
use handsim::model::anatomy::{OrganKind, Side};
use handsim::model::bone_shape::rest_bones_sdf;
use handsim::procedural::hand::{LevelOfDetail, mesh_organs};
use handsim::procedural::organs::hand_organs;
use handsim::skeleton::{Digit, HandSkeleton, Pose};
use nalgebra::Vector3;

#[test]
fn organs_cover_the_required_anatomy() {
    let sk = HandSkeleton::procedural_right_hand();
    let organs = hand_organs(&sk);
    let names: Vec<&str> = organs.iter().map(|o| o.name.as_str()).collect();
    for required in [
        "skin",
        "thenar",
        "adductor_pollicis",
        "hypothenar",
        "dorsal_interosseous_1",
        "palmar_interosseous_1",
        "lumbrical_1",
    ] {
        assert!(names.contains(&required), "missing {required}: {names:?}");
    }
    let tendons: Vec<_> = organs.iter().filter_map(|o| o.tendon.as_ref()).collect();
    assert_eq!(tendons.len(), 10);
    for d in Digit::ALL {
        for side in [Side::Palmar, Side::Dorsal] {
            let t = tendons.iter().find(|t| t.digit == d && t.side == side).expect("group");
            let expected: &[&str] = match (d, side) {
                (Digit::Thumb, Side::Palmar) => &["flexor pollicis longus"],
                (Digit::Thumb, Side::Dorsal) => &["extensor pollicis longus"],
                (Digit::Index, Side::Dorsal) => &["extensor indicis", "extensor digitorum"],
                (Digit::Little, Side::Dorsal) => &["extensor digiti minimi"],
                (_, Side::Dorsal) => &["extensor digitorum"],
                (_, Side::Palmar) => &["flexor digitorum superficialis", "flexor digitorum profundus"],
            };
            assert_eq!(
                t.members,
                expected.iter().map(|m| m.to_string()).collect::<Vec<_>>(),
                "{d:?} {side:?}"
            );
            // the group leaves the palm proximally, past the wrist, into the forearm stump
            assert!(t.centreline.last().unwrap().0.y < -0.005);
            // palmar groups run on the palmar side (local +z) of their sheath bones, dorsal ones dorsally
            let fk = sk.rest_transforms();
            for (p, b) in &t.centreline {
                let Some(b) = b else { continue };
                if b.0 == 0 {
                    continue;
                }
                let local = fk[b.0 as usize].inverse_transform_point(&nalgebra::Point3::from(*p));
                let expect_palmar = side == Side::Palmar;
                assert_eq!(local.z > 0.0, expect_palmar, "{d:?} {side:?}: {local}");
            }
        }
    }
    for o in organs.iter().filter(|o| o.kind == OrganKind::Muscle) {
        assert!(!o.origin.is_empty() && !o.insertion.is_empty(), "{}", o.name);
        assert_ne!(o.origin[0].bone, o.insertion[0].bone, "{}", o.name);
    }
    // fat much softer than muscle, tendon much stiffer
    let e = |k: OrganKind| organs.iter().find(|o| o.kind == k).unwrap().material.lame.mu;
    assert!(e(OrganKind::Envelope) < 0.5 * e(OrganKind::Muscle) && e(OrganKind::Tendon) > 50.0 * e(OrganKind::Muscle));
}

#[test]
fn organs_mesh_into_valid_connected_meshes() {
    let sk = HandSkeleton::procedural_right_hand();
    let organs = hand_organs(&sk);
    let lod = LevelOfDetail::level(0).unwrap();
    let meshes = mesh_organs(&organs, &lod).unwrap();
    let bones = rest_bones_sdf(&sk);
    for m in &meshes {
        let report = m.mesh.report();
        assert_eq!(report.components, 1, "{} has {} pieces", m.name, report.components);
        assert!(m.quality.min_dihedral_deg > 10.0, "{}: {}", m.name, m.quality);
        assert!(m.mesh.n_tets() > 50, "{}: only {} tets", m.name, m.mesh.n_tets());
        if m.kind == OrganKind::Envelope {
            // the bones are embedded in the envelope: no tet lies wholly inside one
            let sdfs = handsim::model::bone_shape::bone_sdfs(&sk, &sk.rest_transforms());
            let inside = m
                .mesh
                .tets
                .iter()
                .filter(|t| {
                    sdfs.iter()
                        .any(|s| t.iter().all(|&v| s.distance(&m.mesh.vertices[v as usize]) < 0.0))
                })
                .count();
            assert_eq!(inside, 0, "{inside} envelope tets wholly inside a bone");
            // ...and every bone lies inside the hand: some envelope vertices are in the bones
            let embedded = m.mesh.vertices.iter().filter(|v| bones.distance(v) < 0.0).count();
            assert!(embedded > 100, "{embedded} envelope vertices in the bones");
        }
    }
    // the envelope encloses most of the hand: a plausible volume (adult hand ~ 350-500 ml with bones)
    let skin = meshes.iter().find(|m| m.kind == OrganKind::Envelope).unwrap();
    let ml = skin.mesh.total_volume() * 1e6;
    assert!(ml > 150.0 && ml < 600.0, "envelope volume {ml} ml");
}

/// The contact search skips a bone whose bounding ball is far: the ball must
/// hold the bone, i.e. bound its distance from below, at any pose.
#[test]
fn bone_bounds_bound_the_bone_distance_from_below() {
    use handsim::model::bone_shape::{bone_bounds, bone_sdf};
    let sk = HandSkeleton::procedural_right_hand();
    let mut seed = 11u64;
    let mut rand = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for pose in [Pose::default(), Pose::fist(), Pose::pinch()] {
        let transforms = sk.forward_kinematics(&pose);
        for b in &sk.bones {
            let t = &transforms[b.id.0 as usize];
            let Some((centre, radius)) = bone_bounds(b, t) else {
                continue;
            };
            let sdf = bone_sdf(b, t);
            for _ in 0..400 {
                // points around and inside the ball
                let p = centre + Vector3::new(rand(), rand(), rand()) * (3.0 * radius);
                let d = sdf.distance(&p);
                assert!(
                    d >= (p - centre).norm() - radius - 1e-12,
                    "{}: distance {d} below the bound {}",
                    b.name,
                    (p - centre).norm() - radius
                );
            }
        }
    }
}

/// `handsim generate --graded-edge`: the envelope refined at the skin around
/// the digits' joints is one conforming piece of good tets, finer there and
/// as coarse as the lattice elsewhere, and keeps the hand's volume.
#[test]
fn graded_envelope_is_finer_at_the_joints_and_conforming() {
    use handsim::fem::topology::{boundary_faces, enclosed_volume};
    use handsim::procedural::organs::joint_balls;
    let sk = HandSkeleton::procedural_right_hand();
    let envelope: Vec<_> = hand_organs(&sk)
        .into_iter()
        .filter(|o| o.kind == OrganKind::Envelope)
        .collect();
    let lattice = LevelOfDetail::level(0).unwrap();
    let graded = LevelOfDetail {
        envelope_min_edge: Some(4.5e-3),
        ..lattice
    };
    let plain = &mesh_organs(&envelope, &lattice).unwrap()[0];
    let fine = &mesh_organs(&envelope, &graded).unwrap()[0];
    eprintln!(
        "lattice: {} tets, {}\ngraded: {} tets, {}",
        plain.mesh.n_tets(),
        plain.quality,
        fine.mesh.n_tets(),
        fine.quality
    );
    assert_eq!(fine.mesh.report().components, 1);
    assert!(fine.quality.min_dihedral_deg > 8.0, "{}", fine.quality);
    let faces = boundary_faces(&fine.mesh.tets);
    let volume = fine.mesh.total_volume();
    assert!(
        (enclosed_volume(&fine.mesh.vertices, &faces) - volume).abs() < 1e-9 * volume,
        "conforming"
    );
    let (v0, v1) = (plain.mesh.total_volume(), volume);
    assert!((v1 - v0).abs() < 0.01 * v0, "volume {v0} -> {v1}");
    // mean edge of the tets at the skin near a joint, and far from every joint
    let balls = joint_balls(&sk);
    let mean_edge = |m: &handsim::fem::Tet4Mesh, near: bool| {
        let mut sum = (0.0, 0usize);
        for (t, &vol) in m.tets.iter().zip(&m.volumes) {
            let c = t.iter().map(|&v| m.vertices[v as usize]).sum::<Vector3<f64>>() / 4.0;
            let inside = balls.iter().any(|(b, r)| (c - b).norm() < *r);
            let at_skin = envelope[0].sdf.distance(&c) > -3e-3;
            if at_skin && inside == near && balls.iter().all(|(b, r)| near || (c - b).norm() > r + 8e-3) {
                sum.0 += (6.0 * std::f64::consts::SQRT_2 * vol).cbrt();
                sum.1 += 1;
            }
        }
        sum.0 / sum.1.max(1) as f64
    };
    let (near, far) = (mean_edge(&fine.mesh, true), mean_edge(&fine.mesh, false));
    let (near0, far0) = (mean_edge(&plain.mesh, true), mean_edge(&plain.mesh, false));
    eprintln!("mean edge at the skin near the joints {near0:.4} -> {near:.4} m, far {far0:.4} -> {far:.4} m");
    assert!(near < 0.75 * near0, "near the joints {near0} -> {near}");
    // graded, not uniform: the longest-edge closure spreads the refinement
    // some way beyond the balls, but the skin far from the joints stays coarser
    assert!(far > 1.5 * near, "far from the joints {far0} -> {far}, near {near}");
}
