//! Closed-loop lane-keeping testbed: a simulated car on a road, seen by a
//! simulated camera, driven by any `mpc-core` controller, measured the way
//! the seed measured it.
//!
//! - [`scenario`]: roads, speed profiles, initial states, scenario files;
//! - [`controllers`]: the controllers by name, with their tuning;
//! - [`perception`]: ground truth (with noise and latency) or the camera in the loop;
//! - [`sim`]: the closed loop (CommonRoad single-track plant, actuators);
//! - [`faults`]: fault injection (camera, servo) and the controlled safe stop;
//! - [`record`]: the recorded time series;
//! - [`metrics`]: lateral RMSE, yaw-rate smoothness and the rest of the summary;
//! - [`report`]: markdown, JSON and CSV output;
//! - [`plot`]: PNG figures;
//! - [`experiment`]: compare, sweep and the seed experiment;
//! - [`tune`]: the tuning procedure all controllers share;
//! - [`roads`]: generated roads and the Monte-Carlo bench on them;
//! - [`speed_plan`]: curvature- and friction-limited speed profiles;
//! - [`vehicle_spec`]: the car of a scenario file (a preset, or a preset with overrides).

pub mod controllers;
mod error;
pub mod experiment;
pub mod faults;
pub mod metrics;
pub mod perception;
pub mod plot;
pub mod record;
pub mod report;
pub mod roads;
pub mod scenario;
pub mod sim;
pub mod speed_plan;
pub mod tune;
pub mod vehicle_spec;

pub use error::TestbedError;

// The crate README's example, compiled and run with the doc tests (the README is
// the crate's page on crates.io; this item is not part of the API).
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
