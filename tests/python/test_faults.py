"""Fault injection and the safe stop from Python (issue 16): the same specs as
the CLI's ``--fault``, the same supervisor, its report in the run summary."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import lanempc
from lanempc import testbed as tb


def test_a_camera_blackout_ends_in_a_safe_stop_inside_the_lane() -> None:
    cfg = tb.SimConfig(perception="camera", duration_s=3.5, faults=["blackout:1.5:1"])
    r = tb.run("straight", "mpc", cfg)
    s = r["summary"]["controllers"][0]
    ss = s["safe_stop"]
    assert ss["reason"] == "lane-lost"
    # Black frames leave the tracker predicting from odometry, trusted for
    # 0.75 s (SafeStopConfig::predicted_timeout_s) after the last measured lane.
    assert 1.5 + 0.75 - 0.05 <= ss["t_trigger_s"] <= 1.5 + 0.75 + 0.1
    assert ss["t_onset_s"] <= ss["t_trigger_s"] <= ss["t_stopped_s"]
    assert ss["time_to_safe_stop_s"] == pytest.approx(ss["t_stopped_s"] - ss["t_onset_s"])
    # The blind distance is what the speed series covers from the onset to the end.
    t, v = r["t"], r["v"]
    after = t >= ss["t_onset_s"]
    blind = float(np.sum(v[after][:-1] * np.diff(t[after])))
    assert ss["blind_distance_m"] == pytest.approx(blind, rel=0.1, abs=0.02)
    assert not r["info"]["completed"] and "safe stop" in r["info"]["abort_reason"]
    assert s["lane_departures"] == 0 and v[-1] < 0.2


def test_the_predicted_lane_timeout_sets_the_trigger() -> None:
    # The same blackout with a shorter trust in the odometry-carried lane: the
    # stop comes that much earlier (the 0.25 s usable-lane rule does not fire
    # first, as the predicted lane counts as usable).
    cfg = tb.SimConfig(
        perception="camera",
        duration_s=3.5,
        faults=["blackout:1.5:1"],
        safe_stop_predicted_timeout_s=0.4,
    )
    ss = tb.run("straight", "mpc", cfg)["summary"]["controllers"][0]["safe_stop"]
    assert ss["reason"] == "lane-lost"
    assert 1.5 + 0.4 - 0.05 <= ss["t_trigger_s"] <= 1.5 + 0.4 + 0.1
    with pytest.raises(lanempc.LanempcError, match="predicted_timeout_s"):
        tb.SimConfig(safe_stop_predicted_timeout_s=0.0)


def test_without_the_safe_stop_the_same_fault_runs_on() -> None:
    cfg = tb.SimConfig(
        perception="camera", duration_s=3.5, faults=["blackout:1.5:1"], safe_stop=False
    )
    r = tb.run("straight", "mpc", cfg)
    assert r["summary"]["controllers"][0]["safe_stop"] is None
    assert r["v"][-1] > 1.0


def test_a_saturated_servo_is_a_servo_fault_with_truth_perception() -> None:
    cfg = tb.SimConfig(perception="truth", duration_s=6.0, faults=["servo-left:1.0"])
    r = tb.run("straight", "mpc", cfg)
    assert r["summary"]["controllers"][0]["safe_stop"]["reason"] == "servo-fault"


@pytest.mark.parametrize(
    ("faults", "perception"),
    [(["freeze:1"], "camera"), (["warp:1:1"], "camera"), (["blackout:1:1"], "truth")],
)
def test_bad_fault_specs_are_lanempc_errors(faults: list[str], perception: str) -> None:
    with pytest.raises(lanempc.LanempcError):
        tb.SimConfig(perception=perception, faults=faults)


def test_fault_fields_round_trip() -> None:
    c = tb.SimConfig(
        faults=["latency:1:0.5:0.2"],
        safe_stop=False,
        safe_stop_timeout_s=0.4,
        safe_stop_predicted_timeout_s=1.5,
    )
    assert eval(repr(c), {"SimConfig": tb.SimConfig}) == c
    assert pickle.loads(pickle.dumps(c)) == c
    assert (c.faults, c.safe_stop, c.safe_stop_timeout_s) == (["latency:1:0.5:0.2"], False, 0.4)
    assert c.safe_stop_predicted_timeout_s == 1.5
