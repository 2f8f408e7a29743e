"""Type stub for the compiled module ``lanempc._lanempc``.

Checked against the compiled module by ``make test`` (``mypy.stubtest``).
Each area keeps its declarations between its own markers.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str

class LanempcError(ValueError):
    """Bad input (shape, dtype, range, configuration); base of every lanempc error."""

class SolverError(LanempcError, RuntimeError):
    """A solver or simulation failed on valid input."""

# ---- vehicle: begin ----------------------------------------------------------

from typing import final

@final
class VehicleParams:
    """Vehicle parameters (SI units, rad); kwargs override the f1tenth values."""

    mass: float
    yaw_inertia: float
    l_f: float
    l_r: float
    track_width: float
    width: float
    length: float
    mu: float
    c_sf: float
    c_sr: float
    cornering_stiffness_front: float
    cornering_stiffness_rear: float
    cog_height: float
    steer_min: float
    steer_max: float
    steer_rate_min: float
    steer_rate_max: float
    v_min: float
    v_max: float
    v_switch: float
    accel_max: float
    def __new__(
        cls,
        *,
        mass: float | None = None,
        yaw_inertia: float | None = None,
        l_f: float | None = None,
        l_r: float | None = None,
        track_width: float | None = None,
        width: float | None = None,
        length: float | None = None,
        mu: float | None = None,
        c_sf: float | None = None,
        c_sr: float | None = None,
        cornering_stiffness_front: float | None = None,
        cornering_stiffness_rear: float | None = None,
        cog_height: float | None = None,
        steer_min: float | None = None,
        steer_max: float | None = None,
        steer_rate_min: float | None = None,
        steer_rate_max: float | None = None,
        v_min: float | None = None,
        v_max: float | None = None,
        v_switch: float | None = None,
        accel_max: float | None = None,
    ) -> VehicleParams: ...
    @staticmethod
    def f1tenth() -> VehicleParams: ...
    @staticmethod
    def ford_escort() -> VehicleParams: ...
    @staticmethod
    def bmw_320i() -> VehicleParams: ...
    @staticmethod
    def vw_vanagon() -> VehicleParams: ...
    @property
    def wheelbase(self) -> float: ...
    def derived_cornering_stiffness(self) -> tuple[float, float]: ...
    def understeer_gradient(self) -> float: ...
    def validate(self) -> None: ...
    def to_dict(self) -> dict[str, float]: ...
    def __eq__(self, value: object, /) -> bool: ...

@final
class VehicleState:
    """Measured state: world x, y (m), yaw (rad); v, v_y (m/s), yaw_rate (rad/s), steer (rad)."""

    x: float
    y: float
    yaw: float
    v: float
    v_y: float
    yaw_rate: float
    steer: float
    def __new__(
        cls,
        x: float = 0.0,
        y: float = 0.0,
        yaw: float = 0.0,
        v: float = 0.0,
        v_y: float = 0.0,
        yaw_rate: float = 0.0,
        steer: float = 0.0,
    ) -> VehicleState: ...
    @staticmethod
    def from_single_track(x: npt.ArrayLike) -> VehicleState: ...
    def to_array(self) -> npt.NDArray[np.float64]: ...
    def __eq__(self, value: object, /) -> bool: ...

@final
class FrenetPose:
    """Frenet pose: s (m), e_y (m, left +), e_psi (rad), heading (rad), curvature (1/m)."""

    @property
    def s(self) -> float: ...
    @property
    def e_y(self) -> float: ...
    @property
    def e_psi(self) -> float: ...
    @property
    def heading(self) -> float: ...
    @property
    def curvature(self) -> float: ...

@final
class PathPoint:
    """Path point: s (m), x, y (m), heading (rad), curvature (1/m)."""

    @property
    def s(self) -> float: ...
    @property
    def x(self) -> float: ...
    @property
    def y(self) -> float: ...
    @property
    def heading(self) -> float: ...
    @property
    def curvature(self) -> float: ...

@final
class Path:
    """Reference path in the world frame (m)."""

    def __new__(cls, points: npt.ArrayLike, closed: bool = False) -> Path: ...
    @staticmethod
    def straight(
        start: tuple[float, float] = ..., heading: float = 0.0, length: float = 100.0
    ) -> Path: ...
    @staticmethod
    def circle(
        center: tuple[float, float] = ...,
        radius: float = 10.0,
        start_angle: float = 0.0,
        ccw: bool = True,
    ) -> Path: ...
    @property
    def length(self) -> float: ...
    @property
    def closed(self) -> bool: ...
    @property
    def points(self) -> npt.NDArray[np.float64]: ...
    search_window: float
    def project(
        self, x: float, y: float, yaw: float = 0.0, s_hint: float | None = None
    ) -> FrenetPose: ...
    def sample(self, s: float) -> PathPoint: ...
    def sample_many(self, s: npt.ArrayLike) -> npt.NDArray[np.float64]: ...

@final
class SingleTrack:
    """CommonRoad ST model: x = [s_x, s_y, delta, v, psi, psi_dot, beta], u = [v_delta, a_long]."""

    def __new__(cls, params: VehicleParams | None = None) -> SingleTrack: ...
    @property
    def nx(self) -> int: ...
    @property
    def nu(self) -> int: ...
    @property
    def state_names(self) -> list[str]: ...
    @property
    def input_names(self) -> list[str]: ...
    @property
    def params(self) -> VehicleParams: ...
    def derivatives(self, x: npt.ArrayLike, u: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def jacobians(
        self, x: npt.ArrayLike, u: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def step(
        self, x: npt.ArrayLike, u: npt.ArrayLike, dt: float, method: str = "rk4"
    ) -> npt.NDArray[np.float64]: ...
    def simulate(
        self, x0: npt.ArrayLike, u_seq: npt.ArrayLike, dt: float, method: str = "rk4"
    ) -> npt.NDArray[np.float64]: ...

@final
class KinematicBicycle:
    """CommonRoad KS model (rear axle): x = [s_x, s_y, delta, v, psi], u = [v_delta, a_long]."""

    def __new__(cls, params: VehicleParams | None = None) -> KinematicBicycle: ...
    @property
    def nx(self) -> int: ...
    @property
    def nu(self) -> int: ...
    @property
    def state_names(self) -> list[str]: ...
    @property
    def input_names(self) -> list[str]: ...
    @property
    def params(self) -> VehicleParams: ...
    def derivatives(self, x: npt.ArrayLike, u: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def jacobians(
        self, x: npt.ArrayLike, u: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def step(
        self, x: npt.ArrayLike, u: npt.ArrayLike, dt: float, method: str = "rk4"
    ) -> npt.NDArray[np.float64]: ...
    def simulate(
        self, x0: npt.ArrayLike, u_seq: npt.ArrayLike, dt: float, method: str = "rk4"
    ) -> npt.NDArray[np.float64]: ...

@final
class KinematicBicycleCog:
    """CommonRoad KS model at the CoG: x = [s_x, s_y, delta, v, psi], u = [v_delta, a_long]."""

    def __new__(cls, params: VehicleParams | None = None) -> KinematicBicycleCog: ...
    @property
    def nx(self) -> int: ...
    @property
    def nu(self) -> int: ...
    @property
    def state_names(self) -> list[str]: ...
    @property
    def input_names(self) -> list[str]: ...
    @property
    def params(self) -> VehicleParams: ...
    def derivatives(self, x: npt.ArrayLike, u: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def jacobians(
        self, x: npt.ArrayLike, u: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def slip_angle(self, delta: float) -> float: ...
    def step(
        self, x: npt.ArrayLike, u: npt.ArrayLike, dt: float, method: str = "rk4"
    ) -> npt.NDArray[np.float64]: ...
    def simulate(
        self, x0: npt.ArrayLike, u_seq: npt.ArrayLike, dt: float, method: str = "rk4"
    ) -> npt.NDArray[np.float64]: ...

@final
class LinearBicycle:
    """Linear dynamic bicycle at speed v_x: x = [v_y, psi_dot], u = [delta]."""

    def __new__(cls, v_x: float, params: VehicleParams | None = None) -> LinearBicycle: ...
    @property
    def nx(self) -> int: ...
    @property
    def nu(self) -> int: ...
    @property
    def state_names(self) -> list[str]: ...
    @property
    def input_names(self) -> list[str]: ...
    @property
    def params(self) -> VehicleParams: ...
    def derivatives(self, x: npt.ArrayLike, u: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def jacobians(
        self, x: npt.ArrayLike, u: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    v_x: float
    def matrices(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def discretize(self, dt: float) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def step(
        self, x: npt.ArrayLike, u: npt.ArrayLike, dt: float, method: str = "exact"
    ) -> npt.NDArray[np.float64]: ...
    def simulate(
        self, x0: npt.ArrayLike, u_seq: npt.ArrayLike, dt: float, method: str = "exact"
    ) -> npt.NDArray[np.float64]: ...

@final
class LateralErrorModel:
    """Rajamani lateral-error model: x = [e_y, e_y_dot, e_psi, e_psi_dot], u = [delta, psi_dot_des]."""

    def __new__(cls, v_x: float, params: VehicleParams | None = None) -> LateralErrorModel: ...
    @property
    def nx(self) -> int: ...
    @property
    def nu(self) -> int: ...
    @property
    def state_names(self) -> list[str]: ...
    @property
    def input_names(self) -> list[str]: ...
    @property
    def params(self) -> VehicleParams: ...
    def derivatives(self, x: npt.ArrayLike, u: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def jacobians(
        self, x: npt.ArrayLike, u: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    v_x: float
    def matrices(
        self,
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def discretize(self, dt: float) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def step(
        self, x: npt.ArrayLike, u: npt.ArrayLike, dt: float, method: str = "exact"
    ) -> npt.NDArray[np.float64]: ...
    def simulate(
        self, x0: npt.ArrayLike, u_seq: npt.ArrayLike, dt: float, method: str = "exact"
    ) -> npt.NDArray[np.float64]: ...

@final
class Ackermann:
    """Ideal Ackermann geometry: wheelbase (m), track_width (m); angles rad, positive left."""

    def __new__(cls, wheelbase: float, track_width: float) -> Ackermann: ...
    @staticmethod
    def from_params(params: VehicleParams) -> Ackermann: ...
    @property
    def wheelbase(self) -> float: ...
    @property
    def track_width(self) -> float: ...
    def wheel_angles(self, delta: float) -> tuple[float, float]: ...
    def bicycle_angle(self, left: float, right: float) -> float: ...
    def turning_radius(self, delta: float) -> float: ...
    def curvature(self, delta: float) -> float: ...

def wrap_angle(a: float) -> float: ...

# ---- vehicle: end ------------------------------------------------------------

# (spacer: keep the sections apart so that parallel edits merge cleanly)

# ---- mpc: begin --------------------------------------------------------------

from typing import final

@final
class Command:
    """Command: steer (rad, left +), speed (m/s) or None, accel (m/s^2) or None."""

    @property
    def steer(self) -> float: ...
    @property
    def speed(self) -> float | None: ...
    @property
    def accel(self) -> float | None: ...

@final
class Diagnostics:
    """Per-step diagnostics; predicted arrays over the horizon (m, rad, rad)."""

    @property
    def status(self) -> str: ...
    @property
    def ok(self) -> bool: ...
    @property
    def iterations(self) -> int: ...
    @property
    def solve_time_s(self) -> float: ...
    @property
    def e_y(self) -> float: ...
    @property
    def e_psi(self) -> float: ...
    @property
    def predicted_e_y(self) -> npt.NDArray[np.float64]: ...
    @property
    def predicted_e_psi(self) -> npt.NDArray[np.float64]: ...
    @property
    def predicted_steer(self) -> npt.NDArray[np.float64]: ...

@final
class MpcConfig:
    """Lateral MPC configuration (see the class docstring for units)."""

    model: str
    steer_time_constant: float
    discretization: str
    ds: float
    v_min: float
    dt: float
    min_lookahead: float
    horizon: int
    formulation: str
    move_blocking: list[int]
    q_ey: float
    q_epsi: float
    q_ey_dot: float
    q_epsi_dot: float
    r_delta_ff: float
    r_ddelta: float
    steer_max: float | None
    steer_rate_max: float | None
    lane_half_width: float | None
    car_half_width: float | None
    slack_weight_l1: float
    slack_weight_l2: float
    delay_steps: int
    delay_s: float
    time_budget_s: float
    max_iter: int
    fast_path: bool
    v_ref: float
    v_min_model: float
    speed_kp: float
    speed_ki: float
    speed_accel_max: float
    speed_decel_max: float
    speed_jerk_max: float
    speed_lat_accel_max: float
    speed_v_max: float
    speed_v_min: float
    def __new__(
        cls,
        *,
        model: str = ...,
        steer_time_constant: float = 0.1,
        discretization: str = ...,
        ds: float = 0.15,
        v_min: float = 0.5,
        dt: float = 0.05,
        min_lookahead: float = 0.0,
        horizon: int = 20,
        formulation: str = ...,
        move_blocking: list[int] = ...,
        q_ey: float = 1.0,
        q_epsi: float = 0.5,
        q_ey_dot: float = 0.05,
        q_epsi_dot: float = 0.01,
        r_delta_ff: float = 0.1,
        r_ddelta: float = 1.0,
        steer_max: float | None = None,
        steer_rate_max: float | None = None,
        lane_half_width: float | None = None,
        car_half_width: float | None = None,
        slack_weight_l1: float = 10.0,
        slack_weight_l2: float = 200.0,
        delay_steps: int = 0,
        delay_s: float = 0.0,
        time_budget_s: float = 0.01,
        max_iter: int = 50,
        fast_path: bool = True,
        v_ref: float = 3.0,
        v_min_model: float = 0.5,
        speed_kp: float = 2.0,
        speed_ki: float = 0.5,
        speed_accel_max: float = 3.0,
        speed_decel_max: float = 5.0,
        speed_jerk_max: float = 30.0,
        speed_lat_accel_max: float = 4.0,
        speed_v_max: float = 8.0,
        speed_v_min: float = 0.0,
    ) -> MpcConfig: ...
    def validate(self, params: VehicleParams | None = None) -> None: ...

@final
class Mpc:
    """Lateral LTV-MPC lane keeper."""

    def __new__(
        cls, params: VehicleParams | None = None, config: MpcConfig | None = None
    ) -> Mpc: ...
    @property
    def name(self) -> str: ...
    @property
    def config(self) -> MpcConfig: ...
    @property
    def params(self) -> VehicleParams: ...
    def step(self, state: VehicleState, path: Path, dt: float) -> tuple[Command, Diagnostics]: ...
    def reset(self) -> None: ...
    @property
    def plan(self) -> npt.NDArray[np.float64]: ...
    def stage_profile(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    @property
    def initial_state(self) -> npt.NDArray[np.float64]: ...
    def last_qp(self) -> dict[str, npt.NDArray[np.float64]] | None: ...

@final
class PidConfig:
    """PID lane-keeper configuration."""

    kp: float
    ki: float
    kd: float
    k_heading: float
    derivative_filter_time: float
    anti_windup: str
    tracking_time: float
    curvature_feedforward: bool
    nominal_speed: float
    def __new__(
        cls,
        *,
        kp: float = 1.0,
        ki: float = 0.2,
        kd: float = 0.05,
        k_heading: float = 1.0,
        derivative_filter_time: float = 0.05,
        anti_windup: str = ...,
        tracking_time: float = 0.5,
        curvature_feedforward: bool = True,
        nominal_speed: float = 2.0,
    ) -> PidConfig: ...
    def validate(self, params: VehicleParams | None = None) -> None: ...

@final
class Pid:
    """PID lane keeper."""

    def __new__(
        cls, params: VehicleParams | None = None, config: PidConfig | None = None
    ) -> Pid: ...
    @property
    def name(self) -> str: ...
    @property
    def config(self) -> PidConfig: ...
    @property
    def integral(self) -> float: ...
    setpoint: float
    def step(self, state: VehicleState, path: Path, dt: float) -> tuple[Command, Diagnostics]: ...
    def reset(self) -> None: ...

@final
class StanleyConfig:
    """Stanley configuration."""

    k: float
    k_soft: float
    k_heading: float
    k_yaw: float
    k_steer: float
    def __new__(
        cls,
        *,
        k: float = 2.0,
        k_soft: float = 0.5,
        k_heading: float = 1.0,
        k_yaw: float = 0.02,
        k_steer: float = 0.1,
    ) -> StanleyConfig: ...
    def validate(self, params: VehicleParams | None = None) -> None: ...

@final
class Stanley:
    """Stanley lateral controller."""

    def __new__(
        cls, params: VehicleParams | None = None, config: StanleyConfig | None = None
    ) -> Stanley: ...
    @property
    def name(self) -> str: ...
    @property
    def config(self) -> StanleyConfig: ...
    @property
    def front_axle_error(self) -> float: ...
    def step(self, state: VehicleState, path: Path, dt: float) -> tuple[Command, Diagnostics]: ...
    def reset(self) -> None: ...

@final
class PurePursuitConfig:
    """Pure-pursuit configuration."""

    lookahead_gain: float
    lookahead_min: float
    lookahead_max: float
    def __new__(
        cls, *, lookahead_gain: float = 0.3, lookahead_min: float = 0.6, lookahead_max: float = 3.0
    ) -> PurePursuitConfig: ...
    def validate(self, params: VehicleParams | None = None) -> None: ...

@final
class PurePursuit:
    """Pure-pursuit lateral controller."""

    def __new__(
        cls, params: VehicleParams | None = None, config: PurePursuitConfig | None = None
    ) -> PurePursuit: ...
    @property
    def name(self) -> str: ...
    @property
    def config(self) -> PurePursuitConfig: ...
    @property
    def goal(self) -> tuple[float, float]: ...
    @property
    def lookahead(self) -> float: ...
    def step(self, state: VehicleState, path: Path, dt: float) -> tuple[Command, Diagnostics]: ...
    def reset(self) -> None: ...

@final
class LqrConfig:
    """Gain-scheduled LQR configuration."""

    q: list[list[float]]
    r: float
    dt: float
    speed_min: float
    speed_max: float
    speed_points: int
    feedforward: bool
    redesign_tolerance: float
    def __new__(
        cls,
        *,
        q: npt.ArrayLike | None = None,
        r: float = 1.0,
        dt: float = ...,
        speed_min: float = 0.5,
        speed_max: float = 8.0,
        speed_points: int = 16,
        feedforward: bool = True,
        redesign_tolerance: float = 0.05,
    ) -> LqrConfig: ...
    def validate(self, params: VehicleParams | None = None) -> None: ...

@final
class Lqr:
    """Gain-scheduled discrete LQR lane keeper."""

    def __new__(
        cls, params: VehicleParams | None = None, config: LqrConfig | None = None
    ) -> Lqr: ...
    @property
    def name(self) -> str: ...
    @property
    def config(self) -> LqrConfig: ...
    @property
    def gains(self) -> npt.NDArray[np.float64]: ...
    @property
    def design_dt(self) -> float: ...
    def step(self, state: VehicleState, path: Path, dt: float) -> tuple[Command, Diagnostics]: ...
    def reset(self) -> None: ...

# ---- mpc: end ----------------------------------------------------------------

# (spacer: keep the sections apart so that parallel edits merge cleanly)

# ---- lane: begin -------------------------------------------------------------


# ---- lane: end ---------------------------------------------------------------

# (spacer: keep the sections apart so that parallel edits merge cleanly)

# ---- camera: begin -----------------------------------------------------------


# ---- camera: end -------------------------------------------------------------

# (spacer: keep the sections apart so that parallel edits merge cleanly)

# ---- testbed: begin ----------------------------------------------------------


# ---- testbed: end ------------------------------------------------------------
