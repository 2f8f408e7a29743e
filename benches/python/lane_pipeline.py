"""Lane pipeline: lanempc (Rust lanekit through the Python bindings) against an
OpenCV-python implementation of the same chain, on the same frames, one core.

Run from the repository root (after building the module, e.g. `pip install .`
or `make venv`):

    python benches/python/lane_pipeline.py [--repeats R] [--json-out FILE]

Two frame sets, each with its own preset; both sides run the same chain:

- **udacity_1280x720**: the 8 committed CarND-Advanced-Lane-Lines test
  photos, `PipelineConfig.udacity_advanced()` plus the undistortion of the
  committed OpenCV calibration: resize to 640x360 -> undistort -> Udacity
  trapezoid homography to a 640x360 bird's-eye, HLS, 5x5 Gaussian blur of S
  and L, S > 120 OR L > 200, 3x3 opening, histogram, 9 sliding windows,
  2nd-order fits.
- **synthetic_640x480**: 8 frames of the 1:10 car rendered by
  `lanempc.lane.SynthCamera` (lanekit::synth; straight road and curves of
  R = 4 and 10 m both ways, several poses, sensor noise on half of them),
  `PipelineConfig.synthetic_f1tenth()`: metric bird's-eye 200x220 (0.4-2.6 m
  ahead, +-1 m, 100 px/m), grey, 5x5 blur, grey > 140 OR the local-contrast
  test (lanekit::contrast: a 15x15 opening as the background, ratio 2, 20
  grey levels), 3x3 opening, histogram, 12 sliding windows, 2nd-order fits.

- OpenCV side (`cv2.setNumThreads(1)`): the geometric stages composed ONCE
  into float32 maps (`cv2.remap`, INTER_LINEAR), then `cv2.cvtColor`,
  `cv2.GaussianBlur`, `cv2.threshold`, `cv2.morphologyEx(MORPH_OPEN)`, a
  numpy histogram, numpy sliding windows and `np.polyfit`.
- lanempc side: `LanePipeline.process(frame, speed)` (one composed
  fixed-point remap fused with the channel extraction, blur, threshold,
  opening, border-run suppression, sliding windows, the polynomial fits, the
  concentric-arc fit, sanity checks and the vehicle-frame conversion),
  `reset()` before every frame so that it always runs the sliding windows,
  as the OpenCV chain does. The frame is read in place (zero-copy); the
  module is single-threaded. Timed with the default `lane_model="arc"`
  (work the OpenCV chain does not do) and with `lane_model="polynomial"`.

Each frame is timed R times, the two sides interleaved three times; the
figures are the median over frames of the per-frame median (ms) and the
ratio opencv / lanempc, by the wall clock (`lanempc_ms`, `opencv_ms`) and by
the thread's CPU time (`*_cpu_ms`, which a loaded machine's preemptions do
not inflate). `--json-out` writes
`{"lane": {"udacity_1280x720": {"lanempc_ms", "opencv_ms", ...},
"synthetic_640x480": {...}}}` (the arc model; the polynomial model under
`"polynomial"`), the fragment `make bench-json` merges into bench.json.
"""

import argparse
import json
import os
import platform
import time
from pathlib import Path
from typing import Any, Callable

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


def udacity_maps(cfg: "lane.PipelineConfig", k_work: np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """bird's-eye pixel -> input pixel of resize + undistort + homography."""
    bw, bh = cfg.birds_eye_size
    ww, wh = cfg.resize
    sx, sy = cfg.input_width / ww, cfg.input_height / wh
    u, v = np.meshgrid(np.arange(bw, dtype=np.float64), np.arange(bh, dtype=np.float64))
    q = np.linalg.inv(cfg.homography) @ np.stack([u.ravel(), v.ravel(), np.ones(u.size)])
    x, y = q[0] / q[2], q[1] / q[2]  # undistorted working pixel
    xd, yd = distort(k_work, dist, x, y)  # distorted working pixel
    mx = (xd + 0.5) * sx - 0.5  # input pixel (inverse resize)
    my = (yd + 0.5) * sy - 0.5
    return mx.reshape(bh, bw).astype(np.float32), my.reshape(bh, bw).astype(np.float32)


def mount_maps(pipe: "lane.LanePipeline", synth: "lane.SynthConfig") -> tuple[np.ndarray, np.ndarray]:
    """bird's-eye pixel -> ground point (the pipeline's metric map) -> camera pixel."""
    bw, bh = pipe.birds_eye_size
    u, v = np.meshgrid(np.arange(bw, dtype=np.float64), np.arange(bh, dtype=np.float64))
    ground = pipe.pixel_to_vehicle(np.stack([u.ravel(), v.ravel()], axis=1))
    px = synth.mount.ground_to_pixel(synth.camera, ground)
    px = np.where(np.isfinite(px), px, -10.0)  # behind the camera: outside the frame
    return px[:, 0].reshape(bh, bw).astype(np.float32), px[:, 1].reshape(bh, bw).astype(np.float32)


class OpenCvChain:
    """The chain in OpenCV + numpy: remap, channel(s), blur, threshold, opening, windows, polyfit."""

    def __init__(
        self,
        maps: tuple[np.ndarray, np.ndarray],
        channels: list[tuple[int, int, int]],
        open_k: int,
        windows: tuple[int, int, int],
        hist_fraction: float,
        local: tuple[int, float, int] | None = None,
    ) -> None:
        self.mx, self.my = maps
        self.channels = channels  # (cvtColor code or -1 for grey, plane index, threshold)
        self.kernel = np.ones((open_k, open_k), np.uint8)
        self.n_win, self.margin, self.minpix = windows
        self.hist_fraction = hist_fraction
        self.local = local  # (ksize, ratio, min_contrast) of the local-contrast test, or None

    def process(self, frame: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
        bev = cv2.remap(frame, self.mx, self.my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        m = None
        conv: dict[int, np.ndarray] = {}
        for code, plane, thresh in self.channels:
            if code not in conv:
                conv[code] = cv2.cvtColor(bev, code)
            c = conv[code] if plane < 0 else conv[code][:, :, plane]
            bl = cv2.GaussianBlur(c, (5, 5), 0)
            b = cv2.threshold(bl, thresh, 255, cv2.THRESH_BINARY)[1]
            if self.local is not None:
                b = cv2.bitwise_or(b, self.local_contrast(c, bl))
            m = b if m is None else cv2.bitwise_or(m, b)
        binary = cv2.morphologyEx(m, cv2.MORPH_OPEN, self.kernel)
        h, w = binary.shape
        hist = np.count_nonzero(binary[int(h * (1.0 - self.hist_fraction)) :], axis=0)
        mid = w // 2
        bases = [int(np.argmax(hist[:mid])), mid + int(np.argmax(hist[mid:]))]
        ys, xs = binary.nonzero()
        wh_ = h // self.n_win
        fits: list[np.ndarray | None] = []
        for base in bases:
            cur, idx = base, []
            for k in range(self.n_win):
                y0, y1 = h - (k + 1) * wh_, h - k * wh_
                good = ((ys >= y0) & (ys < y1) & (xs >= cur - self.margin) & (xs < cur + self.margin)).nonzero()[0]
                idx.append(good)
                if len(good) > self.minpix:
                    cur = int(np.mean(xs[good]))
            idx_all = np.concatenate(idx)
            fits.append(np.polyfit(ys[idx_all], xs[idx_all], 2) if len(idx_all) > 3 else None)
        return fits[0], fits[1]


    def local_contrast(self, raw: np.ndarray, bl: np.ndarray) -> np.ndarray:
        """lanekit::contrast: marked where the blurred and raw values are at least
        `ratio` times and `min_contrast` above the k x k opening of the blur (pixels
        near a raw 0, outside the view, count as 255)."""
        k, ratio, minc = self.local  # type: ignore[misc]
        near0 = cv2.dilate((raw == 0).astype(np.uint8), np.ones((5, 5), np.uint8))
        bg = cv2.morphologyEx(np.where(near0 > 0, np.uint8(255), bl), cv2.MORPH_OPEN,
                              np.ones((k, k), np.uint8)).astype(np.int16)

        def out(v: np.ndarray) -> np.ndarray:
            v = v.astype(np.int16)
            return (v > bg) & (v >= bg + minc) & (v >= ratio * bg)

        return (out(bl) & out(raw)).astype(np.uint8) * 255


def median_ms(f: Callable[[np.ndarray], Any], frames: list[np.ndarray], repeats: int) -> tuple[float, float]:
    """(wall-clock, thread CPU time) in ms: median over frames of the per-frame medians."""
    wall, cpu = [], []
    for fr in frames:
        f(fr)  # warm up
        tw, tc = [], []
        for _ in range(repeats):
            c0, t0 = time.thread_time(), time.perf_counter()
            f(fr)
            tw.append(time.perf_counter() - t0)
            tc.append(time.thread_time() - c0)
        wall.append(np.median(tw))
        cpu.append(np.median(tc))
    return 1e3 * float(np.median(wall)), 1e3 * float(np.median(cpu))


def udacity_set(model: str) -> tuple["lane.LanePipeline", OpenCvChain, list[np.ndarray], float]:
    k_full = np.array(CAL["camera_matrix"])
    dist = np.array(CAL["dist_coeffs"])
    cfg = lane.PipelineConfig.udacity_advanced()
    cfg.lane_model = model
    k_work = working_camera(k_full, 0.5)  # the calibration is for 1280x720; working size 640x360
    cfg.set_undistort(k_work, dist)
    pipe = lane.LanePipeline(cfg)
    hls = cv2.COLOR_BGR2HLS
    cvc = OpenCvChain(udacity_maps(cfg, k_work, dist), [(hls, 2, 120), (hls, 1, 200)], 3, (9, 40, 40), 0.5)
    frames = [cv2.imread(str(p)) for p in PHOTOS]
    return pipe, cvc, frames, 25.0


def synthetic_frames() -> tuple["lane.SynthConfig", list[np.ndarray]]:
    frames = []
    base = lane.SynthConfig.f1tenth_default()
    for i, (road, radius, y, yaw) in enumerate([
        ("straight", 0.0, 0.0, 0.0),
        ("straight", 0.0, 0.1, 0.05),
        ("curve", 10.0, 0.05, 0.02),
        ("curve", -10.0, -0.08, -0.03),
        ("curve", 4.0, 0.0, 0.04),
        ("curve", -4.0, 0.1, -0.05),
        ("curve", 10.0, -0.12, 0.0),
        ("curve", -4.0, 0.0, 0.0),
    ]):
        cfg = lane.SynthConfig(
            camera=base.camera,
            mount=base.mount,
            road=road,
            radius=radius if radius else 20.0,
            sensor_noise_std=6.0 if i % 2 else 0.0,
            seed=i,
        )
        frames.append(lane.SynthCamera(cfg).render(0.0, y, yaw))
    return base, frames


def synthetic_set(model: str) -> tuple["lane.LanePipeline", OpenCvChain, list[np.ndarray], float]:
    synth, frames = synthetic_frames()
    cfg = lane.PipelineConfig.synthetic_f1tenth()
    cfg.lane_model = model
    pipe = lane.LanePipeline(cfg)
    cvc = OpenCvChain(mount_maps(pipe, synth), [(cv2.COLOR_BGR2GRAY, -1, 140)], 3, (12, 12, 15), 0.4,
                      local=cfg.local_contrast)
    return pipe, cvc, frames, 1.0


def measure(name: str, make: Callable[[str], tuple[Any, OpenCvChain, list[np.ndarray], float]],
            repeats: int) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for model in ("arc", "polynomial"):
        pipe, cvc, frames, speed = make(model)

        def ours(fr: np.ndarray) -> float:
            pipe.reset()
            return pipe.process(fr, speed).offset

        statuses = []
        for fr in frames:
            pipe.reset()
            statuses.append(pipe.process(fr, speed).status)
        # Interleave the two sides so that both see the same machine load.
        t_ours, t_cv = [], []
        for _ in range(3):
            t_ours.append(median_ms(ours, frames, repeats))
            t_cv.append(median_ms(cvc.process, frames, repeats))
        (a, ac), (b, bc) = (tuple(np.median(np.array(t), axis=0)) for t in (t_ours, t_cv))
        out[model] = {
            "lanempc_ms": round(float(a), 4),
            "opencv_ms": round(float(b), 4),
            "ratio": round(float(b / a), 2),
            "lanempc_cpu_ms": round(float(ac), 4),
            "opencv_cpu_ms": round(float(bc), 4),
            "cpu_ratio": round(float(bc / ac), 2),
            "frames": len(frames),
            "ok": sum(s == "ok" for s in statuses),
        }
        print(f"{name:<20} {model:<11} {len(frames):>3} {out[model]['ok']:>10} {a:>11.3f} {b:>10.3f} {b / a:>15.2f}"
              f" {ac:>8.3f} {bc:>8.3f} {bc / ac:>8.2f}", flush=True)
    return {**out["arc"], "polynomial": out["polynomial"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--json-out", type=Path, help="write the lane fragment of bench.json here")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    print(f"cv2 {cv2.__version__}, numpy {np.__version__}, cv2 threads {cv2.getNumThreads()}, "
          f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}, {args.repeats} repeats per frame")
    print(f"{'frames':<20} {'lane_model':<11} {'n':>3} {'lanempc ok':>10} {'lanempc ms':>11} "
          f"{'opencv ms':>10} {'opencv/lanempc':>15} {'cpu ms':>8} {'cv cpu':>8} {'cpu x':>8}")
    result = {
        "udacity_1280x720": measure("udacity 1280x720", udacity_set, args.repeats),
        "synthetic_640x480": measure("synthetic 640x480", synthetic_set, args.repeats),
    }
    if args.json_out:
        meta = {
            "command": "benches/python/lane_pipeline.py",
            "repeats": args.repeats,
            "opencv": cv2.__version__,
            "opencv_threads": cv2.getNumThreads(),
            "cpus": os.cpu_count(),
            "machine": platform.processor() or platform.machine(),
            "load_1min": round(os.getloadavg()[0], 2),
        }
        args.json_out.write_text(json.dumps({"lane": {**result, "meta": meta}}, indent=2) + "\n")


if __name__ == "__main__":
    main()
