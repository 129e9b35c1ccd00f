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

/// The same propagation, reordered so that runs of elements do not depend on
/// each other. The order is cut into windows (`window(k)` is the window of
/// the element at position `k`, never less than the one before); within a
/// window an element's level is one more than the highest level of the
/// elements of the same window that its pairs read (`sources`), and each
/// window is sorted by level, stably. Every element keeps its pairs, and
/// every source still comes before the elements that read it, so the values
/// computed are the same to the bit. In breadth-first order each element
/// often waits for the one just before it (its neighbour in the same wave);
/// the elements of one level of a window can be overlapped or computed
/// together. Windows keep the reordering local, so what an element reads was
/// computed shortly before.
///
/// Returns the reordered propagation and, per element of the new order, its
/// group (window and level), ascending.
pub fn by_level<P: Clone>(
    propagation: Propagation<P>,
    count: usize,
    window: impl Fn(usize) -> u32,
    sources: impl Fn(&P) -> [u32; 2],
) -> (Propagation<P>, Vec<u64>) {
    let mut position = vec![u32::MAX; count];
    let mut level = vec![0u32; count];
    let mut keys = Vec::with_capacity(propagation.order.len());
    let mut start = 0u32;
    for (k, &a) in propagation.order.iter().enumerate() {
        let range = propagation.offsets[k] as usize..propagation.offsets[k + 1] as usize;
        if k > 0 && window(k) != window(k - 1) {
            start = k as u32;
        }
        let l = propagation.pairs[range]
            .iter()
            .flat_map(&sources)
            .filter(|&s| position[s as usize] != u32::MAX && position[s as usize] >= start)
            .map(|s| level[s as usize] + 1)
            .max()
            .unwrap_or(0);
        position[a as usize] = k as u32;
        level[a as usize] = l;
        keys.push((window(k) as u64) << 32 | l as u64);
    }
    let mut ranks: Vec<usize> = (0..propagation.order.len()).collect();
    ranks.sort_by_key(|&k| keys[k]);
    let mut result = Propagation {
        order: Vec::with_capacity(ranks.len()),
        offsets: Vec::with_capacity(ranks.len() + 1),
        pairs: Vec::with_capacity(propagation.pairs.len()),
    };
    result.offsets.push(0);
    let groups = ranks.iter().map(|&k| keys[k]).collect();
    for k in ranks {
        result.order.push(propagation.order[k]);
        let range = propagation.offsets[k] as usize..propagation.offsets[k + 1] as usize;
        result.pairs.extend_from_slice(&propagation.pairs[range]);
        result.offsets.push(result.pairs.len() as u32);
    }
    (result, groups)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A propagation over `count` elements (seeds 0 and 1) whose pairs read
    /// earlier elements: mostly about one wave back, sometimes the one just
    /// before (a neighbour in the same wave), as breadth-first orders do.
    fn chained(count: u32) -> Propagation<[u32; 2]> {
        let mut state = 12345u64;
        let mut random = move |n: u32| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 33) % n as u64) as u32
        };
        let mut p = Propagation {
            order: vec![],
            offsets: vec![0],
            pairs: vec![],
        };
        for a in 2..count {
            for _ in 0..1 + random(3) {
                // One wave back mostly, sometimes the element just before.
                let near = if random(4) == 0 {
                    a - 1
                } else {
                    a.saturating_sub(20 + random(20))
                };
                p.pairs.push([near, random(a)]);
            }
            p.order.push(a);
            p.offsets.push(p.pairs.len() as u32);
        }
        p
    }

    #[test]
    fn by_level_keeps_the_pairs_and_orders_every_source_first() {
        let count = 5000;
        let original = chained(count);
        for window in [1, 7, 64, 4096] {
            let (reordered, groups) = by_level(
                original.clone(),
                count as usize,
                |k| (k / window) as u32,
                |&p| p,
            );
            let pairs_of = |p: &Propagation<[u32; 2]>| {
                let mut all: Vec<(u32, Vec<[u32; 2]>)> = (0..p.order.len())
                    .map(|k| {
                        let range = p.offsets[k] as usize..p.offsets[k + 1] as usize;
                        (p.order[k], p.pairs[range].to_vec())
                    })
                    .collect();
                all.sort();
                all
            };
            assert_eq!(pairs_of(&original), pairs_of(&reordered), "window {window}");
            assert!(groups.windows(2).all(|g| g[0] <= g[1]));
            let mut position = vec![usize::MAX; count as usize];
            position[0] = 0;
            position[1] = 0;
            for (k, &a) in reordered.order.iter().enumerate() {
                for pair in &reordered.pairs
                    [reordered.offsets[k] as usize..reordered.offsets[k + 1] as usize]
                {
                    for &s in pair {
                        let at = position[s as usize];
                        assert!(at != usize::MAX, "window {window}: {a} reads {s} before it");
                        if s > 1 {
                            assert!(
                                groups[at] < groups[k],
                                "window {window}: {a} and {s} share a group"
                            );
                        }
                    }
                }
                position[a as usize] = k;
            }
            if window >= 64 {
                let distinct = groups.windows(2).filter(|g| g[0] != g[1]).count() + 1;
                assert!(
                    distinct < reordered.order.len() / 2,
                    "window {window}: {distinct} groups"
                );
            }
        }
    }
}
