//! Placeholder: being written (see the vehicle-models issue).

/// Placeholder.
#[derive(Debug, Clone)]
pub struct Path;
/// Placeholder.
#[derive(Debug, Clone, Copy)]
pub struct PathPoint;
/// Placeholder.
#[derive(Debug, Clone, Copy)]
pub struct FrenetPose;
