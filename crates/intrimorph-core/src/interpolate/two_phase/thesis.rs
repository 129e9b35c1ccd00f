//! The thesis form (Eqs. 5.3, 5.4, 6.2, 6.5, 6.6): its steps, built from
//! the propagation into streams, its ring sizes, and its evaluation in
//! blocks of faces and levels of vertices, in lanes `L` (the kernels are in
//! [`super::kernels`]).

use super::super::propagation::Propagation;
use super::kernels::{
    coordinates, set_coordinates, thesis_face_average, thesis_face_lanes, vertex_alone,
    vertex_steps_into, ThesisAngles,
};
use super::layout::{
    ready_vertices, signed_corner, FaceLayout, FacePair, Lags, Schedule, StreamKeys,
    ThesisFaceSteps, ThesisVertexSteps, VertexPair, FLAG, LANE_PADDING,
};
use super::{Scratch, TwoPhasePlan};
use crate::geometry::lanes::{self, Lanes};
use crate::geometry::rotation::rotate;
use crate::geometry::vector::{add, cross, normalize, scale, Vec3};
use crate::mesh::{Connectivity, HalfedgeId};
use crate::parameters::{KeyParameters, Scale};

impl TwoPhasePlan {
    /// Thesis form, both phases (phase 2 when `vertices` holds the steps
    /// and the output, positions by vertex id); normals into `normals_out`
    /// by face id when given. In eight-lane vectors where the CPU has them.
    pub(super) fn thesis(
        &self,
        t: f64,
        faces: &ThesisFaceSteps,
        vertices: Option<(&ThesisVertexSteps, &mut [Vec3])>,
        normals_out: Option<&mut [Vec3]>,
        scratch: &mut Scratch,
    ) {
        #[cfg(target_arch = "x86_64")]
        if scratch.wide && lanes::wide_lanes_available() {
            #[target_feature(enable = "avx512f,avx512vl,avx512dq,fma")]
            fn wide(
                plan: &TwoPhasePlan,
                t: f64,
                faces: &ThesisFaceSteps,
                vertices: Option<(&ThesisVertexSteps, &mut [Vec3])>,
                normals_out: Option<&mut [Vec3]>,
                scratch: &mut Scratch,
            ) {
                plan.thesis_in::<lanes::Wide>(t, faces, vertices, normals_out, scratch);
            }
            // SAFETY: the CPU has the features, checked just above.
            unsafe { wide(self, t, faces, vertices, normals_out, scratch) };
            return;
        }
        self.thesis_in::<f64>(t, faces, vertices, normals_out, scratch);
    }
    /// [`TwoPhasePlan::thesis`] with the face steps in lanes `L`.
    #[inline(always)]
    pub(super) fn thesis_in<L: Lanes>(
        &self,
        t: f64,
        faces: &ThesisFaceSteps,
        mut vertices: Option<(&ThesisVertexSteps, &mut [Vec3])>,
        mut normals_out: Option<&mut [Vec3]>,
        scratch: &mut Scratch,
    ) {
        let layout = &faces.layout;
        let rings = layout.rings();
        let (axis, angle) = self.motion.at(t);
        let n0 = rotate(axis, angle, self.first_frame[0]);
        let e01 = rotate(axis, angle, self.first_frame[1]);
        let tangent01 = cross(n0, e01);
        let normals = &mut scratch.normal_coordinates;
        set_coordinates(normals, 0, n0);
        set_coordinates(
            normals,
            1 & rings.face,
            rotate(tangent01, self.start_bend.get(0, t), n0),
        );
        // Reference edges: h01 in f0 and its twin in f1.
        set_coordinates(&mut scratch.directions, 0, tangent01);
        set_coordinates(
            &mut scratch.directions,
            1 & rings.face,
            scale(tangent01, -1.0),
        );
        if let Some((v, out)) = &mut vertices {
            let seeds = &v.schedule.element;
            out[seeds[0] as usize] = [0.0; 3];
            out[seeds[1] as usize] = scale(normalize(tangent01), self.start_length.get(0, t));
        }
        let seeds = layout.schedule.seeds();
        let mut next_level = 0;
        let mut window = usize::MAX;
        for (block_index, block) in layout.blocks().enumerate() {
            scratch.window_trig(layout, &block, t, &mut window);
            let Scratch {
                normal_coordinates: normals,
                directions,
                corner_cos,
                corner_sin,
                cos,
                sin,
                steps,
                vertex_steps,
                closure,
                ..
            } = &mut *scratch;
            let angles = ThesisAngles {
                block: &block,
                rings,
                t,
                corner_cos,
                corner_sin,
                bend_cos: &cos[1],
                bend_sin: &sin[1],
            };
            let mut i = block.steps.start;
            while i + L::WIDTH <= block.steps.end {
                // SAFETY: steps i..i + WIDTH are in the block (so in every
                // stream, and in the window's buffers), ring indices masked.
                unsafe { thesis_face_lanes::<L>(faces, &angles, i, normals, directions, steps) };
                i += L::WIDTH;
            }
            for i in i..block.steps.end {
                // SAFETY: as above, one step.
                unsafe { thesis_face_lanes::<f64>(faces, &angles, i, normals, directions, steps) };
            }
            let base = block.window_steps.start;
            let mut slot = block.faces.start.max(seeds);
            while slot + L::WIDTH <= block.faces.end {
                // SAFETY: the slots are computed faces of the block.
                unsafe {
                    thesis_face_average::<L>(layout, &block, slot, steps, normals, directions)
                };
                slot += L::WIDTH;
            }
            for slot in slot..block.faces.end {
                // SAFETY: as above, one face.
                unsafe {
                    thesis_face_average::<f64>(layout, &block, slot, steps, normals, directions)
                };
            }
            if normals_out.is_some() || closure.is_some() {
                for slot in block.faces.clone() {
                    let n = coordinates(normals, slot & rings.face);
                    if let (Some(acc), true) = (&mut *closure, slot >= seeds) {
                        for i in layout.schedule.steps(slot - seeds) {
                            acc.add_normal(steps.candidate(i - base), n);
                        }
                    }
                    if let Some(out) = &mut normals_out {
                        out[layout.schedule.element[slot] as usize] = n;
                    }
                }
            }
            let Some((vertices, out)) = &mut vertices else {
                continue;
            };
            let placed = vertices.placed[block_index] as usize;
            while next_level + 1 < vertices.levels.len()
                && (vertices.levels[next_level] as usize) < placed
            {
                let members =
                    vertices.levels[next_level] as usize..vertices.levels[next_level + 1] as usize;
                next_level += 1;
                let offsets = &vertices.schedule.offsets;
                let first = offsets[members.start] as usize;
                let positions = out.as_ptr().cast::<f64>();
                let end = offsets[members.end] as usize;
                if members.len() == 1 && end - first <= L::WIDTH && closure.is_none() {
                    // One vertex whose steps fit in one set of lanes (on a
                    // regular mesh every vertex depends on the one before it,
                    // so this is most of them), in half-width lanes where its
                    // steps fit (fewer elements gathered).
                    let steps = first..end;
                    let angles = &angles;
                    // SAFETY: the vertex's steps are at most WIDTH (checked
                    // just above) and the streams hold LANE_PADDING ≥ WIDTH
                    // entries past the last step, so every lane reads a valid
                    // entry; `positions` is the whole output, read only.
                    let v = unsafe {
                        if end - first <= <L::Half as Lanes>::WIDTH {
                            vertex_alone::<L::Half>(vertices, angles, steps, normals, positions)
                        } else {
                            vertex_alone::<L>(vertices, angles, steps, normals, positions)
                        }
                    };
                    out[vertices.schedule.element[2 + members.start] as usize] = v;
                    continue;
                }
                let mut i = first;
                while i < end {
                    // SAFETY: the streams hold LANE_PADDING entries past the
                    // last step, the results as many past the most steps of
                    // a level; indices are vertices' coordinates and ring
                    // slots; the positions are not written meanwhile.
                    unsafe {
                        let (angles, results) = (&angles, &mut *vertex_steps);
                        vertex_steps_into::<L>(
                            vertices, angles, i, first, normals, positions, results,
                        );
                    }
                    i += L::WIDTH;
                }
                for k in members {
                    let local = offsets[k] as usize - first..offsets[k + 1] as usize - first;
                    let mut sum = [0.0; 3];
                    let mut total_weight = 0.0;
                    for j in local.clone() {
                        let w = vertex_steps.weight[j];
                        sum = add(sum, scale(vertex_steps.candidate(j), w));
                        total_weight += w;
                    }
                    let v = scale(sum, 1.0 / total_weight);
                    out[vertices.schedule.element[2 + k] as usize] = v;
                    if let Some(acc) = closure {
                        for j in local {
                            acc.add_vertex(vertex_steps.candidate(j), v);
                        }
                    }
                }
            }
        }
    }
}

/// The thesis form's face steps, the slot of every face and of every corner.
pub(super) fn thesis_face_steps(
    c: &Connectivity,
    p: &KeyParameters,
    start: HalfedgeId,
    propagation: &Propagation<FacePair>,
    levels: &[u64],
) -> (ThesisFaceSteps, Vec<u32>, Vec<u32>) {
    let seeds = [c.face(start).0, c.face(c.twin(start)).0];
    let (layout, slot, corner_slot) =
        FaceLayout::new(c, p, &seeds, propagation, levels, false, |key, h| {
            key.interior_angle[h]
        });
    // Each face's reference edge: the one it is reached through (for the
    // seeds, the start edge).
    let mut reference = vec![u32::MAX; c.face_count()];
    reference[seeds[0] as usize] = start.0;
    reference[seeds[1] as usize] = c.twin(start).0;
    for (k, &a) in propagation.order.iter().enumerate() {
        let first = &propagation.pairs[propagation.offsets[k] as usize];
        reference[a as usize] = c.twin(HalfedgeId(first.halfedge_ba)).0;
    }
    let n = propagation.pairs.len();
    let mut steps = ThesisFaceSteps {
        layout,
        b: Vec::with_capacity(n),
        c: Vec::with_capacity(n),
        corner: Vec::with_capacity(n),
        ..ThesisFaceSteps::default()
    };
    let (mut bend, mut bend_bc, mut guard_turn) = (
        StreamKeys::new(p, n),
        StreamKeys::new(p, n),
        StreamKeys::new(p, n),
    );
    for pair in &propagation.pairs {
        steps.b.push(slot[pair.b as usize]);
        steps.c.push(slot[pair.c as usize]);
        let corner = signed_corner(&corner_slot, pair.corner, pair.sign);
        steps.corner.push(corner);
        let (ba, bc) = (pair.edge_ba as usize, pair.edge_bc as usize);
        bend.push(p, |key| key.dihedral_angle[ba]);
        bend_bc.push(p, |key| key.dihedral_angle[bc]);
        let (to, from) = (
            pair.halfedge_bc as usize,
            reference[pair.b as usize] as usize,
        );
        guard_turn.push(p, |key| key.turning_angle[to] - key.turning_angle[from]);
    }
    steps.layout.bend = bend.angles(p);
    steps.bend_bc = bend_bc.angles(p);
    steps.guard_turn = guard_turn.path(p, Scale::Limited);
    steps.layout.size_blocks();
    (steps, slot, corner_slot)
}

/// Per computed vertex (by position in the order), the block of faces
/// after which it is placed. Vertices go in windows of whole batches (a
/// batch: those whose faces are all done by the end of one block, in order)
/// of at least [`VERTEX_WINDOW`] vertices, each window after its last
/// batch's block: a window is then ordered by level, and on a regular mesh
/// each vertex of a wave of the breadth-first order depends on the one just
/// before it, so a level holds about one vertex of each wave in the window.
pub(super) fn thesis_vertex_batches(
    layout: &FaceLayout,
    propagation: &Propagation<VertexPair>,
    face_slot: &[u32],
) -> Vec<u32> {
    let ready: Vec<u32> = propagation
        .offsets
        .windows(2)
        .map(|range| {
            let pairs = &propagation.pairs[range[0] as usize..range[1] as usize];
            let last = pairs.iter().map(|p| face_slot[p.face as usize]).max();
            last.unwrap_or(0) + 1
        })
        .collect();
    let mut batch = vec![0u32; ready.len()];
    let (mut next, mut window_start) = (0, 0);
    let blocks = layout.block_starts.len() - 1;
    for (index, block) in layout.blocks().enumerate() {
        ready_vertices(&ready, &mut next, block.faces.end);
        if next - window_start >= VERTEX_WINDOW || index + 1 == blocks {
            batch[window_start..next].fill(index as u32);
            window_start = next;
        }
    }
    batch
}

/// Vertices per window of the level ordering at least (see
/// [`thesis_vertex_batches`]).
pub(super) const VERTEX_WINDOW: usize = 1024;

/// The thesis form's vertex steps from the propagation ordered by level
/// within windows (`levels`: per position, window and level, ascending; a
/// window is numbered by the block after which it is placed).
pub(super) fn thesis_vertex_steps(
    p: &KeyParameters,
    seeds: &[u32],
    propagation: &Propagation<VertexPair>,
    levels: &[u64],
    blocks: usize,
    face_slot: &[u32],
    corner_slot: &[u32],
) -> ThesisVertexSteps {
    let (schedule, _) = Schedule::new(seeds, propagation);
    let n = propagation.pairs.len() + LANE_PADDING;
    let mut steps = ThesisVertexSteps {
        schedule,
        b: Vec::with_capacity(n),
        c: Vec::with_capacity(n),
        face: Vec::with_capacity(n),
        corner: Vec::with_capacity(n),
        placed: vec![0; blocks],
        ..ThesisVertexSteps::default()
    };
    let (mut length_ba, mut length_bc) = (StreamKeys::new(p, n), StreamKeys::new(p, n));
    for pair in &propagation.pairs {
        steps.b.push(lanes::interleaved_offset(pair.b));
        steps.c.push(lanes::interleaved_offset(pair.c));
        steps.face.push(face_slot[pair.face as usize]);
        let corner = signed_corner(corner_slot, pair.corner, pair.sign);
        steps.corner.push(corner);
        let (ba, bc) = (pair.edge_ba as usize, pair.edge_bc as usize);
        length_ba.push(p, |key| key.edge_length[ba]);
        length_bc.push(p, |key| key.edge_length[bc]);
    }
    for _ in 0..LANE_PADDING {
        steps.b.push(0);
        steps.c.push(0);
        steps.face.push(0);
        steps.corner.push(0);
        length_ba.push_constant(1.0);
        length_bc.push_constant(1.0);
    }
    steps.length_ba = length_ba.path(p, Scale::Logarithmic);
    steps.length_bc = length_bc.path(p, Scale::Logarithmic);
    for (k, &group) in levels.iter().enumerate() {
        if k == 0 || group != levels[k - 1] {
            steps.levels.push(k as u32);
        }
        // Every block from this vertex's window's on has it placed.
        steps.placed[(group >> 32) as usize] = k as u32 + 1;
    }
    steps.levels.push(levels.len() as u32);
    for b in 1..blocks {
        steps.placed[b] = steps.placed[b].max(steps.placed[b - 1]);
    }
    steps.level_steps = steps
        .levels
        .windows(2)
        .map(|w| {
            steps.schedule.first_step(2 + w[1] as usize)
                - steps.schedule.first_step(2 + w[0] as usize)
        })
        .max()
        .unwrap_or(0);
    steps
}

/// The thesis form's rings: a face step reads the normals of b and c (and
/// b's reference direction) before its own are written, and b's corner,
/// whose cosine and sine were written with b's block; a vertex reads its
/// face's normal and corner when it is placed.
pub(super) fn size_thesis_rings(faces: &mut ThesisFaceSteps, vertices: Option<&ThesisVertexSteps>) {
    let layout = &faces.layout;
    let mut lags = Lags::default();
    let seeds = layout.schedule.seeds();
    for block in layout.blocks() {
        let written = block.window_corners.end;
        for slot in block.faces.start.max(seeds)..block.faces.end {
            for i in layout.schedule.steps(slot - seeds) {
                lags.face(slot + 1, faces.b[i]);
                lags.face(slot + 1, faces.c[i]);
                lags.corner(written, faces.corner[i] & !FLAG);
            }
        }
    }
    if let Some(v) = vertices {
        lags.face(1, 0); // v1 from f0's normal, before any block
        let mut first = 0;
        for (index, block) in layout.blocks().enumerate() {
            let placed = v.placed[index] as usize;
            // Normals are written block by block, corners a window at a time.
            let after = block.faces.end;
            for i in v.schedule.first_step(2 + first)..v.schedule.first_step(2 + placed) {
                lags.face(after, v.face[i]);
                lags.corner(block.window_corners.end, v.corner[i] & !FLAG);
            }
            first = placed;
        }
    }
    // A window's corners are written into the ring at once.
    lags.corner = lags.corner.max(layout.window_corners);
    lags.size(&mut faces.layout);
}
