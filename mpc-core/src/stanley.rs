//! Stanley lateral controller (Hoffmann, Tomlin, Montemerlo & Thrun,
//! "Autonomous automobile trajectory tracking for off-road driving", ACC
//! 2007; Snider, "Automatic steering methods for autonomous automobile path
//! tracking", CMU-RI-TR-09-08, 2009, §2.3).
//!
//! # Control law
//!
//! The error is measured at the **front axle**: the controller receives the
//! state at the CoG and computes the front-axle centre
//! `p_f = p + l_f (cos ψ, sin ψ)`, projects it on the path and gets the
//! front lateral offset `e_f` (m, positive left of the path), the heading
//! error `e_ψ = ψ − ψ_path(s_f)` and the path curvature `κ(s_f)`. Then
//!
//! ```text
//! δ_raw = −k_heading e_ψ − atan(k e_f / (k_soft + v)) − k_yaw (r − v κ)
//! δ     = δ_raw + k_steer (δ_prev − δ_raw)          (steering damping)
//! ```
//!
//! with `v = max(v_x, 0)` the longitudinal speed and `r` the measured yaw
//! rate. The signs follow the ISO convention of this crate (left positive): a
//! car left of the path steers right. `k_soft` keeps the gain finite at low
//! speed; the yaw-rate damping term is Hoffmann's `k_d,yaw (r_meas − r_traj)`
//! with `r_traj = v κ`; the steering damping is the discrete
//! `k_d,steer (δ(i) − δ(i+1))` term of Snider (§2.3.2), written as a convex
//! blend with the previous command (`0 ≤ k_steer < 1`). The output is clamped
//! to the steering limits.
//!
//! With all gains positive and a kinematic car whose front axle is on a
//! circle, zero front error gives `δ = −e_ψ = asin(L/R)`, the kinematic
//! steady-state steering of that circle, so no curvature feedforward is needed.

use std::time::Instant;

use crate::pid::{check_step_inputs, fill_diag, non_negative, project};
use crate::{Command, Controller, Diagnostics, MpcError, VehicleState};
use vehicle_models::{Path, VehicleParams};

/// Configuration of [`Stanley`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StanleyConfig {
    /// Vehicle parameters (`l_f` for the front axle, steering limits).
    pub vehicle: VehicleParams,
    /// Cross-track gain `k`, 1/s (`atan(k e_f / (k_soft + v))`).
    pub k: f64,
    /// Softening speed `k_soft`, m/s (> 0 keeps the law finite at standstill).
    pub k_soft: f64,
    /// Gain of the heading term, rad/rad (1 in the original law).
    pub k_heading: f64,
    /// Yaw-rate damping gain `k_yaw`, s (rad per rad/s), on `r − v κ`.
    pub k_yaw: f64,
    /// Steering damping `k_steer` in `[0, 1)`: weight of the previous command.
    pub k_steer: f64,
}

impl Default for StanleyConfig {
    /// Gains for the f1tenth 1:10 car at 1–6 m/s.
    fn default() -> Self {
        StanleyConfig {
            vehicle: VehicleParams::f1tenth(),
            k: 2.0,
            k_soft: 0.5,
            k_heading: 1.0,
            k_yaw: 0.02,
            k_steer: 0.1,
        }
    }
}

impl StanleyConfig {
    /// Checks gains (finite, ≥ 0; `k_soft > 0`; `k_steer < 1`) and the vehicle.
    ///
    /// # Errors
    /// [`MpcError::InvalidConfig`] naming the field, or [`MpcError::Vehicle`].
    pub fn validate(&self) -> Result<(), MpcError> {
        self.vehicle.validate()?;
        non_negative("k", self.k)?;
        crate::pid::positive("k_soft", self.k_soft)?;
        non_negative("k_heading", self.k_heading)?;
        non_negative("k_yaw", self.k_yaw)?;
        non_negative("k_steer", self.k_steer)?;
        if self.k_steer >= 1.0 {
            return Err(MpcError::InvalidConfig(format!(
                "k_steer = {} must be < 1",
                self.k_steer
            )));
        }
        Ok(())
    }
}

/// Stanley controller (see the module docs).
#[derive(Debug, Clone)]
pub struct Stanley {
    config: StanleyConfig,
    prev_cmd: Option<f64>,
    s_hint: Option<f64>,
    front_e_y: f64,
    diag: Diagnostics,
}

impl Stanley {
    /// Builds the controller after validating `config`.
    ///
    /// # Errors
    /// See [`StanleyConfig::validate`].
    pub fn new(config: StanleyConfig) -> Result<Self, MpcError> {
        config.validate()?;
        Ok(Stanley {
            config,
            prev_cmd: None,
            s_hint: None,
            front_e_y: 0.0,
            diag: Diagnostics::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &StanleyConfig {
        &self.config
    }

    /// Lateral offset of the front axle used in the last step, m (left positive).
    /// `Diagnostics::e_y` holds the same value.
    pub fn front_axle_error(&self) -> f64 {
        self.front_e_y
    }
}

impl Controller for Stanley {
    fn name(&self) -> &'static str {
        "stanley"
    }

    fn step(&mut self, state: &VehicleState, path: &Path, dt: f64) -> Result<Command, MpcError> {
        let t0 = Instant::now();
        check_step_inputs(state, path, dt)?;
        let c = &self.config;
        let (sn, cs) = state.yaw.sin_cos();
        let xf = state.x + c.vehicle.l_f * cs;
        let yf = state.y + c.vehicle.l_f * sn;
        let pose = project(path, xf, yf, state.yaw, self.s_hint)?;
        let v = state.v.max(0.0);
        let raw = -c.k_heading * pose.e_psi
            - (c.k * pose.e_y / (c.k_soft + v)).atan()
            - c.k_yaw * (state.yaw_rate - v * pose.curvature);
        let damped = match self.prev_cmd {
            Some(prev) => raw + c.k_steer * (prev - raw),
            None => raw,
        };
        let steer = damped.clamp(c.vehicle.steer_min, c.vehicle.steer_max);
        if !steer.is_finite() {
            return Err(MpcError::Numerical("stanley: non-finite steering".into()));
        }
        self.prev_cmd = Some(steer);
        self.s_hint = Some(pose.s);
        self.front_e_y = pose.e_y;
        fill_diag(&mut self.diag, &pose, t0);
        Ok(Command {
            steer,
            speed: None,
            accel: None,
        })
    }

    fn diagnostics(&self) -> &Diagnostics {
        &self.diag
    }

    fn reset(&mut self) {
        self.prev_cmd = None;
        self.s_hint = None;
        self.front_e_y = 0.0;
        self.diag = Diagnostics::default();
    }
}
