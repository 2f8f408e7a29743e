"""lanempc.vehicle: vehicle parameters and presets, bicycle models, Ackermann
geometry and reference paths.

Units are SI (m, s, kg, N), angles in radians. World frame: x, y in metres,
yaw counter-clockwise from +x. Vehicle frame (ISO): x forward, y left;
lateral offsets, yaw, steering and curvature are positive to the left.

- :class:`VehicleParams` (presets ``f1tenth()``, ``ford_escort()``,
  ``bmw_320i()``, ``vw_vanagon()``; keyword arguments for every field);
- :class:`VehicleState`: the measured state a controller gets;
- :class:`Path` (waypoint spline, ``Path.straight``, ``Path.circle``) with
  ``project(x, y, yaw)`` -> :class:`FrenetPose` and ``sample(s)`` ->
  :class:`PathPoint`;
- models with ``derivatives(x, u)``, ``jacobians(x, u)``, ``step(x, u, dt)``
  and ``simulate(x0, u_seq, dt)``: :class:`SingleTrack`,
  :class:`KinematicBicycle`, :class:`KinematicBicycleCog` (CommonRoad ST / KS
  / KS-CoG, RK4 by default), :class:`LinearBicycle`,
  :class:`LateralErrorModel` (exact zero-order-hold by default);
- actuator models: :class:`SteeringActuator` (pure delay, first-order lag,
  rate and angle limits; configured by :class:`SteeringConfig`) and
  :class:`SpeedLimits` (speed and acceleration clamps);
- :class:`Ackermann` geometry and :func:`wrap_angle`.
"""

from lanempc._lanempc import (
    Ackermann,
    FrenetPose,
    KinematicBicycle,
    KinematicBicycleCog,
    LateralErrorModel,
    LinearBicycle,
    Path,
    PathPoint,
    SingleTrack,
    SpeedLimits,
    SteeringActuator,
    SteeringConfig,
    VehicleParams,
    VehicleState,
    wrap_angle,
)

__all__: list[str] = [
    "Ackermann",
    "FrenetPose",
    "KinematicBicycle",
    "KinematicBicycleCog",
    "LateralErrorModel",
    "LinearBicycle",
    "Path",
    "PathPoint",
    "SingleTrack",
    "SpeedLimits",
    "SteeringActuator",
    "SteeringConfig",
    "VehicleParams",
    "VehicleState",
    "wrap_angle",
]
