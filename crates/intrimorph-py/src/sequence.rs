//! `CoreSequence`: a planned morph through a keyframe sequence (poses of one
//! connectivity at key times), its frames.

use crate::arrays::{frames_array, positions_out};
use crate::errors::{guarded, mesh_error};
use crate::mesh::CoreMesh;
use crate::plan::{plan_options, CachedWorkspace};
use intrimorph_core::interpolate::{self, Interpolator};
use intrimorph_core::parameters::{MorphSequence, SequenceError};
use numpy::{PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// A planned morph through every key of a sequence by one method.
#[pyclass(name = "CoreSequence", module = "intrimorph._core", frozen)]
pub(crate) struct CoreSequence {
    interpolator: Box<dyn Interpolator>,
    times: Vec<f64>,
    /// Scratch memory kept between single evaluations (made on first use).
    workspace: CachedWorkspace,
}

#[pymethods]
impl CoreSequence {
    #[new]
    #[pyo3(signature = (keys, times=None, method="intrinsic", refine=0, normals="frames", volume="lerp", sampling="auto"))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        keys: Vec<PyRef<'_, CoreMesh>>,
        times: Option<Vec<f64>>,
        method: &str,
        refine: usize,
        normals: &str,
        volume: &str,
        sampling: &str,
    ) -> PyResult<CoreSequence> {
        guarded(py, "CoreSequence.new", || {
            let (method, options) = plan_options(method, refine, normals, volume, sampling, false)?;
            let keys = keys.iter().map(|k| k.inner.clone()).collect();
            let sequence = MorphSequence::new(keys, times).map_err(|e| match e {
                SequenceError::Mesh(e) => mesh_error(py, e),
                SequenceError::Times(reason) => PyValueError::new_err(reason),
            })?;
            let interpolator = py
                .detach(|| interpolate::plan_sequence(method, &sequence, options))
                .map_err(|e| mesh_error(py, e))?;
            Ok(CoreSequence {
                interpolator,
                times: sequence.times().as_slice().to_vec(),
                workspace: CachedWorkspace::default(),
            })
        })
    }

    #[getter]
    fn method(&self, py: Python<'_>) -> PyResult<&'static str> {
        guarded(py, "method", || Ok(self.interpolator.method().name()))
    }

    /// As `CorePlan.sampled_frames` (two keys only are ever sampled).
    #[getter]
    fn sampled_frames(&self, py: Python<'_>) -> PyResult<Option<(usize, f64)>> {
        guarded(py, "sampled_frames", || {
            Ok(crate::plan::sampled_frames(&*self.interpolator))
        })
    }

    /// The key times, (n + 1,) float64 from 0 to 1.
    #[getter]
    fn key_times(&self, py: Python<'_>) -> PyResult<Vec<f64>> {
        guarded(py, "key_times", || Ok(self.times.clone()))
    }

    /// Writes the vertex positions at t into `out`, a C-contiguous (V, 3)
    /// float64 array.
    fn evaluate_into(
        &self,
        py: Python<'_>,
        t: f64,
        out: &Bound<'_, PyArray2<f64>>,
    ) -> PyResult<()> {
        guarded(py, "evaluate_into", || {
            let v = self.interpolator.connectivity().vertex_count();
            let mut guard = out.readwrite();
            let positions = positions_out(guard.as_slice_mut(), v)?;
            let interpolator = &*self.interpolator;
            py.detach(|| {
                self.workspace.with(interpolator, |scratch| {
                    interpolator.evaluate_with(t, scratch, positions)
                })
            });
            Ok(())
        })
    }

    /// Vertex positions for every t, (N, V, 3), frames in parallel.
    fn evaluate_frames<'py>(
        &self,
        py: Python<'py>,
        ts: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        guarded(py, "evaluate_frames", || {
            let ts = ts.as_array().to_vec();
            let v = self.interpolator.connectivity().vertex_count();
            let interpolator = &*self.interpolator;
            frames_array(py, ts.len(), v, |frames| {
                interpolate::evaluate_frames(interpolator, &ts, frames)
            })
        })
    }
}
