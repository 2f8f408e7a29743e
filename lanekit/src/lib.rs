//! Monocular classical lane detection.
//!
//! Not implemented yet: the camera model, bird's-eye warp, thresholding,
//! sliding-window search, polynomial fit and synthetic camera are tracked in
//! the project's `lanekit` issue. This crate currently only defines its error
//! type so that the workspace layout is in place.

/// Errors returned by `lanekit`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LaneError {
    /// The image does not have the expected shape.
    #[error("bad image: {0}")]
    BadImage(String),
    /// Invalid configuration.
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
}
