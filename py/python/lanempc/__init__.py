"""lanempc: lane-keeping research testbed (bicycle models, LTV-MPC, lane detection).

The compiled core lives in the private module ``lanempc._lanempc``; this package
re-exports its public API in four submodules:

- :mod:`lanempc.vehicle`: vehicle parameters and presets, bicycle models,
  Ackermann geometry, reference paths;
- :mod:`lanempc.mpc`: the LTV-MPC and the PID, Stanley, pure-pursuit and LQR
  baselines;
- :mod:`lanempc.lane`: the lane pipeline and its stage functions on numpy
  images, the camera model, calibration and the synthetic camera;
- :mod:`lanempc.testbed`: scenarios, closed-loop runs, sweeps and metrics.

Units are SI (metres, seconds, radians); the vehicle frame is x forward, y
left; lateral offsets, yaw and steering are positive to the left.

Errors: :class:`LanempcError` (a ``ValueError``) for bad input and as the base
of every lanempc exception; :class:`SolverError` (a ``LanempcError`` and a
``RuntimeError``) when a solver or simulation fails on valid input.
"""

from lanempc._lanempc import LanempcError, SolverError, __version__
from lanempc import lane, mpc, testbed, vehicle

__all__ = [
    "LanempcError",
    "SolverError",
    "__version__",
    "lane",
    "mpc",
    "testbed",
    "vehicle",
]
