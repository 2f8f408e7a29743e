//! Closed-loop test harness shared by the controller integration tests.
//!
//! Plant: CommonRoad single-track model (`vehicle_models::models::SingleTrack`,
//! state `[s_x, s_y, δ, v, ψ, ψ̇, β]` at the CoG, input `[v_δ, a]`) integrated
//! with RK4 at `substeps × control_rate_hz` (default 6 × 30 Hz = 180 Hz).
//! The controller's steering-angle command is held over the control period
//! and passed each plant step through a `SteeringActuator` (delay, lag, rate
//! and angle limits); the actuator's new angle gives the ST steering-rate
//! input `v_δ = (δ_act − δ)/h`. Longitudinal: the command's `accel` if
//! present, else a P loop `a = speed_kp (v* − v)` on the command's `speed`
//! if present, else on the scenario's `v_ref`; clamped to ±`accel_limit`.
//!
//! The controller sees `VehicleState` at the CoG with `v = v cos β`,
//! `v_y = v sin β`. Errors `e_y`, `e_ψ` are recorded at the CoG by
//! `Path::project` with the previous `s` as hint, once per control period
//! (before the controller runs).
#![allow(dead_code)]
#![allow(clippy::unwrap_used)]

use mpc_core::{Controller, MpcError, SolveStatus, VehicleState};
use nalgebra::SVector;
use vehicle_models::actuators::{SteeringActuator, SteeringConfig};
use vehicle_models::integrate::rk4_step;
use vehicle_models::models::st::{DELTA, PSI, SX, SY, V, YAW_RATE};
use vehicle_models::models::SingleTrack;
use vehicle_models::{Path, VehicleParams};

/// Simulation settings.
#[derive(Debug, Clone)]
pub struct SimConfig {
    /// Vehicle parameters of the plant.
    pub vehicle: VehicleParams,
    /// Controller rate, Hz.
    pub control_rate_hz: f64,
    /// Plant RK4 steps per control period.
    pub substeps: usize,
    /// Steering actuator between the command and the plant.
    pub steering: SteeringConfig,
    /// Longitudinal P gain, 1/s.
    pub speed_kp: f64,
    /// Longitudinal acceleration clamp, m/s².
    pub accel_limit: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        let vehicle = VehicleParams::f1tenth();
        SimConfig {
            vehicle,
            control_rate_hz: 30.0,
            substeps: 6,
            steering: SteeringConfig::from_params(&vehicle),
            speed_kp: 2.0,
            accel_limit: 3.0,
        }
    }
}

impl SimConfig {
    /// Control period, s.
    pub fn control_dt(&self) -> f64 {
        1.0 / self.control_rate_hz
    }
}

/// A test scenario: reference path, initial plant state and speed.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Name for messages.
    pub name: &'static str,
    /// Reference path.
    pub path: Path,
    /// Initial ST state `[s_x, s_y, δ, v, ψ, ψ̇, β]`.
    pub x0: SVector<f64, 7>,
    /// Reference speed, m/s.
    pub v_ref: f64,
    /// Simulated time, s.
    pub duration_s: f64,
}

/// Straight road along +x from (−1, 0), 60 m long; the car starts at x = 0
/// with lateral offset `offset` (m, left positive), heading along the road,
/// at speed `v` (m/s).
pub fn straight_offset(offset: f64, v: f64) -> Scenario {
    let path = Path::straight([-1.0, 0.0], 0.0, 60.0).unwrap();
    let mut x0 = SVector::<f64, 7>::zeros();
    x0[SY] = offset;
    x0[V] = v;
    Scenario {
        name: "straight_offset",
        path,
        x0,
        v_ref: v,
        duration_s: 6.0,
    }
}

/// Counter-clockwise circle of radius `radius` (m) about the origin; the car
/// starts on the circle at (R, 0), heading tangentially (+y), with the
/// kinematic steady-state yaw rate `v/R`, straight wheels and speed `v`.
pub fn circle(radius: f64, v: f64) -> Scenario {
    let path = Path::circle([0.0, 0.0], radius, 0.0, true).unwrap();
    let mut x0 = SVector::<f64, 7>::zeros();
    x0[SX] = radius;
    x0[PSI] = std::f64::consts::FRAC_PI_2;
    x0[V] = v;
    x0[YAW_RATE] = v / radius;
    Scenario {
        name: "circle",
        path,
        x0,
        v_ref: v,
        duration_s: 8.0,
    }
}

/// Time series and summary of one closed-loop run (one sample per control period).
#[derive(Debug, Clone, Default)]
pub struct SimResult {
    /// Time, s.
    pub t: Vec<f64>,
    /// Lateral error at the CoG, m (left positive).
    pub e_y: Vec<f64>,
    /// Heading error, rad.
    pub e_psi: Vec<f64>,
    /// Actual (plant) steering angle, rad.
    pub steer: Vec<f64>,
    /// Commanded steering angle, rad.
    pub steer_cmd: Vec<f64>,
    /// Yaw rate, rad/s.
    pub yaw_rate: Vec<f64>,
    /// Speed (CoG, ST state `v`), m/s.
    pub v: Vec<f64>,
    /// Controller solve status per step.
    pub status: Vec<SolveStatus>,
    /// max |e_y| over the run, m.
    pub max_abs_e_y: f64,
    /// |e_y| at the end, m.
    pub final_abs_e_y: f64,
    /// max |δ| of the plant, rad.
    pub max_abs_steer: f64,
    /// max |Δδ|/h of the plant over the plant steps, rad/s.
    pub max_steer_rate: f64,
    /// Final ST state.
    pub x_final: SVector<f64, 7>,
}

impl SimResult {
    /// max |e_y| over the last `frac` (0..1] of the run, m.
    pub fn tail_max_abs_e_y(&self, frac: f64) -> f64 {
        let n = self.e_y.len();
        let start = n - ((n as f64 * frac).ceil() as usize).clamp(1, n);
        self.e_y[start..].iter().fold(0.0, |m, e| m.max(e.abs()))
    }

    /// Mean of e_y over the last `frac` of the run, m.
    pub fn tail_mean_e_y(&self, frac: f64) -> f64 {
        let n = self.e_y.len();
        let k = ((n as f64 * frac).ceil() as usize).clamp(1, n);
        self.e_y[n - k..].iter().sum::<f64>() / k as f64
    }

    /// Largest e_y of the opposite sign to the initial error (overshoot), m (≥ 0).
    pub fn overshoot(&self) -> f64 {
        let s0 = self.e_y.first().copied().unwrap_or(0.0).signum();
        self.e_y.iter().fold(0.0, |m, e| m.max(-s0 * e))
    }
}

/// Runs `ctrl` on `sc` with settings `cfg`. Controller errors are returned;
/// a non-finite plant state gives `MpcError::NonFinite("plant state")`.
pub fn run(
    ctrl: &mut dyn Controller,
    sc: &Scenario,
    cfg: &SimConfig,
) -> Result<SimResult, MpcError> {
    let plant = SingleTrack::new(cfg.vehicle);
    let mut act = SteeringActuator::new(cfg.steering)?;
    act.reset(sc.x0[DELTA]);
    let dt_c = cfg.control_dt();
    let h = dt_c / cfg.substeps as f64;
    let n_steps = (sc.duration_s / dt_c).round() as usize;
    let mut x = sc.x0;
    let mut r = SimResult::default();
    let mut s_hint: Option<f64> = None;
    for k in 0..n_steps {
        let st = VehicleState::from_single_track(&x);
        let pose = sc.path.project(st.x, st.y, st.yaw, s_hint)?;
        s_hint = Some(pose.s);
        let cmd = ctrl.step(&st, &sc.path, dt_c)?;
        r.t.push(k as f64 * dt_c);
        r.e_y.push(pose.e_y);
        r.e_psi.push(pose.e_psi);
        r.steer.push(x[DELTA]);
        r.steer_cmd.push(cmd.steer);
        r.yaw_rate.push(x[YAW_RATE]);
        r.v.push(x[V]);
        r.status.push(ctrl.diagnostics().status);
        for _ in 0..cfg.substeps {
            let delta_next = act.step(cmd.steer, h);
            let v_delta = (delta_next - x[DELTA]) / h;
            let a = match (cmd.accel, cmd.speed) {
                (Some(a), _) => a,
                (None, Some(v)) => cfg.speed_kp * (v - x[V]),
                (None, None) => cfg.speed_kp * (sc.v_ref - x[V]),
            }
            .clamp(-cfg.accel_limit, cfg.accel_limit);
            let u = SVector::<f64, 2>::new(v_delta, a);
            let d_prev = x[DELTA];
            x = rk4_step(&plant, &x, &u, h);
            if !x.iter().all(|v| v.is_finite()) {
                return Err(MpcError::NonFinite("plant state"));
            }
            r.max_steer_rate = r.max_steer_rate.max((x[DELTA] - d_prev).abs() / h);
        }
    }
    r.max_abs_e_y = r.e_y.iter().fold(0.0, |m, e| m.max(e.abs()));
    r.final_abs_e_y = r.e_y.last().map_or(0.0, |e| e.abs());
    r.max_abs_steer = r.steer.iter().fold(0.0, |m, d| m.max(d.abs()));
    r.x_final = x;
    Ok(r)
}
