"""lanempc.mpc: closed loop on a straight road with the SingleTrack plant,
the MPC's QP against an independent numpy solve, every controller's steering
sign, configs, and failed solves reported as a status."""

import math

import numpy as np
import pytest

import lanempc
from lanempc.mpc import (
    Command,
    Diagnostics,
    Lqr,
    LqrConfig,
    Mpc,
    MpcConfig,
    Pid,
    PidConfig,
    PurePursuit,
    PurePursuitConfig,
    Stanley,
    StanleyConfig,
)
from lanempc.vehicle import Path, SingleTrack, VehicleParams, VehicleState

CONTROLLERS = [Mpc, Pid, Stanley, PurePursuit, Lqr]


def closed_loop(ctrl, path, y0, v=2.0, dt=0.02, steps=300):
    """SingleTrack f1tenth plant, steering through a first-order servo model
    (steering rate = (cmd - delta) / 0.05 s, clipped by the plant), speed held."""
    plant = SingleTrack(VehicleParams.f1tenth())
    x = np.array([0.0, y0, 0.0, v, 0.0, 0.0, 0.0])
    ey = []
    for _ in range(steps):
        cmd, diag = ctrl.step(VehicleState.from_single_track(x), path, dt)
        ey.append(diag.e_y)
        rate = (cmd.steer - x[2]) / 0.05
        x = plant.step(x, [rate, 0.0], dt)
    return np.array(ey), x


def test_mpc_converges_to_the_line_and_predicts_from_the_measurement() -> None:
    path = Path.straight((0.0, 0.0), 0.0, 200.0)
    mpc = Mpc(VehicleParams.f1tenth(), MpcConfig(time_budget_s=math.inf))
    assert mpc.name == "mpc"
    state = VehicleState(x=0.0, y=0.25, v=2.0)
    cmd, diag = mpc.step(state, path, 0.02)
    assert isinstance(cmd, Command) and isinstance(diag, Diagnostics)
    # The measured error on a straight line along +x is the y offset.
    assert diag.e_y == pytest.approx(0.25, abs=1e-12) and diag.e_psi == pytest.approx(0.0, abs=1e-12)
    assert mpc.initial_state[0] == pytest.approx(0.25, abs=1e-12)
    pe = diag.predicted_e_y
    assert pe.dtype == np.float64 and pe.shape == (20,)
    assert diag.predicted_e_psi.shape == (20,) and diag.predicted_steer.shape == (20,)
    # The prediction starts at the measurement (one 0.15 m stage later) and approaches the line.
    assert abs(pe[0] - 0.25) < 0.02
    assert abs(pe[-1]) < 0.25
    assert cmd.steer < 0.0  # left of the path: steer right
    np.testing.assert_allclose(diag.predicted_steer, mpc.plan)
    assert diag.status in ("unconstrained", "solved")
    ey, x = closed_loop(Mpc(VehicleParams.f1tenth(), MpcConfig(time_budget_s=math.inf)), path, 0.25)
    assert abs(ey[-1]) < 0.01 and np.max(np.abs(ey[100:])) < 0.1
    assert np.max(ey) <= 0.25 + 1e-9  # no overshoot above the start


def test_mpc_qp_matches_an_independent_solve() -> None:
    path = Path.straight((0.0, 0.0), 0.0, 200.0)
    mpc = Mpc(config=MpcConfig(horizon=10, time_budget_s=math.inf))
    cmd, diag = mpc.step(VehicleState(y=0.05, yaw=0.02, v=2.0), path, 0.02)
    qp = mpc.last_qp()
    assert qp is not None
    P, q, A, l, u = qp["P"], qp["q"], qp["A"], qp["l"], qp["u"]
    assert P.shape == (10, 10) and A.shape[1] == 10 and l.shape == u.shape == (A.shape[0],)
    np.testing.assert_allclose(P, P.T, atol=1e-12)
    z = np.linalg.solve(P, -q)
    assert np.all(A @ z <= u + 1e-9) and np.all(A @ z >= l - 1e-9)
    assert diag.status == "unconstrained"
    np.testing.assert_allclose(qp["x"], z, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(mpc.plan, z, rtol=1e-9, atol=1e-12)
    assert cmd.steer == pytest.approx(z[0], abs=1e-12)
    # The sparse formulation solves the same problem (clarabel, no QP exposed).
    sp = Mpc(config=MpcConfig(horizon=10, formulation="sparse", time_budget_s=math.inf))
    cmd2, d2 = sp.step(VehicleState(y=0.05, yaw=0.02, v=2.0), path, 0.02)
    assert sp.last_qp() is None and d2.status == "solved"
    assert cmd2.steer == pytest.approx(cmd.steer, abs=1e-6)


def test_failed_or_over_budget_solve_is_a_status() -> None:
    path = Path.straight((0.0, 0.0), 0.0, 200.0)
    # 3 m off the line: the unconstrained optimum violates the steering limit,
    # so the interior-point solver runs, with a budget it cannot meet.
    mpc = Mpc(config=MpcConfig(time_budget_s=1e-12, max_iter=1))
    cmd, diag = mpc.step(VehicleState(y=3.0, v=2.0), path, 0.02)
    assert diag.status in ("fallback_budget", "fallback_failed")
    assert not diag.ok
    assert abs(cmd.steer) <= VehicleParams.f1tenth().steer_max + 1e-12
    mpc2 = Mpc(config=MpcConfig(time_budget_s=math.inf))
    _, d2 = mpc2.step(VehicleState(y=3.0, v=2.0), path, 0.02)
    assert d2.status in ("solved", "solved_inaccurate") and d2.iterations > 0 and d2.ok


@pytest.mark.parametrize("cls", CONTROLLERS)
@pytest.mark.parametrize("side", [1.0, -1.0])
def test_every_controller_steers_toward_the_path(cls, side: float) -> None:
    # Path along +y (heading pi/2): "left of the path" is -x.
    path = Path.straight((0.0, -5.0), math.pi / 2, 100.0)
    ctrl = cls(VehicleParams.f1tenth())
    cmd, diag = ctrl.step(VehicleState(x=-0.3 * side, y=0.0, yaw=math.pi / 2, v=2.0), path, 0.02)
    assert diag.e_y == pytest.approx(0.3 * side, abs=1e-9) or cls in (Stanley, PurePursuit)
    assert math.copysign(1.0, cmd.steer) == -side, (cls, side, cmd)
    assert abs(cmd.steer) <= VehicleParams.f1tenth().steer_max + 1e-12
    # Heading error alone (on the line, yawed left): steer right.
    ctrl.reset()
    cmd, _ = ctrl.step(VehicleState(x=0.0, y=0.0, yaw=math.pi / 2 + 0.1 * side, v=2.0), path, 0.02)
    assert math.copysign(1.0, cmd.steer) == -side


@pytest.mark.parametrize("cls", [Pid, Stanley, PurePursuit, Lqr])
def test_baselines_converge_in_closed_loop(cls) -> None:
    path = Path.straight((0.0, 0.0), 0.0, 200.0)
    ey, _ = closed_loop(cls(VehicleParams.f1tenth()), path, -0.2, steps=400)
    assert abs(ey[-1]) < 0.03


def test_configs_kwargs_repr_validate() -> None:
    c = MpcConfig(horizon=15, q_ey=2.0)
    assert c.horizon == 15 and c.q_ey == 2.0 and c.model == "kinematic"
    assert repr(c).startswith("MpcConfig(model='kinematic', steer_time_constant=0.1,")
    c.model = "dynamic"
    c.validate()
    m = Mpc(VehicleParams.f1tenth(), c)
    assert m.config.model == "dynamic" and m.config.horizon == 15
    for bad in (dict(model="x"), dict(horizon=0), dict(ds=-1.0), dict(move_blocking=[5, 5]),
                dict(discretization="space"), dict(lane_half_width=0.01),
                dict(speed_resolution=-0.01), dict(speed_resolution=0.2),
                dict(curvature_resolution=-1.0), dict(curvature_resolution=0.5)):
        with pytest.raises(lanempc.LanempcError):
            Mpc(config=MpcConfig(**bad))
    assert Mpc(config=MpcConfig(horizon=10, move_blocking=[5, 5])).step(
        VehicleState(y=0.1, v=2.0), Path.straight(), 0.02)[1].predicted_steer.shape == (10,)
    assert MpcConfig().speed_resolution == 0.005 and repr(c).endswith("speed_resolution=0.005, curvature_resolution=0.01)")
    assert repr(eval(repr(c), {"MpcConfig": MpcConfig, "inf": float("inf")})) == repr(c)
    assert repr(PidConfig()).startswith("PidConfig(kp=1.0, ki=0.2")
    assert repr(StanleyConfig(k=3.0)).startswith("StanleyConfig(k=3.0")
    assert PurePursuitConfig().lookahead_min == 0.6
    with pytest.raises(lanempc.LanempcError):
        Pid(config=PidConfig(anti_windup="nope"))
    with pytest.raises(lanempc.LanempcError):
        PurePursuit(config=PurePursuitConfig(lookahead_min=2.0, lookahead_max=1.0))
    lq = LqrConfig(q=[1.0, 2.0, 3.0, 4.0])
    assert lq.q[1][1] == 2.0 and lq.q[0][1] == 0.0
    assert np.asarray(LqrConfig().q).shape == (4, 4)
    with pytest.raises(lanempc.LanempcError, match="shape"):
        LqrConfig(q=np.eye(3))
    lqr = Lqr(config=LqrConfig(speed_points=4, speed_min=1.0, speed_max=4.0))
    assert lqr.gains.shape == (4, 4) and lqr.design_dt == pytest.approx(1 / 30)
    assert [c(VehicleParams.f1tenth()).name for c in CONTROLLERS] == ["mpc", "pid", "stanley", "pure_pursuit", "lqr"]


def test_step_errors() -> None:
    path = Path.straight()
    for ctrl in (Mpc(), Pid(), Stanley(), PurePursuit(), Lqr()):
        with pytest.raises(lanempc.LanempcError):
            ctrl.step(VehicleState(x=float("nan")), path, 0.02)
        with pytest.raises(lanempc.LanempcError):
            ctrl.step(VehicleState(v=1.0), path, 0.0)
        with pytest.raises(lanempc.LanempcError):
            ctrl.step(VehicleState(v=1.0), path, float("inf"))
        with pytest.raises(TypeError):
            ctrl.step("state", path, 0.02)  # type: ignore[arg-type]
    pid = Pid()
    cmd, diag = pid.step(VehicleState(y=0.1, v=2.0), path, 0.02)
    assert diag.status == "not_applicable" and diag.predicted_e_y.shape == (0,)
    pid.setpoint = 0.1
    assert pid.setpoint == 0.1
