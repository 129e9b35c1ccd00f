//! Thin PyO3 wrappers around intrimorph-core: numpy in and out, errors
//! mapped to the Python exception hierarchy of `intrimorph.errors`, the
//! GIL released for all work that scales with mesh size. No algorithm
//! lives here.

mod arrays;
mod common_mesh;
mod correspondence;
mod errors;
mod mesh;
mod plan;
mod registry;
mod sequence;

use crate::common_mesh::{
    correspond, correspond_on_embedding, embed_for_map, nearest_in_triangles, nearest_point_around,
    sphere_embedding, sphere_validity, CoreSphereEmbedding,
};
use crate::correspondence::{search, simplify, CoreCorrespondence};
use crate::errors::record_panics;
use crate::mesh::CoreMesh;
use crate::plan::CorePlan;
use crate::registry::{_panic_for_tests, method_capabilities, methods, metric_keys};
use crate::sequence::CoreSequence;
use pyo3::prelude::*;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    record_panics();
    m.add_class::<CoreMesh>()?;
    m.add_class::<CorePlan>()?;
    m.add_class::<CoreSequence>()?;
    m.add_class::<CoreCorrespondence>()?;
    m.add_class::<CoreSphereEmbedding>()?;
    m.add_function(wrap_pyfunction!(correspond, m)?)?;
    m.add_function(wrap_pyfunction!(embed_for_map, m)?)?;
    m.add_function(wrap_pyfunction!(correspond_on_embedding, m)?)?;
    m.add_function(wrap_pyfunction!(nearest_point_around, m)?)?;
    m.add_function(wrap_pyfunction!(nearest_in_triangles, m)?)?;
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
