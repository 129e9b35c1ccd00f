//! numpy arrays to and from the engine's types.

use intrimorph_core::geometry::vector::Vec3;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

pub(crate) fn to_positions(array: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<Vec3>> {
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

pub(crate) fn vec3_array<'py>(py: Python<'py>, values: &[Vec3]) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_vec((values.len(), 3), values.as_flattened().to_vec())
        .expect("n × 3 values")
        .into_pyarray(py)
}

pub(crate) fn f64_array<'py>(py: Python<'py>, values: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, values)
}

pub(crate) type IndexArrays<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
);

/// Faces as int64 CSR: offsets and vertices.
pub(crate) type FacesCsr<'py> = (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>);

pub(crate) fn triangle_array<'py>(
    py: Python<'py>,
    triangles: &[[u32; 3]],
) -> PyResult<Bound<'py, PyArray2<i64>>> {
    let rows: Vec<Vec<i64>> = triangles
        .iter()
        .map(|t| t.iter().map(|&v| v as i64).collect())
        .collect();
    numpy::PyArray2::from_vec2(py, &rows).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// The positions of `flat`, a C-contiguous (V, 3) float64 array's data
/// (`vertices` = V): the slice that an evaluation writes in place.
pub(crate) fn positions_out<E>(
    flat: Result<&mut [f64], E>,
    vertices: usize,
) -> PyResult<&mut [Vec3]> {
    let flat =
        flat.map_err(|_| PyValueError::new_err("out must be a C-contiguous (V, 3) float64 array"))?;
    if flat.len() != 3 * vertices {
        return Err(PyValueError::new_err(format!(
            "out must have shape ({vertices}, 3)"
        )));
    }
    Ok(flat.as_chunks_mut::<3>().0)
}

/// A new (frames, V, 3) float64 array (`vertices` = V) that `fill` writes, frame after
/// frame, with the GIL released.
pub(crate) fn frames_array<'py>(
    py: Python<'py>,
    frames: usize,
    vertices: usize,
    fill: impl FnOnce(&mut [Vec3]) + Send,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let out = PyArray3::<f64>::zeros(py, [frames, vertices, 3], false);
    {
        let mut guard = out.readwrite();
        let flat = guard
            .as_slice_mut()
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let positions: &mut [Vec3] = flat.as_chunks_mut::<3>().0;
        py.detach(|| fill(positions));
    }
    Ok(out)
}
