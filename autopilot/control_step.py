"""The control step inside the vehicle shell: the controller stepped on the state and setpoint of
the period, rotor commands normalised for HIL_ACTUATOR_CONTROLS, counters, the optional flight log.

No sockets and no clock: the shell passes vehicle time, the state, whether the vehicle is armed
and the setpoint in, and sends the rotor commands out.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable

import numpy as np

from autopilot.control.interface import AttitudeAltitudeSetpoint, ControlOutput
from quadrotor.state import VehicleState

_F8 = np.dtype(np.float64)  # native: `is` tells it from any other dtype in one comparison


def normalised_controls(omega_rad_s, omega_max_rad_s: float) -> list[float]:
    """clip(nan_to_num(omega, nan=0) / omega_max, 0, 1) in plain floats (NaN -> 0, ±inf -> 1 / 0)."""
    if type(omega_rad_s) is np.ndarray:
        values = omega_rad_s.tolist()
        plain = omega_rad_s.dtype is _F8  # Python floats already: no float() below
    else:
        values, plain = np.asarray(omega_rad_s, float).tolist(), False
    if len(values) == 4:  # the quadrotor's four, unrolled (the loop below, value for value)
        a, b, c, d = values
        if not plain:
            a, b, c, d = float(a), float(b), float(c), float(d)
        a = a / omega_max_rad_s if a == a else 0.0
        b = b / omega_max_rad_s if b == b else 0.0
        c = c / omega_max_rad_s if c == c else 0.0
        d = d / omega_max_rad_s if d == d else 0.0
        return [0.0 if a < 0.0 else 1.0 if a > 1.0 else a, 0.0 if b < 0.0 else 1.0 if b > 1.0 else b,
                0.0 if c < 0.0 else 1.0 if c > 1.0 else c, 0.0 if d < 0.0 else 1.0 if d > 1.0 else d]
    out = []
    for v in values:
        v = float(v)
        c = v / omega_max_rad_s if v == v else 0.0
        out.append(0.0 if c < 0.0 else 1.0 if c > 1.0 else c)
    return out


class ControlStep:
    """Runs the controller while armed: reset on the first armed step (the integrators start at
    zero), one `step` per period with the integral action held while the vehicle is on the ground
    (`landed`, the commander's landed state), rotor commands normalised to [0, 1] (zeros while
    disarmed), counters, optional flight log (one JSON line per armed step: the setpoint given to
    the controller and the state)."""

    def __init__(self, omega_max_rad_s: float, flight_log: Path | None = None) -> None:
        self.omega_max_rad_s = omega_max_rad_s
        self.controller: Any = None
        self.output: ControlOutput | None = None
        self.setpoint = AttitudeAltitudeSetpoint()
        self.controls = [0.0] * 4
        self.armed_steps = 0
        self.rho_outside_steps = 0
        self._was_flying = False
        self._log_file = open(flight_log, "w") if flight_log else None

    @property
    def rho_outside_fraction(self) -> float:
        return self.rho_outside_steps / self.armed_steps if self.armed_steps else 0.0

    def run(self, now_us: int, state: VehicleState | None, armed: bool,
            setpoint: Callable[[], AttitudeAltitudeSetpoint], mode_name: Any, landed: bool = False) -> None:
        """One period (class docstring). `mode_name` is the flight mode's name for the flight log,
        or the mode itself (an enum member: its `.name` is read only when a line is logged)."""
        if armed and state is not None and self.controller is not None:
            sp = setpoint()
            if not self._was_flying:
                self.controller.reset(state, sp)
                self.rho_outside_steps = self.armed_steps = 0
            self.setpoint = sp
            controller = self.controller
            controller.hold_integrators(landed)
            self.output = out = controller.step(state, sp)
            self.controls = normalised_controls(out.rotor_omega_cmd_rad_s, self.omega_max_rad_s)
            self.armed_steps += 1
            self.rho_outside_steps += bool(out.rho_outside_box)
            if self._log_file is not None:
                omega = np.nan_to_num(np.asarray(out.rotor_omega_cmd_rad_s, float), nan=0.0)
                self._log(now_us, mode_name, state, sp, omega)
            self._was_flying = True
        else:
            self.controls = [0.0] * 4
            self._was_flying = False

    def _log(self, now: int, mode: Any, s: VehicleState, sp: AttitudeAltitudeSetpoint, omega: np.ndarray) -> None:
        row = {"t_us": now, "mode": mode if isinstance(mode, str) else mode.name,
               "sp": [sp.phi_rad, sp.theta_rad, sp.psi_rad, sp.altitude_m, sp.climb_rate_m_s,
                      list(sp.body_rate_ff_rad_s) if sp.body_rate_ff_rad_s is not None else None],
               "q": [float(v) for v in s.q_ned_frd], "pos": [float(v) for v in s.pos_ned_m],
               "vel": [float(v) for v in s.vel_ned_m_s], "omega_cmd": [float(v) for v in omega]}
        self._log_file.write(json.dumps(row) + "\n")

    def close(self) -> None:
        if self._log_file is not None:
            self._log_file.close()
            self._log_file = None
