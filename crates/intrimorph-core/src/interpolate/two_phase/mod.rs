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
//! rings that stay in cache (see [`layout`]). The thesis form computes a
//! block's steps, its faces' means and each level of vertices eight at a
//! time in AVX-512 lanes where the CPU has them (one kernel over
//! [`Lanes`](crate::geometry::lanes::Lanes), plain `f64` otherwise; the two
//! agree to rounding, except where the thesis's rule is ill-conditioned,
//! see the tests).
//!
//! The folder: [`layout`] finds the topology (which computed elements each
//! element is rebuilt from) and holds the plan's layout: streams, schedule,
//! blocks, rings and each form's steps; [`thesis`] and [`frames`] build
//! each form's steps and evaluate them; [`kernels`] holds the thesis form's
//! lane kernels and what they read, every `unsafe` function of the plan; `reference.rs` (tests only) is the same method in
//! plain scalar code, the spec the plan is tested against.

#[cfg(test)]
mod fixtures;
mod frames;
mod kernels;
mod layout;
#[cfg(test)]
mod reference;
mod thesis;

use super::keyframes::{KeyPlacement, KeyScalar, RotationPath};
use super::propagation::by_level;
use super::{mean, Closure, Method, MorphPair, Plan};
use crate::geometry::rotation::Matrix3;
use crate::geometry::vector::{cross, dot, norm, sub, Vec3};
use crate::mesh::Connectivity;
use crate::parameters::{KeyParameters, MorphSequence, Scale};
use frames::{frame_face_steps, frame_vertex_steps, size_frame_rings};
use layout::{
    frame_face_links, frame_vertex_links, propagation, start_halfedge, thesis_face_pairs,
    thesis_vertex_pairs, Block, Elements, FaceLayout, FrameFaceSteps, FrameVertexSteps, Stream,
    StreamKeys, ThesisFaceSteps, ThesisVertexSteps, LANE_PADDING, LEVEL_WINDOW,
};
use std::sync::Arc;
use thesis::{size_thesis_rings, thesis_face_steps, thesis_vertex_batches, thesis_vertex_steps};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TwoPhaseForm {
    Thesis,
    Frames,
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
    /// F^A = {N0, e01, N0 × e01} and the motion K(t) taking it to F^B
    /// (through more keys, to each key's first frame at its time).
    first_frame: Matrix3,
    motion: RotationPath,
    phases: Phases,
    keys: KeyPlacement,
    /// The mean edge length along the keys: the unit of the vertex closure.
    mean_edge_length: KeyScalar,
}

/// Per-evaluation memory: the rings, and one block's cosines and sines of
/// its corners' angles (channel 0) and of its steps' bends (channel 1).
pub struct Scratch {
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
        TwoPhasePlan::through(&MorphSequence::of_pair(pair), form)
    }
    /// The plan through every key of `sequence` (two keys: the pair's): the
    /// same propagation on the parameters' splines, the first frame along
    /// the keys' first frames.
    pub fn through(sequence: &MorphSequence, form: TwoPhaseForm) -> TwoPhasePlan {
        TwoPhasePlan::build(sequence, form, true)
    }
    /// Phase 1 alone (for methods that rebuild the vertices their own way,
    /// from planes): [`TwoPhasePlan::face_normals`] works, evaluating does not.
    pub(super) fn normals_only(sequence: &MorphSequence, form: TwoPhaseForm) -> TwoPhasePlan {
        TwoPhasePlan::build(sequence, form, false)
    }
    /// Each face's unit normal at t (phase 1), by face, in scratch from
    /// [`Plan::scratch`].
    pub(super) fn face_normals(&self, t: f64, scratch: &mut Scratch, out: &mut [Vec3]) {
        match &self.phases {
            Phases::Thesis { faces, .. } => self.thesis(t, faces, None, Some(out), scratch),
            Phases::Frames { faces, .. } => self.frames(t, faces, None, Some(out), scratch),
        }
    }
    fn build(sequence: &MorphSequence, form: TwoPhaseForm, with_vertices: bool) -> TwoPhasePlan {
        let connectivity = sequence.connectivity().clone();
        let c = &*connectivity;
        let parameters = KeyParameters::of(sequence);
        let start = start_halfedge(c, sequence, &parameters);
        let first = |mesh: &crate::mesh::Mesh| -> Matrix3 {
            let n = mesh.face_normals()[c.face(start).index()];
            let e = mesh.outface_normals()[start.index()];
            [n, e, cross(n, e)]
        };
        let frames: Vec<Matrix3> = sequence.keys().iter().map(|k| first(k)).collect();
        let first_frame = frames[0];
        let motion = RotationPath::through(sequence.times(), &first_frame, &frames);
        let f0 = c.face(start).0;
        let f1 = c.face(c.twin(start)).0;
        let v0 = c.origin(start).0;
        let v1 = c.target(start).0;
        let in_window = |k: usize| (k / LEVEL_WINDOW) as u32;
        let phases = match form {
            TwoPhaseForm::Thesis => {
                let faces = propagation(c, Elements::Faces, &[f0, f1], |a, done, out| {
                    thesis_face_pairs(c, a, done, out)
                });
                let (faces, levels) = by_level(faces, c.face_count(), in_window, |p| [p.b, p.c]);
                let (mut faces, face_slot, corner_slot) =
                    thesis_face_steps(c, &parameters, start, &faces, &levels);
                let vertices = with_vertices.then(|| {
                    let vertices = propagation(c, Elements::Vertices, &[v0, v1], |a, done, out| {
                        thesis_vertex_pairs(c, a, done, out)
                    });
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
                let faces = propagation(c, Elements::Faces, &[f0], |a, done, out| {
                    frame_face_links(c, a, done, out)
                });
                let (faces, levels) = by_level(faces, c.face_count(), in_window, |p| [p.b, p.b]);
                let (mut faces, corner_slot) =
                    frame_face_steps(c, &parameters, &[f0], &faces, &levels);
                let vertices = with_vertices.then(|| {
                    let vertices = propagation(c, Elements::Vertices, &[v0], |a, done, out| {
                        frame_vertex_links(c, a, done, out)
                    });
                    frame_vertex_steps(&parameters, &[v0], &vertices, &faces, &corner_slot)
                });
                size_frame_rings(&mut faces, vertices.as_ref());
                let vertices = vertices.unwrap_or_default();
                Phases::Frames { faces, vertices }
            }
        };
        let e01 = c.edge(start).index();
        let one = |value: &dyn Fn(&crate::parameters::IntrinsicParameters) -> f64| {
            let mut keys = StreamKeys::new(&parameters, 1);
            keys.push(&parameters, value);
            keys
        };
        let start_bend = one(&|key| key.dihedral_angle[e01]).angles(&parameters);
        let start_length = one(&|key| key.edge_length[e01]).path(&parameters, Scale::Logarithmic);
        let start_turn =
            one(&|key| key.turning_angle[start.index()]).path(&parameters, Scale::Limited);
        TwoPhasePlan {
            form,
            connectivity: connectivity.clone(),
            start_bend,
            start_length,
            start_turn,
            first_frame,
            motion,
            phases,
            keys: KeyPlacement::new(sequence),
            mean_edge_length: KeyScalar::new(sequence, |k| mean(k.edge_lengths())),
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

impl Plan for TwoPhasePlan {
    type Scratch = Scratch;

    fn method(&self) -> Method {
        match self.form {
            TwoPhaseForm::Thesis => Method::TwoPhase,
            TwoPhaseForm::Frames => Method::TwoPhaseFrames,
        }
    }

    fn connectivity(&self) -> &Arc<Connectivity> {
        &self.connectivity
    }

    fn scratch(&self) -> Scratch {
        Scratch::new(&self.phases)
    }

    fn closure(&self, t: f64) -> Option<Closure> {
        let scratch = &mut self.scratch();
        scratch.closure = Some(ClosureAccumulator::default());
        let mut positions = vec![[0.0; 3]; self.connectivity.vertex_count()];
        self.propagate(t, scratch, &mut positions);
        let acc = scratch.closure.take()?;
        let length = self.mean_edge_length.at(t);
        let mean = |sum: f64, n: usize| if n > 0 { sum / n as f64 } else { 0.0 };
        Some(Closure {
            normal_mean: mean(acc.normal_sum, acc.normals),
            normal_max: acc.normal_max,
            vertex_mean: mean(acc.vertex_sum, acc.vertices) / length,
            vertex_max: acc.vertex_max / length,
        })
    }

    fn evaluate(&self, t: f64, scratch: &mut Scratch, out: &mut [Vec3]) {
        self.propagate(t, scratch, out);
    }

    fn placement(&self) -> Option<&KeyPlacement> {
        Some(&self.keys)
    }
}

#[cfg(test)]
mod tests {
    use super::fixtures::{cheburashka_pair, cube_pair, sphere_pair};
    use super::*;
    use crate::interpolate::Interpolator;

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
                    let mut scratch = plan.scratch();
                    scratch.wide = wide;
                    let mut out = vec![[0.0; 3]; n];
                    plan.evaluate(t, &mut scratch, &mut out);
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

    /// On the cheburashka poses the corner ring once came out half the size
    /// its vertex reads need (sized against the end of a vertex's block, when
    /// a window's corners are all written at once); on spheres the face
    /// steps' reads reach further back and hide such a mistake. Skipped
    /// without the public data.
    #[test]
    fn rings_hold_on_the_cheburashka_poses() {
        let Some(pair) = cheburashka_pair() else {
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
                ringed.face_normals(t, &mut ringed.scratch(), &mut m);
                whole.face_normals(t, &mut whole.scratch(), &mut w);
                assert_eq!(m, w, "{form:?} normals at t = {t}");
                assert!(x.iter().flatten().all(|v| v.is_finite()));
            }
        }
    }
}
