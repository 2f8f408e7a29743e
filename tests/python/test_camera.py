"""Camera model and ROS camera_info I/O: parity with OpenCV and the ROS format."""

import math

import cv2
import numpy as np
import pytest

from lanempc import LanempcError
from lanempc.lane import Camera, CameraMount, read_camera_info

K = np.array([[1150.0, 0.0, 665.0], [0.0, 1145.0, 388.0], [0.0, 0.0, 1.0]])
DIST = np.array([-0.24, -0.05, -0.0007, 0.0001, 0.02])

# A camera_info file in the layout the ROS camera_calibration package writes
# (written by hand here: comments, a multi-line flow list, a block list).
ROS_YAML = """\
# oST-style header comment
image_width: 640
image_height: 480
camera_name: narrow_stereo/left
camera_matrix:
  rows: 3
  cols: 3
  data: [430.215550, 0.000000, 306.691343,
         0.000000, 430.531693, 227.224800,
         0.000000, 0.000000, 1.000000]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data:
  - -0.337586
  - 0.111095
  - -0.000003
  - -0.000001
  - 0.000000
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [430.215550, 0.0, 306.691343, 0.0, 0.0, 430.531693, 227.2248, 0.0, 0.0, 0.0, 1.0, 0.0]
"""


def test_properties_and_repr():
    cam = Camera(K, DIST, width=1280, height=720)
    assert cam.width == 1280 and cam.height == 720
    assert (cam.fx, cam.fy, cam.cx, cam.cy, cam.skew) == (1150.0, 1145.0, 665.0, 388.0, 0.0)
    np.testing.assert_array_equal(cam.K, K)
    np.testing.assert_array_equal(cam.dist, DIST)
    assert cam.K.shape == (3, 3) and cam.dist.shape == (5,)
    assert "fx=1150" in repr(cam)
    # 4 coefficients: k3 = 0; none: all zero; OpenCV's (1, 5) shape accepted.
    np.testing.assert_array_equal(Camera(K, DIST[:4], 1280, 720).dist, [*DIST[:4], 0.0])
    np.testing.assert_array_equal(Camera(K).dist, np.zeros(5))
    assert Camera(K, DIST.reshape(1, 5), 1280, 720) == cam


def test_parses_ros_camera_info():
    cam = Camera.from_camera_info(ROS_YAML)
    assert (cam.width, cam.height) == (640, 480)
    np.testing.assert_allclose(
        cam.K, [[430.215550, 0, 306.691343], [0, 430.531693, 227.224800], [0, 0, 1]], rtol=0, atol=0
    )
    np.testing.assert_array_equal(cam.dist, [-0.337586, 0.111095, -0.000003, -0.000001, 0.0])
    info = read_camera_info(ROS_YAML)
    assert info["camera_name"] == "narrow_stereo/left"
    assert info["distortion_model"] == "plumb_bob"
    assert info["camera"] == cam
    np.testing.assert_array_equal(info["rectification_matrix"], np.eye(3))
    assert info["projection_matrix"].shape == (3, 4)
    assert info["projection_matrix"][1, 2] == 227.2248


def test_camera_info_round_trip(tmp_path):
    cam = Camera(K, DIST, 1280, 720)
    text = cam.to_camera_info("front cam")
    assert Camera.from_camera_info(text) == cam
    assert read_camera_info(text)["camera_name"] == "front cam"
    p = tmp_path / "cam.yaml"
    cam.save(p, name="front")
    back = Camera.load(p)
    assert back == cam  # bit for bit (shortest round-trip number formatting)
    assert Camera.load(str(p)) == cam
    # The written file is plain YAML: its keys as ROS expects them.
    lines = p.read_text().splitlines()
    assert "image_width: 1280" in lines and "distortion_model: plumb_bob" in lines


@pytest.mark.parametrize(
    "text, what",
    [
        ("", "missing"),
        ("image_width: 640\nimage_height: 480\n", "camera_matrix"),
        (ROS_YAML.replace("image_width: 640", "image_width: -3"), "image_width"),
        (ROS_YAML.replace("430.215550, 0.000000", "abc, 0.000000"), "not a number"),
        (ROS_YAML.replace("  cols: 3\n  data: [430", "  cols: 4\n  data: [430"), "values"),
        (ROS_YAML.replace("distortion_model: plumb_bob", "distortion_model: equidistant"), "equidistant"),
        (ROS_YAML.replace("[430.215550,", "430.215550,"), "flow list"),
        (ROS_YAML.replace("430.215550, 0.000000, 306", "0.0, 0.000000, 306"), "focal"),
    ],
)
def test_malformed_camera_info_is_a_clear_error(text, what):
    with pytest.raises(LanempcError, match=what):
        Camera.from_camera_info(text)


def test_load_missing_file_is_an_error(tmp_path):
    with pytest.raises(LanempcError, match="reading"):
        Camera.load(tmp_path / "nope.yaml")


def test_project_matches_cv2_project_points():
    cam = Camera(K, DIST, 1280, 720)
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(-0.4, 0.4, 200), rng.uniform(-0.25, 0.25, 200), rng.uniform(0.5, 3.0, 200)])
    ours = cam.project(pts)
    cv, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K, DIST)
    assert ours.shape == (200, 2) and ours.dtype == np.float64
    np.testing.assert_allclose(ours, cv.reshape(-1, 2), atol=1e-9)
    # Behind the camera: NaN rows, not an exception.
    out = cam.project([[0.0, 0.0, -1.0], [0.1, 0.0, 1.0]])
    assert np.isnan(out[0]).all() and np.isfinite(out[1]).all()
    assert cam.project(np.zeros((0, 3))).shape == (0, 2)


def test_undistort_and_unproject_match_cv2():
    cam = Camera(K, DIST, 1280, 720)
    u, v = np.meshgrid(np.linspace(100, 1180, 7), np.linspace(80, 640, 5))
    px = np.column_stack([u.ravel(), v.ravel()])
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 500, 1e-14)
    cv = cv2.undistortPoints(px.reshape(-1, 1, 2), K, DIST, P=K, criteria=crit).reshape(-1, 2)
    ours = cam.undistort_points(px)
    np.testing.assert_allclose(ours, cv, atol=1e-6)
    # distort_points inverts undistort_points.
    np.testing.assert_allclose(cam.distort_points(ours), px, atol=1e-6)
    rays = cam.unproject(px)
    np.testing.assert_allclose(np.linalg.norm(rays, axis=1), 1.0, atol=1e-12)
    assert (rays[:, 2] > 0).all()
    # Projecting the rays gives the pixels back.
    np.testing.assert_allclose(cam.project(rays), px, atol=1e-6)


def test_scaled_matches_resize_convention():
    cam = Camera(K, DIST, 1280, 720)
    half = cam.scaled(640, 360)
    assert half.fx == 575.0 and half.cx == (665.0 + 0.5) * 0.5 - 0.5
    np.testing.assert_array_equal(half.dist, DIST)


@pytest.mark.parametrize(
    "k, dist, w, h, what",
    [
        (np.eye(2), None, 640, 480, "shape"),
        (np.where(np.eye(3) == 1, np.nan, 0.0), None, 640, 480, "finite"),
        (np.array([[100.0, 0, 1], [1.0, 100, 1], [0, 0, 1]]), None, 640, 480, "form"),
        (np.array([[-100.0, 0, 1], [0, 100, 1], [0, 0, 1]]), None, 640, 480, "focal"),
        (K, [1.0, 2.0], 640, 480, "dist"),
        (K, [np.nan] * 5, 640, 480, "finite"),
        (K, None, 0, 480, "width"),
        (K, None, 640, -1, "width"),
        ("abc", None, 640, 480, "K"),
        (np.array([[1 + 1j] * 3] * 3), None, 640, 480, "real"),
    ],
)
def test_bad_camera_input_is_a_clear_error(k, dist, w, h, what):
    with pytest.raises(LanempcError, match=what):
        Camera(k, dist, w, h)


def test_bad_point_shapes():
    cam = Camera(K, DIST, 1280, 720)
    with pytest.raises(LanempcError, match=r"\(N, 3\)"):
        cam.project(np.zeros((4, 2)))
    with pytest.raises(LanempcError, match=r"\(N, 2\)"):
        cam.undistort_points(np.zeros(5))
    with pytest.raises(LanempcError, match="numeric"):
        cam.unproject([["a", "b"]])


def test_mount_ground_maps_are_inverse_and_match_geometry():
    cam = Camera.pinhole(640, 480, 380.0, 380.0, 320.0, 240.0)
    m = CameraMount(x=0.1, y=0.0, height=0.15, pitch=math.radians(20))
    assert m.height == 0.15 and "pitch=" in repr(m)
    ground = np.array([[0.5, 0.0], [1.0, 0.2], [2.0, -0.3], [0.4, 0.1]])
    px = m.ground_to_pixel(cam, ground)
    np.testing.assert_allclose(m.pixel_to_ground(cam, px), ground, atol=1e-9)
    # Independent: the optical axes of a camera pitched down by p are
    # z = (cos p, 0, -sin p), x = (0, -1, 0), y = (-sin p, 0, -cos p).
    p = math.radians(20)
    for (gx, gy), (u, v) in zip(ground, px):
        d = np.array([gx - 0.1, gy, -0.15])
        X = d @ [0.0, -1.0, 0.0]
        Y = d @ [-math.sin(p), 0.0, -math.cos(p)]
        Z = d @ [math.cos(p), 0.0, -math.sin(p)]
        assert u == pytest.approx(320.0 + 380.0 * X / Z, abs=1e-9)
        assert v == pytest.approx(240.0 + 380.0 * Y / Z, abs=1e-9)
    # Ground homography agrees with pixel_to_ground (no distortion).
    H = m.ground_homography(cam)
    hom = np.column_stack([px, np.ones(len(px))]) @ H.T
    np.testing.assert_allclose(hom[:, :2] / hom[:, 2:], ground, atol=1e-9)
    R, t = m.camera_to_vehicle()
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    np.testing.assert_array_equal(t, [0.1, 0.0, 0.15])
    # Above the horizon: NaN.
    assert np.isnan(m.pixel_to_ground(cam, [[320.0, 0.0]])).all()
    m.height = -1.0
    with pytest.raises(LanempcError, match="height"):
        m.validate()
