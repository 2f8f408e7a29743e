"""The metric bird's-eye geometry from a camera and its mount
(``PipelineConfig.set_birds_eye_mount`` and ``lanempc.ros.core.apply_camera``,
the path a ``CameraInfo`` takes into the node and the bag replay).

Truth: ``SynthCamera`` renders the road through a camera and mount that the
preset does not know; its ``lane_truth`` is the renderer's own road geometry
at the pose, independent of the pipeline.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lanempc import LanempcError, lane
from lanempc.ros.core import apply_camera

#: A camera that is not the preset's: wider lens (fx = 300 px instead of
#: 380), off-centre principal point, mounted lower, further back, steeper.
OTHER_CAMERA = lane.Camera.pinhole(640, 480, 300.0, 305.0, 330.0, 250.0)
OTHER_MOUNT = lane.CameraMount(x=0.15, y=0.02, height=0.20, pitch=math.radians(27.0))
#: Poses (x, y, yaw) on a straight lane: offsets both sides, headings both ways.
POSES = [(0.0, -0.10, 0.04), (1.0, 0.08, -0.05), (2.0, 0.0, 0.0), (3.0, 0.12, 0.02)]


def other_render() -> lane.SynthCamera:
    cfg = lane.SynthConfig.f1tenth_default()
    cfg.road, cfg.road_start, cfg.road_end = "straight", -5.0, 100.0
    cfg.camera, cfg.mount = OTHER_CAMERA, OTHER_MOUNT
    return lane.SynthCamera(cfg)


def errors(pipe_cfg: lane.PipelineConfig) -> tuple[float, float, float]:
    """Largest |offset|, |heading| and |lane width| errors over POSES (m, rad, m),
    each frame through a fresh pipeline (no tracker memory)."""
    cam = other_render()
    off, head, width = [], [], []
    for pose in POSES:
        est = lane.LanePipeline(pipe_cfg).process(np.asarray(cam.render(*pose)), speed=1.5)
        truth = cam.lane_truth(*pose)
        assert est.status == "ok", (pose, est.status)
        off.append(abs(est.offset - truth["lateral_offset"]))
        head.append(abs(est.heading - truth["heading_error"]))
        width.append(abs(est.lane_width - cam.config.lane_width))
    return max(off), max(head), max(width)


def test_camera_and_mount_make_the_estimate_metric_again() -> None:
    # The preset's geometry is wrong for this camera: lane width and offset
    # come out wrong (this is what the fix has to change).
    preset = lane.PipelineConfig.synthetic_f1tenth()
    _, _, w_wrong = errors(preset)
    assert w_wrong > 0.1
    # With the true camera and mount the estimate matches the renderer's truth.
    cfg = lane.PipelineConfig.synthetic_f1tenth()
    cfg.set_birds_eye_mount(OTHER_CAMERA, OTHER_MOUNT)
    assert cfg.birds_eye_kind == "mount"
    cam, mount, grid = cfg.birds_eye_mount  # type: ignore[misc]
    assert cam == OTHER_CAMERA and mount == OTHER_MOUNT
    assert grid == preset.birds_eye_mount[2]  # type: ignore[index]
    off, head, width = errors(cfg)
    assert off < 0.012 and head < math.radians(0.8) and width < 0.03, (off, head, width)


def test_apply_camera_takes_intrinsics_and_mount() -> None:
    cfg = lane.PipelineConfig.synthetic_f1tenth()
    # A CameraInfo of another size is scaled to the pipeline's input.
    apply_camera(cfg, OTHER_CAMERA.scaled(1280, 960), OTHER_MOUNT)
    cam, mount, _ = cfg.birds_eye_mount  # type: ignore[misc]
    assert mount == OTHER_MOUNT
    assert np.allclose(cam.K, OTHER_CAMERA.K, atol=1e-9)
    assert not cfg.has_undistort  # no distortion in the CameraInfo
    off, head, width = errors(cfg)
    assert off < 0.012 and head < math.radians(0.8) and width < 0.03, (off, head, width)
    # Without a mount a metric preset keeps its own mount and takes the intrinsics.
    cfg2 = lane.PipelineConfig.synthetic_f1tenth()
    own_mount = cfg2.birds_eye_mount[1]  # type: ignore[index]
    apply_camera(cfg2, OTHER_CAMERA)
    assert cfg2.birds_eye_mount[1] == own_mount  # type: ignore[index]
    assert cfg2.birds_eye_mount[0] == OTHER_CAMERA  # type: ignore[index]


def test_preset_geometry_given_back_changes_nothing() -> None:
    cam = other_render()
    frame = np.asarray(cam.render(*POSES[0]))
    preset = lane.PipelineConfig.synthetic_f1tenth()
    same = lane.PipelineConfig.synthetic_f1tenth()
    same.set_birds_eye_mount(*same.birds_eye_mount)  # type: ignore[misc]
    a = lane.LanePipeline(preset).process(frame, speed=1.5)
    b = lane.LanePipeline(same).process(frame, speed=1.5)
    assert a.to_dict() == b.to_dict()


def test_homography_preset_needs_a_grid() -> None:
    cfg = lane.PipelineConfig.udacity_advanced()
    assert cfg.birds_eye_mount is None
    w, h = cfg.resize or (cfg.input_width, cfg.input_height)
    cam = lane.Camera.pinhole(w, h, 0.9 * w, 0.9 * w, w / 2, h / 2)
    mount = lane.CameraMount(x=1.5, height=1.3, pitch=math.radians(5.0))
    with pytest.raises(LanempcError, match="grid"):
        cfg.set_birds_eye_mount(cam, mount)
    with pytest.raises(LanempcError, match="grid"):
        apply_camera(cfg, cam, mount)
    grid = (6.0, 30.0, 4.0, -4.0, 10.0)
    apply_camera(cfg, cam, mount, grid)
    assert cfg.birds_eye_kind == "mount"
    assert cfg.birds_eye_mount[2] == grid  # type: ignore[index]
    assert cfg.birds_eye_size == (80, 240)
    # Without a mount a homography preset only takes the undistortion.
    cfg2 = lane.PipelineConfig.udacity_advanced()
    apply_camera(cfg2, lane.Camera(cam.K, [-0.2, 0.05, 0, 0, 0], w, h))
    assert cfg2.birds_eye_kind == "homography" and cfg2.has_undistort


@pytest.mark.parametrize(
    ("camera", "grid", "what"),
    [
        (lane.Camera.pinhole(320, 240, 150.0, 150.0, 160.0, 120.0), None, "working image"),
        (OTHER_CAMERA, (2.0, 1.0, 0.6, -0.6, 100.0), "x_far > x_near"),
        (OTHER_CAMERA, (0.3, 2.3, 0.6, -0.6, 1e6), "each side"),
        (OTHER_CAMERA, (0.3, math.nan, 0.6, -0.6, 100.0), "finite"),
    ],
)
def test_bad_geometry_is_a_clear_error(camera, grid, what) -> None:
    cfg = lane.PipelineConfig.synthetic_f1tenth()
    before = cfg.birds_eye_mount
    with pytest.raises(LanempcError, match=what):
        cfg.set_birds_eye_mount(camera, OTHER_MOUNT, grid)
    assert cfg.birds_eye_mount == before  # nothing changed


def test_four_points_give_the_same_metric_view() -> None:
    """Four ground points seen through the other camera (their pixels from
    the camera model) and their places on the preset's ground grid: the
    homography view they define reads the renderer's truth as well as the
    camera + mount view."""
    cv2 = pytest.importorskip("cv2")
    x_near, x_far, y_left, y_right, ppm = lane.PipelineConfig.synthetic_f1tenth().birds_eye_mount[2]  # type: ignore[index]
    ground = np.array([[0.7, 0.35], [0.7, -0.35], [2.2, 0.6], [2.2, -0.6]])
    src = OTHER_MOUNT.ground_to_pixel(OTHER_CAMERA, ground)
    dst = np.column_stack([(y_left - ground[:, 1]) * ppm - 0.5, (x_far - ground[:, 0]) * ppm - 0.5])
    size = (round((y_left - y_right) * ppm), round((x_far - x_near) * ppm))
    cfg = lane.PipelineConfig.synthetic_f1tenth()
    cfg.set_birds_eye_points(src, dst, size, x_near + 0.5 / ppm, 1 / ppm, 1 / ppm, y_left * ppm - 0.5)
    assert cfg.birds_eye_kind == "homography" and cfg.birds_eye_size == size
    # The homography is OpenCV's for the same points.
    want = cv2.getPerspectiveTransform(src.astype(np.float32), dst.astype(np.float32))
    assert np.allclose(cfg.homography, want, rtol=1e-5, atol=1e-6)
    off, head, width = errors(cfg)
    assert off < 0.012 and head < math.radians(0.8) and width < 0.03, (off, head, width)
    with pytest.raises(LanempcError, match="collinear"):
        cfg.set_birds_eye_points([[0, 0], [1, 1], [2, 2], [0, 5]], dst, size, 0.4, 0.01, 0.01)
    with pytest.raises(LanempcError, match="pixel_scale"):
        cfg.set_birds_eye_points(src, dst, size, 0.4, -0.01, 0.01)
    assert cfg.birds_eye_kind == "homography" and np.allclose(cfg.homography, want, rtol=1e-5)
