//! Actuator models: steering angle and rate limits, first-order servo lag,
//! pure transport delay, and longitudinal speed/acceleration limits.
//!
//! Steering angles are in rad (positive left), rates in rad/s, times in s.
//!
//! [`SteeringActuator::step`] applies, in this order:
//! 1. **pure delay** of `delay_steps` calls: the command used now is the one
//!    given `delay_steps` calls earlier (a ring buffer allocated once in
//!    [`SteeringActuator::new`]; before enough commands have arrived it holds
//!    the angle given to [`SteeringActuator::reset`], initially 0);
//! 2. **first-order lag** `τ δ̇ = c − δ`, discretised exactly for a command
//!    held over the step (zero-order hold):
//!    `δ_lag = c + (δ − c) e^{−dt/τ}` (`τ = 0` means no lag, `δ_lag = c`);
//!    so a unit step from 0 gives exactly `1 − e^{−t/τ}` at the sample times;
//! 3. **rate limit**: the change per step is clipped to `±rate_max · dt`;
//! 4. **angle limit**: the result is clipped to `[min, max]`.
//!
//! The lag state is the actual (limited) angle.

use crate::{VehicleError, VehicleParams};

/// Configuration of a [`SteeringActuator`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteeringConfig {
    /// Minimum steering angle, rad (< `max`).
    pub min: f64,
    /// Maximum steering angle, rad.
    pub max: f64,
    /// Maximum steering rate magnitude, rad/s (> 0; +∞ disables the limit).
    pub rate_max: f64,
    /// Servo first-order time constant τ, s (≥ 0; 0 = no lag).
    pub time_constant: f64,
    /// Pure delay in calls of [`SteeringActuator::step`] (0 = none).
    pub delay_steps: usize,
}

impl Default for SteeringConfig {
    /// f1tenth limits (±0.4189 rad, 3.2 rad/s), no lag, no delay.
    fn default() -> Self {
        SteeringConfig::from_params(&VehicleParams::f1tenth())
    }
}

impl SteeringConfig {
    /// Limits from vehicle parameters (`steer_min`, `steer_max`, and the smaller
    /// of `|steer_rate_min|`, `steer_rate_max` as symmetric rate limit), no lag
    /// and no delay.
    pub fn from_params(p: &VehicleParams) -> Self {
        SteeringConfig {
            min: p.steer_min,
            max: p.steer_max,
            rate_max: p.steer_rate_max.min(-p.steer_rate_min),
            time_constant: 0.0,
            delay_steps: 0,
        }
    }

    /// Checks the ranges documented on the fields.
    pub fn validate(&self) -> Result<(), VehicleError> {
        let bad = |name, value, reason| {
            Err(VehicleError::InvalidParameter {
                name,
                value,
                reason,
            })
        };
        if !self.min.is_finite() {
            return bad("min", self.min, "must be finite");
        }
        if !self.max.is_finite() || self.max <= self.min {
            return bad("max", self.max, "must be finite and > min");
        }
        if self.rate_max.is_nan() || self.rate_max <= 0.0 {
            return bad("rate_max", self.rate_max, "must be > 0 rad/s");
        }
        if !self.time_constant.is_finite() || self.time_constant < 0.0 {
            return bad(
                "time_constant",
                self.time_constant,
                "must be finite and >= 0 s",
            );
        }
        if self.delay_steps > 1_000_000 {
            return bad("delay_steps", self.delay_steps as f64, "must be <= 1e6");
        }
        Ok(())
    }
}

/// Steering actuator with delay, lag, rate and angle limits (module docs).
#[derive(Debug, Clone)]
pub struct SteeringActuator {
    config: SteeringConfig,
    angle: f64,
    /// Ring buffer of the last `delay_steps` commands.
    buf: Vec<f64>,
    head: usize,
}

impl SteeringActuator {
    /// Builds the actuator at angle 0 (clipped into the limits); allocates the
    /// delay buffer once. Errors: [`SteeringConfig::validate`].
    pub fn new(config: SteeringConfig) -> Result<Self, VehicleError> {
        config.validate()?;
        let mut a = SteeringActuator {
            config,
            angle: 0.0,
            buf: vec![0.0; config.delay_steps],
            head: 0,
        };
        a.reset(0.0);
        Ok(a)
    }

    /// The configuration.
    pub fn config(&self) -> &SteeringConfig {
        &self.config
    }

    /// Current actual steering angle, rad.
    pub fn angle(&self) -> f64 {
        self.angle
    }

    /// Sets the angle (rad, clipped into the limits; a non-finite value is
    /// taken as 0) and fills the delay line with it.
    pub fn reset(&mut self, angle: f64) {
        let a = if angle.is_finite() { angle } else { 0.0 };
        self.angle = a.clamp(self.config.min, self.config.max);
        self.buf.fill(self.angle);
        self.head = 0;
    }

    /// Pushes `command` into the delay line and returns the delayed command.
    fn delay(&mut self, command: f64) -> f64 {
        match self.buf.get_mut(self.head) {
            Some(slot) => {
                let out = *slot;
                *slot = command;
                self.head = (self.head + 1) % self.config.delay_steps.max(1);
                out
            }
            None => command,
        }
    }

    /// Lag, rate and angle limit applied from `delta` toward command `c` over `dt`.
    fn dynamics(&self, delta: f64, c: f64, dt: f64) -> f64 {
        let cfg = &self.config;
        let lagged = if cfg.time_constant > 0.0 {
            c + (delta - c) * (-dt / cfg.time_constant).exp()
        } else {
            c
        };
        let max_step = cfg.rate_max * dt;
        // Within the rate limit use `lagged` itself (exact, no round-off);
        // max/min instead of clamp: cannot panic.
        let change = lagged - delta;
        let next = if change.abs() <= max_step {
            lagged
        } else {
            delta + change.max(-max_step).min(max_step)
        };
        next.max(cfg.min).min(cfg.max)
    }

    /// Advances the actuator by `dt` seconds with a new steering `command`
    /// (rad) and returns the actual angle (rad).
    ///
    /// Safe branches: if `dt` is not finite and > 0 nothing happens (the
    /// current angle is returned, the delay line does not advance); a
    /// non-finite `command` is replaced by the current angle (hold).
    /// Use [`SteeringActuator::try_step`] to get an error instead.
    pub fn step(&mut self, command: f64, dt: f64) -> f64 {
        if !dt.is_finite() || dt <= 0.0 {
            return self.angle;
        }
        let cmd = if command.is_finite() {
            command
        } else {
            self.angle
        };
        let c = self.delay(cmd);
        self.angle = self.dynamics(self.angle, c, dt);
        self.angle
    }

    /// Checked [`SteeringActuator::step`]: errors on non-finite `command`
    /// ([`VehicleError::NonFinite`]) or `dt` not finite and > 0
    /// ([`VehicleError::InvalidParameter`]); the state is unchanged on error.
    pub fn try_step(&mut self, command: f64, dt: f64) -> Result<f64, VehicleError> {
        if !command.is_finite() {
            return Err(VehicleError::NonFinite {
                what: "steering command",
            });
        }
        if !dt.is_finite() || dt <= 0.0 {
            return Err(VehicleError::InvalidParameter {
                name: "dt",
                value: dt,
                reason: "step must be finite and > 0 s",
            });
        }
        Ok(self.step(command, dt))
    }

    /// Steering rate `v_δ` (rad/s) to feed a rate-input model such as
    /// CommonRoad ST/KS over the next `dt` seconds so that the model's angle
    /// goes from `delta_now` to where this actuator's lag, rate and angle
    /// limits would take it for `command` (no delay; `&self` is not changed).
    /// `|v_δ| ≤ rate_max`. Returns 0 for `dt` not finite and > 0 or
    /// non-finite arguments.
    pub fn rate_for_st(&self, delta_now: f64, command: f64, dt: f64) -> f64 {
        if !dt.is_finite() || dt <= 0.0 || !delta_now.is_finite() || !command.is_finite() {
            return 0.0;
        }
        let next = self.dynamics(delta_now, command, dt);
        ((next - delta_now) / dt).clamp(-self.config.rate_max, self.config.rate_max)
    }
}

/// Longitudinal limits: speed range and acceleration/deceleration bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedLimits {
    /// Minimum speed, m/s (negative allows reversing).
    pub v_min: f64,
    /// Maximum speed, m/s (> `v_min`).
    pub v_max: f64,
    /// Maximum acceleration, m/s² (> 0).
    pub accel_max: f64,
    /// Maximum deceleration magnitude, m/s² (> 0); accelerations below
    /// `−decel_max` are clipped.
    pub decel_max: f64,
}

impl Default for SpeedLimits {
    /// f1tenth limits: v ∈ [−5, 20] m/s, ±9.51 m/s².
    fn default() -> Self {
        SpeedLimits::from_params(&VehicleParams::f1tenth())
    }
}

impl SpeedLimits {
    /// From vehicle parameters (`v_min`, `v_max`, `accel_max` used for both
    /// acceleration and deceleration, as in CommonRoad).
    pub fn from_params(p: &VehicleParams) -> Self {
        SpeedLimits {
            v_min: p.v_min,
            v_max: p.v_max,
            accel_max: p.accel_max,
            decel_max: p.accel_max,
        }
    }

    /// Checks the ranges documented on the fields.
    pub fn validate(&self) -> Result<(), VehicleError> {
        let bad = |name, value, reason| {
            Err(VehicleError::InvalidParameter {
                name,
                value,
                reason,
            })
        };
        if !self.v_min.is_finite() {
            return bad("v_min", self.v_min, "must be finite");
        }
        if !self.v_max.is_finite() || self.v_max <= self.v_min {
            return bad("v_max", self.v_max, "must be finite and > v_min");
        }
        if !self.accel_max.is_finite() || self.accel_max <= 0.0 {
            return bad("accel_max", self.accel_max, "must be finite and > 0");
        }
        if !self.decel_max.is_finite() || self.decel_max <= 0.0 {
            return bad("decel_max", self.decel_max, "must be finite and > 0");
        }
        Ok(())
    }

    /// Speed clipped to `[v_min, v_max]`, m/s. Never panics, even for an
    /// unvalidated config (`max(v_min)` is applied first, then `min(v_max)`);
    /// a NaN speed gives `v_min` (`f64::max` ignores NaN).
    pub fn clamp_speed(&self, v: f64) -> f64 {
        v.max(self.v_min).min(self.v_max)
    }

    /// Acceleration clipped to `[−decel_max, accel_max]`, m/s² (same
    /// no-panic/NaN rules as [`SpeedLimits::clamp_speed`]).
    pub fn clamp_accel(&self, a: f64) -> f64 {
        a.max(-self.decel_max).min(self.accel_max)
    }

    /// Acceleration clipped as [`SpeedLimits::clamp_accel`] and further so that
    /// `v + a·dt` stays in `[v_min, v_max]` (for `v` inside the range; `dt` in s,
    /// not finite and > 0 gives just `clamp_accel`).
    pub fn clamp_accel_at(&self, v: f64, a: f64, dt: f64) -> f64 {
        let a = self.clamp_accel(a);
        if !dt.is_finite() || dt <= 0.0 {
            return a;
        }
        let hi = ((self.v_max - v) / dt).max(-self.decel_max);
        let lo = ((self.v_min - v) / dt).min(self.accel_max);
        a.max(lo).min(hi)
    }
}
