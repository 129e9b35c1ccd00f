//! Rotations: about an axis (Rodrigues), the shortest rotational motion
//! between two orthonormal frames (the thesis's K(t), §5.2.1), and the best
//! rotation between two point sets (Kabsch, through the polar decomposition).

use super::lanes::{add3, cross3, dot3, scale3, Lanes, Triple};
use super::vector::{add, cross, dot, norm, scale, sub, Vec3};

/// `R_axis(angle) v` for a unit `axis` (right-handed).
#[inline]
pub fn rotate(axis: Vec3, angle: f64, v: Vec3) -> Vec3 {
    let (s, c) = angle.sin_cos();
    rotate_by(axis, c, s, v)
}

/// [`rotate`] with the angle given by its cosine and sine (in lanes: on
/// `Vec3` it is plain `f64` arithmetic).
#[inline(always)]
pub fn rotate_by<L: Lanes>(axis: Triple<L>, cos: L, sin: L, v: Triple<L>) -> Triple<L> {
    add3(
        add3(scale3(v, cos), scale3(cross3(axis, v), sin)),
        scale3(axis, dot3(axis, v).mul(L::splat(1.0).sub(cos))),
    )
}

/// [`rotate`] for a `v` perpendicular to the unit `axis` (the common case:
/// in-plane vectors about a face normal, a normal about an edge tangent).
#[inline]
pub fn rotate_perpendicular(axis: Vec3, cos: f64, sin: f64, v: Vec3) -> Vec3 {
    add(scale(v, cos), scale(cross(axis, v), sin))
}

/// A 3 × 3 matrix as three columns: the crate's one convention (`m[j][i]`
/// is row i of column j; a frame's columns are its axes).
pub type Matrix3 = [Vec3; 3];

pub const IDENTITY: Matrix3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// `m v`.
#[inline]
pub fn apply(m: &Matrix3, v: Vec3) -> Vec3 {
    add(add(scale(m[0], v[0]), scale(m[1], v[1])), scale(m[2], v[2]))
}

/// `mᵀ v`: the column-by-column dot products.
#[inline]
pub fn apply_transpose(m: &Matrix3, v: Vec3) -> Vec3 {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}

pub fn transpose(m: &Matrix3) -> Matrix3 {
    [0, 1, 2].map(|i| [m[0][i], m[1][i], m[2][i]])
}

/// `a b`, each entry summed over k = 0, 1, 2 in that order.
pub fn product(a: &Matrix3, b: &Matrix3) -> Matrix3 {
    [apply(a, b[0]), apply(a, b[1]), apply(a, b[2])]
}

/// `m⁻¹` by cross products over the determinant (no check for a singular
/// `m`: the callers' matrices are sums of outer products with a normal).
pub fn inverse(m: &Matrix3) -> Matrix3 {
    // The inverse's rows are the cross products of the columns over det.
    let (c0, c1, c2) = (m[0], m[1], m[2]);
    let det = dot(c0, cross(c1, c2));
    let rows = [cross(c1, c2), cross(c2, c0), cross(c0, c1)].map(|r| scale(r, 1.0 / det));
    transpose(&rows)
}

/// `m += x yᵀ`.
#[inline]
pub fn add_outer(m: &mut Matrix3, x: Vec3, y: Vec3) {
    for (j, column) in m.iter_mut().enumerate() {
        *column = add(*column, scale(x, y[j]));
    }
}

/// The rotation `K` about one fixed axis, by an angle in [0, π], with
/// `K F^A = F^B` for two right-handed orthonormal frames (as columns).
/// `at(t)` gives K(t): K(0) = I, K(1) = K.
#[derive(Debug, Clone, Copy)]
pub struct FrameMotion {
    axis: Vec3,
    angle: f64,
}

impl FrameMotion {
    pub fn between(from: &Matrix3, to: &Matrix3) -> FrameMotion {
        let k = product(to, &transpose(from));
        let (w, x, y, z) = quaternion(&k);
        let vector = [x, y, z];
        let sine = norm(vector);
        if sine < 1e-300 {
            return FrameMotion {
                axis: [0.0, 0.0, 1.0],
                angle: 0.0,
            };
        }
        // q and −q are the same rotation; w ≥ 0 picks the angle in [0, π].
        let (w, vector) = if w < 0.0 {
            (-w, scale(vector, -1.0))
        } else {
            (w, vector)
        };
        FrameMotion {
            axis: scale(vector, 1.0 / norm(vector)),
            angle: 2.0 * sine.atan2(w),
        }
    }

    /// K(t) applied to `v`.
    #[inline]
    pub fn apply(&self, t: f64, v: Vec3) -> Vec3 {
        rotate(self.axis, t * self.angle, v)
    }

    pub fn angle(&self) -> f64 {
        self.angle
    }

    /// The fixed axis (unit) and the whole angle in [0, π].
    pub fn axis_angle(&self) -> (Vec3, f64) {
        (self.axis, self.angle)
    }
}

/// Unit quaternion (w, x, y, z) of a rotation matrix
/// (Shepperd's method: divide by the largest of the four candidates).
fn quaternion(m: &Matrix3) -> (f64, f64, f64, f64) {
    let trace = m[0][0] + m[1][1] + m[2][2];
    let candidates = [trace, m[0][0], m[1][1], m[2][2]];
    let largest = (0..4)
        .max_by(|&a, &b| candidates[a].total_cmp(&candidates[b]))
        .unwrap_or(0);
    let (w, x, y, z) = match largest {
        0 => {
            let s = (1.0 + trace).max(0.0).sqrt() * 2.0;
            (
                0.25 * s,
                (m[1][2] - m[2][1]) / s,
                (m[2][0] - m[0][2]) / s,
                (m[0][1] - m[1][0]) / s,
            )
        }
        1 => {
            let s = (1.0 + m[0][0] - m[1][1] - m[2][2]).max(0.0).sqrt() * 2.0;
            (
                (m[1][2] - m[2][1]) / s,
                0.25 * s,
                (m[1][0] + m[0][1]) / s,
                (m[2][0] + m[0][2]) / s,
            )
        }
        2 => {
            let s = (1.0 + m[1][1] - m[0][0] - m[2][2]).max(0.0).sqrt() * 2.0;
            (
                (m[2][0] - m[0][2]) / s,
                (m[1][0] + m[0][1]) / s,
                0.25 * s,
                (m[2][1] + m[1][2]) / s,
            )
        }
        _ => {
            let s = (1.0 + m[2][2] - m[0][0] - m[1][1]).max(0.0).sqrt() * 2.0;
            (
                (m[0][1] - m[1][0]) / s,
                (m[2][0] + m[0][2]) / s,
                (m[2][1] + m[1][2]) / s,
                0.25 * s,
            )
        }
    };
    let n = (w * w + x * x + y * y + z * z).sqrt();
    (w / n, x / n, y / n, z / n)
}

/// The points about their mean, and the mean.
pub(crate) fn centered(points: &[Vec3]) -> (Vec<Vec3>, Vec3) {
    let mean = mean(points);
    (points.iter().map(|&p| sub(p, mean)).collect(), mean)
}

/// The mean of the points (the origin for none).
pub(crate) fn mean(points: &[Vec3]) -> Vec3 {
    let mut sum = [0.0; 3];
    for p in points {
        sum = add(sum, *p);
    }
    scale(sum, 1.0 / points.len().max(1) as f64)
}

/// The rotation R minimising Σ |R a_i − m_i|² (Kabsch): the rotation of the
/// polar decomposition of Σ m_i a_iᵀ (each term as [`add_outer`] adds it).
pub(crate) fn best_rotation(a: &[Vec3], m: &[Vec3]) -> Matrix3 {
    best_rotation_of(a.iter().copied().zip(m.iter().copied()))
}

/// [`best_rotation`] of the pairs (a_i, m_i) as they are formed, for a
/// caller that would otherwise store them.
pub(crate) fn best_rotation_of(pairs: impl IntoIterator<Item = (Vec3, Vec3)>) -> Matrix3 {
    let mut correlation = [[0.0; 3]; 3];
    for (p, q) in pairs {
        add_outer(&mut correlation, q, p);
    }
    polar(&correlation).0
}

/// The singular value decomposition of a 3 × 3 matrix (`entry(i, j)` its
/// row i, column j), computed on the matrix scaled by a power of two that
/// brings its largest entry into [1, 2): the scaling is exact, so the
/// factors are those of the matrix itself and the singular values are
/// returned unscaled, but faer's iteration never meets entries near
/// overflow or underflow (where it fails to converge). `None` for a matrix
/// with a non-finite entry, or if the SVD still fails. Returns (U, the
/// singular values, V), U and V as columns like every [`Matrix3`].
pub fn svd_3x3(entry: impl Fn(usize, usize) -> f64) -> Option<(Matrix3, Vec3, Matrix3)> {
    let mut largest: f64 = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            largest = largest.max(entry(i, j).abs());
        }
    }
    if !largest.is_finite() {
        return None;
    }
    let factor = if largest > 0.0 {
        (-largest.log2().floor()).exp2()
    } else {
        1.0
    };
    let m = faer::Mat::<f64>::from_fn(3, 3, |i, j| entry(i, j) * factor);
    let svd = m.svd().ok()?;
    let (u, v, s) = (svd.U(), svd.V(), svd.S().column_vector());
    let columns = |x: faer::MatRef<'_, f64>| [0, 1, 2].map(|k| [0, 1, 2].map(|i| x[(i, k)]));
    Some((columns(u), [0, 1, 2].map(|k| s[k] / factor), columns(v)))
}

/// Polar decomposition G = R S (R a rotation, S symmetric) through the SVD
/// G = U Σ Vᵀ: R = U D Vᵀ, S = V D Σ Vᵀ with D = diag(1, 1, det(U Vᵀ)). A G
/// without an SVD (a non-finite entry) gives the identity and S = 0: there
/// is no rotation to take out.
pub(crate) fn polar(g: &Matrix3) -> (Matrix3, Matrix3) {
    let Some((u, sigma, v)) = svd_3x3(|i, j| g[j][i]) else {
        return (IDENTITY, [[0.0; 3]; 3]);
    };
    // A determinant is that of the transpose: the columns serve as rows.
    let det = |x: &Matrix3| {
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
            r[j][i] = (0..3).map(|k| u[k][i] * sign(k) * v[k][j]).sum();
            stretch[j][i] = (0..3).map(|k| v[k][i] * sign(k) * sigma[k] * v[k][j]).sum();
        }
    }
    (r, stretch)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(axis: Vec3, angle: f64) -> Matrix3 {
        [
            rotate(axis, angle, [1.0, 0.0, 0.0]),
            rotate(axis, angle, [0.0, 1.0, 0.0]),
            rotate(axis, angle, [0.0, 0.0, 1.0]),
        ]
    }

    #[test]
    fn motion_between_frames_recovers_axis_and_angle() {
        let axis = {
            let a = [0.3, -0.5, 0.8];
            scale(a, 1.0 / norm(a))
        };
        for angle in [0.0, 1e-9, 0.3, 2.0, 3.1, std::f64::consts::PI - 1e-9] {
            let from = frame([1.0, 1.0, 0.0].map(|x: f64| x / 2f64.sqrt()), 0.7);
            let to = [
                rotate(axis, angle, from[0]),
                rotate(axis, angle, from[1]),
                rotate(axis, angle, from[2]),
            ];
            let motion = FrameMotion::between(&from, &to);
            assert!((motion.angle() - angle).abs() < 1e-9, "{angle}");
            for c in 0..3 {
                let moved = motion.apply(1.0, from[c]);
                for k in 0..3 {
                    assert!((moved[k] - to[c][k]).abs() < 1e-12);
                }
                assert_eq!(motion.apply(0.0, from[c]), from[c]);
            }
        }
    }
}
