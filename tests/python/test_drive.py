"""examples/mavlink/drive.py against a fake ArduPilot Rover on loopback UDP.

The fake Rover (tests/python/fake_rover.py) runs in a thread of this process and
drive.py in a subprocess (so that SIGINT, SIGTERM and the exit paths are the real
ones). The Rover integrates lanempc's kinematic bicycle with what it is commanded
and records every message; the assertions are on what arrived.
"""

from __future__ import annotations

import json
import math
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drive_harness import (  # the shared harness next to this file
    DRIVE,
    ENV,
    drive,
    fake_rover,
    RC,
    FPS,
    WHEELBASE,
    free_udp_port,
    Run,
    STEER_CH,
    THR_CH,
    classify,
    pattern,
    assert_common,
    command_rate,
    write_video,
    straight_road_frame,
)


# --------------------------------------------------------------------------------------
# pure functions
# --------------------------------------------------------------------------------------


def test_ned_to_enu_matches_the_frame_definitions() -> None:
    rng = np.random.default_rng(1)
    for _ in range(200):
        north, east = rng.uniform(-50, 50, 2)
        yaw_ned = rng.uniform(-math.pi, math.pi)
        x, y, yaw = drive.ned_to_enu_pose(north, east, yaw_ned)
        assert (x, y) == (east, north)
        # Driving 1 m forward: in NED the step is (cos, sin)(yaw_ned) in (north, east);
        # in ENU it is (cos, sin)(yaw) in (X east, Y north). Same displacement.
        assert math.cos(yaw) == pytest.approx(math.sin(yaw_ned), abs=1e-12)
        assert math.sin(yaw) == pytest.approx(math.cos(yaw_ned), abs=1e-12)
        back = drive.enu_to_ned_pose(x, y, yaw)
        assert back[:2] == (north, east)
        assert drive.wrap_angle(back[2] - yaw_ned) == pytest.approx(0.0, abs=1e-12)
    assert drive.ned_to_enu_pose(0, 0, 0.0)[2] == pytest.approx(math.pi / 2)  # north
    assert drive.ned_to_enu_pose(0, 0, math.pi / 2)[2] == pytest.approx(0.0)  # east


def test_yaw_rate_signs() -> None:
    # ATTITUDE.yawspeed > 0 turns the NED yaw clockwise; the ENU yaw of the same
    # motion decreases, i.e. the left-positive rate is negative.
    w, dt = 0.7, 1e-6
    yaw0 = drive.ned_to_enu_pose(0, 0, 0.3)[2]
    yaw1 = drive.ned_to_enu_pose(0, 0, 0.3 + w * dt)[2]
    assert drive.ned_yaw_rate_to_left(w) == pytest.approx((yaw1 - yaw0) / dt, rel=1e-6)
    assert drive.left_yaw_rate_to_ned(drive.ned_yaw_rate_to_left(w)) == w
    # Kinematic bicycle: left steering -> left (positive) yaw rate v tan(d) / L.
    assert drive.bicycle_yaw_rate(2.0, 0.1, 0.33) == pytest.approx(2.0 * math.tan(0.1) / 0.33)
    assert drive.speed_to_thrust(1.0, 2.0) == 0.5
    assert drive.speed_to_thrust(5.0, 2.0) == 1.0
    with pytest.raises(ValueError):
        drive.speed_to_thrust(1.0, 0.0)


@pytest.mark.parametrize("road", ["straight", "arc:4", "arc:-6"])
def test_synthetic_road_is_the_fake_rovers_road(road: str) -> None:
    # drive.py renders the road the fake Rover measures the offset from: the
    # synthetic camera's ground truth agrees with the Rover's analytic offset.
    cam = drive.make_synth_camera(drive.build_parser().parse_args(["--synth-road", road]))
    rng = np.random.default_rng(3)
    kind, r = drive.parse_road(road)
    for _ in range(20):
        s = rng.uniform(0.0, 8.0)
        th = 0.0 if kind == "straight" else s / r
        cx, cy = (s, 0.0) if kind == "straight" else (r * math.sin(th), r * (1 - math.cos(th)))
        d = rng.uniform(-0.3, 0.3)
        x, y = cx - d * math.sin(th), cy + d * math.cos(th)  # d to the left of the centre
        truth = cam.lane_truth(x, y, th)
        assert truth["lateral_offset"] == pytest.approx(d, abs=1e-6)
        assert fake_rover.road_offset((kind, r), x, y) == pytest.approx(d, abs=1e-9)


def test_pwm_mapping() -> None:
    c = drive.ChannelMap(channel=1, min=1000, trim=1400, max=2000)
    assert (c.to_pwm(-1), c.to_pwm(0), c.to_pwm(1)) == (1000, 1400, 2000)
    assert c.to_pwm(0.5) == 1700 and c.to_pwm(-0.5) == 1200  # asymmetric halves
    assert c.to_pwm(7.0) == 2000 and c.to_pwm(math.nan) == 1400
    r = drive.ChannelMap(channel=1, min=1000, trim=1400, max=2000, reversed=True)
    for u in np.linspace(-1, 1, 21):
        assert r.to_pwm(u) == c.to_pwm(-u)
        assert c.from_pwm(c.to_pwm(u)) == pytest.approx(u, abs=2e-3)
    rc = drive.RcConfig.from_dict(RC)
    # ArduPilot steering: PWM above trim steers right; our steering is left positive.
    assert rc.steer_pwm(rc.max_steer) == RC["steering"]["min"]
    assert rc.steer_pwm(-rc.max_steer) == RC["steering"]["max"]
    assert rc.steer_pwm(0.0) == RC["steering"]["trim"]
    assert rc.throttle_pwm(-1.0) == RC["throttle"]["trim"]  # no reverse
    assert rc.throttle_pwm(rc.max_speed) == RC["throttle"]["max"]
    ch = rc.channels(1234, 1567)
    assert ch[STEER_CH - 1] == 1234 and ch[THR_CH - 1] == 1567
    assert [v for i, v in enumerate(ch) if i not in (STEER_CH - 1, THR_CH - 1)] == [65535] * 6


@pytest.mark.parametrize(
    "patch, match",
    [
        ({"steering": {"channel": 9}}, "channel"),
        ({"throttle": {"channel": 1}}, "different channels"),
        ({"steering": {"min": 1600}}, "min < trim < max"),
        ({"steering": {"max": 2500}}, r"\[800, 2200\]"),
        ({"max_steer": 0.0}, "max_steer"),
        ({"bogus": 1}, "unknown keys"),
        ({"throttle": {"trims": 1500}}, "unknown keys"),
    ],
)
def test_rc_config_rejects_bad_files(patch: dict[str, Any], match: str) -> None:
    d = json.loads(json.dumps(RC))
    for k, v in patch.items():
        if isinstance(v, dict):
            d[k] = {**d[k], **v}
        else:
            d[k] = v
    with pytest.raises(ValueError, match=match):
        drive.RcConfig.from_dict(d)


@settings(max_examples=50, deadline=None)
@given(
    lo=st.integers(800, 2200), mid=st.integers(800, 2200), hi=st.integers(800, 2200),
    rev=st.booleans(), u=st.floats(allow_nan=True, allow_infinity=True),
)
def test_pwm_always_within_range_or_config_rejected(lo: int, mid: int, hi: int, rev: bool, u: float) -> None:
    c = drive.ChannelMap(channel=1, min=lo, trim=mid, max=hi, reversed=rev)
    if not lo < mid < hi:
        with pytest.raises(ValueError):
            c.validate("steering")
        return
    c.validate("steering")
    pwm = c.to_pwm(u)
    assert isinstance(pwm, int) and lo <= pwm <= hi


@settings(max_examples=50, deadline=None)
@given(steer=st.floats(allow_nan=True, allow_infinity=True), speed=st.floats(allow_nan=True, allow_infinity=True))
def test_rc_command_pwm_within_range_for_any_command(steer: float, speed: float) -> None:
    rc = drive.RcConfig.from_dict(RC)
    ps, pt = rc.steer_pwm(steer), rc.throttle_pwm(speed)
    assert RC["steering"]["min"] <= ps <= RC["steering"]["max"]
    assert RC["throttle"]["trim"] <= pt <= RC["throttle"]["max"]  # never reverse


def test_failsafe_state_machine() -> None:
    # recover_s = 0: the older rule alone (the hold-off after a fault is tested in
    # test_drive_safety.py).
    fs = drive.Failsafe(neutral_s=0.5, recover_frames=3, no_recover=False, recover_s=0.0)
    assert fs.update(0.0, "no_frames_yet", None) == "" and fs.state == drive.IDLE
    assert [fs.update(0.1 * i, "", True) for i in range(1, 4)] == ["", "", "engage"]
    assert fs.state == drive.ACTIVE
    assert fs.update(1.0, "", False) == ""  # a lost frame alone does not trip it
    assert fs.update(1.1, "lanes_lost", False) == "failsafe" and fs.state == drive.NEUTRAL
    assert fs.update(1.5, "", True) == "" and fs.state == drive.NEUTRAL  # neutral lasts 0.5 s
    assert fs.update(1.6, "", True) == "release" and fs.state == drive.RELEASED
    assert fs.update(1.7, "", True) == ""
    assert fs.update(1.8, "telemetry_stale", True) == ""  # a trigger resets the count
    assert [fs.update(1.9 + 0.1 * i, "", True) for i in range(3)] == ["", "", "engage"]
    latched = drive.Failsafe(neutral_s=0.0, recover_frames=1, no_recover=True)
    latched.update(0.0, "", True)
    latched.update(0.1, "x", True)
    latched.update(0.2, "", True)
    assert latched.state == drive.RELEASED
    assert latched.update(0.3, "", True) == "" and latched.state == drive.RELEASED


def test_help_documents_every_option() -> None:
    out = subprocess.run([sys.executable, str(DRIVE), "--help"], env=ENV, capture_output=True,
                         text=True, timeout=30)
    assert out.returncode == 0, out.stderr
    text = " ".join(out.stdout.split())
    for action in drive.build_parser()._actions:
        for opt in action.option_strings:
            assert opt in text
        assert action.help and len(action.help) > 10, action.option_strings
    for unit in ("(Hz)", "(s)", "(m/s)", "(rad)", "(m)"):
        assert unit in text


# --------------------------------------------------------------------------------------
# against the fake Rover
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("road, start", [("straight", (0.0, 0.15, 0.0)), ("arc:4", (0.0, -0.1, 0.0))])
def test_rc_synth_stays_in_lane_and_releases_on_exit(tmp_path: Path, road: str, start: tuple) -> None:
    kind, radius = drive.parse_road(road)
    run = Run(tmp_path, ["--mode", "rc", "--source", "synth", "--synth-road", road, "--duration", "5",
                         "--speed", "1.0"], start=start, road=(kind, radius))
    assert run.finish() == 0, run.stderr
    assert_common(run)
    assert 32 in {int(m.fields["param1"]) for m in run.rover.messages("COMMAND_LONG")}
    msgs = run.overrides()
    pat = pattern(msgs)
    assert re.fullmatch(r"D{40,}N+R+", pat), pat
    drives = [m for m in msgs if classify(m) == "D"]
    for m in drives:
        for ch, key in ((STEER_CH, "steering"), (THR_CH, "throttle")):
            assert RC[key]["min"] <= m.fields[f"chan{ch}_raw"] <= RC[key]["max"]
    assert 0.6 * FPS <= command_rate(drives) <= 1.15 * FPS
    truth = np.array(run.rover.truth)
    moving = truth[truth[:, 4] > 0.3]
    travelled = np.sum(np.hypot(np.diff(moving[:, 1]), np.diff(moving[:, 2])))
    assert travelled > 2.5  # it drove
    assert np.max(np.abs(moving[:, 5])) < 0.2  # never near the lines (0.4 m)
    if kind == "straight":
        # Starting 0.15 m left of the centre the car steers right first (PWM > trim)
        # and settles on the centre line.
        assert drives[0].fields[f"chan{STEER_CH}_raw"] > RC["steering"]["trim"]
        last_s = truth[truth[:, 0] > truth[-1, 0] - 1.0]
        assert np.max(np.abs(last_s[:, 5])) < 0.06
    else:
        # On the left-hand bend the car turns left (yaw grows) along the arc, and
        # the yaw rate drive.py logs from ATTITUDE.yawspeed (clockwise positive) is
        # left positive, about v / R.
        assert moving[-1, 3] - moving[0, 3] > 0.5 * travelled / radius
        late = [r for r in run.rows() if r["sent"] == "drive" and float(r["t_s"]) > 3.0]
        r_log = np.median([float(r["yaw_rate_radps"]) for r in late])
        v_log = np.median([float(r["speed_mps"]) for r in late])
        assert v_log == pytest.approx(1.0, abs=0.15)
        assert r_log == pytest.approx(v_log / radius, rel=0.3)
    rows = run.rows()
    assert set(rows[0]) == set(drive.LOG_FIELDS)
    assert rows[-1]["sent"] == "release" and rows[-1]["failsafe_reason"] == "duration"
    logged = [r for r in rows if r["sent"] == "drive"]
    assert len(logged) == len(drives)
    assert [int(r["pwm_steer_us"]) for r in logged] == [m.fields[f"chan{STEER_CH}_raw"] for m in drives]


@pytest.mark.parametrize("mode", ["rc", "guided"])
def test_lanes_lost_in_a_video_file_neutral_then_release(tmp_path: Path, mode: str) -> None:
    lanes = straight_road_frame(0.0, 0.0, 0.0)
    blank = np.full_like(lanes, 80)
    video = tmp_path / "road.avi"
    n_lanes, n_blank = 30, 20
    write_video(video, [lanes] * n_lanes + [blank] * n_blank, FPS)
    run = Run(tmp_path, ["--mode", mode, "--source", "camera", "--camera", str(video),
                         "--lost-frames", "5", "--neutral-s", "0.5", "--recover-frames", "3"])
    assert run.finish() == 0, run.stderr
    assert_common(run)
    rows = run.rows()
    framed = [r for r in rows if r["frame"] != ""]
    # Not measured: lost, or carried by the tracker's motion model alone
    # (predicted); drive.py counts both towards --lost-frames.
    unseen = [int(r["frame"]) for r in framed if r["lane_status"] in ("lost", "predicted")]
    assert unseen and min(unseen) >= n_lanes - 2  # MJPG keeps the lanes detectable
    neutral = [r for r in rows if r["sent"] == "neutral"]
    assert neutral[0]["failsafe_reason"] == "lanes_lost"
    assert int(neutral[0]["lost_frames"]) == 5
    assert rows[-1]["failsafe_reason"] == "end_of_video"
    if mode == "rc":
        msgs = run.overrides()
        pat = pattern(msgs)
        assert re.fullmatch(r"D{10,}N+R+", pat), pat
        first_n, first_r = pat.index("N"), pat.index("R")
        assert 0.4 <= msgs[first_r].t - msgs[first_n].t <= 1.0  # --neutral-s 0.5
        assert not run.targets()
        return
    # GUIDED: targets while driving, then zero speed and zero yaw rate for
    # --neutral-s, then nothing until the exit's zero targets.
    assert not run.overrides()
    tg = run.targets()
    zero = [m.fields["thrust"] == 0 and m.fields["body_yaw_rate"] == 0 for m in tg]
    pat = "".join("Z" if z else "D" for z in zero)
    assert re.fullmatch(r"D{10,}Z+", pat), pat
    z = [m.t for m, is_zero in zip(tg, zero) if is_zero]
    gaps = np.diff(z)
    assert 0.3 <= z[int(np.argmax(gaps))] - z[0] <= 1.0  # the neutral phase
    assert np.max(gaps) > 0.5  # then silence (released) before the exit's targets


def test_stale_telemetry_neutral_then_release(tmp_path: Path) -> None:
    run = Run(tmp_path, ["--mode", "rc", "--source", "synth", "--duration", "4", "--stale-s", "0.5"])
    run.wait_for(lambda: pattern(run.overrides()).count("D") >= 15, timeout=20)
    t_stop = time.monotonic()
    run.rover.stop_streaming()
    assert run.finish() == 0, run.stderr
    assert_common(run)
    msgs = run.overrides()
    pat = pattern(msgs)
    assert re.fullmatch(r"D+N+R+", pat), pat
    t_n = msgs[pat.index("N")].t
    assert 0.45 <= t_n - t_stop <= 1.5
    rows = run.rows()
    assert [r for r in rows if r["sent"] == "neutral"][0]["failsafe_reason"] == "telemetry_stale"


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_releases_the_overrides(tmp_path: Path, sig: int, code: int) -> None:
    run = Run(tmp_path, ["--mode", "rc", "--source", "synth", "--neutral-s", "0.2"])
    run.wait_for(lambda: pattern(run.overrides()).count("D") >= 10, timeout=20)
    run.proc.send_signal(sig)
    assert run.finish(timeout=10) == code, run.stderr
    pat = pattern(run.overrides())
    assert re.fullmatch(r"D+N*R+", pat), pat
    assert run.rows()[-1]["failsafe_reason"] == ("sigint" if sig == signal.SIGINT else "sigterm")


def test_exception_neutral_then_release(tmp_path: Path) -> None:
    # A NaN position makes the synthetic camera raise inside drive.py.
    run = Run(tmp_path, ["--mode", "rc", "--source", "synth", "--duration", "20"])
    run.wait_for(lambda: pattern(run.overrides()).count("D") >= 10, timeout=20)
    run.rover.send_nan_position()
    assert run.finish() == 1, run.stderr
    pat = pattern(run.overrides())
    assert re.fullmatch(r"D+N+R+", pat), pat
    assert "Traceback" in run.stderr
    assert run.rows()[-1]["failsafe_reason"].startswith("exception")


def test_guided_synth_yaw_rate_and_speed(tmp_path: Path) -> None:
    # WP_SPEED read from the vehicle (2.5), not the --wp-speed default (2.0).
    run = Run(tmp_path, ["--mode", "guided", "--source", "synth", "--duration", "4", "--speed", "1.0",
                         "--read-wp-speed", "--failsafe-hold"], start=(0.0, 0.15, 0.0), wp_speed=2.5)
    assert run.finish() == 0, run.stderr
    assert_common(run)
    modes = [m.fields["param2"] for m in run.rover.messages("COMMAND_LONG") if m.fields["command"] == 176]
    assert modes == [15, 4]  # ArduPilot Rover GUIDED at the start, HOLD at the exit
    assert run.rover.mode == 4
    tg = run.targets()
    assert all(m.fields["type_mask"] == 163 for m in tg)
    rows = [r for r in run.rows() if r["sent"] in ("drive", "keepalive")]
    drives = tg[: len(rows)]
    assert len(drives) == len(rows) and len(rows) > 30
    assert 0.6 * FPS <= command_rate(drives) <= 1.2 * FPS
    for m, r in zip(drives, rows):
        v, steer = float(r["speed_cmd_mps"]), float(r["steer_cmd_rad"])
        assert m.fields["thrust"] == pytest.approx(v / 2.5, abs=1e-6)
        # FRD body yaw rate: positive turns right; left steering -> negative.
        assert m.fields["body_yaw_rate"] == pytest.approx(-v * math.tan(steer) / WHEELBASE, abs=1e-5)
    assert drives[0].fields["body_yaw_rate"] > 0  # left of the centre: turn right
    rest = tg[len(rows):]
    assert rest and all(m.fields["thrust"] == 0 and m.fields["body_yaw_rate"] == 0 for m in rest)
    truth = np.array(run.rover.truth)
    moving = truth[truth[:, 4] > 0.3]
    assert moving[-1, 1] - moving[0, 1] > 1.5
    assert np.max(np.abs(moving[:, 5])) < 0.2
    assert abs(truth[-1, 5]) < 0.08


def test_guided_resends_at_1hz_when_frames_stall(tmp_path: Path) -> None:
    lanes = straight_road_frame(0.0, 0.0, 0.0)
    video = tmp_path / "slow.avi"
    write_video(video, [lanes] * 6, 1.0)
    # 0.7 frames per second: frames far apart, commands must keep coming.
    args = ["--mode", "guided", "--source", "camera", "--camera", str(video), "--fps", "0.7",
            "--frame-timeout-s", "3", "--recover-frames", "1", "--keepalive-hz", "2"]
    run = Run(tmp_path, args)
    run.wait_for(lambda: len(run.targets()) >= 8, timeout=25)
    run.proc.send_signal(signal.SIGINT)
    assert run.finish(timeout=10) == 130, run.stderr
    rows = run.rows()
    sent = [r["sent"] for r in rows if r["sent"] in ("drive", "keepalive")]
    assert "keepalive" in sent and sent.count("keepalive") > sent.count("drive")
    tg = run.targets()
    gaps = np.diff([m.t for m in tg])
    assert np.max(gaps) < 1.0  # >= 1 Hz


@pytest.mark.parametrize("controller", sorted(drive.CONTROLLERS))
def test_every_controller_steers_back_to_the_centre(controller: str) -> None:
    # The chain drive.py runs per frame, in process: a synthetic frame 0.1 m left
    # of the centre (heading along the road) -> lane estimate -> vehicle-frame
    # path -> controller. Every controller must steer right (negative).
    ns = drive.build_parser().parse_args(["--controller", controller, "--speed", "1.0"])
    params = drive.make_vehicle_params(ns)
    pipeline = drive.make_pipeline(ns)
    ctrl = drive.make_controller(ns, params)
    est = pipeline.process(straight_road_frame(0.0, 0.1, 0.0), 1.0)
    assert drive.lane_problem(est, pipeline, True) == ""
    assert float(est.offset) == pytest.approx(0.1, abs=0.02)
    path = drive.estimate_to_path(est, ns)
    steer, speed = drive.controller_step(ctrl, drive.make_state(1.0, 0.0, 0.0), path, 1.0 / 30.0)
    assert math.isfinite(steer) and -params.steer_max <= steer < 0.0
    assert speed is None or math.isfinite(speed)


def test_no_vehicle_times_out_and_a_signal_stops_the_wait(tmp_path: Path) -> None:
    port = free_udp_port()
    base = [sys.executable, str(DRIVE), "--connect", f"udpin:127.0.0.1:{port}", "--log",
            str(tmp_path / "x.csv")]
    out = subprocess.run(base + ["--heartbeat-timeout", "0.5"], env=ENV, capture_output=True,
                         text=True, timeout=30)
    assert out.returncode == 2 and "no vehicle heartbeat" in out.stderr
    proc = subprocess.Popen(base + ["--heartbeat-timeout", "60"], env=ENV, stderr=subprocess.PIPE,
                            text=True)
    assert proc.stderr is not None
    assert "waiting for the vehicle" in proc.stderr.readline()
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=10) == 130
    proc.stderr.close()
