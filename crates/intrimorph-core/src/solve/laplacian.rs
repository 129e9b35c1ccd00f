//! All vertex positions at once, in least squares, from per-edge vectors
//! (docs/design.md §4.7): minimise Σ_e |x_v − x_u − d_e|² over the edges e = (u, v).
//! The normal equations' matrix is the graph Laplacian, which does not depend
//! on t: it is factored once in the plan (faer's sparse Cholesky) and each
//! frame only back-substitutes. The Laplacian is singular along translations;
//! one vertex is held at the origin (the others follow, and the caller places
//! the whole shape), which leaves the differences — the shape — independent of
//! which vertex that is.

use super::cholesky::{
    fill_reducing_order, plain_lower_factor, SparseCholesky, DISSECTION_ONLY_NODES,
};
use super::dissection::Dissected;
use super::supernodal::{minus, own_rows, plus, times, Supernodes, SupernodesRef};
use crate::geometry::vector::{scale, Vec3};
use crate::mesh::{Connectivity, EdgeId};
use faer::sparse::{
    SparseColMat, SparseColMatRef, SymbolicSparseColMat, SymbolicSparseColMatRef, Triplet,
};
use std::ops::Range;

/// The scratch of one solve, kept in the interpolator's workspace so that a
/// frame allocates nothing.
pub struct SolveScratch {
    /// Per row of the system, Σ ± w d over the node's links (interleaved:
    /// one cache line per node while scattering in link order, and the
    /// triangular solves read a row's three columns at once); one more row
    /// collects the held node's, which is dropped. Solved in place.
    gathered: Vec<Vec3>,
    /// The forward substitution's updates of the cut's rows from each half
    /// (see [`Halves`]), summed after both.
    cut_updates: [Vec<Vec3>; 2],
    /// [`VertexSolve::solve_with_step`]'s six columns per row and their cut
    /// updates (empty where the solve does not fuse a step).
    fused: Vec<[f64; 6]>,
    fused_cut_updates: [Vec<[f64; 6]>; 2],
}

/// The outermost cut of the nested dissection: the rows `0..first_end` and
/// `first_end..cut_start` do not touch each other in the factor (checked on
/// it), so both halves of each triangular solve can run at once on the two
/// cores; only the rows from `cut_start` on are shared.
#[derive(Debug, Clone, Copy)]
struct Halves {
    first_end: usize,
    cut_start: usize,
}

pub struct VertexSolve {
    /// The two nodes (origin, target) of every link.
    ends: Vec<[u32; 2]>,
    /// Each node's row in the reduced system, in a fill-reducing order; the
    /// held node (node 0) has the row past the end.
    slot: Vec<u32>,
    /// Each link's weight in the least squares.
    weight: Vec<f64>,
    /// The Cholesky factor L of the reduced Laplacian.
    factor: StoredFactor,
    /// For the approximate solves beside exact ones
    /// ([`VertexSolve::with_steps`]).
    steps: Steps,
    halves: Option<Halves>,
}

/// How a solve gives the approximate solves beside its exact ones.
enum Steps {
    /// In a pass of their own over the factor.
    Apart,
    /// Together with an exact solve, in its pass over the factor
    /// ([`VertexSolve::solve_with_step`]).
    Fused,
}

/// A factor in double precision, or, for the approximate solves of a large
/// graph ([`VertexSolve::for_steps`]), in single precision: as a plain
/// sparse lower-triangular matrix (diagonal first in each column: its
/// pattern and values), or, on a mesh of more than [`SUPERNODAL_VERTICES`]
/// vertices, by supernodes.
enum StoredFactor {
    Double(SymbolicSparseColMat<u32>, Vec<f64>),
    Single(SymbolicSparseColMat<u32>, Vec<f32>),
    SupernodalDouble(Supernodes<f64>),
    SupernodalSingle(Supernodes<f32>),
}

/// Meshes with more vertices than this solve both their graphs (vertices
/// and faces) on the factor's supernodes ([`super::supernodal`]): a quarter
/// fewer bytes per pass in double precision and two fifths fewer in single
/// (the row indices once per supernode row, not once per entry). Measured
/// (2 threads, a loaded machine, least / median): at 41 k vertices the
/// synchronisation's solve 7.9 / 9.4 → 6.8 / 8.2 ms in the quietest round;
/// at 1.31 M faces the frame 471 / 629 → 434 / 509 ms and the peak 2.15 →
/// 1.98 GB (see docs/large-meshes.md). Smaller meshes keep
/// the plain factor and so their results to the bit (the supernodal
/// substitution sums in another order); the gate is on the mesh, not the
/// graph, so that a mesh's face graph (twice its vertices) is on the same
/// side as its vertex graph.
pub const SUPERNODAL_VERTICES: usize = 30_000;

/// Graphs with more nodes than this keep a factor for approximate solves
/// ([`VertexSolve::for_steps`]) in single precision: 8 bytes an entry with its row instead of 12 to stream per
/// solve, and a third less memory. Measured on the twisted icospheres (CPU
/// time per solve, 2 threads): 20–35 % faster at 0.16–1.3 M nodes, no
/// faster at 41–82 k, where the factor is a few tens of MB and stays in
/// cache. Smaller graphs keep double precision, so that their results stay
/// those of the exact solve to the bit.
pub const SINGLE_PRECISION_NODES: usize = 100_000;

/// Graphs with more nodes than this solve a step's right-hand side together
/// with the exact solve ([`VertexSolve::solve_with_step`]): one pass over
/// the factor with six columns instead of two passes with three (a
/// million-face mesh's solve streams some 0.8 GB of factor per pass, and
/// the extra columns are arithmetic on values already loaded). A step's
/// right-hand side must then be known before the exact solution, so the
/// caller predicts it (the volume's gradient from the edge vectors rather
/// than from the solved positions). Measured on the twisted icospheres
/// (1.31 M faces and, with this gate, 164 k vertices): on the vertex graph
/// of 0.65 M nodes (37 M factor entries, 2 threads) 1.27 times the exact
/// solve alone, where the exact solve and the step on a single-precision
/// copy of the factor took 1.75 times (and the copy 0.28 GB); the frame's mean edge error +0.07 % relative, its vertices within
/// 1.2e-5 of the diagonal of the separate pass's. Smaller graphs keep their
/// own pass, in double precision (no faster in single precision where the
/// factor stays in cache), and so their results to the bit. At 41 k
/// vertices (twisted icosphere-6) the gate saves the frames that correct
/// their volume (most of them) a whole solve, with the same quality change
/// as at 164 k and 655 k: the mean edge error at t = 0.5 5.109e-3 →
/// 5.113e-3 (+0.07 %; +0.04 % and +0.03 % at t = 0.25 and 0.75), the
/// vertices within 1.2e-5 of the diagonal of the separate pass's (mean
/// 8.1e-6), the volume at the band's edge as before. The common-domain
/// truth cases' and `benchmarks/quality.py`'s meshes (at most ~25 k
/// vertices) are below the gate and keep their results to the bit.
pub const FUSED_STEP_NODES: usize = 30_000;

/// A graph's system before its factor's values: its links, order and
/// weights, the reduced Laplacian and its symbolic factorisation. Made apart
/// from the numeric factorisation so that a plan can analyse one system
/// beside another's factorisation ([`VertexSolve::beside_face_system`]).
pub struct AnalysedSystem {
    ends: Vec<[u32; 2]>,
    slot: Vec<u32>,
    halves: [usize; 2],
    supernodal: bool,
    weight: Vec<f64>,
    matrix: SparseColMat<usize, f64>,
    cholesky: SparseCholesky,
}

impl AnalysedSystem {
    /// The weighted Laplacian of an ordered graph (`None`: equal weights),
    /// reduced by its held node, and its symbolic factorisation.
    pub fn new(ordering: GraphOrdering, weight: Option<Vec<f64>>) -> AnalysedSystem {
        let GraphOrdering {
            ends,
            slot,
            halves,
            supernodal,
        } = ordering;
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
        let cholesky = SparseCholesky::presorted(&matrix);
        AnalysedSystem {
            ends,
            slot,
            halves,
            supernodal,
            weight,
            matrix,
            cholesky,
        }
    }

    /// The solve of this system, its factor in single precision or not.
    fn factored(self, single: bool) -> VertexSolve {
        let AnalysedSystem {
            ends,
            slot,
            halves,
            supernodal,
            weight,
            matrix,
            cholesky,
        } = self;
        let (factor, halves) = if supernodal {
            let factor = Supernodes::factor(cholesky, &matrix, halves);
            drop(matrix);
            let halves = independent_supernodal_halves(&factor, halves);
            let factor = if single {
                StoredFactor::SupernodalSingle(factor.map(|v| v as f32))
            } else {
                StoredFactor::SupernodalDouble(factor)
            };
            (factor, halves)
        } else {
            let factor = plain_lower_factor(cholesky, &matrix);
            drop(matrix);
            let halves = independent_halves(factor.as_ref(), halves);
            let (pattern, values) = factor.into_parts();
            let factor = if single {
                StoredFactor::Single(pattern, values.iter().map(|&v| v as f32).collect())
            } else {
                StoredFactor::Double(pattern, values)
            };
            (factor, halves)
        };
        VertexSolve {
            ends,
            slot,
            weight,
            factor,
            steps: Steps::Apart,
            halves,
        }
    }
}

/// A graph's links and a fill-reducing order of its nodes: the part of a
/// [`VertexSolve`] that needs no weights, so that the plan can order two
/// graphs at once (the ordering is a third of a factorisation's time and
/// needs little memory, unlike the factorisation).
pub struct GraphOrdering {
    ends: Vec<[u32; 2]>,
    slot: Vec<u32>,
    /// The sizes of the outermost cut's two parts, in rows.
    halves: [usize; 2],
    /// Whether the factor is kept by supernodes (the mesh has more than
    /// [`SUPERNODAL_VERTICES`] vertices).
    supernodal: bool,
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
        GraphOrdering::new(c.vertex_count(), ends, supernodal(c))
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
        GraphOrdering::new(c.face_count(), ends, supernodal(c))
    }

    /// Each node's row in the system reduced by node 0 (which is held), in
    /// a fill-reducing order; node 0 gets the row past the end.
    fn new(nodes: usize, ends: Vec<[u32; 2]>, supernodal: bool) -> GraphOrdering {
        let ordering = GraphOrdering::in_order(nodes, ends, fill_reducing_order);
        GraphOrdering {
            supernodal,
            ..ordering
        }
    }

    /// [`GraphOrdering::new`] with the fill-reducing order `order`.
    fn in_order(
        nodes: usize,
        ends: Vec<[u32; 2]>,
        order: impl FnOnce(usize, &[(u32, u32)]) -> Dissected,
    ) -> GraphOrdering {
        let rows = nodes - 1;
        let reduced: Vec<(u32, u32)> = ends
            .iter()
            .filter(|[u, v]| *u != 0 && *v != 0 && u != v)
            .map(|&[u, v]| (u.max(v) - 1, u.min(v) - 1))
            .collect();
        let dissected = order(rows, &reduced);
        let mut slot = vec![rows as u32];
        slot.extend(dissected.slot);
        GraphOrdering {
            ends,
            slot,
            halves: dissected.halves,
            supernodal: false,
        }
    }
}

/// Whether the solves on `c`'s graphs keep their factors by supernodes.
fn supernodal(c: &Connectivity) -> bool {
    c.vertex_count() > supernodal_vertices()
}

impl VertexSolve {
    /// The solve over the mesh's vertices and edges, with the edge weights
    /// `weight` (one per edge, positive; `None` for equal weights). The
    /// weights are part of the factored matrix, so they cannot depend on t.
    pub fn new(c: &Connectivity, weight: Option<Vec<f64>>) -> VertexSolve {
        VertexSolve::on_graph(GraphOrdering::vertices(c), weight)
    }

    /// [`VertexSolve::new`] with the edge weights `weight`, and the face
    /// graph's system ([`GraphOrdering::faces`] with the link weights
    /// `face_weight`) ordered and analysed beside it ([`AnalysedSystem`]:
    /// its matrix and symbolic factorisation, little memory next to a
    /// numeric factorisation): where that graph is ordered by nested
    /// dissection alone (past [`DISSECTION_ONLY_NODES`] rows), beside the
    /// vertex graph's ordering and factorisation, so that neither the larger
    /// face ordering nor the face graph's analysis (0.6 s at 1.31 M faces,
    /// which ran after the vertex factorisation) waits for the other core;
    /// below (also ordered by minimum degree at once, which held 10 % more
    /// memory after the plan at 82 k faces that way), beside the vertex
    /// graph's ordering only.
    pub fn beside_face_system(
        c: &Connectivity,
        weight: Vec<f64>,
        face_weight: Vec<f64>,
    ) -> (VertexSolve, AnalysedSystem) {
        // The face graph's reduced Laplacian has one row fewer than faces.
        if c.face_count().saturating_sub(1) > DISSECTION_ONLY_NODES {
            let (faces, solve) = rayon::join(
                || AnalysedSystem::new(GraphOrdering::faces(c), Some(face_weight)),
                || VertexSolve::on_graph(GraphOrdering::vertices(c), Some(weight)),
            );
            return (solve, faces);
        }
        let (faces, vertices) =
            rayon::join(|| GraphOrdering::faces(c), || GraphOrdering::vertices(c));
        let solve = VertexSolve::on_graph(vertices, Some(weight));
        (solve, AnalysedSystem::new(faces, Some(face_weight)))
    }

    /// Minimise Σ_k w_k |x_j − x_i − d_k|² over the links k = (i, j) of a
    /// connected, ordered graph (for quantities carried by faces, such as
    /// frame corrections, [`GraphOrdering::faces`]).
    ///
    /// The factorisation is faer's supernodal Cholesky (dense kernels: the
    /// plan's cost), unpacked once into a plain sparse L (per frame faer's
    /// own supernodal triangular solves were slower than the plain ones,
    /// measured), or, on a mesh of more than [`SUPERNODAL_VERTICES`]
    /// vertices, repacked into [`super::supernodal`]'s layout. The
    /// fill-reducing order is built into the rows, so neither step permutes.
    pub fn on_graph(ordering: GraphOrdering, weight: Option<Vec<f64>>) -> VertexSolve {
        VertexSolve::factored(ordering, weight, false)
    }

    /// [`VertexSolve::on_graph`] for a system whose solution need not be
    /// exact (a Gauss–Newton step): past [`SINGLE_PRECISION_NODES`] nodes
    /// the factor is kept in single precision (a relative error in the
    /// solution of about 1e-6 at 0.2–1 M nodes, growing with the size as the
    /// Laplacian's conditioning does: far below the step's own approximation).
    pub fn for_steps(system: AnalysedSystem) -> VertexSolve {
        let single = system.slot.len() > SINGLE_PRECISION_NODES;
        system.factored(single)
    }

    /// The solve that, past [`FUSED_STEP_NODES`] nodes, gives a step (a
    /// direction that need not be exact) together with an exact solve
    /// ([`VertexSolve::solve_with_step`]) rather than in a pass of its own
    /// ([`VertexSolve::solve_nodes_step`]).
    pub fn with_steps(mut self) -> VertexSolve {
        // A factor without halves (the tests' small meshes; a graph that
        // minimum degree orders, as on scanned meshes of about 100 k
        // vertices) is fused too: its exact columns are then the plain
        // solve's to rounding, not to the bit, and it runs on one thread.
        let double = matches!(
            self.factor,
            StoredFactor::Double(..) | StoredFactor::SupernodalDouble(_)
        );
        if double && self.slot.len() > fused_step_nodes() {
            self.steps = Steps::Fused;
        }
        self
    }

    /// Whether a step is solved with an exact solve
    /// ([`VertexSolve::solve_with_step`]) rather than on its own
    /// ([`VertexSolve::solve_nodes_step`]).
    pub fn fuses_steps(&self) -> bool {
        matches!(self.steps, Steps::Fused)
    }

    fn factored(ordering: GraphOrdering, weight: Option<Vec<f64>>, single: bool) -> VertexSolve {
        AnalysedSystem::new(ordering, weight).factored(single)
    }

    /// Scratch for [`VertexSolve::solve`]: the (nodes − 1) × 3 right-hand side.
    pub fn scratch(&self) -> SolveScratch {
        let rows = self.slot.len() - 1;
        let cut = self.halves.map_or(0, |h| rows - h.cut_start);
        let fused = |length: usize| vec![[0.0; 6]; if self.fuses_steps() { length } else { 0 }];
        SolveScratch {
            gathered: vec![[0.0; 3]; self.slot.len()],
            cut_updates: [vec![[0.0; 3]; cut], vec![[0.0; 3]; cut]],
            fused: fused(self.slot.len()),
            fused_cut_updates: [fused(cut), fused(cut)],
        }
    }

    /// Positions whose link vectors best match `edge_vectors` (one per link,
    /// from its first node to its second), with the held node at the
    /// origin, using `scratch` from [`VertexSolve::scratch`].
    pub fn solve(&self, edge_vectors: &[Vec3], scratch: &mut SolveScratch, out: &mut [Vec3]) {
        self.gather(edge_vectors, &mut scratch.gathered);
        self.back_substitute(scratch, out);
    }

    /// The right-hand side of [`VertexSolve::solve`]: each link's weighted
    /// vector added at its second node's row and taken from its first's, in
    /// the first three columns of `rows` (the others zeroed).
    fn gather<const N: usize>(&self, edge_vectors: &[Vec3], rows: &mut [[f64; N]]) {
        rows.fill([0.0; N]);
        for ((&[u, v], d), &w) in self.ends.iter().zip(edge_vectors).zip(&self.weight) {
            let d = scale(*d, w);
            let (ru, rv) = (
                self.slot[u as usize] as usize,
                self.slot[v as usize] as usize,
            );
            for k in 0..3 {
                rows[rv][k] += d[k];
                rows[ru][k] -= d[k];
            }
        }
    }

    /// The solution of `L x = b` for a right-hand side `b` given per node
    /// (summing to zero, as the Laplacian's range does, so that holding a
    /// node changes the solution only by a constant), with the held node at
    /// the origin.
    pub fn solve_nodes_step(&self, rhs: &[Vec3], scratch: &mut SolveScratch, out: &mut [Vec3]) {
        for (&r, b) in self.slot.iter().zip(rhs) {
            scratch.gathered[r as usize] = *b;
        }
        self.back_substitute(scratch, out);
    }

    /// [`VertexSolve::solve`] of `edge_vectors` into `out` and, in the same
    /// pass over the factor, the solution of `L x = step_rhs` (given per
    /// node, summing to zero) into `step_out`, both with the held node at
    /// the origin. `out` is the exact solution (the same arithmetic as
    /// [`VertexSolve::solve`]'s where the factor has halves or is stored by
    /// supernodes; to rounding on a plain factor without halves).
    pub fn solve_with_step(
        &self,
        edge_vectors: &[Vec3],
        step_rhs: &[Vec3],
        scratch: &mut SolveScratch,
        out: &mut [Vec3],
        step_out: &mut [Vec3],
    ) {
        let rows = self.slot.len() - 1;
        let wide = &mut scratch.fused;
        self.gather(edge_vectors, wide);
        for (&r, b) in self.slot.iter().zip(step_rhs) {
            wide[r as usize][3..].copy_from_slice(b);
        }
        // A fused solve has a double-precision factor (`with_steps`).
        self.substitute_stored(&mut wide[..rows], &mut scratch.fused_cut_updates);
        for ((p, q), &r) in out.iter_mut().zip(step_out.iter_mut()).zip(&self.slot) {
            let row = wide.get(r as usize).filter(|_| (r as usize) < rows);
            let row = row.copied().unwrap_or([0.0; 6]);
            *p = [row[0], row[1], row[2]];
            *q = [row[3], row[4], row[5]];
        }
    }

    /// Both triangular solves of the gathered right-hand side, into `out`.
    /// They stream the whole factor, which is what bounds a solve at a
    /// million faces (memory, not arithmetic): all three columns in one pass
    /// over it, and the two halves of the outermost cut at once.
    fn back_substitute(&self, scratch: &mut SolveScratch, out: &mut [Vec3]) {
        let rows = self.slot.len() - 1;
        let x = &mut scratch.gathered[..rows];
        match &self.factor {
            StoredFactor::Double(pattern, values) if self.halves.is_none() => {
                substitute_as_faer(Lower::new(pattern.as_ref(), values), x);
            }
            _ => self.substitute_stored(x, &mut scratch.cut_updates),
        }
        let x = &scratch.gathered[..rows];
        for (p, &r) in out.iter_mut().zip(&self.slot) {
            let r = r as usize;
            *p = if r < rows { x[r] } else { [0.0; 3] };
        }
    }

    /// Both triangular solves of `x` (N columns per row) in place on the
    /// stored factor, whatever its layout and precision, the halves at once.
    fn substitute_stored<const N: usize>(
        &self,
        x: &mut [[f64; N]],
        cut_updates: &mut [Vec<[f64; N]>; 2],
    ) {
        match &self.factor {
            StoredFactor::Double(pattern, values) => {
                let factor = Lower::new(pattern.as_ref(), values);
                substitute(factor, self.halves, x, cut_updates);
            }
            StoredFactor::Single(pattern, values) => {
                let factor = Lower::new(pattern.as_ref(), values);
                substitute(factor, self.halves, x, cut_updates);
            }
            StoredFactor::SupernodalDouble(factor) => {
                substitute(factor.as_ref(), self.halves, x, cut_updates);
            }
            StoredFactor::SupernodalSingle(factor) => {
                substitute(factor.as_ref(), self.halves, x, cut_updates);
            }
        }
    }
}

/// Both triangular solves of `x` in place in faer's arithmetic (its
/// `solve_lower_triangular_in_place` and its transpose on three columns:
/// each column's diagonal applied as its reciprocal, the backward sums over
/// a column's rows last first), so that a factor without halves (where
/// minimum degree orders the graph) gives the results it gave when faer's
/// solves ran on the columns apart, to the bit; on the interleaved rows,
/// without copying them into columns and back.
fn substitute_as_faer(factor: Lower<'_, f64>, x: &mut [Vec3]) {
    let Lower {
        col_ptr,
        row_idx,
        values,
    } = factor;
    let column = |j: usize| {
        let (begin, end) = (col_ptr[j] as usize, col_ptr[j + 1] as usize);
        (
            1.0 / values[begin],
            &row_idx[begin + 1..end],
            &values[begin + 1..end],
        )
    };
    for j in 0..x.len() {
        let (reciprocal, rows, entries) = column(j);
        let y = x[j].map(|v| v * reciprocal);
        x[j] = y;
        for (&i, &l) in rows.iter().zip(entries) {
            let row = &mut x[i as usize];
            for k in 0..3 {
                row[k] -= l * y[k];
            }
        }
    }
    for j in (0..x.len()).rev() {
        let (reciprocal, rows, entries) = column(j);
        let mut sum = [0.0; 3];
        for (&i, &l) in rows.iter().zip(entries).rev() {
            let row = x[i as usize];
            for k in 0..3 {
                sum[k] += l * row[k];
            }
        }
        x[j] = std::array::from_fn(|k| (x[j][k] - sum[k]) * reciprocal);
    }
}

/// Both triangular solves of `x` in place: in halves where the factor has
/// them, else in one pass.
fn substitute<T: Triangular, const N: usize>(
    factor: T,
    halves: Option<Halves>,
    x: &mut [[f64; N]],
    cut_updates: &mut [Vec<[f64; N]>; 2],
) {
    let rows = x.len();
    match halves {
        Some(halves) => in_halves(factor, halves, x, cut_updates),
        None => {
            factor.forward(0..rows, x, 0, &mut [], rows);
            factor.backward(0..rows, x, 0, &[], rows);
        }
    }
}

/// Both triangular solves of `x` in place, the two halves of the outermost
/// cut at once.
fn in_halves<T: Triangular, const N: usize>(
    factor: T,
    Halves {
        first_end,
        cut_start,
    }: Halves,
    x: &mut [[f64; N]],
    cut_updates: &mut [Vec<[f64; N]>; 2],
) {
    let rows = x.len();
    let [first_updates, second_updates] = cut_updates;
    first_updates.fill([0.0; N]);
    second_updates.fill([0.0; N]);
    {
        let (first, rest) = x.split_at_mut(first_end);
        let second = &mut rest[..cut_start - first_end];
        rayon::join(
            || factor.forward(0..first_end, first, 0, first_updates, cut_start),
            || {
                let columns = first_end..cut_start;
                factor.forward(columns, second, first_end, second_updates, cut_start)
            },
        );
    }
    let cut = &mut x[cut_start..];
    for ((value, a), b) in cut.iter_mut().zip(&*first_updates).zip(&*second_updates) {
        *value = plus(*value, plus(*a, *b));
    }
    factor.forward(cut_start..rows, cut, cut_start, &mut [], rows);
    factor.backward(cut_start..rows, cut, cut_start, &[], rows);
    let (halves, cut) = x.split_at_mut(cut_start);
    let (first, second) = halves.split_at_mut(first_end);
    let cut = &*cut;
    rayon::join(
        || factor.backward(0..first_end, first, 0, cut, cut_start),
        || factor.backward(first_end..cut_start, second, first_end, cut, cut_start),
    );
}

/// A factor's value type, read as f64.
trait Value: Copy + Into<f64> + Sync {}
impl Value for f64 {}
impl Value for f32 {}

/// A lower-triangular factor's two substitutions over a range of its
/// columns (see [`forward`] and [`backward`]).
trait Triangular: Copy + Sync + Send {
    fn forward<const N: usize>(
        self,
        columns: Range<usize>,
        own: &mut [[f64; N]],
        own_start: usize,
        cut: &mut [[f64; N]],
        cut_start: usize,
    );
    fn backward<const N: usize>(
        self,
        columns: Range<usize>,
        own: &mut [[f64; N]],
        own_start: usize,
        cut: &[[f64; N]],
        cut_start: usize,
    );
}

impl<V: Value> Triangular for Lower<'_, V> {
    fn forward<const N: usize>(
        self,
        columns: Range<usize>,
        own: &mut [[f64; N]],
        own_start: usize,
        cut: &mut [[f64; N]],
        cut_start: usize,
    ) {
        forward(self, columns, own, own_start, cut, cut_start);
    }
    fn backward<const N: usize>(
        self,
        columns: Range<usize>,
        own: &mut [[f64; N]],
        own_start: usize,
        cut: &[[f64; N]],
        cut_start: usize,
    ) {
        backward(self, columns, own, own_start, cut, cut_start);
    }
}

impl<V: Value> Triangular for SupernodesRef<'_, V> {
    fn forward<const N: usize>(
        self,
        columns: Range<usize>,
        own: &mut [[f64; N]],
        own_start: usize,
        cut: &mut [[f64; N]],
        cut_start: usize,
    ) {
        SupernodesRef::forward(self, columns, own, own_start, cut, cut_start);
    }
    fn backward<const N: usize>(
        self,
        columns: Range<usize>,
        own: &mut [[f64; N]],
        own_start: usize,
        cut: &[[f64; N]],
        cut_start: usize,
    ) {
        SupernodesRef::backward(self, columns, own, own_start, cut, cut_start);
    }
}

/// A plain lower-triangular factor: per column, its rows (the diagonal
/// first) and values.
#[derive(Clone, Copy)]
struct Lower<'a, V> {
    col_ptr: &'a [u32],
    row_idx: &'a [u32],
    values: &'a [V],
}

impl<'a, V> Lower<'a, V> {
    fn new(pattern: SymbolicSparseColMatRef<'a, u32>, values: &'a [V]) -> Lower<'a, V> {
        Lower {
            col_ptr: pattern.col_ptr(),
            row_idx: pattern.row_idx(),
            values,
        }
    }
}

/// The split of [`GraphOrdering`]'s outermost cut where the factor confirms
/// it: no column of the first part has a row in the second. `None` for a
/// graph that was not cut or a part too small to be worth a second thread.
fn independent_halves(
    factor: SparseColMatRef<'_, u32, f64>,
    [first, second]: [usize; 2],
) -> Option<Halves> {
    let (first_end, cut_start) = (first, first + second);
    let col_ptr = factor.symbolic().col_ptr();
    let row_idx = factor.symbolic().row_idx();
    let entries = |columns: Range<usize>| (col_ptr[columns.end] - col_ptr[columns.start]) as usize;
    let smaller = entries(0..first_end).min(entries(first_end..cut_start));
    let touching = row_idx[..col_ptr[first_end] as usize]
        .iter()
        .any(|&r| (first_end..cut_start).contains(&(r as usize)));
    (first > 0 && second > 0 && smaller >= PARALLEL_ENTRIES && !touching).then_some(Halves {
        first_end,
        cut_start,
    })
}

/// [`independent_halves`] on a factor by supernodes.
fn independent_supernodal_halves<V: Copy>(
    factor: &Supernodes<V>,
    [first, second]: [usize; 2],
) -> Option<Halves> {
    let (first_end, cut_start) = (first, first + second);
    let smaller = factor
        .entries(0..first_end)
        .min(factor.entries(first_end..cut_start));
    let independent = factor.independent(0..first_end, first_end..cut_start);
    (first > 0 && second > 0 && smaller >= PARALLEL_ENTRIES && independent).then_some(Halves {
        first_end,
        cut_start,
    })
}

/// Halves with fewer factor entries than this are solved one after the
/// other (a second thread's start would cost more than it saves).
const PARALLEL_ENTRIES: usize = 20_000;

/// The forward substitution `L y = b` over `columns`, in place: `own` holds
/// the rows from `own_start` up to `cut_start`, `cut` the rows from there on
/// (only updated here).
fn forward<V: Value, const N: usize>(
    factor: Lower<'_, V>,
    columns: Range<usize>,
    own: &mut [[f64; N]],
    own_start: usize,
    cut: &mut [[f64; N]],
    cut_start: usize,
) {
    let Lower {
        col_ptr,
        row_idx,
        values,
    } = factor;
    for j in columns {
        let (begin, end) = (col_ptr[j] as usize, col_ptr[j + 1] as usize);
        let diagonal: f64 = values[begin].into();
        let y = own[j - own_start].map(|b| b / diagonal);
        own[j - own_start] = y;
        let (rows, entries) = (&row_idx[begin + 1..end], &values[begin + 1..end]);
        let split = own_rows(rows, cut_start);
        for (&i, &l) in rows[..split].iter().zip(&entries[..split]) {
            let row = &mut own[i as usize - own_start];
            *row = minus(*row, times(y, l.into()));
        }
        for (&i, &l) in rows[split..].iter().zip(&entries[split..]) {
            let row = &mut cut[i as usize - cut_start];
            *row = minus(*row, times(y, l.into()));
        }
    }
}

/// The backward substitution `Lᵀ x = y` over `columns` (last first), in
/// place in `own` (rows from `own_start` up to `cut_start`), reading the
/// rows from `cut_start` on in `cut`.
fn backward<V: Value, const N: usize>(
    factor: Lower<'_, V>,
    columns: Range<usize>,
    own: &mut [[f64; N]],
    own_start: usize,
    cut: &[[f64; N]],
    cut_start: usize,
) {
    let Lower {
        col_ptr,
        row_idx,
        values,
    } = factor;
    for j in columns.rev() {
        let (begin, end) = (col_ptr[j] as usize, col_ptr[j + 1] as usize);
        let (rows, entries) = (&row_idx[begin + 1..end], &values[begin + 1..end]);
        let split = own_rows(rows, cut_start);
        // Two sums, so that each waits on its own additions only.
        let mut sums = [own[j - own_start], [0.0; N]];
        let mut pairs = rows[..split]
            .chunks_exact(2)
            .zip(entries[..split].chunks_exact(2));
        for (i, l) in pairs.by_ref() {
            sums[0] = minus(sums[0], times(own[i[0] as usize - own_start], l[0].into()));
            sums[1] = minus(sums[1], times(own[i[1] as usize - own_start], l[1].into()));
        }
        if split % 2 == 1 {
            let last = split - 1;
            sums[0] = minus(
                sums[0],
                times(own[rows[last] as usize - own_start], entries[last].into()),
            );
        }
        for (&i, &l) in rows[split..].iter().zip(&entries[split..]) {
            sums[1] = minus(sums[1], times(cut[i as usize - cut_start], l.into()));
        }
        let diagonal: f64 = values[begin].into();
        own[j - own_start] = plus(sums[0], sums[1]).map(|s| s / diagonal);
    }
}

/// [`FUSED_STEP_NODES`], or the lower size a test gives this thread (to
/// run the fused path on a small mesh).
fn fused_step_nodes() -> usize {
    #[cfg(test)]
    if let Some(nodes) = TEST_FUSED_STEP_NODES.with(|nodes| nodes.get()) {
        return nodes;
    }
    FUSED_STEP_NODES
}

/// [`SUPERNODAL_VERTICES`], or the lower size a test gives this thread.
fn supernodal_vertices() -> usize {
    #[cfg(test)]
    if let Some(vertices) = TEST_SUPERNODAL_VERTICES.with(|vertices| vertices.get()) {
        return vertices;
    }
    SUPERNODAL_VERTICES
}

#[cfg(test)]
thread_local! {
    /// A size gate lower than [`SUPERNODAL_VERTICES`] for this thread's plans.
    pub(crate) static TEST_SUPERNODAL_VERTICES: std::cell::Cell<Option<usize>> =
        const { std::cell::Cell::new(None) };
    /// A size gate lower than [`FUSED_STEP_NODES`] for this thread's plans.
    pub(crate) static TEST_FUSED_STEP_NODES: std::cell::Cell<Option<usize>> =
        const { std::cell::Cell::new(None) };
}

#[cfg(test)]
#[path = "laplacian_tests.rs"]
mod tests;
