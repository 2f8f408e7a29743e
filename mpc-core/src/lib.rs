//! Lane-keeping controllers: the lateral LTV-MPC solved with `clarabel`, and
//! the baselines PID, Stanley, pure pursuit and LQR, all behind one
//! [`Controller`] interface.
//!
//! Conventions follow `vehicle-models`: SI units, radians, ISO vehicle frame
//! (x forward, y left), lateral error and steering positive to the left.

pub mod care;
pub mod controller;
mod error;
pub mod lqr;
pub mod mpc;
pub mod pid;
pub mod pure_pursuit;
pub mod riccati;
pub mod speed;
pub mod stanley;

pub use controller::{Command, Controller, Diagnostics, SolveStatus, VehicleState};
pub use error::MpcError;

/// The `nalgebra` version this crate's public types use (re-exported so that
/// bindings can name `SVector`/`SMatrix` without a second dependency).
pub use nalgebra;

// The crate README's example, compiled and run with the doc tests (the README is
// the crate's page on crates.io; this item is not part of the API).
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
