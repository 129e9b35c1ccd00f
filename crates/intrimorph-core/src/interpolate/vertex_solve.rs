//! All vertex positions at once, in least squares, from per-edge vectors
//! (DESIGN.md §4.7): minimise Σ_e |x_v − x_u − d_e|² over the edges e = (u, v).
//! The normal equations' matrix is the graph Laplacian, which does not depend
//! on t: it is factored once in the plan (faer's sparse Cholesky) and each
//! frame only back-substitutes. The Laplacian is singular along translations;
//! one vertex is held at the origin (the others follow, and the caller places
//! the whole shape), which leaves the differences — the shape — independent of
//! which vertex that is.

use crate::geometry::vector::{add, scale, sub, Vec3};
use crate::mesh::{Connectivity, EdgeId};
use dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::supernodal::SupernodalLltRef;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymbolicCholesky, SymbolicCholeskyRaw,
    SymmetricOrdering,
};
use faer::sparse::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_lower_triangular_transpose_in_place,
};
use faer::sparse::linalg::{amd, SupernodalThreshold};
use faer::sparse::{SparseColMat, SymbolicSparseColMat, Triplet};
use faer::{Conj, Mat, Par, Side};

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
    factor: SparseColMat<usize, f64>,
}

impl VertexSolve {
    /// The solve over the mesh's vertices and edges, with the edge weights
    /// `weight` (one per edge, positive; `None` for equal weights). The
    /// weights are part of the factored matrix, so they cannot depend on t.
    pub fn new(c: &Connectivity, weight: Option<Vec<f64>>) -> VertexSolve {
        let ends: Vec<[u32; 2]> = (0..c.edge_count())
            .map(|e| {
                let (u, v) = c.edge_vertices(EdgeId::new(e));
                [u.0, v.0]
            })
            .collect();
        VertexSolve::on_graph(c.vertex_count(), ends, weight)
    }

    /// The same least squares over the dual graph: one node per face, one
    /// link per edge from the face of its first half-edge to the face of the
    /// twin (for quantities carried by faces, such as frame corrections).
    pub fn on_faces(c: &Connectivity, weight: Option<Vec<f64>>) -> VertexSolve {
        let ends: Vec<[u32; 2]> = (0..c.edge_count())
            .map(|e| {
                let h = c.edge_halfedge(EdgeId::new(e));
                [c.face(h).0, c.face(c.twin(h)).0]
            })
            .collect();
        VertexSolve::on_graph(c.face_count(), ends, weight)
    }

    /// Minimise Σ_k w_k |x_j − x_i − d_k|² over the links k = (i, j) of a
    /// connected graph with `nodes` nodes.
    ///
    /// The factorisation is faer's supernodal Cholesky (dense kernels: the
    /// plan's cost), unpacked once into a plain sparse L, because per frame
    /// the simplicial triangular solves with three right-hand sides are
    /// faster than the supernodal ones (measured). The fill-reducing order
    /// is built into the rows, so neither step permutes.
    fn on_graph(nodes: usize, ends: Vec<[u32; 2]>, weight: Option<Vec<f64>>) -> VertexSolve {
        let weight = weight.unwrap_or_else(|| vec![1.0; ends.len()]);
        let rows = nodes - 1;
        let reduced: Vec<(u32, u32)> = ends
            .iter()
            .filter(|[u, v]| *u != 0 && *v != 0 && u != v)
            .map(|&[u, v]| (u.max(v) - 1, u.min(v) - 1))
            .collect();
        let mut slot = vec![rows as u32];
        slot.extend(fill_reducing_slots(rows, &reduced));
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
        let factor = supernodal_factor(&matrix);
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

/// The lower Cholesky factor of a positive definite matrix given by its
/// lower triangle, already in a fill-reducing order: faer's supernodal
/// numeric factorisation, unpacked into a plain sparse L whose columns start
/// with their diagonal.
fn supernodal_factor(lower: &SparseColMat<usize, f64>) -> SparseColMat<usize, f64> {
    let symbolic = presorted_symbolic(lower);
    let mut values = vec![0.0; symbolic.len_val()];
    let mut stack =
        MemBuffer::new(symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()));
    symbolic
        .factorize_numeric_llt(
            &mut values,
            lower.as_ref(),
            Side::Lower,
            Default::default(),
            Par::Seq,
            MemStack::new(&mut stack),
            Default::default(),
        )
        .expect("a connected graph's reduced Laplacian is positive definite");
    let SymbolicCholeskyRaw::Supernodal(supernodal) = symbolic.raw() else {
        unreachable!("the supernodal form was forced")
    };
    let l = SupernodalLltRef::<usize, f64>::new(supernodal, &values);
    let n = lower.nrows();
    let mut col_ptr = Vec::with_capacity(n + 1);
    let mut row_idx = Vec::with_capacity(values.len());
    let mut entries = Vec::with_capacity(values.len());
    col_ptr.push(0);
    for s in 0..supernodal.n_supernodes() {
        let node = l.supernode(s);
        let (start, block) = (node.start(), node.val());
        let width = block.ncols();
        // Supernodes are amalgamated with explicit zeros (for the dense
        // kernels); the solves need only L's own entries, so exact zeros
        // below the diagonal are left out.
        let rows = (start..start + width).chain(node.pattern().iter().copied());
        for j in 0..width {
            for (i, row) in rows.clone().enumerate().skip(j) {
                let value = block[(i, j)];
                if i == j || value != 0.0 {
                    row_idx.push(row);
                    entries.push(value);
                }
            }
            col_ptr.push(row_idx.len());
        }
    }
    let pattern = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
    SparseColMat::new(pattern, entries)
}

/// The supernodal symbolic Cholesky of a symmetric matrix given by its lower
/// triangle whose rows are already in a fill-reducing order. With the
/// identity order faer's analysis reads the upper triangle whatever side is
/// named, so it gets the transposed pattern; the supernodal numeric
/// factorisation then reads the lower values as they are, without permuting.
pub(super) fn presorted_symbolic(lower: &SparseColMat<usize, f64>) -> SymbolicCholesky<usize> {
    let upper = lower
        .as_ref()
        .transpose()
        .to_col_major()
        .expect("memory for the transposed pattern");
    factorize_symbolic_cholesky(
        upper.symbolic(),
        Side::Upper,
        SymmetricOrdering::Identity,
        CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
            ..Default::default()
        },
    )
    .expect("symbolic Cholesky of a symmetric pattern")
}

/// A fill-reducing order (approximate minimum degree) of a graph with
/// `nodes` nodes and the links `pairs` (each once, larger index first), as
/// each node's place in it.
pub(super) fn fill_reducing_slots(nodes: usize, pairs: &[(u32, u32)]) -> Vec<u32> {
    let mut triplets: Vec<Triplet<usize, usize, f64>> =
        (0..nodes).map(|v| Triplet::new(v, v, 0.0)).collect();
    triplets.extend(
        pairs
            .iter()
            .map(|&(hi, lo)| Triplet::new(hi as usize, lo as usize, 0.0)),
    );
    let graph = SparseColMat::<usize, f64>::try_new_from_triplets(nodes, nodes, &triplets)
        .expect("a valid graph");
    let mut forward = vec![0usize; nodes];
    let mut inverse = vec![0usize; nodes];
    let nnz = graph.symbolic().row_idx().len();
    let mut memory = MemBuffer::new(amd::order_scratch::<usize>(nodes, nnz));
    amd::order(
        &mut forward,
        &mut inverse,
        graph.symbolic(),
        Default::default(),
        MemStack::new(&mut memory),
    )
    .expect("an ordering of the graph");
    inverse.iter().map(|&r| r as u32).collect()
}

#[cfg(test)]
mod tests {
    use super::super::test_meshes::sphere;
    use super::*;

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
