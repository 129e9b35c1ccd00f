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
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            unsafe { cos_sin_avx2(angles, cos, sin) };
            return;
        }
    }
    cos_sin_portable(angles, cos, sin);
}

#[inline(always)]
fn cos_sin_loop(angles: &[f64], cos: &mut [f64], sin: &mut [f64]) {
    for ((&x, c), s) in angles.iter().zip(cos.iter_mut()).zip(sin.iter_mut()) {
        let (sx, cx) = sin_cos(x);
        *c = cx;
        *s = sx;
    }
}

fn cos_sin_portable(angles: &[f64], cos: &mut [f64], sin: &mut [f64]) {
    cos_sin_loop(angles, cos, sin);
}

/// The same loop compiled for AVX2 (four angles at a time); wheels are built
/// for baseline x86-64, so the wider form is chosen at run time.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn cos_sin_avx2(angles: &[f64], cos: &mut [f64], sin: &mut [f64]) {
    cos_sin_loop(angles, cos, sin);
}

/// `(sin x, cos x)`: reduction to r in [−π/4, π/4] around the nearest
/// multiple k of π/2, Taylor series of degree 17/18 on r (truncation below
/// 1e-19), and the quadrant k mod 4 applied by selects.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    // Round to nearest by the 1.5·2⁵² shift: branch-free, unlike libm's
    // `round`, so the loop vectorises (exact for |k| < 2⁵¹).
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let k = (x * std::f64::consts::FRAC_2_PI + SHIFT) - SHIFT;
    let r = ((x - k * PIO2_HI) - k * PIO2_MID) - k * PIO2_LO;
    let z = r * r;
    let sin_r = r + r
        * z
        * (-1.0 / 6.0
            + z * (1.0 / 120.0
                + z * (-1.0 / 5040.0
                    + z * (1.0 / 362_880.0
                        + z * (-1.0 / 39_916_800.0
                            + z * (1.0 / 6_227_020_800.0
                                + z * (-1.0 / 1_307_674_368_000.0
                                    + z * (1.0 / 355_687_428_096_000.0))))))));
    let cos_r = 1.0
        + z * (-0.5
            + z * (1.0 / 24.0
                + z * (-1.0 / 720.0
                    + z * (1.0 / 40_320.0
                        + z * (-1.0 / 3_628_800.0
                            + z * (1.0 / 479_001_600.0
                                + z * (-1.0 / 87_178_291_200.0
                                    + z * (1.0 / 20_922_789_888_000.0
                                        + z * (-1.0 / 6_402_373_705_728_000.0)))))))));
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
}
