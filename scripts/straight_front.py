"""The lowest lateral RMSE any controller can reach on the `straight` scenario
for a given RMS yaw acceleration (the README's bound for the seed metrics).

A car that starts parallel to a straight lane, offset ``y0`` m, at speed ``v``
m/s: with small heading errors the lateral offset obeys e_y''' = v * psi''
(psi'' the yaw acceleration, rad/s^2), a triple integrator. For each weight
``lam`` the infinite-horizon LQ optimum of int e_y^2 + lam * psi''^2 dt is a
point of the Pareto front of (int e_y^2, int psi''^2); both RMS values are
over the run's duration ``D`` s. The servo's lag and delay only make a real
car worse, so the front is a lower bound.

    python scripts/straight_front.py              # the 1:10 straight (0.16 m, 1.5 m/s)
    python scripts/straight_front.py 15 0.72 18.5 # full size (0.72 m, 15 m/s)
"""

import sys

import numpy as np


def front(v: float, y0: float, duration: float, lams: list[float], h: float = 0.002) -> None:
    a = np.eye(3) + h * np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    b = h * np.array([[0.0], [0.0], [v]])
    for lam in lams:
        q, r = h * np.diag([1.0, 0.0, 0.0]), h * np.array([[lam]])
        p = q.copy()
        for _ in range(400_000):  # the discrete Riccati equation by iteration
            k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
            p_next = q + a.T @ p @ (a - b @ k)
            if np.abs(p_next - p).max() < 1e-14 * max(1.0, np.abs(p).max()):
                break
            p = p_next
        x, se, su = np.array([y0, 0.0, 0.0]), 0.0, 0.0
        for _ in range(int(duration / h)):
            u = -(k @ x)[0]
            se, su = se + x[0] ** 2 * h, su + u**2 * h
            x = a @ x + b[:, 0] * u
        print(f"lambda {lam:8.0e}: RMSE {np.sqrt(se / duration):.4f} m, "
              f"RMS yaw accel. {np.sqrt(su / duration):.4f} rad/s^2")


if __name__ == "__main__":
    args = [float(s) for s in sys.argv[1:4]] or [1.5, 0.16, 16.8]
    front(*args, lams=[3e-5, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 0.1, 1, 10, 100])
