"""The per-frame work of the lanempc ROS node, without ROS: frame -> lane
estimate -> controller -> command (used by the node and by :func:`replay`).

Frames: the lane estimate, the reference path and the predicted path are in
the vehicle frame of the camera frame's time (ISO: x forward, y left, m;
origin on the ground under the rear axle; yaw counter-clockwise, rad). The
controller sees the car at that origin with heading 0, so every controller
steers from the same picture the camera gave.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from lanempc import LanempcError, lane, mpc, vehicle
from lanempc.ros.convert import angular_z, check_convention

#: Controller names and their ``lanempc.mpc`` classes and config classes.
CONTROLLERS: dict[str, tuple[type, type]] = {
    "mpc": (mpc.Mpc, mpc.MpcConfig),
    "pid": (mpc.Pid, mpc.PidConfig),
    "stanley": (mpc.Stanley, mpc.StanleyConfig),
    "pure-pursuit": (mpc.PurePursuit, mpc.PurePursuitConfig),
    "lqr": (mpc.Lqr, mpc.LqrConfig),
}

#: Vehicle presets (``lanempc.vehicle.VehicleParams`` static constructors).
VEHICLES = ("f1tenth", "ford_escort", "bmw_320i", "vw_vanagon")

#: Lane-pipeline presets (``lanempc.lane.PipelineConfig`` static constructors).
PIPELINES = ("synthetic_f1tenth", "synthetic_full_size", "monosim", "udacity_advanced", "udacity_p1")


def controller_name(name: str) -> str:
    """The canonical controller name (``pure_pursuit``/``PurePursuit`` ->
    ``pure-pursuit``), or ``LanempcError`` naming the known ones."""
    k = name.strip().lower().replace("_", "-")
    k = "pure-pursuit" if k == "purepursuit" else k
    if k not in CONTROLLERS:
        raise LanempcError(f"unknown controller {name!r} (known: {', '.join(CONTROLLERS)})")
    return k


def vehicle_params(preset: str, **overrides: float) -> vehicle.VehicleParams:
    """A vehicle preset with some fields replaced (SI units, rad)."""
    if preset not in VEHICLES:
        raise LanempcError(f"unknown vehicle {preset!r} (known: {', '.join(VEHICLES)})")
    d = getattr(vehicle.VehicleParams, preset)().to_dict()
    d.update(overrides)
    p = vehicle.VehicleParams(**d)
    p.validate()
    return p


def pipeline_config(preset: str, **fields: Any) -> lane.PipelineConfig:
    """A lane-pipeline preset with some fields replaced."""
    if preset not in PIPELINES:
        raise LanempcError(f"unknown pipeline {preset!r} (known: {', '.join(PIPELINES)})")
    cfg = lane.PipelineConfig(preset, **fields)
    cfg.validate()
    return cfg


def config_fields(cfg: object) -> dict[str, Any]:
    """The public data fields of a lanempc config object (``name -> value``)."""
    out = {}
    for name in dir(type(cfg)):
        if name.startswith("_"):
            continue
        v = getattr(cfg, name)
        if not callable(v):
            out[name] = v
    return out


def apply_camera(
    pipe: lane.PipelineConfig,
    cam: lane.Camera,
    mount: lane.CameraMount | None = None,
    grid: tuple[float, float, float, float, float] | None = None,
) -> None:
    """Makes ``pipe`` see through ``cam`` (a ``CameraInfo``'s camera, scaled
    to the pipeline's input and working size):

    - undistortion with ``cam``'s distortion (when it has any);
    - the metric bird's-eye geometry from ``cam`` and ``mount`` (the camera's
      pose on the car: m, rad; see ``lane.CameraMount``), on ``grid``
      ``(x_near, x_far, y_left, y_right, px_per_m)`` (m ahead of the rear
      axle, m left, px/m). For a pipeline whose bird's-eye view is already
      metric ("mount" kind, e.g. ``synthetic_f1tenth``) ``mount`` and
      ``grid`` default to the preset's, so a ``CameraInfo`` alone replaces
      the preset's intrinsics. A "homography" pipeline (the photo presets)
      keeps its homography unless both ``mount`` and ``grid`` are given.

    Raises ``LanempcError`` for a camera, mount or grid the pipeline cannot
    use."""
    w, h = pipe.input_width, pipe.input_height
    if (cam.width, cam.height) != (w, h):
        cam = cam.scaled(w, h)
    if pipe.resize is not None:
        cam = cam.scaled(*pipe.resize)
    current = pipe.birds_eye_mount
    if current is not None or (mount is not None and grid is not None):
        if mount is None:
            mount = current[1]  # type: ignore[index]
        pipe.set_birds_eye_mount(cam, mount, grid)
    elif mount is not None:
        raise LanempcError(
            "this pipeline's bird's-eye view is a homography: a camera mount needs a "
            "grid (x_near, x_far, y_left, y_right, px_per_m) too"
        )
    if np.any(np.asarray(cam.dist) != 0.0):
        pipe.set_undistort(cam.K, cam.dist)
    else:
        pipe.set_undistort(None)


@dataclass
class Step:
    """What one frame produced (vehicle frame of the frame's time)."""

    #: The lane estimate of the frame.
    estimate: lane.LaneEstimate
    #: Whether the lane was good enough to steer by (``ok``, or ``one_side``
    #: when accepted).
    lane_ok: bool
    #: Steering angle commanded, rad (left positive); the last one held, or
    #: 0 after ``lost_timeout_s``, when the lane is not usable.
    steer: float
    #: Speed commanded, m/s (0 when the node stopped the car).
    speed: float
    #: ``Twist.angular.z`` under the node's convention.
    angular_z: float
    #: The controller's diagnostics, or None when it did not run.
    diagnostics: mpc.Diagnostics | None
    #: The centre line handed to the controller, ``(N, 2)`` m.
    center: npt.NDArray[np.float64]
    #: The controller's predicted path, ``(N, 3)`` ``[x, y, yaw]`` (m, rad);
    #: empty for controllers without a prediction.
    predicted: npt.NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))
    #: Wall-clock time of the lane pipeline and of the controller step, s.
    lane_time_s: float = 0.0
    step_time_s: float = 0.0


@dataclass
class CoreConfig:
    """Settings of :class:`LaneMpcCore` (each a ROS parameter of the node)."""

    controller: str = "mpc"
    #: Target speed, m/s (``Twist.linear.x``; the MPC's model speed too).
    speed: float = 1.5
    #: ``"yaw_rate"`` (standard) or ``"steering_angle"`` (the authors').
    steering_convention: str = "yaw_rate"
    #: Centre-line length handed to the controller, m, and its spacing, m.
    path_length: float = 3.0
    path_ds: float = 0.05
    #: Steer by a lane seen on one side only (``one_side``).
    accept_one_side: bool = True
    #: After this long (s) without a usable lane the command is a stop.
    lost_timeout_s: float = 0.5
    #: Control period used when frames carry no usable time stamps, s.
    default_dt: float = 1.0 / 30.0

    def validate(self) -> None:
        controller_name(self.controller)
        check_convention(self.steering_convention)
        for name in ("speed", "path_length", "path_ds", "default_dt"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise LanempcError(f"{name} must be finite and > 0, got {v}")
        if not (math.isfinite(self.lost_timeout_s) and self.lost_timeout_s >= 0):
            raise LanempcError(f"lost_timeout_s must be finite and >= 0, got {self.lost_timeout_s}")
        if self.path_ds * 4 > self.path_length:
            raise LanempcError("path_length must hold at least 4 points of path_ds")


class LaneMpcCore:
    """Frame -> lane estimate -> controller -> command.

    ``params``: the car (wheelbase for the yaw-rate convention and the
    controllers' models); ``pipeline``: the lane pipeline's config;
    ``controller_config``: the controller's config object (default: its
    defaults, the MPC's ``v_ref`` set to ``config.speed``).
    """

    def __init__(
        self,
        config: CoreConfig,
        params: vehicle.VehicleParams,
        pipeline: lane.PipelineConfig,
        controller_config: object | None = None,
    ) -> None:
        config.validate()
        self.config = config
        self.params = params
        self.controller_name = controller_name(config.controller)
        cls, cfg_cls = CONTROLLERS[self.controller_name]
        if controller_config is None:
            controller_config = (
                cfg_cls(v_ref=config.speed) if self.controller_name == "mpc" else cfg_cls()
            )
        self.controller_config = controller_config
        self.controller = cls(params, controller_config)
        self.pipeline = lane.LanePipeline(pipeline)
        self._last_t: float | None = None
        self._last_ok_t: float | None = None
        self._steer = 0.0

    def set_pipeline(self, pipeline: lane.PipelineConfig) -> None:
        """Replaces the lane pipeline (e.g. after a new CameraInfo)."""
        self.pipeline = lane.LanePipeline(pipeline)

    def step(
        self, frame: npt.ArrayLike, t: float, speed: float | None = None, yaw_rate: float | None = None
    ) -> Step:
        """Processes the frame taken at time ``t`` (s). ``speed`` (m/s) and
        ``yaw_rate`` (rad/s) are the measured ones (odometry) or None for the
        commanded speed and the yaw rate of the last command."""
        cfg = self.config
        dt = cfg.default_dt
        if self._last_t is not None and math.isfinite(t) and 0.0 < t - self._last_t < 1.0:
            dt = t - self._last_t
        self._last_t = t
        v = cfg.speed if speed is None else float(speed)
        t0 = time.perf_counter()
        est = self.pipeline.process(frame, speed=max(v, 0.0))
        lane_time = time.perf_counter() - t0
        ok = est.status == "ok" or (cfg.accept_one_side and est.status == "one_side")
        center = np.asarray(est.sample_center(cfg.path_length, cfg.path_ds), dtype=np.float64)
        ok = ok and center.shape[0] >= 4
        diag = None
        predicted = np.zeros((0, 3))
        step_time = 0.0
        out_speed = cfg.speed
        if ok:
            self._last_ok_t = t
            wz = angular_z(self._steer, v, self.params.wheelbase) if yaw_rate is None else yaw_rate
            state = vehicle.VehicleState(v=max(v, 0.0), yaw_rate=wz, steer=self._steer)
            path = vehicle.Path(center)
            t0 = time.perf_counter()
            cmd, diag = self.controller.step(state, path, dt)
            step_time = time.perf_counter() - t0
            self._steer = float(cmd.steer)
            predicted = self._predicted_path(path, diag)
        elif self._last_ok_t is None or t - self._last_ok_t > cfg.lost_timeout_s:
            self._steer = 0.0
            out_speed = 0.0
        wz_cmd = angular_z(self._steer, out_speed, self.params.wheelbase, cfg.steering_convention)
        return Step(est, ok, self._steer, out_speed, wz_cmd, diag, center, predicted, lane_time, step_time)

    def _predicted_path(self, path: vehicle.Path, diag: mpc.Diagnostics) -> npt.NDArray[np.float64]:
        """The MPC's predicted poses: the reference at each stage's arc length,
        moved by the predicted lateral and heading errors."""
        e_y = np.asarray(diag.predicted_e_y)
        e_psi = np.asarray(diag.predicted_e_psi)
        if e_y.size == 0 or not isinstance(self.controller, mpc.Mpc):
            return np.zeros((0, 3))
        c = self.controller.config
        v_stage, _ = self.controller.stage_profile()
        if c.discretization == "distance":
            lengths = np.full(e_y.size, c.ds)
        else:
            lengths = np.asarray(v_stage)[: e_y.size] * c.dt
        s0 = path.project(0.0, 0.0, 0.0).s
        out = np.empty((e_y.size, 3))
        for k, s in enumerate(s0 + np.cumsum(lengths)):
            p = path.sample(min(float(s), path.length))
            out[k] = (
                p.x - e_y[k] * math.sin(p.heading),
                p.y + e_y[k] * math.cos(p.heading),
                p.heading + e_psi[k],
            )
        return out

    def reset(self) -> None:
        """Forgets the lane track, the controller's state and the last command."""
        self.pipeline.reset()
        self.controller.reset()
        self._last_t = self._last_ok_t = None
        self._steer = 0.0
