//! `intrinsic`'s per-frame loops over faces and edges (docs/design.md §4.7)
//! written once on [`Lanes`]: eight elements at a time in AVX-512 where the
//! CPU has it, one at a time otherwise and for the remainders. The compiler
//! does not vectorise these loops itself (every element reads its faces and
//! half-edges through indices); written on lanes, the gathers do.
//!
//! Every lane computes exactly the plain loop's operations in its order,
//! with correctly rounded square roots and divisions and no fused
//! multiply-adds, so the eight-lane form gives the one-lane form's bits.

use super::tree::StepColumns;
use crate::geometry::lanes::{self, add3, cross3, dot3, scale3, sub3, Lanes, Triple};
use crate::geometry::vector::Vec3;
use std::ops::Range;

/// The frame's per-half-edge and per-edge inputs of a crossing: each
/// half-edge's turning angle in its face (cosine, sine) and each edge's
/// dihedral angle.
pub(super) struct Angles<'a> {
    pub(super) turn: &'a [[f64; 2]],
    pub(super) bend_cos: &'a [f64],
    pub(super) bend_sin: &'a [f64],
}

/// Per edge, its first half-edge and twin and their faces, one array each
/// (so that eight edges' sides are four plain loads).
pub(super) struct EdgeSides {
    pub(super) halfedge: Vec<u32>,
    pub(super) twin: Vec<u32>,
    pub(super) face: Vec<u32>,
    pub(super) twin_face: Vec<u32>,
}

/// `cos · v + sin · (axis × v)`: `v` ⟂ `axis` turned about it
/// ([`crate::geometry::rotation::rotate_perpendicular`], on lanes).
#[inline(always)]
fn rotate_perpendicular<L: Lanes>(axis: Triple<L>, cos: L, sin: L, v: Triple<L>) -> Triple<L> {
    add3(scale3(v, cos), scale3(cross3(axis, v), sin))
}

/// `a / |a|` for vectors already of unit length up to rounding (products of
/// rotations of unit vectors): one Newton step of `1/sqrt`, which takes a
/// deviation ε to ~ε², with neither square root nor division on the path.
#[inline(always)]
fn renormalize<L: Lanes>(a: Triple<L>) -> Triple<L> {
    scale3(a, L::splat(1.5).sub(L::splat(0.5).mul(dot3(a, a))))
}

/// The frame of the face across an edge from the frame `(n, u)` of the face
/// of half-edge h: h's turning angle `turn_h` in the first face, the
/// dihedral angle `bend`, the twin's turning angle `turn_g` in the second
/// (each a cosine and a sine).
#[inline(always)]
pub(super) fn cross_edge<L: Lanes>(
    (n, u): (Triple<L>, Triple<L>),
    turn_h: [L; 2],
    bend: [L; 2],
    turn_g: [L; 2],
) -> (Triple<L>, Triple<L>) {
    let tangent = rotate_perpendicular(n, turn_h[0], turn_h[1], u);
    // Each crossing scales a deviation from unit length by more than one:
    // without renormalising, rounding grows without bound along a deep tree.
    let m = renormalize(rotate_perpendicular(tangent, bend[0], bend[1], n));
    let back = scale3(tangent, L::splat(-1.0));
    let w = rotate_perpendicular(m, turn_g[0], turn_g[1].neg(), back);
    (m, renormalize(sub3(w, scale3(m, dot3(w, m)))))
}

/// ½ Σ current × predicted over the frames' three axes: the rotation vector
/// taking the frame `(m, w)` to `(n, u)`, to first order.
#[inline(always)]
fn residual<L: Lanes>((m, w): (Triple<L>, Triple<L>), (n, u): (Triple<L>, Triple<L>)) -> Triple<L> {
    let third = cross3(cross3(m, w), cross3(n, u));
    scale3(add3(add3(cross3(m, n), cross3(w, u)), third), L::splat(0.5))
}

/// The point at `index` of `points` (indices below 2³¹ / 3).
///
/// # Safety
/// Every index is within `points`.
#[inline(always)]
unsafe fn gather_point<L: Lanes>(points: *const Vec3, index: L::Index) -> Triple<L> {
    // SAFETY: the caller's contract.
    unsafe { lanes::gather_interleaved(points.cast(), L::index_times(index, 3)) }
}

/// `points[index] = value` in each lane (indices distinct).
///
/// # Safety
/// Every index is within `points`.
#[inline(always)]
unsafe fn scatter_point<L: Lanes>(points: *mut Vec3, index: L::Index, value: Triple<L>) {
    let base: *mut f64 = points.cast();
    let offset = L::index_times(index, 3);
    // SAFETY: the caller's contract.
    unsafe {
        value[0].scatter(base, offset);
        value[1].scatter(base.add(1), offset);
        value[2].scatter(base.add(2), offset);
    }
}

/// The cosine and sine of the angle at `index` of `pairs`.
///
/// # Safety
/// Every index is within `pairs`.
#[inline(always)]
unsafe fn gather_pair<L: Lanes>(pairs: *const [f64; 2], index: L::Index) -> [L; 2] {
    let base: *const f64 = pairs.cast();
    let offset = L::index_times(index, 2);
    // SAFETY: the caller's contract.
    unsafe { [L::gather(base, offset), L::gather(base.add(1), offset)] }
}

/// A loop whose element kernel is written on lanes: eight elements at a
/// time where the CPU has AVX-512, then four, then one at a time.
pub(super) trait Kernel {
    /// Elements `i..i + L::WIDTH`.
    ///
    /// # Safety
    /// As the implementation states for its indices.
    unsafe fn lanes<L: Lanes>(&self, i: usize);

    /// Every element of `range`.
    ///
    /// # Safety
    /// `lanes` is safe at every element of `range`.
    #[inline(always)]
    unsafe fn run(&self, range: Range<usize>) {
        #[cfg(target_arch = "x86_64")]
        if lanes::wide_lanes_available() {
            #[target_feature(enable = "avx512f,avx512vl,avx512dq,fma")]
            unsafe fn wide<K: Kernel + ?Sized>(kernel: &K, range: Range<usize>) {
                // SAFETY: the caller's contract.
                unsafe { in_wide_lanes(kernel, range) };
            }
            // SAFETY: the CPU has the features, checked just above.
            unsafe { wide(self, range) };
            return;
        }
        for i in range {
            // SAFETY: the caller's contract.
            unsafe { self.lanes::<f64>(i) };
        }
    }
}

/// `kernel` over `range` in eight lanes, then four, then one: only inside a
/// function compiled with the AVX-512 features, on a CPU that has them.
///
/// # Safety
/// As [`Kernel::run`], and the CPU has AVX-512F, VL, DQ and FMA.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn in_wide_lanes<K: Kernel + ?Sized>(kernel: &K, range: Range<usize>) {
    use lanes::{Half, Wide};
    let mut i = range.start;
    // SAFETY (each call): elements within `range`, the caller's contract.
    while i + Wide::WIDTH <= range.end {
        unsafe { kernel.lanes::<Wide>(i) };
        i += Wide::WIDTH;
    }
    if i + Half::WIDTH <= range.end {
        unsafe { kernel.lanes::<Half>(i) };
        i += Half::WIDTH;
    }
    for i in i..range.end {
        unsafe { kernel.lanes::<f64>(i) };
    }
}

/// Step 1 for the triangles: every half-edge's turning angle from the
/// face's lerped lengths (see [`super::intrinsic`]).
pub(super) struct TriangleTurns<'a> {
    /// Per triangle, its first half-edge and its three edges.
    pub(super) first: &'a [u32],
    pub(super) edges: &'a [[u32; 3]],
    pub(super) length: &'a [f64],
    /// The turns from half-edge `start` on.
    pub(super) turn: *mut [f64; 2],
    pub(super) start: usize,
}

impl Kernel for TriangleTurns<'_> {
    /// # Safety
    /// Triangles `i..i + L::WIDTH` exist, and their half-edges are from
    /// `start` on within `turn`.
    #[inline(always)]
    unsafe fn lanes<L: Lanes>(&self, i: usize) {
        // SAFETY: the caller's contract for the triangles and half-edges;
        // the edges are the mesh's (the plan's).
        unsafe {
            let h0 = L::load_indices(self.first.as_ptr().add(i));
            let edges = L::index_times(L::consecutive(i, usize::MAX), 3);
            let edge_base: *const u32 = self.edges.as_ptr().cast();
            let mut l = [L::splat(0.0); 3];
            for (k, l) in l.iter_mut().enumerate() {
                let edge = L::gather_index(edge_base, L::offset(edges, k as i32));
                *l = L::gather(self.length.as_ptr(), edge);
            }
            let area4 = triangle_area4(l);
            let [c1, s1] = corner(l[0], l[1], l[2], area4);
            let [c2, s2] = corner(l[1], l[2], l[0], area4);
            // Turning by the exterior angle π − α: (−cos α, sin α).
            let (e1, e2) = ([c1.neg(), s1], [c2.neg(), s2]);
            let third = [
                e1[0].mul(e2[0]).sub(e1[1].mul(e2[1])),
                e1[0].mul(e2[1]).add(e1[1].mul(e2[0])),
            ];
            let base: *mut f64 = self.turn.cast::<f64>().wrapping_sub(2 * self.start);
            let offset = L::index_times(h0, 2);
            let values = [
                L::splat(1.0),
                L::splat(0.0),
                e1[0],
                e1[1],
                third[0],
                third[1],
            ];
            for (k, value) in values.into_iter().enumerate() {
                value.scatter(base, L::offset(offset, k as i32));
            }
        }
    }
}

/// `(cos α, sin α)` of the triangle corner between sides `x` and `y`
/// opposite side `z`, given four times the triangle's area: the law of
/// cosines and `sin α = 2·area / (x y)`. No square root: `2xy` is exactly the
/// norm of `(x² + y² − z², 4·area)` for a triangle.
#[inline(always)]
fn corner<L: Lanes>(x: L, y: L, z: L, area4: L) -> [L; 2] {
    let norm = L::splat(2.0).mul(x).mul(y);
    let inverse = L::splat(1.0).div(norm);
    let cos = x.mul(x).add(y.mul(y)).sub(z.mul(z)).mul(inverse);
    let positive = L::splat(0.0).less(norm);
    [
        L::select(positive, cos, L::splat(1.0)),
        L::select(positive, area4.mul(inverse), L::splat(0.0)),
    ]
}

/// Four times the area of a triangle with sides `l`, by Kahan's formula
/// (accurate for needles and slivers); 0 for sides that violate the
/// triangle inequality by rounding.
#[inline(always)]
fn triangle_area4<L: Lanes>(l: [L; 3]) -> L {
    let (high, low) = (l[0].max(l[1]), l[0].min(l[1]));
    let (a, c) = (high.max(l[2]), low.min(l[2]));
    let b = low.max(high.min(l[2]));
    let product = a
        .add(b.add(c))
        .mul(c.sub(a.sub(b)))
        .mul(c.add(a.sub(b)))
        .mul(a.add(b.sub(c)));
    product.max(L::splat(0.0)).sqrt()
}

/// The frames of the faces, read by the edge loops.
#[derive(Clone, Copy)]
pub(super) struct Frames<'a> {
    pub(super) normals: &'a [Vec3],
    pub(super) directions: &'a [Vec3],
}

impl Frames<'_> {
    /// The frames of the faces at `index`.
    ///
    /// # Safety
    /// Every index is a face.
    #[inline(always)]
    unsafe fn gather<L: Lanes>(&self, index: L::Index) -> (Triple<L>, Triple<L>) {
        // SAFETY: the caller's contract.
        unsafe {
            (
                gather_point(self.normals.as_ptr(), index),
                gather_point(self.directions.as_ptr(), index),
            )
        }
    }
}

/// The synchronisation's residuals (see `IntrinsicPlan::synchronise`): per
/// edge off the tree, the rotation from the twin face's frame to the one its
/// neighbour predicts across the edge.
pub(super) struct Residuals<'a> {
    /// The edges off the tree, ascending.
    pub(super) edges: &'a [u32],
    pub(super) sides: &'a EdgeSides,
    pub(super) angles: &'a Angles<'a>,
    pub(super) frames: Frames<'a>,
    /// The residuals from edge `start` on.
    pub(super) corrections: *mut Vec3,
    pub(super) start: usize,
}

impl Kernel for Residuals<'_> {
    /// # Safety
    /// Items `i..i + L::WIDTH` of `edges` exist, are edges of the mesh, and
    /// lie from `start` on within `corrections`.
    #[inline(always)]
    unsafe fn lanes<L: Lanes>(&self, i: usize) {
        let (sides, angles) = (self.sides, self.angles);
        // SAFETY: the caller's contract; the sides are the mesh's.
        unsafe {
            let e = L::load_indices(self.edges.as_ptr().add(i));
            let f = L::gather_index(sides.face.as_ptr(), e);
            let k = L::gather_index(sides.twin_face.as_ptr(), e);
            let h = L::gather_index(sides.halfedge.as_ptr(), e);
            let g = L::gather_index(sides.twin.as_ptr(), e);
            let bend = [
                L::gather(angles.bend_cos.as_ptr(), e),
                L::gather(angles.bend_sin.as_ptr(), e),
            ];
            let predicted = cross_edge(
                self.frames.gather(f),
                gather_pair(angles.turn.as_ptr(), h),
                bend,
                gather_pair(angles.turn.as_ptr(), g),
            );
            let rotation = residual(self.frames.gather(k), predicted);
            scatter_point(self.corrections.wrapping_sub(self.start), e, rotation);
        }
    }
}

/// Step 3's right-hand side: each edge's vector, the mean of its two faces'
/// predictions (each the face's frame turned by the turning angle), times
/// its lerped length.
pub(super) struct EdgeVectors<'a> {
    pub(super) sides: &'a EdgeSides,
    pub(super) turn: &'a [[f64; 2]],
    pub(super) frames: Frames<'a>,
    pub(super) length: &'a [f64],
    /// The vectors from edge `first` on.
    pub(super) vectors: *mut Vec3,
    pub(super) first: usize,
}

impl Kernel for EdgeVectors<'_> {
    /// # Safety
    /// Edges `i..i + L::WIDTH` exist and lie from `first` on within
    /// `vectors`.
    #[inline(always)]
    unsafe fn lanes<L: Lanes>(&self, i: usize) {
        let sides = self.sides;
        // SAFETY: the caller's contract; the sides are the mesh's.
        unsafe {
            let h = L::load_indices(sides.halfedge.as_ptr().add(i));
            let g = L::load_indices(sides.twin.as_ptr().add(i));
            let f = L::load_indices(sides.face.as_ptr().add(i));
            let k = L::load_indices(sides.twin_face.as_ptr().add(i));
            let ([cos, sin], (n, u)) = (gather_pair(self.turn.as_ptr(), h), self.frames.gather(f));
            let along_h = rotate_perpendicular(n, cos, sin, u);
            let ([cos, sin], (n, u)) = (gather_pair(self.turn.as_ptr(), g), self.frames.gather(k));
            let along_g = rotate_perpendicular(n, cos, sin, u);
            let half_length = L::splat(0.5).mul(L::load(self.length.as_ptr().add(i)));
            let vector = scale3(sub3(along_h, along_g), half_length);
            let edges = L::consecutive(i, usize::MAX);
            scatter_point(self.vectors.wrapping_sub(self.first), edges, vector);
        }
    }
}

/// The synchronisation's rotations applied (see `IntrinsicPlan::synchronise`):
/// each face's frame turned by the rotation with Gibbs vector ω/2 (Cayley),
/// ω its solved rotation less the gauge.
pub(super) struct Cayley<'a> {
    pub(super) rotations: &'a [Vec3],
    pub(super) gauge: Vec3,
    /// The frames from face `first` on.
    pub(super) normals: *mut Vec3,
    pub(super) directions: *mut Vec3,
    pub(super) first: usize,
}

impl Kernel for Cayley<'_> {
    /// # Safety
    /// Faces `i..i + L::WIDTH` exist and lie from `first` on within both
    /// frames' arrays.
    #[inline(always)]
    unsafe fn lanes<L: Lanes>(&self, i: usize) {
        let gauge = [
            L::splat(self.gauge[0]),
            L::splat(self.gauge[1]),
            L::splat(self.gauge[2]),
        ];
        // SAFETY: the caller's contract.
        unsafe {
            let (normals, directions): (*mut f64, *mut f64) = (
                self.normals.wrapping_sub(self.first).add(i).cast(),
                self.directions.wrapping_sub(self.first).add(i).cast(),
            );
            let omega = sub3(L::load3(self.rotations.as_ptr().add(i).cast()), gauge);
            // Exactly a rotation, by 2·atan(|ω|/2) ≈ |ω| about ω, without
            // trigonometry.
            let a = scale3(omega, L::splat(0.5));
            let factor = L::splat(2.0).div(L::splat(1.0).add(dot3(a, a)));
            let (normal, direction) = (L::load3(normals), L::load3(directions));
            let n = renormalize(cayley_turn(a, factor, normal));
            let u = cayley_turn(a, factor, direction);
            L::store3(n, normals);
            L::store3(renormalize(sub3(u, scale3(n, dot3(u, n)))), directions);
        }
    }
}

/// `v` turned by the rotation with Gibbs vector `a`, `factor` = 2 / (1 + |a|²).
#[inline(always)]
fn cayley_turn<L: Lanes>(a: Triple<L>, factor: L, v: Triple<L>) -> Triple<L> {
    add3(v, scale3(cross3(a, add3(v, cross3(a, v))), factor))
}

/// Step 2's tree: each step's child frame from its parent's frame, across
/// their edge (see [`super::tree`]).
pub(super) struct TreeFrames<'a> {
    pub(super) steps: &'a StepColumns,
    pub(super) angles: &'a Angles<'a>,
    pub(super) normals: *mut Vec3,
    pub(super) directions: *mut Vec3,
}

// SAFETY: shared between the tree's two runs at once only, which write
// disjoint faces and read only faces written before (see `StepRuns`).
unsafe impl Sync for TreeFrames<'_> {}

impl TreeFrames<'_> {
    /// The levels of steps `range` one after the other (`level_ends` as
    /// [`super::tree::level_ends`] gives them; the range starts and ends
    /// levels).
    ///
    /// # Safety
    /// Every face of the steps is within both arrays, every parent's frame
    /// of the range's first level is written, and no other thread writes or
    /// reads the range's children meanwhile.
    pub(super) unsafe fn run_levels(&self, range: Range<usize>, level_ends: &[u32]) {
        #[cfg(target_arch = "x86_64")]
        if lanes::wide_lanes_available() {
            #[target_feature(enable = "avx512f,avx512vl,avx512dq,fma")]
            unsafe fn wide(frames: &TreeFrames, range: Range<usize>, level_ends: &[u32]) {
                let mut start = range.start;
                let first = level_ends.partition_point(|&end| end as usize <= start);
                for &end in &level_ends[first..] {
                    let end = (end as usize).min(range.end);
                    // SAFETY: a level's steps read only earlier levels'
                    // children (the caller's contract for the first).
                    unsafe { in_wide_lanes(frames, start..end) };
                    start = end;
                    if end == range.end {
                        break;
                    }
                }
            }
            // SAFETY: the CPU has the features, checked just above.
            unsafe { wide(self, range, level_ends) };
            return;
        }
        // One at a time, every step's parent is written before it (the
        // levels matter only to the wide lanes).
        #[cfg(not(target_arch = "x86_64"))]
        let _ = level_ends;
        for i in range {
            // SAFETY: the caller's contract.
            unsafe { self.lanes::<f64>(i) };
        }
    }

    /// Asks for the memory that step `k` reads and writes: the tree's steps
    /// go through the faces far apart, so each of those reads would wait
    /// for memory on a large mesh (the arithmetic does not change).
    #[inline(always)]
    fn prefetch(&self, k: usize) {
        #[cfg(target_arch = "x86_64")]
        if k < self.steps.len() {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
            #[inline(always)]
            fn hint<T>(p: *const T) {
                // SAFETY: a prefetch of any address is harmless.
                unsafe { _mm_prefetch::<_MM_HINT_T0>(p.cast()) }
            }
            let steps = self.steps;
            let (b, a) = (steps.parent[k] as usize, steps.child[k] as usize);
            let (e, h, g) = (
                steps.edge[k] as usize,
                steps.halfedge_parent[k] as usize,
                steps.halfedge_child[k] as usize,
            );
            hint(self.normals.wrapping_add(b));
            hint(self.directions.wrapping_add(b));
            hint(self.normals.wrapping_add(a));
            hint(self.directions.wrapping_add(a));
            hint(self.angles.turn.as_ptr().wrapping_add(h));
            hint(self.angles.turn.as_ptr().wrapping_add(g));
            hint(self.angles.bend_cos.as_ptr().wrapping_add(e));
            hint(self.angles.bend_sin.as_ptr().wrapping_add(e));
        }
        let _ = k;
    }
}

/// How many steps ahead the tree's one-at-a-time run asks for the memory a
/// step reads (eight at a time, the gathers wait for their loads together).
const PREFETCH_AHEAD: usize = 8;

impl Kernel for TreeFrames<'_> {
    /// # Safety
    /// Steps `i..i + L::WIDTH` exist, their faces are within both arrays,
    /// their parents' frames are written and their children are distinct
    /// (one level's steps).
    #[inline(always)]
    unsafe fn lanes<L: Lanes>(&self, i: usize) {
        if L::WIDTH == 1 {
            self.prefetch(i + PREFETCH_AHEAD);
        }
        let (angles, steps) = (self.angles, self.steps);
        // SAFETY: the caller's contract.
        unsafe {
            let parent = L::load_indices(steps.parent.as_ptr().add(i));
            let child = L::load_indices(steps.child.as_ptr().add(i));
            let h = L::load_indices(steps.halfedge_parent.as_ptr().add(i));
            let g = L::load_indices(steps.halfedge_child.as_ptr().add(i));
            let e = L::load_indices(steps.edge.as_ptr().add(i));
            let frame = (
                gather_point(self.normals, parent),
                gather_point(self.directions, parent),
            );
            let bend = [
                L::gather(angles.bend_cos.as_ptr(), e),
                L::gather(angles.bend_sin.as_ptr(), e),
            ];
            let (n, u) = cross_edge(
                frame,
                gather_pair(angles.turn.as_ptr(), h),
                bend,
                gather_pair(angles.turn.as_ptr(), g),
            );
            scatter_point(self.normals, child, n);
            scatter_point(self.directions, child, u);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pseudo-random numbers in [-1, 1) (xorshift), the same on every run.
    struct Numbers(u64);

    impl Numbers {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
        fn points(&mut self, count: usize) -> Vec<Vec3> {
            (0..count)
                .map(|_| [self.next(), self.next(), self.next()])
                .collect()
        }
        fn indices(&mut self, count: usize, below: usize) -> Vec<u32> {
            (0..count)
                .map(|_| ((self.next() + 1.0) * 0.5 * below as f64) as u32)
                .collect()
        }
    }

    /// `run` writes through the kernel it is given: the lanes' form
    /// ([`Kernel::run`]) and the one-lane loop must write the same bits.
    fn same_bits<T: Clone + PartialEq + std::fmt::Debug>(
        start: &[T],
        run: impl Fn(&mut [T], bool),
    ) {
        let (mut wide, mut plain) = (start.to_vec(), start.to_vec());
        run(&mut wide, true);
        run(&mut plain, false);
        assert!(wide != start, "the kernel wrote nothing");
        assert_eq!(wide, plain);
    }

    fn run_kernel(kernel: &impl Kernel, range: Range<usize>, in_lanes: bool) {
        // SAFETY: every test's indices are within its arrays.
        unsafe {
            if in_lanes {
                kernel.run(range);
            } else {
                range.for_each(|i| kernel.lanes::<f64>(i));
            }
        }
    }

    /// Every kernel in eight and four lanes gives the one-lane bits (exact
    /// square roots and divisions, no fused multiply-adds), remainders too.
    #[test]
    fn lanes_give_the_plain_loops_bits() {
        let mut numbers = Numbers(0x9e37_79b9_7f4a_7c15);
        let (faces, edges, halfedges) = (37, 45, 111);
        let normals = numbers.points(faces);
        let directions = numbers.points(faces);
        let turn: Vec<[f64; 2]> = (0..halfedges)
            .map(|_| [numbers.next(), numbers.next()])
            .collect();
        let bend_cos: Vec<f64> = (0..edges).map(|_| numbers.next()).collect();
        let bend_sin: Vec<f64> = (0..edges).map(|_| numbers.next()).collect();
        let length: Vec<f64> = (0..edges).map(|_| 1.5 + numbers.next()).collect();
        let angles = Angles {
            turn: &turn,
            bend_cos: &bend_cos,
            bend_sin: &bend_sin,
        };
        let frames = Frames {
            normals: &normals,
            directions: &directions,
        };
        let sides = EdgeSides {
            halfedge: numbers.indices(edges, halfedges),
            twin: numbers.indices(edges, halfedges),
            face: numbers.indices(edges, faces),
            twin_face: numbers.indices(edges, faces),
        };
        let zero = vec![[0.0; 3]; edges];
        same_bits(&zero, |out, in_lanes| {
            let kernel = EdgeVectors {
                sides: &sides,
                turn: &turn,
                frames,
                length: &length,
                vectors: out.as_mut_ptr(),
                first: 0,
            };
            run_kernel(&kernel, 0..edges, in_lanes);
        });
        let off_tree: Vec<u32> = (0..edges as u32).filter(|e| e % 3 != 1).collect();
        same_bits(&zero, |out, in_lanes| {
            let kernel = Residuals {
                edges: &off_tree,
                sides: &sides,
                angles: &angles,
                frames,
                corrections: out.as_mut_ptr(),
                start: 0,
            };
            run_kernel(&kernel, 0..off_tree.len(), in_lanes);
        });
        let rotations = numbers.points(faces);
        let both: Vec<Vec3> = [normals.clone(), directions.clone()].concat();
        same_bits(&both, |out, in_lanes| {
            let (n, u) = out.split_at_mut(faces);
            let kernel = Cayley {
                rotations: &rotations,
                gauge: [0.1, -0.2, 0.05],
                normals: n.as_mut_ptr(),
                directions: u.as_mut_ptr(),
                first: 0,
            };
            run_kernel(&kernel, 0..faces, in_lanes);
        });
        // Triangles with lengths near 1.5 (valid), a needle and a flat one.
        let triangles = halfedges / 3;
        let first: Vec<u32> = (0..triangles as u32).map(|k| 3 * k).collect();
        let mut triangle_edges: Vec<[u32; 3]> = (0..triangles)
            .map(|_| {
                let e = numbers.indices(3, edges);
                [e[0], e[1], e[2]]
            })
            .collect();
        let mut lengths = length.clone();
        lengths[..3].copy_from_slice(&[1.0, 1e-9, 1.0]);
        lengths[3..6].copy_from_slice(&[1.0, 2.0, 3.0]);
        triangle_edges[0] = [0, 1, 2];
        triangle_edges[9] = [3, 4, 5];
        same_bits(&turn, |out, in_lanes| {
            let kernel = TriangleTurns {
                first: &first,
                edges: &triangle_edges,
                length: &lengths,
                turn: out.as_mut_ptr(),
                start: 0,
            };
            run_kernel(&kernel, 0..triangles, in_lanes);
        });
        // A tree of one level from face 0: each other face its child.
        let children = faces - 1;
        let steps = StepColumns {
            parent: vec![0; children],
            child: (1..faces as u32).collect(),
            halfedge_parent: numbers.indices(children, halfedges),
            halfedge_child: numbers.indices(children, halfedges),
            edge: numbers.indices(children, edges),
        };
        same_bits(&both, |out, in_lanes| {
            let (n, u) = out.split_at_mut(faces);
            let kernel = TreeFrames {
                steps: &steps,
                angles: &angles,
                normals: n.as_mut_ptr(),
                directions: u.as_mut_ptr(),
            };
            // SAFETY: every step's faces are within both arrays.
            unsafe {
                if in_lanes {
                    kernel.run_levels(0..children, &[children as u32]);
                } else {
                    (0..children).for_each(|i| kernel.lanes::<f64>(i));
                }
            }
        });
    }
}
