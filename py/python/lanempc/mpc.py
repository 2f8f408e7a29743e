"""lanempc.mpc: the lateral LTV-MPC and the PID, Stanley, pure-pursuit and
LQR baselines.

Every controller is built as ``Controller(params=None, config=None)`` from
:class:`lanempc.vehicle.VehicleParams` (None: the f1tenth car) and its config
class (keyword arguments with defaults, readable ``repr``), and has
``step(state, path, dt) -> (Command, Diagnostics)``, ``reset()`` and
``name``. ``state`` is a :class:`lanempc.vehicle.VehicleState`, ``path`` a
:class:`lanempc.vehicle.Path`, ``dt`` the control period in seconds.

:class:`Command`: ``steer`` (rad, positive left), ``speed`` (m/s) and
``accel`` (m/s^2) or None. :class:`Diagnostics`: ``status`` (a string; a
failed or over-budget MPC solve is a status, ``"fallback_failed"`` /
``"fallback_budget"``, not an exception), ``iterations``, ``solve_time_s``,
``e_y`` (m, left of the path positive), ``e_psi`` (rad) and the predicted
trajectories ``predicted_e_y``, ``predicted_e_psi``, ``predicted_steer`` as
numpy arrays. The GIL is released during each step.
"""

from lanempc._lanempc import (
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

__all__: list[str] = [
    "Command",
    "Diagnostics",
    "Lqr",
    "LqrConfig",
    "Mpc",
    "MpcConfig",
    "Pid",
    "PidConfig",
    "PurePursuit",
    "PurePursuitConfig",
    "Stanley",
    "StanleyConfig",
]
