#!/usr/bin/env python3
"""Lane keeping on a real car: camera -> lanempc lane pipeline -> MPC -> ArduPilot Rover.

A companion-computer program (camera + Jetson-class computer + Pixhawk running
ArduPilot Rover, connected over MAVLink). Every camera frame goes through
``lanempc.lane.LanePipeline``; the detected centre line (vehicle frame, x forward,
y left) is the reference path of a ``lanempc.mpc`` controller, whose steering and
speed command goes to the car either

* ``--mode rc``: as ``RC_CHANNELS_OVERRIDE`` (steering on channel 1, throttle on
  channel 3, PWM mapping from a JSON file; the car in MANUAL or ACRO), or
* ``--mode guided``: as ``SET_ATTITUDE_TARGET`` with type mask 163 (body yaw rate
  and thrust; ArduPilot Rover turns the thrust into a target speed, thrust x
  WP_SPEED) in GUIDED mode.

Fail safe: telemetry outside the car's physical range, the vehicle's heartbeat
lost for ``--heartbeat-loss-s``, telemetry older than ``--stale-s``, no camera
frame for ``--frame-timeout-s``, lanes not seen (status, geometric plausibility
and frame-to-frame consistency: ``LaneGate``) for ``--lost-frames`` consecutive
frames, or an exception -> neutral command at once (centred steering, neutral
throttle; zero speed and zero yaw rate in GUIDED) for ``--neutral-s``, then
release (every override channel 0: control goes back to the RC transmitter).
It resumes only after the faults have been clear for ``--recover-s`` and stays
released after ``--max-faults`` fail safes within 60 s. The overrides are also
released on normal exit, on Ctrl-C (SIGINT) and on SIGTERM. Malformed MAVLink is
dropped (``rover_link.Link.recv``). Every cycle is logged to a CSV file.

Conventions (as everywhere in lanempc): SI units, radians; vehicle frame x forward,
y left; steering, yaw rate and lateral offset positive to the LEFT. MAVLink uses
NED (x north, y east, z down) and body FRD (yaw rate positive clockwise seen from
above): the conversions are in :func:`ned_to_enu_pose`, :func:`ned_yaw_rate_to_left`
and :func:`left_yaw_rate_to_ned`.

Run ``python drive.py --help`` for every option; README.md next to this file has
the wiring and the ArduPilot parameters.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import signal
import sys
import threading
import time
import traceback
from dataclasses import dataclass, field
from typing import Any, Callable, Optional

import numpy as np

# The bridge's own modules live next to this file.
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
# Re-exported names (RC_*, the frame conversions, Telemetry) are part of what
# tests and users reach as drive.X.
from rover_link import (  # noqa: E402,F401
    MAV,
    RC_IGNORE,
    RC_RELEASE,
    TYPE_MASK_YAW_RATE_THRUST,
    Link,
    Telemetry,
    TelemetryLimits,
    bicycle_yaw_rate,
    enu_to_ned_pose,
    left_yaw_rate_to_ned,
    ned_to_enu_pose,
    ned_yaw_rate_to_left,
    speed_to_thrust,
    wrap_angle,
)
from safety import (  # noqa: E402,F401
    ACTIVE,
    IDLE,
    NEUTRAL,
    RELEASED,
    Failsafe,
    LaneContinuity,
    LaneGeometry,
    LaneGeometryLimits,
    lane_geometry_problem,
)

EXIT_OK = 0
EXIT_ERROR = 1
EXIT_NO_VEHICLE = 2
EXIT_SIGINT = 130
EXIT_SIGTERM = 143


# --------------------------------------------------------------------------------------
# PWM mapping (RC_CHANNELS_OVERRIDE)
# --------------------------------------------------------------------------------------


@dataclass
class ChannelMap:
    """One RC channel: ``channel`` (1..8), PWM ``min`` < ``trim`` < ``max`` (us) and
    ``reversed``. A normalised input u in [-1, 1] maps linearly to [trim, max] for
    u >= 0 and to [min, trim] for u < 0 (negated first when reversed)."""

    channel: int
    min: int = 1100
    trim: int = 1500
    max: int = 1900
    reversed: bool = False

    def validate(self, name: str) -> None:
        if not (isinstance(self.channel, int) and 1 <= self.channel <= 8):
            raise ValueError(f"{name}.channel must be an integer 1..8, got {self.channel!r}")
        for k in ("min", "trim", "max"):
            v = getattr(self, k)
            if not (isinstance(v, int) and 800 <= v <= 2200):
                raise ValueError(f"{name}.{k} must be an integer PWM in [800, 2200] us, got {v!r}")
        if not (self.min < self.trim < self.max):
            raise ValueError(
                f"{name}: need min < trim < max, got {self.min}, {self.trim}, {self.max}"
            )

    def to_pwm(self, u: float) -> int:
        """PWM (us, an integer within [min, max]) for normalised input u."""
        if not math.isfinite(u):
            return self.trim
        u = max(-1.0, min(1.0, u))
        if self.reversed:
            u = -u
        pwm = self.trim + u * (self.max - self.trim if u >= 0 else self.trim - self.min)
        return int(max(self.min, min(self.max, round(pwm))))

    def from_pwm(self, pwm: float) -> float:
        """Inverse of :meth:`to_pwm`: normalised input in [-1, 1]."""
        if pwm >= self.trim:
            u = (pwm - self.trim) / (self.max - self.trim)
        else:
            u = (pwm - self.trim) / (self.trim - self.min)
        u = max(-1.0, min(1.0, u))
        return -u if self.reversed else u


@dataclass
class RcConfig:
    """PWM mapping of the car (read from JSON, see ``rc_config.json``).

    Steering: ArduPilot's steering input is positive to the RIGHT (PWM above trim
    turns right when the channel is not reversed), so the normalised steering input
    is ``-steer / max_steer`` with ``steer`` left-positive (rad). Throttle: the
    normalised input is ``speed / max_speed`` (m/s at full throttle), clipped to
    [0, 1] unless ``allow_reverse``.
    """

    steering: ChannelMap = field(default_factory=lambda: ChannelMap(channel=1))
    throttle: ChannelMap = field(default_factory=lambda: ChannelMap(channel=3))
    max_steer: float = 0.4189
    max_speed: float = 3.0
    allow_reverse: bool = False

    def validate(self) -> None:
        self.steering.validate("steering")
        self.throttle.validate("throttle")
        if self.steering.channel == self.throttle.channel:
            raise ValueError("steering and throttle must be on different channels")
        if not (math.isfinite(self.max_steer) and self.max_steer > 0):
            raise ValueError(f"max_steer must be > 0 rad, got {self.max_steer}")
        if not (math.isfinite(self.max_speed) and self.max_speed > 0):
            raise ValueError(f"max_speed must be > 0 m/s, got {self.max_speed}")

    @staticmethod
    def from_dict(d: dict[str, Any]) -> "RcConfig":
        known = {"steering", "throttle", "max_steer", "max_speed", "allow_reverse", "comment"}
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"unknown keys in RC config: {sorted(unknown)}")

        def chan(name: str, default_channel: int) -> ChannelMap:
            c = dict(d.get(name, {}))
            c.pop("comment", None)
            bad = set(c) - {"channel", "min", "trim", "max", "reversed"}
            if bad:
                raise ValueError(f"unknown keys in RC config '{name}': {sorted(bad)}")
            c.setdefault("channel", default_channel)
            return ChannelMap(**c)

        cfg = RcConfig(
            steering=chan("steering", 1),
            throttle=chan("throttle", 3),
            max_steer=float(d.get("max_steer", 0.4189)),
            max_speed=float(d.get("max_speed", 3.0)),
            allow_reverse=bool(d.get("allow_reverse", False)),
        )
        cfg.validate()
        return cfg

    @staticmethod
    def load(path: str) -> "RcConfig":
        with open(path, encoding="utf-8") as f:
            return RcConfig.from_dict(json.load(f))

    def steer_pwm(self, steer: float) -> int:
        """Steering PWM for a front-wheel angle (rad, left positive)."""
        return self.steering.to_pwm(-steer / self.max_steer)

    def throttle_pwm(self, speed: float) -> int:
        """Throttle PWM for a speed (m/s)."""
        u = speed / self.max_speed if math.isfinite(speed) else 0.0
        if not self.allow_reverse:
            u = max(0.0, u)
        return self.throttle.to_pwm(u)

    def channels(self, steer_pwm: int, throttle_pwm: int) -> list[int]:
        """chan1..chan8 of an override: steering and throttle set, the others
        ``RC_IGNORE`` (UINT16_MAX: left alone)."""
        ch = [RC_IGNORE] * 8
        ch[self.steering.channel - 1] = steer_pwm
        ch[self.throttle.channel - 1] = throttle_pwm
        return ch



# --------------------------------------------------------------------------------------
# lanempc integration (the only place that touches the lanempc API)
# --------------------------------------------------------------------------------------


def make_vehicle_params(args: argparse.Namespace) -> Any:
    """``lanempc.vehicle.VehicleParams`` preset named by ``--vehicle``."""
    from lanempc import vehicle

    return getattr(vehicle.VehicleParams, args.vehicle)()


def make_pipeline(args: argparse.Namespace) -> Any:
    """``lanempc.lane.LanePipeline`` from the ``--pipeline`` preset."""
    from lanempc import lane

    return lane.LanePipeline(getattr(lane.PipelineConfig, args.pipeline)())


CONTROLLERS = {
    "mpc": ("Mpc", "MpcConfig"),
    "pid": ("Pid", "PidConfig"),
    "stanley": ("Stanley", "StanleyConfig"),
    "pure_pursuit": ("PurePursuit", "PurePursuitConfig"),
    "lqr": ("Lqr", "LqrConfig"),
}


def make_controller(args: argparse.Namespace, params: Any) -> Any:
    """The ``--controller`` of ``lanempc.mpc`` for these vehicle parameters, with
    its default configuration (the MPC's reference speed set to ``--speed``)."""
    from lanempc import mpc

    cls_name, cfg_name = CONTROLLERS[args.controller]
    cfg = mpc.MpcConfig(v_ref=args.speed) if args.controller == "mpc" else getattr(mpc, cfg_name)()
    return getattr(mpc, cls_name)(params, cfg)


def estimate_to_path(estimate: Any, args: argparse.Namespace) -> Any:
    """Reference path in the vehicle frame (x forward, y left, m) from a lane
    estimate's centre line."""
    from lanempc import vehicle

    pts = np.asarray(estimate.sample_center(args.path_length, args.path_ds), dtype=np.float64)
    return vehicle.Path(pts)


def make_state(speed: float, yaw_rate: float, steer: float) -> Any:
    """``lanempc.vehicle.VehicleState`` at the origin of the vehicle frame."""
    from lanempc import vehicle

    return vehicle.VehicleState(v=speed, yaw_rate=yaw_rate, steer=steer)


def controller_step(controller: Any, state: Any, path: Any, dt: float) -> tuple[float, Optional[float]]:
    """One controller step: ``(steer rad left positive, speed m/s or None)``."""
    cmd, _diag = controller.step(state, path, dt)
    return float(cmd.steer), (None if cmd.speed is None else float(cmd.speed))


def parse_road(spec: str) -> tuple[str, float]:
    """``--synth-road``: ``straight`` (centre line y = 0 along +X) or ``arc:R``
    (through the origin heading +X, signed radius R m, positive = turning left)."""
    if spec == "straight":
        return "straight", 0.0
    if spec.startswith("arc:"):
        r = float(spec[4:])
        if not (math.isfinite(r) and 1.0 <= abs(r) <= 1e4):
            raise ValueError(f"--synth-road arc:R needs 1 m <= |R| <= 10 km, got {r}")
        return "arc", r
    raise ValueError(f"--synth-road must be 'straight' or 'arc:R', got {spec!r}")


def make_synth_camera(args: argparse.Namespace) -> Any:
    """``lanempc.lane.SynthCamera`` rendering the ``--synth-road`` road (world frame
    X east, Y north, m) with the ``--synth-preset`` camera."""
    from lanempc import lane

    kind, radius = parse_road(args.synth_road)
    cfg = getattr(lane.SynthConfig, args.synth_preset)()
    if kind == "straight":
        cfg.road, cfg.road_start, cfg.road_end = "straight", -5.0, 500.0
    else:
        # Nearly a full circle (no overlap), starting 2 m behind the origin.
        cfg.road, cfg.radius = "curve", radius
        cfg.road_start, cfg.road_end = -2.0, 2.0 * math.pi * abs(radius) - 2.5
    return lane.SynthCamera(cfg)


def render_synth(camera: Any, x: float, y: float, yaw: float) -> np.ndarray:
    """Render a BGR frame from the world pose (X east m, Y north m, yaw rad CCW)."""
    return np.asarray(camera.render(x, y, yaw))


def estimate_geometry(estimate: Any) -> LaneGeometry:
    """The rear-axle lane geometry a ``LaneEstimate`` claims."""
    return LaneGeometry(
        width=float(estimate.lane_width),
        offset=float(estimate.offset),
        heading=float(estimate.heading),
        curvature=float(estimate.curvature),
    )


class LaneGate:
    """Decides whether a lane estimate may steer the car: its status (``ok``, or
    ``one_side`` with ``accept_one_side``), a geometry a real lane can have
    (:func:`safety.lane_geometry_problem`) and consistency with the previous
    frame given the car's motion (:class:`safety.LaneContinuity`). Random-noise
    frames fail at least one of them (tests/python/test_drive_safety.py)."""

    def __init__(self, pipeline: Any, accept_one_side: bool) -> None:
        cfg = pipeline.config
        self.pipeline = pipeline
        self.accept_one_side = accept_one_side
        self.limits = LaneGeometryLimits(
            width_min=float(cfg.lane_width_min),
            width_max=float(cfg.lane_width_max),
            max_curvature=float(cfg.max_curvature),
        )
        self.continuity = LaneContinuity()

    def reset(self) -> None:
        self.continuity.reset()

    def problem(self, estimate: Any, dt: float, speed: float, yaw_rate: float) -> str:
        """Why ``estimate`` must not be used ("" when it may). ``dt`` (s) since the
        previous frame, ``speed`` (m/s), ``yaw_rate`` (rad/s, left positive)."""
        status = str(estimate.status)
        usable = status == "ok" or (self.accept_one_side and status == "one_side")
        geom = estimate_geometry(estimate) if status in ("ok", "one_side") else None
        jump = self.continuity.check(geom, dt, speed, yaw_rate)
        if not usable:
            return status
        assert geom is not None
        return lane_geometry_problem(geom, self.limits, line_fill(self.pipeline)) or jump


def lane_problem(estimate: Any, pipeline: Any, accept_one_side: bool) -> str:
    """One frame's verdict of a fresh :class:`LaneGate` (no continuity check)."""
    return LaneGate(pipeline, accept_one_side).problem(estimate, 0.0, 0.0, 0.0)


def line_fill(pipeline: Any) -> float:
    """Fraction of the valid bird's-eye pixels the threshold kept (0..1): painted
    lines cover a few percent of the road, texture noise much more."""
    binary = np.asarray(pipeline.binary)
    valid = np.asarray(pipeline.valid_mask)
    n = int(np.count_nonzero(valid))
    return float(np.count_nonzero(binary[valid > 0])) / n if n else 1.0


# --------------------------------------------------------------------------------------
# Frame sources
# --------------------------------------------------------------------------------------


class FrameSlot:
    """Latest frame from the source thread (older unprocessed frames are dropped)."""

    def __init__(self) -> None:
        self.cond = threading.Condition()
        self.frame: Optional[np.ndarray] = None
        self.index = -1
        self.t = 0.0
        self.taken = -1
        self.dropped = 0
        self.finished = False
        self.error: Optional[BaseException] = None

    def put(self, frame: np.ndarray) -> None:
        with self.cond:
            if self.index > self.taken:
                self.dropped += 1
            self.index += 1
            self.frame = frame
            self.t = time.monotonic()
            self.cond.notify_all()

    def take(self, timeout: float) -> Optional[tuple[int, float, np.ndarray]]:
        with self.cond:
            if self.index <= self.taken and not self.finished and self.error is None:
                self.cond.wait(timeout)
            if self.error is not None:
                raise RuntimeError("frame source failed") from self.error
            if self.index > self.taken and self.frame is not None:
                self.taken = self.index
                return self.index, self.t, self.frame
            return None

    def finish(self, error: Optional[BaseException] = None) -> None:
        with self.cond:
            self.finished = True
            self.error = error
            self.cond.notify_all()


class FrameSource(threading.Thread):
    """Reads frames in a thread: from ``cv2.VideoCapture`` (a device index paces
    itself; a file is paced at ``fps``) or from a render callback at ``fps``."""

    def __init__(self, slot: FrameSlot, fps: float, read: Callable[[], Optional[np.ndarray]], paced: bool) -> None:
        super().__init__(name="frames", daemon=True)
        self.slot, self.fps, self.read, self.paced = slot, fps, read, paced
        self.stop_event = threading.Event()

    def run(self) -> None:
        period = 1.0 / self.fps
        next_t = time.monotonic()
        try:
            while not self.stop_event.is_set():
                if self.paced:
                    delay = next_t - time.monotonic()
                    if delay > 0 and self.stop_event.wait(delay):
                        break
                    next_t = max(next_t + period, time.monotonic() - period)
                frame = self.read()
                if frame is None:
                    self.slot.finish()
                    return
                self.slot.put(frame)
            self.slot.finish()
        except BaseException as e:  # noqa: BLE001 - handed to the main loop
            self.slot.finish(e)


def open_video(spec: str, args: argparse.Namespace) -> tuple[Callable[[], Optional[np.ndarray]], bool, Any]:
    """``cv2.VideoCapture`` on a device index (``"0"``) or a file/URL. Returns
    ``(read, paced, capture)``: files are paced at ``--fps`` by the source thread."""
    import cv2

    is_device = spec.isdigit()
    cap = cv2.VideoCapture(int(spec)) if is_device else cv2.VideoCapture(spec)
    if not cap.isOpened():
        raise RuntimeError(f"cannot open video source {spec!r}")
    if is_device:
        if args.width:
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, args.width)
        if args.height:
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, args.height)
        cap.set(cv2.CAP_PROP_FPS, args.fps)

    def read() -> Optional[np.ndarray]:
        ok, frame = cap.read()
        return frame if ok else None

    return read, not is_device, cap



# --------------------------------------------------------------------------------------
# The program
# --------------------------------------------------------------------------------------

LOG_FIELDS = [
    "t_s",
    "frame",
    "lane_status",
    "lane_check",
    "offset_m",
    "heading_rad",
    "steer_cmd_rad",
    "speed_cmd_mps",
    "yaw_rate_cmd_radps",
    "pwm_steer_us",
    "pwm_throttle_us",
    "speed_mps",
    "yaw_rate_radps",
    "telemetry_age_s",
    "lost_frames",
    "failsafe_state",
    "failsafe_reason",
    "sent",
]


class Driver:
    """The control loop: frames -> lane estimate -> controller -> MAVLink command."""

    def __init__(self, args: argparse.Namespace, link: Link) -> None:
        self.args = args
        self.link = link
        self.rc = RcConfig.load(args.rc_config) if args.mode == "rc" else None
        self.params = make_vehicle_params(args)
        self.wheelbase = float(self.params.wheelbase)
        self.max_steer = args.max_steer if args.max_steer is not None else float(
            getattr(self.params, "steer_max", 0.4189)
        )
        if self.rc is not None and args.max_steer is None:
            self.max_steer = min(self.max_steer, self.rc.max_steer)
        self.pipeline = make_pipeline(args)
        self.gate = LaneGate(self.pipeline, args.accept_one_side)
        self.controller = make_controller(args, self.params)
        self.fs = Failsafe(
            args.neutral_s,
            args.recover_frames,
            args.no_recover,
            recover_s=args.recover_s,
            max_faults=args.max_faults,
        )
        self.stop_reason = ""
        self.lost = 0
        self.steer = 0.0
        self.speed_cmd = 0.0
        self.last_send = -math.inf
        self.sent = 0
        self.t_last_frame: Optional[float] = None
        self.need_position = args.source == "synth"
        self.log_file = open(args.log, "w", newline="", encoding="utf-8")
        self.log = csv.DictWriter(self.log_file, fieldnames=LOG_FIELDS)
        self.log.writeheader()
        self.t0 = time.monotonic()
        self.wp_speed = args.wp_speed

    # ---- commands -------------------------------------------------------------------

    def send_drive(self, steer: float, speed: float) -> dict[str, Any]:
        """Send a drive command; returns the logged command fields."""
        steer = max(-self.max_steer, min(self.max_steer, steer))
        if self.rc is not None:
            ps, pt = self.rc.steer_pwm(steer), self.rc.throttle_pwm(speed)
            self.link.rc_override(self.rc.channels(ps, pt))
            out = {"pwm_steer_us": ps, "pwm_throttle_us": pt, "yaw_rate_cmd_radps": ""}
        else:
            r = bicycle_yaw_rate(speed, steer, self.wheelbase)
            self.link.attitude_target(left_yaw_rate_to_ned(r), speed_to_thrust(speed, self.wp_speed))
            out = {"pwm_steer_us": "", "pwm_throttle_us": "", "yaw_rate_cmd_radps": r}
        self.last_send = time.monotonic()
        self.sent += 1
        return {"steer_cmd_rad": steer, "speed_cmd_mps": speed, **out}

    def send_neutral(self) -> dict[str, Any]:
        """Centred steering and neutral throttle (RC: trim PWM), or zero speed and
        zero yaw rate (GUIDED)."""
        if self.rc is not None:
            ps, pt = self.rc.steering.trim, self.rc.throttle.trim
            self.link.rc_override(self.rc.channels(ps, pt))
            out = {"pwm_steer_us": ps, "pwm_throttle_us": pt, "yaw_rate_cmd_radps": ""}
        else:
            self.link.attitude_target(0.0, 0.0)
            out = {"pwm_steer_us": "", "pwm_throttle_us": "", "yaw_rate_cmd_radps": 0.0}
        self.last_send = time.monotonic()
        self.sent += 1
        return {"steer_cmd_rad": 0.0, "speed_cmd_mps": 0.0, **out}

    def send_release(self) -> dict[str, Any]:
        """RC: every override channel 0 (released to the radio), sent three times
        (MAVLink is lossy). GUIDED: nothing to release (Rover stops by itself after
        3 s without targets); HOLD mode with --failsafe-hold."""
        if self.rc is not None:
            for _ in range(3):
                self.link.rc_release()
                time.sleep(0.02)
            return {"pwm_steer_us": 0, "pwm_throttle_us": 0}
        if self.args.failsafe_hold:
            self.link.set_mode("HOLD")
        return {}

    # ---- loop -----------------------------------------------------------------------

    def cycle(self, item: Optional[tuple[int, float, np.ndarray]]) -> None:
        a = self.args
        now = time.monotonic()
        row: dict[str, Any] = {k: "" for k in LOG_FIELDS}
        speed, yaw_rate = self.link.telemetry.state()
        age = self.link.telemetry.age(self.need_position, now)
        lanes_seen: Optional[bool] = None
        est: Any = None
        if item is not None:
            index, t_frame, frame = item
            est = self.pipeline.process(frame, speed)
            dt_frame = t_frame - self.t_last_frame if self.t_last_frame is not None else 0.0
            problem = self.gate.problem(est, dt_frame, speed, yaw_rate)
            self.t_last_frame = t_frame
            lanes_seen = not problem
            row.update(frame=index, lane_status=str(est.status), lane_check=problem)
            self.lost = 0 if lanes_seen else self.lost + 1
            if lanes_seen:
                row.update(offset_m=float(est.offset), heading_rad=float(est.heading))
        if self.link.rx_error is not None:
            raise RuntimeError("MAVLink receiver failed") from self.link.rx_error
        trigger = self.fault(now, age)
        transition = self.fs.update(now, trigger, lanes_seen)
        new_cmd = False
        if self.fs.state == ACTIVE and lanes_seen:
            if transition == "engage":
                self.controller.reset()
                self.steer = 0.0
            path = estimate_to_path(est, a)
            state = make_state(speed, yaw_rate, self.steer)
            steer, v = controller_step(self.controller, state, path, 1.0 / a.fps)
            self.steer = steer if math.isfinite(steer) else 0.0
            self.speed_cmd = a.speed if v is None or not math.isfinite(v) else min(v, a.speed)
            new_cmd = True
        keepalive_due = now - self.last_send >= 1.0 / a.keepalive_hz
        sent = ""
        if self.fs.state == ACTIVE and (new_cmd or keepalive_due):
            row.update(self.send_drive(self.steer, self.speed_cmd))
            sent = "drive" if new_cmd else "keepalive"
        elif self.fs.state == NEUTRAL and (item is not None or keepalive_due or transition):
            row.update(self.send_neutral())
            sent = "neutral"
        elif transition == "release":
            row.update(self.send_release())
            sent = "release"
        row.update(
            t_s=now - self.t0,
            speed_mps=speed,
            yaw_rate_radps=yaw_rate,
            telemetry_age_s=age if math.isfinite(age) else "",
            lost_frames=self.lost,
            failsafe_state=self.fs.state,
            failsafe_reason=self.fs.reason or trigger,
            sent=sent,
        )
        self.log.writerow(row)
        self.log_file.flush()

    def fault(self, now: float, age: float) -> str:
        """The fail-safe condition that holds now ("" when none), most serious first."""
        a = self.args
        tel = self.link.telemetry
        bad = tel.implausible()
        if bad:
            return "telemetry_implausible"
        if tel.heartbeat_age(now) > a.heartbeat_loss_s:
            return "heartbeat_lost"
        if age > a.stale_s:
            return "telemetry_stale"
        if self.t_last_frame is None or now - self.t_last_frame > a.frame_timeout_s:
            return "no_frames" if self.t_last_frame is not None else "no_frames_yet"
        if self.lost >= a.lost_frames:
            return "lanes_lost"
        return ""

    def shutdown(self, reason: str) -> None:
        """Neutral (if commanding) for --neutral-s, then release; always releases."""
        now = time.monotonic()
        self.fs.force(now, reason)
        if self.fs.state == NEUTRAL:
            end = now + self.args.neutral_s
            while time.monotonic() < end:
                row = self.send_neutral()
                self._log_event("neutral", reason, row)
                time.sleep(min(0.1, 1.0 / self.args.fps))
        self.fs.state, self.fs.reason = RELEASED, reason
        if self.rc is not None:
            row = self.send_release()
        else:
            for _ in range(3):
                self.link.attitude_target(0.0, 0.0)
                time.sleep(0.02)
            row = {"steer_cmd_rad": 0.0, "speed_cmd_mps": 0.0, "yaw_rate_cmd_radps": 0.0}
            if self.args.failsafe_hold:
                self.link.set_mode("HOLD")
        self._log_event("release", reason, row)

    def _log_event(self, sent: str, reason: str, fields: dict[str, Any]) -> None:
        row: dict[str, Any] = {k: "" for k in LOG_FIELDS}
        row.update(fields)
        row.update(
            t_s=time.monotonic() - self.t0,
            failsafe_state=self.fs.state,
            failsafe_reason=reason,
            sent=sent,
            lost_frames=self.lost,
        )
        self.log.writerow(row)
        self.log_file.flush()


def build_parser() -> argparse.ArgumentParser:
    here = os.path.dirname(os.path.abspath(__file__))
    p = argparse.ArgumentParser(
        prog="drive.py",
        description=(
            "Lane keeping with lanempc on an ArduPilot Rover over MAVLink: camera frames -> "
            "lane pipeline -> MPC -> RC_CHANNELS_OVERRIDE or GUIDED SET_ATTITUDE_TARGET, "
            "with a fail safe (neutral, then release) and a CSV log of every cycle. "
            "Units: SI (m, s, rad); steering and yaw rate positive to the left."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    g = p.add_argument_group("MAVLink connection")
    g.add_argument("--connect", default="/dev/ttyACM0",
                   help="pymavlink connection string: a serial device (/dev/ttyACM0, /dev/ttyTHS1), "
                        "udpin:HOST:PORT (listen) or udpout:HOST:PORT (send to)")
    g.add_argument("--baud", type=int, default=115200, help="serial baud rate (bit/s; ignored for UDP)")
    g.add_argument("--source-system", type=int, default=255,
                   help="our MAVLink system id; ArduPilot accepts RC overrides only from SYSID_MYGCS (255)")
    g.add_argument("--source-component", type=int, default=190,
                   help="our MAVLink component id (190 = MAV_COMP_ID_MISSIONPLANNER)")
    g.add_argument("--heartbeat-timeout", type=float, default=10.0,
                   help="how long to wait for the vehicle's heartbeat (s)")
    g.add_argument("--telemetry-hz", type=float, default=50.0,
                   help="rate requested with MAV_CMD_SET_MESSAGE_INTERVAL for VFR_HUD, ATTITUDE "
                        "(and LOCAL_POSITION_NED with --source synth) (Hz)")

    g = p.add_argument_group("command")
    g.add_argument("--mode", choices=["rc", "guided"], default="rc",
                   help="rc: RC_CHANNELS_OVERRIDE (car in MANUAL/ACRO); guided: SET_ATTITUDE_TARGET "
                        "yaw rate + thrust (car in GUIDED)")
    g.add_argument("--rc-config", default=os.path.join(here, "rc_config.json"),
                   help="JSON PWM mapping for --mode rc (channels, min/trim/max us, reversed, "
                        "max_steer rad, max_speed m/s)")
    g.add_argument("--wp-speed", type=float, default=2.0,
                   help="ArduPilot WP_SPEED (m/s) for --mode guided: thrust = speed / WP_SPEED; "
                        "read from the vehicle with --read-wp-speed")
    g.add_argument("--read-wp-speed", action="store_true",
                   help="read WP_SPEED from the vehicle (PARAM_REQUEST_READ) instead of --wp-speed")
    g.add_argument("--set-mode", default=None,
                   help="request this flight mode at start (e.g. MANUAL, ACRO, GUIDED); default: "
                        "GUIDED with --mode guided, unchanged with --mode rc")
    g.add_argument("--arm", action="store_true", help="arm the vehicle at start")
    g.add_argument("--failsafe-hold", action="store_true",
                   help="--mode guided: also switch to HOLD when the fail safe releases and on exit")
    g.add_argument("--speed", type=float, default=1.0, help="target speed (m/s); caps the controller's")
    g.add_argument("--max-steer", type=float, default=None,
                   help="steering limit (rad); default: the vehicle preset's steer_max (and the RC "
                        "config's max_steer in rc mode, whichever is smaller)")
    g.add_argument("--keepalive-hz", type=float, default=2.0,
                   help="resend the last command at least this often when frames stall (Hz); "
                        "ArduPilot drops RC overrides after RC_OVERRIDE_TIME (3 s) and GUIDED "
                        "targets after 3 s")

    g = p.add_argument_group("camera")
    g.add_argument("--source", choices=["camera", "synth"], default="camera",
                   help="camera: cv2.VideoCapture(--camera); synth: lanempc's synthetic camera "
                        "rendered at the pose the vehicle reports (LOCAL_POSITION_NED + ATTITUDE)")
    g.add_argument("--camera", default="0", help="cv2.VideoCapture source: device index or file/URL")
    g.add_argument("--fps", type=float, default=30.0,
                   help="camera rate (Hz): files and the synthetic camera are paced at it; the "
                        "controller's dt is 1/fps")
    g.add_argument("--width", type=int, default=0, help="capture width (px) for a device (0: driver default)")
    g.add_argument("--height", type=int, default=0, help="capture height (px) for a device (0: driver default)")
    g.add_argument("--synth-road", default="straight",
                   help="synthetic road in the local frame (X east, Y north): 'straight' (centre line "
                        "Y = 0 along +X) or 'arc:R' (through the origin heading +X, radius R m, "
                        "positive = turning left)")
    g.add_argument("--synth-preset", default="f1tenth_default",
                   help="lanempc.lane.SynthConfig preset of the synthetic camera")

    g = p.add_argument_group("lane keeping")
    g.add_argument("--pipeline", default="synthetic_f1tenth",
                   help="lanempc.lane.PipelineConfig preset (its camera geometry must match the car's)")
    g.add_argument("--vehicle", default="f1tenth", help="lanempc.vehicle.VehicleParams preset")
    g.add_argument("--controller", choices=sorted(CONTROLLERS),
                   default="mpc", help="lanempc.mpc controller")
    g.add_argument("--path-length", type=float, default=4.0,
                   help="length of the reference path sampled from the lane estimate (m); at least the "
                        "MPC horizon (20 stages x 0.15 m by default); past the bird's-eye view the "
                        "estimate's arc is extrapolated")
    g.add_argument("--path-ds", type=float, default=0.1, help="spacing of the reference path points (m)")
    g.add_argument("--accept-one-side", action=argparse.BooleanOptionalAction, default=True,
                   help="count a lane seen on one side only (status one_side) as seen")

    g = p.add_argument_group("fail safe")
    g.add_argument("--lost-frames", type=int, default=5,
                   help="fail safe after this many consecutive frames without lanes")
    g.add_argument("--stale-s", type=float, default=0.15,
                   help="fail safe when telemetry is older than this (s; at least 3 telemetry periods)")
    g.add_argument("--heartbeat-loss-s", type=float, default=1.5,
                   help="fail safe when the vehicle's 1 Hz HEARTBEAT is older than this (s; > 1)")
    g.add_argument("--telemetry-max-speed", type=float, default=None,
                   help="largest plausible groundspeed (m/s; default 1.5 x the --vehicle top speed); "
                        "beyond it the telemetry is a fault")
    g.add_argument("--telemetry-max-yaw-rate", type=float, default=None,
                   help="largest plausible |yaw rate| (rad/s; default 1.5 x the kinematic yaw rate at "
                        "top speed and full lock, at least 2)")
    g.add_argument("--frame-timeout-s", type=float, default=1.0,
                   help="fail safe when no camera frame arrived for this long (s)")
    g.add_argument("--neutral-s", type=float, default=0.25,
                   help="how long the fail safe sends the neutral command before releasing (s)")
    g.add_argument("--recover-frames", type=int, default=5,
                   help="after a fail safe, resume commanding after this many consecutive good frames")
    g.add_argument("--recover-s", type=float, default=1.0,
                   help="after a fail safe, resume only once every fault has been clear this long (s)")
    g.add_argument("--max-faults", type=int, default=3,
                   help="after this many fail safes within 60 s, stay released (no flapping)")
    g.add_argument("--no-recover", action="store_true", help="stay released after a fail safe")

    g = p.add_argument_group("run")
    g.add_argument("--duration", type=float, default=None,
                   help="stop this long after connecting (s; default: until Ctrl-C, SIGTERM or the end of a video file)")
    g.add_argument("--log", default=None,
                   help="CSV log of every cycle (default: drive-YYYYmmdd-HHMMSS.csv in the working directory)")
    g.add_argument("--quiet", action="store_true", help="no status lines on stderr")
    return p


def telemetry_limits(args: argparse.Namespace) -> TelemetryLimits:
    """The physical range of the telemetry: from the options, else from the
    ``--vehicle`` preset (top speed, steering limit, wheelbase)."""
    p = make_vehicle_params(args)
    d = TelemetryLimits.for_car(float(p.v_max), float(p.steer_max), float(p.wheelbase))
    return TelemetryLimits(
        args.telemetry_max_speed if args.telemetry_max_speed is not None else d.max_speed,
        args.telemetry_max_yaw_rate if args.telemetry_max_yaw_rate is not None else d.max_yaw_rate,
    )


def validate_args(args: argparse.Namespace) -> None:
    checks = [
        (args.fps > 0, "--fps must be > 0 Hz"),
        (args.telemetry_hz > 0, "--telemetry-hz must be > 0 Hz"),
        (args.keepalive_hz >= 1.0, "--keepalive-hz must be >= 1 Hz"),
        (args.lost_frames >= 1, "--lost-frames must be >= 1"),
        (args.stale_s >= 3.0 / args.telemetry_hz if args.telemetry_hz > 0 else False,
         "--stale-s must be >= 3 telemetry periods (3 / --telemetry-hz)"),
        (args.heartbeat_loss_s > 1.0, "--heartbeat-loss-s must be > 1 s (heartbeats come at 1 Hz)"),
        (args.telemetry_max_speed is None or args.telemetry_max_speed > 0, "--telemetry-max-speed must be > 0"),
        (args.telemetry_max_yaw_rate is None or args.telemetry_max_yaw_rate > 0,
         "--telemetry-max-yaw-rate must be > 0"),
        (args.recover_s >= 0, "--recover-s must be >= 0 s"),
        (args.max_faults >= 1, "--max-faults must be >= 1"),
        (args.frame_timeout_s > 0, "--frame-timeout-s must be > 0 s"),
        (args.neutral_s >= 0, "--neutral-s must be >= 0 s"),
        (args.recover_frames >= 1, "--recover-frames must be >= 1"),
        (math.isfinite(args.speed) and args.speed >= 0, "--speed must be >= 0 m/s"),
        (args.wp_speed > 0, "--wp-speed must be > 0 m/s"),
        (args.path_length > 0 and args.path_ds > 0, "--path-length and --path-ds must be > 0 m"),
        (args.duration is None or args.duration > 0, "--duration must be > 0 s"),
    ]
    for ok, msg in checks:
        if not ok:
            raise SystemExit(f"drive.py: error: {msg}")
    if args.source == "synth":
        parse_road(args.synth_road)


def main(argv: Optional[list[str]] = None) -> int:
    args = build_parser().parse_args(argv)
    validate_args(args)
    if args.log is None:
        args.log = time.strftime("drive-%Y%m%d-%H%M%S.csv")

    def say(msg: str) -> None:
        if not args.quiet:
            print(f"drive.py: {msg}", file=sys.stderr, flush=True)

    stop = {"reason": ""}

    def on_signal(signum: int, _frame: Any) -> None:
        stop["reason"] = "sigint" if signum == signal.SIGINT else "sigterm"

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    link = Link(args.connect, args.baud, args.source_system, args.source_component,
                limits=telemetry_limits(args))
    say(f"waiting for the vehicle on {args.connect} ...")
    if not link.wait_vehicle(args.heartbeat_timeout, lambda: bool(stop["reason"])):
        say("no vehicle heartbeat")
        link.close()
        if stop["reason"]:
            return EXIT_SIGINT if stop["reason"] == "sigint" else EXIT_SIGTERM
        return EXIT_NO_VEHICLE
    say(f"vehicle sysid {link.target_system} compid {link.target_component} type {link.vehicle_type}")
    link.start()

    driver: Optional[Driver] = None
    source: Optional[FrameSource] = None
    code = EXIT_OK
    reason = "exit"
    try:
        wanted = [MAV.MAVLINK_MSG_ID_VFR_HUD, MAV.MAVLINK_MSG_ID_ATTITUDE]
        if args.source == "synth":
            wanted.append(MAV.MAVLINK_MSG_ID_LOCAL_POSITION_NED)
        for mid in wanted:
            res = link.set_message_interval(mid, args.telemetry_hz)
            if res != MAV.MAV_RESULT_ACCEPTED:
                say(f"SET_MESSAGE_INTERVAL({mid}) not accepted (result {res}); continuing")
        if args.mode == "guided" and args.read_wp_speed:
            v = link.read_param("WP_SPEED")
            if v is None or not v > 0:
                raise RuntimeError(f"could not read a positive WP_SPEED (got {v})")
            args.wp_speed = v
            say(f"WP_SPEED = {v} m/s")
        mode = args.set_mode or ("GUIDED" if args.mode == "guided" else None)
        if mode:
            res = link.set_mode(mode)
            say(f"set mode {mode}: result {res}")
        if args.arm:
            say(f"arm: result {link.arm()}")

        driver = Driver(args, link)
        slot = FrameSlot()
        if args.source == "synth":
            cam = make_synth_camera(args)
            tel = link.telemetry

            def read_synth() -> Optional[np.ndarray]:
                x, y, yaw = tel.pose_enu()
                return render_synth(cam, x, y, yaw)

            source = FrameSource(slot, args.fps, read_synth, paced=True)
        else:
            read, paced, _cap = open_video(args.camera, args)
            source = FrameSource(slot, args.fps, read, paced=paced)
        source.start()
        t_end = None if args.duration is None else time.monotonic() + args.duration
        tick = min(0.02, 0.5 / args.keepalive_hz)  # fault detection within one tick
        last_status = 0.0
        while True:
            if stop["reason"]:
                reason = stop["reason"]
                code = EXIT_SIGINT if reason == "sigint" else EXIT_SIGTERM
                break
            if t_end is not None and time.monotonic() >= t_end:
                reason = "duration"
                break
            item = slot.take(tick)
            if item is None and slot.finished and slot.error is None:
                reason = "end_of_video"
                break
            driver.cycle(item)
            if time.monotonic() - last_status > 1.0:
                last_status = time.monotonic()
                say(f"state {driver.fs.state} {driver.fs.reason} lost {driver.lost} sent {driver.sent}")
    except BaseException as e:  # noqa: BLE001 - every failure ends in the fail safe
        traceback.print_exc()
        reason, code = f"exception: {type(e).__name__}", EXIT_ERROR
    finally:
        if source is not None:
            source.stop_event.set()
        try:
            if driver is not None:
                driver.shutdown(reason)
                driver.log_file.close()
            elif args.mode == "rc":
                for _ in range(3):
                    link.rc_release()
        finally:
            say(f"stopped ({reason}); overrides released")
            link.close()
    return code


if __name__ == "__main__":
    sys.exit(main())
