//! Interpolation under a general correspondence (thesis ch. 6.5–6.6,
//! docs/design.md §4.5): the super-graph M carries the node values of A (M_A) and
//! of B (M_B). Faces of M may collapse on one side (to an edge or a vertex),
//! where their normals are undefined; they are approximated from the other
//! side (§6.5.2): the neighbour's frame on the other side, carried to this
//! side by the rotation between the neighbour's two frames, turns the other
//! side's normal of the collapsed face into this side's; a face collapsed on
//! both sides takes its neighbours' (docs/design.md §4.5). Every value so
//! made is intrinsic (it turns with the shape), so the criteria hold, and at
//! t = 0 and 1 the plans return M_A and M_B themselves. A dihedral angle about an
//! edge that collapses to a point is taken from the other side.
//!
//! Interior angles at a corner whose edge collapses to a point are undefined
//! too: the face's angle sum `(n − 2)π` less its defined angles is shared
//! among them in proportion to the other side's angles there, so every face
//! keeps its angle sum (a corner of a face flattened onto a segment is 0 or
//! π, by the direction of its edges). With these, `two-phase` and
//! `two-phase-frames` run unchanged; their start edge is one that is defined
//! on both sides.
//!
//! Supported: `linear`, `two-phase`, `two-phase-frames`, and `intrinsic`
//! (with refinement) on triangle super-graphs — `intrinsic` shapes triangles
//! from their lerped lengths, so it needs nothing from a collapsed side.

use super::{
    Interpolator, IntrinsicPlan, LinearPlan, Method, MorphPair, PlanOptions, TwoPhaseForm,
    TwoPhasePlan, COLLAPSED,
};
use crate::correspondence::{Correspondence, Side};
use crate::geometry::rotation::{apply, apply_transpose};
use crate::geometry::vector::{add, cross, dot, norm, normalize, scale, sub, Vec3};
use crate::geometry::{halfedge_vector, interior_angles, newell_vector};
use crate::mesh::{Connectivity, EdgeId, FaceId, HalfedgeId, Mesh, MeshError};
use crate::parameters::MorphSequence;
use std::sync::Arc;

/// Plans `method` between M_A and M_B; returns the plan and the pair it was
/// made for (the references of its metrics).
pub fn plan_general(
    method: Method,
    correspondence: &Correspondence,
    a: &Mesh,
    b: &Mesh,
    options: PlanOptions,
) -> Result<(Box<dyn Interpolator>, MorphPair), MeshError> {
    let not_yet = |reason: &str| MeshError::MethodNotApplicable {
        method: method.name(),
        reason: format!("under a general correspondence {reason}"),
    };
    match method {
        Method::Linear | Method::Intrinsic | Method::TwoPhase | Method::TwoPhaseFrames => {}
        _ => {
            return Err(not_yet(
                "only linear, two-phase, two-phase-frames and intrinsic are available",
            ))
        }
    }
    let m = correspondence.super_graph().clone();
    if method == Method::Intrinsic
        && (0..m.face_count()).any(|f| m.face_degree(FaceId::new(f)) != 3)
    {
        return Err(not_yet(
            "intrinsic needs a triangle super-graph (triangulate M)",
        ));
    }
    let pair = general_pair(correspondence, a, b)?;
    let plan: Box<dyn Interpolator> = match method {
        Method::Linear => Box::new(LinearPlan::new(&pair)),
        Method::TwoPhase => Box::new(TwoPhasePlan::new(&pair, TwoPhaseForm::Thesis)),
        Method::TwoPhaseFrames => Box::new(TwoPhasePlan::new(&pair, TwoPhaseForm::Frames)),
        _ => IntrinsicPlan::new(&pair, options.refine, options.volume)
            .finished(&MorphSequence::of_pair(&pair), &options),
    };
    Ok((plan, pair))
}

/// M_A and M_B as a pair on the super-graph's connectivity, with the
/// normals and dihedral angles of collapsed faces approximated.
fn general_pair(
    correspondence: &Correspondence,
    a: &Mesh,
    b: &Mesh,
) -> Result<MorphPair, MeshError> {
    let m = correspondence.super_graph().clone();
    let xa = correspondence.positions(Side::A, a);
    let xb = correspondence.positions(Side::B, b);
    let (ma, mb) = approximated_pair(&m, xa, xb);
    MorphPair::new(Arc::new(ma), Arc::new(mb))
}

/// One side's face normals, with collapsed faces marked.
fn normals(c: &Connectivity, x: &[Vec3]) -> (Vec<Vec3>, Vec<bool>) {
    let lengths: f64 = (0..c.edge_count())
        .map(|e| {
            let (u, v) = c.edge_vertices(EdgeId::new(e));
            norm(sub(x[v.index()], x[u.index()]))
        })
        .sum();
    let scale2 = (lengths / c.edge_count().max(1) as f64).powi(2);
    let mut collapsed = vec![false; c.face_count()];
    let normals = (0..c.face_count())
        .map(|f| {
            let n = newell_vector(c, x, FaceId::new(f));
            // |newell| is twice the area.
            collapsed[f] = 0.5 * norm(n) <= COLLAPSED * scale2;
            if collapsed[f] {
                [0.0; 3]
            } else {
                normalize(n)
            }
        })
        .collect();
    (normals, collapsed)
}

/// The orthonormal frame of face `f` on one side: its normal and the
/// direction of its first half-edge that is not collapsed on either side.
fn frame(c: &Connectivity, x: &[Vec3], other: &[Vec3], n: Vec3, f: usize) -> Option<[Vec3; 3]> {
    for h in c.face_range(FaceId::new(f)) {
        let h = HalfedgeId::new(h);
        let along = |p: &[Vec3]| sub(p[c.target(h).index()], p[c.origin(h).index()]);
        let (d, e) = (along(x), along(other));
        if norm(d) > 0.0 && norm(e) > 0.0 {
            let u = normalize(sub(d, scale(n, dot(d, n))));
            if norm(u) > 0.0 {
                return Some([n, u, cross(n, u)]);
            }
        }
    }
    None
}

/// Both sides with collapsed faces' normals (and the dihedral angles at
/// them) approximated from the other side.
fn approximated_pair(c: &Arc<Connectivity>, xa: Vec<Vec3>, xb: Vec<Vec3>) -> (Mesh, Mesh) {
    let (mut na, ca) = normals(c, &xa);
    let (mut nb, cb) = normals(c, &xb);
    // A face collapsed on both sides has no side to take its normal from:
    // it gets its neighbours' below (spread_normals), as a face out of the
    // other side's reach does.
    // Alternately: a face collapsed on A next only to faces collapsed on B
    // gets its normal once B's are filled.
    let (mut ka, mut kb): (Vec<bool>, Vec<bool>) = (
        ca.iter().map(|&k| !k).collect(),
        cb.iter().map(|&k| !k).collect(),
    );
    loop {
        let on_a = approximate(c, (&xa, &mut na, &mut ka), (&xb, &nb, &kb));
        let on_b = approximate(c, (&xb, &mut nb, &mut kb), (&xa, &na, &ka));
        if !on_a && !on_b {
            break;
        }
    }
    // Faces out of reach of the other side's help (every neighbour
    // collapsed on one side or the other): the mean of their neighbours'.
    spread_normals(c, &xa, &mut na, &mut ka);
    spread_normals(c, &xb, &mut nb, &mut kb);
    let bends = |x: &[Vec3], n: &[Vec3], other: (&[Vec3], &[Vec3])| -> Vec<f64> {
        (0..c.edge_count())
            .map(|e| {
                let h = c.edge_halfedge(EdgeId::new(e));
                let tangent = sub(x[c.target(h).index()], x[c.origin(h).index()]);
                let (x, n) = if norm(tangent) > 0.0 { (x, n) } else { other };
                crate::geometry::dihedral_angle(c, x, n, h)
            })
            .collect()
    };
    let (ba, bb) = (bends(&xa, &na, (&xb, &nb)), bends(&xb, &nb, (&xa, &na)));
    let corners_a = Corners::measure(c, &xa, &na, &ca);
    let corners_b = Corners::measure(c, &xb, &nb, &cb);
    let (aa, ab) = (
        corners_a.completed(c, &corners_b),
        corners_b.completed(c, &corners_a),
    );
    (
        Mesh::collapsed(c.clone(), xa, na, ba, aa),
        Mesh::collapsed(c.clone(), xb, nb, bb, ab),
    )
}

/// One side's interior angles (by corner half-edge), with the corners
/// whose edges collapse to a point marked undefined.
struct Corners {
    angle: Vec<f64>,
    undefined: Vec<bool>,
}

impl Corners {
    fn measure(c: &Connectivity, x: &[Vec3], normals: &[Vec3], collapsed: &[bool]) -> Corners {
        let mut angle = vec![0.0; c.halfedge_count()];
        interior_angles(c, x, normals, &mut angle);
        let lengths: Vec<f64> = (0..c.halfedge_count())
            .map(|h| norm(halfedge_vector(c, x, HalfedgeId::new(h))))
            .collect();
        let tiny = COLLAPSED * lengths.iter().sum::<f64>() / lengths.len().max(1) as f64;
        let mut undefined = vec![false; c.halfedge_count()];
        for h in 0..c.halfedge_count() {
            let corner = HalfedgeId::new(h);
            let previous = c.prev(corner);
            undefined[h] = lengths[h] <= tiny || lengths[previous.index()] <= tiny;
            if collapsed[c.face(corner).index()] && !undefined[h] {
                // Flattened onto a segment: the edges point the same way (0) or apart (π).
                let along = dot(
                    halfedge_vector(c, x, corner),
                    halfedge_vector(c, x, previous),
                );
                angle[h] = if along > 0.0 {
                    std::f64::consts::PI
                } else {
                    0.0
                };
            }
        }
        Corners { angle, undefined }
    }

    /// The angles with the undefined ones filled from `other`, keeping
    /// every face's angle sum.
    fn completed(&self, c: &Connectivity, other: &Corners) -> Vec<f64> {
        let mut angle = self.angle.clone();
        for f in 0..c.face_count() {
            let range = c.face_range(FaceId::new(f));
            let missing: Vec<usize> = range.clone().filter(|&h| self.undefined[h]).collect();
            if missing.is_empty() {
                continue;
            }
            let defined: f64 = range
                .clone()
                .filter(|&h| !self.undefined[h])
                .map(|h| self.angle[h])
                .sum();
            let remainder = (range.len() as f64 - 2.0) * std::f64::consts::PI - defined;
            let share = |h: usize| {
                if other.undefined[h] {
                    0.0
                } else {
                    other.angle[h]
                }
            };
            let total: f64 = missing.iter().map(|&h| share(h)).sum();
            for &h in &missing {
                angle[h] = if total > 0.0 {
                    remainder * share(h) / total
                } else {
                    remainder / missing.len() as f64
                };
            }
        }
        angle
    }
}

/// Fills the normals of this side's collapsed faces (thesis §6.5.2) from
/// their neighbours known on both sides, breadth first; says whether it
/// filled any.
fn approximate(
    c: &Connectivity,
    (x, normals, known): (&[Vec3], &mut [Vec3], &mut [bool]),
    (other_x, other_normals, other_known): (&[Vec3], &[Vec3], &[bool]),
) -> bool {
    let mut any = false;
    loop {
        let mut progress = false;
        for f in 0..c.face_count() {
            if known[f] || !other_known[f] {
                continue;
            }
            let mut sum = [0.0; 3];
            for h in c.face_range(FaceId::new(f)) {
                let g = c.face(c.twin(HalfedgeId::new(h))).index();
                if !known[g] || !other_known[g] {
                    continue;
                }
                let here = frame(c, x, other_x, normals[g], g);
                let there = frame(c, other_x, x, other_normals[g], g);
                if let (Some(p), Some(q)) = (here, there) {
                    // R = P Qᵀ takes the other side's frame of g to this one's.
                    let v = other_normals[f];
                    sum = add(sum, apply(&p, apply_transpose(&q, v)));
                }
            }
            if let Some(n) = across_segment(c, x, f, sum) {
                normals[f] = n;
                known[f] = true;
                progress = true;
            }
        }
        if !progress {
            return any;
        }
        any = true;
    }
}

/// `sum`, made perpendicular to the segment face `f` is flattened onto (if
/// it is) and normalised: a face flattened onto a segment bends about it,
/// or the bends on either side of it would not add up to the bend across
/// it. None for a zero vector.
fn across_segment(c: &Connectivity, x: &[Vec3], f: usize, mut sum: Vec3) -> Option<Vec3> {
    let segment = c
        .face_range(FaceId::new(f))
        .map(|h| halfedge_vector(c, x, HalfedgeId::new(h)))
        .fold([0.0; 3], |longest, d| {
            if dot(d, d) > dot(longest, longest) {
                d
            } else {
                longest
            }
        });
    if dot(segment, segment) > 0.0 {
        let d = normalize(segment);
        sum = sub(sum, scale(d, dot(sum, d)));
    }
    (norm(sum) > 0.0).then(|| normalize(sum))
}

/// The normals still unknown: the mean of their known neighbours', until
/// every face has one (a face with none known nearby keeps +z's direction
/// made perpendicular to it: it is a point or a segment on this side, so
/// nothing reads its normal but its own bends).
fn spread_normals(c: &Connectivity, x: &[Vec3], normals: &mut [Vec3], known: &mut [bool]) {
    loop {
        let mut progress = false;
        let mut left = false;
        for f in 0..c.face_count() {
            if known[f] {
                continue;
            }
            let sum = c
                .face_range(FaceId::new(f))
                .map(|h| c.face(c.twin(HalfedgeId::new(h))).index())
                .filter(|&g| known[g])
                .fold([0.0; 3], |sum, g| add(sum, normals[g]));
            match across_segment(c, x, f, sum) {
                Some(n) => {
                    normals[f] = n;
                    known[f] = true;
                    progress = true;
                }
                None => left = true,
            }
        }
        if !left {
            return;
        }
        if !progress {
            for f in 0..c.face_count() {
                if known[f] {
                    continue;
                }
                normals[f] = across_segment(c, x, f, [0.0, 0.0, 1.0])
                    .or_else(|| across_segment(c, x, f, [1.0, 0.0, 0.0]))
                    .expect("one of two axes is off any segment");
                known[f] = true;
            }
            return;
        }
    }
}
