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
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Conj, Mat, Par, Side};

/// The scratch of one solve, kept in the interpolator's workspace so that a
/// frame allocates nothing.
pub struct SolveScratch {
    /// Per node, Σ ± w d over its links (interleaved: one cache line per
    /// node while scattering in link order).
    gathered: Vec<Vec3>,
    rhs: Mat<f64>,
    stack: MemBuffer,
}

pub struct VertexSolve {
    /// The two vertices (origin, target) of every edge's first half-edge.
    ends: Vec<[u32; 2]>,
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
    /// Nodes; node 0 is held, node `v > 0` is row `v − 1` of the reduced
    /// system.
    nodes: usize,
    /// Each edge's weight in the least squares.
    weight: Vec<f64>,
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
    fn on_graph(nodes: usize, ends: Vec<[u32; 2]>, weight: Option<Vec<f64>>) -> VertexSolve {
        let weight = weight.unwrap_or_else(|| vec![1.0; ends.len()]);
        // Node 0 maps to usize::MAX: held, not a row.
        let row = |v: u32| (v as usize).wrapping_sub(1);
        let next = nodes - 1;
        let mut triplets = Vec::with_capacity(3 * ends.len());
        let mut degree = vec![0.0; next];
        for (&[u, v], &w) in ends.iter().zip(&weight) {
            let (ru, rv) = (row(u), row(v));
            if ru != usize::MAX {
                degree[ru] += w;
            }
            if rv != usize::MAX {
                degree[rv] += w;
            }
            if ru != usize::MAX && rv != usize::MAX {
                // Lower triangle only: the factorisation reads one side.
                triplets.push(Triplet::new(ru.max(rv), ru.min(rv), -w));
            }
        }
        triplets.extend(
            degree
                .iter()
                .enumerate()
                .map(|(r, &d)| Triplet::new(r, r, d)),
        );
        let matrix = SparseColMat::<usize, f64>::try_new_from_triplets(next, next, &triplets)
            .expect("a Laplacian is a valid sparse matrix");
        // Simplicial: with three right-hand sides, the supernodal solve spends
        // its time copying blocks in and out of its dense kernels; the plain
        // sparse triangular solves are faster per frame (measured), and the
        // slower one-off numeric factorisation is the plan's.
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SIMPLICIAL,
            ..Default::default()
        };
        let symbolic =
            factorize_symbolic_cholesky(matrix.symbolic(), Side::Lower, Default::default(), params)
                .expect("symbolic Cholesky of a Laplacian");
        let mut values = vec![0.0; symbolic.len_val()];
        let mut stack = MemBuffer::new(
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
        );
        symbolic
            .factorize_numeric_llt(
                &mut values,
                matrix.as_ref(),
                Side::Lower,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut stack),
                Default::default(),
            )
            .expect("a connected mesh's reduced Laplacian is positive definite");
        VertexSolve {
            ends,
            symbolic,
            values,
            nodes,
            weight,
        }
    }

    /// Scratch for [`VertexSolve::solve`]: a (V − 1) × 3 right-hand side and
    /// the back-substitution's stack.
    pub fn scratch(&self) -> SolveScratch {
        SolveScratch {
            gathered: vec![[0.0; 3]; self.nodes],
            rhs: Mat::zeros(self.nodes - 1, 3),
            stack: MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(3, Par::Seq)),
        }
    }

    /// Positions whose edge vectors best match `edge_vectors` (one per edge,
    /// from the edge's first vertex to its second), with the held vertex at
    /// the origin, using `scratch` from [`VertexSolve::scratch`].
    pub fn solve(&self, edge_vectors: &[Vec3], scratch: &mut SolveScratch, out: &mut [Vec3]) {
        let gathered = &mut scratch.gathered;
        gathered.fill([0.0; 3]);
        for ((&[u, v], d), &w) in self.ends.iter().zip(edge_vectors).zip(&self.weight) {
            let d = scale(*d, w);
            gathered[v as usize] = add(gathered[v as usize], d);
            gathered[u as usize] = sub(gathered[u as usize], d);
        }
        let rhs = &mut scratch.rhs;
        for k in 0..3 {
            for (x, g) in rhs.col_as_slice_mut(k).iter_mut().zip(&gathered[1..]) {
                *x = g[k];
            }
        }
        LltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(
            Conj::No,
            rhs.as_mut(),
            Par::Seq,
            MemStack::new(&mut scratch.stack),
        );
        out[0] = [0.0; 3];
        let (x, y, z) = (
            rhs.col_as_slice(0),
            rhs.col_as_slice(1),
            rhs.col_as_slice(2),
        );
        for (((p, &x), &y), &z) in out[1..].iter_mut().zip(x).zip(y).zip(z) {
            *p = [x, y, z];
        }
    }
}
