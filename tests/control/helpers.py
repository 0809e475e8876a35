"""Shared test fixtures for the control cores: the certified design, state builders, a small RK4."""
from __future__ import annotations


import numpy as np

from quadrotor.state import VehicleState
from autopilot.lpv.box import SchedulingBox
from autopilot.lpv.model import design_vector_field
from autopilot.lpv.polytope import Polytope
from quadrotor import frames
from quadrotor.airframe import BRESCIANI, VehicleParams


def default_design():
    """The certified default LMI design (autopilot.lpv.design: box flight, z and psi integrators, the
    motor as prefilter; shipped, loads and re-verifies in ~1 s)."""
    from autopilot.lpv.design import load_or_synthesize

    return load_or_synthesize(BRESCIANI)


def wide_polytope() -> Polytope:
    return Polytope(SchedulingBox.wide())


def vehicle_state(x: np.ndarray, time_us: int = 0) -> VehicleState:
    """A VehicleState whose design state is x (z up, Euler rates -> body rates)."""
    zd, z, phd, ph, thd, th, psd, ps = (float(v) for v in x)
    q = frames.quat_from_euler_zyx(ph, th, ps)
    pqr = frames.body_rates_from_euler_rates(ph, th, phd, thd, psd)
    return VehicleState(
        time_us=int(time_us),
        q_ned_frd=q,
        omega_frd_rad_s=pqr,
        pos_ned_m=np.array([0.0, 0.0, -z]),
        vel_ned_m_s=np.array([0.0, 0.0, -zd]),
    )


def rk4(f, x: np.ndarray, h: float) -> np.ndarray:
    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    return x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)


def fly_design_model(controller, x0: np.ndarray, duration_s: float, setpoint, substeps: int = 4,
                     vehicle: VehicleParams = BRESCIANI):
    """Close the loop on the nonlinear design model (3.23c–f corrected), rotor commands held."""
    dt = controller.dt_s
    x = np.array(x0, dtype=float)
    controller.reset(vehicle_state(x, 0), setpoint)
    n = int(round(duration_s / dt))
    xs, refs, cmds = np.zeros((n, 8)), np.zeros((n, 12)), np.zeros((n, 4))
    for k in range(n):
        out = controller.step(vehicle_state(x, int(round(k * dt * 1e6))), setpoint)
        xs[k], refs[k], cmds[k] = x, out.x_ref, out.rotor_omega_cmd_rad_s
        u = out.rotor_omega_cmd_rad_s.copy()
        for _ in range(substeps):
            x = rk4(lambda s: design_vector_field(s, u, vehicle), x, dt / substeps)
    return xs, refs, cmds


def thesis_design():
    """The thesis' design (box thesis, no integrators, 100 rad/s prefilter; shipped)."""
    from autopilot.lpv.design import load_or_synthesize
    from autopilot.lpv.options import DesignOptions

    return load_or_synthesize(BRESCIANI, "thesis", options=DesignOptions.thesis())
