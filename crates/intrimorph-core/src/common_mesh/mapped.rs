//! B's spherical embedding through a map onto A
//! (docs/different-connectivity.md §2.4), instead of B's own embedding
//! turned onto A's: every B vertex goes to the point of A's embedding where
//! its preimage on A's surface lies (three A vertices and barycentric
//! weights, from the automatic map), so the overlay reproduces the map
//! rather than a rigid alignment of two unrelated embeddings.
//!
//! Mapped points are not a bijection: where the map is noisy a few B
//! triangles turn over. They are untangled locally, in rounds: the
//! vertices of the inverted triangles and a ring around them (one more every
//! eighth round) are placed by Tutte's method in the gnomonic chart of their
//! region with the region's boundary fixed (central projection maps great
//! arcs to straight lines, so positive triangles in the chart are positive
//! on the sphere); what a non-convex boundary leaves inverted is untangled
//! in the next round from that placement. Where the rounds cannot untangle
//! in gnomonic charts (a region's boundary not well inside one hemisphere),
//! they are taken up again with the stereographic chart from a point of the
//! region's complement for the regions no gnomonic chart holds, or whose
//! gnomonic chart would be centred on their complement ([`chart`]);
//! where that fails too, a growth of the regions to convex boundaries.
//! Then every moved vertex is pulled back towards its mapped point as far
//! as its triangles stay positive, so the untangled regions keep as much of
//! the map as bijectivity allows. A feature's mapped point is its partner's
//! point on A's sphere; where the untangling leaves it elsewhere, the
//! alignment's warp ([`super::align`]) moves it there: B's feature vertex
//! sits on A's feature point bit for bit.

use super::embedding::{orientation, split_into_triangles, stellated, validity, SphereEmbedding};
use super::CommonError;
use crate::geometry::vector::{add, dot, normalize, scale, sub, Vec3};
use crate::mesh::{FaceId, Mesh};
use crate::solve::cholesky::SparseCholesky;
use faer::sparse::{SparseColMat, Triplet};
use faer::Mat;

/// A point of A's surface: three A vertices of one triangle and barycentric
/// weights (non-negative, summing to 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Preimage {
    pub corners: [u32; 3],
    pub weights: [f64; 3],
}

/// What the untangling did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Untangling {
    /// B triangles inverted at the mapped points.
    pub inverted: usize,
    /// Vertices the untangling moved, and rounds it took.
    pub moved: usize,
    pub rounds: usize,
    /// Of the moved vertices, how many the pull brought back onto their
    /// mapped points.
    pub restored: usize,
}

/// How close to an A vertex a preimage is that vertex, and how far inside
/// its triangle any other is kept ([`mapped_points`]).
const MARGIN: f64 = 1e-6;
/// Untangling rounds before giving up.
const ROUNDS: usize = 60;
/// Sweeps of the pull towards the mapped points after the untangling.
const PULL_SWEEPS: usize = 30;
/// A region is charted only when each boundary point is at least this
/// cosine from the chart's centre (well inside its hemisphere).
const CHART_COSINE: f64 = 1e-2;

/// B's bijective spherical embedding from A's (`a_embedding`) and each B
/// vertex's `preimages` on A; `features` (vertex of A, vertex of B) warped
/// onto A's points bit for bit.
pub fn mapped_embedding(
    b: &Mesh,
    a_embedding: &SphereEmbedding,
    preimages: &[Preimage],
    features: &[(u32, u32)],
) -> Result<(SphereEmbedding, Untangling), CommonError> {
    let a_vertices = a_embedding.steiner as usize;
    if preimages.len() != b.vertex_count() {
        return Err(CommonError::Preimages(format!(
            "{} preimages for B's {} vertices",
            preimages.len(),
            b.vertex_count()
        )));
    }
    for (j, p) in preimages.iter().enumerate() {
        let corners_ok = p.corners.iter().all(|&c| (c as usize) < a_vertices);
        let weights_ok = p.weights.iter().all(|w| w.is_finite() && *w >= 0.0)
            && p.weights.iter().sum::<f64>() > 0.0;
        if !corners_ok || !weights_ok {
            return Err(CommonError::Preimages(format!(
                "B vertex {j}'s preimage {:?} with weights {:?} is not a point of A ({a_vertices} vertices)",
                p.corners, p.weights
            )));
        }
    }
    let split = split_into_triangles(b.connectivity(), b.positions())
        .map_err(|error| CommonError::Embedding { side: 'B', error })?;
    let unit_a: Vec<Vec3> = a_embedding.points.iter().map(|&p| normalize(p)).collect();
    let mut targets = mapped_points(a_embedding, &unit_a, preimages);
    // Features that turn against the map are mirrored picks (or the map is).
    super::align::check_mirrored(features, &unit_a, &targets)?;
    let b_adjacency = Adjacency::new(targets.len(), &split_triangles(&split));
    for &(i, j) in features {
        bend_towards(
            &mut targets,
            &b_adjacency,
            j,
            a_embedding.points[i as usize],
        );
    }
    for &(i, j) in features {
        targets[j as usize] = a_embedding.points[i as usize];
    }
    // The Steiner vertex stellates a triangle that is positive at the mapped
    // points, at its centroid: its three triangles are positive too.
    let t = &split.connectivity;
    let start = (0..t.face_count())
        .find(|&f| {
            let ring = t.face_vertices(FaceId::new(f));
            orientation(
                targets[ring[0] as usize],
                targets[ring[1] as usize],
                targets[ring[2] as usize],
            ) > 0.0
        })
        .unwrap_or(0);
    let ring = t.face_vertices(FaceId::new(start));
    let centre = normalize(
        ring.iter()
            .fold([0.0; 3], |sum, &v| add(sum, normalize(targets[v as usize]))),
    );
    let mut embedding = stellated(t, &split.source_face, start as u32, targets, centre);
    let report = untangle(&mut embedding.points, &embedding.triangles).map_err(|detail| {
        CommonError::NotBijective {
            side: 'B',
            step: "the untangling of the mapped embedding",
            detail,
        }
    })?;
    // A feature is a mapped point like any other (pinned while untangling,
    // one inside a region folded its neighbours around it); the pull
    // brings it back bit for bit unless its neighbours block it, and then
    // the alignment's warp moves it the rest of the way.
    let away = features
        .iter()
        .any(|&(i, j)| embedding.points[j as usize] != a_embedding.points[i as usize]);
    if away {
        super::align::warp(&mut embedding, features, &unit_a, &a_embedding.points)?;
    }
    Ok((embedding, report))
}

/// Each preimage's point on A's sphere. A preimage within [`MARGIN`] of an
/// A vertex is that vertex's point bit for bit, so the overlay merges the
/// two (a point an ulp away would leave an M edge of zero length, two M
/// vertices at one point of A); only the first B vertex there gets it.
/// Every other preimage is kept at least [`MARGIN`] (times one more for each
/// earlier B vertex near the same A vertex) inside its triangle: on an edge
/// of A, or two at one point, would again leave M vertices at one point.
fn mapped_points(
    a_embedding: &SphereEmbedding,
    unit_a: &[Vec3],
    preimages: &[Preimage],
) -> Vec<Vec3> {
    let mut near_vertex = vec![0u32; unit_a.len()];
    preimages
        .iter()
        .map(|p| {
            let sum: f64 = p.weights.iter().sum();
            let weights = p.weights.map(|w| w / sum);
            let largest = (0..3)
                .max_by(|&x, &y| weights[x].total_cmp(&weights[y]))
                .expect("three weights");
            let corner = p.corners[largest] as usize;
            if weights[largest] >= 1.0 - MARGIN {
                near_vertex[corner] += 1;
                if near_vertex[corner] == 1 {
                    return a_embedding.points[corner];
                }
            }
            let margin = MARGIN * (1 + near_vertex[corner]) as f64;
            let kept = weights.map(|w| w.max(margin));
            normalize((0..3).fold([0.0; 3], |total, k| {
                add(total, scale(unit_a[p.corners[k] as usize], kept[k]))
            }))
        })
        .collect()
}

/// The triangles of a split mesh.
fn split_triangles(split: &super::embedding::Triangles) -> Vec<[u32; 3]> {
    let t = &split.connectivity;
    (0..t.face_count())
        .map(|f| {
            let ring = t.face_vertices(FaceId::new(f));
            [ring[0], ring[1], ring[2]]
        })
        .collect()
}

/// Rings around a feature over which its move onto its partner is spread.
const FEATURE_RINGS: usize = 10;

/// Moves the mapped points around B vertex `j` with its move onto `to`,
/// fading out over [`FEATURE_RINGS`] rings: where a feature disagrees with
/// the map by several edges, its neighbours follow it instead of folding
/// around it (what that still folds is untangled afterwards).
fn bend_towards(targets: &mut [Vec3], adjacency: &Adjacency, j: u32, to: Vec3) {
    let shift = sub(normalize(to), normalize(targets[j as usize]));
    // Already there: moving by rounding would take points off A's vertices.
    if dot(shift, shift) < 1e-18 {
        return;
    }
    let mut ring = vec![usize::MAX; targets.len()];
    ring[j as usize] = 0;
    let mut layer = vec![j];
    for r in 0..FEATURE_RINGS {
        let share = 1.0 - r as f64 / FEATURE_RINGS as f64;
        let mut next = Vec::new();
        for &v in &layer {
            targets[v as usize] =
                normalize(add(normalize(targets[v as usize]), scale(shift, share)));
            for &u in adjacency.neighbours_of(v as usize) {
                if ring[u as usize] == usize::MAX {
                    ring[u as usize] = r + 1;
                    next.push(u);
                }
            }
        }
        layer = next;
    }
}

/// Each vertex's triangles and neighbours, as compressed rows.
struct Adjacency {
    triangle_offsets: Vec<usize>,
    triangles: Vec<u32>,
    neighbour_offsets: Vec<usize>,
    neighbours: Vec<u32>,
}

impl Adjacency {
    fn new(vertices: usize, triangles: &[[u32; 3]]) -> Adjacency {
        let mut incident: Vec<Vec<u32>> = vec![Vec::new(); vertices];
        let mut around: Vec<Vec<u32>> = vec![Vec::new(); vertices];
        for (k, t) in triangles.iter().enumerate() {
            for c in 0..3 {
                incident[t[c] as usize].push(k as u32);
                around[t[c] as usize].push(t[(c + 1) % 3]);
                around[t[(c + 1) % 3] as usize].push(t[c]);
            }
        }
        let flatten = |rows: Vec<Vec<u32>>, dedup: bool| {
            let mut offsets = vec![0];
            let mut items = Vec::new();
            for mut row in rows {
                if dedup {
                    row.sort_unstable();
                    row.dedup();
                }
                items.extend(row);
                offsets.push(items.len());
            }
            (offsets, items)
        };
        let (triangle_offsets, triangles) = flatten(incident, false);
        let (neighbour_offsets, neighbours) = flatten(around, true);
        Adjacency {
            triangle_offsets,
            triangles,
            neighbour_offsets,
            neighbours,
        }
    }

    fn triangles_of(&self, v: usize) -> &[u32] {
        &self.triangles[self.triangle_offsets[v]..self.triangle_offsets[v + 1]]
    }

    fn neighbours_of(&self, v: usize) -> &[u32] {
        &self.neighbours[self.neighbour_offsets[v]..self.neighbour_offsets[v + 1]]
    }
}

fn positive(points: &[Vec3], t: [u32; 3]) -> bool {
    orientation(
        points[t[0] as usize],
        points[t[1] as usize],
        points[t[2] as usize],
    ) > 0.0
}

/// Makes `points` a bijective embedding of `triangles` (module description),
/// An error says why it could not.
pub fn untangle(points: &mut [Vec3], triangles: &[[u32; 3]]) -> Result<Untangling, String> {
    let n = points.len();
    let adjacency = Adjacency::new(n, triangles);
    let targets = points.to_vec();
    let mut report = Untangling::default();
    let mut moved = vec![false; n];
    let untangled = untangled_in_rounds(
        points,
        &targets,
        triangles,
        &adjacency,
        &mut report,
        &mut moved,
        Reach::Hemisphere,
    );
    if !untangled {
        beyond_hemispheres(
            points,
            &targets,
            triangles,
            &adjacency,
            &mut report,
            &mut moved,
        )?;
        // The rounds return untangled only with every triangle positive.
        let inverted = (0..triangles.len())
            .filter(|&k| !positive(points, triangles[k]))
            .count();
        if inverted > 0 {
            return Err(format!(
                "{inverted} triangles still inverted after the rounds in gnomonic charts, \
                 again beyond a hemisphere and the convex growth"
            ));
        }
    }
    let moved: Vec<u32> = (0..n as u32).filter(|&v| moved[v as usize]).collect();
    report.moved = moved.len();
    pull(points, &targets, triangles, &adjacency, &moved);
    report.restored = moved
        .iter()
        .filter(|&&v| points[v as usize] == targets[v as usize])
        .count();
    let verdict = validity(points, triangles);
    if !verdict.is_bijective() {
        return Err(format!(
            "{} inverted triangles, degree {}",
            verdict.inverted, verdict.degree
        ));
    }
    Ok(report)
}

/// The untangling's rounds (module description); true when no triangle is
/// left inverted. `moved` marks the vertices placed.
fn untangled_in_rounds(
    points: &mut [Vec3],
    targets: &[Vec3],
    triangles: &[[u32; 3]],
    adjacency: &Adjacency,
    report: &mut Untangling,
    moved: &mut [bool],
    reach: Reach,
) -> bool {
    let n = points.len();
    for round in 0..ROUNDS {
        let inverted: Vec<usize> = (0..triangles.len())
            .filter(|&k| !positive(points, triangles[k]))
            .collect();
        if round == 0 {
            report.inverted = inverted.len();
        }
        if inverted.is_empty() {
            return true;
        }
        report.rounds = round + 1;
        // One more ring every eighth round: a region whose boundary was not
        // convex enough for Tutte's method grows until it is, but slowly, as
        // most folds come undone from a placement next to them. Measured on
        // SMPL (608 inverted triangles), a ring more every round moved 2156
        // vertices off the map (error through the common mesh 1.14 % mean /
        // 5.55 % p95), every second round 1729 (0.67 % / 2.78 %), every
        // eighth 1185 (0.58 % / 2.44 %).
        let free = around_inverted(&inverted, triangles, adjacency, n, round / 8 + 1);
        for component in components(&free, adjacency) {
            if place_region(
                points, targets, triangles, adjacency, &free, &component, reach,
            ) {
                for &v in &component {
                    moved[v as usize] = true;
                }
            }
        }
    }
    (0..triangles.len()).all(|k| positive(points, triangles[k]))
}

/// Marks, of `n` vertices, those of the `inverted` triangles and `rings`
/// rings of neighbours around them.
fn around_inverted(
    inverted: &[usize],
    triangles: &[[u32; 3]],
    adjacency: &Adjacency,
    n: usize,
    rings: usize,
) -> Vec<bool> {
    let mut free = vec![false; n];
    let mut layer: Vec<u32> = Vec::new();
    for &k in inverted {
        for &v in &triangles[k] {
            if !free[v as usize] {
                free[v as usize] = true;
                layer.push(v);
            }
        }
    }
    for _ in 0..rings {
        let mut next = Vec::new();
        for &v in &layer {
            for &u in adjacency.neighbours_of(v as usize) {
                if !free[u as usize] {
                    free[u as usize] = true;
                    next.push(u);
                }
            }
        }
        layer = next;
    }
    free
}

/// The connected components of the `free` vertices, each in breadth-first
/// order from its smallest vertex.
fn components(free: &[bool], adjacency: &Adjacency) -> Vec<Vec<u32>> {
    let mut seen = vec![false; free.len()];
    let mut found = Vec::new();
    for start in 0..free.len() {
        if !free[start] || seen[start] {
            continue;
        }
        let mut component = vec![start as u32];
        seen[start] = true;
        let mut k = 0;
        while k < component.len() {
            for &u in adjacency.neighbours_of(component[k] as usize) {
                if free[u as usize] && !seen[u as usize] {
                    seen[u as usize] = true;
                    component.push(u);
                }
            }
            k += 1;
        }
        found.push(component);
    }
    found
}

/// Places one region (`component`, its boundary the non-`free` neighbours)
/// by [`tutte_region`] in its chart within `reach` ([`Chart::for_region`]);
/// false when it could not be charted.
fn place_region(
    points: &mut [Vec3],
    targets: &[Vec3],
    triangles: &[[u32; 3]],
    adjacency: &Adjacency,
    free: &[bool],
    component: &[u32],
    reach: Reach,
) -> bool {
    // Inverse-distance weights keep the map's scale but, with a boundary far
    // from convex, fold more often than uniform ones: the placement leaving
    // fewer of the region's triangles inverted is kept. Even when that is
    // more than before (the mapped boundary is noisy, so Tutte's method
    // folds next to it), the next round untangles the rest from the
    // smoother placement with a ring more; measured, keeping only improving
    // placements never converged.
    let inverted_in = |points: &[Vec3]| {
        component
            .iter()
            .flat_map(|&v| adjacency.triangles_of(v as usize))
            .filter(|&&k| !positive(points, triangles[k as usize]))
            .count()
    };
    // The boundary's points stay while the region is placed: one chart for
    // every weighting.
    let boundary: Vec<u32> = component
        .iter()
        .flat_map(|&v| adjacency.neighbours_of(v as usize))
        .copied()
        .filter(|&u| !free[u as usize])
        .collect();
    if boundary.is_empty() {
        return false;
    }
    let Some(chart) = Chart::for_region(&boundary, points, adjacency, free, reach) else {
        return false;
    };
    let mut best: Option<(usize, Weighting)> = None;
    for weighting in [Weighting::InverseDistance, Weighting::Uniform] {
        if tutte_region(points, targets, adjacency, component, weighting, &chart) {
            let count = inverted_in(points);
            if best.is_none_or(|(fewest, _)| count < fewest) {
                best = Some((count, weighting));
            }
            if count == 0 {
                break;
            }
        }
    }
    let Some((count, weighting)) = best else {
        return false;
    };
    if count > 0 && weighting == Weighting::InverseDistance {
        tutte_region(points, targets, adjacency, component, weighting, &chart);
    }
    true
}

/// Where the rounds could not untangle in gnomonic charts (a region's
/// boundary does not fit well inside one hemisphere: on cheburashka 04 with
/// B's vertices moved by noise, the region of a mirrored patch of 351
/// vertices), they are taken up again from the mapped points with the
/// stereographic chart from the region's complement where the gnomonic one
/// cannot hold a region or is centred on its complement; where that fails too, the convex growth, in
/// gnomonic charts, then in either. The rounds come before the convex
/// growth because they move fewer vertices off the map: on the noisy seeds
/// of that pair that the gnomonic convex growth untangled, 1.19–1.22 % mean
/// / 5.05–5.19 % p95 map error became 1.02–1.04 % / 4.11–4.13 %.
/// `report.rounds` counts, on top of the first rounds, the stereographic
/// rounds when they untangle, else all [`ROUNDS`] of them and the attempts
/// of the convex growth that untangled (a refused growth's attempts are not
/// counted). An error says why none untangled.
fn beyond_hemispheres(
    points: &mut [Vec3],
    targets: &[Vec3],
    triangles: &[[u32; 3]],
    adjacency: &Adjacency,
    report: &mut Untangling,
    moved: &mut [bool],
) -> Result<(), String> {
    let restart = |points: &mut [Vec3], moved: &mut [bool]| {
        points.copy_from_slice(targets);
        moved.iter_mut().for_each(|m| *m = false);
    };
    restart(points, moved);
    let mut again = Untangling::default();
    if untangled_in_rounds(
        points,
        targets,
        triangles,
        adjacency,
        &mut again,
        moved,
        Reach::Sphere,
    ) {
        report.rounds += again.rounds;
        return Ok(());
    }
    restart(points, moved);
    let refusal = match convexified(
        points,
        targets,
        triangles,
        adjacency,
        moved,
        Reach::Hemisphere,
    ) {
        Ok(attempts) => {
            report.rounds += ROUNDS + attempts;
            return Ok(());
        }
        Err(refusal) => refusal,
    };
    restart(points, moved);
    let attempts = convexified(points, targets, triangles, adjacency, moved, Reach::Sphere)
        .map_err(|detail| format!("{refusal}; {detail}"))?;
    report.rounds += ROUNDS + attempts;
    Ok(())
}

/// Attempts of the convex growth: each starts from what the previous left
/// inverted (only rounding can), with one ring more.
const CONVEX_ATTEMPTS: usize = 4;
/// Growth steps of one attempt before it gives up.
const CONVEX_STEPS: usize = 500;

/// What the rounds leave inverted (their regions' boundaries stay far from
/// convex: on cheburashka 04 with B's vertices moved by an ulp, 292
/// triangles after 60 rounds and after 150): the vertices of the inverted
/// triangles grow, step by step, by every vertex where a region's boundary
/// is reflex in the region's chart within `reach` ([`Chart::for_region`]),
/// pinched, or encloses a hole, until every region is a disk with a convex
/// boundary; Tutte's method on such a disk is a bijection in a gnomonic
/// chart (Tutte; Floater 2003, for any positive weights), and judged in a
/// stereographic one. Returns the attempts taken; an error when a region
/// outgrows the charts within `reach`.
fn convexified(
    points: &mut [Vec3],
    targets: &[Vec3],
    triangles: &[[u32; 3]],
    adjacency: &Adjacency,
    moved: &mut [bool],
    reach: Reach,
) -> Result<usize, String> {
    let n = points.len();
    for attempt in 0..CONVEX_ATTEMPTS {
        let inverted: Vec<usize> = (0..triangles.len())
            .filter(|&k| !positive(points, triangles[k]))
            .collect();
        if inverted.is_empty() {
            return Ok(attempt);
        }
        let mut free = around_inverted(&inverted, triangles, adjacency, n, attempt);
        // A region's boundary of mesh vertices is rarely convex to the last
        // corner (it zigzags), and Tutte's method seldom needs it to be: each
        // step places every region, keeps the placements that leave none of
        // their triangles inverted, and grows the others where their
        // boundary is not convex, so every region stops growing at the
        // latest when its boundary is.
        let mut placed = false;
        for _ in 0..CONVEX_STEPS {
            let mut grow = Vec::new();
            placed = true;
            for component in components(&free, adjacency) {
                let before: Vec<Vec3> = component.iter().map(|&v| points[v as usize]).collect();
                let charted = place_region(
                    points, targets, triangles, adjacency, &free, &component, reach,
                );
                let positive_around = component.iter().all(|&v| {
                    adjacency
                        .triangles_of(v as usize)
                        .iter()
                        .all(|&k| positive(points, triangles[k as usize]))
                });
                if charted && positive_around {
                    for &v in &component {
                        moved[v as usize] = true;
                    }
                    continue;
                }
                placed = false;
                for (&v, &p) in component.iter().zip(&before) {
                    points[v as usize] = p;
                }
                let Some(mut vertices) =
                    not_convex(points, triangles, adjacency, &free, &component, reach)
                else {
                    return Err(format!(
                        "a region of {} vertices around vertex {} outgrew {} \
                         on its way to a convex boundary",
                        component.len(),
                        component[0],
                        match reach {
                            Reach::Hemisphere => "its hemisphere",
                            Reach::Sphere => "the sphere",
                        }
                    ));
                };
                if vertices.is_empty() {
                    // Convex, and still folded: only rounding can; a ring more.
                    vertices = component
                        .iter()
                        .flat_map(|&v| adjacency.neighbours_of(v as usize))
                        .copied()
                        .filter(|&u| !free[u as usize])
                        .collect();
                }
                grow.extend(vertices);
            }
            if placed {
                break;
            }
            for v in grow {
                free[v as usize] = true;
            }
        }
        if !placed {
            return Err(format!(
                "the regions were still folded after {CONVEX_STEPS} growth steps"
            ));
        }
    }
    Ok(CONVEX_ATTEMPTS)
}

/// The boundary vertices that keep the region `component` (free vertices;
/// its boundary the fixed ones around it) from being a disk with a convex
/// boundary in the chart of its outer boundary within `reach`: reflex or straight corners of its outer
/// boundary, vertices where the boundary touches itself, every vertex of a
/// hole's boundary. Empty when it is one; None when the boundary has no
/// chart within `reach` ([`Chart::for_region`]).
fn not_convex(
    points: &[Vec3],
    triangles: &[[u32; 3]],
    adjacency: &Adjacency,
    free: &[bool],
    component: &[u32],
    reach: Reach,
) -> Option<Vec<u32>> {
    let mut region: Vec<u32> = component
        .iter()
        .flat_map(|&v| adjacency.triangles_of(v as usize))
        .copied()
        .collect();
    region.sort_unstable();
    region.dedup();
    // The region's boundary edges, directed with the region on their left:
    // the edges between two fixed vertices that only one region triangle has.
    let mut fixed_edges = std::collections::HashSet::new();
    for &k in &region {
        let t = triangles[k as usize];
        for c in 0..3 {
            let (u, w) = (t[c], t[(c + 1) % 3]);
            if !free[u as usize] && !free[w as usize] {
                fixed_edges.insert((u, w));
            }
        }
    }
    let mut edges: Vec<(u32, u32)> = fixed_edges
        .iter()
        .filter(|&&(u, w)| !fixed_edges.contains(&(w, u)))
        .copied()
        .collect();
    edges.sort_unstable();
    let mut next = std::collections::HashMap::with_capacity(edges.len());
    let mut incoming = std::collections::HashSet::with_capacity(edges.len());
    let mut pinched: Vec<u32> = Vec::new();
    for &(u, w) in &edges {
        if next.insert(u, w).is_some() {
            pinched.push(u);
        }
        if !incoming.insert(w) {
            pinched.push(w);
        }
    }
    if !pinched.is_empty() {
        pinched.sort_unstable();
        pinched.dedup();
        return Some(pinched);
    }
    // The boundary's loops. The longest (on the sphere) is the region's
    // outer boundary; every other fixed vertex next to the region lies in a
    // hole (where the map folded, anywhere on the sphere): they grow until
    // the holes are filled.
    let unit = |v: u32| normalize(points[v as usize]);
    let mut loops: Vec<(f64, Vec<u32>)> = Vec::new();
    let mut visited = std::collections::HashSet::with_capacity(edges.len());
    for &(start, _) in &edges {
        if visited.contains(&start) {
            continue;
        }
        let mut corners = vec![start];
        visited.insert(start);
        let mut v = start;
        loop {
            // An open chain cannot bound a region: all of it grows.
            let Some(&w) = next.get(&v) else {
                return Some(corners);
            };
            if w == start {
                break;
            }
            if !visited.insert(w) {
                return Some(corners);
            }
            corners.push(w);
            v = w;
        }
        let length: f64 = (0..corners.len())
            .map(|k| {
                let d = sub(unit(corners[k]), unit(corners[(k + 1) % corners.len()]));
                dot(d, d).sqrt()
            })
            .sum();
        loops.push((length, corners));
    }
    let outer = (0..loops.len()).max_by(|&x, &y| loops[x].0.total_cmp(&loops[y].0))?;
    let corners = &loops[outer].1;
    let on_outer: std::collections::HashSet<u32> = corners.iter().copied().collect();
    let mut grow: Vec<u32> = component
        .iter()
        .flat_map(|&v| adjacency.neighbours_of(v as usize))
        .copied()
        .filter(|&u| !free[u as usize] && !on_outer.contains(&u))
        .collect();
    // With the sphere's reach the complement's pole is searched from this
    // outer loop, so it lies outside it, not in a hole.
    let chart = Chart::for_region(corners, points, adjacency, free, reach)?;
    let chart = |v: u32| chart.at(points[v as usize]);
    // Convex and simple: every corner turns left, and all of them once
    // round (a loop turning the other way round bounds the region's
    // outside: all of it grows).
    let m = corners.len();
    let mut turning = 0.0;
    for k in 0..m {
        let [p, q, r] = [corners[(k + m - 1) % m], corners[k], corners[(k + 1) % m]].map(chart);
        let (a, b) = ([q[0] - p[0], q[1] - p[1]], [r[0] - q[0], r[1] - q[1]]);
        let turn = a[0] * b[1] - a[1] * b[0];
        if turn <= 0.0 {
            grow.push(corners[k]);
        }
        turning += turn.atan2(a[0] * b[0] + a[1] * b[1]);
    }
    if m < 3 || (turning - std::f64::consts::TAU).abs() > 1e-6 {
        grow.extend(corners);
    }
    grow.sort_unstable();
    grow.dedup();
    Some(grow)
}

/// The edge weights of Tutte's method in [`tutte_region`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Weighting {
    InverseDistance,
    Uniform,
}

/// Places the `component`'s vertices by Tutte's method in the `chart` of
/// the region (gnomonic or stereographic, [`Chart::for_region`]), its
/// boundary fixed. The weights are uniform or the inverse distances between
/// the mapped points (`targets`): positive, as Tutte's theorem needs, and in
/// one dimension they reproduce the mapped spacing exactly, so a region
/// spanning parts that A's embedding crowds (fingers) and parts it does not
/// keeps each part's scale (uniform weights spread the crowded part's
/// vertices over the rest). False, leaving the points, when the system
/// cannot be factored.
fn tutte_region(
    points: &mut [Vec3],
    targets: &[Vec3],
    adjacency: &Adjacency,
    component: &[u32],
    weighting: Weighting,
    chart: &Chart,
) -> bool {
    let mut row = std::collections::HashMap::with_capacity(component.len());
    for (k, &v) in component.iter().enumerate() {
        row.insert(v, k);
    }
    let size = component.len();
    let mut triplets = Vec::new();
    let mut rhs = Mat::<f64>::zeros(size, 2);
    let unit_targets = |v: u32| normalize(targets[v as usize]);
    let distance = |u: u32, v: u32| {
        let d = sub(unit_targets(u), unit_targets(v));
        dot(d, d).sqrt()
    };
    // Each edge's weight from both ends' view, so that the matrix is
    // symmetric: the inverse distance, at most a thousand times the inverse
    // of the longer end's longest edge (mapped points may coincide).
    let longest = |v: u32| {
        adjacency
            .neighbours_of(v as usize)
            .iter()
            .map(|&u| distance(u, v))
            .fold(0.0f64, f64::max)
    };
    let weight = |u: u32, v: u32| {
        if weighting == Weighting::Uniform {
            return 1.0;
        }
        let floor = 1e-3 * longest(u).max(longest(v));
        1.0 / distance(u, v).max(floor).max(f64::MIN_POSITIVE)
    };
    for (k, &v) in component.iter().enumerate() {
        for &u in adjacency.neighbours_of(v as usize) {
            let w = weight(u, v);
            triplets.push(Triplet::new(k, k, w));
            match row.get(&u) {
                Some(&l) if l < k => triplets.push(Triplet::new(k, l, -w)),
                Some(_) => {}
                None => {
                    let x = chart.at(points[u as usize]);
                    rhs[(k, 0)] += w * x[0];
                    rhs[(k, 1)] += w * x[1];
                }
            }
        }
    }
    let Ok(matrix) = SparseColMat::<usize, f64>::try_new_from_triplets(size, size, &triplets)
    else {
        return false;
    };
    let cholesky = SparseCholesky::ordered(matrix.symbolic());
    let Some(factor) = cholesky.factor(matrix.as_ref()) else {
        return false;
    };
    let solution = factor.solve(&rhs);
    for (k, &v) in component.iter().enumerate() {
        points[v as usize] = chart.point([solution[(k, 0)], solution[(k, 1)]]);
    }
    true
}

/// Moves each of `vertices` towards its target as far as (in halvings) its
/// triangles stay positive; a sweep that breaks the embedding's degree is
/// undone and ends the pull.
fn pull(
    points: &mut [Vec3],
    targets: &[Vec3],
    triangles: &[[u32; 3]],
    adjacency: &Adjacency,
    vertices: &[u32],
) {
    for _ in 0..PULL_SWEEPS {
        let before = points.to_vec();
        let mut changed = false;
        for &v in vertices {
            let v = v as usize;
            if points[v] == targets[v] {
                continue;
            }
            let here = points[v];
            for share in [1.0, 0.5, 0.25, 0.125, 0.0625] {
                points[v] = if share == 1.0 {
                    targets[v]
                } else {
                    normalize(add(scale(here, 1.0 - share), scale(targets[v], share)))
                };
                if adjacency
                    .triangles_of(v)
                    .iter()
                    .all(|&k| positive(points, triangles[k as usize]))
                {
                    changed = true;
                    break;
                }
                points[v] = here;
            }
        }
        if !validity(points, triangles).is_bijective() {
            points.copy_from_slice(&before);
            return;
        }
        if !changed {
            return;
        }
    }
}

#[path = "mapped_chart.rs"]
mod chart;
use chart::{Chart, Reach};

#[cfg(test)]
#[path = "mapped_tests.rs"]
mod tests;
