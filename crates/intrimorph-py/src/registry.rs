//! What the engine offers: methods, their capabilities, the metric keys.

use crate::errors::guarded;
use intrimorph_core::interpolate::Method;
use intrimorph_core::metrics::{MetricRole, Worst, METRIC_KEYS};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Names of the interpolation methods the engine offers.
#[pyfunction]
pub(crate) fn methods(py: Python<'_>) -> PyResult<Vec<&'static str>> {
    guarded(py, "methods", || {
        Ok(Method::ALL.iter().map(|m| m.name()).collect())
    })
}

/// The metric keys of [`crate::plan::CorePlan::measure`]'s dicts: per key a dict of its
/// description, unit, role ("time", "compared", "reference", "flag") and which
/// value over the frames is the worst ("unranked", "largest",
/// "furthest_from_one"), in the order a report lists them.
#[pyfunction]
pub(crate) fn metric_keys(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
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
pub(crate) fn method_capabilities(
    py: Python<'_>,
) -> PyResult<Vec<(&'static str, Bound<'_, PyDict>)>> {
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
pub(crate) fn _panic_for_tests(py: Python<'_>, message: String, on_worker: bool) -> PyResult<()> {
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
