//! Snapped and compact common meshes (`crate::common_mesh::snap`): validated by the
//! general-correspondence rules (inside `correspond`), smaller than the
//! exact overlay, with every input vertex still exact, and morphable by the
//! general plans with exact ends.

use crate::common::*;
use intrimorph_core::common_mesh::correspond;
use intrimorph_core::correspondence::{Side, SurfacePoint};
use intrimorph_core::interpolate::{plan_general, PlanOptions};
use intrimorph_core::{Mesh, Method, Vec3};

fn mesh(points: Vec<Vec3>, triangles: &[[u32; 3]], scale: Vec3) -> Mesh {
    let positions = points
        .iter()
        .map(|p| [p[0] * scale[0], p[1] * scale[1], p[2] * scale[2]])
        .collect();
    let faces: Vec<Vec<i64>> = triangles
        .iter()
        .map(|t| t.iter().map(|&v| v as i64).collect())
        .collect();
    let refs: Vec<&[i64]> = faces.iter().map(|f| f.as_slice()).collect();
    build(positions, &refs)
}

#[test]
fn snapping_shrinks_the_common_mesh_and_keeps_every_vertex() {
    let (ip, it) = icosphere(3);
    let (cp, ct) = cube_sphere(6);
    // An ellipsoid against a squashed cube-sphere: different connectivity
    // and different shapes, generic after the alignment's rotation.
    let a = mesh(ip, &it, [1.0, 0.8, 1.3]);
    let b = mesh(cp, &ct, [1.2, 1.0, 0.7]);
    let (exact, _) = correspond(&a, &b, 20, &[], None).expect("exact common mesh");
    let exact_vertices = exact.super_graph().vertex_count();
    let mut previous = exact_vertices;
    for epsilon in [0.05, 0.25, 1.0] {
        let (snapped, report) =
            correspond(&a, &b, 20, &[], Some(epsilon)).expect("snapped common mesh");
        let snapping = report.snapping.expect("snapping was asked for");
        let m = snapped.super_graph();
        assert_eq!(m.vertex_count(), exact_vertices - snapping.contracted);
        assert!(
            m.vertex_count() < previous,
            "ε = {epsilon}: {} vertices, not fewer than {previous}",
            m.vertex_count()
        );
        previous = m.vertex_count();
        // A's vertices first, in order, at themselves.
        for v in 0..a.vertex_count() {
            match &snapped.map(Side::A)[v] {
                SurfacePoint::Vertex(w) => assert_eq!(w.index(), v),
                other => panic!("A's vertex {v} maps to {other:?}"),
            }
        }
        // Ends exact, for every general method.
        let xa = snapped.positions(Side::A, &a);
        let xb = snapped.positions(Side::B, &b);
        for method in [Method::Linear, Method::Intrinsic, Method::TwoPhaseFrames] {
            let (plan, _) = plan_general(method, &snapped, &a, &b, PlanOptions::default())
                .expect("a general plan");
            let mut out = vec![[0.0; 3]; xa.len()];
            plan.evaluate_into(0.0, &mut out);
            assert_eq!(out, xa, "{method:?} at t = 0");
            plan.evaluate_into(1.0, &mut out);
            assert_eq!(out, xb, "{method:?} at t = 1");
            plan.evaluate_into(0.5, &mut out);
            assert!(out.iter().flatten().all(|x| x.is_finite()), "{method:?}");
            // No jump next to the ends: collapsed faces' approximated
            // normals and the frames across collapsed edges agree with the
            // shapes there.
            if method != Method::TwoPhaseFrames {
                for (t, end) in [(1e-7, &xa), (1.0 - 1e-7, &xb)] {
                    plan.evaluate_into(t, &mut out);
                    let jump = out
                        .iter()
                        .zip(end.iter())
                        .map(|(p, q)| (0..3).map(|k| (p[k] - q[k]).abs()).fold(0.0, f64::max))
                        .fold(0.0, f64::max);
                    assert!(
                        jump < 1e-4,
                        "{method:?} ε = {epsilon}: jump {jump:e} at t = {t}"
                    );
                }
            }
        }
    }
    // Compact: every M vertex maps to vertices on both sides, except where a
    // repair kept a point exact; it is far smaller than the overlay.
    assert!(
        previous * 2 < exact_vertices,
        "compact {previous} against exact {exact_vertices}"
    );
}
