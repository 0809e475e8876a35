"""The plant's physics step and truth read-out compiled with numba (the hot path of `sitl.plant.Plant`).

The same arithmetic as the readable reference, operation for operation and in the same order, so
the results are equal to the last bit (no fast-math, no reassociation; numba's float `%` follows
Python's):

- `rigid_steps` / `thesis_steps`: `n` physics steps of `Plant.step` — rotor speed = command when the
  motors have no lag, one RK4 step (`sitl.integrator.rk4_step`) of `sitl.rigid_body.rigid_body_f` /
  `sitl.thesis_model.thesis_f`, the attitude normalisation of the model, rotor speeds clipped to
  [0, OMEGA_MAX], the ground projection;
- `rigid_truth` / `thesis_truth`: the values of `Plant.truth()` (kinematics, the acceleration of
  the current command, the specific force R^T (a - g e3)) in one flat array, `TRUTH_LAYOUT`.

Coefficients come as one float64 array in the order of `PlantCoefficients.hot` (without the wind,
which is passed as its steady part and its gust components `(axis, amplitude, omega, phase)`).
`tests/sitl/test_fast_physics.py` holds these kernels equal to the Python reference on random
states, commands, coefficients and winds. Compiled on first use and cached on disk (`cache=True`);
`warm_up()` compiles or loads them at start-up.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from sitl.coefficients import PlantCoefficients

# Plant.truth() as one array: (slice name, start, stop)
TRUTH_LAYOUT = (("pos_ned_m", 0, 3), ("vel_ned_m_s", 3, 6), ("accel_ned_m_s2", 6, 9), ("q_ned_frd", 9, 13),
                ("omega_frd_rad_s", 13, 16), ("specific_force_frd_m_s2", 16, 19), ("rotor_omega_rad_s", 19, 23))
N_TRUTH = 23
STEP_OK = -1  # what the step kernels return when every step succeeded (else: the failing step's index)


def coefficient_arrays(coefficients: PlantCoefficients) -> tuple[np.ndarray, bool, np.ndarray, np.ndarray]:
    """(c, windy, steady_ned_m_s, gusts) for the kernels: `c` is `coefficients.hot[0:16]`, `windy` is
    whether the reference calls the wind (`hot[16]` is not None), `gusts` the (K, 4) components."""
    hot = coefficients.hot
    c = np.array(hot[:16], dtype=np.float64)
    wind = coefficients.environment.wind
    windy = hot[16] is not None
    steady = np.array(wind.steady_ned_m_s, dtype=np.float64)
    gusts = np.array(wind.components, dtype=np.float64).reshape(-1, 4)
    return c, windy, steady, gusts


@njit(cache=True)
def _wind(t, steady, gusts):
    """`sitl.environment.Wind.velocity_ned_m_s(t)`: steady + sum of a sin(omega t + phase) per axis."""
    w0, w1, w2 = steady[0], steady[1], steady[2]
    for k in range(gusts.shape[0]):
        axis = int(gusts[k, 0])
        v = gusts[k, 1] * math.sin(gusts[k, 2] * t + gusts[k, 3])
        if axis == 0:
            w0 += v
        elif axis == 1:
            w1 += v
        else:
            w2 += v
    return w0, w1, w2


@njit(cache=True)
def _rigid_f(t, x, u, c, windy, steady, gusts, out):
    """out ← rigid_body_f(t, x, u, params) (sitl/rigid_body.py)."""
    m_inv, g, b, bl, dk, jtp = c[0], c[1], c[2], c[3], c[4], c[5]
    ixx, iyy, izz, iixx, iiyy, iizz = c[6], c[7], c[8], c[9], c[10], c[11]
    itau, cd_m, ground, igt = c[12], c[13], c[14], c[15]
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
    lx = ixx * wx
    ly = iyy * wy
    lz = izz * wz + jtp * (o2 + o4 - o1 - o3)
    dwx = (tx - (wy * lz - wz * ly)) * iixx
    dwy = (ty - (wz * lx - wx * lz)) * iiyy
    dwz = (tz - (wx * ly - wy * lx)) * iizz
    an = -thrust_m * 2.0 * (qx * qz + qw * qy)
    ae = -thrust_m * 2.0 * (qy * qz - qw * qx)
    ad = g - thrust_m * (1.0 - 2.0 * (qx * qx + qy * qy))
    if cd_m != 0.0:
        if not windy:
            an -= cd_m * vn
            ae -= cd_m * ve
            ad -= cd_m * vd
        else:
            wn, we, wd = _wind(t, steady, gusts)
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
    out[0], out[1], out[2] = vn, ve, vd
    out[3], out[4], out[5] = an, ae, ad
    out[6] = -0.5 * (qx * wx + qy * wy + qz * wz)
    out[7] = 0.5 * (qw * wx + qy * wz - qz * wy)
    out[8] = 0.5 * (qw * wy - qx * wz + qz * wx)
    out[9] = 0.5 * (qw * wz + qx * wy - qy * wx)
    out[10], out[11], out[12] = dwx, dwy, dwz
    out[13] = (u[0] - o1) * itau
    out[14] = (u[1] - o2) * itau
    out[15] = (u[2] - o3) * itau
    out[16] = (u[3] - o4) * itau


@njit(cache=True)
def _thesis_f(t, x, u, c, windy, steady, gusts, out):
    """out ← thesis_f(t, x, u, params) (sitl/thesis_model.py)."""
    m_inv, g, b, bl, dk, jtp = c[0], c[1], c[2], c[3], c[4], c[5]
    ixx, iyy, izz, iixx, iiyy, iizz = c[6], c[7], c[8], c[9], c[10], c[11]
    itau, cd_m, ground, igt = c[12], c[13], c[14], c[15]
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
    if cd_m != 0.0:
        wn, we, wd = 0.0, 0.0, 0.0
        if windy:
            wn, we, wd = _wind(t, steady, gusts)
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
    out[0], out[1], out[2] = vn, ve, vd
    out[3], out[4], out[5] = an, ae, ad
    out[6], out[7], out[8] = dphi, dtheta, dpsi
    out[9], out[10], out[11] = ddphi, ddtheta, ddpsi
    out[12] = (u[0] - o1) * itau
    out[13] = (u[1] - o2) * itau
    out[14] = (u[2] - o3) * itau
    out[15] = (u[3] - o4) * itau


@njit(cache=True)
def _wrap_pi(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def _steps(rigid, x, u, c, windy, steady, gusts, steps0, dt, n, lag, omax, ground, impact):
    """In place x ← `n` steps of `Plant.step`; STEP_OK, or the index of the step whose attitude
    degenerated (x is then the state before that step). `impact[0]` accumulates the downward speed
    the ground contact removed (the impact the accelerometer feels)."""
    m = x.shape[0]
    r0 = m - 4
    k1, k2, k3, k4 = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    xt, xn = np.empty(m), np.empty(m)
    h2 = 0.5 * dt
    h6 = dt / 6.0
    for k in range(n):
        if not lag:
            for i in range(4):
                x[r0 + i] = u[i]
        t = (steps0 + k) * dt
        if rigid:
            _rigid_f(t, x, u, c, windy, steady, gusts, k1)
        else:
            _thesis_f(t, x, u, c, windy, steady, gusts, k1)
        for i in range(m):
            xt[i] = x[i] + h2 * k1[i]
        if rigid:
            _rigid_f(t + h2, xt, u, c, windy, steady, gusts, k2)
        else:
            _thesis_f(t + h2, xt, u, c, windy, steady, gusts, k2)
        for i in range(m):
            xt[i] = x[i] + h2 * k2[i]
        if rigid:
            _rigid_f(t + h2, xt, u, c, windy, steady, gusts, k3)
        else:
            _thesis_f(t + h2, xt, u, c, windy, steady, gusts, k3)
        for i in range(m):
            xt[i] = x[i] + dt * k3[i]
        if rigid:
            _rigid_f(t + dt, xt, u, c, windy, steady, gusts, k4)
        else:
            _thesis_f(t + dt, xt, u, c, windy, steady, gusts, k4)
        for i in range(m):
            xn[i] = x[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
        if rigid:  # rigid_body.normalize_attitude
            qw, qx, qy, qz = xn[6], xn[7], xn[8], xn[9]
            nq = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            if not (nq > 1e-9 and math.isfinite(nq)):
                return k
            if qw < 0.0:
                nq = -nq
            xn[6], xn[7], xn[8], xn[9] = qw / nq, qx / nq, qy / nq, qz / nq
        else:  # thesis_model.normalize_attitude
            for i in range(6, 12):
                if not math.isfinite(xn[i]):
                    return k
            xn[6] = _wrap_pi(xn[6])
            xn[8] = _wrap_pi(xn[8])
        for i in range(r0, m):
            o = xn[i]
            xn[i] = 0.0 if o < 0.0 else omax if o > omax else o
        if xn[2] >= ground:
            xn[2] = ground
            if xn[5] > 0.0:
                impact[0] += xn[5]
                xn[5] = 0.0
        for i in range(m):
            x[i] = xn[i]
    return STEP_OK


@njit(cache=True)
def rigid_steps(x, u, c, windy, steady, gusts, steps0, dt, n, lag, omax, ground, impact):
    """`n` rigid-body physics steps in place (see `_steps`)."""
    return _steps(True, x, u, c, windy, steady, gusts, steps0, dt, n, lag, omax, ground, impact)


@njit(cache=True)
def thesis_steps(x, u, c, windy, steady, gusts, steps0, dt, n, lag, omax, ground, impact):
    """`n` thesis-model physics steps in place (see `_steps`)."""
    return _steps(False, x, u, c, windy, steady, gusts, steps0, dt, n, lag, omax, ground, impact)


@njit(cache=True)
def _specific_force(q0, q1, q2, q3, acc, g, out):
    """out[16:19] ← R^T (a - g e3), R = dcm_frd_to_ned(q) (as `Plant.truth`)."""
    fn, fe, fd = acc[0], acc[1], acc[2] - g
    out[16] = (1 - 2 * (q2 * q2 + q3 * q3)) * fn + 2 * (q1 * q2 + q0 * q3) * fe + 2 * (q1 * q3 - q0 * q2) * fd
    out[17] = 2 * (q1 * q2 - q0 * q3) * fn + (1 - 2 * (q1 * q1 + q3 * q3)) * fe + 2 * (q2 * q3 + q0 * q1) * fd
    out[18] = 2 * (q1 * q3 + q0 * q2) * fn + 2 * (q2 * q3 - q0 * q1) * fe + (1 - 2 * (q1 * q1 + q2 * q2)) * fd


@njit(cache=True)
def rigid_truth(x, u, t, c, windy, steady, gusts, lag, g, out):
    """out ← `Plant.truth()` of the rigid body in `TRUTH_LAYOUT` (acceleration of the held command)."""
    xd = x.copy()
    if not lag:
        for i in range(4):
            xd[13 + i] = u[i]
    dx = np.empty(17)
    _rigid_f(t, xd, u, c, windy, steady, gusts, dx)
    for i in range(6):
        out[i] = x[i]
    out[6], out[7], out[8] = dx[3], dx[4], dx[5]
    for i in range(4):
        out[9 + i] = x[6 + i]
    out[13], out[14], out[15] = x[10], x[11], x[12]
    _specific_force(x[6], x[7], x[8], x[9], out[6:9], g, out)
    for i in range(4):
        out[19 + i] = x[13 + i]


@njit(cache=True)
def thesis_truth(x, u, t, c, windy, steady, gusts, lag, g, out):
    """out ← `Plant.truth()` of the thesis model in `TRUTH_LAYOUT`: the quaternion of (phi, theta,
    psi) (`frames.quat_from_euler_zyx`) and the body rates of the Euler rates
    (`frames.body_rates_from_euler_rates`)."""
    xd = x.copy()
    if not lag:
        for i in range(4):
            xd[12 + i] = u[i]
    dx = np.empty(16)
    _thesis_f(t, xd, u, c, windy, steady, gusts, dx)
    phi, theta, psi = x[6], x[7], x[8]
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    q0 = cr * cp * cy + sr * sp * sy
    q1 = sr * cp * cy - cr * sp * sy
    q2 = cr * sp * cy + sr * cp * sy
    q3 = cr * cp * sy - sr * sp * cy
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    dphi, dtheta, dpsi = x[9], x[10], x[11]
    for i in range(6):
        out[i] = x[i]
    out[6], out[7], out[8] = dx[3], dx[4], dx[5]
    out[9], out[10], out[11], out[12] = q0, q1, q2, q3
    out[13] = dphi - st * dpsi
    out[14] = cf * dtheta + sf * ct * dpsi
    out[15] = -sf * dtheta + cf * ct * dpsi
    _specific_force(q0, q1, q2, q3, out[6:9], g, out)
    for i in range(4):
        out[19 + i] = x[12 + i]


def warm_up() -> None:
    """Compile (or load from the cache) every kernel once."""
    c = np.zeros(16)
    c[14] = math.inf
    steady, gusts = np.zeros(3), np.zeros((1, 4))
    out = np.empty(N_TRUTH)
    for steps, truth, m in ((rigid_steps, rigid_truth, 17), (thesis_steps, thesis_truth, 16)):
        x = np.zeros(m)
        if m == 17:
            x[6] = 1.0
        u = np.zeros(4)
        steps(x, u, c, False, steady, gusts, 0, 0.001, 1, False, 1.0, math.inf, np.zeros(1))
        truth(x, u, 0.0, c, False, steady, gusts, False, 9.8, out)
