//! Tests of the orders: nested dissection against minimum degree, factor sizes. Apart from
//! `dissection` because they use `cholesky`, which uses `dissection`.

use super::dissection::*;
use crate::mesh::EdgeId;
use crate::solve::cholesky::{factor_entries, fill_reducing_order};
use crate::solve::minimum_degree::minimum_degree_slots;
use crate::test_meshes::sphere;

fn vertex_links(rings: usize, segments: usize) -> (usize, Vec<(u32, u32)>) {
    let (c, _) = sphere(rings, segments, 0.1);
    let pairs = (0..c.edge_count())
        .map(|e| {
            let (u, v) = c.edge_vertices(EdgeId::new(e));
            (u.0.max(v.0), u.0.min(v.0))
        })
        .collect();
    (c.vertex_count(), pairs)
}

/// The vertex graph of an octahedron whose faces are split in four
/// `levels` times.
fn octahedron_links(levels: usize) -> (usize, Vec<(u32, u32)>) {
    let mut faces: Vec<[u32; 3]> = crate::test_meshes::OCTAHEDRON_TRIANGLES.to_vec();
    let mut nodes = 6u32;
    for _ in 0..levels {
        let mut middle = std::collections::HashMap::new();
        let mut split = |a: u32, b: u32| {
            *middle.entry((a.min(b), a.max(b))).or_insert_with(|| {
                nodes += 1;
                nodes - 1
            })
        };
        faces = faces
            .iter()
            .flat_map(|&[a, b, c]| {
                let (ab, bc, ca) = (split(a, b), split(b, c), split(c, a));
                [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]
            })
            .collect();
    }
    let mut pairs: Vec<(u32, u32)> = faces
        .iter()
        .flat_map(|&[a, b, c]| [(a, b), (b, c), (c, a)])
        .map(|(u, v)| (u.max(v), u.min(v)))
        .collect();
    pairs.sort_unstable();
    pairs.dedup();
    (nodes as usize, pairs)
}

fn is_permutation(slot: &[u32]) -> bool {
    let mut sorted = slot.to_vec();
    sorted.sort_unstable();
    sorted.iter().enumerate().all(|(k, &s)| s as usize == k)
}

#[test]
fn the_order_is_a_permutation_whose_outer_halves_do_not_touch() {
    let (nodes, pairs) = vertex_links(60, 80);
    let Dissected { slot, halves } = nested_dissection(nodes, &pairs);
    assert!(is_permutation(&slot));
    let [first, second] = halves;
    assert!(
        first > nodes / 4 && second > nodes / 4,
        "halves {halves:?} of {nodes}"
    );
    let part = |v: u32| match slot[v as usize] as usize {
        p if p < first => 0,
        p if p < first + second => 1,
        _ => 2,
    };
    assert!(pairs.iter().all(|&(u, v)| part(u) + part(v) != 1));
    let cut = nodes - first - second;
    assert!(cut < 4 * 80, "a cut of {cut} nodes, a ring has 80");
}

#[test]
fn many_components_are_ordered_one_after_the_other() {
    // 3000 separate links: too many components for one recursion each.
    let pairs: Vec<(u32, u32)> = (0..3000).map(|k| (2 * k + 1, 2 * k)).collect();
    let Dissected { slot, halves } = nested_dissection(6000, &pairs);
    assert!(is_permutation(&slot));
    assert_eq!(halves, [2, 5998]);
    assert!(pairs
        .iter()
        .all(|&(u, v)| slot[u as usize].abs_diff(slot[v as usize]) == 1));
}

#[test]
fn components_are_ordered_apart() {
    // Two spheres side by side, the second's nodes after the first's.
    let (nodes, mut pairs) = vertex_links(30, 40);
    let shifted: Vec<(u32, u32)> = pairs
        .iter()
        .map(|&(u, v)| (u + nodes as u32, v + nodes as u32))
        .collect();
    pairs.extend(shifted);
    let Dissected { slot, halves } = nested_dissection(2 * nodes, &pairs);
    assert!(is_permutation(&slot));
    assert_eq!(halves, [nodes, nodes]);
}

#[test]
fn the_fill_reducing_order_is_the_better_of_both() {
    // A polar grid, where minimum degree wins, and a subdivided
    // octahedron (a regular mesh like the benchmark's icospheres), where
    // nested dissection does.
    let mut winners = Vec::new();
    for (nodes, pairs) in [vertex_links(150, 200), octahedron_links(6)] {
        let entries = |slot: &[u32]| factor_entries(nodes, &pairs, slot);
        let chosen = entries(&fill_reducing_order(nodes, &pairs).slot);
        let dissection = entries(&nested_dissection(nodes, &pairs).slot);
        let minimum_degree = entries(&minimum_degree_slots(nodes, &pairs));
        assert_eq!(chosen, dissection.min(minimum_degree));
        winners.push(dissection < minimum_degree);
    }
    assert_eq!(winners, [false, true], "each order wins once");
}
