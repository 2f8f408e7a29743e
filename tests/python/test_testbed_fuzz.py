"""Fuzzing the lanempc.testbed entry points: random names, NaN/inf/extreme numbers,
random scenario files. Every call either returns a valid result or raises
LanempcError (TypeError for arguments of the wrong Python type); never a crash,
a PanicException or a SystemError. Runs are kept tiny (truth perception, <= 0.3 s)."""

from __future__ import annotations

import json
import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lanempc
from lanempc import testbed as tb

FUZZ = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
NAMES = st.one_of(
    st.text(max_size=20),
    st.sampled_from(tb.scenarios() + tb.controllers() + ["MPC", "Pure_Pursuit", " lqr ", ""]),
)
NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, -1.0, 1e-300, 1e300, math.nan, math.inf, -math.inf]),
)


def lanempc_error_or(f, *args, **kw):
    """f(*args, **kw), or None when it raised LanempcError."""
    try:
        return f(*args, **kw)
    except lanempc.LanempcError as e:
        assert "internal error" not in str(e), e
        return None


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=NAMES, scale=st.one_of(st.text(max_size=8), st.sampled_from(["tenth", "full", "FULL"])))
def test_builtin_names(name: str, scale: str) -> None:
    sc = lanempc_error_or(tb.Scenario.builtin, name, scale)
    if sc is not None:
        assert sc.name in tb.scenarios()
        assert sc.length > 0 and np.isfinite(sc.centerline).all()


@FUZZ
@given(controller=NAMES)
def test_run_controller_names(controller: str) -> None:
    r = lanempc_error_or(tb.run, "straight", controller, tb.SimConfig(perception="truth", duration_s=0.1))
    if r is not None:
        assert r["summary"]["controllers"][0]["name"] in tb.controllers()


SIM_FIELDS = [
    "control_rate_hz",
    "plant_rate_hz",
    "speed",
    "duration_s",
    "speed_kp",
    "accel_limit",
    "end_margin_lane_widths",
    "steer_time_constant_s",
    "steer_delay_s",
    "latency_s",
    "noise_e_y_std_m",
    "noise_e_psi_std_rad",
    "camera_rate_hz",
    "drop_probability",
    "sensor_noise_std",
]


@FUZZ
@given(field=st.sampled_from(SIM_FIELDS), value=NUMBERS, perception=st.sampled_from(["truth", "camera"]))
def test_simconfig_numbers(field: str, value: float, perception: str) -> None:
    cfg = lanempc_error_or(tb.SimConfig, perception=perception, **{field: value})
    if cfg is not None:
        assert math.isfinite(getattr(cfg, field))
        cfg.validate()


@FUZZ
@given(
    field=st.sampled_from(["control_rate_hz", "speed", "speed_kp", "accel_limit", "steer_delay_s", "latency_s"]),
    value=NUMBERS,
)
def test_run_with_set_values(field: str, value: float) -> None:
    # Setting a property does not validate; the run must.
    cfg = tb.SimConfig(perception="truth", duration_s=0.2)
    setattr(cfg, field, value)
    r = lanempc_error_or(tb.run, "curve", "mpc", cfg)
    if r is not None:
        assert len(r["t"]) == r["summary"]["controllers"][0]["samples"]


@FUZZ
@given(duration=NUMBERS)
def test_run_durations(duration: float) -> None:
    if math.isfinite(duration) and 0.3 < duration < 1e6:
        duration = 0.3  # keep valid runs short
    r = None
    cfg = lanempc_error_or(tb.SimConfig, perception="truth", duration_s=duration)
    if cfg is not None:
        r = lanempc_error_or(tb.run, "lane-change", "pid", cfg)
    if r is not None:
        assert r["t"].size <= 10


@FUZZ
@given(speeds=st.lists(NUMBERS, max_size=3), knobs=st.one_of(st.none(), st.lists(NUMBERS, max_size=3)))
def test_sweep_speeds_and_run_knobs(speeds: list[float], knobs: list[float] | None) -> None:
    cfg = tb.SimConfig(perception="truth", duration_s=0.1)
    sw = lanempc_error_or(tb.sweep, "straight", speeds, "stanley", cfg)
    if sw is not None:
        assert len(sw["summaries"]) == len(speeds)
    r = lanempc_error_or(tb.run, "straight", "pid", cfg, knobs)
    if r is not None:
        assert np.isfinite(r["t"]).all()


@FUZZ
@given(text=st.text(max_size=200))
def test_scenario_text(text: str) -> None:
    lanempc_error_or(tb.Scenario.from_toml, text)
    lanempc_error_or(tb.Scenario.from_json, text)


@FUZZ
@given(
    waypoints=st.lists(st.tuples(NUMBERS, NUMBERS), min_size=0, max_size=6),
    lane_width=NUMBERS,
    speed=NUMBERS,
    closed=st.booleans(),
)
def test_scenario_road_files(waypoints: list, lane_width: float, speed: float, closed: bool) -> None:
    doc = {
        "kind": "road",
        "waypoints": [[x, y] for x, y in waypoints],
        "lane_width": lane_width,
        "speed": speed,
        "closed": closed,
        "duration_s": 0.2,
    }
    sc = lanempc_error_or(tb.Scenario.from_json, json.dumps(doc))
    if sc is not None:
        assert sc.length > 0
        lanempc_error_or(sc.reference)
        lanempc_error_or(tb.run, sc, "pid", tb.SimConfig(perception="truth", duration_s=0.1))


@FUZZ
@given(ds=NUMBERS)
def test_reference_spacing(ds: float) -> None:
    ref = lanempc_error_or(tb.Scenario.builtin("straight").reference, ds)
    if ref is not None:
        assert ref["s"].size >= 1 and np.isfinite(ref["x"]).all()


@FUZZ
@given(
    control=NUMBERS,
    plant=NUMBERS,
    latency=NUMBERS,
    duration=st.one_of(st.none(), NUMBERS),
)
def test_rates_latency_and_duration_together(control: float, plant: float, latency: float, duration: float | None) -> None:
    # Combinations that pass the range checks but would not fit in memory must be refused.
    cfg = lanempc_error_or(
        tb.SimConfig,
        perception="truth",
        control_rate_hz=control,
        plant_rate_hz=plant,
        latency_s=latency,
        duration_s=duration,
    )
    if cfg is None:
        return
    steps = (duration or 20.0) * control
    if steps > 2000 or plant / control > 200:
        cfg.duration_s = 1e9  # only the size checks are exercised, no long run
    r = lanempc_error_or(tb.run, "straight", "pid", cfg)
    if r is not None:
        assert len(r["t"]) <= 2001
