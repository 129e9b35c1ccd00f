//! The connectivity of a UV sphere, for the unit tests (`crate::test_meshes`)
//! and the integration tests (`tests/suite/common`, which include this file by its
//! path): it uses nothing but the standard library.

/// The triangles of a closed sphere of `rings` × `segments`, outward: vertex
/// 0 is the north pole, then rings r = 1, …, `rings` − 1 of `segments`
/// vertices each (vertex `1 + (r − 1) · segments + s`), then the south pole.
pub fn uv_sphere_triangles(rings: usize, segments: usize) -> Vec<[i64; 3]> {
    let south = (1 + (rings - 1) * segments) as i64;
    let ring = |r: usize, s: usize| (1 + (r - 1) * segments + s % segments) as i64;
    let mut faces = Vec::new();
    for s in 0..segments {
        faces.push([0, ring(1, s), ring(1, s + 1)]);
        faces.push([south, ring(rings - 1, s + 1), ring(rings - 1, s)]);
        for r in 1..rings - 1 {
            let (a, b) = (ring(r, s), ring(r, s + 1));
            let (c, d) = (ring(r + 1, s), ring(r + 1, s + 1));
            faces.push([a, c, d]);
            faces.push([a, d, b]);
        }
    }
    faces
}
