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
    """Vehicle parameters (SI units, rad); kwargs override the ``base`` preset's values (f1tenth by default, with a warning)."""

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
        base: str | None = None,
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
    def __getnewargs_ex__(self) -> tuple[tuple[()], dict[str, float]]: ...
    def __eq__(self, value: object, /) -> bool: ...

@final
class VehicleState:
    """Measured state: world x, y (m, the CoG for every controller), yaw (rad); v, v_y (m/s), yaw_rate (rad/s), steer (rad)."""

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

@final
class SteeringConfig:
    """Steering actuator limits: min, max (rad), rate_max (rad/s), time_constant (s), delay_steps."""

    min: float
    max: float
    rate_max: float
    time_constant: float
    delay_steps: int
    def __new__(
        cls,
        *,
        min: float = ...,  # -0.4189 (pyo3 renders negative defaults as ...)
        max: float = 0.4189,
        rate_max: float = 3.2,
        time_constant: float = 0.0,
        delay_steps: int = 0,
    ) -> SteeringConfig: ...
    @staticmethod
    def from_params(params: VehicleParams) -> SteeringConfig: ...
    def validate(self) -> None: ...
    def __eq__(self, value: object, /) -> bool: ...

@final
class SteeringActuator:
    """Steering actuator: delay, first-order lag, rate and angle limits (rad, s)."""

    def __new__(cls, config: SteeringConfig | None = None) -> SteeringActuator: ...
    def step(self, command: float, dt: float) -> float: ...
    @property
    def angle(self) -> float: ...
    @property
    def config(self) -> SteeringConfig: ...
    def reset(self, angle: float = 0.0) -> None: ...
    def rate_for_st(self, delta_now: float, command: float, dt: float) -> float: ...

@final
class SpeedLimits:
    """Longitudinal limits: v_min, v_max (m/s), accel_max, decel_max (m/s^2)."""

    v_min: float
    v_max: float
    accel_max: float
    decel_max: float
    def __new__(
        cls,
        *,
        v_min: float = ...,  # -5.0 (pyo3 renders negative defaults as ...)
        v_max: float = 20.0,
        accel_max: float = 9.51,
        decel_max: float = 9.51,
    ) -> SpeedLimits: ...
    @staticmethod
    def from_params(params: VehicleParams) -> SpeedLimits: ...
    def validate(self) -> None: ...
    def clamp_speed(self, v: float) -> float: ...
    def clamp_accel(self, a: float) -> float: ...
    def clamp_accel_at(self, v: float, a: float, dt: float) -> float: ...
    def __eq__(self, value: object, /) -> bool: ...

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
    speed_resolution: float
    curvature_resolution: float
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
        speed_resolution: float = 0.005,
        curvature_resolution: float = 0.01,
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

from typing import final  # noqa: E402

_Img = npt.NDArray[np.uint8]
_F64 = npt.NDArray[np.float64]

@final
class PipelineConfig:
    """Configuration of the lane pipeline (presets; every field a property)."""

    def __new__(cls, preset: str = "synthetic_f1tenth", **fields: Any) -> PipelineConfig: ...
    @staticmethod
    def synthetic_f1tenth(order: str = "bgr") -> PipelineConfig: ...
    @staticmethod
    def synthetic_full_size(order: str = "bgr") -> PipelineConfig: ...
    @staticmethod
    def monosim(order: str = "bgr") -> PipelineConfig: ...
    @staticmethod
    def udacity_advanced(order: str = "bgr") -> PipelineConfig: ...
    @staticmethod
    def udacity_p1(order: str = "bgr") -> PipelineConfig: ...
    def validate(self) -> None: ...
    def set_undistort(self, K: Any = None, dist: Any = None) -> None: ...
    @property
    def has_undistort(self) -> bool: ...
    @property
    def birds_eye_size(self) -> tuple[int, int]: ...
    @property
    def birds_eye_kind(self) -> str: ...
    @property
    def homography(self) -> _F64 | None: ...
    def set_birds_eye_points(
        self,
        src: npt.ArrayLike,
        dst: npt.ArrayLike,
        size: tuple[int, int],
        x_near: float,
        m_per_row: float,
        m_per_col: float,
        center_col: float | None = None,
    ) -> None: ...
    def set_birds_eye_mount(
        self,
        camera: Camera,
        mount: CameraMount,
        grid: tuple[float, float, float, float, float] | None = None,
    ) -> None: ...
    @property
    def birds_eye_mount(
        self,
    ) -> tuple[Camera, CameraMount, tuple[float, float, float, float, float]] | None: ...
    @property
    def input_width(self) -> int: ...
    @input_width.setter
    def input_width(self, value: int) -> None: ...
    @property
    def input_height(self) -> int: ...
    @input_height.setter
    def input_height(self, value: int) -> None: ...
    @property
    def order(self) -> str: ...
    @order.setter
    def order(self, value: str) -> None: ...
    @property
    def resize(self) -> tuple[int, int] | None: ...
    @resize.setter
    def resize(self, value: tuple[int, int] | None) -> None: ...
    @property
    def rotate_deg(self) -> float: ...
    @rotate_deg.setter
    def rotate_deg(self, value: float) -> None: ...
    @property
    def channel(self) -> str: ...
    @channel.setter
    def channel(self, value: str) -> None: ...
    @property
    def second_channel(self) -> tuple[str, int, str] | None: ...
    @second_channel.setter
    def second_channel(self, value: tuple[str, int, str] | None) -> None: ...
    @property
    def local_contrast(self) -> tuple[int, float, int] | None: ...
    @local_contrast.setter
    def local_contrast(self, value: tuple[int, float, int] | None) -> None: ...
    @property
    def blur_ksize(self) -> int: ...
    @blur_ksize.setter
    def blur_ksize(self, value: int) -> None: ...
    @property
    def blur_sigma(self) -> float: ...
    @blur_sigma.setter
    def blur_sigma(self, value: float) -> None: ...
    @property
    def threshold(self) -> int: ...
    @threshold.setter
    def threshold(self, value: int) -> None: ...
    @property
    def open_ksize(self) -> int: ...
    @open_ksize.setter
    def open_ksize(self, value: int) -> None: ...
    @property
    def n_windows(self) -> int: ...
    @n_windows.setter
    def n_windows(self, value: int) -> None: ...
    @property
    def margin_px(self) -> int: ...
    @margin_px.setter
    def margin_px(self, value: int) -> None: ...
    @property
    def min_pixels(self) -> int: ...
    @min_pixels.setter
    def min_pixels(self, value: int) -> None: ...
    @property
    def lane_width_px_prior(self) -> float: ...
    @lane_width_px_prior.setter
    def lane_width_px_prior(self, value: float) -> None: ...
    @property
    def min_separation_px(self) -> int: ...
    @min_separation_px.setter
    def min_separation_px(self, value: int) -> None: ...
    @property
    def histogram_fraction(self) -> float: ...
    @histogram_fraction.setter
    def histogram_fraction(self, value: float) -> None: ...
    @property
    def min_base_count(self) -> int: ...
    @min_base_count.setter
    def min_base_count(self, value: int) -> None: ...
    @property
    def roi_d0(self) -> float: ...
    @roi_d0.setter
    def roi_d0(self, value: float) -> None: ...
    @property
    def roi_t_preview(self) -> float: ...
    @roi_t_preview.setter
    def roi_t_preview(self, value: float) -> None: ...
    @property
    def roi_d_min(self) -> float: ...
    @roi_d_min.setter
    def roi_d_min(self, value: float) -> None: ...
    @property
    def roi_d_max(self) -> float: ...
    @roi_d_max.setter
    def roi_d_max(self, value: float) -> None: ...
    @property
    def poly_degree(self) -> int: ...
    @poly_degree.setter
    def poly_degree(self, value: int) -> None: ...
    @property
    def lane_model(self) -> str: ...
    @lane_model.setter
    def lane_model(self, value: str) -> None: ...
    @property
    def lane_width_nominal(self) -> float: ...
    @lane_width_nominal.setter
    def lane_width_nominal(self, value: float) -> None: ...
    @property
    def lane_width_min(self) -> float: ...
    @lane_width_min.setter
    def lane_width_min(self, value: float) -> None: ...
    @property
    def lane_width_max(self) -> float: ...
    @lane_width_max.setter
    def lane_width_max(self, value: float) -> None: ...
    @property
    def max_width_variation(self) -> float: ...
    @max_width_variation.setter
    def max_width_variation(self, value: float) -> None: ...
    @property
    def max_curvature(self) -> float: ...
    @max_curvature.setter
    def max_curvature(self, value: float) -> None: ...
    @property
    def smoothing(self) -> float: ...
    @smoothing.setter
    def smoothing(self, value: float) -> None: ...
    @property
    def search_margin_px(self) -> int: ...
    @search_margin_px.setter
    def search_margin_px(self, value: int) -> None: ...
    @property
    def min_line_pixels(self) -> int: ...
    @min_line_pixels.setter
    def min_line_pixels(self, value: int) -> None: ...
    @property
    def reference_x(self) -> float: ...
    @reference_x.setter
    def reference_x(self, value: float) -> None: ...
    @property
    def filter(self) -> dict[str, bool | int | float]:
        """The lane filter's parameters; assign a dict to change the fields it names."""
    @filter.setter
    def filter(self, value: dict[str, bool | int | float]) -> None: ...
    def to_dict(self) -> dict[str, Any]: ...

@final
class LaneEstimate:
    """The lane in the vehicle frame (x forward, y left; m, rad; left positive; origin under the rear axle)."""

    @property
    def status(self) -> str: ...
    @property
    def confidence(self) -> float: ...
    @property
    def offset(self) -> float: ...
    @property
    def heading(self) -> float: ...
    @property
    def curvature(self) -> float: ...
    @property
    def lane_width(self) -> float: ...
    @property
    def left(self) -> _F64 | None: ...
    @property
    def right(self) -> _F64 | None: ...
    @property
    def center(self) -> _F64 | None: ...
    @property
    def left_pixels(self) -> int: ...
    @property
    def right_pixels(self) -> int: ...
    @property
    def reference_x(self) -> float: ...
    @property
    def center_arc(self) -> dict[str, float] | None: ...
    def sample_center(
        self, s_max: float, ds: float, x0: float = 0.0, full: bool = False
    ) -> _F64: ...
    def to_dict(self) -> dict[str, Any]: ...

@final
class LanePipeline:
    """The per-frame lane detector; stage images of the last frame as numpy arrays."""

    def __new__(cls, config: PipelineConfig | None = None) -> LanePipeline: ...
    def process(self, frame: npt.ArrayLike, speed: float = 0.0) -> LaneEstimate: ...
    def reset(self) -> None: ...
    @property
    def last_frame_copied(self) -> bool: ...
    @property
    def config(self) -> PipelineConfig: ...
    @property
    def estimate(self) -> LaneEstimate: ...
    @property
    def input_size(self) -> tuple[int, int]: ...
    @property
    def birds_eye_size(self) -> tuple[int, int]: ...
    @property
    def birds_eye(self) -> _Img: ...
    @property
    def binary(self) -> _Img: ...
    @property
    def intensity(self) -> _Img: ...
    @property
    def valid_mask(self) -> _Img: ...
    @property
    def windows(self) -> npt.NDArray[np.int64]: ...
    @property
    def window_sides(self) -> list[str]: ...
    @property
    def histogram(self) -> npt.NDArray[np.uint32]: ...
    @property
    def line_pixels(self) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]: ...
    @property
    def method(self) -> str: ...
    @property
    def roi_top_row(self) -> int: ...
    @property
    def last_speed(self) -> float: ...
    def pixel_to_vehicle(self, points: npt.ArrayLike) -> _F64: ...
    def vehicle_to_pixel(self, points: npt.ArrayLike) -> _F64: ...
    def binarize(self, birds_eye: npt.ArrayLike) -> _Img: ...
    def draw_overlay(self, order: str = "bgr") -> _Img: ...

def resize(img: npt.ArrayLike, dsize: tuple[int, int]) -> _Img: ...
def rotate(img: npt.ArrayLike, angle_deg: float) -> _Img: ...
def undistort(img: npt.ArrayLike, K: npt.ArrayLike, dist: npt.ArrayLike) -> _Img: ...
def warp_perspective(img: npt.ArrayLike, H: npt.ArrayLike, dsize: tuple[int, int]) -> _Img: ...
def get_perspective_transform(src: npt.ArrayLike, dst: npt.ArrayLike) -> _F64: ...
def to_hsv(img: npt.ArrayLike, order: str = "bgr") -> _Img: ...
def to_hls(img: npt.ArrayLike, order: str = "bgr") -> _Img: ...
def to_gray(img: npt.ArrayLike, order: str = "bgr") -> _Img: ...
def color_channel(img: npt.ArrayLike, channel: str, order: str = "bgr") -> _Img: ...
def gaussian_blur(img: npt.ArrayLike, ksize: int | tuple[int, int], sigma: float = 0.0) -> _Img: ...
def threshold(img: npt.ArrayLike, thresh: float, maxval: float = 255.0) -> _Img: ...
def erode(img: npt.ArrayLike, ksize: int | tuple[int, int]) -> _Img: ...
def dilate(img: npt.ArrayLike, ksize: int | tuple[int, int]) -> _Img: ...
def morph_open(img: npt.ArrayLike, ksize: int | tuple[int, int]) -> _Img: ...
def morph_close(img: npt.ArrayLike, ksize: int | tuple[int, int]) -> _Img: ...
def histogram(binary: npt.ArrayLike, row_from: int = 0) -> npt.NDArray[np.uint32]: ...
def sliding_windows(
    binary: npt.ArrayLike,
    row_top: int = 0,
    n_windows: int = 9,
    margin: int = 50,
    min_pixels: int = 30,
    lane_width_px_prior: float = 0.0,
    min_separation: int = 50,
    histogram_fraction: float = 0.5,
    min_base_count: int = 5,
    predict: bool = False,
) -> dict[str, Any]: ...
def fit_poly(x: npt.ArrayLike, y: npt.ArrayLike, degree: int = 2) -> _F64: ...
def draw_overlay(pipeline: LanePipeline, order: str = "bgr") -> _Img: ...
def birds_eye_from_straight_road(
    frame: npt.ArrayLike,
    lane_width: float,
    camera_height: float | None = None,
    camera: Camera | None = None,
    *,
    order: str = "bgr",
    assumed_hfov_deg: float = 60.0,
    camera_ahead: float = 0.0,
) -> PipelineConfig: ...

# ---- lane: end ---------------------------------------------------------------

# (spacer: keep the sections apart so that parallel edits merge cleanly)

# ---- camera: begin -----------------------------------------------------------

import os
from collections.abc import Sequence

from typing_extensions import final

MONOSIM_START_POSE: tuple[float, float, float]

@final
class Camera:
    """Pinhole camera with OpenCV plumb_bob distortion (px; optical frame z forward, x right, y down)."""

    def __new__(
        cls,
        K: npt.ArrayLike,
        dist: npt.ArrayLike | None = None,
        width: int = 640,
        height: int = 480,
    ) -> Camera: ...
    @staticmethod
    def pinhole(width: int, height: int, fx: float, fy: float, cx: float, cy: float) -> Camera: ...
    @staticmethod
    def from_camera_info(text: str) -> Camera: ...
    @staticmethod
    def load(path: str | os.PathLike[str]) -> Camera: ...
    def to_camera_info(self, name: str = "camera") -> str: ...
    def save(self, path: str | os.PathLike[str], name: str = "camera") -> None: ...
    @property
    def K(self) -> npt.NDArray[np.float64]: ...
    @property
    def dist(self) -> npt.NDArray[np.float64]: ...
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def fx(self) -> float: ...
    @property
    def fy(self) -> float: ...
    @property
    def cx(self) -> float: ...
    @property
    def cy(self) -> float: ...
    @property
    def skew(self) -> float: ...
    def project(self, points_cam: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def unproject(self, pixels: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def undistort_points(self, pixels: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def distort_points(self, pixels: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def scaled(self, width: int, height: int) -> Camera: ...
    def validate(self) -> None: ...
    def __getnewargs__(self) -> tuple[npt.NDArray[np.float64], list[float], int, int]: ...

@final
class CameraMount:
    """Camera position (m, vehicle frame) and angles (rad: pitch down, yaw left, roll right side down)."""

    def __new__(
        cls,
        x: float = 0.25,
        y: float = 0.0,
        height: float = 0.15,
        roll: float = 0.0,
        pitch: float = 0.2617993877991494,
        yaw: float = 0.0,
    ) -> CameraMount: ...
    x: float
    y: float
    height: float
    roll: float
    pitch: float
    yaw: float
    def validate(self) -> None: ...
    def camera_to_vehicle(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def ground_to_pixel(self, camera: Camera, points: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def pixel_to_ground(self, camera: Camera, pixels: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def ground_homography(self, camera: Camera) -> npt.NDArray[np.float64]: ...
    def __getnewargs_ex__(self) -> tuple[tuple[()], dict[str, float]]: ...

@final
class SynthConfig:
    """Synthetic camera and road configuration (m, rad, grey levels)."""

    def __new__(
        cls,
        *,
        camera: Camera | None = None,
        mount: CameraMount | None = None,
        sky: tuple[int, int, int] = ...,
        brightness: float = 1.0,
        sensor_noise_std: float = 0.0,
        seed: int = 0,
        road: str = "straight",
        radius: float = 20.0,
        road_start: float = ...,
        road_end: float = 100.0,
        path: npt.ArrayLike | None = None,
        lane_width: float = 0.8,
        marking_width: float = 0.05,
        edge_color: str = "white",
        edge_dashed: tuple[float, float] | None = None,
        center_color: str | None = None,
        center_dashed: tuple[float, float] | None = None,
        asphalt_gray: int = 80,
        noise_amplitude: int = 12,
    ) -> SynthConfig: ...
    @staticmethod
    def f1tenth_default() -> SynthConfig: ...
    @staticmethod
    def full_size_default() -> SynthConfig: ...
    @staticmethod
    def monosim() -> SynthConfig: ...
    camera: Camera
    mount: CameraMount
    sky: tuple[int, int, int]
    brightness: float
    sensor_noise_std: float
    seed: int
    road: str
    radius: float
    road_start: float
    road_end: float
    @property
    def path(self) -> npt.NDArray[np.float64] | None: ...
    @path.setter
    def path(self, value: npt.ArrayLike | None) -> None: ...
    lane_width: float
    marking_width: float
    edge_color: str
    edge_dashed: tuple[float, float] | None
    center_color: str | None
    center_dashed: tuple[float, float] | None
    asphalt_gray: int
    noise_amplitude: int
    def validate(self) -> None: ...

@final
class SynthCamera:
    """Renders a flat road seen from a world pose (x, y m; yaw rad)."""

    def __new__(cls, config: SynthConfig | None = None) -> SynthCamera: ...
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def config(self) -> SynthConfig: ...
    frame_index: int
    def set_brightness(self, brightness: float) -> None: ...
    def set_sensor_noise_std(self, std: float) -> None: ...
    def render(self, x: float, y: float, yaw: float, order: str = "bgr") -> npt.NDArray[np.uint8]: ...
    def lane_truth(self, x: float, y: float, yaw: float) -> dict[str, float]: ...
    def ground_point(self, u: int, v: int) -> tuple[float, float] | None: ...
    @property
    def center_line(self) -> npt.NDArray[np.float64]: ...
    @property
    def left_line(self) -> npt.NDArray[np.float64]: ...
    @property
    def right_line(self) -> npt.NDArray[np.float64]: ...

@final
class Calibration:
    """Result of calibrate / calibrate_corners (px; poses in the unit of square)."""

    @property
    def camera(self) -> Camera: ...
    @property
    def rms_px(self) -> float: ...
    @property
    def view_rms_px(self) -> npt.NDArray[np.float64]: ...
    @property
    def rejected(self) -> list[int]: ...
    @property
    def found(self) -> list[bool]: ...
    @property
    def corners(self) -> list[npt.NDArray[np.float64] | None]: ...
    @property
    def poses(self) -> list[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]] | None]: ...
    @property
    def iterations(self) -> int: ...
    @property
    def converged(self) -> bool: ...
    def to_camera_info(self, name: str = "camera") -> str: ...

def find_chessboard_corners(
    img: npt.NDArray[np.uint8],
    pattern: tuple[int, int] = ...,
    order: str = "bgr",
    subpix_window: int = 5,
    max_iter: int = 30,
    eps: float = 0.001,
) -> npt.NDArray[np.float64] | None: ...
def board_points(pattern: tuple[int, int] = ..., square: float = 1.0) -> npt.NDArray[np.float64]: ...
def calibrate(
    images: Sequence[npt.NDArray[np.uint8]],
    pattern: tuple[int, int] = ...,
    square: float = 1.0,
    order: str = "bgr",
    *,
    fix_k3: bool = False,
    fix_tangential: bool = False,
    fix_aspect: bool = False,
    max_iter: int = 100,
    tol: float = 1e-12,
    outlier_rms_factor: float = 3.0,
    min_views: int = 3,
) -> Calibration: ...
def calibrate_corners(
    corners: Sequence[npt.ArrayLike],
    image_size: tuple[int, int],
    pattern: tuple[int, int] = ...,
    square: float = 1.0,
    *,
    fix_k3: bool = False,
    fix_tangential: bool = False,
    fix_aspect: bool = False,
    max_iter: int = 100,
    tol: float = 1e-12,
    outlier_rms_factor: float = 3.0,
    min_views: int = 3,
) -> Calibration: ...
def mount_from_ground_board(
    camera: Camera, image_points: npt.ArrayLike, board_on_ground: npt.ArrayLike
) -> tuple[CameraMount, float]: ...
def ground_homography_from_board(
    camera: Camera, image_points: npt.ArrayLike, board_on_ground: npt.ArrayLike
) -> tuple[CameraMount, npt.NDArray[np.float64], float]: ...
def read_camera_info(text: str) -> dict[str, Any]: ...

# ---- camera: end -------------------------------------------------------------

# (spacer: keep the sections apart so that parallel edits merge cleanly)

# ---- testbed: begin ----------------------------------------------------------

import os
from collections.abc import Callable, Iterable, Sequence
from typing import final

@final
class Scenario:
    """A closed-loop scenario (road, speed profile, duration, initial state); world m, rad."""

    @staticmethod
    def builtin(name: str, scale: str = "tenth") -> Scenario: ...
    @staticmethod
    def load(path: str | os.PathLike[str]) -> Scenario: ...
    @staticmethod
    def from_toml(text: str) -> Scenario: ...
    @staticmethod
    def from_json(text: str) -> Scenario: ...
    @property
    def name(self) -> str: ...
    @property
    def description(self) -> str: ...
    @property
    def scale(self) -> str: ...
    @property
    def closed(self) -> bool: ...
    @property
    def length(self) -> float: ...
    @property
    def speed(self) -> float: ...
    @property
    def lane_width(self) -> float: ...
    @property
    def duration_s(self) -> float: ...
    @property
    def initial(self) -> dict[str, float | None]: ...
    @property
    def centerline(self) -> npt.NDArray[np.float64]: ...
    def speed_at(self, s: float) -> float: ...
    def reference(self, ds: float | None = None) -> dict[str, npt.NDArray[np.float64]]: ...
    def validate(self) -> None: ...
    def __reduce__(self) -> tuple[Callable[[str], Scenario], tuple[str]]: ...
    def __eq__(self, other: object, /) -> bool: ...
    def to_toml(self) -> str: ...

@final
class SimConfig:
    """Closed-loop settings (testbed::sim::SimConfig with the perception knobs flattened in)."""

    perception: str
    control_rate_hz: float
    plant_rate_hz: float
    seed: int
    speed: float | None
    duration_s: float | None
    speed_kp: float
    accel_limit: float
    speed_source: str
    end_margin_lane_widths: float
    steer_time_constant_s: float
    steer_delay_s: float
    latency_s: float
    noise_e_y_std_m: float
    noise_e_psi_std_rad: float
    camera_rate_hz: float
    drop_probability: float
    sensor_noise_std: float
    reference_range_m: tuple[float, float] | None
    reference_points: int
    faults: list[str]
    safe_stop: bool
    safe_stop_timeout_s: float
    safe_stop_predicted_timeout_s: float
    odometry_noise: tuple[float, float]
    renderer: str
    camera: Camera | None
    mount: CameraMount | None
    pipeline: PipelineConfig | None
    vehicle: VehicleParams | None
    def __new__(
        cls,
        *,
        perception: str = "camera",
        control_rate_hz: float = 30.0,
        plant_rate_hz: float = 180.0,
        seed: int = 0,
        speed: float | None = None,
        duration_s: float | None = None,
        speed_kp: float = 2.0,
        accel_limit: float = 3.0,
        speed_source: str = "scenario",
        end_margin_lane_widths: float = 6.0,
        steer_time_constant_s: float = 0.08,
        steer_delay_s: float = 0.02,
        latency_s: float = 0.0,
        noise_e_y_std_m: float = 0.0,
        noise_e_psi_std_rad: float = 0.0,
        camera_rate_hz: float = 30.0,
        drop_probability: float = 0.0,
        sensor_noise_std: float = 2.0,
        reference_range_m: tuple[float, float] | None = None,
        reference_points: int = 48,
        faults: list[str] = ...,
        safe_stop: bool = True,
        safe_stop_timeout_s: float = 0.25,
        safe_stop_predicted_timeout_s: float = 0.75,
        odometry_noise: tuple[float, float] = ...,
        renderer: str = "reference",
        camera: Camera | None = None,
        mount: CameraMount | None = None,
        pipeline: PipelineConfig | None = None,
        vehicle: VehicleParams | None = None,
    ) -> SimConfig: ...
    def validate(self) -> None: ...
    def copy(self) -> SimConfig: ...
    def __copy__(self) -> SimConfig: ...
    def __eq__(self, other: object, /) -> bool: ...
    def __getnewargs_ex__(self) -> tuple[tuple[()], dict[str, Any]]: ...

def scenarios() -> list[str]: ...
def controllers() -> list[str]: ...
def knob_names(controller: str) -> tuple[str, str]: ...
def tuned_knobs(controller: str, scale: str = "tenth") -> tuple[float, float]: ...
def recovery_bound(
    scenario: Scenario | str, rms_yaw_accel: float, duration_s: float | None = None
) -> float | None: ...
@final
class Controller:
    """A controller as the testbed builds it for a run (from :func:`controller`)."""

    @property
    def name(self) -> str: ...
    @property
    def knobs(self) -> tuple[float, float]: ...
    def step(self, state: VehicleState, path: Path, dt: float) -> tuple[Command, Diagnostics]: ...
    def reset(self) -> None: ...

def controller(
    controller: str,
    scenario: Scenario | str,
    config: SimConfig | None = None,
    knobs: Sequence[float] | None = None,
) -> Controller: ...
def run(
    scenario: Scenario | str,
    controller: str = "mpc",
    config: SimConfig | None = None,
    knobs: Sequence[float] | None = None,
) -> dict[str, Any]: ...
def compare(
    scenario: Scenario | str,
    controllers: str | Sequence[str] | None = None,
    config: SimConfig | None = None,
) -> dict[str, Any]: ...
def sweep(
    scenario: Scenario | str,
    speeds: Sequence[float] | npt.NDArray[np.float64],
    controllers: str | Sequence[str] | None = None,
    config: SimConfig | None = None,
    progress: Callable[[int, int], object] | None = None,
) -> dict[str, Any]: ...
def seed_experiment(
    out_dir: str | os.PathLike[str],
    scenarios: Sequence[str] | None = None,
    scale: str = "tenth",
    config: SimConfig | None = None,
    write_series: bool = True,
) -> dict[str, Any]: ...

def generate_road(
    seed: int,
    scale: str = "tenth",
    kind: str | None = None,
    speed: str | None = None,
    appearance: str = "plain",
) -> Scenario: ...
def bench_road(
    seed: int,
    controller: str,
    scale: str = "tenth",
    config: SimConfig | None = None,
    kind: str | None = None,
    speed: str | None = None,
    appearance: str = "plain",
) -> dict[str, Any]: ...
def bench_roads_summary(runs: Iterable[dict[str, Any]]) -> dict[str, Any]: ...
def bench_roads(
    count: int,
    seed: int = 0,
    scale: str = "tenth",
    controllers: str | Sequence[str] | None = None,
    config: SimConfig | None = None,
    kind: str | None = None,
    speed: str | None = None,
    appearance: str = "plain",
) -> dict[str, Any]: ...
def road_options() -> dict[str, list[str]]: ...

# ---- testbed: end ------------------------------------------------------------
