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

from lanempc import _lane_camera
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
