"""Type stub for the compiled module ``lanempc._lanempc``.

Checked against the compiled module by ``make test`` (``mypy.stubtest``).
Each area keeps its declarations between its own markers.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str

class LanempcError(ValueError):
    """Bad input (shape, dtype, range, configuration); base of every lanempc error."""

class SolverError(LanempcError, RuntimeError):
    """A solver or simulation failed on valid input."""

# ---- vehicle: begin ----------------------------------------------------------


# ---- vehicle: end ------------------------------------------------------------

# (spacer: keep the sections apart so that parallel edits merge cleanly)

# ---- mpc: begin --------------------------------------------------------------


# ---- mpc: end ----------------------------------------------------------------

# (spacer: keep the sections apart so that parallel edits merge cleanly)

# ---- lane: begin -------------------------------------------------------------


# ---- lane: end ---------------------------------------------------------------

# (spacer: keep the sections apart so that parallel edits merge cleanly)

# ---- camera: begin -----------------------------------------------------------

import os
from collections.abc import Sequence

from typing_extensions import final

MONOSIM_START_POSE: tuple[float, float, float]

@final
class Camera:
    """Pinhole camera with OpenCV plumb_bob distortion (px; optical frame z forward, x right, y down)."""

    def __new__(
        cls,
        K: npt.ArrayLike,
        dist: npt.ArrayLike | None = None,
        width: int = 640,
        height: int = 480,
    ) -> Camera: ...
    @staticmethod
    def pinhole(width: int, height: int, fx: float, fy: float, cx: float, cy: float) -> Camera: ...
    @staticmethod
    def from_camera_info(text: str) -> Camera: ...
    @staticmethod
    def load(path: str | os.PathLike[str]) -> Camera: ...
    def to_camera_info(self, name: str = "camera") -> str: ...
    def save(self, path: str | os.PathLike[str], name: str = "camera") -> None: ...
    @property
    def K(self) -> npt.NDArray[np.float64]: ...
    @property
    def dist(self) -> npt.NDArray[np.float64]: ...
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def fx(self) -> float: ...
    @property
    def fy(self) -> float: ...
    @property
    def cx(self) -> float: ...
    @property
    def cy(self) -> float: ...
    @property
    def skew(self) -> float: ...
    def project(self, points_cam: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def unproject(self, pixels: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def undistort_points(self, pixels: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def distort_points(self, pixels: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def scaled(self, width: int, height: int) -> Camera: ...
    def validate(self) -> None: ...

@final
class CameraMount:
    """Camera position (m, vehicle frame) and angles (rad: pitch down, yaw left, roll right side down)."""

    def __new__(
        cls,
        x: float = 0.25,
        y: float = 0.0,
        height: float = 0.15,
        roll: float = 0.0,
        pitch: float = 0.2617993877991494,
        yaw: float = 0.0,
    ) -> CameraMount: ...
    x: float
    y: float
    height: float
    roll: float
    pitch: float
    yaw: float
    def validate(self) -> None: ...
    def camera_to_vehicle(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def ground_to_pixel(self, camera: Camera, points: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def pixel_to_ground(self, camera: Camera, pixels: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def ground_homography(self, camera: Camera) -> npt.NDArray[np.float64]: ...

@final
class SynthConfig:
    """Synthetic camera and road configuration (m, rad, grey levels)."""

    def __new__(
        cls,
        *,
        camera: Camera | None = None,
        mount: CameraMount | None = None,
        sky: tuple[int, int, int] = ...,
        brightness: float = 1.0,
        sensor_noise_std: float = 0.0,
        seed: int = 0,
        road: str = "straight",
        radius: float = 20.0,
        road_start: float = ...,
        road_end: float = 100.0,
        path: npt.ArrayLike | None = None,
        lane_width: float = 0.8,
        marking_width: float = 0.05,
        edge_color: str = "white",
        edge_dashed: tuple[float, float] | None = None,
        center_color: str | None = None,
        center_dashed: tuple[float, float] | None = None,
        asphalt_gray: int = 80,
        noise_amplitude: int = 12,
    ) -> SynthConfig: ...
    @staticmethod
    def f1tenth_default() -> SynthConfig: ...
    @staticmethod
    def full_size_default() -> SynthConfig: ...
    @staticmethod
    def monosim() -> SynthConfig: ...
    camera: Camera
    mount: CameraMount
    sky: tuple[int, int, int]
    brightness: float
    sensor_noise_std: float
    seed: int
    road: str
    radius: float
    road_start: float
    road_end: float
    @property
    def path(self) -> npt.NDArray[np.float64] | None: ...
    @path.setter
    def path(self, value: npt.ArrayLike | None) -> None: ...
    lane_width: float
    marking_width: float
    edge_color: str
    edge_dashed: tuple[float, float] | None
    center_color: str | None
    center_dashed: tuple[float, float] | None
    asphalt_gray: int
    noise_amplitude: int
    def validate(self) -> None: ...

@final
class SynthCamera:
    """Renders a flat road seen from a world pose (x, y m; yaw rad)."""

    def __new__(cls, config: SynthConfig | None = None) -> SynthCamera: ...
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def config(self) -> SynthConfig: ...
    frame_index: int
    def set_brightness(self, brightness: float) -> None: ...
    def set_sensor_noise_std(self, std: float) -> None: ...
    def render(self, x: float, y: float, yaw: float, order: str = "bgr") -> npt.NDArray[np.uint8]: ...
    def lane_truth(self, x: float, y: float, yaw: float) -> dict[str, float]: ...
    def ground_point(self, u: int, v: int) -> tuple[float, float] | None: ...
    @property
    def center_line(self) -> npt.NDArray[np.float64]: ...
    @property
    def left_line(self) -> npt.NDArray[np.float64]: ...
    @property
    def right_line(self) -> npt.NDArray[np.float64]: ...

@final
class Calibration:
    """Result of calibrate / calibrate_corners (px; poses in the unit of square)."""

    @property
    def camera(self) -> Camera: ...
    @property
    def rms_px(self) -> float: ...
    @property
    def view_rms_px(self) -> npt.NDArray[np.float64]: ...
    @property
    def rejected(self) -> list[int]: ...
    @property
    def found(self) -> list[bool]: ...
    @property
    def corners(self) -> list[npt.NDArray[np.float64] | None]: ...
    @property
    def poses(self) -> list[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]] | None]: ...
    @property
    def iterations(self) -> int: ...
    @property
    def converged(self) -> bool: ...
    def to_camera_info(self, name: str = "camera") -> str: ...

def find_chessboard_corners(
    img: npt.NDArray[np.uint8],
    pattern: tuple[int, int] = ...,
    order: str = "bgr",
    subpix_window: int = 5,
    max_iter: int = 30,
    eps: float = 0.001,
) -> npt.NDArray[np.float64] | None: ...
def board_points(pattern: tuple[int, int] = ..., square: float = 1.0) -> npt.NDArray[np.float64]: ...
def calibrate(
    images: Sequence[npt.NDArray[np.uint8]],
    pattern: tuple[int, int] = ...,
    square: float = 1.0,
    order: str = "bgr",
    *,
    fix_k3: bool = False,
    fix_tangential: bool = False,
    fix_aspect: bool = False,
    max_iter: int = 100,
    tol: float = 1e-12,
    outlier_rms_factor: float = 3.0,
    min_views: int = 3,
) -> Calibration: ...
def calibrate_corners(
    corners: Sequence[npt.ArrayLike],
    image_size: tuple[int, int],
    pattern: tuple[int, int] = ...,
    square: float = 1.0,
    *,
    fix_k3: bool = False,
    fix_tangential: bool = False,
    fix_aspect: bool = False,
    max_iter: int = 100,
    tol: float = 1e-12,
    outlier_rms_factor: float = 3.0,
    min_views: int = 3,
) -> Calibration: ...
def mount_from_ground_board(
    camera: Camera, image_points: npt.ArrayLike, board_on_ground: npt.ArrayLike
) -> tuple[CameraMount, float]: ...
def ground_homography_from_board(
    camera: Camera, image_points: npt.ArrayLike, board_on_ground: npt.ArrayLike
) -> tuple[CameraMount, npt.NDArray[np.float64], float]: ...
def read_camera_info(text: str) -> dict[str, Any]: ...

# ---- camera: end -------------------------------------------------------------

# (spacer: keep the sections apart so that parallel edits merge cleanly)

# ---- testbed: begin ----------------------------------------------------------


# ---- testbed: end ------------------------------------------------------------
