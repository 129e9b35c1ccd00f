//! The tests of [`super`]: the vertex solve's solutions, its halves, single
//! precision, fused steps and supernodes.

use super::*;
use crate::geometry::vector::{add, norm, sub};
use crate::solve::dissection::nested_dissection;
use crate::test_meshes::sphere;

#[test]
fn consistent_edge_vectors_give_back_the_shape_for_any_weights() {
    for (rings, segments) in [(40, 60), (120, 160)] {
        let (c, x) = sphere(rings, segments, 0.1);
        let d: Vec<Vec3> = (0..c.edge_count())
            .map(|e| {
                let (u, v) = c.edge_vertices(EdgeId::new(e));
                sub(x[v.index()], x[u.index()])
            })
            .collect();
        let weights = (0..c.edge_count()).map(|e| 0.5 + (e % 7) as f64).collect();
        for solve in [
            VertexSolve::new(&c, None),
            VertexSolve::new(&c, Some(weights)),
        ] {
            let mut scratch = solve.scratch();
            let mut out = vec![[0.0; 3]; x.len()];
            solve.solve(&d, &mut scratch, &mut out);
            let worst = x
                .iter()
                .zip(&out)
                .map(|(p, q)| crate::geometry::vector::norm(sub(sub(*p, x[0]), *q)))
                .fold(0.0, f64::max);
            assert!(worst < 1e-11, "largest position error {worst:e}");
        }
    }
}

/// Inconsistent edge vectors of the shape `x`: a least-squares solution,
/// not the shape.
fn inconsistent_edge_vectors(c: &Connectivity, x: &[Vec3]) -> Vec<Vec3> {
    (0..c.edge_count())
        .map(|e| {
            let (u, v) = c.edge_vertices(EdgeId::new(e));
            let wobble = 0.01 * ((e % 13) as f64 - 6.0);
            add(
                sub(x[v.index()], x[u.index()]),
                [wobble, -wobble, 0.5 * wobble],
            )
        })
        .collect()
}

/// The vertex graph of `c` ordered by nested dissection (which has halves).
fn dissected_vertices(c: &Connectivity) -> GraphOrdering {
    let ordering = GraphOrdering::vertices(c);
    GraphOrdering::in_order(c.vertex_count(), ordering.ends, nested_dissection)
}

#[test]
fn the_halves_give_the_one_pass_solution() {
    let (c, x) = sphere(120, 160, 0.1);
    let d = inconsistent_edge_vectors(&c, &x);
    let dissected = || dissected_vertices(&c);
    let halved = VertexSolve::on_graph(dissected(), None);
    let mut whole = VertexSolve::on_graph(dissected(), None);
    whole.halves = None;
    let solutions = [&halved, &whole].map(|solve| {
        let mut out = vec![[0.0; 3]; x.len()];
        solve.solve(&d, &mut solve.scratch(), &mut out);
        out
    });
    let worst = solutions[0]
        .iter()
        .zip(&solutions[1])
        .map(|(p, q)| crate::geometry::vector::norm(sub(*p, *q)))
        .fold(0.0, f64::max);
    assert!(halved.halves.is_some());
    assert!(worst < 1e-12, "largest difference {worst:e}");
}

#[test]
fn the_single_precision_factor_gives_the_solution_to_its_precision() {
    let (c, x) = sphere(120, 160, 0.1);
    let d = inconsistent_edge_vectors(&c, &x);
    let weights: Vec<f64> = (0..c.edge_count()).map(|e| 0.5 + (e % 7) as f64).collect();
    let dissected = || dissected_vertices(&c);
    let double = VertexSolve::factored(dissected(), Some(weights.clone()), false);
    let single = VertexSolve::factored(dissected(), Some(weights.clone()), true);
    let mut single_whole = VertexSolve::factored(dissected(), Some(weights), true);
    single_whole.halves = None;
    assert!(single.halves.is_some());
    let [exact, halved, whole] = [&double, &single, &single_whole].map(|solve| {
        let mut out = vec![[0.0; 3]; x.len()];
        solve.solve(&d, &mut solve.scratch(), &mut out);
        out
    });
    let size = exact
        .iter()
        .map(|p| crate::geometry::vector::norm(*p))
        .fold(0.0, f64::max);
    for approximate in [&halved, &whole] {
        let worst = exact
            .iter()
            .zip(approximate)
            .map(|(p, q)| crate::geometry::vector::norm(sub(*p, *q)))
            .fold(0.0, f64::max);
        assert!(
            worst < 1e-5 * size,
            "largest difference {worst:e} of {size}"
        );
        assert!(
            worst > 0.0,
            "a single-precision factor changes the solution"
        );
    }
}

/// A fused solve's exact columns are the solve's to the bit (on a
/// factor with halves) and its step's the solution of the node system.
#[test]
fn a_fused_solve_gives_both_solutions() {
    let (c, x) = sphere(120, 160, 0.1);
    let d = inconsistent_edge_vectors(&c, &x);
    let weights: Vec<f64> = (0..c.edge_count()).map(|e| 0.5 + (e % 7) as f64).collect();
    let fused = TEST_FUSED_STEP_NODES.with(|nodes| {
        nodes.set(Some(0));
        let solve = VertexSolve::on_graph(dissected_vertices(&c), Some(weights)).with_steps();
        nodes.set(None);
        solve
    });
    assert!(fused.fuses_steps() && fused.halves.is_some());
    // A right-hand side summing to zero.
    let mut rhs: Vec<Vec3> = x.iter().map(|p| [p[1], p[2] * p[0], 1.0 - p[2]]).collect();
    let mean = scale(
        rhs.iter().fold([0.0; 3], |s, b| add(s, *b)),
        1.0 / rhs.len() as f64,
    );
    rhs.iter_mut().for_each(|b| *b = sub(*b, mean));
    let mut scratch = fused.scratch();
    let zero = vec![[0.0; 3]; x.len()];
    let (mut out, mut step, mut alone, mut step_alone) =
        (zero.clone(), zero.clone(), zero.clone(), zero);
    fused.solve_with_step(&d, &rhs, &mut scratch, &mut out, &mut step);
    fused.solve(&d, &mut scratch, &mut alone);
    fused.solve_nodes_step(&rhs, &mut scratch, &mut step_alone);
    assert_eq!(out, alone);
    let size = step_alone.iter().map(|p| norm(*p)).fold(0.0, f64::max);
    let worst = step
        .iter()
        .zip(&step_alone)
        .map(|(p, q)| norm(sub(*p, *q)))
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-12 * size,
        "largest difference {worst:e} of {size}"
    );
}

/// The solutions of `solve` for the edge vectors `d` and, where it fuses
/// steps, with the step's right-hand side `rhs`.
fn solutions(solve: &VertexSolve, d: &[Vec3], rhs: &[Vec3]) -> [Vec<Vec3>; 3] {
    let zero = vec![[0.0; 3]; rhs.len()];
    let (mut out, mut fused_out, mut step) = (zero.clone(), zero.clone(), zero);
    let mut scratch = solve.scratch();
    solve.solve(d, &mut scratch, &mut out);
    if solve.fuses_steps() {
        solve.solve_with_step(d, rhs, &mut scratch, &mut fused_out, &mut step);
    } else {
        solve.solve_nodes_step(rhs, &mut scratch, &mut step);
        fused_out.clone_from(&out);
    }
    [out, fused_out, step]
}

/// The largest distance between `a` and `b` relative to `a`'s largest norm.
fn relative_difference(a: &[Vec3], b: &[Vec3]) -> f64 {
    let size = a.iter().map(|p| norm(*p)).fold(0.0, f64::max);
    let worst = a
        .iter()
        .zip(b)
        .map(|(p, q)| norm(sub(*p, *q)))
        .fold(0.0, f64::max);
    worst / size
}

/// The supernodal factor's substitutions give the plain factor's solutions
/// to rounding: double and single precision, with and without halves,
/// fused steps too; and the gate on the mesh's vertices chooses them.
#[test]
fn the_supernodal_solve_gives_the_plain_solution() {
    let (c, x) = sphere(120, 160, 0.1);
    let d = inconsistent_edge_vectors(&c, &x);
    let weights: Vec<f64> = (0..c.edge_count()).map(|e| 0.5 + (e % 7) as f64).collect();
    let mut rhs: Vec<Vec3> = x.iter().map(|p| [p[1], p[2] * p[0], 1.0 - p[2]]).collect();
    let mean = scale(
        rhs.iter().fold([0.0; 3], |s, b| add(s, *b)),
        1.0 / rhs.len() as f64,
    );
    rhs.iter_mut().for_each(|b| *b = sub(*b, mean));
    let ordering = |supernodal: bool| GraphOrdering {
        supernodal,
        ..dissected_vertices(&c)
    };
    let build = |supernodal: bool, single: bool, halves: bool| {
        let mut solve = TEST_FUSED_STEP_NODES.with(|nodes| {
            nodes.set(Some(0));
            let solve = VertexSolve::factored(ordering(supernodal), Some(weights.clone()), single);
            let solve = solve.with_steps();
            nodes.set(None);
            solve
        });
        assert!(solve.halves.is_some());
        if !halves {
            solve.halves = None;
        }
        solve
    };
    for single in [false, true] {
        for halves in [true, false] {
            let plain = build(false, single, halves);
            let supernodal = build(true, single, halves);
            let fill = match &supernodal.factor {
                StoredFactor::SupernodalDouble(factor) => factor.fill(),
                StoredFactor::SupernodalSingle(factor) => factor.fill(),
                _ => unreachable!("the supernodal layout was asked for"),
            };
            // Supernodes of many columns, and few explicit zeros.
            assert!(fill.supernodes < x.len() / 2, "{fill:?}");
            assert!(fill.zeros * 10 < fill.values, "{fill:?}");
            assert_eq!(plain.fuses_steps(), !single);
            let expected = solutions(&plain, &d, &rhs);
            let got = solutions(&supernodal, &d, &rhs);
            let bound = if single { 1e-5 } else { 1e-12 };
            for (a, b) in expected.iter().zip(&got) {
                let difference = relative_difference(a, b);
                assert!(
                    difference < bound,
                    "single {single}, halves {halves}: relative difference {difference:e}"
                );
            }
        }
    }
    let gated = |vertices: usize| {
        TEST_SUPERNODAL_VERTICES.with(|gate| {
            gate.set(Some(vertices));
            let solve = VertexSolve::new(&c, None);
            gate.set(None);
            matches!(solve.factor, StoredFactor::SupernodalDouble(_))
        })
    };
    assert!(gated(c.vertex_count() - 1) && !gated(c.vertex_count()));
}
