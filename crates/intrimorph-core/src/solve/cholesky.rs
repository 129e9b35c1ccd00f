//! One sparse Cholesky for the crate's symmetric positive definite systems
//! (faer's): the symbolic analysis once in a plan, then per frame a numeric
//! factorisation into the caller's values and solves in place, in the
//! caller's memory, so that a frame allocates nothing.

use super::dissection::{nested_dissection, Dissected};
use super::minimum_degree::minimum_degree_slots;
use dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::sparse::linalg::cholesky::simplicial::{
    prefactorize_symbolic_cholesky, prefactorize_symbolic_cholesky_scratch,
};
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
    SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMat, SparseColMatRef, SymbolicSparseColMat, SymbolicSparseColMatRef};
use faer::{Conj, Mat, MatMut, Par, Side};

/// The symbolic factorisation of one sparsity pattern (the lower triangle).
pub(crate) struct SparseCholesky {
    symbolic: SymbolicCholesky<usize>,
}

impl SparseCholesky {
    /// For a matrix whose rows are already in a fill-reducing order (the
    /// plan built the order into the pattern): supernodal, not permuted.
    pub(crate) fn presorted(lower: &SparseColMat<usize, f64>) -> SparseCholesky {
        SparseCholesky {
            symbolic: presorted_symbolic(lower),
        }
    }

    /// The symbolic factorisation.
    pub(crate) fn symbolic(&self) -> &SymbolicCholesky<usize> {
        &self.symbolic
    }

    /// For a symmetric pattern in any order (its lower triangle is read):
    /// ordered by approximate minimum degree.
    pub(crate) fn ordered(pattern: SymbolicSparseColMatRef<'_, usize>) -> SparseCholesky {
        let symbolic = factorize_symbolic_cholesky(
            pattern,
            Side::Lower,
            SymmetricOrdering::Amd,
            Default::default(),
        )
        .expect("symbolic Cholesky of a symmetric pattern");
        SparseCholesky { symbolic }
    }

    /// How many values a factor holds.
    pub(crate) fn factor_len(&self) -> usize {
        self.symbolic.len_val()
    }

    /// The memory [`SparseCholesky::factorize`] needs.
    pub(crate) fn factorize_scratch(&self) -> StackReq {
        self.symbolic
            .factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default())
    }

    /// The memory [`SparseCholesky::factorize`] and a one-column
    /// [`SparseCholesky::solve_in_place`] need.
    pub(crate) fn scratch(&self) -> StackReq {
        self.factorize_scratch()
            .or(self.symbolic.solve_in_place_scratch::<f64>(1, Par::Seq))
    }

    /// Factors `lower` (values on this pattern) into `factor`; whether it
    /// was positive definite.
    pub(crate) fn factorize(
        &self,
        factor: &mut [f64],
        lower: SparseColMatRef<'_, usize, f64>,
        stack: &mut MemStack,
    ) -> bool {
        self.symbolic
            .factorize_numeric_llt(
                factor,
                lower,
                Side::Lower,
                Default::default(),
                Par::Seq,
                stack,
                Default::default(),
            )
            .is_ok()
    }

    /// Factors `lower` into memory of its own: for solves outside a frame's
    /// loop. `None` when it is not positive definite.
    pub(crate) fn factor(&self, lower: SparseColMatRef<'_, usize, f64>) -> Option<Factor<'_>> {
        let mut values = vec![0.0; self.factor_len()];
        let mut stack = MemBuffer::new(self.factorize_scratch());
        self.factorize(&mut values, lower, MemStack::new(&mut stack))
            .then_some(Factor {
                cholesky: self,
                values,
            })
    }

    /// `rhs ← A⁻¹ rhs` with the factor of A from [`SparseCholesky::factorize`].
    pub(crate) fn solve_in_place(
        &self,
        factor: &[f64],
        rhs: MatMut<'_, f64>,
        stack: &mut MemStack,
    ) {
        LltRef::new(&self.symbolic, factor).solve_in_place_with_conj(
            Conj::No,
            rhs,
            Par::Seq,
            stack,
        );
    }
}

/// A factor from [`SparseCholesky::factor`].
pub(crate) struct Factor<'a> {
    cholesky: &'a SparseCholesky,
    values: Vec<f64>,
}

impl Factor<'_> {
    /// `A⁻¹ rhs`, every column.
    pub(crate) fn solve(&self, rhs: &Mat<f64>) -> Mat<f64> {
        let mut out = rhs.clone();
        let mut stack = MemBuffer::new(
            self.cholesky
                .symbolic
                .solve_in_place_scratch::<f64>(rhs.ncols(), Par::Seq),
        );
        self.cholesky
            .solve_in_place(&self.values, out.as_mut(), MemStack::new(&mut stack));
        out
    }
}

/// The lower Cholesky factor of a positive definite matrix given by its
/// lower triangle, already in a fill-reducing order, with its symbolic
/// factorisation `cholesky` ([`SparseCholesky::presorted`]): faer's supernodal
/// numeric factorisation, unpacked into a plain sparse L whose columns start
/// with their diagonal. Its indices are 32-bit: a third less memory than
/// `usize` ones, and the per-frame triangular solves, which stream the whole
/// factor, read that much less (at 1.3 M faces the two factors hold 128 M
/// entries; a factor past 2³² entries would not fit in memory anyway).
pub(crate) fn plain_lower_factor(
    cholesky: SparseCholesky,
    lower: &SparseColMat<usize, f64>,
) -> SparseColMat<u32, f64> {
    let mut values = vec![0.0; cholesky.factor_len()];
    let mut stack = MemBuffer::new(cholesky.factorize_scratch());
    assert!(
        cholesky.factorize(&mut values, lower.as_ref(), MemStack::new(&mut stack)),
        "a connected graph's reduced Laplacian is positive definite"
    );
    drop(stack);
    let SymbolicCholeskyRaw::Supernodal(supernodal) = cholesky.symbolic.raw() else {
        unreachable!("the supernodal form was forced")
    };
    let n = lower.nrows();
    let index = |k: usize| u32::try_from(k).expect("a factor with fewer than 2³² entries");
    let mut col_ptr: Vec<u32> = Vec::with_capacity(n + 1);
    let mut row_idx: Vec<u32> = Vec::with_capacity(values.len());
    col_ptr.push(0);
    // L's entries are written over faer's values, front to back: a
    // supernode's entries never reach past its own start there (unpacking
    // only drops values), and it is read from a copy. So the plan holds the
    // factor's values once, not twice, while it unpacks.
    let value_start = supernodal.col_ptr_for_val();
    let mut block = Vec::new();
    let mut written = 0;
    for s in 0..supernodal.n_supernodes() {
        let node = supernodal.supernode(s);
        let (start, pattern) = (node.start(), node.pattern());
        let width = supernodal.supernode_end()[s] - start;
        let height = width + pattern.len();
        block.clear();
        block.extend_from_slice(&values[value_start[s]..value_start[s + 1]]);
        // Supernodes are amalgamated with explicit zeros (for the dense
        // kernels); the solves need only L's own entries, so exact zeros
        // below the diagonal are left out.
        let rows = (start..start + width).chain(pattern.iter().copied());
        for j in 0..width {
            for (i, row) in rows.clone().enumerate().skip(j) {
                let value = block[j * height + i];
                if i == j || value != 0.0 {
                    row_idx.push(index(row));
                    values[written] = value;
                    written += 1;
                }
            }
            col_ptr.push(index(row_idx.len()));
        }
    }
    drop(block);
    values.truncate(written);
    values.shrink_to_fit();
    let entries = values;
    let pattern = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
    SparseColMat::new(pattern, entries)
}

/// The supernodal symbolic Cholesky of a symmetric matrix given by its lower
/// triangle whose rows are already in a fill-reducing order. With the
/// identity order faer's analysis reads the upper triangle whatever side is
/// named, so it gets the transposed pattern; the supernodal numeric
/// factorisation then reads the lower values as they are, without permuting.
fn presorted_symbolic(lower: &SparseColMat<usize, f64>) -> SymbolicCholesky<usize> {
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

/// A fill-reducing order of a graph with `nodes` nodes and the links
/// `pairs` (each once, larger index first), as each node's place in it, and
/// the sizes of its outermost cut's two halves ([`Dissected`]; `[0, 0]`
/// when it has none): nested dissection or approximate minimum degree,
/// whichever gives the smaller factor, both computed at once. Neither wins
/// everywhere: on the benchmark's icospheres nested dissection's factors are
/// 30-45 % smaller at 0.3-1.3 M nodes, on the scanned and sculpted meshes of
/// the public data (cheburashka, SMPL, and them Loop-subdivided to 0.2 M
/// faces) minimum degree's are 5-30 % smaller. Past
/// [`DISSECTION_ONLY_NODES`] nested dissection alone.
pub(crate) fn fill_reducing_order(nodes: usize, pairs: &[(u32, u32)]) -> Dissected {
    if nodes > DISSECTION_ONLY_NODES {
        return nested_dissection(nodes, pairs);
    }
    let ((dissected, dissected_entries), (minimum, minimum_entries)) = rayon::join(
        || {
            let dissected = nested_dissection(nodes, pairs);
            let entries = factor_entries(nodes, pairs, &dissected.slot);
            (dissected, entries)
        },
        || {
            let slot = minimum_degree_slots(nodes, pairs);
            let entries = factor_entries(nodes, pairs, &slot);
            (slot, entries)
        },
    );
    if dissected_entries < minimum_entries {
        dissected
    } else {
        Dissected {
            slot: minimum,
            halves: [0, 0],
        }
    }
}

/// Graphs with more nodes than this are ordered by nested dissection without
/// computing minimum degree's order to compare: its advantage grows with the
/// graph (a surface's separators have O(√n) nodes), it won on every mesh
/// measured past 0.3 M nodes, and minimum degree's order with its column
/// counts was a fifth of the plan's time at 1.31 M faces.
pub(crate) const DISSECTION_ONLY_NODES: usize = 400_000;

/// [`fill_reducing_order`]'s places alone.
pub(crate) fn fill_reducing_slots(nodes: usize, pairs: &[(u32, u32)]) -> Vec<u32> {
    fill_reducing_order(nodes, pairs).slot
}

/// How many entries the Cholesky factor of the graph's Laplacian has with the
/// nodes in the places `slot` (from the elimination tree's column counts,
/// without the factor's structure).
pub(crate) fn factor_entries(nodes: usize, pairs: &[(u32, u32)], slot: &[u32]) -> usize {
    // The upper triangle's pattern by counting (the analysis reads each
    // column's rows in any order, repeated or not).
    let upper = |&(u, v): &(u32, u32)| {
        let (x, y) = (slot[u as usize], slot[v as usize]);
        (x.min(y), x.max(y))
    };
    let mut col_ptr = vec![0u32; nodes + 1];
    for (row, column) in pairs.iter().map(upper) {
        if row != column {
            col_ptr[column as usize + 1] += 1;
        }
    }
    for k in 0..nodes {
        col_ptr[k + 1] += col_ptr[k];
    }
    let mut next = col_ptr.clone();
    let mut row_idx = vec![0u32; col_ptr[nodes] as usize];
    for (row, column) in pairs.iter().map(upper) {
        if row != column {
            row_idx[next[column as usize] as usize] = row;
            next[column as usize] += 1;
        }
    }
    drop(next);
    let pattern =
        SymbolicSparseColMatRef::new_unsorted_checked(nodes, nodes, &col_ptr, None, &row_idx);
    let mut tree = vec![0i32; nodes];
    let mut counts = vec![0u32; nodes];
    let mut memory = MemBuffer::new(prefactorize_symbolic_cholesky_scratch::<u32>(
        nodes,
        row_idx.len(),
    ));
    prefactorize_symbolic_cholesky(&mut tree, &mut counts, pattern, MemStack::new(&mut memory));
    counts.iter().map(|&c| c as usize).sum()
}
