"""Truth model: 6-DOF rigid body with quaternion attitude (Newton-Euler, thesis eq. 3.7).

State `x` (17 floats, a list):

    0..2   pos_ned_m        n, e, d
    3..5   vel_ned_m_s      vn, ve, vd
    6..9   q_ned_frd        qw, qx, qy, qz   (body FRD relative to NED, R = dcm_frd_to_ned(q))
    10..12 omega_frd_rad_s  p, q, r
    13..16 rotor_omega_rad_s  O1..O4

Input `u`: rotor speed commands [rad/s], already saturated to [0, OMEGA_MAX] by the plant.
Equations (docs/conventions.md §2, §3):

    T = b sum O_i^2,  tau = [b l (O4^2 - O2^2), b l (O1^2 - O3^2), d (O1^2 + O3^2 - O2^2 - O4^2)]
    h = [0, 0, J_TP Or],  Or = O2 + O4 - O1 - O3                  (rotor momentum, body +z)
    p_ned'   = v_ned
    v_ned'   = g e3 - (T / m) R e3 - (c / m) (v_ned - w_ned(t))   (e3 = NED down)
    q'       = 1/2 q ⊗ (0, omega)
    I omega' = tau - omega x (I omega + h)                          (gyroscopic term -omega x h)
    O_i'     = (u_i - O_i) / tau_motor                              (first-order motor lag)

Ground contact (resting on the ground, `d >= ground` and `vd >= 0` with the net vertical force
pushing down): the normal force cancels the downward acceleration, friction stops sliding and
rotation with time constant `ground_tau_s`. The plant projects the state back onto the ground
after each step (`project_ground`), an inelastic impact: no tunnelling and no bounce.
"""
from __future__ import annotations

import math

N_STATES = 17
ROTOR = slice(13, 17)


def rigid_body_f(t: float, x: list[float], u: list[float], p) -> list[float]:
    """Vector field x' = f(t, x, u, params) of the rigid-body truth model.

    Parameters
    ----------
    t : time [s] (used by the wind)
    x : state, layout in the module docstring
    u : four rotor speed commands [rad/s]
    p : `sitl.coefficients.PlantCoefficients`
    """
    (m_inv, g, b, bl, dk, jtp, ixx, iyy, izz, iixx, iiyy, iizz, itau, cd_m, ground, igt, wind) = p.hot
    d = x[2]
    vn, ve, vd = x[3], x[4], x[5]
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    wx, wy, wz = x[10], x[11], x[12]
    o1, o2, o3, o4 = x[13], x[14], x[15], x[16]
    s1, s2, s3, s4 = o1 * o1, o2 * o2, o3 * o3, o4 * o4
    thrust_m = b * (s1 + s2 + s3 + s4) * m_inv
    tx = bl * (s4 - s2)
    ty = bl * (s1 - s3)
    tz = dk * (s1 + s3 - s2 - s4)
    # angular momentum of body + rotors, body frame
    lx = ixx * wx
    ly = iyy * wy
    lz = izz * wz + jtp * (o2 + o4 - o1 - o3)
    dwx = (tx - (wy * lz - wz * ly)) * iixx
    dwy = (ty - (wz * lx - wx * lz)) * iiyy
    dwz = (tz - (wx * ly - wy * lx)) * iizz
    # thrust along -z body: -T R e3 (third column of R)
    an = -thrust_m * 2.0 * (qx * qz + qw * qy)
    ae = -thrust_m * 2.0 * (qy * qz - qw * qx)
    ad = g - thrust_m * (1.0 - 2.0 * (qx * qx + qy * qy))
    if cd_m:
        if wind is None:
            an -= cd_m * vn
            ae -= cd_m * ve
            ad -= cd_m * vd
        else:
            wn, we, wd = wind(t)
            an -= cd_m * (vn - wn)
            ae -= cd_m * (ve - we)
            ad -= cd_m * (vd - wd)
    if d >= ground and vd >= 0.0 and ad > 0.0:
        ad = 0.0
        an = -vn * igt
        ae = -ve * igt
        dwx = -wx * igt
        dwy = -wy * igt
        dwz = -wz * igt
    return [
        vn, ve, vd,
        an, ae, ad,
        -0.5 * (qx * wx + qy * wy + qz * wz),
        0.5 * (qw * wx + qy * wz - qz * wy),
        0.5 * (qw * wy - qx * wz + qz * wx),
        0.5 * (qw * wz + qx * wy - qy * wx),
        dwx, dwy, dwz,
        (u[0] - o1) * itau, (u[1] - o2) * itau, (u[2] - o3) * itau, (u[3] - o4) * itau,
    ]


def normalize_attitude(x: list[float]) -> None:
    """Renormalise the quaternion in place (after each integration step)."""
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    if not (n > 1e-9 and math.isfinite(n)):
        raise FloatingPointError(f"rigid-body quaternion degenerated: {x[6:10]!r}")
    if qw < 0.0:
        n = -n  # keep the hemisphere qw >= 0 (same attitude)
    x[6], x[7], x[8], x[9] = qw / n, qx / n, qy / n, qz / n


def from_kinematics(pos_ned_m, vel_ned_m_s, q_ned_frd, omega_frd_rad_s, rotor_omega_rad_s) -> list[float]:
    """Build the state list from kinematic quantities."""
    x = [float(v) for v in (*pos_ned_m, *vel_ned_m_s, *q_ned_frd, *omega_frd_rad_s, *rotor_omega_rad_s)]
    if len(x) != N_STATES:
        raise ValueError(f"rigid-body state needs {N_STATES} values, got {len(x)}")
    normalize_attitude(x)
    return x


def kinematics(x: list[float]):
    """(pos_ned_m, vel_ned_m_s, q_ned_frd, omega_frd_rad_s, rotor_omega_rad_s) as tuples."""
    return tuple(x[0:3]), tuple(x[3:6]), tuple(x[6:10]), tuple(x[10:13]), tuple(x[13:17])
