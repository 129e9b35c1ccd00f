//! The common mesh of two meshes of any connectivity and its spherical embeddings.

use crate::arrays::{to_positions, triangle_array, vec3_array};
use crate::correspondence::{surface_point_object, CoreCorrespondence};
use crate::errors::{correspondence_error, guarded, mesh_error, python_error};
use crate::mesh::CoreMesh;
use intrimorph_core::correspondence::Side;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

pub(crate) type Corresponded<'py> = (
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
pub(crate) fn correspond<'py>(
    py: Python<'py>,
    a: &CoreMesh,
    b: &CoreMesh,
    iterations: usize,
    features: Vec<(u32, u32)>,
    snap: Option<f64>,
    preimages: Option<(PyReadonlyArray2<'py, i64>, PyReadonlyArray2<'py, f64>)>,
) -> PyResult<Corresponded<'py>> {
    guarded(py, "correspond", || {
        use intrimorph_core::common_mesh;
        check_snap(snap)?;
        let (ma, mb) = (a.inner.clone(), b.inner.clone());
        let preimages = preimages
            .map(|(corners, weights)| mapped_preimages(&corners, &weights))
            .transpose()?;
        let built = py.detach(|| match &preimages {
            Some(p) => common_mesh::correspond_mapped(&ma, &mb, iterations, &features, snap, p),
            None => common_mesh::correspond(&ma, &mb, iterations, &features, snap),
        });
        corresponded(py, built, ma, mb)
    })
}

/// A mesh's spherical embedding made beforehand for
/// [`correspond_on_embedding`] (so that the automatic map's preimages are
/// found while it is made).
#[pyclass(frozen)]
pub(crate) struct CoreSphereEmbedding {
    inner: intrimorph_core::common_mesh::embedding::SphereEmbedding,
    seconds: f64,
    /// The mesh it embeds: an embedding is only ever used with that mesh.
    mesh: std::sync::Arc<intrimorph_core::mesh::Mesh>,
}

/// A `ValueError` unless `embedding` was made for `mesh` itself.
fn check_embedding_of(
    embedding: &CoreSphereEmbedding,
    mesh: &CoreMesh,
    side: &str,
) -> PyResult<()> {
    if std::sync::Arc::ptr_eq(&embedding.mesh, &mesh.inner) {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!(
            "the embedding given for {side} was made for another mesh"
        )))
    }
}

/// The spherical embedding of side `side` ("A" or "B") as `correspond`
/// makes it (the better start, `iterations` improvement steps, checked), the
/// GIL released.
#[pyfunction]
pub(crate) fn embed_for_map(
    py: Python<'_>,
    mesh: &CoreMesh,
    iterations: usize,
    side: char,
) -> PyResult<CoreSphereEmbedding> {
    guarded(py, "embed_for_map", || {
        let inner = mesh.inner.clone();
        let start = std::time::Instant::now();
        let embedded =
            py.detach(|| intrimorph_core::common_mesh::embed_side(&inner, iterations, side));
        let inner = embedded.map_err(|e| common_error(py, e))?;
        Ok(CoreSphereEmbedding {
            inner,
            seconds: start.elapsed().as_secs_f64(),
            mesh: mesh.inner.clone(),
        })
    })
}

/// `correspond` on A's embedding made by [`embed_for_map`]: with
/// `preimages`, B's embedding is A's through them; without, B's own
/// (`b_embedding`, also made by [`embed_for_map`]) aligned to A's.
#[pyfunction]
#[pyo3(signature = (a, embedding, b, features, snap, preimages=None, b_embedding=None))]
#[allow(clippy::too_many_arguments)] // the Python entry's keywords, as `correspond`'s
pub(crate) fn correspond_on_embedding<'py>(
    py: Python<'py>,
    a: &CoreMesh,
    embedding: &CoreSphereEmbedding,
    b: &CoreMesh,
    features: Vec<(u32, u32)>,
    snap: Option<f64>,
    preimages: Option<(PyReadonlyArray2<'py, i64>, PyReadonlyArray2<'py, f64>)>,
    b_embedding: Option<&CoreSphereEmbedding>,
) -> PyResult<Corresponded<'py>> {
    guarded(py, "correspond_on_embedding", || {
        use intrimorph_core::common_mesh;
        check_snap(snap)?;
        check_embedding_of(embedding, a, "A")?;
        if let Some(eb) = b_embedding {
            check_embedding_of(eb, b, "B")?;
        }
        let (ma, mb) = (a.inner.clone(), b.inner.clone());
        let ea = &embedding.inner;
        let built = match (preimages, b_embedding) {
            (Some((corners, weights)), _) => {
                let p = mapped_preimages(&corners, &weights)?;
                let seconds = embedding.seconds;
                py.detach(|| {
                    common_mesh::correspond_mapped_on(&ma, ea, seconds, &mb, &features, snap, &p)
                })
            }
            (None, Some(eb)) => {
                let (eb, seconds) = (eb.inner.clone(), [embedding.seconds, eb.seconds]);
                py.detach(|| common_mesh::correspond_on(&ma, ea, &mb, eb, seconds, &features, snap))
            }
            (None, None) => {
                return Err(PyValueError::new_err(
                    "correspond_on_embedding needs preimages or B's embedding",
                ))
            }
        };
        corresponded(py, built, ma, mb)
    })
}

/// `snap` checked: a fraction of an edge in (0, 1].
fn check_snap(snap: Option<f64>) -> PyResult<()> {
    if let Some(epsilon) = snap {
        if !(epsilon > 0.0 && epsilon <= 1.0) {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "snap must lie in (0, 1] (a fraction of an edge; 1 snaps everything), got {epsilon}"
            )));
        }
    }
    Ok(())
}

/// The Python error of a failed common mesh.
fn common_error(py: Python<'_>, e: intrimorph_core::common_mesh::CommonError) -> PyErr {
    use intrimorph_core::common_mesh::CommonError;
    match e {
        CommonError::Correspondence(c) => correspondence_error(py, c),
        CommonError::Overlay(o) => {
            python_error(py, "_correspondence_from_core", "overlay", o.to_string())
        }
        CommonError::Feature(f) => {
            python_error(py, "_correspondence_from_core", "feature", f.to_string())
        }
        CommonError::Preimages(detail) => PyValueError::new_err(detail),
        other => python_error(py, "_embedding_from_core", "embedding", other.to_string()),
    }
}

/// A built common mesh (or its error) in the binding's form: the
/// correspondence, its faces (CSR), both maps, the report.
fn corresponded<'py>(
    py: Python<'py>,
    built: Result<
        (
            intrimorph_core::correspondence::Correspondence,
            intrimorph_core::common_mesh::CommonReport,
        ),
        intrimorph_core::common_mesh::CommonError,
    >,
    ma: std::sync::Arc<intrimorph_core::mesh::Mesh>,
    mb: std::sync::Arc<intrimorph_core::mesh::Mesh>,
) -> PyResult<Corresponded<'py>> {
    let (inner, report) = built.map_err(|e| common_error(py, e))?;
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

pub(crate) type Embedded<'py> = (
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
pub(crate) fn sphere_embedding<'py>(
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
pub(crate) fn sphere_validity(
    py: Python<'_>,
    points: PyReadonlyArray2<'_, f64>,
    triangles: PyReadonlyArray2<'_, i64>,
) -> PyResult<(usize, i64, f64, f64, f64)> {
    guarded(py, "sphere_validity", || {
        let points = to_positions(&points)?;
        let list = checked_triangles(&triangles, points.len())?;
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

/// A (N, d) float64 array's rows one after another, copied only when the
/// array is not in row-major order (a Fortran-ordered solve's result, a
/// column slice).
fn row_values<'a>(
    array: &'a PyReadonlyArray2<'_, f64>,
    what: &str,
) -> PyResult<(std::borrow::Cow<'a, [f64]>, usize)> {
    let view = array.as_array();
    let columns = view.ncols();
    if columns == 0 {
        // Rows of no coordinates have no length to count them by.
        return Err(PyValueError::new_err(format!(
            "{what} must have at least one coordinate, got shape ({}, 0)",
            view.nrows()
        )));
    }
    let values = match view.to_slice() {
        Some(flat) => std::borrow::Cow::Borrowed(flat),
        None => std::borrow::Cow::Owned(view.iter().copied().collect()),
    };
    Ok((values, columns))
}

/// The queries' rows ([`row_values`]), checked to be `count` of the points'
/// `dimension`, one per `each` (a vertex, a triangle).
fn checked_queries<'a>(
    queries: &'a PyReadonlyArray2<'_, f64>,
    dimension: usize,
    count: usize,
    each: &str,
) -> PyResult<std::borrow::Cow<'a, [f64]>> {
    let (values, query_dimension) = row_values(queries, "queries")?;
    let rows = queries.as_array().nrows();
    if query_dimension != dimension || rows != count {
        return Err(PyValueError::new_err(format!(
            "queries must have one row per {each} ({count}), of the points' dimension ({dimension}): got shape ({rows}, {query_dimension})"
        )));
    }
    Ok(values)
}

/// (T, 3) int64 triangles as indices, each checked against `count` rows.
fn checked_triangles(
    triangles: &PyReadonlyArray2<'_, i64>,
    count: usize,
) -> PyResult<Vec<[u32; 3]>> {
    let view = triangles.as_array();
    if view.ncols() != 3 {
        return Err(PyValueError::new_err(format!(
            "triangles must have shape (T, 3), got ({}, {})",
            view.nrows(),
            view.ncols()
        )));
    }
    view.rows()
        .into_iter()
        .enumerate()
        .map(|(row_number, row)| {
            let mut t = [0u32; 3];
            for k in 0..3 {
                t[k] = checked_index(row[k], count, &format!("triangle {row_number}'s corner"))?;
            }
            Ok(t)
        })
        .collect()
}

fn checked_index(value: i64, count: usize, what: &str) -> PyResult<u32> {
    if value < 0 || value as usize >= count {
        return Err(PyValueError::new_err(format!(
            "{what} {value} is not one of the {count} points"
        )));
    }
    Ok(value as u32)
}

/// (Q, 3) int64 corners and (Q, 3) float64 weights of the nearest points.
pub(crate) type NearestAround<'py> = (Bound<'py, PyArray2<i64>>, Bound<'py, PyArray2<f64>>);

/// (Q, 3) float64 weights and (Q,) float64 squared distances of the nearest points.
pub(crate) type NearestInTriangles<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>);

/// For each query row k, the point of the triangles around `vertices[k]`
/// nearest it: ((Q, 3) int64 corners, (Q, 3) float64 weights). Points and
/// queries are rows of any one dimension.
#[pyfunction]
pub(crate) fn nearest_point_around<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    triangles: PyReadonlyArray2<'py, i64>,
    vertices: PyReadonlyArray1<'py, i64>,
    queries: PyReadonlyArray2<'py, f64>,
) -> PyResult<NearestAround<'py>> {
    guarded(py, "nearest_point_around", || {
        use intrimorph_core::common_mesh::nearest::{self, Rows};
        let (point_values, dimension) = row_values(&points, "points")?;
        let count = points.as_array().nrows();
        let vertices = vertices
            .as_array()
            .iter()
            .map(|&v| checked_index(v, count, "vertex"))
            .collect::<PyResult<Vec<u32>>>()?;
        let query_values = checked_queries(&queries, dimension, vertices.len(), "vertex")?;
        let triangles = checked_triangles(&triangles, count)?;
        let found = py.detach(|| {
            nearest::nearest_point_around(
                Rows {
                    values: &point_values,
                    dimension,
                },
                &triangles,
                &vertices,
                Rows {
                    values: &query_values,
                    dimension,
                },
            )
        });
        let corners: Vec<i64> = found.iter().flat_map(|(c, _)| c.map(i64::from)).collect();
        let weights: Vec<f64> = found.iter().flat_map(|(_, w)| *w).collect();
        let rows = found.len();
        Ok((
            Array2::from_shape_vec((rows, 3), corners)
                .expect("rows × 3")
                .into_pyarray(py),
            Array2::from_shape_vec((rows, 3), weights)
                .expect("rows × 3")
                .into_pyarray(py),
        ))
    })
}

/// For each row k, the point of triangle `triangles[k]` (rows of `points`)
/// nearest query row k: ((Q, 3) float64 weights, (Q,) float64 squared
/// distances).
#[pyfunction]
pub(crate) fn nearest_in_triangles<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    triangles: PyReadonlyArray2<'py, i64>,
    queries: PyReadonlyArray2<'py, f64>,
) -> PyResult<NearestInTriangles<'py>> {
    guarded(py, "nearest_in_triangles", || {
        use intrimorph_core::common_mesh::nearest::{self, Rows};
        let (point_values, dimension) = row_values(&points, "points")?;
        let triangles = checked_triangles(&triangles, points.as_array().nrows())?;
        let query_values = checked_queries(&queries, dimension, triangles.len(), "triangle")?;
        let found: Vec<nearest::Nearest> = py.detach(|| {
            let (points, queries) = (
                Rows {
                    values: &point_values,
                    dimension,
                },
                Rows {
                    values: &query_values,
                    dimension,
                },
            );
            triangles
                .iter()
                .enumerate()
                .map(|(k, t)| {
                    nearest::nearest_in_triangle(points, t.map(|c| c as usize), queries.row(k))
                })
                .collect()
        });
        let weights: Vec<f64> = found.iter().flat_map(|n| n.weights).collect();
        let squared: Vec<f64> = found.iter().map(|n| n.squared).collect();
        Ok((
            Array2::from_shape_vec((found.len(), 3), weights)
                .expect("rows × 3")
                .into_pyarray(py),
            PyArray1::from_vec(py, squared),
        ))
    })
}
