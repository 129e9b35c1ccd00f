#![allow(clippy::needless_range_loop)]
//! Every quantity against closed-form values on regular solids.

use crate::common::*;
use intrimorph_core::geometry::vector::{dot, norm, sub};
use std::f64::consts::{FRAC_PI_2, PI};

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * (1.0 + b.abs())
}

#[test]
fn cube_quantities() {
    let m = cube();
    assert_eq!(
        (m.vertex_count(), m.edge_count(), m.face_count()),
        (8, 12, 6)
    );
    assert_eq!(m.connectivity().euler_characteristic(), 2);
    assert!(close(m.volume(), 1.0));
    assert!(close(m.surface_area(), 6.0));
    for (k, &c) in m.centroid().iter().enumerate() {
        assert!(close(c, 0.5), "centroid[{k}] = {c}");
    }
    assert!(m.face_areas().iter().all(|&a| close(a, 1.0)));
    assert!(m.edge_lengths().iter().all(|&l| close(l, 1.0)));
    // Convex right angles: bending angle +π/2.
    assert!(m.dihedral_angles().iter().all(|&l| close(l, FRAC_PI_2)));
    assert!(m.interior_angles().iter().all(|&a| close(a, FRAC_PI_2)));
    assert!(m.face_nonplanarities().iter().all(|&x| x == 0.0));
    // Outward normals: the bottom face (first) points to −z.
    assert_eq!(m.face_normals()[0], [0.0, 0.0, -1.0]);
    for (f, n) in m.face_normals().iter().enumerate() {
        let centre = sub(face_centre(&m, f), [0.5; 3]);
        assert!(dot(*n, centre) > 0.0, "face {f} normal points inward");
    }
}

fn face_centre(m: &intrimorph_core::Mesh, f: usize) -> [f64; 3] {
    let ring = m
        .connectivity()
        .face_vertices(intrimorph_core::FaceId::new(f));
    let mut c = [0.0; 3];
    for &v in ring {
        for k in 0..3 {
            c[k] += m.positions()[v as usize][k] / ring.len() as f64;
        }
    }
    c
}

#[test]
fn outface_normals_point_out_of_the_face_across_the_edge() {
    let m = cube();
    let c = m.connectivity();
    for h in 0..c.halfedge_count() {
        let h = intrimorph_core::HalfedgeId::new(h);
        let e = m.outface_normals()[h.index()];
        assert!(close(norm(e), 1.0));
        let f = c.face(h).index();
        let n = m.face_normals()[f];
        assert!(
            dot(e, n).abs() < 1e-15,
            "outface normal leaves the face plane"
        );
        let midpoint: Vec<f64> = (0..3)
            .map(|k| {
                0.5 * (m.positions()[c.origin(h).index()][k]
                    + m.positions()[c.target(h).index()][k])
            })
            .collect();
        let outward = sub([midpoint[0], midpoint[1], midpoint[2]], face_centre(&m, f));
        assert!(dot(e, outward) > 0.0);
        // N_b × e_{b,a} = T_{b,a}
        let t = intrimorph_core::geometry::vector::cross(n, e);
        let tangent = intrimorph_core::geometry::vector::normalize(
            intrimorph_core::geometry::halfedge_vector(c, m.positions(), h),
        );
        for k in 0..3 {
            assert!(close(t[k], tangent[k]));
        }
    }
}

#[test]
fn regular_tetrahedron_quantities() {
    let m = tetrahedron();
    let edge = 8f64.sqrt();
    assert!(m.edge_lengths().iter().all(|&l| close(l, edge)));
    assert!(close(m.volume(), edge.powi(3) / (6.0 * 2f64.sqrt())));
    let face_area = 3f64.sqrt() / 4.0 * edge * edge;
    assert!(m.face_areas().iter().all(|&a| close(a, face_area)));
    // Interior dihedral arccos(1/3), so the bending angle is π − arccos(1/3).
    let bend = PI - (1.0f64 / 3.0).acos();
    assert!(m.dihedral_angles().iter().all(|&l| close(l, bend)));
    assert!(m.interior_angles().iter().all(|&a| close(a, PI / 3.0)));
    assert!(m.centroid().iter().all(|&c| c.abs() < 1e-15));
}

#[test]
fn regular_octahedron_quantities() {
    let m = octahedron();
    assert!(close(m.volume(), 4.0 / 3.0));
    assert!(m.edge_lengths().iter().all(|&l| close(l, 2f64.sqrt())));
    let bend = PI - (-1.0f64 / 3.0).acos();
    assert!(m.dihedral_angles().iter().all(|&l| close(l, bend)));
    assert!(m.interior_angles().iter().all(|&a| close(a, PI / 3.0)));
    assert!(close(m.surface_area(), 8.0 * 3f64.sqrt() / 4.0 * 2.0));
}

#[test]
fn reflex_edges_bend_negatively_and_reflex_corners_exceed_pi() {
    let m = l_prism(|q, z| [q[0], q[1], z]);
    assert!(close(m.volume(), 3.0));
    let c = m.connectivity();
    let mut negative = 0;
    for e in 0..m.edge_count() {
        let (a, b) = c.edge_vertices(intrimorph_core::EdgeId::new(e));
        let l = m.dihedral_angles()[e];
        if (a.0, b.0) == (3, 9) {
            assert!(close(l, -FRAC_PI_2), "reflex edge bends by {l}");
            negative += 1;
        } else {
            assert!(close(l, FRAC_PI_2));
        }
    }
    assert_eq!(negative, 1);
    let reflex = m.interior_angles().iter().filter(|&&a| a > PI).count();
    assert_eq!(reflex, 2, "the L has a reflex corner on each cap");
    assert!(m.interior_angles().iter().any(|&a| close(a, 1.5 * PI)));
}

#[test]
fn quantities_are_translation_invariant_and_volume_scales() {
    let shift = [1e3, -2e3, 5e2];
    let moved: Vec<_> = cube_positions()
        .iter()
        .map(|p| [p[0] + shift[0], p[1] + shift[1], p[2] + shift[2]])
        .collect();
    let m = build(moved, &CUBE_FACES);
    assert!((m.volume() - 1.0).abs() < 1e-12);
    assert!((m.centroid()[0] - (shift[0] + 0.5)).abs() < 1e-9);
    let scaled: Vec<_> = cube_positions()
        .iter()
        .map(|p| p.map(|x| 3.0 * x))
        .collect();
    assert!(close(build(scaled, &CUBE_FACES).volume(), 27.0));
}

#[test]
fn non_planarity_of_a_tilted_quad() {
    let mut p = cube_positions();
    p[6][2] = 1.2; // lift one corner of the top face
    let m = build(p, &CUBE_FACES);
    let x = m.face_nonplanarities()[1];
    // The top face's corners alternate ±0.0495 about the Newell plane
    // (normal (−0.099, −0.099, 0.990)), over a diameter of √2.04.
    let expected = 0.049507377148833756 / 2.04f64.sqrt();
    assert!((x - expected).abs() < 1e-12, "non-planarity {x}");
    // The side faces through the lifted corner stay planar.
    assert_eq!(m.nonplanar_faces(1e-4), vec![intrimorph_core::FaceId(1)]);
}

/// A small deterministic generator: the tests need varied, reproducible
/// configurations, not statistical quality.
fn jitter(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*state >> 11) as f64 / (1u64 << 53) as f64) - 0.5
}

#[test]
fn dihedral_of_points_matches_the_mesh_and_its_gradient_matches_finite_differences() {
    use intrimorph_core::geometry::dihedral_angle_with_gradient;
    use intrimorph_core::mesh::{EdgeId, HalfedgeId};
    let mut state = 7;
    for base in [octahedron(), tetrahedron()] {
        for _ in 0..20 {
            let positions: Vec<[f64; 3]> = base
                .positions()
                .iter()
                .map(|p| [0, 1, 2].map(|k| p[k] + 0.3 * jitter(&mut state)))
                .collect();
            let mesh = intrimorph_core::Mesh::with_connectivity(
                base.connectivity().clone(),
                positions.clone(),
            )
            .unwrap();
            let c = mesh.connectivity();
            for e in 0..c.edge_count() {
                let h = c.edge_halfedge(EdgeId::new(e));
                let g = c.twin(h);
                let index = |h: HalfedgeId| c.target(h).index();
                let ids = [
                    c.origin(h).index(),
                    c.target(h).index(),
                    index(c.next(h)),
                    index(c.next(g)),
                ];
                let points = ids.map(|i| positions[i]);
                let (angle, gradient) =
                    dihedral_angle_with_gradient(points[0], points[1], points[2], points[3]);
                assert!(
                    (angle - mesh.dihedral_angles()[e]).abs() < 1e-12,
                    "edge {e}: {angle} against {}",
                    mesh.dihedral_angles()[e]
                );
                let step = 1e-6;
                for (i, g) in gradient.iter().enumerate() {
                    for k in 0..3 {
                        let mut moved = points;
                        moved[i][k] += step;
                        let plus =
                            dihedral_angle_with_gradient(moved[0], moved[1], moved[2], moved[3]).0;
                        moved[i][k] -= 2.0 * step;
                        let minus =
                            dihedral_angle_with_gradient(moved[0], moved[1], moved[2], moved[3]).0;
                        let numeric = (plus - minus) / (2.0 * step);
                        assert!(
                            (numeric - g[k]).abs() < 1e-6 * (1.0 + g[k].abs()),
                            "edge {e}, point {i}, axis {k}: {numeric} against {}",
                            g[k]
                        );
                    }
                }
            }
        }
    }
}
