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
use std::sync::Arc;

/// The keys' own positions, written at their times (shared with the
/// orientation, which reads key 0's).
pub(super) struct KeyPositions {
    times: KeyTimes,
    positions: Vec<Arc<[Vec3]>>,
}

impl KeyPositions {
    pub(super) fn new(sequence: &MorphSequence) -> KeyPositions {
        KeyPositions {
            times: sequence.times().clone(),
            positions: sequence
                .keys()
                .iter()
                .map(|k| Arc::from(k.positions()))
                .collect(),
        }
    }

    /// The key times.
    pub(super) fn times(&self) -> &KeyTimes {
        &self.times
    }

    /// Every key's positions.
    pub(super) fn keys(&self) -> &[Arc<[Vec3]>] {
        &self.positions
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

/// What the one wrapper of every plan built on keys does around its
/// evaluation (the `Interpolator` of every [`super::Plan`]): at a key's time
/// the key itself instead, else the evaluated shape with its volume centroid
/// put on the keys' path.
pub struct KeyPlacement {
    pub(super) positions: KeyPositions,
    pub(super) centroid: KeyCentroid,
}

impl KeyPlacement {
    pub(super) fn new(sequence: &MorphSequence) -> KeyPlacement {
        KeyPlacement {
            positions: KeyPositions::new(sequence),
            centroid: KeyCentroid::new(sequence),
        }
    }

    /// Whether t is exactly a key's time.
    pub(super) fn is_key(&self, t: f64) -> bool {
        self.positions.is_key(t)
    }

    /// The key at its time, else `evaluate`'s shape placed.
    pub(super) fn around(&self, t: f64, out: &mut [Vec3], evaluate: impl FnOnce(&mut [Vec3])) {
        if self.positions.copy_key(t, out) {
            return;
        }
        evaluate(out);
        self.centroid.place(t, out);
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
            let previous: Vec3 = vectors.last().map_or([0.0; 3], |v| [v[0], v[1], v[2]]);
            vectors.push(unwrapped_rotation(from, key, previous).to_vec());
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

/// The rotation vector of the motion from `from` to `to` nearest `previous`
/// (the previous key's): (angle + 2πk)·axis is the same rotation for every
/// k, and the nearest keeps a spline of them from turning the long way round.
pub(super) fn unwrapped_rotation(from: &Matrix3, to: &Matrix3, previous: Vec3) -> Vec3 {
    let (axis, angle) = FrameMotion::between(from, to).axis_angle();
    let k = ((dot(axis, previous) - angle) / TAU).round();
    scale(axis, angle + TAU * k)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::rotation::{rotate, IDENTITY};
    use crate::geometry::vector::{norm, sub};

    /// The rotation about `axis` by `angle` as a matrix of columns.
    fn turn(axis: Vec3, angle: f64) -> Matrix3 {
        IDENTITY.map(|e| rotate(axis, angle, e))
    }

    fn apart(m: &Matrix3, axis: Vec3, angle: f64) -> f64 {
        let r = turn(axis, angle);
        (0..3).map(|k| norm(sub(m[k], r[k]))).fold(0.0, f64::max)
    }

    /// A pair's path is the fraction t of its one motion; through more keys
    /// the path meets every key's rotation, taken the short way from the
    /// previous key even where a rotation vector wraps past π.
    #[test]
    fn rotations_meet_every_key() {
        let axis = [0.0, 0.6, 0.8];
        let pair = RotationPath::through(
            &KeyTimes::uniform(2),
            &IDENTITY,
            &[IDENTITY, turn(axis, 1.2)],
        );
        let (a, angle) = pair.at(0.25);
        assert!(norm(sub(a, axis)) < 1e-12 && (angle - 0.3).abs() < 1e-12);
        let angles = [0.0, 1.5, 2.9, 3.5];
        let frames: Vec<Matrix3> = angles.iter().map(|&x| turn(axis, x)).collect();
        let times = KeyTimes::new(vec![0.0, 0.2, 0.7, 1.0]).expect("valid times");
        let path = RotationPath::through(&times, &IDENTITY, &frames);
        for (&t, &angle) in times.as_slice().iter().zip(&angles) {
            let (a, x) = path.at(t);
            assert!(apart(&turn(a, x), axis, angle) < 1e-12, "at {t}");
        }
        // Between 2.9 and 3.5 the unwrapped angle runs on past π.
        let (a, x) = path.at(0.85);
        assert!(dot(a, axis) > 0.999 && x > 2.9 && x < 3.5, "{a:?} {x}");
    }

    /// A pair's scalar is `lerp_scalar` of its ends; more keys' their
    /// spline through each key's value.
    #[test]
    fn key_scalars_follow_the_keys() {
        use crate::mesh::Mesh;
        use std::sync::Arc;
        let (connectivity, sphere) = crate::test_meshes::sphere(4, 6, 0.0);
        let connectivity = Arc::new(connectivity);
        let scaled = |x: f64| {
            let positions = sphere.iter().map(|p| scale(*p, x)).collect();
            Arc::new(Mesh::with_connectivity(connectivity.clone(), positions).expect("valid"))
        };
        let times = [0.0, 0.4, 1.0];
        let keys = vec![scaled(1.0), scaled(2.0), scaled(1.5)];
        let sequence = MorphSequence::new(keys.clone(), Some(times.to_vec())).expect("keys");
        let volume = KeyScalar::new(&sequence, |k| k.volume());
        for (k, &t) in keys.iter().zip(&times) {
            assert_eq!(volume.at(t), k.volume());
        }
        let pair = MorphSequence::new(keys[..2].to_vec(), None).expect("keys");
        let lerped = KeyScalar::new(&pair, |k| k.volume());
        assert_eq!(
            lerped.at(0.3),
            lerp_scalar(keys[0].volume(), keys[1].volume(), 0.3)
        );
    }
}
