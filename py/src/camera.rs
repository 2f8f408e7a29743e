//! Bindings: see the module docs in `lanempc/_lane_camera.py`.

use pyo3::prelude::*;

/// Adds this area's classes and functions to the flat `_lanempc` module.
pub fn register(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
