//! Bijective spherical embedding, the first step of morphing meshes of
//! different connectivity (docs/different-connectivity.md §1).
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
//! geometrically). [`improve`] spreads them under the predicate (E2); the
//! coarse-to-fine start (docs/different-connectivity.md §1.3) is the other,
//! and `embed` keeps the better one (§1.5).
//!
//! **Improvement (E2).** The energy of the map from each mesh triangle (the
//! mesh scaled to area 4π; the Steiner vertex stands for the start face's
//! centroid) to its chord triangle on the unit sphere is
//! `E_t = A_t D_t / (2 a_t) + (A_t + a_t) ln²(a_t / A_t)`: the conformal
//! (MIPS) distortion over the mesh triangle — D_t the Dirichlet energy,
//! ½ Σ cot θ_e |Δq_e|² with the mesh's angles, A_t the mesh area, a_t the
//! chord area — plus the area distortion over both triangles, so that a
//! small mesh triangle spread over a large cap costs as much as a large one
//! crowded into a point; both are barriers at a_t = 0. First the start is
//! balanced by the Möbius dilation about the north pole of least energy
//! (crowding sits at the north, the Steiner triangles fill the south). Then
//! each iteration moves every point in its tangent plane by one Newton-like
//! step on a positive semi-definite proxy of the Hessian (each triangle's
//! Dirichlet Hessian times A_t/(2 a_t), plus the rank-one area curvature
//! c_t ∂a ∂aᵀ; one sparse Cholesky on a fixed pattern), normalises back onto
//! the sphere, and halves the step until the energy decreases *and* the
//! validity predicate holds: every accepted iterate is bijective.

use crate::geometry::vector::{add, cross, dot, norm, normalize, scale, sub, Vec3};
use crate::mesh::{triangulate_faces, Connectivity, EdgeId, FaceId, HalfedgeId, MeshError};
use crate::solve::cholesky::{fill_reducing_slots, SparseCholesky};
use dyn_stack::{MemBuffer, MemStack};
use faer::sparse::{SparseColMat, SparseColMatRef, SymbolicSparseColMat, Triplet};
use faer::Mat;
use robust::{orient3d, Coord3D};
use std::collections::VecDeque;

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

impl SphereEmbedding {
    /// The start triangle's corners (the Steiner vertex's neighbours) and
    /// the mesh face the start triangle lies in.
    pub fn start_corners(&self) -> ([u32; 3], u32) {
        let s = self.steiner;
        let mut corners = Vec::with_capacity(3);
        let mut face = self.source_face[0];
        for (t, triangle) in self.triangles.iter().enumerate() {
            if triangle.contains(&s) {
                face = self.source_face[t];
                for &v in triangle {
                    if v != s && !corners.contains(&v) {
                        corners.push(v);
                    }
                }
            }
        }
        ([corners[0], corners[1], corners[2]], face)
    }

    /// Where each vertex of the embedding sits on the mesh at `positions`:
    /// a mesh vertex at its position, the Steiner vertex at the centroid of
    /// the start triangle.
    pub fn placement<'a>(&self, positions: &'a [Vec3]) -> impl Fn(u32) -> Vec3 + 'a {
        let (corners, _) = self.start_corners();
        let centre = scale(
            corners
                .iter()
                .fold([0.0; 3], |sum, &v| add(sum, positions[v as usize])),
            1.0 / 3.0,
        );
        let steiner = self.steiner;
        move |v| {
            if v == steiner {
                centre
            } else {
                positions[v as usize]
            }
        }
    }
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
        self.inverted == 0 && (self.degree - 1.0).abs() < DEGREE_TOLERANCE
    }
}

/// How far Σ signed spherical areas / 4π may be from 1 in floating point.
const DEGREE_TOLERANCE: f64 = 1e-6;

/// Σ signed spherical areas / 4π of `triangles` over `points`: 1 for a
/// single covering of the sphere.
fn degree(points: &[Vec3], triangles: &[[u32; 3]]) -> f64 {
    let total: f64 = triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|v| points[v as usize]);
            spherical_area(a, b, c)
        })
        .sum();
    total / (4.0 * std::f64::consts::PI)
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
    tutte_on(&split_into_triangles(c, reference)?)
}

/// A mesh with its polygons split into triangles in their plane, and the
/// mesh face of each triangle: what every start embeds.
pub(crate) struct Triangles {
    pub(crate) connectivity: Connectivity,
    pub(crate) source_face: Vec<u32>,
}

/// `c`'s faces split into triangles in their plane (positions `reference`).
pub(crate) fn split_into_triangles(
    c: &Connectivity,
    reference: &[Vec3],
) -> Result<Triangles, MeshError> {
    let split = vec![true; c.face_count()];
    let triangulation = triangulate_faces(c, reference, &split);
    let connectivity = Connectivity::from_csr(
        c.vertex_count(),
        &triangulation.face_offsets,
        &triangulation.face_vertices,
    )
    .map_err(|error| {
        not_embeddable(format!(
            "splitting the polygons into triangles failed ({error}): a diagonal duplicates an edge"
        ))
    })?;
    Ok(Triangles {
        connectivity,
        source_face: triangulation.source_face,
    })
}

pub(crate) fn tutte_on(triangles: &Triangles) -> Result<SphereEmbedding, MeshError> {
    let t = &triangles.connectivity;
    let start = central_face(t);
    let corners: Vec<u32> = t.face_vertices(FaceId::new(start as usize)).to_vec();
    let planar = tutte_positions(t, &corners)?;
    let points: Vec<Vec3> = planar.iter().map(|p| [p[0], p[1], 1.0]).collect();
    let embedding = stellated(t, &triangles.source_face, start, points, [0.0, 0.0, -1.0]);
    bijective_or_refused(embedding, "spherical embedding", |what| {
        format!("the Tutte start is {what}: the mesh is too crowded for it")
    })
}

/// `embedding` if the validity predicate holds, otherwise the refusal of
/// `method` whose reason `why` words (given "not bijective in floating point
/// (… inverted triangles, degree …)").
pub(crate) fn bijective_or_refused(
    embedding: SphereEmbedding,
    method: &'static str,
    why: impl FnOnce(String) -> String,
) -> Result<SphereEmbedding, MeshError> {
    let verdict = validity(&embedding.points, &embedding.triangles);
    if verdict.is_bijective() {
        return Ok(embedding);
    }
    Err(MeshError::MethodNotApplicable {
        method,
        reason: why(format!(
            "not bijective in floating point ({} inverted triangles, degree {:.6})",
            verdict.inverted, verdict.degree
        )),
    })
}

/// The embedding of the triangulation `t` (each triangle in mesh face
/// `source`) at `points`, with triangle `start` stellated by a Steiner vertex
/// at `steiner_point`.
pub(crate) fn stellated(
    t: &Connectivity,
    source: &[u32],
    start: u32,
    mut points: Vec<Vec3>,
    steiner_point: Vec3,
) -> SphereEmbedding {
    let steiner = points.len() as u32;
    points.push(steiner_point);
    let mut triangles = Vec::with_capacity(t.face_count() + 2);
    let mut source_face = Vec::with_capacity(t.face_count() + 2);
    for (f, &from) in source.iter().enumerate().take(t.face_count()) {
        let ring = t.face_vertices(FaceId::new(f));
        if f == start as usize {
            for k in 0..3 {
                triangles.push([ring[k], ring[(k + 1) % 3], steiner]);
                source_face.push(from);
            }
        } else {
            triangles.push([ring[0], ring[1], ring[2]]);
            source_face.push(from);
        }
    }
    SphereEmbedding {
        points,
        triangles,
        source_face,
        start_face: start,
        steiner,
    }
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
    for e in 0..t.edge_count() {
        let (u, v) = t.edge_vertices(EdgeId::new(e));
        let (u, v) = (u.index(), v.index());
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
    let cholesky = SparseCholesky::ordered(matrix.symbolic());
    let factor = cholesky
        .factor(matrix.as_ref())
        .ok_or_else(|| not_embeddable("the Tutte system is not positive definite".into()))?;
    let solution = factor.solve(&rhs);
    for v in 0..n {
        if row[v] != u32::MAX {
            let r = row[v] as usize;
            positions[v] = [solution[(r, 0)], solution[(r, 1)]];
        }
    }
    Ok(positions)
}

mod newton;
pub(crate) use newton::{vertex_order, Improving};

/// What [`improve`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Improvement {
    pub iterations: usize,
    pub energy_before: f64,
    pub energy_after: f64,
}

/// The weight of a triangle's Dirichlet Hessian in the proxy is capped here:
/// beyond it the proxy's conditioning, not its accuracy, limits the step.
const PROXY_WEIGHT_CAP: f64 = 1e12;
/// Weight of the area term against the conformal (MIPS) term.
const AREA_WEIGHT: f64 = 1.0;
/// Relative energy decrease below which the improvement stops
/// (docs/different-connectivity.md §1.4).
const STALLED: f64 = 1e-4;
/// Largest move of a point per iteration, in radians.
const LARGEST_TURN: f64 = 0.5;
/// Rounds of holding back the vertices of turned-over triangles per step.
const FREEZE_ROUNDS: usize = 4;
/// Step halvings tried before an iteration gives up.
const HALVINGS: usize = 40;

/// One mesh triangle's part of the energy: the cotangents of its angles
/// (opposite its edges (1,2), (2,0), (0,1)) and its area, on the mesh
/// scaled to area 4π.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Reference {
    cot: [f64; 3],
    area: f64,
}

/// Spreads `embedding` on the sphere under the validity predicate (E2):
/// at most `iterations` reweighted-Laplacian steps; `reference` holds the
/// mesh's positions (one per mesh vertex). The points end on the unit
/// sphere, bijective.
pub fn improve(
    embedding: &mut SphereEmbedding,
    reference: &[Vec3],
    iterations: usize,
) -> Improvement {
    let taken = std::mem::replace(
        embedding,
        SphereEmbedding {
            points: Vec::new(),
            triangles: Vec::new(),
            source_face: Vec::new(),
            start_face: 0,
            steiner: 0,
        },
    );
    let mut improving = Improving::new(taken, reference, None);
    while improving.steps() < iterations && improving.step() {}
    let (improved, report) = improving.finish();
    *embedding = improved;
    report
}

/// An orthonormal basis of the tangent plane at the unit point `p`.
fn tangent_basis(p: Vec3) -> [Vec3; 2] {
    let helper = if p[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let u = normalize(cross(p, helper));
    [u, cross(p, u)]
}

/// Each triangle's reference cotangents and area, the mesh scaled to area
/// 4π; the Steiner vertex at the start face's centroid.
fn references(embedding: &SphereEmbedding, reference: &[Vec3]) -> Vec<Reference> {
    reference_triangles(&embedding.triangles, embedding.placement(reference))
}

/// Each triangle's reference (cotangents and area) at the positions `at`,
/// the whole scaled to area 4π.
pub(crate) fn reference_triangles(
    triangles: &[[u32; 3]],
    at: impl Fn(u32) -> Vec3,
) -> Vec<Reference> {
    let raw: Vec<(Vec3, Vec3, Vec3)> = triangles
        .iter()
        .map(|t| (at(t[0]), at(t[1]), at(t[2])))
        .collect();
    let area = |(a, b, c): &(Vec3, Vec3, Vec3)| 0.5 * norm(cross(sub(*b, *a), sub(*c, *a)));
    let total: f64 = raw.iter().map(area).sum();
    let s2 = 4.0 * std::f64::consts::PI / total.max(f64::MIN_POSITIVE);
    raw.iter()
        .map(|tri| {
            let (a, b, c) = *tri;
            let cot = |o: Vec3, p: Vec3, q: Vec3| {
                let (u, v) = (sub(p, o), sub(q, o));
                dot(u, v) / norm(cross(u, v)).max(f64::MIN_POSITIVE)
            };
            Reference {
                // Opposite edges (1,2), (2,0), (0,1): the angles at 0, 1, 2.
                cot: [cot(a, b, c), cot(b, c, a), cot(c, a, b)],
                area: area(tri) * s2,
            }
        })
        .collect()
}

/// `(D_t, a_t)` of triangle `t` on the points `x`: its Dirichlet energy and
/// chord area.
fn dirichlet_and_area(x: &[Vec3], t: &[u32; 3], r: &Reference) -> (f64, f64, Vec3) {
    let [p0, p1, p2] = t.map(|v| x[v as usize]);
    let edges = [sub(p2, p1), sub(p0, p2), sub(p1, p0)];
    let dirichlet = 0.5
        * (0..3)
            .map(|e| r.cot[e] * dot(edges[e], edges[e]))
            .sum::<f64>();
    let normal = cross(sub(p1, p0), sub(p2, p0));
    (dirichlet, 0.5 * norm(normal), normal)
}

fn total_energy(x: &[Vec3], triangles: &[[u32; 3]], references: &[Reference]) -> f64 {
    triangles
        .iter()
        .zip(references)
        .map(|(t, r)| {
            let (d, a, _) = dirichlet_and_area(x, t, r);
            if a <= 0.0 {
                f64::INFINITY
            } else {
                let log = (a / r.area).ln();
                r.area * d / (2.0 * a) + AREA_WEIGHT * (r.area + a) * log * log
            }
        })
        .sum()
}

/// The energy's gradient by point, and each triangle's proxy weight.
type AreaCurvature = (f64, [Vec3; 3]);

fn gradient_and_weights(
    x: &[Vec3],
    triangles: &[[u32; 3]],
    references: &[Reference],
) -> (Vec<Vec3>, Vec<f64>, Vec<AreaCurvature>) {
    let mut gradient = vec![[0.0; 3]; x.len()];
    let mut weights = Vec::with_capacity(triangles.len());
    let mut curvature = Vec::with_capacity(triangles.len());
    for (t, r) in triangles.iter().zip(references) {
        let (d, a, normal) = dirichlet_and_area(x, t, r);
        // E_t = A D / 2a + k (A + a) ln²(a / A):
        // ∂E = A/2a ∂D + (−A D/2a² + k ln²(a/A) + 2k (A + a) ln(a/A)/a) ∂a.
        let w = r.area / (2.0 * a);
        weights.push(w.min(PROXY_WEIGHT_CAP));
        let log = (a / r.area).ln();
        let along_area =
            -r.area * d / (2.0 * a * a) + AREA_WEIGHT * (log * log + 2.0 * (r.area + a) * log / a);
        // The energy's second derivative along a (positive: the area term's
        // is (2k/a)(1 + A/a + L(1 − A/a)) with L = ln(a/A), the MIPS term's
        // A D / a³), for the proxy's rank-one part (∂a)(∂a)ᵀ.
        let ratio = r.area / a;
        let second =
            2.0 * AREA_WEIGHT / a * (1.0 + ratio + log * (1.0 - ratio)) + r.area * d / (a * a * a);
        let n = scale(normal, 1.0 / norm(normal));
        let p = t.map(|v| x[v as usize]);
        let mut area_gradient = [[0.0; 3]; 3];
        for i in 0..3 {
            let (j, k) = ((i + 1) % 3, (i + 2) % 3);
            // Edges at i: (i, j) is opposite k, (i, k) opposite j.
            let dirichlet = add(
                scale(sub(p[i], p[j]), r.cot[k]),
                scale(sub(p[i], p[k]), r.cot[j]),
            );
            let area = scale(cross(n, sub(p[k], p[j])), 0.5);
            area_gradient[i] = area;
            let g = add(scale(dirichlet, w), scale(area, along_area));
            let v = t[i] as usize;
            gradient[v] = add(gradient[v], g);
        }
        curvature.push((second.min(PROXY_WEIGHT_CAP * w.max(1.0)), area_gradient));
    }
    (gradient, weights, curvature)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_energy_gradient_matches_finite_differences() {
        let x: Vec<Vec3> = [
            [1.0, 0.1, 0.0],
            [-1.0, 0.0, 0.2],
            [0.1, 1.0, 0.0],
            [0.0, -1.0, -0.1],
            [0.2, 0.0, 1.0],
            [0.0, 0.1, -1.0],
        ]
        .iter()
        .map(|&p| normalize(p))
        .collect();
        let triangles = crate::test_meshes::OCTAHEDRON_TRIANGLES;
        let references: Vec<Reference> = (0..8)
            .map(|k| Reference {
                cot: [0.5 + 0.1 * k as f64, 0.7, -0.2 + 0.05 * k as f64],
                area: 0.3 + 0.02 * k as f64,
            })
            .collect();
        let (gradient, _, _) = gradient_and_weights(&x, &triangles, &references);
        let h = 1e-7;
        for v in 0..x.len() {
            for a in 0..3 {
                let mut plus = x.clone();
                let mut minus = x.clone();
                plus[v][a] += h;
                minus[v][a] -= h;
                let numeric = (total_energy(&plus, &triangles, &references)
                    - total_energy(&minus, &triangles, &references))
                    / (2.0 * h);
                let scale = 1.0 + numeric.abs();
                assert!(
                    (numeric - gradient[v][a]).abs() < 1e-5 * scale,
                    "v{v}[{a}]: {numeric} against {}",
                    gradient[v][a]
                );
            }
        }
    }
}
