//! Correspondence search (thesis ch. 7, docs/design.md §4.6): the work-based shape
//! metrics `W_EGI` and `W_EDI`, and an exact search over every one-to-one
//! correspondence of two topologically equivalent meshes — which the thesis
//! left unimplemented.
//!
//! For topologically equivalent inputs every valid one-to-one correspondence
//! is an orientation-preserving isomorphism of the two oriented plane graphs,
//! and each is fixed by the image of one half-edge: map it, then follow
//! `next` and `twin` on both sides. The search picks a half-edge of A whose
//! *colour* is rarest — face degree, valence and the colours of its `next`
//! and `twin`, refined until they stop splitting — tries every half-edge of
//! B of that colour, grows each map breadth first with an early exit on the
//! first mismatch, and scores the complete ones. Mapping `next` to `next`
//! keeps orientation: a mirror image is never matched to its original.
//!
//! Work terms (Eqs. 7.1–7.4): `W_ω = k_ω |ω^A − ω^B|` per face (area),
//! `W_ζ = k_b |θ^A − θ^B|` per corner (interior angle), `W_S = k_s |l^A − l^B|`
//! per edge, `W_D = k_d |wrap(β^A − β^B)|` per edge (dihedral) and
//! `W_P = k_p |μ^A − μ^B|` per face (distance from the centroid).
//! `W_EGI = Σ W_ω + Σ W_ζ + Σ W_D (+ Σ W_S)`, `W_EDI = Σ W_P + Σ W_ζ + Σ W_D
//! (+ Σ W_S)` (§7.1.2–7.1.3; the thesis's sums have no W_S, so `k_s` is 0 by
//! default).

use crate::geometry::angle::angle_difference;
use crate::mesh::{Connectivity, FaceId, HalfedgeId, Mesh, VertexId};
use thiserror::Error;

/// The user's stiffnesses (Eqs. 7.1–7.4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stiffness {
    pub area: f64,
    pub bend: f64,
    pub stretch: f64,
    pub dihedral: f64,
    pub distance: f64,
}

impl Default for Stiffness {
    fn default() -> Self {
        Stiffness {
            area: 1.0,
            bend: 1.0,
            stretch: 0.0,
            dihedral: 1.0,
            distance: 1.0,
        }
    }
}

/// Which metric scores a correspondence.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShapeMetric {
    Egi,
    Edi,
}

#[derive(Debug, Clone, PartialEq, Error)]
pub enum SearchError {
    #[error("A and B are not topologically equivalent ({reason}): a one-to-one correspondence does not exist; give a general correspondence (a super-graph) instead")]
    NotEquivalent { reason: String },
}

/// One correspondence found: `vertex_map[v]` is the vertex of B that vertex
/// v of A corresponds to, `halfedge_map` the same for half-edges.
#[derive(Debug, Clone, PartialEq)]
pub struct Match {
    pub vertex_map: Vec<u32>,
    pub halfedge_map: Vec<u32>,
    pub work: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct SearchResult {
    /// The `k` best matches, least work first (ties in the order tried).
    pub best: Vec<Match>,
    /// Complete isomorphisms found (all scored).
    pub isomorphisms: usize,
    /// Candidate images of the start half-edge that were tried.
    pub candidates: usize,
}

/// The quantities a metric compares, of one mesh.
struct Shape {
    area: Vec<f64>,
    distance: Vec<f64>,
    interior: Vec<f64>,
    length: Vec<f64>,
    dihedral: Vec<f64>,
}

impl Shape {
    fn of(mesh: &Mesh) -> Shape {
        let distance = crate::geometry::face_distances(
            mesh.connectivity(),
            mesh.positions(),
            mesh.face_normals(),
            mesh.centroid(),
        );
        Shape {
            area: mesh.face_areas().to_vec(),
            distance,
            interior: mesh.interior_angles().to_vec(),
            length: mesh.edge_lengths().to_vec(),
            dihedral: mesh.dihedral_angles().to_vec(),
        }
    }
}

/// `W^φ(A, B)` for the half-edge map `halfedge_map` (A's half-edge → B's).
pub fn work(
    a: &Mesh,
    b: &Mesh,
    halfedge_map: &[u32],
    metric: ShapeMetric,
    stiffness: Stiffness,
) -> f64 {
    work_of(
        a.connectivity(),
        &Shape::of(a),
        b.connectivity(),
        &Shape::of(b),
        halfedge_map,
        metric,
        stiffness,
    )
}

fn work_of(
    ca: &Connectivity,
    sa: &Shape,
    cb: &Connectivity,
    sb: &Shape,
    map: &[u32],
    metric: ShapeMetric,
    k: Stiffness,
) -> f64 {
    let mut total = 0.0;
    for f in 0..ca.face_count() {
        let h = ca.face_range(FaceId::new(f)).start;
        let g = cb.face(HalfedgeId(map[h])).index();
        total += match metric {
            ShapeMetric::Egi => k.area * (sa.area[f] - sb.area[g]).abs(),
            ShapeMetric::Edi => k.distance * (sa.distance[f] - sb.distance[g]).abs(),
        };
    }
    for (h, &g) in map.iter().enumerate() {
        total += k.bend * (sa.interior[h] - sb.interior[g as usize]).abs();
    }
    for e in 0..ca.edge_count() {
        let h = ca.edge_halfedge(crate::mesh::EdgeId::new(e)).index();
        let g = cb.edge(HalfedgeId(map[h])).index();
        total += k.stretch * (sa.length[e] - sb.length[g]).abs();
        total += k.dihedral * angle_difference(sa.dihedral[e], sb.dihedral[g]).abs();
    }
    total
}

/// Every half-edge's colour: face degree and origin valence, refined by the
/// colours of `next` and `twin`. The same function on both meshes, so equal
/// structure gets equal colours. Refining stops when the colours stop
/// splitting, when A's rarest colour is unique (one start to try: nothing to
/// gain), or when the rarest colour has not shrunk for [`PATIENCE`] rounds
/// (a symmetric mesh: its rarest class is an orbit of the symmetry, and the
/// rounds to full stability grow with the diameter). Colours only prune: the
/// growth checks every map, so stopping early is never wrong.
fn colours(a: &Connectivity, b: &Connectivity) -> (Vec<u64>, Vec<u64>) {
    let start = |c: &Connectivity| -> Vec<u64> {
        (0..c.halfedge_count())
            .map(|h| {
                let h = HalfedgeId::new(h);
                let valence = c.outgoing(c.origin(h)).count() as u64;
                mix(c.face_degree(c.face(h)) as u64, valence)
            })
            .collect()
    };
    let refine = |c: &Connectivity, colour: &[u64]| -> Vec<u64> {
        (0..c.halfedge_count())
            .map(|h| {
                let id = HalfedgeId::new(h);
                mix(
                    mix(colour[h], colour[c.next(id).index()]),
                    colour[c.twin(id).index()].rotate_left(17),
                )
            })
            .collect()
    };
    // Colours are already well-mixed 64-bit values: they hash as themselves.
    let mut seen: std::collections::HashMap<u64, (u32, u32), IdentityHash> =
        std::collections::HashMap::with_capacity_and_hasher(
            a.halfedge_count() + b.halfedge_count(),
            IdentityHash,
        );
    // (distinct colours over both, size of A's rarest colour)
    let mut census = |x: &[u64], y: &[u64]| {
        seen.clear();
        for &c in x {
            seen.entry(c).or_default().0 += 1;
        }
        for &c in y {
            seen.entry(c).or_default().1 += 1;
        }
        let rarest = seen.values().filter(|n| n.0 > 0).map(|n| n.0).min();
        (seen.len(), rarest.unwrap_or(0))
    };
    let (mut x, mut y) = (start(a), start(b));
    let (mut count, mut rarest) = census(&x, &y);
    let mut stale = 0;
    loop {
        if rarest <= 1 || stale >= PATIENCE {
            return (x, y);
        }
        let (nx, ny) = (refine(a, &x), refine(b, &y));
        let (next, next_rarest) = census(&nx, &ny);
        if next <= count {
            return (x, y);
        }
        stale = if next_rarest < rarest { 0 } else { stale + 1 };
        (x, y, count, rarest) = (nx, ny, next, next_rarest);
    }
}

/// Refinement rounds without a smaller rarest colour before refining stops.
const PATIENCE: usize = 8;

/// A hasher that passes a well-mixed `u64` through.
#[derive(Clone, Copy, Default)]
struct IdentityHash;

impl std::hash::BuildHasher for IdentityHash {
    type Hasher = IdentityHasher;
    fn build_hasher(&self) -> IdentityHasher {
        IdentityHasher(0)
    }
}

#[derive(Default)]
struct IdentityHasher(u64);

impl std::hash::Hasher for IdentityHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = mix(self.0, b as u64);
        }
    }
    fn write_u64(&mut self, value: u64) {
        self.0 = value;
    }
}

#[inline]
fn mix(a: u64, b: u64) -> u64 {
    // splitmix64 of the pair: deterministic, well spread.
    let mut z = a
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(b)
        .wrapping_add(0x632B_E59B_D9B4_E019);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Calls `found` with every orientation-preserving isomorphism from A's
/// oriented plane graph to B's (as a half-edge map); returns the number of
/// candidates tried.
pub fn isomorphisms(
    a: &Connectivity,
    b: &Connectivity,
    mut found: impl FnMut(&[u32]),
) -> Result<usize, SearchError> {
    let counts = |c: &Connectivity| (c.vertex_count(), c.edge_count(), c.face_count());
    if counts(a) != counts(b) {
        let ((va, ea, fa), (vb, eb, fb)) = (counts(a), counts(b));
        return Err(SearchError::NotEquivalent {
            reason: format!(
                "A has {va} vertices, {ea} edges and {fa} faces, B has {vb}, {eb} and {fb}"
            ),
        });
    }
    let (ca, cb) = colours(a, b);
    let mut histogram: std::collections::HashMap<u64, (usize, usize)> = Default::default();
    for &x in &ca {
        histogram.entry(x).or_default().0 += 1;
    }
    for &y in &cb {
        histogram.entry(y).or_default().1 += 1;
    }
    if let Some((_, (x, y))) = histogram.iter().find(|(_, (x, y))| x != y) {
        return Err(SearchError::NotEquivalent {
            reason: format!(
                "their half-edges differ in local structure ({x} against {y} of one kind)"
            ),
        });
    }
    // The rarest colour, ties by the lowest half-edge of A.
    let start = (0..ca.len())
        .min_by_key(|&h| (histogram[&ca[h]].0, h))
        .expect("a mesh has half-edges");
    let candidates: Vec<usize> = (0..cb.len()).filter(|&g| cb[g] == ca[start]).collect();
    let n = a.halfedge_count();
    let mut map = vec![u32::MAX; n];
    let mut used = vec![false; n];
    let mut assigned: Vec<u32> = Vec::with_capacity(n);
    let mut stack: Vec<(u32, u32)> = Vec::with_capacity(n);
    for &g0 in &candidates {
        for &h in &assigned {
            used[map[h as usize] as usize] = false;
            map[h as usize] = u32::MAX;
        }
        assigned.clear();
        stack.clear();
        stack.push((start as u32, g0 as u32));
        let mut ok = true;
        while let Some((h, g)) = stack.pop() {
            let (hu, gu) = (h as usize, g as usize);
            if map[hu] != u32::MAX {
                if map[hu] != g {
                    ok = false;
                    break;
                }
                continue;
            }
            if used[gu] || ca[hu] != cb[gu] {
                ok = false;
                break;
            }
            map[hu] = g;
            used[gu] = true;
            assigned.push(h);
            let (hi, gi) = (HalfedgeId(h), HalfedgeId(g));
            stack.push((a.next(hi).0, b.next(gi).0));
            stack.push((a.twin(hi).0, b.twin(gi).0));
        }
        if ok && assigned.len() == n {
            found(&map);
        }
    }
    Ok(candidates.len())
}

/// The exact search: every orientation-preserving isomorphism, scored by
/// `metric`; the `k` least-work ones.
pub fn search(
    a: &Mesh,
    b: &Mesh,
    metric: ShapeMetric,
    stiffness: Stiffness,
    k: usize,
) -> Result<SearchResult, SearchError> {
    let (ca, cb) = (a.connectivity(), b.connectivity());
    let (sa, sb) = (Shape::of(a), Shape::of(b));
    let mut best: Vec<Match> = Vec::new();
    let mut isomorphisms_found = 0;
    let candidates = isomorphisms(ca, cb, |map| {
        isomorphisms_found += 1;
        let w = work_of(ca, &sa, cb, &sb, map, metric, stiffness);
        // Keep the k best; a later match must be strictly better to displace
        // an earlier one (ties stay in the order tried: deterministic).
        let place = best.partition_point(|m| m.work <= w);
        if place < k.max(1) {
            let vertex_map = (0..ca.vertex_count())
                .map(|v| {
                    cb.origin(HalfedgeId(
                        map[ca.vertex_halfedge(VertexId::new(v)).index()],
                    ))
                    .0
                })
                .collect();
            best.insert(
                place,
                Match {
                    vertex_map,
                    halfedge_map: map.to_vec(),
                    work: w,
                },
            );
            best.truncate(k.max(1));
        }
    })?;
    if isomorphisms_found == 0 {
        return Err(SearchError::NotEquivalent {
            reason: "no orientation-preserving isomorphism maps A's graph onto B's".into(),
        });
    }
    Ok(SearchResult {
        best,
        isomorphisms: isomorphisms_found,
        candidates,
    })
}
