"""Shared harness of the drive.py tests: the fake Rover, an optional UDP proxy
between the two (fault timing), and drive.py in a subprocess."""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path
from types import ModuleType
from typing import Any, Callable, Optional

import numpy as np
import pytest

import lanempc as LM

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
DRIVE = ROOT / "examples" / "mavlink" / "drive.py"
RC_JSON = ROOT / "examples" / "mavlink" / "rc_config.json"

os.environ.setdefault("MAVLINK20", "1")


def _load(name: str, path: Path) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


ENV = dict(os.environ)
ENV["MAVLINK20"] = "1"

drive = _load("drive_under_test", DRIVE)
fake_rover = _load("fake_rover_under_test", HERE / "fake_rover.py")
udp_proxy = _load("udp_proxy_under_test", HERE / "udp_proxy.py")

RC = json.loads(RC_JSON.read_text())
FPS = 15.0
WHEELBASE = float(LM.vehicle.VehicleParams.f1tenth().wheelbase)


# --------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------


def free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = int(s.getsockname()[1])
    s.close()
    return port


class Run:
    """A fake Rover and a drive.py subprocess connected to it."""

    def __init__(self, tmp_path: Path, args: list[str], proxy: bool = False, **rover_kw: Any) -> None:
        self.port = free_udp_port()
        cfg = fake_rover.RoverConfig.from_rc_json(RC, **rover_kw)
        # With a proxy the Rover sends to the proxy, which forwards to drive.py.
        self.proxy = udp_proxy.UdpProxy(self.port) if proxy else None
        rover_port = self.port if self.proxy is None else self.proxy.rover_port
        if self.proxy is not None:
            self.proxy.start()
        self.rover = fake_rover.FakeRover(rover_port, cfg, LM)
        self.rover.start()
        self.log = tmp_path / "drive.csv"
        cmd = [
            sys.executable, str(DRIVE), "--connect", f"udpin:127.0.0.1:{self.port}",
            "--log", str(self.log), "--fps", str(FPS), *args,
        ]
        self.t_start = time.monotonic()
        self.proc = subprocess.Popen(cmd, env=ENV, cwd=tmp_path, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True)
        self.returncode: Optional[int] = None
        self.stderr = ""

    def wait_for(self, pred: Callable[[], bool], timeout: float) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if pred():
                return
            if self.proc.poll() is not None:
                break
            time.sleep(0.02)
        self.finish(timeout=5)
        raise AssertionError(f"condition not reached; drive.py stderr:\n{self.stderr}")

    def finish(self, timeout: float = 30.0) -> int:
        try:
            _, self.stderr = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            _, self.stderr = self.proc.communicate()
        time.sleep(0.1)  # let the last datagrams in
        self.rover.stop()
        assert self.rover.error is None, repr(self.rover.error)
        if self.proxy is not None:
            self.proxy.stop()
            assert self.proxy.error is None, repr(self.proxy.error)
        self.returncode = self.proc.returncode
        return self.returncode

    def rows(self) -> list[dict[str, str]]:
        with open(self.log, newline="") as f:
            return list(csv.DictReader(f))

    def overrides(self) -> list[Any]:
        return self.rover.messages("RC_CHANNELS_OVERRIDE")

    def targets(self) -> list[Any]:
        return self.rover.messages("SET_ATTITUDE_TARGET")


STEER_CH = RC["steering"]["channel"]
THR_CH = RC["throttle"]["channel"]


def classify(m: Any) -> str:
    """D(rive), N(eutral: both trims), R(elease: all 0) for an override."""
    f = m.fields
    ch = [f[f"chan{i}_raw"] for i in range(1, 9)]
    if all(c == 0 for c in ch):
        return "R"
    if ch[STEER_CH - 1] == RC["steering"]["trim"] and ch[THR_CH - 1] == RC["throttle"]["trim"]:
        return "N"
    return "D"


def pattern(msgs: list[Any]) -> str:
    return "".join(classify(m) for m in msgs)


def assert_common(run: Run) -> None:
    """What every run must show: MAVLink from system 255 only, targeted at the
    vehicle, GCS heartbeats at 1 Hz, message intervals requested and ACKed."""
    r = run.rover
    with r.lock:
        got = list(r.received)
    assert got, "nothing arrived"
    assert {m.src_system for m in got} == {255}
    hbs = [m for m in got if m.kind == "HEARTBEAT"]
    assert got[0].kind == "HEARTBEAT"  # the bridge announces itself first
    assert all(m.fields["type"] == 6 for m in hbs)  # MAV_TYPE_GCS
    gaps = np.diff([m.t for m in hbs])
    assert len(hbs) >= 3
    # 1 Hz: every gap after the first (the waiting loop hands over to the thread)
    # about 1 s (loose: the test machine may be busy).
    assert np.all(np.abs(gaps[1:] - 1.0) < 0.4), gaps
    assert abs(float(np.median(gaps)) - 1.0) < 0.1, gaps
    span = hbs[-1].t - hbs[0].t
    assert abs((len(hbs) - 1) / span - 1.0) < 0.1
    cmds = [m for m in got if m.kind == "COMMAND_LONG" and m.fields["command"] == 511]
    requested = {int(m.fields["param1"]) for m in cmds}
    assert {74, 30} <= requested  # VFR_HUD, ATTITUDE
    for m in cmds:
        assert m.fields["param2"] == pytest.approx(1e6 / 50.0)
    for m in got:
        if "target_system" in m.fields and m.kind != "HEARTBEAT":
            assert m.fields["target_system"] == 1


def command_rate(msgs: list[Any]) -> float:
    t = [m.t for m in msgs]
    return (len(t) - 1) / (t[-1] - t[0])


def write_video(path: Path, frames: list[np.ndarray], fps: float) -> None:
    import cv2

    h, w = frames[0].shape[:2]
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (w, h))
    assert out.isOpened()
    for f in frames:
        out.write(np.ascontiguousarray(f))
    out.release()
    cap = cv2.VideoCapture(str(path))
    assert cap.isOpened() and int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == len(frames)
    cap.release()


def straight_road_frame(x: float, y: float, yaw: float) -> np.ndarray:
    """A synthetic f1tenth frame of the straight road (centre line Y = 0), from
    the camera drive.py builds."""
    cam = drive.make_synth_camera(drive.build_parser().parse_args(["--synth-road", "straight"]))
    return drive.render_synth(cam, x, y, yaw)

