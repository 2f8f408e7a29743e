"""lanempc.lane against OpenCV (cv2) on the committed Udacity photos, the
pipeline on real photos, and the layout/order invariances of the bindings.

Tolerances are those of lanekit's own Rust parity tests (lanekit/tests):
colour conversions, Gaussian blur, threshold and morphology are bit-exact;
the bilinear geometric stages (resize, warpPerspective, undistort, rotate)
are within mean |diff| <= 1 and max |diff| <= 3 levels (OpenCV uses 2^-5
interpolation weights, lanekit 2^-15), compared where the source sample lies
at least 2 px inside the image.
"""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from lanempc import LanempcError
from lanempc import lane

ROOT = Path(__file__).resolve().parents[2]
ADV = sorted((ROOT / "data/udacity/CarND-Advanced-Lane-Lines/test_images").glob("*.jpg"))
P1 = sorted((ROOT / "data/udacity/CarND-LaneLines-P1/test_images").glob("*.jpg"))
CALIB = json.loads((ROOT / "lanekit/tests/data/opencv_calibration.json").read_text())
K = np.array(CALIB["calibrate_camera"]["camera_matrix"])
D = np.array(CALIB["calibrate_camera"]["dist_coeffs"])


def imread(p: Path) -> np.ndarray:
    img = cv2.imread(str(p))
    assert img is not None, p
    return img


@pytest.fixture(scope="module")
def photos() -> list[np.ndarray]:
    # Two highway photos and one P1 photo: different sizes, white and yellow paint.
    return [imread(ADV[0]), imread(ADV[6]), imread(P1[2])]


def hue_diff(a: np.ndarray, b: np.ndarray, period: int) -> np.ndarray:
    d = np.abs(a.astype(int) - b.astype(int))
    return np.minimum(d, period - d)


def check_close(ours: np.ndarray, cv: np.ndarray, mask: np.ndarray | None = None) -> None:
    assert ours.shape == cv.shape and ours.dtype == cv.dtype == np.uint8
    d = np.abs(ours.astype(int) - cv.astype(int))
    if mask is not None:
        d = d[mask]
    assert d.size > 1000
    assert d.mean() <= 1.0, d.mean()
    assert d.max() <= 3, d.max()


def inside(mx: np.ndarray, my: np.ndarray, w: int, h: int, m: float = 2.0) -> np.ndarray:
    return (mx >= m) & (my >= m) & (mx <= w - 1 - m) & (my <= h - 1 - m)


# ---------------------------------------------------------------- colour


@pytest.mark.parametrize("order", ["bgr", "rgb"])
def test_color_conversions_are_opencv_exact(photos: list[np.ndarray], order: str) -> None:
    for bgr in photos:
        img = bgr if order == "bgr" else np.ascontiguousarray(bgr[:, :, ::-1])
        code = {"bgr": (cv2.COLOR_BGR2HSV, cv2.COLOR_BGR2HLS, cv2.COLOR_BGR2GRAY),
                "rgb": (cv2.COLOR_RGB2HSV, cv2.COLOR_RGB2HLS, cv2.COLOR_RGB2GRAY)}[order]
        hsv, hls, gray = (cv2.cvtColor(img, c) for c in code)
        ours = lane.to_hsv(img, order=order)
        assert hue_diff(ours[..., 0], hsv[..., 0], 180).max() == 0
        assert np.array_equal(ours[..., 1:], hsv[..., 1:])
        ours = lane.to_hls(img, order=order)
        assert hue_diff(ours[..., 0], hls[..., 0], 180).max() == 0
        assert np.array_equal(ours[..., 1:], hls[..., 1:])
        assert np.array_equal(lane.to_gray(img, order=order), gray)
        assert np.array_equal(lane.color_channel(img, "hls_s", order=order), hls[..., 2])
        assert np.array_equal(lane.color_channel(img, "hsv_v", order=order), hsv[..., 2])


def test_order_is_the_reversed_channels(photos: list[np.ndarray]) -> None:
    bgr = photos[1]
    rgb = np.ascontiguousarray(bgr[:, :, ::-1])
    assert np.array_equal(lane.to_hsv(bgr), lane.to_hsv(rgb, order="rgb"))
    # Reading RGB data as BGR gives another result (the test discriminates).
    assert not np.array_equal(lane.to_hsv(bgr), lane.to_hsv(rgb))
    with pytest.raises(LanempcError, match="order"):
        lane.to_hsv(bgr, order="xyz")


# ---------------------------------------------------------------- filters


def test_gaussian_blur_threshold_morphology_are_opencv_exact(photos: list[np.ndarray]) -> None:
    for bgr in photos:
        s = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)[..., 1]
        gray = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
        for k, sigma in [(5, 0.0), (7, 0.0), (9, 2.0), (15, 0.0)]:
            assert np.array_equal(lane.gaussian_blur(s, k, sigma), cv2.GaussianBlur(s, (k, k), sigma))
        # Colour images are blurred per channel, as cv2 does.
        assert np.array_equal(lane.gaussian_blur(bgr, (5, 5)), cv2.GaussianBlur(bgr, (5, 5), 0))
        blur = cv2.GaussianBlur(s, (5, 5), 0)
        for t in [-1.0, 0.0, 30.0, 127.5, 254.0, 255.0, 300.0]:
            want = cv2.threshold(blur, t, 255, cv2.THRESH_BINARY)[1]
            assert np.array_equal(lane.threshold(blur, t), want), t
        assert np.array_equal(
            lane.threshold(blur, 30, 100), cv2.threshold(blur, 30, 100, cv2.THRESH_BINARY)[1]
        )
        mask = cv2.threshold(blur, 30, 255, cv2.THRESH_BINARY)[1]
        for k in [3, 5, 15, 21]:
            ker = np.ones((k, k), np.uint8)
            assert np.array_equal(lane.erode(gray, k), cv2.erode(gray, ker))
            assert np.array_equal(lane.dilate(gray, k), cv2.dilate(gray, ker))
            assert np.array_equal(lane.morph_open(mask, k), cv2.morphologyEx(mask, cv2.MORPH_OPEN, ker))
            assert np.array_equal(
                lane.morph_close(gray, k), cv2.morphologyEx(gray, cv2.MORPH_CLOSE, ker)
            )
        assert np.array_equal(lane.erode(bgr, 5), cv2.erode(bgr, np.ones((5, 5), np.uint8)))


# ---------------------------------------------------------------- geometry


def test_resize_matches_opencv(photos: list[np.ndarray]) -> None:
    for bgr in photos:
        for dsize in [(640, 360), (160, 120), (417, 233), (1500, 900)]:
            check_close(lane.resize(bgr, dsize), cv2.resize(bgr, dsize))
        g = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
        check_close(lane.resize(g, (200, 150)), cv2.resize(g, (200, 150)))


def test_warp_perspective_and_transform_match_opencv(photos: list[np.ndarray]) -> None:
    src = np.array([[585, 460], [203, 720], [1127, 720], [695, 460]], np.float64)
    dst = np.array([[320, 0], [320, 720], [960, 720], [960, 0]], np.float64)
    h_cv = cv2.getPerspectiveTransform(src.astype(np.float32), dst.astype(np.float32))
    h = lane.get_perspective_transform(src, dst)
    assert h.shape == (3, 3) and h.dtype == np.float64
    assert np.abs(h - h_cv).max() <= 1e-6 * np.abs(h_cv).max()
    bgr = photos[0]
    hh, ww = bgr.shape[:2]
    ours = lane.warp_perspective(bgr, h, (ww, hh))
    cv = cv2.warpPerspective(bgr, h, (ww, hh))
    # Source position of every output pixel (independent inverse map).
    u, v = np.meshgrid(np.arange(ww, dtype=float), np.arange(hh, dtype=float))
    q = np.linalg.inv(h) @ np.stack([u.ravel(), v.ravel(), np.ones(u.size)])
    mx, my = (q[0] / q[2]).reshape(hh, ww), (q[1] / q[2]).reshape(hh, ww)
    check_close(ours, cv, inside(mx, my, ww, hh))
    # Outside the source the output is black, as cv2's BORDER_CONSTANT.
    far = ~inside(mx, my, ww, hh, -1.0)
    assert far.sum() > 1000 and ours[far].max() == 0


def test_undistort_matches_opencv() -> None:
    for p in ADV[:3]:
        bgr = imread(p)
        hh, ww = bgr.shape[:2]
        ours = lane.undistort(bgr, K, D)
        cv = cv2.undistort(bgr, K, D)
        mx, my = cv2.initUndistortRectifyMap(K, D, None, K, (ww, hh), cv2.CV_32FC1)
        check_close(ours, cv, inside(mx, my, ww, hh))
        # The grey path agrees with the colour one channel by channel.
        g = np.ascontiguousarray(bgr[..., 1])
        assert np.array_equal(lane.undistort(g, K, D), ours[..., 1])
    # A camera matrix of another form, NaN coefficients and a wrong size are errors.
    with pytest.raises(LanempcError, match="finite"):
        lane.undistort(bgr, K, [np.nan, 0, 0, 0, 0])
    with pytest.raises(LanempcError, match="shape"):
        lane.undistort(bgr, K[:2], D)
    with pytest.raises(LanempcError, match="dist"):
        lane.undistort(bgr, K, D[:3])


def test_rotate_matches_opencv(photos: list[np.ndarray]) -> None:
    bgr = photos[2]
    hh, ww = bgr.shape[:2]
    for ang in [10.0, -7.0]:
        c = ((ww - 1) / 2, (hh - 1) / 2)
        m = cv2.getRotationMatrix2D(c, ang, 1.0)
        cv = cv2.warpAffine(bgr, m, (ww, hh))
        mi = cv2.invertAffineTransform(m)
        u, v = np.meshgrid(np.arange(ww, dtype=float), np.arange(hh, dtype=float))
        mx = mi[0, 0] * u + mi[0, 1] * v + mi[0, 2]
        my = mi[1, 0] * u + mi[1, 1] * v + mi[1, 2]
        check_close(lane.rotate(bgr, ang), cv, inside(mx, my, ww, hh))


# ---------------------------------------------------------------- search


def test_histogram_and_fit_poly_against_numpy() -> None:
    rng = np.random.default_rng(3)
    b = (rng.random((60, 80)) > 0.8).astype(np.uint8) * 255
    for r in [0, 17, 59, 60, 100]:
        want = (b[r:] > 0).sum(axis=0)
        got = lane.histogram(b, r)
        assert got.dtype == np.uint32 and np.array_equal(got, want)
    x = rng.uniform(0, 360, 200)
    for deg in range(4):
        y = 3.0 + 0.1 * x - 1e-4 * x**2 + 1e-7 * x**3 + rng.normal(0, 0.5, x.size)
        want = np.polynomial.polynomial.polyfit(x, y, deg)
        got = lane.fit_poly(x, y, deg)
        assert got.shape == (deg + 1,)
        assert np.allclose(got, want, rtol=1e-7, atol=1e-9 * np.abs(want).max())
    with pytest.raises(LanempcError):
        lane.fit_poly([1.0, 2.0], [1.0, 2.0], 2)  # too few samples
    with pytest.raises(LanempcError):
        lane.fit_poly([1.0, np.nan, 3.0], [1.0, 2.0, 3.0], 1)


def two_lines(h: int = 240, w: int = 320, left: int = 100, right: int = 220) -> np.ndarray:
    b = np.zeros((h, w), np.uint8)
    b[:, left - 3 : left + 4] = 255
    b[:, right - 3 : right + 4] = 255
    return b


def test_sliding_windows_follow_two_lines() -> None:
    b = two_lines()
    r = lane.sliding_windows(b, 0, n_windows=8, margin=20, min_pixels=10, min_separation=40)
    # A flat-topped peak: the base is one of the line's columns.
    assert 97 <= r["left_base"] <= 103 and 217 <= r["right_base"] <= 223
    assert r["windows"].shape == (16, 4) and r["window_sides"].count("left") == 8
    for px, u0 in [(r["left_pixels"], 100), (r["right_pixels"], 220)]:
        assert px.shape == (240 * 7, 2)  # every pixel of the line, none of the other
        assert set(np.unique(px[:, 0])) == set(range(u0 - 3, u0 + 4))
        assert np.all(b[px[:, 1], px[:, 0]] == 255)
    # Each window's count is the number of marked pixels inside its box.
    for (u_lo, v_lo, u_hi, v_hi), n in zip(r["windows"], r["window_pixels"]):
        assert n == int((b[v_lo:v_hi, u_lo:u_hi] > 0).sum())
    # An empty mask finds no base; an empty image is an error.
    r = lane.sliding_windows(np.zeros((50, 60), np.uint8))
    assert r["left_base"] is None and r["right_base"] is None
    with pytest.raises(LanempcError, match="empty"):
        lane.sliding_windows(np.zeros((0, 60), np.uint8))


# ---------------------------------------------------------------- pipeline


def run(cfg: "lane.PipelineConfig", img: np.ndarray) -> "lane.LaneEstimate":
    p = lane.LanePipeline(cfg)
    return p.process(img, 25.0)


@pytest.mark.parametrize("path", ADV, ids=[p.stem for p in ADV])
def test_pipeline_finds_the_lane_on_highway_photos(path: Path) -> None:
    est = run(lane.PipelineConfig.udacity_advanced(), imread(path))
    assert est.status == "ok", est
    assert abs(est.offset) < 0.5, est
    assert 0.8 * 3.7 <= est.lane_width <= 1.2 * 3.7, est
    # The centre lies between the two lines over the whole region.
    x = np.linspace(5.0, 30.0, 11)
    pv = np.polynomial.polynomial.polyval
    assert np.all(pv(x, est.right) < pv(x, est.center))
    assert np.all(pv(x, est.center) < pv(x, est.left))


def test_pipeline_stage_outputs() -> None:
    cfg = lane.PipelineConfig.udacity_advanced()
    p = lane.LanePipeline(cfg)
    img = imread(ADV[0])
    est = p.process(img, 25.0)
    bw, bh = cfg.birds_eye_size
    assert p.birds_eye.shape == (bh, bw, 3) and p.birds_eye.dtype == np.uint8
    assert p.binary.shape == (bh, bw) and p.binary.dtype == np.uint8
    assert set(np.unique(p.binary)) <= {0, 255}
    assert p.intensity.shape == (bh, bw) and p.valid_mask.shape == (bh, bw)
    w = p.windows
    assert w.ndim == 2 and w.shape[1] == 4 and w.shape[0] == len(p.window_sides) > 0
    assert np.all((w[:, 0] < w[:, 2]) & (w[:, 1] < w[:, 3]))
    assert np.all((w[:, [0, 2]] >= 0) & (w[:, [0, 2]] <= bw) & (w[:, [1, 3]] <= bh))
    assert 0 <= p.roi_top_row < bh and p.method == "sliding_windows"
    left, right = p.line_pixels
    assert len(left) == est.left_pixels > 0 and len(right) == est.right_pixels > 0
    assert np.all(p.binary[left[:, 1], left[:, 0]] == 255)
    # The bird's-eye image is the configured chain: resize then the homography.
    small = cv2.resize(img, cfg.resize)
    # (one composed bilinear sample against two chained ones: lanekit's
    # composed-vs-chained tolerance, mean |diff| <= 3.5)
    want = cv2.warpPerspective(small, cfg.homography, (bw, bh))
    d = np.abs(p.birds_eye.astype(int) - want.astype(int))[p.valid_mask > 0]
    assert d.size > 10000 and d.mean() <= 3.5
    # The binary mask is the documented chain on it (HLS S > 120 or L > 200,
    # 5x5 blur, 3x3 opening), up to the runs cut by the edge of the view.
    hls = cv2.cvtColor(p.birds_eye, cv2.COLOR_BGR2HLS)
    bl = cv2.GaussianBlur(hls, (5, 5), 0)
    m = ((bl[..., 2] > 120) | (bl[..., 1] > 200)).astype(np.uint8) * 255
    m = cv2.morphologyEx(m, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    assert np.array_equal(p.binarize(p.birds_eye), m)
    assert np.all(p.binary <= m)
    # Overlay: same size, BGR and RGB are reversed channels.
    ov = p.draw_overlay()
    assert ov.shape == (bh, bw, 3)
    assert np.array_equal(lane.draw_overlay(p, order="rgb"), ov[..., ::-1])
    # Metric map round trip and the centre samples.
    pts = np.array([[10.0, 1.0], [30.0, -2.0]])
    assert np.allclose(p.pixel_to_vehicle(p.vehicle_to_pixel(pts)), pts)
    s = est.sample_center(30.0, 0.5)
    assert s.shape == (61, 2) and np.allclose(np.diff(s[:, 0]), 0.5)
    # Nearly straight: the centre at x = 0 is -offset (offset is e_y, car left +).
    assert abs(s[0, 1] + est.offset) < 0.01
    assert est.sample_center(10.0, 1.0, full=True).shape == (11, 4)
    d = est.to_dict()
    assert d["status"] == "ok" and len(d["left"]) == cfg.poly_degree + 1


def test_bgr_and_rgb_frames_give_the_same_estimate() -> None:
    img = imread(ADV[4])
    rgb = np.ascontiguousarray(img[:, :, ::-1])
    for kw in [{}, {"channel": "gray", "second_channel": None, "threshold": 190}]:
        pa = lane.LanePipeline(lane.PipelineConfig("udacity_advanced", **kw))
        pb = lane.LanePipeline(lane.PipelineConfig("udacity_advanced", order="rgb", **kw))
        a, b = pa.process(img, 25.0), pb.process(rgb, 25.0)
        assert a.to_dict() == b.to_dict()
        assert np.array_equal(pa.binary, pb.binary)
        assert np.array_equal(pa.birds_eye, pb.birds_eye[:, :, ::-1])
    # Grey weights differ for R and B: RGB data fed to a BGR pipeline gives
    # another mask (the check discriminates; HLS S/L would not, being symmetric).
    pc = lane.LanePipeline(lane.PipelineConfig("udacity_advanced", **kw))
    pc.process(rgb, 25.0)
    assert not np.array_equal(pc.binary, pa.binary)


def test_zero_copy_and_strided_frames_agree() -> None:
    img = imread(P1[0])
    cfg = lane.PipelineConfig.udacity_p1()
    p = lane.LanePipeline(cfg)
    a = p.process(img, 25.0).to_dict()
    assert not p.last_frame_copied
    big = np.zeros((img.shape[0] + 10, img.shape[1] + 30, 3), np.uint8)
    big[5:-5, 7:-23] = img
    view = big[5:-5, 7:-23]
    assert not view.flags.c_contiguous
    for frame in [view, np.asfortranarray(img), img[::-1][::-1], img[:, ::2].repeat(2, axis=1)]:
        p.reset()
        same = np.array_equal(frame, img)
        assert (p.process(frame, 25.0).to_dict() == a) == same
        assert p.last_frame_copied == (not frame.flags.c_contiguous)
    # Stage functions read any layout too.
    assert np.array_equal(lane.to_hsv(np.asfortranarray(img)), lane.to_hsv(img))
    assert np.array_equal(lane.gaussian_blur(view, 5), lane.gaussian_blur(img, 5))
    p.reset()
    b = p.process(memoryview(img), 25.0)  # any uint8 array-like (buffer protocol)
    assert b.to_dict() == a


def test_pipeline_rejects_bad_frames() -> None:
    p = lane.LanePipeline(lane.PipelineConfig.udacity_p1())
    good = np.zeros((540, 960, 3), np.uint8)
    for bad, msg in [
        (np.zeros((540, 961, 3), np.uint8), "configured for"),
        (np.zeros((540, 960), np.uint8), "configured for"),
        (np.zeros((540, 960, 4), np.uint8), "configured for"),
        (good.astype(np.float32), "uint8"),
        (np.zeros((0, 0, 3), np.uint8), "configured for"),
    ]:
        with pytest.raises(LanempcError, match=msg):
            p.process(bad)
    with pytest.raises(LanempcError, match="finite"):
        p.process(good, float("nan"))
    assert p.process(good).status == "lost"  # no lane is a status, not an error
    assert p.estimate.sample_center(5.0, 1.0).shape == (0, 2)


def test_config_kwargs_properties_and_validation() -> None:
    c = lane.PipelineConfig("monosim", threshold=50, order="rgb", n_windows=12)
    assert (c.threshold, c.order, c.n_windows, c.channel) == (50, "rgb", 12, "hsv_v")
    assert "threshold=50" in repr(c) and c.to_dict()["n_windows"] == 12
    assert lane.PipelineConfig().to_dict() == lane.PipelineConfig.synthetic_f1tenth().to_dict()
    c.blur_ksize = 7
    c.second_channel = ("hls_l", 200, "or")
    assert c.second_channel == ("hls_l", 200, "or")
    c.validate()
    for k, v in [("threshold", 256), ("blur_ksize", 4), ("channel", "hsv_x"), ("order", "bgra"),
                 ("roi_d0", float("nan")), ("poly_degree", 7), ("input_width", -1)]:
        with pytest.raises(LanempcError):
            setattr(c, k, v)
    with pytest.raises(LanempcError, match="no field"):
        lane.PipelineConfig(nonsense=1)
    with pytest.raises(LanempcError, match="preset"):
        lane.PipelineConfig("nonsense")
    c.roi_d_min = 10.0
    c.roi_d_max = 5.0
    with pytest.raises(LanempcError, match="RoiConfig"):
        c.validate()
    with pytest.raises(LanempcError):
        lane.LanePipeline(c)


def test_undistort_stage_in_the_pipeline() -> None:
    img = imread(ADV[0])
    cfg = lane.PipelineConfig.udacity_advanced()
    # Camera of the 640x360 working image: K scaled by 1/2 (pixel-centre convention).
    k2 = K.copy()
    k2[:2] *= 0.5
    k2[0, 2], k2[1, 2] = (K[0, 2] + 0.5) * 0.5 - 0.5, (K[1, 2] + 0.5) * 0.5 - 0.5
    cfg.set_undistort(k2, D)
    assert cfg.has_undistort
    p = lane.LanePipeline(cfg)
    est = p.process(img, 25.0)
    assert est.status == "ok" and abs(est.offset) < 0.5
    # The bird's-eye image is now resize -> undistort -> warp (one composed sample,
    # so compare with the chained OpenCV stages within the chain tolerance).
    small = cv2.resize(img, cfg.resize)
    und = cv2.undistort(small, k2, D)
    bw, bh = cfg.birds_eye_size
    want = cv2.warpPerspective(und, cfg.homography, (bw, bh))
    d = np.abs(p.birds_eye.astype(int) - want.astype(int))[p.valid_mask > 0]
    assert d.mean() <= 3.5
    cfg.set_undistort(None)
    assert not cfg.has_undistort


def test_pipeline_on_synthetic_frames_against_the_renderer_truth() -> None:
    cam = lane.SynthCamera(lane.SynthConfig.f1tenth_default())
    pipe = lane.LanePipeline(lane.PipelineConfig.synthetic_f1tenth())
    for y, yaw in [(0.0, 0.0), (0.08, 0.0), (-0.1, 0.05), (0.05, -0.08)]:
        pipe.reset()
        est = pipe.process(cam.render(0.0, y, yaw), 0.0)
        truth = cam.lane_truth(0.0, y, yaw)
        assert est.status == "ok", (y, yaw, est)
        # lanekit's synthetic-pipeline tolerance: 2 % of the 0.8 m lane.
        assert abs(est.offset - truth["lateral_offset"]) < 0.02 * 0.8, (est, truth)
        assert abs(est.heading - truth["heading_error"]) < np.radians(2.0), (est, truth)
        assert abs(est.lane_width - 0.8) < 0.1


def cv_local_contrast(raw: np.ndarray, bl: np.ndarray, blur_k: int, k: int, ratio: float,
                      min_contrast: int) -> np.ndarray:
    """The local-contrast test (lanekit::contrast) from OpenCV primitives: the
    k x k opening of the blurred channel, pixels within blur_k // 2 of a raw 0
    counted as 255; marked where both the blurred and the raw value are at
    least ``ratio`` times and ``min_contrast`` levels above it."""
    near_zero = cv2.dilate((raw == 0).astype(np.uint8), np.ones((blur_k, blur_k), np.uint8))
    bg = cv2.morphologyEx(np.where(near_zero > 0, 255, bl).astype(np.uint8), cv2.MORPH_OPEN,
                          np.ones((k, k), np.uint8)).astype(np.int32)

    def out(v: np.ndarray) -> np.ndarray:
        v = v.astype(np.int32)
        return (v > bg) & (v >= bg + min_contrast) & (v.astype(np.float64) >= ratio * bg)

    return out(bl) & out(raw)


def test_local_contrast_finds_shadowed_lines_as_opencv_does() -> None:
    """Issue 13 (shadows): the synthetic preset's binarization is grey > 140 OR
    the local-contrast test, then the 3x3 opening, equal to the same chain
    built from OpenCV; under a 0.45 shadow (applied to the frame here) the
    global threshold alone marks almost nothing and the pipeline still finds
    the lane."""
    cfg = lane.PipelineConfig.synthetic_f1tenth()
    assert cfg.local_contrast == (15, 2.0, 20)
    cam = lane.SynthCamera(lane.SynthConfig.f1tenth_default())
    truth = cam.lane_truth(0.0, 0.05, 0.02)
    frame = cam.render(0.0, 0.05, 0.02)
    shadowed = (frame.astype(np.float64) * 0.45).round().astype(np.uint8)
    for img in (frame, shadowed):
        p = lane.LanePipeline(cfg)
        est = p.process(img, 0.0)
        gray = cv2.cvtColor(p.birds_eye, cv2.COLOR_BGR2GRAY)
        bl = cv2.GaussianBlur(gray, (5, 5), 0)
        m = (bl > 140) | cv_local_contrast(gray, bl, 5, 15, 2.0, 20)
        m = cv2.morphologyEx(m.astype(np.uint8) * 255, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
        assert np.array_equal(p.binarize(p.birds_eye), m)
        assert est.status == "ok" and abs(est.offset - truth["lateral_offset"]) < 0.01, est
    # Without the test the shadowed lines are lost to the threshold.
    cfg.local_contrast = None
    p = lane.LanePipeline(cfg)
    p.process(shadowed, 0.0)
    assert np.count_nonzero(p.binarize(p.birds_eye)) < 0.1 * np.count_nonzero(m)
    cfg.local_contrast = (21, 1.8, 10)
    assert cfg.local_contrast == (21, 1.8, 10) and cfg.to_dict()["local_contrast"] == (21, 1.8, 10)
    for bad in [(4, 2.0, 20), (15, 0.5, 20), (15, float("nan"), 20), (15, 2.0, 300), (15, 2.0)]:
        with pytest.raises(LanempcError):
            cfg.local_contrast = bad
    assert cfg.local_contrast == (21, 1.8, 10)


def test_the_filter_config_is_settable_and_reaches_the_tracker() -> None:
    """``PipelineConfig.filter`` reads and sets the lane filter's fields: a
    lost bound no estimate can meet loses the lane under the filter, and does
    nothing with the filter off; bad names, types and values raise
    ``LanempcError`` and leave the config as it was."""
    cam = lane.SynthCamera(lane.SynthConfig.f1tenth_default())

    def statuses(fields: dict) -> list[str]:
        cfg = lane.PipelineConfig.synthetic_f1tenth()
        cfg.filter = fields
        assert all(cfg.filter[k] == v for k, v in fields.items())
        pipe = lane.LanePipeline(cfg)
        return [pipe.process(cam.render(0.01 * k, 0.02, 0.0), 1.0).status for k in range(4)]

    assert statuses({}) == ["ok"] * 4
    assert statuses({"max_offset_std": 1e-6}) == ["lost"] * 4
    assert statuses({"max_offset_std": 1e-6, "enabled": False}) == ["ok"] * 4
    cfg = lane.PipelineConfig.synthetic_f1tenth()
    before = cfg.filter
    assert before["enabled"] is True and isinstance(before["min_rows"], int)
    for bad in [{"nope": 1.0}, {"enabled": 1}, {"min_rows": -1}, {"row_noise_px": -1.0},
                {"max_step_m": float("nan")}, {"gate_max_px": "x"}, 3, None]:
        with pytest.raises(LanempcError):
            cfg.filter = bad
        assert cfg.filter == before
    # The constructor takes it as a keyword too, and to_dict round-trips it.
    c = lane.PipelineConfig(filter={"enabled": False})
    assert lane.PipelineConfig(**c.to_dict()).filter == c.filter and not c.filter["enabled"]
