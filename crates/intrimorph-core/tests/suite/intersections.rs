//! Self-intersection counts on constructed cases with known answers.

use crate::common::*;
use intrimorph_core::metrics::intersections::{
    intersecting_polygon_pairs, self_intersecting_face_pairs,
};
use intrimorph_core::Vec3;

fn soup(positions: &[Vec3], faces: &[&[u32]]) -> Vec<(u32, u32)> {
    let mut offsets = vec![0u32];
    let mut vertices = Vec::new();
    for f in faces {
        vertices.extend_from_slice(f);
        offsets.push(vertices.len() as u32);
    }
    intersecting_polygon_pairs(&offsets, &vertices, positions)
}

fn boxed(lo: Vec3, hi: Vec3, base: u32) -> (Vec<Vec3>, Vec<Vec<u32>>) {
    let p = cube_positions()
        .iter()
        .map(|q| [0, 1, 2].map(|k| lo[k] + q[k] * (hi[k] - lo[k])))
        .collect();
    let faces = CUBE_FACES
        .iter()
        .map(|f| f.iter().map(|&i| i as u32 + base).collect())
        .collect();
    (p, faces)
}

#[test]
fn valid_solids_do_not_intersect_themselves() {
    for m in [cube(), tetrahedron(), octahedron()] {
        assert_eq!(
            self_intersecting_face_pairs(m.connectivity(), m.positions()),
            0
        );
    }
}

#[test]
fn two_overlapping_boxes_meet_in_six_face_pairs() {
    // [0,2]³ and [1,3]³: each far face of the first crosses the two near
    // faces of the second that are not parallel to it.
    let (mut p, mut faces) = boxed([0.0; 3], [2.0; 3], 0);
    let (q, g) = boxed([1.0; 3], [3.0; 3], 8);
    p.extend(q);
    faces.extend(g);
    let refs: Vec<&[u32]> = faces.iter().map(|f| f.as_slice()).collect();
    let pairs = soup(&p, &refs);
    assert_eq!(pairs.len(), 6, "{pairs:?}");
    assert!(pairs.iter().all(|&(a, b)| a < 6 && b >= 6));
}

#[test]
fn separated_boxes_do_not_meet() {
    let (mut p, mut faces) = boxed([0.0; 3], [1.0; 3], 0);
    let (q, g) = boxed([1.5, 0.0, 0.0], [2.5, 1.0, 1.0], 8);
    p.extend(q);
    faces.extend(g);
    let refs: Vec<&[u32]> = faces.iter().map(|f| f.as_slice()).collect();
    assert!(soup(&p, &refs).is_empty());
}

#[test]
fn triangle_pairs() {
    let p: Vec<Vec3> = vec![
        [0.0, 0.0, 0.0],  // 0
        [2.0, 0.0, 0.0],  // 1
        [0.0, 2.0, 0.0],  // 2
        [0.5, 0.5, -1.0], // 3
        [0.5, 0.5, 1.0],  // 4
        [3.0, 3.0, 0.0],  // 5
        [0.5, 0.6, 1.0],  // 6
        [5.0, 5.0, 5.0],  // 7
        [6.0, 5.0, 5.0],  // 8
        [5.0, 6.0, 5.0],  // 9
        [1.0, 1.0, 0.0],  // 10: on the hypotenuse of 0-1-2
    ];
    // Crossing: the triangle 3-4-5 passes through 0-1-2.
    assert_eq!(soup(&p, &[&[0, 1, 2], &[3, 4, 5]]).len(), 1);
    // Far apart.
    assert!(soup(&p, &[&[0, 1, 2], &[7, 8, 9]]).is_empty());
    // Sharing vertex 0 only, the other rising out of the plane: no.
    assert!(soup(&p, &[&[0, 1, 2], &[0, 4, 6]]).is_empty());
    // Sharing vertex 0 and folding through: 0-3-4's far edge pierces 0-1-2.
    assert_eq!(soup(&p, &[&[0, 1, 2], &[0, 3, 4]]).len(), 1);
    // Sharing the edge 0-1 at an angle: no; folded flat onto each other: yes.
    assert!(soup(&p, &[&[0, 1, 2], &[1, 0, 3]]).is_empty());
    assert_eq!(soup(&p, &[&[0, 1, 2], &[1, 0, 10]]).len(), 1);
    // Touching: a vertex of one on the edge of the other counts (closed sets).
    assert_eq!(soup(&p, &[&[0, 1, 2], &[10, 4, 6]]).len(), 1);
    // Coplanar and overlapping without shared vertices.
    let q: Vec<Vec3> = vec![
        [0.0, 0.0, 0.0],
        [2.0, 0.0, 0.0],
        [0.0, 2.0, 0.0],
        [0.2, 0.2, 0.0],
        [1.5, 0.2, 0.0],
        [0.2, 1.5, 0.0],
    ];
    assert_eq!(soup(&q, &[&[0, 1, 2], &[3, 4, 5]]).len(), 1);
}
