//! Two-phase intrinsic interpolation (thesis ch. 5.2 and 6): phase 1 rebuilds
//! the face normals of M(t) from interpolated dihedral and outface angles by
//! breadth-first propagation over the face adjacency graph (FAG); phase 2
//! rebuilds the vertices from interpolated edge lengths and interior angles
//! over the vertex adjacency graph (VAG).
//!
//! Two forms share the plan's structure:
//!
//! * [`TwoPhaseForm::Thesis`] — the thesis's rule exactly. A face a is
//!   computed from every already computed pair (c, b) of faces consecutive
//!   with a around a vertex: the outface normal `e_{b,c}` is rebuilt from
//!   `N_b` and `N_c`, turned by the outface angle about `N_b` (Eq. 5.3), and
//!   `N_b` is turned about `T_{b,a} = N_b × e_{b,a}` by the dihedral angle
//!   (Eq. 5.4); the candidates are averaged with the weights of Eq. 6.6.
//!   Vertices follow Eq. 6.2 with the weights of Eq. 6.5. Guards where the
//!   thesis divides by zero: the weight `|l_bc| / |l_ba|` takes
//!   `max(|l_ba|, 1e-9)` as denominator (and equal weights when every `l_bc`
//!   is 0); where `N_b` and `N_c` are parallel (coplanar faces) `e_{b,c}` is
//!   undefined, and A's edge tangent carried by the shortest arc from `N_b^A`
//!   to `N_b(t)` stands in for it (this guard alone is not rotation
//!   invariant; it acts only on coplanar neighbours).
//!
//! * [`TwoPhaseForm::Frames`] — each face carries an orthonormal frame
//!   (`N` and the direction `u` of its first half-edge); crossing an edge is
//!   the fixed rotation made of the edge's turning angle in b, the dihedral
//!   angle and its turning angle in a — well defined on coplanar faces and
//!   smooth meshes. A face is averaged over every computed neighbour, a
//!   vertex over every computed neighbour and both faces of the joining edge
//!   (equal weights: nothing here is ill-conditioned).
//!
//! Both start as the thesis does: the start edge maximises
//! `min(l^A, l^B)` (values within 1e-9 rad count as ties, broken by the
//! lowest edge index, so rotated copies pick the same edge), the first frame
//! `{N0, e01, N0 × e01}` moves by the shortest rotation K(t) with K(1) F^A =
//! F^B (DESIGN.md §4.2: K(t) moves the whole frame, so `N0(t) = K(t) N0^A`),
//! `v0` is put at the origin and `v1 = v0 + l̃01(t) T01(t)`. Finally the
//! in-between is translated so that its volume centroid is the lerp of the
//! end centroids (instead of the thesis's lerped v0): the same invariances,
//! but no drift of the whole shape towards the side v0 is on. At t = 0 and
//! t = 1 the inputs are returned exactly.

use super::propagation::{breadth_first, Propagation};
use super::{Interpolator, Method, MorphPair, Workspace};
use crate::geometry::rotation::{rotate, rotate_by, rotate_perpendicular, FrameMotion, Matrix3};
use crate::geometry::vector::{add, cross, dot, lerp, norm, normalize, scale, sub, Vec3};
use crate::geometry::{self, halfedge_vector, trig};
use crate::intrinsic::PairParameters;
use crate::mesh::{Connectivity, EdgeId, FaceId, HalfedgeId, VertexId};
use std::sync::Arc;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TwoPhaseForm {
    Thesis,
    Frames,
}

/// Thesis phase 1: face a from the computed pair (c, b) around a vertex.
#[derive(Debug, Clone, Copy)]
struct FacePair {
    b: u32,
    c: u32,
    edge_ba: u32,
    edge_bc: u32,
    /// The half-edge of b on the edge b–c.
    halfedge_bc: u32,
    /// The corner of b at the shared vertex (its interior angle).
    corner: u32,
    /// +1 when c is across the corner's incoming edge and a across its
    /// outgoing edge (θ = π − α), −1 the other way round.
    sign: f64,
}

/// Frame form phase 1: face a from computed neighbour b across one edge.
#[derive(Debug, Clone, Copy)]
struct FaceLink {
    b: u32,
    /// The half-edge of b on the shared edge, and its twin in a.
    halfedge_b: u32,
    halfedge_a: u32,
    edge: u32,
}

/// Thesis phase 2: vertex a from computed vertices c, b consecutive with a
/// around face `face` (Eq. 6.2).
#[derive(Debug, Clone, Copy)]
struct VertexPair {
    b: u32,
    c: u32,
    face: u32,
    /// The corner at b in `face`.
    corner: u32,
    /// θ̃ = sign · α: −1 when c → b → a runs counter-clockwise.
    sign: f64,
    edge_ba: u32,
    edge_bc: u32,
}

/// Frame form phase 2: vertex a from computed neighbour b along a half-edge
/// of `face` between them.
#[derive(Debug, Clone, Copy)]
struct VertexLink {
    b: u32,
    face: u32,
    halfedge: u32,
    /// +1 when the half-edge runs b → a, −1 when it runs a → b.
    sign: f64,
    edge: u32,
}

enum Phases {
    Thesis {
        faces: Propagation<FacePair>,
        vertices: Propagation<VertexPair>,
    },
    Frames {
        faces: Propagation<FaceLink>,
        vertices: Propagation<VertexLink>,
    },
}

pub struct TwoPhasePlan {
    form: TwoPhaseForm,
    connectivity: Arc<Connectivity>,
    parameters: PairParameters,
    /// The start edge's half-edge in f0, running v0 → v1.
    start: HalfedgeId,
    /// F^A = {N0, e01, N0 × e01} and the motion K(t) taking it to F^B.
    first_frame: Matrix3,
    motion: FrameMotion,
    phases: Phases,
    centroid_a: Vec3,
    centroid_b: Vec3,
    positions_a: Vec<Vec3>,
    positions_b: Vec<Vec3>,
    /// A's face normals, for the coplanar guard of the thesis form.
    normals_a: Vec<Vec3>,
}

/// The interpolated values of one edge at the frame's t, packed together
/// because the pairs read them together from scattered edges.
#[derive(Debug, Clone, Copy, Default)]
struct EdgeValues {
    /// l(t), cos l(t), sin l(t), l̃(t).
    bend: f64,
    cos: f64,
    sin: f64,
    length: f64,
}

/// Per-evaluation memory: the results of phase 1 and, computed once per
/// frame, the interpolated parameters with the cosine and sine of every
/// angle (each is used by several pairs).
struct Scratch {
    normals: Vec<Vec3>,
    directions: Vec<Vec3>,
    edges: Vec<EdgeValues>,
    /// Per corner: (cos, sin) of α(t) (thesis form) or of the half-edge's
    /// turning angle φ(t) (frame form).
    corners: Vec<[f64; 2]>,
    /// Staging for the vectorised cosines and sines.
    angle: Vec<f64>,
    cos: Vec<f64>,
    sin: Vec<f64>,
}

impl Scratch {
    fn fill(&mut self, form: TwoPhaseForm, p: &PairParameters, t: f64) {
        let edges = self.edges.len();
        for e in 0..edges {
            self.angle[e] = p.dihedral_angle(e, t);
        }
        trig::cos_sin(
            &self.angle[..edges],
            &mut self.cos[..edges],
            &mut self.sin[..edges],
        );
        for (e, values) in self.edges.iter_mut().enumerate() {
            *values = EdgeValues {
                bend: self.angle[e],
                cos: self.cos[e],
                sin: self.sin[e],
                length: p.edge_length(e, t),
            };
        }
        let corners = self.corners.len();
        for h in 0..corners {
            let corner = HalfedgeId::new(h);
            self.angle[h] = match form {
                TwoPhaseForm::Thesis => p.interior_angle(corner, t),
                TwoPhaseForm::Frames => p.turning_angle(corner, t),
            };
        }
        trig::cos_sin(
            &self.angle[..corners],
            &mut self.cos[..corners],
            &mut self.sin[..corners],
        );
        for (h, values) in self.corners.iter_mut().enumerate() {
            *values = [self.cos[h], self.sin[h]];
        }
    }
}

impl TwoPhasePlan {
    pub fn new(pair: &MorphPair, form: TwoPhaseForm) -> TwoPhasePlan {
        let connectivity = pair.connectivity().clone();
        let c = &*connectivity;
        let parameters = PairParameters::new(&pair.a, &pair.b);
        let start = start_halfedge(c, &parameters);
        let first = |mesh: &crate::mesh::Mesh| -> Matrix3 {
            let n = mesh.face_normals()[c.face(start).index()];
            let e = mesh.outface_normals()[start.index()];
            [n, e, cross(n, e)]
        };
        let first_frame = first(&pair.a);
        let motion = FrameMotion::between(&first_frame, &first(&pair.b));
        let f0 = c.face(start).0;
        let f1 = c.face(c.twin(start)).0;
        let v0 = c.origin(start).0;
        let v1 = c.target(start).0;
        let phases = match form {
            TwoPhaseForm::Thesis => Phases::Thesis {
                faces: breadth_first(
                    c.face_count(),
                    &[f0, f1],
                    |a, out| face_neighbours(c, a, out),
                    |a, done, out| thesis_face_pairs(c, a, done, out),
                ),
                vertices: breadth_first(
                    c.vertex_count(),
                    &[v0, v1],
                    |a, out| vertex_neighbours(c, a, out),
                    |a, done, out| thesis_vertex_pairs(c, a, done, out),
                ),
            },
            TwoPhaseForm::Frames => Phases::Frames {
                faces: breadth_first(
                    c.face_count(),
                    &[f0],
                    |a, out| face_neighbours(c, a, out),
                    |a, done, out| frame_face_links(c, a, done, out),
                ),
                vertices: breadth_first(
                    c.vertex_count(),
                    &[v0],
                    |a, out| vertex_neighbours(c, a, out),
                    |a, done, out| frame_vertex_links(c, a, done, out),
                ),
            },
        };
        TwoPhasePlan {
            form,
            connectivity: connectivity.clone(),
            parameters,
            start,
            first_frame,
            motion,
            phases,
            centroid_a: pair.a.centroid(),
            centroid_b: pair.b.centroid(),
            positions_a: pair.a.positions().to_vec(),
            positions_b: pair.b.positions().to_vec(),
            normals_a: pair.a.face_normals().to_vec(),
        }
    }

    /// Phase 1, thesis form: unit normals of every face into `scratch.normals`.
    fn thesis_normals(&self, t: f64, faces: &Propagation<FacePair>, scratch: &mut Scratch) {
        let c = &*self.connectivity;
        let h01 = self.start;
        let e01_index = c.edge(h01).index();
        let n0 = self.motion.apply(t, self.first_frame[0]);
        let e01 = self.motion.apply(t, self.first_frame[1]);
        let normals = &mut scratch.normals;
        normals[c.face(h01).index()] = n0;
        normals[c.face(c.twin(h01)).index()] = rotate_perpendicular(
            cross(n0, e01),
            scratch.edges[e01_index].cos,
            scratch.edges[e01_index].sin,
            n0,
        );
        for (k, &a) in faces.order.iter().enumerate() {
            let mut weighted = [0.0; 3];
            let mut plain = [0.0; 3];
            for pair in faces.pairs_of(k) {
                let nb = normals[pair.b as usize];
                let nc = normals[pair.c as usize];
                let ba = scratch.edges[pair.edge_ba as usize];
                let bc = scratch.edges[pair.edge_bc as usize];
                let tangent_bc = self.tangent_from_normals(pair, nb, nc, bc.sin);
                let e_bc = cross(tangent_bc, nb);
                // θ = ±(π − α): cos θ = −cos α, sin θ = ±sin α.
                let [cos_alpha, sin_alpha] = scratch.corners[pair.corner as usize];
                let e_ba = rotate_perpendicular(nb, -cos_alpha, pair.sign * sin_alpha, e_bc);
                let candidate = rotate_perpendicular(cross(nb, e_ba), ba.cos, ba.sin, nb);
                let w = bc.bend.abs() / ba.bend.abs().max(1e-9);
                weighted = add(weighted, scale(candidate, w));
                plain = add(plain, candidate);
            }
            normals[a as usize] = if norm(weighted) > 1e-12 {
                normalize(weighted)
            } else {
                normalize(plain)
            };
        }
    }

    /// `T_{b,c}` from the normals (`N_b × N_c / sin l_bc`, Eq. 5.2), or the
    /// coplanar guard.
    fn tangent_from_normals(&self, pair: &FacePair, nb: Vec3, nc: Vec3, sin_bc: f64) -> Vec3 {
        let c = &*self.connectivity;
        let product = cross(nb, nc);
        let length = norm(product);
        if length > 1e-9 {
            let sign = if sin_bc < 0.0 { -1.0 } else { 1.0 };
            return scale(product, sign / length);
        }
        let h = HalfedgeId(pair.halfedge_bc);
        let tangent_a = normalize(halfedge_vector(c, &self.positions_a, h));
        let na = self.normals_a[pair.b as usize];
        let axis = cross(na, nb);
        let s = norm(axis);
        if s < 1e-15 {
            return if dot(na, nb) > 0.0 {
                tangent_a
            } else {
                scale(tangent_a, -1.0)
            };
        }
        rotate(scale(axis, 1.0 / s), s.atan2(dot(na, nb)), tangent_a)
    }

    /// Phase 1, frame form: normals and first-half-edge directions.
    fn frames(&self, t: f64, faces: &Propagation<FaceLink>, scratch: &mut Scratch) {
        let c = &*self.connectivity;
        let h01 = self.start;
        let n0 = self.motion.apply(t, self.first_frame[0]);
        let tangent = self.motion.apply(t, self.first_frame[2]);
        let f0 = c.face(h01).index();
        let turn = &scratch.corners;
        let [cos0, sin0] = turn[h01.index()];
        scratch.normals[f0] = n0;
        scratch.directions[f0] = rotate_perpendicular(n0, cos0, -sin0, tangent);
        for (k, &a) in faces.order.iter().enumerate() {
            let mut n_sum = [0.0; 3];
            let mut u_sum = [0.0; 3];
            for link in faces.pairs_of(k) {
                let b = link.b as usize;
                let nb = scratch.normals[b];
                let (hb, ha, e) = (
                    link.halfedge_b as usize,
                    link.halfedge_a as usize,
                    link.edge as usize,
                );
                let [cos_b, sin_b] = turn[hb];
                let tangent = rotate_perpendicular(nb, cos_b, sin_b, scratch.directions[b]);
                let bend = scratch.edges[e];
                let na = rotate_perpendicular(tangent, bend.cos, bend.sin, nb);
                let [cos_a, sin_a] = turn[ha];
                let ua = rotate_perpendicular(na, cos_a, -sin_a, scale(tangent, -1.0));
                n_sum = add(n_sum, na);
                u_sum = add(u_sum, ua);
            }
            let n = normalize(n_sum);
            scratch.normals[a as usize] = n;
            scratch.directions[a as usize] = normalize(sub(u_sum, scale(n, dot(u_sum, n))));
        }
    }

    fn thesis_vertices(
        &self,
        t: f64,
        vertices: &Propagation<VertexPair>,
        scratch: &Scratch,
        out: &mut [Vec3],
    ) {
        let c = &*self.connectivity;
        let h01 = self.start;
        let n0 = scratch.normals[c.face(h01).index()];
        let e01 = self.motion.apply(t, self.first_frame[1]);
        out[c.origin(h01).index()] = [0.0; 3];
        out[c.target(h01).index()] = scale(
            normalize(cross(n0, e01)),
            scratch.edges[c.edge(h01).index()].length,
        );
        for (k, &a) in vertices.order.iter().enumerate() {
            let mut sum = [0.0; 3];
            let mut weights = 0.0;
            for pair in vertices.pairs_of(k) {
                let vb = out[pair.b as usize];
                let e_bc = normalize(sub(out[pair.c as usize], vb));
                let [cos_alpha, sin_alpha] = scratch.corners[pair.corner as usize];
                // θ̃ = ±α (Eq. 6.1); e_bc need not lie in the face's plane here.
                let direction = rotate_by(
                    scratch.normals[pair.face as usize],
                    cos_alpha,
                    pair.sign * sin_alpha,
                    e_bc,
                );
                let l_ba = scratch.edges[pair.edge_ba as usize].length;
                let w = scratch.edges[pair.edge_bc as usize].length / l_ba;
                sum = add(sum, scale(add(vb, scale(direction, l_ba)), w));
                weights += w;
            }
            out[a as usize] = scale(sum, 1.0 / weights);
        }
    }

    fn frame_vertices(
        &self,
        vertices: &Propagation<VertexLink>,
        scratch: &Scratch,
        out: &mut [Vec3],
    ) {
        let c = &*self.connectivity;
        out[c.origin(self.start).index()] = [0.0; 3];
        for (k, &a) in vertices.order.iter().enumerate() {
            let links = vertices.pairs_of(k);
            let mut sum = [0.0; 3];
            for link in links {
                let f = link.face as usize;
                let h = link.halfedge as usize;
                let [cos, sin] = scratch.corners[h];
                let along =
                    rotate_perpendicular(scratch.normals[f], cos, sin, scratch.directions[f]);
                let step = scale(along, link.sign * scratch.edges[link.edge as usize].length);
                sum = add(sum, add(out[link.b as usize], step));
            }
            out[a as usize] = scale(sum, 1.0 / links.len() as f64);
        }
    }
}

impl Interpolator for TwoPhasePlan {
    fn method(&self) -> Method {
        match self.form {
            TwoPhaseForm::Thesis => Method::TwoPhase,
            TwoPhaseForm::Frames => Method::TwoPhaseFrames,
        }
    }

    fn connectivity(&self) -> &Arc<Connectivity> {
        &self.connectivity
    }

    fn workspace(&self) -> Workspace {
        let c = &*self.connectivity;
        let (faces, edges, corners) = (c.face_count(), c.edge_count(), c.halfedge_count());
        Box::new(Scratch {
            normals: vec![[0.0; 3]; faces],
            directions: vec![[0.0; 3]; faces],
            edges: vec![EdgeValues::default(); edges],
            corners: vec![[0.0; 2]; corners],
            angle: vec![0.0; corners.max(edges)],
            cos: vec![0.0; corners.max(edges)],
            sin: vec![0.0; corners.max(edges)],
        })
    }

    fn evaluate_with(&self, t: f64, workspace: &mut Workspace, out: &mut [Vec3]) {
        if t == 0.0 || t == 1.0 {
            out.copy_from_slice(if t == 0.0 {
                &self.positions_a
            } else {
                &self.positions_b
            });
            return;
        }
        let scratch = workspace
            .downcast_mut::<Scratch>()
            .expect("a workspace made by this plan");
        scratch.fill(self.form, &self.parameters, t);
        match &self.phases {
            Phases::Thesis { faces, vertices } => {
                self.thesis_normals(t, faces, scratch);
                self.thesis_vertices(t, vertices, scratch, out);
            }
            Phases::Frames { faces, vertices } => {
                self.frames(t, faces, scratch);
                self.frame_vertices(vertices, scratch, out);
            }
        }
        let (_, centroid) = geometry::volume_and_centroid(&self.connectivity, out);
        let shift = sub(lerp(self.centroid_a, self.centroid_b, t), centroid);
        for v in out.iter_mut() {
            *v = add(*v, shift);
        }
    }
}

/// The start edge (thesis §5.2.1): maximal `min(l^A, l^B)`, ties (within
/// 1e-9 rad) to the lowest edge index; its half-edge from the smaller vertex.
fn start_halfedge(c: &Connectivity, p: &PairParameters) -> HalfedgeId {
    let score = |e: usize| p.a.dihedral_angle[e].min(p.b.dihedral_angle[e]);
    let best = (0..c.edge_count())
        .map(score)
        .fold(f64::NEG_INFINITY, f64::max);
    let edge = (0..c.edge_count())
        .find(|&e| score(e) >= best - 1e-9)
        .unwrap_or(0);
    c.edge_halfedge(EdgeId::new(edge))
}

fn face_neighbours(c: &Connectivity, a: u32, out: &mut Vec<u32>) {
    for h in c.face_range(FaceId(a)) {
        out.push(c.face(c.twin(HalfedgeId::new(h))).0);
    }
}

fn vertex_neighbours(c: &Connectivity, a: u32, out: &mut Vec<u32>) {
    for h in c.outgoing(VertexId(a)) {
        out.push(c.target(h).0);
    }
}

fn thesis_face_pairs(c: &Connectivity, a: u32, done: &[bool], out: &mut Vec<FacePair>) {
    for g in c.face_range(FaceId(a)) {
        let h = c.twin(HalfedgeId::new(g)); // in b, on the edge b–a
        let b = c.face(h).0;
        if !done[b as usize] {
            continue;
        }
        // At h's origin, a is across the corner's outgoing edge h and c across
        // the incoming prev(h); at h's target (corner next(h)) the reverse.
        let ends = [(c.prev(h), h, 1.0), (c.next(h), c.next(h), -1.0)];
        for (across_c, corner, sign) in ends {
            let other = c.face(c.twin(across_c)).0;
            if other != a && done[other as usize] {
                out.push(FacePair {
                    b,
                    c: other,
                    edge_ba: c.edge(h).0,
                    edge_bc: c.edge(across_c).0,
                    halfedge_bc: across_c.0,
                    corner: corner.0,
                    sign,
                });
            }
        }
    }
}

fn frame_face_links(c: &Connectivity, a: u32, done: &[bool], out: &mut Vec<FaceLink>) {
    for g in c.face_range(FaceId(a)) {
        let g = HalfedgeId::new(g);
        let h = c.twin(g);
        let b = c.face(h).0;
        if done[b as usize] {
            out.push(FaceLink {
                b,
                halfedge_b: h.0,
                halfedge_a: g.0,
                edge: c.edge(h).0,
            });
        }
    }
}

fn thesis_vertex_pairs(c: &Connectivity, a: u32, done: &[bool], out: &mut Vec<VertexPair>) {
    for h in c.outgoing(VertexId(a)) {
        let face = c.face(h).0;
        // b after a in the face: a → b → c counter-clockwise, so c → b → a
        // runs clockwise and θ̃ = +α at b.
        let next = c.next(h);
        let (b, cc) = (c.origin(next).0, c.target(next).0);
        if done[b as usize] && done[cc as usize] && cc != a {
            out.push(VertexPair {
                b,
                c: cc,
                face,
                corner: next.0,
                sign: 1.0,
                edge_ba: c.edge(h).0,
                edge_bc: c.edge(next).0,
            });
        }
        // b before a: c → b → a counter-clockwise, θ̃ = −α at b.
        let prev = c.prev(h);
        let before = c.prev(prev);
        let (b, cc) = (c.origin(prev).0, c.origin(before).0);
        if done[b as usize] && done[cc as usize] && cc != a {
            out.push(VertexPair {
                b,
                c: cc,
                face,
                corner: prev.0,
                sign: -1.0,
                edge_ba: c.edge(prev).0,
                edge_bc: c.edge(before).0,
            });
        }
    }
}

fn frame_vertex_links(c: &Connectivity, a: u32, done: &[bool], out: &mut Vec<VertexLink>) {
    for h in c.outgoing(VertexId(a)) {
        // h runs a → b in its face; prev(h) runs b' → a in the same face.
        let b = c.target(h).0;
        if done[b as usize] {
            out.push(VertexLink {
                b,
                face: c.face(h).0,
                halfedge: h.0,
                sign: -1.0,
                edge: c.edge(h).0,
            });
        }
        let prev = c.prev(h);
        let b = c.origin(prev).0;
        if done[b as usize] {
            out.push(VertexLink {
                b,
                face: c.face(prev).0,
                halfedge: prev.0,
                sign: 1.0,
                edge: c.edge(prev).0,
            });
        }
    }
}
