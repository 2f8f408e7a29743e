//! Gain-scheduled discrete LQR on the lateral-error model, with curvature
//! feedforward.
//!
//! # Design
//!
//! The plant model is the Rajamani lateral-error model
//! ([`vehicle_models::models::LateralErrorModel`]), state
//! `x = [e_y, ė_y, e_ψ, ė_ψ]` at the CoG, input `δ`, ZOH-discretised at the
//! control period with [`vehicle_models::discretize::zoh`]. For each speed of
//! a uniform grid `speed_min..=speed_max` (`speed_points` values) the DARE is
//! solved ([`crate::riccati::dare`]) for the weights `Q`, `R`; the gains
//! `K(v)` (1×4) are stored at construction. Each step interpolates `K`
//! linearly in the measured speed (clamped to the grid), so no allocation
//! and no Riccati solve happen per step. If `step` is called with a `dt`
//! whose relative difference from the design period exceeds
//! `redesign_tolerance`, the table is redesigned for the new period (this
//! redesign costs one DARE per grid speed and allocates in the DARE's
//! stability check; on failure the old table is kept and the error returned).
//!
//! # Control law
//!
//! The measured error state is
//! `e_y`, `ė_y = v_y cos e_ψ + v_x sin e_ψ`, `e_ψ`, `ė_ψ = r − v_x κ`
//! (from [`vehicle_models::Path::project`] at the CoG), and
//!
//! ```text
//! δ = −K(v) x + δ_ff,
//! δ_ff = L κ + K_v v² κ − k₃ (l_r κ − l_f m v² κ / (C_r L))
//! ```
//!
//! the feedforward of Rajamani, *Vehicle Dynamics and Control* (2nd ed.),
//! §3.2.2 (eq. 3.12 with the per-axle `C_r` in place of `2 C_αr`), where
//! `k₃ = K[2]` is the heading-error gain and `K_v` the understeer gradient.
//! It makes the steady-state lateral error of the linear model on a
//! constant-curvature path zero (the heading error settles at
//! `−l_r κ + l_f m v² κ /(C_r L)`). The output is clamped to the steering limits.
//!
//! Forward driving only: speeds below `speed_min` (including reverse) use
//! the gains at `speed_min`. [`Diagnostics::e_y`]/[`Diagnostics::e_psi`] are
//! at the CoG.

use std::time::Instant;

use nalgebra::{Matrix1, Matrix4, RowVector4, Vector4};
use vehicle_models::discretize::zoh;
use vehicle_models::models::LateralErrorModel;
use vehicle_models::{Path, VehicleParams};

use crate::pid::{check_step_inputs, fill_diag, positive, project};
use crate::riccati::dare;
use crate::{Command, Controller, Diagnostics, MpcError, VehicleState};

/// Most grid speeds of the gain table ([`LqrConfig::speed_points`]): one
/// DARE each at construction and at every redesign.
pub const MAX_SPEED_POINTS: usize = 10_000;

/// Configuration of [`Lqr`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LqrConfig {
    /// Vehicle parameters of the design model (and the steering limits).
    pub vehicle: VehicleParams,
    /// State weight `Q` on `[e_y, ė_y, e_ψ, ė_ψ]` (symmetric PSD; units 1/m², s²/m², 1/rad², s²/rad²).
    pub q: Matrix4<f64>,
    /// Steering weight `R`, 1/rad² (> 0).
    pub r: f64,
    /// Design control period, s (> 0).
    pub dt: f64,
    /// Lowest speed of the gain table, m/s (> 0; below it the gains at `speed_min` are used).
    pub speed_min: f64,
    /// Highest speed of the gain table, m/s (≥ `speed_min`; above it the gains at `speed_max`).
    pub speed_max: f64,
    /// Number of grid speeds (2..=[`MAX_SPEED_POINTS`]; 1 only when `speed_min == speed_max`).
    pub speed_points: usize,
    /// Add the curvature feedforward `δ_ff` (module docs).
    pub feedforward: bool,
    /// Relative control-period mismatch `|dt − dt_design|/dt_design` above
    /// which `step` redesigns the gain table (≥ 0; 0 redesigns on any change).
    pub redesign_tolerance: f64,
}

impl Default for LqrConfig {
    /// f1tenth car, 30 Hz, speeds 0.5–8 m/s in 0.5 m/s steps,
    /// `Q = diag(10, 1, 5, 0.5)`, `R = 1`.
    fn default() -> Self {
        LqrConfig {
            vehicle: VehicleParams::f1tenth(),
            q: Matrix4::from_diagonal(&Vector4::new(10.0, 1.0, 5.0, 0.5)),
            r: 1.0,
            dt: 1.0 / 30.0,
            speed_min: 0.5,
            speed_max: 8.0,
            speed_points: 16,
            feedforward: true,
            redesign_tolerance: 0.05,
        }
    }
}

impl LqrConfig {
    /// Checks the fields (see their docs); `Q`'s PSD-ness is checked by the DARE.
    ///
    /// # Errors
    /// [`MpcError::InvalidConfig`] naming the field, or [`MpcError::Vehicle`].
    pub fn validate(&self) -> Result<(), MpcError> {
        self.vehicle.validate()?;
        if !self.q.iter().all(|v| v.is_finite()) {
            return Err(MpcError::InvalidConfig("q has a non-finite entry".into()));
        }
        positive("r", self.r)?;
        positive("dt", self.dt)?;
        positive("speed_min", self.speed_min)?;
        positive("speed_max", self.speed_max)?;
        crate::pid::non_negative("redesign_tolerance", self.redesign_tolerance)?;
        if self.speed_max < self.speed_min {
            return Err(MpcError::InvalidConfig(format!(
                "speed_max = {} must be >= speed_min = {}",
                self.speed_max, self.speed_min
            )));
        }
        if self.speed_points == 0
            || (self.speed_points == 1 && self.speed_max > self.speed_min)
            || self.speed_points > MAX_SPEED_POINTS
        {
            return Err(MpcError::InvalidConfig(format!(
                "speed_points = {} must be in 2..={MAX_SPEED_POINTS} (MAX_SPEED_POINTS; 1 only when speed_min == speed_max)",
                self.speed_points
            )));
        }
        Ok(())
    }

    /// The `i`-th grid speed, m/s.
    pub fn grid_speed(&self, i: usize) -> f64 {
        if self.speed_points <= 1 {
            self.speed_min
        } else {
            self.speed_min
                + (self.speed_max - self.speed_min) * i as f64 / (self.speed_points - 1) as f64
        }
    }
}

/// Discrete `(A_d, B_d)` of the lateral-error model at speed `v` (m/s) and
/// period `dt` (s), ZOH; exactly what [`Lqr`] designs with.
///
/// # Errors
/// [`MpcError::Vehicle`] for a bad speed or parameters.
pub fn discrete_lateral_model(
    vehicle: &VehicleParams,
    v: f64,
    dt: f64,
) -> Result<(Matrix4<f64>, Vector4<f64>), MpcError> {
    let model = LateralErrorModel::new(*vehicle, v)?;
    let (a, b, _e) = model.matrices();
    let (ad, bd) = zoh::<4, 1, 5>(&a, &b, dt)?;
    Ok((ad, bd))
}

/// Gain-scheduled LQR lane keeper (see the module docs).
#[derive(Debug, Clone)]
pub struct Lqr {
    config: LqrConfig,
    design_dt: f64,
    gains: Vec<RowVector4<f64>>,
    scratch: Vec<RowVector4<f64>>,
    s_hint: Option<f64>,
    error_state: Vector4<f64>,
    diag: Diagnostics,
}

impl Lqr {
    /// Validates `config` and designs the gain table (one DARE per grid speed).
    ///
    /// # Errors
    /// See [`LqrConfig::validate`]; [`MpcError::InvalidConfig`] or
    /// [`MpcError::Numerical`] from [`dare`].
    pub fn new(config: LqrConfig) -> Result<Self, MpcError> {
        config.validate()?;
        let mut lqr = Lqr {
            config,
            design_dt: config.dt,
            gains: vec![RowVector4::zeros(); config.speed_points],
            scratch: vec![RowVector4::zeros(); config.speed_points],
            s_hint: None,
            error_state: Vector4::zeros(),
            diag: Diagnostics::default(),
        };
        lqr.design(config.dt)?;
        Ok(lqr)
    }

    fn design(&mut self, dt: f64) -> Result<(), MpcError> {
        let c = self.config;
        let r = Matrix1::new(c.r);
        for (i, g) in self.scratch.iter_mut().enumerate() {
            let v = c.grid_speed(i);
            let (ad, bd) = discrete_lateral_model(&c.vehicle, v, dt)?;
            let sol = dare(&ad, &bd, &c.q, &r)?;
            *g = sol.k;
        }
        std::mem::swap(&mut self.gains, &mut self.scratch);
        self.design_dt = dt;
        Ok(())
    }

    /// The configuration.
    pub fn config(&self) -> &LqrConfig {
        &self.config
    }

    /// Control period the current gain table was designed for, s.
    pub fn design_dt(&self) -> f64 {
        self.design_dt
    }

    /// The gain table: `gains()[i]` is `K` at [`LqrConfig::grid_speed`]`(i)`.
    pub fn gains(&self) -> &[RowVector4<f64>] {
        &self.gains
    }

    /// `K(v)` linearly interpolated on the grid (clamped at its ends); a
    /// non-finite `v` gives the gains at `speed_min`.
    pub fn gain_at(&self, v: f64) -> RowVector4<f64> {
        let c = &self.config;
        let n = self.gains.len();
        if n == 1 || !v.is_finite() || v <= c.speed_min {
            return self.gains[0];
        }
        if v >= c.speed_max {
            return self.gains[n - 1];
        }
        let pos = (v - c.speed_min) / (c.speed_max - c.speed_min) * (n - 1) as f64;
        let i = (pos.floor() as usize).min(n - 2);
        let w = pos - i as f64;
        self.gains[i] * (1.0 - w) + self.gains[i + 1] * w
    }

    /// Curvature feedforward `δ_ff` (rad) at speed `v` (m/s) and curvature
    /// `kappa` (1/m) with heading gain `k3` (module docs).
    pub fn feedforward(&self, v: f64, kappa: f64, k3: f64) -> f64 {
        let p = &self.config.vehicle;
        let l = p.wheelbase();
        let v2 = v * v;
        l * kappa + p.understeer_gradient() * v2 * kappa
            - k3 * (p.l_r * kappa - p.l_f * p.mass * v2 * kappa / (p.cornering_stiffness_rear * l))
    }

    /// Error state `[e_y, ė_y, e_ψ, ė_ψ]` measured in the last step.
    pub fn error_state(&self) -> Vector4<f64> {
        self.error_state
    }
}

impl Controller for Lqr {
    fn name(&self) -> &'static str {
        "lqr"
    }

    fn step(&mut self, state: &VehicleState, path: &Path, dt: f64) -> Result<Command, MpcError> {
        let t0 = Instant::now();
        check_step_inputs(state, path, dt)?;
        if ((dt - self.design_dt) / self.design_dt).abs() > self.config.redesign_tolerance {
            self.design(dt)?;
        }
        let pose = project(path, state.x, state.y, state.yaw, self.s_hint)?;
        let v = state.v;
        let (se, ce) = pose.e_psi.sin_cos();
        let x = Vector4::new(
            pose.e_y,
            state.v_y * ce + v * se,
            pose.e_psi,
            state.yaw_rate - v * pose.curvature,
        );
        let k = self.gain_at(v);
        let ff = if self.config.feedforward {
            self.feedforward(v, pose.curvature, k[2])
        } else {
            0.0
        };
        let p = &self.config.vehicle;
        let steer = (ff - (k * x)[(0, 0)]).clamp(p.steer_min, p.steer_max);
        if !steer.is_finite() {
            return Err(MpcError::Numerical("lqr: non-finite steering".into()));
        }
        self.error_state = x;
        self.s_hint = Some(pose.s);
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
        self.s_hint = None;
        self.error_state = Vector4::zeros();
        self.diag = Diagnostics::default();
    }
}
