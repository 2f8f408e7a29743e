"""Camera model, calibration and synthetic camera (re-exported by :mod:`lanempc.lane`).

Frames and units: pixels ``u`` right, ``v`` down, pixel centres at integer
coordinates (OpenCV); camera optical frame z forward, x right, y down (m);
vehicle frame ISO x forward, y left, z up (m, origin on the ground under the
rear axle); world poses ``(x, y, yaw)`` in m and rad (counter-clockwise).
Images are ``(H, W, 3)`` uint8 arrays, BGR by default (as ``cv2``), or
``(H, W)`` grey where stated.

- :class:`Camera`: pinhole intrinsics with OpenCV ``plumb_bob`` distortion,
  ROS ``camera_info`` YAML I/O (:meth:`Camera.from_camera_info`,
  :meth:`Camera.load`, :meth:`Camera.to_camera_info`, :meth:`Camera.save`),
  :meth:`Camera.project`, :meth:`Camera.unproject`,
  :meth:`Camera.undistort_points`; :func:`read_camera_info` for the whole file.
- :class:`CameraMount`: the camera's position and angles on the car, ground
  <-> pixel maps and the ground homography of the bird's-eye view.
- :class:`SynthConfig` and :class:`SynthCamera`: the synthetic camera of a
  flat road (lanekit::synth) with its ground truth
  (:meth:`SynthCamera.lane_truth`).
- Calibration (lanekit::calib): :func:`find_chessboard_corners`,
  :func:`calibrate` (chessboard photos -> :class:`Calibration`),
  :func:`calibrate_corners`, :func:`board_points`, and the ground-board
  extrinsics :func:`mount_from_ground_board` /
  :func:`ground_homography_from_board`.

Bad input raises :class:`lanempc.LanempcError` with a message naming the problem.
"""

from lanempc._lanempc import (
    MONOSIM_START_POSE,
    Calibration,
    Camera,
    CameraMount,
    SynthCamera,
    SynthConfig,
    board_points,
    calibrate,
    calibrate_corners,
    find_chessboard_corners,
    ground_homography_from_board,
    mount_from_ground_board,
    read_camera_info,
)

__all__: list[str] = [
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
