"""lanempc.vehicle actuator models: SteeringConfig / SteeringActuator and
SpeedLimits, checked against analytic truth (first-order lag step response
1 - exp(-t/tau), rate-limited ramps, saturation, exact k-step shift of a pure
delay, numpy.clip for the speed/acceleration ranges), plus bad input and a
hypothesis fuzz of every entry point (LanempcError or a valid finite result,
never a crash)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import lanempc
from lanempc.vehicle import SpeedLimits, SteeringActuator, SteeringConfig, VehicleParams

FUZZ = settings(max_examples=50, deadline=None)
INF = float("inf")
NAN = float("nan")


def run(act, commands, dt):
    return np.array([act.step(float(c), dt) for c in commands])


# ------------------------------------------------------------ SteeringConfig


def test_defaults_are_the_rust_default_f1tenth_limits():
    c = SteeringConfig()
    p = VehicleParams.f1tenth()
    assert c == SteeringConfig.from_params(p)
    assert (c.min, c.max) == (p.steer_min, p.steer_max)
    assert c.rate_max == min(p.steer_rate_max, -p.steer_rate_min)
    assert (c.time_constant, c.delay_steps) == (0.0, 0)
    assert SteeringActuator().config == c
    c.validate()


def test_from_params_takes_the_smaller_rate_as_symmetric_limit():
    p = VehicleParams(base="f1tenth", steer_min=-0.3, steer_max=0.5, steer_rate_min=-2.0, steer_rate_max=3.0)
    c = SteeringConfig.from_params(p)
    assert (c.min, c.max, c.rate_max) == (-0.3, 0.5, 2.0)
    p = VehicleParams.ford_escort()
    c = SteeringConfig.from_params(p)
    assert (c.min, c.max) == (p.steer_min, p.steer_max)
    assert c.rate_max == min(p.steer_rate_max, -p.steer_rate_min)


def test_config_kwargs_properties_and_repr():
    c = SteeringConfig(min=-1.0, max=2.0, rate_max=INF, time_constant=0.25, delay_steps=3)
    assert (c.min, c.max, c.rate_max, c.time_constant, c.delay_steps) == (-1.0, 2.0, INF, 0.25, 3)
    c.max = 1.5
    c.delay_steps = 4
    assert (c.max, c.delay_steps) == (1.5, 4)
    r = repr(c)
    assert r == "SteeringConfig(min=-1.0, max=1.5, rate_max=inf, time_constant=0.25, delay_steps=4)"
    assert "SteeringConfig(" in repr(SteeringActuator(c))
    with pytest.raises(TypeError):
        SteeringConfig(-1.0)  # keyword-only


@pytest.mark.parametrize(
    "kw",
    [
        {"min": NAN},
        {"min": -INF},
        {"max": INF},
        {"min": 0.5, "max": 0.5},
        {"min": 0.6, "max": 0.5},
        {"rate_max": 0.0},
        {"rate_max": -1.0},
        {"rate_max": NAN},
        {"time_constant": -0.1},
        {"time_constant": INF},
        {"time_constant": NAN},
        {"delay_steps": -1},
        {"delay_steps": 1_000_001},
    ],
)
def test_bad_steering_config_is_lanempc_error(kw):
    c = SteeringConfig(**kw)
    with pytest.raises(lanempc.LanempcError):
        c.validate()
    with pytest.raises(lanempc.LanempcError):
        SteeringActuator(c)


def test_config_copy_semantics():
    c = SteeringConfig(time_constant=0.1)
    a = SteeringActuator(c)
    c.time_constant = 5.0
    assert a.config.time_constant == 0.1
    cc = a.config
    cc.max = 0.01
    assert a.config.max == SteeringConfig().max


# ----------------------------------------------------------- SteeringActuator


@pytest.mark.parametrize("tau,dt", [(0.1, 0.01), (0.35, 0.02), (0.05, 0.1)])
def test_first_order_lag_step_response_is_exactly_analytic(tau, dt):
    cfg = SteeringConfig(min=-10.0, max=10.0, rate_max=INF, time_constant=tau)
    a = SteeringActuator(cfg)
    n = 200
    y = run(a, np.ones(n), dt)
    t = dt * np.arange(1, n + 1)
    np.testing.assert_allclose(y, 1.0 - np.exp(-t / tau), rtol=0, atol=1e-12)
    # from a non-zero start toward another level: c + (y0 - c) exp(-t/tau)
    a.reset(0.5)
    y = run(a, np.full(n, -0.25), dt)
    np.testing.assert_allclose(y, -0.25 + 0.75 * np.exp(-t / tau), rtol=0, atol=1e-12)
    # time to 63.2 %: first sample at or past t = tau
    assert y[int(math.ceil(tau / dt - 1e-9)) - 1] <= -0.25 + 0.75 * math.exp(-1) + 1e-12


def test_no_lag_no_limits_follows_the_command():
    a = SteeringActuator(SteeringConfig(min=-5.0, max=5.0, rate_max=INF))
    cmd = np.random.default_rng(0).uniform(-4.0, 4.0, 100)
    np.testing.assert_array_equal(run(a, cmd, 0.02), cmd)


@pytest.mark.parametrize("tau", [0.0, 0.05])
def test_rate_limit_caps_the_change_per_step(tau):
    rate, dt = 2.0, 0.01
    a = SteeringActuator(SteeringConfig(min=-3.0, max=3.0, rate_max=rate, time_constant=tau))
    rng = np.random.default_rng(1)
    cmd = np.repeat(rng.uniform(-2.5, 2.5, 30), 20)
    y = run(a, cmd, dt)
    d = np.diff(np.concatenate([[0.0], y]))
    assert np.all(np.abs(d) <= rate * dt * (1 + 1e-12))
    assert np.max(np.abs(d)) == pytest.approx(rate * dt, rel=1e-9)  # the cap is reached


def test_rate_limited_ramp_without_lag():
    rate, dt = 1.5, 0.02
    a = SteeringActuator(SteeringConfig(min=-3.0, max=3.0, rate_max=rate))
    y = run(a, np.full(50, 1.0), dt)
    k = np.arange(1, 51)
    expect = np.minimum(k * rate * dt, 1.0)  # ramp at rate_max, then hold the command
    np.testing.assert_allclose(y, expect, rtol=0, atol=1e-12)


def test_angle_saturates_at_the_limits():
    a = SteeringActuator(SteeringConfig(min=-0.3, max=0.4, rate_max=INF))
    assert a.step(5.0, 0.01) == 0.4
    assert a.step(-5.0, 0.01) == -0.3
    a = SteeringActuator(SteeringConfig(min=-0.3, max=0.4, rate_max=INF, time_constant=0.05))
    y = run(a, np.full(300, 1.0), 0.01)
    assert np.all(y <= 0.4) and y[-1] == 0.4
    # the lag is exact until the angle reaches the limit
    t = 0.01 * np.arange(1, 301)
    free = 1.0 - np.exp(-t / 0.05)
    below = free < 0.4
    np.testing.assert_allclose(y[below], free[below], atol=1e-12)
    a.reset(2.0)
    assert a.angle == 0.4
    a.reset(-2.0)
    assert a.angle == -0.3
    a.reset()
    assert a.angle == 0.0


@pytest.mark.parametrize("k", [1, 3, 7])
@pytest.mark.parametrize("tau,rate", [(0.0, INF), (0.08, INF), (0.08, 1.0)])
def test_pure_delay_shifts_the_response_by_exactly_k_steps(k, tau, rate):
    base = dict(min=-0.5, max=0.5, rate_max=rate, time_constant=tau)
    dt, n = 0.02, 80
    cmd = np.random.default_rng(k).uniform(-0.8, 0.8, n)
    y0 = run(SteeringActuator(SteeringConfig(**base)), cmd, dt)
    yk = run(SteeringActuator(SteeringConfig(**base, delay_steps=k)), cmd, dt)
    np.testing.assert_array_equal(yk[:k], 0.0)
    np.testing.assert_array_equal(yk[k:], y0[: n - k])


def test_delay_line_is_filled_with_the_reset_angle():
    a = SteeringActuator(SteeringConfig(rate_max=INF, delay_steps=2))
    a.reset(0.2)
    assert [a.step(-0.1, 0.01) for _ in range(4)] == [0.2, 0.2, -0.1, -0.1]


def test_rate_for_st_matches_the_lag_and_rate_limit():
    tau, dt = 0.1, 0.05
    a = SteeringActuator(SteeringConfig(min=-1.0, max=1.0, rate_max=INF, time_constant=tau, delay_steps=5))
    for d0, c in [(0.0, 0.3), (0.2, -0.4), (-0.5, 0.9)]:
        expect = (c + (d0 - c) * math.exp(-dt / tau) - d0) / dt
        assert a.rate_for_st(d0, c, dt) == pytest.approx(expect, rel=1e-12)
    assert a.angle == 0.0  # not changed
    a = SteeringActuator(SteeringConfig(min=-1.0, max=1.0, rate_max=2.0))
    assert a.rate_for_st(0.0, 0.9, 0.05) == pytest.approx(2.0)
    assert a.rate_for_st(0.0, -0.9, 0.05) == pytest.approx(-2.0)
    assert a.rate_for_st(0.0, 0.05, 0.05) == pytest.approx(1.0)
    assert a.rate_for_st(0.95, 1.5, 0.05) == pytest.approx(1.0)  # angle limit 1.0


def test_bad_step_input_is_lanempc_error_and_leaves_the_state():
    a = SteeringActuator(SteeringConfig(rate_max=INF, delay_steps=1))
    a.step(0.1, 0.01)
    a.step(0.2, 0.01)
    for cmd, dt in [(NAN, 0.01), (INF, 0.01), (0.0, -0.01), (0.0, 0.0), (0.0, NAN), (0.0, INF)]:
        with pytest.raises(lanempc.LanempcError):
            a.step(cmd, dt)
    assert a.angle == 0.1
    assert a.step(0.0, 0.01) == 0.2  # the delay line did not advance
    for args in [(NAN, 0.0, 0.1), (0.0, NAN, 0.1), (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 0.0, INF)]:
        with pytest.raises(lanempc.LanempcError):
            a.rate_for_st(*args)
    with pytest.raises(lanempc.LanempcError):
        a.reset(NAN)


# ---------------------------------------------------------------- SpeedLimits


def test_speed_limits_defaults_and_from_params():
    p = VehicleParams.f1tenth()
    s = SpeedLimits()
    assert s == SpeedLimits.from_params(p)
    assert (s.v_min, s.v_max, s.accel_max, s.decel_max) == (p.v_min, p.v_max, p.accel_max, p.accel_max)
    s.validate()
    p = VehicleParams.bmw_320i()
    s = SpeedLimits.from_params(p)
    assert (s.v_min, s.v_max, s.accel_max, s.decel_max) == (p.v_min, p.v_max, p.accel_max, p.accel_max)
    s = SpeedLimits(v_min=0.0, v_max=3.0, accel_max=2.0, decel_max=4.0)
    assert repr(s) == "SpeedLimits(v_min=0.0, v_max=3.0, accel_max=2.0, decel_max=4.0)"
    s.v_max = 5.0
    assert s.v_max == 5.0


def test_speed_limits_clamp_to_their_ranges():
    s = SpeedLimits(v_min=-1.0, v_max=3.0, accel_max=2.0, decel_max=4.0)
    xs = np.linspace(-10.0, 10.0, 401)
    np.testing.assert_array_equal([s.clamp_speed(x) for x in xs], np.clip(xs, -1.0, 3.0))
    np.testing.assert_array_equal([s.clamp_accel(x) for x in xs], np.clip(xs, -4.0, 2.0))


def test_clamp_accel_at_keeps_the_next_speed_in_range():
    s = SpeedLimits(v_min=-1.0, v_max=3.0, accel_max=2.0, decel_max=4.0)
    rng = np.random.default_rng(2)
    for _ in range(500):
        v = rng.uniform(-1.0, 3.0)
        a = rng.uniform(-10.0, 10.0)
        dt = rng.choice([1e-3, 0.05, 0.5, 2.0])
        r = s.clamp_accel_at(v, a, dt)
        assert -4.0 <= r <= 2.0
        assert -1.0 - 1e-9 <= v + r * dt <= 3.0 + 1e-9
        ca = float(np.clip(a, -4.0, 2.0))
        if -1.0 <= v + ca * dt <= 3.0:
            assert r == ca  # nothing more clipped than needed
        else:  # clipped exactly onto the speed bound that was crossed
            bound = 3.0 if v + ca * dt > 3.0 else -1.0
            assert v + r * dt == pytest.approx(bound, abs=1e-9)


@pytest.mark.parametrize(
    "kw",
    [
        {"v_min": NAN},
        {"v_max": INF},
        {"v_min": 2.0, "v_max": 2.0},
        {"accel_max": 0.0},
        {"accel_max": NAN},
        {"decel_max": -1.0},
        {"decel_max": INF},
    ],
)
def test_bad_speed_limits_are_lanempc_error(kw):
    s = SpeedLimits(**kw)
    with pytest.raises(lanempc.LanempcError):
        s.validate()
    with pytest.raises(lanempc.LanempcError):
        s.clamp_speed(1.0)
    with pytest.raises(lanempc.LanempcError):
        s.clamp_accel(1.0)
    with pytest.raises(lanempc.LanempcError):
        s.clamp_accel_at(1.0, 1.0, 0.1)


def test_bad_clamp_input_is_lanempc_error():
    s = SpeedLimits()
    for f, args in [
        (s.clamp_speed, (NAN,)),
        (s.clamp_accel, (NAN,)),
        (s.clamp_accel_at, (NAN, 0.0, 0.1)),
        (s.clamp_accel_at, (0.0, NAN, 0.1)),
        (s.clamp_accel_at, (0.0, 0.0, 0.0)),
        (s.clamp_accel_at, (0.0, 0.0, -0.1)),
        (s.clamp_accel_at, (0.0, 0.0, NAN)),
    ]:
        with pytest.raises(lanempc.LanempcError):
            f(*args)


# ---------------------------------------------------------------------- fuzz

floats = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from(
    [0.0, -0.0, 1e308, -1e308, 1e-320, 0.4, -0.4, 1.0]
)
ints = st.integers(min_value=-(2**40), max_value=2**40) | st.integers(min_value=0, max_value=10)


@st.composite
def steering_configs(draw):
    return SteeringConfig(
        min=draw(floats),
        max=draw(floats),
        rate_max=draw(floats),
        time_constant=draw(floats),
        delay_steps=draw(ints),
    )


@st.composite
def speed_limits(draw):
    return SpeedLimits(
        v_min=draw(floats), v_max=draw(floats), accel_max=draw(floats), decel_max=draw(floats)
    )


def ok_or_error(f, *args):
    try:
        return f(*args)
    except lanempc.LanempcError:
        return None


@FUZZ
@given(
    cfg=steering_configs(),
    steps=st.lists(st.tuples(floats, floats), min_size=0, max_size=12),
    reset=floats,
    st_args=st.tuples(floats, floats, floats),
)
def test_fuzz_steering(cfg, steps, reset, st_args):
    ok_or_error(cfg.validate)
    repr(cfg)
    a = ok_or_error(SteeringActuator, cfg)
    if a is None:
        return
    c = a.config
    assert c.min < c.max
    for cmd, dt in steps:
        y = ok_or_error(a.step, cmd, dt)
        if y is not None:
            assert math.isfinite(y) and c.min <= y <= c.max
        assert math.isfinite(a.angle) and c.min <= a.angle <= c.max
    ok_or_error(a.reset, reset)
    assert c.min <= a.angle <= c.max
    r = ok_or_error(a.rate_for_st, *st_args)
    if r is not None:
        assert math.isfinite(r) and abs(r) <= c.rate_max
    repr(a)


@FUZZ
@given(lim=speed_limits(), v=floats, a=floats, dt=floats)
def test_fuzz_speed_limits(lim, v, a, dt):
    ok_or_error(lim.validate)
    repr(lim)
    for r, lo, hi in [
        (ok_or_error(lim.clamp_speed, v), lim.v_min, lim.v_max),
        (ok_or_error(lim.clamp_accel, a), -lim.decel_max, lim.accel_max),
        (ok_or_error(lim.clamp_accel_at, v, a, dt), -lim.decel_max, lim.accel_max),
    ]:
        if r is not None:
            assert math.isfinite(r) and lo <= r <= hi


@FUZZ
@given(p=st.builds(VehicleParams, steer_min=floats, steer_max=floats, steer_rate_min=floats, v_min=floats))
def test_fuzz_from_params(p):
    c = SteeringConfig.from_params(p)
    s = SpeedLimits.from_params(p)
    ok_or_error(c.validate)
    ok_or_error(s.validate)
    ok_or_error(SteeringActuator, c)
    ok_or_error(s.clamp_speed, 1.0)
