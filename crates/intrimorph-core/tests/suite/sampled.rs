//! `intrinsic`'s sampled frames (issue 26, docs/large-meshes.md "Sampled frames"):
//! where the plan keeps its samples, every frame is within the plan's own
//! estimate of the reconstructed frame, the ends are the keys, the volume is
//! held as a reconstructed frame holds it, and a rigid motion of both keys
//! moves every frame; where the estimate is too large, every frame is the
//! reconstruction's, bit for bit.

use crate::common::*;
use intrimorph_core::interpolate::{
    plan_with, PlanOptions, Sampling, SAMPLE_INTERVALS, SAMPLING_TOLERANCE,
};
use intrimorph_core::metrics::{MeasureOptions, MetricsPlan};
use intrimorph_core::{Interpolator, Mesh, Method, MorphPair, Vec3};
use std::sync::Arc;

/// The icosphere of `level` subdivisions, stretched, and its copy twisted
/// about z by `twist` radians from bottom to top (as `bench_interpolators.py`
/// twists its meshes).
fn twisted_pair(level: usize, twist: f64) -> MorphPair {
    let (points, triangles) = icosphere(level);
    let (a, b) = twisted(points, &triangles, twist);
    MorphPair::new(Arc::new(a), Arc::new(b)).expect("one connectivity")
}

/// The icosphere `points` stretched, and its copy twisted as [`twisted_pair`]
/// twists it.
fn twisted(points: Vec<Vec3>, triangles: &[[u32; 3]], twist: f64) -> (Mesh, Mesh) {
    let (offsets, indices): (Vec<i64>, Vec<i64>) = {
        let offsets = (0..=triangles.len() as i64).map(|k| 3 * k).collect();
        let indices = triangles.iter().flatten().map(|&v| v as i64).collect();
        (offsets, indices)
    };
    let stretched: Vec<Vec3> = points
        .iter()
        .map(|p| [p[0], 0.8 * p[1], 1.3 * p[2]])
        .collect();
    let (a, _) = Mesh::from_csr(stretched.clone(), &offsets, &indices).expect("an icosphere");
    let turned = stretched
        .iter()
        .map(|p| {
            let angle = twist * (p[2] + 1.3) / 2.6;
            let (sin, cos) = angle.sin_cos();
            [p[0] * cos - p[1] * sin, p[0] * sin + p[1] * cos, 1.2 * p[2]]
        })
        .collect();
    let b = Mesh::with_connectivity(a.connectivity().clone(), turned).expect("a twisted icosphere");
    (a, b)
}

/// The plan's measure of the keys' size: twice a key's vertex's largest
/// distance from the key's mean, the larger over both keys.
fn size(pair: &MorphPair) -> f64 {
    let of = |x: &[Vec3]| {
        let n = x.len() as f64;
        let mean: Vec3 = std::array::from_fn(|d| x.iter().map(|p| p[d]).sum::<f64>() / n);
        let far = x
            .iter()
            .map(|p| (0..3).map(|d| (p[d] - mean[d]).powi(2)).sum::<f64>());
        2.0 * far.fold(0.0, f64::max).sqrt()
    };
    of(pair.a.positions()).max(of(pair.b.positions()))
}

fn planned(pair: &MorphPair, sampling: Sampling) -> Box<dyn Interpolator> {
    let options = PlanOptions {
        sampling,
        ..PlanOptions::default()
    };
    plan_with(Method::Intrinsic, pair, options).expect("intrinsic applies")
}

fn evaluate(plan: &dyn Interpolator, t: f64) -> Vec<Vec3> {
    let mut out = vec![[f64::NAN; 3]; plan.connectivity().vertex_count()];
    plan.evaluate_into(t, &mut out);
    out
}

/// Times between the samples, at them, and near the ends.
const TIMES: [f64; 9] = [0.01, 0.0625, 0.2, 0.25, 0.4375, 0.5, 0.77, 0.9375, 0.995];

#[test]
fn sampled_frames_stay_within_the_estimate_of_the_reconstruction() {
    let pair = twisted_pair(4, 1.2);
    let sampled = planned(&pair, Sampling::Always);
    let reconstructed = planned(&pair, Sampling::Never);
    let frames = sampled.sampled_frames().expect("a gentle twist is sampled");
    assert_eq!(frames.intervals, SAMPLE_INTERVALS);
    let deviation = frames.deviation;
    assert!(deviation <= SAMPLING_TOLERANCE);
    assert_eq!(reconstructed.sampled_frames(), None);
    let size = size(&pair);
    let mut largest: f64 = 0.0;
    for t in TIMES {
        let off = largest_distance(&evaluate(&*sampled, t), &evaluate(&*reconstructed, t));
        largest = largest.max(off / size);
    }
    assert!(
        largest <= deviation,
        "{largest} beyond the estimate {deviation}"
    );
    // Not the reconstruction itself: the frames are the samples' cubics.
    assert!(largest > 0.0);
    assert!(bitwise_equal(&evaluate(&*sampled, 0.0), pair.a.positions()));
    assert!(bitwise_equal(&evaluate(&*sampled, 1.0), pair.b.positions()));
}

#[test]
fn samples_too_far_apart_are_refined_once() {
    // Two radians of twist: six intervals miss the tolerance, twelve meet it.
    let pair = twisted_pair(3, 2.0);
    let sampled = planned(&pair, Sampling::Always);
    let frames = sampled.sampled_frames().expect("refined samples are kept");
    assert_eq!(frames.intervals, 2 * SAMPLE_INTERVALS);
    let reconstructed = planned(&pair, Sampling::Never);
    let size = size(&pair);
    for t in TIMES {
        let off = largest_distance(&evaluate(&*sampled, t), &evaluate(&*reconstructed, t));
        assert!(off / size <= frames.deviation, "t = {t}: {off}");
    }
}

#[test]
fn sampled_frames_hold_the_volume_as_reconstructed_ones_do() {
    let pair = twisted_pair(4, 1.2);
    let sampled = planned(&pair, Sampling::Always);
    assert!(sampled.sampled_frames().is_some());
    let metrics = MetricsPlan::new(&pair);
    let mut workspace = sampled.workspace();
    let mut out = vec![[0.0; 3]; pair.a.vertex_count()];
    for t in TIMES {
        sampled.evaluate_with(t, &mut workspace, &mut out);
        let ratio = metrics
            .measure(t, &out, MeasureOptions::default())
            .volume_ratio();
        assert!(
            (ratio - 1.0).abs() <= 0.0125 + 1e-12,
            "t = {t}: volume ratio {ratio}"
        );
        let target = 1.05 * ((1.0 - t) * pair.a.volume() + t * pair.b.volume());
        sampled.evaluate_to_volume(t, target, &mut workspace, &mut out);
        let volume = Mesh::with_connectivity(pair.a.connectivity().clone(), out.clone())
            .expect("a frame")
            .volume();
        assert!(
            (volume / target - 1.0).abs() <= 1e-9,
            "t = {t}: {volume} for {target}"
        );
    }
}

#[test]
fn a_rigid_motion_of_both_keys_moves_every_sampled_frame() {
    let pair = twisted_pair(3, 1.0);
    let motion = RigidMotion::from_quaternion([0.3, -0.5, 0.7, 0.2], [2.0, -1.0, 0.5]);
    let moved = MorphPair::new(
        Arc::new(motion.moved(&pair.a)),
        Arc::new(motion.moved(&pair.b)),
    )
    .expect("one connectivity");
    let (plan, moved_plan) = (
        planned(&pair, Sampling::Always),
        planned(&moved, Sampling::Always),
    );
    assert!(plan.sampled_frames().is_some() && moved_plan.sampled_frames().is_some());
    let size = diagonal(pair.a.positions());
    for t in TIMES {
        let expected = motion.apply_all(&evaluate(&*plan, t));
        let off = largest_distance(&evaluate(&*moved_plan, t), &expected);
        assert!(off <= 1e-9 * size, "t = {t}: {off}");
    }
}

#[test]
fn a_pair_too_far_apart_for_its_samples_is_reconstructed() {
    // Three turns of the top against the bottom: the cubics through nine
    // samples miss the in-between by far more than the tolerance.
    let pair = twisted_pair(3, 6.0 * std::f64::consts::PI);
    let sampled = planned(&pair, Sampling::Always);
    assert_eq!(sampled.sampled_frames(), None);
    let reconstructed = planned(&pair, Sampling::Never);
    for t in TIMES {
        assert!(bitwise_equal(
            &evaluate(&*sampled, t),
            &evaluate(&*reconstructed, t)
        ));
    }
}

#[test]
fn small_meshes_are_reconstructed_unless_sampling_is_asked_for() {
    let pair = twisted_pair(3, 1.0);
    assert_eq!(planned(&pair, Sampling::Automatic).sampled_frames(), None);
    let refined = PlanOptions {
        sampling: Sampling::Always,
        refine: 2,
        ..PlanOptions::default()
    };
    let plan = plan_with(Method::Intrinsic, &pair, refined).expect("intrinsic applies");
    assert_eq!(
        plan.sampled_frames(),
        None,
        "a refined plan is reconstructed"
    );
}

#[test]
fn the_decision_and_its_estimate_do_not_turn_with_the_keys() {
    let pair = twisted_pair(3, 1.9);
    let frames = planned(&pair, Sampling::Always).sampled_frames();
    let frames = frames.expect("1.9 rad of twist is sampled");
    for q in [
        [0.3, -0.5, 0.7, 0.2],
        [1.0, 2.0, -0.5, 0.1],
        [0.0, 0.0, 1.0, 1.0],
    ] {
        let motion = RigidMotion::from_quaternion(q, [2.0, -1.0, 0.5]);
        let moved = MorphPair::new(
            Arc::new(motion.moved(&pair.a)),
            Arc::new(motion.moved(&pair.b)),
        )
        .expect("one connectivity");
        let turned = planned(&moved, Sampling::Always).sampled_frames();
        let turned = turned.expect("the same decision");
        assert_eq!(turned.intervals, frames.intervals);
        assert!(
            (turned.deviation / frames.deviation - 1.0).abs() <= 1e-9,
            "{turned:?} {frames:?}"
        );
    }
}

#[test]
fn sampled_frames_are_the_same_on_one_thread_and_two() {
    let pair = twisted_pair(4, 1.2);
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a pool");
        pool.install(|| {
            let plan = planned(&pair, Sampling::Always);
            assert!(plan.sampled_frames().is_some());
            TIMES.map(|t| evaluate(&*plan, t))
        })
    };
    let (one, two) = (on(1), on(2));
    for (p, q) in one.iter().zip(&two) {
        assert!(bitwise_equal(p, q));
    }
}

/// A triangle nearly flat in A opens like √t: where the plan keeps its samples
/// for such a pair, no frame near the end is farther from the reconstruction
/// than its estimate.
#[test]
fn a_nearly_flat_triangle_in_a_key_is_checked_near_that_key() {
    let (points, triangles) = icosphere(3);
    let &[_, n1, n2] = triangles
        .iter()
        .find(|f| f[0] == 0)
        .expect("a triangle of vertex 0");
    let toward_edge = |share: f64| {
        let mut x: Vec<Vec3> = points
            .iter()
            .map(|p| [p[0], 0.8 * p[1], 1.3 * p[2]])
            .collect();
        let middle: Vec3 = std::array::from_fn(|d| 0.5 * (x[n1 as usize][d] + x[n2 as usize][d]));
        x[0] = std::array::from_fn(|d| (1.0 - share) * x[0][d] + share * middle[d]);
        x
    };
    let near_key: Vec<f64> = (1..=40).map(|k| k as f64 * 0.001).collect();
    let mut kept = 0;
    for flat_in_b in [0.003, 0.01, 0.03, 0.3] {
        let (a, _) = twisted(toward_edge(1.0 - 1e-7), &triangles, 0.0);
        let b = Mesh::with_connectivity(a.connectivity().clone(), toward_edge(1.0 - flat_in_b))
            .expect("a mesh");
        let pair = MorphPair::new(Arc::new(a), Arc::new(b)).expect("one connectivity");
        let sampled = planned(&pair, Sampling::Always);
        let Some(frames) = sampled.sampled_frames() else {
            continue;
        };
        kept += 1;
        let reconstructed = planned(&pair, Sampling::Never);
        let size = size(&pair);
        for &t in &near_key {
            let off = largest_distance(&evaluate(&*sampled, t), &evaluate(&*reconstructed, t));
            assert!(
                off / size <= frames.deviation,
                "B {flat_in_b}, t = {t}: {off} for {frames:?}"
            );
        }
    }
    assert!(kept > 0, "some of these pairs are sampled");
}

#[test]
fn sampled_frames_hold_the_volume_at_any_scale() {
    let (points, triangles) = icosphere(3);
    let (a, b) = twisted(points, &triangles, 1.0);
    for scale in [1e-11, 1e11] {
        let scaled = |mesh: &Mesh, by: f64| {
            let x = mesh.positions().iter().map(|p| p.map(|x| by * x)).collect();
            Mesh::with_connectivity(a.connectivity().clone(), x).expect("a mesh")
        };
        // B three times larger: the volume's step is large.
        let (a, b) = (scaled(&a, scale), scaled(&b, 3.0 * scale));
        let pair = MorphPair::new(Arc::new(a), Arc::new(b)).expect("one connectivity");
        let sampled = planned(&pair, Sampling::Always);
        assert!(sampled.sampled_frames().is_some(), "at scale {scale}");
        let metrics = MetricsPlan::new(&pair);
        for t in TIMES {
            let ratio = metrics
                .measure(t, &evaluate(&*sampled, t), MeasureOptions::default())
                .volume_ratio();
            assert!(
                (ratio - 1.0).abs() <= 0.0125 + 1e-9,
                "scale {scale}, t = {t}: {ratio}"
            );
        }
    }
}
