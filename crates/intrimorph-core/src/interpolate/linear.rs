//! The linear vertex path, `v(t) = (1 − t) v^A + t v^B` (thesis ch. 2.3.1 a).
//! The baseline every per-vertex morph uses; it shrinks and can turn a
//! shape inside out when parts rotate (thesis Fig. 2.4).

use super::{Interpolator, Method, MorphPair, Workspace};
use crate::geometry::vector::{lerp_scalar, Vec3};
use crate::mesh::Connectivity;
use std::sync::Arc;

pub struct LinearPlan {
    connectivity: Arc<Connectivity>,
    a: Vec<f64>,
    b: Vec<f64>,
}

impl LinearPlan {
    pub fn new(pair: &MorphPair) -> LinearPlan {
        LinearPlan {
            connectivity: pair.connectivity().clone(),
            a: pair.a.positions().as_flattened().to_vec(),
            b: pair.b.positions().as_flattened().to_vec(),
        }
    }
}

impl Interpolator for LinearPlan {
    fn method(&self) -> Method {
        Method::Linear
    }
    fn connectivity(&self) -> &Arc<Connectivity> {
        &self.connectivity
    }
    fn evaluate_with(&self, t: f64, _workspace: &mut Workspace, out: &mut [Vec3]) {
        let out = out.as_flattened_mut();
        for ((o, &a), &b) in out.iter_mut().zip(&self.a).zip(&self.b) {
            *o = lerp_scalar(a, b, t);
        }
    }
}
