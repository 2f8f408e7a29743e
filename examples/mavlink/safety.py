"""Fail-safe logic of the car bridge (``drive.py``): pure functions and a state machine.

Times are seconds (``time.monotonic()``), lengths metres, angles radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

IDLE = "idle"  # not commanding (start, or released and waiting for good conditions)
ACTIVE = "active"  # commanding from the controller
NEUTRAL = "neutral"  # fail safe: neutral command for --neutral-s
RELEASED = "released"  # fail safe done: overrides released, nothing sent


@dataclass
class LaneGeometry:
    """What a lane estimate claims, at the rear axle (m, rad, 1/m; left
    positive): ``offset`` is the car's lateral offset from the lane centre (e_y),
    ``heading`` the car's heading relative to the lane (e_psi), ``curvature`` the
    lane's."""

    width: float
    offset: float
    heading: float
    curvature: float


@dataclass
class LaneGeometryLimits:
    """What a real lane can look like for this pipeline: the lane-width range
    (m) and the largest curvature (1/m) it was configured for, the largest heading
    (rad) and offset (in lane widths) a car that is still in its lane has, and the
    largest fraction of the bird's-eye view the threshold may keep (painted lines
    are thin; a frame of texture noise lights up a large part of it)."""

    width_min: float
    width_max: float
    max_curvature: float
    max_heading: float = 0.6
    max_offset_widths: float = 0.75
    max_fill: float = 0.12


def lane_geometry_problem(g: LaneGeometry, lim: LaneGeometryLimits, fill: float) -> str:
    """"" when the estimate ``g`` is geometrically plausible, else the reason.

    A plausibility test, not a detector: it rejects what no painted lane gives (a
    noise frame, sun glare, a lane narrower or wider than configured, a bend
    tighter than configured, a car pointing out of its lane) so that the fail
    safe takes over instead of the controller steering after it.
    """
    vals = (g.width, g.offset, g.heading, g.curvature, fill)
    if not all(math.isfinite(v) for v in vals):
        return "non-finite estimate"
    if not (lim.width_min <= g.width <= lim.width_max):
        return f"lane width {g.width:.3f} m outside [{lim.width_min:g}, {lim.width_max:g}]"
    if abs(g.curvature) > lim.max_curvature:
        return f"curvature {g.curvature:.3f} 1/m beyond {lim.max_curvature:g}"
    if abs(g.heading) > lim.max_heading:
        return f"heading {g.heading:.3f} rad beyond {lim.max_heading:g}"
    if abs(g.offset) > lim.max_offset_widths * g.width:
        return f"offset {g.offset:.3f} m beyond {lim.max_offset_widths:g} lane widths"
    if fill > lim.max_fill:
        return f"threshold keeps {100 * fill:.0f} % of the view (> {100 * lim.max_fill:.0f} %)"
    return ""


@dataclass
class LaneContinuity:
    """Frame-to-frame consistency of lane estimates (a lane does not jump).

    Between two frames ``dt`` s apart, a car at speed ``v`` (m/s) with heading
    error ``h`` (rad) moves its offset by about ``v dt h`` and its heading by the
    yaw-rate difference; a painted lane keeps its width. Estimates that change
    by more than the tolerances (``offset_tol_widths`` lane widths,
    ``heading_tol`` rad, ``width_tol`` relative) beyond that motion are
    inconsistent: a stream of noise frames jumps at almost every frame. Each
    estimate is compared with the previous frame's, so a real lane is
    consistent again one frame after a genuine jump.
    """

    offset_tol_widths: float = 0.1
    heading_tol: float = 0.12
    width_tol: float = 0.1
    prev: Optional[LaneGeometry] = None

    def reset(self) -> None:
        self.prev = None

    def check(self, g: Optional[LaneGeometry], dt: float, speed: float, yaw_rate: float) -> str:
        """Compare ``g`` (None: no estimate this frame) with the previous frame's
        estimate and remember it; "" when consistent (or nothing to compare)."""
        prev, self.prev = self.prev, g
        if g is None or prev is None:
            return ""
        move = speed * dt
        d_off = g.offset - (prev.offset + move * prev.heading)
        # offset = e_y and heading = e_psi of the car (left positive):
        # de_y/dt = v sin(e_psi), de_psi/dt = yaw rate - v kappa.
        d_head = g.heading - (prev.heading + yaw_rate * dt - move * prev.curvature)
        if abs(d_off) > self.offset_tol_widths * prev.width + 0.2 * abs(move):
            return f"offset jumped by {d_off:+.3f} m"
        if abs(d_head) > self.heading_tol:
            return f"heading jumped by {d_head:+.3f} rad"
        if abs(g.width - prev.width) > self.width_tol * prev.width:
            return f"lane width jumped from {prev.width:.3f} to {g.width:.3f} m"
        return ""


class Failsafe:
    """The fail-safe state machine (pure logic, times in s).

    idle --(no fault, lanes seen for ``recover_frames`` frames)--> active
    active --(any fault)--> neutral --(after ``neutral_s``)--> released
    released --(as idle, and no fault for ``recover_s``; unless ``no_recover``)--> active

    Anti-flapping: after a fail safe, commanding resumes only once every fault has
    been clear for ``recover_s`` (a link that corrupts or stalls now and then does
    not produce drive/neutral/release cycles), and after ``max_faults`` fail safes
    within ``fault_window_s`` it stays released (reason ``too_many_faults``).
    """

    def __init__(
        self,
        neutral_s: float,
        recover_frames: int,
        no_recover: bool,
        recover_s: float = 1.0,
        max_faults: int = 3,
        fault_window_s: float = 60.0,
    ) -> None:
        self.state = IDLE
        self.reason = ""
        self.t_neutral = 0.0
        self.neutral_s = neutral_s
        self.recover_frames = recover_frames
        self.no_recover = no_recover
        self.recover_s = recover_s
        self.max_faults = max_faults
        self.fault_window_s = fault_window_s
        self.good_frames = 0
        self.released_once = False
        self.t_fault = -float("inf")  # last time any fault was present
        self.fault_times: list[float] = []  # when each fail safe began
        self.latched = False

    def update(self, now: float, trigger: str, lanes_seen: Optional[bool]) -> str:
        """Advance. ``trigger``: non-empty reason when a fail-safe condition holds;
        ``lanes_seen``: True/False on a new frame, None without one. Returns the
        transition taken ("" if none): "engage", "failsafe", "release"."""
        if trigger:
            self.good_frames = 0
            self.t_fault = now
        if self.state == ACTIVE and trigger:
            self.state, self.reason, self.t_neutral = NEUTRAL, trigger, now
            self.fault_times = [t for t in self.fault_times if now - t < self.fault_window_s]
            self.fault_times.append(now)
            if len(self.fault_times) >= self.max_faults:
                self.latched = True
            return "failsafe"
        if self.state == NEUTRAL:
            if now - self.t_neutral >= self.neutral_s:
                self.state, self.good_frames, self.released_once = RELEASED, 0, True
                if self.latched:
                    self.reason = "too_many_faults"
                return "release"
            return ""
        if self.state in (IDLE, RELEASED):
            if lanes_seen is not None:
                self.good_frames = self.good_frames + 1 if (lanes_seen and not trigger) else 0
            if trigger or (self.state == RELEASED and (self.no_recover or self.latched)):
                return ""
            if self.released_once and now - self.t_fault < self.recover_s:
                return ""
            if self.good_frames >= self.recover_frames:
                self.state, self.reason = ACTIVE, ""
                return "engage"
        return ""

    def force(self, now: float, reason: str) -> None:
        """Enter the neutral phase now (exit, signal, exception) if commanding."""
        if self.state == ACTIVE:
            self.state, self.reason, self.t_neutral = NEUTRAL, reason, now
