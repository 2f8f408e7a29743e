//! Placeholder: being written (see the vehicle-models issue).
