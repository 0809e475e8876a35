"""The horizontal position loop's period compiled with numba: (H1)-(H7) of
`autopilot.navigation.position_control` (docs/control_schemes.md, "Horizontal position loop") on
one float64 buffer, for `PositionController.update`.

The same arithmetic in the same order as `PositionController.update_readable` (the reference;
`tests/navigation/test_position_control.py` holds them equal on random input). Buffer layout:
inputs `I_*`, the target groups (a flag and two values each), the gains and limits, the state
(integrator, previous velocity, filtered derivative) and the outputs `O_*`. Compiled with an
explicit signature and cached on disk (`cache=True`).
"""
from __future__ import annotations

import math

from numba import njit

I_PN, I_PE, I_VN, I_VE, I_PSI, I_DT, I_UP = range(7)
T_HAS_POS, T_PN, T_PE, T_HAS_VEL, T_VN, T_VE, T_HAS_ACC, T_AN, T_AE = range(7, 16)
N_INPUT = 16
G_XY_P, G_VEL_P, G_VEL_I, G_VEL_D, G_VELD_LP, L_TILT, L_VEL_MAX, G_GRAVITY = range(16, 24)
S_I0, S_I1, S_HAS_PREV, S_PREV0, S_PREV1, S_DV0, S_DV1 = range(24, 31)
O_OK, O_PHI, O_THETA, O_AX, O_AY, O_HAS_VSP, O_VSX, O_VSY, O_SAT = range(31, 40)
B_LEN = 40


@njit(cache=True)
def _clip_norm(x, y, limit):
    n = math.hypot(x, y)
    if n <= limit:
        return x, y, False
    s = limit / n
    return x * s, y * s, True


@njit("void(f8[::1])", cache=True)
def horizontal_step(B):
    """One period (`PositionController.update_readable`); B[O_OK] = 0 for non-finite input (then
    nothing else changes)."""
    finite = True
    for i in range(7):
        finite = finite and math.isfinite(B[i])
    any_group = False
    for g in (T_HAS_POS, T_HAS_VEL, T_HAS_ACC):
        if B[g] != 0.0:
            any_group = True
            finite = finite and math.isfinite(B[g + 1]) and math.isfinite(B[g + 2])
    dt = B[I_DT]
    if not (finite and dt > 0 and any_group):
        B[O_OK] = 0.0
        return
    B[O_OK] = 1.0
    gravity, up = B[G_GRAVITY], B[I_UP]
    g_eff = max(gravity + up, 0.5 * gravity)
    a_max = g_eff * math.tan(B[L_TILT])
    vn, ve = B[I_VN], B[I_VE]
    if B[S_HAS_PREV] == 0.0:
        B[S_PREV0], B[S_PREV1], B[S_HAS_PREV] = vn, ve, 1.0
    alpha = 1.0 - math.exp(-2.0 * math.pi * B[G_VELD_LP] * dt)
    B[S_DV0] += alpha * ((vn - B[S_PREV0]) / dt - B[S_DV0])
    B[S_DV1] += alpha * ((ve - B[S_PREV1]) / dt - B[S_DV1])
    B[S_PREV0], B[S_PREV1] = vn, ve
    a0, a1 = (B[T_AN], B[T_AE]) if B[T_HAS_ACC] != 0.0 else (0.0, 0.0)
    has_vsp = True
    vx = vy = 0.0
    if B[T_HAS_POS] != 0.0:  # (H1)
        f0, f1 = (B[T_VN], B[T_VE]) if B[T_HAS_VEL] != 0.0 else (0.0, 0.0)
        vx = f0 + B[G_XY_P] * (B[T_PN] - B[I_PN])
        vy = f1 + B[G_XY_P] * (B[T_PE] - B[I_PE])
        vx, vy, _ = _clip_norm(vx, vy, B[L_VEL_MAX])
    elif B[T_HAS_VEL] != 0.0:
        vx, vy, _ = _clip_norm(B[T_VN], B[T_VE], B[L_VEL_MAX])
    else:
        has_vsp = False
    if not has_vsp:  # acceleration only: open loop
        ax, ay, sat = _clip_norm(a0, a1, a_max)
    else:
        ex, ey = vx - vn, vy - ve  # (H2)
        ux = a0 + B[G_VEL_P] * ex + B[S_I0] - B[G_VEL_D] * B[S_DV0]  # (H3)
        uy = a1 + B[G_VEL_P] * ey + B[S_I1] - B[G_VEL_D] * B[S_DV1]
        ax, ay, sat = _clip_norm(ux, uy, a_max)  # (H4)
        if not (sat and ex * ux + ey * uy > 0.0):  # (H5)
            i0 = B[S_I0] + B[G_VEL_I] * ex * dt
            i1 = B[S_I1] + B[G_VEL_I] * ey * dt
            B[S_I0], B[S_I1], _ = _clip_norm(i0, i1, a_max)
    psi = B[I_PSI]  # (H6)-(H7), `tilt_from_acceleration`
    c, s = math.cos(psi), math.sin(psi)
    a_f = c * ax + s * ay
    a_r = -s * ax + c * ay
    theta = math.atan2(-a_f, g_eff)
    phi = math.atan2(a_r * math.cos(theta), g_eff)
    B[O_PHI], B[O_THETA], B[O_AX], B[O_AY] = phi, theta, ax, ay
    B[O_HAS_VSP], B[O_VSX], B[O_VSY], B[O_SAT] = 1.0 if has_vsp else 0.0, vx, vy, 1.0 if sat else 0.0
