//! Meshes for the unit tests.

mod uv_sphere;

use crate::geometry::vector::Vec3;
use crate::mesh::connectivity::Connectivity;
use uv_sphere::uv_sphere_triangles;

/// The octahedron's triangles on the vertices ±x (0, 1), ±y (2, 3), ±z (4, 5),
/// counter-clockwise seen from outside.
pub const OCTAHEDRON_TRIANGLES: [[u32; 3]; 8] = [
    [0, 2, 4],
    [2, 1, 4],
    [1, 3, 4],
    [3, 0, 4],
    [2, 0, 5],
    [1, 2, 5],
    [3, 1, 5],
    [0, 3, 5],
];

/// A closed triangulated sphere of `rings` × `segments` (poles at the
/// ends), of radius 1 + k · `wobble` with k = 0, …, 4 in a pattern
/// (irregular enough for a factorisation to form real supernodes).
pub fn sphere(rings: usize, segments: usize, wobble: f64) -> (Connectivity, Vec<Vec3>) {
    let mut positions = vec![[0.0, 0.0, 1.0]];
    for r in 1..rings {
        let polar = std::f64::consts::PI * r as f64 / rings as f64;
        for s in 0..segments {
            let azimuth = std::f64::consts::TAU * s as f64 / segments as f64;
            let radius = 1.0 + wobble * ((3 * r + 7 * s) % 5) as f64;
            positions.push([
                radius * polar.sin() * azimuth.cos(),
                radius * polar.sin() * azimuth.sin(),
                polar.cos(),
            ]);
        }
    }
    positions.push([0.0, 0.0, -1.0]);
    let faces = uv_sphere_triangles(rings, segments);
    let offsets: Vec<i64> = (0..=faces.len() as i64).map(|f| 3 * f).collect();
    let vertices: Vec<i64> = faces.concat();
    let c = Connectivity::from_csr(positions.len(), &offsets, &vertices).expect("a valid sphere");
    (c, positions)
}
