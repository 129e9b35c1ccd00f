//! The per-frame triangular solves on the factor's supernodes: runs of
//! columns that share their rows below a dense diagonal triangle. Each
//! supernode keeps one list of those rows and its values in one block — the
//! triangle by columns, then the rows below by rows — so that the forward
//! substitution writes each row below once per supernode (not once per
//! column) and the backward one reads each once, and the row indices are
//! read once per supernode instead of once per column.

use super::cholesky::SparseCholesky;
#[cfg(target_arch = "x86_64")]
use crate::geometry::cpu::cpu_features;
use dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::SymbolicCholeskyRaw;
use faer::sparse::SparseColMat;
use std::ops::Range;

/// A lower-triangular factor by supernodes, with values of type `V`.
pub(crate) struct Supernodes<V> {
    /// Each supernode's first column, and the number of columns at the end.
    start: Vec<u32>,
    /// Where each supernode's rows below its triangle begin in `rows`.
    row_ptr: Vec<u32>,
    /// The rows below each supernode's triangle, ascending.
    rows: Vec<u32>,
    /// Where each supernode's values begin in `values`.
    value_ptr: Vec<usize>,
    /// Per supernode of width w with m rows below: its triangle by columns
    /// (column j from its diagonal down, w − j values), then the rows below
    /// in two runs, those before `cut` and those from it on (the rows the
    /// outermost cut's halves update apart), each run in groups of
    /// [`LANES`] rows, each group by columns (its rows' values of column 0,
    /// then of column 1, …), and the last rows of a run that fill no group
    /// by rows (w values each).
    values: Vec<V>,
    /// The row where the second run of each supernode's rows below starts.
    cut: usize,
}

/// A factor's supernodes, borrowed (for [`super::laplacian`]'s solves).
#[derive(Clone, Copy)]
pub(crate) struct SupernodesRef<'a, V> {
    start: &'a [u32],
    row_ptr: &'a [u32],
    rows: &'a [u32],
    value_ptr: &'a [usize],
    values: &'a [V],
    cut: usize,
}

/// How much of a supernodal factor is the amalgamation's explicit zeros.
#[cfg(test)]
#[derive(Debug, Clone, Copy)]
pub(crate) struct Fill {
    pub(crate) supernodes: usize,
    pub(crate) values: usize,
    pub(crate) zeros: usize,
}

impl Supernodes<f64> {
    /// The lower Cholesky factor of a positive definite matrix given by its
    /// lower triangle, already in a fill-reducing order, with its symbolic
    /// factorisation `cholesky` ([`SparseCholesky::presorted`]), by
    /// supernodes, with a supernode boundary where each of the outermost cut's halves (their
    /// sizes in rows, `[0, 0]` for none) begins and ends. The supernodes are
    /// faer's, amalgamated by its default rules: against fundamental
    /// supernodes (no explicit zeros) they hold 4–9 % of their values as
    /// zeros, but 35–41 % fewer row indices, and at 1.31 M faces the solves
    /// were faster and the plan shorter (docs/large-meshes.md).
    pub(crate) fn factor(
        cholesky: SparseCholesky,
        lower: &SparseColMat<usize, f64>,
        [first, second]: [usize; 2],
    ) -> Supernodes<f64> {
        let boundaries = [first, first + second];
        let cut = if second > 0 {
            first + second
        } else {
            lower.nrows()
        };
        let mut values = vec![0.0; cholesky.factor_len()];
        let mut stack = MemBuffer::new(cholesky.factorize_scratch());
        assert!(
            cholesky.factorize(&mut values, lower.as_ref(), MemStack::new(&mut stack)),
            "a connected graph's reduced Laplacian is positive definite"
        );
        drop(stack);
        let SymbolicCholeskyRaw::Supernodal(supernodal) = cholesky.symbolic().raw() else {
            unreachable!("the supernodal form was forced")
        };
        let index = |k: usize| u32::try_from(k).expect("a factor with fewer than 2³² entries");
        let mut start = vec![];
        let mut row_ptr = vec![0];
        let mut rows = vec![];
        let mut value_ptr = vec![0];
        // The blocks are written over faer's values, front to back: faer's
        // block of a supernode holds its full height for each column, more
        // than its triangle and rows below here, so a block never reaches
        // past its own start there; it is read from a copy.
        let faer_start = supernodal.col_ptr_for_val();
        let mut block = Vec::new();
        let mut written = 0;
        for s in 0..supernodal.n_supernodes() {
            let node = supernodal.supernode(s);
            let (begin, pattern) = (node.start(), node.pattern());
            let width = supernodal.supernode_end()[s] - begin;
            let height = width + pattern.len();
            block.clear();
            block.extend_from_slice(&values[faer_start[s]..faer_start[s + 1]]);
            let all_rows: Vec<usize> = (begin..begin + width)
                .chain(pattern.iter().copied())
                .collect();
            // The pieces between the boundaries inside this supernode.
            let mut cuts = vec![0];
            // (Both boundaries are one row when a half is empty: a piece
            // of no columns would be empty, so repeats are dropped.)
            cuts.extend(
                boundaries
                    .iter()
                    .filter(|&&b| b > begin && b < begin + width)
                    .map(|&b| b - begin),
            );
            cuts.dedup();
            cuts.push(width);
            let split = end_of_run(&all_rows, cut);
            for piece in cuts.windows(2) {
                let columns = piece[0]..piece[1];
                start.push(index(begin + columns.start));
                let mut write = |value: f64| {
                    values[written] = value;
                    written += 1;
                };
                for j in columns.clone() {
                    for i in j..columns.end {
                        write(block[j * height + i]);
                    }
                }
                let below = columns.end..height;
                let runs = [
                    below.start..split.max(below.start),
                    split.max(below.start)..height,
                ];
                for run in runs {
                    rows.extend(run.clone().map(|i| index(all_rows[i])));
                    let grouped = run.start + (run.len() / LANES) * LANES;
                    for group in (run.start..grouped).step_by(LANES) {
                        for j in columns.clone() {
                            for i in group..group + LANES {
                                write(block[j * height + i]);
                            }
                        }
                    }
                    for i in grouped..run.end {
                        for j in columns.clone() {
                            write(block[j * height + i]);
                        }
                    }
                }
                row_ptr.push(index(rows.len()));
                value_ptr.push(written);
            }
        }
        start.push(index(lower.nrows()));
        values.truncate(written);
        values.shrink_to_fit();
        Supernodes {
            start,
            row_ptr,
            rows,
            value_ptr,
            values,
            cut,
        }
    }
}

/// Where the rows before `cut` end in a supernode's ascending rows.
fn end_of_run(rows: &[usize], cut: usize) -> usize {
    rows.partition_point(|&r| r < cut)
}

impl<V: Copy> Supernodes<V> {
    /// The same supernodes with the values converted by `convert`.
    pub(crate) fn map<W>(self, convert: impl Fn(V) -> W) -> Supernodes<W> {
        let values = self.values.iter().map(|&v| convert(v)).collect();
        Supernodes {
            start: self.start,
            row_ptr: self.row_ptr,
            rows: self.rows,
            value_ptr: self.value_ptr,
            values,
            cut: self.cut,
        }
    }

    pub(crate) fn as_ref(&self) -> SupernodesRef<'_, V> {
        SupernodesRef {
            start: &self.start,
            row_ptr: &self.row_ptr,
            rows: &self.rows,
            value_ptr: &self.value_ptr,
            values: &self.values,
            cut: self.cut,
        }
    }

    /// The supernodes whose columns start in `columns`.
    fn supernodes(&self, columns: Range<usize>) -> Range<usize> {
        let first = |column: usize| self.start.partition_point(|&c| (c as usize) < column);
        first(columns.start)..first(columns.end)
    }

    /// Whether no supernode of the columns `first` has a row in `second`.
    pub(crate) fn independent(&self, first: Range<usize>, second: Range<usize>) -> bool {
        self.supernodes(first).all(|s| {
            let rows = &self.rows[self.row_ptr[s] as usize..self.row_ptr[s + 1] as usize];
            !rows.iter().any(|&r| second.contains(&(r as usize)))
        })
    }

    /// How many values the columns `columns` hold.
    pub(crate) fn entries(&self, columns: Range<usize>) -> usize {
        let supernodes = self.supernodes(columns);
        self.value_ptr[supernodes.end] - self.value_ptr[supernodes.start]
    }
}

#[cfg(test)]
impl<V: Copy + Into<f64>> Supernodes<V> {
    /// The supernodes, values and explicit zeros.
    pub(crate) fn fill(&self) -> Fill {
        Fill {
            supernodes: self.start.len() - 1,
            values: self.values.len(),
            zeros: self.values.iter().filter(|&&v| v.into() == 0.0).count(),
        }
    }
}

impl<'a, V: Copy + Into<f64>> SupernodesRef<'a, V> {
    /// The supernodes whose columns start in `columns` (a boundary of them).
    fn supernodes(self, columns: Range<usize>) -> Range<usize> {
        let first = |column: usize| self.start.partition_point(|&c| (c as usize) < column);
        first(columns.start)..first(columns.end)
    }

    /// The supernode `s`: its first column, width, rows below, triangle and
    /// the values of its rows below.
    #[inline(always)]
    fn supernode(self, s: usize) -> (usize, usize, &'a [u32], &'a [V], &'a [V]) {
        let first = self.start[s] as usize;
        let width = self.start[s + 1] as usize - first;
        let rows = &self.rows[self.row_ptr[s] as usize..self.row_ptr[s + 1] as usize];
        let values = &self.values[self.value_ptr[s]..self.value_ptr[s + 1]];
        let (triangle, below) = values.split_at(width * (width + 1) / 2);
        (first, width, rows, triangle, below)
    }

    /// The forward substitution `L y = b` over `columns`, in place: `own`
    /// holds the rows from `own_start` up to `cut_start`, `cut` the rows
    /// from there on (only updated here). Each row's updates come in the
    /// order of the plain column-by-column substitution.
    pub(crate) fn forward<const N: usize>(
        self,
        columns: Range<usize>,
        own: &mut [[f64; N]],
        own_start: usize,
        cut: &mut [[f64; N]],
        cut_start: usize,
    ) {
        #[cfg(target_arch = "x86_64")]
        if cpu_features().avx2_fma {
            #[target_feature(enable = "avx2")]
            fn wide<V: Copy + Into<f64>, const N: usize>(
                factor: SupernodesRef<'_, V>,
                columns: Range<usize>,
                own: &mut [[f64; N]],
                own_start: usize,
                cut: &mut [[f64; N]],
                cut_start: usize,
            ) {
                factor.forward_in(columns, own, own_start, cut, cut_start);
            }
            // SAFETY: the CPU has the features, checked just above.
            return unsafe { wide(self, columns, own, own_start, cut, cut_start) };
        }
        self.forward_in(columns, own, own_start, cut, cut_start);
    }

    /// [`SupernodesRef::forward`] in the instructions of the caller.
    #[inline(always)]
    fn forward_in<const N: usize>(
        self,
        columns: Range<usize>,
        own: &mut [[f64; N]],
        own_start: usize,
        cut: &mut [[f64; N]],
        cut_start: usize,
    ) {
        for s in self.supernodes(columns) {
            let (first, width, rows, triangle, below) = self.supernode(s);
            let (head, tail) = own.split_at_mut(first + width - own_start);
            let y = &mut head[first - own_start..];
            let mut column = triangle;
            for j in 0..width {
                let (diagonal, rest) = column.split_at(1);
                let solved = y[j].map(|b| b / diagonal[0].into());
                y[j] = solved;
                for (target, &l) in y[j + 1..].iter_mut().zip(rest) {
                    *target = minus(*target, times(solved, l.into()));
                }
                column = &rest[width - j - 1..];
            }
            let y = &*y;
            let split = own_rows(rows, self.cut);
            let (before, after) = below.split_at(split * width);
            for (rows, values) in [(&rows[..split], before), (&rows[split..], after)] {
                match rows.first() {
                    Some(&row) if row as usize >= cut_start => {
                        subtract_products(y, rows, values, cut, cut_start);
                    }
                    _ => subtract_products(y, rows, values, tail, first + width),
                }
            }
        }
    }

    /// The backward substitution `Lᵀ x = y` over `columns` (last first), in
    /// place in `own` (rows from `own_start` up to `cut_start`), reading the
    /// rows from `cut_start` on in `cut`.
    pub(crate) fn backward<const N: usize>(
        self,
        columns: Range<usize>,
        own: &mut [[f64; N]],
        own_start: usize,
        cut: &[[f64; N]],
        cut_start: usize,
    ) {
        #[cfg(target_arch = "x86_64")]
        if cpu_features().avx2_fma {
            #[target_feature(enable = "avx2")]
            fn wide<V: Copy + Into<f64>, const N: usize>(
                factor: SupernodesRef<'_, V>,
                columns: Range<usize>,
                own: &mut [[f64; N]],
                own_start: usize,
                cut: &[[f64; N]],
                cut_start: usize,
            ) {
                factor.backward_in(columns, own, own_start, cut, cut_start);
            }
            // SAFETY: the CPU has the features, checked just above.
            return unsafe { wide(self, columns, own, own_start, cut, cut_start) };
        }
        self.backward_in(columns, own, own_start, cut, cut_start);
    }

    /// [`SupernodesRef::backward`] in the instructions of the caller.
    #[inline(always)]
    fn backward_in<const N: usize>(
        self,
        columns: Range<usize>,
        own: &mut [[f64; N]],
        own_start: usize,
        cut: &[[f64; N]],
        cut_start: usize,
    ) {
        for s in self.supernodes(columns).rev() {
            let (first, width, rows, triangle, below) = self.supernode(s);
            let (head, tail) = own.split_at_mut(first + width - own_start);
            let x = &mut head[first - own_start..];
            let split = own_rows(rows, self.cut);
            let (before, after) = below.split_at(split * width);
            for (rows, values) in [(&rows[..split], before), (&rows[split..], after)] {
                match rows.first() {
                    Some(&row) if row as usize >= cut_start => {
                        add_products(x, rows, values, cut, cut_start);
                    }
                    _ => add_products(x, rows, values, tail, first + width),
                }
            }
            // The triangle's columns, last first; column j's values start
            // after the columns before it (w − k values each).
            let mut end = triangle.len();
            for j in (0..width).rev() {
                let begin = end - (width - j);
                let column = &triangle[begin..end];
                // Two sums, so that each waits on its own additions only.
                let mut sums = [x[j], [0.0; N]];
                let mut pairs = x[j + 1..].chunks_exact(2).zip(column[1..].chunks_exact(2));
                for (solved, l) in pairs.by_ref() {
                    sums[0] = minus(sums[0], times(solved[0], l[0].into()));
                    sums[1] = minus(sums[1], times(solved[1], l[1].into()));
                }
                if (width - j - 1) % 2 == 1 {
                    let last = width - j - 1;
                    sums[1] = minus(sums[1], times(x[j + last], column[last].into()));
                }
                x[j] = plus(sums[0], sums[1]).map(|v| v / column[0].into());
                end = begin;
            }
        }
    }
}

/// The rows below a supernode that its substitutions take at once, one in
/// each lane of a vector.
const LANES: usize = 4;

/// The groups of [`LANES`] rows whose values [`add_products`] holds at once.
const GROUPS_AT_ONCE: usize = 8;

/// The forward substitution's update of one run of rows `rows` below a
/// supernode (in `target`, which starts at row `target_start`) by its
/// solved rows `solved`, with the run's values `values` (see
/// [`Supernodes`]). Each row's products are subtracted in the order of the
/// solved rows, as the column-by-column substitution does.
#[inline(always)]
fn subtract_products<V: Copy + Into<f64>, const N: usize>(
    solved: &[[f64; N]],
    rows: &[u32],
    values: &[V],
    target: &mut [[f64; N]],
    target_start: usize,
) {
    let width = solved.len();
    let groups = rows.chunks_exact(LANES);
    let rest_rows = groups.remainder();
    let (grouped, rest) = values.split_at(values.len() - rest_rows.len() * width);
    for (group, block) in groups.zip(grouped.chunks_exact(LANES * width)) {
        let row = |lane: usize| group[lane] as usize - target_start;
        let mut sums: [[f64; LANES]; N] =
            std::array::from_fn(|k| std::array::from_fn(|lane| target[row(lane)][k]));
        for (y, l) in solved.iter().zip(block.chunks_exact(LANES)) {
            for (sum, &y) in sums.iter_mut().zip(y) {
                for (s, &l) in sum.iter_mut().zip(l) {
                    *s -= y * l.into();
                }
            }
        }
        for (lane, &i) in group.iter().enumerate() {
            target[i as usize - target_start] = std::array::from_fn(|k| sums[k][lane]);
        }
    }
    for (&i, row) in rest_rows.iter().zip(rest.chunks_exact(width)) {
        let target = &mut target[i as usize - target_start];
        let mut sum = *target;
        for (y, &l) in solved.iter().zip(row) {
            sum = minus(sum, times(*y, l.into()));
        }
        *target = sum;
    }
}

/// The backward substitution's update of a supernode's rows `sums` by one
/// run of solved rows `rows` below it (in `known`, which starts at row
/// `known_start`), `values` as in [`subtract_products`]: each supernode
/// row's products summed in [`LANES`] partial sums over up to
/// [`GROUPS_AT_ONCE`] groups, then subtracted.
#[inline(always)]
fn add_products<V: Copy + Into<f64>, const N: usize>(
    sums: &mut [[f64; N]],
    rows: &[u32],
    values: &[V],
    known: &[[f64; N]],
    known_start: usize,
) {
    let width = sums.len();
    let groups = rows.chunks_exact(LANES);
    let rest_rows = groups.remainder();
    let (grouped, rest) = values.split_at(values.len() - rest_rows.len() * width);
    let group_rows = &rows[..rows.len() - rest_rows.len()];
    for (chunk, blocks) in group_rows
        .chunks(LANES * GROUPS_AT_ONCE)
        .zip(grouped.chunks(LANES * GROUPS_AT_ONCE * width))
    {
        // The known rows by columns, a lane per row.
        let mut columns = [[[0.0; LANES]; N]; GROUPS_AT_ONCE];
        for (group, column) in chunk.chunks_exact(LANES).zip(&mut columns) {
            for (lane, &i) in group.iter().enumerate() {
                let row = known[i as usize - known_start];
                for k in 0..N {
                    column[k][lane] = row[k];
                }
            }
        }
        let count = chunk.len() / LANES;
        for (j, sum) in sums.iter_mut().enumerate() {
            let mut partial = [[0.0; LANES]; N];
            for (column, block) in columns[..count]
                .iter()
                .zip(blocks.chunks_exact(LANES * width))
            {
                let l = &block[j * LANES..][..LANES];
                for (p, x) in partial.iter_mut().zip(column) {
                    for lane in 0..LANES {
                        p[lane] += l[lane].into() * x[lane];
                    }
                }
            }
            for (s, p) in sum.iter_mut().zip(partial) {
                *s -= (p[0] + p[1]) + (p[2] + p[3]);
            }
        }
    }
    for (&i, row) in rest_rows.iter().zip(rest.chunks_exact(width)) {
        let solved = known[i as usize - known_start];
        for (sum, &l) in sums.iter_mut().zip(row) {
            *sum = minus(*sum, times(solved, l.into()));
        }
    }
}

/// How many of a column's (or a supernode's) `rows` (ascending) come before
/// `cut_start`: all but in the few columns next to the cut.
#[inline]
pub(super) fn own_rows(rows: &[u32], cut_start: usize) -> usize {
    match rows.last() {
        Some(&last) if last as usize >= cut_start => {
            rows.partition_point(|&i| (i as usize) < cut_start)
        }
        _ => rows.len(),
    }
}

/// A row of the substitutions' right-hand sides, `a + b` (as
/// [`crate::geometry::vector::add`] for three columns).
#[inline]
pub(super) fn plus<const N: usize>(a: [f64; N], b: [f64; N]) -> [f64; N] {
    std::array::from_fn(|k| a[k] + b[k])
}

/// `a − b`.
#[inline]
pub(super) fn minus<const N: usize>(a: [f64; N], b: [f64; N]) -> [f64; N] {
    std::array::from_fn(|k| a[k] - b[k])
}

/// `a · s`.
#[inline]
pub(super) fn times<const N: usize>(a: [f64; N], s: f64) -> [f64; N] {
    a.map(|x| x * s)
}
