//! Muscle fiber fields and bounded biharmonic weights:
//! fibers along a straight spindle's axis and along a curved tube's
//! centreline, orthonormal frames, typed errors for bad regions, and BBW
//! weights that are bounded, interpolate their handles, form a partition of
//! unity, satisfy the QP's optimality conditions and are smoother than the
//! clamped unconstrained biharmonic weights; and the same on every muscle of
//! the level-0 hand.

use handsim::fem::topology::boundary_faces;
use handsim::fem::{Material, Tet4Mesh};
use handsim::fibers::{
    EmptyRegion, FiberError, FiberField, FiberSettings, RegionRole, automatic_handles, fiber_field, organ_fiber_field,
};
use handsim::fit::{BbwError, BbwSettings, Biharmonic, ContractionBasis, bounded_biharmonic_weights};
use handsim::model::Organ;
use handsim::model::anatomy::{BoneRegion, OrganKind};
use handsim::model::fibers::HandleError;
use handsim::procedural::{StructuredMesh, spindle, tube};
use handsim::skeleton::BoneId;
use nalgebra::{Matrix3, Vector3};

// the seed's straight muscle (scenes::straight_muscle defaults)
const LENGTH: f64 = 0.12;
const R_MAX: f64 = 0.012;
const R_END: f64 = 0.005;
const ALONG: usize = 24;

fn test_spindle() -> StructuredMesh {
    spindle(LENGTH, R_MAX, R_END, 4, ALONG).unwrap()
}

fn centroid(mesh: &Tet4Mesh, t: usize) -> Vector3<f64> {
    mesh.tets[t]
        .iter()
        .map(|&v| mesh.vertices[v as usize])
        .sum::<Vector3<f64>>()
        / 4.0
}

/// Worst and volume-weighted mean angle (degrees) between each tet's fiber and `expected(t)`.
fn angles(mesh: &Tet4Mesh, field: &FiberField, expected: impl Fn(usize) -> Vector3<f64>) -> (f64, f64) {
    let mut worst: f64 = 0.0;
    let mut mean = 0.0;
    for t in 0..mesh.n_tets() {
        let a = field.fibers[t].dot(&expected(t)).clamp(-1.0, 1.0).acos().to_degrees();
        worst = worst.max(a);
        mean += a * mesh.volumes[t];
    }
    (worst, mean / mesh.total_volume())
}

fn spindle_field(grid: &StructuredMesh) -> FiberField {
    fiber_field(
        &grid.mesh,
        &grid.layer(0),
        &grid.layer(ALONG as u32),
        &FiberSettings::default(),
    )
    .unwrap()
}

/// Fiber angles on a spindle with `across` × `along` cells: to the axis
/// (worst, mean, worst in the core within half the local radius) and to the
/// slender-body streamlines (worst, mean).
fn spindle_angles(across: usize, along: usize) -> ([f64; 3], [f64; 2], FiberField, StructuredMesh) {
    let grid = spindle(LENGTH, R_MAX, R_END, across, along).unwrap();
    let mesh = &grid.mesh;
    let field = fiber_field(
        mesh,
        &grid.layer(0),
        &grid.layer(along as u32),
        &FiberSettings::default(),
    )
    .unwrap();
    let (worst, mean) = angles(mesh, &field, |_| Vector3::z());
    let pi = std::f64::consts::PI;
    let r = |z: f64| R_END + (R_MAX - R_END) * (pi * z / LENGTH).sin();
    let dr = |z: f64| (R_MAX - R_END) * pi / LENGTH * (pi * z / LENGTH).cos();
    let mut core_worst: f64 = 0.0;
    for t in 0..mesh.n_tets() {
        let c = centroid(mesh, t);
        if c.xy().norm() < 0.5 * r(c.z) {
            core_worst = core_worst.max(field.fibers[t].z.clamp(-1.0, 1.0).acos().to_degrees());
        }
    }
    // slender body: the level sets of u are nearly flat and the flow lines keep
    // their relative radius ρ/r(z), so the fiber is (ρ̂ (ρ/r) r'(z), 1), normalized
    let streamline = |t: usize| {
        let c = centroid(mesh, t);
        let radial = Vector3::new(c.x, c.y, 0.0) / r(c.z);
        (radial * dr(c.z) + Vector3::z()).normalize()
    };
    let (s_worst, s_mean) = angles(mesh, &field, streamline);
    ([worst, mean, core_worst], [s_worst, s_mean], field, grid)
}

#[test]
fn spindle_fibers_are_parallel_to_its_axis() {
    let ([worst, mean, core], [s_worst, s_mean], field, grid) = spindle_angles(4, ALONG);
    // the surface tapers by up to atan(π (r_max - r_end) / L) = 10.4° at the
    // ends, and the Neumann condition turns the fibers there along it
    let taper = (std::f64::consts::PI * (R_MAX - R_END) / LENGTH).atan().to_degrees();
    println!(
        "spindle {} tets: fiber to axis worst {worst:.2}°, mean {mean:.2}°, core worst {core:.2}° \
         (taper {taper:.1}°); to the slender-body streamlines worst {s_worst:.2}°, mean {s_mean:.2}°",
        grid.mesh.n_tets()
    );
    assert!(worst < 15.0, "worst angle {worst}°");
    assert!(mean < 4.0, "mean angle {mean}°");
    assert!(core < 5.0, "core worst angle {core}°");
    assert!(s_mean < 2.0, "mean angle to the streamlines {s_mean}°");
    assert!(
        field.fibers.iter().all(|f| f.z > 0.0),
        "fibers point from origin to insertion"
    );
    assert_eq!(field.report.filled_tets, 0);
    assert_eq!(
        (field.report.origin_vertices, field.report.insertion_vertices),
        (25, 25)
    );
    // refinement brings the fibers closer to the streamlines
    let (_, [fine_worst, fine_mean], _, fine) = spindle_angles(8, 2 * ALONG);
    println!(
        "refined spindle {} tets: to the streamlines worst {fine_worst:.2}°, mean {fine_mean:.2}°",
        fine.mesh.n_tets()
    );
    assert!(fine_mean < 0.75 * s_mean, "refinement: mean {fine_mean}° vs {s_mean}°");
}

#[test]
fn cylinder_fibers_are_exactly_axial() {
    let grid = spindle(LENGTH, R_END, R_END, 3, 12).unwrap();
    let field = fiber_field(&grid.mesh, &grid.layer(0), &grid.layer(12), &FiberSettings::default()).unwrap();
    let (worst, _) = angles(&grid.mesh, &field, |_| Vector3::z());
    assert!(worst < 1e-6, "worst angle {worst}°");
    for (v, p) in grid.mesh.vertices.iter().enumerate() {
        assert!((field.coordinate[v] - p.z / LENGTH).abs() < 1e-12);
    }
}

/// A tube bent along a quarter circle of radius `BEND` about the z axis: the
/// angle θ about the axis is harmonic and has zero normal derivative on the
/// tube's surface, so the exact fiber is the circle's tangent e_θ.
#[test]
fn bent_tube_fibers_follow_its_centreline() {
    const BEND: f64 = 0.04;
    let centreline: Vec<Vector3<f64>> = (0..=64)
        .map(|i| {
            let a = std::f64::consts::FRAC_PI_2 * i as f64 / 64.0;
            Vector3::new(BEND * a.cos(), BEND * a.sin(), 0.0)
        })
        .collect();
    let grid = tube(&centreline, 0.006, 4, 32).unwrap();
    let mesh = &grid.mesh;
    let field = fiber_field(mesh, &grid.layer(0), &grid.layer(32), &FiberSettings::default()).unwrap();
    let (worst, mean) = angles(mesh, &field, |t| {
        let c = centroid(mesh, t);
        Vector3::new(-c.y, c.x, 0.0).normalize()
    });
    println!(
        "bent tube {} tets: fiber to e_θ worst {worst:.2}°, mean {mean:.2}°",
        mesh.n_tets()
    );
    assert!(worst < 5.0, "worst angle {worst}°");
    assert!(mean < 1.5, "mean angle {mean}°");
    check_frames(&field);
}

fn check_frames(field: &FiberField) {
    for (r, f) in field.frames.iter().zip(&field.fibers) {
        assert!(
            (r.transpose() * r - Matrix3::identity()).norm() < 1e-12,
            "not orthonormal: {r}"
        );
        assert!((r.determinant() - 1.0).abs() < 1e-12, "not right-handed: {r}");
        assert!((r.column(0) - f).norm() < 1e-15, "first axis is not the fiber");
        assert!((f.norm() - 1.0).abs() < 1e-12);
    }
}

#[test]
fn frames_are_orthonormal_right_handed_and_smooth_on_the_spindle() {
    let grid = test_spindle();
    let mesh = &grid.mesh;
    let field = spindle_field(&grid);
    check_frames(&field);
    // reference axis: least aligned with the mean fiber (z), so x; the second
    // axis is x made orthogonal to the fiber
    assert_eq!(field.reference_axis, Vector3::x());
    assert_eq!(field.report.frame_fallbacks, 0);
    for (r, f) in field.frames.iter().zip(&field.fibers) {
        assert!(r.column(1).dot(&Vector3::x().cross(f)).abs() < 1e-12);
        assert!(r.column(1).x > 0.0);
    }
    // across every face the second axis turns no more than 1.5 times the fiber does
    let adjacency = handsim::fem::topology::Adjacency::new(mesh.n_vertices(), &mesh.tets);
    let angle = |a: Vector3<f64>, b: Vector3<f64>| a.dot(&b).clamp(-1.0, 1.0).acos();
    let mut worst_ratio: f64 = 0.0;
    for t in 0..mesh.n_tets() {
        for s in adjacency.tet_neighbors(t).into_iter().flatten() {
            let (rt, rs) = (field.frames[t], field.frames[s as usize]);
            let turn = angle(rt.column(1).into(), rs.column(1).into());
            let fiber_turn = angle(rt.column(0).into(), rs.column(0).into());
            assert!(
                turn <= 1.5 * fiber_turn + 1e-12,
                "tets {t}, {s}: frame turns {turn}, fiber {fiber_turn}"
            );
            if fiber_turn > 1e-9 {
                worst_ratio = worst_ratio.max(turn / fiber_turn);
            }
        }
    }
    println!("frame turn / fiber turn across faces: at most {worst_ratio:.3}");
}

fn organ_with(mesh: Tet4Mesh, origin: BoneRegion, insertion: BoneRegion) -> Organ {
    Organ {
        name: "test".into(),
        kind: OrganKind::Muscle,
        material: Material::stable_neo_hookean(5e4, 0.45).unwrap(),
        surface: boundary_faces(&mesh.tets),
        mesh,
        origin: vec![origin],
        insertion: vec![insertion],
        tendon: None,
        fibers: None,
        render_surface: None,
    }
}

#[test]
fn empty_regions_are_typed_errors_and_the_nearest_fallback_is_reported() {
    let grid = test_spindle();
    let s = FiberSettings::default();
    let (origin, insertion) = (grid.layer(0), grid.layer(ALONG as u32));
    assert_eq!(
        fiber_field(&grid.mesh, &[], &insertion, &s),
        Err(FiberError::EmptyRegion {
            role: RegionRole::Origin
        })
    );
    assert_eq!(
        fiber_field(&grid.mesh, &origin, &[], &s),
        Err(FiberError::EmptyRegion {
            role: RegionRole::Insertion
        })
    );
    // organ regions: a ball around the origin end cap, and one 5 mm beyond the insertion end
    let ball = |z: f64, radius: f64| BoneRegion {
        bone: BoneId(0),
        centre: Vector3::new(0.0, 0.0, z),
        radius,
    };
    let organ = organ_with(grid.mesh.clone(), ball(0.0, 0.004), ball(LENGTH + 0.007, 0.002));
    match organ_fiber_field(&organ, &s) {
        Err(FiberError::RegionMissesMesh {
            role: RegionRole::Insertion,
            vertices: 0,
            gap,
        }) => assert!((gap - 0.005).abs() < 1e-12, "gap {gap}"),
        other => panic!("expected RegionMissesMesh, got {other:?}"),
    }
    let nearest = FiberSettings {
        empty_region: EmptyRegion::Nearest { depth: 1e-4 },
        ..s
    };
    let field = organ_fiber_field(&organ, &nearest).unwrap();
    let gap = field.report.insertion_gap.unwrap();
    assert!((gap - 0.005).abs() < 1e-12);
    assert_eq!(field.report.origin_gap, None);
    // the cap within 0.1 mm of the nearest vertex (the insertion end's centre): that vertex alone
    assert_eq!(field.report.insertion_vertices, 1);
    // too few vertices count as missing
    let strict = FiberSettings {
        min_region_vertices: 2,
        ..s
    };
    let organ = organ_with(grid.mesh.clone(), ball(0.0, 0.004), ball(LENGTH, 1e-4));
    assert!(matches!(
        organ_fiber_field(&organ, &strict),
        Err(FiberError::RegionMissesMesh {
            role: RegionRole::Insertion,
            vertices: 1,
            ..
        })
    ));
}

/// Checks the QP's KKT conditions for raw (unnormalized) weights `w`:
/// gradient zero where free, pointing into the box where at a bound.
fn check_optimality(op: &Biharmonic, mesh: &Tet4Mesh, handles: &[usize], w: &[f64]) {
    let q = op.operator();
    let g = q.mul(w);
    let scale = q.max_diagonal();
    let fixed: Vec<bool> = {
        let mut f = vec![false; mesh.n_vertices()];
        for &h in handles {
            for &v in &mesh.tets[h] {
                f[v as usize] = true;
            }
        }
        f
    };
    for v in (0..w.len()).filter(|&v| !fixed[v]) {
        if w[v] == 0.0 {
            assert!(g[v] >= -1e-9 * scale, "vertex {v} at 0 wants to grow: {}", g[v]);
        } else if w[v] == 1.0 {
            assert!(g[v] <= 1e-9 * scale, "vertex {v} at 1 wants to shrink: {}", g[v]);
        } else {
            assert!(g[v].abs() <= 1e-8 * scale, "free vertex {v} not stationary: {}", g[v]);
        }
    }
}

fn check_basis(mesh: &Tet4Mesh, basis: &ContractionBasis, partition_tolerance: f64) {
    let n = basis.n_handles();
    for w in [&basis.vertex_weights, &basis.tet_weights] {
        assert!(
            w.iter().all(|&x| (-1e-9..=1.0 + 1e-9).contains(&x)),
            "weight outside [0, 1]"
        );
        for row in w.row_iter() {
            assert!(
                (row.sum() - 1.0).abs() <= partition_tolerance,
                "row sums to {}",
                row.sum()
            );
        }
    }
    for (k, &h) in basis.handles.iter().enumerate() {
        for j in 0..n {
            assert_eq!(basis.tet_weights[(h, j)], if j == k { 1.0 } else { 0.0 }, "U[{h}, {j}]");
        }
        for &v in &mesh.tets[h] {
            assert_eq!(basis.vertex_weights[(v as usize, k)], 1.0);
        }
    }
}

#[test]
fn bounded_biharmonic_weights_on_the_spindle() {
    let grid = test_spindle();
    let mesh = &grid.mesh;
    let field = spindle_field(&grid);
    let handles = automatic_handles(mesh, &field, 4).unwrap();
    // spread along the axis, in order, one per volume quarter
    let z: Vec<f64> = handles.iter().map(|&h| centroid(mesh, h).z).collect();
    assert!(z.windows(2).all(|p| p[0] < p[1]), "handles not in order: {z:?}");
    println!("handles {handles:?} at z = {z:?} m");

    let raw = bounded_biharmonic_weights(
        mesh,
        &handles,
        &BbwSettings {
            normalize: false,
            ..BbwSettings::default()
        },
    )
    .unwrap();
    println!("partition error before normalizing {:.3e}", raw.report.partition_error);
    check_basis(mesh, &raw, 0.2);
    let basis = bounded_biharmonic_weights(mesh, &handles, &BbwSettings::default()).unwrap();
    check_basis(mesh, &basis, 1e-12);
    assert_eq!(basis.report.partition_error, raw.report.partition_error);

    let mut op = Biharmonic::new(mesh).unwrap();
    for j in 0..handles.len() {
        let w: Vec<f64> = raw.vertex_weights.column(j).iter().copied().collect();
        check_optimality(&op, mesh, &handles, &w);
        let free = op.unconstrained(mesh, &handles, j).unwrap();
        let overshoot = free.iter().map(|&x| (-x).max(x - 1.0)).fold(0.0, f64::max);
        let clamped: Vec<f64> = free.iter().map(|x| x.clamp(0.0, 1.0)).collect();
        let (e_bbw, e_clamped) = (op.energy(&w), op.energy(&clamped));
        let r = &raw.report.handles[j];
        println!(
            "handle {j}: {} active-set iterations (changes {:?}), {} at 0, {} at 1; \
             unconstrained overshoot {overshoot:.3}; energy bbw {e_bbw:.4e} vs clamped {e_clamped:.4e} ({:.3})",
            r.iterations,
            r.changes,
            r.lower,
            r.upper,
            e_bbw / e_clamped
        );
        assert!(
            overshoot > 1e-3,
            "the unconstrained weights already lie in [0, 1]: nothing to compare"
        );
        assert!(
            e_bbw < e_clamped,
            "bounded weights are not smoother than clamped: {e_bbw} vs {e_clamped}"
        );
        assert!((e_bbw - raw.report.energies[j]).abs() <= 1e-12 * e_bbw);
        assert_eq!(*r.changes.last().unwrap(), 0);
        assert!(r.max_violation <= 1e-10 && r.max_dual_violation <= 1e-10 * op.operator().max_diagonal());
    }
    println!(
        "partition error before normalizing {:.2e}; Q nnz {}, factor nnz {}",
        raw.report.partition_error, raw.report.operator_nnz, raw.report.factor_nnz
    );
    // a = U â: the handles' values at the handles, in between elsewhere
    let a = basis.contraction(&[0.8, 0.9, 1.0, 1.1]);
    for (k, &h) in handles.iter().enumerate() {
        assert!((a[h] - [0.8, 0.9, 1.0, 1.1][k]).abs() < 1e-15);
    }
    assert!(a.iter().all(|&x| (0.8 - 1e-12..=1.1 + 1e-12).contains(&x)));
}

#[test]
fn caller_handles_override_the_automatic_choice() {
    let grid = test_spindle();
    let mesh = &grid.mesh;
    // one tet in each of three cells along the axis (6 tets per cell, 16 cells per layer)
    let per_layer = 6 * 4 * 4;
    let handles = [2 * per_layer + 30, 12 * per_layer + 30, 21 * per_layer + 30];
    let basis = bounded_biharmonic_weights(mesh, &handles, &BbwSettings::default()).unwrap();
    assert_eq!(basis.handles, handles);
    check_basis(mesh, &basis, 1e-12);
    assert_eq!(basis.tet_weights.ncols(), 3);
    // handles sharing a vertex contradict each other
    let err = bounded_biharmonic_weights(mesh, &[30, 31], &BbwSettings::default()).unwrap_err();
    assert!(
        matches!(err, BbwError::Handles(HandleError::SharedVertex { a: 30, b: 31, .. })),
        "{err:?}"
    );
}

#[test]
fn every_hand_muscle_gets_fibers_and_bounded_weights() {
    let model = handsim::procedural::generate_hand(0).unwrap();
    // the procedural muscles stop short of their insertion balls: take the 3 mm cap nearest
    let settings = FiberSettings {
        min_region_vertices: 3,
        empty_region: EmptyRegion::Nearest { depth: 3e-3 },
        ..FiberSettings::default()
    };
    let mut count = 0;
    for organ in model.organs.iter().filter(|o| o.kind == OrganKind::Muscle) {
        let field = organ_fiber_field(organ, &settings).unwrap_or_else(|e| panic!("{}: {e}", organ.name));
        check_frames(&field);
        let handles = automatic_handles(&organ.mesh, &field, 4).unwrap();
        let basis = bounded_biharmonic_weights(&organ.mesh, &handles, &BbwSettings::default())
            .unwrap_or_else(|e| panic!("{}: {e}", organ.name));
        check_basis(&organ.mesh, &basis, 1e-12);
        // the handles lie in order along the fiber
        let u: Vec<f64> = handles.iter().map(|&h| field.tet_coordinate(&organ.mesh, h)).collect();
        assert!(
            u.windows(2).all(|p| p[0] < p[1]),
            "{}: handles at u = {u:?}",
            organ.name
        );
        count += 1;
    }
    assert_eq!(count, 14);
}
