//! General correspondences: `CoreCorrespondence`, the exact search, the simplifier.

use crate::arrays::{triangle_array, vec3_array, FacesCsr};
use crate::errors::{correspondence_error, guarded, mesh_error};
use crate::mesh::CoreMesh;
use intrimorph_core::correspondence::search::{ShapeMetric, Stiffness};
use intrimorph_core::correspondence::{Correspondence, CorrespondenceError, Side, SurfacePoint};
use intrimorph_core::mesh::{FaceId, Mesh, VertexId};
use numpy::{PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::sync::Arc;

/// A surface point from its Python form: ("vertex", v), ("edge", from, to,
/// s) or ("face", f, [weights]).
pub(crate) fn surface_point(item: &Bound<'_, PyAny>) -> PyResult<SurfacePoint> {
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

/// A validated general correspondence (wrapped by
/// `intrimorph.Correspondence`).
#[pyclass(name = "CoreCorrespondence", module = "intrimorph._core", frozen)]
pub(crate) struct CoreCorrespondence {
    pub(crate) inner: Correspondence,
    pub(crate) a: Arc<Mesh>,
    pub(crate) b: Arc<Mesh>,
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
pub(crate) fn surface_point_object<'py>(
    py: Python<'py>,
    point: &SurfacePoint,
) -> PyResult<Bound<'py, PyAny>> {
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

/// The best matches (vertex map, work), the isomorphisms examined and the
/// start candidates tried.
pub(crate) type SearchFound<'py> = (Vec<(Bound<'py, PyArray1<i64>>, f64)>, usize, usize);

/// The exact correspondence search (thesis ch. 7): every orientation-preserving
/// isomorphism from A to B scored by `metric` ("egi" or "edi") with the
/// stiffnesses (area, bend, stretch, dihedral, distance); returns
/// (best: list of (vertex_map int64 (V,), work), isomorphisms, candidates).
#[pyfunction]
#[pyo3(signature = (a, b, metric, stiffness, k=1))]
pub(crate) fn search<'py>(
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
pub(crate) type Simplified<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<i64>>,
    Bound<'py, PyArray1<i64>>,
);

/// Quadric-error simplification to at most `target_faces` triangles:
/// (positions (V', 3), faces (F', 3) int64, vertex_map (V,) int64 — where each
/// input vertex went).
#[pyfunction]
pub(crate) fn simplify<'py>(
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
