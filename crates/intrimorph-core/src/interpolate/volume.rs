//! Volume-faithful in-betweens (issue 25, docs/design.md §4.7 step 4): the
//! reconstruction of `intrinsic` meets the lerped lengths and dihedral angles
//! but nothing holds its volume, and strongly articulated poses come out too
//! fat. The correction moves the shape along one direction `d` by the exact
//! amount `s` that gives it the target volume: the volume of `x + s·d` is a
//! cubic in `s`, solved for its root nearest 0. The lerp of the ends' volumes
//! is kept within a band ([`LERP_TOLERANCE`], [`REFINED_LERP_TOLERANCE`]): a
//! frame inside it is not touched (bit for bit), one outside is moved to the
//! band's nearest edge; a volume given explicitly is met exactly.
//!
//! The direction is the one that changes the vertex least squares least
//! for a given change of volume (to first order the Lagrange step of the
//! constrained solve), `d = L⁻¹ ∇V`, with L the solve's Laplacian, already
//! factored: one more back-substitution per frame. Measured on cheburashka
//! 04 at t = 0.5 for the exact lerp: mean edge error 0.206 % → 0.341 % with
//! `L⁻¹ ∇V`, 0.506 % (and ten times the dihedral error) pushing along the
//! area-weighted normals `∇V` themselves, 0.409 % along `∇V` weighted by
//! each vertex's A → B length change. Under `--refine`, every Gauss–Newton
//! trial is projected onto the band along `H⁻¹ ∇V` with the steps' own
//! matrix H, and the steps' energy is made robust (see [`super::refine`]).
//!
//! Every quantity turns and moves with the shape, so identity (A's volume
//! is its target), both invariances and the exact ends (t = 0 and 1 are the
//! inputs themselves) hold.

use super::MorphPair;
use crate::geometry::vector::{add, cross, dot, sub, Vec3};
use crate::mesh::{Connectivity, FaceId, HalfedgeId};

/// The volume an in-between is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum VolumeTarget {
    /// The lerp of the end volumes, `(1 − t)·vol(A) + t·vol(B)`.
    #[default]
    Lerp,
    /// Whatever the reconstruction gives: no correction.
    Unconstrained,
}

impl VolumeTarget {
    pub fn name(self) -> &'static str {
        match self {
            VolumeTarget::Lerp => "lerp",
            VolumeTarget::Unconstrained => "none",
        }
    }
}

impl std::str::FromStr for VolumeTarget {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        [VolumeTarget::Lerp, VolumeTarget::Unconstrained]
            .into_iter()
            .find(|v| v.name() == s)
            .ok_or_else(|| format!("unknown volume '{s}': choose lerp or none"))
    }
}

/// How far (relative) the in-between's volume may stay from the lerp of the
/// ends' before it is corrected: the correction moves the shape only as far
/// as the nearest edge of this band, because every step towards the target
/// costs edge-length fidelity (issue 25: on cheburashka 04 at t = 0.5 the
/// exact lerp raised the mean edge error from 0.206 % to 0.341 %, the band's
/// edge to 0.215 %). A volume given explicitly (a profile) is met exactly.
pub(super) const LERP_TOLERANCE: f64 = 0.0125;
/// The band under `--refine` (issue 25: within 0.5 %), whose robust steps
/// (see [`super::refine`]) trade less fidelity for volume: on cheburashka 04
/// at t = 0.5 the band of 0.4 % cost 5 % more edge error than 0.5 %.
pub(super) const REFINED_LERP_TOLERANCE: f64 = 0.005;

/// A volume target: the volume, and how far (relative) from it the shape
/// may stay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Target {
    pub volume: f64,
    pub tolerance: f64,
}

/// Newton iterations on the volume's cubic (it converges in 2–4 from 0).
const NEWTON_STEPS: usize = 30;

/// A linear term at most this fraction of the sum of its magnitudes has
/// cancelled: the direction does not change the volume.
const CANCELLED: f64 = 1e-9;

/// The surface's fan triangles and the ends' volumes, made in the plan.
pub(super) struct VolumeCorrection {
    triangles: Vec<[u32; 3]>,
    volume_a: f64,
    volume_b: f64,
}

impl VolumeCorrection {
    pub(super) fn new(pair: &MorphPair) -> VolumeCorrection {
        let c = pair.connectivity();
        let mut triangles = Vec::with_capacity(2 * c.face_count());
        for f in 0..c.face_count() {
            let ring = c.face_vertices(FaceId::new(f));
            for i in 1..ring.len() - 1 {
                triangles.push([ring[0], ring[i], ring[i + 1]]);
            }
        }
        VolumeCorrection {
            triangles,
            volume_a: pair.a.volume(),
            volume_b: pair.b.volume(),
        }
    }

    /// The lerp of the end volumes at t.
    pub(super) fn lerp(&self, t: f64) -> f64 {
        (1.0 - t) * self.volume_a + t * self.volume_b
    }

    /// Whether the volume of `x` is within the target's band already (one
    /// pass over the faces: cheaper than any correction).
    pub(super) fn holds(&self, x: &[Vec3], target: Target) -> bool {
        let origin = x[0];
        let mut six_volume = 0.0;
        for &[i, j, k] in &self.triangles {
            let [a, b, c] = [i, j, k].map(|v| sub(x[v as usize], origin));
            six_volume += dot(a, cross(b, c));
        }
        (six_volume / 6.0 - target.volume).abs() <= target.tolerance * target.volume.abs()
    }

    /// Six times the volume's gradient at `x` into `out`: at each vertex the
    /// sum of its faces' doubled area vectors (the area-weighted normal),
    /// which names no origin.
    pub(super) fn gradient(&self, x: &[Vec3], out: &mut [Vec3]) {
        out.fill([0.0; 3]);
        for &[i, j, k] in &self.triangles {
            let (a, b, c) = (x[i as usize], x[j as usize], x[k as usize]);
            let n = cross(sub(b, a), sub(c, a));
            for v in [i, j, k] {
                out[v as usize] = add(out[v as usize], n);
            }
        }
    }

    /// [`VolumeCorrection::gradient`] predicted from the edge vectors that
    /// the vertex solve places the vertices from (`edge_vectors[e]` along
    /// edge e's first half-edge): each face's fan triangles made of its own
    /// edge vectors, so that the gradient is known before the positions
    /// (for a solve that gives the direction in the same pass, past
    /// [`crate::solve::laplacian::FUSED_STEP_NODES`] vertices). It differs
    /// from the solved shape's by the least squares' residual, and the
    /// correction meets the volume exactly along whatever direction it is.
    pub(super) fn predicted_gradient(
        &self,
        c: &Connectivity,
        edge_vectors: &[Vec3],
        out: &mut [Vec3],
    ) {
        let along = |h: usize| {
            let e = c.edge(HalfedgeId::new(h));
            let d = edge_vectors[e.index()];
            if c.edge_halfedge(e).index() == h {
                d
            } else {
                d.map(|x| -x)
            }
        };
        out.fill([0.0; 3]);
        let mut triangles = self.triangles.iter();
        for f in 0..c.face_count() {
            let range = c.face_range(FaceId::new(f));
            // The corners from the face's first, by the edge vectors.
            let mut corner = along(range.start);
            for h in range.start + 1..range.end - 1 {
                let next = add(corner, along(h));
                let n = cross(corner, next);
                let &[i, j, k] = triangles.next().expect("a fan triangle per corner");
                for v in [i, j, k] {
                    out[v as usize] = add(out[v as usize], n);
                }
                corner = next;
            }
        }
    }

    /// The coefficients of six times the volume of `x + s·d`, a cubic in s
    /// (lowest degree first), and the sum of the linear term's magnitudes
    /// (against which a linear term that cancels to rounding is told).
    fn cubic(&self, x: &[Vec3], d: &[Vec3]) -> ([f64; 4], f64) {
        // Positions from one of the shape's own points: the volume does not
        // depend on it, its rounding is that of the shape's size.
        let origin = x[0];
        let mut coefficients = [0.0; 4];
        let mut magnitude = 0.0;
        for &[i, j, k] in &self.triangles {
            let [a, b, c] = [i, j, k].map(|v| sub(x[v as usize], origin));
            let [da, db, dc] = [i, j, k].map(|v| d[v as usize]);
            let (bc, dbc, bdc, dbdc) = (cross(b, c), cross(db, c), cross(b, dc), cross(db, dc));
            coefficients[0] += dot(a, bc);
            let linear = dot(da, bc) + dot(a, add(dbc, bdc));
            coefficients[1] += linear;
            magnitude += linear.abs();
            coefficients[2] += dot(da, add(dbc, bdc)) + dot(a, dbdc);
            coefficients[3] += dot(da, dbdc);
        }
        (coefficients, magnitude)
    }

    /// Moves `x` to `x + s·d` with the root s nearest 0 of
    /// `vol(x + s·d) = v`, v the nearest volume within the target's band
    /// (`x` untouched when it is in the band already); says whether the
    /// volume is in the band now (not when `d` cannot change the volume).
    pub(super) fn step_to(&self, x: &mut [Vec3], d: &[Vec3], target: Target) -> bool {
        let ([c0, c1, c2, c3], magnitude) = self.cubic(x, d);
        let band = target.tolerance * target.volume.abs();
        let now = c0 / 6.0;
        let target = now.clamp(target.volume - band, target.volume + band);
        if target == now {
            return true;
        }
        // A direction along which the volume does not change to first order
        // (a translation, say) has no meaningful root near 0.
        if c1.is_nan() || c1.abs() <= CANCELLED * magnitude {
            return false;
        }
        let residual = |s: f64| c0 - 6.0 * target + s * (c1 + s * (c2 + s * c3));
        let slope = |s: f64| c1 + s * (2.0 * c2 + s * 3.0 * c3);
        let mut s = 0.0;
        let mut converged = false;
        for _ in 0..NEWTON_STEPS {
            let change = residual(s) / slope(s);
            if !change.is_finite() {
                return false;
            }
            s -= change;
            if change.abs() <= 4.0 * f64::EPSILON * s.abs() {
                converged = true;
                break;
            }
        }
        if !converged || !s.is_finite() {
            return false;
        }
        for (p, q) in x.iter_mut().zip(d) {
            *p = add(*p, [s * q[0], s * q[1], s * q[2]]);
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::volume;
    use crate::mesh::Mesh;
    use crate::test_meshes::sphere;
    use std::sync::Arc;

    fn pair() -> (MorphPair, Vec<Vec3>) {
        let (c, x) = sphere(12, 18, 0.05);
        let grown: Vec<Vec3> = x.iter().map(|p| p.map(|v| 1.3 * v)).collect();
        (pair_of(&c, x.clone(), grown), x)
    }

    /// The pair of the shapes `a` and `b` of the connectivity `c`.
    fn pair_of(c: &crate::mesh::Connectivity, a: Vec<Vec3>, b: Vec<Vec3>) -> MorphPair {
        let mut offsets = vec![0];
        let mut vertices = Vec::new();
        for f in 0..c.face_count() {
            vertices.extend(c.face_vertices(FaceId::new(f)).iter().map(|&v| v as i64));
            offsets.push(vertices.len() as i64);
        }
        let mesh = |positions: Vec<Vec3>| {
            let (mesh, _) = Mesh::from_csr(positions, &offsets, &vertices).expect("a sphere");
            Arc::new(mesh)
        };
        MorphPair::new(mesh(a), mesh(b)).expect("one connectivity")
    }

    #[test]
    fn the_gradient_is_the_volumes_derivative() {
        let (pair, x) = pair();
        let correction = VolumeCorrection::new(&pair);
        let mut gradient = vec![[0.0; 3]; x.len()];
        correction.gradient(&x, &mut gradient);
        let c = pair.connectivity();
        for (v, axis) in [(0, 2), (5, 0), (40, 1)] {
            let h = 1e-6;
            let moved = |sign: f64| {
                let mut y = x.clone();
                y[v][axis] += sign * h;
                volume(c, &y)
            };
            let numeric = (moved(1.0) - moved(-1.0)) / (2.0 * h);
            let analytic = gradient[v][axis] / 6.0;
            assert!(
                (numeric - analytic).abs() <= 1e-8,
                "vertex {v} axis {axis}: {numeric} against {analytic}"
            );
        }
    }

    #[test]
    fn a_step_reaches_the_target_volume_exactly() {
        let (pair, x) = pair();
        let correction = VolumeCorrection::new(&pair);
        let mut gradient = vec![[0.0; 3]; x.len()];
        correction.gradient(&x, &mut gradient);
        for target in [0.5, 1.5, 4.0] {
            let mut y = x.clone();
            let goal = target * correction.lerp(0.0);
            let exact = Target {
                volume: goal,
                tolerance: 0.0,
            };
            assert!(correction.step_to(&mut y, &gradient, exact));
            let reached = volume(pair.connectivity(), &y);
            assert!(
                (reached / goal - 1.0).abs() < 1e-13,
                "volume {reached} for {goal}"
            );
        }
        // A direction that cannot change the volume (a translation) is refused.
        let mut y = x.clone();
        let shift = vec![[1.0, 2.0, 3.0]; x.len()];
        let double = Target {
            volume: 2.0 * correction.lerp(0.0),
            tolerance: 0.0,
        };
        assert!(!correction.step_to(&mut y, &shift, double));
        assert_eq!(y, x);
        // Within the band nothing moves; outside, the band's nearest edge is met.
        let near = Target {
            volume: 1.01 * correction.lerp(0.0),
            tolerance: 0.02,
        };
        assert!(correction.step_to(&mut y, &gradient, near));
        assert_eq!(y, x);
        let far = Target {
            volume: 1.1 * correction.lerp(0.0),
            tolerance: 0.02,
        };
        assert!(correction.step_to(&mut y, &gradient, far));
        let reached = volume(pair.connectivity(), &y) / far.volume;
        assert!((reached - 0.98).abs() < 1e-13, "{reached}");
    }

    /// Growing a sphere by 1.3: the lerped lengths make a sphere of scale
    /// 1.15, 5 % below the lerp of the volumes: the in-between is moved to
    /// the band's edge, a given volume is met exactly, `none` leaves it, and
    /// the ends stay the inputs.
    #[test]
    fn intrinsic_in_betweens_keep_the_target_volume() {
        use super::super::{Interpolator, IntrinsicPlan};
        let (pair, x) = pair();
        let c = pair.connectivity();
        let lerp = |t: f64| (1.0 - t) * pair.a.volume() + t * pair.b.volume();
        let mut out = vec![[0.0; 3]; x.len()];
        for (refine, tolerance) in [(0, LERP_TOLERANCE), (2, REFINED_LERP_TOLERANCE)] {
            let plan = IntrinsicPlan::new(&pair, refine, VolumeTarget::Lerp);
            let free = IntrinsicPlan::new(&pair, refine, VolumeTarget::Unconstrained);
            let mut workspace = plan.workspace();
            for t in [0.25, 0.5, 0.75] {
                free.evaluate_into(t, &mut out);
                let before = volume(c, &out) / lerp(t);
                assert!(before < 1.0 - 2.0 * tolerance, "t={t}: {before}");
                plan.evaluate_with(t, &mut workspace, &mut out);
                let ratio = volume(c, &out) / lerp(t);
                assert!((ratio - (1.0 - tolerance)).abs() < 1e-12, "t={t}: {ratio}");
                let given = 0.9 * lerp(t);
                plan.evaluate_to_volume(t, given, &mut workspace, &mut out);
                let reached = volume(c, &out) / given;
                assert!((reached - 1.0).abs() < 1e-12, "t={t}: {reached}");
            }
            for (t, end) in [(0.0, &pair.a), (1.0, &pair.b)] {
                plan.evaluate_to_volume(t, 7.0, &mut workspace, &mut out);
                assert_eq!(out, end.positions());
            }
        }
    }

    /// The volume's direction solved with the vertex solve from the
    /// predicted gradient (the path of meshes past `FUSED_STEP_NODES`),
    /// forced on a small twisted sphere: the band's edge and a given volume
    /// are met, the ends are the inputs, the in-between is that of its own
    /// pass to a small fraction of the size, and it turns and moves with
    /// the inputs.
    #[test]
    fn the_fused_direction_keeps_volume_ends_and_invariance() {
        use super::super::{Interpolator, IntrinsicPlan};
        use crate::geometry::vector::{norm, scale};
        use crate::solve::laplacian::TEST_FUSED_STEP_NODES;
        let (c, x) = sphere(24, 36, 0.05);
        let twisted: Vec<Vec3> = x
            .iter()
            .map(|p| {
                let (sin, cos) = (0.6 * (p[2] + 1.0)).sin_cos();
                [p[0] * cos - p[1] * sin, p[0] * sin + p[1] * cos, 1.4 * p[2]]
            })
            .collect();
        // A rotation (about (1, 2, 3) by 0.7) and a translation.
        let axis = scale([1.0, 2.0, 3.0], 1.0 / 14f64.sqrt());
        let (sin, cos) = 0.7f64.sin_cos();
        let turn = |p: &Vec3| {
            let along = scale(axis, dot(axis, *p) * (1.0 - cos));
            let moved = add(add(scale(*p, cos), scale(cross(axis, *p), sin)), along);
            add(moved, [3.0, -1.0, 2.0])
        };
        let moved = |y: &[Vec3]| y.iter().map(turn).collect::<Vec<Vec3>>();
        let pair = pair_of(&c, x.clone(), twisted.clone());
        let own_pass = IntrinsicPlan::new(&pair, 0, VolumeTarget::Lerp);
        TEST_FUSED_STEP_NODES.with(|nodes| nodes.set(Some(0)));
        let plan = IntrinsicPlan::new(&pair, 0, VolumeTarget::Lerp);
        let turned = pair_of(&c, moved(&x), moved(&twisted));
        let turned_plan = IntrinsicPlan::new(&turned, 0, VolumeTarget::Lerp);
        TEST_FUSED_STEP_NODES.with(|nodes| nodes.set(None));
        let lerp = |t: f64| (1.0 - t) * pair.a.volume() + t * pair.b.volume();
        let mut workspace = plan.workspace();
        let (mut out, mut exact, mut other) = (vec![[0.0; 3]; x.len()], x.clone(), x.clone());
        let mut corrected = false;
        for t in [0.25, 0.5, 0.75] {
            plan.evaluate_with(t, &mut workspace, &mut out);
            own_pass.evaluate_into(t, &mut exact);
            let ratio = volume(&c, &out) / lerp(t);
            assert!(
                (ratio - 1.0).abs() <= LERP_TOLERANCE + 1e-12,
                "t={t}: {ratio}"
            );
            corrected |= (ratio - 1.0).abs() > LERP_TOLERANCE - 1e-9;
            let apart = out.iter().zip(&exact).map(|(p, q)| norm(sub(*p, *q)));
            let apart = apart.fold(0.0, f64::max);
            assert!(
                apart > 0.0 && apart < 1e-3,
                "t={t}: {apart} from its own pass"
            );
            turned_plan.evaluate_into(t, &mut other);
            let worst = moved(&out)
                .iter()
                .zip(&other)
                .map(|(p, q)| norm(sub(*p, *q)))
                .fold(0.0, f64::max);
            assert!(worst < 1e-9, "t={t}: {worst} from the turned inputs' frame");
            let given = 0.9 * lerp(t);
            plan.evaluate_to_volume(t, given, &mut workspace, &mut out);
            let reached = volume(&c, &out) / given;
            assert!((reached - 1.0).abs() < 1e-12, "t={t}: {reached}");
        }
        assert!(corrected, "no frame needed the correction");
        for (t, end) in [(0.0, &pair.a), (1.0, &pair.b)] {
            plan.evaluate_to_volume(t, 7.0, &mut workspace, &mut out);
            assert_eq!(out, end.positions());
        }
    }
}
