"""The scheme-1 control step compiled with numba: the whole law of `FeedbackFeedforward.step`
(docs/control_schemes.md) on flat float64 arrays, for `autopilot.control.fast_controller`.

The same arithmetic, in the same order, as the plain-float production code it replaces (the
readable references stay: `LpvController.step` with `FeedbackFeedforward._law`, and the numpy
forms of `autopilot.control.readable`); `tests/control/test_fast_controller.py` holds them equal
on random states and setpoints over many steps. One call does, for control period k:

1. the design state x[k] from the quaternion, body rates, position and velocity (held when not
   finite), unless the caller measured it already (trajectory mode);
2. the target: the last finite setpoint turned into a (4, 5) target (`SetpointTarget.update`), or
   the caller's (a trajectory's derivatives, held when not finite), tilt clipped;
3. the reference generator's step, the feed-forward inverse at x_ref[k+1], w_ref[k];
4. rho[k], the box parameters, clipped; the multilinear weights and K(p) e_aug, contracting the
   vertex gains exactly like `GainSchedule.gain` (high parameter bits first, then the low ones);
5. the integrators, the saturation of w, the prefilter (or the motor as prefilter), the rotor-lag
   lead, the saturation flag; the reference shifted to k+1.

Layouts: the state `S` (offsets below; the controller's numpy attributes are views into it), the
constants `C` (`pack_constants`), the gain tables `KR`, `SYM` (the vertex gains as orbit
representatives under the quadrotor's symmetries and how to map them, `fast_controller.gain_tables`:
a quarter of the 229 kB of the default design's gains, which the rest of the autopilot's step
pushes out of the fast caches between two control steps), the packed setpoint (`SP_*`), the output `OUT` (command 4, w 4, rho 8, x_ref 12, xi n_int).

Compiled with explicit signatures and cached on disk (`cache=True`, next to this file in
__pycache__); `warm_up()` loads them. Arguments of other types raise TypeError (the caller then
takes the readable path).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

# ---- state S -------------------------------------------------------------------------------------
X, XR, UR, AR, WR, XU = 0, 8, 16, 20, 24, 28
GP, GV, GA, GJ = 32, 36, 40, 44
XI = 48  # up to 4 integrators
LASTCMD = 52  # the motor-as-prefilter's clipped input of the last period
TGT = 56  # (4, 5) target of the period (held in trajectory mode)
SPG = 76  # the last finite packed setpoint
SP_LEN = 32
OR_REF = SPG + SP_LEN  # 108
SAT, STEPS, INV_IN, INV_SP, IN_VALID, FROZEN, FROZEN_STEPS, ALT_TGT, OR_LAW = range(OR_REF + 1, OR_REF + 10)
RM = OR_LAW + 1  # schemes 2 and 3: the reference model's state (12: x^, x^u; 8: x_bar)
RIN = RM + 12  # scheme 3: its input V
S_LEN = RIN + 4

# ---- packed setpoint ------------------------------------------------------------------------------
SP_PHI, SP_THETA, SP_PSI, SP_HAS_ALT, SP_ALT, SP_CLIMB, SP_HAS_RATES, SP_HAS_ATT_REF, SP_HAS_ALT_REF = range(9)
SP_HEAD = 9  # the fields above: the whole of a setpoint without rates or references
SP_RATES = 9  # 3
SP_ATT_REF = 12  # 15 (rows phi, theta, psi)
SP_ALT_REF = 27  # 5

# sp_status of `step_scheme1`
SP_PACKED, SP_UNUSABLE, TARGET_GIVEN = 0, 1, 2

# ---- constants C ------------------------------------------------------------------------------------
C_DT, C_DT2, C_DT3, C_DT4 = 0, 1, 2, 3
C_K1, C_K2, C_K3, C_K4 = 4, 8, 12, 16
C_VMAX, C_AMAX, C_JMAX = 20, 24, 28
C_TMAX = 32
C_MASS, C_G, C_IXX, C_IYY, C_IZZ, C_JTP = 33, 34, 35, 36, 37, 38
C_MINV = 39  # 16, row-major
C_OSQ_MAX = 55
C_RIGID, C_ITERS = 56, 57
C_PF_A, C_PF_B, C_OMAX, C_MOTOR = 58, 59, 60, 61
C_LEAD, C_WMAX = 62, 63
C_N_INT = 64
C_INT_POS = 65  # 4
C_INT_MAX = 69  # 4
C_THRUST_GAIN, C_N_P, C_N_A = 73, 74, 75
C_LOWER = 76  # 9 (box clip bounds, `Polytope._lower`)
C_UPPER = 85  # 9
C_SLOWER = 94  # 9 (the schedule's, `GainSchedule._lower`)
C_INV_SPAN = 103  # 9
C_N_U, C_N_AUG = 112, 113
C_SCHEME = 114
C_KP, C_KD = 115, 119  # schemes 2, 3: the reference model's PD gains (4 each)
C_BM, C_BL, C_DRAG, C_DECAY, C_HALF = 123, 124, 125, 126, 127  # scheme 2: `RigidModelStep`'s
C_LEN = 128

MIN_CPHI_CTHETA = 0.05  # autopilot.control.feedforward.MIN_CPHI_CTHETA
N_OUT_FIXED = 28  # command 4, w 4, rho 8, x_ref 12; then xi

# return code bits of `step_scheme1`
CODE_OUTSIDE, CODE_SCHED_OUTSIDE, CODE_FROZEN, CODE_INV_SAT, CODE_SP_ACCEPTED = 1, 2, 4, 8, 16

_TWO_PI = 2.0 * math.pi


@njit(cache=True)
def _hold_if_not_finite(v, S, held):
    """v[0:4] <- S[held:held + 4] (the values kept) when any of v is not finite."""
    total = 0.0
    for i in range(4):
        total += v[i]
    if not math.isfinite(total):
        for i in range(4):
            v[i] = S[held + i]


@njit(cache=True)
def _wrap_pi(a):
    return (a + math.pi) % _TWO_PI - math.pi


@njit(cache=True)
def _measure(S, q, om, pos, vel):
    """x[k] into S[X:X+8] (`LpvController._measure`); returns whether the input was finite."""
    ok = q.size == 4 and om.size == 3 and pos.size >= 3 and vel.size >= 3
    if ok:
        w, x, y, z = q[0], q[1], q[2], q[3]
        n = math.sqrt(w * w + x * x + y * y + z * z)
        if not (math.isfinite(n) and n > 1e-9):
            ok = False
        else:
            w, x, y, z = w / n, x / n, y / n, z / n
            phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
            s = max(-1.0, min(1.0, 2.0 * (w * y - z * x)))
            theta = math.asin(s)
            psi = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
            p, qq, r = om[0], om[1], om[2]
            sf, cf = math.sin(phi), math.cos(phi)
            ct, tt = math.cos(theta), math.tan(theta)
            phi_d = p + sf * tt * qq + cf * tt * r
            theta_d = cf * qq - sf * r
            psi_d = (sf * qq + cf * r) / ct
            v0, v1 = -vel[2], -pos[2]
            total = 0.0
            for v in (v0, v1, phi_d, phi, theta_d, theta, psi_d, psi):
                total += v
            ok = math.isfinite(total)
            if ok:
                S[X + 0], S[X + 1], S[X + 2], S[X + 3] = v0, v1, phi_d, phi
                S[X + 4], S[X + 5], S[X + 6], S[X + 7] = theta_d, theta, psi_d, psi
    S[IN_VALID] = 1.0 if ok else 0.0
    if not ok:
        S[INV_IN] += 1.0
    return ok


@njit("boolean(f8[::1], f8[:], f8[:], f8[:], f8[:])", cache=True)
def measure(S, q, om, pos, vel):
    """`_measure` alone (trajectory mode: the trajectory's time depends on the input's validity)."""
    return _measure(S, q, om, pos, vel)


@njit(cache=True)
def _setpoint_finite(sp):
    ok = (math.isfinite(sp[SP_PHI]) and math.isfinite(sp[SP_THETA]) and math.isfinite(sp[SP_PSI])
          and math.isfinite(sp[SP_CLIMB]))
    if sp[SP_HAS_ALT] != 0.0:
        ok = ok and math.isfinite(sp[SP_ALT])
    if sp[SP_HAS_RATES] != 0.0:
        for i in range(3):
            ok = ok and math.isfinite(sp[SP_RATES + i])
    if sp[SP_HAS_ATT_REF] != 0.0:
        for i in range(15):
            ok = ok and math.isfinite(sp[SP_ATT_REF + i])
    if sp[SP_HAS_ALT_REF] != 0.0:
        for i in range(5):
            ok = ok and math.isfinite(sp[SP_ALT_REF + i])
    return ok


@njit(cache=True)
def _setpoint_target(S, C):
    """`SetpointTarget.update` of the held setpoint S[SPG:] into S[TGT:] (rows z, phi, theta, psi)."""
    for i in range(20):
        S[TGT + i] = 0.0
    vmax = C[C_VMAX]
    if S[SPG + SP_HAS_ALT_REF] != 0.0:
        for i in range(5):
            S[TGT + i] = S[SPG + SP_ALT_REF + i]
        S[ALT_TGT] = S[SPG + SP_ALT_REF]
    elif S[SPG + SP_HAS_ALT] != 0.0:
        S[ALT_TGT] = S[SPG + SP_ALT]
        rate = S[SPG + SP_CLIMB]
        S[TGT + 1] = max(-vmax, min(vmax, rate)) if math.isfinite(rate) else 0.0
    else:
        climb = max(-vmax, min(vmax, S[SPG + SP_CLIMB]))
        S[ALT_TGT] += climb * C[C_DT]
        S[TGT + 1] = climb
    S[TGT] = S[ALT_TGT]
    if S[SPG + SP_HAS_ATT_REF] != 0.0:
        for i in range(15):
            S[TGT + 5 + i] = S[SPG + SP_ATT_REF + i]
        S[TGT + 15] = _wrap_pi(S[TGT + 15])
        return
    ph, th = S[SPG + SP_PHI], S[SPG + SP_THETA]
    S[TGT + 5] = ph
    S[TGT + 10] = th
    S[TGT + 15] = _wrap_pi(S[SPG + SP_PSI])
    if S[SPG + SP_HAS_RATES] != 0.0:
        p, q, r = S[SPG + SP_RATES], S[SPG + SP_RATES + 1], S[SPG + SP_RATES + 2]
        sf, cf = math.sin(ph), math.cos(ph)
        ct, tt = math.cos(th), math.tan(th)
        S[TGT + 6] = p + sf * tt * q + cf * tt * r
        S[TGT + 11] = cf * q - sf * r
        S[TGT + 16] = (sf * q + cf * r) / ct


@njit(cache=True)
def _clamp_target(S, C):
    """`ReferenceGenerator.clamp_target` in place on S[TGT:]."""
    tmax = C[C_TMAX]
    for c in (1, 2):
        b = TGT + 5 * c
        if S[b] > tmax or S[b] < -tmax:
            S[b] = tmax if S[b] > 0 else -tmax
            for i in range(1, 5):
                S[b + i] = 0.0


@njit(cache=True)
def _generator_step(S, C):
    """`ReferenceGenerator.step` towards S[TGT:] (state S[GP:GJ+4])."""
    dt, dt2, dt3, dt4 = C[C_DT], C[C_DT2], C[C_DT3], C[C_DT4]
    for c in range(4):
        b = TGT + 5 * c
        r0, r1, r2, r3, r4 = S[b], S[b + 1], S[b + 2], S[b + 3], S[b + 4]
        p, v, a, j = S[GP + c], S[GV + c], S[GA + c], S[GJ + c]
        err = r0 - p
        if c == 3:
            err = _wrap_pi(err)
        vm, am, jm = C[C_VMAX + c], C[C_AMAX + c], C[C_JMAX + c]
        vc = r1 + C[C_K1 + c] * err
        vc = vm if vc > vm else -vm if vc < -vm else vc
        ac = r2 + C[C_K2 + c] * (vc - v)
        ac = am if ac > am else -am if ac < -am else ac
        jc = r3 + C[C_K3 + c] * (ac - a)
        jc = jm if jc > jm else -jm if jc < -jm else jc
        s = r4 + C[C_K4 + c] * (jc - j)
        pc = p + v * dt + a * dt2 + j * dt3 + s * dt4
        vn = v + a * dt + j * dt2 + s * dt3
        an = a + j * dt + s * dt2
        jn = j + s * dt
        if c == 3 and (pc > math.pi or pc < -math.pi):
            pc = _wrap_pi(pc)
        S[GP + c] = pc
        S[GV + c] = vm if vn > vm else -vm if vn < -vm else vn
        S[GA + c] = am if an > am else -am if an < -am else an
        S[GJ + c] = jm if jn > jm else -jm if jn < -jm else jn


@njit("void(f8[::1], f8[::1], f8[:, ::1])", cache=True)
def generator_step(S, C, target):
    """One `ReferenceGenerator.step` towards `target` (4, 5) (the state-backed generator's step)."""
    for c in range(4):
        for i in range(5):
            S[TGT + 5 * c + i] = target[c, i]
    _generator_step(S, C)


@njit(cache=True)
def _inverse(C, x, acc, out, or_guess):
    """`DesignModelInverse.__call__` (or `RigidBodyInverse`'s with C[C_RIGID]) into out[0:4];
    returns whether a rotor was clipped. x (8,), acc (4,)."""
    ph, th = x[3], x[5]
    cc = math.cos(ph) * math.cos(th)
    if cc < MIN_CPHI_CTHETA:
        cc = MIN_CPHI_CTHETA
    thrust = C[C_MASS] * (acc[0] + C[C_G]) / cc
    phdd, thdd, psdd = acc[1], acc[2], acc[3]
    if C[C_RIGID] != 0.0:
        phd, thd, psd = x[2], x[4], x[6]
        sf, cf = math.sin(ph), math.cos(ph)
        st, ct = math.sin(th), math.cos(th)
        p = phd - st * psd
        q = cf * thd + sf * ct * psd
        r = -sf * thd + cf * ct * psd
        pd = phdd - st * psdd - ct * thd * psd
        qd = cf * thdd - sf * phd * thd + sf * ct * psdd + cf * ct * phd * psd - sf * st * thd * psd
        rd = -sf * thdd - cf * phd * thd + cf * ct * psdd - sf * ct * phd * psd - cf * st * thd * psd
    else:
        p, q, r, pd, qd, rd = x[2], x[4], x[6], phdd, thdd, psdd
    ixx, iyy, izz, jtp = C[C_IXX], C[C_IYY], C[C_IZZ], C[C_JTP]
    tx0 = ixx * pd - (iyy - izz) * q * r
    ty0 = iyy * qd - (izz - ixx) * p * r
    tz = izz * rd - (ixx - iyy) * p * q
    o_r = or_guess
    osq_max = C[C_OSQ_MAX]
    sat = False
    for i in range(4):
        out[i] = 0.0
    for _ in range(int(C[C_ITERS])):
        tx = tx0 + jtp * o_r * q
        ty = ty0 - jtp * o_r * p
        sat = False
        for i in range(4):
            m = C_MINV + 4 * i
            sq = C[m] * thrust + C[m + 1] * tx + C[m + 2] * ty + C[m + 3] * tz
            if sq < 0.0:
                sq, sat = 0.0, True
            elif sq > osq_max:
                sq, sat = osq_max, True
            out[i] = math.sqrt(sq)
        o_r = out[1] + out[3] - out[0] - out[2]
    return sat


@njit(cache=True)
def _kbar_plain(KR, wts, n_g, n_r, size, kbar):
    """`kbar[g] = sum_r wts[g n_r + r] KR[r]`, any number of maps (zero weights skipped)."""
    for k in range(n_g * size):
        kbar[k] = 0.0
    for r in range(n_r):
        row = KR[r]
        for g in range(n_g):
            w = wts[g * n_r + r]
            if w != 0.0:
                base = g * size
                for k in range(size):
                    kbar[base + k] += w * row[k]


@njit(cache=True)
def _feedback(C, KR, SYM, p_c, e, fb, work):
    """K(p) e (n_u,) into fb (`GainSchedule.feedback`); returns whether the schedule's own
    coordinates left [0, 1] (`GainSchedule.last_outside`).

    K(p) = sum_i pi_i(p) K_i with the multilinear weights pi_i = wa_a wb_b (i = a + 2^n_a b,
    `GainSchedule.weights`), the vertex gains given by orbit representatives (`gain_tables`):
    K_i = P_g K_r T_g' for vertex i = g(r), so

        K(p) e = sum_g P_g Kbar_g T_g' e,    Kbar_g = sum_r W[g, r] K_r,   W[g_i, r_i] = pi_i.

    Without symmetries there is one g (the identity) and every vertex is its own representative."""
    n_p = int(C[C_N_P])
    n_lo = int(C[C_N_A])
    n_a = 1 << n_lo
    n_g, n_r = SYM[0], SYM[1]
    n_v = 1 << n_p
    n_u, n_aug = int(C[C_N_U]), int(C[C_N_AUG])
    size = n_u * n_aug
    wa = work[0:n_a]
    wb = work[n_a:n_a + (n_v >> n_lo)]
    wts = work[n_a + (n_v >> n_lo):n_a + (n_v >> n_lo) + n_g * n_r]
    kbar = work[n_a + (n_v >> n_lo) + n_g * n_r:n_a + (n_v >> n_lo) + n_g * n_r + n_g * size]
    outside = False
    # weights of the low bits (wa) and the high bits (wb), `_weights_1d`
    wa[0] = 1.0
    m = 1
    for j in range(n_p):
        v = (p_c[j] - C[C_SLOWER + j]) * C[C_INV_SPAN + j]
        if not (0.0 <= v <= 1.0):
            outside = True
            v = 0.0 if v < 0.0 else 1.0 if v > 1.0 else 0.5
        w = wa if j < n_lo else wb
        if j == n_lo:
            w[0] = 1.0
            m = 1
        c = 1.0 - v
        for i in range(m):
            w[m + i] = w[i] * v
            w[i] = w[i] * c
        m *= 2
    for i in range(n_g * n_r):
        wts[i] = 0.0
    for b in range(n_v >> n_lo):
        wbb = wb[b]
        for a in range(n_a):
            wts[SYM[2 + a + n_a * b]] = wa[a] * wbb
    _kbar_plain(KR, wts, n_g, n_r, size, kbar)
    t_off = 2 + n_v
    s_off = t_off + n_g * n_aug
    p_off = s_off + n_g * n_aug
    for u in range(n_u):
        fb[u] = 0.0
    tmp = work[0:n_u]  # wa is no longer needed
    for g in range(n_g):
        for v in range(n_u):
            acc = 0.0
            base = g * size + v * n_aug
            for xk in range(n_aug):
                acc += kbar[base + xk] * (SYM[s_off + g * n_aug + xk] * e[SYM[t_off + g * n_aug + xk]])
            tmp[v] = acc
        for u in range(n_u):
            fb[u] += tmp[SYM[p_off + g * n_u + u]]
    return outside


@njit(cache=True)
def _model_acceleration(S, C, rm, a_des):
    """`reference_model_acceleration`: x_ref'' + kd (x_ref' - x^') + kp (x_ref - x^), yaw wrapped,
    of the reference model at S[rm:] (design layout)."""
    for c in range(4):
        dp = S[XR + 2 * c + 1] - S[rm + 2 * c + 1]
        if c == 3:
            dp = _wrap_pi(dp)
        a_des[c] = S[AR + c] + C[C_KD + c] * (S[XR + 2 * c] - S[rm + 2 * c]) + C[C_KP + c] * dp


@njit(cache=True)
def _rigid_derivative(C, x, o, out):
    """[z'', z', phi'', phi', theta'', theta', psi'', psi'] of the rigid body
    (`RigidModelStep.acceleration`)."""
    phd, ph, thd, th, psd = x[2], x[3], x[4], x[5], x[6]
    o1, o2, o3, o4 = o[0], o[1], o[2], o[3]
    s1, s2, s3, s4 = o1 * o1, o2 * o2, o3 * o3, o4 * o4
    sf, cf = math.sin(ph), math.cos(ph)
    st, ct = math.sin(th), math.cos(th)
    p = phd - st * psd
    q = cf * thd + sf * ct * psd
    r = -sf * thd + cf * ct * psd
    ixx, iyy, izz = C[C_IXX], C[C_IYY], C[C_IZZ]
    lx, ly, lz = ixx * p, iyy * q, izz * r + C[C_JTP] * (o2 + o4 - o1 - o3)
    bl = C[C_BL]
    pd = (bl * (s4 - s2) - (q * lz - r * ly)) / ixx
    qd = (bl * (s1 - s3) - (r * lx - p * lz)) / iyy
    rd = (C[C_DRAG] * (s1 + s3 - s2 - s4) - (p * ly - q * lx)) / izz
    cq = qd - (-sf * phd * thd + cf * ct * phd * psd - sf * st * thd * psd)
    cr = rd - (-cf * phd * thd - sf * ct * phd * psd - cf * st * thd * psd)
    thdd = cf * cq - sf * cr
    psdd = (sf * cq + cf * cr) / ct
    phdd = pd + ct * thd * psd + st * psdd
    zdd = cf * ct * C[C_BM] * (s1 + s2 + s3 + s4) - C[C_G]
    out[0], out[1], out[2], out[3] = zdd, x[0], phdd, x[2]
    out[4], out[5], out[6], out[7] = thdd, x[4], psdd, x[6]


@njit(cache=True)
def _rigid_advance(S, C, rm, w, tmp):
    """`RigidModelStep.advance` of z = S[rm:rm + 12] with w held (RK4 on x, the prefilter exactly)."""
    x = S[rm:rm + 8]
    xu = S[rm + 8:rm + 12]
    uh, u1 = tmp[0:4], tmp[4:8]
    hd, dc = C[C_HALF], C[C_DECAY]
    for i in range(4):
        uh[i] = w[i] + hd * (xu[i] - w[i])
        u1[i] = w[i] + dc * (xu[i] - w[i])
    h = C[C_DT]
    k1, k2, k3, k4, y = tmp[8:16], tmp[16:24], tmp[24:32], tmp[32:40], tmp[40:48]
    _rigid_derivative(C, x, xu, k1)
    for i in range(8):
        y[i] = x[i] + 0.5 * h * k1[i]
    _rigid_derivative(C, y, uh, k2)
    for i in range(8):
        y[i] = x[i] + 0.5 * h * k2[i]
    _rigid_derivative(C, y, uh, k3)
    for i in range(8):
        y[i] = x[i] + h * k3[i]
    _rigid_derivative(C, y, u1, k4)
    h6 = h / 6.0
    for i in range(8):
        x[i] = x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    for i in range(4):
        xu[i] = u1[i]


@njit("i8(f8[::1], f8[::1], f8[:, ::1], i8[::1], f8[:], f8[:], f8[:], f8[:], i8, f8[::1], i8, f8[::1], i8, f8[::1], "
      "f8[::1])", cache=True)
def step_scheme1(S, C, KR, SYM, q, om, pos, vel, measured, sp, sp_status, target, hold, out, work):
    """One control step of the scheme C[C_SCHEME] (1; 2 with the rigid-body reference model; 3)
    (module docstring); returns the CODE_* bits. KR, SYM: the gain
    tables (`gain_tables`); `work`: scratch of `work_size` floats."""
    code = 0
    if measured == 0:
        _measure(S, q, om, pos, vel)
    # target
    if sp_status == TARGET_GIVEN:
        finite = True
        for c in range(4):
            for i in range(5):
                finite = finite and math.isfinite(target[5 * c + i])
        if finite:
            for i in range(20):
                S[TGT + i] = target[i]
    else:
        if sp_status == SP_PACKED and _setpoint_finite(sp):
            for i in range(SP_LEN):
                S[SPG + i] = sp[i]
            code |= CODE_SP_ACCEPTED
        else:
            S[INV_SP] += 1.0
        _setpoint_target(S, C)
    _clamp_target(S, C)
    # the reference at k+1 and the feed-forward
    _generator_step(S, C)
    xrn = work[0:8]
    accn = work[8:12]
    un = work[12:16]
    for c in range(4):
        xrn[2 * c] = S[GV + c]
        xrn[2 * c + 1] = S[GP + c]
        accn[c] = S[GA + c]
    if _inverse(C, xrn, accn, un, S[OR_REF]):
        code |= CODE_INV_SAT
    S[OR_REF] = un[1] + un[3] - un[0] - un[2]
    a, b = C[C_PF_A], C[C_PF_B]
    for i in range(4):
        S[WR + i] = (un[i] - a * S[UR + i]) / b
    # scheduling
    rho = out[8:16]
    for i in range(4):
        rho[i] = S[XU + i]
    rho[4] = math.cos(S[X + 3]) * math.cos(S[X + 5])
    rho[5], rho[6], rho[7] = S[X + 2], S[X + 4], S[X + 6]
    p = work[16:25]
    n_p = int(C[C_N_P])
    if C[C_THRUST_GAIN] != 0.0:
        o1, o2, o3, o4 = rho[0], rho[1], rho[2], rho[3]
        mean = 0.25 * (o1 + o2 + o3 + o4)
        cc = rho[4]
        p[0], p[1], p[2], p[3], p[4] = cc * mean, mean, 0.5 * (o4 - o2), 0.5 * (o1 - o3), 0.25 * (o1 + o3 - o2 - o4)
        p[5], p[6], p[7], p[8] = cc, rho[5], rho[6], rho[7]
    else:
        for i in range(8):
            p[i] = rho[i]
    outside = False
    for j in range(n_p):
        v, lo, hi = p[j], C[C_LOWER + j], C[C_UPPER + j]
        if not (lo <= v <= hi):
            outside = True
            if -math.inf < v < lo:
                v = lo
            elif hi < v < math.inf:
                v = hi
            else:
                v = 0.5 * (lo + hi)
        p[j] = v
    if outside:
        code |= CODE_OUTSIDE
    # the scheme's law: w[k] and the augmented reference it tracked (out[16:28])
    n_int = int(C[C_N_INT])
    n_aug = 12 + n_int
    e = work[25:25 + n_aug]
    fb = work[41:45]
    law = work[48:112]
    w = out[4:8]
    scheme = int(C[C_SCHEME])
    if scheme == 1:  # w = w_ref + K(p) [x - x_ref; xu - u_ref; xi]
        for i in range(8):
            out[16 + i] = S[XR + i]
        for i in range(4):
            out[24 + i] = S[UR + i]
    elif scheme == 2:  # the rigid-body reference model: w = V + K(p) [x - x^; xu - x^u; xi]
        a_des, v = law[0:4], law[4:8]
        _model_acceleration(S, C, RM, a_des)
        if _inverse(C, S[RM:RM + 8], a_des, v, S[OR_LAW]):
            code |= CODE_INV_SAT
        else:
            code &= ~CODE_INV_SAT
        S[OR_LAW] = v[1] + v[3] - v[0] - v[2]
        _hold_if_not_finite(v, S, UR)
        hi = C[C_OMAX]
        for i in range(4):
            c = v[i]
            v[i] = 0.0 if c < 0.0 else hi if c > hi else c
        for i in range(12):
            out[16 + i] = S[RM + i]
    else:  # model matching: w = u_mm + (w_ref - u_ref) + K(p) [x - x_bar; xu - u_mm; xi]
        a_des, u_mm = law[0:4], law[4:8]
        _model_acceleration(S, C, RM, a_des)
        cc = max(out[12], 0.05)
        S[RIN] = C[C_MASS] * (a_des[0] + C[C_G]) / cc
        S[RIN + 1], S[RIN + 2], S[RIN + 3] = C[C_IXX] * a_des[1], C[C_IYY] * a_des[2], C[C_IZZ] * a_des[3]
        if _inverse(C, S[X:X + 8], a_des, u_mm, S[OR_LAW]):
            code |= CODE_INV_SAT
        else:
            code &= ~CODE_INV_SAT
        S[OR_LAW] = u_mm[1] + u_mm[3] - u_mm[0] - u_mm[2]
        for i in range(8):
            out[16 + i] = S[RM + i]
        for i in range(4):
            out[24 + i] = u_mm[i]
    # e = [x - x_r; xu - u_r; xi] with (x_r, u_r) = out[16:28]
    for i in range(8):
        e[i] = S[X + i] - out[16 + i]
    e[7] = _wrap_pi(e[7])
    for i in range(4):
        e[8 + i] = S[XU + i] - out[24 + i]
    for i in range(n_int):
        e[12 + i] = S[XI + i]
    if _feedback(C, KR, SYM, p, e, fb, work[112:]):
        code |= CODE_SCHED_OUTSIDE
    if scheme == 1:
        for i in range(4):
            w[i] = S[WR + i] + fb[i]
    elif scheme == 2:
        for i in range(4):
            w[i] = law[4 + i] + fb[i]
        _rigid_advance(S, C, RM, law[4:8], law[8:64])
    else:
        for i in range(4):
            w[i] = law[4 + i] + (S[WR + i] - S[UR + i]) * 1.0 + fb[i]
        h = C[C_DT]
        for c in range(4):
            S[RM + 2 * c + 1] += S[RM + 2 * c] * h + 0.5 * law[c] * h * h
            S[RM + 2 * c] += law[c] * h
        if S[RM + 7] > math.pi or S[RM + 7] < -math.pi:
            S[RM + 7] = _wrap_pi(S[RM + 7])
    # integrators
    if n_int > 0:
        frozen = hold != 0 or S[SAT] != 0.0
        S[FROZEN] = 1.0 if frozen else 0.0
        if frozen:
            S[FROZEN_STEPS] += 1.0
            code |= CODE_FROZEN
        else:
            h = C[C_DT]
            for k in range(n_int):
                old = S[XI + k]
                v = old + h * e[int(C[C_INT_POS + k])]
                m = C[C_INT_MAX + k]
                if v > m:
                    v = m
                elif v < -m:
                    v = -m
                elif v != v:
                    v = old
                S[XI + k] = v
        for k in range(n_int):
            out[N_OUT_FIXED + k] = S[XI + k]
    # saturate w, advance the prefilter, the command
    _hold_if_not_finite(w, S, WR)
    lim = C[C_WMAX]
    for i in range(4):
        v = w[i]
        w[i] = lim if v > lim else -lim if v < -lim else v
    hi = C[C_OMAX]
    cmd = out[0:4]
    sat = False
    if C[C_MOTOR] != 0.0:
        for i in range(4):
            v = w[i]
            c = 0.0 if v < 0.0 else hi if v > hi else v
            S[LASTCMD + i] = c
            cmd[i] = c
            S[XU + i] = S[XU + i] * a + b * c
    else:
        lead = C[C_LEAD]
        for i in range(4):
            c = S[XU + i] * a + b * w[i]
            xn = 0.0 if c < 0.0 else hi if c > hi else c
            S[XU + i] = xn
            c = (un[i] - S[UR + i]) * lead + xn
            cmd[i] = 0.0 if c < 0.0 else hi if c > hi else c
    for i in range(4):
        if cmd[i] <= 0.0 or cmd[i] >= hi:
            sat = True
    for i in range(4):
        if S[XU + i] <= 0.0 or S[XU + i] >= hi:
            sat = True
    S[SAT] = 1.0 if sat else 0.0
    # shift the reference
    for i in range(8):
        S[XR + i] = xrn[i]
    for i in range(4):
        S[AR + i] = accn[i]
        S[UR + i] = un[i]
    S[STEPS] += 1.0
    return code


# one buffer for everything float of a controller (fewer arguments: each costs ~80 ns per call)
B_S = 0
B_C = B_S + S_LEN
B_SP = B_C + C_LEN
B_TGT = B_SP + SP_LEN
B_OUT = B_TGT + 20
B_WORK = B_OUT + N_OUT_FIXED + 4
F_MEASURED, F_STATUS_SHIFT, F_HOLD = 1, 1, 8  # bits of `step`'s flags


@njit("i8(f8[::1], f8[:, ::1], i8[::1], f8[:], f8[:], f8[:], f8[:], i8)", cache=True)
def step(B, KR, SYM, q, om, pos, vel, flags):
    """`step_scheme1` on one buffer B = [S | C | sp | target | out | work] (offsets B_*), with
    flags = measured | sp_status << 1 | hold << 3."""
    return step_scheme1(B[B_S:B_C], B[B_C:B_SP], KR, SYM, q, om, pos, vel, flags & F_MEASURED, B[B_SP:B_TGT],
                        (flags >> F_STATUS_SHIFT) & 3, B[B_TGT:B_OUT], (flags >> 3) & 1, B[B_OUT:B_WORK],
                        B[B_WORK:])


def buffer_size(kr: np.ndarray, sym: np.ndarray) -> int:
    """Floats of `step`'s buffer for the gain tables `kr`, `sym`."""
    return B_WORK + work_size(kr, sym)


def work_size(kr: np.ndarray, sym: np.ndarray) -> int:
    """Scratch floats `step_scheme1` needs for the gain tables `kr`, `sym`."""
    n_g, n_r = int(sym[0]), int(sym[1])
    return 112 + 2 * 32 + n_g * n_r + n_g * kr.shape[1]


def identity_tables(vertex_gains: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gain tables without symmetry: every vertex its own representative, the identity map."""
    n_v, n_u, n_aug = vertex_gains.shape
    kr = np.ascontiguousarray(vertex_gains.reshape(n_v, n_u * n_aug), dtype=float).copy()
    sym = np.concatenate([[1, n_v], np.arange(n_v), np.arange(n_aug), np.ones(n_aug), np.arange(n_u)])
    return kr, sym.astype(np.int64)


def warm_up() -> None:
    """Load (or compile) the kernels, so that the first flight step is not slow."""
    S = np.zeros(S_LEN)
    C = np.zeros(C_LEN)
    C[C_N_P], C[C_N_A], C[C_N_U], C[C_N_AUG], C[C_PF_B], C[C_ITERS], C[C_SCHEME] = 2, 1, 4, 12, 1.0, 1, 1
    kr, sym = identity_tables(np.zeros((4, 4, 12)))
    v = np.array([1.0, 0.0, 0.0, 0.0])
    measure(S, v, v[:3], v[:3], v[:3])
    generator_step(S, C, np.zeros((4, 5)))
    B = np.zeros(buffer_size(kr, sym))
    B[B_C:B_SP] = C
    step(B, kr, sym, v, v[:3], v[:3], v[:3], 0)
