//! The crate's error type.

/// Errors returned by `mpc-core`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MpcError {
    /// Inconsistent configuration (the message names the field and the rule).
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
    /// A measured state or input contains NaN or infinity.
    #[error("non-finite {0}")]
    NonFinite(&'static str),
    /// The reference path is empty or unusable.
    #[error("invalid reference path: {0}")]
    BadPath(String),
    /// The control period is not a positive finite number of seconds.
    #[error("invalid time step {0} s (must be positive and finite)")]
    InvalidTimeStep(f64),
    /// A numerical failure outside the QP solver (e.g. the Riccati iteration did not converge).
    #[error("numerical failure: {0}")]
    Numerical(String),
    /// An error from the vehicle model layer.
    #[error(transparent)]
    Vehicle(#[from] vehicle_models::VehicleError),
}
