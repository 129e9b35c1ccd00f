//! `dg-blend`: the widely used deformation-gradient blend, the baseline users
//! compare against. Each face's A → B deformation gradient is split by its
//! polar decomposition G = R S; at t the face takes R^t (the rotation's axis
//! turned by t of its angle) times the lerp of I and S, every edge gets the
//! mean of its two faces' predictions, and the positions come from the same
//! prefactored least-squares solve as `intrimorph`'s `intrinsic`.
//!
//! B's global rotation relative to A (Kabsch) is removed before the
//! gradients are taken and restored by the shared orientation rule, so the
//! blend is translation and rotation invariant; it depends on no labels.

use super::keyframes::KeyPositions;
use super::orientation::Orientation;
use super::{LerpedCentroid, Method, MorphPair, Plan};
use crate::geometry::rotation::{
    add_outer, apply, apply_transpose, best_rotation, centered, inverse, polar, product, rotate_by,
    FrameMotion, Matrix3, IDENTITY,
};
use crate::geometry::vector::{add, lerp, scale, Vec3};
use crate::geometry::{self, trig};
use crate::mesh::{Connectivity, EdgeId, FaceId, HalfedgeId};
use crate::parameters::MorphSequence;
use crate::solve::laplacian::{SolveScratch, VertexSolve};
use std::sync::Arc;

pub struct DgBlendPlan {
    connectivity: Arc<Connectivity>,
    /// Per face: the rotation's axis and angle, and the stretch.
    axis: Vec<Vec3>,
    angle: Vec<f64>,
    stretch: Vec<Matrix3>,
    solve: VertexSolve,
    orientation: Orientation,
    positions_a: Vec<Vec3>,
    keys: KeyPositions,
    centroid: LerpedCentroid,
}

pub struct Scratch {
    angle: Vec<f64>,
    cos: Vec<f64>,
    sin: Vec<f64>,
    edge_vectors: Vec<Vec3>,
    solve: SolveScratch,
}

impl DgBlendPlan {
    /// The plan of a pair given as its two-key sequence ([`super::plan_sequence`]
    /// refuses more keys: a deformation from A to B has no spline).
    pub fn through(keys: &MorphSequence) -> DgBlendPlan {
        let keys = keys.keys();
        assert_eq!(keys.len(), 2, "dg-blend morphs pairs only");
        DgBlendPlan::new(&MorphPair {
            a: keys[0].clone(),
            b: keys[1].clone(),
        })
    }

    pub fn new(pair: &MorphPair) -> DgBlendPlan {
        let connectivity = pair.connectivity().clone();
        let c = &*connectivity;
        let (pa, pb) = (pair.a.positions(), pair.b.positions());
        let (ca, _) = centered(pa);
        let (cb, _) = centered(pb);
        let q = best_rotation(&ca, &cb);
        // B with A's global orientation: Qᵀ applied to every vector of B.
        let unturn = |v: Vec3| apply_transpose(&q, v);
        let (na, nb) = (pair.a.face_normals(), pair.b.face_normals());
        let (area_a, area_b) = (pair.a.face_areas(), pair.b.face_areas());
        let mut axis = Vec::with_capacity(c.face_count());
        let mut angle = Vec::with_capacity(c.face_count());
        let mut stretch = Vec::with_capacity(c.face_count());
        for f in 0..c.face_count() {
            let mut m_a = [[0.0; 3]; 3];
            let mut m_ba = [[0.0; 3]; 3];
            for h in c.face_range(FaceId::new(f)) {
                let h = HalfedgeId::new(h);
                let a = geometry::halfedge_vector(c, pa, h);
                let b = unturn(geometry::halfedge_vector(c, pb, h));
                add_outer(&mut m_a, a, a);
                add_outer(&mut m_ba, b, a);
            }
            // The normal, scaled like a length, fixes the out-of-plane part.
            let n_a = scale(na[f], area_a[f].sqrt());
            let n_b = scale(unturn(nb[f]), area_b[f].sqrt());
            add_outer(&mut m_a, n_a, n_a);
            add_outer(&mut m_ba, n_b, n_a);
            let g = product(&m_ba, &inverse(&m_a));
            let (r, s) = polar(&g);
            let motion = FrameMotion::between(&IDENTITY, &r);
            let (ax, an) = motion.axis_angle();
            axis.push(ax);
            angle.push(an);
            stretch.push(s);
        }
        DgBlendPlan {
            connectivity: connectivity.clone(),
            axis,
            angle,
            stretch,
            solve: VertexSolve::new(c, None),
            orientation: Orientation::new(pa, pb),
            positions_a: pa.to_vec(),
            keys: KeyPositions::new(&MorphSequence::of_pair(pair)),
            centroid: LerpedCentroid::new(pair),
        }
    }
}

impl Plan for DgBlendPlan {
    type Scratch = Scratch;

    fn method(&self) -> Method {
        Method::DgBlend
    }

    fn connectivity(&self) -> &Arc<Connectivity> {
        &self.connectivity
    }

    fn scratch(&self) -> Scratch {
        let c = &*self.connectivity;
        Scratch {
            angle: vec![0.0; c.face_count()],
            cos: vec![0.0; c.face_count()],
            sin: vec![0.0; c.face_count()],
            edge_vectors: vec![[0.0; 3]; c.edge_count()],
            solve: self.solve.scratch(),
        }
    }

    fn evaluate(&self, t: f64, s: &mut Scratch, out: &mut [Vec3]) {
        if self.keys.copy_key(t, out) {
            return;
        }
        let c = &*self.connectivity;
        for (x, &a) in s.angle.iter_mut().zip(&self.angle) {
            *x = t * a;
        }
        trig::cos_sin(&s.angle, &mut s.cos, &mut s.sin);
        let predict = |f: usize, v: Vec3| {
            let stretched = lerp(v, apply(&self.stretch[f], v), t);
            rotate_by(self.axis[f], s.cos[f], s.sin[f], stretched)
        };
        let mut vectors = std::mem::take(&mut s.edge_vectors);
        for (e, d) in vectors.iter_mut().enumerate() {
            let h = c.edge_halfedge(EdgeId::new(e));
            let a = geometry::halfedge_vector(c, &self.positions_a, h);
            let from_h = predict(c.face(h).index(), a);
            let from_g = predict(c.face(c.twin(h)).index(), a);
            *d = scale(add(from_h, from_g), 0.5);
        }
        self.solve.solve(&vectors, &mut s.solve, out);
        s.edge_vectors = vectors;
        self.orientation.apply(t, out);
        self.centroid.place(t, out);
    }
}
