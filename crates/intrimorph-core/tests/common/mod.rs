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

/// The icosahedron subdivided `level` times, its vertices on the unit
/// sphere (so the vertices themselves are a valid spherical embedding).
#[allow(dead_code)]
pub fn icosphere(level: usize) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut points: Vec<Vec3> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .to_vec();
    let mut triangles: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..level {
        let mut middle = std::collections::HashMap::new();
        let mut next = Vec::with_capacity(triangles.len() * 4);
        let mut mid = |u: u32, v: u32, points: &mut Vec<Vec3>| -> u32 {
            *middle.entry((u.min(v), u.max(v))).or_insert_with(|| {
                let (p, q) = (points[u as usize], points[v as usize]);
                points.push([
                    (p[0] + q[0]) / 2.0,
                    (p[1] + q[1]) / 2.0,
                    (p[2] + q[2]) / 2.0,
                ]);
                (points.len() - 1) as u32
            })
        };
        for &[a, b, c] in &triangles {
            let (ab, bc, ca) = (
                mid(a, b, &mut points),
                mid(b, c, &mut points),
                mid(c, a, &mut points),
            );
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        triangles = next;
    }
    for p in &mut points {
        let l = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        *p = [p[0] / l, p[1] / l, p[2] / l];
    }
    (points, triangles)
}

/// The cube with each face an n × n grid split along one diagonal, pushed
/// onto the unit sphere: axis-aligned great circles full of vertices.
#[allow(dead_code)]
pub fn cube_sphere(n: usize) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut index = std::collections::HashMap::new();
    let mut points: Vec<Vec3> = Vec::new();
    let mut triangles = Vec::new();
    // For each face: its normal axis, sign, and two tangent axes making it
    // counter-clockwise seen from outside.
    for axis in 0..3 {
        for sign in [1.0f64, -1.0] {
            let (i, j) = ((axis + 1) % 3, (axis + 2) % 3);
            let mut id = |a: usize, b: usize, points: &mut Vec<Vec3>| -> u32 {
                let mut p = [0i64; 3];
                p[axis] = if sign > 0.0 { n as i64 } else { -(n as i64) };
                let (u, w) = (2 * a as i64 - n as i64, 2 * b as i64 - n as i64);
                p[i] = if sign > 0.0 { u } else { w };
                p[j] = if sign > 0.0 { w } else { u };
                p[axis] *= 1;
                let key = [p[0], p[1], p[2]];
                *index.entry(key).or_insert_with(|| {
                    let q = [key[0] as f64, key[1] as f64, key[2] as f64];
                    let l = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
                    points.push([q[0] / l, q[1] / l, q[2] / l]);
                    (points.len() - 1) as u32
                })
            };
            for a in 0..n {
                for b in 0..n {
                    let p00 = id(a, b, &mut points);
                    let p10 = id(a + 1, b, &mut points);
                    let p11 = id(a + 1, b + 1, &mut points);
                    let p01 = id(a, b + 1, &mut points);
                    triangles.push([p00, p10, p11]);
                    triangles.push([p00, p11, p01]);
                }
            }
        }
    }
    (points, triangles)
}
