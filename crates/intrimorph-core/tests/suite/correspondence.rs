//! General correspondences: valid super-graphs (collapses, surface points) are
//! accepted, and each of the four conditions of thesis §4.2.1 — and the
//! super-graph's own validity — is refused with a message naming it.

use crate::common::*;
use intrimorph_core::correspondence::{Correspondence, CorrespondenceError, SurfacePoint};
use intrimorph_core::{FaceId, Mesh, VertexId};

fn vertices(ids: &[u32]) -> Vec<SurfacePoint> {
    ids.iter()
        .map(|&v| SurfacePoint::Vertex(VertexId(v)))
        .collect()
}

fn identity(n: u32) -> Vec<SurfacePoint> {
    vertices(&(0..n).collect::<Vec<_>>())
}

/// A square pyramid over the cube's bottom: apex 4.
fn pyramid() -> Mesh {
    let positions = vec![
        [0., 0., 0.],
        [1., 0., 0.],
        [1., 1., 0.],
        [0., 1., 0.],
        [0.5, 0.5, 1.2],
    ];
    build(
        positions,
        &[
            &[0, 3, 2, 1],
            &[0, 1, 4],
            &[1, 2, 4],
            &[2, 3, 4],
            &[3, 0, 4],
        ],
    )
}

fn correspond(
    faces: &[&[i64]],
    vertex_count: usize,
    to_a: Vec<SurfacePoint>,
    to_b: Vec<SurfacePoint>,
    a: &Mesh,
    b: &Mesh,
) -> Result<Correspondence, CorrespondenceError> {
    let (offsets, corners) = csr(faces);
    Correspondence::new(vertex_count, &offsets, &corners, to_a, to_b, a, b)
}

#[test]
fn a_cube_whose_top_collapses_to_an_apex_is_valid() {
    let (cube, apex) = (cube(), pyramid());
    let to_pyramid = vertices(&[0, 1, 2, 3, 4, 4, 4, 4]);
    let c = correspond(&CUBE_FACES, 8, identity(8), to_pyramid, &cube, &apex)
        .expect("a valid collapse");
    let on_b = c.positions(intrimorph_core::correspondence::Side::B, &apex);
    assert_eq!(on_b[6], [0.5, 0.5, 1.2]);
    assert_eq!(on_b[1], [1., 0., 0.]);
}

#[test]
fn surface_points_on_edges_and_in_faces_are_valid() {
    let t = tetrahedron();
    // m4 inside face 0 (0, 1, 2), which M splits into three triangles.
    let faces = FACE_SPLIT;
    let mut inside = identity(4);
    inside.push(SurfacePoint::Face {
        face: FaceId(0),
        weights: vec![0.2, 0.3, 0.5],
    });
    correspond(&faces, 5, inside.clone(), inside, &t, &t).expect("a point inside a face");
    // m4 a quarter along edge 1–0, joined to the far corners of both faces
    // on that edge (a super-graph vertex needs three faces, like any mesh's).
    let faces = EDGE_SPLIT;
    let mut on_edge = identity(4);
    on_edge.push(SurfacePoint::Edge {
        from: VertexId(1),
        to: VertexId(0),
        s: 0.25,
    });
    let c = correspond(&faces, 5, on_edge.clone(), on_edge, &t, &t).expect("a point on an edge");
    let x = c.positions(intrimorph_core::correspondence::Side::A, &t);
    assert_eq!(x[4], [1.0, -0.5, -0.5]);
}

fn expect_rule(result: Result<Correspondence, CorrespondenceError>, rule: &str, text: &str) {
    let error = result.expect_err("refused");
    assert_eq!(error.rule(), rule, "{error}");
    assert!(error.to_string().contains(text), "{error}");
}

#[test]
fn each_condition_is_named_when_it_fails() {
    let cube = cube();
    // 1. Onto: m7 goes to v6 as well, so v7 is nobody's image.
    let to_a = vertices(&[0, 1, 2, 3, 4, 5, 6, 6]);
    expect_rule(
        correspond(&CUBE_FACES, 8, to_a, identity(8), &cube, &cube),
        "onto",
        "condition 1 (onto) fails for A: vertex v7 of A",
    );
    // 2. Edge image: m0 and m2 swapped, so edge m0–m4 joins v2 and v4.
    let to_b = vertices(&[2, 1, 0, 3, 4, 5, 6, 7]);
    expect_rule(
        correspond(&CUBE_FACES, 8, identity(8), to_b, &cube, &cube),
        "edge_image",
        "condition 2 (edge image) fails for B",
    );
    // 3. Edge coverage: B's top is two triangles, M's top one quad.
    let mut split: Vec<&[i64]> = CUBE_FACES.to_vec();
    split.splice(1..2, [&[4, 5, 6][..], &[4, 6, 7][..]]);
    let split_top = build(cube_positions(), &split);
    expect_rule(
        correspond(&CUBE_FACES, 8, identity(8), identity(8), &cube, &split_top),
        "edge_coverage",
        "condition 3 (edge coverage) fails for B: edge v4\u{2013}v6 of B is the image of no super-graph edge",
    );
    // 4. Face image: the super-graph turned inside out.
    let reversed: Vec<Vec<i64>> = CUBE_FACES
        .iter()
        .map(|f| f.iter().rev().copied().collect())
        .collect();
    let reversed: Vec<&[i64]> = reversed.iter().map(|f| f.as_slice()).collect();
    expect_rule(
        correspond(&reversed, 8, identity(8), identity(8), &cube, &cube),
        "face_image",
        "with the opposite orientation",
    );
}

#[test]
fn bad_super_graphs_and_bad_points_are_refused() {
    let t = tetrahedron();
    // An open super-graph (one face missing).
    expect_rule(
        correspond(&TETRAHEDRON_FACES[..3], 4, identity(4), identity(4), &t, &t),
        "super_graph",
        "only one face",
    );
    expect_rule(
        correspond(&TETRAHEDRON_FACES, 4, identity(3), identity(4), &t, &t),
        "map_length",
        "3 points, but the super-graph has 4 vertices",
    );
    let faces = EDGE_SPLIT;
    let mut on_edge = identity(4);
    on_edge.push(SurfacePoint::Edge {
        from: VertexId(0),
        to: VertexId(1),
        s: 1.0,
    });
    expect_rule(
        correspond(&faces, 5, on_edge.clone(), on_edge, &t, &t),
        "surface_point",
        "strictly between 0 and 1",
    );
    let faces = FACE_SPLIT;
    let mut inside = identity(4);
    inside.push(SurfacePoint::Face {
        face: FaceId(0),
        weights: vec![0.2, 0.3, 0.6],
    });
    expect_rule(
        correspond(&faces, 5, inside.clone(), inside, &t, &t),
        "surface_point",
        "sum to 1",
    );
}
