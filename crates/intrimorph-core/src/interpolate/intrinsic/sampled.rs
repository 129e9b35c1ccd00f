//! Sampled frames of `intrinsic` on a large mesh (issue 26; docs/large-meshes.md,
//! "Sampled frames"). The reconstruction is a smooth function of t: every step
//! — lerped lengths, the tree's rotations by lerped dihedral angles, the
//! synchronisation's one Gauss–Newton step, the least squares of the vertices,
//! the turn of §6.3 — is, and only the volume band's correction switches on and
//! off. So the plan reconstructs the in-between, unconstrained and with its
//! best rotation from A undone (its change of shape alone), at
//! `SAMPLE_INTERVALS + 1` evenly spaced times, with the volume correction's
//! direction at each; a frame is then the cubic through the four samples
//! nearest t (vertex by vertex), moved into the volume band along the cubic of
//! the directions exactly as a reconstructed frame is, and turned and placed by
//! the same rules (§6.3). Its cost is four reads of the positions instead of
//! two sparse solves.
//!
//! On a smooth morph the error of the cubic falls like the fourth power of the
//! spacing; near slivers that fold far, only in proportion to it; and a
//! triangle nearly flat in a key opens like √t there, whose cubic's error
//! peaks early in the end interval. The plan estimates the error from the
//! samples themselves — the cubic through every other sample against the
//! samples between, halved (as if the error fell only in proportion to the
//! spacing) — and, where a key has a nearly flat triangle, measures it at
//! [`END_CHECK`] of the end intervals with two reconstructions more. It keeps
//! the samples only when that is within [`SAMPLING_TOLERANCE`] of the keys'
//! size (twice a vertex's largest distance from their mean, which no rigid
//! motion changes, so neither does the decision); else it doubles the
//! intervals once where it is within [`REFINABLE`] times of it (within
//! [`SAMPLES_BYTES`]), and failing that every frame is reconstructed.
//! A general correspondence's collapsed edges (geomorphs) are not sampled:
//! their faces open from nothing.
//!
//! The criteria hold as for the reconstruction: the ends are the keys (the
//! wrapper's rule); A → A, and any rigid pair, samples A's shape at every
//! time, which the final turn moves rigidly; a rigid motion of both keys moves
//! every sample and direction with A (each is in A's frame, in double
//! precision), and the final turn and placement are the reconstruction's rules.

use super::{IntrinsicPlan, Scratch, Unmarked};
use crate::geometry::vector::{norm, sub, Vec3};
use crate::interpolate::keyframes::KeyPlacement;
use crate::interpolate::orientation::Orientation;
use crate::interpolate::pieces::pieces;
use crate::interpolate::volume::{Target, VolumeCorrection, LERP_TOLERANCE};
use crate::interpolate::{Method, Plan};
use crate::mesh::Connectivity;
use rayon::prelude::*;
use std::sync::Arc;

/// Below this many vertices every frame is reconstructed (the default,
/// [`Sampling::Automatic`]): a frame costs at most ~10 ms there, and every
/// pair of `benchmarks/quality.py` and the common-domain truth cases keep
/// their frames to the bit.
pub const SAMPLED_VERTICES: usize = 30_000;

/// Intervals between the samples (the plan reconstructs one frame fewer than
/// the samples: the ends are the keys). On the twisted icospheres of 10 k and
/// 41 k vertices six intervals leave the frames 7.4e-7 of the keys' size from
/// the reconstruction on average and 2.0e-6 at most (estimated 1.8e-5).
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

/// What a sample holds per vertex: its position and its direction, in double
/// precision (single precision's rounding of the direction is not turned with
/// the keys: a rotated pair's frames moved by 1e-8 of the diagonal).
pub const SAMPLE_BYTES_PER_VERTEX: usize = 48;

/// The samples — and while they are refined, both levels — take at most this
/// much memory: six intervals up to 1.6 M vertices, a refinement up to 560 k.
/// At 1.31 M faces (655 k vertices) six intervals take 220 MB.
pub const SAMPLES_BYTES: usize = 512 << 20;

/// Largest estimated distance (over the keys' size) of a sampled frame's
/// vertex from the reconstructed frame's for which the samples are kept. The
/// estimate is conservative (on the twisted icospheres 1.8e-5 for frames at
/// most 2.0e-6 away); a frame 1.4e-4 of the diagonal off at a sliver moved
/// cheburashka 01's mean edge error by 1.4 %, one 5e-6 off by 0.1 %.
pub const SAMPLING_TOLERANCE: f64 = 4e-5;

/// A triangle whose two shorter sides exceed the longest by less than this
/// share of it in a key is nearly flat there: its corners open like √t.
pub const NEAR_FLAT: f64 = 0.01;

/// Where in the end intervals a nearly flat triangle's error is measured
/// (the share of the interval from the key): a cubic through √t misses it
/// most at about 0.15–0.2 of its first interval, not halfway.
pub const END_CHECK: f64 = 0.2;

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
    fn wanted(self, vertices: usize) -> bool {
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

/// How a plan's frames are sampled ([`Plan::sampled_frames`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampledFrames {
    /// The intervals between the samples (evenly spaced over [0, 1]).
    pub intervals: usize,
    /// The estimated largest distance of a frame's vertex from the
    /// reconstructed frame's, over the keys' size (twice the largest distance
    /// of a key's vertex from its mean).
    pub deviation: f64,
}

/// The samples: `intervals + 1` shapes (and directions) of V vertices each,
/// one after the other.
struct Samples {
    intervals: usize,
    shapes: Vec<Vec3>,
    /// Empty when the volume is left alone.
    directions: Vec<Vec3>,
}

impl Samples {
    /// Every vertex's cubic at t through `values` (the samples', one after
    /// the other, V each) into `out`.
    fn at(&self, values: &[Vec3], t: f64, out: &mut [Vec3]) {
        let v = out.len();
        let (first, weights) = cubic(self.intervals, t);
        let node = |i: usize| &values[(first + i) * v..][..v];
        let nodes = [node(0), node(1), node(2), node(3)];
        pieces(out, |start, piece| {
            for (j, p) in piece.iter_mut().enumerate() {
                let at = start + j;
                *p = combine(&weights, [0, 1, 2, 3].map(|i| nodes[i][at]));
            }
        });
    }

    /// The estimated largest distance of a sampled frame's vertex from the
    /// reconstructed one, over `size`: the cubic through every other sample
    /// against each sample between, halved (the error at half the spacing if
    /// it fell only in proportion to it).
    fn deviation(&self, size: f64) -> f64 {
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
                worst = worse(worst, norm(sub(p, *s)));
            }
        }
        worst / 2.0 / size.max(f64::MIN_POSITIVE)
    }
}

/// The larger of `worst` and `off`, infinite for a NaN (a sample that is not
/// finite is no sample to keep; max alone would pass over it).
fn worse(worst: f64, off: f64) -> f64 {
    if off.is_nan() {
        f64::INFINITY
    } else {
        worst.max(off)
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

/// `intrinsic` through its samples (see the module's text), made by
/// [`IntrinsicPlan::sampled`].
pub struct SampledPlan {
    connectivity: Arc<Connectivity>,
    samples: Samples,
    deviation: f64,
    volume: Option<VolumeCorrection>,
    orientation: Orientation,
    keys: KeyPlacement,
}

/// Per-evaluation memory: the volume correction's direction at t.
pub struct SampledScratch {
    direction: Vec<Vec3>,
}

impl SampledPlan {
    fn evaluate_at_volume(
        &self,
        t: f64,
        target: Option<Target>,
        s: &mut SampledScratch,
        out: &mut [Vec3],
    ) {
        self.samples.at(&self.samples.shapes, t, out);
        if let (Some(volume), Some(target)) = (&self.volume, target) {
            if !volume.holds(out, target) {
                self.samples
                    .at(&self.samples.directions, t, &mut s.direction);
                volume.step_to(out, &s.direction, target);
            }
        }
        self.orientation.apply(t, out);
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

impl IntrinsicPlan {
    /// This plan, or its frames sampled ([`SampledPlan`]) where `sampling`
    /// wants them and they can be: a pair without refinement or collapsed
    /// edges whose samples' estimated deviation is within
    /// [`SAMPLING_TOLERANCE`], at [`SAMPLE_INTERVALS`] intervals or, where
    /// that is not but within [`REFINABLE`] times, at twice as many (within
    /// [`SAMPLES_BYTES`]); else the plan itself. The sampled plan keeps no
    /// factor.
    pub fn sampled(self, sampling: Sampling) -> Result<SampledPlan, Box<IntrinsicPlan>> {
        let vertices = self.connectivity.vertex_count();
        let bytes = |count: usize| count * vertices * SAMPLE_BYTES_PER_VERTEX;
        let Some((start, change)) = self.length.lerp_parts() else {
            return Err(Box::new(self)); // more keys than a pair's
        };
        if self.refinement.is_some()
            || self.collapses
            || !sampling.wanted(vertices)
            || bytes(SAMPLE_INTERVALS + 1) > SAMPLES_BYTES
            || vertices == 0
        {
            return Err(Box::new(self));
        }
        let size = self.size();
        let near_flat = self.near_flat(start, change);
        let mut samples = self.samples(SAMPLE_INTERVALS, None);
        let deviation = loop {
            let mut deviation = samples.deviation(size);
            if deviation <= SAMPLING_TOLERANCE && near_flat {
                deviation = deviation.max(self.end_deviation(&samples, size));
            }
            if deviation <= SAMPLING_TOLERANCE {
                break deviation;
            }
            let finer = 2 * samples.intervals;
            let within_reach = deviation <= REFINABLE * SAMPLING_TOLERANCE;
            let both_levels = bytes(samples.intervals + 1) + bytes(finer + 1);
            if !within_reach || finer > MOST_SAMPLE_INTERVALS || both_levels > SAMPLES_BYTES {
                return Err(Box::new(self));
            }
            samples = self.samples(finer, Some(samples));
        };
        let IntrinsicPlan {
            connectivity,
            volume,
            orientation,
            keys,
            ..
        } = self;
        Ok(SampledPlan {
            connectivity,
            samples,
            deviation,
            volume,
            orientation,
            keys,
        })
    }

    /// The samples at `intervals + 1` evenly spaced times from 0 to 1, one
    /// per worker at once as a batch of frames is evaluated; those of
    /// `coarser` (at half as many intervals) are taken over.
    fn samples(&self, intervals: usize, coarser: Option<Samples>) -> Samples {
        let v = self.connectivity.vertex_count();
        let count = intervals + 1;
        let mut shapes = vec![[0.0; 3]; count * v];
        let mut directions = vec![[0.0; 3]; if self.volume.is_some() { count * v } else { 0 }];
        let taken_over = coarser.is_some();
        if let Some(coarser) = coarser {
            debug_assert_eq!(2 * coarser.intervals, intervals);
            for (k, shape) in coarser.shapes.chunks(v).enumerate() {
                shapes[2 * k * v..][..v].copy_from_slice(shape);
            }
            for (k, direction) in coarser.directions.chunks(v).enumerate() {
                directions[2 * k * v..][..v].copy_from_slice(direction);
            }
        }
        let mut direction_parts: Vec<&mut [Vec3]> = directions.chunks_mut(v).collect();
        direction_parts.resize_with(count, Default::default);
        // One scratch per worker (a scratch is ~0.35 GB at 1.3 M faces, and
        // a job of its own would make one per sample).
        let per_worker = (count / rayon::current_num_threads()).max(1);
        shapes
            .par_chunks_mut(v)
            .zip(direction_parts.into_par_iter())
            .enumerate()
            .with_min_len(per_worker)
            .for_each_init(
                || self.scratch(),
                |s, (k, (shape, direction))| {
                    if !(taken_over && k % 2 == 0) {
                        self.sample(k as f64 / intervals as f64, s, shape);
                        if !direction.is_empty() {
                            direction.copy_from_slice(&s.volume_direction);
                        }
                    }
                },
            );
        Samples {
            intervals,
            shapes,
            directions,
        }
    }

    /// The largest distance over `size` of the cubic through `samples` from
    /// the reconstruction at [`END_CHECK`] of the first and the last interval
    /// (two reconstructions, at once).
    fn end_deviation(&self, samples: &Samples, size: f64) -> f64 {
        let v = self.connectivity.vertex_count();
        let off_at = |t: f64| {
            let mut s = self.scratch();
            let (mut exact, mut sampled) = (vec![[0.0; 3]; v], vec![[0.0; 3]; v]);
            self.sample(t, &mut s, &mut exact);
            drop(s);
            samples.at(&samples.shapes, t, &mut sampled);
            let offs = exact.iter().zip(&sampled).map(|(p, q)| norm(sub(*p, *q)));
            offs.fold(0.0, worse)
        };
        let near = END_CHECK / samples.intervals as f64;
        let (first, last) = rayon::join(|| off_at(near), || off_at(1.0 - near));
        first.max(last) / size.max(f64::MIN_POSITIVE)
    }

    /// The unconstrained in-between at t, centred and with its best rotation
    /// from A undone (the turn of §6.3 at t = 0, so that a rigid pair's
    /// samples are all A's shape and every sample's motion is its change of
    /// shape alone), and where the plan corrects the volume, the
    /// correction's direction for it turned alike, in `s.volume_direction`.
    /// At t = 0 and 1 the shape is the key's, which is what the
    /// reconstruction gives there but for rounding (the interpolated
    /// parameters are the key's own): two reconstructions fewer, at the cost
    /// of the direction's pass of its own.
    fn sample(&self, t: f64, s: &mut Scratch, out: &mut [Vec3]) {
        let keys = self.keys.positions.keys();
        let key = match t {
            0.0 => Some(&keys[0]),
            1.0 => Some(&keys[keys.len() - 1]),
            _ => None,
        };
        let solved_direction = match key {
            Some(key) => {
                out.copy_from_slice(key);
                false
            }
            None => {
                self.face_shapes(t, s, &mut Unmarked);
                self.frames(t, s, &mut Unmarked);
                self.edge_vectors(s);
                self.solve_vertices(self.target(t), s, out);
                self.solve.fuses_steps()
            }
        };
        match &self.volume {
            Some(volume) => {
                if !solved_direction {
                    volume.gradient(out, &mut s.volume_gradient);
                    self.solve.solve_nodes_step(
                        &s.volume_gradient,
                        &mut s.solve,
                        &mut s.volume_direction,
                    );
                }
                self.orientation
                    .apply_with(0.0, out, &mut s.volume_direction);
            }
            None => self.orientation.apply(0.0, out),
        }
    }

    /// The keys' size: twice the largest distance of a key's vertex from its
    /// mean, the largest over the keys (no rigid motion changes it).
    fn size(&self) -> f64 {
        let size = |x: &[Vec3]| {
            let centre = crate::geometry::rotation::mean(x);
            2.0 * x.iter().map(|p| norm(sub(*p, centre))).fold(0.0, f64::max)
        };
        let keys = self.keys.positions.keys();
        keys.iter().map(|k| size(k)).fold(0.0, f64::max)
    }

    /// Whether a triangle is nearly flat ([`NEAR_FLAT`]) in a key, its edge
    /// lengths `start` in A and `start + change` in B.
    fn near_flat(&self, start: &[f64], change: &[f64]) -> bool {
        let flat = |l: [f64; 3]| {
            let longest = l[0].max(l[1]).max(l[2]);
            l[0] + l[1] + l[2] - 2.0 * longest <= NEAR_FLAT * longest
        };
        self.triangle_edges.iter().any(|edges| {
            let a = edges.map(|e| start[e as usize]);
            let b = edges.map(|e| start[e as usize] + change[e as usize]);
            flat(a) || flat(b)
        })
    }
}
