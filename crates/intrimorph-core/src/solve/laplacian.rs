//! All vertex positions at once, in least squares, from per-edge vectors
//! (docs/design.md §4.7): minimise Σ_e |x_v − x_u − d_e|² over the edges e = (u, v).
//! The normal equations' matrix is the graph Laplacian, which does not depend
//! on t: it is factored once in the plan (faer's sparse Cholesky) and each
//! frame only back-substitutes. The Laplacian is singular along translations;
//! one vertex is held at the origin (the others follow, and the caller places
//! the whole shape), which leaves the differences — the shape — independent of
//! which vertex that is.

use super::cholesky::{fill_reducing_slots, plain_lower_factor};
use crate::geometry::vector::{add, scale, sub, Vec3};
use crate::mesh::{Connectivity, EdgeId};
use faer::sparse::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_lower_triangular_transpose_in_place,
};
use faer::sparse::{SparseColMat, Triplet};
use faer::{Conj, Mat, Par};

/// The scratch of one solve, kept in the interpolator's workspace so that a
/// frame allocates nothing.
pub struct SolveScratch {
    /// Per row of the system, Σ ± w d over the node's links (interleaved:
    /// one cache line per node while scattering in link order); one more
    /// row collects the held node's, which is dropped.
    gathered: Vec<Vec3>,
    rhs: Mat<f64>,
}

pub struct VertexSolve {
    /// The two nodes (origin, target) of every link.
    ends: Vec<[u32; 2]>,
    /// Each node's row in the reduced system, in a fill-reducing order; the
    /// held node (node 0) has the row past the end.
    slot: Vec<u32>,
    /// Each link's weight in the least squares.
    weight: Vec<f64>,
    /// The Cholesky factor L of the reduced Laplacian, as a plain sparse
    /// lower-triangular matrix (diagonal first in each column).
    factor: SparseColMat<u32, f64>,
}

/// A graph's links and a fill-reducing order of its nodes: the part of a
/// [`VertexSolve`] that needs no weights, so that the plan can order two
/// graphs at once (the ordering is a third of a factorisation's time and
/// needs little memory, unlike the factorisation).
pub struct GraphOrdering {
    ends: Vec<[u32; 2]>,
    slot: Vec<u32>,
}

impl GraphOrdering {
    /// The mesh's vertices and edges.
    pub fn vertices(c: &Connectivity) -> GraphOrdering {
        let ends: Vec<[u32; 2]> = (0..c.edge_count())
            .map(|e| {
                let (u, v) = c.edge_vertices(EdgeId::new(e));
                [u.0, v.0]
            })
            .collect();
        GraphOrdering::new(c.vertex_count(), ends)
    }

    /// The dual graph: one node per face, one link per edge from the face of
    /// its first half-edge to the face of the twin.
    pub fn faces(c: &Connectivity) -> GraphOrdering {
        let ends: Vec<[u32; 2]> = (0..c.edge_count())
            .map(|e| {
                let h = c.edge_halfedge(EdgeId::new(e));
                [c.face(h).0, c.face(c.twin(h)).0]
            })
            .collect();
        GraphOrdering::new(c.face_count(), ends)
    }

    /// Each node's row in the system reduced by node 0 (which is held), in
    /// a fill-reducing order; node 0 gets the row past the end.
    fn new(nodes: usize, ends: Vec<[u32; 2]>) -> GraphOrdering {
        let rows = nodes - 1;
        let reduced: Vec<(u32, u32)> = ends
            .iter()
            .filter(|[u, v]| *u != 0 && *v != 0 && u != v)
            .map(|&[u, v]| (u.max(v) - 1, u.min(v) - 1))
            .collect();
        let mut slot = vec![rows as u32];
        slot.extend(fill_reducing_slots(rows, &reduced));
        GraphOrdering { ends, slot }
    }
}

impl VertexSolve {
    /// The solve over the mesh's vertices and edges, with the edge weights
    /// `weight` (one per edge, positive; `None` for equal weights). The
    /// weights are part of the factored matrix, so they cannot depend on t.
    pub fn new(c: &Connectivity, weight: Option<Vec<f64>>) -> VertexSolve {
        VertexSolve::on_graph(GraphOrdering::vertices(c), weight)
    }

    /// Minimise Σ_k w_k |x_j − x_i − d_k|² over the links k = (i, j) of a
    /// connected, ordered graph (for quantities carried by faces, such as
    /// frame corrections, [`GraphOrdering::faces`]).
    ///
    /// The factorisation is faer's supernodal Cholesky (dense kernels: the
    /// plan's cost), unpacked once into a plain sparse L, because per frame
    /// the simplicial triangular solves with three right-hand sides are
    /// faster than the supernodal ones (measured). The fill-reducing order
    /// is built into the rows, so neither step permutes.
    pub fn on_graph(ordering: GraphOrdering, weight: Option<Vec<f64>>) -> VertexSolve {
        let GraphOrdering { ends, slot } = ordering;
        let weight = weight.unwrap_or_else(|| vec![1.0; ends.len()]);
        let rows = slot.len() - 1;
        let mut lower = Vec::with_capacity(ends.len() + rows);
        let mut degree = vec![0.0; rows + 1];
        for (&[u, v], &w) in ends.iter().zip(&weight) {
            let (ru, rv) = (slot[u as usize] as usize, slot[v as usize] as usize);
            degree[ru] += w;
            degree[rv] += w;
            if ru < rows && rv < rows {
                lower.push(Triplet::new(ru.max(rv), ru.min(rv), -w));
            }
        }
        lower.extend((0..rows).map(|r| Triplet::new(r, r, degree[r])));
        let matrix = SparseColMat::<usize, f64>::try_new_from_triplets(rows, rows, &lower)
            .expect("a Laplacian is a valid sparse matrix");
        // The plan's peak memory is the factorisation's: no triplets then.
        drop(lower);
        let factor = plain_lower_factor(&matrix);
        VertexSolve {
            ends,
            slot,
            weight,
            factor,
        }
    }

    /// Scratch for [`VertexSolve::solve`]: the (nodes − 1) × 3 right-hand side.
    pub fn scratch(&self) -> SolveScratch {
        SolveScratch {
            gathered: vec![[0.0; 3]; self.slot.len()],
            rhs: Mat::zeros(self.slot.len() - 1, 3),
        }
    }

    /// Positions whose link vectors best match `edge_vectors` (one per link,
    /// from its first node to its second), with the held node at the
    /// origin, using `scratch` from [`VertexSolve::scratch`].
    pub fn solve(&self, edge_vectors: &[Vec3], scratch: &mut SolveScratch, out: &mut [Vec3]) {
        let gathered = &mut scratch.gathered;
        gathered.fill([0.0; 3]);
        for ((&[u, v], d), &w) in self.ends.iter().zip(edge_vectors).zip(&self.weight) {
            let d = scale(*d, w);
            let (ru, rv) = (
                self.slot[u as usize] as usize,
                self.slot[v as usize] as usize,
            );
            gathered[rv] = add(gathered[rv], d);
            gathered[ru] = sub(gathered[ru], d);
        }
        self.back_substitute(scratch, out);
    }

    /// The solution of `L x = b` for a right-hand side `b` given per node
    /// (summing to zero, as the Laplacian's range does, so that holding a
    /// node changes the solution only by a constant), with the held node at
    /// the origin.
    pub fn solve_nodes(&self, rhs: &[Vec3], scratch: &mut SolveScratch, out: &mut [Vec3]) {
        for (&r, b) in self.slot.iter().zip(rhs) {
            scratch.gathered[r as usize] = *b;
        }
        self.back_substitute(scratch, out);
    }

    /// Both triangular solves of the gathered right-hand side, into `out`.
    fn back_substitute(&self, scratch: &mut SolveScratch, out: &mut [Vec3]) {
        let gathered = &scratch.gathered;
        let rhs = &mut scratch.rhs;
        for k in 0..3 {
            for (x, g) in rhs.col_as_slice_mut(k).iter_mut().zip(gathered.iter()) {
                *x = g[k];
            }
        }
        let factor = self.factor.as_ref();
        // All three columns in one pass over the factor, which is what bounds
        // a solve at a million faces (memory, not arithmetic): splitting the
        // columns over two threads streams the factor twice and was slower
        // (328 k faces: 0.27-0.30 s per frame on one thread, 0.37-0.40 s on
        // two, on a shared two-core machine).
        solve_lower_triangular_in_place(factor, Conj::No, rhs.as_mut(), Par::Seq);
        solve_lower_triangular_transpose_in_place(factor, Conj::No, rhs.as_mut(), Par::Seq);
        let (x, y, z) = (
            rhs.col_as_slice(0),
            rhs.col_as_slice(1),
            rhs.col_as_slice(2),
        );
        for (p, &r) in out.iter_mut().zip(&self.slot) {
            let r = r as usize;
            *p = if r < x.len() {
                [x[r], y[r], z[r]]
            } else {
                [0.0; 3]
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_meshes::sphere;

    #[test]
    fn consistent_edge_vectors_give_back_the_shape_for_any_weights() {
        let (c, x) = sphere(40, 60, 0.1);
        let d: Vec<Vec3> = (0..c.edge_count())
            .map(|e| {
                let (u, v) = c.edge_vertices(EdgeId::new(e));
                sub(x[v.index()], x[u.index()])
            })
            .collect();
        let weights = (0..c.edge_count()).map(|e| 0.5 + (e % 7) as f64).collect();
        for solve in [
            VertexSolve::new(&c, None),
            VertexSolve::new(&c, Some(weights)),
        ] {
            let mut scratch = solve.scratch();
            let mut out = vec![[0.0; 3]; x.len()];
            solve.solve(&d, &mut scratch, &mut out);
            let worst = x
                .iter()
                .zip(&out)
                .map(|(p, q)| crate::geometry::vector::norm(sub(sub(*p, x[0]), *q)))
                .fold(0.0, f64::max);
            assert!(worst < 1e-11, "largest position error {worst:e}");
        }
    }
}
