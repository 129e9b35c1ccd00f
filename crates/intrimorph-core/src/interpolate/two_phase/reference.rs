//! The two-phase method in plain scalar code, written the way the thesis
//! states it: the spec of the plan in this folder and its test oracle. One
//! element at a time in the breadth-first order (thesis §6.4), every
//! parameter lerped where it is used, every rotation written as
//! `R_axis(angle) v`; no lanes, no blocks, no rings, no slots.
//!
//! It shares with the plan only what is a choice and not an equation: the
//! start half-edge, the breadth-first order with each element's pairs or
//! links, the intrinsic parameters, the frame motion K(t) and the centroid
//! placement. The plan computes the same quantities in another arithmetic
//! order (its cosines and sines from [`crate::geometry::trig`], rotations
//! expanded on orthonormal frames, reciprocal square roots, fused
//! multiply-adds in lanes), so the two agree to rounding, carried along the
//! propagation, not to the bit; the tests below say how far.

use super::super::keyframes::KeyPositions;
use super::super::propagation::Propagation;
use super::super::{LerpedCentroid, MorphPair};
use super::kernels::COPLANAR;
use super::layout::{
    frame_face_links, frame_vertex_links, propagation, start_halfedge, thesis_face_pairs,
    thesis_vertex_pairs, Elements,
};
use super::TwoPhaseForm;
use crate::geometry::rotation::{rotate, FrameMotion, Matrix3};
use crate::geometry::vector::{add, cross, dot, normalize, scale, sub, Vec3};
use crate::mesh::{Connectivity, HalfedgeId, Mesh};
use crate::parameters::{KeyParameters, MorphSequence, PairParameters};
use std::f64::consts::PI;
use std::ops::Range;

/// The in-between at t by the thesis's equations: its vertices (placed at
/// the lerped centroid, the inputs themselves at t = 0 and 1) and the unit
/// normal of each face, both by element id.
pub(super) fn evaluate(pair: &MorphPair, form: TwoPhaseForm, t: f64) -> (Vec<Vec3>, Vec<Vec3>) {
    let c = &**pair.connectivity();
    let p = PairParameters::new(&pair.a, &pair.b);
    let sequence = MorphSequence::of_pair(pair);
    let start = start_halfedge(c, &sequence, &KeyParameters::of(&sequence));
    // The first frame F = {N0, e01, N0 × e01} moves by K(t), K(1) F^A = F^B.
    let frame = |mesh: &Mesh| -> Matrix3 {
        let n = mesh.face_normals()[c.face(start).index()];
        let e = mesh.outface_normals()[start.index()];
        [n, e, cross(n, e)]
    };
    let motion = FrameMotion::between(&frame(&pair.a), &frame(&pair.b));
    let first: Matrix3 = frame(&pair.a).map(|axis| motion.apply(t, axis));
    let at = Lerped { p: &p, t };
    let mut positions = match form {
        TwoPhaseForm::Thesis => thesis(c, &at, start, first),
        TwoPhaseForm::Frames => frames(c, &at, start, first),
    };
    let normals = positions.split_off(c.vertex_count());
    if !KeyPositions::new(&sequence).copy_key(t, &mut positions) {
        LerpedCentroid::new(pair).place(t, &mut positions);
    }
    (positions, normals)
}

/// Every parameter at t: `(1 − t) x^A + t x^B` (Eqs. 5.5, 5.6, 6.3, 6.4),
/// written `x^A + t (x^B − x^A)`; a dihedral angle along its wrapped change.
struct Lerped<'a> {
    p: &'a PairParameters,
    t: f64,
}

impl Lerped<'_> {
    fn dihedral(&self, edge: u32) -> f64 {
        let e = edge as usize;
        self.p.a.dihedral_angle[e] + self.t * self.p.dihedral_change()[e]
    }
    fn length(&self, edge: u32) -> f64 {
        let (a, b) = (
            self.p.a.edge_length[edge as usize],
            self.p.b.edge_length[edge as usize],
        );
        a + self.t * (b - a)
    }
    fn interior(&self, halfedge: u32) -> f64 {
        let h = halfedge as usize;
        let (a, b) = (self.p.a.interior_angle[h], self.p.b.interior_angle[h]);
        a + self.t * (b - a)
    }
    fn turning(&self, halfedge: u32) -> f64 {
        let h = halfedge as usize;
        let (a, b) = (self.p.a.turning_angle[h], self.p.b.turning_angle[h]);
        a + self.t * (b - a)
    }
}

/// The pairs or links of element `k` of a breadth-first order.
fn steps_of<P>(propagation: &Propagation<P>, k: usize) -> &[P] {
    let range: Range<usize> = propagation.offsets[k] as usize..propagation.offsets[k + 1] as usize;
    &propagation.pairs[range]
}

/// The thesis form: positions, then normals (one vector).
fn thesis(c: &Connectivity, at: &Lerped, start: HalfedgeId, first: Matrix3) -> Vec<Vec3> {
    let [n0, e01, _] = first;
    let tangent01 = cross(n0, e01);
    let (f0, f1) = (c.face(start).0, c.face(c.twin(start)).0);
    let mut normal = vec![[0.0; 3]; c.face_count()];
    normal[f0 as usize] = n0;
    // N1 is N0 turned about N0 × e01 by the dihedral angle (§5.2.1).
    normal[f1 as usize] = rotate(tangent01, at.dihedral(c.edge(start).0), n0);
    // For the coplanar guard: the tangent each face was reached through and
    // its half-edge there.
    let mut reference = vec![([0.0; 3], 0u32); c.face_count()];
    reference[f0 as usize] = (tangent01, start.0);
    reference[f1 as usize] = (scale(tangent01, -1.0), c.twin(start).0);
    let faces = propagation(c, Elements::Faces, &[f0, f1], |a, done, out| {
        thesis_face_pairs(c, a, done, out)
    });
    for (k, &a) in faces.order.iter().enumerate() {
        let (mut weighted, mut plain) = ([0.0; 3], [0.0; 3]);
        for (j, pair) in steps_of(&faces, k).iter().enumerate() {
            let (nb, nc) = (normal[pair.b as usize], normal[pair.c as usize]);
            let (l_ba, l_bc) = (at.dihedral(pair.edge_ba), at.dihedral(pair.edge_bc));
            // Eq. 5.2 on the edge b–c: N_b × N_c = sin(l_bc) T_bc.
            let product = cross(nb, nc);
            let tangent_bc = if dot(product, product) > COPLANAR {
                let sign = if l_bc.sin() < 0.0 { -1.0 } else { 1.0 };
                scale(normalize(product), sign)
            } else {
                // b's reference tangent turned in b's plane to the edge b–c.
                let (direction, halfedge) = reference[pair.b as usize];
                let direction = normalize(sub(direction, scale(nb, dot(direction, nb))));
                let turn = at.turning(pair.halfedge_bc) - at.turning(halfedge);
                rotate(nb, turn, direction)
            };
            let e_bc = cross(tangent_bc, nb);
            // The outface angle θ = ±(π − α) (Eq. 5.5 of the interior angle).
            let theta = pair.sign * (PI - at.interior(pair.corner));
            let e_ba = rotate(nb, theta, e_bc); // Eq. 5.3
            let tangent_ba = cross(nb, e_ba);
            let candidate = rotate(tangent_ba, l_ba, nb); // Eq. 5.4
            let weight = l_bc.abs() / l_ba.abs().max(1e-9); // Eq. 6.6
            weighted = add(weighted, scale(candidate, weight));
            plain = add(plain, candidate);
            if j == 0 {
                let halfedge_ab = c.twin(HalfedgeId(pair.halfedge_ba)).0;
                reference[a as usize] = (scale(tangent_ba, -1.0), halfedge_ab);
            }
        }
        // Where every weight is 0 the candidates count alike.
        let sum = if dot(weighted, weighted) > 1e-24 {
            weighted
        } else {
            plain
        };
        normal[a as usize] = normalize(sum);
    }
    let (v0, v1) = (c.origin(start).0, c.target(start).0);
    let mut position = vec![[0.0; 3]; c.vertex_count()];
    // v1 − v0 along N0 × e01, as long as the lerped edge (§6.2.1).
    position[v1 as usize] = scale(normalize(tangent01), at.length(c.edge(start).0));
    let vertices = propagation(c, Elements::Vertices, &[v0, v1], |a, done, out| {
        thesis_vertex_pairs(c, a, done, out)
    });
    for (k, &a) in vertices.order.iter().enumerate() {
        let (mut sum, mut total_weight) = ([0.0; 3], 0.0);
        for pair in steps_of(&vertices, k) {
            let (vb, vc) = (position[pair.b as usize], position[pair.c as usize]);
            let (l_ba, l_bc) = (at.length(pair.edge_ba), at.length(pair.edge_bc));
            let e_bc = normalize(sub(vc, vb));
            // θ̃ = ±α, negative where c → b → a runs counter-clockwise.
            let theta = pair.sign * at.interior(pair.corner);
            let turned = rotate(normal[pair.face as usize], theta, e_bc);
            let candidate = add(vb, scale(turned, l_ba)); // Eq. 6.2
            let weight = l_bc / l_ba; // Eq. 6.5
            sum = add(sum, scale(candidate, weight));
            total_weight += weight;
        }
        position[a as usize] = scale(sum, 1.0 / total_weight);
    }
    position.extend(normal);
    position
}

/// The frame form: positions, then normals (one vector). Each face's frame
/// is its normal and the direction of its first half-edge; every half-edge's
/// direction is that one turned about the normal by its turning angle.
fn frames(c: &Connectivity, at: &Lerped, start: HalfedgeId, first: Matrix3) -> Vec<Vec3> {
    let [n0, _, tangent01] = first;
    let f0 = c.face(start).0;
    let mut normal = vec![[0.0; 3]; c.face_count()];
    let mut direction = vec![[0.0; 3]; c.halfedge_count()];
    let place = |face: u32, n: Vec3, u: Vec3, direction: &mut [Vec3]| {
        for h in c.face_range(crate::mesh::FaceId(face)) {
            direction[h] = rotate(n, at.turning(h as u32), u);
        }
    };
    normal[f0 as usize] = n0;
    place(
        f0,
        n0,
        rotate(n0, -at.turning(start.0), tangent01),
        &mut direction,
    );
    let faces = propagation(c, Elements::Faces, &[f0], |a, done, out| {
        frame_face_links(c, a, done, out)
    });
    for (k, &a) in faces.order.iter().enumerate() {
        let (mut n_sum, mut u_sum) = ([0.0; 3], [0.0; 3]);
        for link in steps_of(&faces, k) {
            // Across the shared edge: N_b bent about it by the dihedral
            // angle, and a's first half-edge, the edge's reverse turned back
            // by its turning angle in a.
            let edge = direction[link.halfedge_b as usize];
            let na = rotate(edge, at.dihedral(link.edge), normal[link.b as usize]);
            let ua = rotate(na, -at.turning(link.halfedge_a), scale(edge, -1.0));
            n_sum = add(n_sum, na);
            u_sum = add(u_sum, ua);
        }
        let n = normalize(n_sum);
        let u = normalize(sub(u_sum, scale(n, dot(u_sum, n))));
        normal[a as usize] = n;
        place(a, n, u, &mut direction);
    }
    let v0 = c.origin(start).0;
    let mut position = vec![[0.0; 3]; c.vertex_count()];
    let vertices = propagation(c, Elements::Vertices, &[v0], |a, done, out| {
        frame_vertex_links(c, a, done, out)
    });
    for (k, &a) in vertices.order.iter().enumerate() {
        let links = steps_of(&vertices, k);
        let mut sum = [0.0; 3];
        for link in links {
            // Along b → a in one face of the edge, back along a → b in the other.
            let (vb, length) = (position[link.b as usize], at.length(link.edge));
            sum = add(sum, add(vb, scale(direction[link.along as usize], length)));
            sum = add(
                sum,
                sub(vb, scale(direction[link.against as usize], length)),
            );
        }
        position[a as usize] = scale(sum, 0.5 / links.len() as f64);
    }
    position.extend(normal);
    position
}

#[cfg(test)]
mod tests {
    use super::super::super::{mean, Interpolator, Plan};
    use super::super::fixtures::{
        cheburashka_pair, quad_sphere_pair, sphere_pair, stretched_sphere_pair,
    };
    use super::super::TwoPhasePlan;
    use super::*;
    use crate::geometry::vector::norm;

    /// How far the plan may be from the reference, in mean edge lengths
    /// (vertices) and radians (normals), by form. Not to the bit: the plan
    /// takes its cosines and sines from `geometry::trig`, expands the
    /// rotations on orthonormal frames and uses reciprocal square roots and
    /// fused multiply-adds in lanes. Each element's rounding is carried into
    /// the elements computed from it, and the thesis form amplifies it where
    /// `|v_c − v_b|` or `l_bc` is small against `l_ba` (thesis §6.3): measured
    /// at most 6.3e-11 (thesis form, cheburashka poses; 1.5e-12 on the
    /// twisted sphere) and 2.8e-13 (frame form), so a factor of about 15
    /// and 35 above. A wrong sign, angle or weight moves whole faces.
    fn tolerance(form: TwoPhaseForm) -> f64 {
        match form {
            TwoPhaseForm::Thesis => 1e-9,
            TwoPhaseForm::Frames => 1e-11,
        }
    }

    /// The largest distance between the plan's vertices and the
    /// reference's, in mean edge lengths of A, and the largest angle between
    /// their face normals, over a few times.
    fn gaps(pair: &MorphPair, form: TwoPhaseForm) -> (f64, f64) {
        let plan = TwoPhasePlan::new(pair, form);
        let unit = mean(pair.a.edge_lengths());
        let (mut position_gap, mut normal_gap) = (0.0f64, 0.0f64);
        for t in [0.3, 0.5, 0.8] {
            let (positions, normals) = evaluate(pair, form, t);
            let mut fast = vec![[0.0; 3]; positions.len()];
            plan.evaluate_into(t, &mut fast);
            let mut fast_normals = vec![[0.0; 3]; normals.len()];
            plan.face_normals(t, &mut plan.scratch(), &mut fast_normals);
            for (x, y) in fast.iter().zip(&positions) {
                position_gap = position_gap.max(norm(sub(*x, *y)) / unit);
            }
            for (m, n) in fast_normals.iter().zip(&normals) {
                normal_gap = normal_gap.max(norm(cross(*m, *n)).atan2(dot(*m, *n)));
            }
            assert!(positions.iter().flatten().all(|v| v.is_finite()));
        }
        (position_gap, normal_gap)
    }

    fn assert_close(name: &str, pair: &MorphPair) {
        for form in [TwoPhaseForm::Thesis, TwoPhaseForm::Frames] {
            let (position_gap, normal_gap) = gaps(pair, form);
            println!("{name} {form:?}: vertices {position_gap:.2e}, normals {normal_gap:.2e}");
            assert!(
                position_gap < tolerance(form) && normal_gap < tolerance(form),
                "{name} {form:?}: the plan is {position_gap:e} edge lengths and \
                 {normal_gap:e} rad from the reference"
            );
        }
    }

    #[test]
    fn the_plan_follows_the_reference_on_a_stretched_sphere() {
        assert_close("stretched sphere", &stretched_sphere_pair(20, 40));
    }

    #[test]
    fn the_plan_follows_the_reference_on_a_twisted_sphere() {
        assert_close("twisted sphere", &sphere_pair(30, 60));
    }

    #[test]
    fn the_plan_follows_the_reference_on_a_polygon_mesh() {
        assert_close("quad sphere", &quad_sphere_pair(20, 40));
    }

    #[test]
    fn the_plan_follows_the_reference_on_the_cheburashka_poses() {
        let Some(pair) = cheburashka_pair() else {
            return;
        };
        assert_close("cheburashka", &pair);
    }
}
