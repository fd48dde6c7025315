//! An organ piece joined to the rest of its mesh only at an edge turns
//! freely about it (a zero-energy mode); `body::pieces` finds such pieces
//! by face connectivity and ties them to the rest, which removes the mode
//! and leaves the rest state an equilibrium.

use handsim::body::pieces::tie_pieces;
use handsim::fem::topology::face_components;
use handsim::fem::{Attachment, Material, Tet4, Tet4Mesh};
use handsim::solver::{AssemblyBuffers, HessianPattern, QuasistaticProblem};
use nalgebra::{Rotation3, Vector3};

/// The unit cube in six tets around its diagonal (vertices 0..8, index = x + 2y + 4z),
/// and a tet sharing only the cube's edge (1, 3) (x = 1, z = 0, along y).
fn cube_with_hinged_tet() -> Tet4Mesh {
    let mut x: Vec<Vector3<f64>> = (0..8)
        .map(|i| Vector3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64))
        .collect();
    x.push(Vector3::new(1.4, 0.3, -0.3));
    x.push(Vector3::new(1.1, 0.6, -0.5));
    let mut tets: Vec<Tet4> = vec![
        [0, 1, 3, 7],
        [0, 3, 2, 7],
        [0, 2, 6, 7],
        [0, 6, 4, 7],
        [0, 4, 5, 7],
        [0, 5, 1, 7],
    ];
    tets.push([1, 3, 8, 9]);
    // orient every tet positively
    for t in &mut tets {
        let [a, b, c, d] = t.map(|v| x[v as usize]);
        if (b - a).cross(&(c - a)).dot(&(d - a)) < 0.0 {
            t.swap(2, 3);
        }
    }
    Tet4Mesh::new(std::mem::take(&mut x), tets).expect("valid mesh")
}

fn problem_with_cube_held() -> QuasistaticProblem {
    let mesh = cube_with_hinged_tet();
    let mut problem = QuasistaticProblem::new(mesh, Material::stable_neo_hookean(1e3, 0.45).unwrap());
    for v in 0..8 {
        let p = problem.mesh.vertices[v];
        let att = Attachment::vertex(&problem.mesh, v, 1e3, p).unwrap();
        problem.attachments.attachments.push(att);
    }
    problem
}

/// Eigenvalues of the exact Hessian at `x`, ascending.
fn hessian_eigenvalues(problem: &QuasistaticProblem, x: &[Vector3<f64>]) -> Vec<f64> {
    let pattern = HessianPattern::new(&problem.mesh, &problem.attachments, Default::default()).unwrap();
    let mut buffers = AssemblyBuffers::default();
    problem.assemble(x, &pattern, false, &mut buffers);
    let dense = pattern.to_dense(buffers.values());
    let mut e: Vec<f64> = dense.symmetric_eigen().eigenvalues.iter().copied().collect();
    e.sort_by(f64::total_cmp);
    e
}

#[test]
fn face_components_split_at_edges_and_label_the_largest_first() {
    let mesh = cube_with_hinged_tet();
    let label = face_components(&mesh.tets);
    assert_eq!(label, vec![0, 0, 0, 0, 0, 0, 1]);
    // two tets sharing a face are one component; reversed order keeps the largest at 0
    let label = face_components(&[[0, 1, 2, 9], [5, 6, 7, 8], [0, 1, 2, 3]]);
    assert_eq!(label, vec![0, 1, 0]);
}

#[test]
fn a_hinged_piece_is_a_zero_mode_until_it_is_tied() {
    let mut problem = problem_with_cube_held();
    let x = problem.mesh.vertices.clone();
    let loose = hessian_eigenvalues(&problem, &x);
    let scale = loose.last().copied().unwrap();
    assert!(
        loose[0].abs() < 1e-9 * scale,
        "the hinged tet should turn freely: smallest eigenvalue {:e} of {scale:e}",
        loose[0]
    );
    let n = problem.attachments.len();
    let n_tets = problem.mesh.n_tets();
    let report = tie_pieces(&mut problem, 0..n_tets, 1e3).unwrap();
    assert_eq!(report.pieces, 1);
    assert_eq!(report.tets, 1);
    assert_eq!(report.tied, 2, "both free vertices reach a cube tet: {report:?}");
    assert_eq!(report.loose, 0);
    assert_eq!(problem.attachments.len(), n + 2);
    let tied = hessian_eigenvalues(&problem, &x);
    assert!(
        tied[0] > 1e-4 * scale,
        "tied, the smallest eigenvalue is {:e} of {scale:e}",
        tied[0]
    );
    // the ties hold the rest shape: zero energy and force there
    let mut grad = vec![Vector3::zeros(); x.len()];
    let energy = problem.energy_gradient(&x, &mut grad);
    assert!(energy.abs() < 1e-12, "rest energy {energy:e}");
    assert!(grad.iter().all(|g| g.norm() < 1e-9), "rest force");
}

#[test]
fn the_ties_turn_with_the_tissue() {
    // without the cube's own springs: a rigid motion of everything costs nothing
    let mut problem = QuasistaticProblem::new(cube_with_hinged_tet(), Material::stable_neo_hookean(1e3, 0.45).unwrap());
    let n_tets = problem.mesh.n_tets();
    tie_pieces(&mut problem, 0..n_tets, 1e3).unwrap();
    let r = Rotation3::from_euler_angles(0.4, -0.7, 1.1);
    let moved: Vec<Vector3<f64>> = problem
        .mesh
        .vertices
        .iter()
        .map(|p| r * p + Vector3::new(0.2, -0.1, 0.3))
        .collect();
    let e = problem.energy(&moved);
    assert!(e.abs() < 1e-9, "a rigid motion changed the energy by {e:e}");
    // while turning the piece alone about its hinge does cost energy
    let mut turned = problem.mesh.vertices.clone();
    let hinge = Rotation3::from_axis_angle(&Vector3::y_axis(), 0.3);
    for v in [8, 9] {
        let p = turned[v] - Vector3::new(1.0, 0.0, 0.0);
        turned[v] = hinge * p + Vector3::new(1.0, 0.0, 0.0);
    }
    assert!(
        problem.energy(&turned) > 1e-3,
        "turning the piece should stretch its ties"
    );
}

#[test]
fn the_mesh_report_counts_and_warns_about_hinged_pieces() {
    let report = cube_with_hinged_tet().report();
    assert_eq!(report.components, 1);
    assert_eq!(report.face_components, 2);
    assert!(
        report
            .warnings()
            .iter()
            .any(|w| w.contains("1 pieces joined to the rest only at an edge")),
        "{:?}",
        report.warnings()
    );
}

#[test]
fn a_piece_is_tied_to_the_tissue_next_to_it_not_across_a_gap() {
    // the cube and its hinged tet, and beside them (sharing no vertex, as a
    // neighbour finger across a gap) a large tet that holds the hinged tet's
    // free vertices deeper than any cube tet does
    let cube = cube_with_hinged_tet();
    let mut x = cube.vertices.clone();
    let mut tets = cube.tets.clone();
    let c = (x[8] + x[9]) / 2.0;
    let big = [
        Vector3::new(3.0, 0.0, 0.0),
        Vector3::new(-3.0, 3.0, 0.0),
        Vector3::new(-3.0, -3.0, 0.0),
        Vector3::new(0.0, 0.0, 3.0),
    ];
    let first = x.len() as u32;
    x.extend(big.iter().map(|d| c + d - Vector3::new(0.0, 0.0, 1.0)));
    tets.push([first, first + 1, first + 2, first + 3]);
    let [a, b, cc, d] = tets[7].map(|v| x[v as usize]);
    if (b - a).cross(&(cc - a)).dot(&(d - a)) < 0.0 {
        tets[7].swap(2, 3);
    }
    let mesh = Tet4Mesh::new(x, tets).unwrap();
    let mut problem = QuasistaticProblem::new(mesh, Material::stable_neo_hookean(1e3, 0.45).unwrap());
    let n = problem.attachments.len();
    let report = tie_pieces(&mut problem, 0..8, 10.0).unwrap();
    // the hinged tet's free vertices are tied to cube tets
    let ties = &problem.attachments.attachments[n..];
    for tie in ties {
        let held = tie.vertices[..tie.len as usize].to_vec();
        if held.contains(&8) || held.contains(&9) {
            assert!(held.iter().all(|&v| v < first), "tied across the gap: {held:?}");
        }
    }
    // and the big tet is a piece of its own, which nothing next to it holds
    assert_eq!(report.pieces, 2, "{report:?}");
    assert_eq!(report.tied, 2, "{report:?}");
    assert_eq!(report.loose, 1, "{report:?}");
    for tie in ties {
        let held = tie.vertices[..tie.len as usize].to_vec();
        assert_eq!(held.iter().filter(|&&v| v < 8).count(), 4, "{held:?}");
    }
}
