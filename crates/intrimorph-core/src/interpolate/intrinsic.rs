//! `intrimorph`'s default, beyond the thesis (docs/design.md §4.7): the in-between
//! reconstructed from the thesis's interpolated intrinsic parameters without
//! its breadth-first order dependence.
//!
//! 1. **Face shapes.** Every triangle takes the shape of its lerped edge
//!    lengths (law of cosines; a lerp of two triangles' lengths always
//!    satisfies the triangle inequality), so each face's ideal shape closes
//!    and has exactly the interpolated lengths. A polygon with more corners
//!    is not fixed by its lengths: it takes its lerped interior angles.
//! 2. **Face frames** along a minimum spanning tree of the face graph whose
//!    edge cost is the change of the dihedral angle from A to B: crossing a
//!    tree edge is the rotation made of the edge's turning angle in the
//!    parent face, the interpolated dihedral angle, and its turning angle in
//!    the child. The interpolated transitions around a cycle need not close;
//!    the tree keeps the folding edges (large change) out of the paths.
//! 3. **Vertices** all at once, in least squares, from the edge vectors (the
//!    mean of the two faces' predictions, each the face's frame turned by the
//!    turning angle, times the lerped length), each edge weighted by
//!    `1 / l̄²` (l̄ its mean length at the ends) so that the solve weighs
//!    relative errors. The matrix is
//!    the weighted graph Laplacian: factored once in the plan.
//! 4. **Volume**: by default the shape is moved to the lerp of the end
//!    volumes along the direction that changes the least squares least
//!    (see [`super::volume`]).
//! 5. Optionally, `refine` Gauss–Newton steps on the lerped lengths and
//!    dihedral angles (see [`super::refine`]), kept at the target volume.
//! 6. **Rigid motion** by rules that name no element: the best rotation from
//!    A (Kabsch) is the fraction t of A's best rotation to B, and the volume
//!    centroid is the lerp of the ends'. So identity, both invariances and
//!    exact endpoints hold, and relabelling changes nothing but rounding
//!    (the tree's ties are broken by edge index; they matter only where
//!    tied edges have transitions that fail to close).
//!
//! Through a keyframe sequence ([`IntrinsicPlan::through`]) the same steps
//! read the parameters from splines through every key ([`ScalarPath`]); what
//! a pair takes from its two ends is taken from all keys: the vertex
//! weights from the mean length over the keys, the tree's cost and the fold
//! weights from the total |dihedral change| over them, the volume target
//! and the centroid from the splines of the keys' volumes and centroids, the
//! orientation from a C¹ curve through key 0's best rotations to each key
//! (see [`super::orientation`]). Two keys give the pair's plan, bit for bit.

pub(super) mod sampled;

use super::contact::{ContactPlan, ContactScratch};
use super::frame_lanes::{
    Angles, Cayley, EdgeSides, EdgeVectors, Frames, Kernel, Residuals, TreeFrames, TriangleTurns,
};
use super::keyframes::KeyPlacement;
use super::orientation::Orientation;
use super::pieces::{pieces, pieces2, split_by, PIECE};
use super::refine::{RefineScratch, Refinement};
use super::tree::{FrameTree, StepColumns, StepRuns};
use super::volume::{
    Target, VolumeCorrection, VolumeTarget, LERP_TOLERANCE, REFINED_LERP_TOLERANCE,
};
use super::{fold_weight, mean, Interpolator, Method, MorphPair, Plan, PlanOptions, COLLAPSED};
use crate::geometry::trig;
use crate::geometry::vector::{add, dot, scale, Vec3};
use crate::mesh::{Connectivity, EdgeId, FaceId, HalfedgeId};
use crate::parameters::{IntrinsicParameters, MorphSequence, ScalarPath, Scale};
use crate::solve::laplacian::{SolveScratch, VertexSolve};
use rayon::prelude::*;
use std::sync::Arc;
use std::time::Instant;

/// The synchronisation's weight of an edge collapsed on one side (not 0:
/// the face graph's Laplacian must stay connected).
const COLLAPSED_WEIGHT: f64 = 1e-6;

/// An edge shorter than this share of the mean weighs in the vertex solve as
/// one that long. A snapped common mesh can have edges 0 on one side and
/// 1e-11 on the other (crossings a mapped embedding crowds together); their
/// weight, 1e19 times the rest's, breaks the factorisation. The exact
/// overlays of the truth cases have none below 1.4e-7, so they keep theirs.
const SHORTEST_WEIGHED: f64 = 1e-7;

/// Below this many edges the synchronisation's residuals and the edge
/// vectors have a buffer each (at most 24 MB more), which saves a pass that
/// zeroes the tree edges' residuals every frame; above, they share one.
const OWN_CORRECTIONS_BELOW: usize = 1 << 20;

/// A spline's dihedral angles are evaluated this many at a time before
/// their cosines and sines (a multiple of the trigonometry's eight lanes).
const ANGLES_AT_ONCE: usize = 256;

pub struct IntrinsicPlan {
    connectivity: Arc<Connectivity>,
    /// Per edge, its length along the keys.
    length: ScalarPath,
    /// Triangles by their first half-edge; polygon corners by half-edge, with
    /// their turning angle along the keys.
    triangles: Vec<u32>,
    triangle_edges: Vec<[u32; 3]>,
    polygon_halfedges: Vec<u32>,
    polygon_turn: ScalarPath,
    /// Per edge, the dihedral angle along the keys (unwrapped).
    bend: ScalarPath,
    /// Over the tree from `root`, in three runs (see [`StepRuns`]).
    root: u32,
    root_frame: (Vec3, Vec3),
    steps: StepColumns,
    runs: StepRuns,
    /// Where each level of the tree's steps ends (see [`level_ends`]).
    level_ends: Vec<u32>,
    /// The frame synchronisation's face-graph solve, and the edges off the
    /// tree (the only ones with a residual after it).
    frame_solve: VertexSolve,
    off_tree: Vec<u32>,
    /// Every edge's sides, gathered in the plan so that the per-frame loops
    /// read them instead of chasing the connectivity four times.
    sides: EdgeSides,
    solve: VertexSolve,
    refinement: Option<Refinement>,
    /// `None` when the volume is left as the reconstruction gives it.
    volume: Option<VolumeCorrection>,
    /// Through more than two keys, the spline of their volumes (a pair's
    /// target is [`VolumeCorrection::lerp`]).
    volume_path: Option<ScalarPath>,
    orientation: Orientation,
    keys: KeyPlacement,
    /// The contact step ([`super::contact`]); `None` where no sampled
    /// in-between crosses itself where no key does.
    contacts: Option<ContactPlan>,
    /// Whether a general correspondence collapses an edge in a key (whose
    /// faces open from nothing: not sampled).
    collapses: bool,
}

/// Per-evaluation memory, made once per thread.
pub struct Scratch {
    length: Vec<f64>,
    /// Cosine and sine of every half-edge's turning angle in its face.
    turn: Vec<[f64; 2]>,
    angle: Vec<f64>,
    cos: Vec<f64>,
    sin: Vec<f64>,
    /// Per edge: the dihedral angle's cosine and sine, and the frame
    /// synchronisation's residual rotation; that buffer then takes the
    /// edge vectors (`edge_vectors` below), one after the other, so that on
    /// a large mesh it is held once (47 MB at 1.3 M faces): whichever of the
    /// two is not in use is empty (see `own_corrections`).
    bend_cos: Vec<f64>,
    bend_sin: Vec<f64>,
    corrections: Vec<Vec3>,
    /// Whether `corrections` is a buffer of its own (below
    /// [`OWN_CORRECTIONS_BELOW`] edges): then the tree edges' zeros stay
    /// from the start and are not written again each frame.
    own_corrections: bool,
    /// Per face: the frame and the synchronisation's rotation.
    normals: Vec<Vec3>,
    directions: Vec<Vec3>,
    rotations: Vec<Vec3>,
    frame_scratch: SolveScratch,
    edge_vectors: Vec<Vec3>,
    solve: SolveScratch,
    refine: Option<RefineScratch>,
    /// Per vertex: the volume's gradient and the correction's direction.
    volume_gradient: Vec<Vec3>,
    volume_direction: Vec<Vec3>,
    contacts: Option<ContactScratch>,
}

impl IntrinsicPlan {
    pub fn new(pair: &MorphPair, refine: usize, volume: VolumeTarget) -> IntrinsicPlan {
        IntrinsicPlan::through(&MorphSequence::of_pair(pair), refine, volume)
    }

    /// The plan through every key of `sequence` (two keys: the pair's).
    pub fn through(sequence: &MorphSequence, refine: usize, volume: VolumeTarget) -> IntrinsicPlan {
        let connectivity = sequence.connectivity().clone();
        let c = &*connectivity;
        // The wide lanes gather by 32-bit offsets (three per face, two per
        // half-edge): past these counts they would wrap and read outside.
        assert!(
            c.halfedge_count() < 1 << 30 && c.face_count() < (1 << 31) / 3,
            "a mesh of {} half-edges is past the frame's 32-bit gathers",
            c.halfedge_count()
        );
        let times = sequence.times();
        let keys = sequence.keys();
        let first = &keys[0];
        let parameters: Vec<IntrinsicParameters> = keys
            .par_iter()
            .map(|k| IntrinsicParameters::of(k))
            .collect();
        let mut triangles = Vec::new();
        let mut polygon_halfedges = Vec::new();
        // A triangle flat in one key (a general correspondence's collapsed
        // face) takes its interpolated angles, as a polygon does: the shape
        // of its interpolated lengths would open like √t, its area jumping
        // from 0.
        let tiny: Vec<f64> = parameters
            .iter()
            .map(|p| COLLAPSED * mean(&p.edge_length).powi(2))
            .collect();
        for f in 0..c.face_count() {
            let range = c.face_range(FaceId::new(f));
            let collapsed = keys
                .iter()
                .zip(&tiny)
                .any(|(k, &tiny)| k.face_areas()[f] <= tiny);
            if range.len() == 3 && !collapsed {
                triangles.push(range.start as u32);
            } else {
                polygon_halfedges.extend(range.map(|h| h as u32));
            }
        }
        let turns: Vec<Vec<f64>> = parameters
            .iter()
            .map(|p| {
                polygon_halfedges
                    .iter()
                    .map(|&h| p.turning_angle[h as usize])
                    .collect()
            })
            .collect();
        let polygon_turn = ScalarPath::through(times, &turns, Scale::Limited);
        // The first face with a defined frame in key 0 (face 0 unless a
        // general correspondence collapses it there).
        let root = (0..c.face_count())
            .find(|&f| {
                let h = HalfedgeId::new(c.face_range(FaceId::new(f)).start);
                let d = crate::geometry::halfedge_vector(c, first.positions(), h);
                first.face_areas()[f] > 0.0 && dot(d, d) > 0.0
            })
            .unwrap_or(0) as u32;
        let bends: Vec<&[f64]> = parameters
            .iter()
            .map(|p| p.dihedral_angle.as_slice())
            .collect();
        let bend = ScalarPath::through_angles(times, &bends);
        let collapsed = collapsed_edges(&parameters);
        let collapses = collapsed.contains(&true);
        // An edge collapsed to a point on one side has no direction there:
        // its transition is made of filled-in angles and the other side's
        // bend, so the synchronisation must not believe it.
        let fold_weights = bend
            .variation()
            .iter()
            .zip(&collapsed)
            .map(|(&d, &gone)| {
                if gone {
                    COLLAPSED_WEIGHT
                } else {
                    fold_weight(d)
                }
            })
            .collect();
        let root_frame = {
            let h = c.face_range(FaceId(root)).start;
            let direction =
                crate::geometry::halfedge_vector(c, first.positions(), HalfedgeId::new(h));
            let n = first.face_normals()[root as usize];
            (n, crate::geometry::vector::normalize(direction))
        };
        let lengths: Vec<Vec<f64>> = parameters.iter().map(|p| p.edge_length.clone()).collect();
        let length = ScalarPath::through(times, &lengths, Scale::Logarithmic);
        let vertex_weights = relative_weights(&parameters);
        // The factorisations are the plan's peak memory: the parameters are
        // no longer needed by then.
        drop((parameters, lengths, turns));
        // The factorisations one after the other, since they are the plan's
        // peak memory: the vertex graph's first, as its factorisation needs
        // the most memory while it runs (fill per row ~105 against the face
        // graph's ~45 at 1.3 M faces), so that it runs before the other
        // factor is held; the face graph's ordering beside it.
        let (solve, face_system) = VertexSolve::beside_face_system(c, vertex_weights, fold_weights);
        let solve = solve.with_steps();
        // The face graph's factorisation runs alone, so what needs no factor
        // is made on the other core meanwhile.
        let (frame_solve, rest) = rayon::join(
            || VertexSolve::for_steps(face_system),
            || {
                let tree = (bend.variation(), collapsed.as_slice(), root);
                BesideFactors::new(sequence, &triangles, tree, refine, volume)
            },
        );
        IntrinsicPlan {
            connectivity: connectivity.clone(),
            length,
            triangle_edges: rest.triangle_edges,
            triangles,
            polygon_halfedges,
            polygon_turn,
            root,
            root_frame,
            level_ends: rest.tree.level_ends,
            steps: rest.tree.steps,
            runs: rest.tree.runs,
            bend,
            frame_solve,
            off_tree: rest.tree.off_tree,
            sides: rest.sides,
            solve,
            refinement: rest.refinement,
            volume_path: (keys.len() > 2 && volume != VolumeTarget::Unconstrained).then(|| {
                let volumes = sequence.per_key(|k| vec![k.volume()]);
                ScalarPath::through(times, &volumes, Scale::Limited)
            }),
            volume: rest.volume,
            orientation: rest.orientation,
            keys: rest.placement,
            contacts: None,
            collapses,
        }
    }

    /// This plan as `options` ask for it through `sequence`, the keys it was
    /// planned through: its frames sampled where they can be
    /// ([`IntrinsicPlan::sampled`]), else reconstructed, with the contact
    /// step where asked (a sampled plan would not use it).
    pub fn finished(
        self,
        sequence: &MorphSequence,
        options: &PlanOptions,
    ) -> Box<dyn Interpolator> {
        match self.sampled(options.sampling) {
            Ok(sampled) => Box::new(sampled),
            Err(plan) if options.contacts => Box::new(plan.with_contacts(sequence)),
            Err(plan) => plan,
        }
    }

    /// The plan with the contact step ([`super::contact`]) for `sequence`,
    /// the keys it was planned through: its samples are this plan's frames.
    pub fn with_contacts(mut self, sequence: &MorphSequence) -> IntrinsicPlan {
        self.contacts = ContactPlan::new(sequence, |t, out| {
            self.evaluate_at_volume(t, self.target(t), &mut self.scratch(), out, &mut Unmarked)
        });
        self
    }

    /// Step 1: every half-edge's turning angle (cosine, sine) and every
    /// edge's length at t.
    fn face_shapes(&self, t: f64, s: &mut Scratch, steps: &mut impl Steps) {
        evaluate_path(&self.length, t, &mut s.length);
        steps.done("lengths");
        let length = &s.length;
        // Triangle k writes the turns of its three half-edges from
        // `triangles[k]` on, in ascending order.
        split_by(
            0..self.triangles.len(),
            &mut s.turn,
            0,
            &|k| self.triangles[k] as usize,
            &|triangles, turn, start| {
                let kernel = TriangleTurns {
                    first: &self.triangles,
                    edges: &self.triangle_edges,
                    length,
                    turn: turn.as_mut_ptr(),
                    start,
                };
                // SAFETY: the part holds the half-edges of these triangles
                // from `start` on (`split_by`'s contract).
                unsafe { kernel.run(triangles) };
            },
        );
        let n = self.polygon_halfedges.len();
        if n > 0 {
            self.polygon_turn.evaluate(t, &mut s.angle[..n]);
            trig::cos_sin(&s.angle[..n], &mut s.cos[..n], &mut s.sin[..n]);
            for (k, &h) in self.polygon_halfedges.iter().enumerate() {
                s.turn[h as usize] = [s.cos[k], s.sin[k]];
            }
        }
        steps.done("face shapes");
    }

    /// Step 2: every face's frame (unit normal, unit direction of its first
    /// half-edge), the root's from A (the orientation is fixed at the end).
    fn frames(&self, t: f64, s: &mut Scratch, steps: &mut impl Steps) {
        let point = self.bend.at(t);
        let lerp = self.bend.lerp_parts();
        pieces2(
            &mut s.bend_cos,
            &mut s.bend_sin,
            |first, cos, sin| match lerp {
                // A pair's angles lerped inside the trigonometry's own loop (the
                // path's formula, so the same bits), not one call per angle and
                // a pass over them.
                Some((start, change)) => {
                    let end = first + cos.len();
                    trig::cos_sin_lerp(&start[first..end], &change[first..end], t, cos, sin);
                }
                // A spline's angles a few at a time (no buffer of every edge's).
                None => {
                    let mut angles = [0.0; ANGLES_AT_ONCE];
                    let parts = cos.chunks_mut(ANGLES_AT_ONCE);
                    for (k, (cos, sin)) in parts.zip(sin.chunks_mut(ANGLES_AT_ONCE)).enumerate() {
                        let angles = &mut angles[..cos.len()];
                        let at = first + k * ANGLES_AT_ONCE;
                        for (j, x) in angles.iter_mut().enumerate() {
                            *x = point.value(at + j);
                        }
                        trig::cos_sin(angles, cos, sin);
                    }
                }
            },
        );
        steps.done("bend trig");
        s.normals[self.root as usize] = self.root_frame.0;
        s.directions[self.root as usize] = self.root_frame.1;
        let crossing = Angles {
            turn: &s.turn,
            bend_cos: &s.bend_cos,
            bend_sin: &s.bend_sin,
        };
        let frames = TreeFrames {
            steps: &self.steps,
            angles: &crossing,
            normals: s.normals.as_mut_ptr(),
            directions: s.directions.as_mut_ptr(),
        };
        let StepRuns {
            path_end,
            inside_end,
        } = self.runs;
        let level_ends = &self.level_ends;
        // SAFETY: every step's faces are faces of the mesh (the plan's tree),
        // so both pointers stay inside `normals` and `directions`, which are
        // not otherwise touched until the runs end. The two runs at once
        // write disjoint faces and read only faces of their own run or of
        // the path, which is done before they start ([`StepRuns`]); every
        // run ends a level.
        unsafe {
            frames.run_levels(0..path_end, level_ends);
            if inside_end == path_end {
                frames.run_levels(path_end..self.steps.len(), level_ends);
            } else {
                rayon::join(
                    || frames.run_levels(path_end..inside_end, level_ends),
                    || frames.run_levels(inside_end..self.steps.len(), level_ends),
                );
            }
        }
        steps.done("tree");
        self.synchronise(s, steps);
    }

    /// One Gauss–Newton step of frame synchronisation: every edge's residual
    /// rotation (from the twin face's frame to the one its neighbour
    /// predicts across the edge, both in world coordinates) and, from all of
    /// them in least squares, one small rotation per face — on the face
    /// graph's Laplacian, factored in the plan, with the folding edges
    /// weighted down. The tree's frames are exact along the tree and
    /// inconsistent across the other edges; this spreads the inconsistency
    /// over the whole mesh instead.
    ///
    /// One step, not a loop to convergence: it takes the in-between most of
    /// the way (further steps change the quality metrics in the fourth
    /// digit) at a third of the cost of the whole evaluation. What is left
    /// of the tree is its choice among exact ties of the dihedral change (a
    /// symmetric shape), which further steps shrink by ~0.4 each.
    fn synchronise(&self, s: &mut Scratch, steps: &mut impl Steps) {
        if s.corrections.is_empty() {
            std::mem::swap(&mut s.corrections, &mut s.edge_vectors);
        }
        // Right after the tree, tree edges are exact: only the others have a
        // residual, the tree edges' are zero (written here, since the buffer
        // held the edge vectors).
        let angles = Angles {
            turn: &s.turn,
            bend_cos: &s.bend_cos,
            bend_sin: &s.bend_sin,
        };
        let frames = Frames {
            normals: &s.normals,
            directions: &s.directions,
        };
        let own_corrections = s.own_corrections;
        split_by(
            0..self.off_tree.len(),
            &mut s.corrections,
            0,
            &|k| self.off_tree[k] as usize,
            &|edges, corrections, start| {
                // The part's edges from `start` on, the tree's among them 0.
                if !own_corrections {
                    corrections.fill([0.0; 3]);
                }
                let kernel = Residuals {
                    edges: &self.off_tree,
                    sides: &self.sides,
                    angles: &angles,
                    frames,
                    corrections: corrections.as_mut_ptr(),
                    start,
                };
                // SAFETY: the part holds these edges from `start` on
                // (`split_by`'s contract), and they are the mesh's.
                unsafe { kernel.run(edges) };
            },
        );
        steps.done("residuals");
        self.frame_solve
            .solve(&s.corrections, &mut s.frame_scratch, &mut s.rotations);
        // The solve holds one face still; any constant can be added. Taking
        // the mean out fixes that freedom without naming a face (the
        // corrections are composed per face, so the constant is not a mere
        // global rotation: it would leak the held face into the shape).
        let mut gauge = [0.0; 3];
        for omega in &s.rotations {
            gauge = add(gauge, *omega);
        }
        let gauge = scale(gauge, 1.0 / s.rotations.len().max(1) as f64);
        steps.done("frame solve");
        let rotations = &s.rotations;
        pieces2(
            &mut s.normals,
            &mut s.directions,
            |first, normals, directions| {
                let kernel = Cayley {
                    rotations,
                    gauge,
                    normals: normals.as_mut_ptr(),
                    directions: directions.as_mut_ptr(),
                    first,
                };
                // SAFETY: the piece holds these faces from `first` on, and
                // `rotations` has every face's.
                unsafe { kernel.run(first..first + normals.len()) };
            },
        );
        steps.done("cayley");
    }

    /// Step 4: the shape moved to the volume `target` along `L⁻¹ ∇V`, the
    /// direction in which the least squares of step 3 grows least (to first
    /// order) for a change of volume; L is that solve's matrix, factored.
    fn correct_volume(
        &self,
        volume: &VolumeCorrection,
        target: Target,
        s: &mut Scratch,
        x: &mut [Vec3],
    ) {
        if volume.holds(x, target) {
            return;
        }
        // A fused solve gave the direction already (see `solve_vertices`).
        if !self.solve.fuses_steps() {
            volume.gradient(x, &mut s.volume_gradient);
            self.solve
                .solve_nodes_step(&s.volume_gradient, &mut s.solve, &mut s.volume_direction);
        }
        volume.step_to(x, &s.volume_direction, target);
    }

    /// Step 3 into `out`; where the solve fuses steps and the volume has a
    /// target, with step 4's direction for the gradient predicted from the
    /// edge vectors, in the same pass over the factor.
    fn solve_vertices(&self, target: Option<Target>, s: &mut Scratch, out: &mut [Vec3]) {
        match self.volume.as_ref().filter(|_| target.is_some()) {
            Some(volume) if self.solve.fuses_steps() => {
                let c = &*self.connectivity;
                volume.predicted_gradient(c, &s.edge_vectors, &mut s.volume_gradient);
                self.solve.solve_with_step(
                    &s.edge_vectors,
                    &s.volume_gradient,
                    &mut s.solve,
                    out,
                    &mut s.volume_direction,
                );
            }
            _ => self.solve.solve(&s.edge_vectors, &mut s.solve, out),
        }
    }

    /// Step 3's right-hand side: each edge's vector, the mean of its two
    /// faces' predictions.
    fn edge_vectors(&self, s: &mut Scratch) {
        if s.edge_vectors.is_empty() {
            std::mem::swap(&mut s.corrections, &mut s.edge_vectors);
        }
        let frames = Frames {
            normals: &s.normals,
            directions: &s.directions,
        };
        let (turn, length) = (&s.turn, &s.length);
        pieces(&mut s.edge_vectors, |first, vectors| {
            let kernel = EdgeVectors {
                sides: &self.sides,
                turn,
                frames,
                length,
                vectors: vectors.as_mut_ptr(),
                first,
            };
            // SAFETY: the piece holds these edges from `first` on; the
            // sides are every edge's.
            unsafe { kernel.run(first..first + vectors.len()) };
        });
    }
}

/// What the plan holds that needs no factor, made beside the
/// factorisations ([`IntrinsicPlan::through`]).
struct BesideFactors {
    tree: FrameTree,
    sides: EdgeSides,
    triangle_edges: Vec<[u32; 3]>,
    refinement: Option<Refinement>,
    volume: Option<VolumeCorrection>,
    placement: KeyPlacement,
    orientation: Orientation,
}

impl BesideFactors {
    /// For the keys of `sequence`, the triangles by their first half-edge,
    /// the tree from its edges' dihedral variation, which are collapsed and
    /// its root face, `refine` steps and the volume target.
    fn new(
        sequence: &MorphSequence,
        triangles: &[u32],
        (variation, collapsed, root): (&[f64], &[bool], u32),
        refine: usize,
        volume: VolumeTarget,
    ) -> BesideFactors {
        let c = &**sequence.connectivity();
        let sides = edge_sides(c);
        let tree = FrameTree::new(
            c,
            (&sides.face, &sides.twin_face),
            variation,
            collapsed,
            root,
        );
        let keys = sequence.keys();
        let ends = MorphPair {
            a: keys[0].clone(),
            b: keys[keys.len() - 1].clone(),
        };
        let placement = KeyPlacement::new(sequence);
        BesideFactors {
            tree,
            sides,
            triangle_edges: triangles
                .iter()
                .map(|&h| [0, 1, 2].map(|k| c.edge(HalfedgeId(h + k)).0))
                .collect(),
            refinement: (refine > 0).then(|| Refinement::through(sequence, refine)),
            volume: (volume != VolumeTarget::Unconstrained).then(|| VolumeCorrection::new(&ends)),
            orientation: Orientation::through(&placement.positions),
            placement,
        }
    }
}

/// Every edge's sides: its first half-edge and twin, and their faces.
fn edge_sides(c: &Connectivity) -> EdgeSides {
    let halfedge: Vec<u32> = (0..c.edge_count())
        .map(|e| c.edge_halfedge(EdgeId::new(e)).0)
        .collect();
    let twin: Vec<u32> = halfedge.iter().map(|&h| c.twin(HalfedgeId(h)).0).collect();
    let face_of = |halfedges: &[u32]| halfedges.iter().map(|&h| c.face(HalfedgeId(h)).0).collect();
    EdgeSides {
        face: face_of(&halfedge),
        twin_face: face_of(&twin),
        halfedge,
        twin,
    }
}

/// Every scalar of `path` at t into `out`, in pieces at once on a large mesh
/// (each scalar as [`ScalarPath::evaluate`] computes it).
fn evaluate_path(path: &ScalarPath, t: f64, out: &mut [f64]) {
    if out.len() < 2 * PIECE {
        path.evaluate(t, out);
    } else if let Some((start, change)) = path.lerp_parts() {
        // A pair's lerp in a loop the compiler vectorises (the path's own
        // formula, so the same bits).
        pieces(out, |first, piece| {
            let parts = start[first..].iter().zip(&change[first..]);
            for (x, (&a, &d)) in piece.iter_mut().zip(parts) {
                *x = a + t * d;
            }
        });
    } else {
        let point = path.at(t);
        pieces(out, |first, piece| {
            for (k, x) in piece.iter_mut().enumerate() {
                *x = point.value(first + k);
            }
        });
    }
}

/// Edge weights of the vertex solve: `1 / l̄²` for the mean `l̄` of the
/// edge's lengths over the keys (a pair: at both ends), so that the least
/// squares weighs each edge's relative error (what a mesh's short edges
/// need), with a weight that does not depend on t. The mean, not the
/// geometric mean: an edge that a general correspondence collapses (length
/// 0 on one side) then weighs as its other side says, where `1 / (l^A l^B)`
/// would let it dominate the solve.
fn relative_weights(keys: &[IntrinsicParameters]) -> Vec<f64> {
    let count = keys.len() as f64;
    let shortest =
        SHORTEST_WEIGHED * keys.iter().map(|k| mean(&k.edge_length)).sum::<f64>() / count;
    (0..keys[0].edge_length.len())
        .map(|e| {
            let l = keys.iter().map(|k| k.edge_length[e]).sum::<f64>() / count;
            let l = l.max(shortest);
            1.0 / (l * l).max(f64::MIN_POSITIVE)
        })
        .collect()
}

/// The edges a general correspondence collapses to a point on one side
/// (length at most [`COLLAPSED`] of that side's mean).
fn collapsed_edges(keys: &[IntrinsicParameters]) -> Vec<bool> {
    let tiny: Vec<f64> = keys
        .iter()
        .map(|k| COLLAPSED * mean(&k.edge_length))
        .collect();
    (0..keys[0].edge_length.len())
        .map(|e| {
            keys.iter()
                .zip(&tiny)
                .any(|(k, &tiny)| k.edge_length[e] <= tiny)
        })
        .collect()
}

impl Plan for IntrinsicPlan {
    type Scratch = Scratch;

    fn method(&self) -> Method {
        Method::Intrinsic
    }

    fn connectivity(&self) -> &Arc<Connectivity> {
        &self.connectivity
    }

    fn scratch(&self) -> Scratch {
        let c = &*self.connectivity;
        let channel = self.polygon_halfedges.len();
        let own_corrections = c.edge_count() < OWN_CORRECTIONS_BELOW;
        Scratch {
            length: vec![0.0; c.edge_count()],
            turn: vec![[0.0; 2]; c.halfedge_count()],
            angle: vec![0.0; channel],
            cos: vec![0.0; channel],
            sin: vec![0.0; channel],
            bend_cos: vec![0.0; c.edge_count()],
            bend_sin: vec![0.0; c.edge_count()],
            corrections: if own_corrections {
                vec![[0.0; 3]; c.edge_count()]
            } else {
                Vec::new()
            },
            own_corrections,
            normals: vec![[0.0; 3]; c.face_count()],
            directions: vec![[0.0; 3]; c.face_count()],
            rotations: vec![[0.0; 3]; c.face_count()],
            frame_scratch: self.frame_solve.scratch(),
            edge_vectors: vec![[0.0; 3]; c.edge_count()],
            solve: self.solve.scratch(),
            refine: self.refinement.as_ref().map(Refinement::scratch),
            volume_gradient: vec![[0.0; 3]; c.vertex_count()],
            volume_direction: vec![[0.0; 3]; c.vertex_count()],
            contacts: self.contacts.as_ref().map(ContactPlan::scratch),
        }
    }

    fn evaluate(&self, t: f64, scratch: &mut Scratch, out: &mut [Vec3]) {
        self.evaluate_at_volume(t, self.target(t), scratch, out, &mut Unmarked);
    }

    fn evaluate_to_volume(&self, t: f64, volume: f64, scratch: &mut Scratch, out: &mut [Vec3]) {
        let target = self.volume.as_ref().map(|_| Target {
            volume,
            tolerance: 0.0,
        });
        self.evaluate_at_volume(t, target, scratch, out, &mut Unmarked);
    }

    fn placement(&self) -> Option<&KeyPlacement> {
        Some(&self.keys)
    }
}

impl IntrinsicPlan {
    /// The plan's volume target at t (`None`: the volume is left alone).
    fn target(&self, t: f64) -> Option<Target> {
        let tolerance = if self.refinement.is_some() {
            REFINED_LERP_TOLERANCE
        } else {
            LERP_TOLERANCE
        };
        self.volume.as_ref().map(|v| Target {
            volume: match &self.volume_path {
                Some(path) => path.at(t).value(0),
                None => v.lerp(t),
            },
            tolerance,
        })
    }

    /// The in-between at t, moved to the volume `target` where one is given,
    /// each step's end marked in `steps`.
    fn evaluate_at_volume(
        &self,
        t: f64,
        target: Option<Target>,
        s: &mut Scratch,
        out: &mut [Vec3],
        steps: &mut impl Steps,
    ) {
        self.face_shapes(t, s, steps);
        self.frames(t, s, steps);
        self.edge_vectors(s);
        steps.done("edge vectors");
        self.solve_vertices(target, s, out);
        steps.done("vertex solve");
        let volume = self.volume.as_ref().zip(target);
        if let Some((correction, target)) = volume {
            self.correct_volume(correction, target, s, out);
        }
        steps.done("volume");
        if let (Some(refinement), Some(scratch)) = (&self.refinement, &mut s.refine) {
            refinement.run(t, scratch, out, volume);
        }
        steps.done("refine");
        self.orientation.apply(t, out);
        steps.done("orientation");
        // After the orientation: the samples' moves are kept in the frames'
        // placed coordinates (a refined frame's own are its solve's).
        if let (Some(contacts), Some(scratch)) = (&self.contacts, &mut s.contacts) {
            contacts.resolve(t, scratch, out);
        }
        steps.done("contacts");
    }

    /// One whole evaluation at t (with the exact keys and the centroid's
    /// placement, as every caller gets it), and the seconds each step took,
    /// in order: for benchmarks that split a frame.
    pub fn step_seconds(
        &self,
        t: f64,
        scratch: &mut Scratch,
        out: &mut [Vec3],
    ) -> Vec<(&'static str, f64)> {
        let mut clock = Clock {
            last: Instant::now(),
            seconds: Vec::with_capacity(16),
        };
        self.keys.around(t, out, |out| {
            self.evaluate_at_volume(t, self.target(t), scratch, out, &mut clock)
        });
        clock.done("placement");
        clock.seconds
    }
}

/// Where an evaluation marks the end of each of its steps
/// ([`IntrinsicPlan::step_seconds`]).
trait Steps {
    fn done(&mut self, step: &'static str);
}

/// An evaluation's steps unmarked: nothing to do.
struct Unmarked;

impl Steps for Unmarked {
    #[inline(always)]
    fn done(&mut self, _: &'static str) {}
}

/// Each step's seconds since the previous step's end.
struct Clock {
    last: Instant,
    seconds: Vec<(&'static str, f64)>,
}

impl Steps for Clock {
    fn done(&mut self, step: &'static str) {
        let now = Instant::now();
        self.seconds.push((step, (now - self.last).as_secs_f64()));
        self.last = now;
    }
}
