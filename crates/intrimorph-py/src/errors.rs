//! The engine's errors and panics as `intrimorph.errors` exceptions.

use intrimorph_core::correspondence::CorrespondenceError;
use intrimorph_core::mesh::MeshError;
use pyo3::prelude::*;

/// Raises the `intrimorph.errors` exception for a core mesh error.
pub(crate) fn mesh_error(py: Python<'_>, error: MeshError) -> PyErr {
    python_error(py, "_from_core", error.rule(), error.to_string())
}

/// The exception that the factory `factory` of `intrimorph.errors` makes for
/// the broken `rule` and its message (or the error of getting there).
pub(crate) fn python_error(py: Python<'_>, factory: &str, rule: &str, message: String) -> PyErr {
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
pub(crate) static LAST_PANIC: std::sync::Mutex<Option<String>> = std::sync::Mutex::new(None);

/// Runs the work of the entry point `entry` and turns a panic in it (on this
/// thread or on a worker it waits for) into `intrimorph.errors.InternalError`:
/// a pyo3 `PanicException` derives from `BaseException`, so it would escape
/// every `except Exception` and end the caller's program.
pub(crate) fn guarded<T>(
    py: Python<'_>,
    entry: &str,
    work: impl FnOnce() -> PyResult<T>,
) -> PyResult<T> {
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
pub(crate) fn record_panics() {
    std::panic::set_hook(Box::new(|info| {
        if let Ok(mut last) = LAST_PANIC.lock() {
            last.get_or_insert_with(|| info.to_string());
        }
    }));
}

/// Raises `intrimorph.errors.CorrespondenceError` for a core correspondence error.
pub(crate) fn correspondence_error(py: Python<'_>, error: CorrespondenceError) -> PyErr {
    python_error(
        py,
        "_correspondence_from_core",
        error.rule(),
        error.to_string(),
    )
}
