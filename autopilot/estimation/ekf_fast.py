"""The EKF's arithmetic compiled with numba (the hot path of `ekf.Ekf`).

The same four functions as the readable reference `ekf_core` (same arguments, same in-place
effect; see its docstring for the array layouts and docs/estimation.md for the equations), written
for speed: the covariance prediction applies the block-sparse transition matrix by rows,
F P Fᵀ = F (F P)ᵀ for symmetric P, instead of two dense 15×15 products, and a scalar fusion
touches only the non-zero columns of its Jacobian row. `tests/estimation/test_fast_reference.py`
holds the two modules equal on random inputs.

Beyond those four, `sample_step` is one IMU sample of `ekf.Ekf` in one call (ring write,
prediction, the due baro and mag fusions, the output predictor with a per-row cache), the fused
path that the shell's readable sequence on these kernels must equal bit for bit (same test file).

Compiled on first call and cached on disk (`cache=True`, next to this file in __pycache__);
`warm_up()` compiles or loads everything at once (the cold-start cost is in docs/estimation.md).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, types

G_M_S2 = 9.80665
N_ERR = 15


@njit(cache=True)
def _nominal_step(y, row, rm, acc):
    """In place y ← strapdown step of y over `row`; fills rm (mean DCM) and acc (bias-corrected
    specific force). Same arithmetic as `ekf_core._nominal_step`."""
    dt = row[1]
    wx, wy, wz = (row[2] - y[10]) * dt, (row[3] - y[11]) * dt, (row[4] - y[12]) * dt
    acc[0], acc[1], acc[2] = row[5] - y[13], row[6] - y[14], row[7] - y[15]
    angle = math.sqrt(wx * wx + wy * wy + wz * wz)
    if angle < 1e-12:
        dw, dx, dy, dz = 1.0, 0.5 * wx, 0.5 * wy, 0.5 * wz
        n = math.sqrt(dw * dw + dx * dx + dy * dy + dz * dz)
        dw, dx, dy, dz = dw / n, dx / n, dy / n, dz / n
    else:
        s = math.sin(0.5 * angle) / angle
        dw, dx, dy, dz = math.cos(0.5 * angle), s * wx, s * wy, s * wz
    aw, ax, ay, az = y[0], y[1], y[2], y[3]
    bw = aw * dw - ax * dx - ay * dy - az * dz
    bx = aw * dx + ax * dw + ay * dz - az * dy
    by = aw * dy - ax * dz + ay * dw + az * dx
    bz = aw * dz + ax * dy - ay * dx + az * dw
    n = math.sqrt(bw * bw + bx * bx + by * by + bz * bz)
    bw, bx, by, bz = bw / n, bx / n, by / n, bz / n
    for (w, x, yy, z, sgn) in ((aw, ax, ay, az, 0), (bw, bx, by, bz, 1)):
        r00, r01, r02 = 1 - 2 * (yy * yy + z * z), 2 * (x * yy - w * z), 2 * (x * z + w * yy)
        r10, r11, r12 = 2 * (x * yy + w * z), 1 - 2 * (x * x + z * z), 2 * (yy * z - w * x)
        r20, r21, r22 = 2 * (x * z - w * yy), 2 * (yy * z + w * x), 1 - 2 * (x * x + yy * yy)
        if sgn == 0:
            rm[0, 0], rm[0, 1], rm[0, 2] = 0.5 * r00, 0.5 * r01, 0.5 * r02
            rm[1, 0], rm[1, 1], rm[1, 2] = 0.5 * r10, 0.5 * r11, 0.5 * r12
            rm[2, 0], rm[2, 1], rm[2, 2] = 0.5 * r20, 0.5 * r21, 0.5 * r22
        else:
            rm[0, 0] += 0.5 * r00
            rm[0, 1] += 0.5 * r01
            rm[0, 2] += 0.5 * r02
            rm[1, 0] += 0.5 * r10
            rm[1, 1] += 0.5 * r11
            rm[1, 2] += 0.5 * r12
            rm[2, 0] += 0.5 * r20
            rm[2, 1] += 0.5 * r21
            rm[2, 2] += 0.5 * r22
    an = rm[0, 0] * acc[0] + rm[0, 1] * acc[1] + rm[0, 2] * acc[2]
    ae = rm[1, 0] * acc[0] + rm[1, 1] * acc[1] + rm[1, 2] * acc[2]
    ad = rm[2, 0] * acc[0] + rm[2, 1] * acc[1] + rm[2, 2] * acc[2] + G_M_S2
    y[0], y[1], y[2], y[3] = bw, bx, by, bz
    vn, ve, vd = y[4], y[5], y[6]
    y[4], y[5], y[6] = vn + an * dt, ve + ae * dt, vd + ad * dt
    y[7] += 0.5 * (vn + y[4]) * dt
    y[8] += 0.5 * (ve + y[5]) * dt
    y[9] += 0.5 * (vd + y[6]) * dt


@njit(cache=True)
def _apply_f_rows(src, dst, rm, sx, dt):
    """dst = F src for the block-sparse F of `ekf_core.transition_matrix` (src may be a view)."""
    for c in range(N_ERR):
        for i in range(3):
            acc_t = 0.0
            acc_v = 0.0
            for j in range(3):
                acc_t += rm[i, j] * src[9 + j, c]
                acc_v += sx[i, j] * src[j, c] + rm[i, j] * src[12 + j, c]
            dst[i, c] = src[i, c] - dt * acc_t
            dst[3 + i, c] = src[3 + i, c] - dt * acc_v
            dst[6 + i, c] = src[6 + i, c] + dt * src[3 + i, c]
        for i in range(9, N_ERR):
            dst[i, c] = src[i, c]


@njit(cache=True)
def _constrain(p, var_bounds):
    for i in range(N_ERR):
        for j in range(i + 1, N_ERR):
            m = 0.5 * (p[i, j] + p[j, i])
            p[i, j] = m
            p[j, i] = m
        d = p[i, i]
        if d < var_bounds[0, i]:
            d = var_bounds[0, i]
        elif d > var_bounds[1, i]:
            d = var_bounds[1, i]
        p[i, i] = d


@njit(cache=True)
def predict(x, p, row, noise, var_bounds):
    """In place: x ← strapdown step, P ← F P Fᵀ + Q, symmetrised and bounded."""
    rm = np.empty((3, 3))
    acc = np.empty(3)
    _nominal_step(x, row, rm, acc)
    dt = row[1]
    a0 = rm[0, 0] * acc[0] + rm[0, 1] * acc[1] + rm[0, 2] * acc[2]
    a1 = rm[1, 0] * acc[0] + rm[1, 1] * acc[1] + rm[1, 2] * acc[2]
    a2 = rm[2, 0] * acc[0] + rm[2, 1] * acc[1] + rm[2, 2] * acc[2]
    sx = np.empty((3, 3))  # [R a]×
    sx[0, 0], sx[0, 1], sx[0, 2] = 0.0, -a2, a1
    sx[1, 0], sx[1, 1], sx[1, 2] = a2, 0.0, -a0
    sx[2, 0], sx[2, 1], sx[2, 2] = -a1, a0, 0.0
    m = np.empty((N_ERR, N_ERR))
    _apply_f_rows(p, m, rm, sx, dt)
    _apply_f_rows(m.T, p, rm, sx, dt)
    qg, qa = (noise[0] * dt) ** 2, (noise[1] * dt) ** 2
    qbg, qba = (noise[2] * dt) ** 2, (noise[3] * dt) ** 2
    for i in range(3):
        p[i, i] += qg
        p[3 + i, 3 + i] += qa
        p[9 + i, 9 + i] += qbg
        p[12 + i, 12 + i] += qba
    _constrain(p, var_bounds)


@njit(cache=True)
def propagate(x_out, x, buf, start, count):
    """x_out = x propagated through `count` rows of the ring `buf` from `start`."""
    rm = np.empty((3, 3))
    acc = np.empty(3)
    for i in range(x.shape[0]):
        x_out[i] = x[i]
    cap = buf.shape[0]
    for k in range(count):
        _nominal_step(x_out, buf[(start + k) % cap], rm, acc)


@njit(cache=True)
def innovation_variance(p, idx, h, r_var):
    """S = H P Hᵀ + R for the sparse Jacobian row (idx, h)."""
    s = r_var
    for a in range(idx.shape[0]):
        for b in range(idx.shape[0]):
            s += h[a] * h[b] * p[idx[a], idx[b]]
    return s


@njit(cache=True)
def fuse(x, p, idx, h, innov, s, var_bounds):
    """Scalar update (see `ekf_core.fuse`); False and nothing changed if a variance would go < 0."""
    ph = np.zeros(N_ERR)
    for r in range(N_ERR):
        acc = 0.0
        for a in range(idx.shape[0]):
            acc += p[r, idx[a]] * h[a]
        ph[r] = acc
    for r in range(N_ERR):
        if p[r, r] - ph[r] * ph[r] / s < 0.0:
            return False
    for r in range(N_ERR):
        kr = ph[r] / s
        for c in range(N_ERR):
            p[r, c] -= kr * ph[c]
    _constrain(p, var_bounds)
    # x ⊕ K innov
    tx, ty, tz = ph[0] / s * innov, ph[1] / s * innov, ph[2] / s * innov
    angle = math.sqrt(tx * tx + ty * ty + tz * tz)
    if angle < 1e-12:
        dw, dx, dy, dz = 1.0, 0.5 * tx, 0.5 * ty, 0.5 * tz
        n = math.sqrt(dw * dw + dx * dx + dy * dy + dz * dz)
        dw, dx, dy, dz = dw / n, dx / n, dy / n, dz / n
    else:
        sn = math.sin(0.5 * angle) / angle
        dw, dx, dy, dz = math.cos(0.5 * angle), sn * tx, sn * ty, sn * tz
    bw, bx, by, bz = x[0], x[1], x[2], x[3]
    qw = dw * bw - dx * bx - dy * by - dz * bz
    qx = dw * bx + dx * bw + dy * bz - dz * by
    qy = dw * by - dx * bz + dy * bw + dz * bx
    qz = dw * bz + dx * by - dy * bx + dz * bw
    n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    x[0], x[1], x[2], x[3] = qw / n, qx / n, qy / n, qz / n
    for r in range(3, N_ERR):
        x[r + 1] += ph[r] / s * innov
    return True


# `sample_step` codes (res[R_CODE]); what the shell still has to do for the advanced IMU row
STEP_DONE = 0  # everything: prediction, the due baro and mag fusions, output predictor (in `out`)
STEP_TAIL = 1  # baro and mag fused (as reported), but GPS / constant-position fusion and the output predictor remain
STEP_AT_BARO = 2  # only the prediction: the baro reading failed its gate (its refusal logic is the shell's)
# `res` layout (floats): code, baro outcome, baro innovation, baro ratio, mag outcome, mag innovation, mag ratio
R_CODE, R_BARO, R_BARO_INNOV, R_BARO_RATIO, R_MAG, R_MAG_INNOV, R_MAG_RATIO = 0, 1, 2, 3, 4, 5, 6
# outcomes: not due / gate passed and fused / gate passed, fusion refused (a variance went < 0) / gate failed /
# no model (mag: horizontal field too weak)
OBS_NONE, OBS_FUSED, OBS_NOT_FUSED, OBS_GATED, OBS_NO_MODEL = 0.0, 1.0, 2.0, 3.0, 4.0
# `sample_step` flags
DO_BARO, DO_MAG, DO_FINISH = 1, 2, 4
# The shell's float work array `w` (one argument instead of six): nominal state x, output state xo,
# prev (velocity and position one IMU sample before the horizon, and that sample's dt [µs]),
# cfg (noise (4, as `predict`), baro variance, baro gate, mag declination, mag noise, mag gate),
# res (the R_* report), h (the scalar fusions' Jacobian values, with the int `idx`)
W_X, W_XO, W_PREV, W_CFG, W_RES, W_H, W_CBIAS = 0, 16, 32, 39, 48, 55, 58
N_WORK = 64  # + the biases the output predictor's row cache was made with (6)


@njit(cache=True)
def _propagate_cached(x_out, x, buf, start, count, rcache, cbias):
    """`propagate` with a per-row cache of what a strapdown step takes from its row and the
    biases alone: the rotation increment Exp((ω_m - b_g) dt) (normalised or not, as computed) and
    the bias-corrected specific force. A row's entry (rcache[slot]: row time, dq 4, accel 3) is
    valid while the biases equal `cbias` (the ones it was made with) and the slot still holds
    that row time; any bias change clears the cache. Same arithmetic as `_nominal_step`: the
    cached values are the ones it would compute."""
    for i in range(x.shape[0]):
        x_out[i] = x[i]
    same = True
    for i in range(6):  # bit for bit (NaN differs from itself, -0.0 from 0.0)
        if x[10 + i] != cbias[i] or math.copysign(1.0, x[10 + i]) != math.copysign(1.0, cbias[i]):
            same = False
    if not same:
        for i in range(6):
            cbias[i] = x[10 + i]
        for k in range(rcache.shape[0]):
            rcache[k, 0] = -1.0
    cap = buf.shape[0]
    y = x_out
    for k in range(count):
        slot = (start + k) % cap
        row = buf[slot]
        dt = row[1]
        c = rcache[slot]
        if c[0] == row[0] and same:
            dw, dx, dy, dz = c[1], c[2], c[3], c[4]
            a0, a1, a2 = c[5], c[6], c[7]
        else:
            wx, wy, wz = (row[2] - y[10]) * dt, (row[3] - y[11]) * dt, (row[4] - y[12]) * dt
            a0, a1, a2 = row[5] - y[13], row[6] - y[14], row[7] - y[15]
            angle = math.sqrt(wx * wx + wy * wy + wz * wz)
            if angle < 1e-12:
                dw, dx, dy, dz = 1.0, 0.5 * wx, 0.5 * wy, 0.5 * wz
                n = math.sqrt(dw * dw + dx * dx + dy * dy + dz * dz)
                dw, dx, dy, dz = dw / n, dx / n, dy / n, dz / n
            else:
                sn = math.sin(0.5 * angle) / angle
                dw, dx, dy, dz = math.cos(0.5 * angle), sn * wx, sn * wy, sn * wz
            c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7] = row[0], dw, dx, dy, dz, a0, a1, a2
        aw, ax, ay, az = y[0], y[1], y[2], y[3]
        bw = aw * dw - ax * dx - ay * dy - az * dz
        bx = aw * dx + ax * dw + ay * dz - az * dy
        by = aw * dy - ax * dz + ay * dw + az * dx
        bz = aw * dz + ax * dy - ay * dx + az * dw
        n = math.sqrt(bw * bw + bx * bx + by * by + bz * bz)
        bw, bx, by, bz = bw / n, bx / n, by / n, bz / n
        # mean DCM 0.5 R(q) + 0.5 R(q+), entry by entry as `_nominal_step`
        w, qx, qy, z = aw, ax, ay, az
        m00 = 0.5 * (1 - 2 * (qy * qy + z * z))
        m01 = 0.5 * (2 * (qx * qy - w * z))
        m02 = 0.5 * (2 * (qx * z + w * qy))
        m10 = 0.5 * (2 * (qx * qy + w * z))
        m11 = 0.5 * (1 - 2 * (qx * qx + z * z))
        m12 = 0.5 * (2 * (qy * z - w * qx))
        m20 = 0.5 * (2 * (qx * z - w * qy))
        m21 = 0.5 * (2 * (qy * z + w * qx))
        m22 = 0.5 * (1 - 2 * (qx * qx + qy * qy))
        w, qx, qy, z = bw, bx, by, bz
        m00 += 0.5 * (1 - 2 * (qy * qy + z * z))
        m01 += 0.5 * (2 * (qx * qy - w * z))
        m02 += 0.5 * (2 * (qx * z + w * qy))
        m10 += 0.5 * (2 * (qx * qy + w * z))
        m11 += 0.5 * (1 - 2 * (qx * qx + z * z))
        m12 += 0.5 * (2 * (qy * z - w * qx))
        m20 += 0.5 * (2 * (qx * z - w * qy))
        m21 += 0.5 * (2 * (qy * z + w * qx))
        m22 += 0.5 * (1 - 2 * (qx * qx + qy * qy))
        an = m00 * a0 + m01 * a1 + m02 * a2
        ae = m10 * a0 + m11 * a1 + m12 * a2
        ad = m20 * a0 + m21 * a1 + m22 * a2 + G_M_S2
        y[0], y[1], y[2], y[3] = bw, bx, by, bz
        vn, ve, vd = y[4], y[5], y[6]
        y[4], y[5], y[6] = vn + an * dt, ve + ae * dt, vd + ad * dt
        y[7] += 0.5 * (vn + y[4]) * dt
        y[8] += 0.5 * (ve + y[5]) * dt
        y[9] += 0.5 * (vd + y[6]) * dt


@njit(cache=True)
def _wrap_pi(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def sample_step(buf, rcache, p, w, var_bounds, idx, slot, t_us, dt_s, gx, gy, gz, ax, ay, az, pgx, pgy, pgz, pax, pay,
                paz, adv, flags, baro_m, mx, my, mz, head, count, out):
    """One IMU sample of `ekf.Ekf` in one call (its fused fast path; the shell's readable
    sequence of the same steps is `Ekf.on_imu` with `_advance`, `_fuse_baro`, `_fuse_mag`).

    1. Writes ring row `slot`: time, dt and the trapezoid increments of (gyro, accel) with the
       previous sample's (pg*, pa*).
    2. If `adv` >= 0, advances the horizon over ring row `adv`: prev[0:6] ← x[4:10], prev[6] ← its
       dt [µs], `predict`; then fuses there the baro reading (flag DO_BARO; `baro_m` is its offset
       from the reference, alt - ref) and the mag reading (mx, my, mz) (DO_MAG), with the shell's
       arithmetic, through the same `fuse`, `idx` and h. A baro reading failing its gate stops it
       (STEP_AT_BARO, nothing else changed).
    3. If DO_FINISH (no GPS or constant-position fusion due), runs the output predictor over the
       `count` ring rows from `head` (the ring after the advance; `_propagate_cached`, with the
       per-row cache `rcache` (cap, 8)) into xo and writes the output
       state (q 4, ω 3 = gyro - bias, pos 3, vel 3) into `out` (13,), a new array of the caller's
       (returning one from numba would cost more: boxing a new array unpickles its type).

    Returns the STEP_* code. `w` is the shell's work array (W_* layout); res in it reports the
    code and each observation's outcome, innovation and test ratio for the shell's bookkeeping.
    """
    x = w[W_X:W_X + 16]
    xo = w[W_XO:W_XO + 16]
    prev = w[W_PREV:W_PREV + 7]
    cfg = w[W_CFG:W_CFG + 9]
    res = w[W_RES:W_RES + 7]
    h = w[W_H:W_H + 3]
    buf[slot, 0] = t_us
    buf[slot, 1] = dt_s
    buf[slot, 2] = 0.5 * (gx + pgx)
    buf[slot, 3] = 0.5 * (gy + pgy)
    buf[slot, 4] = 0.5 * (gz + pgz)
    buf[slot, 5] = 0.5 * (ax + pax)
    buf[slot, 6] = 0.5 * (ay + pay)
    buf[slot, 7] = 0.5 * (az + paz)
    for i in range(1, 7):
        res[i] = 0.0
    res[R_CODE] = STEP_DONE
    if adv >= 0:
        row = buf[adv]
        for i in range(6):
            prev[i] = x[4 + i]
        prev[6] = row[1] * 1e6
        predict(x, p, row, cfg[0:4], var_bounds)
        if flags & DO_BARO:
            innov = baro_m + x[9]  # z - h(x), h = -p_d
            s = p[8, 8] + cfg[4]
            ratio = innov * innov / (cfg[5] * cfg[5] * s)
            if ratio > 1.0:
                res[R_CODE] = STEP_AT_BARO
                return STEP_AT_BARO
            res[R_BARO_INNOV] = innov
            res[R_BARO_RATIO] = ratio
            idx[0] = 8
            h[0], h[1], h[2] = -1.0, 0.0, 0.0
            res[R_BARO] = OBS_FUSED if fuse(x, p, idx, h, innov, s, var_bounds) else OBS_NOT_FUSED
        if flags & DO_MAG:
            # ekf_models.heading_model with q = x[0:4]
            qw, qx, qy, qz = x[0], x[1], x[2], x[3]
            mn = (1 - 2 * (qy * qy + qz * qz)) * mx + 2 * (qx * qy - qw * qz) * my + 2 * (qx * qz + qw * qy) * mz
            me = 2 * (qx * qy + qw * qz) * mx + (1 - 2 * (qx * qx + qz * qz)) * my + 2 * (qy * qz - qw * qx) * mz
            md = 2 * (qx * qz - qw * qy) * mx + 2 * (qy * qz + qw * qx) * my + (1 - 2 * (qx * qx + qy * qy)) * mz
            h2 = mn * mn + me * me
            if h2 < 0.05 * 0.05:
                res[R_MAG] = OBS_NO_MODEL
            else:
                innov = _wrap_pi(cfg[6] - math.atan2(me, mn))
                var = cfg[7] * cfg[7] / h2
                tx, ty = -mn * md / h2, -me * md / h2
                var += tx * tx * p[0, 0] + 2.0 * tx * ty * p[0, 1] + ty * ty * p[1, 1]
                idx[0], idx[1], idx[2] = 0, 1, 2
                h[0], h[1], h[2] = 0.0, 0.0, 1.0
                s = innovation_variance(p, idx, h, var)
                ratio = innov * innov / (cfg[8] * cfg[8] * s)
                res[R_MAG_INNOV] = innov
                res[R_MAG_RATIO] = ratio
                if ratio > 1.0:
                    res[R_MAG] = OBS_GATED
                else:
                    fuse(x, p, idx, h, innov, s, var_bounds)
                    res[R_MAG] = OBS_FUSED
    if not flags & DO_FINISH:
        res[R_CODE] = STEP_TAIL
        return STEP_TAIL
    _propagate_cached(xo, x, buf, head, count, rcache, w[W_CBIAS:W_CBIAS + 6])
    for i in range(4):
        out[i] = xo[i]
    out[4] = gx - x[10]
    out[5] = gy - x[11]
    out[6] = gz - x[12]
    for i in range(3):
        out[7 + i] = xo[7 + i]
        out[10 + i] = xo[4 + i]
    return STEP_DONE


def sample_step_entry():
    """`sample_step` compiled (or loaded from the cache) for the argument types `ekf.Ekf` passes,
    as its bare entry point: calling that skips the dispatcher's type resolution of the 29
    arguments (~0.5 µs a sample). The caller must pass exactly these types: C-contiguous float64
    arrays (buf, p, var_bounds 2-D; w, out 1-D), a C-contiguous int64 idx, Python ints where the
    signature has int64 and floats where it has float64 (`Ekf` builds its arrays once, so it does)."""
    f2, f1, i, f = types.float64[:, ::1], types.float64[::1], types.int64, types.float64
    return sample_step.compile((f2, f2, f2, f1, f2, types.int64[::1], i, i) + (f,) * 13 + (i, i, f, f, f, f, i, i, f1))


def warm_up() -> None:
    """Compile (or load from the cache) every kernel, so that the first flight step is not slow."""
    x = np.zeros(16)
    x[0] = 1.0
    p = np.eye(N_ERR)
    bounds = np.vstack([np.zeros(N_ERR), np.full(N_ERR, 1e6)])
    row = np.array([0.0, 0.004, 0.0, 0.0, 0.0, 0.0, 0.0, -G_M_S2])
    predict(x, p, row, np.full(4, 1e-3), bounds)
    propagate(np.empty(16), x, row.reshape(1, 8), 0, 1)
    idx = np.array([6, 0, 0], dtype=np.int64)
    h = np.array([1.0, 0.0, 0.0])
    s = innovation_variance(p, idx, h, 1.0)
    fuse(x, p, idx, h, 0.0, s, bounds)
    buf = np.zeros((4, 8))
    buf[0] = row
    w = np.zeros(N_WORK)
    w[W_X] = 1.0
    w[W_CFG:W_CFG + 9] = 1e-3
    step = sample_step_entry()
    for flags in (DO_BARO | DO_MAG | DO_FINISH, DO_BARO | DO_MAG):
        step(buf, np.full((4, 8), -1.0), p, w, bounds, idx, 1, 4000, 0.004, 0.0, 0.0, 0.0, 0.0, 0.0, -G_M_S2, 0.0,
             0.0, 0.0, 0.0, 0.0, -G_M_S2, 0, flags, 0.0, 0.2, 0.0, 0.4, 1, 1, np.empty(13))
