#!/usr/bin/env python3
"""Fuzzes the MAVLink message handling of ``examples/mavlink/drive.py`` with hypothesis.

drive.py's MAVLink side is ``examples/mavlink/rover_link.py`` (pymavlink only, no
lanempc): ``Link.recv`` (per-datagram parsing on UDP, pymavlink's stream parser
with ``robust_parsing`` on serial/TCP; malformed frames dropped and counted),
the system-id filter of ``Link._receive``, ``Link.handle`` and ``Telemetry``
(checked against the car's physical range, ``TelemetryLimits``). The fuzzer
drives a real ``Link`` over loopback sockets, as drive.py does, with nothing
stubbed. Four targets, each run for ``--examples`` inputs (default 10^6):

* ``datagrams``: the UDP path (``udpin:``/``udpout:``). A list of datagrams, each
  random bytes, whole frames, frames with a flipped byte, truncated frames or
  frames followed by garbage, then a sentinel HEARTBEAT datagram, sent to a
  ``Link("udpin:127.0.0.1:0")``. Properties: ``recv`` and ``handle`` raise
  nothing; every datagram made of whole frames yields exactly those messages,
  in order, whatever came before it (a lying length field cannot swallow the
  next datagram); the sentinel arrives; nothing is left queued.
* ``stream``: the serial path (``/dev/ttyACM0``, drive.py's default; pymavlink's
  ``mavtcp`` and ``mavserial`` share ``mavfile.recv_msg``). The same parts as
  one byte stream to a ``Link("tcp:127.0.0.1:PORT")``, then a flush of sentinel
  frames longer than the longest frame. Properties: nothing raises; the parser
  resynchronises (the last sentinel arrives).
* ``fields``: sequences of the messages drive.py reads (HEARTBEAT, VFR_HUD,
  ATTITUDE, LOCAL_POSITION_NED, COMMAND_ACK, PARAM_VALUE) with arbitrary field
  values (NaN, infinities, 1e30, negative or huge integers) handed to
  ``Link.handle`` as decoded objects. Properties: nothing raises; a message that
  fits the wire format (so the parser could yield it) is never counted
  malformed; the speed and yaw rate the controller reads are the latest values
  inside the physical range, and ``implausible()`` is non-empty exactly when the
  latest VFR_HUD or ATTITUDE was outside it (an independent check of the
  documented rule).
* ``sequences``: interleavings of whole, mangled and garbage parts as UDP
  datagrams, with the telemetry kept across datagrams (a long session).

After every delivered message the readers drive.py's loop calls (``state``,
``age``, ``heartbeat_age``, ``implausible``, ``pose_enu``) are checked: finite
speed and yaw rate within the limits, ages >= 0 (or inf before the first
message), a finite wrapped yaw. Prints one markdown row per target with the
count of inputs; exits 1 on the first failure (hypothesis shrinks it; the error
names the minimal failing input).

Each hypothesis example is a batch of ``BATCH`` inputs decoded from bytes (see
``Choices``): the same kinds of parts and messages as per-field strategies gave,
at a fraction of hypothesis' cost per input; every input is checked on its own
and counted.
"""

from __future__ import annotations

import argparse
import math
import os
import socket
import struct
import sys
import time
from pathlib import Path
from typing import Any, Callable, Optional

os.environ.setdefault("MAVLINK20", "1")

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "examples" / "mavlink"))

import rover_link as RL  # noqa: E402  (pymavlink only: no lanempc needed)

MAV = RL.MAV
CALLS = [0]  # inputs tried by the running target (hypothesis may stop early)
VEHICLE = 1  # Link.target_system until wait_vehicle learns another
#: A 1:10 car: top speed 3 m/s, steering limit 0.4189 rad, wheelbase 0.26 m
#: (what drive.py derives from its --vehicle preset; the numbers only set the range).
LIMITS = RL.TelemetryLimits.for_car(3.0, 0.4189, 0.26)
#: Timeout (s) of one recv; only reached when a property already failed.
RECV_TIMEOUT = 30.0
#: Timeout (s) of one ``link.recv`` poll. pymavlink's stream parser sometimes
#: returns nothing with bytes still buffered, and ``recv_match`` then waits
#: half the timeout before parsing on: drive.py's 0.05 s cost ~25 ms each time
#: (a sixth of the stream target's time). The poll is repeated until
#: ``RECV_TIMEOUT`` either way, so only the wait shrinks.
POLL = 0.0005
SENTINEL_SYS = 77  # never generated as a source system below
FLUSH = 20  # sentinel frames after a stream: 20 x 21 bytes > the longest frame (280)


def packer(src: int, comp: int = 1) -> Any:
    return MAV.MAVLink(None, srcSystem=src, srcComponent=comp)


def sentinels() -> list[bytes]:
    """HEARTBEAT frames from ``SENTINEL_SYS`` with ``custom_mode`` = 0..FLUSH-1 whose
    bytes after the magic hold no start marker (0xFD, 0xFE): a parser that lands
    inside one skips to the next frame instead of reading a bogus length."""
    mav, out, mode = packer(SENTINEL_SYS, SENTINEL_SYS), [], 0
    while len(out) < FLUSH:
        m = MAV.MAVLink_heartbeat_message(MAV.MAV_TYPE_GCS, 0, 0, 1000 + mode, 0, 3)
        data = bytes(m.pack(mav))
        mode += 1
        if 0xFD not in data[1:] and 0xFE not in data[1:]:
            out.append(data)
    return out


SENTINELS = sentinels()
LAST_SENTINEL_MODE = int.from_bytes(SENTINELS[-1][10:14], "little")  # custom_mode leads the payload


def is_sentinel(msg: Any) -> bool:
    return msg.get_srcSystem() == SENTINEL_SYS and msg.get_type() == "HEARTBEAT"


# ---- inputs -------------------------------------------------------------------------
#
# Hypothesis draws one byte string per example; ``Choices`` reads it as the
# sequence of choices of the generators below (FuzzedDataProvider style: zeros past
# its end, the simplest choice), so a list of 8 parts costs one hypothesis draw
# instead of ~150 (each ~30 us, the whole cost of the old per-field strategies) and
# one example holds ``BATCH`` inputs, each decoded from its own ``SLICE`` bytes and
# checked on its own. Shrinking works on the bytes: zeroed bytes decode to the
# simplest values (0, empty, the first alternative).

BATCH = 12  # inputs per hypothesis example
SLICE = 640  # bytes per input (a typical input reads ~350; past the end: zeros)


class Choices:
    """A byte string read as a sequence of choices."""

    __slots__ = ("b", "i")

    def __init__(self, data: bytes) -> None:
        self.b, self.i = data, 0

    def take(self, n: int) -> bytes:
        s = self.b[self.i : self.i + n]
        self.i += n
        return s if len(s) == n else s + bytes(n - len(s))

    def u8(self) -> int:
        i = self.i
        self.i = i + 1
        return self.b[i] if i < len(self.b) else 0

    def uint(self, nbytes: int) -> int:
        return int.from_bytes(self.take(nbytes), "little")

    def below(self, n: int) -> int:
        """Uniform-ish in 0..n-1 (n <= 65536)."""
        return (self.u8() if n <= 256 else self.uint(2)) % n

    def pick(self, seq: Any) -> Any:
        return seq[self.below(len(seq))]

    def binary(self, max_size: int, min_size: int = 0) -> bytes:
        """Mostly short (as hypothesis' binary: a few bytes), sometimes up to ``max_size``."""
        n = self.u8()
        size = n % 17 if n < 192 else self.uint(2) % (max_size + 1)
        return self.take(max(min_size, min(size, max_size)))


FLOAT_SPECIALS = [0.0, -0.0, 1e30, -1e30, 3.4e38, float("nan"), float("inf"), 2.0, -2.0]
FLOAT32 = struct.Struct("<f")
INT_EDGES = [-1, -128, 127, 128, 256, 65536, -(2**31), 2**31 - 1, 2**31, 2**32 - 1, 2**32, 2**40, -(2**40)]


def d_float(c: Choices) -> float:
    """Any float32 (NaN, infinities, subnormals), a special value, or -100..100."""
    k = c.u8() % 3
    if k == 0:
        return float(FLOAT32.unpack(c.take(4))[0])
    if k == 1:
        return float(c.pick(FLOAT_SPECIALS))
    return c.uint(4) / 2**31 * 100.0 - 100.0


def d_int(c: Choices) -> int:
    """-2**40..2**40 (zigzag: 0 first), 0..255, 0..65535, or an edge value."""
    k = c.u8() % 4
    if k == 0:
        v = c.uint(6) % (2**41 + 1)
        return v // 2 if v % 2 == 0 else -(v + 1) // 2
    if k == 1:
        return c.u8()
    if k == 2:
        return c.uint(2)
    return int(c.pick(INT_EDGES))


KINDS = ["HEARTBEAT", "VFR_HUD", "ATTITUDE", "LOCAL_POSITION_NED", "COMMAND_ACK", "PARAM_VALUE"]
PARAM_IDS = [b"WP_SPEED", b"\xff\xfe", b""]
SOURCES = [VEHICLE, VEHICLE, 2, 255]
MARKERS = [b"\xfd\xff", b"\xfe\xff", b"\xfd\xff\x01", b"\xfd"]


def d_message(c: Choices) -> tuple[Any, ...]:
    """(kind, 6 floats, 6 ints, param id, source system)."""
    kind = c.pick(KINDS)
    f = [d_float(c) for _ in range(6)]
    i = [d_int(c) for _ in range(6)]
    text = c.binary(20) if c.u8() % 2 == 0 else c.pick(PARAM_IDS)
    return kind, f, i, text, c.pick(SOURCES)


def d_part(c: Choices) -> tuple[Any, ...]:
    """A part: ("raw", bytes) | ("whole", [messages]) | ("flip", message, index) |
    ("cut", message, keep) | ("tail", message, garbage). Only "whole" parts are
    well-formed."""
    k = c.u8() % 6
    if k == 0:
        return ("raw", c.binary(300))
    if k == 1:
        return ("raw", c.pick(MARKERS))
    if k == 2:
        return ("whole", [d_message(c) for _ in range(1 + c.below(3))])
    if k == 3:
        return ("flip", d_message(c), c.below(61))
    if k == 4:
        return ("cut", d_message(c), c.below(41))
    return ("tail", d_message(c), c.binary(30, min_size=1))


def d_parts(c: Choices) -> list[Any]:
    """1 to 8 parts."""
    return [d_part(c) for _ in range(1 + c.below(8))]


def d_messages(c: Choices) -> list[Any]:
    """1 to 8 messages."""
    return [d_message(c) for _ in range(1 + c.below(8))]


#: One hypothesis example: ``BATCH`` inputs, each ``SLICE`` bytes drawn as one
#: integer (hypothesis draws bytes one at a time, an integer at once; its
#: small integers are inputs of mostly zeros, the simple end).
batch = st.lists(st.integers(0, 2 ** (8 * SLICE) - 1), min_size=BATCH, max_size=BATCH)


def inputs(data: list[int], decode: Callable[[Choices], Any]) -> list[Any]:
    """The inputs of one example."""
    return [decode(Choices(x.to_bytes(SLICE, "little"))) for x in data]


def build(kind: str, f: list[float], i: list[int], text: bytes) -> Any:
    """A message object of ``kind`` from arbitrary values (not range-checked)."""
    if kind == "HEARTBEAT":
        return MAV.MAVLink_heartbeat_message(i[0], i[1], i[2], i[3], i[4], 3)
    if kind == "VFR_HUD":
        return MAV.MAVLink_vfr_hud_message(f[0], f[1], i[0], i[1], f[2], f[3])
    if kind == "ATTITUDE":
        return MAV.MAVLink_attitude_message(i[0], f[0], f[1], f[2], f[3], f[4], f[5])
    if kind == "LOCAL_POSITION_NED":
        return MAV.MAVLink_local_position_ned_message(i[0], f[0], f[1], f[2], f[3], f[4], f[5])
    if kind == "COMMAND_ACK":
        return MAV.MAVLink_command_ack_message(i[0], i[1], i[2], i[3], i[4], i[5])
    return MAV.MAVLink_param_value_message(text, f[0], i[0], i[1], i[2])


def frame(m: tuple[Any, ...]) -> bytes:
    """The message packed by its sender (b"" when a value does not fit the wire)."""
    kind, f, i, text, src = m
    try:
        return bytes(build(kind, f, i, text).pack(packer(src)))
    except Exception:  # noqa: BLE001 - values outside the wire format
        return b""


def render(p: tuple[Any, ...]) -> tuple[bytes, Optional[list[Any]]]:
    """The bytes of a part and, for a part of whole frames, the (source system,
    message id) of each frame in order (None for the others)."""
    kind = p[0]
    if kind == "raw":
        return p[1], None
    if kind == "whole":
        frames = [(frame(m), m) for m in p[1]]
        frames = [(b, m) for b, m in frames if b]
        ids = [(m[4], int.from_bytes(b[7:10], "little")) for b, m in frames]
        return b"".join(b for b, _ in frames), ids
    data = bytearray(frame(p[1]))
    if kind == "flip":
        if p[2] < len(data):
            data[p[2]] ^= 0xFF
    elif kind == "cut":
        del data[min(p[2], max(0, len(data) - 1)):]
    else:
        data += p[2]
    return bytes(data), None


# ---- properties ---------------------------------------------------------------------


def check_readers(tel: Any) -> None:
    """What drive.py's loop reads must be usable: finite speed and yaw rate inside
    the physical range, ages >= 0 (inf before the first message), a wrapped yaw."""
    speed, rate = tel.state()
    lim = tel.limits
    assert math.isfinite(speed) and math.isfinite(rate), (speed, rate)
    if lim is not None:
        assert abs(speed) <= lim.max_speed and abs(rate) <= lim.max_yaw_rate, (speed, rate)
    for a in (tel.age(True), tel.age(False), tel.heartbeat_age()):
        assert a >= 0.0, a  # NaN fails too
    assert isinstance(tel.implausible(), str)
    yaw = tel.pose_enu()[2]
    assert -math.pi <= yaw <= math.pi, yaw


def deliver(link: Any, msg: Any) -> None:
    """What ``Link._receive`` does with one received message, then the readers."""
    if msg.get_srcSystem() == link.target_system:
        link.handle(msg)
    check_readers(link.telemetry)


def receive(link: Any, lost: str) -> Any:
    """The well-formed messages ``link.recv`` returns, as ``Link._receive`` polls it
    (None is a timeout or a dropped malformed frame: poll again); fails with
    ``lost`` after ``RECV_TIMEOUT`` s without the sentinel (the caller stops
    iterating when it arrives)."""
    deadline = time.monotonic() + RECV_TIMEOUT
    while time.monotonic() < deadline:
        msg = link.recv(POLL)
        if msg is not None:
            yield msg
    raise AssertionError(lost)


def fresh(link: Any) -> None:
    link.telemetry = RL.Telemetry(LIMITS)
    link.malformed = 0


class UdpRig:
    """A real ``Link`` listening on a loopback UDP port and a sender socket."""

    def __init__(self) -> None:
        self.open()

    def open(self) -> None:
        self.link = RL.Link("udpin:127.0.0.1:0", 0, 255, 190, LIMITS)
        self.addr = self.link.conn.port.getsockname()
        self.tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def exchange(self, datagrams: list[tuple[bytes, Optional[list[Any]]]]) -> None:
        """Send the datagrams and the sentinel; receive and deliver up to the sentinel."""
        for data, _ in datagrams:
            self.tx.sendto(data, self.addr)
        self.tx.sendto(SENTINELS[0], self.addr)
        got: list[Any] = []
        for msg in receive(self.link, "the sentinel datagram was lost"):
            if is_sentinel(msg):
                break
            got.append(msg)
            deliver(self.link, msg)
        assert not self.link._pending, "messages queued after the sentinel"
        # Every datagram of whole frames comes out complete and in order; the
        # messages of the others are a sub-sequence in between (robust parsing
        # may still find a frame inside garbage).
        it = iter((m.get_srcSystem(), m.get_msgId()) for m in got)
        for _, ids in datagrams:
            for want in ids or []:
                assert any(g == want for g in it), f"frame {want} of a well-formed datagram lost"

    def close(self) -> None:
        self.tx.close()
        self.link.close()

    def reopen(self) -> None:
        """A fresh socket after a failed example (its unread datagrams would
        otherwise reach the next one)."""
        self.close()
        self.open()


class TcpRig:
    """A real ``Link`` on a loopback TCP connection (the byte-stream path drive.py
    uses on a serial port)."""

    def __init__(self) -> None:
        self.open()

    def open(self) -> None:
        self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.server.bind(("127.0.0.1", 0))
        self.server.listen(1)
        host, port = self.server.getsockname()
        self.link = RL.Link(f"tcp:{host}:{port}", 0, 255, 190, LIMITS)
        self.tx, _ = self.server.accept()

    def exchange(self, data: bytes) -> None:
        self.tx.sendall(data + b"".join(SENTINELS))
        for msg in receive(self.link, "the parser never resynchronised on the sentinels"):
            if is_sentinel(msg):
                if msg.custom_mode == LAST_SENTINEL_MODE:
                    break
                continue
            deliver(self.link, msg)

    def close(self) -> None:
        self.tx.close()
        self.link.close()
        self.server.close()

    def reopen(self) -> None:
        """A fresh connection after a failed example (its unread bytes would
        otherwise reach the next one)."""
        self.close()
        self.open()


def fits_wire(msg: Any) -> bool:
    """Whether every field of ``msg`` fits its wire type (so the parser could yield it)."""
    try:
        msg.pack(packer(1))
        return True
    except Exception:  # noqa: BLE001
        return False


def plausible_speed(v: float) -> bool:
    return math.isfinite(v) and abs(v) <= LIMITS.max_speed


def plausible_attitude(yaw: float, rate: float) -> bool:
    return (
        math.isfinite(yaw)
        and abs(yaw) <= 2.0 * math.pi + 0.1
        and math.isfinite(rate)
        and abs(rate) <= LIMITS.max_yaw_rate
    )


def run_fields(link: Any, msgs: list[tuple[Any, ...]]) -> None:
    """``msgs`` as decoded objects through ``Link.handle``, against a model of the
    documented rule (implausible VFR_HUD / ATTITUDE values are not used and are a
    fault until a plausible message of the same kind)."""
    fresh(link)
    speed, rate = 0.0, 0.0
    bad = {"VFR_HUD": False, "ATTITUDE": False}
    for kind, f, i, text, src in msgs:
        msg = build(kind, f, i, text)
        msg._header = MAV.MAVLink_header(msg.id, srcSystem=src)
        before = link.malformed
        deliver(link, msg)
        if src != link.target_system:
            assert link.malformed == before
            continue
        readable = link.malformed == before
        assert readable or not fits_wire(msg), f"a wire-valid {kind} counted malformed"
        if readable and kind == "VFR_HUD":
            bad[kind] = not plausible_speed(float(f[1]))
            speed = speed if bad[kind] else float(f[1])
        elif readable and kind == "ATTITUDE":
            bad[kind] = not plausible_attitude(float(f[2]), float(f[5]))
            rate = rate if bad[kind] else -float(f[5])
        assert link.telemetry.state() == (speed, rate), (link.telemetry.state(), speed, rate)
        assert bool(link.telemetry.implausible()) == any(bad.values()), link.telemetry.implausible()


# ---- targets ------------------------------------------------------------------------


def fuzz_settings(n: int, derandomize: bool) -> Any:
    """``n`` examples, no deadline (the machine is shared), no example database
    (runs do not depend on earlier ones); ``derandomize``: a fixed sequence of
    examples (the pytest smoke test)."""
    return settings(
        max_examples=n,
        deadline=None,
        database=None,
        derandomize=derandomize,
        suppress_health_check=list(HealthCheck),
    )


def batched(rig: Any, decode: Callable[[Choices], Any], check: Callable[[Any], None]) -> Callable[[list[int]], None]:
    """The test body of one example: its ``BATCH`` inputs, each checked on its own
    and counted; a failure names the input (hypothesis then shrinks the bytes)."""

    def run(data: list[int]) -> None:
        for k, x in enumerate(inputs(data, decode)):
            CALLS[0] += 1
            try:
                check(x)
            except BaseException as e:
                if rig is not None:
                    rig.reopen()
                raise AssertionError(f"input {k} of the example failed: {x!r}") from e

    return run


def examples(n: int) -> int:
    """Hypothesis examples for ``n`` inputs."""
    return max(1, -(-n // BATCH))


def run_target(rig: Any, n: int, derandomize: bool, decode: Callable[[Choices], Any], check: Callable[[Any], None]) -> None:
    test = fuzz_settings(examples(n), derandomize)(given(batch)(batched(rig, decode, check)))
    try:
        test()
    finally:
        rig.close()


def target_datagrams(n: int, derandomize: bool = False) -> None:
    rig = UdpRig()

    def check(parts: list[Any]) -> None:
        fresh(rig.link)
        rig.exchange([render(p) for p in parts])

    run_target(rig, n, derandomize, d_parts, check)


def target_stream(n: int, derandomize: bool = False) -> None:
    rig = TcpRig()

    def check(parts: list[Any]) -> None:
        fresh(rig.link)
        rig.exchange(b"".join(render(p)[0] for p in parts))

    run_target(rig, n, derandomize, d_parts, check)


def target_fields(n: int, derandomize: bool = False) -> None:
    rig = UdpRig()  # a real Link; nothing is sent on it

    def check(msgs: list[Any]) -> None:
        run_fields(rig.link, msgs)

    run_target(rig, n, derandomize, d_messages, check)


def target_sequences(n: int, derandomize: bool = False) -> None:
    rig = UdpRig()
    fresh(rig.link)

    def check(parts: list[Any]) -> None:
        # One session: the telemetry (and pymavlink's per-system state) lives on.
        for p in parts:
            rig.exchange([render(p)])

    run_target(rig, n, derandomize, d_parts, check)


TARGETS: dict[str, Callable[..., None]] = {
    "datagrams": target_datagrams,
    "stream": target_stream,
    "fields": target_fields,
    "sequences": target_sequences,
}


def main(argv: Optional[list[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--examples", type=int, default=1_000_000, help="inputs per target")
    ap.add_argument("targets", nargs="*", help=f"targets (default all): {', '.join(TARGETS)}")
    a = ap.parse_args(argv)
    unknown = [t for t in a.targets if t not in TARGETS]
    if unknown:
        ap.error(f"unknown targets {unknown}")
    print("| target | inputs | failures | time (s) |\n|---|---:|---:|---:|", flush=True)
    for name in a.targets or list(TARGETS):
        t0 = time.monotonic()
        CALLS[0] = 0
        try:
            TARGETS[name](a.examples)
        except Exception as e:  # noqa: BLE001 - reported
            print(f"| mavlink-{name} | {CALLS[0]} | 1 | {time.monotonic() - t0:.1f} |")
            print(f"fuzz_mavlink: {name} failed: {e!r}", file=sys.stderr)
            return 1
        print(f"| mavlink-{name} | {CALLS[0]} | 0 | {time.monotonic() - t0:.1f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
