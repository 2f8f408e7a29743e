"""Python ergonomics of issue 13 item 4: the lane estimate as a world-frame
path (``lane.center_path``) and the testbed's tuned, size-scaled
controllers in a loop of one's own (``testbed.controller``).

Truth: the analytic circle the synthetic camera renders, and the plant's
own position relative to the scenario's centre line."""

from __future__ import annotations

import math

import numpy as np
import pytest

import lanempc
from lanempc import lane, mpc, vehicle
from lanempc import testbed as tb

R = 5.0  # m, the 1:10 `curve` radius (left bend, centre (0, R))


def bend_camera() -> lane.SynthCamera:
    cfg = lane.SynthConfig.f1tenth_default()
    cfg.road, cfg.radius = "curve", R
    cfg.road_start, cfg.road_end = -2.0, 2 * math.pi * R - 2.5
    return lane.SynthCamera(cfg)


@pytest.mark.parametrize("phi", [0.3, 1.2])
def test_center_path_lies_on_the_rendered_circle(phi: float) -> None:
    cam = bend_camera()
    # The rear axle 5 cm outside the circle at polar angle phi, 0.03 rad off its tangent.
    r = R + 0.05
    x, y = r * math.sin(phi), R - r * math.cos(phi)
    yaw = phi + 0.03
    est = lane.LanePipeline(lane.PipelineConfig.synthetic_f1tenth()).process(
        np.asarray(cam.render(x, y, yaw)), speed=1.5
    )
    assert est.status == "ok"
    path = lane.center_path(est, x, y, yaw, length=1.8, ds=0.1, x0=0.4)
    pts = path.points
    assert len(pts) >= 10
    dist = np.hypot(pts[:, 0], pts[:, 1] - R) - R
    assert np.max(np.abs(dist)) < 0.015, dist
    # The default pose: the vehicle frame itself.
    local = lane.center_path(est, length=1.8, ds=0.1, x0=0.4).points
    assert np.allclose(local, est.sample_center(1.8, 0.1, 0.4), atol=1e-12)


def test_center_path_of_a_lost_lane_is_a_clear_error() -> None:
    est = lane.LanePipeline().process(np.zeros((480, 640, 3), np.uint8), speed=1.0)
    assert est.status == "lost"
    with pytest.raises(lanempc.LanempcError, match="no centre line"):
        lane.center_path(est)


def drive(ctrl: tb.Controller, sc: tb.Scenario, seconds: float) -> np.ndarray:
    """A kinematic (CoG) car behind a 0.05 s first-order servo, driven by
    ``ctrl`` along the scenario's centre line; returns |e_y| per step (m)."""
    p = vehicle.VehicleParams.f1tenth()
    model = vehicle.KinematicBicycleCog(p)
    c = sc.centerline
    path = vehicle.Path(c)
    # The scenario's start offset and heading error, at the start of the line.
    ini = sc.initial
    h = math.atan2(c[1, 1] - c[0, 1], c[1, 0] - c[0, 0])
    ey, epsi = ini["e_y"] or 0.0, ini["e_psi"] or 0.0
    x = np.array([c[0, 0] - math.sin(h) * ey, c[0, 1] + math.cos(h) * ey, 0.0, sc.speed, h + epsi])
    dt, errs = 1 / 30, []
    for _ in range(int(seconds * 30)):
        st = vehicle.VehicleState(x=x[0], y=x[1], yaw=x[4], v=x[3], steer=x[2])
        cmd, _diag = ctrl.step(st, path, dt)
        rate = np.clip((cmd.steer - x[2]) / 0.05, p.steer_rate_min, p.steer_rate_max)
        x = model.step(x, [rate, 0.0], dt)
        errs.append(abs(path.project(x[0], x[1], x[4]).e_y))
    return np.array(errs)


@pytest.mark.parametrize("name", ["mpc", "pid", "stanley", "pure_pursuit", "lqr"])
def test_tuned_controllers_drive_a_loop_of_ones_own(name: str) -> None:
    sc = tb.Scenario.builtin("curve")
    ctrl = tb.controller(name, sc, tb.SimConfig(perception="truth"))
    assert ctrl.name == name.replace("_", "-") and ctrl.knobs == tb.tuned_knobs(name)
    assert tb.tuned_knobs(name) == tb.tuned_knobs(name, "tenth")
    e = drive(ctrl, sc, 6.0)
    assert np.max(e) < 0.4 * sc.lane_width and np.median(e[90:]) < 0.05, (np.max(e), np.median(e[90:]))


def test_full_size_gains_are_scaled_and_knobs_are_used() -> None:
    """The testbed's PID for the full-size car is mpc.Pid with the 1:10
    gains divided by the size ratio L / 0.3302 m, the speed scale by its
    square root, and the knobs applied (testbed::controllers::build_for)."""
    full = tb.Scenario.builtin("curve", "full")
    car = vehicle.VehicleParams.ford_escort()
    k1, k2 = 0.7, 1.3
    d = mpc.PidConfig()
    scale = car.wheelbase / 0.3302
    want = mpc.Pid(
        car,
        mpc.PidConfig(
            kp=k1 * d.kp / scale,
            ki=k1 * d.ki / scale,
            kd=k2 * d.kd / scale,
            k_heading=k2 * d.k_heading,
            nominal_speed=d.nominal_speed * math.sqrt(scale),
        ),
    )
    got = tb.controller("pid", full, knobs=[k1, k2])
    assert got.knobs == (k1, k2)
    path = vehicle.Path(full.centerline)
    for i in range(20):
        st = vehicle.VehicleState(x=2.0 * i, y=0.3 - 0.01 * i, yaw=0.02, v=full.speed)
        a, _ = got.step(st, path, 1 / 30)
        b, _ = want.step(st, path, 1 / 30)
        assert a.steer == pytest.approx(b.steer, abs=1e-12)
    # Without knobs: the tuned ones, a different command from the same state.
    st = vehicle.VehicleState(x=0.0, y=0.3, yaw=0.02, v=full.speed)
    tuned, _ = tb.controller("pid", full).step(st, path, 1 / 30)
    mine, _ = tb.controller("pid", full, knobs=[k1, k2]).step(st, path, 1 / 30)
    assert abs(tuned.steer - mine.steer) > 1e-4
    with pytest.raises(lanempc.LanempcError, match="unknown controller"):
        tb.controller("bang-bang", full)


@pytest.mark.parametrize("name", ["mpc", "pid", "stanley", "pure_pursuit", "lqr"])
def test_knobs_are_tuned_per_scale(name: str) -> None:
    """A scenario's scale picks the knobs `testbed tune --scale` chose for it
    (testbed::controllers::ControllerKind::tuned_knobs)."""
    full = tb.controller(name, tb.Scenario.builtin("curve", "full"), tb.SimConfig(perception="truth"))
    assert full.knobs == tb.tuned_knobs(name, "full")
    assert all(k > 0 for k in full.knobs)
    with pytest.raises(lanempc.LanempcError, match="scale"):
        tb.tuned_knobs(name, "half")
