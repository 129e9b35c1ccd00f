//! The exact overlay of two spherical triangulations
//! (docs/different-connectivity.md §3): the common refinement M whose
//! every face lies in one triangle of A and one triangle of B.
//!
//! **Predicates only on stored input points.** Every decision is the sign
//! of det[p, q, r] over three *input* points (never a constructed
//! intersection), decided exactly (`robust`'s adaptive `orient3d`), and
//! where it is exactly zero, by simulation of simplicity: every point gets a
//! symbolic perturbation, smaller the later the point is in lexicographic
//! order (Edelsbrunner–Mücke; the order of minors is S2's), so that three
//! distinct points are never coplanar with the origin and all signs belong
//! to one consistent configuration. Only bitwise-identical points are
//! special: they are merged into one vertex, and an edge of B between two
//! merged vertices that A also has is one shared edge.
//!
//! **Walking.** B's vertices are located in A by walking from an
//! already-located neighbour; each B edge is traced through A's triangles
//! (the exit edge by one sign), which orders its crossings. A's edges are
//! traced through B the same way, and the two crossing sets — computed from
//! the same predicate on the same four points from both sides — must be
//! equal; they are compared, and a difference is an error, not silently
//! resolved.
//!
//! **M.** The vertices are A's, B's unmerged ones, and the crossings. Around
//! every vertex the edges are ordered counter-clockwise (at a crossing by one
//! sign; at a merged vertex B's edges are placed into A's wedges), and the
//! faces follow by next-pointers; each is labelled with the A and B
//! triangles it lies in.

use super::embedding::orientation;
use crate::geometry::vector::{dot, norm, scale, Vec3};
use robust::{orient2d, Coord};
use std::collections::{HashMap, VecDeque};
use thiserror::Error;

/// Where an overlay vertex comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Origin {
    /// A vertex of A (index into A's points) at the same point as vertex
    /// `b` of B, if any, and otherwise inside B's triangle `b_triangle`.
    A {
        vertex: u32,
        b_vertex: Option<u32>,
        b_triangle: u32,
    },
    /// An unmerged vertex of B, inside A's triangle `a_triangle`.
    B { vertex: u32, a_triangle: u32 },
    /// The crossing of A's edge `a_edge` and B's edge `b_edge` (indices into
    /// [`Overlay::a_edges`] and [`Overlay::b_edges`]).
    Crossing { a_edge: u32, b_edge: u32 },
}

/// The common refinement of two spherical triangulations.
#[derive(Debug, Clone)]
pub struct Overlay {
    pub vertices: Vec<Origin>,
    /// M's faces as CSR, counter-clockwise seen from outside.
    pub face_offsets: Vec<u32>,
    pub face_vertices: Vec<u32>,
    /// For each M face, the A triangle and the B triangle it lies in.
    pub face_triangles: Vec<[u32; 2]>,
    /// The edges of A's and B's triangulations, each as its two ends, and
    /// the triangles left and right of it (from its first end).
    pub a_edges: Vec<[u32; 2]>,
    pub b_edges: Vec<[u32; 2]>,
    pub a_edge_triangles: Vec<[u32; 2]>,
    pub b_edge_triangles: Vec<[u32; 2]>,
    /// The number of crossings (edge pairs meeting at an interior point).
    pub crossings: usize,
    /// The number of B vertices merged with A vertices, and of shared edges.
    pub merged_vertices: usize,
    pub shared_edges: usize,
    /// Both sides' points as the predicates saw them (unit length).
    pub a_points: Vec<Vec3>,
    pub b_points: Vec<Vec3>,
}

#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum OverlayError {
    #[error("{side}: {reason}")]
    Input { side: char, reason: String },
    #[error(
        "the overlay is inconsistent: tracing B's edges found {from_b} crossings and tracing A's edges {from_a} ({detail}); this is a bug"
    )]
    Inconsistent {
        from_b: usize,
        from_a: usize,
        detail: String,
    },
}

/// The exact sign of det[a, b, c], never zero for three distinct points
/// (simulation of simplicity). Points must not be bitwise equal.
pub fn perturbed_sign(a: Vec3, b: Vec3, c: Vec3) -> i8 {
    let d = orientation(a, b, c);
    if d > 0.0 {
        return 1;
    }
    if d < 0.0 {
        return -1;
    }
    // Sort lexicographically, tracking the permutation's parity.
    let mut p = [a, b, c];
    let mut parity = 1i8;
    for i in 0..2 {
        for j in 0..2 - i {
            if lexicographic_less(p[j + 1], p[j]) {
                p.swap(j, j + 1);
                parity = -parity;
            }
        }
    }
    parity * symbolic_sign(p[0], p[1], p[2])
}

/// Shewchuk's bound on the error of det[a, b, c] evaluated in floating point,
/// relative to its permanent (orient3d's first filter, ε = 2⁻⁵³); the value
/// `orient3d` returns is within it (past the filter it is nearer still).
const FLOAT_DETERMINANT_ERROR: f64 = (7.0 + 56.0 * (f64::EPSILON / 2.0)) * (f64::EPSILON / 2.0);

/// How far (relative to the sum of their magnitudes) the determinants that
/// place one point by central projection may be from their exact values: a
/// hundredth of the face-image tolerance of the validation
/// (`correspondence`, condition 4), so that two points the exact predicates
/// ordered one way along an edge, or inside a triangle, cannot be placed the
/// other way by more than that tolerance.
const DETERMINANT_TOLERANCE: f64 = 1e-14;

/// det[p, q, r] for each of `triples`, each within [`DETERMINANT_TOLERANCE`]
/// of the sum of their magnitudes: the adaptive values (`orient3d`) where
/// their error bound allows it, otherwise each the exact value rounded.
/// They are the weights of one central projection, whose floating-point
/// values can be wrong in every digit where the points nearly lie on one
/// great circle and close together (a mapped B vertex on an A arc in a
/// crowded part of A's sphere: the M face then came out turned over).
pub fn accurate_determinants<const N: usize>(triples: [[Vec3; 3]; N]) -> [f64; N] {
    let adaptive = triples.map(|[p, q, r]| orientation(p, q, r));
    let bound: f64 = triples
        .iter()
        .map(|&[p, q, r]| FLOAT_DETERMINANT_ERROR * permanent(p, q, r))
        .sum();
    let size: f64 = adaptive.iter().map(|d| d.abs()).sum();
    if bound <= DETERMINANT_TOLERANCE * size {
        adaptive
    } else {
        triples.map(|[p, q, r]| exact_determinant(p, q, r))
    }
}

/// The permanent of det[a, b, c] as `orient3d` bounds its error by.
fn permanent(a: Vec3, b: Vec3, c: Vec3) -> f64 {
    ((b[0] * c[1]).abs() + (c[0] * b[1]).abs()) * a[2].abs()
        + ((c[0] * a[1]).abs() + (a[0] * c[1]).abs()) * b[2].abs()
        + ((a[0] * b[1]).abs() + (b[0] * a[1]).abs()) * c[2].abs()
}

/// det[a, b, c] exactly, rounded: its 24 products of three coordinates, each
/// an exact sum of four floats, summed without error into a non-overlapping
/// expansion (Shewchuk's arithmetic), whose components added from the
/// smallest are the value to within an ulp or so.
pub fn exact_determinant(a: Vec3, b: Vec3, c: Vec3) -> f64 {
    const TERMS: [(usize, usize, usize, f64); 6] = [
        (0, 1, 2, 1.0),
        (0, 2, 1, -1.0),
        (1, 2, 0, 1.0),
        (1, 0, 2, -1.0),
        (2, 0, 1, 1.0),
        (2, 1, 0, -1.0),
    ];
    let mut expansion: Vec<f64> = Vec::with_capacity(32);
    for (i, j, k, sign) in TERMS {
        let (high, low) = two_product(a[i], b[j]);
        let (hh, hl) = two_product(high, sign * c[k]);
        let (lh, ll) = two_product(low, sign * c[k]);
        for term in [hh, hl, lh, ll] {
            grow_expansion(&mut expansion, term);
        }
    }
    expansion.iter().sum()
}

/// Adds `term` to a non-overlapping expansion sorted by increasing
/// magnitude, exactly, dropping zero components.
fn grow_expansion(expansion: &mut Vec<f64>, term: f64) {
    let mut carried = term;
    let mut kept = 0;
    for k in 0..expansion.len() {
        let (sum, error) = two_sum(carried, expansion[k]);
        carried = sum;
        if error != 0.0 {
            expansion[kept] = error;
            kept += 1;
        }
    }
    expansion.truncate(kept);
    if carried != 0.0 {
        expansion.push(carried);
    }
}

/// a + b = sum + error exactly (Knuth).
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let sum = a + b;
    let b_virtual = sum - a;
    let a_virtual = sum - b_virtual;
    (sum, (a - a_virtual) + (b - b_virtual))
}

/// a b = product + error exactly (Dekker's splitting: no fused multiply-add,
/// which without the instruction is a slow library call).
fn two_product(a: f64, b: f64) -> (f64, f64) {
    const SPLITTER: f64 = 134_217_729.0; // 2^27 + 1
    let split = |x: f64| {
        let c = SPLITTER * x;
        let high = c - (c - x);
        (high, x - high)
    };
    let product = a * b;
    let ((a_high, a_low), (b_high, b_low)) = (split(a), split(b));
    let error = a_low * b_low - (((product - a_high * b_high) - a_low * b_high) - a_high * b_low);
    (product, error)
}

fn lexicographic_less(p: Vec3, q: Vec3) -> bool {
    p.iter()
        .zip(&q)
        .find(|(x, y)| x != y)
        .is_some_and(|(x, y)| x < y)
}

/// The exact sign of p_i q_j − p_j q_i.
fn minor(p: Vec3, q: Vec3, i: usize, j: usize) -> i8 {
    let s = orient2d(
        Coord { x: p[i], y: p[j] },
        Coord { x: q[i], y: q[j] },
        Coord { x: 0.0, y: 0.0 },
    );
    (s > 0.0) as i8 - (s < 0.0) as i8
}

fn sign_of(x: f64) -> i8 {
    (x > 0.0) as i8 - (x < 0.0) as i8
}

/// The sign of the perturbed det[a, b, c] for a < b < c lexicographically
/// and det exactly zero: the coefficients of the perturbation's powers, in
/// decreasing size (Edelsbrunner–Mücke's table, S2's order).
fn symbolic_sign(a: Vec3, b: Vec3, c: Vec3) -> i8 {
    let terms = [
        minor(b, c, 0, 1), // (b × c)_z, the coefficient of δa_z
        minor(b, c, 2, 0), // (b × c)_y
        minor(b, c, 1, 2), // (b × c)_x
        minor(c, a, 0, 1), // δb_z
        sign_of(c[0]),
        -sign_of(c[1]),
        minor(c, a, 2, 0), // δb_y
        sign_of(c[2]),
        minor(a, b, 0, 1), // δc_z
        -sign_of(b[0]),
        sign_of(b[1]),
        sign_of(a[0]),
    ];
    terms.into_iter().find(|&s| s != 0).unwrap_or(1)
}

/// One side's triangulation with adjacency.
struct Side {
    points: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
    /// The triangle across local edge k (from corner k to corner k + 1).
    across: Vec<[u32; 3]>,
    /// The undirected edge id of local edge k.
    edge_of: Vec<[u32; 3]>,
    edges: Vec<[u32; 2]>,
    /// The triangles left and right of each edge (from its first end).
    edge_triangles: Vec<[u32; 2]>,
    /// One (triangle, corner) at each vertex.
    corner: Vec<(u32, u8)>,
}

impl Side {
    fn new(name: char, points: &[Vec3], triangles: &[[u32; 3]]) -> Result<Side, OverlayError> {
        let fail = |reason: String| OverlayError::Input { side: name, reason };
        let n = points.len();
        let mut unit = Vec::with_capacity(n);
        for (k, &p) in points.iter().enumerate() {
            let length = norm(p);
            if !(length.is_finite() && length > 0.0) {
                return Err(fail(format!("point {k} is zero or not finite")));
            }
            // Adding 0.0 turns −0 into +0, so that equal points compare equal.
            unit.push(scale(p, 1.0 / length).map(|x| x + 0.0));
        }
        let mut corner = vec![(u32::MAX, 0u8); n];
        let mut half: HashMap<(u32, u32), (u32, u8)> = HashMap::with_capacity(triangles.len() * 3);
        for (t, tri) in triangles.iter().enumerate() {
            for k in 0..3 {
                let (u, v) = (tri[k], tri[(k + 1) % 3]);
                if u as usize >= n || v as usize >= n || u == v {
                    return Err(fail(format!("triangle {t} has an invalid corner")));
                }
                if half.insert((u, v), (t as u32, k as u8)).is_some() {
                    return Err(fail(format!("edge {u}–{v} is used twice in one direction")));
                }
                corner[u as usize] = (t as u32, k as u8);
            }
        }
        if let Some(v) = corner.iter().position(|c| c.0 == u32::MAX) {
            return Err(fail(format!("point {v} is in no triangle")));
        }
        let mut across = vec![[u32::MAX; 3]; triangles.len()];
        let mut edge_of = vec![[u32::MAX; 3]; triangles.len()];
        let mut edges = Vec::with_capacity(triangles.len() * 3 / 2);
        let mut edge_triangles = Vec::with_capacity(triangles.len() * 3 / 2);
        for (t, tri) in triangles.iter().enumerate() {
            for k in 0..3 {
                let (u, v) = (tri[k], tri[(k + 1) % 3]);
                let Some(&(s, j)) = half.get(&(v, u)) else {
                    return Err(fail(format!("edge {u}–{v} has one triangle: not closed")));
                };
                across[t][k] = s;
                if edge_of[t][k] == u32::MAX {
                    let id = edges.len() as u32;
                    edges.push([u, v]);
                    edge_triangles.push([t as u32, s]);
                    edge_of[t][k] = id;
                    edge_of[s as usize][j as usize] = id;
                }
            }
        }
        Ok(Side {
            points: unit,
            triangles: triangles.to_vec(),
            across,
            edge_of,
            edges,
            edge_triangles,
            corner,
        })
    }

    /// The (triangle, corner) pairs around vertex `v`, counter-clockwise:
    /// corner k's next corner is the neighbour, the one after it the next
    /// neighbour counter-clockwise.
    fn star(&self, v: u32) -> impl Iterator<Item = (u32, usize)> + '_ {
        let start = self.corner[v as usize];
        let mut current = Some((start.0, start.1 as usize));
        std::iter::from_fn(move || {
            let (t, k) = current?;
            let next_t = self.across[t as usize][(k + 2) % 3];
            let next_k = self.triangles[next_t as usize]
                .iter()
                .position(|&x| x == v)
                .expect("the triangle across an edge at v holds v");
            current = if next_t == start.0 {
                None
            } else {
                Some((next_t, next_k))
            };
            Some((t, k))
        })
    }

    fn point(&self, v: u32) -> Vec3 {
        self.points[v as usize]
    }
}

/// Where a traced edge starts or ends on the other side.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Place {
    Inside(u32),
    AtVertex(u32),
}

/// One traced edge: the other side's edges it crosses in order, the
/// triangles its pieces lie in (one more than the crossings), and where it
/// ends. `shared` is the other side's edge when the two coincide. The last
/// piece holds the end: at a merged end, the first (last) piece is the wedge
/// the edge leaves (arrives) through.
#[derive(Debug, Clone, Default)]
struct Trace {
    crossed: Vec<u32>,
    pieces: Vec<u32>,
    shared: Option<u32>,
}

/// Traces the arc from `u` to `v` (points not on `side` unless merged with
/// the vertices `u_at` / `v_at` of `side`) through `side`'s triangles,
/// starting at `from`.
fn trace(side: &Side, from: Place, u: Vec3, v: Vec3, v_at: Option<u32>) -> Trace {
    let mut out = Trace::default();
    // The triangle the arc is in and the local edge it entered through.
    let (mut t, mut entered): (u32, Option<usize>) = match from {
        Place::AtVertex(a) => {
            let star: Vec<(u32, usize)> = side.star(a).collect();
            if let Some(w) = v_at {
                if let Some(&(t, k)) = star
                    .iter()
                    .find(|&&(t, k)| side.triangles[t as usize][(k + 1) % 3] == w)
                {
                    out.shared = Some(side.edge_of[t as usize][k]);
                    return out;
                }
            }
            let (t, k) = *star
                .iter()
                .find(|&&(t, k)| {
                    let tri = side.triangles[t as usize];
                    let (p, q) = (side.point(tri[(k + 1) % 3]), side.point(tri[(k + 2) % 3]));
                    let x = side.point(a);
                    perturbed_sign(x, p, v) > 0 && perturbed_sign(x, v, q) > 0
                })
                .expect("a direction at a vertex lies in one wedge of its star");
            let tri = side.triangles[t as usize];
            let opposite = (k + 1) % 3;
            out.pieces.push(t);
            if v_at.is_none()
                && perturbed_sign(side.point(tri[opposite]), side.point(tri[(k + 2) % 3]), v) > 0
            {
                return out;
            }
            out.crossed.push(side.edge_of[t as usize][opposite]);
            let next = side.across[t as usize][opposite];
            (next, Some(entry_edge(side, next, t)))
        }
        Place::Inside(t) => {
            let tri = side.triangles[t as usize];
            out.pieces.push(t);
            if let Some(w) = v_at {
                if tri.contains(&w) {
                    return out;
                }
            }
            if v_at.is_none()
                && (0..3).all(|k| {
                    perturbed_sign(side.point(tri[k]), side.point(tri[(k + 1) % 3]), v) > 0
                })
            {
                return out;
            }
            let k = (0..3)
                .find(|&k| {
                    perturbed_sign(u, v, side.point(tri[k])) < 0
                        && perturbed_sign(u, v, side.point(tri[(k + 1) % 3])) > 0
                })
                .expect("an arc leaving a triangle crosses one of its edges");
            out.crossed.push(side.edge_of[t as usize][k]);
            let next = side.across[t as usize][k];
            (next, Some(entry_edge(side, next, t)))
        }
    };
    loop {
        let kk = entered.expect("inside the walk an entry edge is known");
        let tri = side.triangles[t as usize];
        out.pieces.push(t);
        let w = tri[(kk + 2) % 3];
        if v_at == Some(w) {
            return out;
        }
        let (p, q, x) = (
            side.point(tri[kk]),
            side.point(tri[(kk + 1) % 3]),
            side.point(w),
        );
        if v_at.is_none() && perturbed_sign(q, x, v) > 0 && perturbed_sign(x, p, v) > 0 {
            return out;
        }
        let exit = if perturbed_sign(u, v, x) > 0 {
            (kk + 1) % 3
        } else {
            (kk + 2) % 3
        };
        out.crossed.push(side.edge_of[t as usize][exit]);
        let next = side.across[t as usize][exit];
        entered = Some(entry_edge(side, next, t));
        t = next;
    }
}

/// The local edge of `next` shared with `previous`.
fn entry_edge(side: &Side, next: u32, previous: u32) -> usize {
    (0..3)
        .find(|&k| side.across[next as usize][k] == previous)
        .expect("adjacent triangles share an edge")
}

/// Locates `x` (a point of the other side, not merged) in `side`, walking
/// from the vertex of `side` nearest to it.
fn locate(side: &Side, x: Vec3) -> u32 {
    let nearest = (0..side.points.len() as u32)
        .max_by(|&i, &j| dot(side.point(i), x).total_cmp(&dot(side.point(j), x)))
        .expect("a triangulation has points");
    let traced = trace(side, Place::AtVertex(nearest), side.point(nearest), x, None);
    *traced
        .pieces
        .last()
        .expect("a walk to an unmerged point ends inside a triangle")
}

/// Traces every edge of `from` through `onto`, in breadth-first order from
/// vertex 0, locating `from`'s vertices on the way. `merged[v]` is the vertex
/// of `onto` at the same point as `from`'s vertex v. Returns the traces
/// (indexed by `from`'s edge, oriented as `from.edges`) and the location of
/// every unmerged vertex.
fn trace_all(from: &Side, onto: &Side, merged: &[Option<u32>]) -> (Vec<Trace>, Vec<u32>) {
    let n = from.points.len();
    let mut location = vec![u32::MAX; n];
    let mut traces: Vec<Option<Trace>> = vec![None; from.edges.len()];
    let mut seen = vec![false; n];
    let place = |v: u32, location: &[u32]| match merged[v as usize] {
        Some(w) => Place::AtVertex(w),
        None => Place::Inside(location[v as usize]),
    };
    for root in 0..n as u32 {
        if seen[root as usize] {
            continue;
        }
        if merged[root as usize].is_none() {
            location[root as usize] = locate(onto, from.point(root));
        }
        seen[root as usize] = true;
        let mut queue = VecDeque::from([root]);
        while let Some(u) = queue.pop_front() {
            for (t, k) in from.star(u) {
                let e = from.edge_of[t as usize][k] as usize;
                if traces[e].is_some() {
                    continue;
                }
                let v = from.triangles[t as usize][(k + 1) % 3];
                let mut traced = trace(
                    onto,
                    place(u, &location),
                    from.point(u),
                    from.point(v),
                    merged[v as usize],
                );
                if !seen[v as usize] {
                    if merged[v as usize].is_none() {
                        location[v as usize] = *traced
                            .pieces
                            .last()
                            .expect("a trace to an unmerged vertex ends inside a triangle");
                    }
                    seen[v as usize] = true;
                    queue.push_back(v);
                }
                if from.edges[e] != [u, v] {
                    traced.crossed.reverse();
                    traced.pieces.reverse();
                }
                traces[e] = Some(traced);
            }
        }
    }
    (
        traces.into_iter().map(|t| t.unwrap_or_default()).collect(),
        location,
    )
}

/// The overlay of A's and B's spherical triangulations (points of any
/// positive length; triangles counter-clockwise seen from outside, each a
/// valid embedding).
pub fn overlay(
    a_points: &[Vec3],
    a_triangles: &[[u32; 3]],
    b_points: &[Vec3],
    b_triangles: &[[u32; 3]],
) -> Result<Overlay, OverlayError> {
    let a = Side::new('A', a_points, a_triangles)?;
    let b = Side::new('B', b_points, b_triangles)?;
    // Merge bitwise-identical points.
    let key = |p: Vec3| p.map(f64::to_bits);
    let index: HashMap<[u64; 3], u32> = a
        .points
        .iter()
        .enumerate()
        .map(|(i, &p)| (key(p), i as u32))
        .collect();
    let b_to_a: Vec<Option<u32>> = b
        .points
        .iter()
        .map(|&p| index.get(&key(p)).copied())
        .collect();
    let mut a_to_b = vec![None; a.points.len()];
    for (j, i) in b_to_a.iter().enumerate() {
        if let Some(i) = i {
            a_to_b[*i as usize] = Some(j as u32);
        }
    }
    let (b_traces, b_location) = trace_all(&b, &a, &b_to_a);
    let (a_traces, a_location) = trace_all(&a, &b, &a_to_b);
    build(
        &a,
        &b,
        &a_traces,
        &b_traces,
        &a_location,
        &b_location,
        &a_to_b,
        &b_to_a,
    )
}

#[allow(clippy::too_many_arguments)]
fn build(
    a: &Side,
    b: &Side,
    a_traces: &[Trace],
    b_traces: &[Trace],
    a_location: &[u32],
    b_location: &[u32],
    a_to_b: &[Option<u32>],
    b_to_a: &[Option<u32>],
) -> Result<Overlay, OverlayError> {
    // Crossings, numbered along B's edges.
    let mut crossing_id: HashMap<(u32, u32), u32> = HashMap::new();
    let mut vertices: Vec<Origin> = (0..a.points.len() as u32)
        .map(|v| Origin::A {
            vertex: v,
            b_vertex: a_to_b[v as usize],
            b_triangle: if a_to_b[v as usize].is_some() {
                u32::MAX
            } else {
                a_location[v as usize]
            },
        })
        .collect();
    let mut b_vertex_id = vec![u32::MAX; b.points.len()];
    for (j, m) in b_to_a.iter().enumerate() {
        b_vertex_id[j] = match m {
            Some(i) => *i,
            None => {
                vertices.push(Origin::B {
                    vertex: j as u32,
                    a_triangle: b_location[j],
                });
                (vertices.len() - 1) as u32
            }
        };
    }
    for (e, t) in b_traces.iter().enumerate() {
        for &f in &t.crossed {
            crossing_id.insert((f, e as u32), vertices.len() as u32);
            vertices.push(Origin::Crossing {
                a_edge: f,
                b_edge: e as u32,
            });
        }
    }
    let from_b = crossing_id.len();
    let from_a: usize = a_traces.iter().map(|t| t.crossed.len()).sum();
    for (e, t) in a_traces.iter().enumerate() {
        for &f in &t.crossed {
            if !crossing_id.contains_key(&(e as u32, f)) {
                return Err(OverlayError::Inconsistent {
                    from_b,
                    from_a,
                    detail: format!("A's edge {e} crosses B's edge {f} only when traced from A"),
                });
            }
        }
    }
    if from_a != from_b {
        return Err(OverlayError::Inconsistent {
            from_b,
            from_a,
            detail: "the counts differ".into(),
        });
    }
    // The M points along every edge of each side, end to end.
    let chain = |edges: &[[u32; 2]], traces: &[Trace], end_id: &dyn Fn(u32) -> u32, is_a: bool| {
        edges
            .iter()
            .zip(traces)
            .enumerate()
            .map(|(e, (&[u, v], t))| {
                let mut points = Vec::with_capacity(t.crossed.len() + 2);
                points.push(end_id(u));
                for &f in &t.crossed {
                    let pair = if is_a { (e as u32, f) } else { (f, e as u32) };
                    points.push(crossing_id[&pair]);
                }
                points.push(end_id(v));
                points
            })
            .collect::<Vec<Vec<u32>>>()
    };
    let a_chain = chain(&a.edges, a_traces, &|v| v, true);
    let b_chain = chain(&b.edges, b_traces, &|v| b_vertex_id[v as usize], false);

    // Counter-clockwise neighbours of every M vertex, each with the A and B
    // triangles left of the outgoing edge.
    let mut around: Vec<Vec<(u32, [u32; 2])>> = vec![Vec::new(); vertices.len()];
    // A vertex's edges in A's order, with B's edges placed into its wedges.
    for v in 0..a.points.len() as u32 {
        let mut list = Vec::new();
        for (t, k) in a.star(v) {
            let e = a.edge_of[t as usize][k] as usize;
            let forward = a.edges[e][0] == v;
            let chain = &a_chain[e];
            let next = if forward {
                chain[1]
            } else {
                chain[chain.len() - 2]
            };
            let trace = &a_traces[e];
            let b_left = b_left_of_a_piece(b, trace, forward, v, a_to_b);
            list.push((next, [t, b_left]));
            if let Some(w) = a_to_b[v as usize] {
                // B's edges at w leaving through this wedge t, in B's order.
                let mut inserted: Vec<(u32, [u32; 2], Vec3)> = Vec::new();
                for (s, j) in b.star(w) {
                    let f = b.edge_of[s as usize][j] as usize;
                    let trace = &b_traces[f];
                    if trace.shared.is_some() {
                        continue;
                    }
                    let outward = b.edges[f][0] == w;
                    let wedge = if outward {
                        trace.pieces.first()
                    } else {
                        trace.pieces.last()
                    };
                    if wedge != Some(&t) {
                        continue;
                    }
                    let chain = &b_chain[f];
                    let next = if outward {
                        chain[1]
                    } else {
                        chain[chain.len() - 2]
                    };
                    let other = b.triangles[s as usize][(j + 1) % 3];
                    inserted.push((next, [t, s], b.point(other)));
                }
                let centre = a.point(v);
                inserted.sort_by(|x, y| {
                    if perturbed_sign(centre, x.2, y.2) > 0 {
                        std::cmp::Ordering::Less
                    } else {
                        std::cmp::Ordering::Greater
                    }
                });
                list.extend(inserted.into_iter().map(|(n, l, _)| (n, l)));
            }
        }
        around[v as usize] = list;
    }
    // B's unmerged vertices: B's order.
    for (j, &id) in b_vertex_id.iter().enumerate() {
        if b_to_a[j].is_some() {
            continue;
        }
        let mut list = Vec::new();
        for (s, k) in b.star(j as u32) {
            let f = b.edge_of[s as usize][k] as usize;
            let forward = b.edges[f][0] == j as u32;
            let chain = &b_chain[f];
            let next = if forward {
                chain[1]
            } else {
                chain[chain.len() - 2]
            };
            let trace = &b_traces[f];
            let a_left = if forward {
                trace.pieces[0]
            } else {
                *trace.pieces.last().expect("a trace has a piece")
            };
            list.push((next, [a_left, s]));
        }
        around[id as usize] = list;
    }
    // Crossings: along A forward, then B to the left, A backward, B right.
    for (e, t) in b_traces.iter().enumerate() {
        let c1 = b.edges[e][1];
        for (i, &f) in t.crossed.iter().enumerate() {
            let id = crossing_id[&(f, e as u32)];
            let [a0, a1] = a.edges[f as usize];
            let a_trace = &a_traces[f as usize];
            let position = a_trace
                .crossed
                .iter()
                .position(|&g| g == e as u32)
                .expect("checked above");
            let a_chain = &a_chain[f as usize];
            let b_chain = &b_chain[e];
            let (a_next, a_previous) = (a_chain[position + 2], a_chain[position]);
            let (b_next, b_previous) = (b_chain[i + 2], b_chain[i]);
            // The A triangles left and right of a0→a1, and B's of c0→c1.
            let (a_left, a_right) = left_right(a, f);
            let (b_left, b_right) = left_right(b, e as u32);
            // A pieces before and after the crossing lie in B triangles.
            let (b_before, b_after) = (a_trace.pieces[position], a_trace.pieces[position + 1]);
            let (a_before, a_after) = (t.pieces[i], t.pieces[i + 1]);
            let c1_left = perturbed_sign(a.point(a0), a.point(a1), b.point(c1)) > 0;
            let forward_a = (a_next, [a_left, b_after]);
            let backward_a = (a_previous, [a_right, b_before]);
            let forward_b = (b_next, [a_after, b_left]);
            let backward_b = (b_previous, [a_before, b_right]);
            let list = if c1_left {
                vec![forward_a, forward_b, backward_a, backward_b]
            } else {
                vec![forward_a, backward_b, backward_a, forward_b]
            };
            around[id as usize] = list;
        }
    }
    // Faces by next-pointers: after x→y comes y→z, z the neighbour of y
    // just before x counter-clockwise.
    let offsets: Vec<usize> = std::iter::once(0)
        .chain(around.iter().scan(0, |s, l| {
            *s += l.len();
            Some(*s)
        }))
        .collect();
    let mut used = vec![false; offsets[vertices.len()]];
    let mut face_offsets = vec![0u32];
    let mut face_vertices = Vec::new();
    let mut face_triangles = Vec::new();
    for x in 0..vertices.len() {
        for i in 0..around[x].len() {
            if used[offsets[x] + i] {
                continue;
            }
            let label = around[x][i].1;
            let (mut from, mut slot) = (x, i);
            loop {
                used[offsets[from] + slot] = true;
                face_vertices.push(from as u32);
                let to = around[from][slot].0 as usize;
                let back = around[to]
                    .iter()
                    .position(|&(n, _)| n as usize == from)
                    .expect("M's adjacency is symmetric");
                let degree = around[to].len();
                let next = (back + degree - 1) % degree;
                from = to;
                slot = next;
                if from == x && slot == i {
                    break;
                }
            }
            face_offsets.push(face_vertices.len() as u32);
            face_triangles.push(label);
        }
    }
    let shared_edges = b_traces.iter().filter(|t| t.shared.is_some()).count();
    Ok(Overlay {
        vertices,
        face_offsets,
        face_vertices,
        face_triangles,
        a_edges: a.edges.clone(),
        b_edges: b.edges.clone(),
        a_edge_triangles: a.edge_triangles.clone(),
        b_edge_triangles: b.edge_triangles.clone(),
        crossings: from_b,
        merged_vertices: b_to_a.iter().filter(|m| m.is_some()).count(),
        shared_edges,
        a_points: a.points.clone(),
        b_points: b.points.clone(),
    })
}

/// The triangles left and right of `side`'s edge `e` (from its first end
/// to its second).
fn left_right(side: &Side, e: u32) -> (u32, u32) {
    let [left, right] = side.edge_triangles[e as usize];
    (left, right)
}

/// The B triangle that the first piece of A's edge (leaving `v`, forward or
/// backward along the edge) lies in, or for a shared edge the B triangle
/// left of it.
fn b_left_of_a_piece(
    b: &Side,
    trace: &Trace,
    forward: bool,
    v: u32,
    a_to_b: &[Option<u32>],
) -> u32 {
    if let Some(f) = trace.shared {
        let w = a_to_b[v as usize].expect("a shared edge has merged ends");
        let (left, right) = left_right(b, f);
        return if b.edges[f as usize][0] == w {
            left
        } else {
            right
        };
    }
    if forward {
        trace.pieces[0]
    } else {
        *trace.pieces.last().expect("a trace has a piece")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// det[a, b, c] of integer points in exact integer arithmetic.
    fn integer_determinant(a: [i64; 3], b: [i64; 3], c: [i64; 3]) -> i128 {
        let [a, b, c] = [a, b, c].map(|p| p.map(i128::from));
        a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
            + a[2] * (b[0] * c[1] - b[1] * c[0])
    }

    #[test]
    fn exact_determinants_are_the_exact_value_where_floating_point_cancels() {
        // Nearly coplanar with the origin: c = a + b + a small offset, with
        // coordinates near 2^24 so that the products are not exact floats.
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state % (1 << 24)) as i64 + (1 << 24)
        };
        let mut wrong_in_floating_point = 0;
        for _ in 0..200 {
            let a = [next(), next(), next()];
            let b = [next(), next(), next()];
            let offset = [(next() % 3) - 1, (next() % 3) - 1, (next() % 3) - 1];
            let c = [0, 1, 2].map(|k| a[k] + b[k] + offset[k]);
            let exact = integer_determinant(a, b, c) as f64;
            let float = |p: [i64; 3]| p.map(|x| x as f64);
            let (x, y, z) = (float(a), float(b), float(c));
            assert_eq!(exact_determinant(x, y, z), exact);
            assert_eq!(accurate_determinants([[x, y, z]])[0], exact);
            let naive = dot(x, crate::geometry::vector::cross(y, z));
            wrong_in_floating_point += (naive != exact) as usize;
        }
        // The test would not see a difference if the plain products were exact.
        assert!(wrong_in_floating_point > 100, "{wrong_in_floating_point}");
    }
}
