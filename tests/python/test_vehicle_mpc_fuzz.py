"""Hypothesis fuzzing of every lanempc.vehicle / lanempc.mpc entry point:
random shapes, dtypes, NaN/inf and extreme values give a valid result or a
LanempcError (TypeError for arguments of the wrong Python type), never a
crash, PanicException or SystemError."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import lanempc
from lanempc.mpc import Lqr, Mpc, MpcConfig, Pid, PurePursuit, Stanley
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
)

FUZZ = settings(max_examples=50, deadline=None)
floats = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from([0.0, -0.0, 1e308, -1e308, 1e-320])
dtypes = st.sampled_from([np.float64, np.float32, np.int64, np.int8, np.uint8, np.bool_, np.complex128, object])
shapes = hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=8)


@st.composite
def arrays(draw):
    dt = draw(dtypes)
    shape = draw(shapes)
    if dt is object:
        return np.full(shape, "x", dtype=object)
    if dt is np.complex128:
        return np.ones(shape, dtype=dt)
    if np.issubdtype(dt, np.floating):
        return draw(hnp.arrays(dt, shape, elements=st.floats(width=32 if dt is np.float32 else 64)))
    return draw(hnp.arrays(dt, shape))


def ok_or_lanempc_error(f, *args, **kwargs):
    try:
        return f(*args, **kwargs)
    except lanempc.LanempcError:
        return None


MODELS = [SingleTrack(), KinematicBicycle(), KinematicBicycleCog(), LinearBicycle(3.0), LateralErrorModel(3.0)]


@FUZZ
@given(x=arrays(), u=arrays(), dt=floats, method=st.sampled_from(["rk4", "euler", "exact", "bogus"]))
def test_models_fuzz(x, u, dt, method) -> None:
    for m in MODELS:
        ok_or_lanempc_error(m.derivatives, x, u)
        ok_or_lanempc_error(m.jacobians, x, u)
        ok_or_lanempc_error(m.step, x, u, dt, method)
        ok_or_lanempc_error(m.simulate, x, u, dt, method)


@FUZZ
@given(x=hnp.arrays(np.float64, 7, elements=floats), u=hnp.arrays(np.float64, 2, elements=floats), dt=floats,
       n=st.integers(0, 5))
def test_models_fuzz_right_shapes(x, u, dt, n) -> None:
    for m in MODELS[:3]:
        xs = x[: m.nx]
        r = ok_or_lanempc_error(m.simulate, xs, np.tile(u, (n, 1)), dt)
        if r is not None:
            assert r.shape == (n + 1, m.nx) and np.all(np.isfinite(r))
        ok_or_lanempc_error(m.step, xs, u, dt)
        ok_or_lanempc_error(m.derivatives, xs, u)
    ok_or_lanempc_error(VehicleState.from_single_track, x)


@FUZZ
@given(pts=arrays(), closed=st.booleans(), x=floats, y=floats, yaw=floats, hint=st.none() | floats, s=floats)
def test_path_fuzz(pts, closed, x, y, yaw, hint, s) -> None:
    p = ok_or_lanempc_error(Path, pts, closed)
    for path in (p, Path.straight(), Path.circle()):
        if path is None:
            continue
        ok_or_lanempc_error(path.project, x, y, yaw, hint)
        ok_or_lanempc_error(path.sample, s)
        ok_or_lanempc_error(path.sample_many, pts)
    ok_or_lanempc_error(Path.straight, (x, y), yaw, s)
    ok_or_lanempc_error(Path.circle, (x, y), s, yaw)


@FUZZ
@given(vals=st.lists(floats, min_size=6, max_size=6))
def test_params_and_geometry_fuzz(vals) -> None:
    a, b, c, d, e, f = vals
    p = VehicleParams(base="f1tenth", mass=a, l_f=b, steer_max=c)
    ok_or_lanempc_error(p.validate)
    ok_or_lanempc_error(SingleTrack, p)
    ok_or_lanempc_error(LinearBicycle, d, p)
    ok_or_lanempc_error(LateralErrorModel, d)
    ack = ok_or_lanempc_error(Ackermann, a, b)
    if ack is not None:
        ok_or_lanempc_error(ack.wheel_angles, c)
        ok_or_lanempc_error(ack.bicycle_angle, e, f)
        ok_or_lanempc_error(ack.turning_radius, d)
        ok_or_lanempc_error(ack.curvature, d)
    ok_or_lanempc_error(lambda: Mpc(config=MpcConfig(ds=a, q_ey=b, time_budget_s=c, v_ref=d)))


CTRLS = [Mpc(), Pid(), Stanley(), PurePursuit(), Lqr()]
PATHS = [Path.straight(), Path.circle(), Path(np.array([[0.0, 0.0], [1.0, 0.5], [2.0, 0.0], [3.0, -1.0]]))]


@FUZZ
@given(vals=st.lists(floats | st.floats(-5, 5), min_size=7, max_size=7), dt=floats | st.floats(1e-4, 0.1),
       k=st.integers(0, 2))
def test_controllers_fuzz(vals, dt, k) -> None:
    state = VehicleState(*vals)
    for c in CTRLS:
        r = ok_or_lanempc_error(c.step, state, PATHS[k], dt)
        if r is not None:
            cmd, diag = r
            assert math.isfinite(cmd.steer)
            assert isinstance(diag.status, str)
