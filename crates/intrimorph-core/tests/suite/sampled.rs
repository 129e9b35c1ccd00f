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
    MorphPair::new(Arc::new(a), Arc::new(b)).expect("one connectivity")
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
    let size = diagonal(pair.a.positions());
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
    let size = diagonal(pair.a.positions());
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
