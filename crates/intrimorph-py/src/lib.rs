//! Thin PyO3 wrappers around intrimorph-core: numpy in and out, errors
//! mapped to the Python exception hierarchy of `intrimorph.errors`, the
//! GIL released for all work that scales with mesh size. No algorithm
//! lives here.

use intrimorph_core::correspondence::search::{ShapeMetric, Stiffness};
use intrimorph_core::correspondence::{Correspondence, CorrespondenceError, Side, SurfacePoint};
use intrimorph_core::geometry::vector::Vec3;
use intrimorph_core::interpolate::{self, Interpolator, Method, Workspace};
use intrimorph_core::interpolate::{Closure, Defects, TwoPhaseForm, VolumeTarget};
use intrimorph_core::mesh::{triangulate_faces, FaceId, Mesh, MeshError, VertexId};
use intrimorph_core::metrics::{intersections, keys, MeasureOptions, MetricsPlan};
use intrimorph_core::metrics::{MetricRole, Worst, METRIC_KEYS};
use intrimorph_core::parameters::MorphPair;
use numpy::ndarray::{Array1, Array2};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Arc;

/// Raises the `intrimorph.errors` exception for a core mesh error.
fn mesh_error(py: Python<'_>, error: MeshError) -> PyErr {
    python_error(py, "_from_core", error.rule(), error.to_string())
}

/// The exception that the factory `factory` of `intrimorph.errors` makes for
/// the broken `rule` and its message (or the error of getting there).
fn python_error(py: Python<'_>, factory: &str, rule: &str, message: String) -> PyErr {
    let raised = py
        .import("intrimorph.errors")
        .and_then(|module| module.getattr(factory)?.call1((rule, message)));
    match raised {
        Ok(instance) => PyErr::from_value(instance),
        Err(e) => e,
    }
}

/// Where and why the engine's first unreported panic happened (its hook's
/// record, read by [`guarded`]: the payload alone has no location).
static LAST_PANIC: std::sync::Mutex<Option<String>> = std::sync::Mutex::new(None);

/// Runs the work of the entry point `entry` and turns a panic in it (on this
/// thread or on a worker it waits for) into `intrimorph.errors.InternalError`:
/// a pyo3 `PanicException` derives from `BaseException`, so it would escape
/// every `except Exception` and end the caller's program.
fn guarded<T>(py: Python<'_>, entry: &str, work: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(work)) {
        Ok(result) => result,
        Err(payload) => {
            let recorded = LAST_PANIC.lock().ok().and_then(|mut last| last.take());
            let message = recorded.unwrap_or_else(|| {
                payload
                    .downcast_ref::<&str>()
                    .map(|m| m.to_string())
                    .or_else(|| payload.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "a panic without a message".to_string())
            });
            let message = format!(
                "internal error in the engine ({entry}): {}. This is a bug in intrimorph: \
                 please report it with the input files",
                message.replace('\n', " ")
            );
            Err(python_error(py, "_from_core", "internal", message))
        }
    }
}

/// Records a panic's message and location for [`guarded`] instead of
/// printing it: the caller gets one `InternalError` that says it all. The
/// first panic is kept until [`guarded`] reports it: a worker's panic is the
/// cause, a panic that the waiting thread raises about it only follows.
fn record_panics() {
    std::panic::set_hook(Box::new(|info| {
        if let Ok(mut last) = LAST_PANIC.lock() {
            last.get_or_insert_with(|| info.to_string());
        }
    }));
}

fn to_positions(array: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<Vec3>> {
    let view = array.as_array();
    if view.ncols() != 3 {
        return Err(PyValueError::new_err(format!(
            "positions must have shape (n, 3), got (n, {})",
            view.ncols()
        )));
    }
    Ok(view
        .rows()
        .into_iter()
        .map(|r| [r[0], r[1], r[2]])
        .collect())
}

fn vec3_array<'py>(py: Python<'py>, values: &[Vec3]) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_vec((values.len(), 3), values.as_flattened().to_vec())
        .expect("n × 3 values")
        .into_pyarray(py)
}

fn f64_array<'py>(py: Python<'py>, values: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, values)
}

type IndexArrays<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
);

/// A validated mesh held by the engine (wrapped by `intrimorph.Mesh`).
#[pyclass(name = "CoreMesh", module = "intrimorph._core", frozen)]
struct CoreMesh {
    inner: Arc<Mesh>,
}

#[pymethods]
impl CoreMesh {
    /// Builds and validates a mesh; returns (mesh, flipped).
    #[staticmethod]
    fn build(
        py: Python<'_>,
        positions: PyReadonlyArray2<'_, f64>,
        face_offsets: PyReadonlyArray1<'_, i64>,
        face_vertices: PyReadonlyArray1<'_, i64>,
    ) -> PyResult<(CoreMesh, bool)> {
        guarded(py, "build", || {
            let positions = to_positions(&positions)?;
            let offsets = face_offsets.as_array().to_vec();
            let vertices = face_vertices.as_array().to_vec();
            let built = py.detach(move || Mesh::from_csr(positions, &offsets, &vertices));
            match built {
                Ok((mesh, report)) => Ok((
                    CoreMesh {
                        inner: Arc::new(mesh),
                    },
                    report.flipped,
                )),
                Err(e) => Err(mesh_error(py, e)),
            }
        })
    }

    /// The same connectivity with other positions (geometric checks only).
    fn with_positions(
        &self,
        py: Python<'_>,
        positions: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<CoreMesh> {
        guarded(py, "with_positions", || {
            let positions = to_positions(&positions)?;
            let connectivity = self.inner.connectivity().clone();
            match py.detach(move || Mesh::with_connectivity(connectivity, positions)) {
                Ok(mesh) => Ok(CoreMesh {
                    inner: Arc::new(mesh),
                }),
                Err(e) => Err(mesh_error(py, e)),
            }
        })
    }

    fn same_connectivity(&self, py: Python<'_>, other: &CoreMesh) -> PyResult<bool> {
        guarded(py, "same_connectivity", || {
            Ok({
                let (a, b) = (self.inner.connectivity(), other.inner.connectivity());
                Arc::ptr_eq(a, b) || a == b
            })
        })
    }

    #[getter]
    fn vertex_count(&self, py: Python<'_>) -> PyResult<usize> {
        guarded(py, "vertex_count", || Ok(self.inner.vertex_count()))
    }
    #[getter]
    fn face_count(&self, py: Python<'_>) -> PyResult<usize> {
        guarded(py, "face_count", || Ok(self.inner.face_count()))
    }
    #[getter]
    fn edge_count(&self, py: Python<'_>) -> PyResult<usize> {
        guarded(py, "edge_count", || Ok(self.inner.edge_count()))
    }
    #[getter]
    fn halfedge_count(&self, py: Python<'_>) -> PyResult<usize> {
        guarded(py, "halfedge_count", || {
            Ok(self.inner.connectivity().halfedge_count())
        })
    }
    #[getter]
    fn euler_characteristic(&self, py: Python<'_>) -> PyResult<i64> {
        guarded(py, "euler_characteristic", || {
            Ok(self.inner.connectivity().euler_characteristic())
        })
    }
    #[getter]
    fn volume(&self, py: Python<'_>) -> PyResult<f64> {
        guarded(py, "volume", || Ok(self.inner.volume()))
    }
    #[getter]
    fn surface_area(&self, py: Python<'_>) -> PyResult<f64> {
        guarded(py, "surface_area", || Ok(self.inner.surface_area()))
    }
    #[getter]
    fn centroid(&self, py: Python<'_>) -> PyResult<(f64, f64, f64)> {
        guarded(py, "centroid", || {
            Ok({
                let c = self.inner.centroid();
                (c[0], c[1], c[2])
            })
        })
    }
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guarded(py, "positions", || {
            Ok(vec3_array(py, self.inner.positions()))
        })
    }
    fn face_offsets<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<i64>>> {
        guarded(py, "face_offsets", || {
            Ok({
                let c = self.inner.connectivity();
                Array1::from_iter(c.face_offsets().iter().map(|&o| o as i64)).into_pyarray(py)
            })
        })
    }
    fn face_vertices<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<i64>>> {
        guarded(py, "face_vertices", || {
            Ok({
                let c = self.inner.connectivity();
                Array1::from_iter(c.all_face_vertices().iter().map(|&v| v as i64)).into_pyarray(py)
            })
        })
    }
    /// (E, 2) vertex pairs, smaller index first.
    fn edges<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i64>>> {
        guarded(py, "edges", || {
            Ok({
                let c = self.inner.connectivity();
                let mut flat = Vec::with_capacity(2 * c.edge_count());
                for e in 0..c.edge_count() {
                    let (a, b) = c.edge_vertices(intrimorph_core::EdgeId::new(e));
                    flat.push(a.0 as i64);
                    flat.push(b.0 as i64);
                }
                Array2::from_shape_vec((c.edge_count(), 2), flat)
                    .expect("E × 2")
                    .into_pyarray(py)
            })
        })
    }
    /// (E, 2) faces of each edge: the face of the edge's half-edge that
    /// starts at the smaller vertex, then the other face.
    fn edge_faces<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i64>>> {
        guarded(py, "edge_faces", || {
            Ok({
                let c = self.inner.connectivity();
                let mut flat = Vec::with_capacity(2 * c.edge_count());
                for e in 0..c.edge_count() {
                    let h = c.edge_halfedge(intrimorph_core::EdgeId::new(e));
                    flat.push(c.face(h).0 as i64);
                    flat.push(c.face(c.twin(h)).0 as i64);
                }
                Array2::from_shape_vec((c.edge_count(), 2), flat)
                    .expect("E × 2")
                    .into_pyarray(py)
            })
        })
    }
    fn face_normals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guarded(py, "face_normals", || {
            Ok({
                let m = &self.inner;
                vec3_array(py, py.detach(|| m.face_normals()))
            })
        })
    }
    fn face_areas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guarded(py, "face_areas", || {
            Ok({
                let m = &self.inner;
                f64_array(py, py.detach(|| m.face_areas()))
            })
        })
    }
    fn edge_lengths<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guarded(py, "edge_lengths", || {
            Ok({
                let m = &self.inner;
                f64_array(py, py.detach(|| m.edge_lengths()))
            })
        })
    }
    fn dihedral_angles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guarded(py, "dihedral_angles", || {
            Ok({
                let m = &self.inner;
                f64_array(py, py.detach(|| m.dihedral_angles()))
            })
        })
    }
    fn interior_angles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guarded(py, "interior_angles", || {
            Ok({
                let m = &self.inner;
                f64_array(py, py.detach(|| m.interior_angles()))
            })
        })
    }
    fn outface_normals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guarded(py, "outface_normals", || {
            Ok({
                let m = &self.inner;
                vec3_array(py, py.detach(|| m.outface_normals()))
            })
        })
    }
    fn face_nonplanarities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guarded(py, "face_nonplanarities", || {
            Ok({
                let m = &self.inner;
                f64_array(py, py.detach(|| m.face_nonplanarities()))
            })
        })
    }

    /// (k, 2) face pairs that intersect other than where they meet.
    fn self_intersections<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i64>>> {
        guarded(py, "self_intersections", || {
            Ok({
                let m = &self.inner;
                let pairs = py.detach(|| {
                    intersections::intersecting_face_pairs(m.connectivity(), m.positions())
                });
                let flat: Vec<i64> = pairs
                    .iter()
                    .flat_map(|&(a, b)| [a as i64, b as i64])
                    .collect();
                Array2::from_shape_vec((pairs.len(), 2), flat)
                    .expect("k × 2")
                    .into_pyarray(py)
            })
        })
    }

    /// Splits the faces where `split` is true into triangles (chosen in this
    /// mesh's positions); returns (face_offsets, face_vertices, source_face).
    fn triangulate<'py>(
        &self,
        py: Python<'py>,
        split: PyReadonlyArray1<'_, bool>,
    ) -> PyResult<IndexArrays<'py>> {
        guarded(py, "triangulate", || {
            let split = split.as_array().to_vec();
            if split.len() != self.inner.face_count() {
                return Err(PyValueError::new_err(format!(
                    "split must have one entry per face ({}), got {}",
                    self.inner.face_count(),
                    split.len()
                )));
            }
            let m = &self.inner;
            let t = py.detach(|| triangulate_faces(m.connectivity(), m.positions(), &split));
            let source: Vec<i64> = t.source_face.iter().map(|&f| f as i64).collect();
            Ok((
                t.face_offsets.into_pyarray(py),
                t.face_vertices.into_pyarray(py),
                source.into_pyarray(py),
            ))
        })
    }
}

/// A planned morph of one pair by one method.
#[pyclass(name = "CorePlan", module = "intrimorph._core", frozen)]
struct CorePlan {
    interpolator: Box<dyn Interpolator>,
    pair: MorphPair,
    /// The references of the metrics, made on first use (a plan that is
    /// only evaluated does not pay for them).
    metrics: std::sync::OnceLock<MetricsPlan>,
    /// Scratch memory kept between single evaluations (made on first use).
    workspace: std::sync::Mutex<Option<Workspace>>,
}

impl CorePlan {
    /// A plan of `interpolator` for `pair`, the metrics and scratch made later.
    fn from_parts(interpolator: Box<dyn Interpolator>, pair: MorphPair) -> CorePlan {
        CorePlan {
            interpolator,
            pair,
            metrics: std::sync::OnceLock::new(),
            workspace: std::sync::Mutex::new(None),
        }
    }
}

#[pymethods]
impl CorePlan {
    #[new]
    #[pyo3(signature = (a, b, method, refine=0, normals="frames", volume="lerp"))]
    fn new(
        py: Python<'_>,
        a: &CoreMesh,
        b: &CoreMesh,
        method: &str,
        refine: usize,
        normals: &str,
        volume: &str,
    ) -> PyResult<CorePlan> {
        guarded(py, "CorePlan.new", || {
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
            let options = interpolate::PlanOptions {
                refine,
                normals,
                volume,
            };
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
    #[pyo3(signature = (correspondence, method, refine=0, volume="lerp"))]
    fn general(
        py: Python<'_>,
        correspondence: &CoreCorrespondence,
        method: &str,
        refine: usize,
        volume: &str,
    ) -> PyResult<CorePlan> {
        guarded(py, "general", || {
            let method: Method = method.parse().map_err(PyValueError::new_err)?;
            let options = interpolate::PlanOptions {
                refine,
                volume: volume.parse().map_err(PyValueError::new_err)?,
                ..Default::default()
            };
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
            let flat = guard.as_slice_mut().map_err(|_| {
                PyValueError::new_err("out must be a C-contiguous (V, 3) float64 array")
            })?;
            if flat.len() != 3 * v {
                return Err(PyValueError::new_err(format!(
                    "out must have shape ({v}, 3)"
                )));
            }
            let positions: &mut [Vec3] = flat.as_chunks_mut::<3>().0;
            let interpolator = &*self.interpolator;
            let workspace = &self.workspace;
            py.detach(|| {
                // A concurrent caller makes its own workspace instead of waiting.
                let mut own = None;
                let mut cached = workspace.try_lock().ok();
                let scratch = match cached.as_deref_mut() {
                    Some(slot) => slot.get_or_insert_with(|| interpolator.workspace()),
                    None => own.insert(interpolator.workspace()),
                };
                match volume {
                    Some(v) => interpolator.evaluate_to_volume(t, v, scratch, positions),
                    None => interpolator.evaluate_with(t, scratch, positions),
                }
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
            let out = PyArray3::<f64>::zeros(py, [ts.len(), v, 3], false);
            {
                let mut guard = out.readwrite();
                let flat = guard
                    .as_slice_mut()
                    .map_err(|e| PyValueError::new_err(e.to_string()))?;
                let frames: &mut [Vec3] = flat.as_chunks_mut::<3>().0;
                let interpolator = &*self.interpolator;
                py.detach(|| match &volumes {
                    Some(v) => {
                        interpolate::evaluate_frames_to_volumes(interpolator, &ts, v, frames)
                    }
                    None => interpolate::evaluate_frames(interpolator, &ts, frames),
                });
            }
            Ok(out)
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

/// Raises `intrimorph.errors.CorrespondenceError` for a core correspondence error.
fn correspondence_error(py: Python<'_>, error: CorrespondenceError) -> PyErr {
    python_error(
        py,
        "_correspondence_from_core",
        error.rule(),
        error.to_string(),
    )
}

/// A surface point from its Python form: ("vertex", v), ("edge", from, to,
/// s) or ("face", f, [weights]).
fn surface_point(item: &Bound<'_, PyAny>) -> PyResult<SurfacePoint> {
    let kind: String = item.get_item(0)?.extract()?;
    Ok(match kind.as_str() {
        "vertex" => SurfacePoint::Vertex(VertexId(item.get_item(1)?.extract()?)),
        "edge" => SurfacePoint::Edge {
            from: VertexId(item.get_item(1)?.extract()?),
            to: VertexId(item.get_item(2)?.extract()?),
            s: item.get_item(3)?.extract()?,
        },
        "face" => SurfacePoint::Face {
            face: FaceId(item.get_item(1)?.extract()?),
            weights: item.get_item(2)?.extract()?,
        },
        other => {
            return Err(PyValueError::new_err(format!(
                "unknown surface point kind '{other}': vertex, edge or face"
            )))
        }
    })
}

/// Faces as int64 CSR: offsets and vertices.
type FacesCsr<'py> = (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>);

/// A validated general correspondence (wrapped by
/// `intrimorph.Correspondence`).
#[pyclass(name = "CoreCorrespondence", module = "intrimorph._core", frozen)]
struct CoreCorrespondence {
    inner: Correspondence,
    a: Arc<Mesh>,
    b: Arc<Mesh>,
}

#[pymethods]
impl CoreCorrespondence {
    /// Checks the super-graph (vertex count and faces as CSR) and both maps
    /// (lists of surface points, one per super-graph vertex).
    #[new]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        vertex_count: usize,
        face_offsets: PyReadonlyArray1<'_, i64>,
        face_vertices: PyReadonlyArray1<'_, i64>,
        to_a: Vec<Bound<'_, PyAny>>,
        to_b: Vec<Bound<'_, PyAny>>,
        a: &CoreMesh,
        b: &CoreMesh,
    ) -> PyResult<CoreCorrespondence> {
        guarded(py, "CoreCorrespondence.new", || {
            let offsets = face_offsets.as_array().to_vec();
            let vertices = face_vertices.as_array().to_vec();
            let to_a = to_a
                .iter()
                .map(surface_point)
                .collect::<PyResult<Vec<_>>>()?;
            let to_b = to_b
                .iter()
                .map(surface_point)
                .collect::<PyResult<Vec<_>>>()?;
            let (ma, mb) = (a.inner.clone(), b.inner.clone());
            let built = py.detach(|| {
                Correspondence::new(vertex_count, &offsets, &vertices, to_a, to_b, &ma, &mb)
            });
            match built {
                Ok(inner) => Ok(CoreCorrespondence {
                    inner,
                    a: ma,
                    b: mb,
                }),
                Err(e) => Err(correspondence_error(py, e)),
            }
        })
    }

    /// (M, 3) float64: the super-graph's vertices on A ("a") or on B ("b").
    fn positions<'py>(&self, py: Python<'py>, side: &str) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guarded(py, "CoreCorrespondence.positions", || {
            let positions = match side {
                "a" => self.inner.positions(Side::A, &self.a),
                "b" => self.inner.positions(Side::B, &self.b),
                other => {
                    return Err(PyValueError::new_err(format!(
                        "side must be 'a' or 'b', got {other:?}"
                    )))
                }
            };
            Ok(vec3_array(py, &positions))
        })
    }

    /// The super-graph's face offsets and face vertices (int64 CSR).
    fn super_graph<'py>(&self, py: Python<'py>) -> PyResult<FacesCsr<'py>> {
        guarded(py, "super_graph", || {
            Ok({
                let c = self.inner.super_graph();
                let offsets: Vec<i64> = c.face_offsets().iter().map(|&o| o as i64).collect();
                let vertices: Vec<i64> = c.all_face_vertices().iter().map(|&v| v as i64).collect();
                (
                    numpy::PyArray1::from_vec(py, offsets),
                    numpy::PyArray1::from_vec(py, vertices),
                )
            })
        })
    }
}

/// A surface point in its Python form (the inverse of [`surface_point`]).
fn surface_point_object<'py>(py: Python<'py>, point: &SurfacePoint) -> PyResult<Bound<'py, PyAny>> {
    Ok(match point {
        SurfacePoint::Vertex(v) => ("vertex", v.0).into_pyobject(py)?.into_any(),
        SurfacePoint::Edge { from, to, s } => {
            ("edge", from.0, to.0, *s).into_pyobject(py)?.into_any()
        }
        SurfacePoint::Face { face, weights } => ("face", face.0, weights.clone())
            .into_pyobject(py)?
            .into_any(),
    })
}

type Corresponded<'py> = (
    CoreCorrespondence,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Vec<Bound<'py, PyAny>>,
    Vec<Bound<'py, PyAny>>,
    Bound<'py, pyo3::types::PyDict>,
);

/// The common mesh of two meshes of any connectivity (embedding, alignment,
/// exact overlay): the correspondence, its faces (CSR), both maps in their
/// Python form, and a report of the steps. With `preimages` ((V_B, 3) int64
/// A vertices and (V_B, 3) float64 weights: each B vertex's point on A), B's
/// embedding is A's through that map, untangled, instead of B's own aligned.
#[pyfunction]
#[pyo3(signature = (a, b, iterations, features=Vec::new(), snap=None, preimages=None))]
fn correspond<'py>(
    py: Python<'py>,
    a: &CoreMesh,
    b: &CoreMesh,
    iterations: usize,
    features: Vec<(u32, u32)>,
    snap: Option<f64>,
    preimages: Option<(PyReadonlyArray2<'py, i64>, PyReadonlyArray2<'py, f64>)>,
) -> PyResult<Corresponded<'py>> {
    guarded(py, "correspond", || {
        use intrimorph_core::common_mesh::{self, CommonError};
        if let Some(epsilon) = snap {
            if !(epsilon > 0.0 && epsilon <= 1.0) {
                return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "snap must lie in (0, 1] (a fraction of an edge; 1 snaps everything), got {epsilon}"
            )));
            }
        }
        let (ma, mb) = (a.inner.clone(), b.inner.clone());
        let preimages = preimages
            .map(|(corners, weights)| mapped_preimages(&corners, &weights))
            .transpose()?;
        let built = py.detach(|| match &preimages {
            Some(p) => common_mesh::correspond_mapped(&ma, &mb, iterations, &features, snap, p),
            None => common_mesh::correspond(&ma, &mb, iterations, &features, snap),
        });
        let (inner, report) = built.map_err(|e| match e {
            CommonError::Correspondence(c) => correspondence_error(py, c),
            CommonError::Overlay(o) => {
                python_error(py, "_correspondence_from_core", "overlay", o.to_string())
            }
            CommonError::Feature(f) => {
                python_error(py, "_correspondence_from_core", "feature", f.to_string())
            }
            CommonError::Preimages(detail) => PyValueError::new_err(detail),
            other => python_error(py, "_embedding_from_core", "embedding", other.to_string()),
        })?;
        let c = inner.super_graph();
        let offsets: Vec<i64> = c.face_offsets().iter().map(|&o| o as i64).collect();
        let vertices: Vec<i64> = c.all_face_vertices().iter().map(|&v| v as i64).collect();
        let to_a = inner
            .map(Side::A)
            .iter()
            .map(|p| surface_point_object(py, p))
            .collect::<PyResult<Vec<_>>>()?;
        let to_b = inner
            .map(Side::B)
            .iter()
            .map(|p| surface_point_object(py, p))
            .collect::<PyResult<Vec<_>>>()?;
        let dict = pyo3::types::PyDict::new(py);
        dict.set_item("embedding_seconds", report.embedding_seconds.to_vec())?;
        dict.set_item("alignment_seconds", report.alignment_seconds)?;
        dict.set_item("overlay_seconds", report.overlay_seconds)?;
        dict.set_item("common_mesh_seconds", report.common_mesh_seconds)?;
        dict.set_item("rotation", report.rotation.map(|r| r.to_vec()).to_vec())?;
        dict.set_item("rotation_degrees", report.rotation_degrees)?;
        dict.set_item(
            "shape_rotation",
            report.shape_rotation.map(|r| r.to_vec()).to_vec(),
        )?;
        dict.set_item("shape_rotation_degrees", report.shape_rotation_degrees)?;
        dict.set_item("rotation_from", report.rotation_from)?;
        dict.set_item("warp_steps", report.warp_steps)?;
        dict.set_item("min_area_ratio", report.min_area_ratio.to_vec())?;
        dict.set_item("crossings", report.crossings)?;
        dict.set_item("merged_vertices", report.merged_vertices)?;
        dict.set_item("vertices", report.vertices)?;
        dict.set_item("faces", report.faces)?;
        if let Some(snapping) = &report.snapping {
            dict.set_item("snapped_vertices", snapping.snapped.to_vec())?;
            dict.set_item("repaired_vertices", snapping.repaired.to_vec())?;
            dict.set_item("contracted_vertices", snapping.contracted)?;
            dict.set_item("snap_flips", snapping.flips)?;
            dict.set_item("snap_rounds", snapping.rounds)?;
        }
        if let Some(untangling) = &report.untangling {
            dict.set_item("inverted_by_map", untangling.inverted)?;
            dict.set_item("untangled_vertices", untangling.moved)?;
            dict.set_item("untangling_rounds", untangling.rounds)?;
            dict.set_item("restored_vertices", untangling.restored)?;
        }
        Ok((
            CoreCorrespondence {
                inner,
                a: ma,
                b: mb,
            },
            numpy::PyArray1::from_vec(py, offsets),
            numpy::PyArray1::from_vec(py, vertices),
            to_a,
            to_b,
            dict,
        ))
    })
}

/// Each B vertex's point on A from (V_B, 3) A vertices and (V_B, 3) weights.
fn mapped_preimages(
    corners: &PyReadonlyArray2<'_, i64>,
    weights: &PyReadonlyArray2<'_, f64>,
) -> PyResult<Vec<intrimorph_core::common_mesh::mapped::Preimage>> {
    let (corners, weights) = (corners.as_array(), weights.as_array());
    if corners.ncols() != 3 || weights.ncols() != 3 || corners.nrows() != weights.nrows() {
        return Err(PyValueError::new_err(
            "preimages must be (V_B, 3) corners and (V_B, 3) weights",
        ));
    }
    corners
        .rows()
        .into_iter()
        .zip(weights.rows())
        .map(|(c, w)| {
            let mut p = intrimorph_core::common_mesh::mapped::Preimage {
                corners: [0; 3],
                weights: [w[0], w[1], w[2]],
            };
            for k in 0..3 {
                p.corners[k] = u32::try_from(c[k]).map_err(|_| {
                    PyValueError::new_err(format!("preimage corner {} is not a vertex", c[k]))
                })?;
            }
            Ok(p)
        })
        .collect()
}

/// The best matches (vertex map, work), the isomorphisms examined and the
/// start candidates tried.
type SearchFound<'py> = (Vec<(Bound<'py, PyArray1<i64>>, f64)>, usize, usize);

/// The exact correspondence search (thesis ch. 7): every orientation-preserving
/// isomorphism from A to B scored by `metric` ("egi" or "edi") with the
/// stiffnesses (area, bend, stretch, dihedral, distance); returns
/// (best: list of (vertex_map int64 (V,), work), isomorphisms, candidates).
#[pyfunction]
#[pyo3(signature = (a, b, metric, stiffness, k=1))]
fn search<'py>(
    py: Python<'py>,
    a: &CoreMesh,
    b: &CoreMesh,
    metric: &str,
    stiffness: (f64, f64, f64, f64, f64),
    k: usize,
) -> PyResult<SearchFound<'py>> {
    guarded(py, "search", || {
        let metric = match metric {
            "egi" => ShapeMetric::Egi,
            "edi" => ShapeMetric::Edi,
            other => {
                return Err(PyValueError::new_err(format!(
                    "unknown metric '{other}': egi or edi"
                )))
            }
        };
        let (area, bend, stretch, dihedral, distance) = stiffness;
        let stiffness = Stiffness {
            area,
            bend,
            stretch,
            dihedral,
            distance,
        };
        let (ma, mb) = (a.inner.clone(), b.inner.clone());
        let result = py.detach(|| {
            intrimorph_core::correspondence::search::search(&ma, &mb, metric, stiffness, k)
        });
        match result {
            Ok(found) => Ok((
                found
                    .best
                    .into_iter()
                    .map(|m| {
                        let map: Vec<i64> = m.vertex_map.iter().map(|&v| v as i64).collect();
                        (numpy::PyArray1::from_vec(py, map), m.work)
                    })
                    .collect(),
                found.isomorphisms,
                found.candidates,
            )),
            Err(e) => Err(correspondence_error(
                py,
                CorrespondenceError::NotEquivalent(e.to_string()),
            )),
        }
    })
}

/// A simplified mesh's positions and faces, and where each input vertex went.
type Simplified<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<i64>>,
    Bound<'py, PyArray1<i64>>,
);

/// Quadric-error simplification to at most `target_faces` triangles:
/// (positions (V', 3), faces (F', 3) int64, vertex_map (V,) int64 — where each
/// input vertex went).
#[pyfunction]
fn simplify<'py>(
    py: Python<'py>,
    mesh: &CoreMesh,
    target_faces: usize,
) -> PyResult<Simplified<'py>> {
    guarded(py, "simplify", || {
        let inner = mesh.inner.clone();
        let result = py
            .detach(|| intrimorph_core::correspondence::simplify::simplify(&inner, target_faces))
            .map_err(|e| mesh_error(py, e))?;
        let map: Vec<i64> = result.vertex_map.iter().map(|&v| v as i64).collect();
        Ok((
            vec3_array(py, &result.positions),
            triangle_array(py, &result.faces)?,
            numpy::PyArray1::from_vec(py, map),
        ))
    })
}

type Embedded<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<i64>>,
    Bound<'py, PyArray1<i64>>,
    u32,
    u32,
    (usize, f64, f64),
);

/// The bijective spherical embedding: the Tutte start, then at most
/// `iterations` improvement steps under the validity predicate. (points
/// (V+1, 3), triangles (T, 3) int64, source_face (T,) int64, start_face,
/// steiner, (iterations done, energy before, energy after)).
#[pyfunction]
#[pyo3(signature = (mesh, iterations=0, start="tutte"))]
fn sphere_embedding<'py>(
    py: Python<'py>,
    mesh: &CoreMesh,
    iterations: usize,
    start: &str,
) -> PyResult<Embedded<'py>> {
    guarded(py, "sphere_embedding", || {
        use intrimorph_core::common_mesh::{self, Start};
        let start = match start {
            "tutte" => Start::Tutte,
            "coarse-to-fine" => Start::CoarseToFine,
            "best" => Start::Best,
            other => {
                return Err(PyValueError::new_err(format!(
                    "unknown start {other:?}: tutte, coarse-to-fine or best"
                )))
            }
        };
        let inner = mesh.inner.clone();
        let (result, report) = py
            .detach(|| {
                let (e, r) =
                    common_mesh::embed(inner.connectivity(), inner.positions(), start, iterations)?;
                Ok::<_, intrimorph_core::MeshError>((
                    e,
                    (r.iterations, r.energy_before, r.energy_after),
                ))
            })
            .map_err(|e| mesh_error(py, e))?;
        Ok((
            vec3_array(py, &result.points),
            triangle_array(py, &result.triangles)?,
            numpy::PyArray1::from_vec(py, result.source_face.iter().map(|&f| f as i64).collect()),
            result.start_face,
            result.steiner,
            report,
        ))
    })
}

/// The validity predicate of a sphere triangulation: (inverted, first
/// inverted triangle or -1, degree, smallest and largest area over the mean).
#[pyfunction]
fn sphere_validity(
    py: Python<'_>,
    points: PyReadonlyArray2<'_, f64>,
    triangles: PyReadonlyArray2<'_, i64>,
) -> PyResult<(usize, i64, f64, f64, f64)> {
    guarded(py, "sphere_validity", || {
        let points = to_positions(&points)?;
        let triangles = triangles.as_array();
        if triangles.ncols() != 3 {
            return Err(PyValueError::new_err("triangles must have shape (T, 3)"));
        }
        let mut list = Vec::with_capacity(triangles.nrows());
        for row in triangles.rows() {
            let mut t = [0u32; 3];
            for (k, &v) in row.iter().enumerate() {
                if v < 0 || v as usize >= points.len() {
                    return Err(PyValueError::new_err(format!(
                        "triangle vertex {v} is not one of the {} points",
                        points.len()
                    )));
                }
                t[k] = v as u32;
            }
            list.push(t);
        }
        let v = intrimorph_core::common_mesh::embedding::validity(&points, &list);
        Ok((
            v.inverted,
            v.first_inverted.map_or(-1, |f| f as i64),
            v.degree,
            v.min_area_ratio,
            v.max_area_ratio,
        ))
    })
}

fn triangle_array<'py>(
    py: Python<'py>,
    triangles: &[[u32; 3]],
) -> PyResult<Bound<'py, PyArray2<i64>>> {
    let rows: Vec<Vec<i64>> = triangles
        .iter()
        .map(|t| t.iter().map(|&v| v as i64).collect())
        .collect();
    numpy::PyArray2::from_vec2(py, &rows).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// Names of the interpolation methods the engine offers.
#[pyfunction]
fn methods(py: Python<'_>) -> PyResult<Vec<&'static str>> {
    guarded(py, "methods", || {
        Ok(Method::ALL.iter().map(|m| m.name()).collect())
    })
}

/// The metric keys of [`CorePlan::measure`]'s dicts: per key a dict of its
/// description, unit, role ("time", "compared", "reference", "flag") and which
/// value over the frames is the worst ("unranked", "largest",
/// "furthest_from_one"), in the order a report lists them.
#[pyfunction]
fn metric_keys(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    guarded(py, "metric_keys", || {
        METRIC_KEYS
            .iter()
            .map(|entry| {
                let d = PyDict::new(py);
                d.set_item("key", entry.key)?;
                d.set_item("description", entry.description)?;
                d.set_item("unit", entry.unit)?;
                d.set_item(
                    "role",
                    match entry.role {
                        MetricRole::Time => "time",
                        MetricRole::Compared => "compared",
                        MetricRole::Reference => "reference",
                        MetricRole::Flag => "flag",
                    },
                )?;
                d.set_item(
                    "worst",
                    match entry.worst {
                        Worst::Unranked => "unranked",
                        Worst::Largest => "largest",
                        Worst::FurthestFromOne => "furthest_from_one",
                    },
                )?;
                Ok(d)
            })
            .collect()
    })
}

/// Per method name, what it takes and reports (see
/// `intrimorph_core::interpolate::Capabilities`), in the order of [`methods`].
#[pyfunction]
fn method_capabilities(py: Python<'_>) -> PyResult<Vec<(&'static str, Bound<'_, PyDict>)>> {
    guarded(py, "method_capabilities", || {
        Method::ALL
            .iter()
            .map(|&method| {
                let c = method.capabilities();
                let d = PyDict::new(py);
                d.set_item("general_correspondence", c.general_correspondence)?;
                d.set_item("any_polygon", c.any_polygon)?;
                d.set_item("refine", c.refine)?;
                d.set_item("normals", c.normals)?;
                d.set_item("volume", c.volume)?;
                d.set_item("closure", c.closure)?;
                d.set_item("defects", c.defects)?;
                Ok((method.name(), d))
            })
            .collect()
    })
}

/// Panics with `message` inside the engine (on a thread it waits for with
/// `on_worker`), for the tests of [`guarded`]: no valid input is known to
/// panic, and the conversion must still be shown to work. Not part of the
/// package's interface.
#[pyfunction]
fn _panic_for_tests(py: Python<'_>, message: String, on_worker: bool) -> PyResult<()> {
    guarded(py, "_panic_for_tests", || {
        py.detach(|| {
            if on_worker {
                std::thread::scope(|scope| {
                    scope.spawn(|| panic!("{message}"));
                });
            } else {
                panic!("{message}");
            }
        });
        Ok(())
    })
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    record_panics();
    m.add_class::<CoreMesh>()?;
    m.add_class::<CorePlan>()?;
    m.add_class::<CoreCorrespondence>()?;
    m.add_function(wrap_pyfunction!(correspond, m)?)?;
    m.add_function(wrap_pyfunction!(methods, m)?)?;
    m.add_function(wrap_pyfunction!(metric_keys, m)?)?;
    m.add_function(wrap_pyfunction!(method_capabilities, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_for_tests, m)?)?;
    m.add_function(wrap_pyfunction!(search, m)?)?;
    m.add_function(wrap_pyfunction!(simplify, m)?)?;
    m.add_function(wrap_pyfunction!(sphere_embedding, m)?)?;
    m.add_function(wrap_pyfunction!(sphere_validity, m)?)?;
    m.add("COORDINATE_LIMIT", intrimorph_core::mesh::COORDINATE_LIMIT)?;
    m.add("SMALLEST_EXTENT", intrimorph_core::mesh::SMALLEST_EXTENT)?;
    m.add(
        "DEFAULT_PLANARITY_TOLERANCE",
        intrimorph_core::mesh::DEFAULT_PLANARITY_TOLERANCE,
    )?;
    Ok(())
}
