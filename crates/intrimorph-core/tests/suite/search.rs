//! The exact correspondence search against brute force: on small solids (a
//! cube, an octahedron, a prism) every vertex permutation is tried, those
//! that carry each face onto a face with the same cyclic order are the
//! orientation-preserving isomorphisms, and the search must find exactly
//! these and rank them by the work of each.

use crate::common::*;
use intrimorph_core::correspondence::search::{
    isomorphisms, search, work, SearchError, ShapeMetric, Stiffness,
};
use intrimorph_core::{Connectivity, FaceId, HalfedgeId, Mesh, Vec3};
use proptest::prelude::*;
use std::collections::{BTreeSet, HashMap};

fn permutations(n: usize) -> Vec<Vec<u32>> {
    fn extend(prefix: &mut Vec<u32>, left: &mut Vec<u32>, out: &mut Vec<Vec<u32>>) {
        if left.is_empty() {
            out.push(prefix.clone());
        }
        for k in 0..left.len() {
            let v = left.remove(k);
            prefix.push(v);
            extend(prefix, left, out);
            prefix.pop();
            left.insert(k, v);
        }
    }
    let mut out = Vec::new();
    extend(&mut Vec::new(), &mut (0..n as u32).collect(), &mut out);
    out
}

/// Each face as its vertex cycle started at its smallest vertex.
fn cycles(c: &Connectivity, relabel: impl Fn(u32) -> u32) -> BTreeSet<Vec<u32>> {
    (0..c.face_count())
        .map(|f| {
            let v: Vec<u32> = c
                .face_vertices(FaceId::new(f))
                .iter()
                .map(|&v| relabel(v))
                .collect();
            let start = (0..v.len())
                .min_by_key(|&k| v[k])
                .expect("a face has corners");
            (0..v.len()).map(|k| v[(start + k) % v.len()]).collect()
        })
        .collect()
}

/// Every orientation-preserving isomorphism from A to B as a half-edge map,
/// by trying every vertex permutation.
fn brute_force(a: &Connectivity, b: &Connectivity) -> BTreeSet<Vec<u32>> {
    let target = cycles(b, |v| v);
    let halfedge_of: HashMap<(u32, u32), u32> = (0..b.halfedge_count())
        .map(|g| {
            let g = HalfedgeId::new(g);
            ((b.origin(g).0, b.target(g).0), g.0)
        })
        .collect();
    permutations(a.vertex_count())
        .into_iter()
        .filter(|p| cycles(a, |v| p[v as usize]) == target)
        .map(|p| {
            (0..a.halfedge_count())
                .map(|h| {
                    let h = HalfedgeId::new(h);
                    let ends = (p[a.origin(h).index()], p[a.target(h).index()]);
                    halfedge_of[&ends]
                })
                .collect()
        })
        .collect()
}

fn found(a: &Connectivity, b: &Connectivity) -> (Vec<Vec<u32>>, usize) {
    let mut maps = Vec::new();
    let tried = isomorphisms(a, b, |map| maps.push(map.to_vec())).expect("equivalent meshes");
    (maps, tried)
}

/// `mesh` with its vertices renumbered (`order[i]` is vertex i's new
/// number), its faces listed in another order and each started at another
/// corner, moved by `motion`: the same solid under other labels.
fn relabelled(mesh: &Mesh, order: &[u32], motion: &RigidMotion, turn: usize) -> Mesh {
    let c = mesh.connectivity();
    let mut positions = vec![[0.0; 3]; mesh.vertex_count()];
    for (v, &p) in mesh.positions().iter().enumerate() {
        positions[order[v] as usize] = motion.apply(p);
    }
    let mut faces: Vec<Vec<i64>> = (0..c.face_count())
        .map(|f| {
            let v = c.face_vertices(FaceId::new(f));
            (0..v.len())
                .map(|k| order[v[(k + turn + f) % v.len()] as usize] as i64)
                .collect()
        })
        .collect();
    let shift = turn % faces.len();
    faces.rotate_left(shift);
    let borrowed: Vec<&[i64]> = faces.iter().map(|f| f.as_slice()).collect();
    build(positions, &borrowed)
}

fn solids() -> Vec<(&'static str, Mesh, usize)> {
    // (name, solid, its orientation-preserving symmetries)
    vec![
        ("cube", cube(), 24),
        ("octahedron", octahedron(), 24),
        ("prism", prism(), 6),
    ]
}

#[test]
fn the_isomorphisms_of_a_solid_onto_itself_are_its_rotations() {
    for (name, mesh, rotations) in solids() {
        let c = mesh.connectivity();
        let (maps, _) = found(c, c);
        let distinct: BTreeSet<Vec<u32>> = maps.iter().cloned().collect();
        assert_eq!(distinct.len(), maps.len(), "{name}: each isomorphism once");
        assert_eq!(distinct, brute_force(c, c), "{name}");
        assert_eq!(maps.len(), rotations, "{name}");
    }
}

#[test]
fn solids_of_different_structure_are_not_equivalent() {
    // Different counts of vertices, edges or faces.
    let (cube, prism, octahedron) = (cube(), prism(), octahedron());
    for (a, b) in [(&cube, &prism), (&prism, &octahedron), (&octahedron, &cube)] {
        let result = isomorphisms(a.connectivity(), b.connectivity(), |_| {
            panic!("no isomorphism exists")
        });
        assert!(
            matches!(result, Err(SearchError::NotEquivalent { .. })),
            "{result:?}"
        );
    }
    // Mirrored, the prism's orientation is reversed; its faces listed the
    // other way round are still its own rotations, not a reflection.
    let mirrored = prism.connectivity().reversed();
    let (maps, _) = found(prism.connectivity(), &mirrored);
    assert_eq!(
        maps.into_iter().collect::<BTreeSet<_>>(),
        brute_force(prism.connectivity(), &mirrored)
    );
}

fn jitter() -> impl Strategy<Value = Vec<Vec3>> {
    prop::collection::vec(prop::array::uniform3(-0.2f64..0.2), 6)
}

fn motion() -> impl Strategy<Value = RigidMotion> {
    (
        prop::array::uniform4(0.1f64..1.0),
        prop::array::uniform3(-3.0f64..3.0),
    )
        .prop_map(|(q, d)| RigidMotion::from_quaternion(q, d))
}

proptest! {
    #![proptest_config(seeded(16))]

    /// On relabelled copies the search finds every isomorphism, ranks them
    /// by the brute force's work, and for a shape with no symmetry left
    /// (a jittered octahedron) recovers the relabelling with no work.
    #[test]
    fn the_search_finds_and_ranks_what_the_brute_force_finds(
        which in 0usize..3,
        order in Just((0u32..8).collect::<Vec<_>>()).prop_shuffle(),
        jitter in jitter(),
        motion in motion(),
        turn in 0usize..4,
        edi in any::<bool>(),
        stretch in 0.0f64..1.0,
    ) {
        let (name, solid, _) = solids().swap_remove(which);
        let n = solid.vertex_count();
        let order: Vec<u32> = order.into_iter().filter(|&v| (v as usize) < n).collect();
        let a = if name == "octahedron" {
            let positions = solid
                .positions()
                .iter()
                .zip(&jitter)
                .map(|(p, d)| [p[0] + d[0], p[1] + d[1], p[2] + d[2]])
                .collect();
            Mesh::with_connectivity(solid.connectivity().clone(), positions).expect("a valid octahedron")
        } else {
            solid
        };
        let b = relabelled(&a, &order, &motion, turn);
        let metric = if edi { ShapeMetric::Edi } else { ShapeMetric::Egi };
        let stiffness = Stiffness { stretch, ..Stiffness::default() };

        let expected = brute_force(a.connectivity(), b.connectivity());
        let (maps, _) = found(a.connectivity(), b.connectivity());
        prop_assert_eq!(maps.iter().cloned().collect::<BTreeSet<_>>(), expected.clone(), "{}", name);

        let k = 5;
        let result = search(&a, &b, metric, stiffness, k).expect("equivalent meshes");
        prop_assert_eq!(result.isomorphisms, expected.len());
        let mut works: Vec<f64> = expected.iter().map(|m| work(&a, &b, m, metric, stiffness)).collect();
        works.sort_by(f64::total_cmp);
        prop_assert_eq!(result.best.len(), k.min(works.len()));
        for (m, w) in result.best.iter().zip(&works) {
            prop_assert!((m.work - w).abs() <= 1e-12 * w.max(1.0), "{}: {} against {}", name, m.work, w);
            prop_assert_eq!(m.work, work(&a, &b, &m.halfedge_map, metric, stiffness));
            prop_assert!(expected.contains(&m.halfedge_map));
        }
        prop_assert!(result.best[0].work <= 1e-9, "{}: the relabelling costs {}", name, result.best[0].work);
        if name == "octahedron" {
            prop_assert_eq!(&result.best[0].vertex_map, &order);
            prop_assert!(result.best[1].work > 1e-6);
        }
    }
}
