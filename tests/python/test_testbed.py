"""lanempc.testbed: scenarios, configs, closed-loop runs, comparisons and sweeps.

Independent truths used here:
- the JSON the ``testbed`` command wrote for the same runs (tests/python/data/, see the
  README there): the Python summary must have the same schema and the same numbers;
- the CSV time series the crate's own report writer puts on disk (seed_experiment):
  the returned arrays must be those columns, under those names;
- the metric definitions recomputed in numpy from the returned time series;
- geometry recomputed in numpy from the centre line.
"""

from __future__ import annotations

import copy
import csv
import json
import math
import pickle
from pathlib import Path

import numpy as np
import pytest

import lanempc
from lanempc import testbed as tb

DATA = Path(__file__).resolve().parent / "data"
TIMING_KEYS = {
    "step_time_us_p50",
    "step_time_us_p99",
    "perception_time_us_p50",
    "perception_time_us_p99",
}
BUILTIN = ["straight", "curve", "lane-change", "double-lane-change", "s-curve", "monosim-track"]


def truth(**kw: object) -> tb.SimConfig:
    return tb.SimConfig(perception="truth", **kw)  # type: ignore[arg-type]


def assert_same_summary(got: dict, want: dict) -> None:
    """Same keys at every level; same values except the wall-clock fields."""
    assert set(got) == set(want)
    for k in want:
        if k == "controllers":
            continue
        assert got[k] == want[k], k
    assert [c["name"] for c in got["controllers"]] == [c["name"] for c in want["controllers"]]
    for g, w in zip(got["controllers"], want["controllers"]):
        assert set(g) == set(w)
        for k, v in w.items():
            if k in TIMING_KEYS:
                assert (g[k] is None) == (v is None), k
            elif isinstance(v, float):
                assert g[k] == pytest.approx(v, rel=1e-12, abs=1e-15), k
            else:
                assert g[k] == v, k


# ---- scenarios ---------------------------------------------------------------


def test_scenarios_lists_the_builtins_and_each_builds_at_both_scales() -> None:
    assert tb.scenarios() == BUILTIN
    for name in tb.scenarios():
        for scale in ("tenth", "full"):
            sc = tb.Scenario.builtin(name, scale)
            assert sc.name == name and sc.scale == scale
            sc.validate()


def test_builtin_scales_match_the_documented_table() -> None:
    tenth = tb.Scenario.builtin("straight")
    full = tb.Scenario.builtin("straight", scale="full")
    assert (tenth.lane_width, tenth.speed) == (0.8, 1.5)
    assert (full.lane_width, full.speed) == (3.6, 15.0)
    # The car starts 0.2 lane widths left of the centre, 2 lane widths in.
    assert tenth.initial["e_y"] == pytest.approx(0.16)
    assert tenth.initial["s"] == pytest.approx(1.6)


def test_length_and_reference_agree_with_numpy_geometry_of_the_centerline() -> None:
    for name in ("curve", "lane-change", "monosim-track"):
        sc = tb.Scenario.builtin(name)
        pts = sc.centerline
        assert pts.dtype == np.float64 and pts.ndim == 2 and pts.shape[1] == 2
        closed = np.vstack([pts, pts[:1]]) if sc.closed else pts
        assert sc.length == pytest.approx(np.hypot(*np.diff(closed, axis=0).T).sum(), rel=1e-9)
        ref = sc.reference(ds=0.05)
        assert set(ref) == {"s", "x", "y", "heading", "curvature"}
        assert np.all(np.diff(ref["s"]) > 0)
        # Every sample lies on the polyline (within the spline/polyline gap).
        d = np.hypot(ref["x"][:, None] - pts[None, :, 0], ref["y"][:, None] - pts[None, :, 1]).min(1)
        assert d.max() < 0.6 * sc.lane_width / 4
        # Heading is the direction of travel along the samples.
        fd = np.arctan2(np.diff(ref["y"]), np.diff(ref["x"]))
        err = np.angle(np.exp(1j * (fd - ref["heading"][:-1])))
        assert np.percentile(np.abs(err), 95) < 0.05


def test_curve_reference_has_the_designed_radius() -> None:
    # testbed docs: the 1:10 curve is an arc of R = 5 m turning 120 degrees left.
    ds = 0.02
    ref = tb.Scenario.builtin("curve").reference(ds=ds)
    k = ref["curvature"]
    assert np.median(k[k > 0.1]) == pytest.approx(1 / 5.0, rel=0.02)
    on_arc = np.count_nonzero(np.abs(k - 0.2) < 0.01) * ds
    assert on_arc == pytest.approx(5.0 * math.radians(120), rel=0.1)
    turn = np.unwrap(ref["heading"])
    assert turn[-1] - turn[0] == pytest.approx(math.radians(120), abs=0.01)


CHICANE = """
kind = "road"
name = "chicane"
scale = "tenth"
waypoints = [[-2, 0], [2, 0], [5, 0.5], [8, 1], [11, 1], [14, 0.5], [17, 0], [30, 0]]
lane_width = 0.8
speed = [[0, 1.0], [10, 1.5]]
duration_s = 30.0
initial = { s = 1.6, e_y = 0.1, e_psi = 0.0, v = 1.0 }
"""


def test_scenario_files_toml_json_and_path(tmp_path: Path) -> None:
    a = tb.Scenario.from_toml(CHICANE)
    assert (a.name, a.duration_s, a.speed) == ("chicane", 30.0, 1.5)
    assert a.initial == {"s": 1.6, "e_y": 0.1, "e_psi": 0.0, "v": 1.0}
    assert a.speed_at(0.0) == 1.0 and a.speed_at(5.0) == pytest.approx(1.25)
    doc = {
        "kind": "road",
        "name": "chicane",
        "scale": "tenth",
        "waypoints": [[-2, 0], [2, 0], [5, 0.5], [8, 1], [11, 1], [14, 0.5], [17, 0], [30, 0]],
        "lane_width": 0.8,
        "speed": [[0, 1.0], [10, 1.5]],
        "duration_s": 30.0,
        "initial": {"s": 1.6, "e_y": 0.1, "e_psi": 0.0, "v": 1.0},
    }
    b = tb.Scenario.from_json(json.dumps(doc))
    np.testing.assert_array_equal(a.centerline, b.centerline)
    p = tmp_path / "chicane.toml"
    p.write_text(CHICANE)
    c = tb.Scenario.load(p)
    np.testing.assert_array_equal(a.centerline, c.centerline)
    assert tb.Scenario.load(str(p)).length == a.length
    lc = tb.Scenario.from_toml('kind = "builtin"\nname = "lane-change"\nspeed = 2.0')
    assert lc.speed == 2.0 and lc.name == "lane-change"


@pytest.mark.parametrize(
    "text",
    ["kind = ", 'kind = "road"\nwaypoints = [[0, 0]]', 'kind = "builtin"\nname = "moon"', 'kind = "road"\nbogus = 1'],
)
def test_bad_scenario_files_are_lanempc_errors(text: str) -> None:
    with pytest.raises(lanempc.LanempcError):
        tb.Scenario.from_toml(text)


def test_unknown_names_list_the_valid_ones(tmp_path: Path) -> None:
    with pytest.raises(lanempc.LanempcError, match="lane-change"):
        tb.Scenario.builtin("moon")
    with pytest.raises(lanempc.LanempcError, match="tenth, full"):
        tb.Scenario.builtin("straight", scale="huge")
    with pytest.raises(lanempc.LanempcError, match="mpc, pid, stanley, pure-pursuit, lqr"):
        tb.run("straight", "bang-bang", truth(duration_s=0.1))
    with pytest.raises(lanempc.LanempcError, match="truth, camera"):
        tb.SimConfig(perception="radar")
    with pytest.raises(lanempc.LanempcError, match="scenario, controller"):
        tb.SimConfig(speed_source="driver")
    with pytest.raises(lanempc.LanempcError, match="lane-change"):
        tb.run("moon", "mpc", truth(duration_s=0.1))
    with pytest.raises(lanempc.LanempcError):
        tb.Scenario.load(tmp_path / "missing.toml")
    with pytest.raises(lanempc.LanempcError, match="Scenario"):
        tb.run(3.5, "mpc")  # type: ignore[arg-type]


# ---- SimConfig ---------------------------------------------------------------


def test_simconfig_defaults_are_the_documented_rust_defaults() -> None:
    c = tb.SimConfig()
    assert c.perception == "camera"
    assert (c.control_rate_hz, c.plant_rate_hz, c.seed) == (30.0, 180.0, 0)
    assert c.speed is None and c.duration_s is None
    assert (c.speed_kp, c.accel_limit, c.speed_source) == (2.0, 3.0, "scenario")
    assert (c.end_margin_lane_widths, c.steer_time_constant_s, c.steer_delay_s) == (6.0, 0.08, 0.02)
    assert (c.camera_rate_hz, c.drop_probability, c.sensor_noise_std) == (30.0, 0.0, 2.0)
    assert c.reference_range_m is None and c.reference_points == 48
    assert (c.latency_s, c.noise_e_y_std_m, c.noise_e_psi_std_rad) == (0.0, 0.0, 0.0)


def test_simconfig_repr_round_trips_and_properties_set() -> None:
    c = tb.SimConfig(perception="truth", speed=1.2, seed=7, reference_range_m=(-0.2, 4.0))
    assert eval(repr(c), {"SimConfig": tb.SimConfig}) == c
    d = copy.copy(c)
    d.seed = 8
    assert d != c and c.seed == 7
    d.control_rate_hz = float("nan")
    with pytest.raises(lanempc.LanempcError, match="control_rate_hz"):
        d.validate()
    with pytest.raises(lanempc.LanempcError, match="control_rate_hz"):
        tb.run("straight", "pid", d)


@pytest.mark.parametrize(
    "kw",
    [
        {"control_rate_hz": 0.0},
        {"plant_rate_hz": 50.0},
        {"speed": math.nan},
        {"speed": -1.0},
        {"duration_s": -2.0},
        {"duration_s": math.inf},
        {"speed_kp": 0.0},
        {"steer_delay_s": 2.0},
        {"latency_s": -0.1},
        {"noise_e_y_std_m": math.nan},
        {"drop_probability": 1.0},
        {"reference_points": 2},
        {"reference_points": 10**12},
        {"reference_range_m": (3.0, 1.0)},
        {"camera_rate_hz": -30.0},
        {"sensor_noise_std": -1.0},
    ],
)
def test_simconfig_rejects_out_of_range_values(kw: dict) -> None:
    for perception in ("truth", "camera"):
        with pytest.raises(lanempc.LanempcError):
            tb.SimConfig(perception=perception, **kw)


def test_runs_too_large_to_allocate_are_refused() -> None:
    with pytest.raises(lanempc.LanempcError, match="control periods"):
        tb.run("straight", "pid", truth(duration_s=1e12))
    with pytest.raises(lanempc.LanempcError, match="plant_rate_hz"):
        tb.run("straight", "pid", truth(plant_rate_hz=1e12))
    with pytest.raises(lanempc.LanempcError, match="plant steps"):
        tb.run("straight", "pid", truth(control_rate_hz=1.0, plant_rate_hz=5e4))
    with pytest.raises(lanempc.LanempcError, match="latency_s"):
        tb.run("straight", "pid", truth(latency_s=1e9))


# ---- run ---------------------------------------------------------------------


def test_run_summary_is_the_cli_json_for_the_same_run() -> None:
    want = json.loads((DATA / "cli_run_straight_truth_pid.json").read_text())
    r = tb.run("straight", "pid", truth(duration_s=2.0))
    assert_same_summary(r["summary"], want)
    # A Scenario object and a name give the same run.
    r2 = tb.run(tb.Scenario.builtin("straight"), "pid", truth(duration_s=2.0))
    np.testing.assert_array_equal(r["e_y"], r2["e_y"])


def test_run_arrays_are_the_csv_columns_the_crate_writes(tmp_path: Path) -> None:
    cfg = truth(duration_s=1.0)
    rep = tb.seed_experiment(tmp_path, scenarios=["straight"], config=cfg, write_series=True)
    path = tmp_path / "straight_truth_mpc.csv"
    assert str(path) in rep["files"]
    with path.open() as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    r = tb.run("straight", "mpc", cfg)
    series = [k for k in r if k not in ("reference", "info", "summary")]
    assert series == header
    for j, name in enumerate(header):
        col = [row[j] for row in body]
        if name in ("lane", "solve_status"):
            assert r[name] == col
        elif name.endswith("_us"):
            assert r[name].dtype == np.float64 and len(r[name]) == len(col)
        else:
            assert r[name].dtype == np.float64
            np.testing.assert_array_equal(r[name], np.array(col, dtype=float), err_msg=name)
    # The report files agree with the returned summaries.
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk == rep["summaries"]
    assert json.loads((tmp_path / "comparison.json").read_text()) == rep["comparisons"]
    assert "MPC against PID" in rep["text"]


def test_summary_metrics_recomputed_in_numpy() -> None:
    r = tb.run("lane-change", "pid", truth(duration_s=9.0))
    s = r["summary"]["controllers"][0]
    t, e_y, e_psi, yr, sc = r["t"], r["e_y"], r["e_psi"], r["yaw_rate"], r["steer_cmd"]
    assert s["rmse_lateral_m"] == pytest.approx(np.sqrt(np.mean(e_y**2)), rel=1e-12)
    assert s["max_abs_lateral_m"] == pytest.approx(np.max(np.abs(e_y)), rel=1e-12)
    assert s["rmse_heading_rad"] == pytest.approx(np.sqrt(np.mean(e_psi**2)), rel=1e-12)
    assert s["rms_yaw_rate_radps"] == pytest.approx(np.sqrt(np.mean(yr**2)), rel=1e-12)
    assert s["rms_yaw_accel_radps2"] == pytest.approx(
        np.sqrt(np.mean((np.diff(yr) / np.diff(t)) ** 2)), rel=1e-9
    )
    assert s["steering_tv_rad"] == pytest.approx(np.abs(np.diff(sc)).sum(), rel=1e-12)
    assert s["samples"] == len(t)
    assert s["duration_s"] == pytest.approx(t[-1] - t[0])
    np.testing.assert_allclose(np.diff(t), 1 / 30, rtol=1e-9)
    assert r["info"]["completed"] and r["info"]["abort_reason"] is None
    assert r["lane"] == ["truth"] * len(t)
    assert r["reference"].shape[1] == 2


def test_knobs_change_the_controller() -> None:
    cfg = truth(duration_s=3.0)
    a = tb.run("straight", "pid", cfg)
    b = tb.run("straight", "pid", cfg, knobs=tb.tuned_knobs("pid"))
    np.testing.assert_array_equal(a["e_y"], b["e_y"])
    c = tb.run("straight", "pid", cfg, knobs=(4.0, 1.0))
    assert not np.array_equal(a["e_y"], c["e_y"])
    assert len(tb.knob_names("mpc")) == 2
    for bad in ([1.0], [1.0, -1.0], [math.nan, 1.0], [1.0, 2.0, 3.0]):
        with pytest.raises(lanempc.LanempcError, match="knobs"):
            tb.run("straight", "pid", cfg, knobs=bad)


def test_mpc_beats_pid_on_straight_with_truth() -> None:
    cm = tb.compare("straight", ("mpc", "pid"), truth(duration_s=8.0))
    m, p = (c["rmse_lateral_m"] for c in cm["summary"]["controllers"])
    assert m < p


def test_mpc_beats_pid_on_the_seed_lane_change_with_the_camera_in_the_loop() -> None:
    # The seed's claim (lateral RMSE of MPC below PID, camera in the loop) on its
    # lane-change scenario, through the manoeuvre (it ends about 8 s in at 1.5 m/s).
    cm = tb.compare("lane-change", ("mpc", "pid"), tb.SimConfig(perception="camera", duration_s=9.0))
    m, p = cm["runs"]["mpc"], cm["runs"]["pid"]
    rm = np.sqrt(np.mean(m["e_y"] ** 2))
    rp = np.sqrt(np.mean(p["e_y"] ** 2))
    assert p["summary"]["controllers"][0]["rmse_lateral_m"] == pytest.approx(rp, rel=1e-12)
    assert rm < rp
    assert set(m["lane"]) <= {"ok", "one-side", "no-frame", "lost"}
    assert np.isfinite(m["perception_time_us"]).any()
    assert m["summary"]["perception"] == "camera"
    assert cm["comparison"]["rmse_lateral_reduction_pct"] > 0


# ---- compare and sweep -----------------------------------------------------


def test_compare_summary_is_the_cli_json_and_the_comparison_recomputes() -> None:
    want = json.loads((DATA / "cli_compare_lane-change_truth.json").read_text())
    cm = tb.compare(tb.Scenario.builtin("lane-change"), ["mpc", "pid"], truth(duration_s=4.0))
    assert_same_summary(cm["summary"], want)
    assert list(cm["runs"]) == ["mpc", "pid"]
    for name, row in zip(("mpc", "pid"), cm["summary"]["controllers"]):
        one = cm["runs"][name]["summary"]
        assert one["controllers"][0]["rmse_lateral_m"] == row["rmse_lateral_m"]
    c = cm["comparison"]
    mpc, pid = want["controllers"]
    assert (c["candidate"], c["baseline"], c["scope"]) == ("mpc", "pid", "lane-change")
    b, a = pid["rmse_lateral_m"], mpc["rmse_lateral_m"]
    assert c["rmse_lateral_reduction_pct"] == pytest.approx((b - a) / b * 100, rel=1e-9)
    assert c["yaw_smoothness_ratio"] == pytest.approx(
        pid["rms_yaw_accel_radps2"] / mpc["rms_yaw_accel_radps2"], rel=1e-9
    )
    assert tb.compare("straight", "lqr", truth(duration_s=0.5))["comparison"] is None


def test_compare_rejects_empty_and_duplicate_controllers() -> None:
    cfg = truth(duration_s=0.5)
    with pytest.raises(lanempc.LanempcError, match="at least one"):
        tb.compare("straight", [], cfg)
    with pytest.raises(lanempc.LanempcError, match="twice"):
        tb.compare("straight", ["mpc", "MPC"], cfg)
    with pytest.raises(lanempc.LanempcError, match="controller"):
        tb.compare("straight", ["mpc", 7], cfg)  # type: ignore[list-item]


def test_sweep_matches_the_cli_sweep_and_reports_progress() -> None:
    want = json.loads((DATA / "cli_sweep_curve_truth.json").read_text())
    calls: list[tuple[int, int]] = []
    sw = tb.sweep("curve", [1.0, 1.5], config=truth(duration_s=2.0), progress=lambda d, t: calls.append((d, t)))
    assert calls == [(1, 4), (2, 4), (3, 4), (4, 4)]
    assert len(sw["summaries"]) == len(want) == 2
    for got, w in zip(sw["summaries"], want):
        assert_same_summary(got, w)
    np.testing.assert_array_equal(sw["speeds"], [1.0, 1.5])
    assert sw["controllers"] == ["mpc", "pid"]
    np.testing.assert_array_equal(
        sw["rmse_lateral_m"]["pid"], [w["controllers"][1]["rmse_lateral_m"] for w in want]
    )
    assert sw["completed"]["mpc"] == [True, True]


def test_sweep_stops_when_progress_raises_and_checks_input() -> None:
    cfg = truth(duration_s=0.5)
    seen: list[int] = []

    def stop(done: int, total: int) -> None:
        seen.append(done)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        tb.sweep("straight", [1.0, 1.5, 2.0], ["pid"], cfg, progress=stop)
    assert seen == [1]
    for bad in ([], [1.0, math.nan], [-1.0], [0.0], "fast"):
        with pytest.raises(lanempc.LanempcError, match="speeds"):
            tb.sweep("straight", bad, config=cfg)  # type: ignore[arg-type]
    with pytest.raises(lanempc.LanempcError, match="callable"):
        tb.sweep("straight", [1.0], config=cfg, progress=3)  # type: ignore[arg-type]
    # numpy arrays are accepted as speeds.
    sw = tb.sweep("straight", np.array([1.0, 2.0]), "pid", cfg)
    assert sw["summaries"][1]["speed_mps"] == 2.0


def test_controllers_and_errors_exported() -> None:
    assert tb.controllers() == ["mpc", "pid", "stanley", "pure-pursuit", "lqr"]
    for name in tb.__all__:
        assert getattr(tb, name).__doc__


def test_a_run_that_leaves_the_road_is_a_result_with_its_departures() -> None:
    # 6 m/s on the 1:10 curve (R = 5 m, 7.2 m/s^2) is beyond the car: the run stops
    # when |e_y| exceeds the lane width, and is reported, not raised.
    r = tb.run("curve", "pid", truth(speed=6.0, duration_s=8.0))
    info, s = r["info"], r["summary"]["controllers"][0]
    assert not info["completed"] and not s["completed"]
    assert "left the road" in info["abort_reason"] and s["abort_reason"] == info["abort_reason"]
    assert abs(r["e_y"][-1]) > info["lane_width_m"]
    assert np.all(np.abs(r["e_y"][:-1]) <= info["lane_width_m"])
    # Departures: rising edges of |e_y| above (lane - car width) / 2, recounted in numpy.
    thr = (info["lane_width_m"] - info["car_width_m"]) / 2
    assert info["departure_threshold_m"] == pytest.approx(thr)
    out = np.abs(r["e_y"]) > thr
    edges = int(out[0]) + int(np.count_nonzero(out[1:] & ~out[:-1]))
    assert s["lane_departures"] == edges >= 1


def test_compare_and_seed_experiment_refuse_oversized_runs(tmp_path: Path) -> None:
    huge = truth(latency_s=1e9)
    with pytest.raises(lanempc.LanempcError, match="latency_s"):
        tb.compare("straight", config=huge)
    with pytest.raises(lanempc.LanempcError, match="control periods"):
        tb.seed_experiment(tmp_path, ["straight"], config=truth(duration_s=1e9), write_series=False)
    with pytest.raises(lanempc.LanempcError, match="lane-change"):
        tb.seed_experiment(tmp_path, ["moon"], config=truth(duration_s=0.1))


# ---- generated roads and the bench -----------------------------------------------------


def _turning_radius(scale: str) -> float:
    """The car's minimum turning radius L / tan(delta_max), from the vehicle presets."""
    from lanempc import vehicle

    p = vehicle.VehicleParams.f1tenth() if scale == "tenth" else vehicle.VehicleParams.ford_escort()
    return p.wheelbase / math.tan(p.steer_max)


def _menger(c: np.ndarray, closed: bool) -> np.ndarray:
    """Three-point curvature at the vertices of a polyline (numpy)."""
    a, b, d = (np.roll(c, 1, 0), c, np.roll(c, -1, 0)) if closed else (c[:-2], c[1:-1], c[2:])
    cross = (b[:, 0] - a[:, 0]) * (d[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (d[:, 0] - a[:, 0])
    n = np.linalg.norm
    return 2 * cross / (n(b - a, axis=1) * n(d - b, axis=1) * n(d - a, axis=1))


def _proper_crossings(c: np.ndarray) -> int:
    """Proper crossings of the closed polyline's non-adjacent segments (numpy)."""
    p, q = c, np.roll(c, -1, 0)
    m = len(c)

    def orient(a: np.ndarray, b: np.ndarray, x: np.ndarray) -> np.ndarray:
        v = (b[..., 0] - a[..., 0]) * (x[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (
            x[..., 0] - a[..., 0]
        )
        tol = 1e-9 * np.sum((b - a) ** 2, axis=-1)
        return np.where(v > tol, 1, np.where(v < -tol, -1, 0))

    i, j = np.triu_indices(m, 2)
    keep = ~((i == 0) & (j == m - 1))
    i, j = i[keep], j[keep]
    a, b, x, y = p[i], q[i], p[j], q[j]
    hit = (orient(a, b, x) * orient(a, b, y) < 0) & (orient(x, y, a) * orient(x, y, b) < 0)
    return int(np.count_nonzero(hit))


@pytest.mark.parametrize("scale", ["tenth", "full"])
def test_generated_roads_are_reproducible_and_bounded(scale: str) -> None:
    lo = 1.5 * _turning_radius(scale)
    roads = [tb.generate_road(s, scale) for s in range(6)]
    for s, sc in enumerate(roads):
        assert sc.name == f"gen-{scale}-{s}" and sc.scale == scale
        again = tb.generate_road(s, scale)
        assert np.array_equal(again.centerline, sc.centerline)
        assert again.to_toml() == sc.to_toml()
        # The scenario file reads back into the same road.
        back = tb.Scenario.from_toml(sc.to_toml())
        assert np.array_equal(back.centerline, sc.centerline) and back.duration_s == sc.duration_s
        k = np.abs(_menger(sc.centerline, sc.closed))
        assert 1 / k.max() >= 0.99 * lo, (sc.name, 1 / k.max(), lo)
    for a in range(6):
        for b in range(a):
            assert not np.array_equal(roads[a].centerline, roads[b].centerline)


def test_road_kinds_and_the_figure_eight_crossing() -> None:
    opts = tb.road_options()
    assert opts["kinds"] == ["open", "loop", "figure-eight"]
    assert opts["speeds"] == ["constant", "ramp", "curvature-limited"]
    for seed in range(3):
        f8 = tb.generate_road(seed, "tenth", kind="figure-eight", speed="ramp")
        loop = tb.generate_road(seed, "tenth", kind="loop")
        opened = tb.generate_road(seed, "tenth", kind="open", speed="constant")
        assert f8.closed and loop.closed and not opened.closed
        assert _proper_crossings(f8.centerline) == 1
        assert _proper_crossings(loop.centerline) == 0
        # A constant speed is one speed everywhere.
        assert opened.speed_at(0.0) == opened.speed_at(opened.length / 2) == opened.speed
    with pytest.raises(lanempc.LanempcError, match="figure-eight"):
        tb.generate_road(0, kind="spiral")
    with pytest.raises(lanempc.LanempcError, match="curvature-limited"):
        tb.generate_road(0, speed="warp")
    # Built-ins have a file form too; a scenario from a file keeps it.
    assert 'name = "curve"' in tb.Scenario.builtin("curve").to_toml()


def test_random_appearance_paints_the_same_road() -> None:
    """``appearance="random"`` draws line styles, wear, shadows, stop lines
    and crossings into the file, from the seed, without moving the road."""
    assert tb.road_options()["appearances"] == ["plain", "random"]
    painted = 0
    for seed in range(4):
        plain = tb.generate_road(seed)
        rand = tb.generate_road(seed, appearance="random")
        assert np.array_equal(plain.centerline, rand.centerline)
        assert rand.to_toml() == tb.generate_road(seed, appearance="random").to_toml()
        assert "[left]" in rand.to_toml() and "[left]" not in plain.to_toml()
        painted += "[[appearance." in rand.to_toml()
        back = tb.Scenario.from_toml(rand.to_toml())
        assert back.to_toml() == rand.to_toml()
    assert painted >= 1
    with pytest.raises(lanempc.LanempcError, match="plain, random"):
        tb.generate_road(0, appearance="shiny")
    # The unit of the bench takes it too (truth does not see paint).
    a = tb.bench_road(3, "pid", config=truth(duration_s=1.0), appearance="random")
    b = tb.bench_road(3, "pid", config=truth(duration_s=1.0))
    assert a["rmse_lateral_m"] == b["rmse_lateral_m"]


def test_bench_pieces_compose_to_the_bench_summary() -> None:
    cfg = truth(duration_s=4.0)
    ctrl = ["pid", "lqr"]
    whole = tb.bench_roads(3, seed=20, controllers=ctrl, config=cfg)
    runs = [tb.bench_road(s, c, config=cfg) for s in range(20, 23) for c in ctrl]
    # The run dicts survive pickling (what a process pool or Ray ships) ...
    runs = [pickle.loads(pickle.dumps(r)) for r in runs]
    # ... and any order gives the same summary.
    assert tb.bench_roads_summary(runs[::-1]) == whole
    assert whole["count"] == 3 and whole["seed"] == 20 and whole["scale"] == "tenth"
    assert [c["name"] for c in whole["controllers"]] == ctrl
    for i, c in enumerate(whole["controllers"]):
        rows = [r["results"][i] for r in whole["roads"]]
        done = [r for r in rows if r["completed"]]
        assert c["completed"] == len(done) and c["completion_rate"] == len(done) / 3
        e = np.array([r["rmse_lateral_m"] for r in done])
        assert c["rmse_lateral_m"]["median"] == pytest.approx(np.percentile(e, 50), rel=1e-12)
        assert c["rmse_lateral_m"]["p95"] == pytest.approx(np.percentile(e, 95), rel=1e-12)
    with pytest.raises(lanempc.LanempcError, match="twice"):
        tb.bench_roads_summary(runs + runs[:1])
    with pytest.raises(lanempc.LanempcError, match="at least one"):
        tb.bench_roads(0)
    with pytest.raises(lanempc.LanempcError):
        tb.bench_roads_summary([{"seed": 1}])


def test_sim_config_pickles() -> None:
    cfg = truth(duration_s=3.0, noise_e_y_std_m=0.01, reference_range_m=(0.0, 3.0))
    back = pickle.loads(pickle.dumps(cfg))
    assert back == cfg and back.duration_s == 3.0 and back.reference_range_m == (0.0, 3.0)
