//! The in-between's orientation, fixed without reference to labels or to a
//! start element: its best rotation from A (Kabsch) is the fraction t of A's
//! best rotation to B. Shared by the methods that reconstruct a shape up to
//! a rigid motion (`intrinsic`, `dg-blend`).
//!
//! Through more keys, the best rotation from key 0 follows a C¹ curve
//! through `R_j`, key 0's best rotation to key j: the exponential of the
//! spline ([`ScalarPath`]) of their rotation vectors, each unwrapped to the
//! representative (angle + 2πk about its axis) nearest the previous key's.
//! A rotation Q of every key conjugates every `R_j`, turns every rotation
//! vector by Q and so the whole curve: rotation invariance holds.

use crate::geometry::rotation::{
    apply_transpose, best_rotation, centered, rotate, FrameMotion, IDENTITY,
};
use crate::geometry::vector::{dot, norm, scale, Vec3};
use crate::parameters::{KeyTimes, ScalarPath, Scale};
use std::f64::consts::TAU;

/// Fixes the in-between's orientation without reference to labels: its best
/// rotation from A (Kabsch) is the fraction t of A's best rotation to B.
pub(super) struct Orientation {
    centered_a: Vec<Vec3>,
    turn: Turn,
}

enum Turn {
    /// Two keys: the fraction t of the rotation.
    Fraction(FrameMotion),
    /// More keys: the rotation vector's three coordinates along the keys.
    Spline(ScalarPath),
}

impl Orientation {
    pub(super) fn new(a: &[Vec3], b: &[Vec3]) -> Orientation {
        let (centered_a, _) = centered(a);
        let (centered_b, _) = centered(b);
        let q = best_rotation(&centered_a, &centered_b);
        Orientation {
            turn: Turn::Fraction(FrameMotion::between(&IDENTITY, &q)),
            centered_a,
        }
    }

    /// Through the keys' positions at `times` (two keys: [`Orientation::new`]).
    pub(super) fn through(times: &KeyTimes, keys: &[&[Vec3]]) -> Orientation {
        if keys.len() == 2 {
            return Orientation::new(keys[0], keys[1]);
        }
        let (centered_a, _) = centered(keys[0]);
        let mut vectors: Vec<Vec<f64>> = Vec::with_capacity(keys.len());
        for key in keys {
            let (centered_key, _) = centered(key);
            let q = best_rotation(&centered_a, &centered_key);
            let (axis, angle) = FrameMotion::between(&IDENTITY, &q).axis_angle();
            // (angle + 2πk)·axis is the same rotation for every k: the one
            // nearest the previous key's vector keeps the curve from
            // turning the long way round.
            let previous: Vec3 = vectors.last().map_or([0.0; 3], |v| [v[0], v[1], v[2]]);
            let k = ((dot(axis, previous) - angle) / TAU).round();
            vectors.push(scale(axis, angle + TAU * k).to_vec());
        }
        Orientation {
            turn: Turn::Spline(ScalarPath::through(times, &vectors, Scale::Linear)),
            centered_a,
        }
    }

    /// Turns `out` (any position) so that its best rotation from A is the
    /// fraction t of A's best rotation to B (or the keys' curve at t).
    pub(super) fn apply(&self, t: f64, out: &mut [Vec3]) {
        let (m, _) = centered(out);
        let r = best_rotation(&self.centered_a, &m);
        match &self.turn {
            Turn::Fraction(motion) => {
                for (p, q) in out.iter_mut().zip(&m) {
                    // Rᵀ q, then K(t).
                    let back = apply_transpose(&r, *q);
                    *p = motion.apply(t, back);
                }
            }
            Turn::Spline(path) => {
                let at = path.at(t);
                let vector = [at.value(0), at.value(1), at.value(2)];
                let angle = norm(vector);
                let axis = if angle > 0.0 {
                    scale(vector, 1.0 / angle)
                } else {
                    [0.0, 0.0, 1.0]
                };
                for (p, q) in out.iter_mut().zip(&m) {
                    *p = rotate(axis, angle, apply_transpose(&r, *q));
                }
            }
        }
    }
}
