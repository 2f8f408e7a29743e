"""lanempc.testbed: closed-loop lane-keeping experiments (the ``testbed`` crate).

A CommonRoad single-track plant (the scenario's car) behind a steering servo,
a perception (ground truth, or the synthetic camera and the lane pipeline)
and any controller at 30 Hz, measured the way the seed measured it.

- :func:`scenarios` / :class:`Scenario`: the built-in roads (``straight``,
  ``curve``, ``lane-change``, ``double-lane-change``, ``s-curve``,
  ``monosim-track``) at 1:10 (``scale="tenth"``) or full size, and scenario
  files (TOML / JSON);
- :class:`SimConfig`: the closed-loop settings (keyword arguments with the Rust
  defaults; the camera in the loop by default, ``perception="truth"`` for the
  exact centre line);
- :func:`run`, :func:`compare`, :func:`sweep`, :func:`seed_experiment`:
  results as dicts of numpy arrays (one per CSV column of the ``testbed``
  command) plus ``"summary"``, the same dict as the command's JSON summary;
  :func:`sweep` runs here or on Ray (``backend="ray"``, see
  :mod:`lanempc.backends`).
- :func:`generate_road`: reproducible random roads from a seed (clothoid
  bends, chicanes, hairpins, loops, figure-eights; speed plans), as
  :class:`Scenario` objects (``to_toml()`` gives the scenario file);
- :func:`bench_roads`: every controller on generated roads, summarised as
  ``testbed bench-roads --json``, here or on Ray (``backend="ray"``); built
  from :func:`bench_road` (one
  controller on one road, a picklable dict) and :func:`bench_roads_summary`
  (the summary of any collection of those), so that any map gives the same
  result::

      runs = [tb.bench_road(s, c) for s in range(10) for c in tb.controllers()]
      assert tb.bench_roads_summary(runs) == tb.bench_roads(10)

- :func:`recovery_bound`: the lowest lateral RMSE any controller can reach
  on a straight-road scenario (from its initial offset) at a given RMS yaw
  acceleration, the yardstick of the seed's two metrics.

Units: SI (m, s, rad); world frame x east / y north, yaw counter-clockwise;
lateral errors ``e_y`` and heading errors positive to the LEFT. Bad input
raises :class:`lanempc.LanempcError` (with the valid names where a name was
wrong); a simulation that fails raises :class:`lanempc.SolverError`.

Example::

    from lanempc import testbed
    sc = testbed.Scenario.builtin("lane-change")
    cfg = testbed.SimConfig(perception="truth", duration_s=5.0)
    r = testbed.run(sc, "mpc", cfg)
    r["e_y"], r["summary"]["controllers"][0]["rmse_lateral_m"]
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from lanempc import _lanempc, backends
from lanempc._lanempc import (
    Controller,
    LanempcError,
    Scenario,
    SimConfig,
    bench_road,
    bench_roads_summary,
    compare,
    controller,
    controllers,
    generate_road,
    knob_names,
    recovery_bound,
    road_options,
    run,
    scenarios,
    seed_experiment,
    tuned_knobs,
)

__all__ = [
    "Controller",
    "Scenario",
    "SimConfig",
    "bench_road",
    "bench_roads",
    "bench_roads_summary",
    "compare",
    "controller",
    "controllers",
    "generate_road",
    "knob_names",
    "recovery_bound",
    "road_options",
    "run",
    "scenarios",
    "seed_experiment",
    "sweep",
    "tuned_knobs",
]


def _scenario(scenario: Scenario | str | os.PathLike[str]) -> Scenario:
    """A scenario argument resolved here (as the compiled functions do: a
    built-in name at 1:10, else a scenario file), so that workers elsewhere
    need neither the name table nor the file."""
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, (str, os.PathLike)):
        name = os.fspath(scenario)
        try:
            return Scenario.builtin(name)
        except LanempcError:
            if os.path.isfile(name) or name.lower().endswith((".toml", ".json")):
                return Scenario.load(name)
            raise
    raise LanempcError(
        "scenario must be a Scenario or a built-in name "
        f"({', '.join(scenarios())}) or a .toml/.json path, got {type(scenario).__name__}"
    )


def _sweep_cell(cell: tuple[Scenario, float, str, SimConfig]) -> dict[str, Any]:
    """One run of a sweep (a backend task): its one-row summary."""
    sc, speed, controller, config = cell
    summary: dict[str, Any] = _lanempc.sweep(sc, [speed], [controller], config)["summaries"][0]
    return summary


def _controller_kinds(names: Sequence[object]) -> list[str]:
    """Canonical controller names (``pure_pursuit`` -> ``pure-pursuit``), each
    checked: a LanempcError for none, an unknown one or one given twice."""
    if not names:
        raise LanempcError("controllers must name at least one controller")
    kinds: list[str] = []
    for n in names:
        if not isinstance(n, str):
            raise LanempcError("controllers must be a controller name or a sequence of names")
        knob_names(n)  # raises LanempcError naming the known controllers
        k = n.strip().lower().replace("_", "-")
        k = "pure-pursuit" if k == "purepursuit" else k
        if k in kinds:
            raise LanempcError(f"controller {n!r} is given twice")
        kinds.append(k)
    return kinds


def _nan(v: float | None) -> float:
    return math.nan if v is None else float(v)


def sweep(
    scenario: Scenario | str,
    speeds: Sequence[float] | npt.NDArray[np.float64],
    controllers: str | Sequence[str] | None = None,
    config: SimConfig | None = None,
    progress: Callable[[int, int], object] | None = None,
    *,
    backend: object = None,
) -> dict[str, Any]:
    """Sweeps constant speeds (m/s, each finite and > 0) x controllers on one
    scenario (default controllers: ``["mpc", "pid"]``; default config:
    ``SimConfig()``).

    ``backend``: ``None``/``"local"`` runs one run at a time in this process
    with the GIL released during each run; ``"ray"`` or a
    :class:`lanempc.backends.RayBackend` makes each run one Ray task (local
    Ray, or the cluster :func:`ray.init` connected to); any object with a
    ``map(fn, items, progress)`` method works too. Runs are deterministic
    given ``config.seed``: every backend returns the same result (only the
    wall-clock timing fields ``step_time_us_*`` / ``perception_time_us_*``
    of the summaries differ from run to run).

    ``progress(done, total)`` (if given) is called after every run
    (``total`` = len(speeds) x len(controllers)); an exception it raises (or
    Ctrl-C) stops the sweep.

    Returns ``{"speeds": float64 array (m/s), "controllers": [names],
    "summaries": one summary per speed (the schema of ``testbed sweep
    --json``), "rmse_lateral_m": {name: float64 array over speeds (m)},
    "rms_yaw_accel_radps2": {name: array (rad/s^2)}, "completed": {name:
    list of bool}}``.
    """
    b = backends.resolve(backend)
    if b is None:
        out: dict[str, Any] = _lanempc.sweep(scenario, speeds, controllers, config, progress)
        return out
    sc = _scenario(scenario)
    try:
        vs = [float(v) for v in speeds]
    except (TypeError, ValueError):
        raise LanempcError("speeds must be a sequence of numbers (m/s)") from None
    if not vs:
        raise LanempcError("speeds must hold at least one speed")
    names = ["mpc", "pid"] if controllers is None else controllers
    names = [names] if isinstance(names, str) else list(names)
    cfg = SimConfig() if config is None else config.copy()
    # Everything is checked here, before the first task starts (as the
    # compiled sweep does before its first run).
    for v in vs:
        if not (math.isfinite(v) and v > 0):
            raise LanempcError(f"speeds must be finite and > 0 m/s, got {v}")
        c = cfg.copy()
        c.speed = v
        c.validate()
    kinds = _controller_kinds(names)
    if progress is not None and not callable(progress):
        raise LanempcError("progress must be a callable progress(done, total) or None")
    cells = [(sc, v, k, cfg) for v in vs for k in kinds]
    rows = b.map(_sweep_cell, cells, progress)
    summaries = []
    for i in range(len(vs)):
        per_speed = rows[i * len(kinds) : (i + 1) * len(kinds)]
        s = dict(per_speed[0])
        s["controllers"] = [r["controllers"][0] for r in per_speed]
        summaries.append(s)
    by_name = [[s["controllers"][j] for s in summaries] for j in range(len(kinds))]
    canon = [row[0]["name"] for row in by_name]
    assert canon == kinds, (canon, kinds)
    return {
        "speeds": np.asarray(vs, dtype=np.float64),
        "controllers": canon,
        "summaries": summaries,
        "rmse_lateral_m": {
            n: np.array([_nan(c["rmse_lateral_m"]) for c in row]) for n, row in zip(canon, by_name)
        },
        "rms_yaw_accel_radps2": {
            n: np.array([_nan(c["rms_yaw_accel_radps2"]) for c in row])
            for n, row in zip(canon, by_name)
        },
        "completed": {n: [bool(c["completed"]) for c in row] for n, row in zip(canon, by_name)},
    }


def _bench_cell(
    cell: tuple[int, str, str, SimConfig | None, str | None, str | None],
) -> dict[str, Any]:
    """One run of the generated-road bench (a backend task)."""
    seed, controller, scale, config, kind, speed = cell
    return bench_road(seed, controller, scale, config, kind, speed)


def bench_roads(
    count: int,
    seed: int = 0,
    scale: str = "tenth",
    controllers: str | Sequence[str] | None = None,
    config: SimConfig | None = None,
    kind: str | None = None,
    speed: str | None = None,
    *,
    backend: object = None,
) -> dict[str, Any]:
    """Every controller (default: all five) on the ``count`` generated roads of
    seeds ``seed .. seed + count - 1`` at ``scale`` (``"tenth"`` or
    ``"full"``), optionally only roads of one ``kind`` (``"open"``, ``"loop"``,
    ``"figure-eight"``) or one ``speed`` profile (``"constant"``, ``"ramp"``,
    ``"curvature-limited"``); ground-truth perception unless ``config`` says
    otherwise. Returns the summary of ``testbed bench-roads --json``: per
    controller the completion rate and the median / p95 / mean / max of the
    lateral RMSE (m) and RMS yaw acceleration (rad/s^2) over the completed
    runs, and one row per road.

    ``backend``: ``None``/``"local"`` runs the compiled bench (rayon, GIL
    released); ``"ray"``, a :class:`lanempc.backends.RayBackend` or any object
    with ``map(fn, items, progress)`` makes each (road, controller) run one
    task (:func:`bench_road`) and summarises them with
    :func:`bench_roads_summary`: the same summary as the local bench, for
    runs that are deterministic (the baselines always; the MPC while no solve
    hits its wall-clock budget of one control period).
    """
    b = backends.resolve(backend)
    if b is None:
        out: dict[str, Any] = _lanempc.bench_roads(
            count, seed, scale, controllers, config, kind, speed
        )
        return out
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise LanempcError(f"count must be an integer >= 1, got {count!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise LanempcError(f"seed must be an integer >= 0, got {seed!r}")
    names = _lanempc.controllers() if controllers is None else controllers
    kinds = _controller_kinds([names] if isinstance(names, str) else list(names))
    # Checked here, before the first task: the road generator's options and
    # the config (a bad one fails the first road the same way).
    generate_road(seed, scale, kind, speed)
    if config is not None:
        config.validate()
    cells = [(s, k, scale, config, kind, speed) for s in range(seed, seed + count) for k in kinds]
    runs = b.map(_bench_cell, cells)
    summary: dict[str, Any] = bench_roads_summary(runs)
    return summary
