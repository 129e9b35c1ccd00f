//! The spanning tree along which `intrinsic` carries its face frames
//! (docs/design.md §4.7, step 2): the tree itself, its steps from the root,
//! and their split into runs that two cores take at once.

use super::pieces::PIECE;
use crate::mesh::{Connectivity, FaceId, HalfedgeId};
use std::collections::VecDeque;

/// Dihedral changes closer than this (radians) count as equal for the tree.
pub(super) const TIE: f64 = 1e-9;

/// One step of the frame propagation: `child` from `parent` across `edge`.
#[derive(Debug, Clone, Copy)]
pub(super) struct TreeStep {
    pub(super) parent: u32,
    pub(super) child: u32,
    /// The shared edge's half-edge in the parent and its twin in the child.
    pub(super) halfedge_parent: u32,
    pub(super) halfedge_child: u32,
    pub(super) edge: u32,
}

/// The steps one array per field, as the frame evaluation reads them (eight
/// steps' fields are five plain loads).
pub(super) struct StepColumns {
    pub(super) parent: Vec<u32>,
    pub(super) child: Vec<u32>,
    pub(super) halfedge_parent: Vec<u32>,
    pub(super) halfedge_child: Vec<u32>,
    pub(super) edge: Vec<u32>,
}

impl StepColumns {
    pub(super) fn of(steps: &[TreeStep]) -> StepColumns {
        let field = |of: fn(&TreeStep) -> u32| steps.iter().map(of).collect();
        StepColumns {
            parent: field(|s| s.parent),
            child: field(|s| s.child),
            halfedge_parent: field(|s| s.halfedge_parent),
            halfedge_child: field(|s| s.halfedge_child),
            edge: field(|s| s.edge),
        }
    }

    pub(super) fn len(&self) -> usize {
        self.edge.len()
    }
}

/// Where the plan's tree steps split into runs: `..path_end` the path from
/// the root to the face whose subtree holds about half the faces, then up to
/// `inside_end` the rest of that subtree, then everything else. After the
/// path, the two other runs read only their own frames and the path's, so
/// they run at once; every face's frame is computed as in one breadth-first
/// run, to the bit. A small mesh has one run (`path_end == inside_end`, all
/// steps).
#[derive(Debug, Clone, Copy)]
pub(super) struct StepRuns {
    pub(super) path_end: usize,
    pub(super) inside_end: usize,
}

/// The breadth-first `steps` reordered into [`StepRuns`].
fn in_two_runs(steps: Vec<TreeStep>, face_count: usize) -> (Vec<TreeStep>, StepRuns) {
    if steps.len() < 4 * PIECE {
        let all = steps.len();
        let runs = StepRuns {
            path_end: all,
            inside_end: all,
        };
        return (steps, runs);
    }
    let mut size = vec![1u32; face_count];
    let mut step_to = vec![u32::MAX; face_count];
    for (k, step) in steps.iter().enumerate().rev() {
        size[step.parent as usize] += size[step.child as usize];
        step_to[step.child as usize] = k as u32;
    }
    let total = (steps.len() + 1) as i64;
    let middle = steps
        .iter()
        .map(|step| step.child)
        .min_by_key(|&f| (2 * size[f as usize] as i64 - total).abs())
        .expect("a tree of many steps");
    let mut on_path = vec![false; steps.len()];
    let mut face = middle;
    while step_to[face as usize] != u32::MAX {
        let k = step_to[face as usize] as usize;
        on_path[k] = true;
        face = steps[k].parent;
    }
    let mut inside = vec![false; face_count];
    inside[middle as usize] = true;
    for step in &steps {
        if inside[step.parent as usize] {
            inside[step.child as usize] = true;
        }
    }
    let run = |k: usize, step: &TreeStep| {
        if on_path[k] {
            0
        } else if inside[step.child as usize] {
            1
        } else {
            2
        }
    };
    let mut ordered = Vec::with_capacity(steps.len());
    let mut ends = [0; 3];
    for (which, end) in ends.iter_mut().enumerate() {
        ordered.extend(
            steps
                .iter()
                .enumerate()
                .filter(|&(k, step)| run(k, step) == which)
                .map(|(_, step)| *step),
        );
        *end = ordered.len();
    }
    let runs = StepRuns {
        path_end: ends[0],
        inside_end: ends[1],
    };
    (ordered, runs)
}

/// Where each level of `steps` (in [`StepRuns`]) ends: a level is a stretch
/// of one run whose children are all at one depth from the root, so that
/// its steps read only frames of earlier levels and can run at once. Every
/// run's end is a level's end.
pub(super) fn level_ends(steps: &[TreeStep], runs: StepRuns, face_count: usize) -> Vec<u32> {
    let mut depth = vec![0u32; face_count];
    let mut ends = Vec::new();
    for (k, step) in steps.iter().enumerate() {
        depth[step.child as usize] = depth[step.parent as usize] + 1;
        let run_starts = k == runs.path_end || k == runs.inside_end;
        if k > 0 && (run_starts || depth[step.child as usize] != depth[steps[k - 1].child as usize])
        {
            ends.push(k as u32);
        }
    }
    if !steps.is_empty() {
        ends.push(steps.len() as u32);
    }
    ends
}

/// The plan's spanning tree as a frame reads it: its steps from the root in
/// runs and levels, and the edges off it (the only ones with a residual
/// after the frames are carried).
pub(super) struct FrameTree {
    pub(super) steps: StepColumns,
    pub(super) runs: StepRuns,
    pub(super) level_ends: Vec<u32>,
    pub(super) off_tree: Vec<u32>,
}

impl FrameTree {
    /// The tree of [`spanning_tree`] from the face `root`, each edge between
    /// the faces `face[e]` and `twin_face[e]` (those of its half-edge and
    /// twin).
    pub(super) fn new(
        c: &Connectivity,
        (face, twin_face): (&[u32], &[u32]),
        variation: &[f64],
        collapsed: &[bool],
        root: u32,
    ) -> FrameTree {
        let tree = spanning_tree(c.face_count(), (face, twin_face), variation, collapsed);
        let (steps, runs) = in_two_runs(tree_steps(c, &tree, root), c.face_count());
        FrameTree {
            level_ends: level_ends(&steps, runs, c.face_count()),
            steps: StepColumns::of(&steps),
            runs,
            off_tree: (0..tree.len() as u32)
                .filter(|&e| !tree[e as usize])
                .collect(),
        }
    }
}

/// Kruskal's minimum spanning tree of the face graph (`face_count` faces,
/// edge e between `face[e]` and `twin_face[e]`), collapsed edges last,
/// edge cost the dihedral angle's total |change| over the keys (`variation`;
/// a pair's |B − A|) in steps of [`TIE`] (ties by edge index). Costs equal up to rounding — every edge of a rigid part has a
/// change of ~1e-16, which a rotated copy of the input rounds differently —
/// must tie, or the tree, and with it the in-between, would turn with noise.
fn spanning_tree(
    face_count: usize,
    (face, twin_face): (&[u32], &[u32]),
    variation: &[f64],
    collapsed: &[bool],
) -> Vec<bool> {
    // Each edge's key (collapsed, cost, edge) packed once into one integer,
    // in that order of significance, rather than recomputed in every
    // comparison (a third of the tree's time at 1.31 M faces). The keys are
    // distinct (they end with the edge): any sort gives one order.
    let mut order: Vec<u128> = variation
        .iter()
        .zip(collapsed)
        .enumerate()
        .map(|(e, (&change, &gone))| {
            let cost = (change / TIE).round() as u64;
            (u128::from(gone) << 127) | (u128::from(cost) << 32) | e as u128
        })
        .collect();
    order.sort_unstable();
    let mut parent: Vec<u32> = (0..face_count as u32).collect();
    fn root(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            let up = parent[parent[x as usize] as usize];
            parent[x as usize] = up;
            x = up;
        }
        x
    }
    let mut tree = vec![false; variation.len()];
    for key in order {
        let e = key as u32 as usize;
        let (ra, rb) = (root(&mut parent, face[e]), root(&mut parent, twin_face[e]));
        if ra != rb {
            parent[ra as usize] = rb;
            tree[e] = true;
        }
    }
    tree
}

/// The tree's edges breadth first from `root`, each as a step from the face
/// already reached to the new one.
fn tree_steps(c: &Connectivity, tree: &[bool], root: u32) -> Vec<TreeStep> {
    let mut reached = vec![false; c.face_count()];
    let mut queue = VecDeque::from([root]);
    reached[root as usize] = true;
    let mut steps = Vec::with_capacity(c.face_count().saturating_sub(1));
    while let Some(b) = queue.pop_front() {
        for h in c.face_range(FaceId(b)) {
            let h = HalfedgeId::new(h);
            let g = c.twin(h);
            let a = c.face(g).0;
            if tree[c.edge(h).index()] && !reached[a as usize] {
                reached[a as usize] = true;
                queue.push_back(a);
                steps.push(TreeStep {
                    parent: b,
                    child: a,
                    halfedge_parent: h.0,
                    halfedge_child: g.0,
                    edge: c.edge(h).0,
                });
            }
        }
    }
    steps
}
