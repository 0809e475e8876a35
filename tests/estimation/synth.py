"""Sensor samples from an analytic motion with known truth (for the estimator tests).

A `Motion` gives, at time t [s], the attitude q_ned_frd, the body rates, and the NED position,
velocity and acceleration, all consistent (the tests build them in closed form). `fly` turns it
into the HIL samples an autopilot receives: IMU at `imu_hz` (mag and baro at their own rates
inside), GPS at `gps_hz` carrying the solution of `t - gps_latency_s`, each with seeded white
noise and constant biases, and calls the estimator sample by sample.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from autopilot.estimation.samples import GpsSample, ImuSample
from quadrotor.frames import (
    dcm_frd_to_ned,
    geodetic_from_ned,
    quat_from_euler_zyx,
    quat_multiply,
)

G = 9.80665
HOME = (47.397742, 8.545594, 488.0)
MAG_NED = (0.49 * math.cos(math.radians(63.0)) * math.cos(math.radians(2.5)),
           0.49 * math.cos(math.radians(63.0)) * math.sin(math.radians(2.5)),
           0.49 * math.sin(math.radians(63.0)))


@dataclass(frozen=True)
class Truth:
    q_ned_frd: np.ndarray
    omega_frd_rad_s: np.ndarray
    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    accel_ned_m_s2: np.ndarray


Motion = Callable[[float], Truth]


@dataclass(frozen=True)
class Noise:
    gyro_std: float = 0.0
    accel_std: float = 0.0
    gyro_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    accel_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mag_std: float = 0.0
    baro_std: float = 0.0
    gps_pos_std: float = 0.0
    gps_vel_std: float = 0.0


QUIET = Noise(gyro_std=0.001, accel_std=0.02, mag_std=0.001, baro_std=0.05, gps_pos_std=0.3, gps_vel_std=0.05)


def rest(q=(1.0, 0.0, 0.0, 0.0), pos=(0.0, 0.0, 0.0)) -> Motion:
    qq, pp, z = np.array(q, dtype=float), np.array(pos, dtype=float), np.zeros(3)
    return lambda t: Truth(qq, z, pp, z, z)


def constant_rate(omega_frd_rad_s, after_s: float) -> Motion:
    """At rest until `after_s`, then spinning at a constant body rate (in place)."""
    w = np.array(omega_frd_rad_s, dtype=float)

    def motion(t: float) -> Truth:
        tau = max(0.0, t - after_s)
        ang = w * tau
        a = float(np.linalg.norm(ang))
        dq = np.array([1.0, 0, 0, 0]) if a == 0 else np.concatenate([[math.cos(a / 2)], math.sin(a / 2) * ang / a])
        return Truth(dq, w if t >= after_s else np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
    return motion


def coordinated_turn(bank_rad: float, speed_m_s: float, after_s: float, ramp_s: float = 4.0) -> Motion:
    """At rest, then a level circle at `speed_m_s` banked at `bank_rad` (a = g tan φ towards the centre).

    To keep the motion exact and smooth, the first `ramp_s` after `after_s` accelerate straight
    north (level, pitched to make the thrust), reaching the circle's speed; then the circle. Here
    the speed and bank are reached by ramps in the turn itself: yaw rate ψ' = g tan φ(t) / V(t).
    The accelerometer then reads only body-z: the tilt cannot be told from gravity.
    """
    def kin(t: float):
        if t <= after_s:
            return 0.0, 0.0, 0.0, 0.0, 0.0  # phi, phidot, v, vdot, psi
        tau = t - after_s
        if tau < ramp_s:
            s = 0.5 * (1 - math.cos(math.pi * tau / ramp_s))
            sd = 0.5 * math.pi / ramp_s * math.sin(math.pi * tau / ramp_s)
            return bank_rad * s, bank_rad * sd, speed_m_s * s, speed_m_s * sd, None
        return bank_rad, 0.0, speed_m_s, 0.0, None

    # psi(t) by integrating psidot = g tan(phi) / v numerically on a fine grid (tabulated once)
    dt = 1e-3
    grid = np.arange(0.0, 200.0, dt)
    psid = np.zeros_like(grid)
    for i, t in enumerate(grid):
        phi, _, v, _, _ = kin(t)
        psid[i] = G * math.tan(phi) / v if v > 1e-6 else 0.0
    psi_tab = np.concatenate([[0.0], np.cumsum(0.5 * (psid[1:] + psid[:-1]) * dt)])
    pos_n = np.zeros_like(grid)
    pos_e = np.zeros_like(grid)
    vn_tab = np.zeros_like(grid)
    ve_tab = np.zeros_like(grid)
    for i, t in enumerate(grid):
        _, _, v, _, _ = kin(t)
        vn_tab[i], ve_tab[i] = v * math.cos(psi_tab[i]), v * math.sin(psi_tab[i])
    pos_n[1:] = np.cumsum(0.5 * (vn_tab[1:] + vn_tab[:-1]) * dt)
    pos_e[1:] = np.cumsum(0.5 * (ve_tab[1:] + ve_tab[:-1]) * dt)

    def motion(t: float) -> Truth:
        phi, phid, v, vd, _ = kin(t)
        psi = float(np.interp(t, grid, psi_tab))
        psidot = G * math.tan(phi) / v if v > 1e-6 else 0.0
        q = quat_from_euler_zyx(phi, 0.0, psi)
        # body rates for ZYX with theta = 0: p = phi', q = psi' sin(phi), r = psi' cos(phi)
        omega = np.array([phid, psidot * math.sin(phi), psidot * math.cos(phi)])
        cp, sp = math.cos(psi), math.sin(psi)
        vel = np.array([v * cp, v * sp, 0.0])
        acc = np.array([vd * cp - v * psidot * sp, vd * sp + v * psidot * cp, 0.0])
        pos = np.array([float(np.interp(t, grid, pos_n)), float(np.interp(t, grid, pos_e)), 0.0])
        return Truth(q, omega, pos, vel, acc)
    return motion


@dataclass
class Flight:
    """What `fly` recorded: per IMU step the truth and the estimate."""

    time_s: np.ndarray
    truth: list
    estimate: list
    rejections: list


def fly(estimator, motion: Motion, duration_s: float, *, noise: Noise = QUIET, seed: int = 0, imu_hz: float = 250.0,
        mag_hz: float = 100.0, baro_hz: float = 50.0, gps_hz: float = 10.0, gps_latency_s: float = 0.12,
        gps_outage: tuple[float, float] | None = None, hook: Callable | None = None) -> Flight:
    """Feed `estimator` the samples of `motion` for `duration_s`. `hook(k, t, imu, gps)` may return
    replacement (imu, gps) samples (to inject faults)."""
    rng = np.random.default_rng(seed)
    n = int(round(duration_s * imu_hz))
    imu_period_us = int(round(1e6 / imu_hz))
    gps_every = int(round(imu_hz / gps_hz))
    mag_every = int(round(imu_hz / mag_hz))
    baro_every = int(round(imu_hz / baro_hz))
    latency_steps = int(round(gps_latency_s * imu_hz))
    times, truths, estimates, rejections = [], [], [], []
    pending = []
    for k in range(n):
        t_us = k * imu_period_us
        t = t_us * 1e-6
        tr = motion(t)
        r = dcm_frd_to_ned(tr.q_ned_frd)
        f = r.T @ (tr.accel_ned_m_s2 - np.array([0.0, 0.0, G]))
        accel = f + np.array(noise.accel_bias) + rng.normal(0.0, noise.accel_std, 3)
        gyro = tr.omega_frd_rad_s + np.array(noise.gyro_bias) + rng.normal(0.0, noise.gyro_std, 3)
        mag = baro = None
        if k % mag_every == 0:
            mag = tuple(r.T @ np.array(MAG_NED) + rng.normal(0.0, noise.mag_std, 3))
        if k % baro_every == 0:
            baro = HOME[2] - tr.pos_ned_m[2] + rng.normal(0.0, noise.baro_std)
        imu = ImuSample(t_us, tuple(accel), tuple(gyro), mag, baro)
        if k % gps_every == 0:  # the receiver's solution now, delivered `latency` later
            pn, pe, pd = tr.pos_ned_m + np.append(rng.normal(0.0, noise.gps_pos_std, 2), rng.normal(0.0, 2 * noise.gps_pos_std))
            lat, lon, alt = geodetic_from_ned(pn, pe, pd, *HOME)
            vel = tuple(tr.vel_ned_m_s + rng.normal(0.0, noise.gps_vel_std, 3))
            pending.append((k + latency_steps, lat, lon, alt, vel))
        gps = None
        if pending and pending[0][0] <= k:
            _, lat, lon, alt, vel = pending.pop(0)
            if gps_outage is None or not gps_outage[0] <= t < gps_outage[1]:
                gps = GpsSample(t_us, 3, lat, lon, alt, vel, max(noise.gps_pos_std, 0.3), 0.5, 12)
        if hook is not None:
            imu, gps = hook(k, t, imu, gps)
        rej = []
        if gps is not None:
            rej.append(estimator.on_gps(gps))
        if imu is not None:
            rej.append(estimator.on_imu(imu))
        times.append(t)
        truths.append(tr)
        estimates.append(estimator.state)
        rejections.append(rej)
    return Flight(np.array(times), truths, estimates, rejections)


def attitude_error_rad(q_est, q_true) -> float:
    """Angle of the rotation between two attitudes."""
    qe = quat_multiply(np.asarray(q_true) * np.array([1, -1, -1, -1]), np.asarray(q_est))
    return 2.0 * math.atan2(float(np.linalg.norm(qe[1:])), abs(float(qe[0])))


def tilt_error_rad(q_est, q_true) -> float:
    """Angle between the estimated and true body-z axes in NED (roll/pitch error, yaw-free)."""
    ze = dcm_frd_to_ned(np.asarray(q_est))[:, 2]
    zt = dcm_frd_to_ned(np.asarray(q_true))[:, 2]
    return math.acos(max(-1.0, min(1.0, float(ze @ zt))))


def origin_offset_ned(est) -> np.ndarray:
    """Truth-frame position of the estimator's origin (its local frame vs the synth's HOME)."""
    from quadrotor.frames import ned_from_geodetic
    o = est.origin
    return np.array(ned_from_geodetic(o.lat_deg, o.lon_deg, o.alt_amsl_m, *HOME))
