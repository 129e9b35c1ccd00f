//! Two-phase intrinsic interpolation (thesis ch. 5.2 and 6): phase 1 rebuilds
//! the face normals of M(t) from interpolated dihedral and outface angles by
//! breadth-first propagation over the face adjacency graph (FAG); phase 2
//! rebuilds the vertices from interpolated edge lengths and interior angles
//! over the vertex adjacency graph (VAG).
//!
//! Two forms share the plan's structure:
//!
//! * [`TwoPhaseForm::Thesis`] — the thesis's rule exactly. A face a is
//!   computed from every already computed pair (c, b) of faces consecutive
//!   with a around a vertex: the outface normal `e_{b,c}` is rebuilt from
//!   `N_b` and `N_c`, turned by the outface angle about `N_b` (Eq. 5.3), and
//!   `N_b` is turned about `T_{b,a} = N_b × e_{b,a}` by the dihedral angle
//!   (Eq. 5.4); the candidates are averaged with the weights of Eq. 6.6.
//!   Vertices follow Eq. 6.2 with the weights of Eq. 6.5. Guards where the
//!   thesis divides by zero: the weight `|l_bc| / |l_ba|` takes
//!   `max(|l_ba|, 1e-9)` as denominator (and equal weights when every `l_bc`
//!   is 0); where `N_b` and `N_c` are parallel (coplanar faces) `e_{b,c}` is
//!   undefined from the normals; there the tangent is taken from face b
//!   itself: each face keeps the direction of the edge it was reached
//!   through, and the edge b–c is that direction turned about `N_b` by the
//!   interpolated turning angle between the two edges in b. Intrinsic like
//!   the rest, so the guard keeps every invariance.
//!
//! * [`TwoPhaseForm::Frames`] — each face carries an orthonormal frame
//!   (`N` and the direction `u` of its first half-edge); crossing an edge is
//!   the fixed rotation made of the edge's turning angle in b, the dihedral
//!   angle and its turning angle in a — well defined on coplanar faces and
//!   smooth meshes. A face is averaged over every computed neighbour, a
//!   vertex over every computed neighbour and both faces of the joining edge
//!   (equal weights: nothing here is ill-conditioned).
//!
//! Both start as the thesis does: the start edge maximises
//! `min(l^A, l^B)` (values within 1e-9 rad count as ties, broken by the
//! lowest edge index, so rotated copies pick the same edge), the first frame
//! `{N0, e01, N0 × e01}` moves by the shortest rotation K(t) with K(1) F^A =
//! F^B (docs/design.md §4.2: K(t) moves the whole frame, so `N0(t) = K(t) N0^A`),
//! `v0` is put at the origin and `v1 = v0 + l̃01(t) T01(t)`. Finally the
//! in-between is translated so that its volume centroid is the lerp of the
//! end centroids (instead of the thesis's lerped v0): the same invariances,
//! but no drift of the whole shape towards the side v0 is on. At t = 0 and
//! t = 1 the inputs are returned exactly.
//!
//! The breadth-first order decides which candidates each element averages;
//! evaluation may take the elements in any order that computes every
//! element's sources first, and gets the same values to the bit. It takes
//! them by level within windows of that order ([`by_level`]), in blocks of
//! faces that do not depend on each other, with each block's cosines and
//! sines taken in one vectorised pass and what later steps read kept in
//! rings that stay in cache (see "the plan, laid out for evaluation"). The
//! thesis form computes a block's steps, its faces' means and each level of
//! vertices eight at a time in AVX-512 lanes where the CPU has them (one
//! kernel over [`Lanes`], plain `f64` otherwise; the two agree to rounding,
//! except where the thesis's rule is ill-conditioned, see the tests).

use super::propagation::{breadth_first, by_level, Propagation};
use super::{copy_end, mean, Closure, Interpolator, LerpedCentroid, Method, MorphPair, Workspace};
use crate::geometry::lanes::{
    self, add3, cross3, dot3, gather3, gather3_where, gather_interleaved, scale3, scale_add3,
    select3, sine_is_negative, sub3, Lanes, Triple,
};
use crate::geometry::rotation::{rotate, rotate_by, rotate_perpendicular, FrameMotion, Matrix3};
use crate::geometry::trig;
use crate::geometry::vector::{
    add, cross, dot, lerp_scalar, norm, normalize, normalize_fast, scale, sub, Vec3,
};
use crate::mesh::{Connectivity, EdgeId, FaceId, HalfedgeId, VertexId};
use crate::parameters::PairParameters;
use std::ops::Range;
use std::sync::Arc;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TwoPhaseForm {
    Thesis,
    Frames,
}

// ---- topology of the propagation (found once, by element id) -------------------

/// Thesis phase 1: face a from the computed pair (c, b) around a vertex.
#[derive(Debug, Clone, Copy)]
struct FacePair {
    b: u32,
    c: u32,
    edge_ba: u32,
    edge_bc: u32,
    /// The half-edge of b on the edge b–a.
    halfedge_ba: u32,
    /// The half-edge of b on the edge b–c.
    halfedge_bc: u32,
    /// The corner of b at the shared vertex (its interior angle).
    corner: u32,
    /// +1 when c is across the corner's incoming edge and a across its
    /// outgoing edge (θ = π − α), −1 the other way round.
    sign: f64,
}

/// Frame form phase 1: face a from computed neighbour b across one edge.
#[derive(Debug, Clone, Copy)]
struct FaceLink {
    b: u32,
    /// The half-edge of b on the shared edge, and its twin in a.
    halfedge_b: u32,
    halfedge_a: u32,
    edge: u32,
}

/// Thesis phase 2: vertex a from computed vertices c, b consecutive with a
/// around face `face` (Eq. 6.2).
#[derive(Debug, Clone, Copy)]
struct VertexPair {
    b: u32,
    c: u32,
    face: u32,
    /// The corner at b in `face`.
    corner: u32,
    /// θ̃ = sign · α: −1 when c → b → a runs counter-clockwise.
    sign: f64,
    edge_ba: u32,
    edge_bc: u32,
}

/// Frame form phase 2: vertex a from computed neighbour b, placed along
/// the half-edge b → a in one face of their edge and back along a → b in
/// the other.
#[derive(Debug, Clone, Copy)]
struct VertexLink {
    b: u32,
    along: u32,
    against: u32,
    edge: u32,
}

// ---- the plan, laid out for evaluation ------------------------------------------
//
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

/// One interpolated parameter per step: `a + t · delta` (angles along the
/// wrapped difference where they live on a circle).
#[derive(Debug, Clone, Default)]
struct Stream {
    a: Vec<f64>,
    delta: Vec<f64>,
}

impl Stream {
    fn push(&mut self, a: f64, b: f64) {
        self.a.push(a);
        self.delta.push(b - a);
    }
    fn push_delta(&mut self, a: f64, delta: f64) {
        self.a.push(a);
        self.delta.push(delta);
    }
    #[inline(always)]
    fn get(&self, i: usize, t: f64) -> f64 {
        self.a[i] + t * self.delta[i]
    }
    /// [`Stream::get`] of the `L::WIDTH` entries from `i`.
    ///
    /// # Safety
    /// `i + L::WIDTH` is at most the stream's length.
    #[inline(always)]
    unsafe fn lanes<L: Lanes>(&self, i: usize, t: L) -> L {
        // SAFETY: the caller's contract.
        unsafe { L::load(self.delta.as_ptr().add(i)).mul_add(t, L::load(self.a.as_ptr().add(i))) }
    }
    fn with_capacity(n: usize) -> Stream {
        Stream {
            a: Vec::with_capacity(n),
            delta: Vec::with_capacity(n),
        }
    }
    /// Cosines and sines of the entries in `range`, into the front of `cos`
    /// and `sin`.
    fn cos_sin(&self, range: Range<usize>, t: f64, cos: &mut [f64], sin: &mut [f64]) {
        let n = range.len();
        trig::cos_sin_lerp(
            &self.a[range.clone()],
            &self.delta[range],
            t,
            &mut cos[..n],
            &mut sin[..n],
        );
    }
}

/// Where the steps of each element of the order are: element `k` of the
/// order (slot `seeds + k`) is computed from steps `offsets[k]..offsets[k+1]`.
#[derive(Debug, Clone, Default)]
struct Schedule {
    /// Element id per slot (seeds first).
    element: Vec<u32>,
    offsets: Vec<u32>,
}

impl Schedule {
    fn new<P>(seeds: &[u32], propagation: &Propagation<P>) -> (Schedule, Vec<u32>) {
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
    fn steps(&self, k: usize) -> Range<usize> {
        self.offsets[k] as usize..self.offsets[k + 1] as usize
    }
    fn computed(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }
    fn seeds(&self) -> usize {
        self.element.len() - self.computed()
    }
    /// The first step of the slots from `slot` on.
    fn first_step(&self, slot: usize) -> usize {
        self.offsets[slot.max(self.seeds()) - self.seeds()] as usize
    }
}

/// Faces per block at most. The vertices that are ready are placed after
/// each block, so smaller blocks keep what they read closer to when it was
/// written (smaller rings).
const FACE_BLOCK: usize = 256;

/// Elements per window. The reordering by level stays within a window (so
/// the order stays local), and a window's cosines and sines are taken in one
/// pass into buffers that hold its corners and steps (about 0.4 MB at 4096
/// triangles, in the second-level cache). Larger windows give more faces per
/// level; at 94 k faces 1024 and 4096 measured alike within the noise.
const LEVEL_WINDOW: usize = 4096;

/// Phase 1's layout, the same in both forms. The corners (half-edges) of the
/// face in slot `s` have the *corner slots* `corners[s]..corners[s + 1]`, in
/// the face's order, so a block of faces owns one range of corners.
#[derive(Debug, Clone, Default)]
struct FaceLayout {
    schedule: Schedule,
    corners: Vec<u32>,
    /// Per corner slot, the angle whose cosine and sine the form needs: the
    /// interior angle (thesis form) or the half-edge's turning angle in its
    /// face (frame form). The frame form leaves out each face's first corner,
    /// whose turning angle is 0 (a third of a triangle mesh's corners):
    /// corner `c` of the face in slot `s` is then entry `c − s − 1`.
    corner_angle: Stream,
    skips_first: bool,
    /// Per step: the dihedral angle of the edge crossed into the face.
    bend: Stream,
    /// The most corners and steps of one block.
    window_corners: usize,
    window_steps: usize,
    /// Ring sizes (powers of two) by face slot and by corner slot.
    face_ring: usize,
    corner_ring: usize,
    /// The first slot of each block, and the face count last. A block lies
    /// within one level, so its faces do not depend on each other.
    block_starts: Vec<u32>,
}

/// The faces, corners and steps of one block, and the corners and steps of
/// its window (whose cosines and sines are taken together, in one pass).
struct Block {
    faces: Range<usize>,
    steps: Range<usize>,
    window: usize,
    window_corners: Range<usize>,
    window_steps: Range<usize>,
}

impl FaceLayout {
    /// The order's layout and the slot of every face and of every corner;
    /// `corner_angle(h)` gives a corner's angle on A and on B.
    fn new<P>(
        c: &Connectivity,
        seeds: &[u32],
        propagation: &Propagation<P>,
        levels: &[u64],
        skips_first: bool,
        corner_angle: impl Fn(usize) -> (f64, f64),
    ) -> (FaceLayout, Vec<u32>, Vec<u32>) {
        let (schedule, face_slot) = Schedule::new(seeds, propagation);
        let mut corners = Vec::with_capacity(schedule.element.len() + 1);
        corners.push(0u32);
        let mut corner_slot = vec![0u32; c.halfedge_count()];
        let mut angles = Stream::with_capacity(c.halfedge_count());
        let mut next = 0u32;
        for &f in &schedule.element {
            let range = c.face_range(FaceId(f));
            for h in range.clone() {
                corner_slot[h] = next;
                next += 1;
                if !(skips_first && h == range.start) {
                    let (a, b) = corner_angle(h);
                    angles.push(a, b);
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
            corner_angle: angles,
            skips_first,
            bend: Stream::with_capacity(propagation.pairs.len()),
            block_starts,
            ..FaceLayout::default()
        };
        (layout, face_slot, corner_slot)
    }

    fn face_count(&self) -> usize {
        self.schedule.element.len()
    }

    fn block(&self, index: usize) -> Block {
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

    fn blocks(&self) -> impl Iterator<Item = Block> + '_ {
        (0..self.block_starts.len() - 1).map(|index| self.block(index))
    }

    /// The end of the block that holds face slot `slot - 1`: the faces done
    /// when a vertex needing the first `slot` faces is placed.
    fn block_end(&self, slot: usize) -> usize {
        let ends = &self.block_starts[1..];
        ends[ends.partition_point(|&end| (end as usize) < slot)] as usize
    }

    /// The entry of `corner_angle` where the corners of face slot `slot`
    /// begin (the first kept one).
    fn stored(&self, slot: usize) -> usize {
        self.corners[slot] as usize - if self.skips_first { slot } else { 0 }
    }

    fn corner_count(&self) -> usize {
        *self.corners.last().unwrap_or(&0) as usize
    }

    /// The face slot of every corner slot.
    fn corner_faces(&self) -> Vec<u32> {
        let mut face = vec![0u32; self.corner_count()];
        for (s, range) in self.corners.windows(2).enumerate() {
            face[range[0] as usize..range[1] as usize].fill(s as u32);
        }
        face
    }

    fn size_blocks(&mut self) {
        for block in self.blocks().collect::<Vec<_>>() {
            self.window_corners = self.window_corners.max(block.window_corners.len());
            self.window_steps = self.window_steps.max(block.window_steps.len());
        }
    }

    fn rings(&self) -> Rings {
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
struct Lags {
    face: usize,
    corner: usize,
}

impl Lags {
    fn face(&mut self, written: usize, read: u32) {
        self.face = self.face.max(written - read as usize);
    }
    fn corner(&mut self, written: usize, read: u32) {
        self.corner = self.corner.max(written - read as usize);
    }
    fn size(self, layout: &mut FaceLayout) {
        layout.face_ring = self.face.max(1).next_power_of_two();
        layout.corner_ring = self.corner.max(1).next_power_of_two();
    }
}

/// Masks of the rings (their sizes less one).
#[derive(Clone, Copy)]
struct Rings {
    face: usize,
    corner: usize,
}

/// The computed vertices from `*next` on that `faces_done` faces make ready
/// (their `ready` at most that), in order; `*next` moves past them.
fn ready_vertices(ready: &[u32], next: &mut usize, faces_done: usize) -> Range<usize> {
    let start = *next;
    while *next < ready.len() && ready[*next] as usize <= faces_done {
        *next += 1;
    }
    start..*next
}

/// The faces done when each computed vertex is placed: right after the block
/// that makes it ready, and no earlier than the vertex before it.
fn placements<'a>(layout: &'a FaceLayout, ready: &'a [u32]) -> impl Iterator<Item = usize> + 'a {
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
const FLAG: u32 = 1 << 31;

fn flagged(slot: u32, flag: bool) -> u32 {
    assert!(slot < FLAG, "more than 2^31 corners");
    slot | if flag { FLAG } else { 0 }
}

/// Thesis phase 1 steps (Eqs. 5.3, 5.4, 6.6). The layout's corner angle is
/// the interior angle α, its bend the dihedral angle of the edge b–a.
#[derive(Debug, Clone, Default)]
struct ThesisFaceSteps {
    layout: FaceLayout,
    /// Slots of b and c.
    b: Vec<u32>,
    c: Vec<u32>,
    /// The corner slot of b at the vertex b, c and a share, with [`FLAG`]
    /// set when the outface angle there is −θ: θ = π − α when c is across
    /// the corner's incoming edge and a across its outgoing edge (Eq. 5.5).
    corner: Vec<u32>,
    bend_bc: Stream,
    /// For the coplanar guard: the turning angle in b from b's reference
    /// edge to the edge b–c.
    guard_turn: Stream,
}

/// Thesis phase 2 steps (Eqs. 6.2, 6.5). The vertices placed after one
/// block of faces are ordered by level ([`by_level`]), so each level's steps
/// are computed together, in lanes. Each stream holds [`LANE_PADDING`]
/// entries more (valid indices), read by lanes past a level's last step.
#[derive(Debug, Clone, Default)]
struct ThesisVertexSteps {
    schedule: Schedule,
    /// Three times the vertex ids of b and c: the offsets of their
    /// coordinates in the output, where positions are written as they are
    /// computed and gathered from.
    b: Vec<u32>,
    c: Vec<u32>,
    /// Slot of the face, and corner slot of b in it with [`FLAG`] set when
    /// c → b → a runs counter-clockwise: θ̃ = −α then, +α otherwise (Eq. 6.3).
    face: Vec<u32>,
    corner: Vec<u32>,
    length_ba: Stream,
    length_bc: Stream,
    /// Per block of faces: how many computed vertices are placed by its end.
    placed: Vec<u32>,
    /// The first vertex of each level (by position in the order), and the
    /// count of computed vertices last.
    levels: Vec<u32>,
    /// The most steps of one level.
    level_steps: usize,
}

/// Entries past the end of per-step streams that lanes may read.
const LANE_PADDING: usize = 8;

/// Frame form phase 1 steps. The layout's corner angle is the turning
/// angle, its bend the dihedral angle of the shared edge.
#[derive(Debug, Clone, Default)]
struct FrameFaceSteps {
    layout: FaceLayout,
    /// Per step: b's slot, the corner slot of the shared edge in b, and one
    /// more than the entry of its turning angle in a (0 when that is a's
    /// first corner, whose turning angle is 0).
    b: Vec<u32>,
    corner_b: Vec<u32>,
    turn_a: Vec<u32>,
}

/// Frame form phase 2 links.
#[derive(Debug, Clone, Default)]
struct FrameVertexSteps {
    schedule: Schedule,
    /// Per link: b's vertex id, and the corner slots of the half-edges
    /// b → a and a → b.
    b: Vec<u32>,
    along: Vec<u32>,
    against: Vec<u32>,
    length: Stream,
    /// Per computed vertex: how many face slots must be done before it.
    ready: Vec<u32>,
}

// One per plan, so the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
enum Phases {
    Thesis {
        faces: ThesisFaceSteps,
        vertices: ThesisVertexSteps,
    },
    Frames {
        faces: FrameFaceSteps,
        vertices: FrameVertexSteps,
    },
}

impl Phases {
    fn layout(&self) -> &FaceLayout {
        match self {
            Phases::Thesis { faces, .. } => &faces.layout,
            Phases::Frames { faces, .. } => &faces.layout,
        }
    }
}

pub struct TwoPhasePlan {
    form: TwoPhaseForm,
    connectivity: Arc<Connectivity>,
    /// The start edge's dihedral angle, length and turning angle in f0, as
    /// one-element streams.
    start_bend: Stream,
    start_length: Stream,
    start_turn: Stream,
    /// F^A = {N0, e01, N0 × e01} and the motion K(t) taking it to F^B.
    first_frame: Matrix3,
    motion: FrameMotion,
    phases: Phases,
    centroid: LerpedCentroid,
    positions_a: Vec<Vec3>,
    positions_b: Vec<Vec3>,
    /// Mean edge length of A and of B: the unit of the vertex closure.
    mean_edge_length: (f64, f64),
}

/// Per-evaluation memory: the rings, and one block's cosines and sines of
/// its corners' angles (channel 0) and of its steps' bends (channel 1).
struct Scratch {
    /// Frame form: normals by face slot.
    normals: Vec<Vec3>,
    /// Thesis form: normals by face slot, one array per coordinate (lanes
    /// of steps gather them).
    normal_coordinates: [Vec<f64>; 3],
    /// Thesis form: the tangent each face was reached through, by face slot
    /// (the coplanar guard's reference direction, made perpendicular to the
    /// face's normal when it is used), one array per coordinate.
    directions: [Vec<f64>; 3],
    /// Frame form: each half-edge's direction, by corner slot.
    edge_directions: Vec<Vec3>,
    /// Thesis form: each corner's cos α and sin α, by corner slot.
    corner_cos: Vec<f64>,
    corner_sin: Vec<f64>,
    cos: [Vec<f64>; 2],
    sin: [Vec<f64>; 2],
    /// Thesis form: one block's steps, by step of the window: the faces of
    /// a block do not depend on each other, so all its steps are computed
    /// first, in lanes, then each face from its own.
    steps: ThesisStepResults,
    /// Thesis form: one level's vertex steps, candidate positions and their
    /// weights.
    vertex_steps: ThesisStepResults,
    /// Whether the thesis form may use eight-lane vectors (where the CPU
    /// has them; tests turn it off to compare with plain lanes).
    wide: bool,
    /// Collected only by [`Interpolator::closure`].
    closure: Option<ClosureAccumulator>,
}

/// What each thesis face step gives, one array per coordinate: the
/// candidate normal, its weight, and the tangent `T_{b,a}` it turned about.
#[derive(Default)]
struct ThesisStepResults {
    candidate: [Vec<f64>; 3],
    weight: Vec<f64>,
    tangent: [Vec<f64>; 3],
}

impl ThesisStepResults {
    fn new(n: usize) -> ThesisStepResults {
        let coordinates = || [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        ThesisStepResults {
            candidate: coordinates(),
            weight: vec![0.0; n],
            tangent: coordinates(),
        }
    }
    fn candidate(&self, j: usize) -> Vec3 {
        let [x, y, z] = &self.candidate;
        [x[j], y[j], z[j]]
    }
}

impl Scratch {
    fn new(phases: &Phases) -> Scratch {
        let layout = phases.layout();
        let (thesis, level_steps) = match phases {
            Phases::Thesis { vertices, .. } => (true, vertices.level_steps + LANE_PADDING),
            Phases::Frames { .. } => (false, 0),
        };
        let ring = |n: usize, used: bool| if used { n } else { 0 };
        let corner_ring = |used| vec![0.0; ring(layout.corner_ring, used)];
        let face_ring = || vec![0.0; ring(layout.face_ring, thesis)];
        Scratch {
            normals: vec![[0.0; 3]; ring(layout.face_ring, !thesis)],
            normal_coordinates: [face_ring(), face_ring(), face_ring()],
            directions: [face_ring(), face_ring(), face_ring()],
            edge_directions: vec![[0.0; 3]; ring(layout.corner_ring, !thesis)],
            corner_cos: corner_ring(thesis),
            corner_sin: corner_ring(thesis),
            cos: [
                vec![0.0; ring(layout.window_corners + 1, !thesis)],
                vec![0.0; layout.window_steps],
            ],
            sin: [
                vec![0.0; ring(layout.window_corners + 1, !thesis)],
                vec![0.0; layout.window_steps],
            ],
            steps: ThesisStepResults::new(ring(layout.window_steps, thesis)),
            vertex_steps: ThesisStepResults::new(level_steps),
            wide: true,
            closure: None,
        }
    }

    /// The cosines and sines of the block's window, unless `current` is
    /// that window already. Those of the corners go to the corner ring where
    /// the form keeps one (the thesis form), and otherwise to the window's
    /// buffer from entry 1: entry 0 is the angle 0 of the corners left out.
    fn window_trig(&mut self, layout: &FaceLayout, block: &Block, t: f64, current: &mut usize) {
        if block.window == *current {
            return;
        }
        *current = block.window;
        let [cos_corners, cos_steps] = &mut self.cos;
        let [sin_corners, sin_steps] = &mut self.sin;
        let corners = block.window_corners.clone();
        if self.corner_cos.is_empty() {
            (cos_corners[0], sin_corners[0]) = (1.0, 0.0);
            let (cos, sin) = (&mut cos_corners[1..], &mut sin_corners[1..]);
            layout.corner_angle.cos_sin(corners, t, cos, sin);
        } else {
            // In two pieces where the window wraps around the ring (which
            // is at least a window long).
            let mask = layout.corner_ring - 1;
            let at = corners.start & mask;
            let split = corners.start + (layout.corner_ring - at).min(corners.len());
            let (cos, sin) = (&mut self.corner_cos, &mut self.corner_sin);
            layout
                .corner_angle
                .cos_sin(corners.start..split, t, &mut cos[at..], &mut sin[at..]);
            layout.corner_angle.cos_sin(split..corners.end, t, cos, sin);
        }
        layout
            .bend
            .cos_sin(block.window_steps.clone(), t, cos_steps, sin_steps);
    }
}

impl TwoPhasePlan {
    pub fn new(pair: &MorphPair, form: TwoPhaseForm) -> TwoPhasePlan {
        TwoPhasePlan::build(pair, form, true)
    }

    /// Phase 1 alone (for methods that rebuild the vertices their own way,
    /// from planes): [`TwoPhasePlan::face_normals`] works, evaluating does not.
    pub(super) fn normals_only(pair: &MorphPair, form: TwoPhaseForm) -> TwoPhasePlan {
        TwoPhasePlan::build(pair, form, false)
    }

    /// Each face's unit normal at t (phase 1), by face, using a workspace
    /// from [`Interpolator::workspace`].
    pub(super) fn face_normals(&self, t: f64, workspace: &mut Workspace, out: &mut [Vec3]) {
        let scratch = workspace
            .downcast_mut::<Scratch>()
            .expect("a workspace made by this plan");
        match &self.phases {
            Phases::Thesis { faces, .. } => self.thesis(t, faces, None, Some(out), scratch),
            Phases::Frames { faces, .. } => self.frames(t, faces, None, Some(out), scratch),
        }
    }

    fn build(pair: &MorphPair, form: TwoPhaseForm, with_vertices: bool) -> TwoPhasePlan {
        let connectivity = pair.connectivity().clone();
        let c = &*connectivity;
        let parameters = PairParameters::new(&pair.a, &pair.b);
        let start = start_halfedge(c, pair, &parameters);
        let first = |mesh: &crate::mesh::Mesh| -> Matrix3 {
            let n = mesh.face_normals()[c.face(start).index()];
            let e = mesh.outface_normals()[start.index()];
            [n, e, cross(n, e)]
        };
        let first_frame = first(&pair.a);
        let motion = FrameMotion::between(&first_frame, &first(&pair.b));
        let f0 = c.face(start).0;
        let f1 = c.face(c.twin(start)).0;
        let v0 = c.origin(start).0;
        let v1 = c.target(start).0;
        let in_window = |k: usize| (k / LEVEL_WINDOW) as u32;
        let phases = match form {
            TwoPhaseForm::Thesis => {
                let faces = breadth_first(
                    c.face_count(),
                    &[f0, f1],
                    |a, out| face_neighbours(c, a, out),
                    |a, done, out| thesis_face_pairs(c, a, done, out),
                );
                let (faces, levels) = by_level(faces, c.face_count(), in_window, |p| [p.b, p.c]);
                let (mut faces, face_slot, corner_slot) =
                    thesis_face_steps(c, &parameters, start, &faces, &levels);
                let vertices = with_vertices.then(|| {
                    let vertices = breadth_first(
                        c.vertex_count(),
                        &[v0, v1],
                        |a, out| vertex_neighbours(c, a, out),
                        |a, done, out| thesis_vertex_pairs(c, a, done, out),
                    );
                    let batch = thesis_vertex_batches(&faces.layout, &vertices, &face_slot);
                    let (vertices, levels) =
                        by_level(vertices, c.vertex_count(), |k| batch[k], |p| [p.b, p.c]);
                    let blocks = faces.layout.block_starts.len() - 1;
                    thesis_vertex_steps(
                        &parameters,
                        &[v0, v1],
                        &vertices,
                        &levels,
                        blocks,
                        &face_slot,
                        &corner_slot,
                    )
                });
                size_thesis_rings(&mut faces, vertices.as_ref());
                let vertices = vertices.unwrap_or_default();
                Phases::Thesis { faces, vertices }
            }
            TwoPhaseForm::Frames => {
                let faces = breadth_first(
                    c.face_count(),
                    &[f0],
                    |a, out| face_neighbours(c, a, out),
                    |a, done, out| frame_face_links(c, a, done, out),
                );
                let (faces, levels) = by_level(faces, c.face_count(), in_window, |p| [p.b, p.b]);
                let (mut faces, corner_slot) =
                    frame_face_steps(c, &parameters, &[f0], &faces, &levels);
                let vertices = with_vertices.then(|| {
                    let vertices = breadth_first(
                        c.vertex_count(),
                        &[v0],
                        |a, out| vertex_neighbours(c, a, out),
                        |a, done, out| frame_vertex_links(c, a, done, out),
                    );
                    frame_vertex_steps(&parameters, &[v0], &vertices, &faces, &corner_slot)
                });
                size_frame_rings(&mut faces, vertices.as_ref());
                let vertices = vertices.unwrap_or_default();
                Phases::Frames { faces, vertices }
            }
        };
        let e01 = c.edge(start).index();
        let mut start_bend = Stream::default();
        start_bend.push_delta(
            parameters.a.dihedral_angle[e01],
            parameters.dihedral_change()[e01],
        );
        let mut start_length = Stream::default();
        start_length.push(parameters.a.edge_length[e01], parameters.b.edge_length[e01]);
        let mut start_turn = Stream::default();
        start_turn.push(
            parameters.a.turning_angle[start.index()],
            parameters.b.turning_angle[start.index()],
        );
        TwoPhasePlan {
            form,
            connectivity: connectivity.clone(),
            start_bend,
            start_length,
            start_turn,
            first_frame,
            motion,
            phases,
            centroid: LerpedCentroid::new(pair),
            positions_a: pair.a.positions().to_vec(),
            positions_b: pair.b.positions().to_vec(),
            mean_edge_length: (mean(pair.a.edge_lengths()), mean(pair.b.edge_lengths())),
        }
    }

    /// Thesis form, both phases (phase 2 when `vertices` holds the steps
    /// and the output, positions by vertex id); normals into `normals_out`
    /// by face id when given. In eight-lane vectors where the CPU has them.
    fn thesis(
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
    fn thesis_in<L: Lanes>(
        &self,
        t: f64,
        faces: &ThesisFaceSteps,
        mut vertices: Option<(&ThesisVertexSteps, &mut [Vec3])>,
        mut normals_out: Option<&mut [Vec3]>,
        scratch: &mut Scratch,
    ) {
        let layout = &faces.layout;
        let rings = layout.rings();
        let n0 = self.motion.apply(t, self.first_frame[0]);
        let e01 = self.motion.apply(t, self.first_frame[1]);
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
                    // SAFETY: as below.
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

    /// Frame form, both phases (phase 2 when `vertices` holds the steps and
    /// the output, positions by vertex id); normals into `normals_out` by
    /// face id when given.
    fn frames(
        &self,
        t: f64,
        faces: &FrameFaceSteps,
        mut vertices: Option<(&FrameVertexSteps, &mut [Vec3])>,
        mut normals_out: Option<&mut [Vec3]>,
        scratch: &mut Scratch,
    ) {
        let layout = &faces.layout;
        let rings = layout.rings();
        let n0 = self.motion.apply(t, self.first_frame[0]);
        let tangent = self.motion.apply(t, self.first_frame[2]);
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
                    let mut n_sum = [0.0; 3];
                    let mut u_sum = [0.0; 3];
                    for i in steps.clone() {
                        let (na, ua) = frame_face_candidate(
                            faces,
                            &block,
                            rings,
                            i,
                            normals,
                            edge_directions,
                            cos,
                            sin,
                        );
                        n_sum = add(n_sum, na);
                        u_sum = add(u_sum, ua);
                    }
                    let (n, u) = orthonormal_pair(n_sum, u_sum);
                    normals[slot & rings.face] = n;
                    if let Some(acc) = closure {
                        for i in steps {
                            let (na, _) = frame_face_candidate(
                                faces,
                                &block,
                                rings,
                                i,
                                normals,
                                edge_directions,
                                cos,
                                sin,
                            );
                            acc.add_normal(na, n);
                        }
                    }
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
                let mut sum = [0.0; 3];
                for i in vertices.schedule.steps(k) {
                    let (along, against) =
                        frame_vertex_candidates(vertices, rings, i, t, edge_directions, out);
                    sum = add(sum, add(along, against));
                }
                let v = scale(sum, 0.5 / vertices.schedule.steps(k).len() as f64);
                out[vertices.schedule.element[1 + k] as usize] = v;
                if let Some(acc) = closure {
                    for i in vertices.schedule.steps(k) {
                        let (along, against) =
                            frame_vertex_candidates(vertices, rings, i, t, edge_directions, out);
                        acc.add_vertex(along, v);
                        acc.add_vertex(against, v);
                    }
                }
            }
        }
    }

    /// Both phases: the positions by vertex id into `out`, not yet placed
    /// at the lerped centroid.
    fn propagate(&self, t: f64, scratch: &mut Scratch, out: &mut [Vec3]) {
        match &self.phases {
            Phases::Thesis { faces, vertices } => {
                self.thesis(t, faces, Some((vertices, out)), None, scratch)
            }
            Phases::Frames { faces, vertices } => {
                self.frames(t, faces, Some((vertices, out)), None, scratch)
            }
        }
    }
}

/// What the thesis form's steps read of one block's angles: the corners'
/// cosines and sines from their ring, the steps' bends from the block.
struct ThesisAngles<'a> {
    block: &'a Block,
    rings: Rings,
    t: f64,
    corner_cos: &'a [f64],
    corner_sin: &'a [f64],
    bend_cos: &'a [f64],
    bend_sin: &'a [f64],
}

impl ThesisAngles<'_> {
    /// cos α and sin α of a corner.
    #[inline(always)]
    fn corner(&self, corner: u32) -> (f64, f64) {
        let k = corner as usize & self.rings.corner;
        (self.corner_cos[k], self.corner_sin[k])
    }
}

/// `|N_b × N_c|²` at or below which faces b and c count as coplanar: the
/// tangent of their edge is then taken from b's reference direction.
const COPLANAR: f64 = 1e-18;

fn set_coordinates(coordinates: &mut [Vec<f64>; 3], k: usize, v: Vec3) {
    for (axis, value) in coordinates.iter_mut().zip(v) {
        axis[k] = value;
    }
}

fn coordinates(coordinates: &[Vec<f64>; 3], k: usize) -> Vec3 {
    [coordinates[0][k], coordinates[1][k], coordinates[2][k]]
}

/// Eqs. 5.3–5.4 and the weight of Eq. 6.6 for the `L::WIDTH` steps from
/// `i`, into their entries of `out`. `T_{b,c} = N_b × N_c / sin l_bc`
/// (Eq. 5.2) is taken of unit length with the sign of sin l_bc; where b and
/// c are coplanar (`|N_b × N_c|²` at most [`COPLANAR`]) the step is redone
/// by [`coplanar_guard`].
///
/// # Safety
/// Steps `i..i + L::WIDTH` lie in the block of `angles`.
#[inline(always)]
unsafe fn thesis_face_lanes<L: Lanes>(
    steps: &ThesisFaceSteps,
    angles: &ThesisAngles,
    i: usize,
    normals: &[Vec<f64>; 3],
    directions: &[Vec<f64>; 3],
    out: &mut ThesisStepResults,
) {
    let t = L::splat(angles.t);
    let j = i - angles.block.window_steps.start;
    // SAFETY: the caller's contract; indices are taken within the rings.
    unsafe {
        let normal = |slots: &[u32]| {
            let (k, _) = L::load_index(slots.as_ptr().add(i), angles.rings.face as u32);
            gather3::<L>(normals, k)
        };
        let nb = normal(&steps.b);
        let nc = normal(&steps.c);
        let (corner, reversed) =
            L::load_index(steps.corner.as_ptr().add(i), angles.rings.corner as u32);
        let cos_alpha = L::gather(angles.corner_cos.as_ptr(), corner);
        let sin_theta = L::gather(angles.corner_sin.as_ptr(), corner).negate_where(reversed);
        let bend_bc = steps.bend_bc.lanes(i, t);
        let product = cross3(nb, nc);
        let squared = dot3(product, product);
        let tangent_bc = scale3(
            product,
            squared
                .reciprocal_sqrt()
                .negate_where(sine_is_negative(bend_bc)),
        );
        let cos_bend = L::load(angles.bend_cos.as_ptr().add(j));
        let sin_bend = L::load(angles.bend_sin.as_ptr().add(j));
        let (candidate, tangent_ba) =
            turn_and_bend(nb, tangent_bc, cos_alpha, sin_theta, cos_bend, sin_bend);
        let bend_ba = steps.layout.bend.lanes(i, t);
        let weight = bend_bc
            .abs()
            .mul(bend_ba.abs().max(L::splat(1e-9)).reciprocal());
        for axis in 0..3 {
            candidate[axis].store(out.candidate[axis].as_mut_ptr().add(j));
            tangent_ba[axis].store(out.tangent[axis].as_mut_ptr().add(j));
        }
        weight.store(out.weight.as_mut_ptr().add(j));
        // Rare: lanes where squared ≤ COPLANAR (or is NaN).
        let mut coplanar = !L::mask_bits(L::splat(COPLANAR).less(squared)) & ((1 << L::WIDTH) - 1);
        while coplanar != 0 {
            let lane = coplanar.trailing_zeros() as usize;
            coplanar &= coplanar - 1;
            coplanar_guard(steps, angles, i + lane, normals, directions, out);
        }
    }
}

/// The faces of the `L::WIDTH` slots from `slot`: each one's normal, the
/// weighted mean of its candidates (Eq. 6.6; their plain mean where every
/// weight is 0), and its reference direction, the reverse of the tangent
/// its first step turned about.
///
/// # Safety
/// The slots are computed faces of `block`.
#[inline(always)]
unsafe fn thesis_face_average<L: Lanes>(
    layout: &FaceLayout,
    block: &Block,
    slot: usize,
    steps: &ThesisStepResults,
    normals: &mut [Vec<f64>; 3],
    directions: &mut [Vec<f64>; 3],
) {
    let k = slot - layout.schedule.seeds();
    let offsets = &layout.schedule.offsets[k..k + L::WIDTH + 1];
    let most = offsets.windows(2).map(|w| w[1] - w[0]).max().unwrap_or(0);
    // SAFETY: the caller's contract: every face's steps are in the block's
    // window, the slots in the rings.
    unsafe {
        let start = L::load_indices(offsets.as_ptr());
        let end = L::load_indices(offsets.as_ptr().add(1));
        let local = L::offset(start, -(block.window_steps.start as i32));
        let zero = L::splat(0.0);
        let mut weighted = [zero; 3];
        let mut plain = [zero; 3];
        for m in 0..most as i32 {
            let on = L::index_less(L::offset(start, m), end);
            let index = L::offset(local, m);
            let candidate = gather3_where(&steps.candidate, index, on);
            let weight = L::gather_where(steps.weight.as_ptr(), index, on);
            weighted = scale_add3(candidate, weight, weighted);
            plain = add3(plain, candidate);
        }
        let sum = select3(
            L::splat(1e-24).less(dot3(weighted, weighted)),
            weighted,
            plain,
        );
        let squared = dot3(sum, sum);
        let normal = scale3(
            sum,
            L::select(zero.less(squared), squared.reciprocal_sqrt(), zero),
        );
        let mask = layout.face_ring - 1;
        let at = slot & mask;
        let to = L::consecutive(slot, mask);
        for axis in 0..3 {
            let direction = zero.sub(L::gather(steps.tangent[axis].as_ptr(), local));
            // Stored as they are unless the slots wrap around the ring.
            if at + L::WIDTH <= layout.face_ring {
                normal[axis].store(normals[axis].as_mut_ptr().add(at));
                direction.store(directions[axis].as_mut_ptr().add(at));
            } else {
                normal[axis].scatter(normals[axis].as_mut_ptr(), to);
                direction.scatter(directions[axis].as_mut_ptr(), to);
            }
        }
    }
}

/// Eq. 5.3, `e_ba = e_bc` turned by θ about `N_b`, and Eq. 5.4, `N_b`
/// turned by `l_ba` about `T_ba = N_b × e_ba`, written out on the
/// orthonormal frame {T_bc, e_bc, N_b} (N_b × e_bc = T_bc, T_ba × N_b = e_ba,
/// θ = ±(π − α): cos θ = −cos α): the candidate normal and `T_ba`.
#[inline(always)]
fn turn_and_bend<L: Lanes>(
    nb: Triple<L>,
    tangent_bc: Triple<L>,
    cos_alpha: L,
    sin_theta: L,
    cos_bend: L,
    sin_bend: L,
) -> (Triple<L>, Triple<L>) {
    let e_bc = cross3(tangent_bc, nb);
    let minus_cos = L::splat(0.0).sub(cos_alpha);
    let e_ba = scale_add3(e_bc, minus_cos, scale3(tangent_bc, sin_theta));
    let tangent_ba = sub3(scale3(tangent_bc, minus_cos), scale3(e_bc, sin_theta));
    let candidate = scale_add3(nb, cos_bend, scale3(e_ba, sin_bend));
    (candidate, tangent_ba)
}

/// Step `i` again where faces b and c are coplanar: the tangent of the edge
/// b–c is b's reference direction (made perpendicular to `N_b`) turned about
/// `N_b` by the interpolated turning angle between the two edges in b.
fn coplanar_guard(
    steps: &ThesisFaceSteps,
    angles: &ThesisAngles,
    i: usize,
    normals: &[Vec<f64>; 3],
    directions: &[Vec<f64>; 3],
    out: &mut ThesisStepResults,
) {
    let b = steps.b[i] as usize & angles.rings.face;
    let nb = coordinates(normals, b);
    let reference = coordinates(directions, b);
    let reference = normalize_fast(sub(reference, scale(nb, dot(reference, nb))));
    let (s, c) = steps.guard_turn.get(i, angles.t).sin_cos();
    let tangent_bc = rotate_perpendicular(nb, c, s, reference);
    let corner = steps.corner[i];
    let (cos_alpha, sin_alpha) = angles.corner(corner & !FLAG);
    let sin_theta = if corner & FLAG != 0 {
        -sin_alpha
    } else {
        sin_alpha
    };
    let j = i - angles.block.window_steps.start;
    let (candidate, tangent_ba) = turn_and_bend::<f64>(
        nb,
        tangent_bc,
        cos_alpha,
        sin_theta,
        angles.bend_cos[j],
        angles.bend_sin[j],
    );
    for axis in 0..3 {
        out.candidate[axis][j] = candidate[axis];
        out.tangent[axis][j] = tangent_ba[axis];
    }
}

/// `n` along `n_sum` and `u` along the part of `u_sum` perpendicular to it,
/// both of unit length. The perpendicular part is taken from the sums as
/// they are (scaled by |n_sum|²), so its length does not wait for `n`.
#[inline(always)]
fn orthonormal_pair(n_sum: Vec3, u_sum: Vec3) -> (Vec3, Vec3) {
    let squared = dot(n_sum, n_sum);
    let perpendicular = sub(scale(u_sum, squared), scale(n_sum, dot(u_sum, n_sum)));
    (normalize_fast(n_sum), normalize_fast(perpendicular))
}

/// A face's candidate frame from computed neighbour b (step `i`): the
/// shared edge's direction in b, bent about it by the dihedral angle, and
/// the first half-edge of a placed back by the edge's turning angle in a.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn frame_face_candidate(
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

/// Eq. 6.2 for the `L::WIDTH` vertex steps from `i`: each candidate
/// position `v_b + l̃_ba R_N(θ̃) e_bc` and its weight `l̃_bc / l̃_ba` (Eq. 6.5).
/// `e_bc` is the unit direction from the computed b to the computed c, which
/// need not lie in the face's plane.
///
/// # Safety
/// Steps `i..i + L::WIDTH` are in the streams (with their padding);
/// `positions` holds every vertex's coordinates.
#[inline(always)]
unsafe fn thesis_vertex_candidates<L: Lanes>(
    steps: &ThesisVertexSteps,
    angles: &ThesisAngles,
    i: usize,
    normals: &[Vec<f64>; 3],
    positions: *const f64,
) -> (Triple<L>, L) {
    let t = L::splat(angles.t);
    let zero = L::splat(0.0);
    // SAFETY: the caller's contract; indices are taken within the rings.
    unsafe {
        let position = |vertices: &[u32]| {
            let (k, _) = L::load_index(vertices.as_ptr().add(i), !FLAG);
            gather_interleaved::<L>(positions, k)
        };
        let vb = position(&steps.b);
        let e = sub3(position(&steps.c), vb);
        let squared = dot3(e, e);
        let (face, _) = L::load_index(steps.face.as_ptr().add(i), angles.rings.face as u32);
        let normal = gather3(normals, face);
        let (corner, counter_clockwise) =
            L::load_index(steps.corner.as_ptr().add(i), angles.rings.corner as u32);
        let cos_alpha = L::gather(angles.corner_cos.as_ptr(), corner);
        let sin_theta =
            L::gather(angles.corner_sin.as_ptr(), corner).negate_where(counter_clockwise);
        // R e_bc = R e / |e| (R is linear): the rotation need not wait for
        // the length, which is on the path from one vertex to the next.
        let turned = rotate_by(normal, cos_alpha, sin_theta, e);
        let l_ba = steps.length_ba.lanes(i, t);
        let along = L::select(zero.less(squared), squared.reciprocal_sqrt(), zero).mul(l_ba);
        let candidate = scale_add3(turned, along, vb);
        let weight = steps.length_bc.lanes(i, t).mul(l_ba.reciprocal());
        (candidate, weight)
    }
}

/// The candidates and weights of the `L::WIDTH` vertex steps from `i`,
/// into the results from entry `i − first`.
///
/// # Safety
/// As [`thesis_vertex_candidates`], and the results hold those entries.
#[inline(always)]
unsafe fn vertex_steps_into<L: Lanes>(
    vertices: &ThesisVertexSteps,
    angles: &ThesisAngles,
    i: usize,
    first: usize,
    normals: &[Vec<f64>; 3],
    positions: *const f64,
    results: &mut ThesisStepResults,
) {
    let j = i - first;
    // SAFETY: the caller's contract.
    unsafe {
        let (candidate, weight) =
            thesis_vertex_candidates::<L>(vertices, angles, i, normals, positions);
        for (value, axis) in candidate.into_iter().zip(&mut results.candidate) {
            value.store(axis.as_mut_ptr().add(j));
        }
        weight.store(results.weight.as_mut_ptr().add(j));
    }
}

/// A vertex from its steps (at most `L::WIDTH` of them), its weighted mean
/// summed across the lanes without a round trip through memory.
///
/// # Safety
/// As [`thesis_vertex_candidates`] for the steps from `steps.start`.
#[inline(always)]
unsafe fn vertex_alone<L: Lanes>(
    vertices: &ThesisVertexSteps,
    angles: &ThesisAngles,
    steps: Range<usize>,
    normals: &[Vec<f64>; 3],
    positions: *const f64,
) -> Vec3 {
    // SAFETY: the caller's contract; WIDTH ≤ 8 numbers.
    let (candidate, weight, lanes) = unsafe {
        let (candidate, weight) =
            thesis_vertex_candidates::<L>(vertices, angles, steps.start, normals, positions);
        (candidate, weight, L::load(LANE_NUMBERS.as_ptr()))
    };
    let on = lanes.less(L::splat(steps.len() as f64));
    let zero = L::splat(0.0);
    // Selected after the product: lanes past the vertex's steps may read
    // anything, even NaN.
    let weighted = select3(on, scale3(candidate, weight), [zero; 3]);
    let sum = [weighted[0].sum(), weighted[1].sum(), weighted[2].sum()];
    let total_weight = L::select(on, weight, zero).sum();
    scale(sum, 1.0 / total_weight)
}

/// The lanes' numbers, 0 to 7.
const LANE_NUMBERS: [f64; 8] = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0];

/// A vertex's two candidates from computed neighbour b (link `i`): along
/// the edge's half-edge b → a in one face and back along a → b in the other.
#[inline(always)]
fn frame_vertex_candidates(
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

/// Spread of the candidates around each averaged normal (angles) and
/// vertex (distances), summed over one evaluation.
#[derive(Debug, Clone, Copy, Default)]
struct ClosureAccumulator {
    normal_sum: f64,
    normal_max: f64,
    normals: usize,
    vertex_sum: f64,
    vertex_max: f64,
    vertices: usize,
}

impl ClosureAccumulator {
    fn add_normal(&mut self, candidate: Vec3, average: Vec3) {
        let angle = norm(cross(candidate, average)).atan2(dot(candidate, average));
        self.normal_sum += angle;
        self.normal_max = self.normal_max.max(angle);
        self.normals += 1;
    }
    fn add_vertex(&mut self, candidate: Vec3, average: Vec3) {
        let distance = norm(sub(candidate, average));
        self.vertex_sum += distance;
        self.vertex_max = self.vertex_max.max(distance);
        self.vertices += 1;
    }
}

impl Interpolator for TwoPhasePlan {
    fn method(&self) -> Method {
        match self.form {
            TwoPhaseForm::Thesis => Method::TwoPhase,
            TwoPhaseForm::Frames => Method::TwoPhaseFrames,
        }
    }

    fn connectivity(&self) -> &Arc<Connectivity> {
        &self.connectivity
    }

    fn workspace(&self) -> Workspace {
        Box::new(Scratch::new(&self.phases))
    }

    fn closure(&self, t: f64) -> Option<Closure> {
        let mut workspace = self.workspace();
        let scratch = workspace.downcast_mut::<Scratch>()?;
        scratch.closure = Some(ClosureAccumulator::default());
        let mut positions = vec![[0.0; 3]; self.connectivity.vertex_count()];
        self.propagate(t, scratch, &mut positions);
        let acc = scratch.closure.take()?;
        let length = lerp_scalar(self.mean_edge_length.0, self.mean_edge_length.1, t);
        let mean = |sum: f64, n: usize| if n > 0 { sum / n as f64 } else { 0.0 };
        Some(Closure {
            normal_mean: mean(acc.normal_sum, acc.normals),
            normal_max: acc.normal_max,
            vertex_mean: mean(acc.vertex_sum, acc.vertices) / length,
            vertex_max: acc.vertex_max / length,
        })
    }

    fn evaluate_with(&self, t: f64, workspace: &mut Workspace, out: &mut [Vec3]) {
        if copy_end(t, &self.positions_a, &self.positions_b, out) {
            return;
        }
        let scratch = workspace
            .downcast_mut::<Scratch>()
            .expect("a workspace made by this plan");
        self.propagate(t, scratch, out);
        self.centroid.place(t, out);
    }
}

// ---- from topology to streams ----------------------------------------------------

/// The thesis form's face steps, the slot of every face and of every corner.
fn thesis_face_steps(
    c: &Connectivity,
    p: &PairParameters,
    start: HalfedgeId,
    propagation: &Propagation<FacePair>,
    levels: &[u64],
) -> (ThesisFaceSteps, Vec<u32>, Vec<u32>) {
    let seeds = [c.face(start).0, c.face(c.twin(start)).0];
    let (layout, slot, corner_slot) = FaceLayout::new(c, &seeds, propagation, levels, false, |h| {
        (p.a.interior_angle[h], p.b.interior_angle[h])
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
        bend_bc: Stream::with_capacity(n),
        guard_turn: Stream::with_capacity(n),
    };
    for pair in &propagation.pairs {
        steps.b.push(slot[pair.b as usize]);
        steps.c.push(slot[pair.c as usize]);
        steps
            .corner
            .push(flagged(corner_slot[pair.corner as usize], pair.sign < 0.0));
        let (ba, bc) = (pair.edge_ba as usize, pair.edge_bc as usize);
        steps
            .layout
            .bend
            .push_delta(p.a.dihedral_angle[ba], p.dihedral_change()[ba]);
        steps
            .bend_bc
            .push_delta(p.a.dihedral_angle[bc], p.dihedral_change()[bc]);
        let (to, from) = (
            pair.halfedge_bc as usize,
            reference[pair.b as usize] as usize,
        );
        steps.guard_turn.push(
            p.a.turning_angle[to] - p.a.turning_angle[from],
            p.b.turning_angle[to] - p.b.turning_angle[from],
        );
    }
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
fn thesis_vertex_batches(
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
const VERTEX_WINDOW: usize = 1024;

/// The thesis form's vertex steps from the propagation ordered by level
/// within windows (`levels`: per position, window and level, ascending; a
/// window is numbered by the block after which it is placed).
fn thesis_vertex_steps(
    p: &PairParameters,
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
        length_ba: Stream::with_capacity(n),
        length_bc: Stream::with_capacity(n),
        placed: vec![0; blocks],
        levels: Vec::new(),
        level_steps: 0,
    };
    for pair in &propagation.pairs {
        steps.b.push(lanes::interleaved_offset(pair.b));
        steps.c.push(lanes::interleaved_offset(pair.c));
        steps.face.push(face_slot[pair.face as usize]);
        steps
            .corner
            .push(flagged(corner_slot[pair.corner as usize], pair.sign < 0.0));
        let (ba, bc) = (pair.edge_ba as usize, pair.edge_bc as usize);
        steps
            .length_ba
            .push(p.a.edge_length[ba], p.b.edge_length[ba]);
        steps
            .length_bc
            .push(p.a.edge_length[bc], p.b.edge_length[bc]);
    }
    for _ in 0..LANE_PADDING {
        steps.b.push(0);
        steps.c.push(0);
        steps.face.push(0);
        steps.corner.push(0);
        steps.length_ba.push(1.0, 1.0);
        steps.length_bc.push(1.0, 1.0);
    }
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

/// The frame form's face steps, and the corner slot of every half-edge.
fn frame_face_steps(
    c: &Connectivity,
    p: &PairParameters,
    seeds: &[u32],
    propagation: &Propagation<FaceLink>,
    levels: &[u64],
) -> (FrameFaceSteps, Vec<u32>) {
    let (layout, slot, corner_slot) = FaceLayout::new(c, seeds, propagation, levels, true, |h| {
        (p.a.turning_angle[h], p.b.turning_angle[h])
    });
    let n = propagation.pairs.len();
    let mut steps = FrameFaceSteps {
        layout,
        b: Vec::with_capacity(n),
        corner_b: Vec::with_capacity(n),
        turn_a: Vec::with_capacity(n),
    };
    for link in &propagation.pairs {
        steps.b.push(slot[link.b as usize]);
        steps.corner_b.push(corner_slot[link.halfedge_b as usize]);
        let a = c.face(HalfedgeId(link.halfedge_a));
        let first = c.face_range(a).start == link.halfedge_a as usize;
        // Entry of ha = its corner slot less the faces up to and with a.
        let entry = corner_slot[link.halfedge_a as usize] - slot[a.index()];
        steps.turn_a.push(if first { 0 } else { entry });
        let e = link.edge as usize;
        steps
            .layout
            .bend
            .push_delta(p.a.dihedral_angle[e], p.dihedral_change()[e]);
    }
    steps.layout.size_blocks();
    (steps, corner_slot)
}

fn frame_vertex_steps(
    p: &PairParameters,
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
        length: Stream::with_capacity(n),
        ready: Vec::with_capacity(propagation.order.len()),
    };
    for link in &propagation.pairs {
        steps.b.push(link.b);
        steps.along.push(corner_slot[link.along as usize]);
        steps.against.push(corner_slot[link.against as usize]);
        let e = link.edge as usize;
        steps.length.push(p.a.edge_length[e], p.b.edge_length[e]);
    }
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

/// The thesis form's rings: a face step reads the normals of b and c (and
/// b's reference direction) before its own are written, and b's corner,
/// whose cosine and sine were written with b's block; a vertex reads its
/// face's normal and corner when it is placed.
fn size_thesis_rings(faces: &mut ThesisFaceSteps, vertices: Option<&ThesisVertexSteps>) {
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

/// The frame form's rings: a face step reads b's normal and the shared
/// edge's direction in b; a vertex reads its links' edge directions when it
/// is placed.
fn size_frame_rings(faces: &mut FrameFaceSteps, vertices: Option<&FrameVertexSteps>) {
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

/// The start edge (thesis §5.2.1): maximal `min(l^A, l^B)`, ties (within
/// 1e-9 rad) to the lowest edge index; its half-edge from the smaller vertex.
/// Only edges defined on both sides compete — of positive length, between
/// faces that are not degenerate against it — which every edge of a valid
/// mesh is; under a general correspondence the first frame must not be an
/// approximated one.
fn start_halfedge(c: &Connectivity, pair: &MorphPair, p: &PairParameters) -> HalfedgeId {
    let defined = |mesh: &crate::mesh::Mesh, e: usize| {
        let h = c.edge_halfedge(EdgeId::new(e));
        let (areas, length) = (mesh.face_areas(), mesh.edge_lengths()[e]);
        let least = crate::mesh::DEGENERATE_RELATIVE_AREA * length * length;
        length > 0.0 && areas[c.face(h).index()] > least && areas[c.face(c.twin(h)).index()] > least
    };
    let score = |e: usize| {
        if defined(&pair.a, e) && defined(&pair.b, e) {
            p.a.dihedral_angle[e].min(p.b.dihedral_angle[e])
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

fn face_neighbours(c: &Connectivity, a: u32, out: &mut Vec<u32>) {
    for h in c.face_range(FaceId(a)) {
        out.push(c.face(c.twin(HalfedgeId::new(h))).0);
    }
}

fn vertex_neighbours(c: &Connectivity, a: u32, out: &mut Vec<u32>) {
    for h in c.outgoing(VertexId(a)) {
        out.push(c.target(h).0);
    }
}

fn thesis_face_pairs(c: &Connectivity, a: u32, done: &[bool], out: &mut Vec<FacePair>) {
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

fn frame_face_links(c: &Connectivity, a: u32, done: &[bool], out: &mut Vec<FaceLink>) {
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

fn thesis_vertex_pairs(c: &Connectivity, a: u32, done: &[bool], out: &mut Vec<VertexPair>) {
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

fn frame_vertex_links(c: &Connectivity, a: u32, done: &[bool], out: &mut Vec<VertexLink>) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Mesh;
    use crate::test_meshes::sphere;

    /// A round sphere, and the same twisted about its axis and stretched.
    fn sphere_pair(rings: usize, segments: usize) -> MorphPair {
        let (c, points) = sphere(rings, segments, 0.0);
        let c = Arc::new(c);
        let twisted = points
            .iter()
            .map(|&[x, y, z]| {
                let (s, c) = (1.1 * z).sin_cos();
                [x * c - y * s, x * s + y * c, 1.3 * z]
            })
            .collect();
        let a = Mesh::with_connectivity(c.clone(), points).unwrap();
        let b = Mesh::with_connectivity(c, twisted).unwrap();
        MorphPair::new(Arc::new(a), Arc::new(b)).unwrap()
    }

    /// A sphere pushed out onto a cube (flat sides: neighbouring faces
    /// coplanar at both ends, where the thesis form's guard decides), and
    /// the same stretched.
    fn cube_pair(rings: usize, segments: usize) -> MorphPair {
        let (c, points) = sphere(rings, segments, 0.0);
        let c = Arc::new(c);
        let cube: Vec<Vec3> = points
            .iter()
            .map(|&p| scale(p, 1.0 / p.iter().fold(0.0f64, |m, x| m.max(x.abs()))))
            .collect();
        let stretched = cube
            .iter()
            .map(|&[x, y, z]| [x, 1.2 * y, 0.8 * z])
            .collect();
        let a = Mesh::with_connectivity(c.clone(), cube).unwrap();
        let b = Mesh::with_connectivity(c, stretched).unwrap();
        MorphPair::new(Arc::new(a), Arc::new(b)).unwrap()
    }

    /// The thesis form's steps in eight-lane vectors (where the CPU has
    /// them) give what plain lanes give: up to rounding on a smooth mesh.
    /// On flat sides the normals drift apart by rounding, so `N_b × N_c`
    /// points anywhere (1e-11 to 1e-6 rad between neighbours on this cube)
    /// and the guard takes over at a threshold that rounding moves steps
    /// across: the thesis's rule is ill-conditioned there, and the two agree
    /// only to about 1e-7.
    #[test]
    fn wide_lanes_give_what_plain_lanes_give() {
        for (pair, tolerance) in [(sphere_pair(30, 60), 1e-11), (cube_pair(30, 60), 1e-5)] {
            let plan = TwoPhasePlan::new(&pair, TwoPhaseForm::Thesis);
            let n = pair.a.vertex_count();
            for t in [0.25, 0.5, 0.9] {
                let mut results = Vec::new();
                for wide in [false, true] {
                    let mut workspace = plan.workspace();
                    workspace.downcast_mut::<Scratch>().unwrap().wide = wide;
                    let mut out = vec![[0.0; 3]; n];
                    plan.evaluate_with(t, &mut workspace, &mut out);
                    results.push(out);
                }
                let largest = results[0]
                    .iter()
                    .zip(&results[1])
                    .map(|(p, w)| norm(sub(*p, *w)))
                    .fold(0.0, f64::max);
                assert!(largest < tolerance, "t = {t}: lanes differ by {largest}");
                assert!(results[1].iter().flatten().all(|v| v.is_finite()));
            }
        }
    }

    /// A pose pair from the public data beside the repository, when there.
    fn public_pair(folder: &str, a: &str, b: &str) -> Option<MorphPair> {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../../shared/data")
            .join(folder);
        let load = |name: &str| {
            let options = tobj::LoadOptions::default();
            let (models, _) = tobj::load_obj(dir.join(name), &options).ok()?;
            let mesh = &models.first()?.mesh;
            let points: Vec<Vec3> = mesh
                .positions
                .chunks(3)
                .map(|p| [p[0], p[1], p[2]])
                .collect();
            let faces: Vec<i64> = mesh.indices.iter().map(|&v| v as i64).collect();
            let arities = if mesh.face_arities.is_empty() {
                vec![3; faces.len() / 3]
            } else {
                mesh.face_arities.clone()
            };
            let offsets: Vec<i64> = std::iter::once(0)
                .chain(arities.iter().scan(0i64, |end, &n| {
                    *end += n as i64;
                    Some(*end)
                }))
                .collect();
            Some((points, offsets, faces))
        };
        let (points, offsets, faces) = load(a)?;
        let (pose, _, _) = load(b)?;
        let (a, _) = Mesh::from_csr(points, &offsets, &faces).ok()?;
        let b = Mesh::with_connectivity(a.connectivity().clone(), pose).ok()?;
        MorphPair::new(Arc::new(a), Arc::new(b)).ok()
    }

    /// On the cheburashka poses the corner ring once came out half the size
    /// its vertex reads need (sized against the end of a vertex's block, when
    /// a window's corners are all written at once); on spheres the face
    /// steps' reads reach further back and hide such a mistake. Skipped
    /// without the public data.
    #[test]
    fn rings_hold_on_the_cheburashka_poses() {
        let Some(pair) = public_pair(
            "cheburashka-poses",
            "cheburashka.obj",
            "cheburashka__cheburashka-01.obj",
        ) else {
            eprintln!("skipped: the public cheburashka poses are not there");
            return;
        };
        let ringed = TwoPhasePlan::new(&pair, TwoPhaseForm::Thesis);
        let mut whole = TwoPhasePlan::new(&pair, TwoPhaseForm::Thesis);
        whole_rings(&mut whole);
        let n = pair.a.vertex_count();
        let (mut x, mut y) = (vec![[0.0; 3]; n], vec![[0.0; 3]; n]);
        ringed.evaluate_into(0.5, &mut x);
        whole.evaluate_into(0.5, &mut y);
        assert_eq!(x, y);
    }

    fn whole_rings(plan: &mut TwoPhasePlan) {
        let layout = match &mut plan.phases {
            Phases::Thesis { faces, .. } => &mut faces.layout,
            Phases::Frames { faces, .. } => &mut faces.layout,
        };
        layout.face_ring = layout.face_count().next_power_of_two();
        layout.corner_ring = layout.corner_count().next_power_of_two();
    }

    /// The rings are sized in the plan to what is read; a ring too small
    /// would overwrite a normal or a direction before its last reader. On a
    /// mesh large enough for the rings to wrap, the result is the same to the
    /// bit as with arrays of the whole mesh.
    #[test]
    fn rings_give_the_same_result_as_whole_arrays() {
        let pair = sphere_pair(60, 120);
        let faces = pair.connectivity().face_count();
        for form in [TwoPhaseForm::Thesis, TwoPhaseForm::Frames] {
            let ringed = TwoPhasePlan::new(&pair, form);
            let layout = ringed.phases.layout();
            assert!(
                layout.face_ring < faces,
                "{form:?}: the face ring ({}) does not wrap ({faces} faces)",
                layout.face_ring
            );
            assert!(
                layout.corner_ring < 3 * faces,
                "{form:?}: the corner ring does not wrap"
            );
            let mut whole = TwoPhasePlan::new(&pair, form);
            whole_rings(&mut whole);
            let n = pair.a.vertex_count();
            for t in [0.3, 0.7] {
                let (mut x, mut y) = (vec![[0.0; 3]; n], vec![[0.0; 3]; n]);
                ringed.evaluate_into(t, &mut x);
                whole.evaluate_into(t, &mut y);
                assert_eq!(x, y, "{form:?} at t = {t}");
                let (mut m, mut w) = (vec![[0.0; 3]; faces], vec![[0.0; 3]; faces]);
                ringed.face_normals(t, &mut ringed.workspace(), &mut m);
                whole.face_normals(t, &mut whole.workspace(), &mut w);
                assert_eq!(m, w, "{form:?} normals at t = {t}");
                assert!(x.iter().flatten().all(|v| v.is_finite()));
            }
        }
    }
}
