//! Approximate minimum degree (faer's AMD) of a graph: the order for the graphs where nested
//! dissection fills more, and for nested dissection's small parts. A module of its own so
//! that both the factorisation and the dissection use it without importing each other.

use dyn_stack::{MemBuffer, MemStack};
use faer::sparse::{SparseColMat, Triplet};

/// Approximate minimum degree's order of a graph given as in
/// [`super::cholesky::fill_reducing_slots`].
pub(crate) fn minimum_degree_slots(nodes: usize, pairs: &[(u32, u32)]) -> Vec<u32> {
    use faer::sparse::linalg::amd;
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
