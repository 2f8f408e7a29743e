//! Bindings of `testbed::roads` (re-exported by `lanempc.testbed`):
//! generated roads and the Monte-Carlo bench on them.
//!
//! The bench comes in composable pieces so that any map (a loop, a process
//! pool, Ray) gives the summary the CLI gives: [`bench_road`] runs ONE
//! controller on ONE generated road and returns a plain dict (picklable:
//! str, int, float, bool, None and lists), [`bench_roads_summary`] builds
//! the summary from any collection of those dicts in any order, and
//! [`bench_roads`] does both on rayon's pool, with the GIL released.

use pyo3::prelude::*;
use pyo3::types::PyDict;

use testbed::perception::PerceptionConfig;
use testbed::report;
use testbed::roads::bench::{self, BenchConfig};
use testbed::roads::{self, Appearance, RoadGenConfig, RoadKind, SpeedKind};
use testbed::sim::SimConfig as TbSimConfig;

use crate::errors::{detach, guard, input_err, Fail};
use crate::sim::{
    controllers_arg, fail, input_fail, json_loads, parse_controller, parse_scale, PyScenario,
    PySimConfig,
};

/// The generator settings of the keyword arguments.
fn gen_config(
    scale: &str,
    kind: Option<&str>,
    speed: Option<&str>,
    appearance: &str,
) -> PyResult<RoadGenConfig> {
    let scale = parse_scale(scale)?;
    let kind = kind
        .map(|k| RoadKind::parse(k).map_err(input_fail))
        .transpose()?;
    let speed = speed
        .map(|k| SpeedKind::parse(k).map_err(input_fail))
        .transpose()?;
    let appearance = Appearance::parse(appearance).map_err(input_fail)?;
    Ok(RoadGenConfig {
        kind,
        speed,
        appearance,
        ..RoadGenConfig::new(scale)
    })
}

/// The Rust config of an optional `SimConfig` (None: truth perception, the
/// other defaults).
fn bench_sim(config: Option<&Bound<'_, PySimConfig>>) -> PyResult<TbSimConfig> {
    match config {
        Some(c) => Ok(c.borrow().to_rust()?),
        None => Ok(TbSimConfig {
            perception: PerceptionConfig::truth(),
            ..TbSimConfig::default()
        }),
    }
}

/// The generated road of ``seed`` (an int >= 0) as a :class:`Scenario`,
/// reproducible (the same seed gives the same road): straights and arcs
/// joined by clothoids at ``scale`` (``"tenth"`` or ``"full"``), radii from
/// 1.5x the car's minimum turning radius to 40 lane widths. ``kind``:
/// ``"open"``, ``"loop"`` or ``"figure-eight"`` (self-crossing), default
/// drawn from the seed; ``speed``: ``"constant"``, ``"ramp"`` or
/// ``"curvature-limited"``, default drawn; ``appearance``: ``"plain"`` (the
/// scale's default lines) or ``"random"`` (per-side line styles, worn
/// paint, shadows, stop lines and crossings, drawn from the seed without
/// changing its geometry or speed). Its name is ``gen-SCALE-SEED``;
/// :meth:`Scenario.to_toml` gives the scenario file (what ``testbed roads
/// --out`` writes).
#[pyfunction]
#[pyo3(signature = (seed, scale = "tenth", kind = None, speed = None, appearance = "plain"))]
fn generate_road(
    py: Python<'_>,
    seed: u64,
    scale: &str,
    kind: Option<&str>,
    speed: Option<&str>,
    appearance: &str,
) -> PyResult<PyScenario> {
    let cfg = gen_config(scale, kind, speed, appearance)?;
    let file = detach(py, move || {
        Ok(roads::generate(seed, &cfg).map_err(input_fail)?.file)
    })?;
    guard(|| Ok(PyScenario::from_file(file)?))
}

/// Runs ONE controller on ONE generated road: the unit of work of
/// :func:`bench_roads`, for any map (a loop, a process pool, Ray). The road
/// is :func:`generate_road` ``(seed, scale, kind, speed, appearance)``; ``config`` is a
/// :class:`SimConfig` (default: ``SimConfig(perception="truth")``) whose
/// ``seed`` is replaced by the road's. The GIL is released while it runs.
///
/// Returns a plain dict (picklable): ``seed``, ``scale``, ``perception``,
/// ``road`` (name), ``kind``, ``speed_kind``, ``features`` (list of str),
/// ``length_m``, ``closed``, ``min_radius_m``, ``v_max_mps``,
/// ``controller``, ``completed``, ``lane_departures``, ``rmse_lateral_m``
/// (m), ``rms_yaw_accel_radps2`` (rad/s^2), ``max_abs_lateral_m`` (m) and
/// ``abort_reason`` (str or None); a number with no value is None.
#[pyfunction]
#[pyo3(signature = (seed, controller, scale = "tenth", config = None, kind = None, speed = None, appearance = "plain"))]
#[allow(clippy::too_many_arguments)]
fn bench_road<'py>(
    py: Python<'py>,
    seed: u64,
    controller: &str,
    scale: &str,
    config: Option<&Bound<'py, PySimConfig>>,
    kind: Option<&str>,
    speed: Option<&str>,
    appearance: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let gen = gen_config(scale, kind, speed, appearance)?;
    let kind = parse_controller(controller)?;
    let sim = bench_sim(config)?;
    let text = detach(py, move || {
        let road = roads::generate(seed, &gen).map_err(input_fail)?;
        sim.validate_for(&road.scenario).map_err(input_fail)?;
        let run = bench::bench_run_on(&road, kind, None, &sim).map_err(fail)?;
        report::to_json(&run).map_err(fail)
    })?;
    json_loads(py, &text)
}

/// The bench summary (the JSON ``testbed bench-roads --json`` prints, as a
/// dict) of the run dicts ``runs`` (from :func:`bench_road`, any order,
/// each (seed, controller) once, one scale and perception): per controller
/// the completion rate and the median / p95 / mean / max of the lateral
/// RMSE and RMS yaw acceleration over its completed runs, and one row per
/// road.
#[pyfunction]
fn bench_roads_summary<'py>(
    py: Python<'py>,
    runs: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let list = py.import("builtins")?.getattr("list")?.call1((runs,))?;
    let text: String = py
        .import("json")?
        .call_method1("dumps", (list,))
        .map_err(|e| input_err(format!("runs must be a sequence of bench_road dicts: {e}")))?
        .extract()?;
    let out = detach(py, move || {
        let runs = bench::runs_from_json(&text).map_err(input_fail)?;
        let s = bench::summarize(&runs).map_err(input_fail)?;
        report::to_json(&s).map_err(fail)
    })?;
    json_loads(py, &out)
}

/// Every controller of ``controllers`` (default all five) on the generated
/// roads of seeds ``seed .. seed + count`` (``count`` >= 1), in parallel on
/// all cores with the GIL released, summarised as
/// :func:`bench_roads_summary` (identical to ``testbed bench-roads --json``
/// with the same arguments, and to mapping :func:`bench_road` over the same
/// (seed, controller) pairs). ``config``: as :func:`bench_road`.
#[pyfunction]
#[pyo3(signature = (count, seed = 0, scale = "tenth", controllers = None, config = None, kind = None, speed = None, appearance = "plain"))]
#[allow(clippy::too_many_arguments)]
fn bench_roads<'py>(
    py: Python<'py>,
    count: usize,
    seed: u64,
    scale: &str,
    controllers: Option<&Bound<'py, PyAny>>,
    config: Option<&Bound<'py, PySimConfig>>,
    kind: Option<&str>,
    speed: Option<&str>,
    appearance: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let gen = gen_config(scale, kind, speed, appearance)?;
    let kinds = match controllers {
        Some(c) => controllers_arg(c)?,
        None => testbed::controllers::ControllerKind::ALL.to_vec(),
    };
    let cfg = BenchConfig {
        roads: gen,
        seed,
        count,
        controllers: kinds,
        sim: bench_sim(config)?,
        progress: false,
    };
    cfg.validate().map_err(input_fail)?;
    let text = detach(py, move || {
        let s = bench::bench_roads(&cfg).map_err(|e| match e {
            testbed::TestbedError::InvalidConfig(m) => Fail::Input(m),
            other => fail(other),
        })?;
        report::to_json(&s).map_err(fail)
    })?;
    json_loads(py, &text)
}

/// Names of the road kinds, speed kinds, features and appearances of the
/// generator: ``{"kinds": [...], "speeds": [...], "features": [...],
/// "appearances": [...]}``.
#[pyfunction]
fn road_options(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    d.set_item(
        "kinds",
        RoadKind::ALL.iter().map(|k| k.name()).collect::<Vec<_>>(),
    )?;
    d.set_item(
        "speeds",
        SpeedKind::ALL.iter().map(|k| k.name()).collect::<Vec<_>>(),
    )?;
    d.set_item(
        "features",
        roads::Feature::ALL
            .iter()
            .map(|k| k.name())
            .collect::<Vec<_>>(),
    )?;
    d.set_item(
        "appearances",
        Appearance::ALL.iter().map(|a| a.name()).collect::<Vec<_>>(),
    )?;
    Ok(d)
}

/// Adds this area's functions to the flat `_lanempc` module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(generate_road, m)?)?;
    m.add_function(wrap_pyfunction!(bench_road, m)?)?;
    m.add_function(wrap_pyfunction!(bench_roads_summary, m)?)?;
    m.add_function(wrap_pyfunction!(bench_roads, m)?)?;
    m.add_function(wrap_pyfunction!(road_options, m)?)?;
    Ok(())
}
