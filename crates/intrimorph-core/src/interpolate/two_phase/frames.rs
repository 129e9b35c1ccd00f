//! The frame form: each face carries an orthonormal frame, crossing an edge
//! is a fixed rotation; its steps, ring sizes and evaluation.

use super::super::propagation::Propagation;
use super::layout::{
    placements, ready_vertices, Block, FaceLayout, FaceLink, FrameFaceSteps, FrameVertexSteps,
    Lags, Rings, Schedule, StreamKeys, VertexLink,
};
use super::{Scratch, TwoPhasePlan};
use crate::geometry::rotation::rotate;
use crate::geometry::vector::{add, cross, dot, normalize_fast, scale, sub, Vec3};
use crate::mesh::{Connectivity, HalfedgeId};
use crate::parameters::{KeyParameters, Scale};

impl TwoPhasePlan {
    /// Frame form, both phases (phase 2 when `vertices` holds the steps and
    /// the output, positions by vertex id); normals into `normals_out` by
    /// face id when given.
    pub(super) fn frames(
        &self,
        t: f64,
        faces: &FrameFaceSteps,
        mut vertices: Option<(&FrameVertexSteps, &mut [Vec3])>,
        mut normals_out: Option<&mut [Vec3]>,
        scratch: &mut Scratch,
    ) {
        let layout = &faces.layout;
        let rings = layout.rings();
        let (axis, angle) = self.motion.at(t);
        let n0 = rotate(axis, angle, self.first_frame[0]);
        let tangent = rotate(axis, angle, self.first_frame[2]);
        let u0 = rotate(n0, -self.start_turn.get(0, t), tangent);
        scratch.normals[0] = n0;
        if let Some((v, out)) = &mut vertices {
            out[v.schedule.element[0] as usize] = [0.0; 3];
        }
        let mut next_vertex = 0;
        let mut window = usize::MAX;
        for block in layout.blocks() {
            scratch.window_trig(layout, &block, t, &mut window);
            let Scratch {
                normals,
                edge_directions,
                cos,
                sin,
                closure,
                ..
            } = &mut *scratch;
            for slot in block.faces.clone() {
                let u = if slot == 0 {
                    u0
                } else {
                    let steps = layout.schedule.steps(slot - 1);
                    let candidate = |i| {
                        frame_face_candidate(
                            faces,
                            &block,
                            rings,
                            i,
                            normals,
                            edge_directions,
                            cos,
                            sin,
                        )
                    };
                    let mut n_sum = [0.0; 3];
                    let mut u_sum = [0.0; 3];
                    for i in steps.clone() {
                        let (na, ua) = candidate(i);
                        n_sum = add(n_sum, na);
                        u_sum = add(u_sum, ua);
                    }
                    let (n, u) = orthonormal_pair(n_sum, u_sum);
                    // The candidates read computed neighbours only (the face
                    // ring keeps them), so they are the same before and after
                    // this face's normal is stored.
                    if let Some(acc) = closure {
                        for i in steps {
                            acc.add_normal(candidate(i).0, n);
                        }
                    }
                    normals[slot & rings.face] = n;
                    u
                };
                let n = normals[slot & rings.face];
                if let Some(out) = &mut normals_out {
                    out[layout.schedule.element[slot] as usize] = n;
                }
                // Each half-edge: u turned about n by its turning angle (the
                // first is u).
                let v = cross(n, u);
                let corners = layout.corners[slot] as usize..layout.corners[slot + 1] as usize;
                edge_directions[corners.start & rings.corner] = u;
                let first = layout.stored(slot) - block.window_corners.start + 1;
                for (j, corner) in (first..).zip(corners.start + 1..corners.end) {
                    edge_directions[corner & rings.corner] =
                        add(scale(u, cos[0][j]), scale(v, sin[0][j]));
                }
            }
            let Some((vertices, out)) = &mut vertices else {
                continue;
            };
            for k in ready_vertices(&vertices.ready, &mut next_vertex, block.faces.end) {
                let candidates =
                    |i| frame_vertex_candidates(vertices, rings, i, t, edge_directions, out);
                let mut sum = [0.0; 3];
                for i in vertices.schedule.steps(k) {
                    let (along, against) = candidates(i);
                    sum = add(sum, add(along, against));
                }
                let v = scale(sum, 0.5 / vertices.schedule.steps(k).len() as f64);
                // The candidates read computed neighbours only: the same
                // before and after this vertex is stored.
                if let Some(acc) = closure {
                    for i in vertices.schedule.steps(k) {
                        let (along, against) = candidates(i);
                        acc.add_vertex(along, v);
                        acc.add_vertex(against, v);
                    }
                }
                out[vertices.schedule.element[1 + k] as usize] = v;
            }
        }
    }
}

/// `n` along `n_sum` and `u` along the part of `u_sum` perpendicular to it,
/// both of unit length. The perpendicular part is taken from the sums as
/// they are (scaled by |n_sum|²), so its length does not wait for `n`.
#[inline(always)]
pub(super) fn orthonormal_pair(n_sum: Vec3, u_sum: Vec3) -> (Vec3, Vec3) {
    let squared = dot(n_sum, n_sum);
    let perpendicular = sub(scale(u_sum, squared), scale(n_sum, dot(u_sum, n_sum)));
    (normalize_fast(n_sum), normalize_fast(perpendicular))
}

/// A face's candidate frame from computed neighbour b (step `i`): the
/// shared edge's direction in b, bent about it by the dihedral angle, and
/// the first half-edge of a placed back by the edge's turning angle in a.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn frame_face_candidate(
    steps: &FrameFaceSteps,
    block: &Block,
    rings: Rings,
    i: usize,
    normals: &[Vec3],
    edge_directions: &[Vec3],
    cos: &[Vec<f64>; 2],
    sin: &[Vec<f64>; 2],
) -> (Vec3, Vec3) {
    let nb = normals[steps.b[i] as usize & rings.face];
    let tangent = edge_directions[steps.corner_b[i] as usize & rings.corner];
    let j = i - block.window_steps.start;
    let (cos_bend, sin_bend) = (cos[1][j], sin[1][j]);
    let turn_a = steps.turn_a[i] as usize;
    let c = if turn_a == 0 {
        0
    } else {
        turn_a - block.window_corners.start
    };
    let (cos_turn, sin_turn) = (cos[0][c], sin[0][c]);
    // N_b turned by the bend about the edge, and a's first half-edge: the
    // edge's reverse turned back by its turning angle in a about N_a, both
    // written out on the orthonormal frame {tangent, w = tangent × N_b, N_b}
    // (w × tangent = N_b, N_b × tangent = −w).
    let w = cross(tangent, nb);
    let na = add(scale(nb, cos_bend), scale(w, sin_bend));
    let ua = add(
        scale(tangent, -cos_turn),
        scale(sub(scale(nb, sin_bend), scale(w, cos_bend)), sin_turn),
    );
    (na, ua)
}

/// A vertex's two candidates from computed neighbour b (link `i`): along
/// the edge's half-edge b → a in one face and back along a → b in the other.
#[inline(always)]
pub(super) fn frame_vertex_candidates(
    steps: &FrameVertexSteps,
    rings: Rings,
    i: usize,
    t: f64,
    edge_directions: &[Vec3],
    positions: &[Vec3],
) -> (Vec3, Vec3) {
    let vb = positions[steps.b[i] as usize];
    let length = steps.length.get(i, t);
    let direction = |corner: u32| edge_directions[corner as usize & rings.corner];
    (
        add(vb, scale(direction(steps.along[i]), length)),
        sub(vb, scale(direction(steps.against[i]), length)),
    )
}

/// The frame form's face steps, and the corner slot of every half-edge.
pub(super) fn frame_face_steps(
    c: &Connectivity,
    p: &KeyParameters,
    seeds: &[u32],
    propagation: &Propagation<FaceLink>,
    levels: &[u64],
) -> (FrameFaceSteps, Vec<u32>) {
    let (layout, slot, corner_slot) =
        FaceLayout::new(c, p, seeds, propagation, levels, true, |key, h| {
            key.turning_angle[h]
        });
    let n = propagation.pairs.len();
    let mut steps = FrameFaceSteps {
        layout,
        b: Vec::with_capacity(n),
        corner_b: Vec::with_capacity(n),
        turn_a: Vec::with_capacity(n),
    };
    let mut bend = StreamKeys::new(p, n);
    for link in &propagation.pairs {
        steps.b.push(slot[link.b as usize]);
        steps.corner_b.push(corner_slot[link.halfedge_b as usize]);
        let a = c.face(HalfedgeId(link.halfedge_a));
        let first = c.face_range(a).start == link.halfedge_a as usize;
        // Entry of ha = its corner slot less the faces up to and with a.
        let entry = corner_slot[link.halfedge_a as usize] - slot[a.index()];
        steps.turn_a.push(if first { 0 } else { entry });
        let e = link.edge as usize;
        bend.push(p, |key| key.dihedral_angle[e]);
    }
    steps.layout.bend = bend.angles(p);
    steps.layout.size_blocks();
    (steps, corner_slot)
}

pub(super) fn frame_vertex_steps(
    p: &KeyParameters,
    seeds: &[u32],
    propagation: &Propagation<VertexLink>,
    faces: &FrameFaceSteps,
    corner_slot: &[u32],
) -> FrameVertexSteps {
    let (schedule, _) = Schedule::new(seeds, propagation);
    let corner_face = faces.layout.corner_faces();
    let n = propagation.pairs.len();
    let mut steps = FrameVertexSteps {
        schedule,
        b: Vec::with_capacity(n),
        along: Vec::with_capacity(n),
        against: Vec::with_capacity(n),
        ready: Vec::with_capacity(propagation.order.len()),
        ..FrameVertexSteps::default()
    };
    let mut length = StreamKeys::new(p, n);
    for link in &propagation.pairs {
        steps.b.push(link.b);
        steps.along.push(corner_slot[link.along as usize]);
        steps.against.push(corner_slot[link.against as usize]);
        let e = link.edge as usize;
        length.push(p, |key| key.edge_length[e]);
    }
    steps.length = length.path(p, Scale::Logarithmic);
    for k in 0..steps.schedule.computed() {
        let last = steps
            .schedule
            .steps(k)
            .flat_map(|i| [steps.along[i], steps.against[i]])
            .map(|corner| corner_face[corner as usize])
            .max();
        steps.ready.push(last.unwrap_or(0) + 1);
    }
    steps
}

/// The frame form's rings: a face step reads b's normal and the shared
/// edge's direction in b; a vertex reads its links' edge directions when it
/// is placed.
pub(super) fn size_frame_rings(faces: &mut FrameFaceSteps, vertices: Option<&FrameVertexSteps>) {
    let layout = &faces.layout;
    let mut lags = Lags::default();
    for slot in 1..layout.face_count() {
        for i in layout.schedule.steps(slot - 1) {
            lags.face(slot + 1, faces.b[i]);
            lags.corner(layout.corners[slot + 1] as usize, faces.corner_b[i]);
        }
    }
    if let Some(v) = vertices {
        for (k, after) in placements(layout, &v.ready).enumerate() {
            let written = layout.corners[after] as usize;
            for i in v.schedule.steps(k) {
                lags.corner(written, v.along[i]);
                lags.corner(written, v.against[i]);
            }
        }
    }
    lags.size(&mut faces.layout);
}
