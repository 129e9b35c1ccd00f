//! The exact overlay of two spherical triangulations.

use crate::common::*;
use intrimorph_core::common_mesh::embedding::{spherical_area, validity};
use intrimorph_core::common_mesh::overlay::{overlay, perturbed_sign, Origin, Overlay};
use intrimorph_core::Vec3;

fn rotate(points: &[Vec3], axis: Vec3, angle: f64) -> Vec<Vec3> {
    let l = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    let k = [axis[0] / l, axis[1] / l, axis[2] / l];
    let (s, c) = angle.sin_cos();
    points
        .iter()
        .map(|p| {
            let kxp = [
                k[1] * p[2] - k[2] * p[1],
                k[2] * p[0] - k[0] * p[2],
                k[0] * p[1] - k[1] * p[0],
            ];
            let kp = k[0] * p[0] + k[1] * p[1] + k[2] * p[2];
            [0, 1, 2].map(|i| p[i] * c + kxp[i] * s + k[i] * kp * (1.0 - c))
        })
        .collect()
}

/// M's sphere point of every vertex (a crossing by the intersection of its
/// two great circles), for checking areas.
fn sphere_points(m: &Overlay) -> Vec<Vec3> {
    m.vertices
        .iter()
        .map(|o| match *o {
            Origin::A { vertex, .. } => m.a_points[vertex as usize],
            Origin::B { vertex, .. } => m.b_points[vertex as usize],
            Origin::Crossing { a_edge, b_edge } => {
                let [p, q] = m.a_edges[a_edge as usize].map(|v| m.a_points[v as usize]);
                let [c, d] = m.b_edges[b_edge as usize].map(|v| m.b_points[v as usize]);
                // Where the plane of (c, d) meets the chord p–q, as the
                // common mesh places it.
                let det = intrimorph_core::common_mesh::embedding::orientation;
                let (dp, dq) = (det(c, d, p), det(c, d, q));
                let mu = dp / (dp - dq);
                [0, 1, 2].map(|i| (1.0 - mu) * p[i] + mu * q[i])
            }
        })
        .collect()
}

/// Checks what every overlay must satisfy, returning M's face count; with
/// `geometric`, also the areas (not where edges overlap on one great circle,
/// where crossings exist only under the symbolic perturbation).
fn check(
    m: &Overlay,
    a: (&[Vec3], &[[u32; 3]]),
    b: (&[Vec3], &[[u32; 3]]),
    geometric: bool,
) -> usize {
    let faces = m.face_offsets.len() - 1;
    let corners = m.face_vertices.len();
    // Euler: V − E + F = 2 (every edge is in two face boundaries).
    assert_eq!(corners % 2, 0);
    let euler = m.vertices.len() as i64 - (corners / 2) as i64 + faces as i64;
    assert_eq!(
        euler,
        2,
        "V {} E {} F {faces}",
        m.vertices.len(),
        corners / 2
    );
    if !geometric {
        return faces;
    }
    // Every M face, fanned, is positive on the sphere, and the areas add
    // up to each A triangle's and each B triangle's.
    let x = sphere_points(m);
    let mut in_a = vec![0.0; a.1.len()];
    let mut in_b = vec![0.0; b.1.len()];
    let mut fan = Vec::new();
    for f in 0..faces {
        let ring = &m.face_vertices[m.face_offsets[f] as usize..m.face_offsets[f + 1] as usize];
        assert!(ring.len() >= 3, "face {f} has {} sides", ring.len());
        let mut area = 0.0;
        for i in 1..ring.len() - 1 {
            fan.push([ring[0], ring[i], ring[i + 1]]);
            area += spherical_area(
                x[ring[0] as usize],
                x[ring[i] as usize],
                x[ring[i + 1] as usize],
            );
        }
        assert!(area > -1e-15, "face {f} has area {area}");
        let [ta, tb] = m.face_triangles[f];
        in_a[ta as usize] += area;
        in_b[tb as usize] += area;
    }
    for (side, (points, triangles), sums) in [("A", a, &in_a), ("B", b, &in_b)] {
        for (t, tri) in triangles.iter().enumerate() {
            let [p, q, r] = tri.map(|v| points[v as usize]);
            let expected = spherical_area(p, q, r);
            assert!(
                (sums[t] - expected).abs() < 1e-9 * expected.max(1e-6),
                "{side} triangle {t}: faces of M add up to {} of its {expected}",
                sums[t]
            );
        }
    }
    let total: f64 = in_a.iter().sum();
    assert!((total - 4.0 * std::f64::consts::PI).abs() < 1e-9);
    faces
}

#[test]
fn perturbed_signs_are_antisymmetric_and_never_zero() {
    // Points on the three coordinate great circles and with zero coordinates:
    // many exactly coplanar triples.
    let mut points: Vec<Vec3> = Vec::new();
    for i in -2i32..=2 {
        for j in -2i32..=2 {
            for k in -1i32..=1 {
                if (i, j, k) != (0, 0, 0) {
                    points.push([i as f64, j as f64, k as f64]);
                }
            }
        }
    }
    let mut zero_determinants = 0;
    for (x, &a) in points.iter().enumerate() {
        for (y, &b) in points.iter().enumerate().skip(x + 1) {
            for &c in points.iter().skip(y + 1).step_by(3) {
                let s = perturbed_sign(a, b, c);
                assert!(s == 1 || s == -1);
                assert_eq!(perturbed_sign(b, c, a), s);
                assert_eq!(perturbed_sign(c, a, b), s);
                assert_eq!(perturbed_sign(b, a, c), -s);
                assert_eq!(perturbed_sign(a, c, b), -s);
                let det = a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                    + a[2] * (b[0] * c[1] - b[1] * c[0]);
                if det == 0.0 {
                    zero_determinants += 1;
                } else {
                    assert_eq!(s as f64, det.signum());
                }
            }
        }
    }
    assert!(zero_determinants > 1000, "{zero_determinants}");
}

#[test]
fn a_triangulation_over_itself_is_itself() {
    let (points, triangles) = icosphere(3);
    let m = overlay(&points, &triangles, &points, &triangles).unwrap();
    assert_eq!(m.crossings, 0);
    assert_eq!(m.merged_vertices, points.len());
    assert_eq!(m.vertices.len(), points.len());
    assert_eq!(m.face_offsets.len() - 1, triangles.len());
    for (f, pair) in m.face_triangles.iter().enumerate() {
        let ring = &m.face_vertices[3 * f..3 * f + 3];
        let t = triangles[pair[0] as usize];
        assert_eq!(pair[0], pair[1]);
        assert!(
            (0..3).any(|k| [t[k], t[(k + 1) % 3], t[(k + 2) % 3]] == [ring[0], ring[1], ring[2]])
        );
    }
    check(&m, (&points, &triangles), (&points, &triangles), true);
}

#[test]
fn a_rotated_copy_crosses_about_as_often_as_buffon_predicts() {
    let (points, triangles) = icosphere(4);
    // The last turns the equator's edges along themselves: overlaps.
    for (axis, angle) in [
        ([1.0, 2.0, 3.0], 0.3),
        ([-0.4, 0.1, 0.9], 2.0),
        ([0.3, 0.2, 1.0], 0.01),
        ([0.0, 0.0, 1.0], 0.01),
    ] {
        let turned = rotate(&points, axis, angle);
        assert!(validity(&turned, &triangles).is_bijective());
        let m = overlay(&points, &triangles, &turned, &triangles).unwrap();
        check(
            &m,
            (&points, &triangles),
            (&turned, &triangles),
            axis != [0.0, 0.0, 1.0],
        );
        let expected = 6.6 * (points.len() as f64 * points.len() as f64).sqrt();
        let ratio = m.crossings as f64 / expected;
        if angle > 0.1 {
            assert!(
                (0.85..1.15).contains(&ratio),
                "{} crossings: {ratio} of 6.6·√(V_A·V_B)",
                m.crossings
            );
        }
    }
}

#[test]
fn an_icosphere_over_an_axis_aligned_cube_sphere_handles_every_degeneracy() {
    // The icosphere's and the cube-sphere's vertices both lie on the
    // coordinate great circles: vertices on edges, collinear edges, and six
    // identical points (the axes).
    let (a_points, a_triangles) = icosphere(3);
    let (b_points, b_triangles) = cube_sphere(8);
    assert!(validity(&b_points, &b_triangles).is_bijective());
    let m = overlay(&a_points, &a_triangles, &b_points, &b_triangles).unwrap();
    assert!(m.merged_vertices >= 6, "{}", m.merged_vertices);
    check(
        &m,
        (&a_points, &a_triangles),
        (&b_points, &b_triangles),
        false,
    );
    let swapped = overlay(&b_points, &b_triangles, &a_points, &a_triangles).unwrap();
    assert_eq!(swapped.crossings, m.crossings);
    check(
        &swapped,
        (&b_points, &b_triangles),
        (&a_points, &a_triangles),
        false,
    );
    // Turned off the axes, the same pair is generic.
    let turned = rotate(&b_points, [0.2, 0.7, -0.4], 0.9);
    let m = overlay(&a_points, &a_triangles, &turned, &b_triangles).unwrap();
    check(&m, (&a_points, &a_triangles), (&turned, &b_triangles), true);
}

#[test]
fn coarse_over_fine_and_tetrahedra() {
    let (fine, fine_triangles) = icosphere(4);
    let tetra: Vec<Vec3> = [
        [1.0, 1.0, 1.0],
        [1.0, -1.0, -1.0],
        [-1.0, 1.0, -1.0],
        [-1.0, -1.0, 1.0],
    ]
    .to_vec();
    let tetra_triangles = vec![[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]];
    assert!(validity(&tetra, &tetra_triangles).is_bijective());
    let m = overlay(&tetra, &tetra_triangles, &fine, &fine_triangles).unwrap();
    check(
        &m,
        (&tetra, &tetra_triangles),
        (&fine, &fine_triangles),
        true,
    );
    let turned = rotate(&tetra, [0.3, -0.2, 1.0], 0.7);
    let m = overlay(&tetra, &tetra_triangles, &turned, &tetra_triangles).unwrap();
    check(
        &m,
        (&tetra, &tetra_triangles),
        (&turned, &tetra_triangles),
        true,
    );
}
