"""PRE-MERGE STAND-IN for the ``lanempc`` Python API (tests of the car bridge only).

The real module (pyo3) is being written in parallel; until it lands on main, the
MAVLink parts of ``examples/mavlink/drive.py`` are tested against this small numpy
imitation of the few names it uses (PY_API.md): ``vehicle.VehicleParams``,
``vehicle.VehicleState``, ``vehicle.Path``, ``vehicle.KinematicBicycle``,
``mpc.Mpc``/``MpcConfig`` (here: pure pursuit), ``lane.PipelineConfig``,
``lane.LanePipeline``, ``lane.SynthConfig``, ``lane.SynthCamera``.
Delete this folder once the real API is merged.
"""

from . import lane, mpc, vehicle

__all__ = ["lane", "mpc", "vehicle"]
