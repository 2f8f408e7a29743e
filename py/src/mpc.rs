//! Bindings for `lanempc.mpc`: the lateral LTV-MPC and the PID, Stanley,
//! pure-pursuit and LQR baselines, each with a keyword-argument config
//! class, `step(state, path, dt) -> (Command, Diagnostics)`, `reset()` and
//! `name` (see the module docs in `lanempc/mpc.py`).
//!
//! Units are SI, angles in radians, lateral error and steering positive left.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use mpc_core::lqr::{Lqr, LqrConfig};
use mpc_core::mpc::{
    Discretization, Formulation, LaneBounds, LateralMpc, MpcConfig, MpcWeights, PredictionModel,
};
use mpc_core::pid::{AntiWindup, Pid, PidConfig};
use mpc_core::pure_pursuit::{PurePursuit, PurePursuitConfig};
use mpc_core::speed::SpeedConfig;
use mpc_core::stanley::{Stanley, StanleyConfig};
use mpc_core::{Command, Controller, Diagnostics, MpcError, SolveStatus};
use vehicle_models::VehicleParams;

use crate::errors::{detach, input_err, solver_err, Fail, LanempcError};
use crate::vehicle::{
    f64_array, flat_to_py, params_or_default, PyPath, PyVehicleParams, PyVehicleState,
};

fn fail(e: MpcError) -> Fail {
    match e {
        MpcError::Numerical(m) => Fail::Solver(format!("numerical failure: {m}")),
        other => Fail::Input(other.to_string()),
    }
}

fn cfg_err(e: MpcError) -> PyErr {
    if matches!(e, MpcError::Numerical(_)) {
        solver_err(e)
    } else {
        input_err(e)
    }
}

/// Text printed as is by `{:?}` (Python-like reprs).
struct Raw(String);

impl std::fmt::Debug for Raw {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

fn py_bool(b: bool) -> Raw {
    Raw(if b { "True" } else { "False" }.into())
}

fn py_float(v: f64) -> Raw {
    Raw(if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        format!("{v:?}")
    })
}

fn opt_repr(v: Option<f64>) -> Raw {
    v.map(py_float).unwrap_or_else(|| Raw("None".into()))
}

// ------------------------------------------------------ Command/Diagnostics

/// A command for the car: steering angle `steer` (rad, positive left) and,
/// when the controller does longitudinal control, the target `speed` (m/s)
/// and the longitudinal `accel` (m/s^2); None otherwise.
#[pyclass(module = "lanempc._lanempc", name = "Command", get_all, frozen)]
#[derive(Clone, Copy, Debug)]
pub struct PyCommand {
    /// Front-wheel (bicycle) steering angle, rad, positive left.
    pub steer: f64,
    /// Target speed, m/s, or None.
    pub speed: Option<f64>,
    /// Longitudinal acceleration, m/s^2, or None.
    pub accel: Option<f64>,
}

#[pymethods]
impl PyCommand {
    fn __repr__(&self) -> String {
        format!(
            "Command(steer={:?}, speed={:?}, accel={:?})",
            self.steer,
            opt_repr(self.speed),
            opt_repr(self.accel)
        )
    }
}

impl From<Command> for PyCommand {
    fn from(c: Command) -> Self {
        Self {
            steer: c.steer,
            speed: c.speed,
            accel: c.accel,
        }
    }
}

fn status_str(s: SolveStatus) -> &'static str {
    match s {
        SolveStatus::NotApplicable => "not_applicable",
        SolveStatus::Unconstrained => "unconstrained",
        SolveStatus::Solved => "solved",
        SolveStatus::SolvedInaccurate => "solved_inaccurate",
        SolveStatus::FallbackBudget => "fallback_budget",
        SolveStatus::FallbackFailed => "fallback_failed",
        _ => "unknown",
    }
}

/// Diagnostics of one controller step.
///
/// `status`: "not_applicable" (closed-form law), "unconstrained" (the
/// unconstrained optimum met every constraint), "solved",
/// "solved_inaccurate", "fallback_budget" (iteration/time budget hit: the
/// shifted previous plan was used) or "fallback_failed" (solver failure:
/// shifted previous plan). `e_y` (m, left of the path positive) and `e_psi`
/// (rad) are the errors the controller used; the predicted arrays (one value
/// per horizon stage; empty without a prediction) are in m, rad and rad.
#[pyclass(module = "lanempc._lanempc", name = "Diagnostics", frozen)]
#[derive(Clone, Debug)]
pub struct PyDiagnostics {
    inner: Diagnostics,
}

#[pymethods]
impl PyDiagnostics {
    /// Outcome of the solve (see the class docs).
    #[getter]
    fn status(&self) -> &'static str {
        status_str(self.inner.status)
    }

    /// True when the command came from a solution (not a fallback).
    #[getter]
    fn ok(&self) -> bool {
        !matches!(
            self.inner.status,
            SolveStatus::FallbackBudget | SolveStatus::FallbackFailed
        )
    }

    /// Interior-point iterations (0 for closed-form laws and the fast path).
    #[getter]
    fn iterations(&self) -> u32 {
        self.inner.iterations
    }

    /// Wall-clock time of the step, s.
    #[getter]
    fn solve_time_s(&self) -> f64 {
        self.inner.solve_time_s
    }

    /// Lateral error used by the controller, m, positive left of the path.
    #[getter]
    fn e_y(&self) -> f64 {
        self.inner.e_y
    }

    /// Heading error used by the controller (yaw - path heading), rad.
    #[getter]
    fn e_psi(&self) -> f64 {
        self.inner.e_psi
    }

    /// Predicted lateral error over the horizon, m (float64 array).
    #[getter]
    fn predicted_e_y<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.predicted_e_y)
    }

    /// Predicted heading error over the horizon, rad (float64 array).
    #[getter]
    fn predicted_e_psi<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.predicted_e_psi)
    }

    /// Planned steering angles over the horizon, rad (float64 array).
    #[getter]
    fn predicted_steer<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.predicted_steer)
    }

    fn __repr__(&self) -> String {
        format!(
            "Diagnostics(status='{}', iterations={:?}, solve_time_s={:?}, e_y={:?}, e_psi={:?}, horizon={:?})",
            status_str(self.inner.status),
            self.inner.iterations,
            self.inner.solve_time_s,
            self.inner.e_y,
            self.inner.e_psi,
            self.inner.predicted_e_y.len()
        )
    }
}

/// Runs one controller step with the GIL released.
pub(crate) fn run_step<C: Controller + Send + ?Sized>(
    py: Python<'_>,
    ctrl: &mut C,
    state: &PyVehicleState,
    path: &PyPath,
    dt: f64,
) -> PyResult<(PyCommand, PyDiagnostics)> {
    let st = state.inner();
    let p = &path.inner;
    let (cmd, diag) = detach(py, move || {
        let cmd = ctrl.step(&st, p, dt).map_err(fail)?;
        Ok((cmd, ctrl.diagnostics().clone()))
    })?;
    Ok((cmd.into(), PyDiagnostics { inner: diag }))
}

// ---------------------------------------------------------------- MpcConfig

/// Configuration of the lateral LTV-MPC (`Mpc`), keyword arguments with the
/// mpc-core defaults (tuned for the 1:10 f1tenth car).
///
/// - `model`: "kinematic" (state [e_y, e_psi, delta], first-order steering
///   lag `steer_time_constant` s) or "dynamic" (Rajamani lateral-error model).
/// - `discretization`: "distance" (stages of `ds` m, time per stage
///   `ds / max(v, v_min)`) or "time" (stages of `dt` s, horizon at least
///   `min_lookahead` m).
/// - `horizon` stages; `formulation` "condensed" (optional `move_blocking`
///   block lengths summing to the horizon) or "sparse".
/// - weights `q_ey` (1/m^2), `q_epsi` (1/rad^2), `q_ey_dot`, `q_epsi_dot`
///   (dynamic model only), `r_delta_ff` (on delta - feedforward, 1/rad^2),
///   `r_ddelta` (on steering changes, 1/rad^2).
/// - `steer_max` (rad) and `steer_rate_max` (rad/s): None = the vehicle's limits.
/// - soft lane bounds when `lane_half_width` (m) is set: |e_y| <=
///   lane_half_width - car_half_width (None = half the vehicle width) + slack,
///   slack cost `slack_weight_l1 s + slack_weight_l2 s^2`.
/// - input delay `delay_steps` (control periods) + `delay_s` (s);
///   interior-point `time_budget_s` (s, inf = none) and `max_iter`;
///   `fast_path` (exact unconstrained solution first).
/// - speed: cruise `v_ref` (m/s), `v_min_model` (m/s), and the speed tracker
///   `speed_kp`, `speed_ki`, `speed_accel_max`, `speed_decel_max`,
///   `speed_jerk_max`, `speed_lat_accel_max`, `speed_v_max`, `speed_v_min`;
///   `speed_resolution` (relative grid of model speeds, 0 = exact) and
///   `curvature_resolution` (1/m, the kinematic model's linearisation grid).
#[pyclass(
    module = "lanempc._lanempc",
    name = "MpcConfig",
    get_all,
    set_all,
    from_py_object
)]
#[derive(Clone, Debug, PartialEq)]
pub struct PyMpcConfig {
    /// Prediction model: "kinematic" or "dynamic".
    pub model: String,
    /// Steering lag time constant of the kinematic model, s (> 0).
    pub steer_time_constant: f64,
    /// Horizon discretisation: "distance" or "time".
    pub discretization: String,
    /// Stage length of the distance discretisation, m (> 0).
    pub ds: f64,
    /// Lowest speed converting stage length to stage time, m/s (> 0).
    pub v_min: f64,
    /// Stage duration of the time discretisation, s (> 0).
    pub dt: f64,
    /// Minimum horizon length of the time discretisation, m (>= 0).
    pub min_lookahead: f64,
    /// Number of stages (>= 1).
    pub horizon: usize,
    /// QP formulation: "condensed" or "sparse".
    pub formulation: String,
    /// Move-blocking block lengths (condensed only; empty = none).
    pub move_blocking: Vec<usize>,
    /// Lateral error weight, 1/m^2.
    pub q_ey: f64,
    /// Heading error weight, 1/rad^2.
    pub q_epsi: f64,
    /// Lateral error rate weight (dynamic model), s^2/m^2.
    pub q_ey_dot: f64,
    /// Heading error rate weight (dynamic model), s^2/rad^2.
    pub q_epsi_dot: f64,
    /// Weight on the steering deviation from the feedforward, 1/rad^2 (> 0).
    pub r_delta_ff: f64,
    /// Weight on the steering change between stages, 1/rad^2.
    pub r_ddelta: f64,
    /// Steering limit, rad (None: the vehicle's steer_max).
    pub steer_max: Option<f64>,
    /// Steering rate limit, rad/s (None: the vehicle's steer_rate_max).
    pub steer_rate_max: Option<f64>,
    /// Lane half-width for soft lane bounds, m (None: no lane bounds).
    pub lane_half_width: Option<f64>,
    /// Half of the car's width for the lane bounds, m (None: vehicle width / 2).
    pub car_half_width: Option<f64>,
    /// Linear lane-slack weight, 1/m.
    pub slack_weight_l1: f64,
    /// Quadratic lane-slack weight, 1/m^2 (> 0).
    pub slack_weight_l2: f64,
    /// Input delay, control periods (<= 64).
    pub delay_steps: usize,
    /// Additional input delay, s.
    pub delay_s: f64,
    /// Interior-point time budget per solve, s (inf: none).
    pub time_budget_s: f64,
    /// Interior-point iteration limit (>= 1).
    pub max_iter: u32,
    /// Try the exact unconstrained solution first (condensed only).
    pub fast_path: bool,
    /// Cruise speed, m/s (>= 0).
    pub v_ref: f64,
    /// Lowest speed at which the prediction model is evaluated, m/s (> 0).
    pub v_min_model: f64,
    /// Speed tracker proportional gain, 1/s.
    pub speed_kp: f64,
    /// Speed tracker integral gain, 1/s^2.
    pub speed_ki: f64,
    /// Largest forward acceleration command, m/s^2.
    pub speed_accel_max: f64,
    /// Largest deceleration magnitude, m/s^2.
    pub speed_decel_max: f64,
    /// Jerk limit of the acceleration command, m/s^3.
    pub speed_jerk_max: f64,
    /// Lateral acceleration limit of the curvature speed limit, m/s^2.
    pub speed_lat_accel_max: f64,
    /// Largest target speed, m/s.
    pub speed_v_max: f64,
    /// Smallest target speed, m/s.
    pub speed_v_min: f64,
    /// Relative spacing of the speed grid the prediction model is evaluated
    /// on (0 <= r <= 0.05; 0 = the exact speed): stages, Hessian and factor
    /// are reused while the speed stays in one grid cell.
    pub speed_resolution: f64,
    /// Curvature grid of the kinematic model's linearisation, 1/m
    /// (0 <= dk <= 0.1; 0 = the exact curvature; the equilibrium is exact).
    pub curvature_resolution: f64,
}

impl PyMpcConfig {
    /// The mpc-core configuration for the vehicle `params`.
    pub(crate) fn to_rust(&self, params: VehicleParams) -> Result<MpcConfig, MpcError> {
        let model = match self.model.as_str() {
            "kinematic" => PredictionModel::Kinematic {
                steer_time_constant: self.steer_time_constant,
            },
            "dynamic" => PredictionModel::Dynamic {
                steer_time_constant: self.steer_time_constant,
            },
            other => {
                return Err(MpcError::InvalidConfig(format!(
                    "model must be 'kinematic' or 'dynamic', got {other:?}"
                )))
            }
        };
        let discretization = match self.discretization.as_str() {
            "distance" => Discretization::Distance {
                ds: self.ds,
                v_min: self.v_min,
            },
            "time" => Discretization::Time {
                dt: self.dt,
                min_lookahead: self.min_lookahead,
            },
            other => {
                return Err(MpcError::InvalidConfig(format!(
                    "discretization must be 'distance' or 'time', got {other:?}"
                )))
            }
        };
        let formulation = match self.formulation.as_str() {
            "condensed" => Formulation::Condensed {
                move_blocking: self.move_blocking.clone(),
            },
            "sparse" => {
                if !self.move_blocking.is_empty() {
                    return Err(MpcError::InvalidConfig(
                        "move_blocking needs formulation='condensed'".into(),
                    ));
                }
                Formulation::Sparse
            }
            other => {
                return Err(MpcError::InvalidConfig(format!(
                    "formulation must be 'condensed' or 'sparse', got {other:?}"
                )))
            }
        };
        let lane_bounds = self.lane_half_width.map(|hw| LaneBounds {
            half_width: hw,
            car_half_width: self.car_half_width.unwrap_or(0.5 * params.width),
            slack_weight_l1: self.slack_weight_l1,
            slack_weight_l2: self.slack_weight_l2,
        });
        let speed = SpeedConfig {
            kp: self.speed_kp,
            ki: self.speed_ki,
            accel_max: self.speed_accel_max,
            decel_max: self.speed_decel_max,
            jerk_max: self.speed_jerk_max,
            lat_accel_max: self.speed_lat_accel_max,
            v_max: self.speed_v_max,
            v_min: self.speed_v_min,
            ..SpeedConfig::default()
        };
        let cfg = MpcConfig {
            model,
            discretization,
            horizon: self.horizon,
            formulation,
            weights: MpcWeights {
                q_ey: self.q_ey,
                q_epsi: self.q_epsi,
                q_ey_dot: self.q_ey_dot,
                q_epsi_dot: self.q_epsi_dot,
                r_delta_ff: self.r_delta_ff,
                r_ddelta: self.r_ddelta,
            },
            steer_max: self.steer_max.unwrap_or(params.steer_max),
            steer_rate_max: self.steer_rate_max.unwrap_or(params.steer_rate_max),
            lane_bounds,
            delay_steps: self.delay_steps,
            delay_s: self.delay_s,
            observer: Some(mpc_core::mpc::ObserverConfig::default()),
            time_budget_s: self.time_budget_s,
            max_iter: self.max_iter,
            fast_path: self.fast_path,
            params,
            speed,
            v_ref: self.v_ref,
            speed_prediction: mpc_core::mpc::SpeedPrediction::Tracker,
            v_min_model: self.v_min_model,
            speed_resolution: self.speed_resolution,
            curvature_resolution: self.curvature_resolution,
        };
        cfg.validate()?;
        Ok(cfg)
    }
}

#[pymethods]
impl PyMpcConfig {
    #[new]
    #[pyo3(signature = (*, model="kinematic".to_string(), steer_time_constant=0.1,
        discretization="distance".to_string(), ds=0.15, v_min=0.5, dt=0.05, min_lookahead=0.0,
        horizon=20, formulation="condensed".to_string(), move_blocking=Vec::new(), q_ey=1.0,
        q_epsi=0.5, q_ey_dot=0.05, q_epsi_dot=0.01, r_delta_ff=0.1, r_ddelta=1.0,
        steer_max=None, steer_rate_max=None, lane_half_width=None, car_half_width=None,
        slack_weight_l1=10.0, slack_weight_l2=200.0, delay_steps=0, delay_s=0.0,
        time_budget_s=0.01, max_iter=50, fast_path=true, v_ref=3.0, v_min_model=0.5,
        speed_kp=2.0, speed_ki=0.5, speed_accel_max=3.0, speed_decel_max=5.0,
        speed_jerk_max=30.0, speed_lat_accel_max=4.0, speed_v_max=8.0, speed_v_min=0.0,
        speed_resolution=0.005, curvature_resolution=0.01))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        model: String,
        steer_time_constant: f64,
        discretization: String,
        ds: f64,
        v_min: f64,
        dt: f64,
        min_lookahead: f64,
        horizon: usize,
        formulation: String,
        move_blocking: Vec<usize>,
        q_ey: f64,
        q_epsi: f64,
        q_ey_dot: f64,
        q_epsi_dot: f64,
        r_delta_ff: f64,
        r_ddelta: f64,
        steer_max: Option<f64>,
        steer_rate_max: Option<f64>,
        lane_half_width: Option<f64>,
        car_half_width: Option<f64>,
        slack_weight_l1: f64,
        slack_weight_l2: f64,
        delay_steps: usize,
        delay_s: f64,
        time_budget_s: f64,
        max_iter: u32,
        fast_path: bool,
        v_ref: f64,
        v_min_model: f64,
        speed_kp: f64,
        speed_ki: f64,
        speed_accel_max: f64,
        speed_decel_max: f64,
        speed_jerk_max: f64,
        speed_lat_accel_max: f64,
        speed_v_max: f64,
        speed_v_min: f64,
        speed_resolution: f64,
        curvature_resolution: f64,
    ) -> Self {
        Self {
            model,
            steer_time_constant,
            discretization,
            ds,
            v_min,
            dt,
            min_lookahead,
            horizon,
            formulation,
            move_blocking,
            q_ey,
            q_epsi,
            q_ey_dot,
            q_epsi_dot,
            r_delta_ff,
            r_ddelta,
            steer_max,
            steer_rate_max,
            lane_half_width,
            car_half_width,
            slack_weight_l1,
            slack_weight_l2,
            delay_steps,
            delay_s,
            time_budget_s,
            max_iter,
            fast_path,
            v_ref,
            v_min_model,
            speed_kp,
            speed_ki,
            speed_accel_max,
            speed_decel_max,
            speed_jerk_max,
            speed_lat_accel_max,
            speed_v_max,
            speed_v_min,
            speed_resolution,
            curvature_resolution,
        }
    }

    /// Checks the configuration for the vehicle `params` (None: f1tenth);
    /// raises LanempcError naming the offending field.
    #[pyo3(signature = (params=None))]
    fn validate(&self, params: Option<PyVehicleParams>) -> PyResult<()> {
        self.to_rust(params_or_default(params))
            .map(|_| ())
            .map_err(cfg_err)
    }

    fn __repr__(&self) -> String {
        format!(
            "MpcConfig(model={:?}, steer_time_constant={:?}, discretization={:?}, ds={:?}, v_min={:?}, \
             dt={:?}, min_lookahead={:?}, horizon={:?}, formulation={:?}, move_blocking={:?}, q_ey={:?}, \
             q_epsi={:?}, q_ey_dot={:?}, q_epsi_dot={:?}, r_delta_ff={:?}, r_ddelta={:?}, steer_max={:?}, \
             steer_rate_max={:?}, lane_half_width={:?}, car_half_width={:?}, slack_weight_l1={:?}, \
             slack_weight_l2={:?}, delay_steps={:?}, delay_s={:?}, time_budget_s={:?}, max_iter={:?}, \
             fast_path={:?}, v_ref={:?}, v_min_model={:?}, speed_kp={:?}, speed_ki={:?}, \
             speed_accel_max={:?}, speed_decel_max={:?}, speed_jerk_max={:?}, speed_lat_accel_max={:?}, \
             speed_v_max={:?}, speed_v_min={:?}, speed_resolution={:?}, curvature_resolution={:?})",
            self.model,
            self.steer_time_constant,
            self.discretization,
            self.ds,
            self.v_min,
            self.dt,
            self.min_lookahead,
            self.horizon,
            self.formulation,
            self.move_blocking,
            self.q_ey,
            self.q_epsi,
            self.q_ey_dot,
            self.q_epsi_dot,
            self.r_delta_ff,
            self.r_ddelta,
            opt_repr(self.steer_max),
            opt_repr(self.steer_rate_max),
            opt_repr(self.lane_half_width),
            opt_repr(self.car_half_width),
            self.slack_weight_l1,
            self.slack_weight_l2,
            self.delay_steps,
            self.delay_s,
            py_float(self.time_budget_s),
            self.max_iter,
            py_bool(self.fast_path),
            self.v_ref,
            self.v_min_model,
            self.speed_kp,
            self.speed_ki,
            self.speed_accel_max,
            self.speed_decel_max,
            self.speed_jerk_max,
            self.speed_lat_accel_max,
            self.speed_v_max,
            self.speed_v_min,
            self.speed_resolution,
            self.curvature_resolution
        )
        .replace("\"", "'")
    }
}

fn default_mpc_config() -> PyMpcConfig {
    PyMpcConfig::new(
        "kinematic".into(),
        0.1,
        "distance".into(),
        0.15,
        0.5,
        0.05,
        0.0,
        20,
        "condensed".into(),
        Vec::new(),
        1.0,
        0.5,
        0.05,
        0.01,
        0.1,
        1.0,
        None,
        None,
        None,
        None,
        10.0,
        200.0,
        0,
        0.0,
        0.01,
        50,
        true,
        3.0,
        0.5,
        2.0,
        0.5,
        3.0,
        5.0,
        30.0,
        4.0,
        8.0,
        0.0,
        0.005,
        0.01,
    )
}

// ---------------------------------------------------------------------- Mpc

/// Lateral LTV-MPC lane-keeping controller (steering from a QP solved with
/// clarabel after an exact unconstrained fast path; speed from a PI tracker
/// with a curvature speed limit).
///
/// `Mpc(params=None, config=None)`: vehicle parameters (None: f1tenth) and
/// an `MpcConfig` (None: defaults). `step(state, path, dt)` returns
/// `(Command, Diagnostics)`; a failed or over-budget solve is reported in
/// `Diagnostics.status` (the shifted previous plan is applied), not raised.
#[pyclass(module = "lanempc._lanempc", name = "Mpc")]
pub struct PyMpc {
    inner: LateralMpc,
    config: PyMpcConfig,
    params: VehicleParams,
}

#[pymethods]
impl PyMpc {
    #[new]
    #[pyo3(signature = (params=None, config=None))]
    fn new(params: Option<PyVehicleParams>, config: Option<PyMpcConfig>) -> PyResult<Self> {
        let params = params_or_default(params);
        let config = config.unwrap_or_else(default_mpc_config);
        let rc = config.to_rust(params).map_err(cfg_err)?;
        let inner = LateralMpc::new(rc).map_err(cfg_err)?;
        Ok(Self {
            inner,
            config,
            params,
        })
    }

    /// Short controller name, "mpc".
    #[getter]
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    /// The configuration (a copy; changing it does not change the controller).
    #[getter]
    fn config(&self) -> PyMpcConfig {
        self.config.clone()
    }

    /// The vehicle parameters (a copy).
    #[getter]
    fn params(&self) -> PyVehicleParams {
        self.params.into()
    }

    /// One control step: measured `state`, reference `path`, control period
    /// `dt` (s, > 0). Returns (Command, Diagnostics). LanempcError for a
    /// non-finite state or bad dt; the GIL is released during the solve.
    fn step(
        &mut self,
        py: Python<'_>,
        state: PyVehicleState,
        path: PyRef<'_, PyPath>,
        dt: f64,
    ) -> PyResult<(PyCommand, PyDiagnostics)> {
        run_step(py, &mut self.inner, &state, &path, dt)
    }

    /// Clears the internal state (plans, in-flight commands, integrators).
    fn reset(&mut self) {
        self.inner.reset();
    }

    /// The planned steering sequence of the last step, rad (one per stage).
    #[getter]
    fn plan<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.plan())
    }

    /// Model speed (m/s) and curvature (1/m) at each stage of the last step.
    #[allow(clippy::type_complexity)]
    fn stage_profile<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let (v, k) = self.inner.stage_profile();
        (PyArray1::from_slice(py, v), PyArray1::from_slice(py, k))
    }

    /// Delay-compensated initial error state of the last step (kinematic:
    /// [e_y m, e_psi rad, delta rad]; dynamic: [e_y, e_y_dot, e_psi, e_psi_dot]).
    #[getter]
    fn initial_state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.initial_state())
    }

    /// The QP of the last step (condensed formulation; None for sparse):
    /// a dict with "P" (n, n), "q" (n,), "A" (m, n), "l" (m,), "u" (m,) of
    /// `min 1/2 z'Pz + q'z  s.t.  l <= A z <= u` (+-inf where a bound is
    /// absent) and "x" (n,), the solver's solution before the controller's
    /// clamping. The variables are the steering inputs (rad) per block, then
    /// the lane slacks (m) when lane bounds are on.
    fn last_qp<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(qp) = self.inner.dense_qp() else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        let dense = |m: &mpc_core::nalgebra::DMatrix<f64>| -> PyResult<Bound<'py, PyArray2<f64>>> {
            let (r, c) = (m.nrows(), m.ncols());
            let mut v = Vec::with_capacity(r * c);
            for i in 0..r {
                for j in 0..c {
                    v.push(m[(i, j)]);
                }
            }
            flat_to_py(py, v, r, c)
        };
        d.set_item("P", dense(qp.p())?)?;
        d.set_item("q", PyArray1::from_slice(py, qp.q().as_slice()))?;
        d.set_item("A", dense(qp.a())?)?;
        d.set_item("l", PyArray1::from_slice(py, qp.l().as_slice()))?;
        d.set_item("u", PyArray1::from_slice(py, qp.u().as_slice()))?;
        d.set_item("x", PyArray1::from_slice(py, qp.solution()))?;
        Ok(Some(d))
    }

    fn __repr__(&self) -> String {
        format!("Mpc(config={})", self.config.__repr__())
    }
}

// --------------------------------------------------------------------- Pid

/// Configuration of the PID lane keeper (`Pid`): gains on the lateral error
/// `kp` (rad/m), `ki` (rad/(m s)), `kd` (rad s/m, on the measurement,
/// filtered with `derivative_filter_time` s), heading gain `k_heading`
/// (rad/rad), `anti_windup` "clamping" | "back_calculation" (time constant
/// `tracking_time` s) | "none", optional curvature feedforward, and gain
/// scheduling above `nominal_speed` (m/s, 0 disables).
#[pyclass(
    module = "lanempc._lanempc",
    name = "PidConfig",
    get_all,
    set_all,
    from_py_object
)]
#[derive(Clone, Debug, PartialEq)]
pub struct PyPidConfig {
    /// Proportional gain, rad/m.
    pub kp: f64,
    /// Integral gain, rad/(m s).
    pub ki: f64,
    /// Derivative gain, rad s/m.
    pub kd: f64,
    /// Heading-error gain, rad/rad.
    pub k_heading: f64,
    /// Derivative filter time constant, s (>= 0).
    pub derivative_filter_time: f64,
    /// Anti-windup: "clamping", "back_calculation" or "none".
    pub anti_windup: String,
    /// Back-calculation tracking time constant, s (> 0).
    pub tracking_time: f64,
    /// Add the curvature feedforward L kappa + K_v v^2 kappa.
    pub curvature_feedforward: bool,
    /// Gain-scheduling speed, m/s (0 disables).
    pub nominal_speed: f64,
}

fn anti_windup(name: &str, tracking_time: f64) -> Result<AntiWindup, MpcError> {
    match name {
        "clamping" => Ok(AntiWindup::Clamping),
        "none" => Ok(AntiWindup::None),
        "back_calculation" => Ok(AntiWindup::BackCalculation { tracking_time }),
        other => Err(MpcError::InvalidConfig(format!(
            "anti_windup must be 'clamping', 'back_calculation' or 'none', got {other:?}"
        ))),
    }
}

impl PyPidConfig {
    fn to_rust(&self, vehicle: VehicleParams) -> Result<PidConfig, MpcError> {
        let c = PidConfig {
            vehicle,
            kp: self.kp,
            ki: self.ki,
            kd: self.kd,
            k_heading: self.k_heading,
            derivative_filter_time: self.derivative_filter_time,
            anti_windup: anti_windup(&self.anti_windup, self.tracking_time)?,
            curvature_feedforward: self.curvature_feedforward,
            nominal_speed: self.nominal_speed,
        };
        c.validate()?;
        Ok(c)
    }
}

#[pymethods]
impl PyPidConfig {
    #[new]
    #[pyo3(signature = (*, kp=1.0, ki=0.2, kd=0.05, k_heading=1.0, derivative_filter_time=0.05,
        anti_windup="clamping".to_string(), tracking_time=0.5, curvature_feedforward=true,
        nominal_speed=2.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        kp: f64,
        ki: f64,
        kd: f64,
        k_heading: f64,
        derivative_filter_time: f64,
        anti_windup: String,
        tracking_time: f64,
        curvature_feedforward: bool,
        nominal_speed: f64,
    ) -> Self {
        Self {
            kp,
            ki,
            kd,
            k_heading,
            derivative_filter_time,
            anti_windup,
            tracking_time,
            curvature_feedforward,
            nominal_speed,
        }
    }

    /// Checks the configuration for `params` (None: f1tenth).
    #[pyo3(signature = (params=None))]
    fn validate(&self, params: Option<PyVehicleParams>) -> PyResult<()> {
        self.to_rust(params_or_default(params))
            .map(|_| ())
            .map_err(cfg_err)
    }

    fn __repr__(&self) -> String {
        format!(
            "PidConfig(kp={:?}, ki={:?}, kd={:?}, k_heading={:?}, derivative_filter_time={:?}, \
             anti_windup='{}', tracking_time={:?}, curvature_feedforward={:?}, nominal_speed={:?})",
            self.kp,
            self.ki,
            self.kd,
            self.k_heading,
            self.derivative_filter_time,
            self.anti_windup,
            self.tracking_time,
            py_bool(self.curvature_feedforward),
            self.nominal_speed
        )
    }
}

/// PID lane keeping on the lateral error (with heading term, curvature
/// feedforward, anti-windup): `Pid(params=None, config=None)`.
#[pyclass(module = "lanempc._lanempc", name = "Pid")]
pub struct PyPid {
    inner: Pid,
    config: PyPidConfig,
}

#[pymethods]
impl PyPid {
    #[new]
    #[pyo3(signature = (params=None, config=None))]
    fn new(params: Option<PyVehicleParams>, config: Option<PyPidConfig>) -> PyResult<Self> {
        let config = config.unwrap_or_else(|| {
            PyPidConfig::new(1.0, 0.2, 0.05, 1.0, 0.05, "clamping".into(), 0.5, true, 2.0)
        });
        let rc = config.to_rust(params_or_default(params)).map_err(cfg_err)?;
        Ok(Self {
            inner: Pid::new(rc).map_err(cfg_err)?,
            config,
        })
    }

    /// Short controller name, "pid".
    #[getter]
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    /// The configuration (a copy).
    #[getter]
    fn config(&self) -> PyPidConfig {
        self.config.clone()
    }

    /// Integral term, rad.
    #[getter]
    fn integral(&self) -> f64 {
        self.inner.integral()
    }

    /// Lateral setpoint, m (0: track the path itself; positive: left of it).
    #[getter]
    fn setpoint(&self) -> f64 {
        self.inner.setpoint()
    }

    #[setter]
    fn set_setpoint(&mut self, offset: f64) -> PyResult<()> {
        if !offset.is_finite() {
            return Err(LanempcError::new_err("setpoint must be finite"));
        }
        self.inner.set_setpoint(offset);
        Ok(())
    }

    /// One control step (see `Mpc.step`).
    fn step(
        &mut self,
        py: Python<'_>,
        state: PyVehicleState,
        path: PyRef<'_, PyPath>,
        dt: f64,
    ) -> PyResult<(PyCommand, PyDiagnostics)> {
        run_step(py, &mut self.inner, &state, &path, dt)
    }

    /// Clears the integrator and the derivative filter.
    fn reset(&mut self) {
        self.inner.reset();
    }

    fn __repr__(&self) -> String {
        format!("Pid(config={})", self.config.__repr__())
    }
}

// ----------------------------------------------------------------- Stanley

/// Configuration of the Stanley front-axle law (`Stanley`): cross-track gain
/// `k` (1/s), softening speed `k_soft` (m/s, > 0), heading gain `k_heading`,
/// yaw-rate damping `k_yaw` (s), steering damping `k_steer` in [0, 1).
#[pyclass(
    module = "lanempc._lanempc",
    name = "StanleyConfig",
    get_all,
    set_all,
    from_py_object
)]
#[derive(Clone, Debug, PartialEq)]
pub struct PyStanleyConfig {
    /// Cross-track gain, 1/s.
    pub k: f64,
    /// Softening speed, m/s (> 0).
    pub k_soft: f64,
    /// Heading-error gain, rad/rad.
    pub k_heading: f64,
    /// Yaw-rate damping gain, s.
    pub k_yaw: f64,
    /// Steering damping (weight of the previous command), in [0, 1).
    pub k_steer: f64,
}

impl PyStanleyConfig {
    fn to_rust(&self, vehicle: VehicleParams) -> Result<StanleyConfig, MpcError> {
        let c = StanleyConfig {
            vehicle,
            k: self.k,
            k_soft: self.k_soft,
            k_heading: self.k_heading,
            k_yaw: self.k_yaw,
            k_steer: self.k_steer,
        };
        c.validate()?;
        Ok(c)
    }
}

#[pymethods]
impl PyStanleyConfig {
    #[new]
    #[pyo3(signature = (*, k=2.0, k_soft=0.5, k_heading=1.0, k_yaw=0.02, k_steer=0.1))]
    fn new(k: f64, k_soft: f64, k_heading: f64, k_yaw: f64, k_steer: f64) -> Self {
        Self {
            k,
            k_soft,
            k_heading,
            k_yaw,
            k_steer,
        }
    }

    /// Checks the configuration for `params` (None: f1tenth).
    #[pyo3(signature = (params=None))]
    fn validate(&self, params: Option<PyVehicleParams>) -> PyResult<()> {
        self.to_rust(params_or_default(params))
            .map(|_| ())
            .map_err(cfg_err)
    }

    fn __repr__(&self) -> String {
        format!(
            "StanleyConfig(k={:?}, k_soft={:?}, k_heading={:?}, k_yaw={:?}, k_steer={:?})",
            self.k, self.k_soft, self.k_heading, self.k_yaw, self.k_steer
        )
    }
}

/// Stanley lateral controller (error at the front axle):
/// `Stanley(params=None, config=None)`.
#[pyclass(module = "lanempc._lanempc", name = "Stanley")]
pub struct PyStanley {
    inner: Stanley,
    config: PyStanleyConfig,
}

#[pymethods]
impl PyStanley {
    #[new]
    #[pyo3(signature = (params=None, config=None))]
    fn new(params: Option<PyVehicleParams>, config: Option<PyStanleyConfig>) -> PyResult<Self> {
        let config = config.unwrap_or_else(|| PyStanleyConfig::new(2.0, 0.5, 1.0, 0.02, 0.1));
        let rc = config.to_rust(params_or_default(params)).map_err(cfg_err)?;
        Ok(Self {
            inner: Stanley::new(rc).map_err(cfg_err)?,
            config,
        })
    }

    /// Short controller name, "stanley".
    #[getter]
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    /// The configuration (a copy).
    #[getter]
    fn config(&self) -> PyStanleyConfig {
        self.config.clone()
    }

    /// Lateral error at the front axle of the last step, m (left positive).
    #[getter]
    fn front_axle_error(&self) -> f64 {
        self.inner.front_axle_error()
    }

    /// One control step (see `Mpc.step`).
    fn step(
        &mut self,
        py: Python<'_>,
        state: PyVehicleState,
        path: PyRef<'_, PyPath>,
        dt: f64,
    ) -> PyResult<(PyCommand, PyDiagnostics)> {
        run_step(py, &mut self.inner, &state, &path, dt)
    }

    /// Clears the previous command.
    fn reset(&mut self) {
        self.inner.reset();
    }

    fn __repr__(&self) -> String {
        format!("Stanley(config={})", self.config.__repr__())
    }
}

// ------------------------------------------------------------- PurePursuit

/// Configuration of pure pursuit (`PurePursuit`): look-ahead
/// `clamp(lookahead_gain v + lookahead_min, lookahead_min, lookahead_max)`
/// (gain in s, distances in m).
#[pyclass(
    module = "lanempc._lanempc",
    name = "PurePursuitConfig",
    get_all,
    set_all,
    from_py_object
)]
#[derive(Clone, Debug, PartialEq)]
pub struct PyPurePursuitConfig {
    /// Look-ahead gain, s.
    pub lookahead_gain: f64,
    /// Minimum look-ahead, m (> 0).
    pub lookahead_min: f64,
    /// Maximum look-ahead, m (>= lookahead_min).
    pub lookahead_max: f64,
}

impl PyPurePursuitConfig {
    fn to_rust(&self, vehicle: VehicleParams) -> Result<PurePursuitConfig, MpcError> {
        let c = PurePursuitConfig {
            vehicle,
            lookahead_gain: self.lookahead_gain,
            lookahead_min: self.lookahead_min,
            lookahead_max: self.lookahead_max,
        };
        c.validate()?;
        Ok(c)
    }
}

#[pymethods]
impl PyPurePursuitConfig {
    #[new]
    #[pyo3(signature = (*, lookahead_gain=0.3, lookahead_min=0.6, lookahead_max=3.0))]
    fn new(lookahead_gain: f64, lookahead_min: f64, lookahead_max: f64) -> Self {
        Self {
            lookahead_gain,
            lookahead_min,
            lookahead_max,
        }
    }

    /// Checks the configuration for `params` (None: f1tenth).
    #[pyo3(signature = (params=None))]
    fn validate(&self, params: Option<PyVehicleParams>) -> PyResult<()> {
        self.to_rust(params_or_default(params))
            .map(|_| ())
            .map_err(cfg_err)
    }

    fn __repr__(&self) -> String {
        format!(
            "PurePursuitConfig(lookahead_gain={:?}, lookahead_min={:?}, lookahead_max={:?})",
            self.lookahead_gain, self.lookahead_min, self.lookahead_max
        )
    }
}

/// Pure-pursuit lateral controller (rear-axle reference):
/// `PurePursuit(params=None, config=None)`.
#[pyclass(module = "lanempc._lanempc", name = "PurePursuit")]
pub struct PyPurePursuit {
    inner: PurePursuit,
    config: PyPurePursuitConfig,
}

#[pymethods]
impl PyPurePursuit {
    #[new]
    #[pyo3(signature = (params=None, config=None))]
    fn new(params: Option<PyVehicleParams>, config: Option<PyPurePursuitConfig>) -> PyResult<Self> {
        let config = config.unwrap_or_else(|| PyPurePursuitConfig::new(0.3, 0.6, 3.0));
        let rc = config.to_rust(params_or_default(params)).map_err(cfg_err)?;
        Ok(Self {
            inner: PurePursuit::new(rc).map_err(cfg_err)?,
            config,
        })
    }

    /// Short controller name, "pure_pursuit".
    #[getter]
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    /// The configuration (a copy).
    #[getter]
    fn config(&self) -> PyPurePursuitConfig {
        self.config.clone()
    }

    /// Goal point of the last step, world (x, y), m.
    #[getter]
    fn goal(&self) -> (f64, f64) {
        let g = self.inner.goal();
        (g[0], g[1])
    }

    /// Look-ahead distance of the last step, m.
    #[getter]
    fn lookahead(&self) -> f64 {
        self.inner.lookahead()
    }

    /// One control step (see `Mpc.step`).
    fn step(
        &mut self,
        py: Python<'_>,
        state: PyVehicleState,
        path: PyRef<'_, PyPath>,
        dt: f64,
    ) -> PyResult<(PyCommand, PyDiagnostics)> {
        run_step(py, &mut self.inner, &state, &path, dt)
    }

    /// Clears the internal state.
    fn reset(&mut self) {
        self.inner.reset();
    }

    fn __repr__(&self) -> String {
        format!("PurePursuit(config={})", self.config.__repr__())
    }
}

// --------------------------------------------------------------------- Lqr

/// Configuration of the gain-scheduled discrete LQR (`Lqr`) on the
/// lateral-error model [e_y, e_y_dot, e_psi, e_psi_dot]: state weight `q`
/// ((4,) diagonal or (4, 4) symmetric; None: diag(10, 1, 5, 0.5)), steering
/// weight `r` (1/rad^2), design period `dt` (s), a gain table over
/// `speed_points` speeds in [speed_min, speed_max] (m/s), curvature
/// `feedforward`, and the relative period mismatch `redesign_tolerance`
/// above which the table is redesigned.
#[pyclass(
    module = "lanempc._lanempc",
    name = "LqrConfig",
    get_all,
    set_all,
    from_py_object
)]
#[derive(Clone, Debug, PartialEq)]
pub struct PyLqrConfig {
    /// State weight Q (4 x 4, row-major nested lists).
    pub q: Vec<Vec<f64>>,
    /// Steering weight R, 1/rad^2 (> 0).
    pub r: f64,
    /// Design control period, s (> 0).
    pub dt: f64,
    /// Lowest speed of the gain table, m/s (> 0).
    pub speed_min: f64,
    /// Highest speed of the gain table, m/s.
    pub speed_max: f64,
    /// Number of grid speeds.
    pub speed_points: usize,
    /// Add the curvature feedforward.
    pub feedforward: bool,
    /// Relative period mismatch that triggers a redesign (>= 0).
    pub redesign_tolerance: f64,
}

impl PyLqrConfig {
    fn to_rust(&self, vehicle: VehicleParams) -> Result<LqrConfig, MpcError> {
        if self.q.len() != 4 || self.q.iter().any(|r| r.len() != 4) {
            return Err(MpcError::InvalidConfig("q must be 4 x 4".into()));
        }
        let mut q = mpc_core::nalgebra::Matrix4::<f64>::zeros();
        for (i, row) in self.q.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                q[(i, j)] = *v;
            }
        }
        let c = LqrConfig {
            vehicle,
            q,
            r: self.r,
            dt: self.dt,
            speed_min: self.speed_min,
            speed_max: self.speed_max,
            speed_points: self.speed_points,
            feedforward: self.feedforward,
            redesign_tolerance: self.redesign_tolerance,
        };
        c.validate()?;
        Ok(c)
    }
}

fn parse_q(q: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<Vec<f64>>> {
    let Some(q) = q else {
        let d = [10.0, 1.0, 5.0, 0.5];
        return Ok((0..4)
            .map(|i| (0..4).map(|j| if i == j { d[i] } else { 0.0 }).collect())
            .collect());
    };
    let a = f64_array(q, "q")?;
    let shape = a.shape().to_vec();
    let ro = a.readonly();
    let s = ro
        .as_slice()
        .map_err(|e| LanempcError::new_err(format!("q: {e}")))?;
    if !s.iter().all(|v| v.is_finite()) {
        return Err(LanempcError::new_err("q: contains NaN or infinity"));
    }
    match shape.as_slice() {
        [4] => Ok((0..4)
            .map(|i| (0..4).map(|j| if i == j { s[i] } else { 0.0 }).collect())
            .collect()),
        [4, 4] => Ok((0..4).map(|i| s[4 * i..4 * i + 4].to_vec()).collect()),
        _ => Err(LanempcError::new_err(format!(
            "q: expected shape (4,) or (4, 4), got {shape:?}"
        ))),
    }
}

#[pymethods]
impl PyLqrConfig {
    #[new]
    #[pyo3(signature = (*, q=None, r=1.0, dt=1.0/30.0, speed_min=0.5, speed_max=8.0,
        speed_points=16, feedforward=true, redesign_tolerance=0.05))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        q: Option<&Bound<'_, PyAny>>,
        r: f64,
        dt: f64,
        speed_min: f64,
        speed_max: f64,
        speed_points: usize,
        feedforward: bool,
        redesign_tolerance: f64,
    ) -> PyResult<Self> {
        Ok(Self {
            q: parse_q(q)?,
            r,
            dt,
            speed_min,
            speed_max,
            speed_points,
            feedforward,
            redesign_tolerance,
        })
    }

    /// Checks the configuration for `params` (None: f1tenth).
    #[pyo3(signature = (params=None))]
    fn validate(&self, params: Option<PyVehicleParams>) -> PyResult<()> {
        self.to_rust(params_or_default(params))
            .map(|_| ())
            .map_err(cfg_err)
    }

    fn __repr__(&self) -> String {
        format!(
            "LqrConfig(q={:?}, r={:?}, dt={:?}, speed_min={:?}, speed_max={:?}, speed_points={:?}, \
             feedforward={:?}, redesign_tolerance={:?})",
            self.q,
            self.r,
            self.dt,
            self.speed_min,
            self.speed_max,
            self.speed_points,
            py_bool(self.feedforward),
            self.redesign_tolerance
        )
    }
}

/// Gain-scheduled discrete LQR on the lateral-error model with curvature
/// feedforward: `Lqr(params=None, config=None)`.
#[pyclass(module = "lanempc._lanempc", name = "Lqr")]
pub struct PyLqr {
    inner: Lqr,
    config: PyLqrConfig,
}

#[pymethods]
impl PyLqr {
    #[new]
    #[pyo3(signature = (params=None, config=None))]
    fn new(
        py: Python<'_>,
        params: Option<PyVehicleParams>,
        config: Option<PyLqrConfig>,
    ) -> PyResult<Self> {
        let config = match config {
            Some(c) => c,
            None => PyLqrConfig::new(None, 1.0, 1.0 / 30.0, 0.5, 8.0, 16, true, 0.05)?,
        };
        let rc = config.to_rust(params_or_default(params)).map_err(cfg_err)?;
        let inner = detach(py, move || Lqr::new(rc).map_err(fail))?;
        Ok(Self { inner, config })
    }

    /// Short controller name, "lqr".
    #[getter]
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    /// The configuration (a copy).
    #[getter]
    fn config(&self) -> PyLqrConfig {
        self.config.clone()
    }

    /// Gain table, (speed_points, 4): K(v) rows for the grid speeds.
    #[getter]
    fn gains<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let g = self.inner.gains();
        let mut v = Vec::with_capacity(4 * g.len());
        for row in g {
            v.extend(row.iter().copied());
        }
        flat_to_py(py, v, g.len(), 4)
    }

    /// Control period the gain table is designed for, s.
    #[getter]
    fn design_dt(&self) -> f64 {
        self.inner.design_dt()
    }

    /// One control step (see `Mpc.step`).
    fn step(
        &mut self,
        py: Python<'_>,
        state: PyVehicleState,
        path: PyRef<'_, PyPath>,
        dt: f64,
    ) -> PyResult<(PyCommand, PyDiagnostics)> {
        run_step(py, &mut self.inner, &state, &path, dt)
    }

    /// Clears the internal state.
    fn reset(&mut self) {
        self.inner.reset();
    }

    fn __repr__(&self) -> String {
        format!("Lqr(config={})", self.config.__repr__())
    }
}

/// Adds this area's classes and functions to the flat `_lanempc` module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyCommand>()?;
    m.add_class::<PyDiagnostics>()?;
    m.add_class::<PyMpcConfig>()?;
    m.add_class::<PyMpc>()?;
    m.add_class::<PyPidConfig>()?;
    m.add_class::<PyPid>()?;
    m.add_class::<PyStanleyConfig>()?;
    m.add_class::<PyStanley>()?;
    m.add_class::<PyPurePursuitConfig>()?;
    m.add_class::<PyPurePursuit>()?;
    m.add_class::<PyLqrConfig>()?;
    m.add_class::<PyLqr>()?;
    Ok(())
}
