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
- :func:`generate_road`: reproducible random roads from a seed (clothoid
  bends, chicanes, hairpins, loops, figure-eights; speed plans), as
  :class:`Scenario` objects (``to_toml()`` gives the scenario file);
- :func:`bench_roads`: every controller on generated roads, summarised as
  ``testbed bench-roads --json``; built from :func:`bench_road` (one
  controller on one road, a picklable dict) and :func:`bench_roads_summary`
  (the summary of any collection of those), so that any map gives the same
  result::

      runs = [tb.bench_road(s, c) for s in range(10) for c in tb.controllers()]
      assert tb.bench_roads_summary(runs) == tb.bench_roads(10)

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

from lanempc._lanempc import (
    Scenario,
    SimConfig,
    bench_road,
    bench_roads,
    bench_roads_summary,
    compare,
    controllers,
    generate_road,
    knob_names,
    road_options,
    run,
    scenarios,
    seed_experiment,
    sweep,
    tuned_knobs,
)

__all__ = [
    "Scenario",
    "SimConfig",
    "bench_road",
    "bench_roads",
    "bench_roads_summary",
    "compare",
    "controllers",
    "generate_road",
    "knob_names",
    "road_options",
    "run",
    "scenarios",
    "seed_experiment",
    "sweep",
    "tuned_knobs",
]
