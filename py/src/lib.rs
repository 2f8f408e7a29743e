//! Python bindings for lanempc: the private compiled module `lanempc._lanempc`,
//! re-exported by the `lanempc` Python package (`lanempc.vehicle`,
//! `lanempc.mpc`, `lanempc.lane`, `lanempc.testbed`).
//!
//! The compiled module is flat: every class and function of every area is
//! registered on `_lanempc` and the Python submodules re-export their part.
//! Conventions: SI units, radians, vehicle frame x forward / y left, angles and
//! lateral offsets positive to the left; images are H x W x 3 `uint8` arrays,
//! BGR by default (as `cv2` gives them), `order="rgb"` accepted.

use pyo3::prelude::*;

mod camera;
mod errors;
mod lane;
mod mpc;
mod roads;
mod sim;
mod vehicle;

/// The compiled module `lanempc._lanempc`.
#[pymodule]
fn _lanempc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    vehicle::register(m)?;
    mpc::register(m)?;
    lane::register(m)?;
    camera::register(m)?;
    sim::register(m)?;
    roads::register(m)?;
    // pyo3 keeps an `__all__` list; the Python submodules define the public
    // API, so the private module does not need one (and the stub stays simple).
    m.delattr("__all__")?;
    Ok(())
}
