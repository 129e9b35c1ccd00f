//! Exact count of self-intersecting face pairs.
//!
//! Faces are split into triangles (the same split that morphing uses for
//! non-convex polygons); a bounding-volume hierarchy (parry's) yields the
//! triangle pairs whose boxes overlap, and each pair is decided with exact
//! orientation predicates (Shewchuk's, from the `robust` crate), so touching
//! counts as intersecting and no tolerance is involved.
//!
//! Neighbours are judged by what they share. Faces that share a vertex
//! intersect when the edge opposite the shared vertex in one of their
//! triangles meets the other triangle (a fan folded through itself); faces
//! that share an edge intersect only when folded flat onto each other
//! (coplanar, on the same side of the edge). Contact at the shared element
//! alone never counts.

use crate::geometry::vector::Vec3;
use crate::mesh::{ring_triangles, Connectivity};
use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::math::Vector;
use parry3d_f64::partitioning::{Bvh, BvhBuildStrategy, BvhWorkspace};
use rayon::prelude::*;
use robust::{orient2d, orient3d, Coord, Coord3D};
use std::collections::HashSet;

#[inline]
fn c3(p: Vec3) -> Coord3D<f64> {
    Coord3D {
        x: p[0],
        y: p[1],
        z: p[2],
    }
}

#[inline]
fn orient(a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> f64 {
    orient3d(c3(a), c3(b), c3(c), c3(d))
}

/// Drops the coordinate along which the plane of (a, b, c) is steepest, so
/// that 2-D orientations of the projection are those in the plane (up to a
/// common sign). Exact: coordinates are only selected, never combined.
fn projection_axes(a: Vec3, b: Vec3, c: Vec3) -> (usize, usize) {
    let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
    let n = [
        (u[1] * v[2] - u[2] * v[1]).abs(),
        (u[2] * v[0] - u[0] * v[2]).abs(),
        (u[0] * v[1] - u[1] * v[0]).abs(),
    ];
    if n[0] >= n[1] && n[0] >= n[2] {
        (1, 2)
    } else if n[1] >= n[2] {
        (2, 0)
    } else {
        (0, 1)
    }
}

#[inline]
fn o2(p: Vec3, q: Vec3, r: Vec3, axes: (usize, usize)) -> f64 {
    let c = |x: Vec3| Coord {
        x: x[axes.0],
        y: x[axes.1],
    };
    orient2d(c(p), c(q), c(r))
}

/// Closed 2-D segment–segment intersection in the projection.
fn segments_meet_2d(a: Vec3, b: Vec3, c: Vec3, d: Vec3, axes: (usize, usize)) -> bool {
    let (d1, d2) = (o2(a, b, c, axes), o2(a, b, d, axes));
    let (d3, d4) = (o2(c, d, a, axes), o2(c, d, b, axes));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    let on = |p: Vec3, q: Vec3, r: Vec3| {
        (0..3).all(|k| r[k] >= p[k].min(q[k]) && r[k] <= p[k].max(q[k]))
    };
    (d1 == 0.0 && on(a, b, c))
        || (d2 == 0.0 && on(a, b, d))
        || (d3 == 0.0 && on(c, d, a))
        || (d4 == 0.0 && on(c, d, b))
}

/// Closed point-in-triangle in the projection.
fn point_in_triangle_2d(p: Vec3, t: [Vec3; 3], axes: (usize, usize)) -> bool {
    let s = [
        o2(t[0], t[1], p, axes),
        o2(t[1], t[2], p, axes),
        o2(t[2], t[0], p, axes),
    ];
    s.iter().all(|&x| x >= 0.0) || s.iter().all(|&x| x <= 0.0)
}

/// Closed segment [a, b] against closed triangle t, exactly.
fn segment_meets_triangle(a: Vec3, b: Vec3, t: [Vec3; 3]) -> bool {
    let da = orient(t[0], t[1], t[2], a);
    let db = orient(t[0], t[1], t[2], b);
    if (da > 0.0 && db > 0.0) || (da < 0.0 && db < 0.0) {
        return false;
    }
    if da == 0.0 && db == 0.0 {
        let axes = projection_axes(t[0], t[1], t[2]);
        return point_in_triangle_2d(a, t, axes)
            || point_in_triangle_2d(b, t, axes)
            || (0..3).any(|k| segments_meet_2d(a, b, t[k], t[(k + 1) % 3], axes));
    }
    // The segment reaches the plane; the point where it does is in the
    // triangle iff the line ab passes each edge on the same side.
    let s = [
        orient(a, b, t[0], t[1]),
        orient(a, b, t[1], t[2]),
        orient(a, b, t[2], t[0]),
    ];
    s.iter().all(|&x| x >= 0.0) || s.iter().all(|&x| x <= 0.0)
}

/// Whether two triangles with no vertex in common intersect (closed sets).
fn triangles_meet(p: [Vec3; 3], q: [Vec3; 3]) -> bool {
    (0..3).any(|k| segment_meets_triangle(p[k], p[(k + 1) % 3], q))
        || (0..3).any(|k| segment_meets_triangle(q[k], q[(k + 1) % 3], p))
}

/// Counts the pairs of faces that intersect other than at what they share.
pub fn self_intersecting_face_pairs(connectivity: &Connectivity, positions: &[Vec3]) -> usize {
    intersecting_face_pairs(connectivity, positions).len()
}

/// The intersecting face pairs of a mesh (smaller face index first), sorted.
pub fn intersecting_face_pairs(connectivity: &Connectivity, positions: &[Vec3]) -> Vec<(u32, u32)> {
    intersecting_polygon_pairs(
        connectivity.face_offsets(),
        connectivity.all_face_vertices(),
        positions,
    )
}

/// The intersecting face pairs of a mesh of which at least one face is in
/// `faces` (see [`intersecting_polygon_pairs_touching`]), sorted.
pub fn intersecting_face_pairs_touching(
    connectivity: &Connectivity,
    positions: &[Vec3],
    faces: &[u32],
) -> Vec<(u32, u32)> {
    intersecting_polygon_pairs_touching(
        connectivity.face_offsets(),
        connectivity.all_face_vertices(),
        positions,
        faces,
    )
}

/// The same for any polygon soup in CSR form (no validity assumed: two
/// separate boxes are fine), so that constructed cases can be counted.
pub fn intersecting_polygon_pairs(
    face_offsets: &[u32],
    face_vertices: &[u32],
    positions: &[Vec3],
) -> Vec<(u32, u32)> {
    let split = SplitFaces::new(face_offsets, face_vertices, positions);
    let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &split.boxes);
    let mut workspace = BvhWorkspace::default();
    let mut found: HashSet<(u32, u32)> = HashSet::new();
    bvh.traverse_bvtt_single_tree::<false>(&mut workspace, &mut |i, j| {
        let (fi, fj) = (split.source_face[i as usize], split.source_face[j as usize]);
        // A face pair found already is not decided again.
        if fi == fj || found.contains(&(fi.min(fj), fi.max(fj))) {
            return;
        }
        if let Some(key) = split.meeting_faces(i, j, positions) {
            found.insert(key);
        }
    });
    sorted(found)
}

/// The pairs of [`intersecting_polygon_pairs`] with at least one face in
/// `faces` (any order, repeats allowed; each below the face count, which
/// callers check: the binding refuses others). Only those faces' triangles get a
/// tree, which every triangle's box is searched in (in parallel): where only
/// some faces moved, the pairs among the others are unchanged, and a tree
/// over the whole surface costs more than the search.
pub fn intersecting_polygon_pairs_touching(
    face_offsets: &[u32],
    face_vertices: &[u32],
    positions: &[Vec3],
    faces: &[u32],
) -> Vec<(u32, u32)> {
    let split = SplitFaces::new(face_offsets, face_vertices, positions);
    let mut chosen = vec![false; face_offsets.len().saturating_sub(1)];
    for &f in faces {
        chosen[f as usize] = true;
    }
    let member: Vec<bool> = split
        .source_face
        .iter()
        .map(|&f| chosen[f as usize])
        .collect();
    let members: Vec<u32> = (0..member.len() as u32)
        .filter(|&i| member[i as usize])
        .collect();
    if members.is_empty() {
        return Vec::new();
    }
    let member_boxes: Vec<Aabb> = members.iter().map(|&i| split.boxes[i as usize]).collect();
    let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &member_boxes);
    let mut pairs: Vec<(u32, u32)> = (0..member.len() as u32)
        .into_par_iter()
        .flat_map_iter(|i| {
            let (split, bvh, members, member) = (&split, &bvh, &members, &member);
            bvh.intersect_aabb(&split.boxes[i as usize])
                .map(move |leaf| members[leaf as usize])
                // Two members meet in both searches: the pair is decided in one.
                .filter(move |&j| !member[i as usize] || j > i)
                .filter_map(move |j| split.meeting_faces(i, j, positions))
                .collect::<Vec<_>>()
        })
        .collect();
    pairs.sort_unstable();
    pairs.dedup();
    pairs
}

/// A polygon soup's faces split into triangles (the morph's split), with
/// each triangle's face and bounding box.
struct SplitFaces {
    corners: Vec<[u32; 3]>,
    source_face: Vec<u32>,
    boxes: Vec<Aabb>,
}

impl SplitFaces {
    fn new(face_offsets: &[u32], face_vertices: &[u32], positions: &[Vec3]) -> SplitFaces {
        let mut corners: Vec<[u32; 3]> = Vec::with_capacity(face_vertices.len());
        let mut source_face: Vec<u32> = Vec::with_capacity(face_vertices.len());
        let mut ring_points = Vec::new();
        for f in 0..face_offsets.len().saturating_sub(1) {
            let ring = &face_vertices[face_offsets[f] as usize..face_offsets[f + 1] as usize];
            ring_points.clear();
            ring_points.extend(ring.iter().map(|&v| positions[v as usize]));
            for t in ring_triangles(&ring_points) {
                corners.push(t.map(|i| ring[i]));
                source_face.push(f as u32);
            }
        }
        let boxes = corners
            .iter()
            .map(|t| {
                let p = t.map(|v| positions[v as usize]);
                let lo = Vector::new(
                    p[0][0].min(p[1][0]).min(p[2][0]),
                    p[0][1].min(p[1][1]).min(p[2][1]),
                    p[0][2].min(p[1][2]).min(p[2][2]),
                );
                let hi = Vector::new(
                    p[0][0].max(p[1][0]).max(p[2][0]),
                    p[0][1].max(p[1][1]).max(p[2][1]),
                    p[0][2].max(p[1][2]).max(p[2][2]),
                );
                Aabb::new(lo, hi)
            })
            .collect();
        SplitFaces {
            corners,
            source_face,
            boxes,
        }
    }

    /// The face pair (smaller first) of triangles `i` and `j` when they are
    /// of two faces and intersect.
    fn meeting_faces(&self, i: u32, j: u32, positions: &[Vec3]) -> Option<(u32, u32)> {
        let (fi, fj) = (self.source_face[i as usize], self.source_face[j as usize]);
        (fi != fj
            && triangle_pair_intersects(
                self.corners[i as usize],
                self.corners[j as usize],
                positions,
            ))
        .then(|| (fi.min(fj), fi.max(fj)))
    }
}

fn sorted(found: HashSet<(u32, u32)>) -> Vec<(u32, u32)> {
    let mut pairs: Vec<_> = found.into_iter().collect();
    pairs.sort_unstable();
    pairs
}

/// Whether triangles `s` and `t` (corner indices into `positions`) meet other
/// than at what they share (the rules of the module's documentation).
pub(crate) fn triangle_pair_intersects(s: [u32; 3], t: [u32; 3], positions: &[Vec3]) -> bool {
    let p = |v: u32| positions[v as usize];
    // The corners they share (at most three; no allocation: the contact
    // step decides many pairs per frame).
    let mut shared = [(0usize, 0usize); 3];
    let mut count = 0;
    for (i, corner) in s.iter().enumerate() {
        for (j, other) in t.iter().enumerate() {
            if corner == other && count < 3 {
                shared[count] = (i, j);
                count += 1;
            }
        }
    }
    match count {
        0 => {
            let (q, r) = (s.map(p), t.map(p));
            // Each wholly on one side of the other's plane: apart (exact, the
            // same predicates as the edge tests, which would all say so).
            let side = |a: [Vec3; 3], b: [Vec3; 3]| {
                let o = b.map(|x| orient(a[0], a[1], a[2], x));
                o.iter().all(|&d| d > 0.0) || o.iter().all(|&d| d < 0.0)
            };
            !side(q, r) && !side(r, q) && triangles_meet(q, r)
        }
        1 => {
            // The edges opposite the shared vertex against the other triangle.
            let (i, j) = shared[0];
            let (s1, s2) = (s[(i + 1) % 3], s[(i + 2) % 3]);
            let (t1, t2) = (t[(j + 1) % 3], t[(j + 2) % 3]);
            segment_meets_triangle(p(s1), p(s2), t.map(p))
                || segment_meets_triangle(p(t1), p(t2), s.map(p))
        }
        2 => {
            // Folded flat: the two apexes coplanar with the edge and on the
            // same side of it.
            let (i0, _) = shared[0];
            let (i1, _) = shared[1];
            let apex_s = s[3 - i0 - i1];
            let apex_t = *t
                .iter()
                .find(|&&v| v != s[i0] && v != s[i1])
                .expect("two triangles sharing two vertices have distinct apexes");
            let (e0, e1) = (p(s[i0]), p(s[i1]));
            if orient(e0, e1, p(apex_s), p(apex_t)) != 0.0 {
                return false;
            }
            let axes = projection_axes(e0, e1, p(apex_s));
            let side_s = o2(e0, e1, p(apex_s), axes);
            let side_t = o2(e0, e1, p(apex_t), axes);
            (side_s > 0.0 && side_t > 0.0) || (side_s < 0.0 && side_t < 0.0)
        }
        _ => false, // the same triangle twice cannot come from two faces
    }
}

#[cfg(test)]
mod touching {
    use super::*;

    /// A soup of `count` triangles with corners uniform in the unit cube
    /// (many cross, some share corners), from a fixed linear congruential
    /// sequence.
    fn random_soup(count: usize, seed: u64) -> (Vec<u32>, Vec<u32>, Vec<Vec3>) {
        let mut state = seed;
        let mut next = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let positions: Vec<Vec3> = (0..count).map(|_| [next(), next(), next()]).collect();
        let mut vertices = Vec::new();
        let mut offsets = vec![0u32];
        for _ in 0..count {
            // Corners drawn among the points, so that faces share vertices
            // and edges too; a triangle with a repeated corner is skipped.
            let corners = [0; 3].map(|_| (next() * count as f64) as u32);
            if corners[0] == corners[1] || corners[1] == corners[2] || corners[0] == corners[2] {
                continue;
            }
            vertices.extend_from_slice(&corners);
            offsets.push(vertices.len() as u32);
        }
        (offsets, vertices, positions)
    }

    fn restricted(pairs: &[(u32, u32)], faces: &[u32]) -> Vec<(u32, u32)> {
        let chosen: HashSet<u32> = faces.iter().copied().collect();
        pairs
            .iter()
            .copied()
            .filter(|(a, b)| chosen.contains(a) || chosen.contains(b))
            .collect()
    }

    #[test]
    fn the_touching_pairs_are_the_whole_count_restricted_to_the_faces() {
        for seed in 1..6 {
            let (offsets, vertices, positions) = random_soup(120, seed);
            let whole = intersecting_polygon_pairs(&offsets, &vertices, &positions);
            assert!(whole.len() > 50, "a soup that barely crosses tests little");
            let face_count = offsets.len() as u32 - 1;
            for stride in [1, 3, 7, face_count] {
                let faces: Vec<u32> = (0..face_count).step_by(stride as usize).collect();
                assert_eq!(
                    intersecting_polygon_pairs_touching(&offsets, &vertices, &positions, &faces),
                    restricted(&whole, &faces),
                    "seed {seed}, every {stride}th face"
                );
            }
            assert!(
                intersecting_polygon_pairs_touching(&offsets, &vertices, &positions, &[])
                    .is_empty()
            );
        }
    }

    #[test]
    fn a_known_crossing_is_found_from_either_face_and_not_from_others() {
        // Two triangles through each other, and one far away.
        let positions: Vec<Vec3> = vec![
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [0.0, 2.0, 0.0],
            [0.5, 0.5, -1.0],
            [0.5, 0.5, 1.0],
            [3.0, 3.0, 0.0],
            [5.0, 5.0, 5.0],
            [6.0, 5.0, 5.0],
            [5.0, 6.0, 5.0],
        ];
        let offsets = [0, 3, 6, 9];
        let vertices = [0, 1, 2, 3, 4, 5, 6, 7, 8];
        let touching = |faces: &[u32]| {
            intersecting_polygon_pairs_touching(&offsets, &vertices, &positions, faces)
        };
        assert_eq!(touching(&[0]), vec![(0, 1)]);
        assert_eq!(touching(&[1, 1]), vec![(0, 1)]);
        assert_eq!(touching(&[2]), vec![]);
        assert_eq!(
            touching(&[0, 1, 2]),
            intersecting_polygon_pairs(&offsets, &vertices, &positions)
        );
    }
}
