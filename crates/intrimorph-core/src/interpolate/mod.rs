//! Interpolation methods. Every method is split into a *plan*, built once
//! for a pair (A, B) with a correspondence and holding everything that does
//! not depend on t, and an allocation-free `evaluate_into(t, out)`. Frames
//! at different t are independent and are evaluated in parallel.

mod dg_blend;
mod general;
mod intrinsic;
mod linear;
pub(crate) mod orientation;
mod planes;
mod propagation;
mod refine;
mod two_phase;
mod vertex_solve;
mod volume;

pub use general::plan_general;
pub use intrinsic::IntrinsicPlan;
pub use linear::LinearPlan;
pub use planes::{FaceScalar, PlanePlan, AREA_CONVERGED, AREA_SETTLED};
pub use refine::DIHEDRAL_WEIGHT;
pub use two_phase::{TwoPhaseForm, TwoPhasePlan};
pub use volume::VolumeTarget;

use crate::geometry::vector::Vec3;
use crate::mesh::{Connectivity, Mesh, MeshError};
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
    /// The same propagation carrying a full frame per face (DESIGN.md §4.2).
    TwoPhaseFrames,
    /// Order-independent reconstruction from the interpolated parameters
    /// (DESIGN.md §4.7): tree frames, vertices by a global least squares.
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

/// Two shapes on one connectivity: the one-to-one correspondence of
/// identical connectivity (vertex i of A goes to vertex i of B).
#[derive(Debug, Clone)]
pub struct MorphPair {
    pub a: Arc<Mesh>,
    pub b: Arc<Mesh>,
}

impl MorphPair {
    pub fn new(a: Arc<Mesh>, b: Arc<Mesh>) -> Result<MorphPair, MeshError> {
        let (ca, cb) = (a.connectivity(), b.connectivity());
        if !Arc::ptr_eq(ca, cb) && ca != cb {
            return Err(MeshError::ConnectivityMismatch {
                reason: describe_mismatch(ca, cb),
            });
        }
        Ok(MorphPair { a, b })
    }

    pub fn connectivity(&self) -> &Arc<Connectivity> {
        self.a.connectivity()
    }
}

fn describe_mismatch(a: &Connectivity, b: &Connectivity) -> String {
    if a.vertex_count() != b.vertex_count() || a.face_count() != b.face_count() {
        return format!(
            "A has {} vertices and {} faces, B has {} vertices and {} faces",
            a.vertex_count(),
            a.face_count(),
            b.vertex_count(),
            b.face_count()
        );
    }
    for f in 0..a.face_count() {
        let face = crate::mesh::FaceId::new(f);
        if a.face_vertices(face) != b.face_vertices(face) {
            return format!(
                "face {face} is {:?} in A but {:?} in B",
                a.face_vertices(face),
                b.face_vertices(face)
            );
        }
    }
    "the faces are the same but the connectivity differs".to_string()
}

/// How far the candidates that an averaging interpolator combines disagree
/// (DESIGN.md §5): around each averaged normal, the mean and largest angle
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

/// Scratch memory of one evaluation, made once per thread by
/// [`Interpolator::workspace`] so that evaluating allocates nothing.
pub type Workspace = Box<dyn std::any::Any + Send>;

/// A planned interpolation: `evaluate_with` writes the in-between M(t).
pub trait Interpolator: Send + Sync {
    fn method(&self) -> Method;
    fn connectivity(&self) -> &Arc<Connectivity>;
    /// Fresh scratch memory for [`Interpolator::evaluate_with`].
    fn workspace(&self) -> Workspace {
        Box::new(())
    }
    /// Writes the vertex positions of M(t) into `out` (one per vertex),
    /// using `workspace` from [`Interpolator::workspace`]; allocates nothing.
    /// t = 0 gives A and t = 1 gives B exactly.
    fn evaluate_with(&self, t: f64, workspace: &mut Workspace, out: &mut [Vec3]);
    /// [`Interpolator::evaluate_with`] with the in-between given `volume`
    /// instead of its plan's target, for the plans that correct the volume
    /// (`intrinsic` unless planned with [`VolumeTarget::Unconstrained`]);
    /// the others ignore it. The ends stay the inputs.
    fn evaluate_to_volume(&self, t: f64, volume: f64, workspace: &mut Workspace, out: &mut [Vec3]) {
        let _ = volume;
        self.evaluate_with(t, workspace, out);
    }
    /// The closure error at t, for methods that average candidates; `None`
    /// for the others.
    fn closure(&self, _t: f64) -> Option<Closure> {
        None
    }
    /// The plane defects at t, for the plane-based methods; `None` for the
    /// others.
    fn defects(&self, _t: f64) -> Option<Defects> {
        None
    }
    /// One evaluation with its own workspace.
    fn evaluate_into(&self, t: f64, out: &mut [Vec3]) {
        let mut workspace = self.workspace();
        self.evaluate_with(t, &mut workspace, out);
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
}

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions {
            refine: 0,
            normals: TwoPhaseForm::Frames,
            volume: VolumeTarget::Lerp,
        }
    }
}

/// Plans `method` for `pair`.
pub fn plan(method: Method, pair: &MorphPair) -> Result<Box<dyn Interpolator>, MeshError> {
    plan_with(method, pair, PlanOptions::default())
}

/// Plans `method` for `pair` with `options`; an error when the method does
/// not apply to the pair (e.g. `fag-egi` with a non-convex face).
pub fn plan_with(
    method: Method,
    pair: &MorphPair,
    options: PlanOptions,
) -> Result<Box<dyn Interpolator>, MeshError> {
    let two_phase = |form| Box::new(TwoPhasePlan::new(pair, form));
    let planes = |scalar| PlanePlan::new(pair, scalar, options.normals).map(Box::new);
    Ok(match method {
        Method::Linear => Box::new(LinearPlan::new(pair)),
        Method::TwoPhase => two_phase(TwoPhaseForm::Thesis),
        Method::TwoPhaseFrames => two_phase(TwoPhaseForm::Frames),
        Method::Intrinsic => Box::new(IntrinsicPlan::new(pair, options.refine, options.volume)),
        Method::DgBlend => Box::new(dg_blend::DgBlendPlan::new(pair)),
        Method::FagEdi => planes(FaceScalar::Distance)?,
        Method::FagEgi => planes(FaceScalar::Area)?,
    })
}

/// Scale (radians) of the dihedral change from A to B above which an edge's
/// equations lose weight (DESIGN.md §4.7).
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

/// The inputs themselves at the ends: writes A at t = 0 and B at t = 1, bit for
/// bit, and says whether it did.
pub(crate) fn copy_end(t: f64, a: &[Vec3], b: &[Vec3], out: &mut [Vec3]) -> bool {
    match t {
        0.0 => out.copy_from_slice(a),
        1.0 => out.copy_from_slice(b),
        _ => return false,
    }
    true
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
        use crate::geometry::vector::{add, lerp, sub};
        let (_, centroid) = self.fan.volume_and_centroid(positions);
        let shift = sub(lerp(self.a, self.b, t), centroid);
        for p in positions.iter_mut() {
            *p = add(*p, shift);
        }
    }
}

/// Evaluates every t of `ts` into consecutive blocks of `out`
/// (`ts.len() × V` positions), frames in parallel.
pub fn evaluate_frames(interpolator: &dyn Interpolator, ts: &[f64], out: &mut [Vec3]) {
    let v = interpolator.connectivity().vertex_count();
    assert_eq!(
        out.len(),
        ts.len() * v,
        "output holds ts.len() × V positions"
    );
    if v == 0 {
        return;
    }
    out.par_chunks_mut(v).zip(ts.par_iter()).for_each_init(
        || interpolator.workspace(),
        |workspace, (frame, &t)| interpolator.evaluate_with(t, workspace, frame),
    );
}

/// [`evaluate_frames`] with each frame given the volume of the same place in
/// `volumes` ([`Interpolator::evaluate_to_volume`]).
pub fn evaluate_frames_to_volumes(
    interpolator: &dyn Interpolator,
    ts: &[f64],
    volumes: &[f64],
    out: &mut [Vec3],
) {
    let v = interpolator.connectivity().vertex_count();
    assert_eq!(volumes.len(), ts.len(), "one volume per t");
    assert_eq!(
        out.len(),
        ts.len() * v,
        "output holds ts.len() × V positions"
    );
    if v == 0 {
        return;
    }
    out.par_chunks_mut(v)
        .zip(ts.par_iter().zip(volumes))
        .for_each_init(
            || interpolator.workspace(),
            |workspace, (frame, (&t, &volume))| {
                interpolator.evaluate_to_volume(t, volume, workspace, frame)
            },
        );
}

/// Meshes for the interpolators' unit tests.
#[cfg(test)]
pub(crate) mod test_meshes {
    use crate::geometry::vector::Vec3;
    use crate::mesh::Connectivity;

    /// A closed triangulated sphere of `rings` × `segments` (poles at the
    /// ends), of radius 1 + k · `wobble` with k = 0, …, 4 in a pattern
    /// (irregular enough for a factorisation to form real supernodes).
    pub fn sphere(rings: usize, segments: usize, wobble: f64) -> (Connectivity, Vec<Vec3>) {
        let mut positions = vec![[0.0, 0.0, 1.0]];
        for r in 1..rings {
            let polar = std::f64::consts::PI * r as f64 / rings as f64;
            for s in 0..segments {
                let azimuth = std::f64::consts::TAU * s as f64 / segments as f64;
                let radius = 1.0 + wobble * ((3 * r + 7 * s) % 5) as f64;
                positions.push([
                    radius * polar.sin() * azimuth.cos(),
                    radius * polar.sin() * azimuth.sin(),
                    polar.cos(),
                ]);
            }
        }
        positions.push([0.0, 0.0, -1.0]);
        let south = (positions.len() - 1) as i64;
        let ring = |r: usize, s: usize| (1 + (r - 1) * segments + s % segments) as i64;
        let mut faces = Vec::new();
        for s in 0..segments {
            faces.push([0, ring(1, s), ring(1, s + 1)]);
            faces.push([south, ring(rings - 1, s + 1), ring(rings - 1, s)]);
            for r in 1..rings - 1 {
                let (a, b) = (ring(r, s), ring(r, s + 1));
                let (c, d) = (ring(r + 1, s), ring(r + 1, s + 1));
                faces.push([a, c, d]);
                faces.push([a, d, b]);
            }
        }
        let offsets: Vec<i64> = (0..=faces.len() as i64).map(|f| 3 * f).collect();
        let vertices: Vec<i64> = faces.concat();
        let c =
            Connectivity::from_csr(positions.len(), &offsets, &vertices).expect("a valid sphere");
        (c, positions)
    }
}
