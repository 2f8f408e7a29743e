//! Bindings of the `testbed` crate (re-exported by `lanempc.testbed`):
//! scenarios, the closed-loop settings, single runs, comparisons, speed
//! sweeps and the seed experiment.
//!
//! Results are dicts: one numpy `float64` array per numeric time-series
//! column, keyed by the CSV column names of `testbed::report::CSV_COLUMNS`
//! (`lane` and `solve_status` are lists of strings), plus `"summary"`: the
//! JSON summary the `testbed` command prints for the same run, produced by
//! the same serialisation (`testbed::report::to_json`) and parsed with
//! `json.loads`, so the schema is identical. World frame x/y in m, yaw
//! counter-clockwise in rad, errors left-positive.

use std::path::PathBuf;

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};

use testbed::controllers::{self, ControllerKind};
use testbed::experiment::{self, SeedOptions};
use testbed::metrics::Summary;
use testbed::perception::{CameraConfig, PerceptionConfig, TruthConfig};
use testbed::record::{Run, TimeSeries};
use testbed::report::{self, CSV_COLUMNS};
use testbed::scenario::{BuiltinSpec, Scale, Scenario as TbScenario, ScenarioFile};
use testbed::sim::{self, SimConfig as TbSimConfig, SpeedSource};
use testbed::TestbedError;

use crate::errors::{detach, guard, input_err, solver_err, Fail};

/// A testbed error as a [`Fail`]: configuration, names, parsing and files
/// are bad input; anything that happens while simulating is a solver failure.
pub(crate) fn fail(e: TestbedError) -> Fail {
    match e {
        TestbedError::InvalidConfig(_)
        | TestbedError::Unknown { .. }
        | TestbedError::Parse { .. }
        | TestbedError::Io { .. }
        | TestbedError::TooFewSamples { .. } => Fail::Input(e.to_string()),
        other => Fail::Solver(other.to_string()),
    }
}

/// A testbed error raised before any simulation ran: always bad input.
pub(crate) fn input_fail(e: TestbedError) -> Fail {
    Fail::Input(e.to_string())
}

pub(crate) fn parse_scale(s: &str) -> Result<Scale, Fail> {
    match s.trim().to_ascii_lowercase().as_str() {
        "tenth" => Ok(Scale::Tenth),
        "full" => Ok(Scale::Full),
        _ => Err(Fail::Input(format!(
            "unknown scale {s:?} (known: tenth, full)"
        ))),
    }
}

fn scale_name(s: Scale) -> &'static str {
    match s {
        Scale::Tenth => "tenth",
        Scale::Full => "full",
    }
}

pub(crate) fn parse_controller(s: &str) -> Result<ControllerKind, Fail> {
    ControllerKind::parse(s).map_err(input_fail)
}

/// `json.loads(text)`.
pub(crate) fn json_loads<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

fn points_array<'py>(py: Python<'py>, pts: &[[f64; 2]]) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<f64> = pts.iter().flatten().copied().collect();
    let a = Array2::from_shape_vec((pts.len(), 2), flat).map_err(input_err)?;
    Ok(a.into_pyarray(py).into_any())
}

// ---------------------------------------------------------------------------
// Scenario
// ---------------------------------------------------------------------------

/// A closed-loop scenario: a road (centre line, lane width), a speed
/// profile, a duration and the car's initial state.
///
/// World frame: x east, y north, m; yaw counter-clockwise from +x, rad; arc
/// length ``s`` along the centre line, m; lateral offsets and heading errors
/// positive to the LEFT. Build one with :meth:`Scenario.builtin`,
/// :meth:`Scenario.load`, :meth:`Scenario.from_toml` or
/// :meth:`Scenario.from_json` (the scenario-file schema of
/// ``testbed::scenario``). Immutable.
#[pyclass(module = "lanempc._lanempc", name = "Scenario", frozen)]
#[derive(Clone)]
pub struct PyScenario {
    inner: TbScenario,
    /// The scenario file it was built from, where there is one.
    file: Option<ScenarioFile>,
}

impl PyScenario {
    fn checked(sc: TbScenario) -> Result<Self, Fail> {
        sc.validate().map_err(input_fail)?;
        Ok(Self {
            inner: sc,
            file: None,
        })
    }

    /// A scenario built from `file` at 1:10 unless the file names a scale.
    pub(crate) fn from_file(file: ScenarioFile) -> Result<Self, Fail> {
        let sc = file.build(Scale::Tenth).map_err(input_fail)?;
        Ok(Self {
            file: Some(file),
            ..Self::checked(sc)?
        })
    }
}

#[pymethods]
impl PyScenario {
    /// The built-in scenario ``name`` (see :func:`scenarios`; case and
    /// ``_``/``-`` do not matter) for the 1:10 car (``scale="tenth"``: 0.8 m
    /// lane, 1.5 m/s) or a full-size car (``scale="full"``: 3.6 m lane, 15 m/s).
    /// Raises ``LanempcError`` naming the valid names for an unknown one.
    #[staticmethod]
    #[pyo3(signature = (name, scale = "tenth"))]
    fn builtin(name: &str, scale: &str) -> PyResult<Self> {
        let scale = parse_scale(scale)?;
        guard(|| {
            let sc = TbScenario::builtin(name, scale).map_err(input_fail)?;
            let file = ScenarioFile::Builtin(BuiltinSpec {
                name: sc.name.clone(),
                scale: Some(scale),
                label: None,
                speed: None,
                duration_s: None,
                initial: None,
                vehicle: None,
                appearance: None,
            });
            Ok(Self {
                file: Some(file),
                ..Self::checked(sc)?
            })
        })
    }

    /// Loads a scenario file: TOML for ``.toml``, JSON for ``.json`` (schema
    /// in the ``testbed::scenario`` docs); a missing ``scale`` means ``"tenth"``.
    /// Raises ``LanempcError`` for an unreadable file, a syntax error or a
    /// value out of range.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        guard(|| {
            Ok(Self::from_file(
                ScenarioFile::load(&path).map_err(input_fail)?,
            )?)
        })
    }

    /// Parses a scenario file's TOML text (same schema as :meth:`load`).
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Self> {
        guard(|| {
            Ok(Self::from_file(
                ScenarioFile::from_toml_str(text).map_err(input_fail)?,
            )?)
        })
    }

    /// Parses a scenario file's JSON text (same schema as :meth:`load`).
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        guard(|| {
            Ok(Self::from_file(
                ScenarioFile::from_json_str(text).map_err(input_fail)?,
            )?)
        })
    }

    /// The scenario as scenario-file TOML (what :meth:`from_toml` and
    /// ``testbed run --scenario FILE.toml`` read back into the same
    /// scenario): the file it was loaded or generated from, or ``kind =
    /// "builtin"`` for a built-in. Raises ``LanempcError`` for a scenario
    /// with no file form.
    fn to_toml(&self) -> PyResult<String> {
        match &self.file {
            Some(f) => Ok(f.to_toml_string().map_err(input_fail)?),
            None => Err(input_err("this scenario has no scenario-file form")),
        }
    }

    /// Short name (``"straight"``, ``"lane-change"``, ...), used in reports.
    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }

    /// One-line description with the geometry in metres.
    #[getter]
    fn description(&self) -> &str {
        &self.inner.description
    }

    /// Which car the scenario is sized for: ``"tenth"`` (1:10 f1tenth car) or
    /// ``"full"`` (Ford Escort).
    #[getter]
    fn scale(&self) -> &'static str {
        scale_name(self.inner.scale)
    }

    /// ``True`` for a closed track.
    #[getter]
    fn closed(&self) -> bool {
        self.inner.closed
    }

    /// Length of the centre line, m (one lap on a closed track).
    #[getter]
    fn length(&self) -> f64 {
        self.inner.centerline_length()
    }

    /// Nominal (largest) speed of the scenario's speed profile, m/s.
    #[getter]
    fn speed(&self) -> f64 {
        self.inner.speed.nominal()
    }

    /// Lane width (distance between the line centres), m.
    #[getter]
    fn lane_width(&self) -> f64 {
        self.inner.road.lane_width
    }

    /// Simulated duration, s (open roads also stop near the end of the road).
    #[getter]
    fn duration_s(&self) -> f64 {
        self.inner.duration_s
    }

    /// Initial state relative to the centre line: ``{"s": m, "e_y": m (left
    /// positive), "e_psi": rad (car yaw minus path heading), "v": m/s or None
    /// (the profile's speed)}``.
    #[getter]
    fn initial<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let i = &self.inner.initial;
        let d = PyDict::new(py);
        d.set_item("s", i.s)?;
        d.set_item("e_y", i.e_y)?;
        d.set_item("e_psi", i.e_psi)?;
        d.set_item("v", i.v)?;
        Ok(d)
    }

    /// Target speed at arc length ``s`` (m) along the centre line, m/s.
    fn speed_at(&self, s: f64) -> PyResult<f64> {
        if !s.is_finite() {
            return Err(input_err(format!("s must be finite, got {s}")));
        }
        Ok(self.inner.speed.at(s))
    }

    /// The centre line as a dense polyline, ``(N, 2)`` float64 array of world
    /// ``[x, y]`` in m (vertex spacing at most a quarter of the lane width).
    #[getter]
    fn centerline<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        points_array(py, &self.inner.centerline)
    }

    /// The reference path sampled every ``ds`` metres of arc length (default:
    /// a tenth of the lane width): a dict of float64 arrays ``s`` (m), ``x``,
    /// ``y`` (world, m), ``heading`` (rad, counter-clockwise from +x) and
    /// ``curvature`` (1/m, positive turning left).
    #[pyo3(signature = (ds = None))]
    fn reference<'py>(&self, py: Python<'py>, ds: Option<f64>) -> PyResult<Bound<'py, PyDict>> {
        let ds = ds.unwrap_or(self.inner.road.lane_width / 10.0);
        if !(ds.is_finite() && ds > 0.0) {
            return Err(input_err(format!("ds must be finite and > 0 m, got {ds}")));
        }
        let sc = self.inner.clone();
        let cols = detach(py, move || {
            let path = sc.path().map_err(input_fail)?;
            let len = path.length();
            let n = (len / ds).floor();
            if !(n.is_finite() && n < 1_000_000.0) {
                return Err(Fail::Input(format!(
                    "ds = {ds} m gives too many samples over {len} m"
                )));
            }
            let n = n as usize + 1;
            let mut cols = [(); 5].map(|_| Vec::with_capacity(n));
            for k in 0..n {
                let p = path.sample((k as f64 * ds).min(len));
                for (c, v) in cols.iter_mut().zip([p.s, p.x, p.y, p.heading, p.curvature]) {
                    c.push(v);
                }
            }
            Ok(cols)
        })?;
        let d = PyDict::new(py);
        for (name, c) in ["s", "x", "y", "heading", "curvature"].iter().zip(cols) {
            d.set_item(*name, c.into_pyarray(py))?;
        }
        Ok(d)
    }

    /// Checks the geometry, speeds, duration and initial state (always valid
    /// for a constructed scenario; kept for symmetry with the configs).
    fn validate(&self) -> PyResult<()> {
        Ok(self.inner.validate().map_err(input_fail)?)
    }

    /// Pickle support (``pickle``, ``multiprocessing``, Ray): the scenario's
    /// exact state as JSON (every field, f64 written shortest-round-trip, so
    /// the copy is bit-identical).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let text = serde_json::to_string(&slf.get().inner).map_err(solver_err)?;
        Ok((slf.get_type().getattr("_from_state")?, (text,)))
    }

    /// The inverse of :meth:`__reduce__` (private).
    #[staticmethod]
    fn _from_state(text: &str) -> PyResult<Self> {
        guard(|| {
            let sc: TbScenario = serde_json::from_str(text)
                .map_err(|e| input_err(format!("not a pickled Scenario: {e}")))?;
            Ok(Self::checked(sc)?)
        })
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PyScenario>()
            .is_ok_and(|o| o.get().inner == self.inner)
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario(name={:?}, scale={:?}, length={:.3}, speed={}, lane_width={}, duration_s={:.3}, closed={})",
            self.inner.name,
            scale_name(self.inner.scale),
            self.inner.centerline_length(),
            self.inner.speed.nominal(),
            self.inner.road.lane_width,
            self.inner.duration_s,
            if self.inner.closed { "True" } else { "False" },
        )
    }
}

/// A scenario argument: a [`PyScenario`], or a built-in name / file path
/// resolved at 1:10 scale.
fn scenario_arg(obj: &Bound<'_, PyAny>) -> PyResult<TbScenario> {
    if let Ok(s) = obj.cast::<PyScenario>() {
        return Ok(s.get().inner.clone());
    }
    if let Ok(name) = obj.cast::<PyString>() {
        let name: String = name.extract()?;
        return guard(|| {
            let sc = TbScenario::resolve(&name, Scale::Tenth).map_err(input_fail)?;
            sc.validate().map_err(input_fail)?;
            Ok(sc)
        });
    }
    Err(input_err(format!(
        "scenario must be a Scenario or a built-in name ({}) or a .toml/.json path, got {}",
        TbScenario::BUILTIN.join(", "),
        obj.get_type().name()?
    )))
}

/// A controllers argument: one name or a sequence of names, non-empty, no duplicates.
pub(crate) fn controllers_arg(obj: &Bound<'_, PyAny>) -> PyResult<Vec<ControllerKind>> {
    let names: Vec<String> = if let Ok(s) = obj.cast::<PyString>() {
        vec![s.extract::<String>()?]
    } else {
        obj.extract().map_err(|_| {
            input_err("controllers must be a controller name or a sequence of names")
        })?
    };
    if names.is_empty() {
        return Err(input_err("controllers must name at least one controller"));
    }
    let kinds = names
        .iter()
        .map(|n| parse_controller(n))
        .collect::<Result<Vec<_>, _>>()?;
    experiment::check_controllers(&kinds).map_err(input_fail)?;
    Ok(kinds)
}

// ---------------------------------------------------------------------------
// SimConfig
// ---------------------------------------------------------------------------

/// Closed-loop settings (``testbed::sim::SimConfig``), with the perception's
/// knobs flattened in. Keyword arguments default to the Rust defaults: the
/// camera in the loop at 30 Hz, a 180 Hz plant, seed 0, the scenario's own
/// speed and duration, a 0.08 s steering-servo lag behind a 0.02 s delay.
///
/// ``perception="truth"`` hands the controller the exact centre line and the
/// plant's state (optionally late by ``latency_s`` and with Gaussian noise
/// ``noise_e_y_std_m`` / ``noise_e_psi_std_rad``); ``"camera"`` renders
/// every frame with the synthetic camera and runs the lane pipeline
/// (``camera_rate_hz``, ``latency_s``, ``drop_probability``,
/// ``sensor_noise_std``, ``reference_range_m``, ``reference_points``).
/// Values are checked by the constructor, :meth:`validate` and every run
/// (``LanempcError`` naming the field).
#[pyclass(module = "lanempc._lanempc", name = "SimConfig", from_py_object)]
#[derive(Clone, Debug)]
pub struct PySimConfig {
    /// What the controller sees: ``"truth"`` or ``"camera"``.
    #[pyo3(get, set)]
    perception: String,
    /// Controller rate, Hz (> 0).
    #[pyo3(get, set)]
    control_rate_hz: f64,
    /// Plant integration rate, Hz (>= 100 and >= the control rate).
    #[pyo3(get, set)]
    plant_rate_hz: f64,
    /// Seed of every random draw (noise, frame drops, sensor noise).
    #[pyo3(get, set)]
    seed: u64,
    /// Constant speed overriding the scenario's profile, m/s (> 0), or None.
    #[pyo3(get, set)]
    speed: Option<f64>,
    /// Duration overriding the scenario's, s (> 0), or None.
    #[pyo3(get, set)]
    duration_s: Option<f64>,
    /// Longitudinal P gain, 1/s (> 0).
    #[pyo3(get, set)]
    speed_kp: f64,
    /// Acceleration clamp, m/s^2 (> 0).
    #[pyo3(get, set)]
    accel_limit: f64,
    /// Source of the speed target: ``"scenario"`` (the same for every
    /// controller) or ``"controller"`` (the controller's speed command where
    /// it gives one).
    #[pyo3(get, set)]
    speed_source: String,
    /// Open roads end this many lane widths before the centre line's end (>= 0).
    #[pyo3(get, set)]
    end_margin_lane_widths: f64,
    /// Time constant of the steering servo's first-order lag, s (in [0, 1]).
    #[pyo3(get, set)]
    steer_time_constant_s: f64,
    /// Pure delay of the steering command, s (in [0, 1]; rounded to plant steps).
    #[pyo3(get, set)]
    steer_delay_s: f64,
    /// Perception latency, s (>= 0): the age of the state the controller sees
    /// (truth) or the time from exposure to detection (camera).
    #[pyo3(get, set)]
    latency_s: f64,
    /// Truth: standard deviation of Gaussian noise on the lateral offset, m (>= 0).
    #[pyo3(get, set)]
    noise_e_y_std_m: f64,
    /// Truth: standard deviation of Gaussian noise on the heading, rad (>= 0).
    #[pyo3(get, set)]
    noise_e_psi_std_rad: f64,
    /// Camera: frame rate, Hz (> 0; frames are taken at control periods).
    #[pyo3(get, set)]
    camera_rate_hz: f64,
    /// Camera: probability that a frame is lost before detection, in [0, 1).
    #[pyo3(get, set)]
    drop_probability: f64,
    /// Camera: standard deviation of the renderer's sensor noise, grey levels (>= 0).
    #[pyo3(get, set)]
    sensor_noise_std: f64,
    /// Camera: range of the detected centre line handed to the controller,
    /// ``(from, to)`` metres ahead of the rear axle, or None for
    /// ``(-0.5, 6) x lane width``.
    #[pyo3(get, set)]
    reference_range_m: Option<(f64, f64)>,
    /// Camera: number of reference points sampled over the range (>= 4).
    #[pyo3(get, set)]
    reference_points: usize,
    /// Injected faults, as the CLI's ``--fault`` specs (times in s):
    /// ``freeze:START:DURATION``, ``blackout:START:DURATION``,
    /// ``drop-burst:START:PERIOD:FRAMES``, ``latency:START:DURATION:EXTRA``,
    /// ``servo-stuck:START``, ``servo-left:START``, ``servo-right:START``.
    /// Camera faults need ``perception="camera"``.
    #[pyo3(get, set)]
    faults: Vec<String>,
    /// Whether the supervisor stops the car along the last trusted path
    /// when the lane is lost or the servo fails (``testbed::faults``).
    #[pyo3(get, set)]
    safe_stop: bool,
    /// Safe stop: no usable lane detection for this long triggers it, s (> 0).
    #[pyo3(get, set)]
    safe_stop_timeout_s: f64,
    /// Safe stop: a lane the tracker only predicts from odometry is trusted
    /// for this long after the last measured one, s (> 0).
    #[pyo3(get, set)]
    safe_stop_predicted_timeout_s: f64,
    /// Camera: noise of the odometry handed to the lane tracker, ``(speed
    /// fraction, yaw rate rad/s)`` standard deviations per frame interval (>= 0).
    #[pyo3(get, set)]
    odometry_noise: (f64, f64),
    /// Camera: the renderer of the frames, ``"reference"`` (the exact
    /// analytic renderer, the default and the one every published figure
    /// was made with) or ``"fast"`` (the world-raster renderer, about ten
    /// times faster; the same markings to within its raster's resolution).
    #[pyo3(get, set)]
    renderer: String,
    camera: Option<lanekit::camera::CameraModel>,
    mount: Option<lanekit::geometry::CameraMount>,
    pipeline: Option<lanekit::pipeline::PipelineConfig>,
    vehicle: Option<vehicle_models::VehicleParams>,
}

impl PySimConfig {
    /// The camera perception of these fields (an unknown renderer name is an error).
    fn camera_config(&self) -> Result<CameraConfig, Fail> {
        Ok(CameraConfig {
            rate_hz: self.camera_rate_hz,
            latency_s: self.latency_s,
            drop_probability: self.drop_probability,
            sensor_noise_std: self.sensor_noise_std,
            reference_range_m: self.reference_range_m,
            reference_points: self.reference_points,
            odometry_noise: self.odometry_noise,
            renderer: testbed::perception::Renderer::parse(&self.renderer).map_err(input_fail)?,
            camera: self.camera,
            mount: self.mount,
            pipeline: self.pipeline.clone(),
            ..CameraConfig::default()
        })
    }

    /// The Rust config; `LanempcError` text for an unknown name or a value out of range.
    pub(crate) fn to_rust(&self) -> Result<TbSimConfig, Fail> {
        let perception = match self.perception.trim().to_ascii_lowercase().as_str() {
            "truth" => PerceptionConfig::Truth(TruthConfig {
                noise_e_y_std_m: self.noise_e_y_std_m,
                noise_e_psi_std_rad: self.noise_e_psi_std_rad,
                latency_s: self.latency_s,
            }),
            "camera" => PerceptionConfig::Camera(self.camera_config()?),
            _ => {
                return Err(Fail::Input(format!(
                    "unknown perception {:?} (known: truth, camera)",
                    self.perception
                )))
            }
        };
        let speed_source = match self.speed_source.trim().to_ascii_lowercase().as_str() {
            "scenario" => SpeedSource::Scenario,
            "controller" => SpeedSource::Controller,
            _ => {
                return Err(Fail::Input(format!(
                    "unknown speed_source {:?} (known: scenario, controller)",
                    self.speed_source
                )))
            }
        };
        // Checks the truth knobs too when the camera is selected (and vice
        // versa), so a bad value never hides until the perception changes.
        let nonneg = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(Fail::Input(format!(
                    "invalid configuration: {name} must be finite and ≥ 0, got {v}"
                )))
            }
        };
        nonneg("noise_e_y_std_m", self.noise_e_y_std_m)?;
        nonneg("noise_e_psi_std_rad", self.noise_e_psi_std_rad)?;
        nonneg("latency_s", self.latency_s)?;
        nonneg("sensor_noise_std", self.sensor_noise_std)?;
        let cfg = TbSimConfig {
            perception,
            control_rate_hz: self.control_rate_hz,
            plant_rate_hz: self.plant_rate_hz,
            seed: self.seed,
            speed: self.speed,
            duration_s: self.duration_s,
            speed_kp: self.speed_kp,
            accel_limit: self.accel_limit,
            speed_source,
            end_margin_lane_widths: self.end_margin_lane_widths,
            steer_time_constant_s: self.steer_time_constant_s,
            steer_delay_s: self.steer_delay_s,
            vehicle: self.vehicle,
            faults: testbed::faults::FaultConfig::from_specs(&self.faults).map_err(input_fail)?,
            safe_stop: testbed::faults::SafeStopConfig {
                enabled: self.safe_stop,
                lost_timeout_s: self.safe_stop_timeout_s,
                predicted_timeout_s: self.safe_stop_predicted_timeout_s,
                ..Default::default()
            },
        };
        cfg.validate().map_err(input_fail)?;
        if let PerceptionConfig::Truth(_) = cfg.perception {
            // The camera knobs are checked as if the camera were selected.
            let cam = TbSimConfig {
                perception: PerceptionConfig::Camera(CameraConfig {
                    latency_s: 0.0,
                    ..self.camera_config()?
                }),
                ..cfg.clone()
            };
            cam.validate().map_err(input_fail)?;
        }
        Ok(cfg)
    }
}

/// `Some(v)` as `repr(v)`, `None` as `None`.
fn opt_repr(v: Option<f64>) -> String {
    v.map_or("None".into(), |v| format!("{v:?}"))
}

#[pymethods]
impl PySimConfig {
    #[new]
    #[pyo3(signature = (
        *,
        perception = "camera",
        control_rate_hz = 30.0,
        plant_rate_hz = 180.0,
        seed = 0,
        speed = None,
        duration_s = None,
        speed_kp = 2.0,
        accel_limit = 3.0,
        speed_source = "scenario",
        end_margin_lane_widths = 6.0,
        steer_time_constant_s = 0.08,
        steer_delay_s = 0.02,
        latency_s = 0.0,
        noise_e_y_std_m = 0.0,
        noise_e_psi_std_rad = 0.0,
        camera_rate_hz = 30.0,
        drop_probability = 0.0,
        sensor_noise_std = 2.0,
        reference_range_m = None,
        reference_points = 48,
        faults = Vec::new(),
        safe_stop = true,
        safe_stop_timeout_s = 0.25,
        safe_stop_predicted_timeout_s = 0.75,
        odometry_noise = (0.01, 0.01),
        renderer = "reference",
        camera = None,
        mount = None,
        pipeline = None,
        vehicle = None
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        perception: &str,
        control_rate_hz: f64,
        plant_rate_hz: f64,
        seed: u64,
        speed: Option<f64>,
        duration_s: Option<f64>,
        speed_kp: f64,
        accel_limit: f64,
        speed_source: &str,
        end_margin_lane_widths: f64,
        steer_time_constant_s: f64,
        steer_delay_s: f64,
        latency_s: f64,
        noise_e_y_std_m: f64,
        noise_e_psi_std_rad: f64,
        camera_rate_hz: f64,
        drop_probability: f64,
        sensor_noise_std: f64,
        reference_range_m: Option<(f64, f64)>,
        reference_points: usize,
        faults: Vec<String>,
        safe_stop: bool,
        safe_stop_timeout_s: f64,
        safe_stop_predicted_timeout_s: f64,
        odometry_noise: (f64, f64),
        renderer: &str,
        camera: Option<PyRef<'_, crate::camera::PyCamera>>,
        mount: Option<PyRef<'_, crate::camera::PyCameraMount>>,
        pipeline: Option<crate::lane::PyPipelineConfig>,
        vehicle: Option<crate::vehicle::PyVehicleParams>,
    ) -> PyResult<Self> {
        let c = Self {
            perception: perception.to_string(),
            control_rate_hz,
            plant_rate_hz,
            seed,
            speed,
            duration_s,
            speed_kp,
            accel_limit,
            speed_source: speed_source.to_string(),
            end_margin_lane_widths,
            steer_time_constant_s,
            steer_delay_s,
            latency_s,
            noise_e_y_std_m,
            noise_e_psi_std_rad,
            camera_rate_hz,
            drop_probability,
            sensor_noise_std,
            reference_range_m,
            reference_points,
            faults,
            safe_stop,
            safe_stop_timeout_s,
            safe_stop_predicted_timeout_s,
            odometry_noise,
            renderer: renderer.to_string(),
            camera: camera.map(|c| c.inner),
            mount: mount.map(|m| m.inner),
            pipeline: pipeline.map(|p| p.inner),
            vehicle: vehicle.map(|v| v.inner()),
        };
        c.to_rust()?;
        Ok(c)
    }

    /// Camera: the camera model (intrinsics and distortion of the rendered
    /// frames) replacing the preset's, or None.
    #[getter]
    fn camera(&self) -> Option<crate::camera::PyCamera> {
        self.camera.map(|inner| crate::camera::PyCamera { inner })
    }
    #[setter]
    fn set_camera(&mut self, v: Option<PyRef<'_, crate::camera::PyCamera>>) {
        self.camera = v.map(|c| c.inner);
    }

    /// Camera: the camera's pose on the car (relative to the REAR AXLE: m,
    /// rad) replacing the preset's, or None.
    #[getter]
    fn mount(&self) -> Option<crate::camera::PyCameraMount> {
        self.mount
            .map(|inner| crate::camera::PyCameraMount { inner })
    }
    #[setter]
    fn set_mount(&mut self, v: Option<PyRef<'_, crate::camera::PyCameraMount>>) {
        self.mount = v.map(|m| m.inner);
    }

    /// Camera: the lane pipeline (a copy) replacing the preset that matches
    /// the default camera, or None. With a ``camera`` or ``mount`` that is
    /// not the preset's, give a pipeline whose bird's-eye geometry matches
    /// them (``PipelineConfig.set_birds_eye_mount``).
    #[getter]
    fn pipeline(&self) -> Option<crate::lane::PyPipelineConfig> {
        self.pipeline
            .clone()
            .map(|inner| crate::lane::PyPipelineConfig { inner })
    }
    #[setter]
    fn set_pipeline(&mut self, v: Option<crate::lane::PyPipelineConfig>) {
        self.pipeline = v.map(|p| p.inner);
    }

    /// The car (plant and every controller's model) replacing the
    /// scenario's, or None.
    #[getter]
    fn vehicle(&self) -> Option<crate::vehicle::PyVehicleParams> {
        self.vehicle.map(Into::into)
    }
    #[setter]
    fn set_vehicle(&mut self, v: Option<crate::vehicle::PyVehicleParams>) {
        self.vehicle = v.map(|p| p.inner());
    }

    /// Checks every field's range (``LanempcError`` naming the field).
    fn validate(&self) -> PyResult<()> {
        self.to_rust()?;
        Ok(())
    }

    /// A copy (configs are mutable; runs take a snapshot).
    fn copy(&self) -> Self {
        self.clone()
    }

    fn __copy__(&self) -> Self {
        self.clone()
    }

    /// Pickle support: the keyword arguments that rebuild this config.
    fn __getnewargs_ex__<'py>(&self, py: Python<'py>) -> PyResult<((), Bound<'py, PyDict>)> {
        let d = PyDict::new(py);
        macro_rules! fields {
            ($($f:ident),*) => { $(d.set_item(stringify!($f), &self.$f)?;)* };
        }
        fields!(
            perception,
            control_rate_hz,
            plant_rate_hz,
            seed,
            speed,
            duration_s,
            speed_kp,
            accel_limit,
            speed_source,
            end_margin_lane_widths,
            steer_time_constant_s,
            steer_delay_s,
            latency_s,
            noise_e_y_std_m,
            noise_e_psi_std_rad,
            camera_rate_hz,
            drop_probability,
            sensor_noise_std,
            reference_range_m,
            reference_points,
            faults,
            safe_stop,
            safe_stop_timeout_s,
            safe_stop_predicted_timeout_s,
            odometry_noise,
            renderer
        );
        if self.pipeline.is_some() {
            return Err(input_err(
                "a SimConfig with a pipeline cannot be pickled (Ray, multiprocessing): leave \
                 pipeline=None and set camera/mount; the preset pipeline follows them",
            ));
        }
        d.set_item("camera", self.camera())?;
        d.set_item("mount", self.mount())?;
        d.set_item("pipeline", self.pipeline())?;
        d.set_item("vehicle", self.vehicle())?;
        Ok(((), d))
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PySimConfig>()
            .is_ok_and(|o| o.borrow().__repr__() == self.__repr__())
    }

    fn __repr__(&self) -> String {
        format!(
            "SimConfig(perception={:?}, control_rate_hz={:?}, plant_rate_hz={:?}, seed={}, \
             speed={}, duration_s={}, speed_kp={:?}, accel_limit={:?}, speed_source={:?}, \
             end_margin_lane_widths={:?}, steer_time_constant_s={:?}, steer_delay_s={:?}, \
             latency_s={:?}, noise_e_y_std_m={:?}, noise_e_psi_std_rad={:?}, \
             camera_rate_hz={:?}, drop_probability={:?}, sensor_noise_std={:?}, \
             reference_range_m={}, reference_points={}, faults={:?}, safe_stop={}, \
             safe_stop_timeout_s={:?}, safe_stop_predicted_timeout_s={:?}, \
             odometry_noise={:?}, renderer={:?}, camera={}, mount={}, pipeline={}, vehicle={})",
            self.perception,
            self.control_rate_hz,
            self.plant_rate_hz,
            self.seed,
            opt_repr(self.speed),
            opt_repr(self.duration_s),
            self.speed_kp,
            self.accel_limit,
            self.speed_source,
            self.end_margin_lane_widths,
            self.steer_time_constant_s,
            self.steer_delay_s,
            self.latency_s,
            self.noise_e_y_std_m,
            self.noise_e_psi_std_rad,
            self.camera_rate_hz,
            self.drop_probability,
            self.sensor_noise_std,
            self.reference_range_m
                .map_or("None".into(), |(a, b)| format!("({a:?}, {b:?})")),
            self.reference_points,
            self.faults,
            if self.safe_stop { "True" } else { "False" },
            self.safe_stop_timeout_s,
            self.safe_stop_predicted_timeout_s,
            self.odometry_noise,
            self.renderer,
            self.camera.map_or("None".into(), |c| format!("{c:?}")),
            self.mount.map_or("None".into(), |m| format!("{m:?}")),
            self.pipeline
                .as_ref()
                .map_or("None".into(), |p| format!("{p:?}")),
            self.vehicle.map_or("None".into(), |v| format!("{v:?}")),
        )
    }
}

/// The Rust config of an optional `SimConfig` argument (None: the defaults).
fn config_arg(config: Option<&Bound<'_, PySimConfig>>) -> PyResult<TbSimConfig> {
    match config {
        Some(c) => Ok(c.borrow().to_rust()?),
        None => Ok(TbSimConfig::default()),
    }
}

// ---------------------------------------------------------------------------
// Runs
// ---------------------------------------------------------------------------

/// The numeric column `name` of the CSV header, if it is one.
fn column<'a>(ts: &'a TimeSeries, name: &str) -> Option<&'a [f64]> {
    Some(match name {
        "t" => &ts.t,
        "x" => &ts.x,
        "y" => &ts.y,
        "yaw" => &ts.yaw,
        "v" => &ts.v,
        "steer" => &ts.steer,
        "steer_cmd" => &ts.steer_cmd,
        "yaw_rate" => &ts.yaw_rate,
        "s" => &ts.s,
        "e_y" => &ts.e_y,
        "e_psi" => &ts.e_psi,
        "e_y_perceived" => &ts.e_y_perceived,
        "step_time_us" => &ts.step_time_us,
        "perception_time_us" => &ts.perception_time_us,
        _ => return None,
    })
}

/// One simulated run and the JSON text of its summary.
struct Done {
    run: Run,
    summary_json: String,
}

/// Refuses runs too large to preallocate or to finish
/// (`testbed::sim::SimConfig::validate_for`).
fn check_size(sc: &TbScenario, cfg: &TbSimConfig) -> Result<(), Fail> {
    cfg.validate_for(sc).map_err(input_fail)
}

/// Runs `kind` (tuned, or with `knobs`) on `sc` with `cfg`, without the GIL.
fn run_one(
    sc: &TbScenario,
    kind: ControllerKind,
    cfg: &TbSimConfig,
    knobs: Option<[f64; 2]>,
) -> Result<Done, Fail> {
    check_size(sc, cfg)?;
    let v_nom = cfg.nominal_speed(sc);
    let dt = 1.0 / cfg.control_rate_hz;
    let mut ctrl = controllers::build_for(
        kind,
        &cfg.vehicle_for(sc),
        v_nom,
        dt,
        knobs.unwrap_or(kind.tuned_knobs(sc.scale)),
        controllers::Servo::of(cfg),
    )
    .map_err(input_fail)?;
    let mut run = sim::run_with(sc, ctrl.as_mut(), cfg).map_err(fail)?;
    run.controller = kind.name().to_string();
    let summary = Summary::from_runs(
        std::slice::from_ref(&run),
        Some(experiment::noise_level(&cfg.perception)),
    )
    .map_err(fail)?;
    let summary_json = report::to_json(&summary).map_err(fail)?;
    Ok(Done { run, summary_json })
}

/// The result dict of one run.
fn run_dict<'py>(py: Python<'py>, run: &Run, summary_json: &str) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let ts = &run.series;
    for name in CSV_COLUMNS {
        if let Some(c) = column(ts, name) {
            d.set_item(name, PyArray1::from_slice(py, c))?;
        } else if name == "lane" {
            let v: Vec<&str> = ts.lane.iter().map(|l| l.as_str()).collect();
            d.set_item(name, PyList::new(py, v)?)?;
        } else if name == "solve_status" {
            d.set_item(name, PyList::new(py, &ts.solve_status)?)?;
        }
    }
    d.set_item("reference", points_array(py, &run.reference)?)?;
    let info = PyDict::new(py);
    info.set_item("scenario", &run.scenario)?;
    info.set_item("controller", &run.controller)?;
    info.set_item("perception", &run.perception)?;
    info.set_item("speed_mps", run.speed_mps)?;
    info.set_item("seed", run.seed)?;
    info.set_item("lane_width_m", run.lane_width_m)?;
    info.set_item("car_width_m", run.car_width_m)?;
    info.set_item("departure_threshold_m", run.departure_threshold_m)?;
    info.set_item("path_length_m", run.path_length_m)?;
    info.set_item("completed", run.completed)?;
    info.set_item("abort_reason", run.abort_reason.as_deref())?;
    d.set_item("info", info)?;
    d.set_item("summary", json_loads(py, summary_json)?)?;
    Ok(d)
}

/// Two positive finite knob factors.
fn knobs_arg(knobs: Option<Vec<f64>>) -> PyResult<Option<[f64; 2]>> {
    match knobs {
        None => Ok(None),
        Some(k) => match k.as_slice() {
            [a, b] if a.is_finite() && *a > 0.0 && b.is_finite() && *b > 0.0 => Ok(Some([*a, *b])),
            _ => Err(input_err(format!(
                "knobs must be two finite factors > 0, got {k:?}"
            ))),
        },
    }
}

/// Runs one controller on one scenario in closed loop (the GIL is released
/// while it runs).
///
/// ``scenario``: a :class:`Scenario` or a built-in name / scenario file path
/// (1:10 scale). ``controller``: ``"mpc"``, ``"pid"``, ``"stanley"``,
/// ``"pure-pursuit"`` or ``"lqr"``. ``config``: a :class:`SimConfig`
/// (default: ``SimConfig()``, the camera in the loop). ``knobs``: two tuning
/// factors replacing the controller's tuned ones (see :func:`knob_names`).
///
/// Returns a dict: one float64 array per numeric CSV column (``t`` s, ``x``,
/// ``y`` m (world, CoG), ``yaw`` rad, ``v`` m/s, ``steer``, ``steer_cmd``
/// rad, ``yaw_rate`` rad/s, ``s`` m, ``e_y`` m (left positive), ``e_psi``
/// rad, ``e_y_perceived`` m, ``step_time_us``, ``perception_time_us`` µs),
/// ``lane`` and ``solve_status`` (lists of str), ``reference`` (the true
/// centre line, (N, 2) m), ``info`` (what was run, ``completed``,
/// ``abort_reason``) and ``summary`` (the CLI's JSON summary of the run).
/// A run that stops early (the car left the road) is a result with
/// ``completed`` false; a simulation that fails raises ``SolverError``.
#[pyfunction]
#[pyo3(signature = (scenario, controller = "mpc", config = None, knobs = None))]
fn run<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    controller: &str,
    config: Option<&Bound<'py, PySimConfig>>,
    knobs: Option<Vec<f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let sc = scenario_arg(scenario)?;
    let kind = parse_controller(controller)?;
    let cfg = config_arg(config)?;
    let knobs = knobs_arg(knobs)?;
    let done = detach(py, move || run_one(&sc, kind, &cfg, knobs))?;
    guard(|| run_dict(py, &done.run, &done.summary_json))
}

/// A controller exactly as the testbed builds it for a run (the tuned
/// knobs, the gains scaled to the car's size, the MPC told about the servo),
/// from :func:`controller`. ``step(state, path, dt)`` returns ``(Command,
/// Diagnostics)`` like ``mpc.Mpc.step``: ``state`` at the car's CoG (world
/// x, y in m, yaw in rad; as every controller here), ``path`` the reference
/// in the world frame.
#[pyclass(module = "lanempc._lanempc", name = "Controller")]
pub struct PyTunedController {
    // A Mutex only to make the class Sync (pyo3 needs it); `&mut self`
    // reaches the controller through `get_mut`, without locking.
    inner: std::sync::Mutex<Box<dyn mpc_core::Controller + Send>>,
    kind: ControllerKind,
    knobs: [f64; 2],
}

#[pymethods]
impl PyTunedController {
    /// The controller's name (``"mpc"``, ``"pid"``, ``"stanley"``,
    /// ``"pure-pursuit"``, ``"lqr"``).
    #[getter]
    fn name(&self) -> &'static str {
        self.kind.name()
    }

    /// The two tuning knob factors it was built with (see :func:`knob_names`).
    #[getter]
    fn knobs(&self) -> (f64, f64) {
        (self.knobs[0], self.knobs[1])
    }

    /// One control step: ``state`` (CoG), ``path`` (world frame), ``dt``
    /// (s, > 0). The GIL is released during the step.
    fn step(
        &mut self,
        py: Python<'_>,
        state: crate::vehicle::PyVehicleState,
        path: PyRef<'_, crate::vehicle::PyPath>,
        dt: f64,
    ) -> PyResult<(crate::mpc::PyCommand, crate::mpc::PyDiagnostics)> {
        let ctrl = self
            .inner
            .get_mut()
            .map_err(|_| input_err("the controller was poisoned by an earlier panic"))?;
        crate::mpc::run_step(py, &mut **ctrl, &state, &path, dt)
    }

    /// Clears the internal state (integrators, plans, in-flight commands).
    fn reset(&mut self) {
        if let Ok(c) = self.inner.get_mut() {
            c.reset();
        }
    }

    fn __repr__(&self) -> String {
        format!(
            "Controller(name={:?}, knobs=({:?}, {:?}))",
            self.kind.name(),
            self.knobs[0],
            self.knobs[1]
        )
    }
}

/// The controller ``controller`` as :func:`run` builds it for ``scenario``
/// with ``config``: the scenario's car (or ``config.vehicle``), its nominal
/// speed, the control period ``1 / config.control_rate_hz``, the servo of
/// ``config`` and the tuned knobs (or ``knobs``). Drive it in your own loop
/// to compare with the testbed's.
#[pyfunction]
#[pyo3(signature = (controller, scenario, config = None, knobs = None))]
fn controller<'py>(
    controller: &str,
    scenario: &Bound<'py, PyAny>,
    config: Option<&Bound<'py, PySimConfig>>,
    knobs: Option<Vec<f64>>,
) -> PyResult<PyTunedController> {
    let sc = scenario_arg(scenario)?;
    let kind = parse_controller(controller)?;
    let cfg = config_arg(config)?;
    let knobs = knobs_arg(knobs)?.unwrap_or(kind.tuned_knobs(sc.scale));
    let inner = controllers::build_for(
        kind,
        &cfg.vehicle_for(&sc),
        cfg.nominal_speed(&sc),
        1.0 / cfg.control_rate_hz,
        knobs,
        controllers::Servo::of(&cfg),
    )
    .map_err(input_err)?;
    Ok(PyTunedController {
        inner: std::sync::Mutex::new(inner),
        kind,
        knobs,
    })
}

/// Runs several controllers on one scenario (in parallel, the GIL
/// released) and compares them, as ``testbed compare``.
///
/// Returns ``{"runs": {name: run dict (as :func:`run`)}, "summary": the
/// JSON summary ``testbed compare --json`` prints (one row per controller,
/// in order), "comparison": controllers[0] (candidate) against
/// controllers[1] (baseline) as in the seed experiment's
/// ``comparison.json`` (lateral RMSE reduction in %, smoothness ratios), or
/// None for a single controller}``.
#[pyfunction]
#[pyo3(signature = (scenario, controllers = None, config = None))]
fn compare<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    controllers: Option<&Bound<'py, PyAny>>,
    config: Option<&Bound<'py, PySimConfig>>,
) -> PyResult<Bound<'py, PyDict>> {
    let sc = scenario_arg(scenario)?;
    let kinds = match controllers {
        Some(c) => controllers_arg(c)?,
        None => vec![ControllerKind::Mpc, ControllerKind::Pid],
    };
    let cfg = config_arg(config)?;
    let (runs, summary_json, per_run, comparison_json) = detach(py, move || {
        check_size(&sc, &cfg)?;
        let (runs, summary) = experiment::compare(&sc, &kinds, &cfg).map_err(fail)?;
        let noise = Some(experiment::noise_level(&cfg.perception));
        let per_run = runs
            .iter()
            .map(|r| {
                Summary::from_runs(std::slice::from_ref(r), noise).and_then(|s| report::to_json(&s))
            })
            .collect::<Result<Vec<_>, _>>()
            .map_err(fail)?;
        let comparison = match summary.controllers.as_slice() {
            [c, b, ..] => {
                Some(report::to_json(&report::comparison(&summary.scenario, c, b)).map_err(fail)?)
            }
            _ => None,
        };
        let summary_json = report::to_json(&summary).map_err(fail)?;
        Ok((runs, summary_json, per_run, comparison))
    })?;
    guard(|| {
        let d = PyDict::new(py);
        let rd = PyDict::new(py);
        for (r, sj) in runs.iter().zip(&per_run) {
            rd.set_item(&r.controller, run_dict(py, r, sj)?)?;
        }
        d.set_item("runs", rd)?;
        d.set_item("summary", json_loads(py, &summary_json)?)?;
        match comparison_json {
            Some(c) => d.set_item("comparison", json_loads(py, &c)?)?,
            None => d.set_item("comparison", py.None())?,
        }
        Ok(d)
    })
}

/// Sweeps constant speeds (m/s, each finite and > 0) × controllers on one
/// scenario, one run at a time with the GIL released during each run;
/// ``progress(done, total)`` (if given) is called from Python after every
/// run (``total`` = len(speeds) × len(controllers)); an exception it raises
/// (or Ctrl-C) stops the sweep.
///
/// Returns ``{"speeds": float64 array (m/s), "controllers": [names],
/// "summaries": one summary per speed (the schema of ``testbed sweep
/// --json``), "rmse_lateral_m": {name: float64 array over speeds (m)},
/// "rms_yaw_accel_radps2": {name: array (rad/s^2)}, "completed": {name:
/// list of bool}}``.
#[pyfunction]
#[pyo3(signature = (scenario, speeds, controllers = None, config = None, progress = None))]
fn sweep<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    speeds: &Bound<'py, PyAny>,
    controllers: Option<&Bound<'py, PyAny>>,
    config: Option<&Bound<'py, PySimConfig>>,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let sc = scenario_arg(scenario)?;
    let speeds: Vec<f64> = speeds
        .extract()
        .map_err(|_| input_err("speeds must be a sequence of numbers (m/s)"))?;
    if speeds.is_empty() {
        return Err(input_err("speeds must hold at least one speed"));
    }
    if let Some(v) = speeds.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
        return Err(input_err(format!(
            "speeds must be finite and > 0 m/s, got {v}"
        )));
    }
    let kinds = match controllers {
        Some(c) => controllers_arg(c)?,
        None => vec![ControllerKind::Mpc, ControllerKind::Pid],
    };
    if let Some(p) = progress {
        if !p.is_callable() {
            return Err(input_err(
                "progress must be a callable progress(done, total) or None",
            ));
        }
    }
    let base = config_arg(config)?;
    // Validate every cell before the first run.
    let cells = speeds
        .iter()
        .map(|v| {
            let c = TbSimConfig {
                speed: Some(*v),
                ..base.clone()
            };
            c.validate().map_err(input_err)?;
            Ok(c)
        })
        .collect::<PyResult<Vec<_>>>()?;
    let total = cells.len() * kinds.len();
    let mut done = 0usize;
    let mut summaries = Vec::with_capacity(cells.len());
    for cfg in &cells {
        let mut runs = Vec::with_capacity(kinds.len());
        for &k in &kinds {
            let (sc_k, cfg_k) = (sc.clone(), cfg.clone());
            let r = detach(py, move || run_one(&sc_k, k, &cfg_k, None))?;
            runs.push(r.run);
            done += 1;
            if let Some(p) = progress {
                p.call1((done, total))?;
            }
            py.check_signals()?;
        }
        summaries.push(
            Summary::from_runs(&runs, Some(experiment::noise_level(&cfg.perception)))
                .map_err(solver_err)?,
        );
    }
    let text = report::to_json(&summaries).map_err(solver_err)?;
    guard(|| {
        let d = PyDict::new(py);
        d.set_item("speeds", PyArray1::from_slice(py, &speeds))?;
        let names: Vec<&str> = kinds.iter().map(|k| k.name()).collect();
        d.set_item("controllers", PyList::new(py, &names)?)?;
        d.set_item("summaries", json_loads(py, &text)?)?;
        let rmse = PyDict::new(py);
        let accel = PyDict::new(py);
        let completed = PyDict::new(py);
        for (i, name) in names.iter().enumerate() {
            let row = |f: fn(&testbed::metrics::ControllerSummary) -> f64| -> Vec<f64> {
                summaries
                    .iter()
                    .map(|s| s.controllers.get(i).map_or(f64::NAN, f))
                    .collect()
            };
            rmse.set_item(*name, row(|c| c.rmse_lateral_m).into_pyarray(py))?;
            accel.set_item(*name, row(|c| c.rms_yaw_accel_radps2).into_pyarray(py))?;
            let comp: Vec<bool> = summaries
                .iter()
                .map(|s| s.controllers.get(i).is_some_and(|c| c.completed))
                .collect();
            completed.set_item(*name, PyList::new(py, comp)?)?;
        }
        d.set_item("rmse_lateral_m", rmse)?;
        d.set_item("rms_yaw_accel_radps2", accel)?;
        d.set_item("completed", completed)?;
        Ok(d)
    })
}

/// The seed experiment (``testbed`` with no subcommand): MPC against PID on
/// every scenario (built-in names or files, at ``scale``), writing
/// ``summary.json``, ``comparison.json``, ``report.md`` and, with
/// ``write_series``, one CSV per run and four PNG figures per scenario into
/// ``out_dir`` (created). ``config`` default: ``SimConfig()`` (camera in the
/// loop). GIL released; runs go in parallel.
///
/// Returns ``{"summaries": [summary], "comparisons": [MPC vs PID per
/// scenario, then pooled ("all") when there are several], "files": [paths
/// written], "text": the markdown report}``.
#[pyfunction]
#[pyo3(signature = (out_dir, scenarios = None, scale = "tenth", config = None, write_series = true))]
fn seed_experiment<'py>(
    py: Python<'py>,
    out_dir: PathBuf,
    scenarios: Option<Vec<String>>,
    scale: &str,
    config: Option<&Bound<'py, PySimConfig>>,
    write_series: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let scale = parse_scale(scale)?;
    let sim = config_arg(config)?;
    let defaults = SeedOptions::default();
    let opts = SeedOptions {
        out_dir,
        scenarios: scenarios.unwrap_or(defaults.scenarios),
        scale,
        sim,
        write_series,
    };
    if opts.scenarios.is_empty() {
        return Err(input_err("the seed experiment needs at least one scenario"));
    }
    let text = detach(py, move || {
        for name in &opts.scenarios {
            let sc = TbScenario::resolve(name, opts.scale).map_err(input_fail)?;
            check_size(&sc, &opts.sim)?;
        }
        let rep = experiment::seed_experiment(&opts).map_err(fail)?;
        report::to_json(&rep).map_err(fail)
    })?;
    json_loads(py, &text)
}

/// Names of the built-in scenarios, for :meth:`Scenario.builtin`.
#[pyfunction]
fn scenarios() -> Vec<&'static str> {
    TbScenario::BUILTIN.to_vec()
}

/// Names of the controllers, for :func:`run` (``"mpc"``, ``"pid"``,
/// ``"stanley"``, ``"pure-pursuit"``, ``"lqr"``).
#[pyfunction]
#[pyo3(name = "controllers")]
fn controller_names() -> Vec<&'static str> {
    ControllerKind::ALL.iter().map(|k| k.name()).collect()
}

/// The two tuning knobs of ``controller``: names of the ``mpc-core``
/// parameters its two knob factors multiply.
#[pyfunction]
fn knob_names(controller: &str) -> PyResult<(&'static str, &'static str)> {
    let [a, b] = parse_controller(controller)?.knob_names();
    Ok((a, b))
}

/// The tuned knob factors of ``controller`` at ``scale`` (``"tenth"`` or
/// ``"full"``): the ``testbed tune --scale`` result every run of a scenario
/// of that scale uses unless ``knobs`` is given.
#[pyfunction]
#[pyo3(signature = (controller, scale = "tenth"))]
fn tuned_knobs(controller: &str, scale: &str) -> PyResult<(f64, f64)> {
    let scale = parse_scale(scale)?;
    let [a, b] = parse_controller(controller)?.tuned_knobs(scale);
    Ok((a, b))
}

/// The recovery bound of a straight-road scenario (``testbed::bound``): the
/// lowest lateral RMSE (m) any controller can reach over ``duration_s``
/// (s; default the scenario's duration) with an RMS yaw acceleration of at
/// most ``rms_yaw_accel`` (rad/s²), from the scenario's initial offset, on
/// the car's single-track model linearised at the scenario's speed with the
/// steering free (servo and camera relaxed away). Compare with a run's
/// ``summary`` (``rmse_lateral_m``, ``rms_yaw_accel_radps2``,
/// ``duration_s``). ``None`` for a scenario that is not a straight road at a
/// constant speed.
#[pyfunction]
#[pyo3(signature = (scenario, rms_yaw_accel, duration_s = None))]
fn recovery_bound<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    rms_yaw_accel: f64,
    duration_s: Option<f64>,
) -> PyResult<Option<f64>> {
    let sc = scenario_arg(scenario)?;
    detach(py, move || {
        let Some(p) = testbed::bound::RecoveryProblem::for_scenario(&sc).map_err(input_fail)?
        else {
            return Ok(None);
        };
        let b = p
            .min_rmse(duration_s.unwrap_or(sc.duration_s), rms_yaw_accel)
            .map_err(input_fail)?;
        Ok(Some(b.rmse_lateral_m))
    })
}

/// Adds this area's classes and functions to the flat `_lanempc` module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyScenario>()?;
    m.add_class::<PySimConfig>()?;
    m.add_class::<PyTunedController>()?;
    m.add_function(wrap_pyfunction!(controller, m)?)?;
    m.add_function(wrap_pyfunction!(scenarios, m)?)?;
    m.add_function(wrap_pyfunction!(controller_names, m)?)?;
    m.add_function(wrap_pyfunction!(knob_names, m)?)?;
    m.add_function(wrap_pyfunction!(tuned_knobs, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(seed_experiment, m)?)?;
    m.add_function(wrap_pyfunction!(recovery_bound, m)?)?;
    Ok(())
}
