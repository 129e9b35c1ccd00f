//! Keyframe sequences (issue 24): poses P0 … Pn of one connectivity at key
//! times, morphed through every key ([`super::plan_sequence`]): what the
//! plans share for them. `intrinsic` reads its parameters from
//! [`crate::parameters::ScalarPath`]s through the keys (C¹ splines), so the
//! same plan serves pairs and sequences; `linear` blends consecutive keys.
//! At a key's time the output is that key, bit for bit, and a two-key
//! sequence is the pair's morph, bit for bit.

use super::{move_centroid_to, LerpedCentroid, MorphPair};
use crate::geometry::vector::Vec3;
use crate::geometry::FanTriangles;
use crate::parameters::{KeyTimes, MorphSequence, ScalarPath, Scale};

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

    /// Translates `positions` so that their volume centroid is the path's.
    pub(super) fn place(&self, t: f64, positions: &mut [Vec3]) {
        match self {
            KeyCentroid::Lerp(lerp) => lerp.place(t, positions),
            KeyCentroid::Spline { path, fan } => {
                let at = path.at(t);
                move_centroid_to(fan, [at.value(0), at.value(1), at.value(2)], positions);
            }
        }
    }
}
