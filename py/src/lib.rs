//! Python bindings for lanempc: the private compiled module `lanempc._lanempc`,
//! re-exported by the `lanempc` Python package.

use pyo3::prelude::*;

/// The compiled module `lanempc._lanempc`.
#[pymodule]
fn _lanempc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
