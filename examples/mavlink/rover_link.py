"""MAVLink side of the car bridge (``drive.py``): frames, telemetry, the link.

* Pure frame conversions between MAVLink (NED, body FRD: yaw rate clockwise
  positive) and lanempc's conventions (world X east / Y north, yaw
  counter-clockwise; vehicle frame x forward, y left; everything lateral positive
  to the LEFT).
* :class:`Telemetry`: the latest vehicle telemetry with reception times, checked
  against the car's physical range (:class:`TelemetryLimits`); implausible values
  are not used and are reported as a fault.
* :class:`Link`: a pymavlink connection as a ground station (system id 255), with
  a receiver thread that drops malformed MAVLink and a 1 Hz GCS heartbeat.
"""

from __future__ import annotations

import collections
import math
import os
import select
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, Optional

# pymavlink reads this at import time: use MAVLink 2 (ArduPilot's default).
os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

MAV = mavutil.mavlink

#: ``RC_CHANNELS_OVERRIDE`` chan1..chan8: 0 releases the channel back to the RC
#: radio (ArduPilot then uses the transmitter again).
RC_RELEASE = 0
#: ``RC_CHANNELS_OVERRIDE`` chan1..chan8: UINT16_MAX means "ignore this field"
#: (keep whatever the channel had). For chan9..chan18, 0 and UINT16_MAX both mean
#: ignore and UINT16_MAX - 1 releases; this program never overrides chan9..18 and
#: sends 0 (ignore) there.
RC_IGNORE = 65535
#: ``SET_ATTITUDE_TARGET.type_mask``: 163 = 0b1010_0011 = attitude ignored (128)
#: + bit 5 (32) + body roll rate ignored (1) + body pitch rate ignored (2); body
#: yaw rate (4) and throttle (64) are used. ArduPilot Rover in GUIDED reads
#: ``body_yaw_rate`` (rad/s, FRD: positive = clockwise = turn right) and
#: ``thrust`` in [-1, 1] as a fraction of its default speed (WP_SPEED).
TYPE_MASK_YAW_RATE_THRUST = 163


# --------------------------------------------------------------------------------------
# Frames and geometry (pure functions, unit-tested)
# --------------------------------------------------------------------------------------


def wrap_angle(a: float) -> float:
    """Wrap an angle (rad) to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def ned_to_enu_pose(north: float, east: float, yaw_ned: float) -> tuple[float, float, float]:
    """Pose from MAVLink NED to the library's world frame.

    MAVLink ``LOCAL_POSITION_NED`` gives ``x`` north and ``y`` east (m), ``ATTITUDE``
    gives ``yaw`` clockwise from north (rad). lanempc's world frame is ENU-like:
    X east, Y north (m), yaw counter-clockwise from +X (east), so a car heading
    north has ENU yaw +pi/2 and NED yaw 0. Returns ``(X, Y, yaw)`` (m, m, rad in
    [-pi, pi)).
    """
    return float(east), float(north), wrap_angle(math.pi / 2.0 - yaw_ned)


def enu_to_ned_pose(x: float, y: float, yaw_enu: float) -> tuple[float, float, float]:
    """Inverse of :func:`ned_to_enu_pose`: ``(north, east, yaw_ned)`` (m, m, rad)."""
    return float(y), float(x), wrap_angle(math.pi / 2.0 - yaw_enu)


def ned_yaw_rate_to_left(yawspeed: float) -> float:
    """``ATTITUDE.yawspeed`` (rad/s, about body z down: clockwise positive) to the
    left-positive (counter-clockwise) yaw rate of the vehicle frame."""
    return -float(yawspeed)


def left_yaw_rate_to_ned(yaw_rate: float) -> float:
    """Left-positive yaw rate (rad/s) to MAVLink body FRD (clockwise positive)."""
    return -float(yaw_rate)


def bicycle_yaw_rate(speed: float, steer: float, wheelbase: float) -> float:
    """Kinematic bicycle yaw rate v tan(delta) / L (rad/s, left positive) for speed
    ``speed`` (m/s), front-wheel angle ``steer`` (rad, left positive) and wheelbase
    ``wheelbase`` (m)."""
    return speed * math.tan(steer) / wheelbase


def speed_to_thrust(speed: float, wp_speed: float) -> float:
    """GUIDED ``SET_ATTITUDE_TARGET.thrust`` for a target speed (m/s): ArduPilot Rover
    sets target speed = thrust x WP_SPEED, thrust clipped to [-1, 1]."""
    if not (wp_speed > 0.0):
        raise ValueError(f"wp_speed must be > 0 m/s, got {wp_speed}")
    return max(-1.0, min(1.0, speed / wp_speed))



# --------------------------------------------------------------------------------------
# Telemetry (filled by the receiver thread)
# --------------------------------------------------------------------------------------


@dataclass
class TelemetryLimits:
    """The physical range of the car's telemetry. A value outside it is not used
    (the last plausible one stays) and is a fault until a plausible one arrives:
    a speed of 1e30 m/s must not shrink the steering to nothing.

    ``max_speed``: largest plausible |groundspeed| (m/s); ``max_yaw_rate``:
    largest plausible |yaw rate| (rad/s). :meth:`for_car` derives both from the
    car's top speed and steering geometry.
    """

    max_speed: float
    max_yaw_rate: float

    def __post_init__(self) -> None:
        for name in ("max_speed", "max_yaw_rate"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"TelemetryLimits.{name} must be finite and > 0, got {v}")

    @staticmethod
    def for_car(v_max: float, steer_max: float, wheelbase: float, margin: float = 1.5) -> "TelemetryLimits":
        """Limits for a car with top speed ``v_max`` (m/s), steering limit
        ``steer_max`` (rad) and wheelbase ``wheelbase`` (m): ``margin`` times the
        top speed, and ``margin`` times the kinematic yaw rate at top speed and
        full lock (a spinning car exceeds it: also a fault), at least 2 rad/s."""
        r = v_max * math.tan(min(abs(steer_max), 1.5)) / wheelbase
        return TelemetryLimits(margin * v_max, max(2.0, margin * r))

    def speed_problem(self, v: float) -> str:
        """"" when ``v`` (m/s, forward) is plausible, else what is wrong."""
        if not math.isfinite(v) or abs(v) > self.max_speed:
            return f"groundspeed {v!r} m/s outside +-{self.max_speed:g}"
        return ""

    def attitude_problem(self, yaw: float, yaw_rate: float) -> str:
        """"" when the yaw (rad) and yaw rate (rad/s) are plausible."""
        if not (math.isfinite(yaw) and abs(yaw) <= 2.0 * math.pi + 0.1):
            return f"yaw {yaw!r} rad"
        if not math.isfinite(yaw_rate) or abs(yaw_rate) > self.max_yaw_rate:
            return f"yaw rate {yaw_rate!r} rad/s outside +-{self.max_yaw_rate:g}"
        return ""


class Telemetry:
    """Latest vehicle telemetry with reception times (``time.monotonic()``, s).

    With ``limits``, VFR_HUD and ATTITUDE values outside the car's physical range
    are dropped and :meth:`implausible` reports them until a plausible message of
    the same kind arrives. Only the vehicle's own messages should be handed in
    (the :class:`Link` filters by system id).
    """

    def __init__(self, limits: Optional[TelemetryLimits] = None) -> None:
        self.lock = threading.Lock()
        self.limits = limits
        self.groundspeed = 0.0  # m/s, VFR_HUD.groundspeed
        self.t_vfr: Optional[float] = None
        self.yaw_ned = 0.0  # rad, ATTITUDE.yaw (clockwise from north)
        self.yawspeed_ned = 0.0  # rad/s, ATTITUDE.yawspeed (clockwise positive)
        self.t_att: Optional[float] = None
        self.north = 0.0  # m, LOCAL_POSITION_NED.x
        self.east = 0.0  # m, LOCAL_POSITION_NED.y
        self.t_pos: Optional[float] = None
        self.t_hb: Optional[float] = None
        self.custom_mode = -1
        self.acks: dict[int, int] = {}  # command id -> MAV_RESULT
        self.params: dict[str, float] = {}
        #: message kind -> what was implausible in its latest message ("" = fine)
        self.bad: dict[str, str] = {}
        self.bad_count = 0  # implausible messages so far

    def _check(self, kind: str, problem: str) -> bool:
        """Record the verdict on the latest ``kind`` message; True when usable."""
        self.bad[kind] = problem
        if problem:
            self.bad_count += 1
        return not problem

    def handle(self, msg: Any) -> None:
        t = time.monotonic()
        kind = msg.get_type()
        lim = self.limits
        with self.lock:
            if kind == "VFR_HUD":
                v = float(msg.groundspeed)
                if self._check(kind, lim.speed_problem(v) if lim else ""):
                    self.groundspeed, self.t_vfr = v, t
            elif kind == "ATTITUDE":
                yaw, rate = float(msg.yaw), float(msg.yawspeed)
                if self._check(kind, lim.attitude_problem(yaw, rate) if lim else ""):
                    self.yaw_ned, self.yawspeed_ned, self.t_att = yaw, rate, t
            elif kind == "LOCAL_POSITION_NED":
                self.north = float(msg.x)
                self.east = float(msg.y)
                self.t_pos = t
            elif kind == "HEARTBEAT" and msg.type != MAV.MAV_TYPE_GCS:
                self.t_hb = t
                self.custom_mode = int(msg.custom_mode)
            elif kind == "COMMAND_ACK":
                self.acks[int(msg.command)] = int(msg.result)
            elif kind == "PARAM_VALUE":
                pid = msg.param_id
                if isinstance(pid, bytes):
                    pid = pid.decode("ascii", "replace")
                self.params[pid.rstrip("\x00")] = float(msg.param_value)

    def implausible(self) -> str:
        """What is implausible in the latest VFR_HUD / ATTITUDE ("" when nothing)."""
        with self.lock:
            return "; ".join(f"{k}: {p}" for k, p in sorted(self.bad.items()) if p)

    def heartbeat_age(self, now: Optional[float] = None) -> float:
        """Seconds since the vehicle's last HEARTBEAT (inf before the first)."""
        now = time.monotonic() if now is None else now
        with self.lock:
            return math.inf if self.t_hb is None else now - self.t_hb

    def age(self, need_position: bool, now: Optional[float] = None) -> float:
        """Age (s) of the oldest telemetry the loop needs (VFR_HUD, ATTITUDE, and
        LOCAL_POSITION_NED with the synthetic camera); inf before the first one."""
        now = time.monotonic() if now is None else now
        with self.lock:
            ts = [self.t_vfr, self.t_att] + ([self.t_pos] if need_position else [])
        known = [t for t in ts if t is not None]
        if len(known) < len(ts):
            return math.inf
        return now - min(known)

    def state(self) -> tuple[float, float]:
        """``(speed m/s, yaw rate rad/s left positive)``."""
        with self.lock:
            return self.groundspeed, ned_yaw_rate_to_left(self.yawspeed_ned)

    def pose_enu(self) -> tuple[float, float, float]:
        """``(X east m, Y north m, yaw rad CCW from east)`` from the latest telemetry."""
        with self.lock:
            return ned_to_enu_pose(self.north, self.east, self.yaw_ned)


# --------------------------------------------------------------------------------------
# MAVLink link
# --------------------------------------------------------------------------------------


class Link:
    """A pymavlink connection as a GCS (system id 255 by default: ArduPilot only
    accepts RC overrides from SYSID_MYGCS, 255 by default)."""

    def __init__(
        self,
        url: str,
        baud: int,
        source_system: int,
        source_component: int,
        limits: Optional[TelemetryLimits] = None,
    ) -> None:
        # robust_parsing: a corrupted frame (bad CRC, bad length, garbage bytes)
        # comes back as a BAD_DATA message, which is dropped, instead of raising.
        self.conn = mavutil.mavlink_connection(
            url,
            baud=baud,
            source_system=source_system,
            source_component=source_component,
            robust_parsing=True,
        )
        self.send_lock = threading.Lock()
        self.target_system = 1
        self.target_component = 1
        self.telemetry = Telemetry(limits)
        self.malformed = 0  # frames dropped as malformed
        # UDP: one datagram holds whole frames, so every datagram is parsed on
        # its own (see recv); pymavlink's stream parser would otherwise let a
        # truncated or lying length field in one datagram swallow the frames of
        # the next ones.
        self._udp = isinstance(self.conn, mavutil.mavudp)
        self._pending: collections.deque[Any] = collections.deque()
        self._expected0 = getattr(self.conn.mav, "expected_length", 8)
        self.vehicle_type: Optional[int] = None
        self._stop = threading.Event()
        self._rx: Optional[threading.Thread] = None
        self._hb: Optional[threading.Thread] = None
        self.rx_error: Optional[BaseException] = None
        self.t0 = time.monotonic()

    def heartbeat(self) -> None:
        """Send one GCS heartbeat."""
        with self.send_lock:
            self.conn.mav.heartbeat_send(
                MAV.MAV_TYPE_GCS, MAV.MAV_AUTOPILOT_INVALID, 0, 0, MAV.MAV_STATE_ACTIVE
            )

    def wait_vehicle(self, timeout: float, stop: Callable[[], bool] = lambda: False) -> bool:
        """Wait (s) for an autopilot's heartbeat, sending GCS heartbeats at 1 Hz
        meanwhile (so that a ``udpout:`` vehicle learns where to send); gives up
        early when ``stop()`` turns true (a signal)."""
        deadline = time.monotonic() + timeout
        next_hb = 0.0
        while time.monotonic() < deadline and not stop():
            if time.monotonic() >= next_hb:
                try:
                    self.heartbeat()
                except OSError:
                    pass  # udpin: nobody to send to yet
                next_hb = time.monotonic() + 1.0
            msg = self.recv(0.2)
            if msg is None:
                continue
            self.handle(msg)
            if (
                msg.get_type() == "HEARTBEAT"
                and msg.type != MAV.MAV_TYPE_GCS
                and msg.autopilot != MAV.MAV_AUTOPILOT_INVALID
            ):
                self.target_system = msg.get_srcSystem()
                self.target_component = msg.get_srcComponent()
                self.vehicle_type = int(msg.type)
                self.conn.target_system = self.target_system
                self.conn.target_component = self.target_component
                return True
        return False

    def start(self) -> None:
        """Start the receiver thread and the 1 Hz GCS heartbeat thread."""
        self._rx = threading.Thread(target=self._receive, name="mavlink-rx", daemon=True)
        self._hb = threading.Thread(target=self._heartbeats, name="gcs-heartbeat", daemon=True)
        self._rx.start()
        self._hb.start()

    def stop(self) -> None:
        self._stop.set()
        for t in (self._hb, self._rx):
            if t is not None:
                t.join(timeout=1.0)

    def recv(self, timeout: float) -> Any:
        """The next well-formed message (None on timeout). Malformed input is
        dropped and counted: BAD_DATA frames, and frames whose decoding raises
        (pymavlink's parser errors or a field that cannot be converted)."""
        if self._udp:
            return self._recv_udp(timeout)
        try:
            msg = self.conn.recv_match(blocking=True, timeout=timeout)
        except OSError:
            raise
        except Exception:  # noqa: BLE001 - a malformed frame, nothing more
            self.malformed += 1
            return None
        return self._well_formed(msg)

    def _well_formed(self, msg: Any) -> Any:
        if msg is not None and msg.get_type().startswith(("BAD_DATA", "UNKNOWN")):
            self.malformed += 1
            return None
        return msg

    def _recv_udp(self, timeout: float) -> Any:
        """UDP: parse each datagram alone (leftover bytes of a previous datagram
        are malformed by definition) and queue its messages."""
        deadline = time.monotonic() + timeout
        while not self._pending:
            left = deadline - time.monotonic()
            if left < 0:
                return None
            ready, _, _ = select.select([self.conn.port], [], [], left)
            if not ready:
                return None
            data = self.conn.recv()  # one datagram; learns the peer address (udpin)
            if not data:
                continue
            mav = self.conn.mav
            if mav.buf_len() > 0:
                self.malformed += 1  # an incomplete frame left by the last datagram
            mav.buf, mav.buf_index, mav.expected_length = bytearray(), 0, self._expected0
            try:
                msgs = mav.parse_buffer(data) or []
            except Exception:  # noqa: BLE001 - a malformed datagram, nothing more
                self.malformed += 1
                continue
            for m in msgs:
                if self._well_formed(m) is not None:
                    self.conn.post_message(m)
                    self._pending.append(m)
        return self._pending.popleft()

    def handle(self, msg: Any) -> None:
        """Hand a message to the telemetry; one that cannot be read is malformed."""
        try:
            self.telemetry.handle(msg)
        except (AttributeError, TypeError, ValueError, OverflowError):
            self.malformed += 1

    def _receive(self) -> None:
        try:
            while not self._stop.is_set():
                msg = self.recv(0.05)
                if msg is not None and msg.get_srcSystem() == self.target_system:
                    self.handle(msg)
        except BaseException as e:  # noqa: BLE001 - reported to the main loop
            self.rx_error = e

    def _heartbeats(self) -> None:
        next_t = time.monotonic()
        while not self._stop.is_set():
            try:
                self.heartbeat()
            except OSError:
                pass
            next_t += 1.0
            self._stop.wait(max(0.0, next_t - time.monotonic()))

    def command_long(self, command: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        with self.send_lock:
            self.conn.mav.command_long_send(
                self.target_system, self.target_component, command, 0, *p
            )

    def command_acked(self, command: int, *params: float, timeout: float = 1.5, tries: int = 3) -> Optional[int]:
        """Send a COMMAND_LONG and wait for its COMMAND_ACK (needs the receiver
        thread). Returns the MAV_RESULT or None without an answer."""
        for _ in range(tries):
            with self.telemetry.lock:
                self.telemetry.acks.pop(command, None)
            self.command_long(command, *params)
            deadline = time.monotonic() + timeout / tries
            while time.monotonic() < deadline:
                with self.telemetry.lock:
                    if command in self.telemetry.acks:
                        return self.telemetry.acks[command]
                time.sleep(0.01)
        return None

    def set_message_interval(self, msg_id: int, rate_hz: float) -> Optional[int]:
        """MAV_CMD_SET_MESSAGE_INTERVAL: param1 message id, param2 interval (us)."""
        return self.command_acked(
            MAV.MAV_CMD_SET_MESSAGE_INTERVAL, float(msg_id), 1e6 / rate_hz
        )

    def set_mode(self, name: str) -> Optional[int]:
        """Request a flight mode by name (ArduPilot Rover names: MANUAL, ACRO,
        GUIDED, HOLD, ...) with MAV_CMD_DO_SET_MODE."""
        mapping = mavutil.mode_mapping_bynumber(self.vehicle_type or MAV.MAV_TYPE_GROUND_ROVER)
        if mapping is None:
            raise ValueError("no mode mapping for this vehicle type")
        by_name = {v: k for k, v in mapping.items()}
        if name.upper() not in by_name:
            raise ValueError(f"unknown mode {name!r}; known: {sorted(by_name)}")
        return self.command_acked(
            MAV.MAV_CMD_DO_SET_MODE,
            float(MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
            float(by_name[name.upper()]),
        )

    def arm(self) -> Optional[int]:
        return self.command_acked(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)

    def read_param(self, name: str, timeout: float = 2.0) -> Optional[float]:
        """PARAM_REQUEST_READ by name; the value or None without an answer."""
        with self.telemetry.lock:
            self.telemetry.params.pop(name, None)
        with self.send_lock:
            self.conn.mav.param_request_read_send(
                self.target_system, self.target_component, name.encode("ascii"), -1
            )
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.telemetry.lock:
                if name in self.telemetry.params:
                    return self.telemetry.params[name]
            time.sleep(0.01)
        return None

    def rc_override(self, chan1_8: list[int]) -> None:
        """RC_CHANNELS_OVERRIDE with chan1..8 as given (0 = release, 65535 = ignore)
        and chan9..18 = 0 (ignore)."""
        with self.send_lock:
            self.conn.mav.rc_channels_override_send(
                self.target_system, self.target_component, *chan1_8
            )

    def rc_release(self) -> None:
        """Release every channel (chan1..8 = 0) back to the RC radio."""
        self.rc_override([RC_RELEASE] * 8)

    def attitude_target(self, yaw_rate_ned: float, thrust: float) -> None:
        """SET_ATTITUDE_TARGET, type mask 163: body yaw rate (rad/s, FRD) + thrust."""
        ms = int((time.monotonic() - self.t0) * 1000) & 0xFFFFFFFF
        with self.send_lock:
            self.conn.mav.set_attitude_target_send(
                ms,
                self.target_system,
                self.target_component,
                TYPE_MASK_YAW_RATE_THRUST,
                [1.0, 0.0, 0.0, 0.0],
                0.0,
                0.0,
                float(yaw_rate_ned),
                float(thrust),
            )

    def close(self) -> None:
        self.stop()
        try:
            self.conn.close()
        except Exception:  # noqa: BLE001
            pass

