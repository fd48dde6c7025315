//! The skin's render surface embedded in the envelope (`handsim::model::render_surface`):
//! exact at rest, rigid motions carried exactly (offsets turn with their
//! tets), the recording draws it, and bad embedding files are typed errors.

mod common;

use std::path::Path;
use std::sync::OnceLock;

use handsim::body::{BodySettings, HandBody};
use handsim::model::anatomy::OrganKind;
use handsim::model::{AssetError, HandModel, write_npy};
use handsim::runtime::output::hand::HandFrameBuilder;
use nalgebra::{Rotation3, Vector3};

fn shipped() -> &'static HandModel {
    static M: OnceLock<HandModel> = OnceLock::new();
    M.get_or_init(|| HandModel::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hand")).unwrap())
}

fn skin() -> &'static handsim::model::Organ {
    shipped().organs.iter().find(|o| o.kind == OrganKind::Envelope).unwrap()
}

#[test]
fn the_render_surface_is_exact_at_rest_and_follows_rigid_motions() {
    let organ = skin();
    let r = organ
        .render_surface
        .as_ref()
        .expect("the shipped skin has a render surface");
    // finer than the simulation boundary, and partly outside the coarse mesh
    let boundary = organ.display_surface(&organ.mesh.vertices);
    assert_eq!(boundary.vertices.len(), r.n_vertices());
    let mut used: Vec<u32> = organ.surface.iter().flatten().copied().collect();
    used.sort_unstable();
    used.dedup();
    let n_boundary = used.len();
    assert!(r.n_vertices() > n_boundary, "{} vs {n_boundary}", r.n_vertices());
    let outside = r.offsets.iter().filter(|d| d.norm() > 0.0).count();
    assert!(outside > 0 && outside < r.n_vertices());
    // exact but for the OBJ file's decimal rounding of the rest vertices
    for (p, q) in boundary.vertices.iter().zip(&r.surface.vertices) {
        assert!((p - q).norm() < 1e-10, "rest: {p} vs {q}");
    }
    for w in &r.weights {
        assert!(w.iter().all(|&x| (0.0..=1.0).contains(&x)));
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
    // a rigid motion of the tissue moves the surface rigidly, offsets included
    let rot = Rotation3::from_euler_angles(0.3, -0.7, 1.1);
    let shift = Vector3::new(0.01, -0.02, 0.03);
    let x: Vec<_> = organ.mesh.vertices.iter().map(|v| rot * v + shift).collect();
    let moved = r.positions(&x, &organ.mesh);
    for (m, p) in moved.iter().zip(&boundary.vertices) {
        assert!((m - (rot * p + shift)).norm() < 1e-12, "{m} vs {}", rot * p + shift);
    }
    // a uniform stretch stretches the inside vertices with it
    let y: Vec<_> = organ.mesh.vertices.iter().map(|v| v * 1.1).collect();
    let stretched = r.positions(&y, &organ.mesh);
    for ((s, p), d) in stretched.iter().zip(&boundary.vertices).zip(&r.offsets) {
        if *d == Vector3::zeros() {
            assert!((s - p * 1.1).norm() < 1e-12);
        } else {
            // the offset turns (here: not at all) but does not stretch
            assert!((s - (p - d) * 1.1 - d).norm() < 1e-12);
        }
    }
}

#[test]
fn the_recording_draws_the_skin_by_its_render_surface() {
    let model = shipped();
    let (body, state) = HandBody::new(model, &BodySettings::default()).unwrap();
    let builder = HandFrameBuilder::new(model, &body, &state.problem);
    let scene = builder.scene();
    let i = scene.organs.iter().position(|o| o.kind == OrganKind::Envelope).unwrap();
    let r = skin().render_surface.as_ref().unwrap();
    assert_eq!(scene.organs[i].n_vertices, r.n_vertices());
    assert_eq!(scene.organs[i].triangles, r.surface.triangles);
    let x = state.problem.mesh.vertices.clone();
    let frame = builder.frame(&[], &state.problem, &x);
    assert_eq!(frame.organs[i].positions.len(), r.n_vertices());
    for (p, q) in frame.organs[i].positions.iter().zip(&r.surface.vertices) {
        let d = handsim::math::vector3(p.as_dvec3()) - q;
        assert!(d.norm() < 1e-6, "{d}");
    }
    assert!(frame.organs[i].strain.iter().all(|&s| s.abs() < 1e-6));
}

#[test]
fn the_bones_carry_the_skin_the_coarse_mesh_misses_in_proportion() {
    let model = shipped();
    let organ = skin();
    let r = organ.render_surface.as_ref().unwrap();
    let carry = r.bones.as_ref().expect("loading derives the bones' share");
    assert_eq!(carry.len(), r.n_vertices());
    assert_eq!(carry.n_bones(), model.skeleton.bones.len());
    // no share inside the mesh; a share in (0, 1] outside, all of it where
    // the coarse envelope's point lies on a bone, which it never does: the
    // bones are embedded in the envelope, whose boundary is the skin alone
    let rest = model.skeleton.rest_transforms();
    let mut on_bone = 0;
    for (v, d) in r.offsets.iter().enumerate() {
        let a = carry.share(v);
        if *d == Vector3::zeros() {
            assert_eq!(a, 0.0);
        } else {
            assert!(a > 0.0 && a <= 1.0, "vertex {v}: {a}");
            on_bone += usize::from(a == 1.0);
        }
    }
    assert_eq!(on_bone, 0, "some of the level-0 skin hangs from a bone");
    // at rest, with the bones at rest, the surface is exact
    let at_rest = organ.posed_display_surface(&organ.mesh.vertices, &rest);
    for (p, q) in at_rest.vertices.iter().zip(&r.surface.vertices) {
        assert!((p - q).norm() < 1e-10, "{p} vs {q}");
    }
    // the whole hand moved rigidly, bones with it: the surface moves rigidly
    let m = nalgebra::Isometry3::new(Vector3::new(0.01, -0.02, 0.03), Vector3::new(0.3, -0.7, 1.1));
    let x: Vec<_> = organ
        .mesh
        .vertices
        .iter()
        .map(|v| m * nalgebra::Point3::from(*v))
        .map(|p| p.coords)
        .collect();
    let bones: Vec<_> = rest.iter().map(|t| m * t).collect();
    let moved = organ.posed_display_surface(&x, &bones);
    for (p, q) in moved.vertices.iter().zip(&r.surface.vertices) {
        let want = (m * nalgebra::Point3::from(*q)).coords;
        assert!((p - want).norm() < 1e-10, "{p} vs {want}");
    }
    // the tissue left at rest while one bone turns: only the vertices that
    // bone skins move, by at most their share of the bone's motion
    let b = model
        .skeleton
        .bones
        .iter()
        .position(|b| b.name == "middle_middle_phalanx")
        .unwrap();
    let mut turned = rest.clone();
    turned[b] = rest[b] * nalgebra::Isometry3::rotation(Vector3::x() * 0.5);
    let sim = organ.display_surface(&organ.mesh.vertices);
    let posed = organ.posed_display_surface(&organ.mesh.vertices, &turned);
    let mut moved_any = false;
    for (v, (p, q)) in posed.vertices.iter().zip(&sim.vertices).enumerate() {
        let rigid = (turned[b] * rest[b].inverse() * nalgebra::Point3::from(r.surface.vertices[v])).coords;
        let bound = carry.share(v) * (rigid - q).norm() + 1e-12;
        assert!(
            (p - q).norm() <= bound,
            "vertex {v}: moved {} > {bound}",
            (p - q).norm()
        );
        moved_any |= (p - q).norm() > 1e-4;
    }
    assert!(moved_any);
}

/// The shipped model saved to a fresh folder, edited, then loaded.
fn edited(name: &str, edit: impl FnOnce(&Path)) -> Result<HandModel, AssetError> {
    let dir = common::TempDir::new(name);
    shipped().save(&dir.0).unwrap();
    edit(&dir.0);
    HandModel::load(&dir.0)
}

#[test]
fn bad_render_surface_files_are_typed_errors() {
    let n = skin().render_surface.as_ref().unwrap().n_vertices();
    let n_tets = skin().mesh.n_tets();
    let folder = format!("organs/{}", skin().name);
    // (name, edit, the file the error names, what it says)
    type Case<'a> = (&'a str, Box<dyn Fn(&Path) + 'a>, &'a str, &'a str);
    let cases: Vec<Case> = vec![
        (
            "weights",
            Box::new(|d: &Path| {
                let w: Vec<f64> = (0..n).flat_map(|_| [0.5, 0.5, 0.5, 0.0]).collect();
                write_npy(&d.join(format!("{folder}/render_weights.npy")), &[n, 4], &w).unwrap()
            }),
            "render_weights.npy",
            "do not sum to 1",
        ),
        (
            "tets",
            Box::new(|d: &Path| {
                let t: Vec<u32> = (0..n).map(|i| if i == 5 { n_tets as u32 } else { 0 }).collect();
                write_npy(&d.join(format!("{folder}/render_tets.npy")), &[n], &t).unwrap()
            }),
            "render_tets.npy",
            "vertex 5",
        ),
        (
            "offsets",
            Box::new(|d: &Path| {
                let o: Vec<f64> = (0..n).flat_map(|_| [0.0, 0.1, 0.0]).collect();
                write_npy(&d.join(format!("{folder}/render_offsets.npy")), &[n, 3], &o).unwrap()
            }),
            "render_offsets.npy",
            "longer than",
        ),
        (
            "count",
            Box::new(|d: &Path| {
                write_npy(&d.join(format!("{folder}/render_offsets.npy")), &[2, 3], &[0.0f64; 6]).unwrap()
            }),
            "render_offsets.npy",
            "2 rows",
        ),
    ];
    for (name, edit, file, words) in cases {
        let err = edited(name, edit).expect_err(name).to_string();
        assert!(err.contains(file) && err.contains(words), "{name}: {err}");
    }
}

/// Two unit cubes 0.3 apart, as two fingers across a gap: a surface point
/// just off the first cube, nearer to the second, is carried by the first
/// when the volume the surface bounds does not bridge the gap, and by the
/// nearer second one without that test.
#[test]
fn a_vertex_is_carried_through_its_own_tissue_not_across_a_gap() {
    use handsim::fem::Tet4Mesh;
    use handsim::model::{EmbeddedSurface, TriSurface};
    use handsim::procedural::box_grid;
    let a = box_grid(Vector3::new(1.0, 1.0, 1.0), [1, 1, 1]).unwrap().mesh;
    let shift = Vector3::new(1.3, 0.0, 0.0);
    let mut vertices = a.vertices.clone();
    vertices.extend(a.vertices.iter().map(|v| v + shift));
    let n = a.vertices.len() as u32;
    let mut tets = a.tets.clone();
    tets.extend(a.tets.iter().map(|t| t.map(|v| v + n)));
    let mesh = Tet4Mesh::new(vertices, tets).unwrap();
    let p = Vector3::new(1.2, 0.5, 0.5);
    let surface = TriSurface {
        vertices: vec![p],
        triangles: vec![[0, 0, 0]],
    };
    // the finer volume: the first cube grown by 0.25 along x, and the second
    let inside = |q: &Vector3<f64>| {
        let across = (0.0..=1.0).contains(&q.y) && (0.0..=1.0).contains(&q.z);
        across && ((-0.01..=1.25).contains(&q.x) || (1.29..=2.31).contains(&q.x))
    };
    let first_cube = |e: &EmbeddedSurface| mesh.tets[e.tets[0] as usize].iter().all(|&v| v < n);
    let through = EmbeddedSurface::embed_within(&mesh, surface.clone(), inside);
    assert!(first_cube(&through), "carried across the gap: tet {}", through.tets[0]);
    assert!((through.offsets[0] - Vector3::new(0.2, 0.0, 0.0)).norm() < 1e-12);
    let nearest = EmbeddedSurface::embed(&mesh, surface);
    assert!(!first_cube(&nearest), "the nearest boundary is the second cube's");
    // both reproduce the point at rest
    for e in [&through, &nearest] {
        assert!((e.positions(&mesh.vertices, &mesh)[0] - p).norm() < 1e-12);
    }
}
