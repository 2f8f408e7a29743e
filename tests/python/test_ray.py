"""testbed.sweep on Ray: each run a Ray task, the result equal to the local run.

Ray runs locally here (``ray.init(num_cpus=2)``, no dashboard, no usage
stats); the truth is the compiled local sweep on the same seeds.
"""

from __future__ import annotations

import copy
import math
import os
import pickle

os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")

import numpy as np
import pytest
import ray

from lanempc import LanempcError, backends, testbed

# Wall-clock timings: the only fields of a summary that differ run to run.
TIMING = ("step_time_us_p50", "step_time_us_p99", "perception_time_us_p50", "perception_time_us_p99")


@pytest.fixture(scope="module")
def ray_local():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def without_timing(summaries: list[dict]) -> list[dict]:
    out = copy.deepcopy(summaries)
    for s in out:
        for c in s["controllers"]:
            for k in TIMING:
                c.pop(k)
    return out


def assert_same_sweep(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    assert np.array_equal(a["speeds"], b["speeds"])
    assert a["controllers"] == b["controllers"]
    assert without_timing(a["summaries"]) == without_timing(b["summaries"])
    for key in ("rmse_lateral_m", "rms_yaw_accel_radps2"):
        assert a[key].keys() == b[key].keys()
        for name in a[key]:
            assert np.array_equal(a[key][name], b[key][name], equal_nan=True), (key, name)
    assert a["completed"] == b["completed"]


def test_pickled_scenario_and_config_are_identical() -> None:
    sc = testbed.Scenario.builtin("double-lane-change", "full")
    back = pickle.loads(pickle.dumps(sc))
    assert back == sc and back is not sc
    assert np.array_equal(back.centerline, sc.centerline)
    assert back.reference()["curvature"].tobytes() == sc.reference()["curvature"].tobytes()
    cfg = testbed.SimConfig(perception="truth", seed=7, speed=1.25, reference_range_m=(-0.1, 3.0))
    assert pickle.loads(pickle.dumps(cfg)) == cfg
    with pytest.raises(LanempcError, match="pickled Scenario"):
        testbed.Scenario._from_state("{}")


def test_ray_sweep_equals_local(ray_local) -> None:
    # 4 speeds x 3 controllers = 12 runs (12 Ray tasks), truth perception
    # with noise and latency, so that the seed matters; the Scenario object
    # travels to the workers pickled.
    sc = testbed.Scenario.builtin("s-curve")
    cfg = testbed.SimConfig(
        perception="truth", seed=11, duration_s=3.0, noise_e_y_std_m=0.01, latency_s=0.03
    )
    speeds = [1.0, 1.25, 1.5, 1.75]
    names = ["mpc", "lqr", "pure_pursuit"]
    local = testbed.sweep(sc, speeds, names, cfg)
    # Equality needs deterministic runs: the MPC's interior-point solves have
    # a wall-clock budget, which a loaded machine could hit; these runs never
    # reach the solver (every step is the exact unconstrained optimum).
    for v in speeds:
        r = testbed.run(sc, "mpc", testbed.SimConfig(**{**cfg.__getnewargs_ex__()[1], "speed": v}))
        assert set(r["solve_status"]) == {"Unconstrained"}, set(r["solve_status"])
    seen = []
    on_ray = testbed.sweep(
        sc, speeds, names, cfg, progress=lambda d, t: seen.append((d, t)), backend="ray"
    )
    assert_same_sweep(local, on_ray)
    assert seen == [(i, 12) for i in range(1, 13)]
    assert on_ray["controllers"] == ["mpc", "lqr", "pure-pursuit"]
    # The seed is really in play: another seed gives other numbers.
    other = testbed.sweep(sc, speeds[:1], names[:1], testbed.SimConfig(
        perception="truth", seed=12, duration_s=3.0, noise_e_y_std_m=0.01, latency_s=0.03
    ), backend=backends.RayBackend())
    assert other["rmse_lateral_m"]["mpc"][0] != local["rmse_lateral_m"]["mpc"][0]


def test_backend_errors_before_any_run(ray_local) -> None:
    with pytest.raises(LanempcError, match="speeds must be finite"):
        testbed.sweep("curve", [1.0, -1.0], backend="ray")
    with pytest.raises(LanempcError, match="unknown controller"):
        testbed.sweep("curve", [1.0], ["mpc", "nope"], backend="ray")
    with pytest.raises(LanempcError, match="given twice"):
        testbed.sweep("curve", [1.0], ["pid", "PID"], backend="ray")
    with pytest.raises(LanempcError, match="backend must be"):
        testbed.sweep("curve", [1.0], backend="dask")
    with pytest.raises(LanempcError, match="num_cpus"):
        backends.RayBackend(num_cpus=0)


def test_local_backend_object_equals_compiled_loop() -> None:
    cfg = testbed.SimConfig(perception="truth", duration_s=2.0)
    a = testbed.sweep("curve", [1.0, 2.0], ["pid", "stanley"], cfg)
    b = testbed.sweep("curve", [1.0, 2.0], ["pid", "stanley"], cfg, backend=backends.LocalBackend())
    assert_same_sweep(a, b)
    assert all(math.isfinite(v) for v in b["rmse_lateral_m"]["pid"])


def test_ray_bench_roads_equals_local(ray_local) -> None:
    # 3 generated roads x 3 controllers = 9 Ray tasks. The baselines have no
    # wall-clock budget, so the runs are deterministic on a loaded machine.
    names = ["pid", "lqr", "pure_pursuit"]
    local = testbed.bench_roads(3, seed=40, controllers=names)
    on_ray = testbed.bench_roads(3, seed=40, controllers=names, backend="ray")
    assert on_ray == local
    assert [c["name"] for c in on_ray["controllers"]] == ["pid", "pure-pursuit", "lqr"]  # canonical order
    assert [r["seed"] for r in on_ray["roads"]] == [40, 41, 42]
    # The seeds are in play: other roads give other numbers.
    other = testbed.bench_roads(3, seed=43, controllers=names, backend=backends.RayBackend())
    assert other["controllers"][0]["rmse_lateral_m"] != local["controllers"][0]["rmse_lateral_m"]
    with pytest.raises(LanempcError, match="count"):
        testbed.bench_roads(0, backend="ray")
    with pytest.raises(LanempcError, match="given twice"):
        testbed.bench_roads(2, controllers=["pid", "PID"], backend="ray")
