"""The horizontal loop's design check: the cascade of `position_control` closed around the inner
attitude loop's response, its stability margins and its step response (docs/control_schemes.md,
"Horizontal position loop").

Per horizontal axis (the heading rotation makes the axes identical and independent at hover),
with the loop broken at the acceleration demand a_c and G(jw) the inner loop's response from the
demand to the vehicle's acceleration (measured from the closed LPV loop, or the model below):

    (L1) v = a / s, p = a / s^2, a_c = -(K_v + K_i / s)(v + K_p p) - K_d F(s) s v
    (L2) L(jw) = G(jw) e^{-jw T} [ (K_v + K_i / jw)(1 / jw + K_p / (jw)^2) + K_d F(jw) ]
    (L3) F(s) = w_f / (s + w_f), w_f = 2 pi MPC_VELD_LP (the derivative's low-pass), T one period
    (L4) G(s) = (w_a / (s + w_a))^4, w_a = the reference generator's attitude bandwidth (12 rad/s):
         the LPV loop tracks its reference exactly, so the reference generator's critically damped
         4th-order prefilter is the response (measured: within 0.2 deg of phase up to 8 rad/s)

Margins are read off L: phase margin at the gain crossover, gain margin where the phase crosses
-180 deg above the crossover, the gain-reduction margin where it crosses below (the double
integrator with the integrator gives -270 deg at low frequency: the loop is conditionally stable,
so saturation that lowers the loop gain has a margin too), delay margin PM / w_c, peak
sensitivity max |1 / (1 + L)|. Pure numpy/scipy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

from autopilot.navigation.types import PositionGains

ATTITUDE_BANDWIDTH_RAD_S = 12.0  # autopilot.control.limits.ReferenceLimits().attitude_bandwidth_rad_s


def inner_model_response(w_rad_s: np.ndarray, bandwidth_rad_s: float = ATTITUDE_BANDWIDTH_RAD_S) -> np.ndarray:
    """(L4) at the frequencies `w_rad_s` (1-D)."""
    w = np.asarray(w_rad_s, dtype=float)
    if w.ndim != 1 or not np.all(w > 0):
        raise ValueError("w_rad_s must be a 1-D array of positive frequencies")
    return (bandwidth_rad_s / (1j * w + bandwidth_rad_s)) ** 4


def loop_response(w_rad_s: np.ndarray, inner: np.ndarray, gains: PositionGains, period_s: float) -> np.ndarray:
    """(L2): the open loop at the acceleration demand, with the inner response `inner` (same shape
    as `w_rad_s`) and one control period of delay."""
    w = np.asarray(w_rad_s, dtype=float)
    g = np.asarray(inner, dtype=complex)
    if w.shape != g.shape or w.ndim != 1:
        raise ValueError(f"w_rad_s {w.shape} and inner {g.shape} must be 1-D of the same length")
    s = 1j * w
    wf = 2.0 * math.pi * gains.veld_lp_hz
    c = ((gains.vel_p_1_s + gains.vel_i_1_s2 / s) * (1.0 / s + gains.xy_p_1_s / s ** 2)
         + gains.vel_d_s * wf / (s + wf))
    return g * np.exp(-s * period_s) * c


@dataclass(frozen=True)
class LoopMargins:
    """phase_margin_deg at crossover_rad_s; gain_margin_db (upper, inf if none), gain_reduction_db
    (how much the loop gain may drop, inf if none), delay_margin_s, peak_sensitivity."""

    phase_margin_deg: float
    crossover_rad_s: float
    gain_margin_db: float
    gain_reduction_db: float
    delay_margin_s: float
    peak_sensitivity: float


def margins(w_rad_s: np.ndarray, loop: np.ndarray) -> LoopMargins:
    """The margins of the open loop `loop` sampled at increasing `w_rad_s` (module docstring).
    Raises ValueError unless the magnitude crosses 1 exactly once (one crossover)."""
    w = np.asarray(w_rad_s, dtype=float)
    L = np.asarray(loop, dtype=complex)
    if w.shape != L.shape or w.ndim != 1 or np.any(np.diff(w) <= 0):
        raise ValueError("w_rad_s must be increasing and match loop")
    mag = np.abs(L)
    phase = np.degrees(np.unwrap(np.angle(L)))
    phase -= 360.0 * np.ceil(phase[0] / 360.0)  # the low-frequency phase in (-360, 0]
    cross = np.where(np.diff(np.sign(mag - 1.0)) != 0)[0]
    if len(cross) != 1:
        raise ValueError(f"the loop gain crosses 1 {len(cross)} times; margins need one crossover")
    i = cross[0]
    t = (1.0 - mag[i]) / (mag[i + 1] - mag[i])
    wc = float(w[i] + t * (w[i + 1] - w[i]))
    pm = float(180.0 + phase[i] + t * (phase[i + 1] - phase[i]))
    upper, lower = math.inf, math.inf
    for j in np.where(np.diff(np.sign(phase + 180.0)) != 0)[0]:
        gm = -20.0 * math.log10(float(mag[j]))
        if w[j] > wc:
            upper = min(upper, gm)
        else:
            lower = min(lower, -gm)
    return LoopMargins(pm, wc, upper, lower, math.radians(pm) / wc, float(np.max(1.0 / np.abs(1.0 + L))))


def step_response(gains: PositionGains, duration_s: float = 15.0, n: int = 3000,
                  bandwidth_rad_s: float = ATTITUDE_BANDWIDTH_RAD_S) -> tuple[np.ndarray, np.ndarray]:
    """The position's response to a unit position step of the setpoint through the linear cascade
    with the model (L4) (no delay, no derivative filter: they move the overshoot by < 0.5 %)."""
    wa = bandwidth_rad_s
    g_num, g_den = [wa ** 4], np.poly([-wa] * 4)
    kp, kv, ki, kd = gains.xy_p_1_s, gains.vel_p_1_s, gains.vel_i_1_s2, gains.vel_d_s
    # p [s^3 / G + (K_v s + K_i)(s + K_p) + K_d s^3] = (K_v s + K_i) K_p p_sp   ((L1) times s^3 / G)
    reference = np.polymul([kv, ki], [kp])
    feedback = np.polyadd(np.polymul([kv, ki], [1.0, kp]), [kd, 0.0, 0.0, 0.0])
    num = np.polymul(g_num, reference)
    den = np.polyadd(np.polymul(g_den, [1.0, 0.0, 0.0, 0.0]), np.polymul(g_num, feedback))
    t = np.linspace(0.0, duration_s, n)
    t, y = signal.step((num, den), T=t)
    return t, y
