//! Placeholder: being written (see the vehicle-models issue).

/// Placeholder.
#[derive(Debug, Clone)]
pub struct VehicleParams;
