//! A frame's loops over a large mesh's elements on both cores. The pieces
//! depend on the mesh's size only, and each element is computed by the
//! sequential loop's arithmetic, so the results are the same to the bit on
//! any number of threads.

use rayon::prelude::*;
use std::ops::Range;

/// Elements per piece. A loop with fewer than two pieces runs on the calling
/// thread: handing work to the pool costs tens of microseconds, a whole
/// frame of a 7 k-vertex mesh about two milliseconds. A multiple of eight,
/// so that pieces start on a vector kernel's lane boundary.
pub(super) const PIECE: usize = 1 << 14;

/// `work(first, piece)` over `out` in pieces of [`PIECE`] elements, at once
/// where there are several (`first`: the piece's first index in `out`).
pub(super) fn pieces<T: Send>(out: &mut [T], work: impl Fn(usize, &mut [T]) + Sync) {
    if out.len() < 2 * PIECE {
        work(0, out);
    } else {
        out.par_chunks_mut(PIECE)
            .enumerate()
            .for_each(|(k, piece)| work(k * PIECE, piece));
    }
}

/// [`pieces`] over two outputs of one length, cut at the same places.
pub(super) fn pieces2<A: Send, B: Send>(
    a: &mut [A],
    b: &mut [B],
    work: impl Fn(usize, &mut [A], &mut [B]) + Sync,
) {
    debug_assert_eq!(a.len(), b.len());
    if a.len() < 2 * PIECE {
        work(0, a, b);
    } else {
        a.par_chunks_mut(PIECE)
            .zip(b.par_chunks_mut(PIECE))
            .enumerate()
            .for_each(|(k, (a, b))| work(k * PIECE, a, b));
    }
}

/// `work(items, part, part_start)` over the item indices `items` cut in
/// halves down to pieces of fewer than `2 ·` [`PIECE`], the halves at once,
/// for a loop whose item k writes only at indices from `boundary(k)` up to
/// `boundary(k + 1)` of `out` (ascending in k): each piece gets that part of
/// `out`, which starts at index `part_start` of the whole (the first piece's
/// at `out_start`).
pub(super) fn split_by<U: Send>(
    items: Range<usize>,
    out: &mut [U],
    out_start: usize,
    boundary: &(impl Fn(usize) -> usize + Sync),
    work: &(impl Fn(Range<usize>, &mut [U], usize) + Sync),
) {
    if items.len() < 2 * PIECE {
        work(items, out, out_start);
        return;
    }
    let middle = items.start + items.len() / 2;
    let cut = boundary(middle);
    let (low, high) = out.split_at_mut(cut - out_start);
    rayon::join(
        || split_by(items.start..middle, low, out_start, boundary, work),
        || split_by(middle..items.end, high, cut, boundary, work),
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_element_is_written_once_at_its_own_index() {
        for length in [0, 5, 2 * PIECE - 1, 2 * PIECE, 5 * PIECE + 17] {
            let mut out = vec![0usize; length];
            pieces(&mut out, |first, piece| {
                for (k, x) in piece.iter_mut().enumerate() {
                    *x += first + k + 1;
                }
            });
            assert!(out.iter().enumerate().all(|(k, &x)| x == k + 1));
        }
    }

    #[test]
    fn split_parts_hold_exactly_their_items_outputs() {
        // Item k writes the three outputs from 3k on (a triangle's
        // half-edges), and only every other item exists (sparse boundaries).
        let items: Vec<usize> = (0..6 * PIECE).map(|k| 2 * k).collect();
        let mut out = vec![0usize; 3 * items.last().unwrap() + 3];
        split_by(
            0..items.len(),
            &mut out,
            0,
            &|k| 3 * items[k],
            &|range, part, start| {
                for k in range {
                    for j in 0..3 {
                        part[3 * items[k] + j - start] += k + 1;
                    }
                }
            },
        );
        for (k, &item) in items.iter().enumerate() {
            assert!(out[3 * item..3 * item + 3].iter().all(|&x| x == k + 1));
        }
        let written: usize = out.iter().filter(|&&x| x > 0).count();
        assert_eq!(written, 3 * items.len());
    }
}
