//! The coarse-to-fine spherical embedding (docs/different-connectivity.md
//! §1.3, after Praun–Hoppe): where the Tutte start is crowded beyond what
//! its improvement can undo (random hulls, long protrusions), the mesh is
//! simplified by half-edge collapses down to a tetrahedron, the tetrahedron
//! is put on the sphere, and the vertices come back in reverse order, each
//! next to the vertex it was collapsed into, inside its ring's kernel: the
//! new triangles are positive (decided exactly) for a small enough offset,
//! which a valid spot always has. After each round of re-insertions every
//! vertex is moved towards the average of its neighbours as far as its
//! triangles stay positive, so that each level starts spread out.

use super::embedding::{orientation, SphereEmbedding};
use crate::geometry::vector::{add, cross, dot, norm, normalize, scale, sub, Vec3};
use crate::mesh::{Connectivity, FaceId, MeshError};

/// One half-edge collapse: `v` went into `u`; `ring` is v's ring then,
/// counter-clockwise, starting with u.
struct Collapse {
    v: u32,
    ring: Vec<u32>,
}

/// How each level is relaxed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Relaxation {
    /// Towards the neighbours' average: a harmonic map,
    /// which keeps near-isometric pairs (one surface, two meshings) alike,
    /// but crowds long protrusions exponentially.
    Uniform,
    /// Towards the triangles too large on the sphere for their part of the
    /// surface: protrusions are not crowded.
    AreaWeighted,
}

/// Relaxation sweeps after each round of re-insertions.
const SWEEPS: usize = 3;

/// The coarse-to-fine embedding of `c` (positions `reference` split its
/// polygons), in the form of [`super::embedding::tutte_embedding`]'s: the
/// start triangle stellated by a Steiner vertex at its centroid.
pub fn coarse_to_fine_embedding(
    c: &Connectivity,
    reference: &[Vec3],
    relaxation: Relaxation,
) -> Result<SphereEmbedding, MeshError> {
    coarse_to_fine_on(
        &super::embedding::split_into_triangles(c, reference)?,
        reference,
        relaxation,
    )
}

/// [`coarse_to_fine_embedding`] of a mesh already split into triangles.
pub(crate) fn coarse_to_fine_on(
    triangles: &super::embedding::Triangles,
    reference: &[Vec3],
    relaxation: Relaxation,
) -> Result<SphereEmbedding, MeshError> {
    let t = &triangles.connectivity;
    let n = t.vertex_count();
    let mut rings = counter_clockwise_rings(t);
    let mut alive = vec![true; n];
    let mut remaining = n;
    let mut rounds: Vec<Vec<Collapse>> = Vec::new();
    let mut length = vec![0.0; n];
    while remaining > 4 {
        let mut locked = vec![false; n];
        let mut round = Vec::new();
        let mut order: Vec<u32> = (0..n as u32).filter(|&v| alive[v as usize]).collect();
        // Short edges first, so that coarse levels keep the shape's layout
        // (each vertex's shortest edge measured once, not per comparison).
        for &v in &order {
            length[v as usize] = shortest(reference, &rings[v as usize], v);
        }
        order.sort_by(|&x, &y| length[x as usize].total_cmp(&length[y as usize]));
        for v in order {
            if remaining <= 4 {
                break;
            }
            if locked[v as usize] {
                continue;
            }
            let mut candidates: Vec<u32> = rings[v as usize].clone();
            candidates.sort_by(|&a, &b| {
                let d = |u: u32| norm(sub(reference[u as usize], reference[v as usize]));
                d(a).total_cmp(&d(b))
            });
            let Some(u) = candidates
                .into_iter()
                .find(|&u| !locked[u as usize] && collapsible(&rings, v, u))
            else {
                continue;
            };
            let ring = rotated_to(&rings[v as usize], u);
            locked[v as usize] = true;
            for &w in &ring {
                locked[w as usize] = true;
            }
            collapse(&mut rings, v, &ring);
            alive[v as usize] = false;
            remaining -= 1;
            round.push(Collapse { v, ring });
        }
        if round.is_empty() {
            return Err(fail(
                "the mesh could not be simplified to a tetrahedron by collapses".into(),
            ));
        }
        rounds.push(round);
    }
    // The tetrahedron on the sphere: its four vertices at a regular
    // tetrahedron's, the orientation taken from one of its triangles.
    let base: Vec<u32> = (0..n as u32).filter(|&v| alive[v as usize]).collect();
    let mut points = vec![[0.0; 3]; n];
    let regular = [
        [1.0, 1.0, 1.0],
        [1.0, -1.0, -1.0],
        [-1.0, 1.0, -1.0],
        [-1.0, -1.0, 1.0],
    ];
    for (k, &v) in base.iter().enumerate() {
        points[v as usize] = normalize(regular[k]);
    }
    let (a, ring) = (base[0], &rings[base[0] as usize]);
    if orientation(
        points[a as usize],
        points[ring[0] as usize],
        points[ring[1] as usize],
    ) < 0.0
    {
        points.swap(base[2] as usize, base[3] as usize);
    }
    let mut present = alive.clone();
    for round in rounds.iter().rev() {
        for step in round.iter().rev() {
            insert(&mut points, &mut rings, step)?;
            present[step.v as usize] = true;
        }
        for _ in 0..SWEEPS {
            relax(&mut points, &rings, &present, reference, relaxation);
            centre(&mut points, &rings, &present);
        }
    }
    stellated(t, &triangles.source_face, points)
}

const METHOD: &str = "coarse-to-fine spherical embedding";

fn fail(reason: String) -> MeshError {
    MeshError::MethodNotApplicable {
        method: METHOD,
        reason,
    }
}

/// Every vertex's neighbours, counter-clockwise seen from outside: in a
/// triangle (v, a, b), b follows a.
fn counter_clockwise_rings(t: &Connectivity) -> Vec<Vec<u32>> {
    let triangles: Vec<[u32; 3]> = (0..t.face_count())
        .map(|f| {
            let ring = t.face_vertices(FaceId::new(f));
            [ring[0], ring[1], ring[2]]
        })
        .collect();
    rings_of_triangles(t.vertex_count(), &triangles)
}

/// Each vertex's neighbours, counter-clockwise, in a closed manifold
/// triangle mesh.
pub(crate) fn rings_of_triangles(vertex_count: usize, triangles: &[[u32; 3]]) -> Vec<Vec<u32>> {
    let mut next: Vec<Vec<(u32, u32)>> = vec![Vec::new(); vertex_count];
    for ring in triangles {
        for k in 0..3 {
            next[ring[k] as usize].push((ring[(k + 1) % 3], ring[(k + 2) % 3]));
        }
    }
    next.iter()
        .map(|pairs| {
            let mut ring = Vec::with_capacity(pairs.len());
            let Some(&(mut current, _)) = pairs.first() else {
                return ring;
            };
            for _ in 0..pairs.len() {
                ring.push(current);
                current = pairs
                    .iter()
                    .find(|&&(a, _)| a == current)
                    .expect("a closed manifold's star is a cycle")
                    .1;
            }
            ring
        })
        .collect()
}

fn shortest(reference: &[Vec3], ring: &[u32], v: u32) -> f64 {
    ring.iter()
        .map(|&u| norm(sub(reference[u as usize], reference[v as usize])))
        .fold(f64::INFINITY, f64::min)
}

pub(crate) fn rotated_to(ring: &[u32], u: u32) -> Vec<u32> {
    let k = ring.iter().position(|&x| x == u).expect("u is in v's ring");
    ring[k..].iter().chain(&ring[..k]).copied().collect()
}

/// The link condition (u and v share exactly the two neighbours of their
/// edge), and no vertex left with fewer than three neighbours.
pub(crate) fn collapsible(rings: &[Vec<u32>], v: u32, u: u32) -> bool {
    let (rv, ru) = (&rings[v as usize], &rings[u as usize]);
    let common = rv.iter().filter(|w| ru.contains(w)).count();
    if common != 2 {
        return false;
    }
    let ring = rotated_to(rv, u);
    let (first, last) = (ring[1], ring[ring.len() - 1]);
    rings[first as usize].len() > 3 && rings[last as usize].len() > 3 && ru.len() + rv.len() >= 7
}

/// Collapses v into u = ring[0] (ring: v's ring from u, counter-clockwise).
pub(crate) fn collapse(rings: &mut [Vec<u32>], v: u32, ring: &[u32]) {
    let u = ring[0];
    let k = ring.len();
    let (first, last) = (ring[1], ring[k - 1]);
    // Around u, v sits between first and last: it gives way to ring[2..k-1].
    let around_u = &mut rings[u as usize];
    let at = around_u
        .iter()
        .position(|&x| x == v)
        .expect("u and v are adjacent");
    around_u.splice(at..=at, ring[2..k - 1].iter().copied());
    for &w in &[first, last] {
        rings[w as usize].retain(|&x| x != v);
    }
    for &w in &ring[2..k - 1] {
        for x in rings[w as usize].iter_mut() {
            if *x == v {
                *x = u;
            }
        }
    }
    rings[v as usize].clear();
}

/// Undoes a collapse: v comes back next to u inside the kernel of its ring.
fn insert(points: &mut [Vec3], rings: &mut [Vec<u32>], step: &Collapse) -> Result<(), MeshError> {
    let ring = &step.ring;
    let (u, k) = (ring[0], ring.len());
    let (first, last) = (ring[1], ring[k - 1]);
    let pu = points[u as usize];
    // The cone at u where v's triangles with u are positive: between the
    // directions to `first` and `last` (counter-clockwise), within π of each.
    let tangent = |p: Vec3| normalize(sub(p, scale(pu, dot(p, pu))));
    let (d1, dk) = (
        tangent(points[first as usize]),
        tangent(points[last as usize]),
    );
    let side = cross(pu, d1);
    let angle_of = |d: Vec3| {
        dot(d, side)
            .atan2(dot(d, d1))
            .rem_euclid(2.0 * std::f64::consts::PI)
    };
    let theta = angle_of(dk);
    let (low, high) = (
        (theta - std::f64::consts::PI).max(0.0),
        theta.min(std::f64::consts::PI),
    );
    let middle = 0.5 * (low + high);
    let direction = add(scale(d1, middle.cos()), scale(side, middle.sin()));
    let reach = ring[1..]
        .iter()
        .map(|&w| norm(sub(points[w as usize], pu)))
        .fold(f64::INFINITY, f64::min);
    // The ring's average first (inside the kernel of most rings, and far from
    // making needles); else next to u, nearer and nearer.
    let average = normalize(
        ring.iter()
            .fold([0.0; 3], |s, &w| add(s, points[w as usize])),
    );
    if positive_star(points, ring, average) {
        points[step.v as usize] = average;
        restore(rings, step);
        return Ok(());
    }
    let mut offset = 0.25 * reach;
    for _ in 0..200 {
        let candidate = normalize(add(pu, scale(direction, offset)));
        if positive_star(points, ring, candidate) {
            points[step.v as usize] = candidate;
            restore(rings, step);
            return Ok(());
        }
        offset *= 0.5;
    }
    Err(fail(format!(
        "no position for vertex v{} next to v{u} keeps its triangles positive in floating point",
        step.v
    )))
}

/// Whether a point at `p` with neighbours `ring` (counter-clockwise) has all
/// its triangles positive.
fn positive_star(points: &[Vec3], ring: &[u32], p: Vec3) -> bool {
    (0..ring.len()).all(|i| {
        let (a, b) = (ring[i], ring[(i + 1) % ring.len()]);
        orientation(p, points[a as usize], points[b as usize]) > 0.0
    })
}

/// The rings as they were before the collapse of `step`.
fn restore(rings: &mut [Vec<u32>], step: &Collapse) {
    let ring = &step.ring;
    let (u, v, k) = (ring[0], step.v, ring.len());
    let (first, last) = (ring[1], ring[k - 1]);
    let around_u = &mut rings[u as usize];
    // ring[2..k-1] sit after `first` around u: they give way to v.
    let at = around_u
        .iter()
        .position(|&x| x == first)
        .expect("first is u's neighbour");
    let mut rotated: Vec<u32> = around_u[at..]
        .iter()
        .chain(&around_u[..at])
        .copied()
        .collect();
    rotated.splice(1..1 + (k - 3), [v]);
    *around_u = rotated;
    // first: v back between its ring[2] and u; last: between u and ring[k-2].
    let around_first = &mut rings[first as usize];
    let at = around_first
        .iter()
        .position(|&x| x == u)
        .expect("u is first's neighbour");
    around_first.insert(at, v);
    let around_last = &mut rings[last as usize];
    let at = around_last
        .iter()
        .position(|&x| x == u)
        .expect("u is last's neighbour");
    around_last.insert(at + 1, v);
    for &w in &ring[2..k - 1] {
        for x in rings[w as usize].iter_mut() {
            if *x == u {
                *x = v;
            }
        }
    }
    rings[v as usize] = ring.clone();
}

/// One sweep moving every present vertex towards the centroids of its
/// triangles — with [`Relaxation::AreaWeighted`] weighted by their sphere
/// area over their area on the mesh (`reference`) — as far (halving up to
/// 8 times) as its triangles stay positive.
fn relax(
    points: &mut [Vec3],
    rings: &[Vec<u32>],
    present: &[bool],
    reference: &[Vec3],
    relaxation: Relaxation,
) {
    for v in 0..points.len() {
        if !present[v] {
            continue;
        }
        let ring = &rings[v];
        let here = points[v];
        let mut sum = [0.0; 3];
        for i in 0..ring.len() {
            let (a, b) = (ring[i] as usize, ring[(i + 1) % ring.len()] as usize);
            sum = match relaxation {
                // The neighbours' average.
                Relaxation::Uniform => add(sum, points[a]),
                Relaxation::AreaWeighted => {
                    let on_sphere = norm(cross(sub(points[a], here), sub(points[b], here)));
                    let on_mesh = norm(cross(
                        sub(reference[a], reference[v]),
                        sub(reference[b], reference[v]),
                    ));
                    let weight = (on_sphere / on_mesh.max(f64::MIN_POSITIVE)).clamp(1e-12, 1e12);
                    add(sum, scale(add(add(here, points[a]), points[b]), weight))
                }
            };
        }
        let target = normalize(sum);
        let mut fraction = 1.0;
        for _ in 0..8 {
            let candidate = normalize(add(scale(here, 1.0 - fraction), scale(target, fraction)));
            if positive_star(points, ring, candidate) {
                points[v] = candidate;
                break;
            }
            fraction *= 0.5;
        }
    }
}

/// Spherical averaging alone drifts every point into one hemisphere (its
/// fixed point is a single point): a Möbius map of the ball moving the
/// points' centroid to the origin spreads them back. Möbius maps keep
/// circles, not great arcs, so the step is halved until every triangle
/// stays positive.
fn centre(points: &mut [Vec3], rings: &[Vec<u32>], present: &[bool]) {
    let live: Vec<usize> = (0..points.len()).filter(|&v| present[v]).collect();
    let centroid = scale(
        live.iter().fold([0.0; 3], |s, &v| add(s, points[v])),
        1.0 / live.len() as f64,
    );
    let mut a = centroid;
    for _ in 0..20 {
        let moved: Vec<Vec3> = points
            .iter()
            .enumerate()
            .map(|(v, &x)| if present[v] { mobius(a, x) } else { x })
            .collect();
        let positive = live.iter().all(|&v| {
            let ring = &rings[v];
            (0..ring.len()).all(|i| {
                let (p, q) = (ring[i] as usize, ring[(i + 1) % ring.len()] as usize);
                orientation(moved[v], moved[p], moved[q]) > 0.0
            })
        });
        if positive {
            points.copy_from_slice(&moved);
            return;
        }
        a = scale(a, 0.5);
    }
}

/// The Möbius map of the unit ball taking `a` (|a| < 1) to the origin, on a
/// point of the sphere.
fn mobius(a: Vec3, x: Vec3) -> Vec3 {
    let d = sub(x, a);
    let a2 = dot(a, a);
    let numerator = sub(scale(d, 1.0 - a2), scale(a, dot(d, d)));
    normalize(numerator)
}

/// The embedding with the triangle farthest from crowding (the largest on
/// the sphere) stellated by a Steiner vertex at its centroid, and checked.
fn stellated(
    t: &Connectivity,
    source: &[u32],
    points: Vec<Vec3>,
) -> Result<SphereEmbedding, MeshError> {
    let area = |f: usize| {
        let ring = t.face_vertices(FaceId::new(f));
        super::embedding::spherical_area(
            points[ring[0] as usize],
            points[ring[1] as usize],
            points[ring[2] as usize],
        )
    };
    let start = (0..t.face_count())
        .max_by(|&x, &y| area(x).total_cmp(&area(y)))
        .expect("a mesh has faces");
    let corners = t.face_vertices(FaceId::new(start));
    let centroid = normalize(
        corners
            .iter()
            .fold([0.0; 3], |s, &v| add(s, points[v as usize])),
    );
    let embedding = super::embedding::stellated(t, source, start as u32, points, centroid);
    super::embedding::bijective_or_refused(embedding, METHOD, |what| {
        format!("the result is {what}")
    })
}

/// Turns `embedding` so that its Steiner vertex is at the south pole, where
/// [`super::embedding::improve`]'s Möbius balancing expects it.
pub fn steiner_to_south_pole(embedding: &mut SphereEmbedding) {
    let s = normalize(embedding.points[embedding.steiner as usize]);
    let target = [0.0, 0.0, -1.0];
    let axis = cross(s, target);
    let (sin, cos) = (norm(axis), dot(s, target));
    if sin < 1e-15 {
        if cos < 0.0 {
            // Antipodal: a half turn about the x axis.
            for p in &mut embedding.points {
                *p = [p[0], -p[1], -p[2]];
            }
        }
    } else {
        let axis = scale(axis, 1.0 / sin);
        for p in &mut embedding.points {
            *p = crate::geometry::rotation::rotate_by(axis, cos, sin, normalize(*p));
        }
    }
    let steiner = embedding.steiner as usize;
    embedding.points[steiner] = target;
}
