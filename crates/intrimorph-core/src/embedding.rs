//! Bijective spherical embedding, the first step of morphing meshes of
//! different connectivity (DESIGN-different-connectivity.md §1, E1).
//!
//! Sphere points are 3-vectors of any positive length: every predicate here
//! (the sign of det[a, b, c]) is scale invariant, so nothing is normalised
//! before testing.
//!
//! **Validity** — the one test every later step must pass: an embedding of a
//! triangulation is bijective iff every triangle has det[a, b, c] > 0
//! (decided exactly, Shewchuk's `orient3d(a, b, c, origin)` from `robust`)
//! and the signed spherical areas sum to 4π (degree 1: positive triangles and
//! degree 1 exclude branch points).
//!
//! **The start (valid by construction).** Polygons are split into triangles
//! (diagonals marked). A simplicial sphere is 3-connected, so Tutte's theorem
//! applies: the start face f0 — the one at the middle of a longest path of
//! the face graph (two breadth-first sweeps), so that no part of the mesh is
//! far from the boundary — goes to an equilateral triangle T around the
//! origin, every other vertex to the average of its neighbours (uniform
//! weights, one sparse Cholesky solve), which puts every other triangle
//! inside T with positive orientation. Lifting (x, y) ↦ (x, y, 1) turns
//! straight edges into great arcs and keeps the sign of every triangle
//! (det of the lifted points *is* orient2d of the planar ones). f0 itself
//! is then the complement of a cap, not a triangle: it is stellated with a
//! Steiner vertex at (0, 0, −1), whose three triangles are positive because
//! the origin is inside T.
//!
//! Such starts are valid but crowded (faces far from f0 shrink
//! geometrically); the improvement under the predicate and the
//! coarse-to-fine fallback for long protrusions come next (issue: different
//! connectivity).

use crate::geometry::vector::{cross, dot, norm, Vec3};
use crate::mesh::{triangulate_faces, Connectivity, EdgeId, FaceId, HalfedgeId, MeshError};
use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Mat, Side};
use robust::{orient3d, Coord3D};
use std::collections::{HashSet, VecDeque};

/// A triangulation of the sphere: the mesh's triangles with polygons split
/// and the start face stellated, and a point for each of its vertices.
#[derive(Debug, Clone)]
pub struct SphereEmbedding {
    /// Sphere points (any positive length), one per mesh vertex, then the
    /// Steiner vertex.
    pub points: Vec<Vec3>,
    /// The triangles, counter-clockwise seen from outside the sphere.
    pub triangles: Vec<[u32; 3]>,
    /// For each triangle, the mesh face it lies in.
    pub source_face: Vec<u32>,
    /// The triangle (in the triangulation before stellation) that went to
    /// the outer triangle T, and the mesh face it lies in.
    pub start_face: u32,
    /// The Steiner vertex's index (the last point).
    pub steiner: u32,
}

/// The validity predicate's verdict on an embedding, and how crowded it is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Validity {
    /// Triangles with det[a, b, c] ≤ 0 (exactly), and the first of them.
    pub inverted: usize,
    pub first_inverted: Option<u32>,
    /// Σ signed spherical areas / 4π.
    pub degree: f64,
    /// Smallest and largest spherical area over the mean (4π / T).
    pub min_area_ratio: f64,
    pub max_area_ratio: f64,
}

impl Validity {
    /// Bijective: no triangle inverted or flat, and degree 1.
    pub fn is_bijective(&self) -> bool {
        self.inverted == 0 && (self.degree - 1.0).abs() < 1e-6
    }
}

/// `orient3d(a, b, c, 0)`: the sign of det[a, b, c], exactly (positive when
/// a, b, c run counter-clockwise seen from outside, the origin inside).
pub fn orientation(a: Vec3, b: Vec3, c: Vec3) -> f64 {
    let coord = |p: Vec3| Coord3D {
        x: p[0],
        y: p[1],
        z: p[2],
    };
    orient3d(coord(a), coord(b), coord(c), coord([0.0; 3]))
}

/// The spherical area of the triangle of the directions a, b, c, signed by
/// det[a, b, c] (Van Oosterom–Strackee: tan(E/2) = det / (|a||b||c| + (a·b)|c|
/// + (a·c)|b| + (b·c)|a|)), in (−2π, 2π).
pub fn spherical_area(a: Vec3, b: Vec3, c: Vec3) -> f64 {
    let (la, lb, lc) = (norm(a), norm(b), norm(c));
    let det = dot(a, cross(b, c));
    let denominator = la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la;
    2.0 * det.atan2(denominator)
}

/// The validity predicate on `triangles` over `points`.
pub fn validity(points: &[Vec3], triangles: &[[u32; 3]]) -> Validity {
    let mut inverted = 0;
    let mut first_inverted = None;
    let mut total = 0.0;
    let (mut smallest, mut largest) = (f64::INFINITY, 0.0f64);
    for (k, t) in triangles.iter().enumerate() {
        let [a, b, c] = t.map(|v| points[v as usize]);
        if orientation(a, b, c) <= 0.0 {
            inverted += 1;
            first_inverted.get_or_insert(k as u32);
        }
        let area = spherical_area(a, b, c);
        total += area;
        smallest = smallest.min(area);
        largest = largest.max(area);
    }
    let mean = 4.0 * std::f64::consts::PI / triangles.len().max(1) as f64;
    Validity {
        inverted,
        first_inverted,
        degree: total / (4.0 * std::f64::consts::PI),
        min_area_ratio: smallest / mean,
        max_area_ratio: largest / mean,
    }
}

/// The Tutte start of the mesh `c` (positions `reference`, used to split
/// polygons in their plane): valid by construction, checked by
/// [`validity`] all the same. An error when splitting a polygon would
/// duplicate an edge (a centroid fan is needed there, not yet made) or when
/// the check fails (which Tutte's theorem rules out in exact arithmetic, and
/// floating point can break on extremely crowded meshes).
pub fn tutte_embedding(c: &Connectivity, reference: &[Vec3]) -> Result<SphereEmbedding, MeshError> {
    let split = vec![true; c.face_count()];
    let triangulation = triangulate_faces(c, reference, &split);
    let t = Connectivity::from_csr(
        c.vertex_count(),
        &triangulation.face_offsets,
        &triangulation.face_vertices,
    )
    .map_err(|error| {
        not_embeddable(format!(
            "splitting the polygons into triangles failed ({error}): a diagonal duplicates an edge"
        ))
    })?;
    let start = central_face(&t);
    let corners: Vec<u32> = t.face_vertices(FaceId::new(start as usize)).to_vec();
    let planar = tutte_positions(&t, &corners)?;
    let steiner = c.vertex_count() as u32;
    let mut points: Vec<Vec3> = planar.iter().map(|p| [p[0], p[1], 1.0]).collect();
    points.push([0.0, 0.0, -1.0]);
    let mut triangles = Vec::with_capacity(t.face_count() + 2);
    let mut source_face = Vec::with_capacity(t.face_count() + 2);
    for f in 0..t.face_count() {
        let ring = t.face_vertices(FaceId::new(f));
        let source = triangulation.source_face[f];
        if f == start as usize {
            for k in 0..3 {
                triangles.push([ring[k], ring[(k + 1) % 3], steiner]);
                source_face.push(source);
            }
        } else {
            triangles.push([ring[0], ring[1], ring[2]]);
            source_face.push(source);
        }
    }
    let embedding = SphereEmbedding {
        points,
        triangles,
        source_face,
        start_face: start,
        steiner,
    };
    let verdict = validity(&embedding.points, &embedding.triangles);
    if !verdict.is_bijective() {
        return Err(not_embeddable(format!(
            "the Tutte start is not bijective in floating point ({} inverted triangles, degree {:.6}): the mesh is too crowded for it",
            verdict.inverted, verdict.degree
        )));
    }
    Ok(embedding)
}

fn not_embeddable(reason: String) -> MeshError {
    MeshError::MethodNotApplicable {
        method: "spherical embedding",
        reason,
    }
}

/// The face at the middle of a longest path of the face graph, found by two
/// breadth-first sweeps (from face 0 to the farthest face p, from p to the
/// farthest face q; the middle of the path from p to q).
fn central_face(t: &Connectivity) -> u32 {
    let sweep = |from: usize| -> (usize, Vec<u32>) {
        let mut parent = vec![u32::MAX; t.face_count()];
        parent[from] = from as u32;
        let mut queue = VecDeque::from([from]);
        let mut last = from;
        while let Some(f) = queue.pop_front() {
            last = f;
            for h in t.face_range(FaceId::new(f)) {
                let g = t.face(t.twin(HalfedgeId::new(h))).index();
                if parent[g] == u32::MAX {
                    parent[g] = f as u32;
                    queue.push_back(g);
                }
            }
        }
        (last, parent)
    };
    let (p, _) = sweep(0);
    let (q, parent) = sweep(p);
    let mut path = vec![q];
    while *path.last().expect("non-empty") != p {
        path.push(parent[*path.last().expect("non-empty")] as usize);
    }
    path[path.len() / 2] as u32
}

/// Uniform-weight Tutte positions with the triangle `corners` on an
/// equilateral triangle around the origin, placed clockwise so that every
/// other triangle comes out counter-clockwise.
fn tutte_positions(t: &Connectivity, corners: &[u32]) -> Result<Vec<[f64; 2]>, MeshError> {
    let n = t.vertex_count();
    let mut fixed: Vec<Option<[f64; 2]>> = vec![None; n];
    for (k, &v) in corners.iter().enumerate() {
        let angle = std::f64::consts::FRAC_PI_2 - k as f64 * 2.0 * std::f64::consts::PI / 3.0;
        fixed[v as usize] = Some([angle.cos(), angle.sin()]);
    }
    let mut row = vec![u32::MAX; n];
    let mut unknowns = 0;
    for v in 0..n {
        if fixed[v].is_none() {
            row[v] = unknowns;
            unknowns += 1;
        }
    }
    let mut positions: Vec<[f64; 2]> = fixed.iter().map(|p| p.unwrap_or([0.0; 2])).collect();
    if unknowns == 0 {
        return Ok(positions);
    }
    let unknowns = unknowns as usize;
    let mut triplets = Vec::new();
    let mut rhs = Mat::<f64>::zeros(unknowns, 2);
    let mut seen = HashSet::new();
    for e in 0..t.edge_count() {
        let (u, v) = t.edge_vertices(EdgeId::new(e));
        let (u, v) = (u.index(), v.index());
        if !seen.insert((u.min(v), u.max(v))) {
            continue;
        }
        for (i, j) in [(u, v), (v, u)] {
            if row[i] == u32::MAX {
                continue;
            }
            let r = row[i] as usize;
            triplets.push(Triplet::new(r, r, 1.0));
            match fixed[j] {
                Some(p) => {
                    rhs[(r, 0)] += p[0];
                    rhs[(r, 1)] += p[1];
                }
                None if row[j] < row[i] => {
                    triplets.push(Triplet::new(r, row[j] as usize, -1.0));
                }
                None => {}
            }
        }
    }
    let matrix = SparseColMat::<usize, f64>::try_new_from_triplets(unknowns, unknowns, &triplets)
        .map_err(|_| not_embeddable("the Tutte system could not be assembled".into()))?;
    let factor = matrix
        .sp_cholesky(Side::Lower)
        .map_err(|_| not_embeddable("the Tutte system is not positive definite".into()))?;
    let solution = factor.solve(&rhs);
    for v in 0..n {
        if row[v] != u32::MAX {
            let r = row[v] as usize;
            positions[v] = [solution[(r, 0)], solution[(r, 1)]];
        }
    }
    Ok(positions)
}
