//! Interpolation methods. Every method is split into a *plan*, built once
//! for a pair (A, B) with a correspondence and holding everything that does
//! not depend on t, and an allocation-free `evaluate_into(t, out)`. Frames
//! at different t are independent and are evaluated in parallel.

mod contact;
mod dg_blend;
mod frame_lanes;
mod general;
mod intrinsic;
mod keyframes;
mod linear;
mod orientation;
mod pieces;
mod planes;
mod propagation;
mod refine;
mod tree;
mod two_phase;
mod volume;

pub use dg_blend::DgBlendPlan;
pub use general::plan_general;
pub use intrinsic::sampled::{
    SampledFrames, SampledPlan, Sampling, MOST_SAMPLE_INTERVALS, REFINABLE, SAMPLED_VERTICES,
    SAMPLES_BYTES, SAMPLE_BYTES_PER_VERTEX, SAMPLE_INTERVALS, SAMPLING_TOLERANCE,
};
pub use intrinsic::IntrinsicPlan;
pub use linear::LinearPlan;
pub use planes::{FaceScalar, PlanePlan, AREA_CONVERGED, AREA_SETTLED};
pub use refine::DIHEDRAL_WEIGHT;
pub use two_phase::{TwoPhaseForm, TwoPhasePlan};
pub use volume::VolumeTarget;

use crate::geometry::vector::Vec3;
use crate::mesh::{Connectivity, MeshError};
use crate::parameters::{MorphPair, MorphSequence};
use keyframes::KeyPlacement;
use rayon::prelude::*;
use std::fmt;
use std::str::FromStr;
use std::sync::Arc;

/// The interpolation methods the engine offers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Method {
    /// The linear vertex path (thesis ch. 2.3.1 a), the baseline.
    Linear,
    /// Two-phase intrinsic interpolation exactly as the thesis gives it
    /// (ch. 5.2 and 6): normals, then vertices, breadth first.
    TwoPhase,
    /// The same propagation carrying a full frame per face (docs/design.md §4.2).
    TwoPhaseFrames,
    /// Order-independent reconstruction from the interpolated parameters
    /// (docs/design.md §4.7): tree frames, vertices by a global least squares.
    Intrinsic,
    /// The deformation-gradient blend: per-face rotations slerped, stretches
    /// lerped, positions from the same prefactored solve (the usual baseline).
    DgBlend,
    /// The connected EDI (thesis ch. 5.3): FAG normals, lerped distances
    /// from the centre of gravity, vertices from the planes.
    FagEdi,
    /// The connected EGI (thesis ch. 5.4): FAG normals, lerped areas, plane
    /// offsets by Gauss–Newton.
    FagEgi,
}

impl Method {
    pub const ALL: &'static [Method] = &[
        Method::Linear,
        Method::TwoPhase,
        Method::TwoPhaseFrames,
        Method::Intrinsic,
        Method::DgBlend,
        Method::FagEdi,
        Method::FagEgi,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Method::Linear => "linear",
            Method::TwoPhase => "two-phase",
            Method::TwoPhaseFrames => "two-phase-frames",
            Method::Intrinsic => "intrinsic",
            Method::DgBlend => "dg-blend",
            Method::FagEdi => "fag-edi",
            Method::FagEgi => "fag-egi",
        }
    }
}

/// What a method takes and what it reports: the one table the binding, the
/// Python facade, the CLI and the writers read instead of branching on names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Capabilities {
    /// Morphs under a general correspondence ([`plan_general`]; `intrinsic`
    /// there needs a triangle super-graph).
    pub general_correspondence: bool,
    /// Reproduces any polygon, planar or not, so its non-planar polygons are
    /// never split into triangles (the others read face parameters, which a
    /// non-planar polygon does not have).
    pub any_polygon: bool,
    /// Takes [`PlanOptions::refine`].
    pub refine: bool,
    /// Takes [`PlanOptions::normals`].
    pub normals: bool,
    /// Takes [`PlanOptions::volume`].
    pub volume: bool,
    /// Reports [`Interpolator::closure`] (it averages candidates).
    pub closure: bool,
    /// Reports [`Interpolator::defects`] (it builds the in-between from planes).
    pub defects: bool,
}

impl Method {
    pub const fn capabilities(self) -> Capabilities {
        let none = Capabilities {
            general_correspondence: false,
            any_polygon: false,
            refine: false,
            normals: false,
            volume: false,
            closure: false,
            defects: false,
        };
        match self {
            Method::Linear => Capabilities {
                general_correspondence: true,
                any_polygon: true,
                ..none
            },
            Method::TwoPhase | Method::TwoPhaseFrames => Capabilities {
                general_correspondence: true,
                closure: true,
                ..none
            },
            Method::Intrinsic => Capabilities {
                general_correspondence: true,
                refine: true,
                volume: true,
                ..none
            },
            Method::DgBlend => Capabilities {
                any_polygon: true,
                ..none
            },
            Method::FagEdi | Method::FagEgi => Capabilities {
                normals: true,
                defects: true,
                ..none
            },
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Method::ALL
            .iter()
            .copied()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Method::ALL.iter().map(|m| m.name()).collect();
                format!("unknown method '{s}': choose one of {}", names.join(", "))
            })
    }
}

/// How far the candidates that an averaging interpolator combines disagree
/// (docs/design.md §5): around each averaged normal, the mean and largest angle
/// (radians); around each averaged vertex, the mean and largest distance over
/// the mean interpolated edge length.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Closure {
    pub normal_mean: f64,
    pub normal_max: f64,
    pub vertex_mean: f64,
    pub vertex_max: f64,
}

/// How far a plane-based in-between (`fag-edi`, `fag-egi`) is from being a
/// polyhedron with the interpolated data: per vertex, the root mean square
/// distance from the planes of its faces over the lerped mean edge length
/// (mean, max; the thesis's Fig. 5.7 defects); for `fag-egi`, the relative
/// area residual per face (mean, max) against the closed lerped areas, the
/// largest relative change that closed them (Minkowski's Σ A N = 0), and
/// whether the Gauss–Newton reached [`AREA_CONVERGED`], or settled at a
/// least-squares minimum within [`AREA_SETTLED`].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Defects {
    pub vertex_mean: f64,
    pub vertex_max: f64,
    pub area_mean: Option<f64>,
    pub area_max: Option<f64>,
    pub area_correction: Option<f64>,
    pub converged: bool,
}

/// Normalised determinant (det / (trace/3)³ of Σ N Nᵀ) below which a
/// vertex's face planes count as not fixing it.
pub(crate) const FACE_SPAN_TOLERANCE: f64 = 1e-9;

/// One method's plan: everything about a pair (or a sequence) that does not
/// depend on t, and its evaluation at any t in its own typed scratch memory.
/// Every plan is an [`Interpolator`] through the one blanket implementation
/// below, which is where the scratch's type is erased for `dyn` callers.
pub trait Plan: Send + Sync {
    /// Per-evaluation memory, made once per thread by [`Plan::scratch`] so
    /// that evaluating allocates nothing.
    type Scratch: Send + 'static;
    fn method(&self) -> Method;
    fn connectivity(&self) -> &Arc<Connectivity>;
    fn scratch(&self) -> Self::Scratch;
    /// Writes the vertex positions of M(t) into `out` (one per vertex),
    /// before the [`Plan::placement`]; allocates nothing.
    fn evaluate(&self, t: f64, scratch: &mut Self::Scratch, out: &mut [Vec3]);
    /// The exact keys and the centroid placement that the wrapper does around
    /// [`Plan::evaluate`]: at a key's time (t = 0 and t = 1 for a pair) the
    /// output is that key itself; `None` for a plan whose evaluation is
    /// already both (`linear`).
    fn placement(&self) -> Option<&KeyPlacement> {
        None
    }
    /// [`Plan::evaluate`] with the in-between given `volume` instead of its
    /// plan's target, for the plans that correct the volume (`intrinsic`
    /// unless planned with [`VolumeTarget::Unconstrained`]); the others
    /// ignore it. The keys stay the inputs.
    fn evaluate_to_volume(
        &self,
        t: f64,
        volume: f64,
        scratch: &mut Self::Scratch,
        out: &mut [Vec3],
    ) {
        let _ = volume;
        self.evaluate(t, scratch, out);
    }
    /// The closure error at t, for methods that average candidates.
    fn closure(&self, _t: f64) -> Option<Closure> {
        None
    }
    /// The plane defects at t, for the plane-based methods.
    fn defects(&self, _t: f64) -> Option<Defects> {
        None
    }
    /// For frames sampled in the plan ([`SampledPlan`]), how; `None` when
    /// every frame is reconstructed.
    fn sampled_frames(&self) -> Option<SampledFrames> {
        None
    }
}

/// Scratch memory of one evaluation of a `dyn` [`Interpolator`], made by
/// [`Interpolator::workspace`]: its plan's [`Plan::Scratch`], type-erased
/// here and only here.
pub struct Workspace(Box<dyn std::any::Any + Send>);

impl Workspace {
    /// The plan's scratch; a workspace of another plan's type is a caller's
    /// mistake (each plan's workspace comes from that plan).
    fn of<S: 'static>(&mut self) -> &mut S {
        self.0
            .downcast_mut::<S>()
            .expect("a workspace made by this plan")
    }
}

/// A planned interpolation behind `dyn`: `evaluate_with` writes the
/// in-between M(t). Implemented for every [`Plan`].
pub trait Interpolator: Send + Sync {
    fn method(&self) -> Method;
    fn connectivity(&self) -> &Arc<Connectivity>;
    /// Fresh scratch memory for [`Interpolator::evaluate_with`].
    fn workspace(&self) -> Workspace;
    /// [`Plan::evaluate`] in `workspace` from [`Interpolator::workspace`].
    fn evaluate_with(&self, t: f64, workspace: &mut Workspace, out: &mut [Vec3]);
    /// [`Plan::evaluate_to_volume`] in `workspace`.
    fn evaluate_to_volume(&self, t: f64, volume: f64, workspace: &mut Workspace, out: &mut [Vec3]);
    /// [`Plan::closure`].
    fn closure(&self, t: f64) -> Option<Closure>;
    /// [`Plan::defects`].
    fn defects(&self, t: f64) -> Option<Defects>;
    /// [`Plan::sampled_frames`].
    fn sampled_frames(&self) -> Option<SampledFrames>;
    /// One evaluation with its own workspace.
    fn evaluate_into(&self, t: f64, out: &mut [Vec3]) {
        let mut workspace = self.workspace();
        self.evaluate_with(t, &mut workspace, out);
    }
}

impl<P: Plan> Interpolator for P {
    fn method(&self) -> Method {
        Plan::method(self)
    }
    fn connectivity(&self) -> &Arc<Connectivity> {
        Plan::connectivity(self)
    }
    fn workspace(&self) -> Workspace {
        Workspace(Box::new(self.scratch()))
    }
    fn evaluate_with(&self, t: f64, workspace: &mut Workspace, out: &mut [Vec3]) {
        let scratch = workspace.of::<P::Scratch>();
        placed(self, t, out, |out| self.evaluate(t, scratch, out));
    }
    fn evaluate_to_volume(&self, t: f64, volume: f64, workspace: &mut Workspace, out: &mut [Vec3]) {
        let scratch = workspace.of::<P::Scratch>();
        placed(self, t, out, |out| {
            Plan::evaluate_to_volume(self, t, volume, scratch, out)
        });
    }
    fn closure(&self, t: f64) -> Option<Closure> {
        Plan::closure(self, t)
    }
    fn defects(&self, t: f64) -> Option<Defects> {
        Plan::defects(self, t)
    }
    fn sampled_frames(&self) -> Option<SampledFrames> {
        Plan::sampled_frames(self)
    }
}

/// `evaluate`'s output with the plan's [`Plan::placement`] around it.
fn placed<P: Plan>(plan: &P, t: f64, out: &mut [Vec3], evaluate: impl FnOnce(&mut [Vec3])) {
    match plan.placement() {
        Some(placement) => placement.around(t, out, evaluate),
        None => evaluate(out),
    }
}

/// Options of a plan that some methods take.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlanOptions {
    /// `intrinsic`: Gauss–Newton refinement steps after the first solve.
    pub refine: usize,
    /// `fag-edi`, `fag-egi`: which form of the FAG interpolation gives the
    /// normals (default: the frame form, defined on coplanar faces too).
    pub normals: TwoPhaseForm,
    /// `intrinsic`: the volume the in-betweens are given.
    pub volume: VolumeTarget,
    /// `intrinsic`: whether its frames are sampled in the plan
    /// ([`SampledPlan`]).
    pub sampling: Sampling,
    /// `intrinsic`: the contact step (see `contact.rs`): off by default, on
    /// for a resampled domain (issue 22).
    pub contacts: bool,
}

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions {
            refine: 0,
            normals: TwoPhaseForm::Frames,
            volume: VolumeTarget::Lerp,
            sampling: Sampling::Automatic,
            contacts: false,
        }
    }
}

/// Plans `method` for `pair`.
pub fn plan(method: Method, pair: &MorphPair) -> Result<Box<dyn Interpolator>, MeshError> {
    plan_with(method, pair, PlanOptions::default())
}

/// A polygon face whose non-planarity (see
/// [`crate::geometry::face_nonplanarity`]) exceeds this in A or in B is
/// morphed as its triangles by the methods that read intrinsic parameters:
/// those of a non-planar polygon are undefined, and measuring them in its
/// best-fit plane loses its distance from that plane, so A → A would not give
/// A (spot's quads, below the user's 1e-4 planarity tolerance: 2.9e-3 of the
/// diagonal for two-phase). Far above the rounding of a planar face's
/// measure (≈ 1e-16 of its coordinates over its diameter), so a turned or
/// moved planar face is never split where the original is not.
pub const PLANAR_FOR_PARAMETERS: f64 = 1e-12;

/// Plans `method` for `pair` with `options`; an error when the method does
/// not apply to the pair (e.g. `fag-egi` with a non-convex face).
///
/// The methods built on face parameters (all but `linear` and `dg-blend`,
/// which reproduce any polygon) plan on a copy of the pair whose polygons off
/// their plane by more than [`PLANAR_FOR_PARAMETERS`] are split into
/// triangles (the same vertices, so the frames are positions of the pair's
/// own vertices and keep its faces).
pub fn plan_with(
    method: Method,
    pair: &MorphPair,
    options: PlanOptions,
) -> Result<Box<dyn Interpolator>, MeshError> {
    plan_keys(method, &MorphSequence::of_pair(pair), options)
}

/// Plans `method` through every key of `sequence` as [`plan_with`] plans a
/// pair (every method morphs sequences; a two-key sequence gets the pair's
/// plan, bit for bit).
pub fn plan_sequence(
    method: Method,
    sequence: &MorphSequence,
    options: PlanOptions,
) -> Result<Box<dyn Interpolator>, MeshError> {
    plan_keys(method, sequence, options)
}

/// [`plan_faces`] on the keys with their polygons off their plane (in any
/// key) split into triangles as in key 0, for the methods that read face
/// parameters; as they are when there are none, or when a split would make
/// a degenerate triangle.
fn plan_keys(
    method: Method,
    sequence: &MorphSequence,
    options: PlanOptions,
) -> Result<Box<dyn Interpolator>, MeshError> {
    if !method.capabilities().any_polygon {
        if let Some(split) = split_nonplanar_keys(sequence) {
            return plan_faces(method, &split, options);
        }
    }
    plan_faces(method, sequence, options)
}

/// The polygons off their plane in any key split, as in key 0.
fn split_nonplanar_keys(sequence: &MorphSequence) -> Option<MorphSequence> {
    let c = sequence.connectivity();
    // Triangles have no polygon to split: their non-planarity (0) is not
    // computed, nor kept in the keys (8 bytes a face each).
    if c.halfedge_count() == 3 * c.face_count() {
        return None;
    }
    let keys = sequence.keys();
    let mut worst = keys[0].face_nonplanarities().to_vec();
    for key in &keys[1..] {
        for (w, &x) in worst.iter_mut().zip(key.face_nonplanarities()) {
            *w = w.max(x);
        }
    }
    let split: Vec<bool> = worst.iter().map(|&w| w > PLANAR_FOR_PARAMETERS).collect();
    if !split.contains(&true) {
        return None;
    }
    let t = crate::mesh::triangulate_faces(c, keys[0].positions(), &split);
    let connectivity =
        Arc::new(Connectivity::from_csr(c.vertex_count(), &t.face_offsets, &t.face_vertices).ok()?);
    sequence.with_connectivity(&connectivity)
}

/// Plans `method` through the keys as their faces are.
fn plan_faces(
    method: Method,
    keys: &MorphSequence,
    options: PlanOptions,
) -> Result<Box<dyn Interpolator>, MeshError> {
    let two_phase = |form| Box::new(TwoPhasePlan::through(keys, form));
    let planes = |scalar| PlanePlan::through(keys, scalar, options.normals).map(Box::new);
    Ok(match method {
        Method::Linear => Box::new(LinearPlan::through(keys)),
        Method::TwoPhase => two_phase(TwoPhaseForm::Thesis),
        Method::TwoPhaseFrames => two_phase(TwoPhaseForm::Frames),
        Method::Intrinsic => {
            IntrinsicPlan::through(keys, options.refine, options.volume).finished(keys, &options)
        }
        Method::DgBlend => Box::new(DgBlendPlan::through(keys)),
        Method::FagEdi => planes(FaceScalar::Distance)?,
        Method::FagEgi => planes(FaceScalar::Area)?,
    })
}

/// Scale (radians) of the dihedral change from A to B above which an edge's
/// equations lose weight (docs/design.md §4.7).
const FOLD_SCALE: f64 = 0.3;

/// A general correspondence's degenerate elements: edges at most this long
/// (against the mean edge length of their side) and faces at most this large
/// (against its square) count as collapsed there.
pub(crate) const COLLAPSED: f64 = 1e-12;

/// `1 / (1 + (Δ/σ)²)` of an edge whose dihedral angle changes by `change`
/// from A to B: slivers that fold far cannot have all their interpolated
/// angles met, so they must not dominate a least squares. t-independent.
pub(crate) fn fold_weight(change: f64) -> f64 {
    1.0 / (1.0 + (change / FOLD_SCALE).powi(2))
}

/// The mean of `values` (0 for none).
pub(crate) fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len().max(1) as f64
}

/// The lerp of the ends' volume centroids, where every in-between is put
/// (translation invariance without a distinguished vertex).
#[derive(Debug, Clone)]
pub(crate) struct LerpedCentroid {
    pub a: Vec3,
    pub b: Vec3,
    fan: crate::geometry::FanTriangles,
}

impl LerpedCentroid {
    pub fn new(pair: &MorphPair) -> LerpedCentroid {
        LerpedCentroid {
            a: pair.a.centroid(),
            b: pair.b.centroid(),
            fan: crate::geometry::FanTriangles::new(pair.connectivity()),
        }
    }

    /// Translates `positions` so that their volume centroid is the lerp.
    pub fn place(&self, t: f64, positions: &mut [Vec3]) {
        let target = crate::geometry::vector::lerp(self.a, self.b, t);
        move_centroid_to(&self.fan, target, positions);
    }
}

/// Translates `positions` (on `fan`'s faces) so that their volume centroid
/// is `target`.
pub(crate) fn move_centroid_to(
    fan: &crate::geometry::FanTriangles,
    target: Vec3,
    positions: &mut [Vec3],
) {
    use crate::geometry::vector::{add, sub};
    let (_, centroid) = fan.volume_and_centroid(positions);
    let shift = sub(target, centroid);
    pieces::pieces(positions, |_, piece| {
        for p in piece {
            *p = add(*p, shift);
        }
    });
}

/// Evaluates every t of `ts` into consecutive blocks of `out`
/// (`ts.len() × V` positions), frames in parallel.
pub fn evaluate_frames(interpolator: &dyn Interpolator, ts: &[f64], out: &mut [Vec3]) {
    frames_in_parallel(interpolator, ts.len(), out, |workspace, k, frame| {
        interpolator.evaluate_with(ts[k], workspace, frame)
    });
}

/// [`evaluate_frames`] with each frame given the volume of the same place in
/// `volumes` ([`Interpolator::evaluate_to_volume`]).
pub fn evaluate_frames_to_volumes(
    interpolator: &dyn Interpolator,
    ts: &[f64],
    volumes: &[f64],
    out: &mut [Vec3],
) {
    assert_eq!(volumes.len(), ts.len(), "one volume per t");
    frames_in_parallel(interpolator, ts.len(), out, |workspace, k, frame| {
        interpolator.evaluate_to_volume(ts[k], volumes[k], workspace, frame)
    });
}

/// Runs `evaluate(workspace, k, frame)` for frames k = 0, … of `out` in
/// parallel, one workspace per worker.
fn frames_in_parallel(
    interpolator: &dyn Interpolator,
    frames: usize,
    out: &mut [Vec3],
    evaluate: impl Fn(&mut Workspace, usize, &mut [Vec3]) + Sync,
) {
    let v = interpolator.connectivity().vertex_count();
    assert_eq!(out.len(), frames * v, "output holds ts.len() × V positions");
    if v == 0 {
        return;
    }
    out.par_chunks_mut(v).enumerate().for_each_init(
        || interpolator.workspace(),
        |workspace, (k, frame)| evaluate(workspace, k, frame),
    );
}
