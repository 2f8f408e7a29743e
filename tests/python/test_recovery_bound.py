"""The recovery bound (``testbed.recovery_bound``) against scipy.

Independent truth: scipy's CARE solver on the lateral-error model's own
matrices (``vehicle.LateralErrorModel.matrices()``), the dual
``max_rho J(rho) - rho * budget`` of the cost ``e_y^2 + rho * yaw_accel^2``
maximised over a grid here. The crate solves the CARE by the matrix sign
function, bisects on rho and integrates the finite-horizon Riccati equation;
over the 16.8 s straight the two agree to the grid's resolution.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sl

import lanempc
from lanempc import testbed as tb
from lanempc import vehicle


def scipy_bound(v: float, e0: float, duration: float, rms_yaw_accel: float) -> float:
    a, b, _ = vehicle.LateralErrorModel(v).matrices()
    b = np.asarray(b, dtype=float).reshape(4, 1)
    c, d = a[3:4, :], b[3:4, :]
    x0 = np.array([e0, 0.0, 0.0, 0.0])
    budget = rms_yaw_accel**2 * duration
    best = 0.0
    for rho in np.logspace(-7, 1, 801):
        q = rho * c.T @ c
        q[0, 0] += 1.0
        p = sl.solve_continuous_are(a, b, q, rho * d.T @ d, s=rho * c.T @ d)
        best = max(best, float(x0 @ p @ x0) - rho * budget)
    return float(np.sqrt(best / duration))


@pytest.mark.parametrize("rms_yaw_accel", [0.1, 0.186, 0.3, 1.0])
def test_bound_agrees_with_scipy(rms_yaw_accel: float) -> None:
    sc = tb.Scenario.builtin("straight")
    ours = tb.recovery_bound(sc, rms_yaw_accel, duration_s=16.8)
    assert ours is not None
    want = scipy_bound(1.5, 0.16, 16.8, rms_yaw_accel)
    # The grid's dual is at most the true maximum; 801 points over 8 decades
    # bring it within 1e-4.
    assert want <= ours * (1 + 1e-9)
    assert ours == pytest.approx(want, rel=1e-4)


def test_the_seed_runs_lie_above_the_bound() -> None:
    cfg = tb.SimConfig(perception="truth")
    for c in ["mpc", "pid", "pure-pursuit"]:
        s = tb.run("straight", c, cfg)["summary"]["controllers"][0]
        bound = tb.recovery_bound("straight", s["rms_yaw_accel_radps2"], s["duration_s"])
        assert bound is not None
        assert s["rmse_lateral_m"] >= 0.97 * bound, (c, s["rmse_lateral_m"], bound)


def test_other_roads_and_bad_input() -> None:
    assert tb.recovery_bound("curve", 0.2) is None
    with pytest.raises(lanempc.LanempcError):
        tb.recovery_bound("straight", -1.0)
    with pytest.raises(lanempc.LanempcError):
        tb.recovery_bound("straight", 0.2, duration_s=0.0)
