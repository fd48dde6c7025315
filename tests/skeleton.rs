//! The skeleton: forward kinematics against rapier's bodies, joint limits,
//! bone surfaces, proportions from the literature.

use std::collections::HashMap;

use handsim::skeleton::{
    Digit, Dof, FingertipTargets, HandSkeleton, IkSettings, N_DOFS, Pose, Segment, Skeleton, bone_surface,
};
use nalgebra::{Isometry3, Point3};
use rand::{Rng, SeedableRng};

fn random_pose(rng: &mut impl Rng) -> Pose {
    let mut p = Pose::default();
    for d in Dof::ALL {
        let (lo, hi) = d.limits();
        p.set(d, rng.random_range(lo..=hi));
    }
    p
}

fn iso_close(a: &Isometry3<f64>, b: &Isometry3<f64>, tol: f64) -> bool {
    (a.translation.vector - b.translation.vector).norm() < tol && a.rotation.angle_to(&b.rotation) < tol
}

#[test]
fn rapier_forward_kinematics_matches_the_reference_product() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut skeleton = Skeleton::new(HandSkeleton::procedural_right_hand());
    assert_eq!(skeleton.model.len(), 20);
    let mut worst: f64 = 0.0;
    for _ in 0..20 {
        let pose = random_pose(&mut rng);
        let report = skeleton.set_pose(&pose);
        assert_eq!(report.count(), 0);
        let reference = skeleton.model.forward_kinematics_reference(&pose);
        let links = skeleton.transforms();
        let bodies = skeleton.world().body_transforms();
        let fresh = skeleton.model.forward_kinematics(&pose);
        for (b, ((r, l), (body, f))) in reference.iter().zip(links).zip(bodies.iter().zip(&fresh)).enumerate() {
            assert!(iso_close(r, l, 1e-12), "bone {b}: reference {r} vs rapier link {l}");
            assert!(iso_close(l, body, 1e-12), "bone {b}: link {l} vs its rigid body {body}");
            assert!(
                iso_close(l, f, 1e-12),
                "bone {b}: kept multibody {l} vs a fresh one {f}"
            );
            worst = worst.max((r.translation.vector - l.translation.vector).norm());
        }
        // the multibody's coordinates are the pose
        let coords = skeleton
            .world()
            .articulation()
            .coordinates(&skeleton.world().physics().multibody_joints);
        for d in Dof::ALL {
            assert!((coords.get(d) - pose.get(d)).abs() < 1e-12, "{}", d.name());
        }
    }
    eprintln!("rapier vs reference forward kinematics: at most {worst:.1e} m");
}

#[test]
fn the_joints_are_rapier_multibody_joints_with_the_limits() {
    let skeleton = Skeleton::new(HandSkeleton::procedural_right_hand());
    let world = skeleton.world();
    let joints = &world.physics().multibody_joints;
    let multibodies: Vec<_> = joints.multibodies().collect();
    assert_eq!(multibodies.len(), 1, "one multibody rooted at the carpus");
    // 20 revolute DoFs in reduced coordinates; the root is fixed
    assert_eq!(multibodies[0].ndofs(), 20);
    for d in Dof::ALL {
        let id = world.articulation().dof_link(d).expect("every DoF has its joint");
        let link = multibodies[0].link(id.id).unwrap();
        let limits = link
            .joint
            .data
            .limits(rapier3d_f64::prelude::JointAxis::AngX)
            .expect("limited");
        let (lo, hi) = d.limits();
        assert_eq!((limits.min, limits.max), (lo, hi), "{}", d.name());
        assert!(link.joint.kinematic, "{}: a kinematic joint", d.name());
    }
}

#[test]
fn rapier_derives_body_velocities_from_the_move() {
    let mut skeleton = Skeleton::new(HandSkeleton::procedural_right_hand());
    let before = skeleton.transforms().to_vec();
    let mut pose = Pose::default();
    pose.set(Dof::McpFlexion(Digit::Index), 0.3);
    skeleton.set_pose(&pose);
    let after = skeleton.transforms().to_vec();
    let v = skeleton.world().body_velocities();
    let tip = skeleton.model.find(Some(Digit::Index), Segment::Distal).unwrap().id.0 as usize;
    let expected =
        (after[tip].translation.vector - before[tip].translation.vector) / handsim::skeleton::world::DEFAULT_STEP;
    assert!(expected.norm() > 0.1);
    // rapier integrates the rotation exactly, the chord is not the arc: a few % apart
    assert!(
        (v[tip] - expected).norm() < 0.05 * expected.norm(),
        "{} vs {}",
        v[tip],
        expected
    );
}

#[test]
fn poses_are_clamped_to_the_joint_limits_and_reported() {
    let mut skeleton = Skeleton::new(HandSkeleton::procedural_right_hand());
    let mut pose = Pose::default();
    pose.set(Dof::PipFlexion(Digit::Ring), 3.0)
        .set(Dof::McpAbduction(Digit::Index), -1.0);
    let report = skeleton.set_pose(&pose);
    assert_eq!(report.count(), 2, "{report}");
    assert_eq!(skeleton.pose().get(Dof::PipFlexion(Digit::Ring)), 100f64.to_radians());
    assert_eq!(
        skeleton.pose().get(Dof::McpAbduction(Digit::Index)),
        -15f64.to_radians()
    );
    assert!(report.to_string().contains("ring_pip_flexion"));
}

#[test]
fn joint_names_round_trip_and_unknown_names_are_errors() {
    for d in Dof::ALL {
        assert_eq!(Dof::from_name(&d.name()), Some(d));
        assert_eq!(Dof::ALL[d.index()], d);
    }
    assert_eq!(Dof::ALL.len(), N_DOFS);
    let p = Pose::from_named([("index_mcp_flexion", 0.5), ("thumb_ip_flexion", 0.2)]).unwrap();
    assert_eq!(p.get(Dof::McpFlexion(Digit::Index)), 0.5);
    assert!(Pose::from_named([("index_wrist", 0.5)]).is_err());
    assert!(Pose::from_named([("index_mcp_flexion", f64::NAN)]).is_err());
}

#[test]
fn bone_surfaces_are_closed_outward_and_follow_their_bodies() {
    let mut skeleton = Skeleton::new(HandSkeleton::procedural_right_hand());
    skeleton.set_pose(&Pose::fist());
    let bodies = skeleton.world().body_transforms();
    for (bone, t) in skeleton.model.bones.iter().zip(skeleton.transforms()) {
        let s = bone_surface(bone);
        // closed: every directed edge once, its reverse once
        let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
        for tri in &s.triangles {
            for k in 0..3 {
                *edges.entry((tri[k], tri[(k + 1) % 3])).or_default() += 1;
            }
        }
        for (&(a, b), &n) in &edges {
            assert_eq!(n, 1, "{}: edge used {n} times", bone.name);
            assert_eq!(edges.get(&(b, a)), Some(&1), "{}: edge without its twin", bone.name);
        }
        // outward: positive enclosed volume, close to the expected size
        let vol: f64 = s
            .triangles
            .iter()
            .map(|t| {
                let (a, b, c) = (
                    s.vertices[t[0] as usize],
                    s.vertices[t[1] as usize],
                    s.vertices[t[2] as usize],
                );
                a.dot(&b.cross(&c)) / 6.0
            })
            .sum();
        assert!(vol > 0.0, "{}: enclosed volume {vol}", bone.name);
        if bone.segment != Segment::Carpus {
            let r = 0.5 * (bone.radii.0 + bone.radii.1);
            let cylinder = std::f64::consts::PI * r * r * bone.length;
            assert!(
                vol > 0.4 * cylinder && vol < 1.2 * cylinder,
                "{}: volume {vol} vs {cylinder}",
                bone.name
            );
        }
        // the surface placed by FK and by the rapier body coincide
        let b = &bodies[bone.id.0 as usize];
        for v in &s.vertices {
            let p = Point3::from(*v);
            assert!((t * p - b * p).norm() < 1e-9);
        }
    }
}

#[test]
fn proportions_and_directions_are_anatomical() {
    let sk = HandSkeleton::procedural_right_hand();
    let neutral = sk.rest_transforms();
    let tip = |d: Digit, x: &[Isometry3<f64>]| {
        let b = sk.find(Some(d), Segment::Distal).unwrap();
        x[b.id.0 as usize] * Point3::new(0.0, b.length, 0.0)
    };
    // middle fingertip: base + metacarpal + three phalanges along the (almost) straight finger
    let middle = tip(Digit::Middle, &neutral);
    assert!(
        (middle.y - (0.015 + 0.0646 + 0.04463 + 0.02633 + 0.0174)).abs() < 2e-3,
        "{middle}"
    );
    // fingertips ordered radial to ulnar along x; the thumb is radial and palmar
    let xs: Vec<f64> = Digit::FINGERS.iter().map(|&d| tip(d, &neutral).x).collect();
    assert!(xs.windows(2).all(|w| w[0] > w[1]), "{xs:?}");
    let thumb = tip(Digit::Thumb, &neutral);
    assert!(thumb.x > xs[0] && thumb.z > 0.0, "{thumb}");
    // flexion moves tips palmar (+z) and toward the wrist
    let fist = sk.forward_kinematics(&Pose::fist());
    for d in Digit::FINGERS {
        let (n, f) = (tip(d, &neutral), tip(d, &fist));
        assert!(f.z > n.z + 0.005 && f.y < n.y - 0.05, "{d:?}: {n} -> {f}");
    }
    // index abduction moves the index tip radially
    let mut spread = Pose::default();
    spread
        .set(Dof::McpAbduction(Digit::Index), 0.2)
        .set(Dof::McpAbduction(Digit::Little), 0.2);
    let s = sk.forward_kinematics(&spread);
    assert!(tip(Digit::Index, &s).x > tip(Digit::Index, &neutral).x + 0.005);
    assert!(tip(Digit::Little, &s).x < tip(Digit::Little, &neutral).x - 0.005);
    // opposition brings the thumb tip across the palm toward the ulnar side
    let o = sk.forward_kinematics(&Pose::thumb_opposition());
    assert!(
        tip(Digit::Thumb, &o).x < thumb.x - 0.01,
        "{} vs {thumb}",
        tip(Digit::Thumb, &o)
    );
    // palmar abduction of the thumb CMC carries the metacarpal head palmarly,
    // away from the index metacarpal's head; adduction toward it
    let head = |d: Digit, x: &[Isometry3<f64>]| {
        let b = sk.find(Some(d), Segment::Metacarpal).unwrap();
        x[b.id.0 as usize] * Point3::new(0.0, b.length, 0.0)
    };
    let gap = |x: &[Isometry3<f64>]| (head(Digit::Thumb, x) - head(Digit::Index, x)).norm();
    let cmc = |a: f64| {
        let mut p = Pose::default();
        p.set(Dof::ThumbCmcAbduction, a);
        sk.forward_kinematics(&p)
    };
    let (abducted, adducted) = (cmc(0.3), cmc(-0.3));
    assert!(head(Digit::Thumb, &abducted).z > head(Digit::Thumb, &neutral).z + 0.005);
    assert!(gap(&abducted) > gap(&neutral) + 0.005 && gap(&adducted) < gap(&neutral) - 0.005);
    // and opposition keeps it clear of the index metacarpal (the first web space)
    assert!(
        gap(&o) > gap(&neutral),
        "{} vs {} mm",
        gap(&o) * 1e3,
        gap(&neutral) * 1e3
    );
}

#[test]
fn bone_lengths_match_the_literature_table() {
    // the shared literature folder is beside the repository in development and CI
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/literature/bone_lengths_mm.csv");
    let Ok(text) = std::fs::read_to_string(&path) else {
        eprintln!("skipped: {} not found", path.display());
        return;
    };
    let sk = HandSkeleton::procedural_right_hand();
    let mut checked = 0;
    for line in text.lines().filter(|l| !l.starts_with('#') && !l.starts_with("digit")) {
        let cols: Vec<&str> = line.split(',').collect();
        let digit = Digit::ALL.into_iter().find(|d| d.name() == cols[0]).unwrap();
        for (k, seg) in [Segment::Metacarpal, Segment::Proximal, Segment::Middle, Segment::Distal]
            .into_iter()
            .enumerate()
        {
            if let Ok(mm) = cols[k + 1].trim().parse::<f64>() {
                let bone = sk.find(Some(digit), seg).unwrap();
                assert!(
                    (bone.length * 1e3 - mm).abs() < 1e-9,
                    "{}: {} vs {mm}",
                    bone.name,
                    bone.length * 1e3
                );
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 19);
}

fn fingertip(sk: &HandSkeleton, x: &[Isometry3<f64>], d: Digit) -> nalgebra::Vector3<f64> {
    let b = sk.find(Some(d), Segment::Distal).unwrap();
    (x[b.id.0 as usize] * Point3::new(0.0, b.length, 0.0)).coords
}

#[test]
fn fingertip_targets_within_reach_are_reached_within_the_limits() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let skeleton = Skeleton::new(HandSkeleton::procedural_right_hand());
    let sk = &skeleton.model;
    let mut worst: f64 = 0.0;
    let mut iterations = 0;
    for _ in 0..30 {
        let goal = random_pose(&mut rng);
        let x = sk.forward_kinematics_reference(&goal);
        let mut targets = FingertipTargets::new();
        for d in Digit::ALL {
            targets.set(d, fingertip(sk, &x, d));
        }
        let (pose, report) = skeleton.solve_fingertips(&targets, &IkSettings::default());
        assert_eq!(report.digits.len(), 5);
        assert_eq!(report.unreached().count(), 0, "{report}");
        // the report's tips are where the pose puts them
        let reached = sk.forward_kinematics_reference(&pose);
        for r in &report.digits {
            let tip = fingertip(sk, &reached, r.digit);
            assert!((tip - r.tip).norm() < 1e-12);
            assert!(
                (tip - r.target).norm() <= 1e-5,
                "{:?}: {} mm",
                r.digit,
                (tip - r.target).norm() * 1e3
            );
            worst = worst.max((tip - r.target).norm());
            iterations = iterations.max(r.iterations);
        }
        assert_eq!(pose.clamped().1.count(), 0, "the pose is within the limits");
    }
    eprintln!(
        "reachable targets: at most {:.1e} m off, {iterations} iterations",
        worst
    );
}

#[test]
fn a_target_out_of_reach_ends_at_the_closest_point_within_the_limits() {
    let skeleton = Skeleton::new(HandSkeleton::procedural_right_hand());
    let sk = &skeleton.model;
    let neutral = sk.forward_kinematics_reference(&Pose::default());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    // far out: distal of the straight finger, behind the hand (dorsal, which
    // the finger cannot bend toward), and across the palm out of reach
    for (d, offset) in [
        (Digit::Index, nalgebra::Vector3::new(0.0, 0.2, 0.0)),
        (Digit::Middle, nalgebra::Vector3::new(0.0, 0.0, -0.08)),
        (Digit::Little, nalgebra::Vector3::new(0.15, -0.05, 0.05)),
        (Digit::Thumb, nalgebra::Vector3::new(-0.2, 0.05, 0.03)),
    ] {
        let target = fingertip(sk, &neutral, d) + offset;
        let mut targets = FingertipTargets::new();
        targets.set(d, target);
        let (pose, report) = skeleton.solve_fingertips(&targets, &IkSettings::default());
        assert_eq!(pose.clamped().1.count(), 0, "{d:?}: within the limits");
        let r = &report.digits[0];
        assert_eq!(report.unreached().count(), 1, "{report}");
        assert!(report.to_string().contains("out of reach"), "{report}");
        // no pose of that digit within the limits gets closer (20,000 samples)
        let mut best = f64::INFINITY;
        for _ in 0..20_000 {
            let x = sk.forward_kinematics_reference(&random_pose(&mut rng));
            best = best.min((fingertip(sk, &x, d) - target).norm());
        }
        assert!(
            r.distance() <= best + 1e-4,
            "{d:?}: IK ends {:.2} mm away, a sampled pose {:.2} mm",
            r.distance() * 1e3,
            best * 1e3
        );
        // and the other digits kept the start pose
        for o in Dof::ALL {
            let same_digit = sk
                .bones
                .iter()
                .any(|b| b.digit == Some(d) && (b.flexion == Some(o) || b.abduction.map(|a| a.0) == Some(o)));
            if !same_digit {
                assert_eq!(pose.get(o), 0.0, "{}", o.name());
            }
        }
    }
}

#[test]
fn a_target_that_is_not_finite_leaves_its_digit_and_is_reported() {
    let skeleton = Skeleton::new(HandSkeleton::procedural_right_hand());
    let mut targets = FingertipTargets::new();
    targets
        .set(Digit::Ring, nalgebra::Vector3::new(f64::NAN, 0.1, 0.0))
        .set(Digit::Index, nalgebra::Vector3::new(0.0, f64::INFINITY, 0.0));
    let (pose, report) = skeleton.solve_fingertips(&targets, &IkSettings::default());
    assert_eq!(pose, Pose::default());
    assert_eq!(report.unreached().count(), 2, "{report}");
    assert!(pose.angles.iter().all(|a| a.is_finite()));
}
