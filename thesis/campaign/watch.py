"""Ending an in-process flight that has failed: divergence of the plant, or the run's wall-time budget.

`FlightWatch` is the `thesis.run.Watch` hook: called with the plant's truth every control period,
it raises `RunDiverged` when

- any of position, velocity, attitude or body rate is not finite (the integration blew up);
- the vehicle is below `ground_clearance_m` above home (it fell: the thesis scenarios fly at 8-12 m);
- it is upside down: the body z axis points above the horizon, i.e. the tilt exceeds 90°, with
  cos(tilt) = R_33 = 1 - 2 (q_x² + q_y²) for q = (w, x, y, z) rotating FRD into NED;

and `RunTimedOut` once the wall clock passes the budget (the clock is injected, so tests drive it).
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable

from sitl.truth import PlantTruth

GROUND_CLEARANCE_M = 0.5


class RunDiverged(RuntimeError):
    """The flight left the envelope a controller can recover from (the reason says how)."""


class RunTimedOut(TimeoutError):
    """The run used up its wall-time budget."""


class FlightWatch:
    """Divergence and wall-time checks on the truth (see the module docstring).

    Parameters
    ----------
    budget_s : wall time the flight may take [s] (math.inf: no limit)
    ground_clearance_m : lowest altitude above home that is still flying [m]
    clock : monotonic wall clock [s]
    """

    def __init__(self, budget_s: float = math.inf, ground_clearance_m: float = GROUND_CLEARANCE_M,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if not budget_s > 0:
            raise ValueError(f"budget_s must be > 0, got {budget_s!r}")
        self.budget_s = float(budget_s)
        self.ground_clearance_m = float(ground_clearance_m)
        self.clock = clock
        self.deadline = clock() + self.budget_s
        self.last_time_s = 0.0

    def __call__(self, truth: PlantTruth) -> None:
        t = truth.time_us * 1e-6
        self.last_time_s = t
        values = (*truth.pos_ned_m, *truth.vel_ned_m_s, *truth.q_ned_frd, *truth.omega_frd_rad_s)
        if not all(math.isfinite(v) for v in values):
            raise RunDiverged(f"non-finite state at t = {t:.3f} s")
        altitude_m = -float(truth.pos_ned_m[2])
        if altitude_m < self.ground_clearance_m:
            raise RunDiverged(f"hit the ground at t = {t:.3f} s (altitude {altitude_m:.2f} m)")
        _, qx, qy, _ = (float(v) for v in truth.q_ned_frd)
        if 1.0 - 2.0 * (qx * qx + qy * qy) < 0.0:
            raise RunDiverged(f"upside down (tilt > 90°) at t = {t:.3f} s")
        if self.clock() > self.deadline:
            raise RunTimedOut(f"wall-time budget of {self.budget_s:g} s used up at flight time t = {t:.3f} s")
