"""Lane pipeline: lanempc (Rust lanekit through the Python bindings) against an
OpenCV-python implementation of the same chain, on the same frames.

Run from the repository root (after building the module, e.g. `pip install .`
or the dev loop that copies the cdylib into py/python/lanempc):

    python benches/python/lane_pipeline.py [--repeats R]

Chain (both sides, the `udacity_advanced` preset plus the undistortion of the
committed OpenCV calibration): resize to 640x360 -> undistort -> Udacity
trapezoid homography to a 640x360 bird's-eye, HLS, 5x5 Gaussian blur of S and L,
S > 120 OR L > 200, 3x3 opening, column histogram, sliding windows, 2nd-order fits.

- OpenCV side: the three geometric stages composed ONCE into float32 maps
  (`cv2.remap`, INTER_LINEAR), then `cv2.cvtColor(BGR2HLS)`, `cv2.GaussianBlur`,
  `cv2.threshold`, `cv2.morphologyEx(MORPH_OPEN)`, a numpy histogram, numpy
  sliding windows (9 windows, margin 40, recentre at 40 pixels) and `np.polyfit`.
- lanempc side: `LanePipeline.process(frame, 25.0)` (one composed fixed-point
  remap, fused channel extraction, the same filters, sliding windows, the
  polynomial fits, the concentric-arc fit, sanity checks and the vehicle-frame
  conversion), `reset()` before every frame so that it always runs the sliding
  windows, as the OpenCV chain does. The frame is read in place (zero-copy).
  Timed with the default `lane_model="arc"` (the scalars from a concentric
  circular-arc fit of both lines, work the OpenCV chain does not do) and with
  `lane_model="polynomial"` (polynomial fits only, the closest to the OpenCV chain).

Frames: the 8 committed CarND-Advanced-Lane-Lines test photos at 1280x720, and
the same photos resized to 640x480 (the 1:10 presets' camera size; the chain
then resizes 640x480 -> 640x360). Each frame is timed R times; the table gives
the median over frames of the per-frame median (ms) and the ratio.
"""

import argparse
import json
import os
import time
from pathlib import Path

import cv2
import numpy as np

from lanempc import lane

ROOT = Path(__file__).resolve().parents[2]
PHOTOS = sorted((ROOT / "data/udacity/CarND-Advanced-Lane-Lines/test_images").glob("*.jpg"))
CAL = json.loads((ROOT / "lanekit/tests/data/opencv_calibration.json").read_text())["calibrate_camera"]


def working_camera(k_full: np.ndarray, s: float) -> np.ndarray:
    """K of the image resized by s (pixel-centre convention)."""
    k = k_full.copy()
    k[0, 0] *= s
    k[1, 1] *= s
    k[0, 2] = (k_full[0, 2] + 0.5) * s - 0.5
    k[1, 2] = (k_full[1, 2] + 0.5) * s - 0.5
    return k


def distort(k: np.ndarray, d: np.ndarray, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """plumb_bob: ideal pixel -> distorted pixel."""
    k1, k2, p1, p2, k3 = d
    xn = (x - k[0, 2]) / k[0, 0]
    yn = (y - k[1, 2]) / k[1, 1]
    r2 = xn * xn + yn * yn
    radial = 1 + k1 * r2 + k2 * r2**2 + k3 * r2**3
    xd = xn * radial + 2 * p1 * xn * yn + p2 * (r2 + 2 * xn * xn)
    yd = yn * radial + p1 * (r2 + 2 * yn * yn) + 2 * p2 * xn * yn
    return k[0, 0] * xd + k[0, 2], k[1, 1] * yd + k[1, 2]


class OpenCvChain:
    def __init__(self, cfg: "lane.PipelineConfig", k_work: np.ndarray, dist: np.ndarray) -> None:
        bw, bh = cfg.birds_eye_size
        ww, wh = cfg.resize
        sx, sy = cfg.input_width / ww, cfg.input_height / wh
        u, v = np.meshgrid(np.arange(bw, dtype=np.float64), np.arange(bh, dtype=np.float64))
        q = np.linalg.inv(cfg.homography) @ np.stack([u.ravel(), v.ravel(), np.ones(u.size)])
        x, y = q[0] / q[2], q[1] / q[2]  # undistorted working pixel
        xd, yd = distort(k_work, dist, x, y)  # distorted working pixel
        mx = (xd + 0.5) * sx - 0.5  # input pixel (inverse resize)
        my = (yd + 0.5) * sy - 0.5
        self.mx = mx.reshape(bh, bw).astype(np.float32)
        self.my = my.reshape(bh, bw).astype(np.float32)
        self.kernel = np.ones((3, 3), np.uint8)

    def process(self, frame: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
        bev = cv2.remap(frame, self.mx, self.my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        hls = cv2.cvtColor(bev, cv2.COLOR_BGR2HLS)
        s = cv2.GaussianBlur(hls[:, :, 2], (5, 5), 0)
        l_ = cv2.GaussianBlur(hls[:, :, 1], (5, 5), 0)
        m = cv2.bitwise_or(cv2.threshold(s, 120, 255, cv2.THRESH_BINARY)[1],
                           cv2.threshold(l_, 200, 255, cv2.THRESH_BINARY)[1])
        binary = cv2.morphologyEx(m, cv2.MORPH_OPEN, self.kernel)
        h, w = binary.shape
        hist = np.count_nonzero(binary[h // 2 :], axis=0)
        mid = w // 2
        bases = [int(np.argmax(hist[:mid])), mid + int(np.argmax(hist[mid:]))]
        ys, xs = binary.nonzero()
        n_win, margin, minpix = 9, 40, 40
        wh_ = h // n_win
        fits: list[np.ndarray | None] = []
        for base in bases:
            cur, idx = base, []
            for k in range(n_win):
                y0, y1 = h - (k + 1) * wh_, h - k * wh_
                good = ((ys >= y0) & (ys < y1) & (xs >= cur - margin) & (xs < cur + margin)).nonzero()[0]
                idx.append(good)
                if len(good) > minpix:
                    cur = int(np.mean(xs[good]))
            idx_all = np.concatenate(idx)
            fits.append(np.polyfit(ys[idx_all], xs[idx_all], 2) if len(idx_all) > 3 else None)
        return fits[0], fits[1]


def median_ms(f, frames: list[np.ndarray], repeats: int) -> float:  # noqa: ANN001
    per_frame = []
    for fr in frames:
        f(fr)  # warm up
        t = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            f(fr)
            t.append(time.perf_counter() - t0)
        per_frame.append(np.median(t))
    return 1e3 * float(np.median(per_frame))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=30)
    args = ap.parse_args()
    k_full = np.array(CAL["camera_matrix"])
    dist = np.array(CAL["dist_coeffs"])
    full = [cv2.imread(str(p)) for p in PHOTOS]
    rows = []
    small = [cv2.resize(f, (640, 480)) for f in full]
    for label, frames, size, model in [
        ("udacity 1280x720", full, (1280, 720), "arc"),
        ("1:10 size 640x480", small, (640, 480), "arc"),
        ("udacity 1280x720", full, (1280, 720), "polynomial"),
        ("1:10 size 640x480", small, (640, 480), "polynomial"),
    ]:
        cfg = lane.PipelineConfig.udacity_advanced()
        cfg.input_width, cfg.input_height = size
        cfg.lane_model = model
        k_work = working_camera(k_full, 0.5)  # the calibration is for 1280x720; working size 640x360
        cfg.set_undistort(k_work, dist)
        pipe = lane.LanePipeline(cfg)
        cvc = OpenCvChain(cfg, k_work, dist)

        def ours(fr: np.ndarray) -> float:
            pipe.reset()
            return pipe.process(fr, 25.0).offset

        found = sum(pipe.process(fr, 25.0).status == "ok" for fr in frames)
        t_ours = median_ms(ours, frames, args.repeats)
        t_cv = median_ms(cvc.process, frames, args.repeats)
        rows.append((label, model, len(frames), found, t_ours, t_cv, t_cv / t_ours))
    print(f"cv2 {cv2.__version__}, numpy {np.__version__}, cv2 threads {cv2.getNumThreads()}, "
          f"{os.cpu_count()} CPUs, {args.repeats} repeats per frame")
    print(f"{'frames':<20} {'lane_model':<11} {'n':>3} {'lanempc ok':>10} {'lanempc ms':>11} "
          f"{'opencv ms':>10} {'opencv/lanempc':>15}")
    for label, model, n, ok, a, b, r in rows:
        print(f"{label:<20} {model:<11} {n:>3} {ok:>10} {a:>11.3f} {b:>10.3f} {r:>15.2f}")


if __name__ == "__main__":
    main()
