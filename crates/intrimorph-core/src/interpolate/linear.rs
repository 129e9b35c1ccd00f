//! The linear vertex path, `v(t) = (1 − t) v^A + t v^B` (thesis ch. 2.3.1 a).
//! The baseline every per-vertex morph uses; it shrinks and can turn a
//! shape inside out when parts rotate (thesis Fig. 2.4). Through more keys
//! it is the same blend between consecutive keys, piecewise linear in t:
//! what chained shape keys (Blender's) do.

use super::{Method, MorphPair, Plan};
use crate::geometry::vector::{lerp_scalar, Vec3};
use crate::mesh::Connectivity;
use crate::parameters::{KeyTimes, MorphSequence};
use std::sync::Arc;

pub struct LinearPlan {
    connectivity: Arc<Connectivity>,
    times: KeyTimes,
    /// Every key's coordinates, flattened.
    keys: Vec<Vec<f64>>,
}

impl LinearPlan {
    pub fn new(pair: &MorphPair) -> LinearPlan {
        LinearPlan::through(&MorphSequence::of_pair(pair))
    }

    pub fn through(sequence: &MorphSequence) -> LinearPlan {
        LinearPlan {
            connectivity: sequence.connectivity().clone(),
            times: sequence.times().clone(),
            keys: sequence
                .keys()
                .iter()
                .map(|k| k.positions().as_flattened().to_vec())
                .collect(),
        }
    }
}

impl Plan for LinearPlan {
    type Scratch = ();
    fn method(&self) -> Method {
        Method::Linear
    }
    fn connectivity(&self) -> &Arc<Connectivity> {
        &self.connectivity
    }
    fn scratch(&self) {}
    fn evaluate(&self, t: f64, _scratch: &mut (), out: &mut [Vec3]) {
        let (j, s) = self.times.locate(t);
        let out = out.as_flattened_mut();
        for ((o, &a), &b) in out.iter_mut().zip(&self.keys[j]).zip(&self.keys[j + 1]) {
            *o = lerp_scalar(a, b, s);
        }
    }
}
