"""Hypothesis fuzzing of every camera / synthetic camera / calibration entry
point: random shapes, dtypes, NaN/inf and extreme values give a valid result or
a LanempcError, never a crash (PanicException, SystemError, segfault)."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from lanempc import LanempcError
from lanempc.lane import (
    Camera,
    CameraMount,
    SynthCamera,
    SynthConfig,
    board_points,
    calibrate,
    calibrate_corners,
    find_chessboard_corners,
    ground_homography_from_board,
    mount_from_ground_board,
    read_camera_info,
)

FUZZ = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
dtypes = st.sampled_from([np.float64, np.float32, np.int32, np.uint8, np.bool_, np.complex128, object])


def arrays(max_dims=3, max_side=6):
    return hnp.array_shapes(min_dims=0, max_dims=max_dims, min_side=0, max_side=max_side).flatmap(
        lambda s: dtypes.flatmap(
            lambda d: hnp.arrays(d, s, elements=floats if d in (np.float64,) else None)
            if d is not object
            else st.just(np.empty(s, dtype=object))
        )
    )


CAM = Camera(np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]]), [-0.3, 0.1, 0.001, 0.0, 0.01], 640, 480)


def ok_or_lanempc(f, *a, **kw):
    try:
        return f(*a, **kw)
    except LanempcError:
        return None


@FUZZ
@given(arrays(), st.one_of(st.none(), arrays(max_dims=2)), st.integers(-5, 10**10), st.integers(-5, 10**10))
def test_fuzz_camera_constructor(k, dist, w, h):
    cam = ok_or_lanempc(Camera, k, dist, w, h)
    if cam is not None:
        assert np.isfinite(cam.K).all() and cam.fx > 0


@FUZZ
@given(hnp.arrays(np.float64, st.tuples(st.just(3), st.just(3)), elements=floats), hnp.arrays(np.float64, 5, elements=floats))
def test_fuzz_camera_values(k, dist):
    k[2] = [0, 0, 1]
    k[1, 0] = 0
    cam = ok_or_lanempc(Camera, k, dist, 640, 480)
    if cam is not None:
        p = cam.project(np.array([[0.1, 0.2, 1.0], [1e300, -1e300, 1e-300]]))
        assert p.shape == (2, 2)
        assert cam.undistort_points(np.array([[0.0, 0.0], [1e308, np.nan]])).shape == (2, 2)
        assert cam.unproject(np.array([[320.0, 240.0]])).shape == (1, 3)


@FUZZ
@given(arrays())
def test_fuzz_point_methods(pts):
    for f in (CAM.project, CAM.unproject, CAM.undistort_points, CAM.distort_points):
        out = ok_or_lanempc(f, pts)
        if out is not None:
            assert out.ndim == 2
    m = CameraMount()
    for f in (m.ground_to_pixel, m.pixel_to_ground):
        ok_or_lanempc(f, CAM, pts)


@FUZZ
@given(st.text(max_size=300) | st.sampled_from(["image_width: 1\nimage_height: 1\ncamera_matrix:\n  data: [1,0,0,0,1,0,0,0,1]\n", "a:\n  - 1\n  - [", "camera_matrix:\n  rows: 99999999999999999999\n"]))
def test_fuzz_camera_info_text(text):
    ok_or_lanempc(Camera.from_camera_info, text)
    ok_or_lanempc(read_camera_info, text)


@FUZZ
@given(floats, floats, floats, floats, floats, floats)
def test_fuzz_mount(x, y, h, roll, pitch, yaw):
    m = CameraMount(x, y, h, roll, pitch, yaw)
    ok_or_lanempc(m.validate)
    ok_or_lanempc(m.ground_homography, CAM)
    ok_or_lanempc(m.camera_to_vehicle)
    ok_or_lanempc(m.ground_to_pixel, CAM, np.array([[1.0, 0.0]]))


@FUZZ
@given(
    brightness=floats,
    noise=floats,
    lane_width=floats,
    marking_width=floats,
    radius=floats,
    start=floats,
    end=floats,
    road=st.sampled_from(["straight", "curve", "monosim"]),
    size=st.tuples(st.integers(1, 40), st.integers(1, 40)),
    f=st.floats(1e-3, 1e6),
    pitch=floats,
)
def test_fuzz_synth_config(brightness, noise, lane_width, marking_width, radius, start, end, road, size, f, pitch):
    cam = Camera.pinhole(size[0], size[1], f, f, size[0] / 2, size[1] / 2)
    cfg = SynthConfig(
        camera=cam,
        mount=CameraMount(pitch=pitch),
        brightness=brightness,
        sensor_noise_std=noise,
        lane_width=lane_width,
        marking_width=marking_width,
        radius=radius,
        road_start=start,
        road_end=end,
        road=road,
    )
    sc = ok_or_lanempc(SynthCamera, cfg)
    if sc is not None:
        img = sc.render(0.0, 0.0, 0.0)
        assert img.shape == (size[1], size[0], 3) and img.dtype == np.uint8


SMALL = SynthCamera(SynthConfig(camera=Camera.pinhole(32, 24, 20.0, 20.0, 16.0, 12.0)))


@FUZZ
@given(floats, floats, floats, st.sampled_from(["bgr", "rgb", "RGB", "hsv", ""]))
def test_fuzz_render_pose(x, y, yaw, order):
    img = ok_or_lanempc(SMALL.render, x, y, yaw, order)
    if img is not None:
        assert img.shape == (24, 32, 3)
    ok_or_lanempc(SMALL.lane_truth, x, y, yaw)


images = hnp.array_shapes(min_dims=1, max_dims=4, min_side=0, max_side=40).flatmap(
    lambda s: st.sampled_from([np.uint8, np.float64, np.int16, np.bool_]).flatmap(lambda d: hnp.arrays(d, s))
)


@FUZZ
@given(images, st.tuples(st.integers(-3, 12), st.integers(-3, 12)), st.sampled_from(["bgr", "rgb", "x"]))
def test_fuzz_find_chessboard(img, pattern, order):
    c = ok_or_lanempc(find_chessboard_corners, img, pattern, order)
    if c is not None:
        assert c.shape == (pattern[0] * pattern[1], 2)


@FUZZ
@given(st.lists(images, max_size=4), st.tuples(st.integers(-3, 12), st.integers(-3, 12)), floats)
def test_fuzz_calibrate(imgs, pattern, square):
    ok_or_lanempc(calibrate, imgs, pattern, square)
    ok_or_lanempc(board_points, pattern, square)


@FUZZ
@given(st.lists(arrays(max_side=60), max_size=5), st.tuples(st.integers(-2, 5000), st.integers(-2, 5000)), st.tuples(st.integers(-3, 10), st.integers(-3, 10)))
def test_fuzz_calibrate_corners(corners, size, pattern):
    ok_or_lanempc(calibrate_corners, corners, size, pattern)


@FUZZ
@given(st.integers(3, 6).flatmap(lambda n: st.tuples(hnp.arrays(np.float64, (n, 2), elements=floats), hnp.arrays(np.float64, (n, 2), elements=floats))))
def test_fuzz_ground_board(pts):
    ip, gp = pts
    ok_or_lanempc(mount_from_ground_board, CAM, ip, gp)
    ok_or_lanempc(ground_homography_from_board, CAM, ip, gp)


def test_calibrate_on_random_point_clouds_never_crashes():
    rng = np.random.default_rng(0)
    for _ in range(20):
        views = [rng.normal(300, 200, (54, 2)) for _ in range(rng.integers(3, 6))]
        ok_or_lanempc(calibrate_corners, views, (640, 480))
    # Identical views (degenerate): an error or a non-converged result, no crash.
    v = board_points()[:, :2] * 30 + 100
    ok_or_lanempc(calibrate_corners, [v, v, v], (640, 480))


@pytest.mark.parametrize("bad", [None, 3, "abc", [1, 2], [[1, 2, 3, 4]], object()])
def test_non_arrays(bad):
    for f in (find_chessboard_corners, CAM.project, CAM.undistort_points):
        with pytest.raises((LanempcError, TypeError)):
            f(bad)
