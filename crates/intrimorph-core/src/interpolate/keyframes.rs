//! Keyframe sequences (issue 24): poses P0 … Pn of one connectivity at key
//! times, morphed through every key ([`super::plan_sequence`]): what the
//! plans share for them, and for pairs, which are the sequences of two keys.
//! Every plan built on intrinsic parameters reads them from
//! [`crate::parameters::ScalarPath`]s through the keys (C¹ splines), so the
//! same plan serves pairs and sequences; `linear` blends consecutive keys.
//! At a key's time the output is that key, bit for bit
//! ([`KeyPositions`]), and a two-key sequence is the pair's morph, bit for
//! bit.

use super::{move_centroid_to, LerpedCentroid, MorphPair};
use crate::geometry::rotation::{FrameMotion, Matrix3};
use crate::geometry::vector::{dot, lerp_scalar, norm, scale, Vec3};
use crate::geometry::FanTriangles;
use crate::parameters::{KeyTimes, MorphSequence, ScalarPath, Scale};
use std::f64::consts::TAU;

/// The keys' own positions, written at their times.
pub(super) struct KeyPositions {
    times: KeyTimes,
    positions: Vec<Vec<Vec3>>,
}

impl KeyPositions {
    pub(super) fn new(sequence: &MorphSequence) -> KeyPositions {
        KeyPositions {
            times: sequence.times().clone(),
            positions: sequence
                .keys()
                .iter()
                .map(|k| k.positions().to_vec())
                .collect(),
        }
    }

    /// Whether t is exactly a key's time.
    pub(super) fn is_key(&self, t: f64) -> bool {
        self.times.key_at(t).is_some()
    }

    /// Writes key j into `out` when t is exactly its time, and says whether
    /// it did (a pair: A at t = 0, B at t = 1).
    pub(super) fn copy_key(&self, t: f64, out: &mut [Vec3]) -> bool {
        match self.times.key_at(t) {
            Some(j) => {
                out.copy_from_slice(&self.positions[j]);
                true
            }
            None => false,
        }
    }
}

/// One scalar of every key along the keys, as the plans' reports take it (a
/// pair's: [`lerp_scalar`] of its ends; more keys: their limited spline).
pub(super) enum KeyScalar {
    Lerp(f64, f64),
    Spline(ScalarPath),
}

impl KeyScalar {
    pub(super) fn new(sequence: &MorphSequence, of: impl Fn(&crate::mesh::Mesh) -> f64) -> Self {
        let keys = sequence.keys();
        if keys.len() == 2 {
            return KeyScalar::Lerp(of(&keys[0]), of(&keys[1]));
        }
        let values = sequence.per_key(|k| vec![of(k)]);
        KeyScalar::Spline(ScalarPath::through(
            sequence.times(),
            &values,
            Scale::Limited,
        ))
    }

    pub(super) fn at(&self, t: f64) -> f64 {
        match self {
            KeyScalar::Lerp(a, b) => lerp_scalar(*a, *b, t),
            KeyScalar::Spline(path) => path.at(t).value(0),
        }
    }
}

/// A rotation along the keys: a pair's is the fraction t of one motion, more
/// keys' the exponential of the C¹ spline ([`Scale::Linear`]) of rotation
/// vectors, each unwrapped to the representative (angle + 2πk about its
/// axis) nearest the previous key's. A rotation Q of every key conjugates
/// every motion, turns every rotation vector by Q and so the whole curve.
pub(super) enum RotationPath {
    Fraction(FrameMotion),
    Spline(ScalarPath),
}

impl RotationPath {
    /// The motions from `from` to every one of `to` (one per key): two keys,
    /// the fraction t of the motion to the last; more, the spline through
    /// all of them.
    pub(super) fn through(times: &KeyTimes, from: &Matrix3, to: &[Matrix3]) -> RotationPath {
        if to.len() == 2 {
            return RotationPath::Fraction(FrameMotion::between(from, &to[1]));
        }
        let mut vectors: Vec<Vec<f64>> = Vec::with_capacity(to.len());
        for key in to {
            let (axis, angle) = FrameMotion::between(from, key).axis_angle();
            // (angle + 2πk)·axis is the same rotation for every k: the one
            // nearest the previous key's vector keeps the curve from
            // turning the long way round.
            let previous: Vec3 = vectors.last().map_or([0.0; 3], |v| [v[0], v[1], v[2]]);
            let k = ((dot(axis, previous) - angle) / TAU).round();
            vectors.push(scale(axis, angle + TAU * k).to_vec());
        }
        RotationPath::Spline(ScalarPath::through(times, &vectors, Scale::Linear))
    }

    /// The rotation at t as its unit axis and angle.
    pub(super) fn at(&self, t: f64) -> (Vec3, f64) {
        match self {
            RotationPath::Fraction(motion) => {
                let (axis, angle) = motion.axis_angle();
                (axis, t * angle)
            }
            RotationPath::Spline(path) => {
                let at = path.at(t);
                let vector = [at.value(0), at.value(1), at.value(2)];
                let angle = norm(vector);
                if angle > 0.0 {
                    (scale(vector, 1.0 / angle), angle)
                } else {
                    ([0.0, 0.0, 1.0], angle)
                }
            }
        }
    }
}

/// Where every in-between's volume centroid is put: the lerp of a pair's,
/// the spline of the keys' volume centroids through more keys.
pub(super) enum KeyCentroid {
    Lerp(LerpedCentroid),
    Spline { path: ScalarPath, fan: FanTriangles },
}

impl KeyCentroid {
    pub(super) fn new(sequence: &MorphSequence) -> KeyCentroid {
        let keys = sequence.keys();
        if keys.len() == 2 {
            let pair = MorphPair {
                a: keys[0].clone(),
                b: keys[1].clone(),
            };
            return KeyCentroid::Lerp(LerpedCentroid::new(&pair));
        }
        let centroids = sequence.per_key(|k| k.centroid().to_vec());
        KeyCentroid::Spline {
            path: ScalarPath::through(sequence.times(), &centroids, Scale::Linear),
            fan: FanTriangles::new(sequence.connectivity()),
        }
    }

    /// The path's centroid at t.
    pub(super) fn at(&self, t: f64) -> Vec3 {
        match self {
            KeyCentroid::Lerp(lerp) => crate::geometry::vector::lerp(lerp.a, lerp.b, t),
            KeyCentroid::Spline { path, .. } => {
                let at = path.at(t);
                [at.value(0), at.value(1), at.value(2)]
            }
        }
    }

    /// Translates `positions` so that their volume centroid is the path's.
    pub(super) fn place(&self, t: f64, positions: &mut [Vec3]) {
        match self {
            KeyCentroid::Lerp(lerp) => lerp.place(t, positions),
            KeyCentroid::Spline { fan, .. } => move_centroid_to(fan, self.at(t), positions),
        }
    }
}
