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

/// `ALL`, `name`, `parse` (case-insensitive, `_` as `-`, an error naming
/// the known names), `Display` and `FromStr` for a fieldless enum whose
/// variants have command-line names.
macro_rules! named_enum {
    ($t:ty, $what:literal, $($v:ident => $n:literal),+ $(,)?) => {
        impl $t {
            /// Every value, in documentation order.
            pub const ALL: &'static [$t] = &[$(<$t>::$v),+];

            /// The name used on the command line, in files and reports.
            pub fn name(self) -> &'static str {
                match self { $(<$t>::$v => $n),+ }
            }

            /// Parses a name (case-insensitive, `_` as `-`).
            pub fn parse(s: &str) -> Result<Self, $crate::TestbedError> {
                let k = s.trim().to_ascii_lowercase().replace('_', "-");
                Self::ALL.iter().copied().find(|v| v.name() == k).ok_or_else(|| {
                    $crate::TestbedError::Unknown {
                        what: $what,
                        name: s.to_string(),
                        known: Self::ALL.iter().map(|v| v.name()).collect::<Vec<_>>().join(", "),
                    }
                })
            }
        }

        impl std::fmt::Display for $t {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }

        impl std::str::FromStr for $t {
            type Err = $crate::TestbedError;
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                Self::parse(s)
            }
        }
    };
}

pub mod bound;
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
