//! Closed-form test solids shared by the integration tests.
#![allow(dead_code)]

use intrimorph_core::{Mesh, Vec3};

pub fn csr(faces: &[&[i64]]) -> (Vec<i64>, Vec<i64>) {
    let mut offsets = vec![0];
    let mut vertices = Vec::new();
    for f in faces {
        vertices.extend_from_slice(f);
        offsets.push(vertices.len() as i64);
    }
    (offsets, vertices)
}

pub fn build(positions: Vec<Vec3>, faces: &[&[i64]]) -> Mesh {
    let (o, v) = csr(faces);
    Mesh::from_csr(positions, &o, &v)
        .expect("valid test mesh")
        .0
}

/// Unit cube [0, 1]³ as six counter-clockwise quads.
pub fn cube_positions() -> Vec<Vec3> {
    vec![
        [0., 0., 0.],
        [1., 0., 0.],
        [1., 1., 0.],
        [0., 1., 0.],
        [0., 0., 1.],
        [1., 0., 1.],
        [1., 1., 1.],
        [0., 1., 1.],
    ]
}
pub const CUBE_FACES: [&[i64]; 6] = [
    &[0, 3, 2, 1],
    &[4, 5, 6, 7],
    &[0, 1, 5, 4],
    &[1, 2, 6, 5],
    &[2, 3, 7, 6],
    &[3, 0, 4, 7],
];
pub fn cube() -> Mesh {
    build(cube_positions(), &CUBE_FACES)
}

/// Regular tetrahedron with edge length 2√2.
pub fn tetrahedron_positions() -> Vec<Vec3> {
    vec![[1., 1., 1.], [1., -1., -1.], [-1., 1., -1.], [-1., -1., 1.]]
}
pub const TETRAHEDRON_FACES: [&[i64]; 4] = [&[0, 1, 2], &[0, 3, 1], &[0, 2, 3], &[1, 3, 2]];
pub fn tetrahedron() -> Mesh {
    build(tetrahedron_positions(), &TETRAHEDRON_FACES)
}

/// Regular octahedron with vertices at ±1 on the axes.
pub fn octahedron() -> Mesh {
    let p = vec![
        [1., 0., 0.],
        [-1., 0., 0.],
        [0., 1., 0.],
        [0., -1., 0.],
        [0., 0., 1.],
        [0., 0., -1.],
    ];
    build(
        p,
        &[
            &[0, 2, 4],
            &[2, 1, 4],
            &[1, 3, 4],
            &[3, 0, 4],
            &[2, 0, 5],
            &[1, 2, 5],
            &[3, 1, 5],
            &[0, 3, 5],
        ],
    )
}
