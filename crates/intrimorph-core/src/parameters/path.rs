//! The intrinsic parameters as functions of t: the one type every plan built
//! on them reads (docs/design.md §4.7), for a pair and for a keyframe
//! sequence alike.
//!
//! * **Two keys** (a pair): the lerp `a + t·(b − a)`, the thesis's
//!   interpolation (Eqs. 5.6, 6.4), bit for bit as the plans always had it.
//! * **More keys** at times `0 = t_0 < … < t_n = 1`: per scalar a C¹ cubic
//!   Hermite through the keys. Its slope at an interior key is the
//!   derivative there of the parabola through that key and its two
//!   neighbours (the non-uniform three-point derivative, Catmull–Rom's on
//!   uneven knots); at the first and last key the same parabola's slope at
//!   its end (one-sided), so the first and the last segment *are* those
//!   parabolas. Every slope is linear in the keys' values, so the path
//!   commutes with any linear map of them (a rotation of rotation vectors or
//!   centroids, a shift of angles): the criteria's invariances carry over.
//! * **Overshoot.** A C¹ curve through a flat stretch and a steep one must
//!   bulge past its keys (on the cheburashka poses, edges up to 4.9 times
//!   their segment's lerp). For the intrinsic scalars ([`Scale::Limited`],
//!   [`Scale::Logarithmic`]) each slope is limited as Fritsch and Carlson
//!   limit it: 0 where the secants on its two sides differ in sign (the key
//!   is an extremum), and at most 3 times the smaller secant, so that every
//!   segment between monotone keys stays monotone and within its keys. The
//!   limit is not linear in the values, so coordinates (centroids, rotation
//!   vectors: [`Scale::Linear`]) keep the plain slopes, which commute with
//!   rotations; intrinsic scalars are invariant, so limiting them keeps
//!   every invariance.
//! * **Lengths** ([`Scale::Logarithmic`]) are splined in their logarithm: a
//!   uniform scaling of every key scales the path, and a length stays
//!   positive. Their triangles can still break the triangle inequality where
//!   the keys bend a face hard; the face shapes clamp such a triangle's area
//!   at 0 (Kahan's formula) instead of failing. Angles and volumes are
//!   splined as they are.
//!
//! Dihedral angles live on a circle: the keys' values are unwrapped first,
//! each key-to-key change wrapped into (−π, π] and accumulated
//! ([`unwrapped_angles`]), so that a pair's path is its wrapped lerp.

use crate::geometry::angle::angle_difference;

/// Key times: strictly increasing, from exactly 0 to exactly 1.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct KeyTimes(Vec<f64>);

impl KeyTimes {
    /// `times` checked: at least two, finite, strictly increasing, the first
    /// 0 and the last 1.
    pub fn new(times: Vec<f64>) -> Result<KeyTimes, String> {
        if times.len() < 2 {
            return Err(format!(
                "a sequence needs at least 2 key times, got {}",
                times.len()
            ));
        }
        if let Some(j) = times.iter().position(|t| !t.is_finite()) {
            return Err(format!(
                "key time {j} is {}: times must be finite",
                times[j]
            ));
        }
        if times[0] != 0.0 || times[times.len() - 1] != 1.0 {
            return Err(format!(
                "key times must run from 0 to 1, got {} to {}",
                times[0],
                times[times.len() - 1]
            ));
        }
        if let Some(j) = (1..times.len()).find(|&j| times[j] <= times[j - 1]) {
            return Err(format!(
                "key times must be strictly increasing: time {j} ({}) is not after time {} ({})",
                times[j],
                j - 1,
                times[j - 1]
            ));
        }
        Ok(KeyTimes(times))
    }

    /// `j / n` for keys j = 0 … n.
    pub fn uniform(keys: usize) -> KeyTimes {
        let n = keys.max(2) - 1;
        KeyTimes((0..=n).map(|j| j as f64 / n as f64).collect())
    }

    pub fn as_slice(&self) -> &[f64] {
        &self.0
    }

    pub fn len(&self) -> usize {
        self.0.len()
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The key whose time is exactly t, if any.
    pub fn key_at(&self, t: f64) -> Option<usize> {
        self.0.iter().position(|&k| k == t)
    }

    /// The segment `j` (keys j and j + 1) that holds t, and t's place in it,
    /// `s = (t − t_j) / (t_{j+1} − t_j)` (outside [0, 1] only for a t
    /// outside the keys: the end segments extend). For two keys s is t
    /// itself, bit for bit.
    pub fn locate(&self, t: f64) -> (usize, f64) {
        let times = &self.0;
        let j = times[1..times.len() - 1].partition_point(|&k| k <= t);
        (j, (t - times[j]) / (times[j + 1] - times[j]))
    }
}

/// How a scalar is splined between more than two keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// The values themselves with the plain three-point slopes, linear in
    /// the values (coordinates: centroids, rotation vectors).
    Linear,
    /// The values themselves with limited slopes (intrinsic scalars:
    /// angles, volumes).
    Limited,
    /// Their logarithm with limited slopes, for positive quantities
    /// (lengths); a scalar with a key at or below 0 is splined as it is.
    Logarithmic,
}

#[derive(Debug, Clone)]
enum Form {
    /// Two keys: `start + t · change`.
    Lerp { start: Vec<f64>, change: Vec<f64> },
    /// Per key: the values (in the logarithm where `logarithmic`) and the
    /// slopes d/dt.
    Spline {
        values: Vec<Vec<f64>>,
        slopes: Vec<Vec<f64>>,
        logarithmic: Vec<bool>,
    },
}

/// Scalars (one per element: edge, corner, …) along the keys, evaluated at
/// any t. The default holds no scalar.
#[derive(Debug, Clone)]
pub struct ScalarPath {
    times: KeyTimes,
    form: Form,
    /// Per scalar, the total |change| from key to key.
    variation: Vec<f64>,
}

/// A path at one t: the segment and its Hermite weights found once, then
/// any scalar read by [`PathPoint::value`].
#[derive(Debug, Clone, Copy)]
pub struct PathPoint<'a> {
    path: &'a ScalarPath,
    t: f64,
    segment: usize,
    /// Of the values at keys j and j + 1 and of their slopes (the slopes'
    /// weights scaled by the segment's length).
    weights: [f64; 4],
}

impl Default for ScalarPath {
    fn default() -> ScalarPath {
        ScalarPath {
            times: KeyTimes::uniform(2),
            form: Form::Lerp {
                start: Vec::new(),
                change: Vec::new(),
            },
            variation: Vec::new(),
        }
    }
}

impl ScalarPath {
    /// Through the scalars of every key (`keys[j][i]`: scalar i at key j).
    pub fn through(times: &KeyTimes, keys: &[Vec<f64>], scale: Scale) -> ScalarPath {
        assert_eq!(keys.len(), times.len(), "one set of values per key time");
        let count = keys[0].len();
        let variation = (0..count)
            .map(|i| keys.windows(2).map(|w| (w[1][i] - w[0][i]).abs()).sum())
            .collect();
        let form = if keys.len() == 2 {
            Form::Lerp {
                start: keys[0].clone(),
                change: keys[0].iter().zip(&keys[1]).map(|(a, b)| b - a).collect(),
            }
        } else {
            let logarithmic: Vec<bool> = (0..count)
                .map(|i| scale == Scale::Logarithmic && keys.iter().all(|k| k[i] > 0.0))
                .collect();
            let values: Vec<Vec<f64>> = keys
                .iter()
                .map(|k| {
                    k.iter()
                        .zip(&logarithmic)
                        .map(|(&x, &log)| if log { x.ln() } else { x })
                        .collect()
                })
                .collect();
            let slopes = slopes(times.as_slice(), &values, scale != Scale::Linear);
            Form::Spline {
                values,
                slopes,
                logarithmic,
            }
        };
        ScalarPath {
            times: times.clone(),
            form,
            variation,
        }
    }

    /// The dihedral angles of every key, unwrapped ([`unwrapped_angles`]),
    /// as a path: a pair's is `a + t·wrap(b − a)`, its variation the
    /// wrapped changes' total |change|.
    pub fn through_angles(times: &KeyTimes, keys: &[&[f64]]) -> ScalarPath {
        let changes: Vec<Vec<f64>> = keys
            .windows(2)
            .map(|w| {
                w[0].iter()
                    .zip(w[1])
                    .map(|(&x, &y)| angle_difference(x, y))
                    .collect()
            })
            .collect();
        let variation = (0..keys[0].len())
            .map(|i| changes.iter().map(|c| c[i].abs()).sum())
            .collect();
        let mut path = if keys.len() == 2 {
            ScalarPath {
                times: times.clone(),
                form: Form::Lerp {
                    start: keys[0].to_vec(),
                    change: changes[0].clone(),
                },
                variation: Vec::new(),
            }
        } else {
            ScalarPath::through(times, &unwrapped_angles(keys), Scale::Limited)
        };
        path.variation = variation;
        path
    }

    pub fn len(&self) -> usize {
        self.variation.len()
    }

    pub fn is_empty(&self) -> bool {
        self.variation.is_empty()
    }

    pub fn times(&self) -> &KeyTimes {
        &self.times
    }

    /// Per scalar, the total |change| from key to key (a pair's |B − A|).
    pub fn variation(&self) -> &[f64] {
        &self.variation
    }

    /// A pair's path as its start and change per scalar, the value at t being
    /// `start + t · change` (for kernels that take the lerp in vectors);
    /// `None` through more keys.
    #[inline]
    pub fn lerp_parts(&self) -> Option<(&[f64], &[f64])> {
        match &self.form {
            Form::Lerp { start, change } => Some((start, change)),
            Form::Spline { .. } => None,
        }
    }

    /// The path at t, ready to read scalars from.
    pub fn at(&self, t: f64) -> PathPoint<'_> {
        let (segment, s) = self.times.locate(t);
        let weights = match self.form {
            Form::Lerp { .. } => [0.0; 4],
            Form::Spline { .. } => {
                let times = self.times.as_slice();
                let h = times[segment + 1] - times[segment];
                let r = 1.0 - s;
                [
                    (1.0 + 2.0 * s) * r * r,
                    h * s * r * r,
                    s * s * (3.0 - 2.0 * s),
                    -h * s * s * r,
                ]
            }
        };
        PathPoint {
            path: self,
            t,
            segment,
            weights,
        }
    }

    /// Every scalar at t into `out`.
    pub fn evaluate(&self, t: f64, out: &mut [f64]) {
        match &self.form {
            Form::Lerp { start, change } => {
                for ((x, &a), &d) in out.iter_mut().zip(start).zip(change) {
                    *x = a + t * d;
                }
            }
            Form::Spline { .. } => {
                let point = self.at(t);
                for (i, x) in out.iter_mut().enumerate() {
                    *x = point.value(i);
                }
            }
        }
    }
}

impl PathPoint<'_> {
    /// Scalar i at this point's t.
    #[inline]
    pub fn value(&self, i: usize) -> f64 {
        match &self.path.form {
            Form::Lerp { start, change } => start[i] + self.t * change[i],
            Form::Spline {
                values,
                slopes,
                logarithmic,
            } => {
                let j = self.segment;
                let [w0, w1, w2, w3] = self.weights;
                let y = w0 * values[j][i]
                    + w1 * slopes[j][i]
                    + w2 * values[j + 1][i]
                    + w3 * slopes[j + 1][i];
                if logarithmic[i] {
                    y.exp()
                } else {
                    y
                }
            }
        }
    }
}

/// Per key, the slope d/dt of every scalar: at an interior key the
/// derivative of the parabola through it and its neighbours,
/// `(h₁ d₀ + h₀ d₁) / (h₀ + h₁)` with `d` the two secants and `h` the two
/// knot spacings; at an end that parabola's end slope,
/// `((2h₀ + h₁) d₀ − h₀ d₁) / (h₀ + h₁)` (mirrored at the last key); with
/// `limited`, each [`limit`]ed by the secants beside it.
fn slopes(times: &[f64], values: &[Vec<f64>], limited: bool) -> Vec<Vec<f64>> {
    let n = times.len();
    let secant = |j: usize, i: usize| (values[j + 1][i] - values[j][i]) / (times[j + 1] - times[j]);
    let spacing = |j: usize| times[j + 1] - times[j];
    (0..n)
        .map(|k| {
            (0..values[0].len())
                .map(|i| {
                    let (slope, left, right) = if k == 0 {
                        let (h0, h1) = (spacing(0), spacing(1));
                        let (d0, d1) = (secant(0, i), secant(1, i));
                        (((2.0 * h0 + h1) * d0 - h0 * d1) / (h0 + h1), d0, d0)
                    } else if k == n - 1 {
                        let (h0, h1) = (spacing(n - 3), spacing(n - 2));
                        let (d0, d1) = (secant(n - 3, i), secant(n - 2, i));
                        (((2.0 * h1 + h0) * d1 - h1 * d0) / (h0 + h1), d1, d1)
                    } else {
                        let (h0, h1) = (spacing(k - 1), spacing(k));
                        let (d0, d1) = (secant(k - 1, i), secant(k, i));
                        ((h1 * d0 + h0 * d1) / (h0 + h1), d0, d1)
                    };
                    if limited {
                        limit(slope, left, right)
                    } else {
                        slope
                    }
                })
                .collect()
        })
        .collect()
}

/// Fritsch and Carlson's limit of a key's `slope` between the secants `left`
/// and `right` beside it (at an end, both the end segment's): 0 unless both
/// have the slope's sign, else at most 3 times the smaller in magnitude.
fn limit(slope: f64, left: f64, right: f64) -> f64 {
    if !(slope * left > 0.0 && slope * right > 0.0) {
        return 0.0;
    }
    let bound = 3.0 * left.abs().min(right.abs());
    slope.clamp(-bound, bound)
}

/// Angles of every key unwrapped along the keys: key 0's as they are, then
/// each key-to-key change wrapped into (−π, π] and accumulated.
pub fn unwrapped_angles(keys: &[&[f64]]) -> Vec<Vec<f64>> {
    let mut out: Vec<Vec<f64>> = vec![keys[0].to_vec()];
    for j in 1..keys.len() {
        let next = out[j - 1]
            .iter()
            .zip(keys[j - 1].iter().zip(keys[j]))
            .map(|(&u, (&x, &y))| u + angle_difference(x, y))
            .collect();
        out.push(next);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn times(t: &[f64]) -> KeyTimes {
        KeyTimes::new(t.to_vec()).expect("valid times")
    }

    #[test]
    fn key_times_are_checked() {
        for bad in [
            vec![0.0],
            vec![0.0, 0.5],
            vec![0.1, 1.0],
            vec![0.0, 0.5, 0.5, 1.0],
            vec![0.0, f64::NAN, 1.0],
        ] {
            assert!(KeyTimes::new(bad.clone()).is_err(), "{bad:?}");
        }
        assert_eq!(
            KeyTimes::uniform(4).as_slice(),
            &[0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0]
        );
        assert_eq!(times(&[0.0, 0.25, 1.0]).locate(0.25), (1, 0.0));
        assert_eq!(times(&[0.0, 1.0]).locate(0.3), (0, 0.3));
    }

    /// Two keys: today's lerp, bit for bit, and the wrapped dihedral change.
    #[test]
    fn two_keys_are_the_lerp() {
        let (a, b) = (vec![0.3, 1.7, -2.0], vec![0.9, 1.1, 3.0]);
        let path = ScalarPath::through(
            &times(&[0.0, 1.0]),
            &[a.clone(), b.clone()],
            Scale::Logarithmic,
        );
        let mut out = vec![0.0; 3];
        for t in [0.0, 0.1, 0.5, 0.77, 1.0] {
            path.evaluate(t, &mut out);
            for i in 0..3 {
                let lerp = a[i] + t * (b[i] - a[i]);
                assert_eq!(out[i].to_bits(), lerp.to_bits());
                assert_eq!(path.at(t).value(i).to_bits(), lerp.to_bits());
            }
        }
        let angles = unwrapped_angles(&[&[3.0], &[-3.0]]);
        assert_eq!(angles[1][0], 3.0 + angle_difference(3.0, -3.0));
        assert!((angles[1][0] - (2.0 * std::f64::consts::PI - 3.0)).abs() < 1e-12);
    }

    /// The limited slopes keep a segment between monotone keys within them:
    /// a flat stretch then a steep one (where the plain slopes dip below
    /// the flat keys), and an extremum at a key.
    #[test]
    fn limited_slopes_do_not_overshoot() {
        let knots = times(&[0.0, 0.5, 0.6, 1.0]);
        let keys: Vec<Vec<f64>> = [1.0, 1.0, 20.0, 2.0].iter().map(|&x| vec![x]).collect();
        let plain = ScalarPath::through(&knots, &keys, Scale::Linear);
        let dips = (1..50).any(|k| plain.at(k as f64 / 100.0).value(0) < 1.0);
        assert!(dips, "the plain slopes overshoot here");
        for scale in [Scale::Limited, Scale::Logarithmic] {
            let path = ScalarPath::through(&knots, &keys, scale);
            for k in 0..=100 {
                let t = k as f64 / 100.0;
                let (j, _) = knots.locate(t);
                let (lo, hi) = (
                    keys[j][0].min(keys[j + 1][0]),
                    keys[j][0].max(keys[j + 1][0]),
                );
                let x = path.at(t).value(0);
                assert!(
                    x >= lo * (1.0 - 1e-12) && x <= hi * (1.0 + 1e-12),
                    "{scale:?} at {t}: {x}"
                );
            }
        }
    }

    /// Through every key; C¹ at the interior keys; a quadratic in t is
    /// reproduced on uneven knots (the three-point slopes are exact for it).
    #[test]
    fn the_spline_passes_through_the_keys_smoothly() {
        let knots = times(&[0.0, 0.2, 0.65, 1.0]);
        let quadratic = |t: f64| 1.0 - 2.0 * t + 3.0 * t * t;
        let keys: Vec<Vec<f64>> = knots
            .as_slice()
            .iter()
            .map(|&t| vec![quadratic(t), (7.0 * t).sin() + 2.0])
            .collect();
        for scale in [Scale::Linear, Scale::Logarithmic] {
            let path = ScalarPath::through(&knots, &keys, scale);
            for (j, &t) in knots.as_slice().iter().enumerate() {
                let tolerance = if scale == Scale::Linear { 0.0 } else { 4e-15 };
                for (i, &key) in keys[j].iter().enumerate() {
                    assert!((path.at(t).value(i) - key).abs() <= tolerance);
                }
                if j == 0 || j == 3 {
                    continue;
                }
                let h = 1e-6;
                for i in 0..2 {
                    let left = (path.at(t).value(i) - path.at(t - h).value(i)) / h;
                    let right = (path.at(t + h).value(i) - path.at(t).value(i)) / h;
                    assert!(
                        (left - right).abs() < 1e-4,
                        "key {j}: {left} against {right}"
                    );
                }
            }
        }
        let path = ScalarPath::through(&knots, &keys, Scale::Linear);
        for t in [0.05, 0.3, 0.5, 0.9] {
            assert!((path.at(t).value(0) - quadratic(t)).abs() < 1e-12);
        }
        assert_eq!(path.variation()[0], {
            let k: Vec<f64> = keys.iter().map(|k| k[0]).collect();
            (k[1] - k[0]).abs() + (k[2] - k[1]).abs() + (k[3] - k[2]).abs()
        });
    }
}
