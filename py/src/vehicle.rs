//! Bindings for `lanempc.vehicle`: vehicle parameters and presets, the
//! bicycle models (derivatives, Jacobians, stepping, simulation), Ackermann
//! geometry and reference paths (see the module docs in
//! `lanempc/vehicle.py`).
//!
//! Units are SI, angles in radians; world frame x/y with yaw counter-clockwise
//! from +x; vehicle frame x forward, y left; everything positive to the left.

use mpc_core::nalgebra::{SMatrix, SVector};
use numpy::{
    PyArray1, PyArray2, PyArrayDescrMethods, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use vehicle_models::ackermann::Ackermann;
use vehicle_models::actuators::{SpeedLimits, SteeringActuator, SteeringConfig};
use vehicle_models::discretize::zoh;
use vehicle_models::integrate::{euler_step, rk4_step};
use vehicle_models::models::{
    KinematicBicycle, KinematicBicycleCog, LateralErrorModel, LinearBicycle, SingleTrack,
};
use vehicle_models::{Model, Path, VehicleError, VehicleParams};

use crate::errors::{detach, guard, input_err, Fail, LanempcError};

// ------------------------------------------------------------------ helpers

/// Converts an array-like to a C-contiguous float64 numpy array, with a
/// `LanempcError` naming the argument on failure (complex, object, strings).
pub(crate) fn f64_array<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
) -> PyResult<Bound<'py, numpy::PyArrayDyn<f64>>> {
    let py = obj.py();
    if let Ok(a) = obj.cast::<PyUntypedArray>() {
        let kind = a.dtype().kind();
        if !matches!(kind, b'b' | b'i' | b'u' | b'f') {
            return Err(LanempcError::new_err(format!(
                "{name}: dtype {} is not accepted; expected a real (float64) array",
                a.dtype()
            )));
        }
    }
    let np = py.import("numpy")?;
    let kw = PyDict::new(py);
    kw.set_item("dtype", "float64")?;
    let arr = np
        .call_method("ascontiguousarray", (obj,), Some(&kw))
        .map_err(|e| {
            LanempcError::new_err(format!(
                "{name}: cannot be converted to a float64 array ({e})"
            ))
        })?;
    arr.cast_into::<numpy::PyArrayDyn<f64>>().map_err(|_| {
        LanempcError::new_err(format!("{name}: cannot be converted to a float64 array"))
    })
}

/// Shape as a Python-like string, e.g. `(3, 2)`.
fn shape_str(shape: &[usize]) -> String {
    match shape.len() {
        1 => format!("({},)", shape[0]),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// A 1-D array-like of exactly `N` finite floats.
pub(crate) fn vec_n<const N: usize>(
    obj: &Bound<'_, PyAny>,
    name: &str,
) -> PyResult<SVector<f64, N>> {
    let a = f64_array(obj, name)?;
    let shape = a.shape().to_vec();
    if shape != [N] {
        return Err(LanempcError::new_err(format!(
            "{name}: expected shape ({N},), got {}",
            shape_str(&shape)
        )));
    }
    let ro = a.readonly();
    let s = ro
        .as_slice()
        .map_err(|e| LanempcError::new_err(format!("{name}: {e}")))?;
    let v = SVector::<f64, N>::from_column_slice(s);
    if !v.iter().all(|x| x.is_finite()) {
        return Err(LanempcError::new_err(format!(
            "{name}: contains NaN or infinity"
        )));
    }
    Ok(v)
}

/// A 2-D array-like with `cols` columns (any number of rows, or exactly
/// `rows` when given) of finite floats, row-major.
pub(crate) fn mat_rows(
    obj: &Bound<'_, PyAny>,
    name: &str,
    rows: Option<usize>,
    cols: usize,
) -> PyResult<(usize, Vec<f64>)> {
    let a = f64_array(obj, name)?;
    let shape = a.shape().to_vec();
    let ok = shape.len() == 2 && shape[1] == cols && rows.is_none_or(|r| shape[0] == r);
    if !ok {
        let want = match rows {
            Some(r) => format!("({r}, {cols})"),
            None => format!("(N, {cols})"),
        };
        return Err(LanempcError::new_err(format!(
            "{name}: expected shape {want}, got {}",
            shape_str(&shape)
        )));
    }
    let ro = a.readonly();
    let s = ro
        .as_slice()
        .map_err(|e| LanempcError::new_err(format!("{name}: {e}")))?;
    if !s.iter().all(|x| x.is_finite()) {
        return Err(LanempcError::new_err(format!(
            "{name}: contains NaN or infinity"
        )));
    }
    Ok((shape[0], s.to_vec()))
}

/// A finite float argument.
pub(crate) fn finite(v: f64, name: &str) -> PyResult<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(LanempcError::new_err(format!(
            "{name} must be finite, got {v}"
        )))
    }
}

/// A finite, strictly positive float argument.
pub(crate) fn positive(v: f64, name: &str) -> PyResult<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(LanempcError::new_err(format!(
            "{name} must be finite and > 0, got {v}"
        )))
    }
}

/// Row-major `R x C` matrix to a numpy array.
pub(crate) fn mat_to_py<'py, const R: usize, const C: usize>(
    py: Python<'py>,
    m: &SMatrix<f64, R, C>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let rows: Vec<Vec<f64>> = (0..R)
        .map(|i| (0..C).map(|j| m[(i, j)]).collect())
        .collect();
    PyArray2::from_vec2(py, &rows).map_err(input_err)
}

/// Vector to a 1-D numpy array.
pub(crate) fn vec_to_py<'py, const N: usize>(
    py: Python<'py>,
    v: &SVector<f64, N>,
) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v.as_slice())
}

/// Row-major flat data to a `(rows, cols)` numpy array.
pub(crate) fn flat_to_py<'py>(
    py: Python<'py>,
    data: Vec<f64>,
    rows: usize,
    cols: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    PyArray1::from_vec(py, data)
        .reshape([rows, cols])
        .map_err(input_err)
}

fn verr(e: VehicleError) -> PyErr {
    input_err(e)
}

// ------------------------------------------------------------ VehicleParams

/// A preset by name (`f1tenth`, `ford_escort`, `bmw_320i`, `vw_vanagon`;
/// case and `-`/`_` do not matter).
fn preset_params(name: &str) -> PyResult<VehicleParams> {
    match name.trim().to_ascii_lowercase().replace('-', "_").as_str() {
        "f1tenth" => Ok(VehicleParams::f1tenth()),
        "ford_escort" => Ok(VehicleParams::ford_escort()),
        "bmw_320i" => Ok(VehicleParams::bmw_320i()),
        "vw_vanagon" => Ok(VehicleParams::vw_vanagon()),
        _ => Err(crate::errors::LanempcError::new_err(format!(
            "unknown VehicleParams base {name:?} (known: f1tenth, ford_escort, bmw_320i, vw_vanagon)"
        ))),
    }
}

/// Physical and actuator parameters of a vehicle (single-track abstraction).
///
/// SI units: kg, m, s, N; angles in rad, positive left. Build with the
/// presets (`VehicleParams.f1tenth()`, `.ford_escort()`, `.bmw_320i()`,
/// `.vw_vanagon()`) or with keyword arguments on a named preset base:
/// `VehicleParams(base="ford_escort", mass=1200.0)`. Every field not given
/// takes the base's value, except the per-axle cornering stiffnesses, which
/// (when not given) are derived from `mu`, `c_sf`, `c_sr` and the static axle
/// loads: `C_f = mu c_sf m g l_r / L`, `C_r = mu c_sr m g l_f / L`. Without
/// `base` the base is f1tenth, and giving some fields but not all warns
/// (`UserWarning`) that the others were taken from the 1:10 car.
/// Fields are read/write attributes; `validate()` checks them.
#[pyclass(
    module = "lanempc._lanempc",
    name = "VehicleParams",
    get_all,
    set_all,
    from_py_object
)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PyVehicleParams {
    /// Total vehicle mass, kg.
    pub mass: f64,
    /// Yaw moment of inertia about the vertical axis through the CoG, kg m^2.
    pub yaw_inertia: f64,
    /// CoG to front axle distance, m.
    pub l_f: f64,
    /// CoG to rear axle distance, m.
    pub l_r: f64,
    /// Front track width (between the front wheel centres), m.
    pub track_width: f64,
    /// Body width, m.
    pub width: f64,
    /// Body length, m.
    pub length: f64,
    /// Tyre-road friction coefficient (dimensionless).
    pub mu: f64,
    /// CommonRoad normalised front cornering stiffness C_Sf, 1/rad.
    pub c_sf: f64,
    /// CommonRoad normalised rear cornering stiffness C_Sr, 1/rad.
    pub c_sr: f64,
    /// Front-axle linear cornering stiffness C_f, N/rad (whole axle).
    pub cornering_stiffness_front: f64,
    /// Rear-axle linear cornering stiffness C_r, N/rad (whole axle).
    pub cornering_stiffness_rear: f64,
    /// CoG height above ground, m.
    pub cog_height: f64,
    /// Minimum (rightmost, negative) steering angle, rad.
    pub steer_min: f64,
    /// Maximum (leftmost, positive) steering angle, rad.
    pub steer_max: f64,
    /// Minimum (negative) steering rate, rad/s.
    pub steer_rate_min: f64,
    /// Maximum (positive) steering rate, rad/s.
    pub steer_rate_max: f64,
    /// Minimum longitudinal speed, m/s (negative allows reversing).
    pub v_min: f64,
    /// Maximum longitudinal speed, m/s.
    pub v_max: f64,
    /// CommonRoad switching speed (engine power limit above it), m/s.
    pub v_switch: f64,
    /// Maximum absolute longitudinal acceleration, m/s^2.
    pub accel_max: f64,
}

macro_rules! params_fields {
    ($m:ident) => {
        $m!(
            mass,
            yaw_inertia,
            l_f,
            l_r,
            track_width,
            width,
            length,
            mu,
            c_sf,
            c_sr,
            cornering_stiffness_front,
            cornering_stiffness_rear,
            cog_height,
            steer_min,
            steer_max,
            steer_rate_min,
            steer_rate_max,
            v_min,
            v_max,
            v_switch,
            accel_max
        )
    };
}

impl From<VehicleParams> for PyVehicleParams {
    fn from(p: VehicleParams) -> Self {
        macro_rules! conv {
            ($($f:ident),*) => { PyVehicleParams { $($f: p.$f),* } };
        }
        params_fields!(conv)
    }
}

impl PyVehicleParams {
    /// The Rust parameters.
    pub(crate) fn inner(&self) -> VehicleParams {
        let p = self;
        macro_rules! conv {
            ($($f:ident),*) => { VehicleParams { $($f: p.$f),* } };
        }
        params_fields!(conv)
    }

    fn pairs(&self) -> Vec<(&'static str, f64)> {
        let p = self;
        macro_rules! conv {
            ($($f:ident),*) => { vec![$((stringify!($f), p.$f)),*] };
        }
        params_fields!(conv)
    }
}

/// Parameters from an optional Python argument (None: f1tenth).
pub(crate) fn params_or_default(p: Option<PyVehicleParams>) -> VehicleParams {
    p.map(|p| p.inner()).unwrap_or_else(VehicleParams::f1tenth)
}

#[pymethods]
impl PyVehicleParams {
    #[new]
    #[pyo3(signature = (*, base=None, mass=None, yaw_inertia=None, l_f=None, l_r=None, track_width=None,
        width=None, length=None, mu=None, c_sf=None, c_sr=None, cornering_stiffness_front=None,
        cornering_stiffness_rear=None, cog_height=None, steer_min=None, steer_max=None,
        steer_rate_min=None, steer_rate_max=None, v_min=None, v_max=None, v_switch=None,
        accel_max=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        base: Option<&str>,
        mass: Option<f64>,
        yaw_inertia: Option<f64>,
        l_f: Option<f64>,
        l_r: Option<f64>,
        track_width: Option<f64>,
        width: Option<f64>,
        length: Option<f64>,
        mu: Option<f64>,
        c_sf: Option<f64>,
        c_sr: Option<f64>,
        cornering_stiffness_front: Option<f64>,
        cornering_stiffness_rear: Option<f64>,
        cog_height: Option<f64>,
        steer_min: Option<f64>,
        steer_max: Option<f64>,
        steer_rate_min: Option<f64>,
        steer_rate_max: Option<f64>,
        v_min: Option<f64>,
        v_max: Option<f64>,
        v_switch: Option<f64>,
        accel_max: Option<f64>,
    ) -> PyResult<Self> {
        let mut p = match base {
            None => VehicleParams::f1tenth(),
            Some(b) => preset_params(b)?,
        };
        let mut given = usize::from(cornering_stiffness_front.is_some())
            + usize::from(cornering_stiffness_rear.is_some());
        macro_rules! set {
            ($($f:ident),*) => { $(if let Some(v) = $f { p.$f = v; given += 1; })* };
        }
        set!(
            mass,
            yaw_inertia,
            l_f,
            l_r,
            track_width,
            width,
            length,
            mu,
            c_sf,
            c_sr,
            cog_height,
            steer_min,
            steer_max,
            steer_rate_min,
            steer_rate_max,
            v_min,
            v_max,
            v_switch,
            accel_max
        );
        let (cf, cr) = p.derived_cornering_stiffness();
        p.cornering_stiffness_front = cornering_stiffness_front.unwrap_or(cf);
        p.cornering_stiffness_rear = cornering_stiffness_rear.unwrap_or(cr);
        const FIELDS: usize = 21;
        if base.is_none() && given > 0 && given < FIELDS {
            let msg = format!(
                "VehicleParams: the {} fields not given take the f1tenth (1:10 car) values; \
                 pass base=\"f1tenth\" (or another preset) to say so",
                FIELDS - given
            );
            let msg = std::ffi::CString::new(msg).unwrap_or_default();
            PyErr::warn(
                py,
                &py.get_type::<pyo3::exceptions::PyUserWarning>(),
                &msg,
                1,
            )?;
        }
        Ok(p.into())
    }

    /// The F1TENTH 1:10 car (f1tenth_gym parameters; track width 0.2 m nominal).
    #[staticmethod]
    fn f1tenth() -> Self {
        VehicleParams::f1tenth().into()
    }

    /// CommonRoad vehicle 1 (Ford Escort), commonroad-vehicle-models 3.0.2.
    #[staticmethod]
    fn ford_escort() -> Self {
        VehicleParams::ford_escort().into()
    }

    /// CommonRoad vehicle 2 (BMW 320i), commonroad-vehicle-models 3.0.2.
    #[staticmethod]
    fn bmw_320i() -> Self {
        VehicleParams::bmw_320i().into()
    }

    /// CommonRoad vehicle 3 (VW Vanagon), commonroad-vehicle-models 3.0.2.
    #[staticmethod]
    fn vw_vanagon() -> Self {
        VehicleParams::vw_vanagon().into()
    }

    /// Wheelbase L = l_f + l_r, m.
    #[getter]
    fn wheelbase(&self) -> f64 {
        self.inner().wheelbase()
    }

    /// Per-axle cornering stiffnesses (C_f, C_r), N/rad, derived from mu,
    /// c_sf, c_sr and the static axle loads (the stored fields are not changed).
    fn derived_cornering_stiffness(&self) -> (f64, f64) {
        self.inner().derived_cornering_stiffness()
    }

    /// Understeer gradient K_v = m/L (l_r/C_f - l_f/C_r), rad/(m/s^2).
    fn understeer_gradient(&self) -> f64 {
        self.inner().understeer_gradient()
    }

    /// Checks every field (finite, physically meaningful); raises
    /// LanempcError naming the first offending field.
    fn validate(&self) -> PyResult<()> {
        self.inner().validate().map_err(verr)
    }

    /// The fields as a dict {name: value} (SI units, rad).
    #[allow(clippy::wrong_self_convention)] // pymethods take &self
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (k, v) in self.pairs() {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    /// Pickle support: every field as a keyword argument.
    fn __getnewargs_ex__<'py>(&self, py: Python<'py>) -> PyResult<((), Bound<'py, PyDict>)> {
        Ok(((), self.to_dict(py)?))
    }

    fn __repr__(&self) -> String {
        let body: Vec<String> = self
            .pairs()
            .iter()
            .map(|(k, v)| format!("{k}={v:?}"))
            .collect();
        format!("VehicleParams({})", body.join(", "))
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PyVehicleParams>()
            .map(|o| *o.borrow() == *self)
            .unwrap_or(false)
    }
}

// ------------------------------------------------------------- VehicleState

/// Measured vehicle state handed to a controller.
///
/// World frame: x, y in m, yaw in rad counter-clockwise from +x. Vehicle
/// frame (ISO): v forward and v_y left in m/s, yaw_rate in rad/s
/// (counter-clockwise positive), steer the current front-wheel angle in rad
/// (positive left). The position is the plant's reference point (the CoG for
/// the single-track model). Every controller in `lanempc.mpc` (`Mpc`, `Pid`,
/// `Stanley`, `PurePursuit`, `Lqr`) reads it as the CoG; the lane estimate
/// and `KinematicBicycle` use the rear axle: CoG = rear axle + `l_r (cos
/// yaw, sin yaw)`.
#[pyclass(
    module = "lanempc._lanempc",
    name = "VehicleState",
    get_all,
    set_all,
    from_py_object
)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PyVehicleState {
    /// World x position, m.
    pub x: f64,
    /// World y position, m.
    pub y: f64,
    /// Yaw, rad, counter-clockwise from world +x.
    pub yaw: f64,
    /// Longitudinal speed, m/s (vehicle frame, forward positive).
    pub v: f64,
    /// Lateral velocity at the CoG, m/s (vehicle frame, left positive).
    pub v_y: f64,
    /// Yaw rate, rad/s (counter-clockwise positive).
    pub yaw_rate: f64,
    /// Current front-wheel steering angle, rad (left positive).
    pub steer: f64,
}

impl PyVehicleState {
    /// The Rust state.
    pub(crate) fn inner(&self) -> mpc_core::VehicleState {
        mpc_core::VehicleState {
            x: self.x,
            y: self.y,
            yaw: self.yaw,
            v: self.v,
            v_y: self.v_y,
            yaw_rate: self.yaw_rate,
            steer: self.steer,
        }
    }
}

impl From<mpc_core::VehicleState> for PyVehicleState {
    fn from(s: mpc_core::VehicleState) -> Self {
        Self {
            x: s.x,
            y: s.y,
            yaw: s.yaw,
            v: s.v,
            v_y: s.v_y,
            yaw_rate: s.yaw_rate,
            steer: s.steer,
        }
    }
}

#[pymethods]
impl PyVehicleState {
    #[new]
    #[pyo3(signature = (x=0.0, y=0.0, yaw=0.0, v=0.0, v_y=0.0, yaw_rate=0.0, steer=0.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(x: f64, y: f64, yaw: f64, v: f64, v_y: f64, yaw_rate: f64, steer: f64) -> Self {
        Self {
            x,
            y,
            yaw,
            v,
            v_y,
            yaw_rate,
            steer,
        }
    }

    /// The state a controller sees of a SingleTrack plant state
    /// `[s_x, s_y, delta, v, psi, psi_dot, beta]`: position and yaw as they
    /// are, v = v_ST cos(beta), v_y = v_ST sin(beta), the yaw rate and the steering angle.
    #[staticmethod]
    fn from_single_track(x: &Bound<'_, PyAny>) -> PyResult<Self> {
        let v = vec_n::<7>(x, "x")?;
        Ok(mpc_core::VehicleState::from_single_track(&v).into())
    }

    /// `[x, y, yaw, v, v_y, yaw_rate, steer]` as a float64 array.
    #[allow(clippy::wrong_self_convention)] // pymethods take &self
    fn to_array<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(
            py,
            &[
                self.x,
                self.y,
                self.yaw,
                self.v,
                self.v_y,
                self.yaw_rate,
                self.steer,
            ],
        )
    }

    fn __repr__(&self) -> String {
        format!(
            "VehicleState(x={:?}, y={:?}, yaw={:?}, v={:?}, v_y={:?}, yaw_rate={:?}, steer={:?})",
            self.x, self.y, self.yaw, self.v, self.v_y, self.yaw_rate, self.steer
        )
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PyVehicleState>()
            .map(|o| *o.borrow() == *self)
            .unwrap_or(false)
    }
}

// --------------------------------------------------------------------- Path

/// Pose relative to a path (Frenet coordinates).
#[pyclass(module = "lanempc._lanempc", name = "FrenetPose", get_all, frozen)]
#[derive(Clone, Copy, Debug)]
pub struct PyFrenetPose {
    /// Arc length of the closest path point, m.
    pub s: f64,
    /// Lateral offset from the path, m, positive left of the path.
    pub e_y: f64,
    /// Heading error yaw - path heading, rad, wrapped to (-pi, pi].
    pub e_psi: f64,
    /// Path heading at s, rad, counter-clockwise from world +x.
    pub heading: f64,
    /// Path curvature at s, 1/m, positive turning left.
    pub curvature: f64,
}

#[pymethods]
impl PyFrenetPose {
    fn __repr__(&self) -> String {
        format!(
            "FrenetPose(s={:?}, e_y={:?}, e_psi={:?}, heading={:?}, curvature={:?})",
            self.s, self.e_y, self.e_psi, self.heading, self.curvature
        )
    }
}

/// A point of a path at arc length s.
#[pyclass(module = "lanempc._lanempc", name = "PathPoint", get_all, frozen)]
#[derive(Clone, Copy, Debug)]
pub struct PyPathPoint {
    /// Arc length, m.
    pub s: f64,
    /// World x, m.
    pub x: f64,
    /// World y, m.
    pub y: f64,
    /// Tangent heading, rad, counter-clockwise from world +x, in (-pi, pi].
    pub heading: f64,
    /// Signed curvature, 1/m, positive turning left.
    pub curvature: f64,
}

#[pymethods]
impl PyPathPoint {
    fn __repr__(&self) -> String {
        format!(
            "PathPoint(s={:?}, x={:?}, y={:?}, heading={:?}, curvature={:?})",
            self.s, self.x, self.y, self.heading, self.curvature
        )
    }
}

/// A reference path in the world frame (m): a C2 cubic spline through
/// waypoints re-parameterised by arc length, or an exact straight line or
/// circle (`Path.straight`, `Path.circle`).
///
/// `Path(points, closed=False)`: points is an (N, 2) array of world [x, y]
/// (m); consecutive duplicates are dropped; an open path needs 2 distinct
/// points, a closed one 3 (do not repeat the first point). Open paths are
/// extended straight beyond their ends.
#[pyclass(module = "lanempc._lanempc", name = "Path")]
#[derive(Clone, Debug)]
pub struct PyPath {
    pub(crate) inner: Path,
    points: Option<Vec<f64>>,
}

#[pymethods]
impl PyPath {
    #[new]
    #[pyo3(signature = (points, closed=false))]
    fn new(py: Python<'_>, points: &Bound<'_, PyAny>, closed: bool) -> PyResult<Self> {
        let (_, flat) = mat_rows(points, "points", None, 2)?;
        let pts: Vec<[f64; 2]> = flat.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
        let inner = detach(py, move || {
            Path::from_waypoints(&pts, closed).map_err(|e| Fail::Input(e.to_string()))
        })?;
        Ok(Self {
            inner,
            points: Some(flat),
        })
    }

    /// An exact straight open path from `start` (world [x, y], m) with
    /// `heading` (rad, counter-clockwise from +x) and `length` (m, > 0).
    #[staticmethod]
    #[pyo3(signature = (start=(0.0, 0.0), heading=0.0, length=100.0))]
    fn straight(start: (f64, f64), heading: f64, length: f64) -> PyResult<Self> {
        let inner = Path::straight([start.0, start.1], heading, length).map_err(verr)?;
        Ok(Self {
            inner,
            points: None,
        })
    }

    /// An exact closed circle with `center` (m) and `radius` (m, > 0),
    /// starting at polar angle `start_angle` (rad) and running
    /// counter-clockwise (`ccw=True`, curvature +1/R) or clockwise (-1/R).
    #[staticmethod]
    #[pyo3(signature = (center=(0.0, 0.0), radius=10.0, start_angle=0.0, ccw=true))]
    fn circle(center: (f64, f64), radius: f64, start_angle: f64, ccw: bool) -> PyResult<Self> {
        let inner = Path::circle([center.0, center.1], radius, start_angle, ccw).map_err(verr)?;
        Ok(Self {
            inner,
            points: None,
        })
    }

    /// Total arc length, m (one lap for closed paths).
    #[getter]
    fn length(&self) -> f64 {
        self.inner.length()
    }

    /// Whether the path is closed (s wraps around).
    #[getter]
    fn closed(&self) -> bool {
        self.inner.is_closed()
    }

    /// The waypoints given to the constructor as an (N, 2) array (m); for
    /// the analytic shapes 101 points sampled uniformly in arc length.
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let flat = match &self.points {
            Some(p) => p.clone(),
            None => {
                let n = 101;
                let len = self.inner.length();
                let mut v = Vec::with_capacity(2 * n);
                for i in 0..n {
                    let mut s = len * i as f64 / (n - 1) as f64;
                    if self.inner.is_closed() && i == n - 1 {
                        s = len * (1.0 - 1e-12);
                    }
                    let p = self.inner.sample(s);
                    v.push(p.x);
                    v.push(p.y);
                }
                v
            }
        };
        let rows = flat.len() / 2;
        flat_to_py(py, flat, rows, 2)
    }

    /// Half-width (m, > 0) of the windowed projection search used with a hint.
    #[getter]
    fn search_window(&self) -> f64 {
        self.inner.search_window()
    }

    #[setter]
    fn set_search_window(&mut self, window: f64) -> PyResult<()> {
        self.inner.set_search_window(window).map_err(verr)
    }

    /// Frenet projection of a body at world (x, y) (m) with yaw (rad):
    /// closest point s (m), lateral offset e_y (m, left of the path
    /// positive), heading error e_psi (rad), path heading and curvature at s.
    /// With `s_hint` (m) only a window around the hint is searched.
    #[pyo3(signature = (x, y, yaw=0.0, s_hint=None))]
    fn project(&self, x: f64, y: f64, yaw: f64, s_hint: Option<f64>) -> PyResult<PyFrenetPose> {
        guard(|| {
            let f = self.inner.project(x, y, yaw, s_hint).map_err(verr)?;
            Ok(PyFrenetPose {
                s: f.s,
                e_y: f.e_y,
                e_psi: f.e_psi,
                heading: f.heading,
                curvature: f.curvature,
            })
        })
    }

    /// The path point at arc length s (m); closed paths wrap s, open paths
    /// continue straight beyond their ends.
    fn sample(&self, s: f64) -> PyResult<PyPathPoint> {
        let s = finite(s, "s")?;
        let p = self.inner.sample(s);
        Ok(PyPathPoint {
            s: p.s,
            x: p.x,
            y: p.y,
            heading: p.heading,
            curvature: p.curvature,
        })
    }

    /// Samples at the arc lengths `s` (1-D array, m): an (N, 4) array with
    /// columns [x (m), y (m), heading (rad), curvature (1/m)].
    fn sample_many<'py>(
        &self,
        py: Python<'py>,
        s: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let a = f64_array(s, "s")?;
        if a.ndim() != 1 {
            return Err(LanempcError::new_err(format!(
                "s: expected a 1-D array, got shape {}",
                shape_str(a.shape())
            )));
        }
        let ro = a.readonly();
        let sv = ro
            .as_slice()
            .map_err(|e| LanempcError::new_err(format!("s: {e}")))?
            .to_vec();
        if !sv.iter().all(|v| v.is_finite()) {
            return Err(LanempcError::new_err("s: contains NaN or infinity"));
        }
        let n = sv.len();
        let out = {
            let mut out = Vec::with_capacity(4 * n);
            for s in sv {
                let p = self.inner.sample(s);
                out.extend_from_slice(&[p.x, p.y, p.heading, p.curvature]);
            }
            out
        };
        flat_to_py(py, out, n, 4)
    }

    fn __repr__(&self) -> String {
        format!(
            "Path(length={:?}, closed={})",
            self.inner.length(),
            if self.inner.is_closed() {
                "True"
            } else {
                "False"
            }
        )
    }
}

// ------------------------------------------------------------------- models

/// Integration method of `step` / `simulate`.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Method {
    Rk4,
    Euler,
    Exact,
}

fn parse_method(m: &str, linear: bool) -> PyResult<Method> {
    match m {
        "rk4" => Ok(Method::Rk4),
        "euler" => Ok(Method::Euler),
        "exact" if linear => Ok(Method::Exact),
        "exact" => Err(LanempcError::new_err(
            "method 'exact' (zero-order-hold matrix exponential) exists only for the linear models",
        )),
        other => Err(LanempcError::new_err(format!(
            "unknown method {other:?}; expected 'rk4', 'euler'{}",
            if linear { " or 'exact'" } else { "" }
        ))),
    }
}

/// Exact ZOH discretisation hook for the linear models.
trait Discrete<const NX: usize, const NU: usize> {
    fn discrete(&self, _dt: f64) -> Result<(SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>), Fail> {
        Err(Fail::Input("no exact discretisation for this model".into()))
    }
}

impl Discrete<7, 2> for SingleTrack {}
impl Discrete<5, 2> for KinematicBicycle {}
impl Discrete<5, 2> for KinematicBicycleCog {}
impl Discrete<2, 1> for LinearBicycle {
    fn discrete(&self, dt: f64) -> Result<(SMatrix<f64, 2, 2>, SMatrix<f64, 2, 1>), Fail> {
        let (a, b) = self.matrices();
        zoh::<2, 1, 3>(&a, &b, dt).map_err(|e| Fail::Input(e.to_string()))
    }
}
impl Discrete<4, 2> for LateralErrorModel {
    fn discrete(&self, dt: f64) -> Result<(SMatrix<f64, 4, 4>, SMatrix<f64, 4, 2>), Fail> {
        let (a, bu) = self.jacobians(&SVector::zeros(), &SVector::zeros());
        zoh::<4, 2, 6>(&a, &bu, dt).map_err(|e| Fail::Input(e.to_string()))
    }
}

/// Integrates `us` (row-major, T x NU) from `x0`; a non-finite state is a
/// simulation failure (SolverError).
fn integrate<M, const NX: usize, const NU: usize>(
    m: &M,
    x0: SVector<f64, NX>,
    us: &[f64],
    dt: f64,
    method: Method,
) -> Result<Vec<f64>, Fail>
where
    M: Model<NX, NU> + Discrete<NX, NU>,
{
    let t = us.len() / NU;
    let disc = if method == Method::Exact {
        Some(m.discrete(dt)?)
    } else {
        None
    };
    let mut out = Vec::with_capacity((t + 1) * NX);
    out.extend_from_slice(x0.as_slice());
    let mut x = x0;
    for k in 0..t {
        let u = SVector::<f64, NU>::from_column_slice(&us[k * NU..(k + 1) * NU]);
        x = match (method, &disc) {
            (Method::Rk4, _) => rk4_step(m, &x, &u, dt),
            (Method::Euler, _) => euler_step(m, &x, &u, dt),
            (Method::Exact, Some((ad, bd))) => ad * x + bd * u,
            (Method::Exact, None) => return Err(Fail::Input("no discretisation".into())),
        };
        if !x.iter().all(|v| v.is_finite()) {
            return Err(Fail::Solver(format!(
                "simulation diverged: non-finite state after step {} of {t}",
                k + 1
            )));
        }
        out.extend_from_slice(x.as_slice());
    }
    Ok(out)
}

fn py_derivatives<'py, M, const NX: usize, const NU: usize>(
    py: Python<'py>,
    m: &M,
    x: &Bound<'py, PyAny>,
    u: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>>
where
    M: Model<NX, NU>,
{
    let x = vec_n::<NX>(x, "x")?;
    let u = vec_n::<NU>(u, "u")?;
    let f = guard(|| vehicle_models::models::try_derivatives(m, &x, &u).map_err(verr))?;
    Ok(vec_to_py(py, &f))
}

#[allow(clippy::type_complexity)]
fn py_jacobians<'py, M, const NX: usize, const NU: usize>(
    py: Python<'py>,
    m: &M,
    x: &Bound<'py, PyAny>,
    u: &Bound<'py, PyAny>,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>)>
where
    M: Model<NX, NU>,
{
    let x = vec_n::<NX>(x, "x")?;
    let u = vec_n::<NU>(u, "u")?;
    let (a, b) = guard(|| Ok(m.jacobians(&x, &u)))?;
    Ok((mat_to_py(py, &a)?, mat_to_py(py, &b)?))
}

fn py_step<'py, M, const NX: usize, const NU: usize>(
    py: Python<'py>,
    m: &M,
    x: &Bound<'py, PyAny>,
    u: &Bound<'py, PyAny>,
    dt: f64,
    method: &str,
    linear: bool,
) -> PyResult<Bound<'py, PyArray1<f64>>>
where
    M: Model<NX, NU> + Discrete<NX, NU> + Sync,
{
    let x = vec_n::<NX>(x, "x")?;
    let u = vec_n::<NU>(u, "u")?;
    let dt = positive(dt, "dt")?;
    let method = parse_method(method, linear)?;
    let us: Vec<f64> = u.as_slice().to_vec();
    let out = detach(py, || integrate(m, x, &us, dt, method))?;
    Ok(PyArray1::from_slice(py, &out[NX..]))
}

#[allow(clippy::too_many_arguments)]
fn py_simulate<'py, M, const NX: usize, const NU: usize>(
    py: Python<'py>,
    m: &M,
    x0: &Bound<'py, PyAny>,
    u_seq: &Bound<'py, PyAny>,
    dt: f64,
    method: &str,
    linear: bool,
) -> PyResult<Bound<'py, PyArray2<f64>>>
where
    M: Model<NX, NU> + Discrete<NX, NU> + Sync,
{
    let x0 = vec_n::<NX>(x0, "x0")?;
    let (t, us) = mat_rows(u_seq, "u_seq", None, NU)?;
    let dt = positive(dt, "dt")?;
    let method = parse_method(method, linear)?;
    let out = detach(py, || integrate(m, x0, &us, dt, method))?;
    flat_to_py(py, out, t + 1, NX)
}

macro_rules! model_class {
    (
        $py:ident, $pyname:literal, $inner:ty, $nx:literal, $nu:literal, $linear:literal,
        $dm:tt, [$($sn:literal),*], [$($un:literal),*], $doc:literal, { $($extra:tt)* }
    ) => {
        #[doc = $doc]
        #[pyclass(module = "lanempc._lanempc", name = $pyname)]
        #[derive(Clone, Debug)]
        pub struct $py {
            inner: $inner,
        }

        #[pymethods]
        impl $py {
            $($extra)*

            /// Number of states.
            #[getter]
            fn nx(&self) -> usize {
                $nx
            }

            /// Number of inputs.
            #[getter]
            fn nu(&self) -> usize {
                $nu
            }

            /// Names of the state components, in order.
            #[getter]
            fn state_names(&self) -> Vec<&'static str> {
                vec![$($sn),*]
            }

            /// Names of the input components, in order.
            #[getter]
            fn input_names(&self) -> Vec<&'static str> {
                vec![$($un),*]
            }

            /// Time derivative f(x, u) of the state (units of each state per
            /// second). Raises LanempcError for wrong shapes or non-finite values.
            fn derivatives<'py>(
                &self,
                py: Python<'py>,
                x: &Bound<'py, PyAny>,
                u: &Bound<'py, PyAny>,
            ) -> PyResult<Bound<'py, PyArray1<f64>>> {
                py_derivatives::<_, $nx, $nu>(py, &self.inner, x, u)
            }

            /// Analytic Jacobians (df/dx (nx, nx), df/du (nx, nu)) at (x, u).
            #[allow(clippy::type_complexity)]
            fn jacobians<'py>(
                &self,
                py: Python<'py>,
                x: &Bound<'py, PyAny>,
                u: &Bound<'py, PyAny>,
            ) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>)> {
                py_jacobians::<_, $nx, $nu>(py, &self.inner, x, u)
            }

            /// One step of dt seconds with u held constant: method "rk4"
            /// (classic Runge-Kutta), "euler", or "exact" (zero-order-hold
            /// matrix exponential; linear models only). Returns x(t + dt).
            #[pyo3(signature = (x, u, dt, method=$dm))]
            fn step<'py>(
                &self,
                py: Python<'py>,
                x: &Bound<'py, PyAny>,
                u: &Bound<'py, PyAny>,
                dt: f64,
                method: &str,
            ) -> PyResult<Bound<'py, PyArray1<f64>>> {
                py_step::<_, $nx, $nu>(py, &self.inner, x, u, dt, method, $linear)
            }

            /// Simulates from x0 with the inputs u_seq (T, nu), one row held
            /// for each step of dt seconds; returns the (T + 1, nx) states
            /// (row 0 is x0). The GIL is released. SolverError if the state
            /// becomes non-finite.
            #[pyo3(signature = (x0, u_seq, dt, method=$dm))]
            fn simulate<'py>(
                &self,
                py: Python<'py>,
                x0: &Bound<'py, PyAny>,
                u_seq: &Bound<'py, PyAny>,
                dt: f64,
                method: &str,
            ) -> PyResult<Bound<'py, PyArray2<f64>>> {
                py_simulate::<_, $nx, $nu>(py, &self.inner, x0, u_seq, dt, method, $linear)
            }
        }
    };
}

model_class!(
    PySingleTrack,
    "SingleTrack",
    SingleTrack,
    7,
    2,
    false,
    "rk4",
    ["s_x", "s_y", "delta", "v", "psi", "psi_dot", "beta"],
    ["v_delta", "a_long"],
    "CommonRoad single-track model (ST, vehicle_dynamics_st of \
     commonroad-vehicle-models 3.0.2), reference point the CoG.\n\n\
     State [s_x (m), s_y (m), delta (rad), v (m/s), psi (rad), psi_dot \
     (rad/s), beta (rad)]; input [v_delta (rad/s), a_long (m/s^2)], with \
     CommonRoad's input constraints applied inside derivatives. Below \
     |v| = 0.1 m/s the kinematic CoG model is used, as in CommonRoad.",
    {
        #[new]
        #[pyo3(signature = (params=None))]
        fn new(params: Option<PyVehicleParams>) -> PyResult<Self> {
            Ok(Self {
                inner: SingleTrack::try_new(params_or_default(params)).map_err(verr)?,
            })
        }

        /// The vehicle parameters (a copy).
        #[getter]
        fn params(&self) -> PyVehicleParams {
            self.inner.params.into()
        }
    }
);

model_class!(
    PyKinematicBicycle,
    "KinematicBicycle",
    KinematicBicycle,
    5,
    2,
    false,
    "rk4",
    ["s_x", "s_y", "delta", "v", "psi"],
    ["v_delta", "a_long"],
    "CommonRoad kinematic single-track model (KS, vehicle_dynamics_ks), \
     reference point the rear axle.\n\n\
     State [s_x (m), s_y (m), delta (rad), v (m/s), psi (rad)]; input \
     [v_delta (rad/s), a_long (m/s^2)], CommonRoad input constraints applied.",
    {
        #[new]
        #[pyo3(signature = (params=None))]
        fn new(params: Option<PyVehicleParams>) -> PyResult<Self> {
            Ok(Self {
                inner: KinematicBicycle::try_new(params_or_default(params)).map_err(verr)?,
            })
        }

        /// The vehicle parameters (a copy).
        #[getter]
        fn params(&self) -> PyVehicleParams {
            self.inner.params.into()
        }
    }
);

model_class!(
    PyKinematicBicycleCog,
    "KinematicBicycleCog",
    KinematicBicycleCog,
    5,
    2,
    false,
    "rk4",
    ["s_x", "s_y", "delta", "v", "psi"],
    ["v_delta", "a_long"],
    "CommonRoad kinematic single-track model at the centre of gravity \
     (vehicle_dynamics_ks_cog).\n\n\
     State [s_x (m), s_y (m), delta (rad), v (m/s), psi (rad)] at the CoG; \
     input [v_delta (rad/s), a_long (m/s^2)], CommonRoad input constraints applied.",
    {
        #[new]
        #[pyo3(signature = (params=None))]
        fn new(params: Option<PyVehicleParams>) -> PyResult<Self> {
            Ok(Self {
                inner: KinematicBicycleCog::try_new(params_or_default(params)).map_err(verr)?,
            })
        }

        /// The vehicle parameters (a copy).
        #[getter]
        fn params(&self) -> PyVehicleParams {
            self.inner.params.into()
        }

        /// Kinematic slip angle at the CoG, beta = atan(tan(delta) l_r / L), rad.
        fn slip_angle(&self, delta: f64) -> f64 {
            self.inner.slip_angle(delta)
        }
    }
);

model_class!(
    PyLinearBicycle,
    "LinearBicycle",
    LinearBicycle,
    2,
    1,
    true,
    "exact",
    ["v_y", "psi_dot"],
    ["delta"],
    "Linear dynamic bicycle at constant longitudinal speed v_x (m/s): \
     dx/dt = A x + B delta.\n\n\
     State [v_y (m/s, CoG lateral velocity, left positive), psi_dot (rad/s)]; \
     input [delta (rad)]; per-axle cornering stiffnesses of the parameters.",
    {
        #[new]
        #[pyo3(signature = (v_x, params=None))]
        fn new(v_x: f64, params: Option<PyVehicleParams>) -> PyResult<Self> {
            Ok(Self {
                inner: LinearBicycle::new(params_or_default(params), v_x).map_err(verr)?,
            })
        }

        /// The vehicle parameters (a copy).
        #[getter]
        fn params(&self) -> PyVehicleParams {
            (*self.inner.params()).into()
        }

        /// Longitudinal speed v_x, m/s (|v_x| >= 1e-3).
        #[getter]
        fn v_x(&self) -> f64 {
            self.inner.v_x()
        }

        #[setter]
        fn set_v_x(&mut self, v_x: f64) -> PyResult<()> {
            self.inner.set_speed(v_x).map_err(verr)
        }

        /// Continuous-time (A (2, 2), B (2, 1)).
        #[allow(clippy::type_complexity)]
        fn matrices<'py>(
            &self,
            py: Python<'py>,
        ) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>)> {
            let (a, b) = self.inner.matrices();
            Ok((mat_to_py(py, &a)?, mat_to_py(py, &b)?))
        }

        /// Exact zero-order-hold discretisation (A_d, B_d) for a step of dt seconds.
        #[allow(clippy::type_complexity)]
        fn discretize<'py>(
            &self,
            py: Python<'py>,
            dt: f64,
        ) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>)> {
            let (a, b) = self.inner.discrete(dt)?;
            Ok((mat_to_py(py, &a)?, mat_to_py(py, &b)?))
        }
    }
);

model_class!(
    PyLateralErrorModel,
    "LateralErrorModel",
    LateralErrorModel,
    4,
    2,
    true,
    "exact",
    ["e_y", "e_y_dot", "e_psi", "e_psi_dot"],
    ["delta", "psi_dot_des"],
    "Rajamani lateral-error (path-tracking) model at constant speed v_x \
     (m/s): dx/dt = A x + B delta + E psi_dot_des.\n\n\
     State [e_y (m, left of the path positive), e_y_dot (m/s), e_psi (rad), \
     e_psi_dot (rad/s)]; input [delta (rad), psi_dot_des = v_x kappa (rad/s)].",
    {
        #[new]
        #[pyo3(signature = (v_x, params=None))]
        fn new(v_x: f64, params: Option<PyVehicleParams>) -> PyResult<Self> {
            Ok(Self {
                inner: LateralErrorModel::new(params_or_default(params), v_x).map_err(verr)?,
            })
        }

        /// The vehicle parameters (a copy).
        #[getter]
        fn params(&self) -> PyVehicleParams {
            (*self.inner.params()).into()
        }

        /// Longitudinal speed v_x, m/s (|v_x| >= 1e-3).
        #[getter]
        fn v_x(&self) -> f64 {
            self.inner.v_x()
        }

        #[setter]
        fn set_v_x(&mut self, v_x: f64) -> PyResult<()> {
            self.inner.set_speed(v_x).map_err(verr)
        }

        /// Continuous-time (A (4, 4), B (4,), E (4,)).
        #[allow(clippy::type_complexity)]
        fn matrices<'py>(
            &self,
            py: Python<'py>,
        ) -> (
            Bound<'py, PyArray2<f64>>,
            Bound<'py, PyArray1<f64>>,
            Bound<'py, PyArray1<f64>>,
        ) {
            let (a, b, e) = self.inner.matrices();
            let rows: Vec<Vec<f64>> = (0..4)
                .map(|i| (0..4).map(|j| a[(i, j)]).collect())
                .collect();
            let a = match PyArray2::from_vec2(py, &rows) {
                Ok(a) => a,
                Err(_) => PyArray2::zeros(py, [4, 4], false),
            };
            (a, vec_to_py(py, &b), vec_to_py(py, &e))
        }

        /// Exact zero-order-hold discretisation (A_d (4, 4), B_d (4, 2)) of
        /// both inputs for a step of dt seconds.
        #[allow(clippy::type_complexity)]
        fn discretize<'py>(
            &self,
            py: Python<'py>,
            dt: f64,
        ) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>)> {
            let (a, b) = self.inner.discrete(dt)?;
            Ok((mat_to_py(py, &a)?, mat_to_py(py, &b)?))
        }
    }
);

// ---------------------------------------------------------------- Ackermann

/// Ideal Ackermann steering geometry of a front-steered car.
///
/// `wheelbase` L (m, > 0) and front `track_width` W (m, >= 0). Angles in
/// rad, positive left; the bicycle angle is that of a virtual wheel at the
/// centre of the front axle: cot(left) = cot(delta) - W/(2L),
/// cot(right) = cot(delta) + W/(2L).
#[pyclass(module = "lanempc._lanempc", name = "Ackermann", frozen)]
#[derive(Clone, Copy, Debug)]
pub struct PyAckermann {
    inner: Ackermann,
}

#[pymethods]
impl PyAckermann {
    #[new]
    #[pyo3(signature = (wheelbase, track_width))]
    fn new(wheelbase: f64, track_width: f64) -> PyResult<Self> {
        Ok(Self {
            inner: Ackermann::new(wheelbase, track_width).map_err(verr)?,
        })
    }

    /// Geometry of a vehicle (l_f + l_r, track_width).
    #[staticmethod]
    fn from_params(params: PyVehicleParams) -> PyResult<Self> {
        Ok(Self {
            inner: Ackermann::from_params(&params.inner()).map_err(verr)?,
        })
    }

    /// Wheelbase L, m.
    #[getter]
    fn wheelbase(&self) -> f64 {
        self.inner.wheelbase
    }

    /// Front track width W, m.
    #[getter]
    fn track_width(&self) -> f64 {
        self.inner.track_width
    }

    /// (left, right) front wheel angles, rad, for the bicycle angle delta
    /// (rad, in (-pi/2, pi/2)). Raises LanempcError for a non-finite delta.
    fn wheel_angles(&self, delta: f64) -> PyResult<(f64, f64)> {
        let delta = finite(delta, "delta")?;
        let w = self.inner.wheel_angles(delta);
        Ok((w.left, w.right))
    }

    /// Bicycle angle (rad) from the two wheel angles (rad); LanempcError when
    /// the pair is not consistent with the geometry.
    fn bicycle_angle(&self, left: f64, right: f64) -> PyResult<f64> {
        self.inner.bicycle_angle(left, right).map_err(verr)
    }

    /// Signed turning radius of the rear-axle centre, m: L / tan(delta),
    /// positive for left turns, +inf for delta = 0.
    fn turning_radius(&self, delta: f64) -> PyResult<f64> {
        Ok(self.inner.turning_radius(finite(delta, "delta")?))
    }

    /// Path curvature of the rear-axle centre, 1/m: tan(delta) / L.
    fn curvature(&self, delta: f64) -> PyResult<f64> {
        Ok(self.inner.curvature(finite(delta, "delta")?))
    }

    fn __repr__(&self) -> String {
        format!(
            "Ackermann(wheelbase={:?}, track_width={:?})",
            self.inner.wheelbase, self.inner.track_width
        )
    }
}

/// Wraps an angle (rad) to (-pi, pi].
#[pyfunction]
fn wrap_angle(a: f64) -> PyResult<f64> {
    Ok(vehicle_models::path::wrap_angle(finite(a, "a")?))
}

// ---------------------------------------------------------------- actuators

/// Configuration of a `SteeringActuator` (vehicle_models::actuators).
///
/// - `min`, `max`: steering angle limits, rad (positive left; finite,
///   `min < max`);
/// - `rate_max`: steering rate magnitude limit, rad/s (> 0; `float("inf")`
///   disables it);
/// - `time_constant`: first-order servo lag tau, s (>= 0; 0 = no lag);
/// - `delay_steps`: pure transport delay in calls of `SteeringActuator.step`
///   (0 = none, at most 1e6).
///
/// Defaults are the f1tenth limits (+-0.4189 rad, 3.2 rad/s), no lag, no
/// delay; `SteeringConfig.from_params(params)` takes the limits of a
/// vehicle. Fields are read/write attributes; `validate()` checks them.
#[pyclass(
    module = "lanempc._lanempc",
    name = "SteeringConfig",
    get_all,
    set_all,
    from_py_object
)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PySteeringConfig {
    /// Minimum (rightmost) steering angle, rad (finite, < max).
    pub min: f64,
    /// Maximum (leftmost) steering angle, rad (finite, > min).
    pub max: f64,
    /// Maximum steering rate magnitude, rad/s (> 0; inf disables the limit).
    pub rate_max: f64,
    /// Servo first-order time constant tau, s (>= 0; 0 = no lag).
    pub time_constant: f64,
    /// Pure delay in calls of SteeringActuator.step (0 = none, <= 1e6).
    pub delay_steps: i64,
}

impl From<SteeringConfig> for PySteeringConfig {
    fn from(c: SteeringConfig) -> Self {
        Self {
            min: c.min,
            max: c.max,
            rate_max: c.rate_max,
            time_constant: c.time_constant,
            delay_steps: i64::try_from(c.delay_steps).unwrap_or(i64::MAX),
        }
    }
}

impl PySteeringConfig {
    /// The Rust configuration, validated; LanempcError naming the first bad field.
    pub(crate) fn inner(&self) -> PyResult<SteeringConfig> {
        let delay_steps = usize::try_from(self.delay_steps).map_err(|_| {
            LanempcError::new_err(format!(
                "invalid parameter `delay_steps` = {}: must be >= 0",
                self.delay_steps
            ))
        })?;
        let c = SteeringConfig {
            min: self.min,
            max: self.max,
            rate_max: self.rate_max,
            time_constant: self.time_constant,
            delay_steps,
        };
        c.validate().map_err(verr)?;
        Ok(c)
    }
}

#[pymethods]
impl PySteeringConfig {
    #[new]
    #[pyo3(signature = (*, min=-0.4189, max=0.4189, rate_max=3.2, time_constant=0.0, delay_steps=0))]
    fn new(min: f64, max: f64, rate_max: f64, time_constant: f64, delay_steps: i64) -> Self {
        Self {
            min,
            max,
            rate_max,
            time_constant,
            delay_steps,
        }
    }

    /// Limits of a vehicle: min = steer_min, max = steer_max (rad),
    /// rate_max = min(steer_rate_max, -steer_rate_min) (rad/s); no lag, no delay.
    #[staticmethod]
    fn from_params(params: PyVehicleParams) -> Self {
        SteeringConfig::from_params(&params.inner()).into()
    }

    /// Checks the ranges documented on the fields; raises LanempcError
    /// naming the first offending field.
    fn validate(&self) -> PyResult<()> {
        self.inner().map(|_| ())
    }

    fn __repr__(&self) -> String {
        format!(
            "SteeringConfig(min={:?}, max={:?}, rate_max={:?}, time_constant={:?}, delay_steps={})",
            self.min, self.max, self.rate_max, self.time_constant, self.delay_steps
        )
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PySteeringConfig>()
            .map(|o| *o.borrow() == *self)
            .unwrap_or(false)
    }
}

/// Steering actuator: pure delay, first-order lag, rate and angle limits
/// (vehicle_models::actuators::SteeringActuator).
///
/// Each `step(command, dt)` applies, in this order: the pure delay of
/// `delay_steps` calls (the command used now is the one given
/// `delay_steps` calls earlier; before that the delay line holds the reset
/// angle); the lag `tau d(delta)/dt = c - delta`, discretised exactly for a
/// command held over the step: `delta + (c - delta)(1 - exp(-dt/tau))`;
/// the rate limit `|change| <= rate_max dt`; the angle limit `[min, max]`.
/// Angles in rad (positive left), times in s. Starts at angle 0 (clipped
/// into the limits).
#[pyclass(module = "lanempc._lanempc", name = "SteeringActuator")]
#[derive(Clone, Debug)]
pub struct PySteeringActuator {
    inner: SteeringActuator,
}

#[pymethods]
impl PySteeringActuator {
    #[new]
    #[pyo3(signature = (config=None))]
    fn new(config: Option<PySteeringConfig>) -> PyResult<Self> {
        let c = match config {
            Some(c) => c.inner()?,
            None => SteeringConfig::default(),
        };
        Ok(Self {
            inner: SteeringActuator::new(c).map_err(verr)?,
        })
    }

    /// Advances by `dt` seconds (finite, > 0) with the steering `command`
    /// (rad, finite) and returns the actual angle, rad. LanempcError for a
    /// non-finite command or bad dt; the state is unchanged then.
    fn step(&mut self, command: f64, dt: f64) -> PyResult<f64> {
        self.inner.try_step(command, dt).map_err(verr)
    }

    /// Current actual steering angle, rad (positive left).
    #[getter]
    fn angle(&self) -> f64 {
        self.inner.angle()
    }

    /// The configuration (a copy; changing it does not change the actuator).
    #[getter]
    fn config(&self) -> PySteeringConfig {
        (*self.inner.config()).into()
    }

    /// Sets the angle (rad, finite; clipped into [min, max]) and fills the
    /// delay line with it. LanempcError for a non-finite angle.
    #[pyo3(signature = (angle=0.0))]
    fn reset(&mut self, angle: f64) -> PyResult<()> {
        self.inner.reset(finite(angle, "angle")?);
        Ok(())
    }

    /// Steering rate (rad/s) to feed a rate-input model (CommonRoad ST/KS)
    /// over the next `dt` seconds so that its angle goes from `delta_now`
    /// (rad) to where this actuator's lag, rate and angle limits would take
    /// it for `command` (rad); no delay, the actuator is not changed.
    /// |result| <= rate_max. LanempcError for non-finite arguments or dt
    /// not finite and > 0.
    fn rate_for_st(&self, delta_now: f64, command: f64, dt: f64) -> PyResult<f64> {
        let delta_now = finite(delta_now, "delta_now")?;
        let command = finite(command, "command")?;
        let dt = positive(dt, "dt")?;
        Ok(self.inner.rate_for_st(delta_now, command, dt))
    }

    fn __repr__(&self) -> String {
        format!(
            "SteeringActuator(angle={:?}, config={})",
            self.inner.angle(),
            self.config().__repr__()
        )
    }
}

/// Longitudinal limits (vehicle_models::actuators::SpeedLimits): speed
/// range `[v_min, v_max]` (m/s, finite, v_min < v_max; a negative v_min
/// allows reversing) and acceleration range `[-decel_max, accel_max]`
/// (m/s^2, both finite and > 0).
///
/// Defaults are the f1tenth limits (v in [-5, 20] m/s, +-9.51 m/s^2);
/// `SpeedLimits.from_params(params)` takes v_min, v_max and accel_max (for
/// both acceleration and deceleration, as in CommonRoad) of a vehicle.
/// Fields are read/write attributes; `validate()` checks them, and every
/// clamp method raises LanempcError for an invalid configuration.
#[pyclass(
    module = "lanempc._lanempc",
    name = "SpeedLimits",
    get_all,
    set_all,
    from_py_object
)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PySpeedLimits {
    /// Minimum speed, m/s (finite; negative allows reversing).
    pub v_min: f64,
    /// Maximum speed, m/s (finite, > v_min).
    pub v_max: f64,
    /// Maximum acceleration, m/s^2 (finite, > 0).
    pub accel_max: f64,
    /// Maximum deceleration magnitude, m/s^2 (finite, > 0).
    pub decel_max: f64,
}

impl From<SpeedLimits> for PySpeedLimits {
    fn from(l: SpeedLimits) -> Self {
        Self {
            v_min: l.v_min,
            v_max: l.v_max,
            accel_max: l.accel_max,
            decel_max: l.decel_max,
        }
    }
}

impl PySpeedLimits {
    /// The Rust limits, validated; LanempcError naming the first bad field.
    pub(crate) fn inner(&self) -> PyResult<SpeedLimits> {
        let l = SpeedLimits {
            v_min: self.v_min,
            v_max: self.v_max,
            accel_max: self.accel_max,
            decel_max: self.decel_max,
        };
        l.validate().map_err(verr)?;
        Ok(l)
    }
}

#[pymethods]
impl PySpeedLimits {
    #[new]
    #[pyo3(signature = (*, v_min=-5.0, v_max=20.0, accel_max=9.51, decel_max=9.51))]
    fn new(v_min: f64, v_max: f64, accel_max: f64, decel_max: f64) -> Self {
        Self {
            v_min,
            v_max,
            accel_max,
            decel_max,
        }
    }

    /// Limits of a vehicle: v_min, v_max (m/s); accel_max (m/s^2) for both
    /// accel_max and decel_max.
    #[staticmethod]
    fn from_params(params: PyVehicleParams) -> Self {
        SpeedLimits::from_params(&params.inner()).into()
    }

    /// Checks the ranges documented on the fields; raises LanempcError
    /// naming the first offending field.
    fn validate(&self) -> PyResult<()> {
        self.inner().map(|_| ())
    }

    /// Speed `v` (m/s, finite) clipped to [v_min, v_max], m/s.
    fn clamp_speed(&self, v: f64) -> PyResult<f64> {
        let l = self.inner()?;
        Ok(l.clamp_speed(finite(v, "v")?))
    }

    /// Acceleration `a` (m/s^2, finite) clipped to [-decel_max, accel_max], m/s^2.
    fn clamp_accel(&self, a: f64) -> PyResult<f64> {
        let l = self.inner()?;
        Ok(l.clamp_accel(finite(a, "a")?))
    }

    /// Acceleration `a` (m/s^2) clipped as `clamp_accel` and further so that
    /// `v + a dt` stays in [v_min, v_max] (for a speed `v` (m/s) inside the
    /// range; `dt` in s, finite and > 0). The result is always in
    /// [-decel_max, accel_max]. LanempcError for non-finite v or a, or bad dt.
    fn clamp_accel_at(&self, v: f64, a: f64, dt: f64) -> PyResult<f64> {
        let l = self.inner()?;
        let v = finite(v, "v")?;
        let a = finite(a, "a")?;
        let dt = positive(dt, "dt")?;
        Ok(l.clamp_accel_at(v, a, dt))
    }

    fn __repr__(&self) -> String {
        format!(
            "SpeedLimits(v_min={:?}, v_max={:?}, accel_max={:?}, decel_max={:?})",
            self.v_min, self.v_max, self.accel_max, self.decel_max
        )
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PySpeedLimits>()
            .map(|o| *o.borrow() == *self)
            .unwrap_or(false)
    }
}

/// Adds this area's classes and functions to the flat `_lanempc` module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyVehicleParams>()?;
    m.add_class::<PyVehicleState>()?;
    m.add_class::<PyFrenetPose>()?;
    m.add_class::<PyPathPoint>()?;
    m.add_class::<PyPath>()?;
    m.add_class::<PySingleTrack>()?;
    m.add_class::<PyKinematicBicycle>()?;
    m.add_class::<PyKinematicBicycleCog>()?;
    m.add_class::<PyLinearBicycle>()?;
    m.add_class::<PyLateralErrorModel>()?;
    m.add_class::<PyAckermann>()?;
    m.add_class::<PySteeringConfig>()?;
    m.add_class::<PySteeringActuator>()?;
    m.add_class::<PySpeedLimits>()?;
    m.add_function(wrap_pyfunction!(wrap_angle, m)?)?;
    Ok(())
}
