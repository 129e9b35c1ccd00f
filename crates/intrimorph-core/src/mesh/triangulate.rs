//! Splitting chosen polygon faces into triangles. The intrinsic parameters
//! of a non-planar polygon are not defined, so morphing splits exactly the
//! faces that are off their plane (docs/design.md §3.5) and keeps every other
//! polygon whole.

use super::{Connectivity, FaceId};
use crate::geometry::vector::{cross, dot, normalize, sub, Vec3};

/// New faces in CSR form, with the original face of every new face.
#[derive(Debug, Clone, PartialEq)]
pub struct Triangulation {
    pub face_offsets: Vec<i64>,
    pub face_vertices: Vec<i64>,
    /// For each new face, the index of the input face it came from, (F',).
    pub source_face: Vec<u32>,
    /// How many input faces were split.
    pub split_faces: usize,
}

/// Splits every face `f` with `split[f]` into triangles without new
/// vertices. A face convex in the `reference` positions is fanned from its
/// first vertex; a non-convex face is ear-clipped in its best-fit plane
/// (earcut). The same triangulation is used for every shape on this
/// connectivity, so a morph pair stays one-to-one.
pub fn triangulate_faces(
    connectivity: &Connectivity,
    reference: &[Vec3],
    split: &[bool],
) -> Triangulation {
    let mut face_offsets = vec![0i64];
    let mut face_vertices = Vec::with_capacity(connectivity.halfedge_count());
    let mut source_face = Vec::with_capacity(connectivity.face_count());
    let mut split_faces = 0;
    for (f, &split_face) in split.iter().enumerate().take(connectivity.face_count()) {
        let face = FaceId::new(f);
        let ring = connectivity.face_vertices(face);
        if !split_face || ring.len() == 3 {
            face_vertices.extend(ring.iter().map(|&v| v as i64));
            face_offsets.push(face_vertices.len() as i64);
            source_face.push(f as u32);
            continue;
        }
        split_faces += 1;
        for triangle in polygon_triangles(connectivity, reference, face) {
            face_vertices.extend(triangle.iter().map(|&i| ring[i] as i64));
            face_offsets.push(face_vertices.len() as i64);
            source_face.push(f as u32);
        }
    }
    Triangulation {
        face_offsets,
        face_vertices,
        source_face,
        split_faces,
    }
}

/// Triangles of one face as triples of positions within its ring,
/// counter-clockwise about the face normal.
fn polygon_triangles(
    connectivity: &Connectivity,
    positions: &[Vec3],
    face: FaceId,
) -> Vec<[usize; 3]> {
    let ring: Vec<Vec3> = connectivity
        .face_vertices(face)
        .iter()
        .map(|&v| positions[v as usize])
        .collect();
    ring_triangles(&ring)
}

/// Triangles of a polygon given by its corner points in order, as triples of
/// corner indices: a fan from the first corner when the polygon is convex
/// about its Newell normal, else ear clipping (earcut) in its best-fit plane.
pub fn ring_triangles(ring: &[Vec3]) -> Vec<[usize; 3]> {
    let k = ring.len();
    if k == 3 {
        return vec![[0, 1, 2]];
    }
    let mut newell = [0.0; 3];
    for i in 1..k - 1 {
        let c = cross(sub(ring[i], ring[0]), sub(ring[i + 1], ring[0]));
        newell = [newell[0] + c[0], newell[1] + c[1], newell[2] + c[2]];
    }
    let normal = normalize(newell);
    let point = |i: usize| ring[i % k];
    let convex = (0..k).all(|i| {
        let turn = cross(sub(point(i + 1), point(i)), sub(point(i + 2), point(i + 1)));
        dot(turn, normal) > 0.0
    });
    if convex {
        return (1..k - 1).map(|i| [0, i, i + 1]).collect();
    }
    // Project to the plane and ear-clip.
    let u = normalize(sub(point(1), point(0)));
    let u = normalize(sub(
        u,
        crate::geometry::vector::scale(normal, dot(u, normal)),
    ));
    let w = cross(normal, u);
    let mut flat = Vec::with_capacity(2 * k);
    for i in 0..k {
        let p = sub(point(i), point(0));
        flat.push(dot(p, u));
        flat.push(dot(p, w));
    }
    match earcutr::earcut(&flat, &[], 2) {
        Ok(indices) if indices.len() == 3 * (k - 2) => indices
            .chunks_exact(3)
            .map(|t| {
                let (a, b, c) = (t[0], t[1], t[2]);
                let area = (flat[2 * b] - flat[2 * a]) * (flat[2 * c + 1] - flat[2 * a + 1])
                    - (flat[2 * c] - flat[2 * a]) * (flat[2 * b + 1] - flat[2 * a + 1]);
                if area >= 0.0 {
                    [a, b, c]
                } else {
                    [a, c, b]
                }
            })
            .collect(),
        // A polygon earcut cannot split (self-overlapping in projection)
        // falls back to a fan: still a valid closed surface, maybe folded.
        _ => (1..k - 1).map(|i| [0, i, i + 1]).collect(),
    }
}
