//! The module's exceptions and the guards that keep Rust panics out of Python.
//!
//! - `lanempc.LanempcError` (subclass of `ValueError`): bad input (shape,
//!   dtype, range, invalid configuration) and the base of every lanempc error.
//! - `lanempc.SolverError` (subclass of `LanempcError` and `RuntimeError`): a
//!   solver or simulation failed on valid input.
//!
//! Library errors are converted with [`input_err`] / [`solver_err`]; heavy work
//! runs through [`detach`], which releases the GIL and turns a panic (a bug)
//! into a `LanempcError` that says so instead of a `PanicException`.

use std::panic::{catch_unwind, AssertUnwindSafe};

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};

pyo3::create_exception!(
    lanempc._lanempc,
    LanempcError,
    PyValueError,
    "Bad input to lanempc (wrong shape, dtype or range, invalid configuration); the base of every lanempc exception."
);

static SOLVER_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// The `SolverError` type (created once: `class SolverError(LanempcError, RuntimeError)`).
fn solver_error_type(py: Python<'_>) -> PyResult<&Bound<'_, PyType>> {
    SOLVER_ERROR
        .get_or_try_init(py, || -> PyResult<Py<PyType>> {
            let bases = PyTuple::new(
                py,
                [
                    py.get_type::<LanempcError>().into_any(),
                    py.get_type::<PyRuntimeError>().into_any(),
                ],
            )?;
            let ns = PyDict::new(py);
            ns.set_item("__module__", "lanempc._lanempc")?;
            ns.set_item(
                "__doc__",
                "A solver or simulation failed on valid input (e.g. the QP solver reported \
                 non-convergence where a result was required).",
            )?;
            let ty = py
                .import("builtins")?
                .getattr("type")?
                .call1(("SolverError", bases, ns))?;
            Ok(ty.cast_into::<PyType>()?.unbind())
        })
        .map(|t| t.bind(py))
}

/// A failure computed without the GIL, converted to the right exception once
/// the GIL is held again.
#[derive(Debug, Clone)]
pub enum Fail {
    /// Bad input: becomes `LanempcError`.
    Input(String),
    /// Solver/simulation failure: becomes `SolverError`.
    Solver(String),
}

impl From<Fail> for PyErr {
    fn from(f: Fail) -> Self {
        match f {
            Fail::Input(m) => LanempcError::new_err(m),
            Fail::Solver(m) => Python::attach(|py| match solver_error_type(py) {
                Ok(t) => PyErr::from_type(t.clone(), m),
                Err(e) => e,
            }),
        }
    }
}

/// Bad input: `LanempcError(msg)`; use as `.map_err(input_err)` on any library error.
pub fn input_err<E: std::fmt::Display>(e: E) -> PyErr {
    LanempcError::new_err(e.to_string())
}

/// Solver failure: `SolverError(msg)`.
pub fn solver_err<E: std::fmt::Display>(e: E) -> PyErr {
    Fail::Solver(e.to_string()).into()
}

/// Text of a panic payload.
fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".to_string()
    }
}

/// Runs `f` with the GIL held, turning a panic into a `LanempcError`.
pub fn guard<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => Err(LanempcError::new_err(format!(
            "internal error (a bug in lanempc, please report it): {}",
            panic_text(p.as_ref())
        ))),
    }
}

/// Runs `f` with the GIL released (frame processing, solves, simulations),
/// turning a panic into a `LanempcError`. `f` must not touch Python objects.
pub fn detach<T: Send>(py: Python<'_>, f: impl FnOnce() -> Result<T, Fail> + Send) -> PyResult<T> {
    let r = py.detach(move || match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => Err(Fail::Input(format!(
            "internal error (a bug in lanempc, please report it): {}",
            panic_text(p.as_ref())
        ))),
    });
    r.map_err(PyErr::from)
}

/// Adds the exception types to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("LanempcError", py.get_type::<LanempcError>())?;
    m.add("SolverError", solver_error_type(py)?)?;
    Ok(())
}
