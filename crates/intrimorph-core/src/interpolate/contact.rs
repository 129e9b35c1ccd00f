//! `intrinsic`'s contact step (issue 22; docs/different-connectivity.md §7):
//! where an in-between crosses itself in face pairs that no key crosses in,
//! those pairs are taken apart in a few steps, each kept only if the frame
//! then crosses itself in fewer such pairs.
//!
//! * **Where** (the plan, once): the in-betweens at [`SAMPLES`] + 1 times between
//!   each two keys, counted whole. The faces of their pairs that no key has
//!   (the keys' own contacts are the inputs', and the ends must stay exact)
//!   are the seeds; their vertices grown by [`MOVING_RINGS`] rings may move,
//!   and the faces around those, [`CHECKED_RINGS`] rings more, are checked.
//!   No seed: the step is off, and every frame is as without it, bit for bit.
//!   Else each sample is taken apart as a frame is (below) and the moves are
//!   kept: a frame first adds the moves of the two sampled (or key: none)
//!   times around it, blended linearly in t, so that a contact moves
//!   smoothly where the samples part it, and from there takes apart what
//!   still crosses.
//! * **A frame**: the checked faces' pairs (a tree over them, its boxes
//!   refitted, and the engine's exact predicates) less the keys'. None: nothing moves. Else
//!   each pair of faces facing each other (normals at more than 120°: two
//!   parts of the surface in contact, or a thin part's sides through each
//!   other) is pushed apart along the difference of its normals, towards the
//!   side each face is on in the keys, by half its overlap along it plus a
//!   margin each, and each other pair (a fold: the faces share a vertex or face the same way)
//!   has its vertices moved towards their neighbours' mean; every move at
//!   most [`LARGEST_MOVE`] of the pair's mean edge length. The moves are
//!   spread over the moving vertices by Jacobi steps of the mean of the
//!   neighbours (the region's edge held at zero): a harmonic falloff. A step
//!   that crosses no less is halved, down to [`SMALLEST_STEP`]; then the
//!   step smooths every pair's vertices (folds and contacts alike) once, and
//!   stops if that does not help either; [`MOST_STEPS`] at most.
//!
//! Only relative positions and normals enter, so translation and rotation
//! invariance hold; the keys are never moved (each is its own copy, before
//! this step), and a morph whose sampled in-betweens cross nowhere new has
//! no step. Where the frame's own steps act the frames are not continuous in
//! t: a pair that starts to cross is parted by its margin at once, and a
//! step is kept or not (docs/different-connectivity.md §7 gives the jumps
//! measured); the blend alone is continuous and zero at the keys.

use crate::geometry::rotation::{apply, best_rotation_of, Matrix3, IDENTITY};
use crate::geometry::vector::{add, cross, dot, norm, normalize, scale, sub, Vec3};
use crate::mesh::{Connectivity, FaceId, Mesh, VertexId};
use crate::metrics::intersections::{intersecting_face_pairs, triangle_pair_intersects};
use crate::parameters::MorphSequence;
use rayon::prelude::*;
use std::sync::Arc;

/// In-betweens sampled between each two keys: at k / SAMPLES, k = 1 …
/// SAMPLES − 1, of the interval, and halfway from the first and the last of
/// those to the keys (where a key's own contacts shift, the in-betweens can
/// cross near it alone: cheburashka's truth case at t = .95).
pub const SAMPLES: usize = 8;

/// Vertex rings around the seeds' vertices that may move.
pub const MOVING_RINGS: usize = 2;

/// Face rings around the moving region's faces that are checked too (a
/// moved face may reach them).
pub const CHECKED_RINGS: usize = 1;

/// Steps per frame at most.
pub const MOST_STEPS: usize = 10;

/// Checked triangles per leaf of the search tree.
const LEAF: usize = 4;

/// Jacobi steps of the moves' falloff.
pub const FALLOFF_STEPS: usize = 10;

/// A move at most this share of the pair's mean edge length per step.
pub const LARGEST_MOVE: f64 = 0.5;

/// Pushed apart by the overlap plus this share of the mean edge length.
pub const MARGIN: f64 = 0.1;

/// Pairs whose normals' cosine is below this face each other (contact).
pub const FACING: f64 = -0.5;

/// A side in the keys within this of zero is a tie ([`ContactPlan`]'s
/// `in_front_in_keys`).
const SIDE_TIE: f64 = 1e-9;

/// A step halved down to this share before it is given up.
pub const SMALLEST_STEP: f64 = 0.5;

/// Checks of the crossings per frame at most (each a search of the checked
/// triangles, the step's cost): a frame whose pairs the steps cannot part
/// stops there.
pub const MOST_CHECKS: usize = 20;

/// Beyond this many faces (about 30 k vertices, where the large meshes' paths
/// of docs/large-meshes.md begin) the step is left off: the plan's eleven
/// whole counts would cost more than the rest of the plan (at 20 k faces
/// about 0.2 s against 0.06 s).
pub const MOST_FACES: usize = 60_000;

pub struct ContactPlan {
    /// Each checked triangle's corners and its face.
    corners: Vec<[u32; 3]>,
    faces: Vec<u32>,
    /// The moving vertices, and each one's neighbours (CSR).
    moving: Vec<u32>,
    neighbour_offsets: Vec<u32>,
    neighbours: Vec<u32>,
    /// Per vertex of the mesh, its index among the moving ones or `u32::MAX`.
    local: Vec<u32>,
    /// The keys' own crossing pairs (faces, smaller first), sorted, and per
    /// checked triangle whether its face is in one.
    key_pairs: Vec<(u32, u32)>,
    in_key_pair: Vec<bool>,
    /// The checked triangles in a tree's leaves, [`LEAF`] per leaf (a
    /// complete binary tree: leaf b holds slots `LEAF·b ..`; `u32::MAX` an
    /// empty slot), split at the first key's centroids; each check refits
    /// its boxes.
    slots: Vec<u32>,
    keys: Vec<Arc<Mesh>>,
    /// The sampled in-betweens' and the keys' times, in order, and at each
    /// the moving vertices before the step and the moves it made (both empty:
    /// none), which every frame blends.
    times: Vec<f64>,
    corrections: Vec<Sampled>,
}

/// A sample's moving vertices before the step, and its moves.
#[derive(Default)]
struct Sampled {
    before: Vec<Vec3>,
    moves: Vec<Vec3>,
}

impl Sampled {
    /// Moving vertex k's move turned by `rotation` (none for an empty
    /// sample).
    fn turned(&self, k: usize, rotation: &Matrix3) -> Vec3 {
        self.moves.get(k).map_or([0.0; 3], |&m| apply(rotation, m))
    }

    /// The best rotation from the sample's moving vertices to those of the
    /// frame `now` (each about its centroid), so that the moves follow a
    /// turning part and the blend is the same under any rigid motion of the
    /// frames; the identity for an empty sample.
    fn rotation_to(&self, now: &[Vec3], moving: &[u32]) -> Matrix3 {
        if self.moves.is_empty() {
            return IDENTITY;
        }
        let count = moving.len().max(1) as f64;
        let mut from = [0.0; 3];
        let mut to = [0.0; 3];
        for (k, &v) in moving.iter().enumerate() {
            from = add(from, self.before[k]);
            to = add(to, now[v as usize]);
        }
        let (from, to) = (scale(from, 1.0 / count), scale(to, 1.0 / count));
        best_rotation_of(
            (moving.iter().enumerate())
                .map(|(k, &v)| (sub(self.before[k], from), sub(now[v as usize], to))),
        )
    }
}

/// Per-evaluation memory of the step.
pub struct ContactScratch {
    lower: Vec<Vec3>,
    upper: Vec<Vec3>,
    node_lower: Vec<Vec3>,
    node_upper: Vec<Vec3>,
    pairs: Vec<(u32, u32)>,
    trial: Vec<(u32, u32)>,
    moves: Vec<Vec3>,
    spread: Vec<Vec3>,
    hits: Vec<u32>,
    saved: Vec<Vec3>,
}

impl ContactPlan {
    /// The step for `sequence`'s morph whose in-between at t (before this
    /// step) `evaluate` writes; `None` when no sampled in-between crosses
    /// itself where no key does, or the mesh is not all triangles.
    pub fn new(
        sequence: &MorphSequence,
        evaluate: impl Fn(f64, &mut [Vec3]) + Sync,
    ) -> Option<ContactPlan> {
        let c = &**sequence.connectivity();
        if c.face_count() > MOST_FACES
            || (0..c.face_count()).any(|f| c.face_degree(FaceId::new(f)) != 3)
        {
            return None;
        }
        let mut key_pairs: Vec<(u32, u32)> = sequence
            .keys()
            .par_iter()
            .flat_map_iter(|k| intersecting_face_pairs(c, k.positions()))
            .collect();
        key_pairs.sort_unstable();
        key_pairs.dedup();
        let mut in_key_pair = vec![false; c.face_count()];
        for &(f, g) in &key_pairs {
            in_key_pair[f as usize] = true;
            in_key_pair[g as usize] = true;
        }
        let times = sequence.times().as_slice();
        let samples: Vec<f64> = times
            .windows(2)
            .flat_map(|w| {
                let share = |k: f64| w[0] + (w[1] - w[0]) * k / SAMPLES as f64;
                (1..SAMPLES)
                    .map(move |k| share(k as f64))
                    .chain([share(0.5), share(SAMPLES as f64 - 0.5)])
            })
            .collect();
        let mut seeds: Vec<u32> = samples
            .par_iter()
            .flat_map_iter(|&t| {
                let mut x = vec![[0.0; 3]; c.vertex_count()];
                evaluate(t, &mut x);
                intersecting_face_pairs(c, &x)
                    .into_iter()
                    .filter(|p| key_pairs.binary_search(p).is_err())
                    .flat_map(|(f, g)| [f, g])
                    .collect::<Vec<_>>()
            })
            .collect();
        seeds.sort_unstable();
        seeds.dedup();
        if seeds.is_empty() {
            return None;
        }
        let mut moving_flag = vec![false; c.vertex_count()];
        for &f in &seeds {
            for &v in c.face_vertices(FaceId(f)) {
                moving_flag[v as usize] = true;
            }
        }
        for _ in 0..MOVING_RINGS {
            moving_flag = grown(c, &moving_flag);
        }
        let mut checked_flag = moving_flag.clone();
        // Faces with a vertex in the set, CHECKED_RINGS rings more.
        for _ in 0..CHECKED_RINGS + 1 {
            checked_flag = grown(c, &checked_flag);
        }
        let faces: Vec<u32> = (0..c.face_count() as u32)
            .filter(|&f| {
                c.face_vertices(FaceId(f))
                    .iter()
                    .all(|&v| checked_flag[v as usize])
            })
            .collect();
        let corners: Vec<[u32; 3]> = faces
            .iter()
            .map(|&f| {
                let v = c.face_vertices(FaceId(f));
                [v[0], v[1], v[2]]
            })
            .collect();
        let first = sequence.keys()[0].positions();
        let centroids: Vec<Vec3> = corners.iter().map(|&t| centroid(t, first)).collect();
        let buckets = faces.len().div_ceil(LEAF).next_power_of_two();
        let mut slots = vec![u32::MAX; buckets * LEAF];
        let mut items: Vec<u32> = (0..faces.len() as u32).collect();
        fill_slots(&mut items, &centroids, &mut slots);
        let in_key_pair = faces.iter().map(|&f| in_key_pair[f as usize]).collect();
        let moving: Vec<u32> = (0..c.vertex_count() as u32)
            .filter(|&v| moving_flag[v as usize])
            .collect();
        let mut local = vec![u32::MAX; c.vertex_count()];
        for (k, &v) in moving.iter().enumerate() {
            local[v as usize] = k as u32;
        }
        let mut neighbour_offsets = vec![0u32];
        let mut neighbours = Vec::new();
        for &v in &moving {
            neighbours.extend(c.outgoing(VertexId(v)).map(|h| c.target(h).0));
            neighbour_offsets.push(neighbours.len() as u32);
        }
        let mut plan = ContactPlan {
            corners,
            faces,
            moving,
            neighbour_offsets,
            neighbours,
            local,
            in_key_pair,
            key_pairs,
            slots,
            keys: sequence.keys().to_vec(),
            times: Vec::new(),
            corrections: Vec::new(),
        };
        let corrections: Vec<Sampled> = samples
            .par_iter()
            .map(|&t| {
                let mut x = vec![[0.0; 3]; c.vertex_count()];
                evaluate(t, &mut x);
                let before: Vec<Vec3> = plan.moving.iter().map(|&v| x[v as usize]).collect();
                plan.take_apart(&mut plan.scratch(), &mut x);
                let moves: Vec<Vec3> = (plan.moving.iter().zip(&before))
                    .map(|(&v, &r)| sub(x[v as usize], r))
                    .collect();
                if moves.iter().all(|&m| m == [0.0; 3]) {
                    Sampled::default()
                } else {
                    Sampled { before, moves }
                }
            })
            .collect();
        let mut timed: Vec<(f64, Sampled)> = (times.iter().map(|&t| (t, Sampled::default())))
            .chain(samples.iter().copied().zip(corrections))
            .collect();
        timed.sort_by(|p, q| p.0.total_cmp(&q.0));
        (plan.times, plan.corrections) = timed.into_iter().unzip();
        Some(plan)
    }

    pub fn scratch(&self) -> ContactScratch {
        let (checked, moving) = (self.faces.len(), self.moving.len());
        ContactScratch {
            lower: vec![[0.0; 3]; checked],
            upper: vec![[0.0; 3]; checked],
            node_lower: vec![[0.0; 3]; 2 * self.slots.len() / LEAF],
            node_upper: vec![[0.0; 3]; 2 * self.slots.len() / LEAF],
            pairs: Vec::with_capacity(checked),
            trial: Vec::with_capacity(checked),
            moves: vec![[0.0; 3]; moving],
            spread: vec![[0.0; 3]; moving],
            hits: vec![0; moving],
            saved: vec![[0.0; 3]; moving],
        }
    }

    /// The frame `x` at t: the sampled moves blended to t (linearly between
    /// the two sampled or key times around it: continuous in t, zero at the
    /// keys; nothing where neither moved), then [`Self::take_apart`] for what
    /// still crosses.
    pub fn resolve(&self, t: f64, s: &mut ContactScratch, x: &mut [Vec3]) {
        let after = self.times.partition_point(|&u| u <= t);
        if after > 0 && after < self.times.len() {
            let (start, end) = (self.times[after - 1], self.times[after]);
            let share = (t - start) / (end - start);
            let (from, to) = (&self.corrections[after - 1], &self.corrections[after]);
            if !(from.moves.is_empty() && to.moves.is_empty()) {
                let turn_from = from.rotation_to(x, &self.moving);
                let turn_to = to.rotation_to(x, &self.moving);
                for (k, &v) in self.moving.iter().enumerate() {
                    let a = from.turned(k, &turn_from);
                    let b = to.turned(k, &turn_to);
                    let blended = add(scale(a, 1.0 - share), scale(b, share));
                    x[v as usize] = add(x[v as usize], blended);
                }
            }
        }
        self.take_apart(s, x);
    }

    /// The frame `x` with the pairs that no key crosses in taken apart where
    /// the steps manage it; untouched when it has none.
    pub fn take_apart(&self, s: &mut ContactScratch, x: &mut [Vec3]) {
        let mut pairs = std::mem::take(&mut s.pairs);
        let mut trial = std::mem::take(&mut s.trial);
        self.crossings(x, s, &mut pairs);
        let mut checks = 1;
        let mut step = 1.0;
        let mut smooth_all = false;
        for _ in 0..MOST_STEPS {
            if pairs.is_empty() || checks >= MOST_CHECKS {
                break;
            }
            self.moves(x, &pairs, smooth_all, s);
            for (k, &v) in self.moving.iter().enumerate() {
                s.saved[k] = x[v as usize];
            }
            loop {
                for (k, &v) in self.moving.iter().enumerate() {
                    x[v as usize] = add(s.saved[k], scale(s.spread[k], step));
                }
                self.crossings(x, s, &mut trial);
                checks += 1;
                if trial.len() < pairs.len() || step <= SMALLEST_STEP || checks >= MOST_CHECKS {
                    break;
                }
                step *= 0.5;
            }
            if trial.len() >= pairs.len() {
                for (k, &v) in self.moving.iter().enumerate() {
                    x[v as usize] = s.saved[k];
                }
                if smooth_all {
                    break;
                }
                smooth_all = true;
                step = 1.0;
                continue;
            }
            smooth_all = false;
            std::mem::swap(&mut pairs, &mut trial);
            step = (2.0 * step).min(1.0);
        }
        s.pairs = pairs;
        s.trial = trial;
    }

    /// The checked triangles' pairs that cross in `x` and in no key, into
    /// `pairs` (indices of checked triangles, sorted): every triangle's box
    /// searched in the refitted tree.
    fn crossings(&self, x: &[Vec3], s: &mut ContactScratch, pairs: &mut Vec<(u32, u32)>) {
        pairs.clear();
        for (k, corners) in self.corners.iter().enumerate() {
            let [p, q, r] = corners.map(|v| x[v as usize]);
            s.lower[k] = std::array::from_fn(|a| p[a].min(q[a]).min(r[a]));
            s.upper[k] = std::array::from_fn(|a| p[a].max(q[a]).max(r[a]));
        }
        let buckets = self.slots.len() / LEAF;
        for b in 0..buckets {
            let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
            for &k in self.slots[b * LEAF..(b + 1) * LEAF]
                .iter()
                .filter(|&&k| k != u32::MAX)
            {
                for a in 0..3 {
                    lo[a] = lo[a].min(s.lower[k as usize][a]);
                    hi[a] = hi[a].max(s.upper[k as usize][a]);
                }
            }
            s.node_lower[buckets + b] = lo;
            s.node_upper[buckets + b] = hi;
        }
        for n in (1..buckets).rev() {
            for a in 0..3 {
                s.node_lower[n][a] = s.node_lower[2 * n][a].min(s.node_lower[2 * n + 1][a]);
                s.node_upper[n][a] = s.node_upper[2 * n][a].max(s.node_upper[2 * n + 1][a]);
            }
        }
        let overlap = |lo: Vec3, hi: Vec3, other_lo: Vec3, other_hi: Vec3| {
            (0..3).all(|a| other_lo[a] <= hi[a] && other_hi[a] >= lo[a])
        };
        let mut stack = [0u32; 64];
        for i in 0..self.corners.len() {
            let (lo, hi) = (s.lower[i], s.upper[i]);
            let mut depth = 1;
            stack[0] = 1;
            while depth > 0 {
                depth -= 1;
                let n = stack[depth] as usize;
                if !overlap(lo, hi, s.node_lower[n], s.node_upper[n]) {
                    continue;
                }
                if n < buckets {
                    stack[depth] = 2 * n as u32;
                    stack[depth + 1] = 2 * n as u32 + 1;
                    depth += 2;
                    continue;
                }
                let b = n - buckets;
                for &j in &self.slots[b * LEAF..(b + 1) * LEAF] {
                    let j = j as usize;
                    if j == u32::MAX as usize || j <= i || !overlap(lo, hi, s.lower[j], s.upper[j])
                    {
                        continue;
                    }
                    if self.in_key_pair[i] && self.in_key_pair[j] {
                        let (f, g) = (self.faces[i], self.faces[j]);
                        if self.key_pairs.binary_search(&(f.min(g), f.max(g))).is_ok() {
                            continue;
                        }
                    }
                    if triangle_pair_intersects(self.corners[i], self.corners[j], x) {
                        pairs.push((i as u32, j as u32));
                    }
                }
            }
        }
        pairs.sort_unstable();
    }

    /// Each moving vertex's move for `pairs` (averaged over the pairs it is
    /// in), spread by the falloff into `s.spread`.
    fn moves(&self, x: &[Vec3], pairs: &[(u32, u32)], smooth_all: bool, s: &mut ContactScratch) {
        s.moves.fill([0.0; 3]);
        s.hits.fill(0);
        for &(i, j) in pairs {
            let (p, q) = (self.corners[i as usize], self.corners[j as usize]);
            let length = (perimeter(p, x) + perimeter(q, x)) / 6.0;
            let largest = LARGEST_MOVE * length;
            let (np, nq) = (normal(p, x), normal(q, x));
            let shares = p.iter().any(|v| q.contains(v));
            if smooth_all || shares || dot(np, nq) >= FACING {
                for &v in p.iter().chain(q.iter().filter(|v| !p.contains(v))) {
                    let k = self.local[v as usize];
                    if k != u32::MAX {
                        let towards = sub(self.neighbour_mean(k as usize, x), x[v as usize]);
                        self.add_move(s, k, capped(towards, largest));
                    }
                }
                continue;
            }
            // q is to end up on the side of p it is on in the keys, along
            // about p's normal: in front of it (two parts that touch from
            // outside) or behind it (a thin part's sides through each other).
            let along = normalize(sub(np, nq));
            let (front, back) = if self.in_front_in_keys(p, q) {
                (q, p)
            } else {
                (p, q)
            };
            let lowest_front = front
                .iter()
                .map(|&v| dot(x[v as usize], along))
                .fold(f64::INFINITY, f64::min);
            let highest_back = back
                .iter()
                .map(|&v| dot(x[v as usize], along))
                .fold(f64::NEG_INFINITY, f64::max);
            let overlap = (highest_back - lowest_front).max(0.0);
            let half = 0.5 * (overlap + MARGIN * length).min(largest);
            for (corners, sign) in [(front, half), (back, -half)] {
                for &v in &corners {
                    let k = self.local[v as usize];
                    if k != u32::MAX {
                        self.add_move(s, k, scale(along, sign));
                    }
                }
            }
        }
        for (m, &h) in s.moves.iter_mut().zip(&s.hits) {
            if h > 1 {
                *m = scale(*m, 1.0 / h as f64);
            }
        }
        // The falloff: the moved vertices held, every other one the mean of
        // its neighbours' moves (those outside the region hold zero).
        s.spread.copy_from_slice(&s.moves);
        for _ in 0..FALLOFF_STEPS {
            for k in 0..self.moving.len() {
                if s.hits[k] > 0 {
                    continue;
                }
                let around = &self.neighbours
                    [self.neighbour_offsets[k] as usize..self.neighbour_offsets[k + 1] as usize];
                let mut sum = [0.0; 3];
                for &w in around {
                    let l = self.local[w as usize];
                    if l != u32::MAX {
                        sum = add(sum, s.moves[l as usize]);
                    }
                }
                s.spread[k] = scale(sum, 1.0 / around.len() as f64);
            }
            std::mem::swap(&mut s.moves, &mut s.spread);
        }
        std::mem::swap(&mut s.moves, &mut s.spread);
    }

    /// Whether triangle q lies in front of triangle p in the keys (their
    /// centroids' offset along the difference of their normals, each key's
    /// offset over the centroids' distance, summed).
    fn in_front_in_keys(&self, p: [u32; 3], q: [u32; 3]) -> bool {
        let mut side = 0.0;
        for key in &self.keys {
            let x = key.positions();
            // Not normalised: where the two face the same way in a key the
            // direction is rounding's, and the side must then weigh nothing.
            let along = sub(normal(p, x), normal(q, x));
            let offset = sub(centroid(q, x), centroid(p, x));
            side += dot(offset, along) / norm(offset).max(f64::MIN_POSITIVE);
        }
        // A tie (no key says) goes to the front, the same under any rigid
        // motion of the keys (their rounding moves the side by ~1e-16).
        side >= -SIDE_TIE
    }

    fn add_move(&self, s: &mut ContactScratch, k: u32, by: Vec3) {
        s.moves[k as usize] = add(s.moves[k as usize], by);
        s.hits[k as usize] += 1;
    }

    fn neighbour_mean(&self, k: usize, x: &[Vec3]) -> Vec3 {
        let around = &self.neighbours
            [self.neighbour_offsets[k] as usize..self.neighbour_offsets[k + 1] as usize];
        let mut sum = [0.0; 3];
        for &w in around {
            sum = add(sum, x[w as usize]);
        }
        scale(sum, 1.0 / around.len() as f64)
    }
}

/// `items` (checked triangles) into `slots`, a complete binary tree's
/// leaves of [`LEAF`] slots each: halved at the median of their centroids
/// along the widest axis until a leaf's worth is left, the left half filled
/// first (so a sparse tree's right subtrees stay empty).
fn fill_slots(items: &mut [u32], centroids: &[Vec3], slots: &mut [u32]) {
    if items.len() <= LEAF || slots.len() <= LEAF {
        slots[..items.len()].copy_from_slice(items);
        return;
    }
    let half = slots.len() / 2;
    let (left_slots, right_slots) = slots.split_at_mut(half);
    if items.len() <= half {
        fill_slots(items, centroids, left_slots);
        return;
    }
    let mut low = [f64::INFINITY; 3];
    let mut high = [f64::NEG_INFINITY; 3];
    for &k in items.iter() {
        for a in 0..3 {
            low[a] = low[a].min(centroids[k as usize][a]);
            high[a] = high[a].max(centroids[k as usize][a]);
        }
    }
    let axis = (0..3)
        .max_by(|&a, &b| (high[a] - low[a]).total_cmp(&(high[b] - low[b])))
        .unwrap_or(0);
    // Half the slots' worth on the left, the rest (at most as many) right.
    let count = (items.len() / 2).max(items.len() - half);
    items.select_nth_unstable_by(count, |&i, &j| {
        centroids[i as usize][axis]
            .total_cmp(&centroids[j as usize][axis])
            .then(i.cmp(&j))
    });
    let (left, right) = items.split_at_mut(count);
    fill_slots(left, centroids, left_slots);
    fill_slots(right, centroids, right_slots);
}

/// `flag` with every neighbour of a flagged vertex flagged too.
fn grown(c: &Connectivity, flag: &[bool]) -> Vec<bool> {
    let mut out = flag.to_vec();
    for (v, _) in flag.iter().enumerate().filter(|(_, &f)| f) {
        for h in c.outgoing(VertexId::new(v)) {
            out[c.target(h).index()] = true;
        }
    }
    out
}

fn normal(t: [u32; 3], x: &[Vec3]) -> Vec3 {
    let p = t.map(|v| x[v as usize]);
    normalize(cross(sub(p[1], p[0]), sub(p[2], p[0])))
}

fn centroid(t: [u32; 3], x: &[Vec3]) -> Vec3 {
    let p = t.map(|v| x[v as usize]);
    scale(add(add(p[0], p[1]), p[2]), 1.0 / 3.0)
}

fn perimeter(t: [u32; 3], x: &[Vec3]) -> f64 {
    let p = t.map(|v| x[v as usize]);
    norm(sub(p[1], p[0])) + norm(sub(p[2], p[1])) + norm(sub(p[0], p[2]))
}

fn capped(v: Vec3, largest: f64) -> Vec3 {
    let n = norm(v);
    if n > largest {
        scale(v, largest / n)
    } else {
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::intersections::intersecting_face_pairs;
    use crate::test_meshes::sphere;

    /// Two fingers: a tube 0.3 thick bent into a hairpin (a UV sphere's
    /// rings along it, the poles its tips), arms 0.4 apart between their
    /// axes from z = 0 up to the tips at z = 1, the bend below; and the
    /// same with the arm at x > 0 moved `towards` the other above z = 0.5
    /// (smoothly from z = 0.3).
    fn fingers(towards: f64) -> (Connectivity, Vec<Vec3>, Vec<Vec3>) {
        let (c, unit) = sphere(40, 12, 0.0);
        let (radius, half_gap) = (0.15, 0.2);
        let straight = 1.0;
        let bend = std::f64::consts::PI * half_gap;
        let length = 2.0 * straight + bend;
        let key: Vec<Vec3> = unit
            .iter()
            .map(|p| {
                // Along the tube by the polar angle, around it by the azimuth.
                let along = length * p[2].clamp(-1.0, 1.0).acos() / std::f64::consts::PI;
                let around = p[1].atan2(p[0]);
                let thick = radius * (4.0 * (1.0 - p[2] * p[2]).max(0.0).sqrt()).min(1.0);
                let (centre, normal) = if along < straight {
                    ([-half_gap, 0.0, straight - along], [-1.0, 0.0, 0.0])
                } else if along < straight + bend {
                    let angle = (along - straight) / half_gap;
                    let n = [-angle.cos(), 0.0, -angle.sin()];
                    ([half_gap * n[0], 0.0, half_gap * n[2]], n)
                } else {
                    ([half_gap, 0.0, along - straight - bend], [1.0, 0.0, 0.0])
                };
                let (u, v) = (thick * around.cos(), thick * around.sin());
                [centre[0] + u * normal[0], v, centre[2] + u * normal[2]]
            })
            .collect();
        let frame = key
            .iter()
            .map(|p| {
                let rise = ((p[2] - 0.3) / 0.2).clamp(0.0, 1.0);
                let shift = if p[0] > 0.0 {
                    towards * rise * rise * (3.0 - 2.0 * rise)
                } else {
                    0.0
                };
                [p[0] - shift, p[1], p[2]]
            })
            .collect();
        (c, key, frame)
    }

    fn plan_for(c: Connectivity, key: Vec<Vec3>, frame: Vec<Vec3>) -> Option<ContactPlan> {
        let c = Arc::new(c);
        let key = Arc::new(Mesh::with_connectivity(c.clone(), key).expect("valid key"));
        let pair = crate::parameters::MorphPair::new(key.clone(), key).expect("a pair");
        let sequence = MorphSequence::of_pair(&pair);
        ContactPlan::new(&sequence, |_, out| out.copy_from_slice(&frame))
    }

    /// `frame` (which crosses itself in more than ten pairs) taken apart by a
    /// plan of the pair `key` → `key` that sampled it: it crosses nowhere.
    fn taken_apart(c: &Connectivity, key: &[Vec3], frame: &[Vec3]) -> Vec<Vec3> {
        let before = intersecting_face_pairs(c, frame).len();
        assert!(before > 10, "a case that does not cross tests nothing");
        let plan = plan_for(c.clone(), key.to_vec(), frame.to_vec()).expect("the sample crosses");
        let mut x = frame.to_vec();
        plan.take_apart(&mut plan.scratch(), &mut x);
        assert_eq!(
            intersecting_face_pairs(c, &x),
            vec![],
            "from {before} pairs"
        );
        x
    }

    #[test]
    fn two_fingers_pushed_through_each_other_are_taken_apart_locally() {
        // Keys 0.1 apart; the in-between 0.1 through each other (a third
        // of their thickness) along their upper half.
        let (c, key, frame) = fingers(0.2);
        let x = taken_apart(&c, &key, &frame);
        let moved: Vec<f64> = x
            .iter()
            .zip(&frame)
            .map(|(p, q)| norm(sub(*p, *q)))
            .collect();
        // Each side moves about half the overlap (0.05) plus its margin, the
        // arms' outer sides less (the falloff), the bend not at all.
        let largest = moved.iter().cloned().fold(0.0, f64::max);
        assert!(largest > 0.02 && largest < 0.15, "largest move {largest}");
        for ((p, q), &m) in key.iter().zip(&frame).zip(&moved) {
            if p[2] < 0.0 {
                assert_eq!(m, 0.0, "a vertex of the bend moved: {p:?}");
            } else if q[0].abs() > 0.25 {
                assert!(m < 0.5 * largest, "an outer side moved {m}: {p:?}");
            }
        }
    }

    #[test]
    fn a_frame_without_crossings_is_left_bit_for_bit() {
        // The plan finds the crossing of the sample; a frame of the same
        // morph without one (the fingers apart) is not touched.
        let (c, key, frame) = fingers(0.2);
        let plan = plan_for(c.clone(), key.clone(), frame).expect("the sample crosses");
        let mut x = fingers(0.05).2;
        let apart = x.clone();
        assert!(intersecting_face_pairs(&c, &x).is_empty());
        plan.take_apart(&mut plan.scratch(), &mut x);
        assert!(x
            .iter()
            .zip(&apart)
            .all(|(p, q)| p.map(f64::to_bits) == q.map(f64::to_bits)));
        // No sample crossing where the keys do not: no step at all.
        assert!(plan_for(c, key.clone(), key).is_none());
    }

    #[test]
    fn the_sampled_moves_blend_continuously_and_vanish_at_the_keys() {
        let (c, key, frame) = fingers(0.2);
        let plan = plan_for(c.clone(), key.clone(), frame.clone()).expect("the sample crosses");
        let at = |t: f64| {
            let mut x = frame.clone();
            plan.resolve(t, &mut plan.scratch(), &mut x);
            x
        };
        // At a sample the blend is that sample's moves, which parted it: no
        // step of its own is left to take.
        let sampled = at(0.5);
        assert!(intersecting_face_pairs(&c, &sampled).is_empty());
        let mut again = frame.clone();
        plan.take_apart(&mut plan.scratch(), &mut again);
        let apart = |x: &[Vec3], y: &[Vec3]| {
            x.iter()
                .zip(y)
                .map(|(p, q)| norm(sub(*p, *q)))
                .fold(0.0, f64::max)
        };
        assert!(apart(&again, &sampled) < 1e-12);
        // Next to it the blend changes as little as t does.
        assert!(apart(&at(0.5 + 1e-7), &sampled) < 1e-6);
        // The keys: no blend (the frame here is not the key, so the step
        // parts it by itself).
        let mut x = key.clone();
        plan.resolve(1.0, &mut plan.scratch(), &mut x);
        assert!(x
            .iter()
            .zip(&key)
            .all(|(p, q)| p.map(f64::to_bits) == q.map(f64::to_bits)));
    }

    #[test]
    fn a_thin_part_through_itself_is_opened_the_way_the_keys_have_it() {
        // A pancake 0.2 thick whose top is pressed 0.05 through its bottom
        // around the centre: its sides face away from each other, and the
        // step must part them that way (pushed as two touching parts, the
        // top would go further down).
        let (c, unit) = sphere(16, 24, 0.0);
        let key: Vec<Vec3> = unit.iter().map(|p| [p[0], p[1], 0.1 * p[2]]).collect();
        let frame: Vec<Vec3> = key
            .iter()
            .map(|p| {
                let r2 = p[0] * p[0] + p[1] * p[1];
                let dent = if p[2] > 0.0 {
                    0.25 * (-r2 / 0.08).exp()
                } else {
                    0.0
                };
                [p[0], p[1], p[2] - dent]
            })
            .collect();
        let x = taken_apart(&c, &key, &frame);
        // The top went up where it was pressed through, the bottom down.
        let centre_top = (0..x.len())
            .filter(|&v| frame[v][2] < -0.1 && key[v][2] > 0.0)
            .map(|v| x[v][2] - frame[v][2])
            .fold(f64::INFINITY, f64::min);
        assert!(centre_top > 0.0, "the pressed top moved down: {centre_top}");
    }
}
