//! Closed-form test solids shared by the integration tests.
#![allow(dead_code)]

#[path = "../../../src/test_meshes/uv_sphere.rs"]
mod uv_sphere;

use intrimorph_core::{Mesh, Vec3};
use proptest::prelude::*;
use uv_sphere::uv_sphere_triangles;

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

/// The tetrahedron with vertex m4 on edge 0–1, joined to the far corners of
/// both faces on that edge (a super-graph vertex needs three faces, like any
/// mesh's).
pub const EDGE_SPLIT: [&[i64]; 6] = [
    &[0, 4, 2],
    &[4, 1, 2],
    &[0, 3, 4],
    &[4, 3, 1],
    &[0, 2, 3],
    &[1, 3, 2],
];
/// The tetrahedron with vertex m4 inside face 0 (0, 1, 2), split in three.
pub const FACE_SPLIT: [&[i64]; 6] = [
    &[0, 1, 4],
    &[1, 2, 4],
    &[2, 0, 4],
    &[0, 3, 1],
    &[0, 2, 3],
    &[1, 3, 2],
];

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

/// A triangular prism: two triangles (0, 1, 2 below, 3, 4, 5 above) joined
/// by three quads, counter-clockwise seen from outside.
pub fn prism_positions() -> Vec<Vec3> {
    let h = 3f64.sqrt() / 2.0;
    vec![
        [0., 0., 0.],
        [1., 0., 0.],
        [0.5, h, 0.],
        [0., 0., 1.5],
        [1., 0., 1.5],
        [0.5, h, 1.5],
    ]
}
pub const PRISM_FACES: [&[i64]; 5] = [
    &[0, 2, 1],
    &[3, 4, 5],
    &[0, 1, 4, 3],
    &[1, 2, 5, 4],
    &[2, 0, 3, 5],
];
pub fn prism() -> Mesh {
    build(prism_positions(), &PRISM_FACES)
}

/// An L-shaped prism (the L polygon has one reflex corner, the prism one
/// reflex edge), its bottom at z = 0 and top at z = 1 placed by `place`
/// (corner of the L, z).
pub fn l_prism(place: impl Fn([f64; 2], f64) -> Vec3) -> Mesh {
    let l: [[f64; 2]; 6] = [[0., 0.], [2., 0.], [2., 1.], [1., 1.], [1., 2.], [0., 2.]];
    let p = [0.0, 1.0]
        .iter()
        .flat_map(|&z| l.iter().map(move |&q| (q, z)))
        .map(|(q, z)| place(q, z))
        .collect();
    let bottom: Vec<i64> = (0..6).rev().collect();
    let top: Vec<i64> = (6..12).collect();
    let mut faces: Vec<Vec<i64>> = vec![bottom, top];
    for i in 0..6i64 {
        let j = (i + 1) % 6;
        faces.push(vec![i, j, j + 6, i + 6]);
    }
    let refs: Vec<&[i64]> = faces.iter().map(|f| f.as_slice()).collect();
    build(p, &refs)
}

/// A closed triangulated sphere of `rings` × `segments` (poles at the ends)
/// whose vertex `i` sits at radius `radii[i % radii.len()]`: a star-shaped
/// solid, valid for any positive radii (the same connectivity for every
/// choice, so two choices are a pair).
pub fn star_sphere(rings: usize, segments: usize, radii: &[f64]) -> Mesh {
    let mut directions: Vec<Vec3> = vec![[0.0, 0.0, 1.0]];
    for r in 1..rings {
        let polar = std::f64::consts::PI * r as f64 / rings as f64;
        for s in 0..segments {
            let azimuth = std::f64::consts::TAU * s as f64 / segments as f64;
            directions.push([
                polar.sin() * azimuth.cos(),
                polar.sin() * azimuth.sin(),
                polar.cos(),
            ]);
        }
    }
    directions.push([0.0, 0.0, -1.0]);
    let faces = uv_sphere_triangles(rings, segments);
    let positions = directions
        .iter()
        .enumerate()
        .map(|(i, d)| {
            let radius = radii[i % radii.len()];
            [radius * d[0], radius * d[1], radius * d[2]]
        })
        .collect();
    let borrowed: Vec<&[i64]> = faces.iter().map(|f| f.as_slice()).collect();
    build(positions, &borrowed)
}

/// A rigid motion `x ↦ R x + d`.
#[derive(Debug, Clone, Copy)]
pub struct RigidMotion {
    pub rotation: [[f64; 3]; 3],
    pub translation: Vec3,
}

impl RigidMotion {
    /// The rotation of the unit quaternion along `q` (any non-zero 4-vector)
    /// followed by the translation `translation`.
    pub fn from_quaternion(q: [f64; 4], translation: Vec3) -> RigidMotion {
        let length = q.iter().map(|x| x * x).sum::<f64>().sqrt();
        let [w, x, y, z] = q.map(|c| c / length);
        RigidMotion {
            rotation: [
                [
                    1. - 2. * (y * y + z * z),
                    2. * (x * y - w * z),
                    2. * (x * z + w * y),
                ],
                [
                    2. * (x * y + w * z),
                    1. - 2. * (x * x + z * z),
                    2. * (y * z - w * x),
                ],
                [
                    2. * (x * z - w * y),
                    2. * (y * z + w * x),
                    1. - 2. * (x * x + y * y),
                ],
            ],
            translation,
        }
    }

    pub fn apply(&self, p: Vec3) -> Vec3 {
        let r = &self.rotation;
        std::array::from_fn(|i| {
            r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2] + self.translation[i]
        })
    }

    pub fn apply_all(&self, points: &[Vec3]) -> Vec<Vec3> {
        points.iter().map(|&p| self.apply(p)).collect()
    }

    /// `mesh` moved, on the same connectivity.
    pub fn moved(&self, mesh: &Mesh) -> Mesh {
        Mesh::with_connectivity(
            mesh.connectivity().clone(),
            self.apply_all(mesh.positions()),
        )
        .expect("a rigid motion keeps a mesh valid")
    }
}

/// The largest distance between corresponding points.
pub fn largest_distance(p: &[Vec3], q: &[Vec3]) -> f64 {
    assert_eq!(p.len(), q.len());
    p.iter()
        .zip(q)
        .map(|(a, b)| {
            let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
        })
        .fold(0.0, f64::max)
}

/// The diagonal of the bounding box of `points`.
pub fn diagonal(points: &[Vec3]) -> f64 {
    let (lo, hi) = intrimorph_core::geometry::bounding_box(points);
    intrimorph_core::geometry::vector::norm(intrimorph_core::geometry::vector::sub(hi, lo))
}

/// A bitwise comparison of two point lists (−0 and +0 differ, NaN equals
/// itself), for the promises of exact ends.
pub fn bitwise_equal(p: &[Vec3], q: &[Vec3]) -> bool {
    p.len() == q.len()
        && p.iter()
            .zip(q)
            .all(|(a, b)| (0..3).all(|i| a[i].to_bits() == b[i].to_bits()))
}

/// A property test's configuration: `cases` random inputs from a fixed seed
/// (the same inputs on every run, so a failure is reproducible and the run
/// time bounded), with nothing written to disk.
pub fn seeded(cases: u32) -> proptest::test_runner::Config {
    proptest::test_runner::Config {
        cases,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(23),
        ..proptest::test_runner::Config::default()
    }
}

/// Vertex radii of a star-shaped sphere: bumpy, but far from folding.
pub fn radii() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(0.75f64..1.25, 7..=11)
}

/// A rigid motion: a rotation from a random quaternion and a translation.
pub fn motion() -> impl Strategy<Value = RigidMotion> {
    (
        prop::array::uniform4(-1.0f64..1.0),
        prop::array::uniform3(-5.0f64..5.0),
    )
        .prop_filter("a quaternion with a direction", |(q, _)| {
            q.iter().map(|x| x * x).sum::<f64>() > 1e-2
        })
        .prop_map(|(q, d)| RigidMotion::from_quaternion(q, d))
}
