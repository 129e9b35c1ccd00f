//! `CorePlan`: a planned morph of one pair by one method, its frames and metrics.

use crate::arrays::{frames_array, positions_out};
use crate::correspondence::CoreCorrespondence;
use crate::errors::{guarded, mesh_error};
use crate::mesh::CoreMesh;
use intrimorph_core::geometry::vector::Vec3;
use intrimorph_core::interpolate::{self, Interpolator, Method, Workspace};
use intrimorph_core::interpolate::{Closure, Defects, TwoPhaseForm, VolumeTarget};
use intrimorph_core::metrics::{keys, MeasureOptions, MetricsPlan};
use intrimorph_core::parameters::MorphPair;
use numpy::{PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Scratch memory kept between single evaluations of one plan, made on first
/// use, so that evaluating one t from Python allocates nothing after the first.
#[derive(Default)]
pub(crate) struct CachedWorkspace(std::sync::Mutex<Option<Workspace>>);

impl CachedWorkspace {
    /// Runs `evaluate` with the cached workspace of `interpolator`; a
    /// concurrent caller makes its own instead of waiting.
    pub(crate) fn with(
        &self,
        interpolator: &dyn Interpolator,
        evaluate: impl FnOnce(&mut Workspace),
    ) {
        let mut own = None;
        let mut cached = self.0.try_lock().ok();
        let scratch = match cached.as_deref_mut() {
            Some(slot) => slot.get_or_insert_with(|| interpolator.workspace()),
            None => own.insert(interpolator.workspace()),
        };
        evaluate(scratch);
    }
}

/// The method and the plan options as Python passes them (names), parsed
/// once for pairs, general correspondences and sequences; a `ValueError`
/// naming the choices for an unknown name.
pub(crate) fn plan_options(
    method: &str,
    refine: usize,
    normals: &str,
    volume: &str,
    sampling: &str,
    contacts: bool,
) -> PyResult<(Method, interpolate::PlanOptions)> {
    let method: Method = method.parse().map_err(PyValueError::new_err)?;
    let normals = match normals {
        "frames" => TwoPhaseForm::Frames,
        "thesis" => TwoPhaseForm::Thesis,
        other => {
            return Err(PyValueError::new_err(format!(
                "unknown normals '{other}': choose frames or thesis"
            )))
        }
    };
    let volume: VolumeTarget = volume.parse().map_err(PyValueError::new_err)?;
    let sampling: interpolate::Sampling = sampling.parse().map_err(PyValueError::new_err)?;
    let options = interpolate::PlanOptions {
        refine,
        normals,
        volume,
        sampling,
        contacts,
    };
    Ok((method, options))
}

/// [`Interpolator::sampled_frames`] as Python takes it: (intervals, deviation).
pub(crate) fn sampled_frames(interpolator: &dyn Interpolator) -> Option<(usize, f64)> {
    interpolator
        .sampled_frames()
        .map(|s| (s.intervals, s.deviation))
}

/// A planned morph of one pair by one method.
#[pyclass(name = "CorePlan", module = "intrimorph._core", frozen)]
pub(crate) struct CorePlan {
    pub(crate) interpolator: Box<dyn Interpolator>,
    pub(crate) pair: MorphPair,
    /// The references of the metrics, made on first use (a plan that is
    /// only evaluated does not pay for them).
    pub(crate) metrics: std::sync::OnceLock<MetricsPlan>,
    /// Scratch memory kept between single evaluations (made on first use).
    pub(crate) workspace: CachedWorkspace,
}

impl CorePlan {
    /// A plan of `interpolator` for `pair`, the metrics and scratch made later.
    fn from_parts(interpolator: Box<dyn Interpolator>, pair: MorphPair) -> CorePlan {
        CorePlan {
            interpolator,
            pair,
            metrics: std::sync::OnceLock::new(),
            workspace: CachedWorkspace::default(),
        }
    }
}

#[pymethods]
impl CorePlan {
    #[new]
    #[pyo3(signature = (a, b, method, refine=0, normals="frames", volume="lerp", sampling="auto", contacts=false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        a: &CoreMesh,
        b: &CoreMesh,
        method: &str,
        refine: usize,
        normals: &str,
        volume: &str,
        sampling: &str,
        contacts: bool,
    ) -> PyResult<CorePlan> {
        guarded(py, "CorePlan.new", || {
            let (method, options) =
                plan_options(method, refine, normals, volume, sampling, contacts)?;
            let pair =
                MorphPair::new(a.inner.clone(), b.inner.clone()).map_err(|e| mesh_error(py, e))?;
            let interpolator = py
                .detach(|| interpolate::plan_with(method, &pair, options))
                .map_err(|e| mesh_error(py, e))?;
            Ok(CorePlan::from_parts(interpolator, pair))
        })
    }

    /// A plan under a general correspondence: between the super-graph's
    /// node values on A and on B (thesis ch. 6.5).
    #[staticmethod]
    #[pyo3(signature = (correspondence, method, refine=0, volume="lerp", sampling="auto"))]
    fn general(
        py: Python<'_>,
        correspondence: &CoreCorrespondence,
        method: &str,
        refine: usize,
        volume: &str,
        sampling: &str,
    ) -> PyResult<CorePlan> {
        guarded(py, "general", || {
            let (method, options) =
                plan_options(method, refine, "frames", volume, sampling, false)?;
            let (c, a, b) = (&correspondence.inner, &correspondence.a, &correspondence.b);
            let (interpolator, pair) = py
                .detach(|| interpolate::plan_general(method, c, a, b, options))
                .map_err(|e| mesh_error(py, e))?;
            Ok(CorePlan::from_parts(interpolator, pair))
        })
    }

    /// The start and end node values (M_A, M_B) on the plan's connectivity.
    fn ends(&self, py: Python<'_>) -> PyResult<(CoreMesh, CoreMesh)> {
        guarded(py, "ends", || {
            Ok({
                (
                    CoreMesh {
                        inner: self.pair.a.clone(),
                    },
                    CoreMesh {
                        inner: self.pair.b.clone(),
                    },
                )
            })
        })
    }

    #[getter]
    fn method(&self, py: Python<'_>) -> PyResult<&'static str> {
        guarded(py, "method", || Ok(self.interpolator.method().name()))
    }

    /// For frames sampled in the plan, the intervals between the samples and
    /// the estimated largest distance of a frame's vertex from the
    /// reconstructed frame's over the keys' size; `None` when every frame is
    /// reconstructed.
    #[getter]
    fn sampled_frames(&self, py: Python<'_>) -> PyResult<Option<(usize, f64)>> {
        guarded(py, "sampled_frames", || {
            Ok(sampled_frames(&*self.interpolator))
        })
    }

    /// Writes the vertex positions of M(t) into `out`, a C-contiguous (V, 3)
    /// float64 array; with `volume`, the in-between is given that volume
    /// (plans that correct the volume; the others ignore it).
    #[pyo3(signature = (t, out, volume=None))]
    fn evaluate_into(
        &self,
        py: Python<'_>,
        t: f64,
        out: &Bound<'_, PyArray2<f64>>,
        volume: Option<f64>,
    ) -> PyResult<()> {
        guarded(py, "evaluate_into", || {
            let v = self.interpolator.connectivity().vertex_count();
            let mut guard = out.readwrite();
            let positions = positions_out(guard.as_slice_mut(), v)?;
            let interpolator = &*self.interpolator;
            py.detach(|| {
                self.workspace.with(interpolator, |scratch| match volume {
                    Some(v) => interpolator.evaluate_to_volume(t, v, scratch, positions),
                    None => interpolator.evaluate_with(t, scratch, positions),
                })
            });
            Ok(())
        })
    }

    /// Vertex positions for every t, (N, V, 3), frames in parallel; with
    /// `volumes` (N,), each frame is given its volume (as `evaluate_into`).
    #[pyo3(signature = (ts, volumes=None))]
    fn evaluate_frames<'py>(
        &self,
        py: Python<'py>,
        ts: PyReadonlyArray1<'_, f64>,
        volumes: Option<PyReadonlyArray1<'_, f64>>,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        guarded(py, "evaluate_frames", || {
            let ts = ts.as_array().to_vec();
            let volumes = volumes.map(|v| v.as_array().to_vec());
            if volumes.as_ref().is_some_and(|v| v.len() != ts.len()) {
                return Err(PyValueError::new_err("volumes must have one value per t"));
            }
            let v = self.interpolator.connectivity().vertex_count();
            let interpolator = &*self.interpolator;
            frames_array(py, ts.len(), v, |frames| match &volumes {
                Some(v) => interpolate::evaluate_frames_to_volumes(interpolator, &ts, v, frames),
                None => interpolate::evaluate_frames(interpolator, &ts, frames),
            })
        })
    }

    /// Per-frame metrics of frames (N, V, 3) at times ts (N,): a list of
    /// dicts with the keys of metrics.json. `self_intersections` adds the
    /// count of self-intersecting face pairs, `closure` the closure error of
    /// averaging methods and the plane defects of the plane-based ones (None
    /// for the others).
    #[pyo3(signature = (ts, frames, self_intersections=false, closure=false))]
    fn measure<'py>(
        &self,
        py: Python<'py>,
        ts: PyReadonlyArray1<'_, f64>,
        frames: numpy::PyReadonlyArray3<'_, f64>,
        self_intersections: bool,
        closure: bool,
    ) -> PyResult<Vec<Bound<'py, PyDict>>> {
        guarded(py, "measure", || {
            let ts = ts.as_array().to_vec();
            let flat = frames
                .as_slice()
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            let v = self.interpolator.connectivity().vertex_count();
            if flat.len() != ts.len() * v * 3 {
                return Err(PyValueError::new_err(
                    "frames must have shape (len(ts), V, 3)",
                ));
            }
            let positions: &[Vec3] = flat.as_chunks::<3>().0;
            let (metrics, pair, interpolator) = (&self.metrics, &self.pair, &*self.interpolator);
            let options = MeasureOptions { self_intersections };
            let (measured, closures, defects) = py.detach(|| {
                let measured = metrics
                    .get_or_init(|| MetricsPlan::new(pair))
                    .measure_frames(&ts, positions, options);
                let closures: Vec<Option<Closure>> = if closure {
                    ts.iter().map(|&t| interpolator.closure(t)).collect()
                } else {
                    vec![None; ts.len()]
                };
                let defects: Vec<Option<Defects>> = if closure {
                    ts.iter().map(|&t| interpolator.defects(t)).collect()
                } else {
                    vec![None; ts.len()]
                };
                (measured, closures, defects)
            });
            measured
                .iter()
                .zip(&closures)
                .zip(&defects)
                .map(|((m, c), defect)| {
                    let d = PyDict::new(py);
                    d.set_item(keys::T, m.t)?;
                    d.set_item(keys::VOLUME, m.volume)?;
                    d.set_item(keys::VOLUME_LERP, m.volume_lerp)?;
                    d.set_item(keys::VOLUME_RATIO, m.volume_ratio())?;
                    d.set_item(keys::AREA, m.area)?;
                    d.set_item(keys::MEAN_EDGE_ERROR, m.mean_edge_error)?;
                    d.set_item(keys::MAX_EDGE_ERROR, m.max_edge_error)?;
                    d.set_item(keys::MEAN_DIHEDRAL_ERROR, m.mean_dihedral_error)?;
                    d.set_item(keys::MAX_DIHEDRAL_ERROR, m.max_dihedral_error)?;
                    d.set_item(keys::MEAN_INTERIOR_ANGLE_ERROR, m.mean_interior_angle_error)?;
                    d.set_item(keys::MAX_INTERIOR_ANGLE_ERROR, m.max_interior_angle_error)?;
                    d.set_item(keys::MAX_FACE_NONPLANARITY, m.max_face_nonplanarity)?;
                    if let Some(count) = m.self_intersections {
                        d.set_item(keys::SELF_INTERSECTIONS, count)?;
                    }
                    if closure {
                        let value = |f: fn(&Closure) -> f64| c.as_ref().map(f);
                        d.set_item(keys::CLOSURE_NORMAL_MEAN, value(|c| c.normal_mean))?;
                        d.set_item(keys::CLOSURE_NORMAL_MAX, value(|c| c.normal_max))?;
                        d.set_item(keys::CLOSURE_VERTEX_MEAN, value(|c| c.vertex_mean))?;
                        d.set_item(keys::CLOSURE_VERTEX_MAX, value(|c| c.vertex_max))?;
                        let value = |f: fn(&Defects) -> f64| defect.as_ref().map(f);
                        d.set_item(keys::VERTEX_DEFECT_MEAN, value(|d| d.vertex_mean))?;
                        d.set_item(keys::VERTEX_DEFECT_MAX, value(|d| d.vertex_max))?;
                        let value = |f: fn(&Defects) -> Option<f64>| defect.as_ref().and_then(f);
                        d.set_item(keys::AREA_RESIDUAL_MEAN, value(|d| d.area_mean))?;
                        d.set_item(keys::AREA_RESIDUAL_MAX, value(|d| d.area_max))?;
                        d.set_item(keys::AREA_CLOSURE_CHANGE, value(|d| d.area_correction))?;
                        let converged = defect
                            .as_ref()
                            .filter(|d| d.area_max.is_some())
                            .map(|d| d.converged);
                        d.set_item(keys::AREA_CONVERGED, converged)?;
                    }
                    Ok(d)
                })
                .collect()
        })
    }
}
