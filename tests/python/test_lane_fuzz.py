"""Hypothesis fuzzing of every lanempc.lane entry point: random shapes, dtypes,
NaN/inf and extreme values give a LanempcError or a valid result, never a
crash, a PanicException or a SystemError."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lanempc import LanempcError
from lanempc import lane

FUZZ = settings(max_examples=50, deadline=None)

dtypes = st.sampled_from([np.uint8, np.uint8, np.uint8, np.float32, np.float64, np.int16, np.bool_])
shapes = st.one_of(
    st.lists(st.integers(0, 12), min_size=0, max_size=4).map(tuple),
    st.tuples(st.integers(0, 20), st.integers(0, 20), st.sampled_from([1, 3, 4])),
)


@st.composite
def images(draw: st.DrawFn) -> np.ndarray:
    shape = draw(shapes)
    dt = draw(dtypes)
    a = np.asarray(draw(st.integers(0, 2**32 - 1).map(lambda s: np.random.default_rng(s).integers(0, 256, size=shape))))
    a = a.astype(dt)
    if draw(st.booleans()) and a.ndim >= 2 and a.shape[1] > 1:
        a = a[:, ::2]  # strided
    return a


floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
ksizes = st.one_of(st.integers(-3, 40), st.tuples(st.integers(-1, 9), st.integers(-1, 9)), st.just(10**9))
dsizes = st.one_of(st.tuples(st.integers(-2, 40), st.integers(-2, 40)), st.just((10**9, 5)), st.just("x"))


def ok_or_error(f, *args, **kw):  # noqa: ANN001, ANN002, ANN003, ANN201
    try:
        out = f(*args, **kw)
    except LanempcError as e:
        assert str(e)  # a message that says what was wrong
        return None
    return out


def assert_image(out: object) -> None:
    if out is not None:
        assert isinstance(out, np.ndarray) and out.dtype == np.uint8 and out.size > 0


@FUZZ
@given(images(), dsizes)
def test_fuzz_resize(img: np.ndarray, dsize: object) -> None:
    out = ok_or_error(lane.resize, img, dsize)
    assert_image(out)
    if out is not None:
        assert out.shape[:2] == (dsize[1], dsize[0])  # type: ignore[index]


@FUZZ
@given(images(), floats)
def test_fuzz_rotate(img: np.ndarray, ang: float) -> None:
    assert_image(ok_or_error(lane.rotate, img, ang))


@FUZZ
@given(images(), st.lists(floats, min_size=9, max_size=9), st.lists(floats, min_size=0, max_size=6))
def test_fuzz_undistort(img: np.ndarray, k: list[float], d: list[float]) -> None:
    kk = np.array(k).reshape(3, 3)
    assert_image(ok_or_error(lane.undistort, img, kk, d))
    # A plausible camera with random distortion.
    if img.ndim >= 2:
        h, w = img.shape[:2]
        kk = np.array([[max(w, 1.0), 0, w / 2], [0, max(w, 1.0), h / 2], [0, 0, 1]])
        assert_image(ok_or_error(lane.undistort, img, kk, (np.array(d + [0.0] * 5)[:5]) / 10))


@FUZZ
@given(images(), st.lists(floats, min_size=9, max_size=9), dsizes)
def test_fuzz_warp_perspective(img: np.ndarray, h: list[float], dsize: object) -> None:
    assert_image(ok_or_error(lane.warp_perspective, img, np.array(h).reshape(3, 3), dsize))
    assert_image(ok_or_error(lane.warp_perspective, img, np.eye(3), dsize))


@FUZZ
@given(st.lists(floats, min_size=0, max_size=10), st.lists(st.floats(-100, 100), min_size=8, max_size=8))
def test_fuzz_get_perspective_transform(a: list[float], b: list[float]) -> None:
    src = np.array(b).reshape(4, 2)
    for s, d in [(np.array(a), src), (src, src + 1.0), (src, np.zeros((4, 2)))]:
        out = ok_or_error(lane.get_perspective_transform, s, d)
        if out is not None:
            assert out.shape == (3, 3) and np.all(np.isfinite(out))


@FUZZ
@given(images(), st.sampled_from(["bgr", "rgb", "RGB", "hsv", ""]), st.sampled_from(["hsv_s", "gray", "nope"]))
def test_fuzz_color(img: np.ndarray, order: str, ch: str) -> None:
    for f in (lane.to_hsv, lane.to_hls, lane.to_gray):
        assert_image(ok_or_error(f, img, order=order))
    assert_image(ok_or_error(lane.color_channel, img, ch, order=order))


@FUZZ
@given(images(), ksizes, floats, floats, floats)
def test_fuzz_filters(img: np.ndarray, k: object, sigma: float, t: float, m: float) -> None:
    assert_image(ok_or_error(lane.gaussian_blur, img, k, sigma))
    assert_image(ok_or_error(lane.threshold, img, t, m))
    for f in (lane.erode, lane.dilate, lane.morph_open, lane.morph_close):
        out = ok_or_error(f, img, k)
        assert_image(out)
        if out is not None:
            assert out.shape == img.shape


@FUZZ
@given(images(), st.integers(-5, 2**33), st.integers(-2, 30), st.integers(-2, 60), floats, floats)
def test_fuzz_search(img: np.ndarray, row: int, n: int, margin: int, prior: float, frac: float) -> None:
    out = ok_or_error(lane.histogram, img, row)
    if out is not None:
        assert out.dtype == np.uint32 and out.shape == (img.shape[1],)
    r = ok_or_error(
        lane.sliding_windows, img, row, n_windows=n, margin=margin,
        lane_width_px_prior=prior, histogram_fraction=frac,
    )
    if r is not None:
        assert r["windows"].shape[1] == 4 and r["left_pixels"].shape[1] == 2


@FUZZ
@given(st.lists(floats, max_size=12), st.lists(floats, max_size=12), st.integers(-1, 5))
def test_fuzz_fit_poly(x: list[float], y: list[float], deg: int) -> None:
    out = ok_or_error(lane.fit_poly, x, y, deg)
    if out is not None:
        assert out.shape == (deg + 1,) and np.all(np.isfinite(out))


@pytest.fixture(scope="module")
def pipe() -> "lane.LanePipeline":
    return lane.LanePipeline(lane.PipelineConfig.synthetic_f1tenth())


@st.composite
def frames(draw: st.DrawFn) -> np.ndarray:
    kind = draw(st.sampled_from(["good", "good", "shape", "dtype", "strided"]))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    if kind == "shape":
        return rng.integers(0, 256, size=draw(shapes)).astype(np.uint8)
    f = rng.integers(0, 256, size=(480, 640, 3)).astype(np.uint8)
    if draw(st.booleans()):
        f[:] = draw(st.sampled_from([0, 255, 128]))
    if kind == "dtype":
        return f.astype(draw(st.sampled_from([np.float32, np.int64, np.bool_])))
    if kind == "strided":
        big = np.zeros((480, 1280, 3), np.uint8)
        big[:, ::2] = f
        return big[:, ::2]
    return f


@FUZZ
@given(frames(), floats)
def test_fuzz_pipeline_process(pipe: "lane.LanePipeline", frame: np.ndarray, speed: float) -> None:
    est = ok_or_error(pipe.process, frame, speed)
    if est is not None:
        assert est.status in ("ok", "one_side", "lost")
        assert np.isfinite([est.offset, est.heading, est.curvature, est.lane_width]).all()
        assert pipe.binary.shape == pipe.birds_eye.shape[:2]
        assert pipe.draw_overlay().shape == pipe.birds_eye.shape


@FUZZ
@given(floats, floats, floats, st.booleans())
def test_fuzz_sample_center(pipe: "lane.LanePipeline", s_max: float, ds: float, x0: float, full: bool) -> None:
    out = ok_or_error(pipe.estimate.sample_center, s_max, ds, x0, full)
    if out is not None:
        assert out.ndim == 2 and out.shape[1] == (4 if full else 2)
    pts = ok_or_error(pipe.pixel_to_vehicle, np.array([[s_max, ds]]))
    if pts is not None:
        assert pts.shape == (1, 2)


FIELDS = list(lane.PipelineConfig().to_dict())
values = st.one_of(
    floats, st.integers(-(2**40), 2**40), st.text(max_size=5), st.none(),
    st.tuples(st.integers(-5, 700), st.integers(-5, 700)),
    st.tuples(st.sampled_from(["hls_l", "x"]), st.integers(-1, 300), st.sampled_from(["or", "xor"])),
)


@FUZZ
@given(st.sampled_from(FIELDS), values, st.sampled_from(["synthetic_f1tenth", "monosim", "udacity_p1"]))
def test_fuzz_config_fields(field: str, value: object, preset: str) -> None:
    c = getattr(lane.PipelineConfig, preset)()
    try:
        setattr(c, field, value)
    except LanempcError:
        return
    try:
        c.validate()
    except LanempcError:
        with pytest.raises(LanempcError):
            lane.LanePipeline(c)
        return
    if c.input_width * c.input_height > 4_000_000:
        return
    p = ok_or_error(lane.LanePipeline, c)
    if p is not None:
        w, h = p.input_size
        est = p.process(np.zeros((h, w, 3), np.uint8), 0.0)
        assert est.status == "lost"
