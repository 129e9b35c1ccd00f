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

use super::orientation::Orientation;
use super::vertex_solve::{SolveScratch, VertexSolve};
use super::{copy_end, Interpolator, LerpedCentroid, Method, MorphPair, Workspace};
use crate::geometry::rotation::{best_rotation, centered, polar, rotate_by, FrameMotion};
use crate::geometry::vector::{add, cross, dot, lerp, scale, Vec3};
use crate::geometry::{self, trig};
use crate::mesh::{Connectivity, EdgeId, FaceId, HalfedgeId};
use std::sync::Arc;

pub struct DgBlendPlan {
    connectivity: Arc<Connectivity>,
    /// Per face: the rotation's axis and angle, and the stretch (columns).
    axis: Vec<Vec3>,
    angle: Vec<f64>,
    stretch: Vec<[Vec3; 3]>,
    solve: VertexSolve,
    orientation: Orientation,
    positions_a: Vec<Vec3>,
    positions_b: Vec<Vec3>,
    centroid: LerpedCentroid,
}

struct Scratch {
    angle: Vec<f64>,
    cos: Vec<f64>,
    sin: Vec<f64>,
    edge_vectors: Vec<Vec3>,
    solve: SolveScratch,
}

type Columns = [Vec3; 3];

fn mat_vec(m: &Columns, v: Vec3) -> Vec3 {
    add(add(scale(m[0], v[0]), scale(m[1], v[1])), scale(m[2], v[2]))
}

/// `Σ x yᵀ` as columns, accumulated.
fn add_outer(m: &mut Columns, x: Vec3, y: Vec3) {
    for (j, column) in m.iter_mut().enumerate() {
        *column = add(*column, scale(x, y[j]));
    }
}

fn inverse(m: &Columns) -> Columns {
    // Columns c0, c1, c2: the inverse's rows are the cross products over det.
    let (c0, c1, c2) = (m[0], m[1], m[2]);
    let det = dot(c0, cross(c1, c2));
    let rows = [cross(c1, c2), cross(c2, c0), cross(c0, c1)].map(|r| scale(r, 1.0 / det));
    // Transpose rows into columns.
    [
        [rows[0][0], rows[1][0], rows[2][0]],
        [rows[0][1], rows[1][1], rows[2][1]],
        [rows[0][2], rows[1][2], rows[2][2]],
    ]
}

fn mat_mul(a: &Columns, b: &Columns) -> Columns {
    [mat_vec(a, b[0]), mat_vec(a, b[1]), mat_vec(a, b[2])]
}

impl DgBlendPlan {
    pub fn new(pair: &MorphPair) -> DgBlendPlan {
        let connectivity = pair.connectivity().clone();
        let c = &*connectivity;
        let (pa, pb) = (pair.a.positions(), pair.b.positions());
        let (ca, _) = centered(pa);
        let (cb, _) = centered(pb);
        let q = best_rotation(&ca, &cb);
        // B with A's global orientation: Qᵀ applied to every vector of B.
        let unturn = |v: Vec3| [dot(q[0], v), dot(q[1], v), dot(q[2], v)];
        let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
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
            let g = mat_mul(&m_ba, &inverse(&m_a));
            let (r, s) = polar(&g);
            let motion = FrameMotion::between(&identity, &r);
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
            positions_b: pb.to_vec(),
            centroid: LerpedCentroid::new(pair),
        }
    }
}

impl Interpolator for DgBlendPlan {
    fn method(&self) -> Method {
        Method::DgBlend
    }

    fn connectivity(&self) -> &Arc<Connectivity> {
        &self.connectivity
    }

    fn workspace(&self) -> Workspace {
        let c = &*self.connectivity;
        Box::new(Scratch {
            angle: vec![0.0; c.face_count()],
            cos: vec![0.0; c.face_count()],
            sin: vec![0.0; c.face_count()],
            edge_vectors: vec![[0.0; 3]; c.edge_count()],
            solve: self.solve.scratch(),
        })
    }

    fn evaluate_with(&self, t: f64, workspace: &mut Workspace, out: &mut [Vec3]) {
        if copy_end(t, &self.positions_a, &self.positions_b, out) {
            return;
        }
        let s = workspace
            .downcast_mut::<Scratch>()
            .expect("a workspace made by this plan");
        let c = &*self.connectivity;
        for (x, &a) in s.angle.iter_mut().zip(&self.angle) {
            *x = t * a;
        }
        trig::cos_sin(&s.angle, &mut s.cos, &mut s.sin);
        let predict = |f: usize, v: Vec3| {
            let stretched = lerp(v, mat_vec(&self.stretch[f], v), t);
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
