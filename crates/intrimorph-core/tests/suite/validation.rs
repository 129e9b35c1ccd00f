//! One mesh per validation rule, each breaking only that rule.

use crate::common::*;
use intrimorph_core::{Mesh, MeshError, Vec3};

fn try_build(positions: Vec<Vec3>, faces: &[&[i64]]) -> Result<Mesh, MeshError> {
    let (o, v) = csr(faces);
    Mesh::from_csr(positions, &o, &v).map(|(m, _)| m)
}

fn rule_of(result: Result<Mesh, MeshError>) -> (&'static str, String) {
    let e = result.expect_err("the mesh must be rejected");
    (e.rule(), e.to_string())
}

#[test]
fn valid_solids_pass() {
    for m in [cube(), tetrahedron(), octahedron()] {
        assert_eq!(m.connectivity().euler_characteristic(), 2);
    }
}

#[test]
fn empty_mesh() {
    let (rule, _) = rule_of(Mesh::from_csr(vec![], &[0], &[]).map(|x| x.0));
    assert_eq!(rule, "empty");
}

#[test]
fn non_finite_coordinates() {
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut p = cube_positions();
        p[5][1] = bad;
        let (rule, msg) = rule_of(try_build(p, &CUBE_FACES));
        assert_eq!(rule, "non_finite_coordinate");
        assert!(msg.contains("vertex v5"), "{msg}");
    }
}

/// The supported range: a coordinate beyond ±1e30 names its vertex; a mesh
/// spanning less than 1e-30 is refused as a whole; the ends of the range
/// themselves are valid.
#[test]
fn coordinates_outside_the_supported_range() {
    for bad in [1e308, -1e31, 2e30] {
        let mut p = cube_positions();
        p[6][2] = bad;
        let (rule, msg) = rule_of(try_build(p, &CUBE_FACES));
        assert_eq!(rule, "coordinate_range");
        assert!(msg.contains("vertex v6") && msg.contains("1e30"), "{msg}");
    }
    let tiny: Vec<Vec3> = cube_positions()
        .iter()
        .map(|p| p.map(|x| x * 1e-150))
        .collect();
    let (rule, msg) = rule_of(try_build(tiny, &CUBE_FACES));
    assert_eq!(rule, "coordinate_range");
    assert!(msg.contains("1e-30"), "{msg}");
    for scale in [0.5e30, 1e-30] {
        let p: Vec<Vec3> = cube_positions()
            .iter()
            .map(|p| p.map(|x| x * scale))
            .collect();
        let mesh = try_build(p, &CUBE_FACES).expect("a cube at the end of the range");
        let expected = scale * scale * scale;
        assert!((mesh.volume() - expected).abs() <= 1e-12 * expected);
    }
}

#[test]
fn face_index_out_of_range() {
    let mut faces = CUBE_FACES;
    faces[2] = &[0, 1, 9, 4];
    let (rule, msg) = rule_of(try_build(cube_positions(), &faces));
    assert_eq!(rule, "face_index_out_of_range");
    assert!(msg.contains("face f2") && msg.contains("index 9"), "{msg}");
    faces[2] = &[0, 1, -1, 4];
    assert_eq!(
        rule_of(try_build(cube_positions(), &faces)).0,
        "face_index_out_of_range"
    );
}

#[test]
fn face_with_fewer_than_three_vertices() {
    let mut faces = CUBE_FACES.to_vec();
    faces.push(&[0, 1]);
    let (rule, msg) = rule_of(try_build(cube_positions(), &faces));
    assert_eq!(rule, "face_too_few_vertices");
    assert!(msg.contains("face f6 has 2 vertices"), "{msg}");
}

#[test]
fn repeated_vertex_in_face() {
    let mut faces = CUBE_FACES;
    faces[1] = &[4, 5, 6, 5];
    let (rule, msg) = rule_of(try_build(cube_positions(), &faces));
    assert_eq!(rule, "repeated_vertex_in_face");
    assert!(msg.contains("face f1 visits vertex v5 twice"), "{msg}");
}

#[test]
fn edge_with_three_faces() {
    // A tetrahedron plus a fin on edge v0–v1: edge v0–v1 gets 3 faces.
    let mut p = tetrahedron_positions();
    p.push([3.0, 0.0, 0.0]);
    let mut faces = TETRAHEDRON_FACES.to_vec();
    faces.push(&[0, 1, 4]);
    let (rule, msg) = rule_of(try_build(p, &faces));
    assert_eq!(rule, "non_manifold_edge");
    assert!(
        msg.contains("edge v0\u{2013}v1 has 3 faces: not a manifold"),
        "{msg}"
    );
}

#[test]
fn open_surface() {
    let faces = &CUBE_FACES[..5];
    let (rule, msg) = rule_of(try_build(cube_positions(), faces));
    assert_eq!(rule, "open_boundary");
    assert!(msg.contains("only one face"), "{msg}");
    assert!(
        !msg.contains("weld"),
        "no coincident vertices, no weld hint: {msg}"
    );
}

#[test]
fn open_surface_split_at_seams_suggests_welding() {
    // The cube with its top face on its own copies of the four top vertices.
    let mut p = cube_positions();
    p.extend_from_slice(&cube_positions()[4..8]);
    let mut faces = CUBE_FACES;
    faces[1] = &[8, 9, 10, 11];
    let (rule, msg) = rule_of(try_build(p, &faces));
    assert_eq!(rule, "open_boundary");
    assert!(
        msg.contains("4 vertices share their position") && msg.contains("--weld"),
        "{msg}"
    );
}

#[test]
fn two_components() {
    let mut p = tetrahedron_positions();
    p.extend(
        tetrahedron_positions()
            .iter()
            .map(|q| [q[0] + 5.0, q[1], q[2]]),
    );
    let shifted: Vec<Vec<i64>> = TETRAHEDRON_FACES
        .iter()
        .map(|f| f.iter().map(|&i| i + 4).collect())
        .collect();
    let mut faces: Vec<&[i64]> = TETRAHEDRON_FACES.to_vec();
    faces.extend(shifted.iter().map(|f| f.as_slice()));
    let (rule, msg) = rule_of(try_build(p, &faces));
    assert_eq!(rule, "disconnected");
    assert!(msg.contains("2 separate components"), "{msg}");
}

/// A square torus of 4 × 4 quads.
fn torus() -> (Vec<Vec3>, Vec<Vec<i64>>) {
    let (n, m) = (4usize, 4usize);
    let mut p = Vec::new();
    for i in 0..n {
        let u = i as f64 / n as f64 * std::f64::consts::TAU;
        for j in 0..m {
            let w = j as f64 / m as f64 * std::f64::consts::TAU;
            let r = 3.0 + w.cos();
            p.push([r * u.cos(), r * u.sin(), w.sin()]);
        }
    }
    let id = |i: usize, j: usize| ((i % n) * m + (j % m)) as i64;
    let mut faces = Vec::new();
    for i in 0..n {
        for j in 0..m {
            faces.push(vec![id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    (p, faces)
}

#[test]
fn torus_has_genus_one() {
    let (p, faces) = torus();
    let refs: Vec<&[i64]> = faces.iter().map(|f| f.as_slice()).collect();
    let (rule, msg) = rule_of(try_build(p, &refs));
    assert_eq!(rule, "wrong_genus");
    assert!(msg.contains("genus 1"), "{msg}");
}

#[test]
fn inconsistent_orientation() {
    let mut faces = CUBE_FACES;
    faces[3] = &[1, 5, 6, 2]; // one side face reversed
    let (rule, msg) = rule_of(try_build(cube_positions(), &faces));
    assert_eq!(rule, "inconsistent_orientation");
    assert!(msg.contains("same direction"), "{msg}");
}

#[test]
fn zero_area_face() {
    // A triangular prism whose top triangle is squashed onto a line.
    let p = vec![
        [0., 0., 0.],
        [1., 0., 0.],
        [0., 1., 0.],
        [0., 0., 1.],
        [1., 0., 1.],
        [0.5, 0., 1.],
    ];
    let (rule, msg) = rule_of(try_build(p, &PRISM_FACES));
    assert_eq!(rule, "degenerate_face");
    assert!(msg.contains("face f1 has zero area"), "{msg}");
}

#[test]
fn pinched_vertex() {
    // Two tetrahedra sharing one vertex (v0): closed, every edge has two
    // faces, but v0's faces form two fans.
    let mut p = tetrahedron_positions();
    p.extend(
        tetrahedron_positions()[1..]
            .iter()
            .map(|q| [2.0 - q[0], 2.0 - q[1], 2.0 - q[2]]),
    );
    let mut faces: Vec<Vec<i64>> = TETRAHEDRON_FACES.iter().map(|f| f.to_vec()).collect();
    for f in TETRAHEDRON_FACES {
        // Point reflection keeps orientation reversed: swap two entries.
        let g: Vec<i64> = f.iter().map(|&i| if i == 0 { 0 } else { i + 3 }).collect();
        faces.push(vec![g[0], g[2], g[1]]);
    }
    let refs: Vec<&[i64]> = faces.iter().map(|f| f.as_slice()).collect();
    let (rule, msg) = rule_of(try_build(p, &refs));
    assert_eq!(rule, "non_manifold_vertex");
    assert!(
        msg.contains("vertex v0 is pinched") && msg.contains("2 separate fans"),
        "{msg}"
    );
}

#[test]
fn vertex_on_two_faces() {
    // A cube with vertex v8 in the middle of the edge v0–v1, so v8 is on
    // only the two faces of that edge.
    let mut p = cube_positions();
    p.push([0.5, 0.0, 0.0]);
    let mut faces = CUBE_FACES;
    faces[0] = &[0, 3, 2, 1, 8];
    faces[2] = &[0, 8, 1, 5, 4];
    let (rule, msg) = rule_of(try_build(p, &faces));
    assert_eq!(rule, "vertex_too_few_faces");
    assert!(msg.contains("vertex v8 is on 2 faces"), "{msg}");
}

#[test]
fn unreferenced_vertex() {
    let mut p = cube_positions();
    p.push([9.0, 9.0, 9.0]);
    let (rule, msg) = rule_of(try_build(p, &CUBE_FACES));
    assert_eq!(rule, "unreferenced_vertex");
    assert!(msg.contains("vertex v8 is on no face"), "{msg}");
}

#[test]
fn negative_volume_is_flipped_not_rejected() {
    let reversed: Vec<Vec<i64>> = CUBE_FACES
        .iter()
        .map(|f| f.iter().rev().copied().collect())
        .collect();
    let refs: Vec<&[i64]> = reversed.iter().map(|f| f.as_slice()).collect();
    let (o, v) = csr(&refs);
    let (m, report) = Mesh::from_csr(cube_positions(), &o, &v).unwrap();
    assert!(report.flipped);
    assert!((m.volume() - 1.0).abs() < 1e-12);
    let (_, report) = {
        let (o, v) = csr(&CUBE_FACES);
        Mesh::from_csr(cube_positions(), &o, &v).unwrap()
    };
    assert!(!report.flipped);
}

#[test]
fn malformed_offsets() {
    assert_eq!(
        Mesh::from_csr(cube_positions(), &[0, 3, 2], &[0, 1, 2])
            .unwrap_err()
            .rule(),
        "face_offsets"
    );
    assert_eq!(
        Mesh::from_csr(cube_positions(), &[0, 3], &[0, 1, 2, 3])
            .unwrap_err()
            .rule(),
        "face_offsets"
    );
}
