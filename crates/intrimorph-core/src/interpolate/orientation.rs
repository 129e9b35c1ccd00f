//! The in-between's orientation, fixed without reference to labels or to a
//! start element: its best rotation from A (Kabsch) is the fraction t of A's
//! best rotation to B. Shared by the methods that reconstruct a shape up to
//! a rigid motion (`intrinsic`, `dg-blend`).
//!
//! Through more keys, the best rotation from key 0 follows a C¹ curve
//! through `R_j`, key 0's best rotation to key j: the exponential of the
//! spline of their rotation vectors ([`RotationPath`]).
//! A rotation Q of every key conjugates every `R_j`, turns every rotation
//! vector by Q and so the whole curve: rotation invariance holds.

use super::keyframes::{KeyPositions, RotationPath};
use super::pieces::{pieces, pieces2};
use crate::geometry::rotation::{
    apply_transpose, best_rotation, best_rotation_of, centered, mean, rotate_by, Matrix3, IDENTITY,
};
use crate::geometry::vector::{sub, Vec3};
use std::sync::Arc;

/// Fixes the in-between's orientation without reference to labels: its best
/// rotation from A (Kabsch) is the fraction t of A's best rotation to B.
pub(super) struct Orientation {
    /// A's positions (the keys' own, shared) and their mean: A centred is
    /// formed where it is read (as [`centered`] forms it).
    a: Arc<[Vec3]>,
    mean_a: Vec3,
    /// From the identity to the best rotation from A to each key.
    turn: RotationPath,
}

impl Orientation {
    /// Through the keys' positions at their times (two keys: a pair, A and B).
    pub(super) fn through(positions: &KeyPositions) -> Orientation {
        let (times, keys) = (positions.times(), positions.keys());
        let (centered_a, mean_a) = centered(&keys[0]);
        // A pair's motion needs only B's rotation (key 0's is the identity).
        let skip = usize::from(keys.len() == 2);
        let mut rotations = vec![IDENTITY; skip];
        for key in &keys[skip..] {
            let (centered_key, _) = centered(key);
            rotations.push(best_rotation(&centered_a, &centered_key));
        }
        Orientation {
            turn: RotationPath::through(times, &IDENTITY, &rotations),
            a: keys[0].clone(),
            mean_a,
        }
    }

    /// Turns `out` (any position) so that its best rotation from A is the
    /// fraction t of A's best rotation to B (or the keys' curve at t).
    /// Allocates nothing: the centred positions are formed where they are
    /// read (as [`centered`] forms them, so the same bits).
    pub(super) fn apply(&self, t: f64, out: &mut [Vec3]) {
        let turn = self.turn_of(t, out);
        // Each vertex on its own: in pieces at once on a large mesh.
        pieces(out, |_, piece| {
            for p in piece {
                *p = turn.position(*p);
            }
        });
    }

    /// [`Orientation::apply`], and `field` (one vector per vertex, e.g. a
    /// direction in which the shape may move) turned by the same rotation.
    pub(super) fn apply_with(&self, t: f64, out: &mut [Vec3], field: &mut [Vec3]) {
        let turn = self.turn_of(t, out);
        pieces2(out, field, |_, out, field| {
            for (p, d) in out.iter_mut().zip(field) {
                *p = turn.position(*p);
                *d = turn.vector(*d);
            }
        });
    }

    /// The motion that [`Orientation::apply`] gives `out` at t.
    fn turn_of(&self, t: f64, out: &[Vec3]) -> Turn {
        let mean = mean(out);
        let from_a = self.a.iter().zip(out.iter());
        let r = best_rotation_of(from_a.map(|(a, p)| (sub(*a, self.mean_a), sub(*p, mean))));
        let (axis, angle) = self.turn.at(t);
        let (sin, cos) = angle.sin_cos();
        Turn {
            mean,
            r,
            axis,
            cos,
            sin,
        }
    }
}

/// A shape's turn: about its mean, Rᵀ (its best rotation from A undone),
/// then the rotation at t.
struct Turn {
    mean: Vec3,
    r: Matrix3,
    axis: Vec3,
    cos: f64,
    sin: f64,
}

impl Turn {
    fn position(&self, p: Vec3) -> Vec3 {
        self.vector(sub(p, self.mean))
    }

    fn vector(&self, d: Vec3) -> Vec3 {
        rotate_by(self.axis, self.cos, self.sin, apply_transpose(&self.r, d))
    }
}
