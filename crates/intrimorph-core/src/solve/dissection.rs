//! A fill-reducing order by nested dissection on breadth-first level
//! structures (George and Liu's automatic nested dissection): a part of the
//! graph is cut along one level of a breadth-first search from a
//! pseudo-peripheral node, the two sides are ordered first (recursively) and
//! the cut last. On a surface mesh the levels are rings, so a cut has
//! O(√n) nodes and the factor O(n log n) entries, where minimum degree's
//! grows faster on large meshes; the factor's size is what a per-frame
//! solve streams.

use super::minimum_degree::minimum_degree_slots;

/// Parts this small are ordered by minimum degree instead of cut further.
const LEAF: usize = 64;

/// Parts up to this size are ordered by exact minimum degree on a dense
/// local graph; larger ones that no level cuts, by approximate minimum
/// degree.
const SMALL: usize = 64;

/// Among the levels that leave at least this fraction of the part on each
/// side, the one with the fewest cut nodes is taken.
const BALANCE: f64 = 0.3;

/// How many times the search root is moved to the far end of the previous
/// search (to find a node of nearly largest eccentricity).
const PERIPHERAL_SEARCHES: usize = 3;

/// A node's label once it has its place in the order.
const ORDERED: u32 = u32::MAX;

/// A nested-dissection order: each node's place in it, and the sizes of the
/// first two parts of the outermost cut (the places before them are the
/// first part, then the second, then the cut), which do not touch each
/// other; `[0, 0]` when the graph was not cut.
pub(crate) struct Dissected {
    pub(crate) slot: Vec<u32>,
    pub(crate) halves: [usize; 2],
}

/// A nested-dissection order of the graph with `nodes` nodes and the links
/// `pairs` (each once, in either direction).
pub(crate) fn nested_dissection(nodes: usize, pairs: &[(u32, u32)]) -> Dissected {
    let mut dissection = Dissection::new(nodes, pairs);
    let all: Vec<u32> = (0..nodes as u32).collect();
    dissection.dissect(all, 0);
    let mut slot = vec![0u32; nodes];
    for (place, &node) in dissection.order.iter().enumerate() {
        slot[node as usize] = place as u32;
    }
    Dissected {
        slot,
        halves: dissection.halves.unwrap_or([0, 0]),
    }
}

struct Dissection {
    /// The links as adjacency lists (compressed rows).
    start: Vec<u32>,
    neighbours: Vec<u32>,
    /// Which part each node belongs to now ([`ORDERED`] once placed).
    label: Vec<u32>,
    next_label: u32,
    /// The breadth-first search's visit stamp and level of each node.
    seen: Vec<u32>,
    stamp: u32,
    level: Vec<u32>,
    order: Vec<u32>,
    /// The outermost cut's two parts, once made.
    halves: Option<[usize; 2]>,
}

/// One breadth-first search: the nodes by level, and where each level starts.
struct Levels {
    nodes: Vec<u32>,
    start: Vec<usize>,
}

impl Dissection {
    fn new(nodes: usize, pairs: &[(u32, u32)]) -> Dissection {
        let mut start = vec![0u32; nodes + 1];
        for &(u, v) in pairs {
            start[u as usize + 1] += 1;
            start[v as usize + 1] += 1;
        }
        for k in 0..nodes {
            start[k + 1] += start[k];
        }
        let mut fill = start.clone();
        let mut neighbours = vec![0u32; start[nodes] as usize];
        for &(u, v) in pairs {
            for (from, to) in [(u, v), (v, u)] {
                neighbours[fill[from as usize] as usize] = to;
                fill[from as usize] += 1;
            }
        }
        Dissection {
            start,
            neighbours,
            label: vec![0; nodes],
            next_label: 1,
            seen: vec![0; nodes],
            stamp: 0,
            level: vec![0; nodes],
            order: Vec::with_capacity(nodes),
            halves: None,
        }
    }

    fn neighbours(&self, v: u32) -> &[u32] {
        &self.neighbours[self.start[v as usize] as usize..self.start[v as usize + 1] as usize]
    }

    /// Orders `members` (all the nodes labelled `label`) into `self.order`.
    fn dissect(&mut self, members: Vec<u32>, label: u32) {
        if members.len() <= LEAF {
            self.minimum_degree(&members, label);
            return;
        }
        let mut levels = self.search(members[0], label);
        if levels.nodes.len() < members.len() {
            // Disconnected: one component after the other (a loop, not a
            // recursion per component: a part may fall into many).
            let mut rest = members;
            loop {
                let component = levels.nodes;
                let component_label = self.relabel(&component);
                rest.retain(|&v| self.label[v as usize] == label);
                self.record_halves(component.len(), rest.len());
                self.dissect(component, component_label);
                if rest.is_empty() {
                    return;
                }
                levels = self.search(rest[0], label);
                if levels.nodes.len() == rest.len() {
                    self.dissect(rest, label);
                    return;
                }
            }
        }
        for _ in 0..PERIPHERAL_SEARCHES {
            let last = &levels.nodes[levels.start[levels.start.len() - 2]..];
            let root = *last
                .iter()
                .min_by_key(|&&v| (self.neighbours(v).len(), v))
                .expect("a level is never empty");
            let further = self.search(root, label);
            let deeper = further.start.len() > levels.start.len();
            levels = further;
            if !deeper {
                break;
            }
        }
        let depth = levels.start.len() - 1;
        if depth < 3 {
            self.approximate_minimum_degree(&members, label);
            return;
        }
        // Per level k: the nodes with a neighbour in level k + 1 cut the
        // levels below from those above.
        let cut_size: Vec<usize> = (0..depth - 1)
            .map(|k| {
                levels.nodes[levels.start[k]..levels.start[k + 1]]
                    .iter()
                    .filter(|&&v| self.touches_next_level(v, label))
                    .count()
            })
            .collect();
        let total = members.len() as f64;
        let balanced = |k: usize| {
            let below = levels.start[k + 1] - cut_size[k];
            let above = members.len() - levels.start[k + 1];
            below.min(above) as f64 >= BALANCE * total
        };
        let chosen = (1..depth - 1)
            .filter(|&k| balanced(k))
            .min_by_key(|&k| (cut_size[k], k))
            .unwrap_or_else(|| {
                // No level balances: the one holding the median node.
                let half = members.len() / 2;
                (1..depth - 1)
                    .find(|&k| levels.start[k + 1] > half)
                    .unwrap_or(depth - 2)
            });
        let mut cut = Vec::with_capacity(cut_size[chosen]);
        let mut below = Vec::with_capacity(levels.start[chosen + 1]);
        for &v in &levels.nodes[levels.start[chosen]..levels.start[chosen + 1]] {
            if self.touches_next_level(v, label) {
                cut.push(v);
            } else {
                below.push(v);
            }
        }
        below.extend_from_slice(&levels.nodes[..levels.start[chosen]]);
        let above = levels.nodes[levels.start[chosen + 1]..].to_vec();
        for &v in &cut {
            self.label[v as usize] = ORDERED;
        }
        let below_label = self.relabel(&below);
        drop(levels);
        self.record_halves(below.len(), above.len());
        self.dissect(below, below_label);
        self.dissect(above, label);
        self.order.extend_from_slice(&cut);
    }

    /// The first split is the outermost: it is made before any other.
    fn record_halves(&mut self, first: usize, second: usize) {
        if self.halves.is_none() {
            self.halves = Some([first, second]);
        }
    }

    /// Whether `v` (of the last search) has a neighbour one level further.
    fn touches_next_level(&self, v: u32, label: u32) -> bool {
        let next = self.level[v as usize] + 1;
        self.neighbours(v).iter().any(|&w| {
            self.label[w as usize] == label
                && self.seen[w as usize] == self.stamp
                && self.level[w as usize] == next
        })
    }

    /// A new label for `nodes`.
    fn relabel(&mut self, nodes: &[u32]) -> u32 {
        let label = self.next_label;
        self.next_label += 1;
        for &v in nodes {
            self.label[v as usize] = label;
        }
        label
    }

    /// Breadth first from `root` over the nodes labelled `label`.
    fn search(&mut self, root: u32, label: u32) -> Levels {
        self.stamp += 1;
        let stamp = self.stamp;
        let mut nodes = vec![root];
        let mut start = vec![0, 1];
        self.seen[root as usize] = stamp;
        self.level[root as usize] = 0;
        let mut depth = 0;
        loop {
            let (from, to) = (start[depth], start[depth + 1]);
            for k in from..to {
                let v = nodes[k];
                let range = self.start[v as usize] as usize..self.start[v as usize + 1] as usize;
                for &w in &self.neighbours[range] {
                    let w_index = w as usize;
                    if self.label[w_index] == label && self.seen[w_index] != stamp {
                        self.seen[w_index] = stamp;
                        self.level[w_index] = depth as u32 + 1;
                        nodes.push(w);
                    }
                }
            }
            if nodes.len() == to {
                return Levels { nodes, start };
            }
            start.push(nodes.len());
            depth += 1;
        }
    }

    /// Orders a part by faer's approximate minimum degree on its own graph.
    fn approximate_minimum_degree(&mut self, members: &[u32], label: u32) {
        for (i, &v) in members.iter().enumerate() {
            self.level[v as usize] = i as u32;
        }
        let mut links = Vec::new();
        for (i, &v) in members.iter().enumerate() {
            for &w in self.neighbours(v) {
                let j = self.level[w as usize] as usize;
                if self.label[w as usize] == label && j < i {
                    links.push((i as u32, j as u32));
                }
            }
        }
        let slot = minimum_degree_slots(members.len(), &links);
        let mut local = vec![0u32; members.len()];
        for (i, &place) in slot.iter().enumerate() {
            local[place as usize] = members[i];
        }
        self.order.extend_from_slice(&local);
        for &v in members {
            self.label[v as usize] = ORDERED;
        }
    }

    /// Orders a small part greedily by minimum degree within the part
    /// (exact elimination on a dense local graph: the part is small).
    fn minimum_degree(&mut self, members: &[u32], label: u32) {
        let n = members.len();
        if n > SMALL {
            self.approximate_minimum_degree(members, label);
            return;
        }
        // The search levels are free between searches: local indices.
        for (i, &v) in members.iter().enumerate() {
            self.level[v as usize] = i as u32;
        }
        let mut adjacent = vec![false; n * n];
        let mut degree = vec![0usize; n];
        for (i, &v) in members.iter().enumerate() {
            for &w in self.neighbours(v) {
                let j = self.level[w as usize] as usize;
                if self.label[w as usize] == label && j != i && !adjacent[i * n + j] {
                    adjacent[i * n + j] = true;
                    degree[i] += 1;
                }
            }
        }
        let mut eliminated = vec![false; n];
        let mut clique = Vec::with_capacity(n);
        for _ in 0..n {
            let pivot = (0..n)
                .filter(|&i| !eliminated[i])
                .min_by_key(|&i| degree[i])
                .expect("a node left");
            eliminated[pivot] = true;
            clique.clear();
            clique.extend((0..n).filter(|&j| !eliminated[j] && adjacent[pivot * n + j]));
            for &a in &clique {
                degree[a] -= 1;
                for &b in &clique {
                    if a != b && !adjacent[a * n + b] {
                        adjacent[a * n + b] = true;
                        degree[a] += 1;
                    }
                }
            }
            self.order.push(members[pivot]);
        }
        for &v in members {
            self.label[v as usize] = ORDERED;
        }
    }
}
