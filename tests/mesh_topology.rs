//! Tests of `handsim::fem::topology`: boundary surface, adjacency, components,
//! and vertex normals, on small meshes built inline.

use std::collections::{BTreeSet, HashMap};

use handsim::fem::mesh::{Tet4, Tet4Mesh, signed_volume};
use handsim::fem::topology::{
    Adjacency, TET_FACES, boundary_faces, boundary_faces_with_tets, components, count_components, enclosed_volume,
    surface_vertex_normals,
};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A box grid of `n[0] x n[1] x n[2]` cubes of size `h`, each cube split into
/// the 6 tets of the Kuhn (Freudenthal) subdivision around its main diagonal,
/// which is conforming across cubes, with the local vertex order varied by
/// [`even_permutation`]. Vertices strictly inside the box are
/// jittered by up to `jitter * h` per axis (deterministic), so that volumes
/// are not all equal while the boundary stays exactly on the box.
fn box_grid(n: [usize; 3], h: [f64; 3], jitter: f64) -> (Vec<Vector3<f64>>, Vec<Tet4>) {
    let [nx, ny, nz] = n;
    let id = |i: usize, j: usize, k: usize| (i + (nx + 1) * (j + (ny + 1) * k)) as u32;
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut vertices = Vec::new();
    for k in 0..=nz {
        for j in 0..=ny {
            for i in 0..=nx {
                let mut p = Vector3::new(i as f64 * h[0], j as f64 * h[1], k as f64 * h[2]);
                let interior = [(i, nx), (j, ny), (k, nz)].iter().all(|&(a, m)| a > 0 && a < m);
                if interior {
                    for d in 0..3 {
                        p[d] += rng.random_range(-jitter..=jitter) * h[d];
                    }
                }
                vertices.push(p);
            }
        }
    }
    // (axis permutation, is it even?)
    let perms = [
        ([0, 1, 2], true),
        ([1, 2, 0], true),
        ([2, 0, 1], true),
        ([0, 2, 1], false),
        ([2, 1, 0], false),
        ([1, 0, 2], false),
    ];
    let mut tets = Vec::new();
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                for (perm, even) in perms {
                    let mut c = [i, j, k];
                    let mut tet = [id(c[0], c[1], c[2]); 4];
                    for (step, &axis) in perm.iter().enumerate() {
                        c[axis] += 1;
                        tet[step + 1] = id(c[0], c[1], c[2]);
                    }
                    // det[e_p0, e_p0 + e_p1, e_p0 + e_p1 + e_p2] = sign(perm)
                    if !even {
                        tet.swap(2, 3);
                    }
                    tets.push(even_permutation(tet, tets.len()));
                }
            }
        }
    }
    (vertices, tets)
}

/// The `k`-th (mod 12) even permutation of a tet's vertices: orientation is
/// kept, but every local face takes a turn on the boundary.
fn even_permutation(t: Tet4, k: usize) -> Tet4 {
    // a 3-cycle of the last three vertices, then a double transposition
    let t = match k % 3 {
        0 => t,
        1 => [t[0], t[2], t[3], t[1]],
        _ => [t[0], t[3], t[1], t[2]],
    };
    match (k / 3) % 4 {
        0 => t,
        1 => [t[1], t[0], t[3], t[2]],
        2 => [t[2], t[3], t[0], t[1]],
        _ => [t[3], t[2], t[1], t[0]],
    }
}

/// Unit cube corners, index = x + 2y + 4z.
fn cube_corners(offset: Vector3<f64>) -> Vec<Vector3<f64>> {
    (0..8)
        .map(|c| offset + Vector3::new((c & 1) as f64, ((c >> 1) & 1) as f64, (c >> 2) as f64))
        .collect()
}

/// The unit cube split into 5 tets (a central one and four corners), with
/// vertex indices shifted by `shift`, each made positively oriented.
fn five_tet_cube(x: &[Vector3<f64>], shift: u32) -> Vec<Tet4> {
    let tets = [[1, 2, 4, 7], [0, 1, 2, 4], [3, 2, 1, 7], [5, 1, 4, 7], [6, 4, 2, 7]];
    tets.iter()
        .map(|&t| {
            let mut t: Tet4 = t.map(|v| v + shift);
            if signed_volume(x, &t) < 0.0 {
                t.swap(2, 3);
            }
            t
        })
        .collect()
}

fn normal(x: &[Vector3<f64>], f: &[u32; 3]) -> Vector3<f64> {
    let [a, b, c] = f.map(|v| x[v as usize]);
    (b - a).cross(&(c - a))
}

fn centroid(x: &[Vector3<f64>], vs: &[u32]) -> Vector3<f64> {
    vs.iter().map(|&v| x[v as usize]).sum::<Vector3<f64>>() / vs.len() as f64
}

#[test]
fn reference_tet_faces_point_outward() {
    let x = vec![Vector3::zeros(), Vector3::x(), Vector3::y(), Vector3::z()];
    let tets = vec![[0, 1, 2, 3]];
    assert!(signed_volume(&x, &tets[0]) > 0.0);
    let faces = boundary_faces(&tets);
    assert_eq!(faces, vec![[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]]);
    let expected = [Vector3::new(1.0, 1.0, 1.0), -Vector3::x(), -Vector3::y(), -Vector3::z()];
    for (f, e) in faces.iter().zip(&expected) {
        assert_eq!(normal(&x, f), *e, "face {f:?}");
    }
    assert!((enclosed_volume(&x, &faces) - 1.0 / 6.0).abs() < 1e-15);
    // TET_FACES[i] is the face opposite local vertex i
    for (i, f) in TET_FACES.iter().enumerate() {
        assert!(!f.contains(&i));
    }
}

#[test]
fn two_tets_sharing_a_face_have_six_boundary_faces() {
    let x = vec![
        Vector3::zeros(),
        Vector3::x(),
        Vector3::y(),
        Vector3::z(),
        Vector3::new(1.0, 1.0, 1.0),
    ];
    let tets = vec![[0, 1, 2, 3], [1, 2, 3, 4]];
    let mut tets = tets;
    if signed_volume(&x, &tets[1]) < 0.0 {
        tets[1].swap(2, 3);
    }
    let mesh = Tet4Mesh::new(x.clone(), tets.clone()).expect("valid");
    let faces = boundary_faces_with_tets(&tets);
    assert_eq!(faces.len(), 6);
    // sorted by tet, shared face [1, 2, 3] absent
    assert!(faces.windows(2).all(|w| w[0].1 <= w[1].1));
    for (f, _) in &faces {
        let key: BTreeSet<u32> = f.iter().copied().collect();
        assert_ne!(key, BTreeSet::from([1, 2, 3]));
    }
    let faces: Vec<_> = faces.into_iter().map(|(f, _)| f).collect();
    assert!((enclosed_volume(&x, &faces) - mesh.total_volume()).abs() < 1e-14);
}

#[test]
fn grid_boundary_is_closed_outward_and_encloses_the_volume() {
    let n = [3, 2, 4];
    let h = [0.5, 1.0, 0.25];
    let (x, tets) = box_grid(n, h, 0.1);
    let mesh = Tet4Mesh::new(x.clone(), tets.clone()).expect("valid grid");
    assert_eq!(mesh.n_tets(), 6 * n[0] * n[1] * n[2]);
    let extent = Vector3::new(n[0] as f64 * h[0], n[1] as f64 * h[1], n[2] as f64 * h[2]);
    let box_volume = extent.product();
    assert!((mesh.total_volume() - box_volume).abs() < 1e-12 * box_volume);

    let with_tets = boundary_faces_with_tets(&tets);
    let faces = boundary_faces(&tets);
    assert_eq!(faces, with_tets.iter().map(|(f, _)| *f).collect::<Vec<_>>());
    assert_eq!(faces, boundary_faces(&tets), "deterministic");
    assert!(with_tets.windows(2).all(|w| w[0].1 <= w[1].1), "ordered by tet");

    // 2 triangles per surface quad
    let surface_quads = 2 * (n[0] * n[1] + n[1] * n[2] + n[2] * n[0]);
    assert_eq!(faces.len(), 2 * surface_quads);

    // enclosed volume = total volume
    let enclosed = enclosed_volume(&x, &faces);
    assert!(
        (enclosed - mesh.total_volume()).abs() < 1e-12 * box_volume,
        "enclosed {enclosed}, total {}",
        mesh.total_volume()
    );

    // closed, consistently oriented 2-manifold: every directed edge once, its
    // reverse once
    let mut directed: HashMap<(u32, u32), usize> = HashMap::new();
    for f in &faces {
        for e in 0..3 {
            *directed.entry((f[e], f[(e + 1) % 3])).or_default() += 1;
        }
    }
    for (&(a, b), &count) in &directed {
        assert_eq!(count, 1, "directed edge ({a}, {b}) used {count} times");
        assert_eq!(directed.get(&(b, a)), Some(&1), "edge ({a}, {b}) is open");
    }
    // Euler characteristic of a sphere
    let n_edges = directed.len() / 2;
    let n_surface_vertices = faces.iter().flatten().collect::<BTreeSet<_>>().len();
    assert_eq!(n_surface_vertices as i64 - n_edges as i64 + faces.len() as i64, 2);

    // every face points away from its tet's centroid, and along the outward
    // normal of the box side it lies on
    for (f, t) in &with_tets {
        let n = normal(&x, f);
        let away = centroid(&x, f) - centroid(&x, &tets[*t]);
        assert!(n.dot(&away) > 0.0, "face {f:?} of tet {t} points inward");
        let c = centroid(&x, f);
        let mut side = Vector3::zeros();
        for d in 0..3 {
            if c[d].abs() < 1e-12 {
                side[d] = -1.0;
            } else if (c[d] - extent[d]).abs() < 1e-12 {
                side[d] = 1.0;
            }
        }
        assert_eq!(side.abs().sum(), 1.0, "face {f:?} is not on one box side");
        assert!((n.normalize() - side).norm() < 1e-12, "face {f:?}: normal {n}");
    }
}

#[test]
fn flipping_every_tet_flips_the_boundary() {
    let (x, tets) = box_grid([2, 2, 2], [1.0; 3], 0.1);
    let flipped: Vec<Tet4> = tets.iter().map(|t| [t[0], t[1], t[3], t[2]]).collect();
    let v = enclosed_volume(&x, &boundary_faces(&tets));
    let vf = enclosed_volume(&x, &boundary_faces(&flipped));
    assert!(v > 0.0);
    assert!((v + vf).abs() < 1e-12);
}

#[test]
fn boundary_of_a_large_grid() {
    // 30 x 30 x 20 cubes = 108 000 tets
    let n = [30, 30, 20];
    let (x, tets) = box_grid(n, [0.01; 3], 0.0);
    let start = std::time::Instant::now();
    let faces = boundary_faces(&tets);
    let elapsed = start.elapsed();
    assert_eq!(faces.len(), 4 * (n[0] * n[1] + n[1] * n[2] + n[2] * n[0]));
    let total: f64 = tets.iter().map(|t| signed_volume(&x, t)).sum();
    assert!((enclosed_volume(&x, &faces) - total).abs() < 1e-12);
    eprintln!("boundary_faces of {} tets: {elapsed:?}", tets.len());
    let start = std::time::Instant::now();
    let adjacency = Adjacency::new(x.len(), &tets);
    eprintln!("Adjacency::new of {} tets: {:?}", tets.len(), start.elapsed());
    assert_eq!(adjacency.n_tets(), tets.len());
}

#[test]
fn adjacency_is_consistent_with_the_tets() {
    let (x, tets) = box_grid([3, 2, 2], [1.0, 0.7, 1.3], 0.1);
    // one unused vertex at the end
    let n_vertices = x.len() + 1;
    let adjacency = Adjacency::new(n_vertices, &tets);
    assert_eq!(adjacency.n_vertices(), n_vertices);
    assert_eq!(adjacency.n_tets(), tets.len());

    // vertex -> tets: exactly the tets that use the vertex, ascending
    let mut expected_vt = vec![Vec::new(); n_vertices];
    let mut expected_vn = vec![BTreeSet::new(); n_vertices];
    for (t, tet) in tets.iter().enumerate() {
        for &v in tet {
            expected_vt[v as usize].push(t as u32);
            for &w in tet {
                if w != v {
                    expected_vn[v as usize].insert(w);
                }
            }
        }
    }
    for v in 0..n_vertices {
        assert_eq!(adjacency.vertex_tets(v), expected_vt[v].as_slice(), "vertex {v}");
        let vn = adjacency.vertex_neighbors(v);
        assert!(vn.windows(2).all(|w| w[0] < w[1]), "sorted, unique");
        assert!(!vn.contains(&(v as u32)), "no self");
        assert_eq!(vn, expected_vn[v].iter().copied().collect::<Vec<_>>());
        for &w in vn {
            assert!(
                adjacency.vertex_neighbors(w as usize).contains(&(v as u32)),
                "{v} -> {w} is not symmetric"
            );
        }
    }
    assert!(adjacency.vertex_tets(n_vertices - 1).is_empty());
    assert!(adjacency.vertex_neighbors(n_vertices - 1).is_empty());
    assert!(adjacency.vertex_tets(n_vertices + 10).is_empty());
    assert!(adjacency.vertex_neighbors(usize::MAX).is_empty());
    assert_eq!(adjacency.tet_neighbors(tets.len()), [None; 4]);

    // tet -> tets across faces: symmetric, sharing exactly the face's vertices,
    // and None exactly on the boundary faces
    let boundary: BTreeSet<(usize, BTreeSet<u32>)> = boundary_faces_with_tets(&tets)
        .into_iter()
        .map(|(f, t)| (t, f.into_iter().collect()))
        .collect();
    let mut n_none = 0;
    for (t1, tet) in tets.iter().enumerate() {
        for (i, nb) in adjacency.tet_neighbors(t1).into_iter().enumerate() {
            let face: BTreeSet<u32> = TET_FACES[i].iter().map(|&l| tet[l]).collect();
            match nb {
                None => {
                    n_none += 1;
                    assert!(boundary.contains(&(t1, face)), "tet {t1} face {i}");
                }
                Some(t2) => {
                    let t2 = t2 as usize;
                    assert_ne!(t1, t2);
                    let other: BTreeSet<u32> = tets[t2].iter().copied().collect();
                    assert!(face.is_subset(&other), "tet {t2} lacks face {face:?}");
                    let back = adjacency.tet_neighbors(t2);
                    let j = back
                        .iter()
                        .position(|&b| b == Some(t1 as u32))
                        .unwrap_or_else(|| panic!("{t2} does not see {t1}"));
                    // t1 sits across the face of t2 opposite the vertex t1 lacks
                    assert!(!tet.contains(&tets[t2][j]));
                }
            }
        }
    }
    assert_eq!(n_none, boundary.len());

    // brute force: tets sharing 3 vertices are face neighbours
    for t1 in 0..tets.len() {
        for t2 in 0..tets.len() {
            let shared = tets[t1].iter().filter(|v| tets[t2].contains(v)).count();
            let neighbours = adjacency.tet_neighbors(t1).contains(&Some(t2 as u32));
            assert_eq!(t1 != t2 && shared == 3, neighbours, "tets {t1}, {t2}");
        }
    }
}

#[test]
fn adjacency_tolerates_bad_connectivity() {
    // indices beyond n_vertices extend the range, a repeated vertex is listed
    // once, and a face shared by three tets gives no neighbours
    let tets = vec![[0, 1, 2, 9], [0, 1, 2, 3], [0, 1, 2, 4], [5, 5, 6, 7]];
    let adjacency = Adjacency::new(4, &tets);
    assert_eq!(adjacency.n_vertices(), 10);
    assert_eq!(adjacency.vertex_tets(9), &[0]);
    assert_eq!(adjacency.vertex_tets(5), &[3]);
    assert_eq!(adjacency.vertex_neighbors(5), &[6, 7]);
    for t in 0..3 {
        assert_eq!(adjacency.tet_neighbors(t)[3], None);
    }
    assert_eq!(count_components(4, &tets), 2);
    let _ = boundary_faces(&tets);
}

#[test]
fn components_of_disjoint_cubes() {
    let mut x = cube_corners(Vector3::zeros());
    x.extend(cube_corners(Vector3::new(3.0, 0.0, 0.0)));
    let a = five_tet_cube(&x, 0);
    let b = five_tet_cube(&x, 8);
    // interleave: b first, then a, then b
    let tets: Vec<Tet4> = [b[0]]
        .into_iter()
        .chain(a.iter().copied())
        .chain(b[1..].iter().copied())
        .collect();
    let labels = components(x.len(), &tets);
    assert_eq!(labels, vec![0, 1, 1, 1, 1, 1, 0, 0, 0, 0]);
    assert_eq!(count_components(x.len(), &tets), 2);
    let mesh = Tet4Mesh::new(x.clone(), tets.clone()).expect("valid");
    assert!((mesh.total_volume() - 2.0).abs() < 1e-14);
    assert_eq!(mesh.report().components, 2);
    assert!(mesh.report().warnings().iter().any(|w| w.contains("2 disconnected")));

    // one cube alone, and two cubes touching in a single vertex
    assert_eq!(count_components(8, &a), 1);
    let touching: Vec<Tet4> = a
        .iter()
        .copied()
        .chain(b.iter().map(|t| t.map(|v| if v == 8 { 7 } else { v })))
        .collect();
    assert_eq!(count_components(16, &touching), 1);
    assert_eq!(count_components(0, &[]), 0);
    assert!(components(5, &[]).is_empty());
}

#[test]
fn components_match_a_breadth_first_search() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..200 {
        let n_vertices = rng.random_range(4..40);
        let n_tets = rng.random_range(0..15);
        let tets: Vec<Tet4> = (0..n_tets)
            .map(|_| std::array::from_fn(|_| rng.random_range(0..n_vertices)))
            .collect();
        let labels = components(n_vertices as usize, &tets);
        assert_eq!(labels.len(), tets.len());
        // brute force: label tets by flood fill over shared vertices
        let mut expected = vec![u32::MAX; tets.len()];
        let mut next = 0;
        for start in 0..tets.len() {
            if expected[start] != u32::MAX {
                continue;
            }
            let mut stack = vec![start];
            expected[start] = next;
            while let Some(t) = stack.pop() {
                for u in 0..tets.len() {
                    if expected[u] == u32::MAX && tets[u].iter().any(|v| tets[t].contains(v)) {
                        expected[u] = next;
                        stack.push(u);
                    }
                }
            }
            next += 1;
        }
        assert_eq!(labels, expected, "tets {tets:?}");
        assert_eq!(count_components(n_vertices as usize, &tets), next as usize);
    }
}

#[test]
fn vertex_normals_of_a_box_surface() {
    let n = [2, 3, 2];
    let h = [1.0, 0.5, 2.0];
    let (x, tets) = box_grid(n, h, 0.1);
    let extent = Vector3::new(2.0, 1.5, 4.0);
    let faces = boundary_faces(&tets);
    let normals = surface_vertex_normals(&x, &faces);
    assert_eq!(normals.len(), x.len());
    let on_surface: BTreeSet<u32> = faces.iter().flatten().copied().collect();
    for (v, (p, nv)) in x.iter().zip(&normals).enumerate() {
        if !on_surface.contains(&(v as u32)) {
            assert_eq!(*nv, Vector3::zeros(), "interior vertex {v}");
            continue;
        }
        assert!((nv.norm() - 1.0).abs() < 1e-12);
        // outward: each component has the sign of the side(s) the vertex is on
        let mut sides = Vector3::zeros();
        for d in 0..3 {
            if p[d].abs() < 1e-12 {
                sides[d] = -1.0;
            } else if (p[d] - extent[d]).abs() < 1e-12 {
                sides[d] = 1.0;
            }
        }
        for d in 0..3 {
            if sides[d] == 0.0 {
                assert!(nv[d].abs() < 1e-12, "vertex {v} normal {nv}");
            } else {
                assert!(nv[d] * sides[d] > 0.0, "vertex {v} normal {nv}");
            }
        }
        if sides.abs().sum() == 1.0 {
            // inside one side: exactly that side's normal
            assert!((nv - sides).norm() < 1e-12, "vertex {v} normal {nv}");
        }
    }
}

#[test]
fn vertex_normals_are_area_weighted() {
    // two triangles at vertex 0: a big one in z = 0 (normal +z, area 2) and a
    // small one in x = 0 (normal +x, area 1/2)
    let x = vec![
        Vector3::zeros(),
        Vector3::new(2.0, 0.0, 0.0),
        Vector3::new(0.0, 2.0, 0.0),
        Vector3::new(0.0, 1.0, 0.0),
        Vector3::new(0.0, 0.0, 1.0),
        Vector3::new(5.0, 5.0, 5.0),
    ];
    // the last face refers to a missing vertex and is skipped
    let faces = vec![[0, 1, 2], [0, 3, 4], [0, 1, 99]];
    let normals = surface_vertex_normals(&x, &faces);
    let expected = Vector3::new(0.5, 0.0, 2.0).normalize();
    assert!((normals[0] - expected).norm() < 1e-15);
    assert_eq!(normals[1], Vector3::z());
    assert_eq!(normals[4], Vector3::x());
    assert_eq!(normals[5], Vector3::zeros());
    assert!(surface_vertex_normals(&[], &faces).is_empty());
}
