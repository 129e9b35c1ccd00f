//! Arithmetic on several doubles at once, so that a kernel is written once
//! and runs either on plain `f64` (one lane, exact square roots and
//! divisions) or on AVX-512 vectors (eight lanes, chosen at run time: wheels
//! are built for baseline x86-64). The propagating interpolators spend most
//! of a frame in short formulas over many independent steps; written on
//! lanes, eight steps take about the instructions of one.
//!
//! Every operation is `#[inline(always)]`: the eight-lane form is only
//! used inside a function compiled with `#[target_feature(enable =
//! "avx512f,avx512vl,avx512dq,fma")]`, called after
//! [`wide_lanes_available`], where the intrinsics inline.

/// `WIDTH` doubles, and the masks and indices that go with them.
pub trait Lanes: Copy {
    const WIDTH: usize;
    type Mask: Copy;
    type Index: Copy;
    /// Lanes of half the width (or the same, at one), for work that fills
    /// only half: fewer elements gathered.
    type Half: Lanes;
    /// # Safety
    /// `p` is valid for `WIDTH` reads.
    unsafe fn load(p: *const f64) -> Self;
    /// # Safety
    /// `p` is valid for `WIDTH` writes.
    unsafe fn store(self, p: *mut f64);
    /// `WIDTH` indices from `p`, each taken `& ring` (a power of two less
    /// one, below 2³¹), and whether its top bit was set (a flag the plan
    /// keeps there).
    ///
    /// # Safety
    /// `p` is valid for `WIDTH` reads.
    unsafe fn load_index(p: *const u32, ring: u32) -> (Self::Index, Self::Mask);
    /// `base[index]` in each lane.
    ///
    /// # Safety
    /// `base` is valid for reads at every index.
    unsafe fn gather(base: *const f64, index: Self::Index) -> Self;
    /// `base[index]` in the lanes of `mask`, 0 elsewhere.
    ///
    /// # Safety
    /// `base` is valid for reads at the indices of those lanes.
    unsafe fn gather_where(base: *const f64, index: Self::Index, mask: Self::Mask) -> Self;
    /// `base[index] = self` in each lane (indices distinct).
    ///
    /// # Safety
    /// `base` is valid for writes at every index.
    unsafe fn scatter(self, base: *mut f64, index: Self::Index);
    /// `WIDTH` indices from `p` as they are.
    ///
    /// # Safety
    /// `p` is valid for `WIDTH` reads.
    unsafe fn load_indices(p: *const u32) -> Self::Index;
    /// `(first + lane) & ring` in each lane.
    fn consecutive(first: usize, ring: usize) -> Self::Index;
    /// `index + k` in each lane (wrapping, as 32-bit integers).
    fn offset(index: Self::Index, k: i32) -> Self::Index;
    /// Whether `a < b` in each lane (unsigned).
    fn index_less(a: Self::Index, b: Self::Index) -> Self::Mask;
    fn splat(x: f64) -> Self;
    fn add(self, other: Self) -> Self;
    fn sub(self, other: Self) -> Self;
    fn mul(self, other: Self) -> Self;
    /// `self · b + c`, fused in the vector form.
    fn mul_add(self, b: Self, c: Self) -> Self;
    fn abs(self) -> Self;
    fn max(self, other: Self) -> Self;
    fn less(self, other: Self) -> Self::Mask;
    fn mask_xor(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// Bit `k` set for lane `k` of `mask`.
    fn mask_bits(mask: Self::Mask) -> u32;
    /// `−self` in the lanes of `mask`.
    fn negate_where(self, mask: Self::Mask) -> Self;
    /// `a` in the lanes of `mask`, `b` elsewhere.
    fn select(mask: Self::Mask, a: Self, b: Self) -> Self;
    /// `1 / √self` (the vector form: an estimate and two Newton steps, to
    /// about 1 ulp).
    fn reciprocal_sqrt(self) -> Self;
    /// `1 / self` (the vector form: an estimate and two Newton steps).
    fn reciprocal(self) -> Self;
    /// The sum of the lanes.
    fn sum(self) -> f64;
    /// `√self`, correctly rounded in every form (the same bits as `f64::sqrt`).
    fn sqrt(self) -> Self;
    /// `self / other`, correctly rounded in every form.
    fn div(self, other: Self) -> Self;
    /// `min(self, other)` (operands not NaN).
    fn min(self, other: Self) -> Self;
    /// `−self` (the sign flipped, as `-x` does: `−0` from `0`).
    fn neg(self) -> Self;
    /// `base[index]` of 32-bit indices in each lane.
    ///
    /// # Safety
    /// `base` is valid for reads at every index.
    unsafe fn gather_index(base: *const u32, index: Self::Index) -> Self::Index;
    /// `index · k` in each lane (wrapping, as 32-bit integers).
    fn index_times(index: Self::Index, k: i32) -> Self::Index;
    /// `WIDTH` consecutive points of interleaved coordinates from `p`, one
    /// per lane (what [`gather_interleaved`] gives at consecutive points,
    /// from plain loads).
    ///
    /// # Safety
    /// `p` is valid for `3 · WIDTH` reads.
    unsafe fn load3(p: *const f64) -> Triple<Self>;
    /// The inverse of [`Lanes::load3`]: one point per lane, interleaved.
    ///
    /// # Safety
    /// `p` is valid for `3 · WIDTH` writes.
    unsafe fn store3(value: Triple<Self>, p: *mut f64);
}

impl Lanes for f64 {
    const WIDTH: usize = 1;
    type Mask = bool;
    type Index = usize;
    type Half = f64;
    #[inline(always)]
    unsafe fn load(p: *const f64) -> f64 {
        // SAFETY: the caller's contract.
        unsafe { p.read() }
    }
    #[inline(always)]
    unsafe fn store(self, p: *mut f64) {
        // SAFETY: the caller's contract.
        unsafe { p.write(self) }
    }
    #[inline(always)]
    unsafe fn load_index(p: *const u32, ring: u32) -> (usize, bool) {
        // SAFETY: the caller's contract.
        let raw = unsafe { p.read() };
        ((raw & ring) as usize, raw >> 31 != 0)
    }
    #[inline(always)]
    unsafe fn gather(base: *const f64, index: usize) -> f64 {
        // SAFETY: the caller's contract.
        unsafe { base.add(index).read() }
    }
    #[inline(always)]
    unsafe fn gather_where(base: *const f64, index: usize, mask: bool) -> f64 {
        // SAFETY: the caller's contract.
        if mask {
            unsafe { base.add(index).read() }
        } else {
            0.0
        }
    }
    #[inline(always)]
    unsafe fn scatter(self, base: *mut f64, index: usize) {
        // SAFETY: the caller's contract.
        unsafe { base.add(index).write(self) }
    }
    #[inline(always)]
    unsafe fn load_indices(p: *const u32) -> usize {
        // SAFETY: the caller's contract.
        unsafe { p.read() as usize }
    }
    #[inline(always)]
    fn consecutive(first: usize, ring: usize) -> usize {
        first & ring
    }
    #[inline(always)]
    fn offset(index: usize, k: i32) -> usize {
        (index as u32).wrapping_add(k as u32) as usize
    }
    #[inline(always)]
    fn index_less(a: usize, b: usize) -> bool {
        a < b
    }
    #[inline(always)]
    fn splat(x: f64) -> f64 {
        x
    }
    #[inline(always)]
    fn add(self, other: f64) -> f64 {
        self + other
    }
    #[inline(always)]
    fn sub(self, other: f64) -> f64 {
        self - other
    }
    #[inline(always)]
    fn mul(self, other: f64) -> f64 {
        self * other
    }
    #[inline(always)]
    fn mul_add(self, b: f64, c: f64) -> f64 {
        // Not `f64::mul_add`: without the instruction that is a libm call.
        self * b + c
    }
    #[inline(always)]
    fn abs(self) -> f64 {
        f64::abs(self)
    }
    #[inline(always)]
    fn max(self, other: f64) -> f64 {
        // MAXPD's rule (the other operand for NaN and for ±0), not
        // `f64::max`'s: one lane gives the wide lanes' bits for any input.
        if self > other {
            self
        } else {
            other
        }
    }
    #[inline(always)]
    fn less(self, other: f64) -> bool {
        self < other
    }
    #[inline(always)]
    fn mask_xor(a: bool, b: bool) -> bool {
        a ^ b
    }
    #[inline(always)]
    fn mask_bits(mask: bool) -> u32 {
        mask as u32
    }
    #[inline(always)]
    fn negate_where(self, mask: bool) -> f64 {
        if mask {
            -self
        } else {
            self
        }
    }
    #[inline(always)]
    fn select(mask: bool, a: f64, b: f64) -> f64 {
        if mask {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn reciprocal_sqrt(self) -> f64 {
        self.sqrt().recip()
    }
    #[inline(always)]
    fn reciprocal(self) -> f64 {
        self.recip()
    }
    #[inline(always)]
    fn sum(self) -> f64 {
        self
    }
    #[inline(always)]
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn div(self, other: f64) -> f64 {
        self / other
    }
    #[inline(always)]
    fn min(self, other: f64) -> f64 {
        // MINPD's rule, as `max`.
        if self < other {
            self
        } else {
            other
        }
    }
    #[inline(always)]
    fn neg(self) -> f64 {
        -self
    }
    #[inline(always)]
    unsafe fn gather_index(base: *const u32, index: usize) -> usize {
        // SAFETY: the caller's contract.
        unsafe { base.add(index).read() as usize }
    }
    #[inline(always)]
    fn index_times(index: usize, k: i32) -> usize {
        (index as u32).wrapping_mul(k as u32) as usize
    }
    #[inline(always)]
    unsafe fn load3(p: *const f64) -> [f64; 3] {
        // SAFETY: the caller's contract.
        unsafe { p.cast::<[f64; 3]>().read_unaligned() }
    }
    #[inline(always)]
    unsafe fn store3(value: [f64; 3], p: *mut f64) {
        // SAFETY: the caller's contract.
        unsafe { p.cast::<[f64; 3]>().write_unaligned(value) }
    }
}

#[cfg(target_arch = "x86_64")]
pub use wide::{Half, Wide};

#[cfg(target_arch = "x86_64")]
mod wide {
    use super::Lanes;
    use std::arch::x86_64::*;

    /// Eight lanes of AVX-512, for functions compiled with its features.
    #[derive(Clone, Copy)]
    pub struct Wide(__m512d);

    // SAFETY (every block below): a `Wide` only exists inside a function
    // compiled with AVX-512F, VL, DQ and FMA on a CPU that has them
    // (`wide_lanes_available` checks); pointer contracts are the caller's.
    impl Lanes for Wide {
        const WIDTH: usize = 8;
        type Mask = __mmask8;
        type Index = __m256i;
        type Half = Half;
        #[inline(always)]
        unsafe fn load(p: *const f64) -> Wide {
            unsafe { Wide(_mm512_loadu_pd(p)) }
        }
        #[inline(always)]
        unsafe fn store(self, p: *mut f64) {
            unsafe { _mm512_storeu_pd(p, self.0) }
        }
        #[inline(always)]
        unsafe fn load_index(p: *const u32, ring: u32) -> (__m256i, __mmask8) {
            unsafe {
                let raw = _mm256_loadu_si256(p as *const __m256i);
                let flags = _mm256_movepi32_mask(raw);
                (_mm256_and_si256(raw, _mm256_set1_epi32(ring as i32)), flags)
            }
        }
        #[inline(always)]
        unsafe fn gather(base: *const f64, index: __m256i) -> Wide {
            unsafe { Wide(_mm512_i32gather_pd::<8>(index, base)) }
        }
        #[inline(always)]
        unsafe fn gather_where(base: *const f64, index: __m256i, mask: __mmask8) -> Wide {
            unsafe {
                Wide(_mm512_mask_i32gather_pd::<8>(
                    _mm512_setzero_pd(),
                    mask,
                    index,
                    base,
                ))
            }
        }
        #[inline(always)]
        unsafe fn scatter(self, base: *mut f64, index: __m256i) {
            unsafe { _mm512_i32scatter_pd::<8>(base, index, self.0) }
        }
        #[inline(always)]
        unsafe fn load_indices(p: *const u32) -> __m256i {
            unsafe { _mm256_loadu_si256(p as *const __m256i) }
        }
        #[inline(always)]
        fn consecutive(first: usize, ring: usize) -> __m256i {
            unsafe {
                let lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
                let index = _mm256_add_epi32(_mm256_set1_epi32(first as i32), lanes);
                _mm256_and_si256(index, _mm256_set1_epi32(ring as i32))
            }
        }
        #[inline(always)]
        fn offset(index: __m256i, k: i32) -> __m256i {
            unsafe { _mm256_add_epi32(index, _mm256_set1_epi32(k)) }
        }
        #[inline(always)]
        fn index_less(a: __m256i, b: __m256i) -> __mmask8 {
            unsafe { _mm256_cmplt_epu32_mask(a, b) }
        }
        #[inline(always)]
        fn splat(x: f64) -> Wide {
            unsafe { Wide(_mm512_set1_pd(x)) }
        }
        #[inline(always)]
        fn add(self, other: Wide) -> Wide {
            unsafe { Wide(_mm512_add_pd(self.0, other.0)) }
        }
        #[inline(always)]
        fn sub(self, other: Wide) -> Wide {
            unsafe { Wide(_mm512_sub_pd(self.0, other.0)) }
        }
        #[inline(always)]
        fn mul(self, other: Wide) -> Wide {
            unsafe { Wide(_mm512_mul_pd(self.0, other.0)) }
        }
        #[inline(always)]
        fn mul_add(self, b: Wide, c: Wide) -> Wide {
            unsafe { Wide(_mm512_fmadd_pd(self.0, b.0, c.0)) }
        }
        #[inline(always)]
        fn abs(self) -> Wide {
            unsafe { Wide(_mm512_abs_pd(self.0)) }
        }
        #[inline(always)]
        fn max(self, other: Wide) -> Wide {
            unsafe { Wide(_mm512_max_pd(self.0, other.0)) }
        }
        #[inline(always)]
        fn less(self, other: Wide) -> __mmask8 {
            unsafe { _mm512_cmp_pd_mask::<_CMP_LT_OQ>(self.0, other.0) }
        }
        #[inline(always)]
        fn mask_xor(a: __mmask8, b: __mmask8) -> __mmask8 {
            a ^ b
        }
        #[inline(always)]
        fn mask_bits(mask: __mmask8) -> u32 {
            mask as u32
        }
        #[inline(always)]
        fn negate_where(self, mask: __mmask8) -> Wide {
            unsafe {
                Wide(_mm512_mask_sub_pd(
                    self.0,
                    mask,
                    _mm512_setzero_pd(),
                    self.0,
                ))
            }
        }
        #[inline(always)]
        fn select(mask: __mmask8, a: Wide, b: Wide) -> Wide {
            unsafe { Wide(_mm512_mask_blend_pd(mask, b.0, a.0)) }
        }
        #[inline(always)]
        fn reciprocal_sqrt(self) -> Wide {
            super::refine_reciprocal_sqrt(self, unsafe { Wide(_mm512_rsqrt14_pd(self.0)) })
        }
        #[inline(always)]
        fn reciprocal(self) -> Wide {
            super::refine_reciprocal(self, unsafe { Wide(_mm512_rcp14_pd(self.0)) })
        }
        #[inline(always)]
        fn sum(self) -> f64 {
            unsafe { _mm512_reduce_add_pd(self.0) }
        }
        #[inline(always)]
        fn sqrt(self) -> Wide {
            unsafe { Wide(_mm512_sqrt_pd(self.0)) }
        }
        #[inline(always)]
        fn div(self, other: Wide) -> Wide {
            unsafe { Wide(_mm512_div_pd(self.0, other.0)) }
        }
        #[inline(always)]
        fn min(self, other: Wide) -> Wide {
            unsafe { Wide(_mm512_min_pd(self.0, other.0)) }
        }
        #[inline(always)]
        fn neg(self) -> Wide {
            unsafe { Wide(_mm512_xor_pd(self.0, _mm512_set1_pd(-0.0))) }
        }
        #[inline(always)]
        unsafe fn gather_index(base: *const u32, index: __m256i) -> __m256i {
            unsafe { _mm256_i32gather_epi32::<4>(base as *const i32, index) }
        }
        #[inline(always)]
        fn index_times(index: __m256i, k: i32) -> __m256i {
            unsafe { _mm256_mullo_epi32(index, _mm256_set1_epi32(k)) }
        }
        #[inline(always)]
        unsafe fn load3(p: *const f64) -> [Wide; 3] {
            // Three vectors of x y z x y z x y | z x y z x y z x | y z x y z x y z:
            // each coordinate from the first two, then completed from the third.
            unsafe {
                let (a, b, c) = (
                    _mm512_loadu_pd(p),
                    _mm512_loadu_pd(p.add(8)),
                    _mm512_loadu_pd(p.add(16)),
                );
                [
                    Wide(pick3(
                        a,
                        b,
                        c,
                        [0, 3, 6, 9, 12, 15, 0, 0],
                        [0, 1, 2, 3, 4, 5, 10, 13],
                    )),
                    Wide(pick3(
                        a,
                        b,
                        c,
                        [1, 4, 7, 10, 13, 0, 0, 0],
                        [0, 1, 2, 3, 4, 8, 11, 14],
                    )),
                    Wide(pick3(
                        a,
                        b,
                        c,
                        [2, 5, 8, 11, 14, 0, 0, 0],
                        [0, 1, 2, 3, 4, 9, 12, 15],
                    )),
                ]
            }
        }
        #[inline(always)]
        unsafe fn store3(value: [Wide; 3], p: *mut f64) {
            let [x, y, z] = [value[0].0, value[1].0, value[2].0];
            unsafe {
                let first = pick3(x, y, z, [0, 8, 0, 1, 9, 0, 2, 10], [0, 1, 8, 3, 4, 9, 6, 7]);
                let second = pick3(
                    x,
                    y,
                    z,
                    [0, 3, 11, 0, 4, 12, 0, 5],
                    [10, 1, 2, 11, 4, 5, 12, 7],
                );
                let third = pick3(
                    x,
                    y,
                    z,
                    [13, 0, 6, 14, 0, 7, 15, 0],
                    [0, 13, 2, 3, 14, 5, 6, 15],
                );
                _mm512_storeu_pd(p, first);
                _mm512_storeu_pd(p.add(8), second);
                _mm512_storeu_pd(p.add(16), third);
            }
        }
    }

    /// Lanes `first` of `a` (0–7) and `b` (8–15), then lanes `second` of
    /// that (0–7) and `c` (8–15).
    #[inline(always)]
    unsafe fn pick3(
        a: __m512d,
        b: __m512d,
        c: __m512d,
        first: [i64; 8],
        second: [i64; 8],
    ) -> __m512d {
        unsafe {
            let two = _mm512_permutex2var_pd(a, _mm512_loadu_si512(first.as_ptr().cast()), b);
            _mm512_permutex2var_pd(two, _mm512_loadu_si512(second.as_ptr().cast()), c)
        }
    }

    /// Four lanes (AVX2 registers, with AVX-512VL masks), under the same
    /// rule as [`Wide`].
    #[derive(Clone, Copy)]
    pub struct Half(__m256d);

    // SAFETY: as for `Wide`.
    impl Lanes for Half {
        const WIDTH: usize = 4;
        type Mask = __mmask8;
        type Index = __m128i;
        type Half = Half;
        #[inline(always)]
        unsafe fn load(p: *const f64) -> Half {
            unsafe { Half(_mm256_loadu_pd(p)) }
        }
        #[inline(always)]
        unsafe fn store(self, p: *mut f64) {
            unsafe { _mm256_storeu_pd(p, self.0) }
        }
        #[inline(always)]
        unsafe fn load_index(p: *const u32, ring: u32) -> (__m128i, __mmask8) {
            unsafe {
                let raw = _mm_loadu_si128(p as *const __m128i);
                let flags = _mm_movepi32_mask(raw);
                (_mm_and_si128(raw, _mm_set1_epi32(ring as i32)), flags)
            }
        }
        #[inline(always)]
        unsafe fn gather(base: *const f64, index: __m128i) -> Half {
            unsafe { Half(_mm256_i32gather_pd::<8>(base, index)) }
        }
        #[inline(always)]
        unsafe fn gather_where(base: *const f64, index: __m128i, mask: __mmask8) -> Half {
            unsafe {
                Half(_mm256_mmask_i32gather_pd::<8>(
                    _mm256_setzero_pd(),
                    mask,
                    index,
                    base,
                ))
            }
        }
        #[inline(always)]
        unsafe fn scatter(self, base: *mut f64, index: __m128i) {
            unsafe { _mm256_i32scatter_pd::<8>(base, index, self.0) }
        }
        #[inline(always)]
        unsafe fn load_indices(p: *const u32) -> __m128i {
            unsafe { _mm_loadu_si128(p as *const __m128i) }
        }
        #[inline(always)]
        fn consecutive(first: usize, ring: usize) -> __m128i {
            unsafe {
                let lanes = _mm_setr_epi32(0, 1, 2, 3);
                let index = _mm_add_epi32(_mm_set1_epi32(first as i32), lanes);
                _mm_and_si128(index, _mm_set1_epi32(ring as i32))
            }
        }
        #[inline(always)]
        fn offset(index: __m128i, k: i32) -> __m128i {
            unsafe { _mm_add_epi32(index, _mm_set1_epi32(k)) }
        }
        #[inline(always)]
        fn index_less(a: __m128i, b: __m128i) -> __mmask8 {
            unsafe { _mm_cmplt_epu32_mask(a, b) }
        }
        #[inline(always)]
        fn splat(x: f64) -> Half {
            unsafe { Half(_mm256_set1_pd(x)) }
        }
        #[inline(always)]
        fn add(self, other: Half) -> Half {
            unsafe { Half(_mm256_add_pd(self.0, other.0)) }
        }
        #[inline(always)]
        fn sub(self, other: Half) -> Half {
            unsafe { Half(_mm256_sub_pd(self.0, other.0)) }
        }
        #[inline(always)]
        fn mul(self, other: Half) -> Half {
            unsafe { Half(_mm256_mul_pd(self.0, other.0)) }
        }
        #[inline(always)]
        fn mul_add(self, b: Half, c: Half) -> Half {
            unsafe { Half(_mm256_fmadd_pd(self.0, b.0, c.0)) }
        }
        #[inline(always)]
        fn abs(self) -> Half {
            unsafe { Half(_mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0)) }
        }
        #[inline(always)]
        fn max(self, other: Half) -> Half {
            unsafe { Half(_mm256_max_pd(self.0, other.0)) }
        }
        #[inline(always)]
        fn less(self, other: Half) -> __mmask8 {
            unsafe { _mm256_cmp_pd_mask::<_CMP_LT_OQ>(self.0, other.0) }
        }
        #[inline(always)]
        fn mask_xor(a: __mmask8, b: __mmask8) -> __mmask8 {
            a ^ b
        }
        #[inline(always)]
        fn mask_bits(mask: __mmask8) -> u32 {
            mask as u32 & 0xf
        }
        #[inline(always)]
        fn negate_where(self, mask: __mmask8) -> Half {
            unsafe {
                Half(_mm256_mask_sub_pd(
                    self.0,
                    mask,
                    _mm256_setzero_pd(),
                    self.0,
                ))
            }
        }
        #[inline(always)]
        fn select(mask: __mmask8, a: Half, b: Half) -> Half {
            unsafe { Half(_mm256_mask_blend_pd(mask, b.0, a.0)) }
        }
        #[inline(always)]
        fn reciprocal_sqrt(self) -> Half {
            super::refine_reciprocal_sqrt(self, unsafe { Half(_mm256_rsqrt14_pd(self.0)) })
        }
        #[inline(always)]
        fn reciprocal(self) -> Half {
            super::refine_reciprocal(self, unsafe { Half(_mm256_rcp14_pd(self.0)) })
        }
        #[inline(always)]
        fn sum(self) -> f64 {
            unsafe {
                let pair = _mm_add_pd(
                    _mm256_castpd256_pd128(self.0),
                    _mm256_extractf128_pd::<1>(self.0),
                );
                _mm_cvtsd_f64(_mm_add_sd(pair, _mm_unpackhi_pd(pair, pair)))
            }
        }
        #[inline(always)]
        fn sqrt(self) -> Half {
            unsafe { Half(_mm256_sqrt_pd(self.0)) }
        }
        #[inline(always)]
        fn div(self, other: Half) -> Half {
            unsafe { Half(_mm256_div_pd(self.0, other.0)) }
        }
        #[inline(always)]
        fn min(self, other: Half) -> Half {
            unsafe { Half(_mm256_min_pd(self.0, other.0)) }
        }
        #[inline(always)]
        fn neg(self) -> Half {
            unsafe { Half(_mm256_xor_pd(self.0, _mm256_set1_pd(-0.0))) }
        }
        #[inline(always)]
        unsafe fn gather_index(base: *const u32, index: __m128i) -> __m128i {
            unsafe { _mm_i32gather_epi32::<4>(base as *const i32, index) }
        }
        #[inline(always)]
        fn index_times(index: __m128i, k: i32) -> __m128i {
            unsafe { _mm_mullo_epi32(index, _mm_set1_epi32(k)) }
        }
        #[inline(always)]
        unsafe fn load3(p: *const f64) -> [Half; 3] {
            unsafe {
                let index = _mm_setr_epi32(0, 3, 6, 9);
                [
                    Half(_mm256_i32gather_pd::<8>(p, index)),
                    Half(_mm256_i32gather_pd::<8>(p.add(1), index)),
                    Half(_mm256_i32gather_pd::<8>(p.add(2), index)),
                ]
            }
        }
        #[inline(always)]
        unsafe fn store3(value: [Half; 3], p: *mut f64) {
            unsafe {
                let index = _mm_setr_epi32(0, 3, 6, 9);
                _mm256_i32scatter_pd::<8>(p, index, value[0].0);
                _mm256_i32scatter_pd::<8>(p.add(1), index, value[1].0);
                _mm256_i32scatter_pd::<8>(p.add(2), index, value[2].0);
            }
        }
    }
}

/// `1 / √x` from an estimate `y` good to 14 bits: two Newton steps
/// `y ← y + y (1/2 − x y²/2)`, 14 → 28 → 56 bits.
#[inline(always)]
fn refine_reciprocal_sqrt<L: Lanes>(x: L, mut y: L) -> L {
    let half = x.mul(L::splat(-0.5));
    for _ in 0..2 {
        let r = half.mul(y).mul_add(y, L::splat(0.5));
        y = y.mul_add(r, y);
    }
    y
}

/// `1 / x` from an estimate `y` good to 14 bits: two Newton steps
/// `y ← y + y (1 − x y)`, 14 → 28 → 56 bits.
#[inline(always)]
fn refine_reciprocal<L: Lanes>(x: L, mut y: L) -> L {
    let minus_x = L::splat(0.0).sub(x);
    for _ in 0..2 {
        let e = minus_x.mul_add(y, L::splat(1.0));
        y = y.mul_add(e, y);
    }
    y
}

/// Whether the eight-lane form runs on this CPU.
pub fn wide_lanes_available() -> bool {
    super::cpu::cpu_features().wide_lanes
}

/// Whether sin x < 0, for |x| < 3π (a dihedral angle in (−π, π] moved by a
/// wrapped change in (−π, π]): x brought into [−π, π) is negative, which is
/// the parity of how many of −2π, −π, 0, π, 2π lie above x.
#[inline(always)]
pub fn sine_is_negative<L: Lanes>(x: L) -> L::Mask {
    use std::f64::consts::PI;
    let above = |threshold: f64| x.less(L::splat(threshold));
    let mut parity = above(-2.0 * PI);
    for threshold in [-PI, 0.0, PI, 2.0 * PI] {
        parity = L::mask_xor(parity, above(threshold));
    }
    parity
}

/// The point at `index` of points kept one array per coordinate.
///
/// # Safety
/// Every index is within the three arrays.
// (Kernels avoid closures and `array::map`, which are not always inlined:
// outside the function compiled with the features an intrinsic is a call.)
#[inline(always)]
pub unsafe fn gather3<L: Lanes>(coordinates: &[Vec<f64>; 3], index: L::Index) -> Triple<L> {
    // SAFETY: the caller's contract.
    unsafe {
        [
            L::gather(coordinates[0].as_ptr(), index),
            L::gather(coordinates[1].as_ptr(), index),
            L::gather(coordinates[2].as_ptr(), index),
        ]
    }
}

/// [`gather3`] in the lanes of `mask`, 0 elsewhere.
///
/// # Safety
/// The indices of those lanes are within the three arrays.
#[inline(always)]
pub unsafe fn gather3_where<L: Lanes>(
    coordinates: &[Vec<f64>; 3],
    index: L::Index,
    mask: L::Mask,
) -> Triple<L> {
    // SAFETY: the caller's contract.
    unsafe {
        [
            L::gather_where(coordinates[0].as_ptr(), index, mask),
            L::gather_where(coordinates[1].as_ptr(), index, mask),
            L::gather_where(coordinates[2].as_ptr(), index, mask),
        ]
    }
}

/// The offset of point `v`'s coordinates among interleaved points (3 × `v`),
/// as [`gather_interleaved`] takes it.
pub fn interleaved_offset(v: u32) -> u32 {
    assert!(v < (1 << 31) / 3, "more than 2^31 / 3 points");
    3 * v
}

/// The point at offset `index` (3 × its number) of interleaved points.
///
/// # Safety
/// `base` is valid for reads of the three coordinates at every offset.
#[inline(always)]
pub unsafe fn gather_interleaved<L: Lanes>(base: *const f64, index: L::Index) -> Triple<L> {
    // SAFETY: the caller's contract.
    unsafe {
        [
            L::gather(base, index),
            L::gather(base.add(1), index),
            L::gather(base.add(2), index),
        ]
    }
}

/// Three lanes-wide coordinates: a vector per lane.
pub type Triple<L> = [L; 3];

#[inline(always)]
pub fn add3<L: Lanes>(a: Triple<L>, b: Triple<L>) -> Triple<L> {
    [a[0].add(b[0]), a[1].add(b[1]), a[2].add(b[2])]
}
#[inline(always)]
pub fn sub3<L: Lanes>(a: Triple<L>, b: Triple<L>) -> Triple<L> {
    [a[0].sub(b[0]), a[1].sub(b[1]), a[2].sub(b[2])]
}
#[inline(always)]
pub fn scale3<L: Lanes>(a: Triple<L>, s: L) -> Triple<L> {
    [a[0].mul(s), a[1].mul(s), a[2].mul(s)]
}
/// `a · s + b`.
#[inline(always)]
pub fn scale_add3<L: Lanes>(a: Triple<L>, s: L, b: Triple<L>) -> Triple<L> {
    [
        a[0].mul_add(s, b[0]),
        a[1].mul_add(s, b[1]),
        a[2].mul_add(s, b[2]),
    ]
}
/// `a` in the lanes of `mask`, `b` elsewhere.
#[inline(always)]
pub fn select3<L: Lanes>(mask: L::Mask, a: Triple<L>, b: Triple<L>) -> Triple<L> {
    [
        L::select(mask, a[0], b[0]),
        L::select(mask, a[1], b[1]),
        L::select(mask, a[2], b[2]),
    ]
}
#[inline(always)]
pub fn dot3<L: Lanes>(a: Triple<L>, b: Triple<L>) -> L {
    a[0].mul(b[0]).add(a[1].mul(b[1])).add(a[2].mul(b[2]))
}
#[inline(always)]
pub fn cross3<L: Lanes>(a: Triple<L>, b: Triple<L>) -> Triple<L> {
    [
        a[1].mul(b[2]).sub(a[2].mul(b[1])),
        a[2].mul(b[0]).sub(a[0].mul(b[2])),
        a[0].mul(b[1]).sub(a[1].mul(b[0])),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sine_sign_by_parity_matches_the_sine() {
        let mut x = -3.0 * std::f64::consts::PI + 1e-3;
        while x < 3.0 * std::f64::consts::PI {
            let expected = x.sin() < 0.0;
            if x.sin().abs() > 1e-12 {
                assert_eq!(sine_is_negative::<f64>(x), expected, "x = {x}");
            }
            x += 0.01;
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn wide_lanes_agree_with_plain_ones() {
        if !wide_lanes_available() {
            return;
        }
        #[inline(always)]
        fn kernel<L: Lanes>(input: &[f64], index: &[u32], out: &mut [f64]) -> f64 {
            let mut total = 0.0;
            // Position k + 1 where k is odd: `position < limit` there.
            let limit: Vec<u32> = (0..64).map(|k| k + k % 2).collect();
            let mut i = 0;
            while i + L::WIDTH <= input.len() {
                // SAFETY: i + WIDTH ≤ len for every slice, indices below 16.
                unsafe {
                    let x = L::load(input.as_ptr().add(i));
                    let (k, flag) = L::load_index(index.as_ptr().add(i), 15);
                    let g = L::gather(input.as_ptr(), k).negate_where(flag);
                    let r = x
                        .abs()
                        .reciprocal_sqrt()
                        .add(x.abs().max(L::splat(1e-3)).reciprocal())
                        .add(g);
                    let r = L::select(sine_is_negative(x), r, r.mul(L::splat(2.0)));
                    // The odd positions gather their right neighbour, and
                    // the result is written 8 places on (and summed).
                    let position = L::consecutive(i, 63);
                    let odd = L::index_less(position, L::load_indices(limit.as_ptr().add(i)));
                    let neighbour = L::gather_where(input.as_ptr(), L::offset(position, 1), odd);
                    let r = r.add(neighbour);
                    total += r.sum() + L::mask_bits(odd).count_ones() as f64;
                    r.scatter(out.as_mut_ptr(), L::consecutive(i + 8, 63));
                }
                i += L::WIDTH;
            }
            total
        }
        let input: Vec<f64> = (0..64).map(|k| (k as f64 - 31.5) * 0.29).collect();
        let index: Vec<u32> = (0..64u32)
            .map(|k| ((k * 7) % 16) | if k % 3 == 0 { 1 << 31 } else { 0 })
            .collect();
        #[target_feature(enable = "avx512f,avx512vl,avx512dq,fma")]
        fn wide_kernel(input: &[f64], index: &[u32], out: &mut [f64]) -> f64 {
            kernel::<Wide>(input, index, out)
        }
        #[target_feature(enable = "avx512f,avx512vl,avx512dq,fma")]
        fn half_kernel(input: &[f64], index: &[u32], out: &mut [f64]) -> f64 {
            kernel::<Half>(input, index, out)
        }
        let mut plain = vec![0.0; 64];
        let mut wide = vec![0.0; 64];
        let plain_total = kernel::<f64>(&input, &index, &mut plain);
        // SAFETY: the CPU has the features, checked above.
        let wide_total = unsafe { wide_kernel(&input, &index, &mut wide) };
        let mut half = vec![0.0; 64];
        // SAFETY: as above.
        let half_total = unsafe { half_kernel(&input, &index, &mut half) };
        for (total, lanes) in [(wide_total, &wide), (half_total, &half)] {
            assert!((plain_total - total).abs() <= 1e-13 * plain_total.abs());
            for (p, w) in plain.iter().zip(lanes) {
                // A few ulp of the terms (up to about 30), which partly cancel.
                assert!((p - w).abs() <= 1e-14, "{p} against {w}");
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn interleaved_loads_and_stores_agree_with_gathers() {
        if !wide_lanes_available() {
            return;
        }
        #[inline(always)]
        fn moved<L: Lanes>(points: &[f64], out: &mut [f64]) -> f64 {
            let mut total = 0.0;
            for first in (0..points.len() / 3 - L::WIDTH).step_by(L::WIDTH) {
                // SAFETY: WIDTH points from `first` are within both slices.
                unsafe {
                    let loaded = L::load3(points.as_ptr().add(3 * first));
                    let offsets = L::index_times(L::consecutive(first, usize::MAX), 3);
                    let gathered: Triple<L> = gather_interleaved(points.as_ptr(), offsets);
                    for (a, b) in loaded.iter().zip(&gathered) {
                        total += a.sub(*b).abs().sum();
                    }
                    let turned = [loaded[1], loaded[2].mul(L::splat(2.0)), loaded[0]];
                    L::store3(turned, out.as_mut_ptr().add(3 * first));
                }
            }
            total
        }
        #[target_feature(enable = "avx512f,avx512vl,avx512dq,fma")]
        fn wide(points: &[f64], out: &mut [f64]) -> f64 {
            moved::<Wide>(points, out)
        }
        #[target_feature(enable = "avx512f,avx512vl,avx512dq,fma")]
        fn half(points: &[f64], out: &mut [f64]) -> f64 {
            moved::<Half>(points, out)
        }
        let points: Vec<f64> = (0..3 * 41)
            .map(|k| (k * k % 37) as f64 - 0.5 * k as f64)
            .collect();
        let mut plain = vec![0.0; points.len()];
        assert_eq!(moved::<f64>(&points, &mut plain), 0.0);
        // Every point the plain form wrote is its input's, turned.
        for (p, q) in points.chunks(3).zip(plain.chunks(3)).take(40) {
            assert_eq!(q, [p[1], 2.0 * p[2], p[0]]);
        }
        let (mut eight, mut four) = (vec![0.0; points.len()], vec![0.0; points.len()]);
        // SAFETY: the CPU has the features, checked above.
        let totals = unsafe { [wide(&points, &mut eight), half(&points, &mut four)] };
        assert_eq!(totals, [0.0, 0.0]);
        // Every point the lanes wrote is where the plain form wrote it.
        let written = 3 * ((points.len() / 3 - 8) / 8 * 8);
        assert_eq!(eight[..written], plain[..written]);
        assert_eq!(four[..written], plain[..written]);
    }
}
