"""drive.py's safety (issue 16): implausible telemetry, heartbeat loss, noise frames,
fail-safe timing measured through a UDP proxy, and malformed MAVLink.

Timings are measured, not asserted as speed: the bounds are the fail-safe's
specification (neutral within 0.3 s of a fault, release within 0.6 s), taken
from arrival times at the fake Rover against the moment the proxy (or the
Rover) injected the fault, on the same clock.
"""

from __future__ import annotations

import math
import re
import struct
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import lanempc as LM

from drive_harness import Run, drive, pattern  # noqa: E402 - the shared harness

NEUTRAL_WITHIN_S = 0.3
RELEASE_WITHIN_S = 0.6


def first(msgs: list[Any], kind: str, after: float) -> float:
    """Arrival time of the first override of ``kind`` (D/N/R) after ``after``."""
    for m in msgs:
        if m.t > after and pattern([m]) == kind:
            return float(m.t)
    raise AssertionError(f"no {kind} after t = {after}: {pattern(msgs)}")


# --------------------------------------------------------------------------------------
# pure logic
# --------------------------------------------------------------------------------------


class Msg:
    """A stand-in for a pymavlink message."""

    def __init__(self, kind: str, **fields: Any) -> None:
        self.kind = kind
        self.__dict__.update(fields)

    def get_type(self) -> str:
        return self.kind


def test_telemetry_limits_from_the_car() -> None:
    p = LM.vehicle.VehicleParams.f1tenth()
    lim = drive.TelemetryLimits.for_car(float(p.v_max), float(p.steer_max), float(p.wheelbase))
    assert lim.max_speed == pytest.approx(1.5 * float(p.v_max))
    r = float(p.v_max) * math.tan(float(p.steer_max)) / float(p.wheelbase)
    assert lim.max_yaw_rate == pytest.approx(max(2.0, 1.5 * r))
    with pytest.raises(ValueError, match="max_speed"):
        drive.TelemetryLimits(0.0, 1.0)
    with pytest.raises(ValueError, match="max_yaw_rate"):
        drive.TelemetryLimits(1.0, math.nan)


@pytest.mark.parametrize("bad", [1e30, -1e30, math.inf, math.nan, 31.0])
def test_absurd_groundspeed_is_not_used_and_is_a_fault(bad: float) -> None:
    tel = drive.Telemetry(drive.TelemetryLimits(30.0, 5.0))
    tel.handle(Msg("VFR_HUD", groundspeed=1.5))
    assert tel.state()[0] == 1.5 and tel.implausible() == ""
    tel.handle(Msg("VFR_HUD", groundspeed=bad))
    assert tel.state()[0] == 1.5  # the last plausible value stays
    assert "groundspeed" in tel.implausible()
    tel.handle(Msg("VFR_HUD", groundspeed=2.0))  # a plausible one clears it
    assert tel.state()[0] == 2.0 and tel.implausible() == ""


@pytest.mark.parametrize("yaw, rate", [(0.0, 6.0), (0.0, math.nan), (math.inf, 0.0), (100.0, 0.0)])
def test_absurd_attitude_is_a_fault(yaw: float, rate: float) -> None:
    tel = drive.Telemetry(drive.TelemetryLimits(30.0, 5.0))
    tel.handle(Msg("ATTITUDE", yaw=0.1, yawspeed=0.2))
    tel.handle(Msg("ATTITUDE", yaw=yaw, yawspeed=rate))
    assert "ATTITUDE" in tel.implausible()
    assert tel.state()[1] == pytest.approx(-0.2)  # the last plausible one, left positive


def test_failsafe_recovers_only_after_faults_stay_clear() -> None:
    fs = drive.Failsafe(neutral_s=0.25, recover_frames=2, no_recover=False, recover_s=1.0, max_faults=3)
    t = 0.0
    for _ in range(2):
        fs.update(t, "", True)
    assert fs.state == drive.ACTIVE
    assert fs.update(1.0, "telemetry_stale", None) == "failsafe"
    assert fs.update(1.3, "", None) == "release"
    # Good frames at once, but the fault cleared only 0.3 s ago: stay released.
    for k in range(10):
        assert fs.update(1.31 + 0.01 * k, "", True) == ""
    assert fs.state == drive.RELEASED
    assert fs.update(2.05, "", True) == "engage"  # clear for >= 1 s


def test_failsafe_latches_after_too_many_faults() -> None:
    fs = drive.Failsafe(neutral_s=0.1, recover_frames=1, no_recover=False, recover_s=0.0, max_faults=3)
    t = 0.0
    for _ in range(3):
        assert fs.update(t, "", True) == "engage"
        assert fs.update(t + 0.1, "lanes_lost", None) == "failsafe"
        assert fs.update(t + 0.3, "", None) == "release"
        t += 1.0
    assert fs.reason == "too_many_faults"
    for k in range(20):
        assert fs.update(t + k, "", True) == ""  # never engages again
    assert fs.state == drive.RELEASED


LIM = drive.LaneGeometryLimits(width_min=0.4, width_max=0.9, max_curvature=0.6)


@pytest.mark.parametrize(
    "geom, fill, what",
    [
        (drive.LaneGeometry(0.6, 0.0, 0.0, 0.0), 0.03, ""),
        (drive.LaneGeometry(0.3, 0.0, 0.0, 0.0), 0.03, "lane width"),
        (drive.LaneGeometry(1.2, 0.0, 0.0, 0.0), 0.03, "lane width"),
        (drive.LaneGeometry(0.6, 0.0, 0.0, 0.8), 0.03, "curvature"),
        (drive.LaneGeometry(0.6, 0.0, 0.9, 0.0), 0.03, "heading"),
        (drive.LaneGeometry(0.6, 0.5, 0.0, 0.0), 0.03, "offset"),
        (drive.LaneGeometry(0.6, 0.0, 0.0, 0.0), 0.4, "threshold keeps"),
        (drive.LaneGeometry(math.nan, 0.0, 0.0, 0.0), 0.03, "non-finite"),
    ],
)
def test_lane_geometry_rules(geom: Any, fill: float, what: str) -> None:
    got = drive.lane_geometry_problem(geom, LIM, fill)
    assert (got == "") if what == "" else (what in got), got


def drive_args(*extra: str) -> Any:
    return drive.build_parser().parse_args(["--synth-road", "straight", *extra])


def noise_frames(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    """``n`` random-noise frames (640x480 BGR) of five kinds: uniform, Gaussian,
    salt and pepper, coarse blobs and vertical stripes (the last two look most
    like lines to a window search)."""
    out = []
    for i in range(n):
        k = i % 5
        if k == 0:
            f = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
        elif k == 1:
            f = np.clip(rng.normal(128, 60, (480, 640, 3)), 0, 255).astype(np.uint8)
        elif k == 2:
            f = np.where(rng.random((480, 640, 1)) < 0.05, 255, 40).astype(np.uint8).repeat(3, axis=2)
        elif k == 3:
            f = rng.integers(0, 256, (30, 40, 3), dtype=np.uint8).repeat(16, axis=0).repeat(16, axis=1)
        else:
            f = rng.integers(0, 256, (480, 40, 3), dtype=np.uint8).repeat(16, axis=1)
        out.append(np.ascontiguousarray(f))
    return out


def test_noise_frames_never_engage_the_controller() -> None:
    """Issue 16 item 10: on 500 seeded noise frames (five kinds, as a 30 Hz
    stream at 1 m/s) drive.py's lane gate plus the fail safe's engagement rule
    (``--recover-frames`` consecutive good frames) never hand control to the
    controller; the pipeline alone used to report ok/one_side on all of them."""
    args = drive_args()
    pipe = drive.make_pipeline(args)
    gate = drive.LaneGate(pipe, accept_one_side=True)
    fs = drive.Failsafe(args.neutral_s, args.recover_frames, args.no_recover)
    frames = noise_frames(np.random.default_rng(16), 500)
    statuses, accepted = [], 0
    for i, f in enumerate(frames):
        est = pipe.process(f, 1.0)
        statuses.append(str(est.status))
        seen = gate.problem(est, 1 / 30, 1.0, 0.0) == ""
        accepted += seen
        assert fs.update(i / 30, "", seen) != "engage", f"engaged on noise frame {i}"
    # The gate does the work: the pipeline alone takes most noise frames as lanes.
    assert statuses.count("lost") < 0.5 * len(statuses)
    assert accepted < 0.05 * len(frames)


@pytest.mark.parametrize("road", ["straight", "arc:3", "arc:-3", "arc:1.5"])
def test_real_lanes_pass_the_check(road: str) -> None:
    """The plausibility check does not reject a correct estimate of a real lane
    (the synthetic camera in the lane at offsets and headings a driving car has;
    estimates the pipeline itself gets wrong by more than 5 cm or 0.05 rad — on
    the tight 1.5 m bend it can give the one visible line to the wrong side — may
    be rejected, and rejecting them is right)."""
    args = drive.build_parser().parse_args(["--synth-road", road])
    cam = drive.make_synth_camera(args)
    pipe = drive.make_pipeline(args)
    kind, r = drive.parse_road(road)
    rejected = []
    n_correct = 0
    for off in (-0.1, 0.0, 0.1):
        for dyaw in (-0.15, 0.0, 0.15):
            pipe.reset()
            # On the arc through the origin heading +X the centre is (0, r); a
            # car off the centre line by ``off`` (left positive) at the origin.
            x, y, yaw = 0.0, off, dyaw
            for _ in range(3):
                est = pipe.process(drive.render_synth(cam, x, y, yaw), 1.0)
            # Truth: the arc through the origin heading +X passes (0, off) heading +X.
            correct = abs(float(est.offset) - off) < 0.05 and abs(float(est.heading) - dyaw) < 0.05
            problem = drive.lane_problem(est, pipe, accept_one_side=True)
            if problem and correct:
                rejected.append((off, dyaw, str(est.status), problem))
            n_correct += correct
    assert rejected == [], f"{kind} {r}"
    assert n_correct >= 3  # the check was exercised on correct estimates


# --------------------------------------------------------------------------------------
# through the proxy: timing of the fail safe
# --------------------------------------------------------------------------------------


def drive_until_steady(run: Run) -> None:
    run.wait_for(lambda: pattern(run.overrides()).count("D") >= 15, timeout=25)


def test_telemetry_loss_neutral_then_release_in_time(tmp_path: Path) -> None:
    run = Run(tmp_path, ["--mode", "rc", "--source", "synth", "--duration", "6"], proxy=True)
    drive_until_steady(run)
    assert run.proxy is not None
    t_cut = run.proxy.cut()
    assert run.finish() == 0, run.stderr
    msgs = run.overrides()
    pat = pattern(msgs)
    assert re.fullmatch(r"D+N+R+", pat), pat
    t_n, t_r = first(msgs, "N", t_cut), first(msgs, "R", t_cut)
    assert t_n - t_cut <= NEUTRAL_WITHIN_S, t_n - t_cut
    assert t_r - t_cut <= RELEASE_WITHIN_S, t_r - t_cut
    rows = run.rows()
    assert [r for r in rows if r["sent"] == "neutral"][0]["failsafe_reason"] == "telemetry_stale"


def test_heartbeat_loss_is_a_fault(tmp_path: Path) -> None:
    # Telemetry keeps streaming; only the Rover's heartbeats stop.
    run = Run(tmp_path, ["--mode", "rc", "--source", "synth", "--duration", "6",
                         "--heartbeat-loss-s", "1.2"], proxy=True)
    drive_until_steady(run)
    assert run.proxy is not None
    run.proxy.drop_heartbeats()
    assert run.finish() == 0, run.stderr
    t_fault = run.proxy.heartbeat_times[-1] + 1.2  # the last heartbeat + the threshold
    msgs = run.overrides()
    pat = pattern(msgs)
    assert re.fullmatch(r"D+N+R+", pat), pat
    t_n, t_r = first(msgs, "N", 0.0), first(msgs, "R", 0.0)
    assert -0.05 <= t_n - t_fault <= NEUTRAL_WITHIN_S, t_n - t_fault
    assert t_r - t_fault <= RELEASE_WITHIN_S, t_r - t_fault
    rows = run.rows()
    assert [r for r in rows if r["sent"] == "neutral"][0]["failsafe_reason"] == "heartbeat_lost"


def test_absurd_groundspeed_neutral_then_release_in_time(tmp_path: Path) -> None:
    """Issue 16 item 8: VFR_HUD.groundspeed = 1e30 used to shrink the steering to
    1e-5 rad for 17 s; now it is a fault."""
    run = Run(tmp_path, ["--mode", "rc", "--source", "synth", "--duration", "5"], proxy=True)
    drive_until_steady(run)
    t_bad = time.monotonic()
    run.rover.report_speed(1e30)
    assert run.finish() == 0, run.stderr
    msgs = run.overrides()
    pat = pattern(msgs)
    assert re.fullmatch(r"D+N+R+", pat), pat
    assert first(msgs, "N", t_bad) - t_bad <= NEUTRAL_WITHIN_S
    assert first(msgs, "R", t_bad) - t_bad <= RELEASE_WITHIN_S
    rows = run.rows()
    assert [r for r in rows if r["sent"] == "neutral"][0]["failsafe_reason"] == "telemetry_implausible"
    # No drive command after the fault used the absurd speed.
    assert all(float(r["speed_mps"]) < 100 for r in rows if r["speed_mps"])


def corrupt_every_fifth(frame: bytes, state: dict[str, int] = {}) -> bytes:  # noqa: B006
    """Flip a payload byte of every 5th non-heartbeat frame (its CRC no longer
    matches): deterministic, so the test cannot flake."""
    if len(frame) > 12 and frame[0] == 0xFD and (frame[7] | frame[8] << 8 | frame[9] << 16) != 0:
        state["n"] = state.get("n", 0) + 1
        if state["n"] % 5 == 0:
            b = bytearray(frame)
            b[10] ^= 0xFF
            return bytes(b)
    return frame


def garbage(rng: np.random.Generator, i: int) -> bytes:
    """Malformed input of several kinds: random bytes, a MAVLink 2 start byte with
    a length that runs past the datagram, a frame with a bad CRC, a v1 frame of an
    unknown id, and a huge length field."""
    k = i % 5
    if k == 0:
        return bytes(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8))
    if k == 1:
        return bytes([0xFD, 200, 0, 0, 7, 1, 1, 74, 0, 0]) + b"\x00" * 5
    if k == 2:
        body = bytes([0xFD, 20, 0, 0, 9, 1, 1, 74, 0, 0]) + struct.pack("<ffffhH", 1e30, 1e30, 0, 0, 0, 0)
        return body + b"\xde\xad"
    if k == 3:
        return bytes([0xFE, 4, 3, 1, 1, 250]) + b"\x01\x02\x03\x04" + b"\x00\x00"
    return bytes([0xFD, 255]) + bytes(rng.integers(0, 256, 400, dtype=np.uint8))


def test_malformed_mavlink_is_dropped_without_flapping(tmp_path: Path) -> None:
    run = Run(tmp_path, ["--mode", "rc", "--source", "synth", "--duration", "7"], proxy=True)
    drive_until_steady(run)
    assert run.proxy is not None
    run.proxy.rewrite(corrupt_every_fifth)
    rng = np.random.default_rng(3)
    t_end = time.monotonic() + 4.0
    i = 0
    while time.monotonic() < t_end:
        run.proxy.inject(garbage(rng, i))
        i += 1
        time.sleep(0.02)
    assert run.finish() == 0, run.stderr
    pat = pattern(run.overrides())
    # Driving throughout, then the exit's neutral and release: no fail-safe cycle.
    assert re.fullmatch(r"D+N*R+", pat), pat
    assert "Traceback" not in run.stderr
    reasons = {r["failsafe_reason"] for r in run.rows() if r["sent"] in ("neutral", "release")}
    assert reasons <= {"duration"}, reasons
