//! Oriented half-edge connectivity of a closed polygon mesh (the thesis's
//! VAG, Def. 4.2; its dual, the FAG, is read off the same arrays).
//!
//! Half-edges are stored in face order: the half-edges of face `f` are
//! `face_offsets[f]..face_offsets[f + 1]`, and half-edge `h` starts at the
//! `h`-th entry of the face-vertex list. `next` and `prev` are therefore
//! arithmetic, and only twins, faces and edges need arrays. Connectivity is
//! immutable once built and shared (`Arc`) by every shape that uses it.

use super::error::{Hint, MeshError, More};
use super::ids::{EdgeId, FaceId, HalfedgeId, VertexId, INVALID};

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Connectivity {
    vertex_count: usize,
    face_offsets: Vec<u32>,
    halfedge_origin: Vec<u32>,
    halfedge_face: Vec<u32>,
    halfedge_twin: Vec<u32>,
    halfedge_edge: Vec<u32>,
    edge_halfedge: Vec<u32>,
    vertex_halfedge: Vec<u32>,
}

/// The topological facts computed while building, before any geometric
/// check: the Euler characteristic and genus.
impl Connectivity {
    /// Builds and validates the connectivity from CSR face arrays:
    /// `face_offsets` (F + 1 entries, starting at 0) and `face_vertices`
    /// (the vertex indices of all faces, concatenated, counter-clockwise seen
    /// from outside). Every topological rule of docs/design.md §3.4 is checked here;
    /// the first broken rule is returned, with a count of like offenders.
    pub fn from_csr(
        vertex_count: usize,
        face_offsets: &[i64],
        face_vertices: &[i64],
    ) -> Result<Connectivity, MeshError> {
        let face_count = face_offsets.len().saturating_sub(1);
        if vertex_count == 0 || face_count == 0 {
            return Err(MeshError::Empty {
                vertices: vertex_count,
                faces: face_count,
            });
        }
        if face_vertices.len() >= INVALID as usize || vertex_count >= INVALID as usize {
            return Err(MeshError::TooLarge {
                halfedges: face_vertices.len(),
            });
        }
        check_offsets(face_offsets, face_vertices.len())?;
        let halfedge_count = face_vertices.len();

        let mut offsets = Vec::with_capacity(face_offsets.len());
        offsets.extend(face_offsets.iter().map(|&o| o as u32));
        let mut origin = Vec::with_capacity(halfedge_count);
        let mut halfedge_face = Vec::with_capacity(halfedge_count);
        for f in 0..face_count {
            let (start, end) = (face_offsets[f] as usize, face_offsets[f + 1] as usize);
            let face = FaceId::new(f);
            if end - start < 3 {
                return Err(MeshError::FaceTooFewVertices {
                    face,
                    count: end - start,
                });
            }
            for &index in &face_vertices[start..end] {
                if index < 0 || index as usize >= vertex_count {
                    return Err(MeshError::FaceIndexOutOfRange {
                        face,
                        index,
                        vertex_count,
                    });
                }
                origin.push(index as u32);
                halfedge_face.push(f as u32);
            }
            if let Some(vertex) = repeated_vertex(&origin[start..end]) {
                return Err(MeshError::RepeatedVertexInFace {
                    face,
                    vertex: VertexId(vertex),
                });
            }
        }

        let mut connectivity = Connectivity {
            vertex_count,
            face_offsets: offsets,
            halfedge_origin: origin,
            halfedge_face,
            halfedge_twin: vec![INVALID; halfedge_count],
            halfedge_edge: vec![INVALID; halfedge_count],
            edge_halfedge: Vec::new(),
            vertex_halfedge: vec![INVALID; vertex_count],
        };
        let outgoing = OutgoingLists::new(&connectivity);
        connectivity.link_twins(&outgoing)?;
        connectivity.check_vertices(&outgoing)?;
        connectivity.number_edges();
        connectivity.check_connected()?;
        let euler = connectivity.euler_characteristic();
        if euler != 2 {
            return Err(MeshError::WrongGenus {
                genus: (2 - euler) / 2,
                euler,
            });
        }
        Ok(connectivity)
    }

    /// The same surface with every face's orientation reversed (vertex order
    /// `[v0, v1, …, vk]` becomes `[v0, vk, …, v1]`).
    pub fn reversed(&self) -> Connectivity {
        let (offsets, vertices) = self.reversed_csr();
        Connectivity::from_csr(self.vertex_count, &offsets, &vertices)
            .expect("reversing a valid mesh keeps it valid")
    }

    /// CSR arrays of the faces with reversed orientation.
    pub fn reversed_csr(&self) -> (Vec<i64>, Vec<i64>) {
        let offsets: Vec<i64> = self.face_offsets.iter().map(|&o| o as i64).collect();
        let mut vertices = Vec::with_capacity(self.halfedge_origin.len());
        for f in 0..self.face_count() {
            let ring = &self.halfedge_origin[self.face_range(FaceId::new(f))];
            vertices.push(ring[0] as i64);
            vertices.extend(ring[1..].iter().rev().map(|&v| v as i64));
        }
        (offsets, vertices)
    }

    fn link_twins(&mut self, outgoing: &OutgoingLists) -> Result<(), MeshError> {
        let mut non_manifold: Option<MeshError> = None;
        let mut non_manifold_count = 0usize;
        let mut inconsistent: Option<MeshError> = None;
        let mut inconsistent_count = 0usize;
        let mut open: Option<MeshError> = None;
        let mut open_count = 0usize;
        for h in 0..self.halfedge_origin.len() {
            let u = self.halfedge_origin[h];
            let v = outgoing.target[h];
            let mut same = 0usize;
            let mut first_same = u32::MAX;
            let mut other_same = INVALID;
            for &g in outgoing.of(u) {
                if outgoing.target[g as usize] == v {
                    same += 1;
                    first_same = first_same.min(g);
                    if g as usize != h {
                        other_same = g;
                    }
                }
            }
            let mut opposite = 0usize;
            let mut first_opposite = u32::MAX;
            let mut twin = INVALID;
            for &g in outgoing.of(v) {
                if outgoing.target[g as usize] == u {
                    opposite += 1;
                    first_opposite = first_opposite.min(g);
                    twin = g;
                }
            }
            if same == 1 && opposite == 1 {
                self.halfedge_twin[h] = twin;
                continue;
            }
            // Count each offending edge once: at its lowest half-edge.
            if (h as u32) != first_same || first_opposite < h as u32 {
                continue;
            }
            let (a, b) = (VertexId(u.min(v)), VertexId(u.max(v)));
            if same + opposite > 2 {
                non_manifold_count += 1;
                non_manifold.get_or_insert(MeshError::NonManifoldEdge {
                    a,
                    b,
                    faces: same + opposite,
                    more: More(0),
                });
            } else if same == 2 {
                inconsistent_count += 1;
                inconsistent.get_or_insert(MeshError::InconsistentOrientation {
                    a,
                    b,
                    face_1: FaceId(self.halfedge_face[h]),
                    face_2: FaceId(self.halfedge_face[other_same as usize]),
                    more: More(0),
                });
            } else {
                open_count += 1;
                open.get_or_insert(MeshError::OpenBoundary {
                    a,
                    b,
                    face: FaceId(self.halfedge_face[h]),
                    more: More(0),
                    hint: Hint(None),
                });
            }
        }
        let with_more = |error: Option<MeshError>, count: usize| {
            error.map(|mut e| {
                match &mut e {
                    MeshError::NonManifoldEdge { more, .. }
                    | MeshError::InconsistentOrientation { more, .. }
                    | MeshError::OpenBoundary { more, .. } => *more = More(count - 1),
                    _ => {}
                }
                e
            })
        };
        if let Some(e) = with_more(non_manifold, non_manifold_count) {
            return Err(e);
        }
        if let Some(e) = with_more(inconsistent, inconsistent_count) {
            return Err(e);
        }
        if let Some(e) = with_more(open, open_count) {
            return Err(e);
        }
        Ok(())
    }

    /// Every vertex must be on one fan of at least three faces.
    fn check_vertices(&mut self, outgoing: &OutgoingLists) -> Result<(), MeshError> {
        let mut visited = vec![false; self.halfedge_origin.len()];
        let mut unreferenced: Option<(u32, usize)> = None;
        let mut pinched: Option<(u32, usize, usize)> = None;
        let mut too_few: Option<(u32, usize, usize)> = None;
        for v in 0..self.vertex_count as u32 {
            let out = outgoing.of(v);
            if out.is_empty() {
                let entry = unreferenced.get_or_insert((v, 0));
                entry.1 += 1;
                continue;
            }
            self.vertex_halfedge[v as usize] = out[0];
            let mut fans = 0usize;
            for &start in out {
                if visited[start as usize] {
                    continue;
                }
                fans += 1;
                let mut h = start;
                loop {
                    visited[h as usize] = true;
                    h = self.halfedge_twin[self.prev(HalfedgeId(h)).index()];
                    if h == start {
                        break;
                    }
                }
            }
            if fans > 1 {
                let entry = pinched.get_or_insert((v, fans, 0));
                entry.2 += 1;
            } else if out.len() < 3 {
                let entry = too_few.get_or_insert((v, out.len(), 0));
                entry.2 += 1;
            }
        }
        if let Some((v, count)) = unreferenced {
            return Err(MeshError::UnreferencedVertex {
                vertex: VertexId(v),
                more: More(count - 1),
            });
        }
        if let Some((v, fans, count)) = pinched {
            return Err(MeshError::NonManifoldVertex {
                vertex: VertexId(v),
                fans,
                more: More(count - 1),
                hint: Hint(None),
            });
        }
        if let Some((v, faces, count)) = too_few {
            return Err(MeshError::VertexTooFewFaces {
                vertex: VertexId(v),
                faces,
                more: More(count - 1),
            });
        }
        Ok(())
    }

    fn number_edges(&mut self) {
        let mut edges = Vec::with_capacity(self.halfedge_origin.len() / 2);
        for h in 0..self.halfedge_origin.len() {
            let twin = self.halfedge_twin[h] as usize;
            if self.halfedge_origin[h] < self.halfedge_origin[twin] {
                let e = edges.len() as u32;
                edges.push(h as u32);
                self.halfedge_edge[h] = e;
                self.halfedge_edge[twin] = e;
            }
        }
        self.edge_halfedge = edges;
    }

    fn check_connected(&self) -> Result<(), MeshError> {
        let mut component = vec![INVALID; self.face_count()];
        let mut stack = Vec::new();
        let mut components = 0u32;
        let mut first_unreached = None;
        for seed in 0..self.face_count() {
            if component[seed] != INVALID {
                continue;
            }
            if components == 1 {
                first_unreached = Some(FaceId::new(seed));
            }
            component[seed] = components;
            stack.push(seed as u32);
            while let Some(f) = stack.pop() {
                for h in self.face_range(FaceId(f)) {
                    let g = self.halfedge_face[self.halfedge_twin[h] as usize];
                    if component[g as usize] == INVALID {
                        component[g as usize] = components;
                        stack.push(g);
                    }
                }
            }
            components += 1;
        }
        match first_unreached {
            Some(face) => Err(MeshError::Disconnected {
                components: components as usize,
                face,
            }),
            None => Ok(()),
        }
    }

    // ---- navigation -------------------------------------------------------

    #[inline]
    pub fn vertex_count(&self) -> usize {
        self.vertex_count
    }
    #[inline]
    pub fn face_count(&self) -> usize {
        self.face_offsets.len() - 1
    }
    #[inline]
    pub fn halfedge_count(&self) -> usize {
        self.halfedge_origin.len()
    }
    #[inline]
    pub fn edge_count(&self) -> usize {
        self.edge_halfedge.len()
    }
    pub fn euler_characteristic(&self) -> i64 {
        self.vertex_count as i64 - (self.halfedge_count() / 2) as i64 + self.face_count() as i64
    }
    /// The half-edges of face `f`, counter-clockwise seen from outside.
    #[inline]
    pub fn face_range(&self, f: FaceId) -> std::ops::Range<usize> {
        self.face_offsets[f.index()] as usize..self.face_offsets[f.index() + 1] as usize
    }
    #[inline]
    pub fn face_degree(&self, f: FaceId) -> usize {
        (self.face_offsets[f.index() + 1] - self.face_offsets[f.index()]) as usize
    }
    /// The vertex indices of face `f` in order.
    #[inline]
    pub fn face_vertices(&self, f: FaceId) -> &[u32] {
        &self.halfedge_origin[self.face_range(f)]
    }
    #[inline]
    pub fn face_offsets(&self) -> &[u32] {
        &self.face_offsets
    }
    /// All faces' vertex indices, concatenated (the CSR `indices` array).
    #[inline]
    pub fn all_face_vertices(&self) -> &[u32] {
        &self.halfedge_origin
    }
    #[inline]
    pub fn origin(&self, h: HalfedgeId) -> VertexId {
        VertexId(self.halfedge_origin[h.index()])
    }
    #[inline]
    pub fn target(&self, h: HalfedgeId) -> VertexId {
        self.origin(self.next(h))
    }
    #[inline]
    pub fn face(&self, h: HalfedgeId) -> FaceId {
        FaceId(self.halfedge_face[h.index()])
    }
    #[inline]
    pub fn twin(&self, h: HalfedgeId) -> HalfedgeId {
        HalfedgeId(self.halfedge_twin[h.index()])
    }
    #[inline]
    pub fn edge(&self, h: HalfedgeId) -> EdgeId {
        EdgeId(self.halfedge_edge[h.index()])
    }
    /// The half-edge of edge `e` whose origin has the smaller index.
    #[inline]
    pub fn edge_halfedge(&self, e: EdgeId) -> HalfedgeId {
        HalfedgeId(self.edge_halfedge[e.index()])
    }
    /// The two vertices of edge `e`, smaller index first.
    #[inline]
    pub fn edge_vertices(&self, e: EdgeId) -> (VertexId, VertexId) {
        let h = self.edge_halfedge(e);
        (self.origin(h), self.target(h))
    }
    #[inline]
    pub fn next(&self, h: HalfedgeId) -> HalfedgeId {
        let f = self.halfedge_face[h.index()] as usize;
        let n = h.0 + 1;
        if n == self.face_offsets[f + 1] {
            HalfedgeId(self.face_offsets[f])
        } else {
            HalfedgeId(n)
        }
    }
    #[inline]
    pub fn prev(&self, h: HalfedgeId) -> HalfedgeId {
        let f = self.halfedge_face[h.index()] as usize;
        if h.0 == self.face_offsets[f] {
            HalfedgeId(self.face_offsets[f + 1] - 1)
        } else {
            HalfedgeId(h.0 - 1)
        }
    }
    /// One half-edge leaving vertex `v`.
    #[inline]
    pub fn vertex_halfedge(&self, v: VertexId) -> HalfedgeId {
        HalfedgeId(self.vertex_halfedge[v.index()])
    }
    /// The half-edges leaving `v`, in order around it (one fan: the mesh is
    /// manifold).
    pub fn outgoing(&self, v: VertexId) -> impl Iterator<Item = HalfedgeId> + '_ {
        let start = self.vertex_halfedge(v);
        let mut current = Some(start);
        std::iter::from_fn(move || {
            let h = current?;
            let next = self.twin(self.prev(h));
            current = (next != start).then_some(next);
            Some(h)
        })
    }
    /// Bytes held by the connectivity arrays.
    pub fn heap_bytes(&self) -> usize {
        4 * (self.face_offsets.capacity()
            + self.halfedge_origin.capacity()
            + self.halfedge_face.capacity()
            + self.halfedge_twin.capacity()
            + self.halfedge_edge.capacity()
            + self.edge_halfedge.capacity()
            + self.vertex_halfedge.capacity())
    }
}

fn check_offsets(face_offsets: &[i64], index_count: usize) -> Result<(), MeshError> {
    if face_offsets[0] != 0 {
        return Err(MeshError::FaceOffsets {
            reason: format!("the first offset is {}, not 0", face_offsets[0]),
        });
    }
    let last = *face_offsets.last().unwrap_or(&0);
    if last != index_count as i64 {
        return Err(MeshError::FaceOffsets {
            reason: format!("the last offset is {last}, but there are {index_count} indices"),
        });
    }
    if let Some(w) = face_offsets.windows(2).position(|w| w[1] < w[0]) {
        return Err(MeshError::FaceOffsets {
            reason: format!("offset {} is smaller than offset {}", w + 1, w),
        });
    }
    Ok(())
}

fn repeated_vertex(ring: &[u32]) -> Option<u32> {
    if ring.len() <= 16 {
        for (i, &a) in ring.iter().enumerate() {
            if ring[i + 1..].contains(&a) {
                return Some(a);
            }
        }
        None
    } else {
        let mut sorted = ring.to_vec();
        sorted.sort_unstable();
        sorted.windows(2).find(|w| w[0] == w[1]).map(|w| w[0])
    }
}

/// Half-edges grouped by origin vertex (a counting sort), with each
/// half-edge's target: a temporary index used only while building.
struct OutgoingLists {
    offsets: Vec<u32>,
    halfedges: Vec<u32>,
    target: Vec<u32>,
}

impl OutgoingLists {
    fn new(c: &Connectivity) -> Self {
        let mut offsets = vec![0u32; c.vertex_count + 1];
        for &v in &c.halfedge_origin {
            offsets[v as usize + 1] += 1;
        }
        for i in 0..c.vertex_count {
            offsets[i + 1] += offsets[i];
        }
        let mut cursor = offsets.clone();
        let mut halfedges = vec![0u32; c.halfedge_origin.len()];
        let mut target = Vec::with_capacity(c.halfedge_origin.len());
        for h in 0..c.halfedge_origin.len() {
            let v = c.halfedge_origin[h] as usize;
            halfedges[cursor[v] as usize] = h as u32;
            cursor[v] += 1;
            target.push(c.halfedge_origin[c.next(HalfedgeId(h as u32)).index()]);
        }
        OutgoingLists {
            offsets,
            halfedges,
            target,
        }
    }

    #[inline]
    fn of(&self, v: u32) -> &[u32] {
        &self.halfedges[self.offsets[v as usize] as usize..self.offsets[v as usize + 1] as usize]
    }
}
