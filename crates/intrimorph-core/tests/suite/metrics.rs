//! The in-between measures against a brute-force computation on small
//! triangle meshes: each quantity from the triangles' corners alone, with its
//! own formulas (the volume by the divergence theorem over the triangles, the
//! bend as the angle between the normals signed by which side of one
//! triangle's plane the other's far corner lies, angles by arc cosines).

use crate::common::*;
use intrimorph_core::metrics::{MeasureOptions, MetricsPlan};
use intrimorph_core::{FaceId, Mesh, MorphPair, Vec3};
use proptest::prelude::*;
use std::collections::BTreeMap;
use std::sync::Arc;

fn minus(p: Vec3, q: Vec3) -> Vec3 {
    [p[0] - q[0], p[1] - q[1], p[2] - q[2]]
}
fn dot(p: Vec3, q: Vec3) -> f64 {
    p[0] * q[0] + p[1] * q[1] + p[2] * q[2]
}
fn cross(p: Vec3, q: Vec3) -> Vec3 {
    [
        p[1] * q[2] - p[2] * q[1],
        p[2] * q[0] - p[0] * q[2],
        p[0] * q[1] - p[1] * q[0],
    ]
}
fn length(p: Vec3) -> f64 {
    dot(p, p).sqrt()
}
fn angle_between(p: Vec3, q: Vec3) -> f64 {
    (dot(p, q) / (length(p) * length(q)))
        .clamp(-1.0, 1.0)
        .acos()
}

/// A triangle mesh's quantities, computed from its corner lists alone.
struct BruteForce {
    volume: f64,
    area: f64,
    /// Per undirected edge (smaller vertex first): length and bend.
    edges: BTreeMap<(u32, u32), (f64, f64)>,
    /// Per face corner (face, corner): the interior angle.
    corners: BTreeMap<(usize, usize), f64>,
}

fn brute_force(mesh: &Mesh, positions: &[Vec3]) -> BruteForce {
    let c = mesh.connectivity();
    let triangles: Vec<[u32; 3]> = (0..c.face_count())
        .map(|f| {
            let v = c.face_vertices(FaceId::new(f));
            assert_eq!(v.len(), 3, "the brute force takes triangles");
            [v[0], v[1], v[2]]
        })
        .collect();
    let x = |v: u32| positions[v as usize];
    let (mut volume, mut area) = (0.0, 0.0);
    let mut sides: BTreeMap<(u32, u32), Vec<(usize, u32)>> = BTreeMap::new();
    let mut corners = BTreeMap::new();
    for (f, &[p, q, r]) in triangles.iter().enumerate() {
        volume += dot(x(p), cross(x(q), x(r))) / 6.0;
        area += length(cross(minus(x(q), x(p)), minus(x(r), x(p)))) / 2.0;
        let corner = [p, q, r];
        for k in 0..3 {
            let (here, next, previous) = (corner[k], corner[(k + 1) % 3], corner[(k + 2) % 3]);
            corners.insert(
                (f, k),
                angle_between(minus(x(next), x(here)), minus(x(previous), x(here))),
            );
            sides
                .entry((here.min(next), here.max(next)))
                .or_default()
                .push((f, previous));
        }
    }
    let normal = |f: usize| {
        let [p, q, r] = triangles[f];
        cross(minus(x(q), x(p)), minus(x(r), x(p)))
    };
    let edges = sides
        .iter()
        .map(|(&(u, v), faces)| {
            assert_eq!(faces.len(), 2, "a closed mesh has two faces per edge");
            let ((f, _), (g, far)) = (faces[0], faces[1]);
            let magnitude = angle_between(normal(f), normal(g));
            // Convex when the other triangle's far corner is below this one's plane.
            let below = dot(minus(x(far), x(u)), normal(f)) < 0.0;
            let bend = if below { magnitude } else { -magnitude };
            ((u, v), (length(minus(x(v), x(u))), bend))
        })
        .collect();
    BruteForce {
        volume,
        area,
        edges,
        corners,
    }
}

/// The wrapped difference of two angles, in [0, π].
fn angle_apart(a: f64, b: f64) -> f64 {
    let d = b - a;
    d.sin().atan2(d.cos()).abs()
}

fn mean_and_max(values: &[f64]) -> (f64, f64) {
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    (mean, values.iter().cloned().fold(0.0, f64::max))
}

fn radii() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(0.6f64..1.4, 5..=9)
}

fn close(got: f64, expected: f64, tolerance: f64) -> bool {
    (got - expected).abs() <= tolerance * expected.abs().max(1.0)
}

proptest! {
    #![proptest_config(seeded(32))]

    #[test]
    fn every_measure_matches_the_brute_force(
        a in radii(),
        b in radii(),
        frame in radii(),
        t in 0.0f64..=1.0,
    ) {
        let (a, b, frame) = (
            star_sphere(4, 5, &a),
            star_sphere(4, 5, &b),
            star_sphere(4, 5, &frame),
        );
        let pair = MorphPair::new(Arc::new(a.clone()), Arc::new(b.clone())).expect("one connectivity");
        let measured = MetricsPlan::new(&pair).measure(
            t,
            frame.positions(),
            MeasureOptions { self_intersections: true },
        );
        let (at_a, at_b) = (brute_force(&a, a.positions()), brute_force(&b, b.positions()));
        let at_t = brute_force(&frame, frame.positions());
        let lerp = |x: f64, y: f64| (1.0 - t) * x + t * y;

        prop_assert!(close(measured.volume, at_t.volume, 1e-12), "{} {}", measured.volume, at_t.volume);
        prop_assert!(close(measured.volume_lerp, lerp(at_a.volume, at_b.volume), 1e-12));
        prop_assert!(close(measured.area, at_t.area, 1e-12));

        let edge_errors: Vec<f64> = at_t
            .edges
            .iter()
            .map(|(key, &(l, _))| {
                let expected = lerp(at_a.edges[key].0, at_b.edges[key].0);
                (l - expected).abs() / expected
            })
            .collect();
        let (mean, max) = mean_and_max(&edge_errors);
        prop_assert!(close(measured.mean_edge_error, mean, 1e-10), "{} {mean}", measured.mean_edge_error);
        prop_assert!(close(measured.max_edge_error, max, 1e-10), "{} {max}", measured.max_edge_error);

        let bend_errors: Vec<f64> = at_t
            .edges
            .iter()
            .map(|(key, &(_, bend))| {
                let (from, to) = (at_a.edges[key].1, at_b.edges[key].1);
                let change = (to - from).sin().atan2((to - from).cos());
                angle_apart(from + t * change, bend)
            })
            .collect();
        let (mean, max) = mean_and_max(&bend_errors);
        prop_assert!(close(measured.mean_dihedral_error, mean, 1e-7), "{} {mean}", measured.mean_dihedral_error);
        prop_assert!(close(measured.max_dihedral_error, max, 1e-7), "{} {max}", measured.max_dihedral_error);

        let corner_errors: Vec<f64> = at_t
            .corners
            .iter()
            .map(|(key, &angle)| (angle - lerp(at_a.corners[key], at_b.corners[key])).abs())
            .collect();
        let (mean, max) = mean_and_max(&corner_errors);
        prop_assert!(close(measured.mean_interior_angle_error, mean, 1e-7));
        prop_assert!(close(measured.max_interior_angle_error, max, 1e-7));

        // Triangles are flat, and a star-shaped solid meets itself nowhere.
        prop_assert!(measured.max_face_nonplanarity <= 1e-12);
        prop_assert_eq!(measured.self_intersections, Some(0));
        prop_assert_eq!(measured.t, t);
    }

    #[test]
    fn measuring_frames_together_is_measuring_each(
        a in radii(),
        b in radii(),
        frames in prop::collection::vec(radii(), 1..4),
    ) {
        let (a, b) = (star_sphere(3, 5, &a), star_sphere(3, 5, &b));
        let pair = MorphPair::new(Arc::new(a), Arc::new(b)).expect("one connectivity");
        let plan = MetricsPlan::new(&pair);
        let shapes: Vec<Mesh> = frames.iter().map(|r| star_sphere(3, 5, r)).collect();
        let ts: Vec<f64> = (0..shapes.len()).map(|k| k as f64 / shapes.len() as f64).collect();
        let all: Vec<Vec3> = shapes.iter().flat_map(|m| m.positions().to_vec()).collect();
        let together = plan.measure_frames(&ts, &all, MeasureOptions::default());
        for ((m, &t), measured) in shapes.iter().zip(&ts).zip(&together) {
            prop_assert_eq!(*measured, plan.measure(t, m.positions(), MeasureOptions::default()));
        }
    }
}

/// At the ends the references are the inputs themselves: every error is 0
/// (to the rounding of a lerp at t = 1) and the volume is the lerp's.
#[test]
fn the_ends_measure_no_error() {
    let (a, b) = (
        star_sphere(2, 4, &[1.0]),
        star_sphere(2, 4, &[1.3, 0.8, 1.1]),
    );
    let pair = MorphPair::new(Arc::new(a.clone()), Arc::new(b.clone())).expect("one connectivity");
    let plan = MetricsPlan::new(&pair);
    for (t, m) in [(0.0, &a), (1.0, &b)] {
        let measured = plan.measure(t, m.positions(), MeasureOptions::default());
        assert!(
            (measured.volume_ratio() - 1.0).abs() < 1e-14,
            "at {t}: {measured:?}"
        );
        assert!(measured.max_edge_error < 1e-15, "at {t}: {measured:?}");
        assert!(measured.max_dihedral_error < 1e-15, "at {t}: {measured:?}");
        assert!(
            measured.max_interior_angle_error < 1e-15,
            "at {t}: {measured:?}"
        );
        assert_eq!(measured.self_intersections, None);
    }
    // A frame that is neither end has errors.
    let measured = plan.measure(0.5, a.positions(), MeasureOptions::default());
    assert!(measured.max_edge_error > 0.05, "{measured:?}");
}
