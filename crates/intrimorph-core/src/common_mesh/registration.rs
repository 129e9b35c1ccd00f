//! The per-vertex rotations of the automatic map's registration
//! (python/intrimorph/registration.py, an as-rigid-as-possible non-rigid
//! ICP): each iteration turns every vertex's ring by the rotation that best
//! fits its rest edges to their deformed ones. Batched 3 × 3 SVDs in numpy
//! were a third of the registration's time; Horn's closed form (the
//! rotation as the unit quaternion of the largest eigenvalue of a symmetric
//! 4 × 4 matrix, found by Jacobi sweeps) gives the same rotation.

/// Jacobi sweeps at most; each halves the off-diagonal part at least, and a
/// 4 × 4 matrix is diagonal to rounding in five or six.
const SWEEPS: usize = 12;

/// The rotation R maximising tr(R S) for `covariance` S = Σ r dᵀ (rows:
/// S[a][b] = Σ r_a d_b over pairs of a rest vector r and a deformed one d),
/// i.e. the proper rotation that best turns each r onto its d (rows of R).
/// S = 0 (no pairs) gives the identity.
pub fn best_rotation(covariance: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let s = covariance;
    // Horn (1987): the quaternion (w, x, y, z) maximising Σ d · (q r q*) is
    // the eigenvector of N's largest eigenvalue.
    let (trace, yz, zx, xy) = (
        s[0][0] + s[1][1] + s[2][2],
        s[1][2] - s[2][1],
        s[2][0] - s[0][2],
        s[0][1] - s[1][0],
    );
    let (xy_sum, zx_sum, yz_sum) = (s[0][1] + s[1][0], s[2][0] + s[0][2], s[1][2] + s[2][1]);
    let mut n = [
        [trace, yz, zx, xy],
        [yz, s[0][0] - s[1][1] - s[2][2], xy_sum, zx_sum],
        [zx, xy_sum, -s[0][0] + s[1][1] - s[2][2], yz_sum],
        [xy, zx_sum, yz_sum, -s[0][0] - s[1][1] + s[2][2]],
    ];
    let vectors = jacobi_eigenvectors(&mut n);
    // The first of equal largest: S = 0 keeps the identity quaternion.
    let mut largest = 0;
    for k in 1..4 {
        if n[k][k] > n[largest][largest] {
            largest = k;
        }
    }
    let q = [0, 1, 2, 3].map(|k| vectors[k][largest]);
    let length = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let [w, x, y, z] = q.map(|c| c / length);
    [
        [
            w * w + x * x - y * y - z * z,
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            w * w - x * x + y * y - z * z,
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            w * w - x * x - y * y + z * z,
        ],
    ]
}

/// Diagonalises the symmetric `matrix` in place by cyclic Jacobi rotations
/// and returns the eigenvectors as columns (eigenvalue k on the diagonal).
fn jacobi_eigenvectors(matrix: &mut [[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut vectors = [[0.0; 4]; 4];
    for (k, row) in vectors.iter_mut().enumerate() {
        row[k] = 1.0;
    }
    let scale: f64 = matrix.iter().flatten().map(|x| x * x).sum();
    for _ in 0..SWEEPS {
        let off: f64 = (0..4)
            .flat_map(|i| (0..4).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| matrix[i][j] * matrix[i][j])
            .sum();
        if off <= 1e-32 * scale || off == 0.0 {
            break;
        }
        for p in 0..3 {
            for q in p + 1..4 {
                let apq = matrix[p][q];
                if apq == 0.0 {
                    continue;
                }
                // The rotation zeroing (p, q): tan of its angle from
                // θ = (a_qq − a_pp) / (2 a_pq), the smaller root.
                let theta = (matrix[q][q] - matrix[p][p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for row in matrix.iter_mut() {
                    let (akp, akq) = (row[p], row[q]);
                    row[p] = c * akp - s * akq;
                    row[q] = s * akp + c * akq;
                }
                let (row_p, row_q) = (matrix[p], matrix[q]);
                matrix[p] = std::array::from_fn(|k| c * row_p[k] - s * row_q[k]);
                matrix[q] = std::array::from_fn(|k| s * row_p[k] + c * row_q[k]);
                for row in vectors.iter_mut() {
                    let (vkp, vkq) = (row[p], row[q]);
                    row[p] = c * vkp - s * vkq;
                    row[q] = s * vkp + c * vkq;
                }
            }
        }
    }
    vectors
}

#[cfg(test)]
mod tests {
    use super::*;

    fn apply(r: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
        [0, 1, 2].map(|a| (0..3).map(|b| r[a][b] * v[b]).sum())
    }

    #[test]
    fn recovers_the_rotation_that_turned_the_vectors() {
        // A rotation about (1, 2, 2) / 3 by 2.5 radians (Rodrigues).
        let (axis, angle) = ([1.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0], 2.5f64);
        let (c, s) = (angle.cos(), angle.sin());
        let mut truth = [[0.0; 3]; 3];
        for a in 0..3 {
            for b in 0..3 {
                let cross = match (a, b) {
                    (0, 1) => -axis[2],
                    (1, 0) => axis[2],
                    (0, 2) => axis[1],
                    (2, 0) => -axis[1],
                    (1, 2) => -axis[0],
                    (2, 1) => axis[0],
                    _ => 0.0,
                };
                truth[a][b] =
                    c * f64::from(u8::from(a == b)) + s * cross + (1.0 - c) * axis[a] * axis[b];
            }
        }
        let rest = [
            [1.0, 0.2, -0.3],
            [-0.4, 1.1, 0.5],
            [0.3, -0.2, 0.9],
            [0.0, 0.7, -1.2],
        ];
        let mut covariance = [[0.0; 3]; 3];
        for r in rest {
            let d = apply(&truth, r);
            for a in 0..3 {
                for b in 0..3 {
                    covariance[a][b] += r[a] * d[b];
                }
            }
        }
        let found = best_rotation(&covariance);
        for a in 0..3 {
            for b in 0..3 {
                assert!((found[a][b] - truth[a][b]).abs() < 1e-12, "{found:?}");
            }
        }
        assert_eq!(
            best_rotation(&[[0.0; 3]; 3]),
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        );
    }
}
