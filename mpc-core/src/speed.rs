//! Longitudinal speed tracking with a curvature speed limit.
//!
//! Each step the target speed is
//!
//! ```text
//! v_target = clamp(min(v_ref, sqrt(a_y,max / |κ_ahead|)), v_min, v_max)
//! ```
//!
//! where `κ_ahead` is the largest path curvature magnitude the caller sees
//! ahead (1/m), so the lateral acceleration `v² |κ|` stays below
//! `lat_accel_max`. A PI controller on `e = v_target − v_meas` gives the
//! acceleration command
//!
//! ```text
//! a = kp e + I,        I ← I + ki e dt  (with anti-windup, see [`AntiWindup`])
//! ```
//!
//! which is clamped to `[−decel_max, accel_max]` and then jerk limited:
//! `|a_k − a_{k−1}| ≤ jerk_max dt`. The anti-windup acts on the final
//! (accel- and jerk-limited) output.

use crate::pid::{non_negative, positive, AntiWindup};
use crate::MpcError;

/// Configuration of [`SpeedTracker`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedConfig {
    /// Proportional gain, (m/s²)/(m/s) = 1/s.
    pub kp: f64,
    /// Integral gain, 1/s².
    pub ki: f64,
    /// Largest forward acceleration, m/s² (> 0).
    pub accel_max: f64,
    /// Largest deceleration magnitude, m/s² (> 0; the command is ≥ −decel_max).
    pub decel_max: f64,
    /// Largest rate of change of the acceleration command, m/s³ (> 0; `f64::INFINITY` disables).
    pub jerk_max: f64,
    /// Largest lateral acceleration `a_y,max` used for the curvature speed limit, m/s² (> 0).
    pub lat_accel_max: f64,
    /// Largest target speed, m/s.
    pub v_max: f64,
    /// Smallest target speed, m/s (≤ v_max).
    pub v_min: f64,
    /// Anti-windup scheme of the integrator.
    pub anti_windup: AntiWindup,
}

impl Default for SpeedConfig {
    /// Values for the f1tenth 1:10 car.
    fn default() -> Self {
        SpeedConfig {
            kp: 2.0,
            ki: 0.5,
            accel_max: 3.0,
            decel_max: 5.0,
            jerk_max: 30.0,
            lat_accel_max: 4.0,
            v_max: 8.0,
            v_min: 0.0,
            anti_windup: AntiWindup::Clamping,
        }
    }
}

impl SpeedConfig {
    /// Checks the fields (see their docs).
    ///
    /// # Errors
    /// [`MpcError::InvalidConfig`] naming the field.
    pub fn validate(&self) -> Result<(), MpcError> {
        non_negative("kp", self.kp)?;
        non_negative("ki", self.ki)?;
        positive("accel_max", self.accel_max)?;
        positive("decel_max", self.decel_max)?;
        if self.jerk_max.is_nan() || self.jerk_max <= 0.0 {
            return Err(MpcError::InvalidConfig(format!(
                "jerk_max = {} m/s³ must be > 0",
                self.jerk_max
            )));
        }
        positive("lat_accel_max", self.lat_accel_max)?;
        if !(self.v_min.is_finite() && self.v_max.is_finite() && self.v_min <= self.v_max) {
            return Err(MpcError::InvalidConfig(format!(
                "speed range [v_min, v_max] = [{}, {}] m/s must be finite with v_min <= v_max",
                self.v_min, self.v_max
            )));
        }
        self.anti_windup.validate()
    }
}

/// Output of [`SpeedTracker::step`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SpeedCommand {
    /// Target speed after the curvature limit and the `[v_min, v_max]` clamp, m/s.
    pub speed: f64,
    /// Acceleration command after the acceleration and jerk limits, m/s².
    pub accel: f64,
}

/// Largest speed (m/s) at which a curve of curvature `kappa_abs` (1/m) keeps
/// the lateral acceleration at or below `lat_accel_max` (m/s²):
/// `sqrt(a_y,max / |κ|)`; `f64::INFINITY` for `κ = 0`. The sign of `kappa_abs`
/// is ignored; a NaN argument or a non-positive `lat_accel_max` gives 0.
///
/// ```
/// use mpc_core::speed::curvature_speed_limit;
/// // R = 4 m curve, 4 m/s² lateral: v = sqrt(4 · 4) = 4 m/s.
/// assert_eq!(curvature_speed_limit(0.25, 4.0), 4.0);
/// assert_eq!(curvature_speed_limit(0.0, 4.0), f64::INFINITY);
/// ```
pub fn curvature_speed_limit(kappa_abs: f64, lat_accel_max: f64) -> f64 {
    let k = kappa_abs.abs();
    if k.is_nan() || lat_accel_max.is_nan() || lat_accel_max <= 0.0 {
        return 0.0;
    }
    if k == 0.0 {
        return f64::INFINITY;
    }
    (lat_accel_max / k).sqrt()
}

/// PI speed tracker with curvature limit, acceleration/jerk limits and anti-windup.
#[derive(Debug, Clone)]
pub struct SpeedTracker {
    config: SpeedConfig,
    integral: f64,
    last: SpeedCommand,
}

impl SpeedTracker {
    /// Builds the tracker after validating `config`.
    ///
    /// # Errors
    /// See [`SpeedConfig::validate`].
    pub fn new(config: SpeedConfig) -> Result<Self, MpcError> {
        config.validate()?;
        Ok(SpeedTracker {
            config,
            integral: 0.0,
            last: SpeedCommand::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SpeedConfig {
        &self.config
    }

    /// Current integral term, m/s².
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// The last command returned by [`SpeedTracker::step`].
    pub fn last_command(&self) -> SpeedCommand {
        self.last
    }

    /// One control step.
    ///
    /// * `v_meas` — measured longitudinal speed, m/s;
    /// * `v_ref` — requested speed, m/s;
    /// * `kappa_ahead_max_abs` — largest |curvature| ahead, 1/m;
    /// * `dt` — control period, s.
    ///
    /// Safe branch: when any argument is non-finite (a NaN curvature, say) or
    /// `dt ≤ 0`, the state is left unchanged and the previous command is
    /// returned. Use [`SpeedTracker::try_step`] to get an error instead.
    pub fn step(
        &mut self,
        v_meas: f64,
        v_ref: f64,
        kappa_ahead_max_abs: f64,
        dt: f64,
    ) -> SpeedCommand {
        self.try_step(v_meas, v_ref, kappa_ahead_max_abs, dt)
            .unwrap_or(self.last)
    }

    /// [`SpeedTracker::step`] that reports bad arguments.
    ///
    /// # Errors
    /// [`MpcError::NonFinite`] for non-finite `v_meas`, `v_ref` or
    /// `kappa_ahead_max_abs`; [`MpcError::InvalidTimeStep`] for `dt` not
    /// finite and > 0. The state is unchanged on error.
    pub fn try_step(
        &mut self,
        v_meas: f64,
        v_ref: f64,
        kappa_ahead_max_abs: f64,
        dt: f64,
    ) -> Result<SpeedCommand, MpcError> {
        if !v_meas.is_finite() {
            return Err(MpcError::NonFinite("measured speed"));
        }
        if !v_ref.is_finite() {
            return Err(MpcError::NonFinite("reference speed"));
        }
        if !kappa_ahead_max_abs.is_finite() {
            return Err(MpcError::NonFinite("curvature ahead"));
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(MpcError::InvalidTimeStep(dt));
        }
        let c = &self.config;
        let v_curve = curvature_speed_limit(kappa_ahead_max_abs, c.lat_accel_max);
        let speed = v_ref.min(v_curve).clamp(c.v_min, c.v_max);
        let e = speed - v_meas;
        let a_unsat = c.kp * e + self.integral;
        let a_lim = a_unsat.clamp(-c.decel_max, c.accel_max);
        let max_da = c.jerk_max * dt;
        let a = a_lim.clamp(self.last.accel - max_da, self.last.accel + max_da);
        self.integral = c
            .anti_windup
            .update(self.integral, c.ki * e, a_unsat, a, dt);
        self.last = SpeedCommand { speed, accel: a };
        Ok(self.last)
    }

    /// Clears the integrator and the previous command (acceleration 0).
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.last = SpeedCommand::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curvature_limit_values() {
        assert_eq!(curvature_speed_limit(0.0, 4.0), f64::INFINITY);
        assert!((curvature_speed_limit(0.25, 4.0) - 4.0).abs() < 1e-15);
        assert!((curvature_speed_limit(-0.25, 4.0) - 4.0).abs() < 1e-15);
        assert_eq!(curvature_speed_limit(f64::NAN, 4.0), 0.0);
    }

    #[test]
    fn jerk_and_accel_limits_hold() {
        let cfg = SpeedConfig::default();
        let mut t = SpeedTracker::new(cfg).unwrap();
        let dt = 0.01;
        let mut prev = 0.0;
        for _ in 0..200 {
            let cmd = t.step(0.0, 5.0, 0.0, dt);
            assert!(cmd.accel <= cfg.accel_max + 1e-12);
            assert!((cmd.accel - prev).abs() <= cfg.jerk_max * dt + 1e-12);
            prev = cmd.accel;
        }
        assert!((prev - cfg.accel_max).abs() < 1e-12);
    }
}
