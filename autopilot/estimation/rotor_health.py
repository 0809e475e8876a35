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

Pure: values in, `RotorHealth` out; it runs on plain floats (a few µs per step).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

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


class RotorMonitor:
    """Parameters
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
