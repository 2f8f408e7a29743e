"""Stand-in: a pure-pursuit 'Mpc' on a vehicle-frame path."""

import math

import numpy as np


class MpcConfig:
    def __init__(self, v_ref=1.0):
        self.v_ref = v_ref


class Command:
    def __init__(self, steer, speed):
        self.steer, self.speed, self.accel = steer, speed, None


class Mpc:
    name = "standin-pure-pursuit"

    def __init__(self, params, config=None):
        self.params, self.config = params, config or MpcConfig()

    def reset(self):
        pass

    def step(self, state, path, dt):
        pts = path.points
        d = np.hypot(pts[:, 0] - state.x, pts[:, 1] - state.y)
        ld = 0.8
        i = int(np.argmin(np.abs(d - ld)))
        px, py = pts[i, 0] - state.x, pts[i, 1] - state.y
        alpha = math.atan2(py, px) - state.yaw
        steer = math.atan2(2.0 * self.params.wheelbase * math.sin(alpha), max(d[i], 1e-6))
        steer = max(-self.params.steer_max, min(self.params.steer_max, steer))
        return Command(steer, self.config.v_ref), None
