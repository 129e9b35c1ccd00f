//! The Tutte start of the spherical embedding and its validity predicate.

use crate::common::*;
use intrimorph_core::common_mesh::embedding::{
    orientation, spherical_area, tutte_embedding, validity,
};

#[test]
fn orientation_is_positive_for_counter_clockwise_seen_from_outside() {
    let (a, b, c) = ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]);
    assert!(orientation(a, b, c) > 0.0);
    assert!(orientation(a, c, b) < 0.0);
    // Scale invariant: only directions matter.
    assert!(orientation([5.0, 0.0, 0.0], [0.0, 0.1, 0.0], c) > 0.0);
    // An octant is an eighth of the sphere.
    let octant = spherical_area(a, b, c);
    assert!((octant - std::f64::consts::PI / 2.0).abs() < 1e-14);
    assert!((spherical_area(a, c, b) + octant).abs() < 1e-14);
}

#[test]
fn regular_solids_embed_bijectively_with_a_steiner_vertex() {
    for mesh in [tetrahedron(), cube(), octahedron()] {
        let c = mesh.connectivity();
        let embedding = tutte_embedding(c, mesh.positions()).expect("a valid start");
        let verdict = validity(&embedding.points, &embedding.triangles);
        assert!(verdict.is_bijective(), "{verdict:?}");
        assert_eq!(embedding.points.len(), c.vertex_count() + 1);
        assert_eq!(embedding.steiner as usize, c.vertex_count());
        let triangles: usize = (0..c.face_count())
            .map(|f| c.face_degree(intrimorph_core::FaceId::new(f)) - 2)
            .sum();
        assert_eq!(embedding.triangles.len(), triangles + 2);
        // Mirroring every point turns every triangle over.
        let mirrored: Vec<_> = embedding
            .points
            .iter()
            .map(|p| [p[0], -p[1], p[2]])
            .collect();
        let flipped = validity(&mirrored, &embedding.triangles);
        assert_eq!(flipped.inverted, embedding.triangles.len());
        assert!(!flipped.is_bijective());
    }
}

#[test]
fn improvement_lowers_the_energy_and_keeps_the_embedding_bijective() {
    use intrimorph_core::common_mesh::embedding::improve;
    for mesh in [tetrahedron(), cube(), octahedron()] {
        let mut embedding = tutte_embedding(mesh.connectivity(), mesh.positions()).unwrap();
        let report = improve(&mut embedding, mesh.positions(), 30);
        assert!(report.energy_after <= report.energy_before, "{report:?}");
        assert!(validity(&embedding.points, &embedding.triangles).is_bijective());
        for p in &embedding.points {
            let length = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            assert!((length - 1.0).abs() < 1e-12);
        }
    }
}

#[test]
fn coarse_to_fine_embeds_bijectively_and_either_start_can_be_chosen() {
    use intrimorph_core::common_mesh::coarse_to_fine::{coarse_to_fine_embedding, Relaxation};
    use intrimorph_core::common_mesh::{embed, Start};
    // Stretched, so that the mesh is not its own embedding.
    let ellipsoid = stretched_icosphere([3.0, 1.0, 0.5]);
    for mesh in [tetrahedron(), cube(), octahedron(), ellipsoid] {
        let c = mesh.connectivity();
        for relaxation in [Relaxation::Uniform, Relaxation::AreaWeighted] {
            let start =
                coarse_to_fine_embedding(c, mesh.positions(), relaxation).expect("a valid start");
            assert!(validity(&start.points, &start.triangles).is_bijective());
            assert_eq!(start.points.len(), c.vertex_count() + 1);
        }
        for how in [Start::Tutte, Start::CoarseToFine, Start::Best] {
            let (e, report) = embed(c, mesh.positions(), how, 20).unwrap();
            assert!(validity(&e.points, &e.triangles).is_bijective(), "{how:?}");
            assert!(
                report.energy_after <= report.energy_before,
                "{how:?} {report:?}"
            );
        }
    }
}

#[test]
fn the_chosen_start_is_never_worse_than_either_start_alone() {
    // The starts left behind early must be ones that could not have won:
    // after the trial steps, the chosen start's energy is at most that of
    // Tutte's and of the coarse-to-fine start, each improved as long alone
    // (the tolerance allows the rounding of another elimination order).
    use intrimorph_core::common_mesh::{embed, Start};
    for axes in [[3.0, 1.0, 0.5], [12.0, 1.0, 0.3], [1.0, 1.0, 1.0]] {
        let mesh = stretched_icosphere(axes);
        let energy = |how| {
            let (e, report) = embed(mesh.connectivity(), mesh.positions(), how, 12).unwrap();
            assert!(validity(&e.points, &e.triangles).is_bijective(), "{how:?}");
            report.energy_after
        };
        let best = energy(Start::Best);
        for how in [Start::Tutte, Start::CoarseToFine] {
            let alone = energy(how);
            assert!(
                best <= alone * (1.0 + 1e-9),
                "axes {axes:?}: chosen {best} against {how:?} {alone}"
            );
        }
    }
}

/// The icosphere subdivided three times, its axes scaled by `axes`.
fn stretched_icosphere(axes: [f64; 3]) -> intrimorph_core::Mesh {
    let (points, triangles) = icosphere(3);
    let faces: Vec<Vec<i64>> = triangles
        .iter()
        .map(|t| t.iter().map(|&v| v as i64).collect())
        .collect();
    let face_refs: Vec<&[i64]> = faces.iter().map(|f| f.as_slice()).collect();
    let stretched: Vec<_> = points
        .iter()
        .map(|p| [axes[0] * p[0], axes[1] * p[1], axes[2] * p[2]])
        .collect();
    build(stretched, &face_refs)
}
