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
//! F^B (DESIGN.md §4.2: K(t) moves the whole frame, so `N0(t) = K(t) N0^A`),
//! `v0` is put at the origin and `v1 = v0 + l̃01(t) T01(t)`. Finally the
//! in-between is translated so that its volume centroid is the lerp of the
//! end centroids (instead of the thesis's lerped v0): the same invariances,
//! but no drift of the whole shape towards the side v0 is on. At t = 0 and
//! t = 1 the inputs are returned exactly.

use super::propagation::{breadth_first, Propagation};
use super::{
    copy_end, mean, place_at_lerped_centroid, Closure, Interpolator, Method, MorphPair, Workspace,
};
use crate::geometry::rotation::{rotate, rotate_by, rotate_perpendicular, FrameMotion, Matrix3};
use crate::geometry::trig;
use crate::geometry::vector::{
    add, cross, dot, lerp_scalar, norm, normalize, normalize_fast, scale, sub, Vec3,
};
use crate::intrinsic::PairParameters;
use crate::mesh::{Connectivity, EdgeId, FaceId, HalfedgeId, VertexId};
use std::f64::consts::PI;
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
// Evaluation walks the computation order once per phase. Elements are kept
// in *slots* (their position in the order), so the elements a step reads were
// computed shortly before and are still in cache, and every step's
// parameters sit in streams in step order: one frame reads the plan
// front to back.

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
    #[inline]
    fn value(&self, t: f64) -> f64 {
        self.a[0] + t * self.delta[0]
    }
    fn with_capacity(n: usize) -> Stream {
        Stream {
            a: Vec::with_capacity(n),
            delta: Vec::with_capacity(n),
        }
    }
    #[inline]
    fn at(&self, t: f64, out: &mut [f64]) {
        for ((o, &a), &d) in out.iter_mut().zip(&self.a).zip(&self.delta) {
            *o = a + t * d;
        }
    }
    fn len(&self) -> usize {
        self.a.len()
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
    fn steps(&self, k: usize) -> std::ops::Range<usize> {
        self.offsets[k] as usize..self.offsets[k + 1] as usize
    }
    fn computed(&self) -> usize {
        self.offsets.len() - 1
    }
}

/// Thesis phase 1 steps (Eqs. 5.3, 5.4, 6.6).
#[derive(Debug, Clone, Default)]
struct ThesisFaceSteps {
    schedule: Schedule,
    /// Slots of b and c.
    b: Vec<u32>,
    c: Vec<u32>,
    /// The signed outface angle θ = ±(π − α) at b (Eq. 5.5).
    outface: Stream,
    bend_ba: Stream,
    bend_bc: Stream,
    /// For the coplanar guard: the turning angle in b from b's reference
    /// edge to the edge b–c.
    guard_turn: Stream,
}

/// Thesis phase 2 steps (Eqs. 6.2, 6.5).
#[derive(Debug, Clone, Default)]
struct ThesisVertexSteps {
    schedule: Schedule,
    b: Vec<u32>,
    c: Vec<u32>,
    /// Slot of the face in phase 1's order.
    face: Vec<u32>,
    /// The signed interior angle θ̃ = ±α at b (Eq. 6.3).
    interior: Stream,
    length_ba: Stream,
    length_bc: Stream,
}

/// Frame form phase 1 steps. The half-edges of the face in slot `s` have
/// the *corner slots* `corners[s]..corners[s + 1]` (in the face's order), so
/// a block of consecutive faces owns one range of corners.
#[derive(Debug, Clone, Default)]
struct FrameFaceSteps {
    schedule: Schedule,
    corners: Vec<u32>,
    /// Per corner slot: the turning angle of its half-edge in its face.
    turn: Stream,
    /// Per step: b's slot, the corner slots of the shared edge in b and in
    /// a, and the edge's dihedral angle.
    b: Vec<u32>,
    corner_b: Vec<u32>,
    corner_a: Vec<u32>,
    bend: Stream,
    /// The most corners and steps of one block of faces.
    block_corners: usize,
    block_steps: usize,
    /// Sizes (powers of two) of the rings that hold the normals by face slot
    /// and the edge directions by corner slot: an element is read only
    /// shortly after it is computed, so a ring that stays in cache replaces
    /// arrays of the whole mesh that would be written back to memory.
    face_ring: usize,
    corner_ring: usize,
}

/// Frame form phase 2 links.
#[derive(Debug, Clone, Default)]
struct FrameVertexSteps {
    schedule: Schedule,
    /// Per link: b's vertex id (positions are written to the output as they
    /// are computed and read back from it).
    b: Vec<u32>,
    /// Corner slots of the half-edges b → a and a → b.
    along: Vec<u32>,
    against: Vec<u32>,
    length: Stream,
    /// Per computed vertex: how many face slots must be done before it
    /// (one more than the last face slot its links read).
    ready: Vec<u32>,
}

/// Faces per block of the frame form. A block's cosines and sines are taken
/// in one vectorised pass into buffers that stay in the first-level cache,
/// and the vertices that only need the faces done so far are placed right
/// after it, while those faces' edge directions are still in cache.
const FACE_BLOCK: usize = 256;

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
    centroid_a: Vec3,
    centroid_b: Vec3,
    positions_a: Vec<Vec3>,
    positions_b: Vec<Vec3>,
    /// Mean edge length of A and of B: the unit of the vertex closure.
    mean_edge_length: (f64, f64),
}

/// Per-evaluation memory: elements by slot, and each step's interpolated
/// angles with their cosines and sines (computed in one vectorised pass).
struct Scratch {
    normals: Vec<Vec3>,
    directions: Vec<Vec3>,
    /// Frame form: each half-edge's direction, in a ring by corner slot.
    edge_directions: Vec<Vec3>,
    positions: Vec<Vec3>,
    /// Three angle channels per step, with cosine and sine, and one more
    /// value channel (a length or a weight).
    angle: [Vec<f64>; 3],
    cos: [Vec<f64>; 3],
    sin: [Vec<f64>; 3],
    value: [Vec<f64>; 2],
    /// Collected only by [`Interpolator::closure`].
    closure: Option<ClosureAccumulator>,
}

impl Scratch {
    fn new(faces: usize, vertices: usize, corners: usize, steps: usize) -> Scratch {
        let buffer = || vec![0.0; steps];
        Scratch {
            normals: vec![[0.0; 3]; faces],
            directions: vec![[0.0; 3]; faces],
            edge_directions: vec![[0.0; 3]; corners],
            positions: vec![[0.0; 3]; vertices],
            angle: [buffer(), buffer(), buffer()],
            cos: [buffer(), buffer(), buffer()],
            sin: [buffer(), buffer(), buffer()],
            value: [buffer(), buffer()],
            closure: None,
        }
    }

    /// Interpolates `stream` into angle channel `k` and takes cos and sin.
    fn trig(&mut self, k: usize, stream: &Stream, t: f64) {
        let n = stream.len();
        stream.at(t, &mut self.angle[k][..n]);
        trig::cos_sin(
            &self.angle[k][..n],
            &mut self.cos[k][..n],
            &mut self.sin[k][..n],
        );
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
        let schedule = match &self.phases {
            Phases::Thesis { faces, .. } => {
                self.thesis_normals(t, faces, scratch);
                &faces.schedule
            }
            Phases::Frames { faces, .. } => {
                self.frames(t, faces, None, Some(out), scratch);
                return;
            }
        };
        for (slot, &f) in schedule.element.iter().enumerate() {
            out[f as usize] = scratch.normals[slot];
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
        let phases = match form {
            TwoPhaseForm::Thesis => {
                let faces = breadth_first(
                    c.face_count(),
                    &[f0, f1],
                    |a, out| face_neighbours(c, a, out),
                    |a, done, out| thesis_face_pairs(c, a, done, out),
                );
                let (faces, face_slot) = thesis_face_steps(c, &parameters, start, &faces);
                let vertices = if with_vertices {
                    let vertices = breadth_first(
                        c.vertex_count(),
                        &[v0, v1],
                        |a, out| vertex_neighbours(c, a, out),
                        |a, done, out| thesis_vertex_pairs(c, a, done, out),
                    );
                    thesis_vertex_steps(&parameters, &[v0, v1], &vertices, &face_slot)
                } else {
                    ThesisVertexSteps::default()
                };
                Phases::Thesis { faces, vertices }
            }
            TwoPhaseForm::Frames => {
                let faces = breadth_first(
                    c.face_count(),
                    &[f0],
                    |a, out| face_neighbours(c, a, out),
                    |a, done, out| frame_face_links(c, a, done, out),
                );
                let (mut faces, corner_slot) = frame_face_steps(c, &parameters, &[f0], &faces);
                let vertices = if with_vertices {
                    let vertices = breadth_first(
                        c.vertex_count(),
                        &[v0],
                        |a, out| vertex_neighbours(c, a, out),
                        |a, done, out| frame_vertex_links(c, a, done, out),
                    );
                    Some(frame_vertex_steps(
                        &parameters,
                        &[v0],
                        &vertices,
                        &faces,
                        &corner_slot,
                    ))
                } else {
                    None
                };
                size_rings(&mut faces, vertices.as_ref());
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
            centroid_a: pair.a.centroid(),
            centroid_b: pair.b.centroid(),
            positions_a: pair.a.positions().to_vec(),
            positions_b: pair.b.positions().to_vec(),
            mean_edge_length: (mean(pair.a.edge_lengths()), mean(pair.b.edge_lengths())),
        }
    }

    /// Phase 1, thesis form: unit normals by face slot.
    fn thesis_normals(&self, t: f64, steps: &ThesisFaceSteps, scratch: &mut Scratch) {
        let n0 = self.motion.apply(t, self.first_frame[0]);
        let e01 = self.motion.apply(t, self.first_frame[1]);
        let tangent01 = cross(n0, e01);
        scratch.normals[0] = n0;
        scratch.normals[1] = rotate(tangent01, self.start_bend.value(t), n0);
        // Reference edges: h01 in f0 and its twin in f1.
        scratch.directions[0] = tangent01;
        scratch.directions[1] = scale(tangent01, -1.0);
        scratch.trig(0, &steps.outface, t);
        scratch.trig(1, &steps.bend_ba, t);
        scratch.trig(2, &steps.bend_bc, t);
        let Scratch {
            normals,
            directions,
            cos,
            sin,
            angle,
            closure,
            ..
        } = scratch;
        let seeds = 2;
        for k in 0..steps.schedule.computed() {
            let mut weighted = [0.0; 3];
            let mut plain = [0.0; 3];
            let mut reached_through = [0.0; 3];
            for i in steps.schedule.steps(k) {
                let (candidate, w, tangent_ba) =
                    thesis_face_candidate(steps, i, t, normals, directions, cos, sin, angle);
                if i == steps.schedule.steps(k).start {
                    reached_through = scale(tangent_ba, -1.0);
                }
                weighted = add(weighted, scale(candidate, w));
                plain = add(plain, candidate);
            }
            let n = if dot(weighted, weighted) > 1e-24 {
                normalize_fast(weighted)
            } else {
                normalize_fast(plain)
            };
            normals[seeds + k] = n;
            directions[seeds + k] =
                normalize_fast(sub(reached_through, scale(n, dot(reached_through, n))));
            if let Some(acc) = closure {
                for i in steps.schedule.steps(k) {
                    let (candidate, _, _) =
                        thesis_face_candidate(steps, i, t, normals, directions, cos, sin, angle);
                    acc.add_normal(candidate, n);
                }
            }
        }
    }

    /// Frame form, both phases, block by block of faces, each block
    /// followed by the vertices that need no later face: positions into
    /// `vertices`' output by vertex id, and normals into `normals_out` by
    /// face id when given.
    fn frames(
        &self,
        t: f64,
        faces: &FrameFaceSteps,
        mut vertices: Option<(&FrameVertexSteps, &mut [Vec3])>,
        mut normals_out: Option<&mut [Vec3]>,
        scratch: &mut Scratch,
    ) {
        let n0 = self.motion.apply(t, self.first_frame[0]);
        let tangent = self.motion.apply(t, self.first_frame[2]);
        let u0 = rotate(n0, -self.start_turn.value(t), tangent);
        let Scratch {
            normals,
            edge_directions,
            cos,
            sin,
            closure,
            ..
        } = scratch;
        let rings = Rings {
            face: faces.face_ring - 1,
            corner: faces.corner_ring - 1,
        };
        normals[0] = n0;
        if let Some((v, out)) = &mut vertices {
            out[v.schedule.element[0] as usize] = [0.0; 3];
        }
        let face_count = faces.schedule.element.len();
        let mut next_vertex = 0;
        for start in (0..face_count).step_by(FACE_BLOCK) {
            let end = (start + FACE_BLOCK).min(face_count);
            let block = Block::of(faces, start, end);
            let (corners, steps) = (block.corners.clone(), block.steps.clone());
            trig::cos_sin_lerp(
                &faces.turn.a[corners.clone()],
                &faces.turn.delta[corners.clone()],
                t,
                &mut cos[0][..corners.len()],
                &mut sin[0][..corners.len()],
            );
            trig::cos_sin_lerp(
                &faces.bend.a[steps.clone()],
                &faces.bend.delta[steps.clone()],
                t,
                &mut cos[1][..steps.len()],
                &mut sin[1][..steps.len()],
            );
            for slot in start..end {
                let u = if slot == 0 {
                    u0
                } else {
                    let k = slot - 1;
                    let mut n_sum = [0.0; 3];
                    let mut u_sum = [0.0; 3];
                    for i in faces.schedule.steps(k) {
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
                    let n = normalize_fast(n_sum);
                    normals[slot & rings.face] = n;
                    if let Some(acc) = closure {
                        for i in faces.schedule.steps(k) {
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
                    normalize_fast(sub(u_sum, scale(n, dot(u_sum, n))))
                };
                let n = normals[slot & rings.face];
                if let Some(out) = &mut normals_out {
                    out[faces.schedule.element[slot] as usize] = n;
                }
                for corner in faces.corners[slot] as usize..faces.corners[slot + 1] as usize {
                    let j = corner - corners.start;
                    edge_directions[corner & rings.corner] =
                        rotate_perpendicular(n, cos[0][j], sin[0][j], u);
                }
            }
            let Some((vertices, out)) = &mut vertices else {
                continue;
            };
            while next_vertex < vertices.schedule.computed()
                && vertices.ready[next_vertex] as usize <= end
            {
                let k = next_vertex;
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
                next_vertex += 1;
            }
        }
    }

    /// Phase 2, thesis form: positions by vertex slot.
    fn thesis_vertices(&self, t: f64, steps: &ThesisVertexSteps, scratch: &mut Scratch) {
        let n0 = scratch.normals[0];
        let e01 = self.motion.apply(t, self.first_frame[1]);
        scratch.positions[0] = [0.0; 3];
        scratch.positions[1] = scale(normalize(cross(n0, e01)), self.start_length.value(t));
        scratch.trig(0, &steps.interior, t);
        let n = steps.length_ba.len();
        steps.length_ba.at(t, &mut scratch.value[0][..n]);
        steps.length_bc.at(t, &mut scratch.value[1][..n]);
        let Scratch {
            normals,
            positions,
            cos,
            sin,
            value,
            closure,
            ..
        } = scratch;
        for k in 0..steps.schedule.computed() {
            let mut sum = [0.0; 3];
            let mut weights = 0.0;
            for i in steps.schedule.steps(k) {
                let (candidate, w) =
                    thesis_vertex_candidate(steps, i, normals, positions, cos, sin, value);
                sum = add(sum, scale(candidate, w));
                weights += w;
            }
            let v = scale(sum, 1.0 / weights);
            positions[2 + k] = v;
            if let Some(acc) = closure {
                for i in steps.schedule.steps(k) {
                    let (candidate, _) =
                        thesis_vertex_candidate(steps, i, normals, positions, cos, sin, value);
                    acc.add_vertex(candidate, v);
                }
            }
        }
    }

    /// Both phases: the positions by vertex id into `out`, not yet placed
    /// at the lerped centroid.
    fn propagate(&self, t: f64, scratch: &mut Scratch, out: &mut [Vec3]) {
        match &self.phases {
            Phases::Thesis { faces, vertices } => {
                self.thesis_normals(t, faces, scratch);
                self.thesis_vertices(t, vertices, scratch);
                for (slot, &v) in vertices.schedule.element.iter().enumerate() {
                    out[v as usize] = scratch.positions[slot];
                }
            }
            Phases::Frames { faces, vertices } => {
                self.frames(t, faces, Some((vertices, out)), None, scratch);
            }
        }
    }
}

/// Eqs. 5.3–5.4 for step `i`: a candidate normal, its weight (Eq. 6.6), and
/// the tangent `T_{b,a}` it turned about.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn thesis_face_candidate(
    steps: &ThesisFaceSteps,
    i: usize,
    t: f64,
    normals: &[Vec3],
    directions: &[Vec3],
    cos: &[Vec<f64>; 3],
    sin: &[Vec<f64>; 3],
    angle: &[Vec<f64>; 3],
) -> (Vec3, f64, Vec3) {
    let b = steps.b[i] as usize;
    let nb = normals[b];
    let nc = normals[steps.c[i] as usize];
    // T_{b,c} = N_b × N_c / sin l_bc (Eq. 5.2), unless b and c are coplanar.
    let product = cross(nb, nc);
    let squared = dot(product, product);
    let tangent_bc = if squared > 1e-18 {
        let sign_bc = if sin[2][i] < 0.0 { -1.0 } else { 1.0 };
        scale(product, sign_bc * squared.sqrt().recip())
    } else {
        let (s, c) = (steps.guard_turn.a[i] + t * steps.guard_turn.delta[i]).sin_cos();
        rotate_perpendicular(nb, c, s, directions[b])
    };
    let e_bc = cross(tangent_bc, nb);
    let e_ba = rotate_perpendicular(nb, cos[0][i], sin[0][i], e_bc);
    let tangent_ba = cross(nb, e_ba);
    let candidate = rotate_perpendicular(tangent_ba, cos[1][i], sin[1][i], nb);
    (
        candidate,
        angle[2][i].abs() / angle[1][i].abs().max(1e-9),
        tangent_ba,
    )
}

/// Masks of the frame form's rings (their sizes less one).
#[derive(Clone, Copy)]
struct Rings {
    face: usize,
    corner: usize,
}

/// The corners and steps of a block of face slots, and where the block's
/// cosines and sines of each start.
struct Block {
    corners: std::ops::Range<usize>,
    steps: std::ops::Range<usize>,
}

impl Block {
    fn of(faces: &FrameFaceSteps, start: usize, end: usize) -> Block {
        // Slot 0 is the seed: computed slot s has steps offsets[s − 1]..offsets[s].
        let first_step = |slot: usize| faces.schedule.offsets[slot.max(1) - 1] as usize;
        Block {
            corners: faces.corners[start] as usize..faces.corners[end] as usize,
            steps: first_step(start)..first_step(end),
        }
    }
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
    cos: &[Vec<f64>; 3],
    sin: &[Vec<f64>; 3],
) -> (Vec3, Vec3) {
    let nb = normals[steps.b[i] as usize & rings.face];
    let tangent = edge_directions[steps.corner_b[i] as usize & rings.corner];
    let j = i - block.steps.start;
    let na = rotate_perpendicular(tangent, cos[1][j], sin[1][j], nb);
    let c = steps.corner_a[i] as usize - block.corners.start;
    let ua = rotate_perpendicular(na, cos[0][c], -sin[0][c], scale(tangent, -1.0));
    (na, ua)
}

/// Eq. 6.2 for step `i`: a candidate position and its weight (Eq. 6.5).
#[inline(always)]
fn thesis_vertex_candidate(
    steps: &ThesisVertexSteps,
    i: usize,
    normals: &[Vec3],
    positions: &[Vec3],
    cos: &[Vec<f64>; 3],
    sin: &[Vec<f64>; 3],
    value: &[Vec<f64>; 2],
) -> (Vec3, f64) {
    let vb = positions[steps.b[i] as usize];
    let e_bc = normalize_fast(sub(positions[steps.c[i] as usize], vb));
    // θ̃ = ±α (Eq. 6.1); e_bc need not lie in the face's plane here.
    let direction = rotate_by(normals[steps.face[i] as usize], cos[0][i], sin[0][i], e_bc);
    let l_ba = value[0][i];
    (add(vb, scale(direction, l_ba)), value[1][i] / l_ba)
}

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
    let length = steps.length.a[i] + t * steps.length.delta[i];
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
        let c = &*self.connectivity;
        let scratch = match &self.phases {
            Phases::Thesis { faces, vertices } => Scratch::new(
                c.face_count(),
                c.vertex_count(),
                0,
                faces.b.len().max(vertices.b.len()),
            ),
            Phases::Frames { faces, .. } => Scratch::new(
                faces.face_ring,
                0,
                faces.corner_ring,
                faces.block_corners.max(faces.block_steps),
            ),
        };
        Box::new(scratch)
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
        place_at_lerped_centroid(&self.connectivity, self.centroid_a, self.centroid_b, t, out);
    }
}

// ---- from topology to streams ----------------------------------------------------

fn thesis_face_steps(
    c: &Connectivity,
    p: &PairParameters,
    start: HalfedgeId,
    propagation: &Propagation<FacePair>,
) -> (ThesisFaceSteps, Vec<u32>) {
    let seeds = [c.face(start).0, c.face(c.twin(start)).0];
    let (schedule, slot) = Schedule::new(&seeds, propagation);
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
        schedule,
        b: Vec::with_capacity(n),
        c: Vec::with_capacity(n),
        outface: Stream::with_capacity(n),
        bend_ba: Stream::with_capacity(n),
        bend_bc: Stream::with_capacity(n),
        guard_turn: Stream::with_capacity(n),
    };
    for pair in &propagation.pairs {
        steps.b.push(slot[pair.b as usize]);
        steps.c.push(slot[pair.c as usize]);
        let corner = pair.corner as usize;
        let outface = |alpha: f64| pair.sign * (PI - alpha);
        steps.outface.push(
            outface(p.a.interior_angle[corner]),
            outface(p.b.interior_angle[corner]),
        );
        let (ba, bc) = (pair.edge_ba as usize, pair.edge_bc as usize);
        steps
            .bend_ba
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
    (steps, slot)
}

fn thesis_vertex_steps(
    p: &PairParameters,
    seeds: &[u32],
    propagation: &Propagation<VertexPair>,
    face_slot: &[u32],
) -> ThesisVertexSteps {
    let (schedule, slot) = Schedule::new(seeds, propagation);
    let n = propagation.pairs.len();
    let mut steps = ThesisVertexSteps {
        schedule,
        b: Vec::with_capacity(n),
        c: Vec::with_capacity(n),
        face: Vec::with_capacity(n),
        interior: Stream::with_capacity(n),
        length_ba: Stream::with_capacity(n),
        length_bc: Stream::with_capacity(n),
    };
    for pair in &propagation.pairs {
        steps.b.push(slot[pair.b as usize]);
        steps.c.push(slot[pair.c as usize]);
        steps.face.push(face_slot[pair.face as usize]);
        let corner = pair.corner as usize;
        steps.interior.push(
            pair.sign * p.a.interior_angle[corner],
            pair.sign * p.b.interior_angle[corner],
        );
        let (ba, bc) = (pair.edge_ba as usize, pair.edge_bc as usize);
        steps
            .length_ba
            .push(p.a.edge_length[ba], p.b.edge_length[ba]);
        steps
            .length_bc
            .push(p.a.edge_length[bc], p.b.edge_length[bc]);
    }
    steps
}

/// The frame form's face steps, and the corner slot of every half-edge.
fn frame_face_steps(
    c: &Connectivity,
    p: &PairParameters,
    seeds: &[u32],
    propagation: &Propagation<FaceLink>,
) -> (FrameFaceSteps, Vec<u32>) {
    let (schedule, slot) = Schedule::new(seeds, propagation);
    let mut corners = Vec::with_capacity(schedule.element.len() + 1);
    corners.push(0u32);
    let mut corner_slot = vec![0u32; c.halfedge_count()];
    let mut turn = Stream::with_capacity(c.halfedge_count());
    for &f in &schedule.element {
        for h in c.face_range(FaceId(f)) {
            corner_slot[h] = turn.len() as u32;
            turn.push(p.a.turning_angle[h], p.b.turning_angle[h]);
        }
        corners.push(turn.len() as u32);
    }
    let n = propagation.pairs.len();
    let mut steps = FrameFaceSteps {
        schedule,
        corners,
        turn,
        b: Vec::with_capacity(n),
        corner_b: Vec::with_capacity(n),
        corner_a: Vec::with_capacity(n),
        bend: Stream::with_capacity(n),
        block_corners: 0,
        block_steps: 0,
        face_ring: 0,
        corner_ring: 0,
    };
    for link in &propagation.pairs {
        steps.b.push(slot[link.b as usize]);
        steps.corner_b.push(corner_slot[link.halfedge_b as usize]);
        steps.corner_a.push(corner_slot[link.halfedge_a as usize]);
        let e = link.edge as usize;
        steps
            .bend
            .push_delta(p.a.dihedral_angle[e], p.dihedral_change()[e]);
    }
    let face_count = steps.schedule.element.len();
    for start in (0..face_count).step_by(FACE_BLOCK) {
        let block = Block::of(&steps, start, (start + FACE_BLOCK).min(face_count));
        steps.block_corners = steps.block_corners.max(block.corners.len());
        steps.block_steps = steps.block_steps.max(block.steps.len());
    }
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
    // The face slot owning each corner slot.
    let mut corner_face = vec![0u32; faces.turn.len()];
    for (s, range) in faces.corners.windows(2).enumerate() {
        corner_face[range[0] as usize..range[1] as usize].fill(s as u32);
    }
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
            .max()
            .unwrap_or(0);
        steps.ready.push(last + 1);
    }
    steps
}

/// Sizes the frame form's rings: for every read, the elements computed
/// since the one read (plus the one being computed) must fit.
fn size_rings(faces: &mut FrameFaceSteps, vertices: Option<&FrameVertexSteps>) {
    let face_count = faces.schedule.element.len();
    let (mut face_lag, mut corner_lag) = (1usize, 1usize);
    for slot in 1..face_count {
        for i in faces.schedule.steps(slot - 1) {
            face_lag = face_lag.max(slot + 1 - faces.b[i] as usize);
            let written = faces.corners[slot + 1] as usize;
            corner_lag = corner_lag.max(written - faces.corner_b[i] as usize);
        }
    }
    if let Some(v) = vertices {
        // Vertex k is placed after the block that makes it ready, and no
        // earlier than the vertex before it.
        let mut after = 0usize;
        for k in 0..v.schedule.computed() {
            let ready = v.ready[k] as usize;
            if ready > after {
                after = (ready.div_ceil(FACE_BLOCK) * FACE_BLOCK).min(face_count);
            }
            let written = faces.corners[after] as usize;
            for i in v.schedule.steps(k) {
                for corner in [v.along[i], v.against[i]] {
                    corner_lag = corner_lag.max(written - corner as usize);
                }
            }
        }
    }
    faces.face_ring = face_lag.next_power_of_two();
    faces.corner_ring = corner_lag.next_power_of_two();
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
