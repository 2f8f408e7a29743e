//! The crate's error type.

/// Errors returned by `vehicle-models`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum VehicleError {
    /// A parameter is out of its valid range.
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// Name of the offending parameter.
        name: &'static str,
        /// The value that was given.
        value: f64,
        /// Why it is invalid.
        reason: &'static str,
    },
    /// A state or input contains NaN or infinity.
    #[error("non-finite {what}")]
    NonFinite {
        /// What was not finite (state, input, ...).
        what: &'static str,
    },
    /// Invalid geometry (for example a path with fewer than two distinct points).
    #[error("invalid geometry: {0}")]
    Geometry(String),
}
