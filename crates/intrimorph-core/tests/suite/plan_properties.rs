//! The thesis's criteria as properties over random inputs, for the plans
//! built on the intrinsic parameters (`intrinsic`, with and without
//! refinement and volume correction, and `dg-blend`) and for the plans under
//! a general correspondence: the ends are the inputs bit for bit, A → A gives
//! A at every t, and a rigid motion of both ends moves every in-between by
//! the same motion.

use crate::common::*;
use intrimorph_core::correspondence::{Correspondence, Side, SurfacePoint};
use intrimorph_core::interpolate::{plan_general, plan_with, PlanOptions, Sampling, VolumeTarget};
use intrimorph_core::metrics::{MeasureOptions, MetricsPlan};
use intrimorph_core::{Interpolator, Mesh, Method, MorphPair, Vec3, VertexId};
use proptest::prelude::*;
use std::sync::Arc;

const RINGS: usize = 4;
const SEGMENTS: usize = 6;
/// Distances that rounding may leave, over the shape's diagonal.
const ROUNDING: f64 = 1e-9;

/// The plans of one connectivity that the properties are asked of.
fn options() -> Vec<(Method, PlanOptions)> {
    let volume_free = PlanOptions {
        volume: VolumeTarget::Unconstrained,
        ..PlanOptions::default()
    };
    let refined = PlanOptions {
        refine: 3,
        ..PlanOptions::default()
    };
    // Sampled where the estimate allows (A → A and rigid pairs always are).
    let sampled = PlanOptions {
        sampling: Sampling::Always,
        ..PlanOptions::default()
    };
    vec![
        (Method::Intrinsic, PlanOptions::default()),
        (Method::Intrinsic, sampled),
        (Method::Intrinsic, volume_free),
        (Method::Intrinsic, refined),
        (Method::DgBlend, PlanOptions::default()),
    ]
}

fn evaluate(plan: &dyn Interpolator, t: f64) -> Vec<Vec3> {
    let mut out = vec![[f64::NAN; 3]; plan.connectivity().vertex_count()];
    plan.evaluate_into(t, &mut out);
    out
}

fn planned(method: Method, options: PlanOptions, a: &Mesh, b: &Mesh) -> Box<dyn Interpolator> {
    let pair = MorphPair::new(Arc::new(a.clone()), Arc::new(b.clone())).expect("one connectivity");
    plan_with(method, &pair, options).expect("the method applies to star-shaped triangle meshes")
}

/// Interior times, and a few that are special to a lerp.
fn time() -> impl Strategy<Value = f64> {
    prop_oneof![0.001f64..0.999, Just(0.5), Just(0.25)]
}

proptest! {
    #![proptest_config(seeded(24))]

    #[test]
    fn the_ends_are_the_inputs_bit_for_bit(a in radii(), b in radii(), motion in motion()) {
        let a = star_sphere(RINGS, SEGMENTS, &a);
        let b = motion.moved(&star_sphere(RINGS, SEGMENTS, &b));
        for (method, options) in options() {
            let plan = planned(method, options, &a, &b);
            prop_assert!(bitwise_equal(&evaluate(&*plan, 0.0), a.positions()), "{method} at 0");
            prop_assert!(bitwise_equal(&evaluate(&*plan, 1.0), b.positions()), "{method} at 1");
        }
    }

    #[test]
    fn a_to_a_gives_a(a in radii(), motion in motion(), t in time()) {
        let a = motion.moved(&star_sphere(RINGS, SEGMENTS, &a));
        let size = diagonal(a.positions());
        for (method, options) in options() {
            let plan = planned(method, options, &a, &a);
            let off = largest_distance(&evaluate(&*plan, t), a.positions());
            prop_assert!(off <= ROUNDING * size, "{method} {options:?} at {t}: {off}");
        }
    }

    #[test]
    fn a_rigid_motion_of_both_ends_moves_every_in_between(
        a in radii(),
        b in radii(),
        relative in motion(),
        motion in motion(),
        t in time(),
    ) {
        let a = star_sphere(RINGS, SEGMENTS, &a);
        let b = relative.moved(&star_sphere(RINGS, SEGMENTS, &b));
        let (moved_a, moved_b) = (motion.moved(&a), motion.moved(&b));
        let size = diagonal(a.positions());
        for (method, options) in options() {
            let expected = motion.apply_all(&evaluate(&*planned(method, options, &a, &b), t));
            let got = evaluate(&*planned(method, options, &moved_a, &moved_b), t);
            let off = largest_distance(&got, &expected);
            prop_assert!(off <= ROUNDING * size, "{method} {options:?} at {t}: {off}");
        }
    }

    /// B a rigid motion of A: every parameter is constant, so every
    /// in-between is A moved (its edge lengths, bends and corner angles A's).
    #[test]
    fn a_rigid_pair_morphs_rigidly(a in radii(), motion in motion(), t in time()) {
        let a = star_sphere(RINGS, SEGMENTS, &a);
        let b = motion.moved(&a);
        let pair = MorphPair::new(Arc::new(a.clone()), Arc::new(b.clone())).expect("one connectivity");
        let metrics = MetricsPlan::new(&pair);
        for (method, options) in options() {
            let frame = evaluate(&*planned(method, options, &a, &b), t);
            let measured = metrics.measure(t, &frame, MeasureOptions::default());
            prop_assert!(measured.max_edge_error <= ROUNDING, "{method} {options:?} at {t}: {measured:?}");
            prop_assert!(measured.max_dihedral_error <= ROUNDING, "{method} {options:?} at {t}: {measured:?}");
            prop_assert!(measured.max_interior_angle_error <= ROUNDING, "{method} {options:?} at {t}: {measured:?}");
        }
    }

    /// B is A scaled by s about the origin: dg-blend's stretch is s I and
    /// intrinsic's lengths are s times A's with the same angles, so M(t) is A
    /// scaled by 1 − t + t s (with the volume free; the volume's lerp instead
    /// is met within its band of 1.25 %).
    #[test]
    fn a_scaled_pair_morphs_by_scaling(a in radii(), s in 0.3f64..3.0, t in time()) {
        let a = star_sphere(RINGS, SEGMENTS, &a);
        let scaled = a.positions().iter().map(|p| p.map(|x| s * x)).collect();
        let b = Mesh::with_connectivity(a.connectivity().clone(), scaled).expect("a scaled mesh");
        let factor = 1.0 - t + t * s;
        let expected: Vec<Vec3> = a.positions().iter().map(|p| p.map(|x| factor * x)).collect();
        let volume_free = PlanOptions { volume: VolumeTarget::Unconstrained, ..PlanOptions::default() };
        for (method, options) in [(Method::DgBlend, PlanOptions::default()), (Method::Intrinsic, volume_free)] {
            let off = largest_distance(&evaluate(&*planned(method, options, &a, &b), t), &expected);
            prop_assert!(off <= ROUNDING * diagonal(&expected), "{method} at {t}: {off}");
        }
        let pair = MorphPair::new(Arc::new(a.clone()), Arc::new(b.clone())).expect("one connectivity");
        let frame = evaluate(&*planned(Method::Intrinsic, PlanOptions::default(), &a, &b), t);
        let ratio = MetricsPlan::new(&pair).measure(t, &frame, MeasureOptions::default()).volume_ratio();
        prop_assert!((ratio - 1.0).abs() <= 0.0125 + 1e-12, "intrinsic at {t}: volume ratio {ratio}");
    }

    #[test]
    fn general_plans_keep_the_criteria(
        a in prop::collection::vec(prop::array::uniform3(-0.25f64..0.25), 4),
        b in prop::collection::vec(prop::array::uniform3(-0.25f64..0.25), 4),
        along in 0.1f64..0.9,
        motion in motion(),
        t in time(),
    ) {
        let a = jittered_tetrahedron(&a);
        let b = jittered_tetrahedron(&b);
        let (moved_a, moved_b) = (motion.moved(&a), motion.moved(&b));
        let size = diagonal(a.positions());
        for method in [Method::Linear, Method::TwoPhase, Method::TwoPhaseFrames, Method::Intrinsic] {
            let (plan, _) = general(method, &a, &b, along);
            let at_a = split_edge_correspondence(&a, &b, along).positions(Side::A, &a);
            let at_b = split_edge_correspondence(&a, &b, along).positions(Side::B, &b);
            prop_assert!(bitwise_equal(&evaluate(&*plan, 0.0), &at_a), "{method} at 0");
            prop_assert!(bitwise_equal(&evaluate(&*plan, 1.0), &at_b), "{method} at 1");

            let (itself, _) = general(method, &a, &a, along);
            let off = largest_distance(&evaluate(&*itself, t), &at_a);
            prop_assert!(off <= ROUNDING * size, "{method}: A → A at {t} is off by {off}");

            let (moved, _) = general(method, &moved_a, &moved_b, along);
            let expected = motion.apply_all(&evaluate(&*plan, t));
            let off = largest_distance(&evaluate(&*moved, t), &expected);
            prop_assert!(off <= ROUNDING * size, "{method}: moved at {t} is off by {off}");
        }
    }
}

fn jittered_tetrahedron(offsets: &[Vec3]) -> Mesh {
    let positions = tetrahedron_positions()
        .iter()
        .zip(offsets)
        .map(|(p, d)| [p[0] + d[0], p[1] + d[1], p[2] + d[2]])
        .collect();
    build(positions, &TETRAHEDRON_FACES)
}

/// The tetrahedron's super-graph with vertex m4 on edge 0–1 at `along` on
/// both sides, joined to the far corners of both faces on that edge.
fn split_edge_correspondence(a: &Mesh, b: &Mesh, along: f64) -> Correspondence {
    let mut map: Vec<SurfacePoint> = (0..4).map(|v| SurfacePoint::Vertex(VertexId(v))).collect();
    map.push(SurfacePoint::Edge {
        from: VertexId(0),
        to: VertexId(1),
        s: along,
    });
    let (offsets, corners) = csr(&EDGE_SPLIT);
    Correspondence::new(5, &offsets, &corners, map.clone(), map, a, b)
        .expect("a point on an edge is a valid correspondence")
}

fn general(method: Method, a: &Mesh, b: &Mesh, along: f64) -> (Box<dyn Interpolator>, MorphPair) {
    let correspondence = split_edge_correspondence(a, b, along);
    plan_general(method, &correspondence, a, b, PlanOptions::default())
        .expect("the method applies under a triangle super-graph")
}

/// A snapped common mesh's worst case (a mapped embedding crowds crossings
/// together): m4 is one end of edge 0–1 on A and a point 1e-12 from that end
/// along the edge on B, so the faces at the edge from that end to m4
/// collapse on both sides (on B to an area far below the collapsed bound)
/// and that edge is 0 on one side and 1e-12 on the other (a weight 1e24
/// times the others' in the vertex solve, unless it is bounded). Every
/// method under a general correspondence plans it, ends bit for bit and
/// every in-between finite.
#[test]
fn faces_collapsed_on_both_sides_are_planned() {
    let a = jittered_tetrahedron(&[[0.0; 3]; 4]);
    let b = jittered_tetrahedron(&[
        [0.05, 0.0, 0.0],
        [0.0, -0.1, 0.0],
        [0.0; 3],
        [0.0, 0.0, 0.2],
    ]);
    for (end, s) in [(0, 1e-12), (1, 1.0 - 1e-12)] {
        let mut at_a: Vec<SurfacePoint> =
            (0..4).map(|v| SurfacePoint::Vertex(VertexId(v))).collect();
        let mut at_b = at_a.clone();
        at_a.push(SurfacePoint::Vertex(VertexId(end)));
        at_b.push(SurfacePoint::Edge {
            from: VertexId(0),
            to: VertexId(1),
            s,
        });
        let (offsets, corners) = csr(&EDGE_SPLIT);
        let correspondence = Correspondence::new(5, &offsets, &corners, at_a, at_b, &a, &b)
            .expect("a point at a vertex on one side and on an edge on the other");
        let (start, finish) = (
            correspondence.positions(Side::A, &a),
            correspondence.positions(Side::B, &b),
        );
        for method in [
            Method::Linear,
            Method::TwoPhase,
            Method::TwoPhaseFrames,
            Method::Intrinsic,
        ] {
            let (plan, _) = plan_general(method, &correspondence, &a, &b, PlanOptions::default())
                .unwrap_or_else(|e| panic!("{method} at v{end}: {e}"));
            assert!(
                bitwise_equal(&evaluate(&*plan, 0.0), &start),
                "{method} v{end} at 0"
            );
            assert!(
                bitwise_equal(&evaluate(&*plan, 1.0), &finish),
                "{method} v{end} at 1"
            );
            for t in [0.25, 0.5, 0.75] {
                let frame = evaluate(&*plan, t);
                assert!(
                    frame.iter().flatten().all(|x| x.is_finite()),
                    "{method} v{end} at {t}"
                );
            }
        }
    }
}
