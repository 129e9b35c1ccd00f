//! General correspondences (thesis ch. 4.2, docs/design.md §4.5): a super-graph M
//! — its own closed genus-zero polygon mesh — with two maps from M's
//! vertices to the surfaces of A and of B.
//!
//! Beyond the thesis's vertex-to-vertex maps, an M vertex may sit at any
//! *point of the surface*: on an edge (a parameter along it) or inside a
//! face (convex weights over its corners), which is what a common
//! refinement of two surfaces produces. Such elements are never degenerate.
//!
//! A map is valid when it meets the four conditions of §4.2.1, generalised
//! to surface points:
//! 1. **onto**: every vertex of the target is the image of an M vertex;
//! 2. **edge image**: every M edge maps onto (part of) an edge, into one
//!    face, or collapses to a point — two M vertices mapped to vertices must
//!    map to one vertex, to the two ends of an edge, or to two corners of a
//!    polygon (a diagonal, inside the face);
//! 3. **edge coverage**: every edge of the target is covered by the images of
//!    M edges;
//! 4. **face image**: every M face maps into one face of the target with the
//!    same orientation (off a polygon's plane: its mean normal's, or that of
//!    the triangle of its split the face lies in), or collapses to an edge, a vertex, or a segment
//!    inside one face (an image of no area).

pub mod search;
pub mod simplify;

use crate::geometry::newell_vector;
use crate::geometry::vector::{add, cross, dot, scale, sub, Vec3};
use crate::mesh::{triangulate_faces, Connectivity, EdgeId, FaceId, Mesh, MeshError, VertexId};
use std::sync::Arc;
use thiserror::Error;

/// Where an M vertex sits on A's (or B's) surface.
#[derive(Debug, Clone, PartialEq)]
pub enum SurfacePoint {
    /// At a vertex.
    Vertex(VertexId),
    /// On the edge `from`–`to`, at `(1 − s) from + s to`, 0 < s < 1.
    Edge {
        from: VertexId,
        to: VertexId,
        s: f64,
    },
    /// Inside a face: one non-negative weight per corner (in the face's
    /// order), summing to 1.
    Face { face: FaceId, weights: Vec<f64> },
}

/// Which side of the correspondence a message is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    A,
    B,
}

impl std::fmt::Display for Side {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Side::A => "A",
            Side::B => "B",
        })
    }
}

#[derive(Debug, Clone, PartialEq, Error)]
pub enum CorrespondenceError {
    #[error("the super-graph is not a valid closed genus-zero polygon mesh: {0}")]
    SuperGraph(MeshError),

    #[error("the map to {side} has {given} points, but the super-graph has {expected} vertices")]
    MapLength {
        side: Side,
        given: usize,
        expected: usize,
    },

    #[error("super-graph vertex m{vertex}: its point on {side} is invalid: {reason}")]
    SurfacePoint {
        side: Side,
        vertex: usize,
        reason: String,
    },

    #[error("condition 1 (onto) fails for {side}: vertex {target} of {side} is the image of no super-graph vertex")]
    NotOnto { side: Side, target: VertexId },

    #[error(
        "condition 2 (edge image) fails for {side}: super-graph edge m{from}\u{2013}m{to} {reason}"
    )]
    EdgeImage {
        side: Side,
        from: usize,
        to: usize,
        reason: String,
    },

    #[error("condition 3 (edge coverage) fails for {side}: edge {from}\u{2013}{to} of {side} is {reason}")]
    EdgeCoverage {
        side: Side,
        from: VertexId,
        to: VertexId,
        reason: String,
    },

    #[error("{0}")]
    NotEquivalent(String),

    #[error("condition 4 (face image) fails for {side}: super-graph face {face} {reason}")]
    FaceImage {
        side: Side,
        face: FaceId,
        reason: String,
    },
}

impl CorrespondenceError {
    /// A stable machine-readable name of the broken rule.
    pub fn rule(&self) -> &'static str {
        match self {
            CorrespondenceError::SuperGraph(_) => "super_graph",
            CorrespondenceError::MapLength { .. } => "map_length",
            CorrespondenceError::SurfacePoint { .. } => "surface_point",
            CorrespondenceError::NotOnto { .. } => "onto",
            CorrespondenceError::EdgeImage { .. } => "edge_image",
            CorrespondenceError::EdgeCoverage { .. } => "edge_coverage",
            CorrespondenceError::FaceImage { .. } => "face_image",
            CorrespondenceError::NotEquivalent(_) => "not_equivalent",
        }
    }
}

/// The smallest cell of the target that holds a surface point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Cell {
    Vertex(u32),
    Edge(u32),
    Face(u32),
}

/// A validated general correspondence.
#[derive(Debug, Clone)]
pub struct Correspondence {
    super_graph: Arc<Connectivity>,
    to_a: Vec<SurfacePoint>,
    to_b: Vec<SurfacePoint>,
}

impl Correspondence {
    /// The super-graph (faces as CSR over `vertex_count` vertices) and its
    /// maps to `a` and `b`, checked: M must be a valid closed genus-zero
    /// polygon mesh and both maps must meet the four conditions.
    pub fn new(
        vertex_count: usize,
        face_offsets: &[i64],
        face_vertices: &[i64],
        to_a: Vec<SurfacePoint>,
        to_b: Vec<SurfacePoint>,
        a: &Mesh,
        b: &Mesh,
    ) -> Result<Correspondence, CorrespondenceError> {
        let super_graph = Connectivity::from_csr(vertex_count, face_offsets, face_vertices)
            .map_err(CorrespondenceError::SuperGraph)?;
        // Each side on its own thread (a common mesh has ~10⁵ vertices); A's
        // error is reported first, as when they ran one after the other.
        let (on_a, on_b) = rayon::join(
            || validate_map(&super_graph, &to_a, a, Side::A),
            || validate_map(&super_graph, &to_b, b, Side::B),
        );
        on_a?;
        on_b?;
        Ok(Correspondence {
            super_graph: Arc::new(super_graph),
            to_a,
            to_b,
        })
    }

    pub fn super_graph(&self) -> &Arc<Connectivity> {
        &self.super_graph
    }

    pub fn map(&self, side: Side) -> &[SurfacePoint] {
        match side {
            Side::A => &self.to_a,
            Side::B => &self.to_b,
        }
    }

    /// The super-graph's vertices placed on one side's surface: the node
    /// values of M_A (or M_B).
    pub fn positions(&self, side: Side, mesh: &Mesh) -> Vec<Vec3> {
        self.map(side)
            .iter()
            .map(|p| point_position(p, mesh))
            .collect()
    }
}

/// The position of a surface point on `mesh`.
pub fn point_position(point: &SurfacePoint, mesh: &Mesh) -> Vec3 {
    let x = mesh.positions();
    match point {
        SurfacePoint::Vertex(v) => x[v.index()],
        SurfacePoint::Edge { from, to, s } => {
            add(scale(x[from.index()], 1.0 - s), scale(x[to.index()], *s))
        }
        SurfacePoint::Face { face, weights } => mesh
            .connectivity()
            .face_vertices(*face)
            .iter()
            .zip(weights)
            .fold([0.0; 3], |sum, (&v, &w)| add(sum, scale(x[v as usize], w))),
    }
}

/// The edge between `u` and `v`, if they are adjacent.
fn edge_between(c: &Connectivity, u: u32, v: u32) -> Option<u32> {
    c.outgoing(VertexId(u))
        .find(|&h| c.target(h).0 == v)
        .map(|h| c.edge(h).0)
}

fn validate_map(
    m: &Connectivity,
    map: &[SurfacePoint],
    mesh: &Mesh,
    side: Side,
) -> Result<(), CorrespondenceError> {
    let c = &**mesh.connectivity();
    if map.len() != m.vertex_count() {
        return Err(CorrespondenceError::MapLength {
            side,
            given: map.len(),
            expected: m.vertex_count(),
        });
    }
    let cells = map
        .iter()
        .enumerate()
        .map(|(k, p)| {
            cell_of(c, p).map_err(|reason| CorrespondenceError::SurfacePoint {
                side,
                vertex: k,
                reason,
            })
        })
        .collect::<Result<Vec<Cell>, _>>()?;
    // 1. Onto.
    let mut hit = vec![false; c.vertex_count()];
    for cell in &cells {
        if let Cell::Vertex(v) = cell {
            hit[*v as usize] = true;
        }
    }
    if let Some(v) = hit.iter().position(|h| !h) {
        return Err(CorrespondenceError::NotOnto {
            side,
            target: VertexId::new(v),
        });
    }
    // 2. Edge images, collecting the stretches of target edges they cover.
    // (target edge, from, to): the stretches of target edges covered.
    let mut along: Vec<(u32, f64, f64)> = Vec::with_capacity(m.edge_count());
    for e in 0..m.edge_count() {
        let (p, q) = m.edge_vertices(EdgeId::new(e));
        let (cp, cq) = (cells[p.index()], cells[q.index()]);
        let fail = |reason: String| CorrespondenceError::EdgeImage {
            side,
            from: p.index(),
            to: q.index(),
            reason,
        };
        if let (Cell::Vertex(u), Cell::Vertex(v)) = (cp, cq) {
            // Two corners of one polygon: a diagonal, inside the face.
            if u != v && edge_between(c, u, v).is_none() && common_face(c, &[cp, cq]).is_none() {
                return Err(fail(format!(
                    "maps to {} and {}, which are neither one vertex, the ends of an edge, nor corners of one face of {side}",
                    VertexId(u),
                    VertexId(v)
                )));
            }
        }
        if let Some(edge) = common_edge(c, cp, cq) {
            let (s, t) = (
                parameter(c, &map[p.index()], edge),
                parameter(c, &map[q.index()], edge),
            );
            if s != t {
                along.push((edge, s.min(t), s.max(t)));
            }
            continue;
        }
        if cp == cq || common_face(c, &[cp, cq]).is_some() {
            continue;
        }
        return Err(fail(format!(
            "joins points on different faces of {side}: it must lie along an edge or inside one face"
        )));
    }
    // 3. Edge coverage.
    along.sort_unstable_by(|x, y| x.0.cmp(&y.0).then(x.1.total_cmp(&y.1)));
    let mut next = 0;
    for e in 0..c.edge_count() {
        let (u, v) = c.edge_vertices(EdgeId::new(e));
        let first = next;
        while next < along.len() && along[next].0 == e as u32 {
            next += 1;
        }
        let stretches = &along[first..next];
        let mut reached = 0.0f64;
        for &(_, s, t) in stretches {
            if s > reached + 1e-12 {
                break;
            }
            reached = reached.max(t);
        }
        if reached < 1.0 - 1e-12 {
            let reason = if stretches.is_empty() {
                "the image of no super-graph edge".to_string()
            } else {
                format!("covered by super-graph edges only up to {reached:.6} of its length")
            };
            return Err(CorrespondenceError::EdgeCoverage {
                side,
                from: u,
                to: v,
                reason,
            });
        }
    }
    // 4. Face images.
    let x = mesh.positions();
    // The polygons' split into triangles, made when a face needs it.
    let mut split: Option<Vec<Vec<[u32; 3]>>> = None;
    for f in 0..m.face_count() {
        let face = FaceId::new(f);
        let corners: Vec<Cell> = m
            .face_vertices(face)
            .iter()
            .map(|&k| cells[k as usize])
            .collect();
        let fail = |reason: String| CorrespondenceError::FaceImage { side, face, reason };
        if corners.iter().all(|&k| k == corners[0]) && matches!(corners[0], Cell::Vertex(_)) {
            continue; // collapsed to a vertex
        }
        if let Some(edge) = corners.iter().find_map(|&k| {
            edge_candidates(c, k)
                .into_iter()
                .find(|&e| corners.iter().all(|&j| in_edge_closure(c, j, e)))
        }) {
            let _ = edge; // collapsed to (part of) an edge
            continue;
        }
        let Some(target) = common_face(c, &corners) else {
            return Err(fail(format!(
                "spreads over more than one face of {side}: it must map into one face, or collapse to an edge or a vertex"
            )));
        };
        // Orientation: the image polygon turns the way the target face does.
        let points: Vec<Vec3> = m
            .face_vertices(face)
            .iter()
            .map(|&k| point_position(&map[k as usize], mesh))
            .collect();
        let mut area = [0.0; 3];
        for i in 1..points.len() - 1 {
            area = add(
                area,
                cross(sub(points[i], points[0]), sub(points[i + 1], points[0])),
            );
        }
        // An image of no area (a segment inside the face: a snapped common
        // mesh's faces with two corners on one point) collapses; only a
        // clearly reversed one is refused. A face inside one triangle of a
        // polygon's split turns the way that triangle does, which off the
        // polygon's plane can be against its mean normal.
        let reversed = |normal: Vec3| dot(area, normal) < -1e-12 * dot(normal, normal);
        let mut in_split_triangle = || {
            let split = split.get_or_insert_with(|| split_by_face(c, x));
            let images: Vec<&SurfacePoint> = m
                .face_vertices(face)
                .iter()
                .map(|&k| &map[k as usize])
                .collect();
            split_triangle_holding(c, &split[target as usize], &images)
                .is_some_and(|[p, q, r]| !reversed(cross(sub(x[q], x[p]), sub(x[r], x[p]))))
        };
        if reversed(newell_vector(c, x, FaceId(target)))
            && !(c.face_degree(FaceId(target)) > 3 && in_split_triangle())
        {
            return Err(fail(format!(
                "maps into face {} of {side} with the opposite orientation",
                FaceId(target)
            )));
        }
    }
    Ok(())
}

/// Each face's triangles in the split every method and the spherical
/// embedding use ([`triangulate_faces`]). A non-planar polygon's triangles can
/// face away from its mean normal; a face of a common refinement lies in one
/// of them, and turns the way that one does.
fn split_by_face(c: &Connectivity, x: &[Vec3]) -> Vec<Vec<[u32; 3]>> {
    let split = triangulate_faces(c, x, &vec![true; c.face_count()]);
    let mut by_face = vec![Vec::new(); c.face_count()];
    for (t, &f) in split.source_face.iter().enumerate() {
        let corners = &split.face_vertices[split.face_offsets[t] as usize..];
        by_face[f as usize].push([0, 1, 2].map(|k| corners[k] as u32));
    }
    by_face
}

/// The triangle of `triangles` (one polygon's split) whose closure holds every
/// one of `images` (points on that polygon), as corner indices.
fn split_triangle_holding(
    c: &Connectivity,
    triangles: &[[u32; 3]],
    images: &[&SurfacePoint],
) -> Option<[usize; 3]> {
    let holds = |t: &[u32; 3], point: &SurfacePoint| match point {
        SurfacePoint::Vertex(v) => t.contains(&v.0),
        SurfacePoint::Edge { from, to, .. } => t.contains(&from.0) && t.contains(&to.0),
        SurfacePoint::Face { face, weights } => c
            .face_vertices(*face)
            .iter()
            .zip(weights)
            .all(|(v, &w)| w == 0.0 || t.contains(v)),
    };
    triangles
        .iter()
        .find(|t| images.iter().all(|p| holds(t, p)))
        .map(|t| t.map(|v| v as usize))
}

fn cell_of(c: &Connectivity, point: &SurfacePoint) -> Result<Cell, String> {
    match point {
        SurfacePoint::Vertex(v) => {
            if v.index() < c.vertex_count() {
                Ok(Cell::Vertex(v.0))
            } else {
                Err(format!(
                    "{v} is out of range ({} vertices)",
                    c.vertex_count()
                ))
            }
        }
        SurfacePoint::Edge { from, to, s } => {
            if from.index() >= c.vertex_count() || to.index() >= c.vertex_count() {
                return Err(format!(
                    "edge {from}\u{2013}{to} refers to a missing vertex"
                ));
            }
            if s.is_nan() || *s <= 0.0 || *s >= 1.0 {
                return Err(format!(
                    "the parameter along edge {from}\u{2013}{to} is {s}: it must lie strictly between 0 and 1 (use a vertex point at the ends)"
                ));
            }
            edge_between(c, from.0, to.0)
                .map(Cell::Edge)
                .ok_or_else(|| format!("{from} and {to} are not joined by an edge"))
        }
        SurfacePoint::Face { face, weights } => {
            if face.index() >= c.face_count() {
                return Err(format!("{face} is out of range ({} faces)", c.face_count()));
            }
            let degree = c.face_degree(*face);
            if weights.len() != degree {
                return Err(format!(
                    "{face} has {degree} corners but the point has {} weights",
                    weights.len()
                ));
            }
            let sum: f64 = weights.iter().sum();
            let negative_or_nan = weights.iter().any(|w| w.is_nan() || *w < 0.0);
            if negative_or_nan || (sum - 1.0).abs() > 1e-9 {
                return Err(format!(
                    "the weights in {face} must be non-negative and sum to 1 (sum {sum})"
                ));
            }
            Ok(Cell::Face(face.0))
        }
    }
}

/// The target edges whose closure may hold cell `k`.
fn edge_candidates(c: &Connectivity, k: Cell) -> Vec<u32> {
    match k {
        Cell::Vertex(v) => c.outgoing(VertexId(v)).map(|h| c.edge(h).0).collect(),
        Cell::Edge(e) => vec![e],
        Cell::Face(_) => Vec::new(),
    }
}

fn in_edge_closure(c: &Connectivity, k: Cell, e: u32) -> bool {
    match k {
        Cell::Vertex(v) => {
            let (a, b) = c.edge_vertices(EdgeId(e));
            a.0 == v || b.0 == v
        }
        Cell::Edge(f) => f == e,
        Cell::Face(_) => false,
    }
}

fn in_face_closure(c: &Connectivity, k: Cell, f: u32) -> bool {
    match k {
        Cell::Vertex(v) => c.face_vertices(FaceId(f)).contains(&v),
        Cell::Edge(e) => {
            let h = c.edge_halfedge(EdgeId(e));
            c.face(h).0 == f || c.face(c.twin(h)).0 == f
        }
        Cell::Face(g) => g == f,
    }
}

/// The edge whose closure holds both cells, if any.
fn common_edge(c: &Connectivity, p: Cell, q: Cell) -> Option<u32> {
    match (p, q) {
        (Cell::Vertex(u), Cell::Vertex(v)) if u != v => edge_between(c, u, v),
        (Cell::Vertex(_), Cell::Vertex(_)) => None,
        _ => edge_candidates(c, p)
            .into_iter()
            .chain(edge_candidates(c, q))
            .find(|&e| in_edge_closure(c, p, e) && in_edge_closure(c, q, e)),
    }
}

/// The face whose closure holds every cell, if any.
fn common_face(c: &Connectivity, cells: &[Cell]) -> Option<u32> {
    let candidates: Vec<u32> = match cells[0] {
        Cell::Vertex(v) => c.outgoing(VertexId(v)).map(|h| c.face(h).0).collect(),
        Cell::Edge(e) => {
            let h = c.edge_halfedge(EdgeId(e));
            vec![c.face(h).0, c.face(c.twin(h)).0]
        }
        Cell::Face(f) => vec![f],
    };
    candidates
        .into_iter()
        .find(|&f| cells.iter().all(|&k| in_face_closure(c, k, f)))
}

/// Where a point on the closure of edge `e` sits along it, from the edge's
/// first vertex (0) to its second (1).
fn parameter(c: &Connectivity, point: &SurfacePoint, e: u32) -> f64 {
    let (u, _) = c.edge_vertices(EdgeId(e));
    match point {
        SurfacePoint::Vertex(v) => {
            if *v == u {
                0.0
            } else {
                1.0
            }
        }
        SurfacePoint::Edge { from, s, .. } => {
            if *from == u {
                *s
            } else {
                1.0 - s
            }
        }
        SurfacePoint::Face { .. } => unreachable!("a face point is on no edge"),
    }
}
