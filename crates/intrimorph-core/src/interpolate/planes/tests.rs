//! Unit tests of the plane methods (`fag-edi`, `fag-egi`).

use super::*;
use crate::interpolate::Interpolator;
use crate::mesh::Mesh;

fn mesh(positions: Vec<Vec3>, faces: &[Vec<i64>]) -> Arc<Mesh> {
    let mut offsets = vec![0];
    let mut vertices = Vec::new();
    for f in faces {
        vertices.extend_from_slice(f);
        offsets.push(vertices.len() as i64);
    }
    Arc::new(
        Mesh::from_csr(positions, &offsets, &vertices)
            .expect("valid")
            .0,
    )
}

/// A prism over a convex n-gon, sheared (every vertex on three faces).
fn prism(n: usize, shear: f64) -> Arc<Mesh> {
    let mut positions = Vec::new();
    for z in [0.0, 1.3] {
        for k in 0..n {
            let angle = std::f64::consts::TAU * k as f64 / n as f64 + 0.1 * (k % 2) as f64;
            let radius = 1.0 + 0.2 * ((k * 7) % 3) as f64;
            positions.push([radius * angle.cos() + shear * z, radius * angle.sin(), z]);
        }
    }
    let n64 = n as i64;
    let mut faces = vec![(0..n64).rev().collect::<Vec<_>>(), (n64..2 * n64).collect()];
    for k in 0..n64 {
        let j = (k + 1) % n64;
        faces.push(vec![k, j, j + n64, k + n64]);
    }
    mesh(positions, &faces)
}

/// Johnson solid J1 (square pyramid), stretched: the apex is on 4 faces.
fn pyramid() -> Arc<Mesh> {
    let positions = vec![
        [-1.0, -0.8, 0.0],
        [1.0, -0.8, 0.0],
        [1.0, 0.8, 0.0],
        [-1.0, 0.8, 0.0],
        [0.1, 0.0, 1.4],
    ];
    let faces = [
        vec![3, 2, 1, 0],
        vec![0, 1, 4],
        vec![1, 2, 4],
        vec![2, 3, 4],
        vec![3, 0, 4],
    ];
    mesh(positions, &faces)
}

fn cube() -> Arc<Mesh> {
    let positions = (0..8)
        .map(|k| {
            [
                (k & 1) as f64 * 1.5,
                ((k >> 1) & 1) as f64,
                ((k >> 2) & 1) as f64 * 0.7,
            ]
        })
        .collect();
    let faces = [
        vec![0, 2, 3, 1],
        vec![4, 5, 7, 6],
        vec![0, 1, 5, 4],
        vec![1, 3, 7, 5],
        vec![3, 2, 6, 7],
        vec![2, 0, 4, 6],
    ];
    mesh(positions, &faces)
}

fn largest_shape_difference(x: &[Vec3], y: &[Vec3]) -> f64 {
    let centre = |p: &[Vec3]| {
        let s = p.iter().fold([0.0; 3], |s, q| add(s, *q));
        scale(s, 1.0 / p.len() as f64)
    };
    let (cx, cy) = (centre(x), centre(y));
    x.iter()
        .zip(y)
        .map(|(p, q)| crate::geometry::vector::norm(sub(sub(*p, cx), sub(*q, cy))))
        .fold(0.0, f64::max)
}

#[test]
fn own_planes_and_areas_give_the_mesh_back() {
    for solid in [
        cube(),
        pyramid(),
        prism(3, 0.2),
        prism(5, 0.4),
        prism(8, -0.3),
    ] {
        let pair = MorphPair::new(solid.clone(), solid.clone()).expect("one connectivity");
        for scalar in [FaceScalar::Distance, FaceScalar::Area] {
            for form in [TwoPhaseForm::Frames, TwoPhaseForm::Thesis] {
                let plan = PlanePlan::new(&pair, scalar, form).expect("applies");
                let mut out = vec![[0.0; 3]; solid.positions().len()];
                plan.evaluate_into(0.5, &mut out);
                let error = largest_shape_difference(&out, solid.positions());
                assert!(error < 1e-9, "{scalar:?} {form:?}: {error:e}");
            }
        }
    }
}

#[test]
fn the_area_fit_finds_the_planes_from_a_wrong_start() {
    for solid in [
        cube(),
        pyramid(),
        prism(4, 0.3),
        prism(6, 0.1),
        prism(7, -0.5),
    ] {
        let pair = MorphPair::new(solid.clone(), solid.clone()).expect("one connectivity");
        let plan =
            PlanePlan::new(&pair, FaceScalar::Area, TwoPhaseForm::Frames).expect("convex faces");
        let s = &mut plan.scratch();
        let mut out = vec![[0.0; 3]; solid.positions().len()];
        plan.planes(0.5, s);
        for (f, d) in s.offsets.iter_mut().enumerate() {
            *d += 0.02 * (((f * 37) % 11) as f64 / 11.0 - 0.5);
        }
        plan.vertices(&s.normals, &s.inverse, &s.offsets, s.centre, &mut out);
        let before = largest_shape_difference(&out, solid.positions());
        plan.fit_areas(0.5, s, &mut out);
        let after = largest_shape_difference(&out, solid.positions());
        let area = s.area.as_ref().expect("an area fit");
        assert!(before > 1e-3, "the start is wrong: {before:e}");
        assert!(
            after < 1e-9,
            "recovered to {after:e} (residual {:e})",
            area.worst
        );
        assert!(area.settled);
    }
}

#[test]
fn flat_vertices_and_reflex_faces_are_refused() {
    // A cube whose top is split into four quads around a centre vertex.
    let mut positions: Vec<Vec3> = (0..8)
        .map(|k| [(k & 1) as f64, ((k >> 1) & 1) as f64, ((k >> 2) & 1) as f64])
        .collect();
    positions.extend([
        [0.5, 0.0, 1.0],
        [1.0, 0.5, 1.0],
        [0.5, 1.0, 1.0],
        [0.0, 0.5, 1.0],
    ]);
    positions.push([0.5, 0.5, 1.0]);
    let faces = [
        vec![0, 2, 3, 1],
        vec![4, 8, 12, 11],
        vec![8, 5, 9, 12],
        vec![12, 9, 7, 10],
        vec![11, 12, 10, 6],
        vec![0, 1, 5, 8, 4],
        vec![1, 3, 7, 9, 5],
        vec![3, 2, 6, 10, 7],
        vec![2, 0, 4, 11, 6],
    ];
    let flat = mesh(positions, &faces);
    let pair = MorphPair::new(flat.clone(), flat).expect("one connectivity");
    let error = PlanePlan::new(&pair, FaceScalar::Distance, TwoPhaseForm::Frames)
        .err()
        .expect("refused");
    // The first vertex it names is an edge midpoint (two coplanar faces).
    assert!(
        error
            .to_string()
            .contains("vertex v8 of A: the planes of its 3 faces do not fix it"),
        "{error}"
    );
    // An L-shaped prism: its caps have a reflex corner.
    let corners = [
        [0.0, 0.0],
        [2.0, 0.0],
        [2.0, 0.6],
        [0.6, 0.6],
        [0.6, 2.0],
        [0.0, 2.0],
    ];
    let positions = [0.0, 1.0]
        .iter()
        .flat_map(|&z| corners.iter().map(move |&[x, y]| [x, y, z]))
        .collect();
    let mut faces = vec![(0..6).rev().collect::<Vec<i64>>(), (6..12).collect()];
    for k in 0..6 {
        faces.push(vec![k, (k + 1) % 6, (k + 1) % 6 + 6, k + 6]);
    }
    let l_prism = mesh(positions, &faces);
    let pair = MorphPair::new(l_prism.clone(), l_prism).expect("one connectivity");
    assert!(PlanePlan::new(&pair, FaceScalar::Distance, TwoPhaseForm::Frames).is_ok());
    let error = PlanePlan::new(&pair, FaceScalar::Area, TwoPhaseForm::Frames)
        .err()
        .expect("refused");
    assert!(error.to_string().contains("is not convex"), "{error}");
}

#[test]
fn symmetric_inverse_inverts() {
    let m = [4.0, 1.0, 0.5, 3.0, 0.25, 2.0];
    let inverse = symmetric_inverse(m);
    for v in [[1.0, 0.0, 0.0], [0.3, -2.0, 0.7]] {
        let back = symmetric_apply(&inverse, symmetric_apply(&m, v));
        for k in 0..3 {
            assert!((back[k] - v[k]).abs() < 1e-12);
        }
    }
}
