//! Configuration of the lateral MPC ([`MpcConfig`]) and its parts.

use crate::speed::SpeedConfig;
use crate::MpcError;
use vehicle_models::VehicleParams;

/// Largest input delay (control periods) the ring buffer of in-flight
/// commands holds; `delay_steps` and `delay_s / dt` are clamped to it.
pub const MAX_DELAY_STEPS: usize = 64;

/// Largest prediction horizon (stages) [`MpcConfig::validate`] accepts. The
/// condensed QP is dense in the horizon (memory ∝ N², about 60 B × N²: 6 GB
/// at N = 10 000) and an interior-point solve costs ∝ N³, so a horizon of
/// 100 000 would abort the process on allocation; 500 stages (16 MB) is far
/// beyond any useful look-ahead (N = 10–50 in practice).
pub const MAX_HORIZON: usize = 500;

/// Prediction model of the lateral dynamics, linearised about the
/// equilibrium on the path's curvature (module `model`). Both models refer
/// the state to the centre of gravity and include the steering servo as a
/// first-order lag `δ̇ = (δ_cmd − δ)/τ`; the servo's pure delay is
/// [`MpcConfig::delay_s`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PredictionModel {
    /// Kinematic bicycle at the CoG: state `[e_y (m), e_ψ (rad), δ (rad)]`,
    /// no tyre slip (the body slip is the kinematic `β = atan(l_r tan δ / L)`).
    Kinematic {
        /// Steering lag time constant τ, seconds (> 0).
        steer_time_constant: f64,
    },
    /// Dynamic lateral-error model (Rajamani, per-axle cornering
    /// stiffness, `vehicle_models::models::LateralErrorModel`) plus the
    /// steering lag: state `[e_y (m), ė_y (m/s), e_ψ (rad), ė_ψ (rad/s), δ (rad)]`.
    Dynamic {
        /// Steering lag time constant τ, seconds (> 0).
        steer_time_constant: f64,
    },
    /// Model by regime: the dynamic model where tyre slip matters, the
    /// kinematic one where it does not. Tyre slip matters when the rear
    /// slip angle it takes to corner, `α_r = l_f m v² κ / (C_r L)`, is a
    /// sizeable part of the kinematic body slip `l_r κ`, i.e. when
    /// `ρ(v) = l_f m v² / (C_r L l_r) ≥ slip_ratio` (ρ is the relative error
    /// of the kinematic model's steady-state heading on any bend, and
    /// grows like `v²`). The switch speed is
    /// `v_s = sqrt(slip_ratio C_r L l_r / (l_f m))`
    /// ([`MpcConfig::switch_speed`]); the model changes when the measured
    /// speed crosses `v_s · 1.1` upwards or `v_s / 1.1` downwards. Both
    /// engines keep their disturbance observers and command histories
    /// current, so a switch is bumpless up to the models' difference.
    Auto {
        /// Steering lag time constant τ, seconds (> 0).
        steer_time_constant: f64,
        /// Threshold of `ρ(v)` above which the dynamic model is used (> 0).
        slip_ratio: f64,
    },
}

impl PredictionModel {
    /// Number of states of the model (3 kinematic, 5 dynamic; `Auto`: the
    /// dynamic model's 5, the larger one).
    pub fn nx(&self) -> usize {
        match self {
            PredictionModel::Kinematic { .. } => 3,
            PredictionModel::Dynamic { .. } | PredictionModel::Auto { .. } => 5,
        }
    }

    /// The steering lag time constant τ, seconds.
    pub fn steer_time_constant(&self) -> f64 {
        match *self {
            PredictionModel::Kinematic {
                steer_time_constant,
            }
            | PredictionModel::Dynamic {
                steer_time_constant,
            }
            | PredictionModel::Auto {
                steer_time_constant,
                ..
            } => steer_time_constant,
        }
    }
}

/// Which speed the prediction assumes along the horizon.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SpeedPrediction {
    /// The car follows this controller's own speed command
    /// ([`crate::speed::SpeedTracker`]: towards `v_ref`, slowed by the
    /// curvature speed limit, within its acceleration limits).
    #[default]
    Tracker,
    /// The speed is set by someone else (a driver, a speed planner, the
    /// testbed's scenario profile): hold the measured speed over the horizon.
    Measured,
}

/// Offset-free MPC: a disturbance observer.
///
/// Two constant disturbances `d` enter the prediction model (kinematic: a
/// lateral-velocity bias on `ė_y`, m/s, and a yaw-rate bias on `ė_ψ`,
/// rad/s; dynamic: a lateral-acceleration bias on `ë_y`, m/s², and a
/// yaw-acceleration bias on `ë_ψ`, rad/s²). Each step the observer
/// compares the measured state with the state the model predicted one
/// control period earlier from the previous measurement and the inputs
/// actually applied in between (delay included), and moves the estimate
/// towards the least-squares disturbance that explains the innovation:
///
/// ```text
/// d̂ ← d̂ + γ (B_dᵀ B_d)⁻¹ B_dᵀ (x_meas − x̂ − B_d d̂),   γ = 1 − exp(−dt / time_constant)
/// ```
///
/// (`B_d` the disturbance's effect over the period). The horizon is then
/// predicted with `d̂` and the reference is the equilibrium of the
/// disturbed model with `e_y = 0`, so an unknown but steady plant error —
/// tyre slip the model lacks, understeer, a steering offset, a wrong
/// stiffness — leaves no steady lateral offset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverConfig {
    /// Time constant of the estimate, seconds (> 0): larger is smoother and slower.
    pub time_constant: f64,
}

impl Default for ObserverConfig {
    /// 0.5 s.
    fn default() -> Self {
        Self { time_constant: 0.5 }
    }
}

/// How the horizon is discretised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Discretization {
    /// Fixed stage time. Stage `k` lasts `dt` seconds and advances the path
    /// coordinate by `v_k dt`. At low speed the prediction speed is raised to
    /// `min_lookahead / (horizon · dt)` so that the horizon still covers at
    /// least `min_lookahead` metres (the model then predicts a faster car,
    /// which makes it gentler, never more aggressive).
    Time {
        /// Stage duration, seconds (> 0).
        dt: f64,
        /// Minimum horizon length, metres (≥ 0).
        min_lookahead: f64,
    },
    /// Fixed stage length (spatial MPC). Stage `k` covers `ds` metres of path
    /// and lasts `dt_k = ds / max(v_k, v_min, v_min_model)` seconds (the model
    /// is evaluated at that same floored speed), so the horizon always
    /// spans `horizon · ds` metres. This keeps the closed-loop behaviour
    /// nearly independent of speed (a time-stepped horizon shrinks at low
    /// speed and grows roughly like `v²` in lateral gain at high speed).
    Distance {
        /// Stage length, metres (> 0).
        ds: f64,
        /// Lowest speed used to convert stage length into stage time, m/s (> 0).
        v_min: f64,
    },
}

/// Which QP is built.
#[derive(Debug, Clone, PartialEq)]
pub enum Formulation {
    /// States eliminated; the decision variables are the steering inputs over
    /// the horizon (plus lane slacks). Dense Hessian, exact unconstrained
    /// fast path.
    Condensed {
        /// Move blocking: lengths of the input blocks (each input held
        /// constant over its block). Must sum to the horizon. Empty = one
        /// block per stage (no blocking).
        move_blocking: Vec<usize>,
    },
    /// States and inputs are variables, dynamics as banded equality
    /// constraints. Always solved by the interior-point solver.
    Sparse,
}

/// Cost weights. The stage cost is
///
/// ```text
/// q_ey e_y² + q_ey_dot ė_y² + q_epsi e_ψ² + q_epsi_dot ė_ψ²
///   + r_delta_ff (δ − δ_ref)² + r_ddelta (δ_k − δ_{k−1})²
/// ```
///
/// with the errors taken from the equilibrium of each stage (rate weights
/// only exist in the dynamic model); the terminal cost is the exact
/// cost-to-go of this stage cost at the last stage (module `terminal`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcWeights {
    /// Lateral error weight, 1/m².
    pub q_ey: f64,
    /// Heading error weight, 1/rad².
    pub q_epsi: f64,
    /// Lateral error rate weight (dynamic model only), s²/m².
    pub q_ey_dot: f64,
    /// Heading error rate weight (dynamic model only), s²/rad².
    pub q_epsi_dot: f64,
    /// Weight on the steering deviation from the curvature feedforward, 1/rad² (> 0).
    pub r_delta_ff: f64,
    /// Weight on the steering change between stages, 1/rad².
    pub r_ddelta: f64,
}

impl Default for MpcWeights {
    fn default() -> Self {
        Self {
            q_ey: 1.0,
            q_epsi: 0.5,
            q_ey_dot: 0.05,
            q_epsi_dot: 0.01,
            r_delta_ff: 0.1,
            r_ddelta: 1.0,
        }
    }
}

/// Soft lane bounds on the lateral error: `|e_y| ≤ half_width −
/// car_half_width + σ`, `σ ≥ 0`, with cost `slack_weight_l1 σ +
/// slack_weight_l2 σ²` per stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaneBounds {
    /// Lane half-width, metres (> car_half_width).
    pub half_width: f64,
    /// Half of the car's width, metres (≥ 0).
    pub car_half_width: f64,
    /// Linear (exact-penalty) slack weight, 1/m (≥ 0).
    pub slack_weight_l1: f64,
    /// Quadratic slack weight, 1/m² (> 0).
    pub slack_weight_l2: f64,
}

impl LaneBounds {
    /// The admissible `|e_y|`, metres.
    pub fn margin(&self) -> f64 {
        self.half_width - self.car_half_width
    }
}

/// Configuration of [`crate::mpc::LateralMpc`].
#[derive(Debug, Clone, PartialEq)]
pub struct MpcConfig {
    /// Prediction model.
    pub model: PredictionModel,
    /// Time or distance stages.
    pub discretization: Discretization,
    /// Number of stages (1..=[`MAX_HORIZON`]).
    pub horizon: usize,
    /// Condensed or sparse QP.
    pub formulation: Formulation,
    /// Cost weights.
    pub weights: MpcWeights,
    /// Steering limit `|δ| ≤ steer_max`, radians (> 0).
    pub steer_max: f64,
    /// Steering rate limit, rad/s (> 0): `|δ_k − δ_{k−1}| ≤ steer_rate_max · dt_k`,
    /// including the step from the previously applied command (over the
    /// control period).
    pub steer_rate_max: f64,
    /// Optional soft lane bounds.
    pub lane_bounds: Option<LaneBounds>,
    /// Input delay in control periods (commands in flight), ≤ [`MAX_DELAY_STEPS`].
    pub delay_steps: usize,
    /// Additional input delay in seconds (e.g. the steering servo's dead
    /// time). The total delay `delay_steps · dt + delay_s` is compensated
    /// exactly, fractions of a period included: the measured state is
    /// propagated through the commands in flight, each over the time it
    /// acts (at most [`MAX_DELAY_STEPS`] periods).
    pub delay_s: f64,
    /// Offset-free disturbance observer (`None`: off).
    pub observer: Option<ObserverConfig>,
    /// Time budget per QP solve (active set and, if needed, the
    /// interior-point fallback together), seconds (`f64::INFINITY` = none).
    pub time_budget_s: f64,
    /// Interior-point iteration limit (≥ 1).
    pub max_iter: u32,
    /// Solve the condensed QP with the warm-started dense active-set solver
    /// first (exact; `clarabel` only as its fallback). `false`: `clarabel`
    /// on every step. Condensed formulation only.
    pub fast_path: bool,
    /// Vehicle parameters (wheelbase, stiffness, understeer gradient).
    pub params: VehicleParams,
    /// Longitudinal controller settings.
    pub speed: SpeedConfig,
    /// Desired cruise speed, m/s (≥ 0); lowered in curves by the speed tracker.
    pub v_ref: f64,
    /// Speed assumed along the horizon.
    pub speed_prediction: SpeedPrediction,
    /// Lowest speed at which the prediction model is evaluated, m/s (> 0).
    /// The dynamic model divides by the speed.
    pub v_min_model: f64,
    /// Relative spacing of the speeds at which the prediction model is
    /// evaluated (dimensionless, `0 ≤ r ≤` [`MAX_SPEED_RESOLUTION`]). Every
    /// stage speed is rounded to the nearest `v_ref (1 + r)^k` (integer
    /// `k`; the grid is anchored at 1 m/s when `v_ref` is 0), so the model
    /// speed is off by at most a factor `√(1 + r)`, about `r / 2`.
    /// Then the discretised stages repeat exactly from step to step while
    /// the speed holds, and the matrix exponentials, the condensed Hessian
    /// and its factor are reused instead of rebuilt. `0` evaluates the
    /// model at the exact speed.
    pub speed_resolution: f64,
    /// Spacing of the curvatures (1/m, `0 ≤ Δκ ≤`
    /// [`MAX_CURVATURE_RESOLUTION`]) at which the kinematic model is
    /// linearised: its `A` depends on the curvature, so a stage takes `A_d`,
    /// `B_d` from the nearest multiple of `Δκ` and keeps the exact
    /// equilibrium (the curvature feedforward) and affine term of its own
    /// curvature. The discretised linear parts then repeat along a bend and
    /// from step to step and are reused. `0` linearises at the exact
    /// curvature. The dynamic model does not need it: its matrices do not
    /// depend on the curvature.
    pub curvature_resolution: f64,
}

/// Upper bound of [`MpcConfig::curvature_resolution`], 1/m.
pub const MAX_CURVATURE_RESOLUTION: f64 = 0.1;

/// Upper bound of [`MpcConfig::speed_resolution`] (a 5 % grid: model speed
/// within 2.5 %).
pub const MAX_SPEED_RESOLUTION: f64 = 0.05;

impl Default for MpcConfig {
    /// Model by regime (kinematic below, dynamic above the switch speed,
    /// 0.98 m/s for the f1tenth car; steering lag 0.1 s), the disturbance
    /// observer on, spatial stages of 0.15 m × 20 (3 m look-ahead, good
    /// for the 1:10 f1tenth car the parameters default to), condensed QP
    /// without move blocking, limits from [`VehicleParams::f1tenth`].
    fn default() -> Self {
        let params = VehicleParams::f1tenth();
        Self {
            model: PredictionModel::Auto {
                steer_time_constant: 0.1,
                slip_ratio: 0.1,
            },
            discretization: Discretization::Distance {
                ds: 0.15,
                v_min: 0.5,
            },
            horizon: 20,
            formulation: Formulation::Condensed {
                move_blocking: Vec::new(),
            },
            weights: MpcWeights::default(),
            steer_max: params.steer_max,
            steer_rate_max: params.steer_rate_max,
            lane_bounds: None,
            delay_steps: 0,
            delay_s: 0.0,
            observer: Some(ObserverConfig::default()),
            time_budget_s: 0.01,
            max_iter: 50,
            fast_path: true,
            params,
            speed: SpeedConfig::default(),
            v_ref: 3.0,
            speed_prediction: SpeedPrediction::Tracker,
            v_min_model: 0.5,
            speed_resolution: 0.005,
            curvature_resolution: 0.01,
        }
    }
}

fn pos(name: &str, v: f64) -> Result<(), MpcError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(MpcError::InvalidConfig(format!(
            "{name} must be positive and finite, got {v}"
        )))
    }
}

fn nonneg(name: &str, v: f64) -> Result<(), MpcError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(MpcError::InvalidConfig(format!(
            "{name} must be non-negative and finite, got {v}"
        )))
    }
}

impl MpcConfig {
    /// The speed (m/s) at which [`PredictionModel::Auto`] switches between
    /// the kinematic and the dynamic model for these parameters and the
    /// given slip ratio: `sqrt(slip_ratio C_r L l_r / (l_f m))`.
    pub fn switch_speed(&self, slip_ratio: f64) -> f64 {
        let p = &self.params;
        (slip_ratio * p.cornering_stiffness_rear * p.wheelbase() * p.l_r / (p.l_f * p.mass)).sqrt()
    }

    /// Check every rule stated on the fields.
    pub fn validate(&self) -> Result<(), MpcError> {
        if !(1..=MAX_HORIZON).contains(&self.horizon) {
            return Err(MpcError::InvalidConfig(format!(
                "horizon must be in 1..={MAX_HORIZON} (MAX_HORIZON), got {}",
                self.horizon
            )));
        }
        pos(
            "model.steer_time_constant",
            self.model.steer_time_constant(),
        )?;
        if let PredictionModel::Auto { slip_ratio, .. } = self.model {
            pos("model.slip_ratio", slip_ratio)?;
        }
        if let Some(o) = &self.observer {
            pos("observer.time_constant", o.time_constant)?;
        }
        match self.discretization {
            Discretization::Time { dt, min_lookahead } => {
                pos("discretization.dt", dt)?;
                nonneg("discretization.min_lookahead", min_lookahead)?;
            }
            Discretization::Distance { ds, v_min } => {
                pos("discretization.ds", ds)?;
                pos("discretization.v_min", v_min)?;
            }
        }
        if let Formulation::Condensed { move_blocking } = &self.formulation {
            if !move_blocking.is_empty() {
                if move_blocking.iter().any(|&b| b == 0 || b > self.horizon) {
                    return Err(MpcError::InvalidConfig(format!(
                        "formulation.move_blocking: block lengths must be in 1..=horizon ({})",
                        self.horizon
                    )));
                }
                // Each block ≤ horizon ≤ MAX_HORIZON: the sum cannot overflow
                // before it exceeds the horizon.
                let total: usize = move_blocking.iter().take(self.horizon + 1).sum();
                if total != self.horizon {
                    return Err(MpcError::InvalidConfig(format!(
                        "formulation.move_blocking: blocks sum to {total}, horizon is {}",
                        self.horizon
                    )));
                }
            }
        }
        let w = &self.weights;
        nonneg("weights.q_ey", w.q_ey)?;
        nonneg("weights.q_epsi", w.q_epsi)?;
        nonneg("weights.q_ey_dot", w.q_ey_dot)?;
        nonneg("weights.q_epsi_dot", w.q_epsi_dot)?;
        pos("weights.r_delta_ff", w.r_delta_ff)?;
        nonneg("weights.r_ddelta", w.r_ddelta)?;
        pos("steer_max", self.steer_max)?;
        pos("steer_rate_max", self.steer_rate_max)?;
        if let Some(lb) = &self.lane_bounds {
            pos("lane_bounds.half_width", lb.half_width)?;
            nonneg("lane_bounds.car_half_width", lb.car_half_width)?;
            nonneg("lane_bounds.slack_weight_l1", lb.slack_weight_l1)?;
            pos("lane_bounds.slack_weight_l2", lb.slack_weight_l2)?;
            if lb.margin() <= 0.0 {
                return Err(MpcError::InvalidConfig(
                    "lane_bounds: half_width must exceed car_half_width".into(),
                ));
            }
        }
        if self.delay_steps > MAX_DELAY_STEPS {
            return Err(MpcError::InvalidConfig(format!(
                "delay_steps must be <= {MAX_DELAY_STEPS}"
            )));
        }
        nonneg("delay_s", self.delay_s)?;
        if self.time_budget_s.is_nan() || self.time_budget_s <= 0.0 {
            return Err(MpcError::InvalidConfig(format!(
                "time_budget_s must be positive (or infinite), got {}",
                self.time_budget_s
            )));
        }
        if self.max_iter == 0 {
            return Err(MpcError::InvalidConfig("max_iter must be >= 1".into()));
        }
        self.params.validate()?;
        self.speed.validate()?;
        nonneg("v_ref", self.v_ref)?;
        pos("v_min_model", self.v_min_model)?;
        let r = self.speed_resolution;
        if !(0.0..=MAX_SPEED_RESOLUTION).contains(&r) {
            return Err(MpcError::InvalidConfig(format!(
                "speed_resolution must be in [0, {MAX_SPEED_RESOLUTION}], got {r}"
            )));
        }
        let r = self.curvature_resolution;
        if !(0.0..=MAX_CURVATURE_RESOLUTION).contains(&r) {
            return Err(MpcError::InvalidConfig(format!(
                "curvature_resolution must be in [0, {MAX_CURVATURE_RESOLUTION}] 1/m, got {r}"
            )));
        }
        Ok(())
    }
}
