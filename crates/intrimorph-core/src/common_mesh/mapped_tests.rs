//! The tests of [`super`], B's embedding through a map (docs/different-connectivity.md §2.4).

use super::chart::complement_pole;
use super::*;
use crate::geometry::vector::cross;
use crate::test_meshes::sphere;

/// A UV sphere's unit points (a bijective embedding) and its triangles.
fn embedded_sphere() -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let (c, positions) = sphere(24, 32, 0.0);
    let triangles = (0..c.face_count())
        .map(|f| {
            let ring = c.face_vertices(FaceId::new(f));
            [ring[0], ring[1], ring[2]]
        })
        .collect();
    (positions.iter().map(|&p| normalize(p)).collect(), triangles)
}

#[test]
fn folds_are_untangled_into_a_bijection_and_the_rest_is_kept() {
    let (mut points, triangles) = embedded_sphere();
    let original = points.clone();
    assert!(validity(&points, &triangles).is_bijective());
    // Two vertices pushed past a neighbour along their ring: their stars fold.
    for (v, towards) in [(200usize, 202usize), (500, 497)] {
        points[v] = normalize(add(scale(original[v], 0.2), scale(original[towards], 0.8)));
    }
    let folded = (0..triangles.len())
        .filter(|&k| !positive(&points, triangles[k]))
        .count();
    assert!(folded > 0);
    let report = untangle(&mut points, &triangles).expect("untangled");
    assert_eq!(report.inverted, folded);
    assert!(validity(&points, &triangles).is_bijective());
    // Far from the folds nothing moved, bit for bit.
    let unchanged = (0..points.len())
        .filter(|&v| points[v] == original[v] || points[v] == normalize(original[v]))
        .count();
    assert!(report.moved < points.len() / 4, "{report:?}");
    assert!(unchanged >= points.len() - report.moved);
}

#[test]
fn a_bijection_is_left_as_it_is() {
    let (mut points, triangles) = embedded_sphere();
    let original = points.clone();
    let report = untangle(&mut points, &triangles).expect("already bijective");
    assert_eq!((report.inverted, report.moved), (0, 0));
    assert_eq!(points, original);
}

#[test]
fn preimages_at_a_vertex_take_its_point_once_and_the_others_stay_inside() {
    let (points, triangles) = embedded_sphere();
    let embedding = SphereEmbedding {
        points: points.clone(),
        triangles: triangles.clone(),
        source_face: (0..triangles.len() as u32).collect(),
        start_face: 0,
        steiner: points.len() as u32,
    };
    let corners = triangles[20];
    let at = |weights| Preimage { corners, weights };
    let mapped = mapped_points(
        &embedding,
        &points,
        &[
            at([1.0, 0.0, 0.0]),
            at([1.0 - 1e-9, 1e-9, 0.0]),
            at([0.0, 1.0 - 1e-7, 1e-7]),
            at([0.5, 0.5, 0.0]),
        ],
    );
    let (first, second) = (corners[0] as usize, corners[1] as usize);
    assert_eq!(mapped[0], points[first]);
    assert_ne!(mapped[1], points[first]);
    assert_eq!(mapped[2], points[second]);
    // Off the edge: strictly inside the triangle, on the sphere.
    let p = corners.map(|c| points[c as usize]);
    for m in &mapped[1..2]
        .iter()
        .chain(&mapped[3..])
        .copied()
        .collect::<Vec<_>>()
    {
        for k in 0..3 {
            assert!(orientation(*m, p[(k + 1) % 3], p[(k + 2) % 3]) > 0.0);
        }
    }
}

/// A's UV sphere embedded by its own directions, its southern hemisphere
/// crowded towards the pole (in stereographic coordinates from the north
/// pole, radius r < 1 becomes r⁸; azimuths kept, so every triangle stays
/// positive): the triangles at the south pole 4e-7 across, like A's
/// fingers on SMPL's embedding (edges of 3e-7).
fn crowded_embedding(a: &Mesh) -> SphereEmbedding {
    let split = split_into_triangles(a.connectivity(), a.positions()).expect("a sphere");
    let crowded: Vec<Vec3> = a
        .positions()
        .iter()
        .map(|&p| {
            let p = normalize(p);
            if p[2] > 0.0 {
                return p;
            }
            let r = (p[0] * p[0] + p[1] * p[1]).sqrt() / (1.0 - p[2]);
            if r == 0.0 {
                return p;
            }
            let (u, v) = (p[0] / (1.0 - p[2]), p[1] / (1.0 - p[2]));
            let shrink = r.powi(7);
            let (u, v) = (u * shrink, v * shrink);
            let s = u * u + v * v;
            [2.0 * u, 2.0 * v, s - 1.0].map(|x| x / (s + 1.0))
        })
        // Turned away from the axes: next to the pole two coordinates are
        // tiny, and so are the determinants' rounding errors.
        .map(|p| crate::geometry::rotation::rotate(normalize([1.0, 2.0, 3.0]), 1.0, p))
        .collect();
    let t = &split.connectivity;
    let ring = t.face_vertices(FaceId::new(0));
    let centre = normalize(
        ring.iter()
            .fold([0.0; 3], |sum, &v| add(sum, crowded[v as usize])),
    );
    stellated(t, &split.source_face, 0, crowded, centre)
}

/// Each of `b`'s vertices' point of `a` (a convex polyhedron around the
/// origin) in the direction of the vertex, with every barycentric weight
/// below `on_edge` set to exactly 0: the preimage lies on A's edge (or at
/// its vertex), as 828 of SMPL's registered preimages did.
fn preimages_on_edges(a: &Mesh, b: &Mesh, on_edge: f64) -> Vec<Preimage> {
    let x = a.positions();
    let c = a.connectivity();
    b.positions()
        .iter()
        .map(|&q| {
            (0..c.face_count())
                .find_map(|f| {
                    let corners = c.face_vertices(FaceId::new(f));
                    let corners = [corners[0], corners[1], corners[2]];
                    let p = corners.map(|v| x[v as usize]);
                    let d = [0, 1, 2].map(|k| dot(q, cross(p[(k + 1) % 3], p[(k + 2) % 3])));
                    if d.iter().any(|&w| w < 0.0) {
                        return None;
                    }
                    let sum: f64 = d.iter().sum();
                    let mut weights = d.map(|w| w / sum);
                    weights.iter_mut().for_each(|w| {
                        if *w < on_edge {
                            *w = 0.0
                        }
                    });
                    let kept: f64 = weights.iter().sum();
                    Some(Preimage {
                        corners,
                        weights: weights.map(|w| w / kept),
                    })
                })
                .expect("a ray from the centre meets a convex polyhedron")
        })
        .collect()
}

/// The mechanism behind issue 22's refused SMPL file: B's vertices mapped
/// onto A's arcs in a crowded part of A's sphere, where the determinants
/// of the central projection are near 1e-15 and their floating-point
/// values have few right digits. The common mesh must pass the validation
/// a loaded file gets (every face the right way round), not only the
/// overlay's own.
#[test]
fn preimages_on_crowded_arcs_give_a_common_mesh_that_validates_as_a_file() {
    use crate::correspondence::{Correspondence, Side};
    let mesh = |(c, positions): (crate::mesh::Connectivity, Vec<Vec3>)| {
        let faces: Vec<i64> = (0..c.face_count())
            .flat_map(|f| c.face_vertices(FaceId::new(f)).to_vec())
            .map(i64::from)
            .collect();
        let offsets: Vec<i64> = (0..=c.face_count() as i64).map(|f| 3 * f).collect();
        Mesh::from_csr(positions, &offsets, &faces)
            .expect("a sphere")
            .0
    };
    let a = mesh(sphere(10, 14, 0.0));
    let b = mesh(sphere(23, 31, 0.01));
    let a_embedding = crowded_embedding(&a);
    let verdict = validity(&a_embedding.points, &a_embedding.triangles);
    assert!(verdict.is_bijective(), "{verdict:?}");
    let preimages = preimages_on_edges(&a, &b, 0.25);
    let on_arcs = preimages
        .iter()
        .filter(|p| p.weights.iter().filter(|&&w| w == 0.0).count() == 1)
        .count();
    assert!(on_arcs > b.vertex_count() / 4, "{on_arcs}");
    let (b_embedding, _) = mapped_embedding(&b, &a_embedding, &preimages, &[]).expect("untangled");
    let m = super::super::overlay::overlay(
        &a_embedding.points,
        &a_embedding.triangles,
        &b_embedding.points,
        &b_embedding.triangles,
    )
    .expect("an overlay");
    let (built, _) =
        super::super::common_mesh(&m, &a, &a_embedding, &b, &b_embedding, None).expect("M");
    let g = built.super_graph();
    let corners: Vec<i64> = (0..g.face_count())
        .flat_map(|f| g.face_vertices(FaceId::new(f)).to_vec())
        .map(i64::from)
        .collect();
    let offsets: Vec<i64> = (0..=g.face_count() as i64).map(|f| 3 * f).collect();
    let loaded = Correspondence::new(
        g.vertex_count(),
        &offsets,
        &corners,
        built.map(Side::A).to_vec(),
        built.map(Side::B).to_vec(),
        &a,
        &b,
    );
    assert!(loaded.is_ok(), "{:?}", loaded.err());
}

/// A UV sphere's points with a disk mirrored inside a strong twist (in the
/// gnomonic chart at (1, 0, 0), a quarter of a turn at radius 0.25 of 0.5,
/// four half-turns at the centre; the twist alone is a bijection): the
/// mirrored disk's triangles are inverted and the region around them is
/// bent into a spiral, far from convex in the chart.
fn twisted_fold() -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let (c, positions) = sphere(80, 120, 0.0);
    let triangles = (0..c.face_count())
        .map(|f| {
            let ring = c.face_vertices(FaceId::new(f));
            [ring[0], ring[1], ring[2]]
        })
        .collect();
    let centre = [1.0, 0.0, 0.0];
    let (ex, ey) = ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0]);
    let (offset, disk, twist_radius) = (0.2, 0.1, 0.5);
    let points = positions
        .iter()
        .map(|&p| {
            let p = normalize(p);
            let height = dot(p, centre);
            if height < 0.3 {
                return p;
            }
            let (mut x, y) = (dot(p, ex) / height, dot(p, ey) / height);
            if ((x - offset) * (x - offset) + y * y).sqrt() < disk {
                x = 2.0 * offset - x;
            }
            let r = (x * x + y * y).sqrt();
            if r >= twist_radius {
                return p;
            }
            let angle = 4.0 * std::f64::consts::PI * (1.0 - r / twist_radius).powi(2);
            let (x, y) = (
                x * angle.cos() - y * angle.sin(),
                x * angle.sin() + y * angle.cos(),
            );
            normalize(add(centre, add(scale(ex, x), scale(ey, y))))
        })
        .collect();
    (points, triangles)
}

#[test]
fn the_convex_growth_untangles_a_fold_in_a_spiral_on_its_own() {
    let (mut points, triangles) = twisted_fold();
    let mapped = points.clone();
    let folded = (0..triangles.len())
        .filter(|&k| !positive(&points, triangles[k]))
        .count();
    assert!(folded > 100, "{folded}");
    let adjacency = Adjacency::new(points.len(), &triangles);
    let mut moved = vec![false; points.len()];
    let attempts = convexified(
        &mut points,
        &mapped,
        &triangles,
        &adjacency,
        &mut moved,
        Reach::Hemisphere,
    )
    .expect("convex regions");
    assert!(attempts >= 1);
    let verdict = validity(&points, &triangles);
    assert!(verdict.is_bijective(), "{verdict:?}");
    // Only the grown regions moved; each grown region's boundary is convex,
    // so it reached past the fold into the spiral but not round the sphere.
    let count = moved.iter().filter(|&&m| m).count();
    assert!(count < points.len() / 10, "{count}");
    for v in 0..points.len() {
        if !moved[v] {
            assert_eq!(points[v], mapped[v]);
        }
    }
}

#[test]
fn a_region_with_a_hole_or_a_reflex_corner_is_not_convex() {
    let (points, triangles) = embedded_sphere();
    let adjacency = Adjacency::new(points.len(), &triangles);
    // A ring of the sphere's vertices around one: its star, a convex disk.
    let centre = 400usize;
    let mut free = vec![false; points.len()];
    free[centre] = true;
    let star = vec![centre as u32];
    assert_eq!(
        not_convex(
            &points,
            &triangles,
            &adjacency,
            &free,
            &star,
            Reach::Hemisphere
        ),
        Some(Vec::new())
    );
    // The star's ring and the ring around it, without the centre: an
    // annulus, whose inner loop (the centre) is a hole that grows.
    let ring: Vec<u32> = adjacency.neighbours_of(centre).to_vec();
    let mut annulus = vec![false; points.len()];
    for &v in &ring {
        for &u in adjacency.neighbours_of(v as usize) {
            annulus[u as usize] = u as usize != centre;
        }
    }
    let component = components(&annulus, &adjacency);
    assert_eq!(component.len(), 1);
    let grow = not_convex(
        &points,
        &triangles,
        &adjacency,
        &annulus,
        &component[0],
        Reach::Hemisphere,
    )
    .expect("charted");
    assert!(grow.contains(&(centre as u32)), "{grow:?}");
}

/// A UV sphere's points with a cap of `degrees` radius around the unit
/// `centre` mirrored across the plane through it normal to `mirror`
/// (perpendicular to `centre`): every triangle inside the cap is inverted,
/// and past 90° the ring around the cap lies beyond a hemisphere of its
/// centre, so no gnomonic chart holds the region.
fn mirrored_cap(degrees: f64, centre: Vec3, mirror: Vec3) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let (mut points, triangles) = embedded_sphere();
    let edge = degrees.to_radians().cos();
    for p in &mut points {
        if dot(*p, centre) > edge {
            *p = sub(*p, scale(mirror, 2.0 * dot(*p, mirror)));
        }
    }
    (points, triangles)
}

#[test]
fn a_fold_past_a_hemisphere_refused_in_gnomonic_charts_untangles_in_stereographic_ones() {
    let (mut points, triangles) = mirrored_cap(
        100.0,
        normalize([1.0, 1.0, 1.0]),
        normalize([1.0, -1.0, 0.0]),
    );
    let mapped = points.clone();
    let folded = (0..triangles.len())
        .filter(|&k| !positive(&points, triangles[k]))
        .count();
    assert!(folded > triangles.len() / 3, "{folded}");
    // Within a hemisphere's reach the rounds leave it folded and the convex
    // growth refuses it.
    let adjacency = Adjacency::new(points.len(), &triangles);
    let mut moved = vec![false; points.len()];
    let mut report = Untangling::default();
    let reach = Reach::Hemisphere;
    let rounds = untangled_in_rounds(
        &mut points,
        &mapped,
        &triangles,
        &adjacency,
        &mut report,
        &mut moved,
        reach,
    );
    assert!(!rounds);
    points.copy_from_slice(&mapped);
    let refusal = convexified(
        &mut points,
        &mapped,
        &triangles,
        &adjacency,
        &mut moved,
        reach,
    )
    .expect_err("beyond a hemisphere");
    assert!(refusal.contains("hemisphere"), "{refusal}");
    // The whole untangling goes on beyond them, to a bijection, in the
    // stereographic rounds (not the convex growth after them).
    let mut points = mapped.clone();
    let report = untangle(&mut points, &triangles).expect("untangled");
    assert!(report.rounds > ROUNDS, "{report:?}");
    assert!(report.rounds <= 2 * ROUNDS, "{report:?}");
    assert_eq!(report.inverted, folded);
    let verdict = validity(&points, &triangles);
    assert!(verdict.is_bijective(), "{verdict:?}");
    // Outside the freed regions nothing moved.
    let kept = (0..points.len())
        .filter(|&v| points[v] == mapped[v])
        .count();
    assert!(kept >= points.len() - report.moved, "{report:?}");
}

#[test]
fn the_stereographic_chart_lifts_back_its_points_and_keeps_the_orientation() {
    let pole = normalize([0.3, -0.5, 0.8]);
    let chart = Chart::stereographic(pole);
    let (points, triangles) = embedded_sphere();
    for &p in &points {
        if dot(p, pole) > 0.9 {
            continue;
        }
        let back = chart.point(chart.at(p));
        let d = sub(back, p);
        assert!(dot(d, d).sqrt() < 1e-12, "{p:?} -> {back:?}");
    }
    // Conformal and oriented as seen from outside: the sphere's small
    // triangles away from the pole are positive in the chart too.
    for t in triangles {
        if t.iter().any(|&v| dot(points[v as usize], pole) > 0.5) {
            continue;
        }
        let [a, b, c] = t.map(|v| chart.at(points[v as usize]));
        let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        assert!(area > 0.0, "{t:?}");
    }
}

#[test]
fn mirrored_caps_past_a_hemisphere_untangle_in_the_stereographic_rounds() {
    // A region larger than a hemisphere with a compact boundary: its gnomonic
    // chart would be centred on its complement and fold all of it.
    let axes = [
        (normalize([1.0, 1.0, 1.0]), normalize([1.0, -1.0, 0.0])),
        (normalize([0.2, -0.3, 0.9]), normalize([0.0, 0.9, 0.3])),
    ];
    for (centre, mirror) in axes {
        for degrees in [95.0, 110.0, 130.0] {
            let (mut points, triangles) = mirrored_cap(degrees, centre, mirror);
            let mapped = points.clone();
            let adjacency = Adjacency::new(points.len(), &triangles);
            let mut moved = vec![false; points.len()];
            let mut report = Untangling::default();
            let untangled = untangled_in_rounds(
                &mut points,
                &mapped,
                &triangles,
                &adjacency,
                &mut report,
                &mut moved,
                Reach::Sphere,
            );
            assert!(untangled, "{degrees}° about {centre:?}: {report:?}");
            let verdict = validity(&points, &triangles);
            assert!(
                verdict.is_bijective(),
                "{degrees}° about {centre:?}: {verdict:?}"
            );
        }
    }
}

#[test]
fn the_complement_pole_stays_clear_of_the_boundary_points() {
    let (mut points, triangles) = embedded_sphere();
    let adjacency = Adjacency::new(points.len(), &triangles);
    let centre = 400usize;
    let mut free = vec![false; points.len()];
    free[centre] = true;
    let boundary: Vec<u32> = adjacency.neighbours_of(centre).to_vec();
    let deepest = complement_pole(&points, &adjacency, &free, &boundary).expect("a pole");
    // A folded map put a boundary vertex's point onto the deepest vertex's:
    // the chart from there would divide by zero at that boundary point.
    points[boundary[0] as usize] = deepest;
    let pole = complement_pole(&points, &adjacency, &free, &boundary).expect("another pole");
    assert_ne!(pole, deepest);
    let chart = Chart::stereographic(pole);
    for &v in &boundary {
        let d = normalize(points[v as usize]);
        assert!(1.0 - dot(d, pole) >= 1e-2, "{v}");
        let x = chart.at(points[v as usize]);
        assert!(x.iter().all(|c| c.is_finite()), "{v}: {x:?}");
        let back = sub(chart.point(x), d);
        assert!(dot(back, back).sqrt() < 1e-9, "{v}");
    }
}
