//! The controllers of the comparison, by name, with their tuning.
//!
//! Every controller is built from the plant's [`VehicleParams`] (steering
//! limits, wheelbase, understeer gradient) and the nominal speed; gains are
//! the `mpc-core` defaults for the 1:10 car, which were tuned on the 1:10
//! f1tenth car with ground-truth perception. For other cars the lengths that
//! set the look-ahead geometry (MPC stage length, pure-pursuit look-ahead)
//! scale with the wheelbase and the speed-scheduling speeds with
//! `sqrt(wheelbase)`, so the dimensionless closed loop is the same.
//!
//! # Tuning
//! See the README's "How the controllers were tuned" for the procedure: one
//! coordinate search per controller with the same evaluation budget, on the
//! `straight` and `curve` scenarios with ground-truth perception; the
//! `lane-change`, `double-lane-change`, `s-curve` and `monosim-track`
//! scenarios and the camera perception were not used for tuning.

use mpc_core::lqr::{Lqr, LqrConfig};
use mpc_core::mpc::{Discretization, LateralMpc, MpcConfig};
use mpc_core::pid::{Pid, PidConfig};
use mpc_core::pure_pursuit::{PurePursuit, PurePursuitConfig};
use mpc_core::stanley::{Stanley, StanleyConfig};
use mpc_core::Controller;
use serde::{Deserialize, Serialize};
use vehicle_models::VehicleParams;

use crate::TestbedError;

/// A controller of the comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// Linear time-varying MPC on the lateral-error model (`mpc_core::mpc::LateralMpc`).
    Mpc,
    /// PID on the lateral error with heading term and curvature feedforward.
    Pid,
    /// Stanley front-axle law.
    Stanley,
    /// Pure pursuit with speed-proportional look-ahead.
    PurePursuit,
    /// Infinite-horizon discrete LQR on the lateral-error model, scheduled by speed.
    Lqr,
}

impl ControllerKind {
    /// Every controller, in the order of the reports.
    pub const ALL: [ControllerKind; 5] = [
        ControllerKind::Mpc,
        ControllerKind::Pid,
        ControllerKind::Stanley,
        ControllerKind::PurePursuit,
        ControllerKind::Lqr,
    ];

    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Mpc => "mpc",
            Self::Pid => "pid",
            Self::Stanley => "stanley",
            Self::PurePursuit => "pure-pursuit",
            Self::Lqr => "lqr",
        }
    }

    /// Parses a name (case-insensitive; `pure_pursuit` and `purepursuit` are accepted).
    pub fn parse(s: &str) -> Result<Self, TestbedError> {
        let k = s.trim().to_ascii_lowercase().replace('_', "-");
        Self::ALL
            .into_iter()
            .find(|c| c.name() == k || (k == "purepursuit" && *c == Self::PurePursuit))
            .ok_or_else(|| TestbedError::Unknown {
                what: "controller",
                name: s.to_string(),
                known: Self::ALL.map(Self::name).join(", "),
            })
    }
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for ControllerKind {
    type Err = TestbedError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::parse(s)
    }
}

/// Wheelbase of the 1:10 car the `mpc-core` defaults are tuned for, m.
const WHEELBASE_TENTH: f64 = 0.3302;

/// Builds the controller `kind` for the car `vehicle` at nominal speed
/// `v_ref` (m/s, > 0) with control period `dt` (s, > 0).
///
/// Errors: [`TestbedError::InvalidConfig`] for a non-positive speed or
/// period, or the controller's own validation error.
pub fn build(
    kind: ControllerKind,
    vehicle: &VehicleParams,
    v_ref: f64,
    dt: f64,
) -> Result<Box<dyn Controller>, TestbedError> {
    if !(v_ref.is_finite() && v_ref > 0.0) {
        return Err(TestbedError::config(format!(
            "controller speed must be finite and > 0 m/s, got {v_ref}"
        )));
    }
    if !(dt.is_finite() && dt > 0.0) {
        return Err(TestbedError::config(format!(
            "control period must be finite and > 0 s, got {dt}"
        )));
    }
    vehicle.validate()?;
    let scale = vehicle.wheelbase() / WHEELBASE_TENTH;
    Ok(match kind {
        ControllerKind::Mpc => {
            let d = MpcConfig::default();
            let ds = match d.discretization {
                Discretization::Distance { ds, .. } => ds * scale,
                Discretization::Time { .. } => 0.15 * scale,
            };
            Box::new(LateralMpc::new(MpcConfig {
                discretization: Discretization::Distance {
                    ds,
                    v_min: 0.5 * scale.sqrt(),
                },
                steer_max: vehicle.steer_max,
                steer_rate_max: vehicle.steer_rate_max,
                params: *vehicle,
                v_ref,
                ..d
            })?)
        }
        ControllerKind::Pid => {
            let d = PidConfig::default();
            Box::new(Pid::new(PidConfig {
                vehicle: *vehicle,
                kp: d.kp / scale,
                ki: d.ki / scale,
                kd: d.kd / scale,
                nominal_speed: d.nominal_speed * scale.sqrt(),
                ..d
            })?)
        }
        ControllerKind::Stanley => Box::new(Stanley::new(StanleyConfig {
            vehicle: *vehicle,
            ..StanleyConfig::default()
        })?),
        ControllerKind::PurePursuit => {
            let d = PurePursuitConfig::default();
            Box::new(PurePursuit::new(PurePursuitConfig {
                vehicle: *vehicle,
                lookahead_min: d.lookahead_min * scale,
                lookahead_max: d.lookahead_max * scale,
                ..d
            })?)
        }
        ControllerKind::Lqr => {
            let d = LqrConfig::default();
            Box::new(Lqr::new(LqrConfig {
                vehicle: *vehicle,
                dt,
                speed_min: d.speed_min.min(0.5 * v_ref),
                speed_max: d.speed_max.max(1.5 * v_ref),
                ..d
            })?)
        }
    })
}
