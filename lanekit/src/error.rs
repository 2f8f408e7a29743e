//! The crate's error type.

/// Errors returned by `lanekit`. A lane that cannot be found is not an error
/// (it is reported as a status in the estimate); these are bad inputs.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LaneError {
    /// The image does not have the expected size, channel count or content.
    #[error("bad image: {0}")]
    BadImage(String),
    /// Invalid configuration (the message names the field and the rule).
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
    /// Degenerate or non-finite geometry (homography points, camera pose, ...).
    #[error("degenerate geometry: {0}")]
    Geometry(String),
    /// A numerical routine did not converge.
    #[error("numerical failure: {0}")]
    Numerical(String),
    /// Reading or parsing a file (camera_info YAML, images).
    #[error("i/o or parse error: {0}")]
    Io(String),
    /// Camera calibration failed: no board found, too few views, wrong
    /// pattern size, or a degenerate set of views (the message says which).
    #[error("calibration: {0}")]
    Calibration(String),
}
