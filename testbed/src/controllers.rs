//! The controllers of the comparison, by name, with their tuning.
//!
//! Every controller is built from the plant's [`VehicleParams`] (steering
//! limits, wheelbase, understeer gradient) and the nominal speed; gains are
//! the `mpc-core` defaults for the 1:10 car, which were tuned on the 1:10
//! f1tenth car with ground-truth perception. For other cars the lengths that
//! set the look-ahead geometry (pure-pursuit look-ahead) scale with the
//! wheelbase and the speed-scheduling speeds with `sqrt(wheelbase)`, so the
//! dimensionless closed loop is the same. The MPC's horizon is in time
//! (1.5 s at every scale) and it is told the steering servo ([`Servo`]).
//!
//! # Tuning
//! Every controller was tuned by the same procedure with the same budget
//! ([`crate::tune`]): two knobs per controller ([`ControllerKind::knob_names`],
//! factors on the `mpc-core` defaults), a 7 × 7 grid of factors from 1/4 to
//! 4, ground-truth perception, objective
//! `RMSE(e_y)/lane_width + RMS(ψ̈)·L/(v·δ̇_max)`. At full size on 40 generated
//! training roads (seeds 0..40); at 1:10 on the `straight` and `curve`
//! scenarios, the MPC by hand (see [`ControllerKind::tuned_knobs`]). The
//! generated test roads (seeds 1000..1200) and the camera were not used for
//! tuning.

use mpc_core::lqr::{Lqr, LqrConfig};
use mpc_core::mpc::{
    Discretization, LateralMpc, MpcConfig, MpcWeights, ObserverConfig, PredictionModel,
    SpeedPrediction,
};
use mpc_core::pid::{Pid, PidConfig};
use mpc_core::pure_pursuit::{PurePursuit, PurePursuitConfig};
use mpc_core::stanley::{Stanley, StanleyConfig};
use mpc_core::Controller;
use serde::{Deserialize, Serialize};
use vehicle_models::VehicleParams;

use crate::scenario::Scale;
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

    /// The knob factors [`build`] uses at `scale` (a scenario's [`Scale`]
    /// picks the row, whatever car it carries).
    ///
    /// Full size: the best of the 7 × 7 grid of [`crate::tune`] (`testbed
    /// tune --scale full`: the generated full-size training roads of seeds
    /// 0..40, ground truth), the same procedure and budget for all five;
    /// factors on the grid's edge (0.25 or 4) are kept there.
    ///
    /// 1:10: the same grid on the `straight` and `curve` scenarios at 1:10
    /// (the procedure before the road generator existed), except the MPC,
    /// whose factors were re-chosen by hand after its structural fix
    /// (equilibrium reference, exact terminal cost, observer, servo model,
    /// time stages) on every built-in scenario at both scales plus the odd
    /// roads in `testbed/scenarios/`. Re-tuning this row on the generated
    /// 1:10 roads is still to do (issue 12 item 5; the result is in the
    /// README).
    pub fn tuned_knobs(self, scale: Scale) -> [f64; 2] {
        match (scale, self) {
            (Scale::Tenth, Self::Mpc) => [1.8, 12.0],
            // Objective J on `straight` and `curve` at (1, 1) -> at these knobs:
            (Scale::Tenth, Self::Pid) => [0.4, 0.25], // 0.0536 -> 0.0431
            (Scale::Tenth, Self::Stanley) => [0.63, 1.0], // 0.0416 -> 0.0400
            (Scale::Tenth, Self::PurePursuit) => [0.4, 1.6], // 0.0364 -> 0.0361
            (Scale::Tenth, Self::Lqr) => [0.4, 4.0],  // 0.0417 -> 0.0380
            // Full size, J at (1, 1) -> at these knobs ("fails": a training
            // road left or not completed):
            (Scale::Full, Self::Mpc) => [2.5, 4.0], // 0.0867 -> 0.0852
            (Scale::Full, Self::Pid) => [4.0, 0.63], // fails -> 0.1314
            (Scale::Full, Self::Stanley) => [1.6, 0.63], // 0.1172 -> 0.1101
            (Scale::Full, Self::PurePursuit) => [1.6, 0.4], // fails -> 0.1131
            (Scale::Full, Self::Lqr) => [0.25, 4.0], // fails -> 0.0931
        }
    }
}

/// What a model-based controller is told about the car's actuation: the
/// steering servo between its command and the wheels (the simulator's
/// `SteeringActuator`: a pure delay, then a first-order lag) and whether
/// the car follows the controller's speed command. Only the MPC uses it (its
/// prediction model has the lag as a state, it compensates the delay and
/// predicts the speed the car will drive); the baselines are the classical
/// laws, which have no servo model and do not predict.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Servo {
    /// Time constant of the first-order lag, s (≥ 0).
    pub time_constant_s: f64,
    /// Pure delay of the command, s (≥ 0).
    pub delay_s: f64,
    /// The car drives the controller's speed command
    /// ([`crate::sim::SpeedSource::Controller`]); otherwise the speed is set
    /// elsewhere (the scenario's profile) and the MPC holds the measured speed.
    pub controller_speed: bool,
}

impl Default for Servo {
    /// The simulator's default: 0.08 s lag behind a 0.02 s delay, speed from
    /// the scenario ([`crate::sim::SimConfig::default`]).
    fn default() -> Self {
        Self {
            time_constant_s: 0.08,
            delay_s: 0.02,
            controller_speed: false,
        }
    }
}

impl Servo {
    /// The servo and speed source of a simulation config.
    pub fn of(cfg: &crate::sim::SimConfig) -> Self {
        Self {
            time_constant_s: cfg.steer_time_constant_s,
            delay_s: cfg.steer_delay_s,
            controller_speed: cfg.speed_source == crate::sim::SpeedSource::Controller,
        }
    }
}

/// Nominal speed of the 1:10 scenarios, m/s: the MPC's steering-change
/// weight is `r_ddelta · v_ref / NOMINAL_SPEED_TENTH`.
const NOMINAL_SPEED_TENTH: f64 = 1.5;
/// Stage duration of the MPC's horizon, s, and its number of stages (a
/// 1.5 s preview at every speed and scale).
const MPC_STAGE_S: f64 = 0.05;
const MPC_HORIZON: usize = 30;

/// The MPC of the comparison (see the module docs): model by regime with
/// the servo's lag, the servo's delay compensated, the disturbance observer,
/// time stages of [`MPC_STAGE_S`] × [`MPC_HORIZON`], knob factors on
/// `q_ey` and `r_ddelta`, the latter also proportional to the nominal speed
/// (the yaw-rate change a steering change makes grows with speed; the
/// exponent 1 was chosen on the built-in and odd roads at both scales, the
/// exponents 0 and 2 leave the 15 m/s curves too jerky or the 2.5 and
/// 0.8 m/s tracks too loose), and a time budget of one control period.
fn mpc_config(
    vehicle: &VehicleParams,
    v_ref: f64,
    dt: f64,
    knobs: [f64; 2],
    servo: Servo,
) -> MpcConfig {
    let d = MpcConfig::default();
    let speed_ratio = v_ref / NOMINAL_SPEED_TENTH;
    MpcConfig {
        model: PredictionModel::Auto {
            steer_time_constant: servo.time_constant_s.max(MIN_MODEL_LAG_S),
            slip_ratio: 0.1,
        },
        discretization: Discretization::Time {
            dt: MPC_STAGE_S,
            min_lookahead: 0.0,
        },
        horizon: MPC_HORIZON,
        weights: MpcWeights {
            q_ey: d.weights.q_ey * knobs[0],
            r_ddelta: d.weights.r_ddelta * knobs[1] * speed_ratio,
            ..d.weights
        },
        observer: Some(ObserverConfig::default()),
        delay_s: servo.delay_s,
        steer_max: vehicle.steer_max,
        steer_rate_max: vehicle.steer_rate_max,
        params: *vehicle,
        v_ref,
        speed_prediction: if servo.controller_speed {
            SpeedPrediction::Tracker
        } else {
            SpeedPrediction::Measured
        },
        speed: mpc_core::speed::SpeedConfig {
            v_max: d.speed.v_max.max(vehicle.v_max),
            ..d.speed
        },
        time_budget_s: dt,
        ..d
    }
}

/// Lag time constant the MPC models for an (almost) ideal servo, s: the
/// model needs τ > 0; this is far below a control period.
const MIN_MODEL_LAG_S: f64 = 1e-3;

/// Builds the tuned controller `kind` for the car `vehicle` at nominal speed
/// `v_ref` (m/s, > 0) with control period `dt` (s, > 0) and the default
/// [`Servo`]: [`build_with`] at [`ControllerKind::tuned_knobs`] of `scale`.
///
/// Errors: [`TestbedError::InvalidConfig`] for a non-positive speed or
/// period, or the controller's own validation error.
pub fn build(
    kind: ControllerKind,
    vehicle: &VehicleParams,
    v_ref: f64,
    dt: f64,
    scale: Scale,
) -> Result<Box<dyn Controller + Send>, TestbedError> {
    build_with(kind, vehicle, v_ref, dt, kind.tuned_knobs(scale))
}

/// Builds controller `kind` with the knob factors `knobs` (positive, finite)
/// applied to the parameters named by [`ControllerKind::knob_names`], for
/// the default [`Servo`] ([`build_for`] with `Servo::default()`).
pub fn build_with(
    kind: ControllerKind,
    vehicle: &VehicleParams,
    v_ref: f64,
    dt: f64,
    knobs: [f64; 2],
) -> Result<Box<dyn Controller + Send>, TestbedError> {
    build_for(kind, vehicle, v_ref, dt, knobs, Servo::default())
}

/// Builds controller `kind` (knob factors `knobs`) for the car `vehicle`
/// behind the steering servo `servo`.
pub fn build_for(
    kind: ControllerKind,
    vehicle: &VehicleParams,
    v_ref: f64,
    dt: f64,
    knobs: [f64; 2],
    servo: Servo,
) -> Result<Box<dyn Controller + Send>, TestbedError> {
    for (name, v) in [
        ("servo time constant", servo.time_constant_s),
        ("servo delay", servo.delay_s),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(TestbedError::config(format!(
                "{name} must be finite and >= 0 s, got {v}"
            )));
        }
    }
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
        ControllerKind::Mpc => Box::new(LateralMpc::new(mpc_config(
            vehicle, v_ref, dt, knobs, servo,
        ))?),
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
