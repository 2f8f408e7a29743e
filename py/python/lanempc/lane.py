"""lanempc.lane (see the package docstring; filled in by the lane bindings)."""

from lanempc import _lane_camera
from lanempc._lane_camera import *  # noqa: F401,F403  (camera, calibration, synthetic camera)

__all__: list[str] = [*_lane_camera.__all__]
