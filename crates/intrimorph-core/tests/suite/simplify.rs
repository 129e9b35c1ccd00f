//! Simplification keeps a valid mesh: the result is a closed genus-zero
//! triangle mesh facing outwards, it meets the face-count target, and its
//! collapse map is a valid general correspondence from the input to it.

use crate::common::*;
use intrimorph_core::correspondence::simplify::simplify;
use intrimorph_core::correspondence::{Correspondence, SurfacePoint};
use intrimorph_core::{Mesh, MeshError, VertexId};
use proptest::prelude::*;

fn simplified(mesh: &Mesh, target: usize) -> (Mesh, Vec<u32>) {
    let result = simplify(mesh, target).expect("a triangle mesh");
    let faces: Vec<Vec<i64>> = result
        .faces
        .iter()
        .map(|f| f.iter().map(|&v| v as i64).collect())
        .collect();
    let borrowed: Vec<&[i64]> = faces.iter().map(|f| f.as_slice()).collect();
    let (offsets, corners) = csr(&borrowed);
    let (out, report) = Mesh::from_csr(result.positions, &offsets, &corners)
        .expect("the simplified mesh is a valid closed genus-zero mesh");
    assert!(!report.flipped, "the simplified mesh faces outwards");
    (out, result.vertex_map)
}

proptest! {
    #![proptest_config(seeded(16))]

    #[test]
    fn the_result_is_valid_meets_the_target_and_the_map_corresponds(
        radii in prop::collection::vec(0.7f64..1.3, 3..8),
        target in 8usize..60,
    ) {
        let mesh = star_sphere(6, 8, &radii);
        let (out, vertex_map) = simplified(&mesh, target);
        // Each collapse removes two faces; a bumpy sphere has collapses to spare.
        prop_assert!(out.face_count() <= target && out.face_count() + 2 > target,
            "{} faces for a target of {target}", out.face_count());
        let c = out.connectivity();
        prop_assert_eq!(c.vertex_count() + c.face_count(), c.edge_count() + 2);

        prop_assert_eq!(vertex_map.len(), mesh.vertex_count());
        let identity: Vec<SurfacePoint> = (0..mesh.vertex_count() as u32)
            .map(|v| SurfacePoint::Vertex(VertexId(v)))
            .collect();
        let collapse: Vec<SurfacePoint> = vertex_map
            .iter()
            .map(|&v| SurfacePoint::Vertex(VertexId(v)))
            .collect();
        let faces: Vec<Vec<i64>> = (0..mesh.face_count())
            .map(|f| mesh.connectivity().face_vertices(intrimorph_core::FaceId::new(f))
                .iter().map(|&v| v as i64).collect())
            .collect();
        let borrowed: Vec<&[i64]> = faces.iter().map(|f| f.as_slice()).collect();
        let (offsets, corners) = csr(&borrowed);
        let correspondence = Correspondence::new(
            mesh.vertex_count(), &offsets, &corners, identity, collapse, &mesh, &out,
        );
        prop_assert!(correspondence.is_ok(), "{:?}", correspondence.err());
    }
}

#[test]
fn a_target_above_the_face_count_changes_nothing() {
    let mesh = star_sphere(4, 6, &[1.0, 1.2, 0.9]);
    let (out, vertex_map) = simplified(&mesh, mesh.face_count());
    assert!(bitwise_equal(out.positions(), mesh.positions()));
    assert_eq!(
        vertex_map,
        (0..mesh.vertex_count() as u32).collect::<Vec<_>>()
    );
}

#[test]
fn a_tetrahedron_cannot_be_simplified_further() {
    let (out, _) = simplified(&tetrahedron(), 0);
    assert_eq!(out.face_count(), 4);
}

#[test]
fn polygons_are_refused_by_name() {
    match simplify(&cube(), 6) {
        Err(MeshError::MethodNotApplicable { method, reason }) => {
            assert_eq!(method, "lod");
            assert!(reason.contains("triangle meshes"), "{reason}");
        }
        other => panic!(
            "a cube of quads is refused: {:?}",
            other.map(|s| s.faces.len())
        ),
    }
}
