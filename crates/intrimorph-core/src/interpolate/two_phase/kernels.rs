//! The thesis form's lane kernels, every `unsafe` one of the two-phase
//! plan: Eqs. 5.3–5.4 with the weight of Eq. 6.6 for lanes of face steps,
//! the faces' weighted means, and Eq. 6.2 with the weight of Eq. 6.5 for
//! lanes of vertex steps, and [`ThesisAngles`], what they read of a block's
//! angles. Each is generic over [`Lanes`] (plain `f64` or eight-lane AVX-512
//! vectors); their safety contracts are about the indices they read and
//! write without bounds checks.

use super::layout::{Block, FaceLayout, Rings, Stream, ThesisFaceSteps, ThesisVertexSteps, FLAG};
use super::ThesisStepResults;
use crate::geometry::lanes::{
    add3, cross3, dot3, gather3, gather3_where, gather_interleaved, scale3, scale_add3, select3,
    sine_is_negative, sub3, Lanes, Triple,
};
use crate::geometry::rotation::{rotate_by, rotate_perpendicular};
use crate::geometry::vector::{dot, normalize_fast, scale, sub, Vec3};
use std::ops::Range;

/// What the thesis form's steps read of one block's angles: the corners'
/// cosines and sines from their ring, the steps' bends from the block.
pub(super) struct ThesisAngles<'a> {
    pub(super) block: &'a Block,
    pub(super) rings: Rings,
    pub(super) t: f64,
    pub(super) corner_cos: &'a [f64],
    pub(super) corner_sin: &'a [f64],
    pub(super) bend_cos: &'a [f64],
    pub(super) bend_sin: &'a [f64],
}

impl ThesisAngles<'_> {
    /// cos α and sin α of a corner.
    #[inline(always)]
    pub(super) fn corner(&self, corner: u32) -> (f64, f64) {
        let k = corner as usize & self.rings.corner;
        (self.corner_cos[k], self.corner_sin[k])
    }
}

impl Stream {
    /// [`Stream::get`] of the `L::WIDTH` entries from `i` (`t` splat in
    /// `lanes`).
    ///
    /// # Safety
    /// `i + L::WIDTH` is at most the stream's length.
    #[inline(always)]
    pub(super) unsafe fn lanes<L: Lanes>(&self, i: usize, t: f64, lanes: L) -> L {
        match self.path.lerp_parts() {
            // SAFETY: both vectors have the stream's length and the caller
            // keeps `i + L::WIDTH` within it, so each load reads WIDTH
            // entries of its vector.
            Some((a, delta)) => unsafe {
                L::load(delta.as_ptr().add(i)).mul_add(lanes, L::load(a.as_ptr().add(i)))
            },
            None => {
                // Through more keys: the spline entry by entry (sequences
                // only; a pair's path is the lerp above).
                let at = self.path.at(t);
                let mut values = [0.0; MOST_LANES];
                for (k, value) in values.iter_mut().take(L::WIDTH).enumerate() {
                    *value = at.value(i + k);
                }
                // SAFETY: `values` holds at least WIDTH entries.
                unsafe { L::load(values.as_ptr()) }
            }
        }
    }
}

/// The widest lanes' width.
const MOST_LANES: usize = 8;
#[cfg(target_arch = "x86_64")]
const _: () = assert!(crate::geometry::lanes::Wide::WIDTH <= MOST_LANES);

/// `|N_b × N_c|²` at or below which faces b and c count as coplanar: the
/// tangent of their edge is then taken from b's reference direction.
pub(super) const COPLANAR: f64 = 1e-18;

pub(super) fn set_coordinates(coordinates: &mut [Vec<f64>; 3], k: usize, v: Vec3) {
    for (axis, value) in coordinates.iter_mut().zip(v) {
        axis[k] = value;
    }
}

pub(super) fn coordinates(coordinates: &[Vec<f64>; 3], k: usize) -> Vec3 {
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
pub(super) unsafe fn thesis_face_lanes<L: Lanes>(
    steps: &ThesisFaceSteps,
    angles: &ThesisAngles,
    i: usize,
    normals: &[Vec<f64>; 3],
    directions: &[Vec<f64>; 3],
    out: &mut ThesisStepResults,
) {
    let t = L::splat(angles.t);
    let j = i - angles.block.window_steps.start;
    // SAFETY: steps i..i + WIDTH are in the block (the caller's contract),
    // so in every per-step stream and, less the window's first step, in the
    // window's buffers of bends and results (sized in the plan to the
    // longest window); the face slots are masked by the face ring and the
    // corner slots by the corner ring, so every gather lands in its ring.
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
        let bend_bc = steps.bend_bc.lanes(i, angles.t, t);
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
        let bend_ba = steps.layout.bend.lanes(i, angles.t, t);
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
pub(super) unsafe fn thesis_face_average<L: Lanes>(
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
    // SAFETY: the WIDTH slots are computed faces of the block (the caller's
    // contract), so `offsets` holds WIDTH + 1 entries from k and every
    // face's steps are in the block's window: the gathers (only where a
    // lane has a step left) read the window's results; the stores go to
    // consecutive ring entries when they do not wrap, else each slot is
    // masked by the ring.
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
    // SAFETY: steps i..i + WIDTH are in the streams, padding included (the
    // caller's contract); the vertex offsets are three times vertex ids (or
    // 0 in the padding), so within `positions`, which holds every vertex;
    // face and corner slots are masked by their rings.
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
        let l_ba = steps.length_ba.lanes(i, angles.t, t);
        let along = L::select(zero.less(squared), squared.reciprocal_sqrt(), zero).mul(l_ba);
        let candidate = scale_add3(turned, along, vb);
        let weight = steps.length_bc.lanes(i, angles.t, t).mul(l_ba.reciprocal());
        (candidate, weight)
    }
}

/// The candidates and weights of the `L::WIDTH` vertex steps from `i`,
/// into the results from entry `i − first`.
///
/// # Safety
/// As [`thesis_vertex_candidates`], and the results hold those entries.
#[inline(always)]
pub(super) unsafe fn vertex_steps_into<L: Lanes>(
    vertices: &ThesisVertexSteps,
    angles: &ThesisAngles,
    i: usize,
    first: usize,
    normals: &[Vec<f64>; 3],
    positions: *const f64,
    results: &mut ThesisStepResults,
) {
    let j = i - first;
    // SAFETY: the candidates' reads as in `thesis_vertex_candidates`,
    // whose contract the caller keeps; the results hold entries j..j + WIDTH
    // (the caller's contract), so each store writes WIDTH of them.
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
pub(super) unsafe fn vertex_alone<L: Lanes>(
    vertices: &ThesisVertexSteps,
    angles: &ThesisAngles,
    steps: Range<usize>,
    normals: &[Vec<f64>; 3],
    positions: *const f64,
) -> Vec3 {
    // SAFETY: the candidates' reads as in `thesis_vertex_candidates`, whose
    // contract the caller keeps; LANE_NUMBERS holds 8 ≥ WIDTH numbers.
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
