"""Chessboard corners and calibration against OpenCV on the committed Udacity
camera_cal photos; ground-board extrinsics against a known mount (projected
with cv2.projectPoints); bad input."""

import glob
import math
import os
import re

import cv2
import numpy as np
import pytest

from lanempc import LanempcError
from lanempc.lane import (
    Camera,
    CameraMount,
    board_points,
    calibrate,
    calibrate_corners,
    find_chessboard_corners,
    ground_homography_from_board,
    mount_from_ground_board,
)

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CAL = os.path.join(ROOT, "data/udacity/CarND-Advanced-Lane-Lines/camera_cal")
PATTERN = (9, 6)
CRIT = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-3)


def photo(n):
    return cv2.imread(os.path.join(CAL, f"calibration{n}.jpg"))


def all_photos():
    files = glob.glob(os.path.join(CAL, "calibration*.jpg"))
    return sorted(files, key=lambda p: int(re.findall(r"(\d+)", os.path.basename(p))[0]))


def cv_corners(img):
    """OpenCV's reference: findChessboardCorners (default flags) + cornerSubPix
    (11 x 11 window, EPS|COUNT 1e-3 / 30), as the Rust fixture script."""
    gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    found, c = cv2.findChessboardCorners(gray, PATTERN, None)
    if not found:
        return None
    return cv2.cornerSubPix(gray, c, (5, 5), (-1, -1), CRIT).reshape(-1, 2).astype(float)


def unrefined(p):
    """OpenCV corners left on findChessboardCorners' half-pixel grid: cornerSubPix
    refused to move them (OpenCV's own quad detection misplaced them; the Rust
    test skips them the same way)."""
    return np.all(np.abs(p * 2 - np.round(p * 2)) < 1e-9, axis=-1)


def test_corners_match_opencv_on_udacity_photos():
    files = all_photos()
    assert len(files) == 20
    n_found, errs = 0, []
    for f in files:
        img = cv2.imread(f)
        ours = find_chessboard_corners(img, PATTERN)
        cv = cv_corners(img)
        name = os.path.basename(f)
        assert (ours is None) == (cv is None), name
        if cv is None:
            continue
        n_found += 1
        assert ours.shape == (54, 2) and ours.dtype == np.float64
        keep = ~unrefined(cv)
        assert keep.sum() >= 50, name
        e = np.hypot(*(ours - cv)[keep].T)  # same order as OpenCV's, not up to symmetry
        # The Rust tests' bounds: per view max < 0.5 px, mean < 0.1 px.
        assert e.max() < 0.5 and e.mean() < 0.1, (name, e.max(), e.mean())
        errs.append(e)
    assert n_found >= 17
    e = np.concatenate(errs)
    # ... and overall max < 0.05 px, mean < 0.005 px.
    assert e.max() < 0.05 and e.mean() < 0.005, (e.max(), e.mean())


def test_corners_grey_and_rgb_inputs_agree():
    img = photo(2)
    bgr = find_chessboard_corners(img)
    rgb = find_chessboard_corners(np.ascontiguousarray(img[..., ::-1]), order="rgb")
    gray = find_chessboard_corners(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY))
    np.testing.assert_array_equal(bgr, rgb)
    np.testing.assert_array_equal(bgr, gray)
    # A non-contiguous view is accepted (copied).
    big = np.zeros((img.shape[0], img.shape[1] + 2, 3), np.uint8)
    big[:, 1:-1] = img
    view = big[:, 1:-1]
    assert not view.flags.c_contiguous
    np.testing.assert_array_equal(find_chessboard_corners(view), bgr)


def test_no_board_and_wrong_pattern():
    assert find_chessboard_corners(np.full((200, 300), 128, np.uint8)) is None
    # calibration1.jpg: the board is cut off by the border (OpenCV rejects it too).
    assert find_chessboard_corners(photo(1)) is None
    with pytest.raises(LanempcError, match="wrong pattern size"):
        find_chessboard_corners(photo(2), (7, 5))


# Ten 1280x720 views OpenCV finds (calibration7 and 15 are 1281x721).
VIEWS = [2, 3, 6, 8, 9, 10, 11, 12, 13, 14]


def test_calibrate_matches_cv2_calibrate_camera():
    """calibrate() on 10 photos against cv2.calibrateCamera on the same photos
    (OpenCV's own corners): fx, fy, cx, cy within 1 %, RMS no worse than
    OpenCV's + 0.1 px (the issue's tolerances). About 2 s."""
    imgs = [photo(n) for n in VIEWS]
    cal = calibrate(imgs, PATTERN, square=0.025, outlier_rms_factor=math.inf)
    obj = (board_points(PATTERN, 0.025)).astype(np.float32)
    pts = [cv_corners(i).astype(np.float32) for i in imgs]
    rms, k, dist, _, _ = cv2.calibrateCamera([obj] * len(pts), pts, (1280, 720), None, None)
    c = cal.camera
    for ours, ref in [(c.fx, k[0, 0]), (c.fy, k[1, 1]), (c.cx, k[0, 2]), (c.cy, k[1, 2])]:
        assert abs(ours - ref) / ref < 0.01, (ours, ref)
    assert cal.rms_px <= rms + 0.1, (cal.rms_px, rms)
    assert cal.converged and cal.rejected == [] and all(cal.found)
    assert cal.view_rms_px.shape == (10,) and np.isfinite(cal.view_rms_px).all()
    # Overall RMS is the RMS of the views' RMS (all views have 54 corners).
    assert cal.rms_px == pytest.approx(math.sqrt(np.mean(cal.view_rms_px**2)), rel=1e-9)
    # Poses: reprojecting the board with cv2.projectPoints gives each view's RMS.
    for (rvec, tvec), corners, vr in zip(cal.poses, cal.corners, cal.view_rms_px):
        proj, _ = cv2.projectPoints(board_points(PATTERN, 0.025), rvec, tvec, c.K, c.dist)
        r = math.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - corners) ** 2, axis=1)))
        assert r == pytest.approx(vr, rel=1e-6)
        assert tvec[2] > 0  # boards in front of the camera
    # Output as camera_info, readable back.
    assert Camera.from_camera_info(cal.to_camera_info("udacity")) == c
    assert "rms_px=" in repr(cal)


def test_calibrate_all_twenty_udacity_photos_like_the_issue_asks():
    """Issue #7's call, ``calibrate(images, pattern=(9, 6), square=0.025)`` on
    all 20 photos (some are 1281x721): the board is found on the 17 OpenCV
    5.1 finds, and fx, fy, cx, cy are within 1 % of ``cv2.calibrateCamera``
    on those photos (the committed fixture of the Rust tests), RMS no worse
    than OpenCV's + 0.1 px."""
    import json
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    fx = json.loads((root / "lanekit/tests/data/opencv_calibration.json").read_text())
    imgs = [photo(n) for n in range(1, 21)]
    cal = calibrate(imgs, pattern=(9, 6), square=0.025)
    found = {f"calibration{n}.jpg" for n, ok in zip(range(1, 21), cal.found) if ok}
    assert set(fx["found_files"]) <= found
    k = np.array(fx["calibrate_camera"]["camera_matrix"])
    c = cal.camera
    for ours, ref in [(c.fx, k[0, 0]), (c.fy, k[1, 1]), (c.cx, k[0, 2]), (c.cy, k[1, 2])]:
        assert abs(ours - ref) / ref < 0.01, (ours, ref)
    assert cal.rms_px <= fx["calibrate_camera"]["rms"] + 0.1
    assert (c.width, c.height) == (1280, 720)


def test_calibrate_skips_photos_without_a_board():
    imgs = [photo(n) for n in (1, 2, 3, 6, 8)]
    cal = calibrate(imgs, PATTERN)
    assert cal.found == [False, True, True, True, True]
    assert cal.poses[0] is None and cal.corners[0] is None and math.isnan(cal.view_rms_px[0])
    assert cal.poses[1] is not None


def test_calibrate_corners_matches_cv2_on_the_same_corners():
    """With OpenCV's own corners of all 17 views both solvers reach the same
    minimum (the Rust test asserts 1e-5 on the fixture)."""
    pts, size = [], None
    for f in all_photos():
        img = cv2.imread(f)
        c = cv_corners(img)
        if c is not None:
            pts.append(c)
    assert len(pts) == 17
    cal = calibrate_corners(pts, (1280, 720), PATTERN, outlier_rms_factor=math.inf)
    obj = board_points(PATTERN).astype(np.float32)
    rms, k, dist, _, _ = cv2.calibrateCamera(
        [obj] * 17, [p.astype(np.float32) for p in pts], (1280, 720), None, None
    )
    c = cal.camera
    for ours, ref in [(c.fx, k[0, 0]), (c.fy, k[1, 1]), (c.cx, k[0, 2]), (c.cy, k[1, 2])]:
        assert abs(ours - ref) / ref < 1e-4, (ours, ref)
    assert cal.rms_px == pytest.approx(rms, abs=1e-3)
    # OpenCV's (N, 1, 2) layout is accepted too.
    cal2 = calibrate_corners([p.reshape(-1, 1, 2) for p in pts[:5]], (1280, 720))
    assert cal2.camera.fx > 0


def test_flags_hold_terms_at_zero():
    pts = [cv_corners(photo(n)) for n in VIEWS[:6]]
    cal = calibrate_corners(pts, (1280, 720), fix_k3=True, fix_tangential=True, fix_aspect=True)
    d = cal.camera.dist
    assert d[2] == 0.0 and d[3] == 0.0 and d[4] == 0.0 and d[0] < -0.1
    assert cal.camera.fx == cal.camera.fy


def test_calibrate_bad_input():
    with pytest.raises(LanempcError, match="empty"):
        calibrate([])
    with pytest.raises(LanempcError, match="same size"):
        calibrate([photo(2), np.ascontiguousarray(photo(7)[:600])])
    with pytest.raises(LanempcError, match="too few views"):
        calibrate([photo(2), photo(3)])
    with pytest.raises(LanempcError, match="too few views"):
        calibrate([np.zeros((100, 100, 3), np.uint8)] * 3)
    with pytest.raises(LanempcError, match="uint8"):
        calibrate([np.zeros((100, 100, 3))])
    with pytest.raises(LanempcError, match="shape"):
        calibrate([np.zeros((100, 100, 4), np.uint8)])
    with pytest.raises(LanempcError, match="list"):
        calibrate(np.zeros((3, 100, 100, 3), np.uint8))
    with pytest.raises(LanempcError, match="pattern"):
        calibrate([photo(2)] * 3, (1, 6))
    with pytest.raises(LanempcError, match="wrong pattern size"):
        calibrate([photo(2)] * 3, (8, 6))
    with pytest.raises(LanempcError, match="square"):
        calibrate([photo(2)] * 3, square=-1.0)
    with pytest.raises(LanempcError, match="min_views"):
        calibrate([photo(2)] * 3, min_views=2)
    with pytest.raises(LanempcError, match="54"):
        calibrate_corners([np.zeros((10, 2))] * 3, (1280, 720))
    with pytest.raises(LanempcError, match="image_size"):
        calibrate_corners([np.zeros((54, 2))] * 3, (0, 720))


def rot(axis, a):
    c, s = math.cos(a), math.sin(a)
    return {
        "x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


def test_mount_from_ground_board_recovers_a_known_mount():
    """Board corners on the ground 0.4-0.6 m ahead, projected with
    cv2.projectPoints through the documented mount convention
    R_body = Rz(yaw) Ry(pitch) Rx(roll) applied to the neutral optical axes."""
    cam = Camera(
        np.array([[600.0, 0, 322.0], [0, 598.0, 241.0], [0, 0, 1]]),
        [-0.2, 0.05, 0.0005, -0.0003, 0.0],
        640,
        480,
    )
    truth = dict(x=0.12, y=-0.02, height=0.16, roll=math.radians(1.5), pitch=math.radians(18), yaw=math.radians(-2.5))
    r0 = np.array([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]])
    R = rot("z", truth["yaw"]) @ rot("y", truth["pitch"]) @ rot("x", truth["roll"]) @ r0
    t = np.array([truth["x"], truth["y"], truth["height"]])
    ground = np.array([[0.45 + 0.025 * j, 0.1 - 0.025 * i] for j in range(6) for i in range(9)])
    pts3 = np.column_stack([ground, np.zeros(len(ground))])
    rvec, _ = cv2.Rodrigues(R.T)
    px, _ = cv2.projectPoints(pts3, rvec, -R.T @ t, cam.K, cam.dist)
    px = px.reshape(-1, 2)
    m, rms = mount_from_ground_board(cam, px, ground)
    assert rms < 1e-6
    for k in ("roll", "pitch", "yaw"):
        assert abs(math.degrees(getattr(m, k) - truth[k])) < 1e-4, k  # issue: 0.2 deg
    for k in ("x", "y", "height"):
        assert abs(getattr(m, k) - truth[k]) < 1e-6, k
    m2, H, rms2 = ground_homography_from_board(cam, px, ground)
    assert m2 == m and rms2 == rms
    # H maps OpenCV-undistorted pixels to the ground.
    und = cv2.undistortPoints(
        px.reshape(-1, 1, 2), cam.K, cam.dist, P=cam.K,
        criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-14),
    ).reshape(-1, 2)
    g = np.column_stack([und, np.ones(len(und))]) @ H.T
    np.testing.assert_allclose(g[:, :2] / g[:, 2:], ground, atol=1e-6)
    # ... the same map the mount gives.
    np.testing.assert_allclose(H, m.ground_homography(cam), atol=1e-9)
    # With 0.2 px noise the angles stay within the issue's 0.2 degrees.
    noisy = px + np.random.default_rng(1).normal(0, 0.2, px.shape)
    mn, _ = mount_from_ground_board(cam, noisy, ground)
    for k in ("roll", "pitch", "yaw"):
        assert abs(math.degrees(getattr(mn, k) - truth[k])) < 0.2, k


def test_mount_from_ground_board_bad_input():
    cam = Camera.pinhole(640, 480, 500, 500, 320, 240)
    with pytest.raises(LanempcError, match="too few"):
        mount_from_ground_board(cam, np.zeros((3, 2)), np.zeros((3, 2)))
    with pytest.raises(LanempcError, match="ground positions"):
        mount_from_ground_board(cam, np.zeros((5, 2)), np.zeros((4, 2)))
    with pytest.raises(LanempcError, match="non-finite"):
        mount_from_ground_board(cam, np.full((4, 2), np.nan), np.ones((4, 2)))
    with pytest.raises(LanempcError, match=r"\(N, 2\)"):
        ground_homography_from_board(cam, np.zeros((4, 3)), np.zeros((4, 2)))


def test_board_points():
    b = board_points((9, 6), 0.025)
    assert b.shape == (54, 3)
    np.testing.assert_allclose(b[1], [0.025, 0, 0])
    np.testing.assert_allclose(b[9], [0, 0.025, 0])
    with pytest.raises(LanempcError, match="square"):
        board_points((9, 6), 0.0)
