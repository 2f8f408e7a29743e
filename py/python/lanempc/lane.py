"""Lane detection: the lanekit pipeline and every stage function on numpy images.

Images are numpy ``uint8`` arrays, ``(H, W)`` grey or ``(H, W, 3)`` colour in
BGR order by default (as ``cv2.imread`` / ``cv2.VideoCapture`` give them);
colour functions take ``order="rgb"`` for RGB arrays. Stage functions follow
OpenCV's names and semantics (``resize(img, dsize)``, ``undistort(img, K,
dist)``, ``warp_perspective(img, H, dsize)``, ``gaussian_blur(img, ksize,
sigma)``...); differences are documented per function (e.g. ``threshold``
returns only the image). Bad input raises :class:`lanempc.LanempcError`.

The pipeline: ``LanePipeline(PipelineConfig.udacity_advanced()).process(frame,
speed)`` returns a :class:`LaneEstimate` in the ISO vehicle frame (x forward,
y left, metres, radians; offset/heading/curvature positive to the LEFT), and
keeps the last frame's stage images (``birds_eye``, ``binary``,
``intensity``, ``windows``...) as numpy arrays. C-contiguous frames are read
in place (no copy); the GIL is released while a frame is processed.

The camera model, calibration and synthetic camera are re-exported here from
:mod:`lanempc._lane_camera`.
"""

import math

import numpy as np

from lanempc import _lane_camera
from lanempc._lanempc import LanempcError
from lanempc._lanempc import Path as _Path
from lanempc._lane_camera import *  # noqa: F401,F403  (camera, calibration, synthetic camera)
from lanempc._lanempc import (
    LaneEstimate,
    LanePipeline,
    PipelineConfig,
    birds_eye_from_straight_road,
    color_channel,
    dilate,
    draw_overlay,
    erode,
    fit_poly,
    gaussian_blur,
    get_perspective_transform,
    histogram,
    morph_close,
    morph_open,
    resize,
    rotate,
    sliding_windows,
    threshold,
    to_gray,
    to_hls,
    to_hsv,
    undistort,
    warp_perspective,
)

__all__: list[str] = [
    "center_path",
    "PipelineConfig",
    "LanePipeline",
    "LaneEstimate",
    "resize",
    "rotate",
    "undistort",
    "warp_perspective",
    "get_perspective_transform",
    "to_hsv",
    "to_hls",
    "to_gray",
    "color_channel",
    "gaussian_blur",
    "threshold",
    "erode",
    "dilate",
    "morph_open",
    "morph_close",
    "histogram",
    "sliding_windows",
    "fit_poly",
    "draw_overlay",
    "birds_eye_from_straight_road",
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


def center_path(
    estimate: LaneEstimate,
    x: float = 0.0,
    y: float = 0.0,
    yaw: float = 0.0,
    length: float = 3.0,
    ds: float = 0.05,
    x0: float = 0.0,
) -> _Path:
    """The estimate's centre line as a world-frame ``vehicle.Path`` for a
    controller.

    The estimate is in the vehicle frame of the frame's time, origin on the
    ground under the REAR AXLE centre (x forward, y left, m). ``(x, y, yaw)``
    is that rear-axle pose in the world (m, m, rad counter-clockwise from
    +x); with the defaults the world frame is that vehicle frame. The line
    is sampled from ``x0`` m ahead over ``length`` m every ``ds`` m
    (``LaneEstimate.sample_center(length, ds, x0)``). Note: every controller
    here takes the car's state at its CoG, ``l_r`` ahead of the rear axle:
    ``VehicleState(x=x + l_r cos(yaw), y=y + l_r sin(yaw), yaw=yaw, ...)``.
    Raises ``LanempcError`` when the lane is lost (no centre line) or the
    sampling is invalid."""
    pts = np.asarray(estimate.sample_center(length, ds, x0))
    if len(pts) < 2:
        raise LanempcError(f"center_path: the estimate has no centre line (status {estimate.status!r})")
    c, s = math.cos(yaw), math.sin(yaw)
    world = np.column_stack([x + c * pts[:, 0] - s * pts[:, 1], y + s * pts[:, 0] + c * pts[:, 1]])
    return _Path(world)
