"""A fake ArduPilot Rover on loopback UDP, for testing ``examples/mavlink/drive.py``.

It speaks MAVLink 2 with pymavlink as system 1 / component 1 (an autopilot of type
MAV_TYPE_GROUND_ROVER) and imitates what the bridge relies on:

* a 1 Hz HEARTBEAT (custom_mode = the Rover mode number);
* nothing streamed until asked: MAV_CMD_SET_MESSAGE_INTERVAL (param1 message id,
  param2 interval in us) starts VFR_HUD / ATTITUDE / LOCAL_POSITION_NED at that
  rate and is answered with COMMAND_ACK; MAV_CMD_DO_SET_MODE and
  MAV_CMD_COMPONENT_ARM_DISARM are acknowledged too; PARAM_REQUEST_READ of
  WP_SPEED is answered with PARAM_VALUE;
* RC_CHANNELS_OVERRIDE accepted only from system 255 (SYSID_MYGCS): 0 releases a
  channel, 65535 leaves it alone; overrides time out after 3 s (RC_OVERRIDE_TIME);
  released (or never overridden) channels read as the radio's trim (no pilot);
* SET_ATTITUDE_TARGET accepted in GUIDED with throttle not ignored: target speed =
  thrust x WP_SPEED, body yaw rate (FRD, clockwise positive) as the turn rate;
  a target older than 3 s stops the car.

The car is lanempc's kinematic bicycle (CommonRoad KS; state
[x, y, steer, v, yaw] in a world frame X east, Y north, yaw counter-clockwise from
east) behind a steering servo and a speed loop. Telemetry is reported in NED
(x north, y east, yaw clockwise from north; yaw rate clockwise positive), i.e. the
conversion the bridge has to undo. Everything that arrives is recorded with its
arrival time.
"""

from __future__ import annotations

import math
import os
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

MAV = mavutil.mavlink
GUIDED = 15  # ArduPilot Rover mode numbers
MANUAL = 0
HOLD = 4


@dataclass
class Received:
    """One message that arrived: time (s, monotonic), type, source ids, fields."""

    t: float
    kind: str
    src_system: int
    src_component: int
    fields: dict[str, Any]


@dataclass
class Channel:
    """PWM mapping of one channel (as in the bridge's RC config)."""

    channel: int
    min: int
    trim: int
    max: int
    reversed: bool = False

    def normalised(self, pwm: float) -> float:
        """PWM (us) to [-1, 1] (the inverse of the mapping drive.py documents)."""
        if pwm >= self.trim:
            u = (pwm - self.trim) / (self.max - self.trim)
        else:
            u = (pwm - self.trim) / (self.trim - self.min)
        u = max(-1.0, min(1.0, u))
        return -u if self.reversed else u


@dataclass
class RoverConfig:
    """What the fake car is: RC mapping (steering right-positive like ArduPilot),
    the road, the start pose (world ENU) and a few firmware parameters."""

    steering: Channel = field(default_factory=lambda: Channel(1, 1100, 1500, 1900))
    throttle: Channel = field(default_factory=lambda: Channel(3, 1100, 1500, 1900))
    max_steer: float = 0.4189  # rad at full steering deflection
    max_speed: float = 3.0  # m/s at full throttle
    wp_speed: float = 2.0  # WP_SPEED (m/s)
    road: tuple[str, float] = ("straight", 0.0)
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)  # X east, Y north, yaw (ENU)
    mode: int = MANUAL
    steer_tau: float = 0.05  # s, steering servo time constant
    speed_tau: float = 0.2  # s, speed loop time constant
    physics_dt: float = 0.005  # s

    @staticmethod
    def from_rc_json(d: dict[str, Any], **kw: Any) -> "RoverConfig":
        def ch(name: str, default: int) -> Channel:
            c = {k: v for k, v in d.get(name, {}).items() if k != "comment"}
            c.setdefault("channel", default)
            return Channel(**c)

        return RoverConfig(
            steering=ch("steering", 1),
            throttle=ch("throttle", 3),
            max_steer=float(d.get("max_steer", 0.4189)),
            max_speed=float(d.get("max_speed", 3.0)),
            **kw,
        )


def road_offset(road: tuple[str, float], X: float, Y: float) -> float:
    """Signed distance (m, left positive) of world point (X, Y) from the centre of
    ``road``: ``("straight", _)`` is ``Y = 0`` along +X; ``("arc", R)`` the circle
    through the origin heading +X with signed radius R (centre (0, R))."""
    kind, r = road
    if kind == "straight":
        return Y
    return math.copysign(1.0, r) * (abs(r) - math.hypot(X, Y - r))


class FakeRover(threading.Thread):
    """The fake vehicle, running in a thread; ``stop()`` ends it."""

    def __init__(self, port: int, cfg: RoverConfig, lanempc: Any) -> None:
        super().__init__(name="fake-rover", daemon=True)
        self.cfg = cfg
        self.conn = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{port}", source_system=1, source_component=1
        )
        vehicle = lanempc.vehicle
        self.params = vehicle.VehicleParams.f1tenth()
        self.model = vehicle.KinematicBicycle(self.params)
        self.wheelbase = float(self.params.wheelbase)
        x, y, yaw = cfg.start
        self.x = np.array([x, y, 0.0, 0.0, yaw], dtype=np.float64)  # KS state
        self.mode = cfg.mode
        self.intervals: dict[int, float] = {}  # message id -> interval (s)
        self.next_send: dict[int, float] = {}
        self.streaming = True
        self.nan_position = False
        self.reported_speed: Optional[float] = None  # VFR_HUD.groundspeed override
        self.lock = threading.Lock()
        self.received: list[Received] = []
        self.truth: list[tuple[float, float, float, float, float, float]] = []  # t,X,Y,yaw,v,offset
        self.rc: dict[int, int] = {}  # overridden channel -> PWM
        self.t_rc = -math.inf
        self.guided_target: Optional[tuple[float, float, float]] = None  # (t, v, r_left)
        self._halt = threading.Event()
        self.t0 = time.monotonic()
        self.error: Optional[BaseException] = None

    # ---- public ------------------------------------------------------------------

    def stop(self) -> None:
        self._halt.set()
        self.join(timeout=2.0)
        self.conn.close()

    def stop_streaming(self) -> None:
        """Stop every telemetry stream (heartbeats go on): stale telemetry."""
        self.streaming = False

    def send_nan_position(self) -> None:
        """Report a NaN position from now on (a broken estimator)."""
        self.nan_position = True

    def report_speed(self, v: Optional[float]) -> None:
        """Report this groundspeed (m/s) in VFR_HUD from now on (None: the true
        speed): absurd telemetry such as 1e30."""
        self.reported_speed = v

    def messages(self, kind: str) -> list[Received]:
        with self.lock:
            return [m for m in self.received if m.kind == kind]

    def lateral_offset(self, X: float, Y: float) -> float:
        """Signed distance (m, left positive) of the rear axle from the road centre."""
        return road_offset(self.cfg.road, X, Y)

    # ---- loop --------------------------------------------------------------------

    def run(self) -> None:
        try:
            self._run()
        except BaseException as e:  # noqa: BLE001 - reported to the test
            self.error = e

    def _run(self) -> None:
        next_hb = time.monotonic()
        t_phys = time.monotonic()
        while not self._halt.is_set():
            now = time.monotonic()
            if now >= next_hb:
                self.conn.mav.heartbeat_send(
                    MAV.MAV_TYPE_GROUND_ROVER,
                    MAV.MAV_AUTOPILOT_ARDUPILOTMEGA,
                    MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                    self.mode,
                    MAV.MAV_STATE_ACTIVE,
                )
                # 1 Hz as ArduPilot; 10 Hz until the GCS is heard, so that a bridge
                # that starts listening late connects without waiting a second.
                next_hb = now + (1.0 if self.received else 0.1)
            while True:
                msg = self.conn.recv_match(blocking=False)
                if msg is None:
                    break
                self._handle(msg, time.monotonic())
            while t_phys + self.cfg.physics_dt <= now:
                t_phys += self.cfg.physics_dt
                self._physics(t_phys)
            if self.streaming:
                self._stream(now)
            time.sleep(0.001)

    def _handle(self, msg: Any, now: float) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return
        rec = Received(now, kind, msg.get_srcSystem(), msg.get_srcComponent(), msg.to_dict())
        with self.lock:
            self.received.append(rec)
        if kind == "COMMAND_LONG":
            self._command(msg)
        elif kind == "RC_CHANNELS_OVERRIDE":
            if msg.get_srcSystem() != 255:  # ArduPilot: only from SYSID_MYGCS
                return
            for ch in range(1, 9):
                v = getattr(msg, f"chan{ch}_raw")
                if v == 0:
                    self.rc.pop(ch, None)
                elif v != 65535:
                    self.rc[ch] = v
            self.t_rc = now
        elif kind == "SET_ATTITUDE_TARGET":
            if self.mode != GUIDED or (msg.type_mask & 64):
                return
            thrust = max(-1.0, min(1.0, msg.thrust))
            self.guided_target = (now, thrust * self.cfg.wp_speed, -msg.body_yaw_rate)
        elif kind == "PARAM_REQUEST_READ":
            pid = msg.param_id
            if pid == "WP_SPEED":
                self.conn.mav.param_value_send(
                    b"WP_SPEED", self.cfg.wp_speed, MAV.MAV_PARAM_TYPE_REAL32, 1, 0
                )

    def _command(self, msg: Any) -> None:
        result = MAV.MAV_RESULT_ACCEPTED
        if msg.command == MAV.MAV_CMD_SET_MESSAGE_INTERVAL:
            mid, us = int(msg.param1), msg.param2
            if us > 0:
                self.intervals[mid] = us * 1e-6
                self.next_send[mid] = time.monotonic()
            else:
                self.intervals.pop(mid, None)
        elif msg.command == MAV.MAV_CMD_DO_SET_MODE:
            self.mode = int(msg.param2)
        elif msg.command == MAV.MAV_CMD_COMPONENT_ARM_DISARM:
            pass
        else:
            result = MAV.MAV_RESULT_UNSUPPORTED
        self.conn.mav.command_ack_send(msg.command, result)

    def _targets(self, now: float) -> tuple[float, float]:
        """(steer rad left positive, speed m/s) the firmware would aim for."""
        c = self.cfg
        if self.mode == GUIDED:
            g = self.guided_target
            if g is None or now - g[0] > 3.0:
                return 0.0, 0.0
            _, v, r = g
            steer = math.atan(r * self.wheelbase / v) if abs(v) > 0.05 else 0.0
            return max(-c.max_steer, min(c.max_steer, steer)), v
        if now - self.t_rc > 3.0:  # RC_OVERRIDE_TIME
            self.rc.clear()
        ps = self.rc.get(c.steering.channel, c.steering.trim)
        pt = self.rc.get(c.throttle.channel, c.throttle.trim)
        # ArduPilot steering input is positive to the right.
        steer = -c.steering.normalised(ps) * c.max_steer
        speed = c.throttle.normalised(pt) * c.max_speed
        return steer, speed

    def _physics(self, t: float) -> None:
        c = self.cfg
        steer_t, v_t = self._targets(t)
        x = self.x
        rate = max(-self.params.steer_rate_max, min(self.params.steer_rate_max, (steer_t - x[2]) / c.steer_tau))
        acc = (v_t - x[3]) / c.speed_tau
        self.x = np.asarray(self.model.step(x, np.array([rate, acc]), c.physics_dt), dtype=np.float64)
        X, Y, yaw, v = float(self.x[0]), float(self.x[1]), float(self.x[4]), float(self.x[3])
        with self.lock:
            self.truth.append((t, X, Y, yaw, v, self.lateral_offset(X, Y)))

    def yaw_rate(self) -> float:
        """Left-positive yaw rate of the KS model (rad/s)."""
        return float(self.x[3] * math.tan(self.x[2]) / self.wheelbase)

    def _stream(self, now: float) -> None:
        for mid, period in list(self.intervals.items()):
            if now < self.next_send.get(mid, 0.0):
                continue
            self.next_send[mid] = max(self.next_send.get(mid, now) + period, now)
            X, Y, yaw, v = float(self.x[0]), float(self.x[1]), float(self.x[4]), float(self.x[3])
            north, east = (math.nan, math.nan) if self.nan_position else (Y, X)
            yaw_ned = (math.pi / 2 - yaw + math.pi) % (2 * math.pi) - math.pi
            ms = int((now - self.t0) * 1000)
            if mid == MAV.MAVLINK_MSG_ID_VFR_HUD:
                heading = int(round(math.degrees(yaw_ned))) % 360
                gs = abs(v) if self.reported_speed is None else self.reported_speed
                self.conn.mav.vfr_hud_send(abs(v), gs, heading, 0, 0.0, 0.0)
            elif mid == MAV.MAVLINK_MSG_ID_ATTITUDE:
                self.conn.mav.attitude_send(ms, 0.0, 0.0, yaw_ned, 0.0, 0.0, -self.yaw_rate())
            elif mid == MAV.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
                vn, ve = v * math.sin(yaw), v * math.cos(yaw)
                self.conn.mav.local_position_ned_send(ms, north, east, 0.0, vn, ve, 0.0)
