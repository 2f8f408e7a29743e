"""Stand-in: vehicle parameters, state, path and the CommonRoad KS model."""

import math

import numpy as np


class VehicleParams:
    def __init__(self, l_f=0.15875, l_r=0.17145, steer_max=0.4189, steer_rate_max=3.2):
        self.l_f, self.l_r, self.steer_max, self.steer_rate_max = l_f, l_r, steer_max, steer_rate_max

    @property
    def wheelbase(self):
        return self.l_f + self.l_r

    @staticmethod
    def f1tenth():
        return VehicleParams()


class VehicleState:
    def __init__(self, x=0.0, y=0.0, yaw=0.0, v=0.0, v_y=0.0, yaw_rate=0.0, steer=0.0):
        self.x, self.y, self.yaw, self.v, self.v_y, self.yaw_rate, self.steer = x, y, yaw, v, v_y, yaw_rate, steer


class Path:
    def __init__(self, points, closed=False):
        self.points = np.asarray(points, dtype=np.float64)


class KinematicBicycle:
    """x = [s_x, s_y, delta, v, psi], u = [steering rate, acceleration]."""

    def __init__(self, params):
        self.params = params

    def derivatives(self, x, u):
        x = np.asarray(x, dtype=float)
        return np.array([x[3] * math.cos(x[4]), x[3] * math.sin(x[4]), u[0], u[1],
                         x[3] / self.params.wheelbase * math.tan(x[2])])

    def step(self, x, u, dt):
        x = np.asarray(x, dtype=float)
        k1 = self.derivatives(x, u)
        k2 = self.derivatives(x + dt / 2 * k1, u)
        k3 = self.derivatives(x + dt / 2 * k2, u)
        k4 = self.derivatives(x + dt * k3, u)
        return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
