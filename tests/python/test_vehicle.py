"""lanempc.vehicle against independent truth: CommonRoad's vehiclemodels
(derivatives and a solve_ivp trajectory, fixture written by
scripts/fixtures/py_vehicle_models.py), scipy's matrix exponential, the
analytic Ackermann formula and analytic projections on a circle."""

import json
import math
import os

import numpy as np
import pytest

import lanempc
from lanempc.vehicle import (
    Ackermann,
    KinematicBicycle,
    KinematicBicycleCog,
    LateralErrorModel,
    LinearBicycle,
    Path,
    SingleTrack,
    VehicleParams,
    VehicleState,
    wrap_angle,
)

DATA = json.load(open(os.path.join(os.path.dirname(__file__), "data", "vehicle_models.json")))
MODELS = {"st": SingleTrack, "ks": KinematicBicycle, "ks_cog": KinematicBicycleCog}


def preset(name: str) -> VehicleParams:
    return getattr(VehicleParams, name)()


def test_presets_and_kwargs() -> None:
    p = VehicleParams.f1tenth()
    assert p == VehicleParams()
    assert p.wheelbase == pytest.approx(0.15875 + 0.17145)
    q = VehicleParams(base="f1tenth", mass=7.48)
    # Stiffnesses not given are derived from the loads: linear in the mass.
    assert q.cornering_stiffness_front == pytest.approx(2 * p.cornering_stiffness_front)
    assert VehicleParams(base="f1tenth", cornering_stiffness_front=1.0).cornering_stiffness_front == 1.0
    d = VehicleParams.bmw_320i().to_dict()
    assert d["mass"] == pytest.approx(1093.2952334674046) and len(d) == 21
    assert "VehicleParams(mass=3.74" in repr(p)
    with pytest.raises(lanempc.LanempcError, match="mass"):
        VehicleParams(base="f1tenth", mass=-1.0).validate()
    with pytest.raises(lanempc.LanempcError, match="mass"):
        SingleTrack(VehicleParams(base="f1tenth", mass=float("nan")))
    bad = VehicleParams()
    bad.l_f = 0.0
    with pytest.raises(lanempc.LanempcError, match="l_f"):
        bad.validate()


def test_base_preset_and_the_warning_for_silent_defaults() -> None:
    # A named base: the fields not given are that car's.
    e = VehicleParams(base="ford_escort", mass=1200.0)
    ref = VehicleParams.ford_escort()
    assert e.mass == 1200.0 and e.l_f == ref.l_f and e.steer_max == ref.steer_max
    assert VehicleParams(base="BMW-320i") == VehicleParams.bmw_320i()
    with pytest.raises(lanempc.LanempcError, match="known: f1tenth"):
        VehicleParams(base="tesla")
    # No base and only some fields: the f1tenth values are said out loud.
    with pytest.warns(UserWarning, match="20 fields not given take the f1tenth"):
        VehicleParams(mass=1200.0)
    # Every field given (the repr, pickling) or none: nothing to warn about.
    import pickle
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        VehicleParams()
        full = eval(repr(ref), {"VehicleParams": VehicleParams})
        assert full == ref
        assert pickle.loads(pickle.dumps(ref)) == ref


@pytest.mark.parametrize("case", DATA["derivatives"], ids=lambda c: f"{c['model']}-{c['preset']}-{c['kind']}")
def test_derivatives_match_commonroad(case: dict) -> None:
    m = MODELS[case["model"]](preset(case["preset"]))
    f = m.derivatives(case["x"], case["u"])
    want = np.array(case["f"])
    assert f.dtype == np.float64 and f.shape == want.shape
    np.testing.assert_allclose(f, want, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("case", DATA["trajectories"], ids=lambda c: c["model"])
def test_simulated_trajectory_matches_commonroad(case: dict) -> None:
    m = MODELS[case["model"]](preset(case["preset"]))
    xs = m.simulate(case["x0"], np.array(case["u_seq"]), case["dt"])
    want = np.array(case["states"])
    assert xs.shape == want.shape
    np.testing.assert_allclose(xs[0], case["x0"])
    # RK4 at 20 ms against DOP853 at 1e-11: global error O(dt^4).
    np.testing.assert_allclose(xs, want, rtol=0, atol=1e-5)
    # step() is one row of simulate().
    np.testing.assert_allclose(m.step(xs[3], case["u_seq"][3], case["dt"]), xs[4], rtol=0, atol=1e-12)
    # Euler is first order: clearly worse than RK4 here, but close.
    xe = m.simulate(case["x0"], np.array(case["u_seq"]), case["dt"], method="euler")
    err_e = np.abs(xe - want).max()
    assert 1e-5 < err_e < 0.5


@pytest.mark.parametrize("case", DATA["linear"], ids=lambda c: f"{c['model']}-{c['v_x']}")
def test_linear_models_and_exact_discretisation(case: dict) -> None:
    cls = LinearBicycle if case["model"] == "linear_bicycle" else LateralErrorModel
    m = cls(case["v_x"], preset(case["preset"]))
    mats = m.matrices()
    a = mats[0]
    b = mats[1] if cls is LinearBicycle else np.stack([mats[1], mats[2]], axis=1)
    np.testing.assert_allclose(a, case["A"], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(b, case["B"], rtol=1e-12, atol=1e-9)
    ad, bd = m.discretize(case["dt"])
    np.testing.assert_allclose(ad, case["Ad"], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(bd, case["Bd"], rtol=1e-10, atol=1e-12)
    x0 = np.linspace(0.1, 0.3, m.nx)
    u = np.full(m.nu, 0.02)
    np.testing.assert_allclose(m.step(x0, u, case["dt"]), ad @ x0 + bd @ u, rtol=1e-12, atol=1e-14)
    # RK4 with 50 sub-steps converges to the exact step.
    xs = m.simulate(x0, np.tile(u, (50, 1)), case["dt"] / 50, method="rk4")
    np.testing.assert_allclose(xs[-1], ad @ x0 + bd @ u, rtol=1e-6, atol=1e-9)
    m.v_x = 2 * case["v_x"]
    assert m.v_x == 2 * case["v_x"]
    with pytest.raises(lanempc.LanempcError, match="v_x"):
        m.v_x = 0.0


def test_jacobians_match_finite_differences() -> None:
    m = SingleTrack(VehicleParams.bmw_320i())
    x = np.array([1.0, 2.0, 0.05, 12.0, 0.3, 0.1, 0.02])
    u = np.array([0.1, 0.5])
    a, b = m.jacobians(x, u)
    assert a.shape == (7, 7) and b.shape == (7, 2)
    h = 1e-6
    for j in range(7):
        e = np.zeros(7)
        e[j] = h
        fd = (m.derivatives(x + e, u) - m.derivatives(x - e, u)) / (2 * h)
        np.testing.assert_allclose(a[:, j], fd, rtol=1e-5, atol=1e-6)


def test_ackermann_against_the_analytic_formula() -> None:
    L, W = 2.6, 1.5
    ack = Ackermann(L, W)
    for delta in (-0.5, -0.1, 0.02, 0.3, 0.6):
        left, right = ack.wheel_angles(delta)
        # cot(l) = cot(d) - W/(2L), cot(r) = cot(d) + W/(2L)
        assert 1 / math.tan(left) == pytest.approx(1 / math.tan(delta) - W / (2 * L), rel=1e-12)
        assert 1 / math.tan(right) == pytest.approx(1 / math.tan(delta) + W / (2 * L), rel=1e-12)
        # the inner wheel turns more
        assert (abs(left) > abs(right)) == (delta > 0)
        assert ack.bicycle_angle(left, right) == pytest.approx(delta, abs=1e-12)
        assert ack.turning_radius(delta) == pytest.approx(L / math.tan(delta), rel=1e-12)
        assert ack.curvature(delta) == pytest.approx(math.tan(delta) / L, rel=1e-12)
    assert ack.wheel_angles(0.0) == (0.0, 0.0)
    assert ack.turning_radius(0.0) == math.inf
    with pytest.raises(lanempc.LanempcError):
        ack.bicycle_angle(0.3, 0.3)
    p = VehicleParams.f1tenth()
    a2 = Ackermann.from_params(p)
    assert a2.wheelbase == pytest.approx(p.wheelbase) and a2.track_width == p.track_width
    with pytest.raises(lanempc.LanempcError):
        Ackermann(0.0, 1.0)


@pytest.mark.parametrize("spline", [False, True])
def test_circle_projection_is_analytic(spline: bool) -> None:
    R = 10.0
    if spline:
        t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
        path = Path(np.stack([R * np.cos(t), R * np.sin(t)], axis=1), closed=True)
        tol = 1e-4
    else:
        path = Path.circle((0.0, 0.0), R)
        tol = 1e-12
    assert path.closed and path.length == pytest.approx(2 * np.pi * R, rel=1e-5)
    for ang, r, yaw_off in ((0.3, 10.5, 0.0), (2.0, 9.2, 0.1), (-1.0, 11.0, -0.2)):
        x, y = r * math.cos(ang), r * math.sin(ang)
        heading = ang + math.pi / 2
        f = path.project(x, y, heading + yaw_off)
        # counter-clockwise circle: left of the path is inside
        assert f.e_y == pytest.approx(R - r, abs=tol)
        assert f.s == pytest.approx((ang % (2 * math.pi)) * R, abs=tol * R)
        assert f.e_psi == pytest.approx(yaw_off, abs=tol)
        assert f.curvature == pytest.approx(1 / R, abs=tol)
        assert wrap_angle(f.heading - heading) == pytest.approx(0.0, abs=tol)
    pt = path.sample(R * 0.5)
    assert pt.x == pytest.approx(R * math.cos(0.5), abs=tol) and pt.y == pytest.approx(R * math.sin(0.5), abs=tol)
    arr = path.sample_many(np.array([0.0, R * 0.5]))
    assert arr.shape == (2, 4)
    np.testing.assert_allclose(arr[1, :2], [pt.x, pt.y])
    cw = Path.circle((0.0, 0.0), R, ccw=False)
    assert cw.project(10.5, 0.0, -math.pi / 2).e_y == pytest.approx(0.5, abs=1e-12)


def test_straight_path_and_points() -> None:
    p = Path.straight((1.0, 2.0), math.pi / 2, 50.0)
    f = p.project(0.5, 5.0, math.pi / 2)
    assert f.s == pytest.approx(3.0) and f.e_y == pytest.approx(0.5)
    assert p.points.shape == (101, 2)
    wp = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.5], [3.0, 1.5]])
    q = Path(wp)
    np.testing.assert_array_equal(q.points, wp)
    assert not q.closed
    q.search_window = 3.0
    assert q.search_window == 3.0
    with pytest.raises(lanempc.LanempcError):
        Path(np.array([[0.0, 0.0], [0.0, 0.0]]))
    with pytest.raises(lanempc.LanempcError, match="shape"):
        Path(np.zeros((3, 3)))


def test_vehicle_state_from_single_track() -> None:
    x = np.array([1.0, 2.0, 0.1, 10.0, 0.5, 0.2, 0.05])
    s = VehicleState.from_single_track(x)
    assert s.v == pytest.approx(10 * math.cos(0.05)) and s.v_y == pytest.approx(10 * math.sin(0.05))
    assert (s.x, s.y, s.yaw, s.yaw_rate, s.steer) == (1.0, 2.0, 0.5, 0.2, 0.1)
    np.testing.assert_allclose(s.to_array(), [s.x, s.y, s.yaw, s.v, s.v_y, s.yaw_rate, s.steer])
    assert VehicleState() == VehicleState(0, 0, 0, 0, 0, 0, 0)
    assert repr(VehicleState(x=1.5)).startswith("VehicleState(x=1.5")


def test_bad_inputs_raise_lanempc_error() -> None:
    m = SingleTrack()
    x = np.zeros(7)
    for bad in (np.zeros(6), np.zeros((7, 1)), [np.nan] * 7, np.array([1j] * 7), "abc", [[1, 2], [3]]):
        with pytest.raises(lanempc.LanempcError):
            m.derivatives(bad, [0.0, 0.0])
    with pytest.raises(lanempc.LanempcError, match="dt"):
        m.step(x, [0.0, 0.0], 0.0)
    with pytest.raises(lanempc.LanempcError, match="exact"):
        m.step(x, [0.0, 0.0], 0.1, method="exact")
    with pytest.raises(lanempc.LanempcError, match="u_seq"):
        m.simulate(x, np.zeros((5, 3)), 0.1)
    # Valid input, diverging simulation: SolverError.
    with pytest.raises(lanempc.SolverError):
        LinearBicycle(10.0).simulate([0.0, 0.0], np.full((50, 1), 1e300), 1e10, method="euler")
    # Integer arrays are accepted and converted.
    np.testing.assert_allclose(KinematicBicycle().derivatives([0, 0, 0, 1, 0], [0, 0]), [1, 0, 0, 0, 0])
