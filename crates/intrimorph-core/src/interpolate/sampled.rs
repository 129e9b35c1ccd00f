//! Sampled frames of `intrinsic` on a large mesh (issue 26; docs/large-meshes.md,
//! "Sampled frames"). The reconstruction is an analytic function of t: every
//! step — lerped lengths, the tree's rotations by lerped dihedral angles, the
//! synchronisation's one Gauss–Newton step, the least squares of the vertices,
//! the turn of §6.3 — is smooth in t, and only the volume band's correction
//! switches on and off. So the plan reconstructs the in-between, unconstrained
//! and with its best rotation from A undone (its change of shape alone), at
//! `SAMPLE_INTERVALS + 1` evenly spaced times,
//! with the volume correction's direction at each; a frame is then the cubic
//! through the four samples nearest t (vertex by vertex), moved into the
//! volume band along the cubic of the directions exactly as a reconstructed
//! frame is, and turned and placed by the same rules (§6.3). Its cost is four
//! reads of the positions instead of two sparse solves.
//!
//! On a smooth morph the error of the cubic falls like the fourth power of the
//! spacing (near slivers that fold far, only in proportion to it). The plan
//! estimates it from the samples themselves — the cubic through every other
//! sample against the samples between — and keeps the samples only when that
//! estimate, taken as if the error fell only in proportion to the spacing, is
//! within [`SAMPLING_TOLERANCE`] of the bounding box's diagonal; else it
//! doubles the intervals once where it is within [`REFINABLE`] times of it
//! (within [`SAMPLES_BYTES`]), and failing that every frame is reconstructed.
//!
//! The criteria hold as for the reconstruction: the ends are the keys (the
//! wrapper's rule); A → A, and any rigid pair, samples A's shape at every
//! time, which the final turn moves rigidly; a rigid motion of both keys
//! leaves the samples as they are (each is A's frame's), and the final turn
//! and placement are the reconstruction's rules.

use super::keyframes::KeyPlacement;
use super::orientation::Orientation;
use super::pieces::pieces;
use super::volume::{Target, VolumeCorrection, LERP_TOLERANCE};
use super::{Method, Plan};
use crate::geometry::vector::{norm, sub, Vec3};
use crate::mesh::Connectivity;
use std::sync::Arc;

/// Below this many vertices every frame is reconstructed (the default,
/// [`Sampling::Automatic`]): a frame costs at most ~10 ms there, and every
/// pair of `benchmarks/quality.py` and the common-domain truth cases keep
/// their frames to the bit.
pub const SAMPLED_VERTICES: usize = 30_000;

/// Intervals between the samples (the plan reconstructs one frame fewer than
/// the samples: the ends are the keys). On the twisted icosphere of 10 k
/// vertices six intervals leave the frames 3.7e-7 of the diagonal from the
/// reconstruction on average and 1.8e-6 at most (estimated 5.9e-6), eight
/// 1.1e-7 and 5.7e-7, for two reconstructions more.
pub const SAMPLE_INTERVALS: usize = 6;

/// The most intervals the plan refines its samples to, doubling them from
/// [`SAMPLE_INTERVALS`] while the estimate is beyond the tolerance: a frame
/// with slivers that fold far changes fast in t near them. Estimates on
/// cheburashka's rest pose → poses 01, 04 and 08 (6.7 k vertices, dihedral
/// changes up to 178°): at six intervals 3.9e-4, 2.2e-4 and 5.4e-5 of the
/// diagonal, at twelve 1.0e-4, 7.5e-5 and 1.2e-5 (kept), at twenty-four
/// 4.4e-5 and 3.4e-5; the twisted icospheres 1.2e-5 at six.
pub const MOST_SAMPLE_INTERVALS: usize = 12;

/// Samples whose estimate is more than this many times the tolerance are not
/// refined (a doubling divided the estimates measured by 2–23; the
/// reconstructions for it would be lost).
pub const REFINABLE: f64 = 8.0;

/// What a sample holds per vertex: its position in double precision and its
/// direction in single.
pub const SAMPLE_BYTES_PER_VERTEX: usize = 36;

/// The samples are refined only while they take at most this much memory:
/// twelve intervals up to 547 k vertices. At 1.31 M faces (655 k vertices)
/// six intervals take 165 MB and the process's peak is 2.41 GB; twelve would
/// take 307 MB, past issue 26's 2.5 GB.
pub const SAMPLES_BYTES: usize = 256 << 20;

/// Largest estimated distance (over the bounding box's diagonal) of a sampled
/// frame's vertex from the reconstructed frame's for which the samples are
/// kept.
pub const SAMPLING_TOLERANCE: f64 = 2e-5;

/// Whether `intrinsic`'s frames are sampled (see the module's text).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Sampling {
    /// Sampled from [`SAMPLED_VERTICES`] vertices on, for a pair without
    /// refinement, when the estimate is within the tolerance.
    #[default]
    Automatic,
    /// Sampled whatever the size (a pair without refinement, within the
    /// tolerance).
    Always,
    /// Every frame reconstructed.
    Never,
}

impl Sampling {
    pub fn name(self) -> &'static str {
        match self {
            Sampling::Automatic => "auto",
            Sampling::Always => "on",
            Sampling::Never => "off",
        }
    }

    /// Whether a plan of `vertices` vertices is sampled (when it can be).
    pub(super) fn wanted(self, vertices: usize) -> bool {
        match self {
            Sampling::Automatic => vertices >= SAMPLED_VERTICES,
            Sampling::Always => true,
            Sampling::Never => false,
        }
    }
}

impl std::str::FromStr for Sampling {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        [Sampling::Automatic, Sampling::Always, Sampling::Never]
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| format!("unknown sampling '{s}': choose one of auto, on, off"))
    }
}

/// The samples: `intervals + 1` shapes (and directions) of V vertices each,
/// one after the other.
pub(super) struct Samples {
    pub intervals: usize,
    pub shapes: Vec<Vec3>,
    /// Empty when the volume is left alone; single precision, since a
    /// direction need not be exact (the step meets the volume along it).
    pub directions: Vec<[f32; 3]>,
}

impl Samples {
    /// The estimated largest distance of a sampled frame's vertex from the
    /// reconstructed one, over `diagonal`: the cubic through every other
    /// sample against each sample between, halved (the error at half the
    /// spacing if it fell only in proportion to it: near a sliver that folds
    /// far it falls that slowly, on smooth shapes like its fourth power).
    pub(super) fn deviation(&self, diagonal: f64) -> f64 {
        let v = self.shapes.len() / (self.intervals + 1);
        let coarse = self.intervals / 2;
        let mut worst: f64 = 0.0;
        for k in (1..self.intervals).step_by(2) {
            let (first, weights) = cubic(coarse, k as f64 / self.intervals as f64);
            let node = |i: usize| &self.shapes[2 * (first + i) * v..][..v];
            let nodes = [node(0), node(1), node(2), node(3)];
            let sample = &self.shapes[k * v..][..v];
            for (j, s) in sample.iter().enumerate() {
                let p = combine(&weights, [0, 1, 2, 3].map(|i| nodes[i][j]));
                // A sample that is not finite is no sample to keep (max
                // alone would pass over its NaN).
                let off = norm(sub(p, *s));
                worst = if off.is_nan() {
                    f64::INFINITY
                } else {
                    worst.max(off)
                };
            }
        }
        worst / 2.0 / diagonal.max(f64::MIN_POSITIVE)
    }
}

/// The first of the four samples (of `intervals + 1`, evenly spaced over
/// [0, 1]) nearest t, and their Lagrange weights at t.
fn cubic(intervals: usize, t: f64) -> (usize, [f64; 4]) {
    let x = t * intervals as f64;
    let first = ((x.floor() as isize - 1).max(0) as usize).min(intervals - 3);
    let u = x - first as f64;
    let (u1, u2, u3) = (u - 1.0, u - 2.0, u - 3.0);
    let weights = [
        -u1 * u2 * u3 / 6.0,
        u * u2 * u3 / 2.0,
        -u * u1 * u3 / 2.0,
        u * u1 * u2 / 6.0,
    ];
    (first, weights)
}

/// `Σ weights[i] · points[i]`, in that order.
#[inline(always)]
fn combine(weights: &[f64; 4], points: [Vec3; 4]) -> Vec3 {
    let mut p = [0.0; 3];
    for (w, q) in weights.iter().zip(points) {
        for d in 0..3 {
            p[d] += w * q[d];
        }
    }
    p
}

/// How a plan's frames are sampled ([`super::Plan::sampled_frames`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampledFrames {
    /// The intervals between the samples (evenly spaced over [0, 1]).
    pub intervals: usize,
    /// The estimated largest distance of a frame's vertex from the
    /// reconstructed frame's, over the keys' largest bounding-box diagonal.
    pub deviation: f64,
}

/// `intrinsic` through its samples (see the module's text), made by
/// [`super::IntrinsicPlan::sampled`].
pub struct SampledPlan {
    pub(super) connectivity: Arc<Connectivity>,
    pub(super) samples: Samples,
    pub(super) deviation: f64,
    pub(super) volume: Option<VolumeCorrection>,
    pub(super) orientation: Orientation,
    pub(super) keys: KeyPlacement,
}

/// Per-evaluation memory: the volume correction's direction at t.
pub struct SampledScratch {
    direction: Vec<Vec3>,
}

impl SampledPlan {
    /// Every vertex's cubic at t through `values` (the samples' one after
    /// the other, V each, read as vectors by `read`) into `out`.
    fn cubic_at<T: Copy + Sync>(
        &self,
        values: &[T],
        t: f64,
        out: &mut [Vec3],
        read: impl Fn(T) -> Vec3 + Sync,
    ) {
        let v = out.len();
        let (first, weights) = cubic(self.samples.intervals, t);
        let node = |i: usize| &values[(first + i) * v..][..v];
        let nodes = [node(0), node(1), node(2), node(3)];
        pieces(out, |start, piece| {
            for (j, p) in piece.iter_mut().enumerate() {
                let at = start + j;
                *p = combine(&weights, [0, 1, 2, 3].map(|i| read(nodes[i][at])));
            }
        });
    }

    fn evaluate_at_volume(
        &self,
        t: f64,
        target: Option<Target>,
        s: &mut SampledScratch,
        out: &mut [Vec3],
    ) {
        self.cubic_at(&self.samples.shapes, t, out, |p| p);
        if let (Some(volume), Some(target)) = (&self.volume, target) {
            if !volume.holds(out, target) {
                let wide = |d: [f32; 3]| d.map(f64::from);
                self.cubic_at(&self.samples.directions, t, &mut s.direction, wide);
                volume.step_to(out, &s.direction, target);
            }
        }
        self.orientation.apply(t, out);
    }
}

/// Stores a sample's direction in single precision.
pub(super) fn narrow(field: &[Vec3], out: &mut [[f32; 3]]) {
    for (o, d) in out.iter_mut().zip(field) {
        *o = d.map(|x| x as f32);
    }
}

impl Plan for SampledPlan {
    type Scratch = SampledScratch;

    fn method(&self) -> Method {
        Method::Intrinsic
    }

    fn connectivity(&self) -> &Arc<Connectivity> {
        &self.connectivity
    }

    fn scratch(&self) -> SampledScratch {
        let v = if self.samples.directions.is_empty() {
            0
        } else {
            self.connectivity.vertex_count()
        };
        SampledScratch {
            direction: vec![[0.0; 3]; v],
        }
    }

    fn evaluate(&self, t: f64, scratch: &mut SampledScratch, out: &mut [Vec3]) {
        let target = self.volume.as_ref().map(|v| Target {
            volume: v.lerp(t),
            tolerance: LERP_TOLERANCE,
        });
        self.evaluate_at_volume(t, target, scratch, out);
    }

    fn evaluate_to_volume(
        &self,
        t: f64,
        volume: f64,
        scratch: &mut SampledScratch,
        out: &mut [Vec3],
    ) {
        let target = self.volume.as_ref().map(|_| Target {
            volume,
            tolerance: 0.0,
        });
        self.evaluate_at_volume(t, target, scratch, out);
    }

    fn placement(&self) -> Option<&KeyPlacement> {
        Some(&self.keys)
    }

    fn sampled_frames(&self) -> Option<SampledFrames> {
        Some(SampledFrames {
            intervals: self.samples.intervals,
            deviation: self.deviation,
        })
    }
}
