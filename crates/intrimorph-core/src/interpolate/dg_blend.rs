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
//!
//! Through more keys the blend's own parameters follow the keys: each face's
//! gradient from key 0 to every key j (key j's global rotation removed) gives
//! a rotation vector (unwrapped along the keys, as the orientation's are)
//! and a stretch; at t the face takes the exponential of the spline of its
//! rotation vectors times the spline of its stretches (both
//! [`Scale::Linear`], which commutes with a rotation of every key). Key 0's
//! are 0 and I, so a face's prediction at a key is that key's gradient.

use super::keyframes::{unwrapped_rotation, KeyPlacement};
use super::orientation::Orientation;
use super::{Method, MorphPair, Plan};
use crate::geometry::rotation::{
    add_outer, apply, apply_transpose, best_rotation, centered, inverse, polar, product, rotate_by,
    FrameMotion, Matrix3, IDENTITY,
};
use crate::geometry::vector::{add, lerp, norm, scale, Vec3};
use crate::geometry::{self, trig};
use crate::mesh::{Connectivity, EdgeId, FaceId, HalfedgeId, Mesh};
use crate::parameters::{MorphSequence, ScalarPath, Scale};
use crate::solve::laplacian::{SolveScratch, VertexSolve};
use std::sync::Arc;

/// Per face, what the blend interpolates.
enum Blend {
    /// A pair: the rotation's axis and angle, and the stretch.
    Pair {
        axis: Vec<Vec3>,
        angle: Vec<f64>,
        stretch: Vec<Matrix3>,
    },
    /// More keys: per face three coordinates of the rotation vector and nine
    /// entries of the stretch, along the keys.
    Keys {
        rotation: ScalarPath,
        stretch: ScalarPath,
    },
}

pub struct DgBlendPlan {
    connectivity: Arc<Connectivity>,
    blend: Blend,
    solve: VertexSolve,
    orientation: Orientation,
    positions_a: Vec<Vec3>,
    keys: KeyPlacement,
}

pub struct Scratch {
    angle: Vec<f64>,
    cos: Vec<f64>,
    sin: Vec<f64>,
    /// Through more keys: per face the rotation's axis, the rotation vector
    /// and the stretch at t.
    axis: Vec<Vec3>,
    rotation: Vec<f64>,
    stretch: Vec<f64>,
    edge_vectors: Vec<Vec3>,
    solve: SolveScratch,
}

/// Each face's deformation gradient from `a` to `b` (B's vectors turned back
/// by `q`, its global rotation from A) as its polar factors (R, S).
fn face_gradients(c: &Connectivity, a: &Mesh, b: &Mesh, q: &Matrix3) -> Vec<(Matrix3, Matrix3)> {
    let (pa, pb) = (a.positions(), b.positions());
    // B with A's global orientation: Qᵀ applied to every vector of B.
    let unturn = |v: Vec3| apply_transpose(q, v);
    let (na, nb) = (a.face_normals(), b.face_normals());
    let (area_a, area_b) = (a.face_areas(), b.face_areas());
    (0..c.face_count())
        .map(|f| {
            let mut m_a = [[0.0; 3]; 3];
            let mut m_ba = [[0.0; 3]; 3];
            for h in c.face_range(FaceId::new(f)) {
                let h = HalfedgeId::new(h);
                let x = geometry::halfedge_vector(c, pa, h);
                let y = unturn(geometry::halfedge_vector(c, pb, h));
                add_outer(&mut m_a, x, x);
                add_outer(&mut m_ba, y, x);
            }
            // The normal, scaled like a length, fixes the out-of-plane part.
            let n_a = scale(na[f], area_a[f].sqrt());
            let n_b = scale(unturn(nb[f]), area_b[f].sqrt());
            add_outer(&mut m_a, n_a, n_a);
            add_outer(&mut m_ba, n_b, n_a);
            polar(&product(&m_ba, &inverse(&m_a)))
        })
        .collect()
}

/// Key j's global rotation from key 0 (Kabsch on centred vertices).
fn global_rotation(first: &[Vec3], key: &[Vec3]) -> Matrix3 {
    let (c0, _) = centered(first);
    let (cj, _) = centered(key);
    best_rotation(&c0, &cj)
}

impl DgBlendPlan {
    pub fn new(pair: &MorphPair) -> DgBlendPlan {
        DgBlendPlan::through(&MorphSequence::of_pair(pair))
    }

    /// The plan through every key of `sequence` (two keys: the pair's).
    pub fn through(sequence: &MorphSequence) -> DgBlendPlan {
        let connectivity = sequence.connectivity().clone();
        let c = &*connectivity;
        let keys = sequence.keys();
        let first = &keys[0];
        let blend = if keys.len() == 2 {
            let q = global_rotation(first.positions(), keys[1].positions());
            let (mut axis, mut angle, mut stretch) = (Vec::new(), Vec::new(), Vec::new());
            for (r, s) in face_gradients(c, first, &keys[1], &q) {
                let (ax, an) = FrameMotion::between(&IDENTITY, &r).axis_angle();
                axis.push(ax);
                angle.push(an);
                stretch.push(s);
            }
            Blend::Pair {
                axis,
                angle,
                stretch,
            }
        } else {
            let (mut rotations, mut stretches) = (Vec::new(), Vec::new());
            for key in keys {
                let q = global_rotation(first.positions(), key.positions());
                let gradients = face_gradients(c, first, key, &q);
                let previous: Option<&Vec<f64>> = rotations.last();
                let mut rotation = Vec::with_capacity(3 * c.face_count());
                let mut stretch = Vec::with_capacity(9 * c.face_count());
                for (f, (r, s)) in gradients.iter().enumerate() {
                    let before =
                        previous.map_or([0.0; 3], |p| [p[3 * f], p[3 * f + 1], p[3 * f + 2]]);
                    rotation.extend(unwrapped_rotation(&IDENTITY, r, before));
                    stretch.extend(s.as_flattened());
                }
                rotations.push(rotation);
                stretches.push(stretch);
            }
            let times = sequence.times();
            Blend::Keys {
                rotation: ScalarPath::through(times, &rotations, Scale::Linear),
                stretch: ScalarPath::through(times, &stretches, Scale::Linear),
            }
        };
        let placement = KeyPlacement::new(sequence);
        DgBlendPlan {
            connectivity: connectivity.clone(),
            blend,
            solve: VertexSolve::new(c, None),
            orientation: Orientation::through(&placement.positions),
            positions_a: first.positions().to_vec(),
            keys: placement,
        }
    }

    /// Every edge's vector at t, the mean of its two faces' predictions
    /// `predict(face, edge vector in key 0)`.
    fn edge_vectors(&self, s: &mut Scratch, predict: impl Fn(&Scratch, usize, Vec3) -> Vec3) {
        let c = &*self.connectivity;
        let mut vectors = std::mem::take(&mut s.edge_vectors);
        for (e, d) in vectors.iter_mut().enumerate() {
            let h = c.edge_halfedge(EdgeId::new(e));
            let a = geometry::halfedge_vector(c, &self.positions_a, h);
            let from_h = predict(s, c.face(h).index(), a);
            let from_g = predict(s, c.face(c.twin(h)).index(), a);
            *d = scale(add(from_h, from_g), 0.5);
        }
        s.edge_vectors = vectors;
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
        let keys = usize::from(matches!(self.blend, Blend::Keys { .. }));
        Scratch {
            angle: vec![0.0; c.face_count()],
            cos: vec![0.0; c.face_count()],
            sin: vec![0.0; c.face_count()],
            axis: vec![[0.0; 3]; keys * c.face_count()],
            rotation: vec![0.0; keys * 3 * c.face_count()],
            stretch: vec![0.0; keys * 9 * c.face_count()],
            edge_vectors: vec![[0.0; 3]; c.edge_count()],
            solve: self.solve.scratch(),
        }
    }

    fn evaluate(&self, t: f64, s: &mut Scratch, out: &mut [Vec3]) {
        match &self.blend {
            Blend::Pair {
                axis,
                angle,
                stretch,
            } => {
                for (x, &a) in s.angle.iter_mut().zip(angle) {
                    *x = t * a;
                }
                trig::cos_sin(&s.angle, &mut s.cos, &mut s.sin);
                self.edge_vectors(s, |s, f, v| {
                    let stretched = lerp(v, apply(&stretch[f], v), t);
                    rotate_by(axis[f], s.cos[f], s.sin[f], stretched)
                });
            }
            Blend::Keys { rotation, stretch } => {
                rotation.evaluate(t, &mut s.rotation);
                stretch.evaluate(t, &mut s.stretch);
                for ((axis, angle), vector) in s
                    .axis
                    .iter_mut()
                    .zip(&mut s.angle)
                    .zip(s.rotation.chunks_exact(3))
                {
                    let vector = [vector[0], vector[1], vector[2]];
                    *angle = norm(vector);
                    *axis = if *angle > 0.0 {
                        scale(vector, 1.0 / *angle)
                    } else {
                        [0.0, 0.0, 1.0]
                    };
                }
                trig::cos_sin(&s.angle, &mut s.cos, &mut s.sin);
                self.edge_vectors(s, |s, f, v| {
                    let m = &s.stretch[9 * f..9 * f + 9];
                    let columns = [[m[0], m[1], m[2]], [m[3], m[4], m[5]], [m[6], m[7], m[8]]];
                    rotate_by(s.axis[f], s.cos[f], s.sin[f], apply(&columns, v))
                });
            }
        }
        self.solve.solve(&s.edge_vectors, &mut s.solve, out);
        self.orientation.apply(t, out);
    }

    fn placement(&self) -> Option<&KeyPlacement> {
        Some(&self.keys)
    }
}
