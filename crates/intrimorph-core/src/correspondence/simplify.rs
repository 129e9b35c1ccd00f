//! Level of detail by edge collapses (Garland–Heckbert quadric error
//! metric), with the collapse map kept: each vertex of the input ends in one
//! vertex of the result, which is exactly a general correspondence of the
//! "collapse" kind (thesis ch. 4.2) from the input to the result.
//!
//! A collapse u ← v is taken only if it keeps a valid closed genus-zero
//! mesh: the edge's two ends share exactly the two vertices opposite it (the
//! link condition, which keeps the mesh manifold and the genus), every vertex
//! keeps at least three faces, and no face turns over (its normal stays
//! within 90° of where it was) or degenerates.

use crate::geometry::vector::{add, cross, dot, norm, scale, sub, Vec3};
use crate::mesh::{FaceId, Mesh, MeshError};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// A symmetric 4 × 4 quadric (upper triangle, 10 values).
type Quadric = [f64; 10];

fn plane_quadric(n: Vec3, d: f64, weight: f64) -> Quadric {
    let p = [n[0], n[1], n[2], d];
    let mut q = [0.0; 10];
    let mut k = 0;
    for i in 0..4 {
        for j in i..4 {
            q[k] = weight * p[i] * p[j];
            k += 1;
        }
    }
    q
}

fn add_quadric(a: &Quadric, b: &Quadric) -> Quadric {
    std::array::from_fn(|k| a[k] + b[k])
}

fn quadric_error(q: &Quadric, x: Vec3) -> f64 {
    let p = [x[0], x[1], x[2], 1.0];
    let mut e = 0.0;
    let mut k = 0;
    for i in 0..4 {
        for j in i..4 {
            let factor = if i == j { 1.0 } else { 2.0 };
            e += factor * q[k] * p[i] * p[j];
            k += 1;
        }
    }
    e.max(0.0)
}

/// The point minimising the quadric, or `None` when its 3 × 3 part is
/// singular (a flat or straight neighbourhood).
fn quadric_minimum(q: &Quadric) -> Option<Vec3> {
    let (a, b, c, d) = (q[0], q[1], q[2], q[3]);
    let (e, f, g) = (q[4], q[5], q[6]);
    let (h, i) = (q[7], q[8]);
    // [a b c; b e f; c f h] x = −[d g i]
    let det = a * (e * h - f * f) - b * (b * h - f * c) + c * (b * f - e * c);
    let scale_ = (a + e + h).powi(3);
    if det.abs() <= 1e-12 * scale_.abs().max(f64::MIN_POSITIVE) {
        return None;
    }
    let rhs = [-d, -g, -i];
    let solve = |col: usize| {
        let mut m = [[a, b, c], [b, e, f], [c, f, h]];
        for row in 0..3 {
            m[row][col] = rhs[row];
        }
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    Some([solve(0) / det, solve(1) / det, solve(2) / det])
}

#[derive(Debug, Clone, Copy)]
struct Candidate {
    cost: f64,
    u: u32,
    v: u32,
    stamp: (u32, u32),
}

impl PartialEq for Candidate {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Candidate {}
impl PartialOrd for Candidate {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Candidate {
    /// The cheapest first (a max-heap of reversed costs), ties by vertices.
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .cost
            .total_cmp(&self.cost)
            .then_with(|| (other.u, other.v).cmp(&(self.u, self.v)))
    }
}

/// The simplified mesh and, per input vertex, the output vertex it went to.
pub struct Simplified {
    pub positions: Vec<Vec3>,
    pub faces: Vec<[u32; 3]>,
    pub vertex_map: Vec<u32>,
}

/// Simplifies a triangle mesh to at most `target_faces` faces (fewer only
/// if no valid collapse is left, then it stops where it is).
pub fn simplify(mesh: &Mesh, target_faces: usize) -> Result<Simplified, MeshError> {
    let c = mesh.connectivity();
    if (0..c.face_count()).any(|f| c.face_degree(FaceId::new(f)) != 3) {
        return Err(MeshError::MethodNotApplicable {
            method: "lod",
            reason: "the simplifier takes triangle meshes: triangulate the polygons first".into(),
        });
    }
    let mut x: Vec<Vec3> = mesh.positions().to_vec();
    let mut faces: Vec<[u32; 3]> = (0..c.face_count())
        .map(|f| {
            let v = c.face_vertices(FaceId::new(f));
            [v[0], v[1], v[2]]
        })
        .collect();
    let mut alive = vec![true; faces.len()];
    let mut vertex_faces: Vec<Vec<u32>> = vec![Vec::new(); x.len()];
    for (f, t) in faces.iter().enumerate() {
        for &v in t {
            vertex_faces[v as usize].push(f as u32);
        }
    }
    let mut quadric: Vec<Quadric> = vec![[0.0; 10]; x.len()];
    for t in &faces {
        let [p, q, r] = t.map(|v| x[v as usize]);
        let n = cross(sub(q, p), sub(r, p));
        let area = 0.5 * norm(n);
        if area > 0.0 {
            let n = scale(n, 1.0 / (2.0 * area));
            let k = plane_quadric(n, -dot(n, p), area);
            for &v in t {
                quadric[v as usize] = add_quadric(&quadric[v as usize], &k);
            }
        }
    }
    let mut parent: Vec<u32> = (0..x.len() as u32).collect();
    let mut version = vec![0u32; x.len()];
    let mut heap = BinaryHeap::new();
    let best = |q: &Quadric, a: Vec3, b: Vec3| -> (Vec3, f64) {
        let mid = scale(add(a, b), 0.5);
        let point = quadric_minimum(q)
            .filter(|p| norm(sub(*p, mid)) <= 2.0 * norm(sub(a, b)))
            .unwrap_or(mid);
        (point, quadric_error(q, point))
    };
    let push = |heap: &mut BinaryHeap<Candidate>,
                u: u32,
                v: u32,
                x: &[Vec3],
                quadric: &[Quadric],
                version: &[u32]| {
        let q = add_quadric(&quadric[u as usize], &quadric[v as usize]);
        let (_, cost) = best(&q, x[u as usize], x[v as usize]);
        heap.push(Candidate {
            cost,
            u: u.min(v),
            v: u.max(v),
            stamp: (version[u.min(v) as usize], version[u.max(v) as usize]),
        });
    };
    for e in 0..c.edge_count() {
        let (u, v) = c.edge_vertices(crate::mesh::EdgeId::new(e));
        push(&mut heap, u.0, v.0, &x, &quadric, &version);
    }
    let mut face_count = faces.len();
    let neighbours = |vertex_faces: &[Vec<u32>], faces: &[[u32; 3]], v: u32| -> Vec<u32> {
        let mut out: Vec<u32> = vertex_faces[v as usize]
            .iter()
            .flat_map(|&f| faces[f as usize])
            .filter(|&w| w != v)
            .collect();
        out.sort_unstable();
        out.dedup();
        out
    };
    while face_count > target_faces {
        let Some(candidate) = heap.pop() else { break };
        let (u, v) = (candidate.u, candidate.v);
        if parent[u as usize] != u
            || parent[v as usize] != v
            || candidate.stamp != (version[u as usize], version[v as usize])
        {
            continue;
        }
        let shared: Vec<u32> = vertex_faces[u as usize]
            .iter()
            .copied()
            .filter(|f| faces[*f as usize].contains(&v))
            .collect();
        if shared.len() != 2 || face_count <= 4 {
            continue;
        }
        // The link condition: u and v share exactly the two opposite vertices.
        let (nu, nv) = (
            neighbours(&vertex_faces, &faces, u),
            neighbours(&vertex_faces, &faces, v),
        );
        let common = nu.iter().filter(|w| nv.binary_search(w).is_ok()).count();
        if common != 2 {
            continue;
        }
        let q = add_quadric(&quadric[u as usize], &quadric[v as usize]);
        let (point, _) = best(&q, x[u as usize], x[v as usize]);
        // No face of u or v (other than the two removed) may turn over,
        // degenerate, or leave a vertex on fewer than three faces.
        let mut valid = true;
        for &f in vertex_faces[u as usize]
            .iter()
            .chain(&vertex_faces[v as usize])
        {
            if shared.contains(&f) {
                continue;
            }
            let t = faces[f as usize];
            let before = t.map(|w| x[w as usize]);
            let after = t.map(|w| {
                if w == u || w == v {
                    point
                } else {
                    x[w as usize]
                }
            });
            let n0 = cross(sub(before[1], before[0]), sub(before[2], before[0]));
            let n1 = cross(sub(after[1], after[0]), sub(after[2], after[0]));
            if dot(n0, n1) <= 0.0 || norm(n1) <= 1e-12 * norm(n0) {
                valid = false;
                break;
            }
        }
        for &f in &shared {
            let opposite = faces[f as usize]
                .into_iter()
                .find(|&w| w != u && w != v)
                .expect("a triangle");
            if vertex_faces[opposite as usize].len() <= 3 {
                valid = false;
            }
        }
        if vertex_faces[u as usize].len() + vertex_faces[v as usize].len() - 4 < 3 {
            valid = false;
        }
        if !valid {
            continue;
        }
        // Collapse v into u.
        for &f in &shared {
            alive[f as usize] = false;
            for w in faces[f as usize] {
                vertex_faces[w as usize].retain(|&g| g != f);
            }
        }
        face_count -= 2;
        let moved = std::mem::take(&mut vertex_faces[v as usize]);
        for &f in &moved {
            for w in faces[f as usize].iter_mut() {
                if *w == v {
                    *w = u;
                }
            }
        }
        vertex_faces[u as usize].extend(moved);
        parent[v as usize] = u;
        x[u as usize] = point;
        quadric[u as usize] = q;
        version[u as usize] += 1;
        for w in neighbours(&vertex_faces, &faces, u) {
            push(&mut heap, u, w, &x, &quadric, &version);
        }
    }
    // Compact: the surviving vertices in input order, faces in input order.
    let root = |mut v: u32| {
        while parent[v as usize] != v {
            v = parent[v as usize];
        }
        v
    };
    let mut index = vec![u32::MAX; x.len()];
    let mut positions = Vec::new();
    for v in 0..x.len() as u32 {
        if parent[v as usize] == v {
            index[v as usize] = positions.len() as u32;
            positions.push(x[v as usize]);
        }
    }
    let vertex_map = (0..x.len() as u32)
        .map(|v| index[root(v) as usize])
        .collect();
    let faces = faces
        .iter()
        .zip(&alive)
        .filter(|(_, &a)| a)
        .map(|(t, _)| t.map(|w| index[w as usize]))
        .collect();
    Ok(Simplified {
        positions,
        faces,
        vertex_map,
    })
}
