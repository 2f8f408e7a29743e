"""Stand-in: a synthetic camera (two white lines, 0.8 m apart) and a detector of
the same lines, with the f1tenth camera (640x480, f 380 px, 0.15 m high, pitched
20 deg down, 0.10 m ahead of the rear axle)."""

import math

import numpy as np

HALF_W, MARK_W = 0.4, 0.05


class SynthConfig:
    def __init__(self):
        self.w, self.h, self.f, self.cx, self.cy = 640, 480, 380.0, 320.0, 240.0
        self.height, self.pitch, self.mount_x = 0.15, math.radians(20.0), 0.10
        self.road, self.radius, self.road_start, self.road_end = "straight", 20.0, -5.0, 100.0

    @staticmethod
    def f1tenth_default():
        return SynthConfig()


def _ground_map(c):
    v, u = np.mgrid[0:c.h, 0:c.w].astype(np.float64)
    xc, yc = (u - c.cx) / c.f, (v - c.cy) / c.f
    fwd = math.cos(c.pitch) - yc * math.sin(c.pitch)
    up = -yc * math.cos(c.pitch) - math.sin(c.pitch)
    valid = up < -1e-3
    t = np.where(valid, c.height / np.where(valid, -up, 1.0), 0.0)
    gx, gy = c.mount_x + t * fwd, t * -xc
    valid &= gx < 15.0
    return gx, gy, valid


class SynthCamera:
    def __init__(self, config=None):
        config = config or SynthConfig()
        self.c, self.road, self.radius = config, config.road, config.radius
        self.gx, self.gy, self.valid = _ground_map(config)

    def render(self, x, y, yaw):
        if not all(math.isfinite(v) for v in (x, y, yaw)):
            raise ValueError("render: pose must be finite")
        cy_, sy_ = math.cos(yaw), math.sin(yaw)
        wx = x + cy_ * self.gx - sy_ * self.gy
        wy = y + sy_ * self.gx + cy_ * self.gy
        if self.road == "straight":
            lat = wy
        else:
            r = self.radius
            lat = math.copysign(1.0, r) * (abs(r) - np.hypot(wx, wy - r))
        mark = self.valid & (np.abs(np.abs(lat) - HALF_W) < MARK_W / 2)
        img = np.empty((self.c.h, self.c.w, 3), np.uint8)
        img[:] = (235, 190, 150)
        img[self.valid] = 80
        img[mark] = 255
        return img


class PipelineConfig:
    @staticmethod
    def synthetic_f1tenth():
        return PipelineConfig()


class LaneEstimate:
    def __init__(self, status, a=0.0, b=0.0):
        self.status, self._a, self._b = status, a, b
        self.offset = -a
        self.heading = -math.atan(b)
        self.curvature = 0.0
        self.lane_width = 2 * HALF_W

    def sample_center(self, s_max, ds):
        xs = np.arange(0.0, s_max + 1e-9, ds)
        return np.column_stack([xs, self._a + self._b * xs])


class LanePipeline:
    def __init__(self, config):
        self.c = SynthConfig()
        self.gx, self.gy, self.valid = _ground_map(self.c)
        self.roi = self.valid & (self.gx > 0.3) & (self.gx < 2.0)

    def process(self, frame, speed=0.0):
        frame = np.asarray(frame)
        bright = frame.min(axis=2) > 200
        m = bright & self.roi
        xs, ys = self.gx[m], self.gy[m]
        fits = []
        for side, sel in ((1, ys > 0), (-1, ys < 0)):
            if sel.sum() < 200:
                continue
            b, a = np.polyfit(xs[sel], ys[sel], 1)
            fits.append(a - side * HALF_W + 1j * b)
        if not fits:
            return LaneEstimate("lost")
        c = sum(fits) / len(fits)
        return LaneEstimate("ok" if len(fits) == 2 else "one_side", c.real, c.imag)
