//! Mesh pairs for the two-phase tests: smooth, twisted, flat-sided, a
//! polygon mesh, and the public cheburashka poses when they are there.

use super::super::MorphPair;
use crate::geometry::vector::{scale, Vec3};
use crate::mesh::Mesh;
use crate::test_meshes::sphere;
use std::sync::Arc;

/// A round sphere, and the same twisted about its axis and stretched.
pub(super) fn sphere_pair(rings: usize, segments: usize) -> MorphPair {
    let (c, points) = sphere(rings, segments, 0.0);
    let c = Arc::new(c);
    let twisted = points
        .iter()
        .map(|&[x, y, z]| {
            let (s, c) = (1.1 * z).sin_cos();
            [x * c - y * s, x * s + y * c, 1.3 * z]
        })
        .collect();
    let a = Mesh::with_connectivity(c.clone(), points).unwrap();
    let b = Mesh::with_connectivity(c, twisted).unwrap();
    MorphPair::new(Arc::new(a), Arc::new(b)).unwrap()
}

/// A sphere pushed out onto a cube (flat sides: neighbouring faces
/// coplanar at both ends, where the thesis form's guard decides), and
/// the same stretched.
pub(super) fn cube_pair(rings: usize, segments: usize) -> MorphPair {
    let (c, points) = sphere(rings, segments, 0.0);
    let c = Arc::new(c);
    let cube: Vec<Vec3> = points
        .iter()
        .map(|&p| scale(p, 1.0 / p.iter().fold(0.0f64, |m, x| m.max(x.abs()))))
        .collect();
    let stretched = cube
        .iter()
        .map(|&[x, y, z]| [x, 1.2 * y, 0.8 * z])
        .collect();
    let a = Mesh::with_connectivity(c.clone(), cube).unwrap();
    let b = Mesh::with_connectivity(c, stretched).unwrap();
    MorphPair::new(Arc::new(a), Arc::new(b)).unwrap()
}

/// A sphere of quadrilaterals (triangle fans at the poles), and the same
/// twisted: a polygon mesh.
pub(super) fn quad_sphere_pair(rings: usize, segments: usize) -> MorphPair {
    let (_, points) = sphere(rings, segments, 0.0);
    let south = (points.len() - 1) as i64;
    let ring = |r: usize, s: usize| (1 + (r - 1) * segments + s % segments) as i64;
    let mut offsets = vec![0i64];
    let mut faces = Vec::new();
    for s in 0..segments {
        faces.extend([0, ring(1, s), ring(1, s + 1)]);
        offsets.push(faces.len() as i64);
        faces.extend([south, ring(rings - 1, s + 1), ring(rings - 1, s)]);
        offsets.push(faces.len() as i64);
        for r in 1..rings - 1 {
            faces.extend([
                ring(r, s),
                ring(r + 1, s),
                ring(r + 1, s + 1),
                ring(r, s + 1),
            ]);
            offsets.push(faces.len() as i64);
        }
    }
    let twisted = points
        .iter()
        .map(|&[x, y, z]| {
            let (s, c) = (0.8 * z).sin_cos();
            [x * c - y * s, x * s + y * c, 0.9 * z]
        })
        .collect();
    let (a, _) = Mesh::from_csr(points, &offsets, &faces).unwrap();
    let b = Mesh::with_connectivity(a.connectivity().clone(), twisted).unwrap();
    MorphPair::new(Arc::new(a), Arc::new(b)).unwrap()
}

/// Cheburashka's rest pose and pose 01 from the public data, or None (and
/// the test says it is skipped) when the data is not there.
pub(super) fn cheburashka_pair() -> Option<MorphPair> {
    let pair = public_pair(
        "cheburashka-poses",
        "cheburashka.obj",
        "cheburashka__cheburashka-01.obj",
    );
    if pair.is_none() {
        eprintln!("skipped: the public cheburashka poses are not there");
    }
    pair
}

/// A pose pair from the public data beside the repository, when there.
fn public_pair(folder: &str, a: &str, b: &str) -> Option<MorphPair> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(folder);
    let load = |name: &str| {
        let options = tobj::LoadOptions::default();
        let (models, _) = tobj::load_obj(dir.join(name), &options).ok()?;
        let mesh = &models.first()?.mesh;
        let points: Vec<Vec3> = mesh
            .positions
            .chunks(3)
            .map(|p| [p[0], p[1], p[2]])
            .collect();
        let faces: Vec<i64> = mesh.indices.iter().map(|&v| v as i64).collect();
        let arities = if mesh.face_arities.is_empty() {
            vec![3; faces.len() / 3]
        } else {
            mesh.face_arities.clone()
        };
        let offsets: Vec<i64> = std::iter::once(0)
            .chain(arities.iter().scan(0i64, |end, &n| {
                *end += n as i64;
                Some(*end)
            }))
            .collect();
        Some((points, offsets, faces))
    };
    let (points, offsets, faces) = load(a)?;
    let (pose, _, _) = load(b)?;
    let (a, _) = Mesh::from_csr(points, &offsets, &faces).ok()?;
    let b = Mesh::with_connectivity(a.connectivity().clone(), pose).ok()?;
    MorphPair::new(Arc::new(a), Arc::new(b)).ok()
}

/// A sphere with a wobbly radius, and the same stretched along two axes:
/// a smooth pair with no twist.
pub(super) fn stretched_sphere_pair(rings: usize, segments: usize) -> MorphPair {
    let (c, points) = sphere(rings, segments, 0.02);
    let c = Arc::new(c);
    let stretched = points
        .iter()
        .map(|&[x, y, z]| [1.3 * x, y, 0.7 * z])
        .collect();
    let a = Mesh::with_connectivity(c.clone(), points).unwrap();
    let b = Mesh::with_connectivity(c, stretched).unwrap();
    MorphPair::new(Arc::new(a), Arc::new(b)).unwrap()
}
