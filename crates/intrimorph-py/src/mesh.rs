//! `CoreMesh`: a validated mesh held by the engine.

use crate::arrays::{f64_array, to_positions, vec3_array, IndexArrays};
use crate::errors::{guarded, mesh_error};
use intrimorph_core::mesh::{triangulate_faces, Mesh};
use intrimorph_core::metrics::intersections;
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::sync::Arc;

/// A validated mesh held by the engine (wrapped by `intrimorph.Mesh`).
#[pyclass(name = "CoreMesh", module = "intrimorph._core", frozen)]
pub(crate) struct CoreMesh {
    pub(crate) inner: Arc<Mesh>,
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
            let m = &self.inner;
            let pairs = py
                .detach(|| intersections::intersecting_face_pairs(m.connectivity(), m.positions()));
            Ok(pair_array(py, &pairs))
        })
    }

    /// The same pairs, only those with at least one of `faces`.
    fn self_intersections_touching<'py>(
        &self,
        py: Python<'py>,
        faces: PyReadonlyArray1<'_, i64>,
    ) -> PyResult<Bound<'py, PyArray2<i64>>> {
        guarded(py, "self_intersections_touching", || {
            let m = &self.inner;
            let count = m.connectivity().face_count();
            let faces = faces
                .as_array()
                .iter()
                .map(|&f| {
                    if f < 0 || f as usize >= count {
                        return Err(PyValueError::new_err(format!(
                            "face {f} is not one of the mesh's {count} faces"
                        )));
                    }
                    Ok(f as u32)
                })
                .collect::<PyResult<Vec<u32>>>()?;
            let pairs = py.detach(|| {
                intersections::intersecting_face_pairs_touching(
                    m.connectivity(),
                    m.positions(),
                    &faces,
                )
            });
            Ok(pair_array(py, &pairs))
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

/// (k, 2) int64 rows of face pairs.
fn pair_array<'py>(py: Python<'py>, pairs: &[(u32, u32)]) -> Bound<'py, PyArray2<i64>> {
    let flat: Vec<i64> = pairs
        .iter()
        .flat_map(|&(a, b)| [a as i64, b as i64])
        .collect();
    Array2::from_shape_vec((pairs.len(), 2), flat)
        .expect("k × 2")
        .into_pyarray(py)
}
