"""The thesis' Euler-angle model (thesis eq. 3.23, corrected, docs/conventions.md §3), in NED.

For reproducing the thesis' own simulation setting. Like the thesis' design model it identifies
the body rates with the Euler-angle rates (p, q, r ≈ phi', theta', psi'), uses the standard ZYX
rotation instead of the garbled 3.5 of the thesis text, and the FRD torque signs of docs/conventions.md §2.

State `x` (16 floats, a list):

    0..2   pos_ned_m           n, e, d
    3..5   vel_ned_m_s         vn, ve, vd
    6..8   euler_rad           phi, theta, psi
    9..11  euler_rate_rad_s    phi', theta', psi'
    12..15 rotor_omega_rad_s   O1..O4

Equations (z-up altitude h = -d; thesis 3.23a-c with the corrections of docs/conventions.md §3):

    vn' = -(cos phi sin theta cos psi + sin phi sin psi) T / m - (c/m)(vn - wn)
    ve' = -(cos phi sin theta sin psi - sin phi cos psi) T / m - (c/m)(ve - we)
    vd' =  g - cos phi cos theta T / m                   - (c/m)(vd - wd)   (h'' = -g + cc T/m)
    phi''   = ((Iyy - Izz) theta' psi' - J_TP Or theta' + tx) / Ixx   (3.23d corrected)
    theta'' = ((Izz - Ixx) phi' psi'   + J_TP Or phi'   + ty) / Iyy   (3.23e corrected)
    psi''   = ((Ixx - Iyy) phi' theta'                  + tz) / Izz   (3.23f)
    O_i'    = (u_i - O_i) / tau_motor

Ground contact as in `sitl.rigid_body`.
"""
from __future__ import annotations

import math

from quadrotor import frames

N_STATES = 16
ROTOR = slice(12, 16)


def thesis_f(t: float, x: list[float], u: list[float], p) -> list[float]:
    """Vector field x' = f(t, x, u, params) of the corrected thesis model (see module docstring)."""
    (m_inv, g, b, bl, dk, jtp, ixx, iyy, izz, iixx, iiyy, iizz, itau, cd_m, ground, igt, wind) = p.hot
    d = x[2]
    vn, ve, vd = x[3], x[4], x[5]
    phi, theta, psi = x[6], x[7], x[8]
    dphi, dtheta, dpsi = x[9], x[10], x[11]
    o1, o2, o3, o4 = x[12], x[13], x[14], x[15]
    s1, s2, s3, s4 = o1 * o1, o2 * o2, o3 * o3, o4 * o4
    thrust_m = b * (s1 + s2 + s3 + s4) * m_inv
    o_r = o2 + o4 - o1 - o3
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    ddphi = ((iyy - izz) * dtheta * dpsi - jtp * o_r * dtheta + bl * (s4 - s2)) * iixx
    ddtheta = ((izz - ixx) * dphi * dpsi + jtp * o_r * dphi + bl * (s1 - s3)) * iiyy
    ddpsi = ((ixx - iyy) * dphi * dtheta + dk * (s1 + s3 - s2 - s4)) * iizz
    an = -(cf * st * cp + sf * sp) * thrust_m
    ae = -(cf * st * sp - sf * cp) * thrust_m
    ad = g - cf * ct * thrust_m
    if cd_m:
        wn, we, wd = (0.0, 0.0, 0.0) if wind is None else wind(t)
        an -= cd_m * (vn - wn)
        ae -= cd_m * (ve - we)
        ad -= cd_m * (vd - wd)
    if d >= ground and vd >= 0.0 and ad > 0.0:
        ad = 0.0
        an = -vn * igt
        ae = -ve * igt
        ddphi = -dphi * igt
        ddtheta = -dtheta * igt
        ddpsi = -dpsi * igt
    return [
        vn, ve, vd,
        an, ae, ad,
        dphi, dtheta, dpsi,
        ddphi, ddtheta, ddpsi,
        (u[0] - o1) * itau, (u[1] - o2) * itau, (u[2] - o3) * itau, (u[3] - o4) * itau,
    ]


def normalize_attitude(x: list[float]) -> None:
    """Wrap roll and yaw to [-pi, pi) in place (pitch is left alone: the model is singular at ±pi/2)."""
    if not all(math.isfinite(v) for v in x[6:12]):
        raise FloatingPointError(f"thesis-model attitude degenerated: {x[6:12]!r}")
    x[6] = frames.wrap_pi(x[6])
    x[8] = frames.wrap_pi(x[8])


def from_kinematics(pos_ned_m, vel_ned_m_s, q_ned_frd, omega_frd_rad_s, rotor_omega_rad_s) -> list[float]:
    """State from kinematic quantities (body rates converted to Euler rates)."""
    phi, theta, psi = frames.euler_zyx_from_quat(frames.quat_normalize(q_ned_frd))
    rates = frames.euler_rates_from_body_rates(phi, theta, *(float(w) for w in omega_frd_rad_s))
    x = [float(v) for v in (*pos_ned_m, *vel_ned_m_s, phi, theta, psi, *rates, *rotor_omega_rad_s)]
    if len(x) != N_STATES:
        raise ValueError(f"thesis-model state needs {N_STATES} values, got {len(x)}")
    return x


def kinematics(x: list[float]):
    """(pos_ned_m, vel_ned_m_s, q_ned_frd, omega_frd_rad_s, rotor_omega_rad_s) as tuples.

    The body rates are the ones consistent with the Euler-angle trajectory,
    omega = T(phi, theta)^-1 [phi', theta', psi'].
    """
    phi, theta, psi = x[6], x[7], x[8]
    q = frames.quat_from_euler_zyx(phi, theta, psi)
    w = frames.body_rates_from_euler_rates(phi, theta, x[9], x[10], x[11])
    return (
        tuple(x[0:3]),
        tuple(x[3:6]),
        tuple(float(v) for v in q),
        tuple(float(v) for v in w),
        tuple(x[12:16]),
    )
