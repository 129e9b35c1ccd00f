//! Breadth-first computation orders for the propagating interpolators
//! (thesis §6.4, steps 3.1–3.2): from seed elements, every element is
//! computed once, from *every* predecessor pair already computed when its
//! turn comes. An element with no computable pair yet goes to the back of
//! the queue; on a valid closed mesh every element becomes computable.

use std::collections::VecDeque;

/// An order of computation and, per element of the order, its predecessor
/// pairs (CSR: the pairs of `order[k]` are `pairs[offsets[k]..offsets[k+1]]`).
#[derive(Debug, Clone, Default)]
pub struct Propagation<P> {
    pub order: Vec<u32>,
    pub offsets: Vec<u32>,
    pub pairs: Vec<P>,
}

/// Builds the order. `neighbours(a, out)` lists the elements next to `a`;
/// `candidates(a, computed, out)` lists the pairs that can compute `a` from
/// already computed elements.
pub fn breadth_first<P>(
    count: usize,
    seeds: &[u32],
    mut neighbours: impl FnMut(u32, &mut Vec<u32>),
    mut candidates: impl FnMut(u32, &[bool], &mut Vec<P>),
) -> Propagation<P> {
    let mut computed = vec![false; count];
    let mut queued = vec![false; count];
    let mut queue = VecDeque::new();
    let mut scratch = Vec::new();
    let mut around = Vec::new();
    for &s in seeds {
        computed[s as usize] = true;
        queued[s as usize] = true;
    }
    let enqueue = |a: u32,
                   queue: &mut VecDeque<u32>,
                   queued: &mut Vec<bool>,
                   neighbours: &mut dyn FnMut(u32, &mut Vec<u32>),
                   around: &mut Vec<u32>| {
        around.clear();
        neighbours(a, around);
        for &n in around.iter() {
            if !queued[n as usize] {
                queued[n as usize] = true;
                queue.push_back(n);
            }
        }
    };
    for &s in seeds {
        enqueue(s, &mut queue, &mut queued, &mut neighbours, &mut around);
    }
    let mut result = Propagation {
        order: Vec::with_capacity(count),
        offsets: vec![0],
        pairs: Vec::new(),
    };
    let mut stalled = 0usize;
    while let Some(a) = queue.pop_front() {
        scratch.clear();
        candidates(a, &computed, &mut scratch);
        if scratch.is_empty() {
            queue.push_back(a);
            stalled += 1;
            assert!(
                stalled <= queue.len(),
                "propagation stalled: a valid closed mesh always has a computable element"
            );
            continue;
        }
        stalled = 0;
        computed[a as usize] = true;
        result.order.push(a);
        result.pairs.append(&mut scratch);
        result.offsets.push(result.pairs.len() as u32);
        enqueue(a, &mut queue, &mut queued, &mut neighbours, &mut around);
    }
    result
}
