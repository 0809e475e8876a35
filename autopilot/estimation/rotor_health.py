"""Rotor failure detection from the residuals of the vehicle model (docs/safety.md).

Every control step the monitor compares the wrench the commanded rotor speeds should produce with
the wrench the sensors show:

    predicted   O_i' = (c_i - O_i) / tau            the rotors' first-order lag on the command c_i
                [T, tx, ty, tz] = M [O_1², ..., O_4²]           (M the mixer, docs/conventions.md §2)
    measured    T = -m f_z                                      (specific force along body z)
                tau = I w' + w x (I w + h),   h = (0, 0, J_TP Or) (Newton–Euler, w the body rates)

with w' the derivative of the body rates low-pass filtered at `cutoff_hz`, and the prediction
filtered by the same filter so both are delayed alike. The residual r = predicted - measured,
each row scaled by its hover value (m g for thrust, b l O_hover² for the torques, d O_hover² for
yaw), is tested against the four single-rotor hypotheses "rotor j lost a fraction k_j of its
thrust": r ≈ k_j a_j, a_j = M[:, j] O_j² (scaled alike), least squares k_j = a_j·r / a_j·a_j.
The best-fitting rotor is reported failed when its k_j exceeds `loss_threshold`, the hypothesis
explains most of the residual (fit error below `fit_ratio` of |r|), and both hold for `hold_s`.
A loss spread over all rotors (mass or thrust-coefficient mismatch) or a torque residual without
the thrust loss that goes with it (inertia mismatch) fits no single rotor and is not a failure.

Pure: values in, `RotorHealth` out. `RotorMonitor` is the per-step form: the same arithmetic
compiled with numba (`_rotor_step`, its state in one float64 array; no fast-math, so every
operation is the IEEE one the reference does, unrolled, in the same order: bit-identical results),
with the structurally zero signature entries (rotor 1 and 3 make no roll torque, 2 and 4 no pitch
torque) held at their constant value instead of being filtered, and the verdict built into a
`RotorHealth` only when it is read. `RotorMonitorReference` is the readable form written as the equations above; a test runs
both on random input sequences (tests/estimation/test_rotor_health_fast.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from autopilot.estimation.kernel_entry import entry_point
from quadrotor.airframe import VehicleParams


@dataclass(frozen=True)
class RotorHealth:
    """The monitor's verdict. `loss` is each rotor's thrust-loss estimate under its own hypothesis
    (0 healthy, 1 lost); `failed_rotor` is 1..4 once a failure is confirmed, else None."""

    loss: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    best_rotor: int | None = None
    fit_error: float = 0.0
    residual: float = 0.0
    failed_rotor: int | None = None


class _RotorModel:
    """The monitor's constants from the vehicle model.

    Parameters
    ----------
    vehicle : the autopilot's model of the vehicle (mass, inertia, b, d, l, J_TP, motor lag)
    dt_s : the control period [s]
    cutoff_hz : the low-pass filter of rates, their derivative and the prediction
    loss_threshold, fit_ratio, hold_s : the detection rule (module docstring)
    """

    def __init__(self, vehicle: VehicleParams, dt_s: float, cutoff_hz: float = 8.0, loss_threshold: float = 0.35,
                 fit_ratio: float = 0.5, hold_s: float = 0.08) -> None:
        if not (dt_s > 0 and cutoff_hz > 0):
            raise ValueError("dt_s and cutoff_hz must be positive")
        v = vehicle
        self._m, self._g = v.mass_kg, v.gravity_m_s2
        self._ixx, self._iyy, self._izz, self._jtp = v.ixx_kg_m2, v.iyy_kg_m2, v.izz_kg_m2, v.j_tp_n_m_s2
        self._b, self._bl, self._d = v.thrust_coeff_n_s2, v.thrust_coeff_n_s2 * v.arm_length_m, v.drag_coeff_n_m_s2
        self._beta = math.exp(-dt_s / v.motor_tau_s) if v.motor_tau_s > 0 else 0.0
        hover_sq = v.hover_omega_rad_s ** 2
        self._scale = (1.0 / (self._m * self._g), 1.0 / (self._bl * hover_sq), 1.0 / (self._bl * hover_sq),
                       1.0 / (self._d * hover_sq))
        self._dt = dt_s
        self._alpha = 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * dt_s)  # first-order low pass per step
        self._loss_threshold, self._fit_ratio = loss_threshold, fit_ratio
        self._hold_steps = max(1, int(round(hold_s / dt_s)))
        self.reset()

    def reset(self, rotor_omega_rad_s: tuple[float, ...] | None = None) -> None:
        raise NotImplementedError


# the per-step form's state: one float64 array (index names below); the constants after the state
_O = 0  # 0..3: the rotor speeds over the period [rad/s]
_STARTED = 4  # 1.0 once the filters started (on the first sample)
_WF = 5  # 5..7: filtered body rates
_PRED = 8  # 8..11: filtered prediction
_MEAS0 = 12  # filtered thrust (the torques are not filtered again: module docstring)
_AF = 13  # 13..24: the filtered single-rotor signatures a_j without their zero entries (rotor 1, 3:
# no roll torque; 2, 4: no pitch torque): (thrust, torque, yaw) of each
_STREAK_ROTOR = 25  # 0..3, -1: none
_STREAK = 26
_LOSS = 27  # 27..30: each rotor's loss estimate at the last sample
_BEST = 31  # 0..3, -1: none
_BEST_ERR = 32
_R_NORM = 33
_FAILED = 34  # 1..4, 0: none
_N_STATE = 35
# constants (set once per monitor)
_BETA, _B, _BL, _D, _ALPHA, _DT, _IXX, _IYY, _IZZ, _JTP, _MASS = range(_N_STATE, _N_STATE + 11)
_SCALE = _N_STATE + 11  # 4 entries
_ZERO_X, _ZERO_Y = _N_STATE + 15, _N_STATE + 16  # the zero signature entries scaled (0 * scale)
_LOSS_THRESHOLD, _FIT_RATIO, _HOLD_STEPS, _TWO = _N_STATE + 17, _N_STATE + 18, _N_STATE + 19, _N_STATE + 20
_N = _N_STATE + 21


@njit(cache=True)
def _fit(x0, x1, x2, x3, r0, r1, r2, r3, two):
    """One hypothesis: the least-squares loss k = a·r / a·a of signature a for residual r, and the
    fit error |r - k a| (each sum in the reference's order: from 0.0, term by term; the squares of
    the error as the reference's `** 2`, the C library's pow with a run-time exponent `two` = 2.0,
    which the compiler cannot turn into a product: pow(x, 2) and x * x differ in the last bit for
    about one x in a thousand)."""
    aa = x0 * x0 + x1 * x1 + x2 * x2 + x3 * x3
    k = (0.0 + x0 * r0 + x1 * r1 + x2 * r2 + x3 * r3) / aa if aa > 1e-12 else 0.0
    return k, math.sqrt((r0 - k * x0) ** two + (r1 - k * x1) ** two + (r2 - k * x2) ** two + (r3 - k * x3) ** two)


@njit("int64(float64[::1], float64, float64, float64, float64, float64, float64, float64, float64, float64)",
      cache=True)
def _rotor_step(s, u0, u1, u2, u3, command_scale, w0, w1, w2, fz):
    """One sample of the per-step form on its state array `s` (layout above): the commands
    u_j * command_scale [rad/s], the body rates w and the specific force fz. Returns the failed
    rotor (1..4) or 0, or -1 when the verdict is left as it was (a non-finite sample; the first
    sample, on which the filters start). The reference's arithmetic, unrolled, in its order
    (bit-identical)."""
    c0, c1, c2, c3 = u0 * command_scale, u1 * command_scale, u2 * command_scale, u3 * command_scale
    # the reference's sum(c) + sum(w) + fz, in its order
    if not math.isfinite((0.0 + c0 + c1 + c2 + c3) + (0.0 + w0 + w1 + w2) + fz):
        return -1
    beta = s[_BETA]
    gb = 1.0 - beta
    o0 = beta * s[0] + gb * c0  # the rotors over the period, under the command
    o1 = beta * s[1] + gb * c1
    o2 = beta * s[2] + gb * c2
    o3 = beta * s[3] + gb * c3
    s[0], s[1], s[2], s[3] = o0, o1, o2, o3
    s0, s1, s2, s3 = o0 * o0, o1 * o1, o2 * o2, o3 * o3
    b, bl, d = s[_B], s[_BL], s[_D]
    nbl, nd = -bl, -d
    p0, p1, p2, p3 = b * (s0 + s1 + s2 + s3), bl * (s3 - s1), bl * (s0 - s2), d * (s0 + s2 - s1 - s3)
    # the signatures' non-zero entries: rotor 1 (b s0, 0, bl s0, d s0), 2 (b s1, -bl s1, 0, -d s1),
    # 3 (b s2, 0, -bl s2, d s2), 4 (b s3, bl s3, 0, -d s3)
    t0, t1, t2, t3, t4, t5 = b * s0, bl * s0, d * s0, b * s1, nbl * s1, nd * s1
    t6, t7, t8, t9, t10, t11 = b * s2, nbl * s2, d * s2, b * s3, bl * s3, nd * s3
    if s[_STARTED] == 0.0:  # first sample: the filters start on it
        s[_STARTED] = 1.0
        s[_WF], s[_WF + 1], s[_WF + 2] = w0, w1, w2
        s[_PRED], s[_PRED + 1], s[_PRED + 2], s[_PRED + 3] = p0, p1, p2, p3
        s[_MEAS0] = p0
        s[_AF], s[_AF + 1], s[_AF + 2], s[_AF + 3], s[_AF + 4], s[_AF + 5] = t0, t1, t2, t3, t4, t5
        s[_AF + 6], s[_AF + 7], s[_AF + 8], s[_AF + 9], s[_AF + 10], s[_AF + 11] = t6, t7, t8, t9, t10, t11
        return -1
    al, dt = s[_ALPHA], s[_DT]
    v0, v1, v2 = s[_WF], s[_WF + 1], s[_WF + 2]
    f0, f1, f2 = v0 + al * (w0 - v0), v1 + al * (w1 - v1), v2 + al * (w2 - v2)
    s[_WF], s[_WF + 1], s[_WF + 2] = f0, f1, f2
    ixx, iyy, izz = s[_IXX], s[_IYY], s[_IZZ]
    h = s[_JTP] * (o1 + o3 - o0 - o2)
    lx, ly, lz = ixx * f0, iyy * f1, izz * f2 + h
    m0 = s[_MEAS0]
    m0 = m0 + al * (-s[_MASS] * fz - m0)
    s[_MEAS0] = m0
    m1 = ixx * ((f0 - v0) / dt) + (f1 * lz - f2 * ly)
    m2 = iyy * ((f1 - v1) / dt) + (f2 * lx - f0 * lz)
    m3 = izz * ((f2 - v2) / dt) + (f0 * ly - f1 * lx)
    q0, q1, q2, q3 = s[_PRED], s[_PRED + 1], s[_PRED + 2], s[_PRED + 3]
    q0, q1, q2, q3 = q0 + al * (p0 - q0), q1 + al * (p1 - q1), q2 + al * (p2 - q2), q3 + al * (p3 - q3)
    s[_PRED], s[_PRED + 1], s[_PRED + 2], s[_PRED + 3] = q0, q1, q2, q3
    a0, a1, a2, a3 = s[_AF], s[_AF + 1], s[_AF + 2], s[_AF + 3]
    a4, a5, a6, a7 = s[_AF + 4], s[_AF + 5], s[_AF + 6], s[_AF + 7]
    a8, a9, a10, a11 = s[_AF + 8], s[_AF + 9], s[_AF + 10], s[_AF + 11]
    a0, a1, a2, a3 = a0 + al * (t0 - a0), a1 + al * (t1 - a1), a2 + al * (t2 - a2), a3 + al * (t3 - a3)
    a4, a5, a6, a7 = a4 + al * (t4 - a4), a5 + al * (t5 - a5), a6 + al * (t6 - a6), a7 + al * (t7 - a7)
    a8, a9, a10, a11 = a8 + al * (t8 - a8), a9 + al * (t9 - a9), a10 + al * (t10 - a10), a11 + al * (t11 - a11)
    s[_AF], s[_AF + 1], s[_AF + 2], s[_AF + 3] = a0, a1, a2, a3
    s[_AF + 4], s[_AF + 5], s[_AF + 6], s[_AF + 7] = a4, a5, a6, a7
    s[_AF + 8], s[_AF + 9], s[_AF + 10], s[_AF + 11] = a8, a9, a10, a11
    # the judgement (the reference's _judge), each sum in the reference's order
    k0, k1, k2, k3 = s[_SCALE], s[_SCALE + 1], s[_SCALE + 2], s[_SCALE + 3]
    r0, r1, r2, r3 = (q0 - m0) * k0, (q1 - m1) * k1, (q2 - m2) * k2, (q3 - m3) * k3
    r_norm = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2 + r3 * r3)
    zx, zy, two = s[_ZERO_X], s[_ZERO_Y], s[_TWO]
    l0, e0 = _fit(a0 * k0, zx, a1 * k2, a2 * k3, r0, r1, r2, r3, two)
    l1, e1 = _fit(a3 * k0, a4 * k1, zy, a5 * k3, r0, r1, r2, r3, two)
    l2, e2 = _fit(a6 * k0, zx, a7 * k2, a8 * k3, r0, r1, r2, r3, two)
    l3, e3 = _fit(a9 * k0, a10 * k1, zy, a11 * k3, r0, r1, r2, r3, two)
    best, best_err, best_loss = -1, math.inf, 0.0  # the first best fit (a NaN error fits nothing)
    if e0 < best_err:
        best, best_err, best_loss = 0, e0, l0
    if e1 < best_err:
        best, best_err, best_loss = 1, e1, l1
    if e2 < best_err:
        best, best_err, best_loss = 2, e2, l2
    if e3 < best_err:
        best, best_err, best_loss = 3, e3, l3
    suspect = best >= 0 and best_loss > s[_LOSS_THRESHOLD] and best_err < s[_FIT_RATIO] * r_norm
    if suspect and s[_STREAK_ROTOR] == best:
        s[_STREAK] += 1.0
    elif suspect:
        s[_STREAK_ROTOR], s[_STREAK] = best, 1.0
    else:
        s[_STREAK_ROTOR], s[_STREAK] = -1.0, 0.0
    failed = int(s[_FAILED])
    if failed == 0 and s[_STREAK] >= s[_HOLD_STEPS]:
        failed = best + 1
        s[_FAILED] = failed
    s[_LOSS], s[_LOSS + 1], s[_LOSS + 2], s[_LOSS + 3] = l0, l1, l2, l3
    s[_BEST], s[_BEST_ERR], s[_R_NORM] = best, best_err, r_norm
    return failed


_rotor_step_entry = entry_point(_rotor_step)


def warm_up() -> None:
    """Compile (or load from the cache) the per-step kernel (stack/compiled.py)."""
    RotorMonitor(VehicleParams(), 0.004).step((400.0,) * 4, (0.0, 0.0, 0.0), (0.0, 0.0, -9.8))


class RotorMonitor(_RotorModel):
    """The per-step form (module docstring): the reference's arithmetic compiled (`_rotor_step`,
    its state in one float64 array). `update` returns the verdict; `step` does the same work and
    returns only the failed rotor (1..4 or None), leaving `health` to be built when read."""

    def reset(self, rotor_omega_rad_s: tuple[float, ...] | None = None) -> None:
        """Start over (e.g. at arming) with the rotors at `rotor_omega_rad_s` (default: stopped)."""
        o = list(rotor_omega_rad_s) if rotor_omega_rad_s is not None else [0.0] * 4
        s = np.zeros(_N)
        s[_O:_O + 4] = [float(x) for x in o[:4]]
        s[_STREAK_ROTOR], s[_BEST] = -1.0, -1.0
        s[_BETA], s[_B], s[_BL], s[_D], s[_ALPHA], s[_DT] = self._beta, self._b, self._bl, self._d, self._alpha, self._dt
        s[_IXX], s[_IYY], s[_IZZ], s[_JTP], s[_MASS] = self._ixx, self._iyy, self._izz, self._jtp, self._m
        s[_SCALE:_SCALE + 4] = self._scale
        s[_ZERO_X], s[_ZERO_Y] = 0.0 * self._scale[1], 0.0 * self._scale[2]
        s[_LOSS_THRESHOLD], s[_FIT_RATIO], s[_HOLD_STEPS], s[_TWO] = (self._loss_threshold, self._fit_ratio,
                                                                      self._hold_steps, 2.0)
        self._s = s
        self._failed: int | None = None  # 1..4 (the kernel's verdict, kept as a Python value)
        self._health: RotorHealth | None = RotorHealth()

    @property
    def health(self) -> RotorHealth:
        """The verdict of the last sample (built on first read after it)."""
        h = self._health
        if h is None:
            v = self._s[_LOSS:_R_NORM + 1].tolist()
            best = int(v[4])
            h = self._health = RotorHealth((v[0], v[1], v[2], v[3]), None if best < 0 else best + 1, v[5], v[6],
                                           self._failed)
        return h

    @property
    def failed_rotor(self) -> int | None:
        return self._failed

    def loss(self, rotor: int) -> float:
        """Rotor `rotor`'s (1..4) thrust-loss estimate at the last sample."""
        return float(self._s[_LOSS + rotor - 1])

    def update(self, command_rad_s, omega_frd_rad_s, specific_force_frd_m_s2) -> RotorHealth:
        """One control period: `command_rad_s` the rotor speeds commanded for the period that just
        ended, `omega_frd_rad_s` the body rates and `specific_force_frd_m_s2` the accelerometer at
        its end. Non-finite inputs leave the verdict as it was."""
        self.step(command_rad_s, omega_frd_rad_s, specific_force_frd_m_s2)
        return self.health

    def step(self, command_rad_s, omega_frd_rad_s, specific_force_frd_m_s2) -> int | None:
        """`update` without building the verdict: returns the failed rotor (1..4) or None."""
        c0, c1, c2, c3 = command_rad_s
        w0, w1, w2 = omega_frd_rad_s
        return self.step_scaled(float(c0), float(c1), float(c2), float(c3), 1.0, float(w0), float(w1), float(w2),
                                float(specific_force_frd_m_s2[2]))

    def step_scaled(self, u0: float, u1: float, u2: float, u3: float, command_scale: float, w0: float, w1: float,
                    w2: float, fz: float) -> int | None:
        """`step` on plain floats, the commands u_j * command_scale [rad/s] (the vehicle's
        normalised commands and omega_max; u * 1.0 is u, bit for bit)."""
        failed = _rotor_step_entry(self._s, u0, u1, u2, u3, command_scale, w0, w1, w2, fz)
        if failed >= 0:  # a new verdict
            if failed:
                self._failed = failed
            self._health = None
        return self._failed


class RotorMonitorReference(_RotorModel):
    """The readable form: the module docstring's equations as written (lists, sums, one loop per
    hypothesis). `RotorMonitor` gives the same verdicts, bit for bit."""

    def reset(self, rotor_omega_rad_s: tuple[float, ...] | None = None) -> None:
        """Start over (e.g. at arming) with the rotors at `rotor_omega_rad_s` (default: stopped)."""
        self._o = list(rotor_omega_rad_s) if rotor_omega_rad_s is not None else [0.0] * 4
        self._w_f: list[float] | None = None  # filtered body rates
        self._wdot_f = [0.0, 0.0, 0.0]
        self._pred_f = [0.0, 0.0, 0.0, 0.0]
        self._meas_f = [0.0, 0.0, 0.0, 0.0]
        self._a_f = [[0.0] * 4 for _ in range(4)]  # filtered single-rotor signatures a_j
        self._streak_rotor: int | None = None
        self._streak = 0
        self.health = RotorHealth()

    def update(self, command_rad_s, omega_frd_rad_s, specific_force_frd_m_s2) -> RotorHealth:
        """One control period: `command_rad_s` the rotor speeds commanded for the period that just
        ended, `omega_frd_rad_s` the body rates and `specific_force_frd_m_s2` the accelerometer at
        its end. Non-finite inputs leave the verdict as it was."""
        c = [float(v) for v in command_rad_s]
        w = [float(v) for v in omega_frd_rad_s]
        fz = float(specific_force_frd_m_s2[2])
        if not math.isfinite(sum(c) + sum(w) + fz):
            return self.health
        beta, al = self._beta, self._alpha
        o = self._o
        for i in range(4):  # the rotors over the period, under the command
            o[i] = beta * o[i] + (1.0 - beta) * c[i]
        sq = [x * x for x in o]
        b, bl, d = self._b, self._bl, self._d
        pred = (b * (sq[0] + sq[1] + sq[2] + sq[3]), bl * (sq[3] - sq[1]), bl * (sq[0] - sq[2]),
                d * (sq[0] + sq[2] - sq[1] - sq[3]))
        signatures = ((b * sq[0], 0.0, bl * sq[0], d * sq[0]), (b * sq[1], -bl * sq[1], 0.0, -d * sq[1]),
                      (b * sq[2], 0.0, -bl * sq[2], d * sq[2]), (b * sq[3], bl * sq[3], 0.0, -d * sq[3]))
        if self._w_f is None:  # first sample: the filters start on it
            self._w_f = list(w)
            self._pred_f = list(pred)
            self._meas_f = list(pred)
            self._a_f = [list(a) for a in signatures]
            return self.health
        wf_prev = self._w_f
        wf = [p + al * (x - p) for p, x in zip(wf_prev, w)]
        self._w_f = wf
        wdot = [(x - p) / self._dt for x, p in zip(wf, wf_prev)]
        ixx, iyy, izz = self._ixx, self._iyy, self._izz
        h = self._jtp * (o[1] + o[3] - o[0] - o[2])
        lx, ly, lz = ixx * wf[0], iyy * wf[1], izz * wf[2] + h
        meas = (-self._m * fz,
                ixx * wdot[0] + (wf[1] * lz - wf[2] * ly),
                iyy * wdot[1] + (wf[2] * lx - wf[0] * lz),
                izz * wdot[2] + (wf[0] * ly - wf[1] * lx))
        # the torques come from the filtered rates (the filter's delay is in them); the thrust and
        # the prediction are filtered here so that every row carries the same delay
        self._meas_f = [self._meas_f[0] + al * (meas[0] - self._meas_f[0]), meas[1], meas[2], meas[3]]
        self._pred_f = [p + al * (x - p) for p, x in zip(self._pred_f, pred)]
        self._a_f = [[p + al * (x - p) for p, x in zip(pa, a)] for pa, a in zip(self._a_f, signatures)]
        return self._judge()

    def _judge(self) -> RotorHealth:
        s = self._scale
        r = [(p - m) * k for p, m, k in zip(self._pred_f, self._meas_f, s)]
        r_norm = math.sqrt(sum(x * x for x in r))
        losses, best, best_err = [], None, math.inf
        for j, a in enumerate(self._a_f):
            a = [x * k for x, k in zip(a, s)]
            aa = sum(x * x for x in a)
            k_j = sum(x * y for x, y in zip(a, r)) / aa if aa > 1e-12 else 0.0
            err = math.sqrt(sum((y - k_j * x) ** 2 for x, y in zip(a, r)))
            losses.append(k_j)
            if err < best_err:
                best, best_err = j, err
        suspect = (best is not None and losses[best] > self._loss_threshold
                   and best_err < self._fit_ratio * r_norm)
        if suspect and self._streak_rotor == best:
            self._streak += 1
        else:
            self._streak_rotor, self._streak = (best if suspect else None), (1 if suspect else 0)
        failed = self.health.failed_rotor
        if failed is None and self._streak >= self._hold_steps:
            failed = best + 1
        self.health = RotorHealth(tuple(losses), None if best is None else best + 1, best_err, r_norm, failed)
        return self.health
