//! The crate's error type.

/// Errors returned by `mpc-core`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MpcError {
    /// Inconsistent configuration.
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
    /// An error from the vehicle model layer.
    #[error(transparent)]
    Vehicle(#[from] vehicle_models::VehicleError),
}
