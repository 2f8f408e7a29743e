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

/// Prediction model of the lateral dynamics, linearised about the reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PredictionModel {
    /// Kinematic path-error model (Autoware's default): state
    /// `[e_y (m), e_ψ (rad), δ (rad)]`, input the steering command (rad),
    /// first-order steering lag `δ̇ = (δ_cmd − δ)/τ`; linearised about
    /// `e_ψ = 0`, `δ_ref = atan(L κ)`.
    Kinematic {
        /// Steering lag time constant τ, seconds (> 0).
        steer_time_constant: f64,
    },
    /// Dynamic lateral-error model (Rajamani, per-axle cornering
    /// stiffness, `vehicle_models::models::LateralErrorModel`): state
    /// `[e_y (m), ė_y (m/s), e_ψ (rad), ė_ψ (rad/s)]`, input the steering
    /// angle (rad); feedforward `δ_ref = L κ + K_v v² κ`.
    Dynamic,
}

impl PredictionModel {
    /// Number of states of the model (3 kinematic, 4 dynamic).
    pub fn nx(&self) -> usize {
        match self {
            PredictionModel::Kinematic { .. } => 3,
            PredictionModel::Dynamic => 4,
        }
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
/// (rate weights only exist in the dynamic model); the terminal cost is the
/// discrete Riccati cost-to-go of the last stage.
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
    /// Additional input delay in seconds, rounded to control periods at run time.
    pub delay_s: f64,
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
    /// Lowest speed at which the prediction model is evaluated, m/s (> 0).
    /// The dynamic model divides by the speed.
    pub v_min_model: f64,
}

impl Default for MpcConfig {
    /// Kinematic model, spatial stages of 0.15 m × 20 (3 m look-ahead, good
    /// for the 1:10 f1tenth car the parameters default to), condensed QP
    /// without move blocking, limits from [`VehicleParams::f1tenth`].
    fn default() -> Self {
        let params = VehicleParams::f1tenth();
        Self {
            model: PredictionModel::Kinematic {
                steer_time_constant: 0.1,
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
            time_budget_s: 0.01,
            max_iter: 50,
            fast_path: true,
            params,
            speed: SpeedConfig::default(),
            v_ref: 3.0,
            v_min_model: 0.5,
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
    /// Check every rule stated on the fields.
    pub fn validate(&self) -> Result<(), MpcError> {
        if !(1..=MAX_HORIZON).contains(&self.horizon) {
            return Err(MpcError::InvalidConfig(format!(
                "horizon must be in 1..={MAX_HORIZON} (MAX_HORIZON), got {}",
                self.horizon
            )));
        }
        if let PredictionModel::Kinematic {
            steer_time_constant,
        } = self.model
        {
            pos("model.steer_time_constant", steer_time_constant)?;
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
        Ok(())
    }
}
