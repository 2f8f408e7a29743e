"""Synthetic camera: frame format, analytic symmetry, line positions against the
camera geometry (independent pinhole computation), ground truth."""

import math

import numpy as np
import pytest

from lanempc import LanempcError
from lanempc.lane import MONOSIM_START_POSE, Camera, CameraMount, SynthCamera, SynthConfig

F, H_CAM, PITCH, X_CAM = 380.0, 0.15, math.radians(20), 0.10


def symmetric_config(**kw):
    """F1TENTH camera with the principal point on the image's mirror axis
    (u = (W - 1) / 2 with pixel centres at integers) and flat asphalt."""
    cam = Camera.pinhole(640, 480, F, F, 319.5, 240.0)
    mount = CameraMount(x=X_CAM, y=0.0, height=H_CAM, pitch=PITCH)
    return SynthConfig(camera=cam, mount=mount, noise_amplitude=0, **kw)


def expected_pixel(gx, gy):
    """Ground point (vehicle frame) to pixel by the pinhole model written out:
    optical axes z = (cos p, 0, -sin p), x = (0, -1, 0), y = (-sin p, 0, -cos p)."""
    d = np.array([gx - X_CAM, gy, -H_CAM])
    X = d @ [0.0, -1.0, 0.0]
    Y = d @ [-math.sin(PITCH), 0.0, -math.cos(PITCH)]
    Z = d @ [math.cos(PITCH), 0.0, -math.sin(PITCH)]
    return 319.5 + F * X / Z, 240.0 + F * Y / Z


def bright_runs(row, thresh=160):
    """Centroids (intensity-weighted, above the asphalt level) of the bright runs of a grey row."""
    g = row.astype(float)
    on = g > thresh
    runs, start = [], None
    for i, b in enumerate(np.append(on, False)):
        if b and start is None:
            start = i
        elif not b and start is not None:
            lo, hi = max(start - 2, 0), min(i + 2, len(g))
            w = np.clip(g[lo:hi] - 80.0, 0, None)
            runs.append(float((np.arange(lo, hi) * w).sum() / w.sum()))
            start = None
    return runs


def test_frame_shape_dtype_and_presets():
    for cfg in (SynthConfig.f1tenth_default(), SynthConfig.full_size_default()):
        cam = SynthCamera(cfg)
        img = cam.render(0.0, 0.0, 0.0)
        assert img.shape == (480, 640, 3) and img.dtype == np.uint8
        assert (cam.width, cam.height) == (640, 480)
    assert SynthConfig.full_size_default().lane_width == 3.6
    m = SynthConfig.monosim()
    assert m.road == "monosim" and m.mount.height == 0.83
    cam = SynthCamera(m)
    img = cam.render(*MONOSIM_START_POSE)
    assert img.shape == (480, 640, 3)
    truth = cam.lane_truth(*MONOSIM_START_POSE)
    # The documented start pose (0, -46) m lies on the centre line; its 135 deg
    # yaw is the lap's direction to within the track's 2.4 deg tangent there.
    assert abs(truth["lateral_offset"]) < 0.05 and abs(truth["heading_error"]) < 0.1
    assert "SynthConfig(" in repr(m)


def test_new_array_each_call_and_rgb_order():
    cam = SynthCamera(symmetric_config())
    a = cam.render(0.0, 0.0, 0.0)
    b = cam.render(0.0, 0.0, 0.0, order="rgb")
    assert a is not b and not np.shares_memory(a, b)
    np.testing.assert_array_equal(b, a[..., ::-1])
    # The sky is (150, 190, 235) RGB: BGR order by default.
    np.testing.assert_array_equal(a[0, 0], [235, 190, 150])
    assert cam.frame_index == 2


def test_straight_road_from_lane_centre_is_mirror_symmetric():
    cam = SynthCamera(symmetric_config())
    img = cam.render(0.0, 0.0, 0.0).astype(int)
    lower = img[110:]  # below the horizon (row 240 - 380 tan 20 deg = 101.7)
    diff = np.abs(lower - lower[:, ::-1, :])
    assert diff.max() <= 1, diff.max()
    # Not trivially symmetric: both lines are there.
    gray = lower.mean(axis=2)
    assert (gray[:, :320] > 160).sum() > 500 and (gray[:, 320:] > 160).sum() > 500
    # Off-centre, the symmetry breaks.
    off = cam.render(0.0, 0.1, 0.0).astype(int)[110:]
    assert np.abs(off - off[:, ::-1, :]).max() > 100


@pytest.mark.parametrize("dy", [0.0, 0.1, -0.15])
def test_lines_are_where_the_pinhole_model_puts_them(dy):
    """Car at world y = dy on the straight road (lines at y = +-0.4 m): the
    lines are at vehicle y = +-0.4 - dy; moving left moves them right."""
    cam = SynthCamera(symmetric_config())
    gray = cam.render(0.0, dy, 0.0).mean(axis=2)
    checked = 0
    for gx in (0.6, 0.8, 1.0, 1.5):
        for side in (0.4, -0.4):
            # The projected line is straight (no distortion): interpolate its
            # u at an integer row between two projected points.
            u1, v1 = expected_pixel(gx, side - dy)
            u2, v2 = expected_pixel(gx + 0.05, side - dy)
            r = int(round(v1))
            u = u1 + (r - v1) * (u2 - u1) / (v2 - v1)
            if not 30 < u < 610:
                continue
            runs = bright_runs(gray[r])
            near = min(runs, key=lambda c: abs(c - u))
            assert abs(near - u) < 0.5, (gx, side, dy, near, u, runs)
            checked += 1
    assert checked >= 5


def test_moving_left_shifts_lines_right():
    cam = SynthCamera(symmetric_config())
    row = int(round(expected_pixel(1.0, 0.4)[1]))
    base = bright_runs(cam.render(0.0, 0.0, 0.0).mean(axis=2)[row])
    left = bright_runs(cam.render(0.0, 0.1, 0.0).mean(axis=2)[row])
    assert len(base) == 2 and len(left) == 2
    assert left[0] > base[0] + 5 and left[1] > base[1] + 5


def test_lane_truth_on_straight_and_curve():
    cam = SynthCamera(symmetric_config())
    t = cam.lane_truth(3.0, 0.1, 0.05)
    assert t["lateral_offset"] == pytest.approx(0.1, abs=1e-12)
    assert t["heading_error"] == pytest.approx(0.05, abs=1e-12)
    assert t["curvature"] == 0.0
    assert t["s"] == pytest.approx(3.0 + 5.0, abs=1e-12)  # road starts at x = -5
    curve = SynthCamera(SynthConfig(road="curve", radius=-8.0, noise_amplitude=0))
    t = curve.lane_truth(0.0, 0.0, 0.0)
    assert t["curvature"] == pytest.approx(-1 / 8.0)
    assert abs(t["lateral_offset"]) < 1e-9
    assert curve.center_line.shape[1] == 2
    np.testing.assert_allclose(cam.left_line[:, 1], 0.4)
    np.testing.assert_allclose(cam.right_line[:, 1], -0.4)
    # The ground point of the bottom-centre pixel lies straight ahead.
    g = cam.ground_point(320, 479)
    assert g is not None and g[0] > X_CAM and abs(g[1]) < 0.01
    assert cam.ground_point(0, 0) is None and cam.ground_point(-1, 5) is None


def test_custom_path_and_properties():
    path = np.array([[0.0, 0.0], [5.0, 0.5], [10.0, 2.0]])
    cfg = SynthConfig(path=path, lane_width=1.0, center_color="yellow", center_dashed=(0.3, 0.2))
    assert cfg.road == "path"
    np.testing.assert_array_equal(cfg.path, path)
    cfg.lane_width = 0.9
    assert cfg.lane_width == 0.9 and cfg.center_color == "yellow"
    SynthCamera(cfg).render(0.0, 0.0, 0.0)
    cfg.path = None
    assert cfg.road == "straight"


def test_sensor_noise_changes_frames_and_replays():
    cam = SynthCamera(symmetric_config(sensor_noise_std=5.0, seed=3))
    a = cam.render(0.0, 0.0, 0.0)
    b = cam.render(0.0, 0.0, 0.0)
    assert (a != b).any()
    cam.frame_index = 0
    np.testing.assert_array_equal(cam.render(0.0, 0.0, 0.0), a)
    cam.set_brightness(0.5)
    with pytest.raises(LanempcError, match="brightness"):
        cam.set_brightness(11.0)


@pytest.mark.parametrize(
    "kw, what",
    [
        (dict(brightness=-1.0), "brightness"),
        (dict(sensor_noise_std=float("nan")), "sensor_noise_std"),
        (dict(lane_width=0.0), "lane_width"),
        (dict(marking_width=2.0), "marking_width"),
        (dict(road="zigzag"), "road"),
        (dict(road="path"), "path"),
        (dict(road="curve", radius=0.1), "radius"),
        (dict(road_start=5.0, road_end=1.0), "x_from < x_to"),
        (dict(edge_color="pink"), "colour"),
        (dict(edge_dashed=(0.0, 1.0)), "edge_dashed"),
        (dict(path=np.zeros((1, 2))), "path"),
        (dict(mount=CameraMount(height=-1.0)), "height"),
    ],
)
def test_bad_config_is_a_clear_error(kw, what):
    with pytest.raises(LanempcError, match=what):
        SynthCamera(SynthConfig(**kw))


def test_bad_pose_and_order():
    cam = SynthCamera(symmetric_config())
    with pytest.raises(LanempcError, match="finite"):
        cam.render(float("nan"), 0.0, 0.0)
    with pytest.raises(LanempcError, match="1e6"):
        cam.render(1e9, 0.0, 0.0)
    with pytest.raises(LanempcError, match="order"):
        cam.render(0.0, 0.0, 0.0, order="hsv")
    with pytest.raises(LanempcError, match="finite"):
        cam.lane_truth(0.0, float("inf"), 0.0)
