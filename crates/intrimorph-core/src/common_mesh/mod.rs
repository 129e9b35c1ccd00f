//! The common mesh of two meshes of different connectivity
//! (docs/different-connectivity.md §4): the overlay M of their spherical
//! embeddings, with every M vertex placed on A's and on B's surface by
//! central-projection barycentrics — a B vertex inside A's triangle
//! (p₁, p₂, p₃) gets λᵢ ∝ det[v, pⱼ, pₖ], a crossing of A's edge (a, b) with
//! B's edge (c, d) gets μ = det[c, d, a] / (det[c, d, a] − det[c, d, b]).
//! Central projection maps great arcs inside a triangle to straight
//! segments, so every M face is a planar convex polygon inside one face of A
//! and one face of B: M(0) is A and M(1) is B, with A's and B's vertices
//! exactly (they are vertex points).
//!
//! The Steiner vertex of an embedding stands for the centroid of its start
//! triangle; a point on one of its triangles is a point of that triangle.
//! Points on a polygon's diagonal are face points.

pub mod align;
pub mod coarse_to_fine;
pub mod embedding;
pub mod mapped;
pub mod nearest;
pub mod overlay;
pub mod snap;

use crate::correspondence::{Correspondence, CorrespondenceError, SurfacePoint};
use crate::geometry::rotation::{transpose, Matrix3};
use crate::geometry::vector::Vec3;
use crate::mesh::{Connectivity, EdgeId, FaceId, Mesh, MeshError, VertexId};
use coarse_to_fine::{coarse_to_fine_on, steiner_to_south_pole, Relaxation};
use embedding::{
    split_into_triangles, tutte_on, vertex_order, Improvement, Improving, SphereEmbedding,
};
use overlay::{accurate_determinants, Origin, Overlay};
use rayon::prelude::*;
use snap::{SnapSide, Snapping};

/// How points of one side's sphere triangulation become points of its mesh.
struct Surface<'a> {
    mesh: &'a Mesh,
    embedding: &'a SphereEmbedding,
    points: &'a [Vec3],
    /// The start triangle's corners (the Steiner vertex's neighbours).
    start_corners: [u32; 3],
    start_face: u32,
}

impl<'a> Surface<'a> {
    fn new(mesh: &'a Mesh, embedding: &'a SphereEmbedding, points: &'a [Vec3]) -> Surface<'a> {
        let (start_corners, start_face) = embedding.start_corners();
        Surface {
            mesh,
            embedding,
            points,
            start_corners,
            start_face,
        }
    }

    /// Adds `weight` times the triangulation vertex `v` to `weights` over
    /// `face`'s corners.
    fn spread(&self, face: u32, v: u32, weight: f64, weights: &mut [f64]) {
        let corners = self.mesh.connectivity().face_vertices(FaceId(face));
        let mut put = |u: u32, w: f64| {
            let k = corners
                .iter()
                .position(|&x| x == u)
                .expect("a triangle's corner is its face's corner");
            weights[k] += w;
        };
        if v == self.embedding.steiner {
            for &u in &self.start_corners {
                put(u, weight / 3.0);
            }
        } else {
            put(v, weight);
        }
    }

    fn face_point(&self, face: u32, terms: &[(u32, f64)]) -> SurfacePoint {
        let degree = self.mesh.connectivity().face_degree(FaceId(face));
        let mut weights = vec![0.0; degree];
        for &(v, w) in terms {
            self.spread(face, v, w, &mut weights);
        }
        let sum: f64 = weights.iter().sum();
        weights.iter_mut().for_each(|w| *w /= sum);
        SurfacePoint::Face {
            face: FaceId(face),
            weights,
        }
    }

    fn vertex(&self, v: u32) -> SurfacePoint {
        if v == self.embedding.steiner {
            self.face_point(self.start_face, &[(v, 1.0)])
        } else {
            SurfacePoint::Vertex(VertexId(v))
        }
    }

    /// The point of sphere point `x` inside triangle `t`.
    fn in_triangle(&self, t: u32, x: Vec3) -> SurfacePoint {
        let tri = self.embedding.triangles[t as usize];
        let p = tri.map(|v| self.points[v as usize]);
        let weights = accurate_determinants([0, 1, 2].map(|k| [x, p[(k + 1) % 3], p[(k + 2) % 3]]));
        let terms: Vec<(u32, f64)> = (0..3).map(|k| (tri[k], weights[k].max(0.0))).collect();
        self.face_point(self.embedding.source_face[t as usize], &terms)
    }

    /// The point at parameter `mu` from `u` to `v` along the triangulation
    /// edge between them, whose two triangles lie in faces `left`, `right`.
    fn on_edge(&self, u: u32, v: u32, mu: f64, faces: [u32; 2]) -> SurfacePoint {
        let s = self.embedding.steiner;
        let mu = mu.clamp(f64::EPSILON, 1.0 - f64::EPSILON);
        if faces[0] != faces[1] && u != s && v != s {
            SurfacePoint::Edge {
                from: VertexId(u),
                to: VertexId(v),
                s: mu,
            }
        } else {
            self.face_point(faces[0], &[(u, 1.0 - mu), (v, mu)])
        }
    }
}

/// The mesh faces left and right of each edge of a triangulation.
fn edge_faces(embedding: &SphereEmbedding, edge_triangles: &[[u32; 2]]) -> Vec<[u32; 2]> {
    edge_triangles
        .iter()
        .map(|sides| sides.map(|t| embedding.source_face[t as usize]))
        .collect()
}

/// The common mesh of `a` and `b` from the overlay of their embeddings, as a
/// validated general correspondence (the super-graph is M, its faces split
/// into triangles); with `snap` = Some(ε), its points snapped within ε and
/// edges collapsed on both sides contracted ([`snap`]).
pub fn common_mesh(
    overlay: &Overlay,
    a: &Mesh,
    a_embedding: &SphereEmbedding,
    b: &Mesh,
    b_embedding: &SphereEmbedding,
    snap: Option<f64>,
) -> Result<(Correspondence, Option<Snapping>), CorrespondenceError> {
    let (to_a, to_b) = surface_points(overlay, a, a_embedding, b, b_embedding);
    // M's faces are strictly convex in both images (the intersection of two
    // triangles, mapped by central projection), so a fan splits them into
    // triangles, which the intrinsic methods need.
    let mut triangles = Vec::with_capacity(overlay.face_vertices.len());
    let mut containing = Vec::with_capacity(overlay.face_vertices.len());
    for f in 0..overlay.face_offsets.len() - 1 {
        let ring = &overlay.face_vertices
            [overlay.face_offsets[f] as usize..overlay.face_offsets[f + 1] as usize];
        for i in 1..ring.len() - 1 {
            triangles.push([ring[0], ring[i], ring[i + 1]]);
            containing.push(overlay.face_triangles[f]);
        }
    }
    let (vertex_count, triangles, to_a, to_b, snapping) = match snap {
        None => (overlay.vertices.len(), triangles, to_a, to_b, None),
        Some(epsilon) => {
            let side = |mesh, embedding, exact, k: usize| {
                let (homes, reference_normals) =
                    snap::references(mesh, embedding, containing.iter().map(|t| t[k]));
                SnapSide {
                    mesh,
                    homes,
                    reference_normals,
                    exact,
                }
            };
            let sides = [side(a, a_embedding, to_a, 0), side(b, b_embedding, to_b, 1)];
            let (faces, [to_a, to_b], snapping) =
                snap::snap(overlay.vertices.len(), triangles, sides, epsilon);
            (to_a.len(), faces, to_a, to_b, Some(snapping))
        }
    };
    let offsets: Vec<i64> = (0..=triangles.len() as i64).map(|k| 3 * k).collect();
    let corners: Vec<i64> = triangles.iter().flatten().map(|&v| v as i64).collect();
    // The validation a loaded file gets, every face's orientation included:
    // built from exact predicates and accurate weights, M passes it by
    // construction, and a saved M loads back.
    let correspondence = Correspondence::new(vertex_count, &offsets, &corners, to_a, to_b, a, b)?;
    Ok((correspondence, snapping))
}

/// Every M vertex's point on A and on B (each side's on its own thread: M
/// has about nine times the inputs' vertices, and both cores are free here).
pub fn surface_points(
    overlay: &Overlay,
    a: &Mesh,
    a_embedding: &SphereEmbedding,
    b: &Mesh,
    b_embedding: &SphereEmbedding,
) -> (Vec<SurfacePoint>, Vec<SurfacePoint>) {
    rayon::join(
        || side_points(overlay, a, a_embedding, 'A'),
        || side_points(overlay, b, b_embedding, 'B'),
    )
}

/// Every M vertex's point on one side's mesh (`side` 'A' or 'B').
fn side_points(
    overlay: &Overlay,
    mesh: &Mesh,
    embedding: &SphereEmbedding,
    side: char,
) -> Vec<SurfacePoint> {
    let on_a = side == 'A';
    let (own_points, other_points) = if on_a {
        (&overlay.a_points, &overlay.b_points)
    } else {
        (&overlay.b_points, &overlay.a_points)
    };
    let surface = Surface::new(mesh, embedding, own_points);
    let edge_triangles = if on_a {
        &overlay.a_edge_triangles
    } else {
        &overlay.b_edge_triangles
    };
    let faces = edge_faces(embedding, edge_triangles);
    // Their signs are exact, so μ lies in [0, 1]; their values accurate, so
    // the crossings along an edge lie in the order the predicates found.
    overlay
        .vertices
        .iter()
        .map(|origin| match (*origin, on_a) {
            (Origin::A { vertex, .. }, true) => surface.vertex(vertex),
            (
                Origin::A {
                    vertex,
                    b_vertex,
                    b_triangle,
                },
                false,
            ) => match b_vertex {
                Some(w) => surface.vertex(w),
                None => surface.in_triangle(b_triangle, other_points[vertex as usize]),
            },
            (Origin::B { vertex, a_triangle }, true) => {
                surface.in_triangle(a_triangle, other_points[vertex as usize])
            }
            (Origin::B { vertex, .. }, false) => surface.vertex(vertex),
            (Origin::Crossing { a_edge, b_edge }, _) => {
                let (own_edge, other_edge) = if on_a {
                    (
                        overlay.a_edges[a_edge as usize],
                        overlay.b_edges[b_edge as usize],
                    )
                } else {
                    (
                        overlay.b_edges[b_edge as usize],
                        overlay.a_edges[a_edge as usize],
                    )
                };
                let [p, q] = own_edge;
                let [c, d] = other_edge;
                let (xp, xq) = (own_points[p as usize], own_points[q as usize]);
                let (xc, xd) = (other_points[c as usize], other_points[d as usize]);
                let [dp, dq] = accurate_determinants([[xc, xd, xp], [xc, xd, xq]]);
                let edge = if on_a { a_edge } else { b_edge };
                surface.on_edge(p, q, crossing_parameter(dp, dq), faces[edge as usize])
            }
        })
        .collect()
}

/// μ = d_p / (d_p − d_q) for the signed distances of an edge's ends from
/// the other edge's plane. Both are zero only where the two edges overlap on
/// one great circle, where the crossing exists only under the symbolic
/// perturbation: it is put at the middle (such inputs are synthetic; the
/// alignment's rotation makes them vanish).
fn crossing_parameter(dp: f64, dq: f64) -> f64 {
    if dp == dq {
        0.5
    } else {
        dp / (dp - dq)
    }
}

/// Why a common mesh could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CommonError {
    #[error("mesh {side}: its spherical embedding failed: {error}")]
    Embedding { side: char, error: MeshError },
    #[error("mesh {side}: its spherical embedding is not bijective after {step}: {detail}")]
    NotBijective {
        side: char,
        step: &'static str,
        detail: String,
    },
    #[error(transparent)]
    Feature(#[from] align::FeatureError),
    #[error(transparent)]
    Overlay(#[from] overlay::OverlayError),
    #[error(transparent)]
    Correspondence(#[from] CorrespondenceError),
    #[error("the map onto A: {0}")]
    Preimages(String),
}

/// What building a common mesh did and how long each step took (seconds).
#[derive(Debug, Clone, Default)]
pub struct CommonReport {
    pub embedding_seconds: [f64; 2],
    pub alignment_seconds: f64,
    pub overlay_seconds: f64,
    pub common_mesh_seconds: f64,
    /// The sphere rotation applied to B's embedding (rows), and its angle.
    pub rotation: [[f64; 3]; 3],
    pub rotation_degrees: f64,
    /// The rotation found between the shapes (Q x_A ≈ x_B, rows), its angle,
    /// what fixed the sphere rotation, and the feature warp's steps.
    pub shape_rotation: [[f64; 3]; 3],
    pub shape_rotation_degrees: f64,
    pub rotation_from: &'static str,
    pub warp_steps: usize,
    /// Smallest spherical area over the mean, A's and B's embeddings.
    pub min_area_ratio: [f64; 2],
    pub crossings: usize,
    pub merged_vertices: usize,
    pub vertices: usize,
    pub faces: usize,
    /// What snapping did, when asked for.
    pub snapping: Option<Snapping>,
    /// What untangling B's mapped embedding did, when built through a map.
    pub untangling: Option<mapped::Untangling>,
}

/// The spherical embedding of `mesh`: the better of the Tutte and the
/// coarse-to-fine starts after at most `iterations` improvement steps each,
/// checked by the validity predicate.
pub fn embed_side(
    mesh: &Mesh,
    iterations: usize,
    side: char,
) -> Result<SphereEmbedding, CommonError> {
    let (embedding, _) = embed(
        mesh.connectivity(),
        mesh.positions(),
        Start::Best,
        iterations,
    )
    .map_err(|error| CommonError::Embedding { side, error })?;
    check_bijective(
        &embedding.points,
        &embedding.triangles,
        side,
        "the improvement",
    )?;
    Ok(embedding)
}

fn check_bijective(
    points: &[Vec3],
    triangles: &[[u32; 3]],
    side: char,
    step: &'static str,
) -> Result<embedding::Validity, CommonError> {
    let verdict = embedding::validity(points, triangles);
    if verdict.is_bijective() {
        Ok(verdict)
    } else {
        Err(CommonError::NotBijective {
            side,
            step,
            detail: format!(
                "{} inverted triangles (the first t{}), degree {}",
                verdict.inverted,
                verdict.first_inverted.unwrap_or(0),
                verdict.degree
            ),
        })
    }
}

/// The common mesh of `a` and `b`, meshes of any connectivity: both embedded
/// on the sphere (with `iterations` improvement steps each, in parallel), B's
/// embedding aligned to A's ([`align`]: turned, and warped onto the
/// feature pairs (vertex of A, vertex of B) if any), the exact overlay, and
/// M with its positions on both; with `snap` = Some(ε), M snapped within ε
/// (1: the compact super-graph).
pub fn correspond(
    a: &Mesh,
    b: &Mesh,
    iterations: usize,
    features: &[(u32, u32)],
    snap: Option<f64>,
) -> Result<(Correspondence, CommonReport), CommonError> {
    align::check_features(features, a.vertex_count(), b.vertex_count())?;
    let mut report = CommonReport::default();
    let timed = |f: &dyn Fn() -> Result<SphereEmbedding, CommonError>| {
        let start = std::time::Instant::now();
        f().map(|e| (e, start.elapsed().as_secs_f64()))
    };
    let (ea, eb) = rayon::join(
        || timed(&|| embed_side(a, iterations, 'A')),
        || timed(&|| embed_side(b, iterations, 'B')),
    );
    let ((ea, ta), (eb, tb)) = (ea?, eb?);
    report.embedding_seconds = [ta, tb];
    aligned(a, &ea, b, eb, features, snap, report)
}

/// [`correspond`] on both embeddings made beforehand ([`embed_side`], in
/// `embedding_seconds`): B's aligned to A's, then the overlay.
pub fn correspond_on(
    a: &Mesh,
    ea: &SphereEmbedding,
    b: &Mesh,
    eb: SphereEmbedding,
    embedding_seconds: [f64; 2],
    features: &[(u32, u32)],
    snap: Option<f64>,
) -> Result<(Correspondence, CommonReport), CommonError> {
    align::check_features(features, a.vertex_count(), b.vertex_count())?;
    let report = CommonReport {
        embedding_seconds,
        ..Default::default()
    };
    aligned(a, ea, b, eb, features, snap, report)
}

/// B's embedding `eb` aligned to A's `ea`, then the overlay.
fn aligned(
    a: &Mesh,
    ea: &SphereEmbedding,
    b: &Mesh,
    mut eb: SphereEmbedding,
    features: &[(u32, u32)],
    snap: Option<f64>,
    mut report: CommonReport,
) -> Result<(Correspondence, CommonReport), CommonError> {
    let start = std::time::Instant::now();
    let alignment = align::align(a, ea, b, &mut eb, features)?;
    let angle = |r: &Matrix3| {
        let trace = r[0][0] + r[1][1] + r[2][2];
        ((trace - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees()
    };
    report.rotation = transpose(&alignment.sphere_rotation);
    report.rotation_degrees = angle(&alignment.sphere_rotation);
    report.shape_rotation = transpose(&alignment.shape_rotation);
    report.shape_rotation_degrees = angle(&alignment.shape_rotation);
    report.rotation_from = alignment.chosen;
    report.warp_steps = alignment.warp_steps;
    let va = check_bijective(&ea.points, &ea.triangles, 'A', "the alignment")?;
    let vb = check_bijective(&eb.points, &eb.triangles, 'B', "the alignment")?;
    report.min_area_ratio = [va.min_area_ratio, vb.min_area_ratio];
    report.alignment_seconds = start.elapsed().as_secs_f64();
    overlaid(a, ea, b, &eb, snap, report)
}

/// The common mesh of `a` and `b` through a map: B's embedding is A's
/// composed with each B vertex's `preimages` on A ([`mapped`]), untangled
/// into a bijection, with the `features` pinned; then the exact overlay as
/// in [`correspond`]. No rotation: B's points are A's sphere's already.
pub fn correspond_mapped(
    a: &Mesh,
    b: &Mesh,
    iterations: usize,
    features: &[(u32, u32)],
    snap: Option<f64>,
    preimages: &[mapped::Preimage],
) -> Result<(Correspondence, CommonReport), CommonError> {
    align::check_features(features, a.vertex_count(), b.vertex_count())?;
    let start = std::time::Instant::now();
    let ea = embed_side(a, iterations, 'A')?;
    let seconds = start.elapsed().as_secs_f64();
    correspond_mapped_on(a, &ea, seconds, b, features, snap, preimages)
}

/// [`correspond_mapped`] on A's embedding `ea` made beforehand
/// ([`embed_side`], in `embedding_seconds`): the map's preimages can be
/// found while A is embedded.
pub fn correspond_mapped_on(
    a: &Mesh,
    ea: &SphereEmbedding,
    embedding_seconds: f64,
    b: &Mesh,
    features: &[(u32, u32)],
    snap: Option<f64>,
    preimages: &[mapped::Preimage],
) -> Result<(Correspondence, CommonReport), CommonError> {
    align::check_features(features, a.vertex_count(), b.vertex_count())?;
    let mut report = CommonReport::default();
    report.embedding_seconds[0] = embedding_seconds;
    let start = std::time::Instant::now();
    let (eb, untangling) = mapped::mapped_embedding(b, ea, preimages, features)?;
    report.untangling = Some(untangling);
    report.rotation = transpose(&crate::geometry::rotation::IDENTITY);
    report.shape_rotation = report.rotation;
    report.rotation_from = "map";
    let va = check_bijective(&ea.points, &ea.triangles, 'A', "the improvement")?;
    let vb = check_bijective(&eb.points, &eb.triangles, 'B', "the untangling")?;
    report.min_area_ratio = [va.min_area_ratio, vb.min_area_ratio];
    report.embedding_seconds[1] = start.elapsed().as_secs_f64();
    overlaid(a, ea, b, &eb, snap, report)
}

/// The exact overlay of two aligned embeddings and M from it, the steps'
/// times and sizes added to `report`.
fn overlaid(
    a: &Mesh,
    ea: &SphereEmbedding,
    b: &Mesh,
    eb: &SphereEmbedding,
    snap: Option<f64>,
    mut report: CommonReport,
) -> Result<(Correspondence, CommonReport), CommonError> {
    let start = std::time::Instant::now();
    let m = overlay::overlay(&ea.points, &ea.triangles, &eb.points, &eb.triangles)?;
    report.overlay_seconds = start.elapsed().as_secs_f64();
    let start = std::time::Instant::now();
    let (correspondence, snapping) = common_mesh(&m, a, ea, b, eb, snap)?;
    report.snapping = snapping;
    report.common_mesh_seconds = start.elapsed().as_secs_f64();
    report.crossings = m.crossings;
    report.merged_vertices = m.merged_vertices;
    report.vertices = correspondence.super_graph().vertex_count();
    report.faces = correspondence.super_graph().face_count();
    Ok((correspondence, report))
}

/// How a spherical embedding starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// Tutte's (E1).
    Tutte,
    /// Coarse to fine (E3), each level relaxed by area.
    CoarseToFine,
    /// Tutte's and coarse to fine with both relaxations, each improved,
    /// keeping the one of lowest energy.
    Best,
}

/// The bijective spherical embedding of `c` from `start`, improved by at
/// most `iterations` steps, and what the improvement did.
pub fn embed(
    c: &Connectivity,
    reference: &[Vec3],
    start: Start,
    iterations: usize,
) -> Result<(SphereEmbedding, Improvement), MeshError> {
    // Split once: every start embeds the same triangles.
    let triangles = split_into_triangles(c, reference)?;
    let improved = |e: SphereEmbedding, steps: usize| {
        if steps == 0 {
            let none = Improvement {
                iterations: 0,
                energy_before: f64::NAN,
                energy_after: f64::NAN,
            };
            return (e, none);
        }
        let mut improving = Improving::new(e, reference, None);
        while improving.steps() < steps && improving.step() {}
        improving.finish()
    };
    let coarse = |relaxation| {
        coarse_to_fine_on(&triangles, reference, relaxation).map(|mut e| {
            steiner_to_south_pole(&mut e);
            e
        })
    };
    match start {
        Start::Tutte => tutte_on(&triangles).map(|e| improved(e, iterations)),
        Start::CoarseToFine => coarse(Relaxation::AreaWeighted).map(|e| improved(e, iterations)),
        Start::Best if iterations == 0 => tutte_on(&triangles).map(|e| improved(e, 0)),
        Start::Best => {
            // One elimination order for every start: they differ only in the
            // start face stellated, and the Steiner vertex eliminated last
            // adds no fill.
            let order = || {
                let t = &triangles.connectivity;
                let mut slot = vertex_order(
                    t.vertex_count(),
                    (0..t.edge_count()).map(|e| {
                        let (u, v) = t.edge_vertices(EdgeId::new(e));
                        let (u, v) = (u.index() as u32, v.index() as u32);
                        (u.max(v), u.min(v))
                    }),
                );
                slot.push(t.vertex_count() as u32);
                slot
            };
            // The starts and the order side by side, then each start's
            // balancing and plan.
            let ((tutte, slot), (uniform, area_weighted)) = rayon::join(
                || (tutte_on(&triangles), order()),
                || {
                    rayon::join(
                        || coarse(Relaxation::Uniform),
                        || coarse(Relaxation::AreaWeighted),
                    )
                },
            );
            // Tutte's comes first: among equals it is kept, and its refusal
            // is the one reported when every start is refused.
            let mut refusal = None;
            let mut started = Vec::with_capacity(3);
            for start in [tutte, uniform, area_weighted] {
                match start {
                    Ok(e) => started.push(e),
                    Err(error) => {
                        refusal.get_or_insert(error);
                    }
                }
            }
            let mut candidates: Vec<Improving> = started
                .into_par_iter()
                .map(|e| Improving::new(e, reference, Some(&slot)))
                .collect();
            if candidates.is_empty() {
                return Err(refusal.expect("a refused start"));
            }
            let best = chosen_start(&mut candidates, iterations.min(TRIAL_STEPS));
            let mut winner = candidates.swap_remove(best);
            drop(candidates);
            while winner.steps() < iterations && winner.step() {}
            Ok(winner.finish())
        }
    }
}

/// Steps the `candidates` side by side, at most `trial` steps each, and
/// returns the index of the one of lowest energy (the first among equals:
/// Tutte's comes first). A candidate is left behind as soon as it cannot
/// win: stalled above the lowest energy, or still above it after the
/// remaining trial steps even at its fastest pace so far — the energies
/// differ by factors on most meshes, so the others stop after a few steps
/// (docs/different-connectivity.md §1.5).
fn chosen_start(candidates: &mut [Improving], trial: usize) -> usize {
    let mut alive = vec![true; candidates.len()];
    let lowest = |candidates: &[Improving], alive: &[bool]| {
        (0..candidates.len())
            .filter(|&k| alive[k])
            .reduce(|best, k| {
                if candidates[k].energy() < candidates[best].energy() {
                    k
                } else {
                    best
                }
            })
            .expect("a candidate")
    };
    for done in 1..=trial {
        // Independent of each other: the steps run side by side.
        candidates
            .par_iter_mut()
            .zip(&alive)
            .filter(|(_, &alive)| alive)
            .for_each(|(candidate, _)| {
                candidate.step();
            });
        let best = lowest(candidates, &alive);
        let floor = candidates[best].energy();
        let remaining = (trial - done) as i32;
        for (k, candidate) in candidates.iter().enumerate() {
            if !alive[k] || k == best {
                continue;
            }
            let hopeless = candidate.finished()
                || candidate.fastest_decrease().is_some_and(|pace| {
                    candidate.energy() * (1.0 - pace.min(1.0)).powi(remaining) > floor
                });
            alive[k] &= !hopeless;
        }
        if alive.iter().filter(|&&a| a).count() == 1 {
            break;
        }
    }
    lowest(candidates, &alive)
}

/// Improvement steps every start gets at most before the lowest energy is
/// chosen (fewer when it cannot win, [`chosen_start`]).
const TRIAL_STEPS: usize = 12;
