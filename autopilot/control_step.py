"""The control-step core inside the vehicle shell: the flight mode's guidance and the offboard
setpoint into one controller setpoint, the controller step, rotor commands, the flight log.

No sockets and no clock: the shell (`autopilot.vehicle`) passes vehicle time, the state and the
commander's guidance in, and sends the rotor commands out (HIL_ACTUATOR_CONTROLS).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from autopilot.commander.commander import Guidance, GuidanceKind
from autopilot.control.interface import AttitudeAltitudeSetpoint, ControlOutput
from quadrotor.state import VehicleState
from autopilot.mavlink import telemetry
from autopilot.mavlink.setpoints import OffboardSetpoint
from quadrotor.vehicle import VehicleParams

STATS_WINDOW_US = 1_000_000

ControllerFactory = Callable[[int, Any, VehicleParams, Any, float], Any]


def default_controller_factory(scheme: int, design: Any, vehicle: VehicleParams, limits: Any, loop_hz: float):
    from autopilot.control.factory import make_controller

    return make_controller(scheme, design, vehicle, limits, loop_hz)


def reference_limits_from_params(p: Mapping[str, float]):
    from autopilot.control.limits import ReferenceLimits

    return ReferenceLimits().replace(max_tilt_rad=math.radians(p["LPV_TILT_MAX"]),
                                     max_climb_rate_m_s=max(p["MPC_Z_VEL_MAX_UP"], p["MPC_Z_VEL_MAX_DN"]))


def compose_setpoint(g: Guidance, offboard: OffboardSetpoint, now_us: int,
                     offboard_timeout_us: int) -> AttitudeAltitudeSetpoint:
    """The controller setpoint for the mode's guidance. In offboard, an altitude target counts
    while it is fresh (within COM_OF_LOSS_T), otherwise the thrust field's climb command does."""
    if g.kind is GuidanceKind.OFFBOARD:
        o = offboard
        fresh_alt = (o.altitude_m is not None and o.altitude_time_us is not None
                     and now_us - o.altitude_time_us <= offboard_timeout_us)
        psi = g.psi_rad if o.psi_rad is None else o.psi_rad
        if fresh_alt:  # extrapolated along its feed-forward rate (vz with z, else 0) since it arrived
            rate = o.altitude_rate_ff_m_s
            alt = o.altitude_m + rate * (now_us - o.altitude_time_us) * 1e-6
            return AttitudeAltitudeSetpoint(o.phi_rad, o.theta_rad, psi, alt, rate, o.body_rate_ff_rad_s)
        return AttitudeAltitudeSetpoint(o.phi_rad, o.theta_rad, psi, None, o.climb_rate_m_s, o.body_rate_ff_rad_s)
    if g.kind is GuidanceKind.LAND:
        return AttitudeAltitudeSetpoint(0.0, 0.0, g.psi_rad, None, g.climb_rate_m_s)
    return AttitudeAltitudeSetpoint(0.0, 0.0, g.psi_rad, g.altitude_m, 0.0)


@dataclass
class LoopMeter:
    """Loop timing in vehicle time (rate, jitter) and compute time (wall)."""

    period_us: float
    steps: int = 0
    last_step_us: int | None = None
    window_start_us: int = 0
    window_steps: int = 0
    rate_hz: float = 0.0
    jitter_max_us: float = 0.0
    compute_sum_us: float = 0.0
    compute_max_us: float = 0.0
    compute_n: int = 0

    def record(self, t_us: int, compute_us: float) -> None:
        if self.last_step_us is not None:
            self.jitter_max_us = max(self.jitter_max_us, abs((t_us - self.last_step_us) - self.period_us))
        else:
            self.window_start_us = t_us
        self.last_step_us = t_us
        self.steps += 1
        self.window_steps += 1
        if t_us - self.window_start_us >= STATS_WINDOW_US:
            self.rate_hz = (self.window_steps - 1) * 1e6 / (t_us - self.window_start_us) if self.window_steps > 1 else 0.0
            self.window_start_us, self.window_steps = t_us, 1
        self.compute_sum_us += compute_us
        self.compute_n += 1
        self.compute_max_us = max(self.compute_max_us, compute_us)

    def stats(self, overruns: int) -> telemetry.LoopStats:
        mean = self.compute_sum_us / self.compute_n if self.compute_n else 0.0
        load = int(1000 * mean / self.period_us) if self.period_us > 0 else 0
        return telemetry.LoopStats(self.steps, self.rate_hz, self.jitter_max_us, overruns, mean,
                                   self.compute_max_us, load)


def _normalised_controls(omega_rad_s, omega_max_rad_s: float) -> np.ndarray:
    """clip(nan_to_num(omega, nan=0) / omega_max, 0, 1) in plain floats (NaN -> 0, ±inf -> 1 / 0)."""
    out = []
    for v in np.asarray(omega_rad_s, float).tolist():
        c = v / omega_max_rad_s if v == v else 0.0
        out.append(0.0 if c < 0.0 else 1.0 if c > 1.0 else c)
    return np.array(out)


class ControlStep:
    """Runs the controller while armed: reset on the first armed step, one `step` per period,
    rotor commands normalised to [0, 1] (zeros while disarmed), counters, optional flight log
    (one JSON line per armed step: the setpoint given to the controller and the state)."""

    def __init__(self, omega_max_rad_s: float, flight_log: Path | None = None) -> None:
        self.omega_max_rad_s = omega_max_rad_s
        self.controller: Any = None
        self.output: ControlOutput | None = None
        self.setpoint = AttitudeAltitudeSetpoint()
        self.controls = np.zeros(4)
        self.armed_steps = 0
        self.rho_outside_steps = 0
        self._was_flying = False
        self._log_file = open(flight_log, "w") if flight_log else None

    def run(self, now_us: int, state: VehicleState | None, armed: bool,
            setpoint: Callable[[], AttitudeAltitudeSetpoint], mode_name: str) -> None:
        if armed and state is not None and self.controller is not None:
            sp = setpoint()
            if not self._was_flying:
                self.controller.reset(state, sp)
                self.rho_outside_steps = self.armed_steps = 0
            self.setpoint = sp
            out = self.controller.step(state, sp)
            self.output = out
            self.controls = _normalised_controls(out.rotor_omega_cmd_rad_s, self.omega_max_rad_s)
            self.armed_steps += 1
            self.rho_outside_steps += bool(out.rho_outside_box)
            if self._log_file is not None:
                omega = np.nan_to_num(np.asarray(out.rotor_omega_cmd_rad_s, float), nan=0.0)
                self._log(now_us, mode_name, state, sp, omega)
            self._was_flying = True
        else:
            self.controls = np.zeros(4)
            self._was_flying = False

    def _log(self, now: int, mode: str, s: VehicleState, sp: AttitudeAltitudeSetpoint, omega: np.ndarray) -> None:
        if self._log_file is None:
            return
        row = {"t_us": now, "mode": mode,
               "sp": [sp.phi_rad, sp.theta_rad, sp.psi_rad, sp.altitude_m, sp.climb_rate_m_s,
                      list(sp.body_rate_ff_rad_s) if sp.body_rate_ff_rad_s is not None else None],
               "q": [float(v) for v in s.q_ned_frd], "pos": [float(v) for v in s.pos_ned_m],
               "vel": [float(v) for v in s.vel_ned_m_s], "omega_cmd": [float(v) for v in omega]}
        self._log_file.write(json.dumps(row) + "\n")

    def close(self) -> None:
        if self._log_file is not None:
            self._log_file.close()
            self._log_file = None
