"""A loopback UDP proxy between ``drive.py`` and the fake Rover, for fault timing.

``drive.py --connect udpin:127.0.0.1:DRIVE_PORT`` listens; the fake Rover sends
(``udpout``) to the proxy's ``rover_port`` instead. The proxy forwards every
datagram both ways and can, at a moment the test chooses:

* ``cut()``: drop everything from the Rover (telemetry and heartbeats stop);
* ``drop_heartbeats()``: drop only the Rover's HEARTBEAT messages (telemetry goes on);
* ``inject(data)``: send arbitrary bytes to ``drive.py`` as if they came from the Rover
  (malformed MAVLink);
* ``rewrite(fn)``: pass each Rover datagram through ``fn(bytes) -> bytes | None``.

Each action records its ``time.monotonic()`` so that the test can measure how long
``drive.py`` took to react (the fake Rover timestamps what arrives with the same
clock). Loopback only; the thread stops with ``stop()``.
"""

from __future__ import annotations

import select
import socket
import threading
import time
from typing import Callable, Optional

#: MAVLink 2 start byte and the offset of the 24-bit message id in a v2 frame.
MAVLINK2_STX = 0xFD
HEARTBEAT_ID = 0


def mavlink2_msgid(frame: bytes) -> Optional[int]:
    """Message id of a MAVLink 2 frame (None for anything else)."""
    if len(frame) < 10 or frame[0] != MAVLINK2_STX:
        return None
    return frame[7] | (frame[8] << 8) | (frame[9] << 16)


def split_frames(datagram: bytes) -> list[bytes]:
    """Split a datagram into MAVLink 2 frames (pymavlink sends one per datagram;
    this also copes with several). Bytes that do not parse are returned as one
    trailing chunk."""
    out: list[bytes] = []
    i = 0
    while i + 12 <= len(datagram) and datagram[i] == MAVLINK2_STX:
        plen = datagram[i + 1]
        signed = datagram[i + 2] & 0x01
        n = 10 + plen + 2 + (13 if signed else 0)
        if i + n > len(datagram):
            break
        out.append(datagram[i : i + n])
        i += n
    if i < len(datagram):
        out.append(datagram[i:])
    return out


class UdpProxy(threading.Thread):
    """Forwards Rover <-> drive.py on 127.0.0.1 (module docs)."""

    def __init__(self, drive_port: int) -> None:
        super().__init__(name="udp-proxy", daemon=True)
        self.drive_addr = ("127.0.0.1", drive_port)
        # Rover -> proxy (the Rover's udpout target).
        self.rover_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.rover_sock.bind(("127.0.0.1", 0))
        self.rover_port = int(self.rover_sock.getsockname()[1])
        # proxy -> drive.py (drive.py answers to this socket's address).
        self.drive_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.drive_sock.bind(("127.0.0.1", 0))
        for s in (self.rover_sock, self.drive_sock):
            s.setblocking(False)
        self.rover_addr: Optional[tuple[str, int]] = None
        self.lock = threading.Lock()
        self._cut = False
        self._drop_hb = False
        self._rewrite: Optional[Callable[[bytes], Optional[bytes]]] = None
        self.t_cut: Optional[float] = None
        self.t_drop_hb: Optional[float] = None
        self.t_inject: Optional[float] = None
        self.forwarded = 0
        self.heartbeat_times: list[float] = []  # when each Rover HEARTBEAT was forwarded
        self.dropped = 0
        self._halt = threading.Event()
        self.error: Optional[BaseException] = None

    # ---- actions -------------------------------------------------------------------

    def cut(self) -> float:
        """Drop everything from the Rover from now on; returns the time."""
        with self.lock:
            self._cut = True
            self.t_cut = time.monotonic()
            return self.t_cut

    def drop_heartbeats(self) -> float:
        """Drop the Rover's HEARTBEATs from now on; returns the time."""
        with self.lock:
            self._drop_hb = True
            self.t_drop_hb = time.monotonic()
            return self.t_drop_hb

    def rewrite(self, fn: Optional[Callable[[bytes], Optional[bytes]]]) -> None:
        """Pass every Rover frame through ``fn`` (None drops it)."""
        with self.lock:
            self._rewrite = fn

    def inject(self, data: bytes) -> None:
        """Send raw bytes to drive.py from the Rover side."""
        with self.lock:
            if self.t_inject is None:
                self.t_inject = time.monotonic()
        self.drive_sock.sendto(data, self.drive_addr)

    def stop(self) -> None:
        self._halt.set()
        self.join(timeout=2.0)
        self.rover_sock.close()
        self.drive_sock.close()

    # ---- loop ----------------------------------------------------------------------

    def run(self) -> None:
        try:
            socks = [self.rover_sock, self.drive_sock]
            while not self._halt.is_set():
                ready, _, _ = select.select(socks, [], [], 0.02)
                if self.rover_sock in ready:
                    self._pump_rover()
                if self.drive_sock in ready:
                    self._pump_drive()
        except BaseException as e:  # noqa: BLE001 - reported to the test
            self.error = e

    def _pump_rover(self) -> None:
        while True:
            try:
                data, addr = self.rover_sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                return
            self.rover_addr = addr
            self._forward_from_rover(data)

    def _forward_from_rover(self, data: bytes) -> None:
        with self.lock:
            cut, drop_hb, fn = self._cut, self._drop_hb, self._rewrite
        if cut:
            self.dropped += 1
            return
        out = bytearray()
        for frame in split_frames(data):
            if drop_hb and mavlink2_msgid(frame) == HEARTBEAT_ID:
                self.dropped += 1
                continue
            if mavlink2_msgid(frame) == HEARTBEAT_ID:
                self.heartbeat_times.append(time.monotonic())
            if fn is not None:
                new = fn(frame)
                if new is None:
                    self.dropped += 1
                    continue
                frame = new
            out += frame
        if out:
            self.drive_sock.sendto(bytes(out), self.drive_addr)
            self.forwarded += 1

    def _pump_drive(self) -> None:
        while True:
            try:
                data, _ = self.drive_sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                return
            if self.rover_addr is not None:
                self.rover_sock.sendto(data, self.rover_addr)
