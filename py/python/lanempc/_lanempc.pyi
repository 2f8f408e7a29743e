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


# ---- vehicle: end ------------------------------------------------------------

# (spacer: keep the sections apart so that parallel edits merge cleanly)

# ---- mpc: begin --------------------------------------------------------------


# ---- mpc: end ----------------------------------------------------------------

# (spacer: keep the sections apart so that parallel edits merge cleanly)

# ---- lane: begin -------------------------------------------------------------


# ---- lane: end ---------------------------------------------------------------

# (spacer: keep the sections apart so that parallel edits merge cleanly)

# ---- camera: begin -----------------------------------------------------------


# ---- camera: end -------------------------------------------------------------

# (spacer: keep the sections apart so that parallel edits merge cleanly)

# ---- testbed: begin ----------------------------------------------------------

import os
from collections.abc import Callable, Sequence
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
    ) -> SimConfig: ...
    def validate(self) -> None: ...
    def copy(self) -> SimConfig: ...
    def __copy__(self) -> SimConfig: ...
    def __eq__(self, other: object, /) -> bool: ...

def scenarios() -> list[str]: ...
def controllers() -> list[str]: ...
def knob_names(controller: str) -> tuple[str, str]: ...
def tuned_knobs(controller: str) -> tuple[float, float]: ...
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

# ---- testbed: end ------------------------------------------------------------
