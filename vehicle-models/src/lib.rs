//! Vehicle models for lane-keeping research.
//!
//! All quantities are SI (metres, seconds, kilograms, newtons), angles are in
//! radians, and the ISO vehicle frame is used throughout: x forward, y left,
//! z up; yaw, steering angle, lateral offset and curvature are positive to the
//! left (counter-clockwise seen from above).
//!
//! Layout:
//! - [`params`]: [`VehicleParams`] and presets (f1tenth 1:10 car, CommonRoad cars).
//! - [`models`]: kinematic and dynamic bicycle models, lateral-error and Frenet models,
//!   each implementing [`Model`] with analytic Jacobians.
//! - [`integrate`]: explicit Euler, RK4 and adaptive Dormand–Prince.
//! - [`discretize`]: matrix exponential and exact zero-order-hold discretisation.
//! - [`ackermann`]: left/right wheel angles from the bicycle angle and back.
//! - [`actuators`]: steering limits, rate limits, servo lag and pure delay; speed limits.
//! - [`path`]: reference paths with arc length, heading, curvature and Frenet projection.

pub mod ackermann;
pub mod actuators;
pub mod discretize;
mod error;
pub mod integrate;
mod model;
pub mod models;
pub mod params;
pub mod path;

pub use error::VehicleError;
pub use model::Model;
pub use params::VehicleParams;
pub use path::{FrenetPose, Path, PathPoint};

// The crate README's example, compiled and run with the doc tests (the README is
// the crate's page on crates.io; this item is not part of the API).
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
