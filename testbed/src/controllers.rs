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
//! Every controller was tuned by the same procedure with the same budget
//! ([`crate::tune`]): two knobs per controller ([`ControllerKind::knob_names`],
//! factors on the `mpc-core` defaults), a 7 × 7 grid of factors from 1/4 to
//! 4, on the `straight` and `curve` scenarios at 1:10 with ground-truth
//! perception, objective `RMSE(e_y)/lane_width + RMS(dδ/dt)/steer_rate_max`.
//! The `lane-change`, `double-lane-change`, `s-curve` and `monosim-track`
//! scenarios, the full-size car and the camera perception were not used for
//! tuning. The chosen factors are [`ControllerKind::tuned_knobs`].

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

impl ControllerKind {
    /// The two tuning knobs of the controller: multiplicative factors on
    /// these `mpc-core` default parameters (see [`build_with`]).
    pub fn knob_names(self) -> [&'static str; 2] {
        match self {
            Self::Mpc => ["weights.q_ey", "weights.r_ddelta"],
            Self::Pid => ["kp (and ki)", "k_heading (and kd)"],
            Self::Stanley => ["k", "k_heading"],
            Self::PurePursuit => ["lookahead_gain", "lookahead_min"],
            Self::Lqr => ["q[e_y]", "r"],
        }
    }

    /// The knob factors [`build`] uses: the best of the 7 × 7 grid of
    /// [`crate::tune`] (`testbed tune`) on the 1:10 car, with the objective
    /// J at the defaults and at the chosen knobs in the comments. Three of the
    /// ten chosen factors lie on the grid's edge (0.25 or 4); the grid was not
    /// widened so that every controller got the same budget.
    pub fn tuned_knobs(self) -> [f64; 2] {
        match self {
            // Objective J at the default knobs [1, 1] -> at these knobs:
            Self::Mpc => [1.6, 4.0],         // 0.0479 -> 0.0447
            Self::Pid => [0.4, 0.25],        // 0.0536 -> 0.0431
            Self::Stanley => [0.63, 1.0],    // 0.0416 -> 0.0400
            Self::PurePursuit => [0.4, 1.6], // 0.0364 -> 0.0361
            Self::Lqr => [0.4, 4.0],         // 0.0417 -> 0.0380
        }
    }
}

/// Builds the tuned controller `kind` for the car `vehicle` at nominal speed
/// `v_ref` (m/s, > 0) with control period `dt` (s, > 0): [`build_with`] at
/// [`ControllerKind::tuned_knobs`].
///
/// Errors: [`TestbedError::InvalidConfig`] for a non-positive speed or
/// period, or the controller's own validation error.
pub fn build(
    kind: ControllerKind,
    vehicle: &VehicleParams,
    v_ref: f64,
    dt: f64,
) -> Result<Box<dyn Controller>, TestbedError> {
    build_with(kind, vehicle, v_ref, dt, kind.tuned_knobs())
}

/// Builds controller `kind` with the knob factors `knobs` (positive, finite)
/// applied to the parameters named by [`ControllerKind::knob_names`].
pub fn build_with(
    kind: ControllerKind,
    vehicle: &VehicleParams,
    v_ref: f64,
    dt: f64,
    knobs: [f64; 2],
) -> Result<Box<dyn Controller>, TestbedError> {
    if knobs.iter().any(|k| !(k.is_finite() && *k > 0.0)) {
        return Err(TestbedError::config(format!(
            "tuning knobs must be finite and > 0, got {knobs:?}"
        )));
    }
    let [k1, k2] = knobs;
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
            let weights = mpc_core::mpc::MpcWeights {
                q_ey: d.weights.q_ey * k1,
                r_ddelta: d.weights.r_ddelta * k2,
                ..d.weights
            };
            Box::new(LateralMpc::new(MpcConfig {
                weights,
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
                kp: k1 * d.kp / scale,
                ki: k1 * d.ki / scale,
                kd: k2 * d.kd / scale,
                k_heading: k2 * d.k_heading,
                nominal_speed: d.nominal_speed * scale.sqrt(),
                ..d
            })?)
        }
        ControllerKind::Stanley => {
            let d = StanleyConfig::default();
            Box::new(Stanley::new(StanleyConfig {
                vehicle: *vehicle,
                k: k1 * d.k,
                k_heading: k2 * d.k_heading,
                ..d
            })?)
        }
        ControllerKind::PurePursuit => {
            let d = PurePursuitConfig::default();
            Box::new(PurePursuit::new(PurePursuitConfig {
                vehicle: *vehicle,
                lookahead_gain: k1 * d.lookahead_gain,
                lookahead_min: k2 * d.lookahead_min * scale,
                lookahead_max: d.lookahead_max * scale,
            })?)
        }
        ControllerKind::Lqr => {
            let d = LqrConfig::default();
            Box::new(Lqr::new(LqrConfig {
                vehicle: *vehicle,
                q: {
                    let mut q = d.q;
                    q[(0, 0)] *= k1;
                    q
                },
                r: k2 * d.r,
                dt,
                speed_min: d.speed_min.min(0.5 * v_ref),
                speed_max: d.speed_max.max(1.5 * v_ref),
                ..d
            })?)
        }
    })
}
