//! The two-phase plan's topology and layout, the same in both forms: which
//! computed elements each face and vertex is rebuilt from (pairs for the
//! thesis form, links for the frame form), the streams of interpolated
//! parameters, the schedule of the breadth-first order, the face layout in
//! blocks and windows, the ring sizes, each form's steps as they are laid
//! out (built in `thesis.rs` and `frames.rs`), and the start half-edge.

use super::super::propagation::{breadth_first, Propagation};
use crate::geometry::trig;
use crate::mesh::{Connectivity, EdgeId, FaceId, HalfedgeId, VertexId};
use crate::parameters::{IntrinsicParameters, KeyParameters, MorphSequence, ScalarPath, Scale};
use std::ops::Range;

/// Thesis phase 1: face a from the computed pair (c, b) around a vertex.
#[derive(Debug, Clone, Copy)]
pub(super) struct FacePair {
    pub(super) b: u32,
    pub(super) c: u32,
    pub(super) edge_ba: u32,
    pub(super) edge_bc: u32,
    /// The half-edge of b on the edge b–a.
    pub(super) halfedge_ba: u32,
    /// The half-edge of b on the edge b–c.
    pub(super) halfedge_bc: u32,
    /// The corner of b at the shared vertex (its interior angle).
    pub(super) corner: u32,
    /// +1 when c is across the corner's incoming edge and a across its
    /// outgoing edge (θ = π − α), −1 the other way round.
    pub(super) sign: f64,
}

/// Frame form phase 1: face a from computed neighbour b across one edge.
#[derive(Debug, Clone, Copy)]
pub(super) struct FaceLink {
    pub(super) b: u32,
    /// The half-edge of b on the shared edge, and its twin in a.
    pub(super) halfedge_b: u32,
    pub(super) halfedge_a: u32,
    pub(super) edge: u32,
}

/// Thesis phase 2: vertex a from computed vertices c, b consecutive with a
/// around face `face` (Eq. 6.2).
#[derive(Debug, Clone, Copy)]
pub(super) struct VertexPair {
    pub(super) b: u32,
    pub(super) c: u32,
    pub(super) face: u32,
    /// The corner at b in `face`.
    pub(super) corner: u32,
    /// θ̃ = sign · α: −1 when c → b → a runs counter-clockwise.
    pub(super) sign: f64,
    pub(super) edge_ba: u32,
    pub(super) edge_bc: u32,
}

/// Frame form phase 2: vertex a from computed neighbour b, placed along
/// the half-edge b → a in one face of their edge and back along a → b in
/// the other.
#[derive(Debug, Clone, Copy)]
pub(super) struct VertexLink {
    pub(super) b: u32,
    pub(super) along: u32,
    pub(super) against: u32,
    pub(super) edge: u32,
}

// Evaluation walks the faces in their order of computation, in blocks.
// Elements are kept by *slot* (their position in the order) and every step's
// parameters sit in streams in step order, so one frame reads the plan front
// to back. A block's cosines and sines are taken in one vectorised pass into
// buffers that stay in the first-level cache, and after a block the vertices
// are placed that need no later face, while those faces are still in cache
// (the thesis form: a window of at least VERTEX_WINDOW vertices at a time,
// ordered by level, so that a level's steps fill lanes). What later steps read of a face (its normal, its corners' cosines
// and sines or directions) is kept in rings sized in the plan to the longest
// distance between writing and reading: arrays of the whole mesh would be
// written back to memory every frame, and memory traffic was most of a
// frame's time.

/// One interpolated parameter per step: the [`ScalarPath`] of the steps'
/// parameter through the keys, in the steps' order (a pair's is the lerp
/// `a + t · delta`, angles along the wrapped difference).
#[derive(Debug, Clone, Default)]
pub(super) struct Stream {
    pub(super) path: ScalarPath,
}

impl Stream {
    #[inline(always)]
    pub(super) fn get(&self, i: usize, t: f64) -> f64 {
        match self.path.lerp_parts() {
            Some((a, delta)) => a[i] + t * delta[i],
            None => self.path.at(t).value(i),
        }
    }
    /// Cosines and sines of the entries in `range`, into the front of `cos`
    /// and `sin`.
    pub(super) fn cos_sin(&self, range: Range<usize>, t: f64, cos: &mut [f64], sin: &mut [f64]) {
        let n = range.len();
        match self.path.lerp_parts() {
            Some((a, delta)) => trig::cos_sin_lerp(
                &a[range.clone()],
                &delta[range],
                t,
                &mut cos[..n],
                &mut sin[..n],
            ),
            None => {
                let at = self.path.at(t);
                for ((i, c), s) in range.zip(&mut cos[..n]).zip(&mut sin[..n]) {
                    (*s, *c) = at.value(i).sin_cos();
                }
            }
        }
    }
}

/// A [`Stream`] while the plan is built: per key, the parameter of every
/// step so far.
pub(super) struct StreamKeys {
    keys: Vec<Vec<f64>>,
}

impl StreamKeys {
    pub(super) fn new(p: &KeyParameters, capacity: usize) -> StreamKeys {
        StreamKeys {
            keys: p
                .keys
                .iter()
                .map(|_| Vec::with_capacity(capacity))
                .collect(),
        }
    }
    /// The next step's parameter: `value` of each key's parameters.
    pub(super) fn push(&mut self, p: &KeyParameters, value: impl Fn(&IntrinsicParameters) -> f64) {
        for (values, key) in self.keys.iter_mut().zip(&p.keys) {
            values.push(value(key));
        }
    }
    /// The same value in every key (padding).
    pub(super) fn push_constant(&mut self, value: f64) {
        for values in &mut self.keys {
            values.push(value);
        }
    }
    /// The stream of lengths, angles within a face, …, splined on `scale`.
    pub(super) fn path(self, p: &KeyParameters, scale: Scale) -> Stream {
        Stream {
            path: ScalarPath::through(&p.times, &self.keys, scale),
        }
    }
    /// The stream of dihedral angles (unwrapped along the keys).
    pub(super) fn angles(self, p: &KeyParameters) -> Stream {
        let keys: Vec<&[f64]> = self.keys.iter().map(Vec::as_slice).collect();
        Stream {
            path: ScalarPath::through_angles(&p.times, &keys),
        }
    }
}

/// Where the steps of each element of the order are: element `k` of the
/// order (slot `seeds + k`) is computed from steps `offsets[k]..offsets[k+1]`.
#[derive(Debug, Clone, Default)]
pub(super) struct Schedule {
    /// Element id per slot (seeds first).
    pub(super) element: Vec<u32>,
    pub(super) offsets: Vec<u32>,
}

impl Schedule {
    pub(super) fn new<P>(seeds: &[u32], propagation: &Propagation<P>) -> (Schedule, Vec<u32>) {
        let mut element = seeds.to_vec();
        element.extend_from_slice(&propagation.order);
        let mut slot = vec![u32::MAX; element.len()];
        for (s, &e) in element.iter().enumerate() {
            slot[e as usize] = s as u32;
        }
        (
            Schedule {
                element,
                offsets: propagation.offsets.clone(),
            },
            slot,
        )
    }
    #[inline]
    pub(super) fn steps(&self, k: usize) -> Range<usize> {
        self.offsets[k] as usize..self.offsets[k + 1] as usize
    }
    pub(super) fn computed(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }
    pub(super) fn seeds(&self) -> usize {
        self.element.len() - self.computed()
    }
    /// The first step of the slots from `slot` on.
    pub(super) fn first_step(&self, slot: usize) -> usize {
        self.offsets[slot.max(self.seeds()) - self.seeds()] as usize
    }
}

/// Faces per block at most. The vertices that are ready are placed after
/// each block, so smaller blocks keep what they read closer to when it was
/// written (smaller rings).
pub(super) const FACE_BLOCK: usize = 256;

/// Elements per window. The reordering by level stays within a window (so
/// the order stays local), and a window's cosines and sines are taken in one
/// pass into buffers that hold its corners and steps (about 0.4 MB at 4096
/// triangles, in the second-level cache). Larger windows give more faces per
/// level; at 94 k faces 1024 and 4096 measured alike within the noise.
pub(super) const LEVEL_WINDOW: usize = 4096;

/// Phase 1's layout, the same in both forms. The corners (half-edges) of the
/// face in slot `s` have the *corner slots* `corners[s]..corners[s + 1]`, in
/// the face's order, so a block of faces owns one range of corners.
#[derive(Debug, Clone, Default)]
pub(super) struct FaceLayout {
    pub(super) schedule: Schedule,
    pub(super) corners: Vec<u32>,
    /// Per corner slot, the angle whose cosine and sine the form needs: the
    /// interior angle (thesis form) or the half-edge's turning angle in its
    /// face (frame form). The frame form leaves out each face's first corner,
    /// whose turning angle is 0 (a third of a triangle mesh's corners):
    /// corner `c` of the face in slot `s` is then entry `c − s − 1`.
    pub(super) corner_angle: Stream,
    pub(super) skips_first: bool,
    /// Per step: the dihedral angle of the edge crossed into the face.
    pub(super) bend: Stream,
    /// The most corners and steps of one block.
    pub(super) window_corners: usize,
    pub(super) window_steps: usize,
    /// Ring sizes (powers of two) by face slot and by corner slot.
    pub(super) face_ring: usize,
    pub(super) corner_ring: usize,
    /// The first slot of each block, and the face count last. A block lies
    /// within one level, so its faces do not depend on each other.
    pub(super) block_starts: Vec<u32>,
}

/// The faces, corners and steps of one block, and the corners and steps of
/// its window (whose cosines and sines are taken together, in one pass).
pub(super) struct Block {
    pub(super) faces: Range<usize>,
    pub(super) steps: Range<usize>,
    pub(super) window: usize,
    pub(super) window_corners: Range<usize>,
    pub(super) window_steps: Range<usize>,
}

impl FaceLayout {
    /// The order's layout and the slot of every face and of every corner;
    /// `corner_angle(key, h)` gives a corner's angle in a key. The steps'
    /// bends are left to the form.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new<P>(
        c: &Connectivity,
        p: &KeyParameters,
        seeds: &[u32],
        propagation: &Propagation<P>,
        levels: &[u64],
        skips_first: bool,
        corner_angle: impl Fn(&IntrinsicParameters, usize) -> f64,
    ) -> (FaceLayout, Vec<u32>, Vec<u32>) {
        let (schedule, face_slot) = Schedule::new(seeds, propagation);
        let mut corners = Vec::with_capacity(schedule.element.len() + 1);
        corners.push(0u32);
        let mut corner_slot = vec![0u32; c.halfedge_count()];
        let mut angles = StreamKeys::new(p, c.halfedge_count());
        let mut next = 0u32;
        for &f in &schedule.element {
            let range = c.face_range(FaceId(f));
            for h in range.clone() {
                corner_slot[h] = next;
                next += 1;
                if !(skips_first && h == range.start) {
                    angles.push(p, |key| corner_angle(key, h));
                }
            }
            corners.push(next);
        }
        // Blocks: the seeds, then each level in pieces of at most FACE_BLOCK.
        let mut block_starts = vec![0u32];
        let mut start = seeds.len();
        for (k, &level) in levels.iter().enumerate() {
            let slot = seeds.len() + k;
            if level != levels[k.saturating_sub(1)] || k == 0 || slot - start == FACE_BLOCK {
                block_starts.push(slot as u32);
                start = slot;
            }
        }
        block_starts.push(schedule.element.len() as u32);
        block_starts.dedup();
        let layout = FaceLayout {
            schedule,
            corners,
            corner_angle: angles.path(p, Scale::Limited),
            skips_first,
            block_starts,
            ..FaceLayout::default()
        };
        (layout, face_slot, corner_slot)
    }

    pub(super) fn face_count(&self) -> usize {
        self.schedule.element.len()
    }

    pub(super) fn block(&self, index: usize) -> Block {
        let (start, end) = (
            self.block_starts[index] as usize,
            self.block_starts[index + 1] as usize,
        );
        let seeds = self.schedule.seeds();
        let window = start.saturating_sub(seeds) / LEVEL_WINDOW;
        let window_start = if window == 0 {
            0
        } else {
            seeds + window * LEVEL_WINDOW
        };
        let window_end = (seeds + (window + 1) * LEVEL_WINDOW).min(self.face_count());
        let steps =
            |from: usize, to: usize| self.schedule.first_step(from)..self.schedule.first_step(to);
        Block {
            faces: start..end,
            steps: steps(start, end),
            window,
            window_corners: self.stored(window_start)..self.stored(window_end),
            window_steps: steps(window_start, window_end),
        }
    }

    pub(super) fn blocks(&self) -> impl Iterator<Item = Block> + '_ {
        (0..self.block_starts.len() - 1).map(|index| self.block(index))
    }

    /// The end of the block that holds face slot `slot - 1`: the faces done
    /// when a vertex needing the first `slot` faces is placed.
    pub(super) fn block_end(&self, slot: usize) -> usize {
        let ends = &self.block_starts[1..];
        ends[ends.partition_point(|&end| (end as usize) < slot)] as usize
    }

    /// The entry of `corner_angle` where the corners of face slot `slot`
    /// begin (the first kept one).
    pub(super) fn stored(&self, slot: usize) -> usize {
        self.corners[slot] as usize - if self.skips_first { slot } else { 0 }
    }

    pub(super) fn corner_count(&self) -> usize {
        *self.corners.last().unwrap_or(&0) as usize
    }

    /// The face slot of every corner slot.
    pub(super) fn corner_faces(&self) -> Vec<u32> {
        let mut face = vec![0u32; self.corner_count()];
        for (s, range) in self.corners.windows(2).enumerate() {
            face[range[0] as usize..range[1] as usize].fill(s as u32);
        }
        face
    }

    pub(super) fn size_blocks(&mut self) {
        for block in self.blocks().collect::<Vec<_>>() {
            self.window_corners = self.window_corners.max(block.window_corners.len());
            self.window_steps = self.window_steps.max(block.window_steps.len());
        }
    }

    pub(super) fn rings(&self) -> Rings {
        Rings {
            face: self.face_ring - 1,
            corner: self.corner_ring - 1,
        }
    }
}

/// The longest distances back in the order that reads reach, for sizing the
/// rings: reading element `read` when `written` elements are written needs a
/// ring of at least `written − read`.
#[derive(Default)]
pub(super) struct Lags {
    pub(super) face: usize,
    pub(super) corner: usize,
}

impl Lags {
    pub(super) fn face(&mut self, written: usize, read: u32) {
        self.face = self.face.max(written - read as usize);
    }
    pub(super) fn corner(&mut self, written: usize, read: u32) {
        self.corner = self.corner.max(written - read as usize);
    }
    pub(super) fn size(self, layout: &mut FaceLayout) {
        layout.face_ring = self.face.max(1).next_power_of_two();
        layout.corner_ring = self.corner.max(1).next_power_of_two();
    }
}

/// Masks of the rings (their sizes less one).
#[derive(Clone, Copy)]
pub(super) struct Rings {
    pub(super) face: usize,
    pub(super) corner: usize,
}

/// The computed vertices from `*next` on that `faces_done` faces make ready
/// (their `ready` at most that), in order; `*next` moves past them.
pub(super) fn ready_vertices(ready: &[u32], next: &mut usize, faces_done: usize) -> Range<usize> {
    let start = *next;
    while *next < ready.len() && ready[*next] as usize <= faces_done {
        *next += 1;
    }
    start..*next
}

/// The faces done when each computed vertex is placed: right after the block
/// that makes it ready, and no earlier than the vertex before it.
pub(super) fn placements<'a>(
    layout: &'a FaceLayout,
    ready: &'a [u32],
) -> impl Iterator<Item = usize> + 'a {
    let mut after = 0usize;
    ready.iter().map(move |&r| {
        if r as usize > after {
            after = layout.block_end(r as usize);
        }
        after
    })
}

/// The top bit of a corner slot in a step: the sign of the angle taken
/// there (slots stay below 2³¹, checked in the plan), so that lanes of steps
/// get the sign with the index.
pub(super) const FLAG: u32 = 1 << 31;

/// The slot of `corner` (by `corner_slot`) with [`FLAG`] set where the angle
/// there is taken negative (`sign` < 0).
pub(super) fn signed_corner(corner_slot: &[u32], corner: u32, sign: f64) -> u32 {
    let slot = corner_slot[corner as usize];
    assert!(slot < FLAG, "more than 2^31 corners");
    slot | if sign < 0.0 { FLAG } else { 0 }
}

/// Entries past the end of per-step streams that lanes may read.
pub(super) const LANE_PADDING: usize = 8;

/// Thesis phase 1 steps (Eqs. 5.3, 5.4, 6.6). The layout's corner angle is
/// the interior angle α, its bend the dihedral angle of the edge b–a.
#[derive(Debug, Clone, Default)]
pub(super) struct ThesisFaceSteps {
    pub(super) layout: FaceLayout,
    /// Slots of b and c.
    pub(super) b: Vec<u32>,
    pub(super) c: Vec<u32>,
    /// The corner slot of b at the vertex b, c and a share, with [`FLAG`]
    /// set when the outface angle there is −θ: θ = π − α when c is across
    /// the corner's incoming edge and a across its outgoing edge (Eq. 5.5).
    pub(super) corner: Vec<u32>,
    pub(super) bend_bc: Stream,
    /// For the coplanar guard: the turning angle in b from b's reference
    /// edge to the edge b–c.
    pub(super) guard_turn: Stream,
}

/// Thesis phase 2 steps (Eqs. 6.2, 6.5). The vertices placed after one
/// block of faces are ordered by level ([`by_level`](super::super::propagation::by_level)), so each level's steps
/// are computed together, in lanes. Each stream holds [`LANE_PADDING`]
/// entries more (valid indices), read by lanes past a level's last step.
#[derive(Debug, Clone, Default)]
pub(super) struct ThesisVertexSteps {
    pub(super) schedule: Schedule,
    /// Three times the vertex ids of b and c: the offsets of their
    /// coordinates in the output, where positions are written as they are
    /// computed and gathered from.
    pub(super) b: Vec<u32>,
    pub(super) c: Vec<u32>,
    /// Slot of the face, and corner slot of b in it with [`FLAG`] set when
    /// c → b → a runs counter-clockwise: θ̃ = −α then, +α otherwise (Eq. 6.3).
    pub(super) face: Vec<u32>,
    pub(super) corner: Vec<u32>,
    pub(super) length_ba: Stream,
    pub(super) length_bc: Stream,
    /// Per block of faces: how many computed vertices are placed by its end.
    pub(super) placed: Vec<u32>,
    /// The first vertex of each level (by position in the order), and the
    /// count of computed vertices last.
    pub(super) levels: Vec<u32>,
    /// The most steps of one level.
    pub(super) level_steps: usize,
}

/// Frame form phase 1 steps. The layout's corner angle is the turning
/// angle, its bend the dihedral angle of the shared edge.
#[derive(Debug, Clone, Default)]
pub(super) struct FrameFaceSteps {
    pub(super) layout: FaceLayout,
    /// Per step: b's slot, the corner slot of the shared edge in b, and one
    /// more than the entry of its turning angle in a (0 when that is a's
    /// first corner, whose turning angle is 0).
    pub(super) b: Vec<u32>,
    pub(super) corner_b: Vec<u32>,
    pub(super) turn_a: Vec<u32>,
}

/// Frame form phase 2 links.
#[derive(Debug, Clone, Default)]
pub(super) struct FrameVertexSteps {
    pub(super) schedule: Schedule,
    /// Per link: b's vertex id, and the corner slots of the half-edges
    /// b → a and a → b.
    pub(super) b: Vec<u32>,
    pub(super) along: Vec<u32>,
    pub(super) against: Vec<u32>,
    pub(super) length: Stream,
    /// Per computed vertex: how many face slots must be done before it.
    pub(super) ready: Vec<u32>,
}

/// The start edge (thesis §5.2.1): maximal `min(l^A, l^B)` (through more
/// keys, the least over all keys), ties (within 1e-9 rad) to the lowest edge
/// index; its half-edge from the smaller vertex. Only edges defined in every
/// key compete — of positive length, between
/// faces that are not degenerate against it — which every edge of a valid
/// mesh is; under a general correspondence the first frame must not be an
/// approximated one.
pub(super) fn start_halfedge(
    c: &Connectivity,
    sequence: &MorphSequence,
    p: &KeyParameters,
) -> HalfedgeId {
    let defined = |mesh: &crate::mesh::Mesh, e: usize| {
        let h = c.edge_halfedge(EdgeId::new(e));
        let (areas, length) = (mesh.face_areas(), mesh.edge_lengths()[e]);
        let least = crate::mesh::DEGENERATE_RELATIVE_AREA * length * length;
        length > 0.0 && areas[c.face(h).index()] > least && areas[c.face(c.twin(h)).index()] > least
    };
    let score = |e: usize| {
        if sequence.keys().iter().all(|key| defined(key, e)) {
            p.keys
                .iter()
                .map(|k| k.dihedral_angle[e])
                .fold(f64::INFINITY, f64::min)
        } else {
            f64::NEG_INFINITY
        }
    };
    let best = (0..c.edge_count())
        .map(score)
        .fold(f64::NEG_INFINITY, f64::max);
    let edge = (0..c.edge_count())
        .find(|&e| score(e) >= best - 1e-9)
        .unwrap_or(0);
    c.edge_halfedge(EdgeId::new(edge))
}

/// The elements a propagation runs over: faces, across their edges, or
/// vertices, along them.
#[derive(Clone, Copy)]
pub(super) enum Elements {
    Faces,
    Vertices,
}

/// The `elements` in breadth-first order from `seeds`, each with the pairs
/// or links `steps` finds for it among the computed ones.
pub(super) fn propagation<P>(
    c: &Connectivity,
    elements: Elements,
    seeds: &[u32],
    steps: impl FnMut(u32, &[bool], &mut Vec<P>),
) -> Propagation<P> {
    match elements {
        Elements::Faces => {
            let neighbours = |a, out: &mut Vec<u32>| {
                out.extend(
                    c.face_range(FaceId(a))
                        .map(|h| c.face(c.twin(HalfedgeId::new(h))).0),
                );
            };
            breadth_first(c.face_count(), seeds, neighbours, steps)
        }
        Elements::Vertices => {
            let neighbours = |a, out: &mut Vec<u32>| {
                out.extend(c.outgoing(VertexId(a)).map(|h| c.target(h).0));
            };
            breadth_first(c.vertex_count(), seeds, neighbours, steps)
        }
    }
}

pub(super) fn thesis_face_pairs(c: &Connectivity, a: u32, done: &[bool], out: &mut Vec<FacePair>) {
    for g in c.face_range(FaceId(a)) {
        let h = c.twin(HalfedgeId::new(g)); // in b, on the edge b–a
        let b = c.face(h).0;
        if !done[b as usize] {
            continue;
        }
        // At h's origin, a is across the corner's outgoing edge h and c across
        // the incoming prev(h); at h's target (corner next(h)) the reverse.
        let ends = [(c.prev(h), h, 1.0), (c.next(h), c.next(h), -1.0)];
        for (across_c, corner, sign) in ends {
            let other = c.face(c.twin(across_c)).0;
            if other != a && done[other as usize] {
                out.push(FacePair {
                    b,
                    c: other,
                    edge_ba: c.edge(h).0,
                    edge_bc: c.edge(across_c).0,
                    halfedge_ba: h.0,
                    halfedge_bc: across_c.0,
                    corner: corner.0,
                    sign,
                });
            }
        }
    }
}

pub(super) fn frame_face_links(c: &Connectivity, a: u32, done: &[bool], out: &mut Vec<FaceLink>) {
    for g in c.face_range(FaceId(a)) {
        let g = HalfedgeId::new(g);
        let h = c.twin(g);
        let b = c.face(h).0;
        if done[b as usize] {
            out.push(FaceLink {
                b,
                halfedge_b: h.0,
                halfedge_a: g.0,
                edge: c.edge(h).0,
            });
        }
    }
}

pub(super) fn thesis_vertex_pairs(
    c: &Connectivity,
    a: u32,
    done: &[bool],
    out: &mut Vec<VertexPair>,
) {
    for h in c.outgoing(VertexId(a)) {
        let face = c.face(h).0;
        // b after a in the face: a → b → c counter-clockwise, so c → b → a
        // runs clockwise and θ̃ = +α at b.
        let next = c.next(h);
        let (b, cc) = (c.origin(next).0, c.target(next).0);
        if done[b as usize] && done[cc as usize] && cc != a {
            out.push(VertexPair {
                b,
                c: cc,
                face,
                corner: next.0,
                sign: 1.0,
                edge_ba: c.edge(h).0,
                edge_bc: c.edge(next).0,
            });
        }
        // b before a: c → b → a counter-clockwise, θ̃ = −α at b.
        let prev = c.prev(h);
        let before = c.prev(prev);
        let (b, cc) = (c.origin(prev).0, c.origin(before).0);
        if done[b as usize] && done[cc as usize] && cc != a {
            out.push(VertexPair {
                b,
                c: cc,
                face,
                corner: prev.0,
                sign: -1.0,
                edge_ba: c.edge(prev).0,
                edge_bc: c.edge(before).0,
            });
        }
    }
}

pub(super) fn frame_vertex_links(
    c: &Connectivity,
    a: u32,
    done: &[bool],
    out: &mut Vec<VertexLink>,
) {
    for h in c.outgoing(VertexId(a)) {
        let b = c.target(h).0;
        if done[b as usize] {
            out.push(VertexLink {
                b,
                along: c.twin(h).0,
                against: h.0,
                edge: c.edge(h).0,
            });
        }
    }
}
