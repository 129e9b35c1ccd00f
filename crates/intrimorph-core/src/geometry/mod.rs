//! Per-element geometric quantities of a shape. Each formula exists once,
//! here; every other module (validation, metrics, interpolators) calls
//! these. Functions that run per frame write into caller-owned slices so
//! that evaluation allocates nothing.
//!
//! Sign conventions (docs/design.md §3.6): faces are counter-clockwise seen from
//! outside; the dihedral angle is the signed *bending* angle between the
//! two face normals about the edge tangent oriented counter-clockwise in
//! the first face — positive at a convex edge, negative at a reflex edge,
//! zero for coplanar faces.

pub mod angle;
pub mod cpu;
pub mod lanes;
pub mod rotation;
pub mod trig;
pub mod vector;

use crate::mesh::connectivity::Connectivity;
use crate::mesh::ids::{EdgeId, FaceId, HalfedgeId};
use lanes::{add3, cross3, dot3, scale3, sub3, Lanes, Triple};
use std::ops::Range;
use vector::{add, cross, dot, norm, normalize, scale, sub, Vec3};

/// Newell's vector of a polygon: its direction is the face normal and its
/// length twice the area, for any planar polygon, convex or not; for a
/// slightly non-planar polygon it is the normal of the best-fitting plane
/// in Newell's sense (independent of the starting vertex).
#[inline]
pub fn newell_vector(connectivity: &Connectivity, positions: &[Vec3], f: FaceId) -> Vec3 {
    let ring = connectivity.face_vertices(f);
    if ring.len() == 3 {
        let (a, b, c) = (
            positions[ring[0] as usize],
            positions[ring[1] as usize],
            positions[ring[2] as usize],
        );
        return cross(sub(b, a), sub(c, a));
    }
    // Relative to the first vertex: exact under translation and far better
    // conditioned for a face far from the origin.
    let origin = positions[ring[0] as usize];
    let mut sum = [0.0; 3];
    for i in 1..ring.len() - 1 {
        let p = sub(positions[ring[i] as usize], origin);
        let q = sub(positions[ring[i + 1] as usize], origin);
        sum = add(sum, cross(p, q));
    }
    sum
}

/// Unit outward normal of every face, shape (F,).
pub fn face_normals(connectivity: &Connectivity, positions: &[Vec3], out: &mut [Vec3]) {
    for (f, n) in out.iter_mut().enumerate() {
        *n = normalize(newell_vector(connectivity, positions, FaceId::new(f)));
    }
}

/// Area of every face.
pub fn face_areas(connectivity: &Connectivity, positions: &[Vec3], out: &mut [f64]) {
    for (f, a) in out.iter_mut().enumerate() {
        *a = 0.5 * norm(newell_vector(connectivity, positions, FaceId::new(f)));
    }
}

/// The vector along half-edge `h`, from its origin to its target.
#[inline]
pub fn halfedge_vector(connectivity: &Connectivity, positions: &[Vec3], h: HalfedgeId) -> Vec3 {
    sub(
        positions[connectivity.target(h).index()],
        positions[connectivity.origin(h).index()],
    )
}

/// Length of every edge.
pub fn edge_lengths(connectivity: &Connectivity, positions: &[Vec3], out: &mut [f64]) {
    for (e, l) in out.iter_mut().enumerate() {
        let h = connectivity.edge_halfedge(EdgeId::new(e));
        *l = norm(halfedge_vector(connectivity, positions, h));
    }
}

/// The signed bending angle `l_{b,a}` across the edge of half-edge `h`,
/// with b = face of `h` and a = face of its twin: the angle of the rotation
/// about `T_{b,a}` (the unit tangent of `h`, counter-clockwise in b) that
/// takes `N_b` to `N_a` (thesis Eq. 5.2). Symmetric: both half-edges of an
/// edge give the same value.
#[inline]
pub fn dihedral_angle(
    connectivity: &Connectivity,
    positions: &[Vec3],
    face_normals: &[Vec3],
    h: HalfedgeId,
) -> f64 {
    let tangent = normalize(halfedge_vector(connectivity, positions, h));
    let nb = face_normals[connectivity.face(h).index()];
    let na = face_normals[connectivity.face(connectivity.twin(h)).index()];
    dot(cross(nb, na), tangent).atan2(dot(nb, na))
}

/// The bending angle of the edge u → v between the triangles (u, v, p) and
/// (v, u, q) — the value of [`dihedral_angle`] for that configuration — and
/// its gradient with respect to u, v, p and q. The gradient is the classic
/// closed form (Bridson et al. 2003): the far vertices move the angle along
/// their face normals over their heights, and the edge's vertices take the
/// opposite of those, split by where p and q project onto the edge, so that
/// the four sum to zero (translation) and the angle ignores rotations.
/// Degenerate triangles give a zero gradient.
#[inline]
pub fn dihedral_angle_with_gradient(u: Vec3, v: Vec3, p: Vec3, q: Vec3) -> (f64, [Vec3; 4]) {
    let e = sub(v, u);
    let e2 = dot(e, e);
    let nb = cross(e, sub(p, u)); // |nb| = 2 area(u, v, p), outward
    let na = cross(sub(u, v), sub(q, v));
    let (nb2, na2) = (dot(nb, nb), dot(na, na));
    let length = e2.sqrt();
    let angle = dot(cross(nb, na), e).atan2(length * dot(nb, na));
    if nb2 == 0.0 || na2 == 0.0 || e2 == 0.0 {
        return (angle, [[0.0; 3]; 4]);
    }
    // Lifting p along its face's normal folds the edge towards a valley.
    let gp = scale(nb, -length / nb2);
    let gq = scale(na, -length / na2);
    let sp = dot(sub(p, u), e) / e2;
    let sq = dot(sub(q, u), e) / e2;
    let gu = add(scale(gp, sp - 1.0), scale(gq, sq - 1.0));
    let gv = add(scale(gp, -sp), scale(gq, -sq));
    (angle, [gu, gv, gp, gq])
}

/// Signed dihedral (bending) angle of every edge, in radians in (−π, π].
pub fn dihedral_angles(
    connectivity: &Connectivity,
    positions: &[Vec3],
    face_normals: &[Vec3],
    out: &mut [f64],
) {
    for (e, l) in out.iter_mut().enumerate() {
        let h = connectivity.edge_halfedge(EdgeId::new(e));
        *l = dihedral_angle(connectivity, positions, face_normals, h);
    }
}

/// Interior angle of every face corner, indexed by half-edge (the corner at
/// the origin of `h` in the face of `h`), in radians in (0, 2π): above π at
/// a reflex corner of a non-convex face.
pub fn interior_angles(
    connectivity: &Connectivity,
    positions: &[Vec3],
    face_normals: &[Vec3],
    out: &mut [f64],
) {
    for (h, angle) in out.iter_mut().enumerate() {
        let h = HalfedgeId::new(h);
        let to_next = halfedge_vector(connectivity, positions, h);
        let to_prev = scale(
            halfedge_vector(connectivity, positions, connectivity.prev(h)),
            -1.0,
        );
        let n = face_normals[connectivity.face(h).index()];
        let a = dot(cross(to_next, to_prev), n).atan2(dot(to_next, to_prev));
        *angle = if a <= 0.0 {
            a + std::f64::consts::TAU
        } else {
            a
        };
    }
}

/// Outface normal `e_{b,a} = T_{b,a} × N_b` of every half-edge: the unit
/// vector in face b's plane, perpendicular to the edge, pointing out of b
/// across it (b = the face of the half-edge).
pub fn outface_normals(
    connectivity: &Connectivity,
    positions: &[Vec3],
    face_normals: &[Vec3],
    out: &mut [Vec3],
) {
    for (h, e) in out.iter_mut().enumerate() {
        let h = HalfedgeId::new(h);
        let tangent = normalize(halfedge_vector(connectivity, positions, h));
        *e = cross(tangent, face_normals[connectivity.face(h).index()]);
    }
}

/// Signed volume and volume centroid of the closed surface, from the
/// tetrahedra that fan each face from its first vertex to a reference
/// point. The reference is the first vertex, so both are exactly
/// translation covariant and well conditioned far from the origin.
pub fn volume_and_centroid(connectivity: &Connectivity, positions: &[Vec3]) -> (f64, Vec3) {
    let reference = positions[0];
    let mut six_volume = 0.0;
    let mut moment = [0.0; 3];
    for f in 0..connectivity.face_count() {
        let ring = connectivity.face_vertices(FaceId::new(f));
        let p0 = sub(positions[ring[0] as usize], reference);
        for i in 1..ring.len() - 1 {
            let p = sub(positions[ring[i] as usize], reference);
            let q = sub(positions[ring[i + 1] as usize], reference);
            let (v, m) = fan_moment::<f64>(p0, p, q);
            six_volume += v;
            moment = add(moment, m);
        }
    }
    volume_and_centroid_from(reference, six_volume, moment)
}

/// One fan tetrahedron (corners relative to the reference): six times its
/// signed volume, and that times the sum of its corners (4 × its centroid,
/// the reference at 0).
#[inline(always)]
fn fan_moment<L: Lanes>(p0: Triple<L>, p: Triple<L>, q: Triple<L>) -> (L, Triple<L>) {
    let v = dot3(p0, cross3(p, q));
    (v, scale3(add3(add3(p0, p), q), v))
}

fn volume_and_centroid_from(reference: Vec3, six_volume: f64, moment: Vec3) -> (f64, Vec3) {
    let volume = six_volume / 6.0;
    let centroid = if six_volume != 0.0 {
        add(reference, scale(moment, 1.0 / (4.0 * six_volume)))
    } else {
        reference
    };
    (volume, centroid)
}

/// The fan triangles of every face, laid out for lanes: for each, the
/// offsets (3 × vertex id) of its three corners' coordinates. For the
/// volume centroid of every frame of an interpolator, where it is a tenth of
/// the time.
#[derive(Debug, Clone, Default)]
pub struct FanTriangles {
    corners: [Vec<u32>; 3],
    vertex_count: usize,
}

impl FanTriangles {
    pub fn new(connectivity: &Connectivity) -> FanTriangles {
        let mut corners: [Vec<u32>; 3] = Default::default();
        for f in 0..connectivity.face_count() {
            let ring = connectivity.face_vertices(FaceId::new(f));
            for i in 1..ring.len() - 1 {
                for (corner, v) in corners.iter_mut().zip([ring[0], ring[i], ring[i + 1]]) {
                    corner.push(lanes::interleaved_offset(v));
                }
            }
        }
        FanTriangles {
            corners,
            vertex_count: connectivity.vertex_count(),
        }
    }

    /// [`volume_and_centroid`] of `positions` (same connectivity), in
    /// eight-lane vectors where the CPU has them.
    pub fn volume_and_centroid(&self, positions: &[Vec3]) -> (f64, Vec3) {
        #[cfg(target_arch = "x86_64")]
        if lanes::wide_lanes_available() {
            #[target_feature(enable = "avx512f,avx512vl,avx512dq,fma")]
            fn wide(fan: &FanTriangles, positions: &[Vec3]) -> (f64, Vec3) {
                fan.volume_and_centroid_in::<lanes::Wide>(positions)
            }
            // SAFETY: the CPU has the features, checked just above.
            return unsafe { wide(self, positions) };
        }
        self.volume_and_centroid_in::<f64>(positions)
    }

    #[inline(always)]
    fn volume_and_centroid_in<L: Lanes>(&self, positions: &[Vec3]) -> (f64, Vec3) {
        let count = self.corners[0].len();
        assert_eq!(
            positions.len(),
            self.vertex_count,
            "positions of this connectivity"
        );
        let reference = positions[0];
        let wide = count - count % L::WIDTH;
        // SAFETY: both ranges are within the triangles, and every offset is
        // that of a vertex of the connectivity (checked above).
        let (v0, m0) = unsafe { self.sums::<L>(positions, 0..wide) };
        let (v1, m1) = unsafe { self.sums::<f64>(positions, wide..count) };
        volume_and_centroid_from(reference, v0 + v1, add(m0, m1))
    }

    /// The sums of [`fan_moment`] over the triangles of `range`, whose
    /// length is a multiple of `L::WIDTH`.
    ///
    /// # Safety
    /// `range` is within the triangles, the offsets within `positions`.
    #[inline(always)]
    unsafe fn sums<L: Lanes>(&self, positions: &[Vec3], range: Range<usize>) -> (f64, Vec3) {
        let base = positions.as_ptr().cast::<f64>();
        let origin = positions[0].map(L::splat);
        let mut six_volume = L::splat(0.0);
        let mut moment = [L::splat(0.0); 3];
        for i in range.step_by(L::WIDTH) {
            let mut corners = [[L::splat(0.0); 3]; 3];
            for (point, corner) in corners.iter_mut().zip(&self.corners) {
                // SAFETY: the caller's contract.
                unsafe {
                    let (k, _) = L::load_index(corner.as_ptr().add(i), u32::MAX);
                    *point = sub3(lanes::gather_interleaved(base, k), origin);
                }
            }
            let [p0, p, q] = corners;
            let (v, m) = fan_moment(p0, p, q);
            six_volume = six_volume.add(v);
            moment = add3(moment, m);
        }
        (six_volume.sum(), moment.map(L::sum))
    }
}

/// Signed volume enclosed by the surface.
pub fn volume(connectivity: &Connectivity, positions: &[Vec3]) -> f64 {
    volume_and_centroid(connectivity, positions).0
}

/// Total surface area.
pub fn surface_area(connectivity: &Connectivity, positions: &[Vec3]) -> f64 {
    (0..connectivity.face_count())
        .map(|f| 0.5 * norm(newell_vector(connectivity, positions, FaceId::new(f))))
        .sum()
}

/// Largest distance between two vertices of face `f`.
pub fn face_diameter(connectivity: &Connectivity, positions: &[Vec3], f: FaceId) -> f64 {
    let ring = connectivity.face_vertices(f);
    let mut d2: f64 = 0.0;
    for (i, &a) in ring.iter().enumerate() {
        for &b in &ring[i + 1..] {
            let d = sub(positions[a as usize], positions[b as usize]);
            d2 = d2.max(dot(d, d));
        }
    }
    d2.sqrt()
}

/// Non-planarity of face `f`: the largest distance of its vertices from its
/// best-fit plane (through the vertex mean, normal to Newell's vector),
/// divided by the face's diameter. Zero for every triangle.
pub fn face_nonplanarity(connectivity: &Connectivity, positions: &[Vec3], f: FaceId) -> f64 {
    let ring = connectivity.face_vertices(f);
    if ring.len() == 3 {
        return 0.0;
    }
    let n = normalize(newell_vector(connectivity, positions, f));
    let mut mean = [0.0; 3];
    for &v in ring {
        mean = add(mean, positions[v as usize]);
    }
    mean = scale(mean, 1.0 / ring.len() as f64);
    let off = ring
        .iter()
        .map(|&v| dot(n, sub(positions[v as usize], mean)).abs())
        .fold(0.0, f64::max);
    let diameter = face_diameter(connectivity, positions, f);
    if diameter > 0.0 {
        off / diameter
    } else {
        0.0
    }
}

/// Non-planarity of every face (see [`face_nonplanarity`]).
pub fn face_nonplanarities(connectivity: &Connectivity, positions: &[Vec3], out: &mut [f64]) {
    for (f, x) in out.iter_mut().enumerate() {
        *x = face_nonplanarity(connectivity, positions, FaceId::new(f));
    }
}

/// Axis-aligned bounding box (min, max).
pub fn bounding_box(positions: &[Vec3]) -> (Vec3, Vec3) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in positions {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

/// Every face's perpendicular distance from `centre` (the connected EDI's μ,
/// thesis Def. 4.6): its normal dotted with its mean vertex minus the centre.
pub fn face_distances(
    connectivity: &Connectivity,
    positions: &[Vec3],
    normals: &[Vec3],
    centre: Vec3,
) -> Vec<f64> {
    (0..connectivity.face_count())
        .map(|f| {
            let vertices = connectivity.face_vertices(FaceId::new(f));
            let sum = vertices
                .iter()
                .fold([0.0; 3], |s, &v| vector::add(s, positions[v as usize]));
            let point = vector::scale(sum, 1.0 / vertices.len() as f64);
            vector::dot(normals[f], vector::sub(point, centre))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_meshes::sphere;

    fn assert_same_volume_and_centroid(c: &Connectivity, positions: &[Vec3]) {
        let (volume, centroid) = volume_and_centroid(c, positions);
        let (fan_volume, fan_centroid) = FanTriangles::new(c).volume_and_centroid(positions);
        assert!((volume - fan_volume).abs() <= 1e-12 * volume.abs());
        assert!(norm(sub(centroid, fan_centroid)) <= 1e-12 * (1.0 + norm(centroid)));
    }

    /// The fan in lanes (eight at a time where the CPU has them, the rest
    /// one by one) sums what the plain loop sums, for triangles and for
    /// larger faces, near and far from the origin.
    #[test]
    fn fan_triangles_give_the_volume_and_centroid() {
        let (c, points) = sphere(13, 17, 0.05);
        for shift in [[0.0; 3], [300.0, -20.0, 7.0]] {
            let moved: Vec<Vec3> = points.iter().map(|&p| add(p, shift)).collect();
            assert_same_volume_and_centroid(&c, &moved);
        }
        let cube: Vec<Vec3> = (0..8)
            .map(|k| {
                [
                    (k & 1) as f64,
                    (k >> 1 & 1) as f64 * 2.0,
                    (k >> 2) as f64 * 3.0,
                ]
            })
            .collect();
        let faces = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let offsets: Vec<i64> = (0..=6).map(|f| 4 * f).collect();
        let c = Connectivity::from_csr(8, &offsets, &faces.concat()).expect("a valid cube");
        let (volume, centroid) = FanTriangles::new(&c).volume_and_centroid(&cube);
        assert!((volume - 6.0).abs() < 1e-12, "volume {volume}");
        assert!(norm(sub(centroid, [0.5, 1.0, 1.5])) < 1e-12);
        assert_same_volume_and_centroid(&c, &cube);
    }
}
