"""lanempc.lane (see the package docstring; filled in by the lane bindings)."""

from lanempc import _lane_camera
from lanempc._lane_camera import *  # noqa: F401,F403  (camera, calibration, synthetic camera)

__all__: list[str] = [
    # camera, calibration, synthetic camera (_lane_camera.__all__, listed out
    # so that mypy.stubtest sees them):
    "MONOSIM_START_POSE",
    "Calibration",
    "Camera",
    "CameraMount",
    "SynthCamera",
    "SynthConfig",
    "board_points",
    "calibrate",
    "calibrate_corners",
    "find_chessboard_corners",
    "ground_homography_from_board",
    "mount_from_ground_board",
    "read_camera_info",
]
assert set(_lane_camera.__all__) <= set(__all__)
