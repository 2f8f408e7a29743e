//! Closed-loop lane-keeping testbed.
//!
//! Not implemented yet: scenarios, the closed loop, metrics and reports are
//! tracked in the project's `testbed` issue.

/// Errors returned by `testbed`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TestbedError {
    /// The requested feature is not implemented yet.
    #[error("not implemented yet: {0}")]
    NotImplemented(&'static str),
}
