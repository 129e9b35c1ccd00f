//! The engine's numeric promises: every method gives finite in-betweens over
//! the whole supported coordinate range, and A → A gives A (the thesis's
//! identity criterion) on polygon meshes whose faces are off their plane.

use crate::common::*;
use intrimorph_core::interpolate::{plan_with, PlanOptions};
use intrimorph_core::{Mesh, Method, MorphPair, Vec3};
use std::sync::Arc;

/// A closed mesh of quads: a `rings` × `segments` latitude–longitude sphere
/// with triangle fans at the poles, whose quads are pushed off their planes
/// (every vertex's radius varies), so none is planar.
fn bumpy_quad_sphere(rings: usize, segments: usize, bump: f64) -> Mesh {
    let mut positions: Vec<Vec3> = vec![[0.0, 0.0, 1.0]];
    for r in 1..rings {
        let polar = std::f64::consts::PI * r as f64 / rings as f64;
        for s in 0..segments {
            let azimuth = std::f64::consts::TAU * s as f64 / segments as f64;
            let radius = 1.0 + bump * (((5 * r + 3 * s) % 7) as f64 - 3.0);
            positions.push([
                radius * polar.sin() * azimuth.cos(),
                radius * polar.sin() * azimuth.sin(),
                radius * polar.cos(),
            ]);
        }
    }
    positions.push([0.0, 0.0, -1.0]);
    let south = (positions.len() - 1) as i64;
    let ring = |r: usize, s: usize| (1 + (r - 1) * segments + s % segments) as i64;
    let mut faces: Vec<Vec<i64>> = Vec::new();
    for s in 0..segments {
        faces.push(vec![0, ring(1, s), ring(1, s + 1)]);
        faces.push(vec![south, ring(rings - 1, s + 1), ring(rings - 1, s)]);
        for r in 1..rings - 1 {
            faces.push(vec![
                ring(r, s),
                ring(r + 1, s),
                ring(r + 1, s + 1),
                ring(r, s + 1),
            ]);
        }
    }
    let borrowed: Vec<&[i64]> = faces.iter().map(|f| f.as_slice()).collect();
    build(positions, &borrowed)
}

fn frames(method: Method, a: &Mesh, b: &Mesh, ts: &[f64]) -> Vec<Vec3> {
    let pair = MorphPair::new(Arc::new(a.clone()), Arc::new(b.clone())).expect("one connectivity");
    let plan = plan_with(method, &pair, PlanOptions::default()).expect("the method applies");
    let mut out = vec![[0.0; 3]; ts.len() * a.vertex_count()];
    intrimorph_core::evaluate_frames(&*plan, ts, &mut out);
    out
}

/// A → A is A at every t, to 1e-12 of the diagonal, for every method, on
/// quads off their planes by up to 8e-3 of their size: measured in their
/// best-fit planes, their parameters used to lose that distance (two-phase
/// was off by about 3e-2 of the diagonal, intrinsic by 1e-4).
#[test]
fn a_to_a_gives_a_on_nonplanar_quads() {
    let a = bumpy_quad_sphere(9, 12, 2e-3);
    let largest = a.face_nonplanarities().iter().cloned().fold(0.0, f64::max);
    assert!(largest > 1e-6, "the quads are off their planes: {largest}");
    let ts = [0.25, 0.5, 0.75];
    let scale = diagonal(a.positions());
    for &method in Method::ALL {
        let pair = MorphPair::new(Arc::new(a.clone()), Arc::new(a.clone())).unwrap();
        if plan_with(method, &pair, PlanOptions::default()).is_err() {
            continue; // a plane method refusing a vertex its planes do not fix
        }
        let out = frames(method, &a, &a, &ts);
        let error = out
            .chunks(a.vertex_count())
            .flat_map(|frame| frame.iter().zip(a.positions()))
            .map(|(p, q)| (0..3).map(|k| (p[k] - q[k]).abs()).fold(0.0, f64::max))
            .fold(0.0, f64::max);
        assert!(
            error <= 1e-12 * scale,
            "{method}: A → A is off A by {:.1e} of the diagonal",
            error / scale
        );
    }
}

/// Every method gives finite positions at the ends of the supported range:
/// both shapes at 1e29 or at a size of 1e-29, and one shape 1e20 times the
/// other (where a volume, its moment and a 3 × 3 SVD used to overflow,
/// underflow or fail to converge).
#[test]
fn every_method_is_finite_across_the_supported_range() {
    let base = octahedron();
    let turned: Vec<Vec3> = base
        .positions()
        .iter()
        .map(|&[x, y, z]| [0.8 * x - 0.6 * y, 0.6 * x + 0.8 * y, 1.3 * z])
        .collect();
    let scaled = |points: &[Vec3], s: f64| -> Mesh {
        let moved: Vec<Vec3> = points.iter().map(|p| p.map(|x| x * s)).collect();
        Mesh::with_connectivity(base.connectivity().clone(), moved).expect("in range")
    };
    let cases = [(1e29, 1e29), (1e-29, 1e-29), (1.0, 1e20), (1e-10, 1e10)];
    for (sa, sb) in cases {
        let (a, b) = (scaled(base.positions(), sa), scaled(&turned, sb));
        for &method in Method::ALL {
            let out = frames(method, &a, &b, &[0.25, 0.5, 0.75]);
            assert!(
                out.iter().flatten().all(|x| x.is_finite()),
                "{method} at scales {sa:e}, {sb:e}: a non-finite position"
            );
        }
    }
}
