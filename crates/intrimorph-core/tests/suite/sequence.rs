//! Keyframe sequences (issue 24): the thesis's criteria through many keys
//! (all keys equal → constant, a rigid motion of every key moves every
//! frame), exact keys, a two-key sequence equal to the pair's morph bit for
//! bit, and a velocity that is continuous at the interior keys where two
//! separate pair morphs jump.
use crate::common::*;
use intrimorph_core::interpolate::{
    plan_sequence, plan_with, PlanOptions, TwoPhaseForm, VolumeTarget,
};
use intrimorph_core::parameters::MorphSequence;
use intrimorph_core::{Interpolator, Mesh, Method, MorphPair, Vec3};
use proptest::prelude::*;
use std::sync::Arc;

const RINGS: usize = 4;
const SEGMENTS: usize = 6;
/// Distances that rounding may leave, over the shape's diagonal.
const ROUNDING: f64 = 1e-9;

fn options() -> Vec<(Method, PlanOptions)> {
    vec![
        (Method::Intrinsic, PlanOptions::default()),
        (
            Method::Intrinsic,
            PlanOptions {
                volume: VolumeTarget::Unconstrained,
                ..PlanOptions::default()
            },
        ),
        (
            Method::Intrinsic,
            PlanOptions {
                refine: 3,
                ..PlanOptions::default()
            },
        ),
        (Method::Linear, PlanOptions::default()),
        (Method::TwoPhase, PlanOptions::default()),
        (Method::TwoPhaseFrames, PlanOptions::default()),
        (Method::FagEdi, PlanOptions::default()),
        (
            Method::FagEdi,
            PlanOptions {
                normals: TwoPhaseForm::Thesis,
                ..PlanOptions::default()
            },
        ),
        (Method::FagEgi, PlanOptions::default()),
        (Method::DgBlend, PlanOptions::default()),
    ]
}

/// Every method is asked for the properties.
#[test]
fn every_method_is_asked() {
    for method in Method::ALL {
        assert!(options().iter().any(|(m, _)| m == method), "{method}");
    }
}

/// What rounding may leave of a method's frames, over the shape's diagonal:
/// `fag-egi`'s Gauss–Newton stops where it settles, which a moved input may
/// reach one step apart (as for pairs).
fn rounding(method: Method) -> f64 {
    match method {
        Method::FagEgi => 1e-6,
        _ => ROUNDING,
    }
}

fn sequence(keys: &[Mesh], times: Option<Vec<f64>>) -> MorphSequence {
    let keys = keys.iter().map(|k| Arc::new(k.clone())).collect();
    MorphSequence::new(keys, times).expect("keys of one connectivity")
}

fn planned(method: Method, options: PlanOptions, keys: &MorphSequence) -> Box<dyn Interpolator> {
    plan_sequence(method, keys, options).expect("the method morphs sequences")
}

fn evaluate(plan: &dyn Interpolator, t: f64) -> Vec<Vec3> {
    let mut out = vec![[f64::NAN; 3]; plan.connectivity().vertex_count()];
    plan.evaluate_into(t, &mut out);
    out
}

/// Three or four keys: star spheres, each turned by its own motion.
fn keys() -> impl Strategy<Value = Vec<Mesh>> {
    prop::collection::vec((radii(), motion()), 3..=4).prop_map(|keys| {
        keys.iter()
            .map(|(r, m)| m.moved(&star_sphere(RINGS, SEGMENTS, r)))
            .collect()
    })
}

/// Uneven key times for `count` keys.
fn uneven(count: usize) -> Vec<f64> {
    let mut times: Vec<f64> = (0..count)
        .map(|j| (j as f64 / (count - 1) as f64).powf(1.3))
        .collect();
    times[count - 1] = 1.0;
    times
}

fn time() -> impl Strategy<Value = f64> {
    prop_oneof![0.001f64..0.999, Just(0.5), Just(0.25)]
}

proptest! {
    #![proptest_config(seeded(12))]

    #[test]
    fn every_key_is_met_bit_for_bit(keys in keys(), even in any::<bool>()) {
        let times = (!even).then(|| uneven(keys.len()));
        let sequence = sequence(&keys, times);
        for (method, options) in options() {
            let plan = planned(method, options, &sequence);
            for (key, &t) in keys.iter().zip(sequence.times().as_slice()) {
                prop_assert!(bitwise_equal(&evaluate(&*plan, t), key.positions()), "{method} at {t}");
            }
        }
    }

    #[test]
    fn equal_keys_give_that_key_at_every_t(radii in radii(), motion in motion(), t in time()) {
        let key = motion.moved(&star_sphere(RINGS, SEGMENTS, &radii));
        let size = diagonal(key.positions());
        let sequence = sequence(&[key.clone(), key.clone(), key.clone(), key.clone()], Some(uneven(4)));
        for (method, options) in options() {
            let off = largest_distance(&evaluate(&*planned(method, options, &sequence), t), key.positions());
            prop_assert!(off <= rounding(method) * size, "{method} {options:?} at {t}: {off}");
        }
    }

    #[test]
    fn a_rigid_motion_of_every_key_moves_every_frame(keys in keys(), motion in motion(), t in time()) {
        let size = diagonal(keys[0].positions());
        let moved: Vec<Mesh> = keys.iter().map(|k| motion.moved(k)).collect();
        let (original, moved) = (sequence(&keys, None), sequence(&moved, None));
        for (method, options) in options() {
            let expected = motion.apply_all(&evaluate(&*planned(method, options, &original), t));
            let got = evaluate(&*planned(method, options, &moved), t);
            let off = largest_distance(&got, &expected);
            prop_assert!(off <= rounding(method) * size, "{method} {options:?} at {t}: {off}");
        }
    }

    /// The sequence's code path with two keys is the pair's morph.
    #[test]
    fn two_keys_are_the_pair_bit_for_bit(a in radii(), b in radii(), motion in motion(), t in time()) {
        let a = star_sphere(RINGS, SEGMENTS, &a);
        let b = motion.moved(&star_sphere(RINGS, SEGMENTS, &b));
        let pair = MorphPair::new(Arc::new(a.clone()), Arc::new(b.clone())).expect("one connectivity");
        let keys = sequence(&[a, b], Some(vec![0.0, 1.0]));
        for (method, options) in options() {
            let pair_plan = plan_with(method, &pair, options).expect("a plan");
            let frame = evaluate(&*planned(method, options, &keys), t);
            prop_assert!(bitwise_equal(&frame, &evaluate(&*pair_plan, t)), "{method} {options:?} at {t}");
        }
    }
}

/// A tube (a sphere stretched along z) whose cross-sections turn about the
/// y axis in proportion to their height, by `bend` radians from bottom to
/// top, and about z by half of it: real bending of its dihedral angles.
fn bent_tube(bend: f64) -> Mesh {
    let sphere = star_sphere(14, 10, &[1.0]);
    let positions = sphere
        .positions()
        .iter()
        .map(|p| {
            let z = 3.0 * p[2];
            let angle = bend * (z + 3.0) / 6.0;
            let (s, c) = angle.sin_cos();
            // About the y axis through the tube's bottom (0, 0, −3).
            let (x, zz) = (c * p[0] + s * (z + 3.0), -s * p[0] + c * (z + 3.0) - 3.0);
            let (s2, c2) = (0.5 * angle).sin_cos();
            [c2 * x - s2 * p[1], s2 * x + c2 * p[1], zz]
        })
        .collect();
    Mesh::with_connectivity(sphere.connectivity().clone(), positions).expect("a valid tube")
}

/// `|v⁺ − v⁻| / |v|` at a key from the positions a step `h` of t before
/// it, at it and after it (one-sided differences; |v| the mean speed).
fn velocity_jump(left: &[Vec3], key: &[Vec3], right: &[Vec3], h: f64) -> f64 {
    let (mut jump, mut speed) = (0.0, 0.0);
    for k in 0..key.len() {
        for i in 0..3 {
            let v_minus = (key[k][i] - left[k][i]) / h;
            let v_plus = (right[k][i] - key[k][i]) / h;
            jump += (v_plus - v_minus).powi(2);
            speed += (0.5 * (v_plus + v_minus)).powi(2);
        }
    }
    (jump / speed).sqrt()
}

/// At every interior key the spline's velocity is continuous (its jump is
/// the finite differences' error), while two separate pair morphs jump by
/// the change of the keys' rate of bending; the sequence's jump is far below
/// half of theirs.
#[test]
fn the_velocity_is_continuous_at_interior_keys() {
    let bends = [0.0, 0.5, 1.4, 1.7];
    let keys: Vec<Mesh> = bends.iter().map(|&b| bent_tube(b)).collect();
    let all = sequence(&keys, None);
    let times = all.times().as_slice().to_vec();
    for options in [
        PlanOptions::default(),
        PlanOptions {
            volume: VolumeTarget::Unconstrained,
            ..PlanOptions::default()
        },
    ] {
        let plan = planned(Method::Intrinsic, options, &all);
        let pairs: Vec<Box<dyn Interpolator>> = keys
            .windows(2)
            .map(|w| {
                let pair =
                    MorphPair::new(Arc::new(w[0].clone()), Arc::new(w[1].clone())).expect("a pair");
                plan_with(Method::Intrinsic, &pair, options).expect("a plan")
            })
            .collect();
        for j in 1..keys.len() - 1 {
            let t = times[j];
            let h = 1e-4;
            let key = keys[j].positions();
            let spline = velocity_jump(&evaluate(&*plan, t - h), key, &evaluate(&*plan, t + h), h);
            // A pair's local time runs 1 / (t_{j+1} − t_j) as fast as the
            // sequence's.
            let (before, after) = (times[j] - times[j - 1], times[j + 1] - times[j]);
            let left = evaluate(&*pairs[j - 1], 1.0 - h / before);
            let right = evaluate(&*pairs[j], h / after);
            let separate = velocity_jump(&left, key, &right, h);
            println!("key {j}: sequence {spline:.2e}, separate pairs {separate:.3}");
            assert!(
                separate > 0.1,
                "key {j}: the pairs' jump {separate} should be real"
            );
            assert!(
                spline < 0.01,
                "key {j}: the sequence's jump {spline} ({options:?})"
            );
            assert!(
                spline <= 0.5 * separate,
                "key {j}: {spline} against {separate}"
            );
        }
    }
}
