"""The camera, mount, pipeline and car of a testbed run, set from Python
(``SimConfig(camera=..., mount=..., pipeline=..., vehicle=...)``, issue 13
item 3). Truth: the simulator's own CoG lateral error (``e_y``), which no
perception touches."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

import lanempc
from lanempc import lane, vehicle
from lanempc import testbed as tb

#: Not the 1:10 preset's camera (fx 380, 0.15 m high, 20 degrees down).
CAMERA = lane.Camera.pinhole(640, 480, 300.0, 305.0, 330.0, 250.0)
MOUNT = lane.CameraMount(x=0.05, y=0.02, height=0.20, pitch=math.radians(27.0))


def perception_error(r: dict) -> float:
    """Median |perceived - true| lateral error over the run, m."""
    p, t = np.asarray(r["e_y_perceived"]), np.asarray(r["e_y"])
    ok = np.isfinite(p)
    assert ok.sum() > 20
    return float(np.median(np.abs(p[ok] - t[ok])))


def test_another_camera_drives_with_its_own_geometry() -> None:
    cfg = tb.SimConfig(perception="camera", duration_s=6.0, camera=CAMERA, mount=MOUNT)
    assert cfg.camera == CAMERA and cfg.mount == MOUNT and cfg.pipeline is None
    r = tb.run("curve", "mpc", cfg)
    s = r["summary"]["controllers"][0]
    assert s["lane_departures"] == 0
    good = perception_error(r)
    assert good < 0.02
    # The same frames through the preset's geometry (given explicitly) misread.
    cfg.pipeline = lane.PipelineConfig.synthetic_f1tenth()
    wrong = tb.run("curve", "mpc", cfg)
    finite = np.isfinite(np.asarray(wrong["e_y_perceived"])).sum() > 20
    assert not finite or perception_error(wrong) > 2 * max(good, 0.01)


def test_a_pipeline_that_matches_the_camera_is_used_as_given() -> None:
    pipe = lane.PipelineConfig.synthetic_f1tenth()
    pipe.set_birds_eye_mount(CAMERA, MOUNT)
    auto = tb.SimConfig(perception="camera", duration_s=3.0, camera=CAMERA, mount=MOUNT)
    given = auto.copy()
    given.pipeline = pipe
    a, b = tb.run("straight", "mpc", auto), tb.run("straight", "mpc", given)
    assert np.array_equal(a["e_y"], b["e_y"])  # the same geometry, bit for bit


def test_the_vehicle_replaces_the_scenarios_car() -> None:
    heavy = vehicle.VehicleParams(base="f1tenth", mass=7.0, steer_max=0.2, steer_min=-0.2)
    cfg = tb.SimConfig(perception="truth", duration_s=4.0, vehicle=heavy)
    r = tb.run("curve", "pid", cfg)
    # The plant steers within this car's limits, not the preset's 0.4189 rad.
    assert np.max(np.abs(r["steer"])) <= 0.2 + 1e-9
    base = tb.run("curve", "pid", tb.SimConfig(perception="truth", duration_s=4.0))
    assert not np.array_equal(r["e_y"], base["e_y"])
    with pytest.raises(lanempc.LanempcError, match="mass"):
        tb.SimConfig(vehicle=vehicle.VehicleParams(base="f1tenth", mass=-1.0))


def test_fields_round_trip_and_pickle() -> None:
    cfg = tb.SimConfig(
        camera=CAMERA,
        mount=MOUNT,
        vehicle=vehicle.VehicleParams.bmw_320i(),
        odometry_noise=(0.02, 0.005),
        renderer="fast",
    )
    back = pickle.loads(pickle.dumps(cfg))
    assert back.renderer == "fast"
    assert back == cfg
    assert back.camera == CAMERA and back.mount == MOUNT
    assert back.vehicle == vehicle.VehicleParams.bmw_320i()
    assert back.odometry_noise == (0.02, 0.005)
    assert pickle.loads(pickle.dumps(CAMERA)) == CAMERA
    cfg.pipeline = lane.PipelineConfig.synthetic_f1tenth()
    with pytest.raises(lanempc.LanempcError, match="pickled"):
        pickle.dumps(cfg)
    with pytest.raises(lanempc.LanempcError, match="odometry"):
        tb.SimConfig(odometry_noise=(-0.1, 0.0))


def test_the_fast_renderer_drives_like_the_reference() -> None:
    """``renderer="fast"`` draws other frames (another asphalt and noise draw),
    which the pipeline reads as well as the reference renderer's."""
    runs = {r: tb.run("curve", "mpc", tb.SimConfig(duration_s=4.0, renderer=r)) for r in ("reference", "fast")}
    ref, fast = runs["reference"], runs["fast"]
    assert (ref["summary"]["renderer"], fast["summary"]["renderer"]) == ("reference", "fast")
    assert not np.array_equal(ref["e_y_perceived"], fast["e_y_perceived"])
    assert fast["summary"]["controllers"][0]["lane_departures"] == 0
    assert perception_error(fast) < 0.01
    assert perception_error(fast) < 2 * perception_error(ref) + 0.002
    with pytest.raises(lanempc.LanempcError, match="renderer"):
        tb.SimConfig(renderer="raytrace")
