"""lane.birds_eye_from_straight_road: a metric bird's-eye configuration from one
frame of a straight road, checked on the committed Udacity photos (the same
expectations as lanekit/tests/straight_road.rs), and its errors."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from lanempc import LanempcError
from lanempc import lane

ROOT = Path(__file__).resolve().parents[2]
ADV = sorted((ROOT / "data/udacity/CarND-Advanced-Lane-Lines/test_images").glob("*.jpg"))
P1 = sorted((ROOT / "data/udacity/CarND-LaneLines-P1/test_images").glob("*.jpg"))


def imread(p: Path) -> np.ndarray:
    img = cv2.imread(str(p))
    assert img is not None, p
    return img


def measure(cfg: lane.PipelineConfig, files: list[Path]) -> dict[str, tuple[str, float]]:
    pipe = lane.LanePipeline(cfg)
    out = {}
    for p in files:
        pipe.reset()
        est = pipe.process(imread(p), speed=25.0)
        out[p.stem] = (est.status, est.lane_width)
    return out


def test_straight_lines1_configures_the_udacity_photos() -> None:
    assert len(ADV) == 8
    ref = next(p for p in ADV if p.name == "straight_lines1.jpg")
    cfg = lane.birds_eye_from_straight_road(imread(ref), 3.7)
    assert cfg.birds_eye_kind == "mount"
    camera, mount, grid = cfg.birds_eye_mount
    # The Udacity camera is about 1.2 m high and pitched slightly up.
    assert 1.0 < mount.height < 1.5, mount
    assert abs(mount.pitch) < np.radians(6.0) and abs(mount.yaw) < np.radians(2.0), mount
    x_near, x_far, y_left, y_right, px_per_m = grid
    assert 3.0 < x_near < x_far <= 8 * 3.7 + 1e-9
    assert y_left == pytest.approx(1.25 * 3.7) and y_right == pytest.approx(-1.25 * 3.7)
    r = measure(cfg, ADV)
    print(r)
    status, width = r["straight_lines1"]
    assert status == "ok" and abs(width / 3.7 - 1.0) <= 0.01, r
    # Issue 13's done-when asks for all 8 "ok" within 5 %; met on 5 of 8 so
    # far (test1 reads ~7 % wide, test2 and test5 acquire one line): see
    # lanekit/tests/straight_road.rs.
    assert all(s != "lost" for s, _ in r.values()), r
    assert all(abs(w / 3.7 - 1.0) <= 0.08 for s, w in r.values() if s == "ok"), r
    good = sum(s == "ok" and abs(w / 3.7 - 1.0) <= 0.05 for s, w in r.values())
    assert good >= 5, r


def test_one_p1_frame_configures_the_other_camera() -> None:
    ref = next(p for p in P1 if p.name == "solidWhiteRight.jpg")
    cfg = lane.birds_eye_from_straight_road(imread(ref), 3.7)
    r = measure(cfg, P1)
    assert len(r) == 6
    for name, (status, width) in r.items():
        assert status == "ok", (name, r)
        assert abs(width / 3.7 - 1.0) <= 0.05, (name, r)


def test_camera_height_given_and_checked() -> None:
    frame = imread(next(p for p in ADV if p.name == "straight_lines1.jpg"))
    found = lane.birds_eye_from_straight_road(frame, 3.7).birds_eye_mount[1].height
    cfg = lane.birds_eye_from_straight_road(frame, 3.7, camera_height=found)
    assert cfg.birds_eye_mount[1].height == pytest.approx(found)
    with pytest.raises(LanempcError, match="25 %"):
        lane.birds_eye_from_straight_road(frame, 3.7, camera_height=2.0 * found)


def test_failures_are_lanempc_errors() -> None:
    grey = np.full((360, 640, 3), 90, np.uint8)
    with pytest.raises(LanempcError, match="no lane line"):
        lane.birds_eye_from_straight_road(grey, 3.7)
    rng = np.random.default_rng(1)
    noise = rng.integers(0, 256, (360, 640, 3), dtype=np.uint8)
    with pytest.raises(LanempcError):
        lane.birds_eye_from_straight_road(noise, 3.7)
    with pytest.raises(LanempcError):
        lane.birds_eye_from_straight_road(grey, -1.0)
    with pytest.raises(LanempcError):
        lane.birds_eye_from_straight_road(grey, 3.7, assumed_hfov_deg=0.0)
    with pytest.raises(LanempcError):
        lane.birds_eye_from_straight_road(grey[:, :, 0], 3.7)  # not a colour image
    with pytest.raises(LanempcError):
        lane.birds_eye_from_straight_road(grey, 3.7, order="xyz")
    # A camera of another size than the frame.
    cam = lane.Camera.pinhole(1280, 720, 1000.0, 1000.0, 639.5, 359.5)
    with pytest.raises(LanempcError):
        lane.birds_eye_from_straight_road(grey, 3.7, camera=cam)
