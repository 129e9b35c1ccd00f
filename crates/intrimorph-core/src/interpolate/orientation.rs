//! The in-between's orientation, fixed without reference to labels or to a
//! start element: its best rotation from A (Kabsch) is the fraction t of A's
//! best rotation to B. Shared by the methods that reconstruct a shape up to
//! a rigid motion (`intrinsic`, `dg-blend`).

use crate::geometry::rotation::{apply_transpose, best_rotation, centered, FrameMotion, IDENTITY};
use crate::geometry::vector::Vec3;

/// Fixes the in-between's orientation without reference to labels: its best
/// rotation from A (Kabsch) is the fraction t of A's best rotation to B.
pub(super) struct Orientation {
    centered_a: Vec<Vec3>,
    pub(super) motion: FrameMotion,
}

impl Orientation {
    pub(super) fn new(a: &[Vec3], b: &[Vec3]) -> Orientation {
        let (centered_a, _) = centered(a);
        let (centered_b, _) = centered(b);
        let q = best_rotation(&centered_a, &centered_b);
        Orientation {
            motion: FrameMotion::between(&IDENTITY, &q),
            centered_a,
        }
    }

    /// Turns `out` (any position) so that its best rotation from A is the
    /// fraction t of A's best rotation to B.
    pub(super) fn apply(&self, t: f64, out: &mut [Vec3]) {
        let (m, _) = centered(out);
        let r = best_rotation(&self.centered_a, &m);
        for (p, q) in out.iter_mut().zip(&m) {
            // Rᵀ q, then K(t).
            let back = apply_transpose(&r, *q);
            *p = self.motion.apply(t, back);
        }
    }
}
