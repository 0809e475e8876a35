"""In-process simulation: the plant coupled to a controller object directly (no sockets).

For tests, the thesis study and batch runs. Every control period `1 / control_hz` the
simulator builds the controller's `VehicleState` from the plant (by default the perfect truth,
`vehicle_state_from_truth`; pass `observe=` for a sensor-based estimate), calls
`controller.step(state, setpoint(t))`, and holds `rotor_omega_cmd_rad_s` on the plant for the
period (zero-order hold, `physics_hz / control_hz` RK4 substeps). Same `Plant` and sensor code
as the `lpv-sitl` process.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Protocol

import numpy as np

from quadrotor import frames
from quadrotor.state import VehicleState
from sitl.plant import Plant, substeps_per_period
from sitl.truth import PlantTruth, vehicle_state_from_truth


class Setpoint(Protocol):
    """What the simulator logs of a setpoint (the controller's own setpoint type, e.g.
    `autopilot.control.interface.AttitudeAltitudeSetpoint`; the plant side never builds one)."""

    phi_rad: float
    theta_rad: float
    psi_rad: float
    altitude_m: float | None


class Controller(Protocol):
    """Anything with the attitude/altitude controller's two calls (structural: the plant does not
    import the autopilot). `step` returns an object with `rotor_omega_cmd_rad_s`, and optionally
    `prefilter_input_rad_s`, `rho`, `rho_outside_box`, `x_ref`."""

    def reset(self, state: VehicleState, setpoint: Any) -> None: ...

    def step(self, state: VehicleState, setpoint: Any) -> Any: ...


SetpointSource = Any  # a fixed setpoint, or a callable of the time since the start [s] returning one


@dataclass(frozen=True)
class SimulationLog:
    """One row per control period k (time t_k = k / control_hz): the truth at t_k, the
    controller's output computed from it, and the command held on [t_k, t_k+1).

    Attributes
    ----------
    time_s, time_us : (N,) control instants
    pos_ned_m, vel_ned_m_s, accel_ned_m_s2 : (N, 3)
    q_ned_frd : (N, 4);  euler_rad : (N, 3) ZYX (phi, theta, psi);  omega_frd_rad_s : (N, 3)
    rotor_omega_rad_s : (N, 4) rotor speeds;  rotor_omega_cmd_rad_s : (N, 4) commands as applied
        (saturated to [0, OMEGA_MAX])
    prefilter_input_rad_s : (N, 4);  rho : (N, n_rho);  rho_outside_box : (N,) bool;  x_ref : (N, n_ref)
    setpoint : (N, 4) phi, theta, psi [rad], altitude [m] (NaN when the setpoint gives a climb rate)
    final : the truth after the last period
    """

    time_s: np.ndarray
    time_us: np.ndarray
    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    accel_ned_m_s2: np.ndarray
    q_ned_frd: np.ndarray
    euler_rad: np.ndarray
    omega_frd_rad_s: np.ndarray
    rotor_omega_rad_s: np.ndarray
    rotor_omega_cmd_rad_s: np.ndarray
    prefilter_input_rad_s: np.ndarray
    rho: np.ndarray
    rho_outside_box: np.ndarray
    x_ref: np.ndarray
    setpoint: np.ndarray
    final: PlantTruth

    @property
    def altitude_m(self) -> np.ndarray:
        return -self.pos_ned_m[:, 2]

    def __len__(self) -> int:
        return len(self.time_s)


def _setpoint_fn(setpoints: SetpointSource) -> Callable[[float], Setpoint]:
    if callable(setpoints):
        return setpoints
    if all(hasattr(setpoints, a) for a in ("phi_rad", "theta_rad", "psi_rad", "altitude_m")):
        return lambda t: setpoints
    raise TypeError(f"setpoints must be a setpoint or a callable of time, got {type(setpoints)!r}")


def simulate(
    plant: Plant,
    controller: Controller,
    setpoints: SetpointSource,
    duration_s: float,
    control_hz: float = 250.0,
    *,
    observe: Callable[[PlantTruth], VehicleState] = vehicle_state_from_truth,
    reset_controller: bool = True,
) -> SimulationLog:
    """Fly `controller` on `plant` for `duration_s` from the plant's current state.

    Parameters
    ----------
    plant : the plant, advanced in place (not reset: call `plant.reset()` first for a fresh run)
    controller : anything with `reset(state, setpoint)` and `step(state, setpoint) -> ControlOutput`
    setpoints : a fixed setpoint or a function of the time since the start [s]
    duration_s : flight time; N = round(duration_s * control_hz) control periods
    control_hz : controller rate; `plant.physics_hz / control_hz` must be an integer
    observe : maps the truth to the controller's measurement (default: perfect full state)
    reset_controller : call `controller.reset` with the first state and setpoint

    Returns
    -------
    SimulationLog

    Raises
    ------
    ValueError : bad rates or duration, or a non-finite rotor command from the controller
    """
    if not (math.isfinite(duration_s) and duration_s >= 0):
        raise ValueError(f"duration_s must be >= 0, got {duration_s!r}")
    n_sub = substeps_per_period(plant.physics_hz, control_hz)
    n = int(round(duration_s * control_hz))
    setpoint_at = _setpoint_fn(setpoints)
    t_start = plant.time_s
    truths: list[PlantTruth] = []
    outputs = []
    commands = np.empty((n, 4))
    sps = np.empty((n, 4))
    for k in range(n):
        truth = plant.truth()
        state = observe(truth)
        sp = setpoint_at(k / control_hz)
        if k == 0 and reset_controller:
            controller.reset(state, sp)
        out = controller.step(state, sp)
        try:
            plant.set_command(np.asarray(out.rotor_omega_cmd_rad_s, dtype=float).reshape(4))
        except ValueError as exc:
            raise ValueError(f"controller output at t = {t_start + k / control_hz:.4f} s: {exc}") from None
        commands[k] = plant.command
        sps[k] = (sp.phi_rad, sp.theta_rad, sp.psi_rad, math.nan if sp.altitude_m is None else sp.altitude_m)
        truths.append(truth)
        outputs.append(out)
        plant.step(n_sub)

    def stack(attr, width):
        return np.array([getattr(t, attr) for t in truths]).reshape(n, width)

    def stack_out(attr, default_width):
        rows = [np.asarray(getattr(o, attr), dtype=float).ravel() for o in outputs]
        return np.array(rows) if rows else np.empty((0, default_width))

    q = stack("q_ned_frd", 4)
    return SimulationLog(
        time_s=np.array([t.time_us for t in truths], dtype=float).reshape(n) * 1e-6,
        time_us=np.array([t.time_us for t in truths], dtype=np.int64).reshape(n),
        pos_ned_m=stack("pos_ned_m", 3),
        vel_ned_m_s=stack("vel_ned_m_s", 3),
        accel_ned_m_s2=stack("accel_ned_m_s2", 3),
        q_ned_frd=q,
        euler_rad=np.array([frames.euler_zyx_from_quat(qq) for qq in q]).reshape(n, 3),
        omega_frd_rad_s=stack("omega_frd_rad_s", 3),
        rotor_omega_rad_s=stack("rotor_omega_rad_s", 4),
        rotor_omega_cmd_rad_s=commands,
        prefilter_input_rad_s=stack_out("prefilter_input_rad_s", 4),
        rho=stack_out("rho", 8),
        rho_outside_box=np.array([bool(o.rho_outside_box) for o in outputs], dtype=bool),
        x_ref=stack_out("x_ref", 12),
        setpoint=sps,
        final=plant.truth(),
    )
