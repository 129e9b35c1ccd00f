//! Cosine and sine of many angles at once. Every frame of a propagating
//! interpolator needs them for each edge and each face corner, and libm's
//! scalar `sin_cos` was half of an evaluation's time; this branch-free form
//! is vectorised by the compiler and agrees with libm to a few ulp for
//! |x| < 1e5 (angles here are within a few multiples of 2π).

/// π/2 split in three parts (Cody–Waite): k · PIO2_HI is exact for the
/// integers k that occur, so the reduction loses no accuracy.
const PIO2_HI: f64 = 1.570_796_326_734_125_6;
const PIO2_MID: f64 = 6.077_100_506_506_192e-11;
const PIO2_LO: f64 = 2.022_266_248_795_950_7e-21;

/// Writes `cos x` and `sin x` of every `x` of `angles`.
pub fn cos_sin(angles: &[f64], cos: &mut [f64], sin: &mut [f64]) {
    dispatch(Angles::Given(angles), cos, sin);
}

/// Writes `cos x` and `sin x` of every `x = start + t · delta`: the angles
/// of a frame, interpolated in the same pass (no buffer of angles between).
pub fn cos_sin_lerp(start: &[f64], delta: &[f64], t: f64, cos: &mut [f64], sin: &mut [f64]) {
    dispatch(Angles::Lerp(start, delta, t), cos, sin);
}

#[derive(Clone, Copy)]
enum Angles<'a> {
    Given(&'a [f64]),
    Lerp(&'a [f64], &'a [f64], f64),
}

#[inline(always)]
fn dispatch(angles: Angles, cos: &mut [f64], sin: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        let cpu = super::cpu::cpu_features();
        if cpu.avx512_fma {
            // SAFETY: the CPU has AVX-512F and FMA, checked just above.
            unsafe { cos_sin_avx512(angles, cos, sin) };
            return;
        }
        if cpu.avx2_fma {
            // SAFETY: the CPU has AVX2 and FMA, checked just above.
            unsafe { cos_sin_avx2(angles, cos, sin) };
            return;
        }
    }
    cos_sin_loop::<Plain>(angles, cos, sin);
}

#[inline(always)]
fn cos_sin_loop<M: MultiplyAdd>(angles: Angles, cos: &mut [f64], sin: &mut [f64]) {
    let store = |(c, s): (&mut f64, &mut f64), x: f64| {
        let (sx, cx) = sin_cos_with::<M>(x);
        *c = cx;
        *s = sx;
    };
    let outputs = cos.iter_mut().zip(sin.iter_mut());
    match angles {
        Angles::Given(x) => outputs.zip(x).for_each(|(o, &x)| store(o, x)),
        Angles::Lerp(a, d, t) => outputs
            .zip(a.iter().zip(d))
            .for_each(|(o, (&a, &d))| store(o, a + t * d)),
    }
}

/// The same loop compiled for wider vectors (four or eight angles at a
/// time) with fused multiply-adds; wheels are built for baseline x86-64, so
/// the wider form is chosen at run time.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn cos_sin_avx2(angles: Angles, cos: &mut [f64], sin: &mut [f64]) {
    cos_sin_loop::<Fused>(angles, cos, sin);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn cos_sin_avx512(angles: Angles, cos: &mut [f64], sin: &mut [f64]) {
    cos_sin_loop::<Fused>(angles, cos, sin);
}

/// `a · b + c`, fused where the instruction exists (Rust does not contract
/// on its own, and `mul_add` without the instruction is a slow libm call).
trait MultiplyAdd {
    fn multiply_add(a: f64, b: f64, c: f64) -> f64;
}

struct Plain;
struct Fused;

impl MultiplyAdd for Plain {
    #[inline(always)]
    fn multiply_add(a: f64, b: f64, c: f64) -> f64 {
        a * b + c
    }
}

impl MultiplyAdd for Fused {
    #[inline(always)]
    fn multiply_add(a: f64, b: f64, c: f64) -> f64 {
        a.mul_add(b, c)
    }
}

/// `(sin x, cos x)`: reduction to r in [−π/4, π/4] around the nearest
/// multiple k of π/2, Taylor series of degree 15/16 on r (truncation below
/// 5e-17), and the quadrant k mod 4 applied by selects.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    sin_cos_with::<Plain>(x)
}

#[inline(always)]
fn sin_cos_with<M: MultiplyAdd>(x: f64) -> (f64, f64) {
    // Round to nearest by the 1.5·2⁵² shift: branch-free, unlike libm's
    // `round`, so the loop vectorises (exact for |k| < 2⁵¹).
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let k = (x * std::f64::consts::FRAC_2_PI + SHIFT) - SHIFT;
    let r = ((x - k * PIO2_HI) - k * PIO2_MID) - k * PIO2_LO;
    let z = r * r;
    let horner = |coefficients: &[f64]| {
        coefficients
            .iter()
            .rev()
            .fold(0.0, |acc, &c| M::multiply_add(acc, z, c))
    };
    // sin r = r + r z (−1/3! + z/5! − …), cos r = 1 + z (−1/2! + z/4! − …).
    let sin_r = M::multiply_add(
        r * z,
        horner(&[
            -1.0 / 6.0,
            1.0 / 120.0,
            -1.0 / 5040.0,
            1.0 / 362_880.0,
            -1.0 / 39_916_800.0,
            1.0 / 6_227_020_800.0,
            -1.0 / 1_307_674_368_000.0,
        ]),
        r,
    );
    let cos_r = M::multiply_add(
        z,
        horner(&[
            -0.5,
            1.0 / 24.0,
            -1.0 / 720.0,
            1.0 / 40_320.0,
            -1.0 / 3_628_800.0,
            1.0 / 479_001_600.0,
            -1.0 / 87_178_291_200.0,
            1.0 / 20_922_789_888_000.0,
        ]),
        1.0,
    );
    // The quadrant k mod 4 in floating point, so that the selects below stay
    // vector operations.
    let quadrant = k - 4.0 * (k * 0.25).floor();
    let odd = quadrant - 2.0 * (quadrant * 0.5).floor() == 1.0;
    let (s, c) = if odd { (cos_r, -sin_r) } else { (sin_r, cos_r) };
    if quadrant >= 2.0 {
        (-s, -c)
    } else {
        (s, c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agrees_with_libm() {
        let mut worst: f64 = 0.0;
        let mut x = -40.0;
        while x < 40.0 {
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
            x += 0.000_731;
        }
        for x in [
            0.0,
            1e-300,
            -1e-12,
            std::f64::consts::PI,
            std::f64::consts::FRAC_PI_2,
            1e4,
        ] {
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
        }
        assert!(worst < 4e-16, "worst difference {worst:e}");
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
    }

    /// The vector forms chosen at run time (fused multiply-adds) agree too,
    /// including the remainder loop after the last full vector.
    #[test]
    fn vector_forms_agree_with_libm() {
        let start: Vec<f64> = (0..10_007).map(|i| -20.0 + 0.004 * i as f64).collect();
        let delta: Vec<f64> = (0..10_007)
            .map(|i| ((i * 37) % 101) as f64 * 0.1 - 5.0)
            .collect();
        let (mut cos, mut sin) = (vec![0.0; start.len()], vec![0.0; start.len()]);
        for t in [0.0, 0.3, 1.0] {
            cos_sin_lerp(&start, &delta, t, &mut cos, &mut sin);
            let angles: Vec<f64> = start.iter().zip(&delta).map(|(a, d)| a + t * d).collect();
            let (mut cos2, mut sin2) = (vec![0.0; start.len()], vec![0.0; start.len()]);
            cos_sin(&angles, &mut cos2, &mut sin2);
            for (i, &x) in angles.iter().enumerate() {
                let (s0, c0) = x.sin_cos();
                let worst = (sin[i] - s0).abs().max((cos[i] - c0).abs());
                assert!(worst < 4e-16, "x = {x}: difference {worst:e}");
                assert_eq!((sin[i], cos[i]), (sin2[i], cos2[i]));
            }
        }
    }
}
