//! The in-between's orientation, fixed without reference to labels or to a
//! start element: its best rotation from A (Kabsch) is the fraction t of A's
//! best rotation to B. Shared by the methods that reconstruct a shape up to
//! a rigid motion (`intrinsic`, `dg-blend`).

use crate::geometry::rotation::{svd_3x3, FrameMotion, Matrix3, Rows3};
use crate::geometry::vector::{add, dot, scale, sub, Vec3};

/// Fixes the in-between's orientation without reference to labels: its best
/// rotation from A (Kabsch) is the fraction t of A's best rotation to B.
pub(super) struct Orientation {
    centered_a: Vec<Vec3>,
    pub(super) motion: FrameMotion,
}

pub(super) fn centered(points: &[Vec3]) -> (Vec<Vec3>, Vec3) {
    let mut mean = [0.0; 3];
    for p in points {
        mean = add(mean, *p);
    }
    let mean = scale(mean, 1.0 / points.len().max(1) as f64);
    (points.iter().map(|&p| sub(p, mean)).collect(), mean)
}

/// The rotation R minimising Σ |R a_i − m_i|² (Kabsch), as columns: the
/// rotation of the polar decomposition of Σ m_i a_iᵀ.
pub(crate) fn best_rotation(a: &[Vec3], m: &[Vec3]) -> Matrix3 {
    let mut correlation = [[0.0; 3]; 3]; // columns
    for (p, q) in a.iter().zip(m) {
        for (j, column) in correlation.iter_mut().enumerate() {
            *column = add(*column, scale(*q, p[j]));
        }
    }
    polar(&correlation).0
}

/// Polar decomposition G = R S (R a rotation, S symmetric; matrices as
/// columns) through the SVD G = U Σ Vᵀ: R = U D Vᵀ, S = V D Σ Vᵀ with
/// D = diag(1, 1, det(U Vᵀ)). A G without an SVD (a non-finite entry) gives
/// the identity and S = 0: there is no rotation to take out.
pub(super) fn polar(g: &Matrix3) -> (Matrix3, Matrix3) {
    let Some((u, sigma, v)) = svd_3x3(|i, j| g[j][i]) else {
        let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        return (identity, [[0.0; 3]; 3]);
    };
    let det = |x: &Rows3| {
        x[0][0] * (x[1][1] * x[2][2] - x[1][2] * x[2][1])
            - x[0][1] * (x[1][0] * x[2][2] - x[1][2] * x[2][0])
            + x[0][2] * (x[1][0] * x[2][1] - x[1][1] * x[2][0])
    };
    let d = if det(&u) * det(&v) < 0.0 { -1.0 } else { 1.0 };
    let sign = |k: usize| if k == 2 { d } else { 1.0 };
    let mut r = [[0.0; 3]; 3];
    let mut stretch = [[0.0; 3]; 3];
    for j in 0..3 {
        for i in 0..3 {
            r[j][i] = (0..3).map(|k| u[i][k] * sign(k) * v[j][k]).sum();
            stretch[j][i] = (0..3).map(|k| v[i][k] * sign(k) * sigma[k] * v[j][k]).sum();
        }
    }
    (r, stretch)
}

impl Orientation {
    pub(super) fn new(a: &[Vec3], b: &[Vec3]) -> Orientation {
        let (centered_a, _) = centered(a);
        let (centered_b, _) = centered(b);
        let q = best_rotation(&centered_a, &centered_b);
        let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        Orientation {
            motion: FrameMotion::between(&identity, &q),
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
            let back = [dot(r[0], *q), dot(r[1], *q), dot(r[2], *q)];
            *p = self.motion.apply(t, back);
        }
    }
}
