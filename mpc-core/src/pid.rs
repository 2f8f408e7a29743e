//! PID lane keeping on the lateral error, plus the anti-windup schemes shared
//! with the speed tracker.
//!
//! # Control law
//!
//! With `e_y` the lateral offset of the CoG from the path (m, positive left of
//! the path), `e_ψ` the heading error (rad, car yaw − path heading) and
//! `r` the lateral setpoint (m, 0 by default), the error is `e = r − e_y` and
//!
//! ```text
//! δ = kp e + I + D − k_heading e_ψ + δ_ff,         δ_cmd = clamp(δ, steer_min, steer_max)
//! I ← I + ki e dt  (+ anti-windup, see below)
//! D = Tf/(Tf+dt) D⁻ − kd/(Tf+dt) (e_y − e_y⁻)       (derivative on the measurement, first-order filter)
//! δ_ff = L κ + K_v v² κ                            (optional curvature feedforward)
//! ```
//!
//! Speed scheduling: with the kinematic approximation the P/heading loop has
//! natural frequency `ω_n = v sqrt(kp/L)` and damping
//! `k_heading / (2 sqrt(kp L))`, so fixed gains get faster (and, with
//! actuator delay, less stable) as the speed grows. When `nominal_speed`
//! `v₀ > 0`, above `v₀` the gains are scaled with `σ = v₀/v`: `kp, ki, kd` by
//! `σ²` and `k_heading` by `σ`, which keeps `ω_n` and the damping at their
//! `v₀` values; below `v₀` the gains are used as given. `nominal_speed = 0`
//! disables the scheduling.
//!
//! The derivative acts on the measurement `e_y`, not on the error, so a step
//! of the setpoint gives no derivative kick; it is filtered by a first-order
//! low pass with time constant `Tf` (backward-Euler discretisation, Åström &
//! Hägglund, *Advanced PID Control*, §3.3; `Tf = 0` gives the raw backward
//! difference). So a car left of the path (`e_y > 0`) steers right (`δ < 0`).
//! The errors are measured at the state's reference point (the CoG in the
//! test harness); [`Diagnostics::e_y`]/[`Diagnostics::e_psi`] report them.
//!
//! # Anti-windup ([`AntiWindup`])
//!
//! When the steering saturates, a plain integrator keeps integrating the
//! error and the stored integral must later be "unwound" by an error of the
//! opposite sign, which is the overshoot known as integrator windup.
//! * [`AntiWindup::Clamping`] (conditional integration): the integrator is
//!   frozen while the unsaturated output is beyond a limit and the error
//!   would drive it further beyond it.
//! * [`AntiWindup::BackCalculation`]: the integrator gets the extra input
//!   `(u_sat − u)/T_t`, so it tracks the value that just saturates the output
//!   with time constant `T_t` (Åström & Hägglund §3.5).
//! * [`AntiWindup::None`]: plain integration (for comparison only).

use std::time::Instant;

use crate::{Command, Controller, Diagnostics, MpcError, SolveStatus, VehicleState};
use vehicle_models::{FrenetPose, Path, VehicleParams};

/// How an integrator is kept from winding up while its output saturates.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum AntiWindup {
    /// Plain integration (winds up; for comparison).
    None,
    /// Conditional integration: stop integrating while the output is
    /// saturated and the error pushes further into saturation.
    #[default]
    Clamping,
    /// Back-calculation: feed `(u_sat − u_unsat)/tracking_time` back into the
    /// integrator.
    BackCalculation {
        /// Tracking time constant `T_t`, s (> 0). A common choice is
        /// `sqrt(T_i T_d)`; smaller unwinds faster. The discrete update uses
        /// `min(dt/T_t, 1)`, so it never overshoots the saturated value.
        tracking_time: f64,
    },
}

impl AntiWindup {
    /// Checks the tracking time of [`AntiWindup::BackCalculation`].
    ///
    /// # Errors
    /// [`MpcError::InvalidConfig`] when `tracking_time` is not finite and > 0.
    pub fn validate(&self) -> Result<(), MpcError> {
        if let AntiWindup::BackCalculation { tracking_time } = *self {
            if !(tracking_time.is_finite() && tracking_time > 0.0) {
                return Err(MpcError::InvalidConfig(format!(
                    "anti_windup.tracking_time = {tracking_time} s must be finite and > 0"
                )));
            }
        }
        Ok(())
    }

    /// New value of an integral term `i` (in output units) after one step.
    ///
    /// * `i_rate` — the plain integrand (e.g. `ki e`), output units per second;
    /// * `u_unsat`, `u_sat` — the output before and after saturation in this step;
    /// * `dt` — the step, s.
    pub fn update(&self, i: f64, i_rate: f64, u_unsat: f64, u_sat: f64, dt: f64) -> f64 {
        match *self {
            AntiWindup::None => i + i_rate * dt,
            AntiWindup::Clamping => {
                let above = u_unsat > u_sat && i_rate > 0.0;
                let below = u_unsat < u_sat && i_rate < 0.0;
                if above || below {
                    i
                } else {
                    i + i_rate * dt
                }
            }
            AntiWindup::BackCalculation { tracking_time } => {
                let beta = (dt / tracking_time).min(1.0);
                i + i_rate * dt + beta * (u_sat - u_unsat)
            }
        }
    }
}

/// Configuration of [`Pid`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidConfig {
    /// Vehicle parameters (wheelbase and understeer gradient for the
    /// feedforward, steering limits `steer_min`/`steer_max` for the output).
    pub vehicle: VehicleParams,
    /// Proportional gain on the lateral error, rad/m.
    pub kp: f64,
    /// Integral gain, rad/(m·s).
    pub ki: f64,
    /// Derivative gain (on the measured lateral offset), rad·s/m.
    pub kd: f64,
    /// Gain on the heading error, rad/rad (`δ` gets `−k_heading e_ψ`).
    pub k_heading: f64,
    /// Time constant `Tf` of the first-order derivative filter, s (≥ 0; 0 = unfiltered).
    pub derivative_filter_time: f64,
    /// Anti-windup scheme of the integrator.
    pub anti_windup: AntiWindup,
    /// Add the steady-state curvature feedforward `L κ + K_v v² κ`, rad.
    pub curvature_feedforward: bool,
    /// Speed `v₀` (m/s, ≥ 0) above which the gains are scaled down (module
    /// docs); 0 disables the scheduling.
    pub nominal_speed: f64,
}

impl Default for PidConfig {
    /// Gains for the f1tenth 1:10 car at 1–6 m/s: with the kinematic
    /// approximation the P/heading loop has `ω_n = v sqrt(kp/L) ≈ 3.5 rad/s`
    /// at 2 m/s and damping ≈ 0.8.
    fn default() -> Self {
        PidConfig {
            vehicle: VehicleParams::f1tenth(),
            kp: 1.0,
            ki: 0.2,
            kd: 0.05,
            k_heading: 1.0,
            derivative_filter_time: 0.05,
            anti_windup: AntiWindup::Clamping,
            curvature_feedforward: true,
            nominal_speed: 2.0,
        }
    }
}

impl PidConfig {
    /// Checks gains (finite, ≥ 0), the filter time (finite, ≥ 0), the
    /// anti-windup parameters and the vehicle parameters.
    ///
    /// # Errors
    /// [`MpcError::InvalidConfig`] naming the field, or [`MpcError::Vehicle`].
    pub fn validate(&self) -> Result<(), MpcError> {
        self.vehicle.validate()?;
        for (name, v) in [
            ("kp", self.kp),
            ("ki", self.ki),
            ("kd", self.kd),
            ("k_heading", self.k_heading),
            ("derivative_filter_time", self.derivative_filter_time),
            ("nominal_speed", self.nominal_speed),
        ] {
            non_negative(name, v)?;
        }
        self.anti_windup.validate()
    }
}

impl PidConfig {
    /// Gain scale `σ = min(1, v₀/v)` at speed `v` (m/s); 1 when the
    /// scheduling is disabled (`nominal_speed = 0`) or `v ≤ v₀`.
    pub fn gain_scale(&self, v: f64) -> f64 {
        if self.nominal_speed > 0.0 && v > self.nominal_speed {
            self.nominal_speed / v
        } else {
            1.0
        }
    }
}

/// PID lane-keeping controller (see the module docs).
#[derive(Debug, Clone)]
pub struct Pid {
    config: PidConfig,
    setpoint: f64,
    integral: f64,
    derivative: f64,
    prev_e_y: Option<f64>,
    s_hint: Option<f64>,
    diag: Diagnostics,
}

impl Pid {
    /// Builds the controller after validating `config`.
    ///
    /// # Errors
    /// See [`PidConfig::validate`].
    pub fn new(config: PidConfig) -> Result<Self, MpcError> {
        config.validate()?;
        Ok(Pid {
            config,
            setpoint: 0.0,
            integral: 0.0,
            derivative: 0.0,
            prev_e_y: None,
            s_hint: None,
            diag: Diagnostics::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &PidConfig {
        &self.config
    }

    /// Current integral term, rad (its contribution to the steering angle).
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// Current filtered derivative term, rad.
    pub fn derivative(&self) -> f64 {
        self.derivative
    }

    /// Desired lateral offset from the path, m (left positive; default 0).
    pub fn setpoint(&self) -> f64 {
        self.setpoint
    }

    /// Sets the desired lateral offset, m. Non-finite values are ignored.
    pub fn set_setpoint(&mut self, offset: f64) {
        if offset.is_finite() {
            self.setpoint = offset;
        }
    }
}

impl Controller for Pid {
    fn name(&self) -> &'static str {
        "pid"
    }

    fn step(&mut self, state: &VehicleState, path: &Path, dt: f64) -> Result<Command, MpcError> {
        let t0 = Instant::now();
        check_step_inputs(state, path, dt)?;
        let pose = project(path, state.x, state.y, state.yaw, self.s_hint)?;
        let c = &self.config;
        let e = self.setpoint - pose.e_y;
        let sigma = c.gain_scale(state.v);
        let (kp, ki, kd, kh) = (
            c.kp * sigma * sigma,
            c.ki * sigma * sigma,
            c.kd * sigma * sigma,
            c.k_heading * sigma,
        );
        let tf = c.derivative_filter_time;
        let d_new = match self.prev_e_y {
            Some(prev) => (tf * self.derivative - kd * (pose.e_y - prev)) / (tf + dt),
            None => 0.0,
        };
        let ff = if c.curvature_feedforward {
            kinematic_feedforward(&c.vehicle, state.v, pose.curvature)
        } else {
            0.0
        };
        let u = kp * e + self.integral + d_new - kh * pose.e_psi + ff;
        let u_sat = u.clamp(c.vehicle.steer_min, c.vehicle.steer_max);
        let i_new = c.anti_windup.update(self.integral, ki * e, u, u_sat, dt);
        if !(u_sat.is_finite() && i_new.is_finite() && d_new.is_finite()) {
            return Err(MpcError::Numerical("pid: non-finite control".into()));
        }
        self.derivative = d_new;
        self.integral = i_new;
        self.prev_e_y = Some(pose.e_y);
        self.s_hint = Some(pose.s);
        fill_diag(&mut self.diag, &pose, t0);
        Ok(Command {
            steer: u_sat,
            speed: None,
            accel: None,
        })
    }

    fn diagnostics(&self) -> &Diagnostics {
        &self.diag
    }

    fn reset(&mut self) {
        self.integral = 0.0;
        self.derivative = 0.0;
        self.prev_e_y = None;
        self.s_hint = None;
        self.diag = Diagnostics::default();
    }
}

/// Steady-state steering for curvature `kappa` (1/m) at speed `v` (m/s):
/// `L κ + K_v v² κ` (rad), the linear single-track result with wheelbase `L`
/// and understeer gradient `K_v` ([`VehicleParams::understeer_gradient`]).
pub fn kinematic_feedforward(p: &VehicleParams, v: f64, kappa: f64) -> f64 {
    (p.wheelbase() + p.understeer_gradient() * v * v) * kappa
}

pub(crate) fn non_negative(name: &str, v: f64) -> Result<(), MpcError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(MpcError::InvalidConfig(format!(
            "{name} = {v} must be finite and >= 0"
        )))
    }
}

pub(crate) fn positive(name: &str, v: f64) -> Result<(), MpcError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(MpcError::InvalidConfig(format!(
            "{name} = {v} must be finite and > 0"
        )))
    }
}

/// Common argument checks of [`Controller::step`]: non-finite state →
/// [`MpcError::NonFinite`], non-positive or non-finite `dt` →
/// [`MpcError::InvalidTimeStep`], a path with non-positive or non-finite
/// length → [`MpcError::BadPath`].
pub(crate) fn check_step_inputs(
    state: &VehicleState,
    path: &Path,
    dt: f64,
) -> Result<(), MpcError> {
    if !state.is_finite() {
        return Err(MpcError::NonFinite("vehicle state"));
    }
    if !(dt.is_finite() && dt > 0.0) {
        return Err(MpcError::InvalidTimeStep(dt));
    }
    let len = path.length();
    if !(len.is_finite() && len > 0.0) {
        return Err(MpcError::BadPath(format!("path length {len} m")));
    }
    Ok(())
}

/// Frenet projection of a point; projection failures are reported as
/// [`MpcError::BadPath`], a non-finite result likewise.
pub(crate) fn project(
    path: &Path,
    x: f64,
    y: f64,
    yaw: f64,
    s_hint: Option<f64>,
) -> Result<FrenetPose, MpcError> {
    let hint = s_hint.filter(|s| s.is_finite());
    let pose = path
        .project(x, y, yaw, hint)
        .map_err(|e| MpcError::BadPath(format!("projection failed: {e}")))?;
    if [pose.s, pose.e_y, pose.e_psi, pose.curvature, pose.heading]
        .iter()
        .all(|v| v.is_finite())
    {
        Ok(pose)
    } else {
        Err(MpcError::BadPath(
            "projection gave a non-finite pose".into(),
        ))
    }
}

pub(crate) fn fill_diag(diag: &mut Diagnostics, pose: &FrenetPose, t0: Instant) {
    diag.status = SolveStatus::NotApplicable;
    diag.iterations = 0;
    diag.e_y = pose.e_y;
    diag.e_psi = pose.e_psi;
    diag.solve_time_s = t0.elapsed().as_secs_f64();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamping_freezes_only_into_saturation() {
        let aw = AntiWindup::Clamping;
        // Saturated high and error pushing higher: frozen.
        assert_eq!(aw.update(0.3, 1.0, 0.6, 0.4, 0.1), 0.3);
        // Saturated high but error pulling back: integrates.
        assert!((aw.update(0.3, -1.0, 0.6, 0.4, 0.1) - 0.2).abs() < 1e-15);
        // Unsaturated: integrates.
        assert!((aw.update(0.3, 1.0, 0.2, 0.2, 0.1) - 0.4).abs() < 1e-15);
    }

    #[test]
    fn back_calculation_tracks_saturation() {
        let aw = AntiWindup::BackCalculation { tracking_time: 0.5 };
        // i' = i + ki e dt + dt/Tt (u_sat - u)
        let i = aw.update(0.0, 1.0, 1.0, 0.4, 0.1);
        assert!((i - (0.1 + 0.2 * (0.4 - 1.0))).abs() < 1e-15);
        assert!(AntiWindup::BackCalculation { tracking_time: 0.0 }
            .validate()
            .is_err());
    }
}
