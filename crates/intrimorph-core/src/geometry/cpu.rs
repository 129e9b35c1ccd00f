//! What the CPU offers beyond baseline x86-64 (wheels are built for the
//! baseline, so the wider kernels are chosen at run time), detected once per
//! process and read by every dispatch.

use std::sync::OnceLock;

/// The instruction sets the wider kernels need.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CpuFeatures {
    /// AVX2 with FMA: four doubles per vector, fused multiply-adds.
    pub avx2_fma: bool,
    /// AVX-512F with FMA: eight doubles per vector.
    pub avx512_fma: bool,
    /// AVX-512F, VL and DQ with FMA: what the eight-lane [`super::lanes`]
    /// form uses (masked gathers, conversions, the 256-bit half).
    pub wide_lanes: bool,
}

/// This CPU's features (all `false` off x86-64).
pub fn cpu_features() -> CpuFeatures {
    static FEATURES: OnceLock<CpuFeatures> = OnceLock::new();
    *FEATURES.get_or_init(detect)
}

fn detect() -> CpuFeatures {
    #[cfg(target_arch = "x86_64")]
    {
        let fma = std::is_x86_feature_detected!("fma");
        let avx512f = std::is_x86_feature_detected!("avx512f");
        CpuFeatures {
            avx2_fma: fma && std::is_x86_feature_detected!("avx2"),
            avx512_fma: fma && avx512f,
            wide_lanes: fma
                && avx512f
                && std::is_x86_feature_detected!("avx512vl")
                && std::is_x86_feature_detected!("avx512dq"),
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        CpuFeatures::default()
    }
}
