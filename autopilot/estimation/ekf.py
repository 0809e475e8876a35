"""The EKF2-like estimator (`LPV_EST = 1`): IMU prediction at a delayed fusion horizon, baro height,
GPS position and velocity, magnetic heading; an output predictor brings the estimate to the newest
IMU sample (docs/estimation.md).

This module is the filter's logic around the arithmetic of `ekf_fast` (or its readable twin
`ekf_core`): sample sanity checks, the IMU ring and the observation queues of the delayed
horizon, initial alignment, the GPS start checks and the origin, innovation gates, resets,
constant-position fusion without GPS, and `health()`. It stays one module because those pieces
share the filter's clocks and flags; the measurement models are in `ekf_models`.

Timing: an observation's time is its arrival minus its delay parameter (EKF2_GPS_DELAY, ...).
The filter state lives at the horizon t_now - max(delays); every IMU sample older than that is
predicted and every observation with a time at or before the horizon is fused there. The output
(`state`) is the horizon state propagated through the IMU samples still buffered.
(Past 500 lines: the filter's shell — sample checks, the delayed horizon, the fusion and reset
rules of each sensor, health — is one unit; the algebra is in `ekf_core` / `ekf_fast`, the models
in `ekf_models`.)
"""
from __future__ import annotations

import dataclasses
import math
from collections import deque

import numpy as np

from autopilot.estimation import ekf_core, ekf_fast
from autopilot.estimation.ekf_config import EkfConfig
from autopilot.estimation.ekf_fast import (
    DO_BARO,
    DO_FINISH,
    DO_MAG,
    OBS_FUSED,
    OBS_GATED,
    OBS_NONE,
    STEP_AT_BARO,
    STEP_DONE,
)
from autopilot.estimation.ekf_models import (
    I_POS,
    I_VEL,
    heading_model,
    quat_from_euler,
    test_ratio,
    tilt_from_accel,
    yaw_from_mag,
)
from autopilot.estimation.interface import EstimatorHealth
from autopilot.estimation.samples import (
    GpsSample,
    ImuSample,
    SampleRejection,
    TruthSample,
)
from quadrotor.frames import GeodeticOrigin, ned_from_geodetic
from quadrotor.state import VehicleState

G = ekf_core.G_M_S2
# sensor plausibility (a wider range than the ICM-42688-P's ±16 g / ±2000 °/s is not a real reading)
# beyond a flight-controller IMU's range (+-24 g, +-2000 deg/s saturate: a value past them is garbage)
ACCEL_MAX_M_S2 = 30.0 * G
GYRO_MAX_RAD_S = math.radians(2500.0)
MAG_NORM_RANGE_GAUSS = (0.05, 2.0)
BARO_RANGE_M = (-500.0, 12000.0)
GPS_SPEED_MAX_M_S = 300.0  # HIL_GPS carries int16 cm/s (327 m/s)
DT_NOMINAL_S, DT_MAX_S = 0.004, 0.05  # first sample's dt; larger gaps are predicted over DT_MAX_S
ALIGN_TIME_S = 1.0  # IMU time averaged at rest for the tilt alignment
GPS_LOST_S = 1.0  # no GPS fused for this long: horizontal aiding lost (flags drop)
GPS_RESET_S = 1.0  # GPS refused by its gates for this long while good: reset to it
BARO_RESET_S = 5.0  # baro refused for this long: height reset to it
FAKE_POS_PERIOD_S = 0.2  # constant-position fusion rate without GPS
FAKE_POS_PERIOD_US = FAKE_POS_PERIOD_S * 1e6
GPS_LOST_US = GPS_LOST_S * 1e6
FAKE_POS_AT_REST_M = 0.5  # its noise before the first GPS use (vehicle on the ground)
FAKE_POS_GATE = 3.0  # its innovation gate [SD]
STUCK_S = 0.05  # identical mag/baro readings for this long while moving: stuck
GPS_STUCK_S = 1.0  # an identical GPS solution (position and velocity) for this long while its velocity is not zero
# a measurement refused until its reset is due is reset to only if its innovations were steady
# over the refusal (a shifted sensor); garbage jumps and is never reset to
BARO_STEADY_M = 1.0
GPS_STEADY_M = 5.0
GPS_JUMP_M = 20.0  # a solution this far from where the previous one and its velocity put it: refused
RATIO_MEMORY_S = 1.0  # `converged` needs no failed gate within this time
# initial standard deviations (PX4's switch-on values where it has them)
INIT_TILT_RAD, INIT_YAW_RAD = 0.05, 0.1
INIT_VEL_M_S, INIT_POS_M = 0.5, 0.5
INIT_GYRO_BIAS_RAD_S, INIT_ACCEL_BIAS_M_S2 = 0.1, 0.2
# converged when the standard deviations are below these
CONV_TILT_RAD, CONV_YAW_RAD, CONV_VEL_M_S, CONV_HGT_M = math.radians(3.0), math.radians(5.0), 0.5, 1.0  # tilt: PX4 tilt_align


def _var_bounds() -> np.ndarray:
    lo = np.array([1e-12] * 3 + [1e-8] * 3 + [1e-8] * 3 + [1e-14] * 3 + [1e-12] * 3)
    hi = np.array([1.0] * 3 + [1e6] * 3 + [1e6] * 3 + [INIT_GYRO_BIAS_RAD_S ** 2] * 3 + [INIT_ACCEL_BIAS_M_S2 ** 2] * 3)
    return np.vstack([lo, hi])


class Ekf:
    """Implements `autopilot.estimation.interface.Estimator`.

    Parameters
    ----------
    config : the EKF2 settings (`EkfConfig.from_params(...)` from parameters)
    fast : use the numba kernels (`ekf_fast`) and, for an IMU sample that advances the horizon by
        at most one row with at most one baro and one mag reading due there (every sample in
        flight), the one-call `ekf_fast.sample_step` (prediction, baro and mag fusion, output
        predictor); False runs the readable shell on `ekf_core` (same results, to rounding)

    `on_imu` returns None when the IMU part of the sample was used (a refused mag or baro reading
    in it is counted in `health().rejected_samples` only); `on_gps` returns None when the sample
    was queued for fusion: its gate decision comes at the horizon and is counted the same way.
    """

    def __init__(self, config: EkfConfig = EkfConfig(), *, fast: bool = True) -> None:
        self.config = c = config
        self._k = ekf_fast if fast else ekf_core
        self._fused = fast  # the one-call path of `_step_fused` (bit-identical to the shell on ekf_fast)
        if fast:
            ekf_fast.warm_up()
            self._sample_step = ekf_fast.sample_step_entry()
        self._gps_delay_us = int(round(c.gps_delay_s * 1e6))
        self._baro_delay_us = int(round(c.baro_delay_s * 1e6))
        self._mag_delay_us = int(round(c.mag_delay_s * 1e6))
        self._horizon_us = max(self._gps_delay_us, self._baro_delay_us, self._mag_delay_us)
        cap = self._horizon_us // 1000 + 8  # up to 1 kHz IMU over the horizon
        self._buf = np.zeros((cap, 8))
        self._rcache = np.full((cap, 8), -1.0)  # the output predictor's per-row cache (ekf_fast._propagate_cached)
        self._head = 0
        self._count = 0
        self._times: deque = deque()  # the ring's row times [µs] (ints), oldest first
        self._noise = np.array([c.gyro_noise_rad_s, c.accel_noise_m_s2, c.gyro_bias_noise_rad_s2, c.accel_bias_noise_m_s3])
        self._bounds = _var_bounds()
        # the float arrays `ekf_fast.sample_step` works on, views of one (its W_* layout)
        self._w = w = np.zeros(ekf_fast.N_WORK)
        self._x = w[ekf_fast.W_X:ekf_fast.W_X + 16]
        self._x[0] = 1.0
        self._xo = w[ekf_fast.W_XO:ekf_fast.W_XO + 16]
        self._xo[:] = self._x
        # velocity and position one IMU sample before the horizon [0:6], that sample's dt [µs] [6]
        self._prev = w[ekf_fast.W_PREV:ekf_fast.W_PREV + 7]
        self._prev[6] = DT_NOMINAL_S * 1e6
        # `ekf_fast.sample_step`'s settings and its report
        w[ekf_fast.W_CFG:ekf_fast.W_CFG + 9] = (*self._noise, c.baro_noise_m ** 2, c.baro_gate, c.mag_declination_rad,
                                                c.mag_noise_gauss, c.mag_gate)
        self._res = w[ekf_fast.W_RES:ekf_fast.W_RES + 7]
        self._p = np.zeros((15, 15))
        self._p_diag = self._p.diagonal()  # a read-only view: P's variances, for health()
        self._p_diag9 = self._p_diag[:9]  # the variances health() reads (attitude, velocity, position)
        self._idx = np.zeros(3, dtype=np.int64)
        self._h = w[ekf_fast.W_H:ekf_fast.W_H + 3]
        self._baro_q: deque = deque()
        self._mag_q: deque = deque()
        self._gps_q: deque = deque()
        self._aligned = False
        self._align_acc = [0.0, 0.0, 0.0]
        self._align_t_s = 0.0
        self._align_baro: list[float] = []
        self._align_mag: tuple[float, float, float] | None = None
        self._baro_ref_m = 0.0
        self._origin: GeodeticOrigin | None = None
        self._t_last_us: int | None = None
        self._t_gps_last_us: int | None = None
        self._t_ekf_us = 0
        self._gyro_last = (0.0, 0.0, 0.0)
        self._accel_last = (0.0, 0.0, 0.0)
        self._state = None
        self._rejected = 0
        # aiding clocks [µs] (None: never)
        self._t_gps_fused: int | None = None
        self._t_gps_good_since: int | None = None
        self._t_gps_refused_since: int | None = None
        self._t_baro_fused: int | None = None
        self._t_baro_refused_since: int | None = None
        self._t_fake_pos = 0
        self._fake_pos = (0.0, 0.0)
        self._const_pos = False
        self._gps_glitch = False
        self._stuck = {"mag": [None, 0], "baro": [None, 0], "gps": [None, 0]}  # last value, time it first read so
        self._gps_ref: tuple | None = None  # (time, lat, lon, vel) of the last solution taken
        self._gps_candidate: tuple | None = None  # the last one refused as a jump
        self._refused_innov = {"baro": [math.inf, -math.inf], "gps_n": [math.inf, -math.inf],
                               "gps_e": [math.inf, -math.inf]}  # min, max over the current refusal
        self._ratios = {"vel": 0.0, "pos": 0.0, "hgt": 0.0, "mag": 0.0}
        self._t_ratio_fail: int | None = None
        self._innov: dict[str, float] = {}
        self._innov_sorted: tuple | None = ()  # health().innovations, None when _innov changed since

    # -- Estimator protocol -----------------------------------------------------------------
    @property
    def state(self):
        return self._state

    @property
    def origin(self) -> GeodeticOrigin | None:
        return self._origin

    def on_truth(self, sample: TruthSample) -> SampleRejection | None:
        return None

    def on_imu(self, s: ImuSample) -> SampleRejection | None:
        t = s.time_us
        try:
            ax, ay, az = s.accel_frd_m_s2
            gx, gy, gz = s.gyro_frd_rad_s
            ax, ay, az, gx, gy, gz = float(ax), float(ay), float(az), float(gx), float(gy), float(gz)
        except (TypeError, ValueError):
            return self._refuse(SampleRejection.IMPLAUSIBLE)
        if not math.isfinite(ax + ay + az + gx + gy + gz):
            return self._refuse(SampleRejection.NON_FINITE)
        a_max, g_max = ACCEL_MAX_M_S2, GYRO_MAX_RAD_S  # (finite values: |v| > max is not -max <= v <= max)
        if not (-a_max <= ax <= a_max and -a_max <= ay <= a_max and -a_max <= az <= a_max and -g_max <= gx <= g_max
                and -g_max <= gy <= g_max and -g_max <= gz <= g_max):
            return self._refuse(SampleRejection.IMPLAUSIBLE)
        last = self._t_last_us
        if last is not None and t <= last:
            return self._refuse(SampleRejection.OUT_OF_ORDER)
        dt = DT_NOMINAL_S if last is None else min((t - last) * 1e-6, DT_MAX_S)
        self._t_last_us = t
        pg, pa = self._gyro_last, self._accel_last
        self._gyro_last, self._accel_last = (gx, gy, gz), (ax, ay, az)
        if last is None or t - last > DT_MAX_S * 1e6:
            pg, pa = self._gyro_last, self._accel_last
        if self._count == self._buf.shape[0]:  # IMU faster than the ring was sized for: shorten the horizon
            self._advance()
        i = (self._head + self._count) % self._buf.shape[0]
        self._count += 1
        self._times.append(t)
        if s.mag_frd_gauss is not None:
            self._queue_mag(t, s.mag_frd_gauss)
        if s.baro_alt_amsl_m is not None:
            self._queue_baro(t, s.baro_alt_amsl_m)
        if self._fused and self._aligned and type(t) is int and \
                self._step_fused(t, dt, i, gx, gy, gz, ax, ay, az, pg, pa):
            return None
        # HIL_SENSOR carries point samples: the increment over (t_prev, t] is their trapezoid
        self._buf[i] = (t, dt, 0.5 * (gx + pg[0]), 0.5 * (gy + pg[1]), 0.5 * (gz + pg[2]),
                        0.5 * (ax + pa[0]), 0.5 * (ay + pa[1]), 0.5 * (az + pa[2]))
        horizon = t - self._horizon_us
        buf = self._buf
        while self._count and buf[self._head, 0] <= horizon:
            self._advance()
        if self._aligned:
            xo = self._xo
            self._k.propagate(xo, self._x, buf, self._head, self._count)
            x = self._x
            self._state = _vehicle_state(t, xo, gx - x[10], gy - x[11], gz - x[12])
        return None

    def on_gps(self, s: GpsSample) -> SampleRejection | None:
        vel = s.vel_ned_m_s
        try:
            vals = [float(s.lat_deg), float(s.lon_deg), float(s.alt_amsl_m), float(s.eph_m), float(s.epv_m)]
            if vel is not None:
                vel = tuple(float(v) for v in vel)
                vals.extend(vel)
        except (TypeError, ValueError):
            return self._refuse(SampleRejection.IMPLAUSIBLE)
        if not math.isfinite(sum(vals[:3]) + (sum(vel) if vel is not None else 0.0)) or math.isnan(vals[3] + vals[4]):
            return self._refuse(SampleRejection.NON_FINITE)
        if int(s.fix_type) < 3:
            if self._t_gps_last_us is None or s.time_us > self._t_gps_last_us:
                self._t_gps_last_us = s.time_us
                self._gps_q.append((s.time_us - self._gps_delay_us, None))
            return SampleRejection.NO_FIX
        if abs(vals[0]) > 90.0 or abs(vals[1]) > 180.0 or not -1000.0 < vals[2] < 20000.0 or \
                (vel is not None and max(abs(v) for v in vel) > GPS_SPEED_MAX_M_S):
            return self._refuse(SampleRejection.IMPLAUSIBLE)
        if self._t_gps_last_us is not None and s.time_us <= self._t_gps_last_us:
            return self._refuse(SampleRejection.OUT_OF_ORDER)
        self._t_gps_last_us = s.time_us
        if not self._gps_consistent((s.time_us, vals[0], vals[1], vel)):
            return self._refuse(SampleRejection.IMPLAUSIBLE)  # garbage jumps at every solution, a shift once
        if self._is_stuck("gps", s.time_us, (vals[0], vals[1], vals[2], vel),
                          vel is not None and any(v != 0.0 for v in vel), GPS_STUCK_S):
            return self._refuse(SampleRejection.STUCK)
        c = self.config
        good = s.eph_m <= c.req_eph_m and s.epv_m <= c.req_epv_m and s.satellites >= c.req_nsats
        self._gps_q.append((s.time_us - self._gps_delay_us, (vals[0], vals[1], vals[2], vel, vals[3], good)))
        return None

    def health(self) -> EstimatorHealth:
        # once per sample: the constants' products are the module's `_HEALTH_*` (the same values);
        # the instance is built as `_estimator_health` builds it
        if not self._aligned:
            return EstimatorHealth(last_update_us=self._t_last_us, rejected_samples=self._rejected)
        p0, p1, p2, p3, p4, _, p6, p7, p8 = self._p_diag9.tolist()
        t = self._t_ekf_us
        t_gps, t_baro, t_fail = self._t_gps_fused, self._t_baro_fused, self._t_ratio_fail
        gps = t_gps is not None and t - t_gps < GPS_LOST_US  # _gps_in_use()
        baro = t_baro is not None and t - t_baro < GPS_LOST_US
        sqrt = _sqrt
        tilt_sd = sqrt(max(p0, p1))
        vel_sd = sqrt(max(p3, p4))
        hgt_sd = sqrt(p8)
        recent_fail = t_fail is not None and t - t_fail < _HEALTH_RATIO_MEMORY_US
        converged = (tilt_sd < CONV_TILT_RAD and sqrt(p2) < CONV_YAW_RAD and hgt_sd < CONV_HGT_M
                     and (vel_sd < CONV_VEL_M_S or not gps) and not recent_fail)
        r = self._ratios
        innovations = self._innov_sorted
        if innovations is None:
            innovations = self._innov_sorted = tuple(sorted(self._innov.items()))
        health = _new(EstimatorHealth)  # _estimator_health(values), inlined
        _set(health, "__dict__", {
            "last_update_us": self._t_last_us, "attitude_ok": tilt_sd < _HEALTH_ATTITUDE_OK_RAD,
            "velocity_horiz_ok": gps, "velocity_vert_ok": baro or gps, "position_horiz_ok": gps,
            "position_vert_ok": baro, "global_position_ok": gps and self._origin is not None, "converged": converged,
            "vel_ratio": r["vel"], "pos_horiz_ratio": r["pos"], "pos_vert_ratio": r["hgt"], "mag_ratio": r["mag"],
            "pos_horiz_accuracy_m": sqrt(max(p6, p7)), "pos_vert_accuracy_m": hgt_sd,
            "innovations": innovations, "rejected_samples": self._rejected,
            "gps_glitch": self._gps_glitch, "const_pos_mode": self._const_pos,
        })
        return health

    # -- internals --------------------------------------------------------------------------
    def _refuse(self, why: SampleRejection) -> SampleRejection:
        self._rejected += 1
        return why

    def _is_stuck(self, kind: str, t: int, value, moving: bool, hold_s: float = STUCK_S) -> bool:
        rec = self._stuck[kind]
        if value != rec[0]:
            rec[0], rec[1] = value, t
            return False
        return moving and t - rec[1] > hold_s * 1e6

    def _gps_consistent(self, sol: tuple) -> bool:
        """Whether a solution is where the last one taken and its velocity put the receiver; one
        that is not is refused, unless it confirms the refused one before it (the solution
        shifted: both now agree). Garbage never agrees with anything."""
        ref, cand = self._gps_ref, self._gps_candidate
        t, lat, lon, _ = sol
        if ref is None or _gps_jump_m(ref, t, lat, lon) <= GPS_JUMP_M or (
                cand is not None and _gps_jump_m(cand, t, lat, lon) <= GPS_JUMP_M):
            self._gps_ref, self._gps_candidate = sol, None
            return True
        self._gps_candidate = sol
        return False

    def _refused(self, kind: str, innov: float | None) -> None:
        """Track a refused measurement's innovation (None: start a new refusal)."""
        rec = self._refused_innov[kind]
        if innov is None:
            rec[0], rec[1] = math.inf, -math.inf
        else:
            rec[0], rec[1] = min(rec[0], innov), max(rec[1], innov)

    def _steady(self, kind: str, limit: float) -> bool:
        lo, hi = self._refused_innov[kind]
        return hi - lo <= limit

    def _queue_mag(self, t: int, m) -> None:
        try:
            mx, my, mz = m
            mx, my, mz = float(mx), float(my), float(mz)
        except (TypeError, ValueError):
            self._rejected += 1
            return
        n = math.sqrt(mx * mx + my * my + mz * mz)
        if not (MAG_NORM_RANGE_GAUSS[0] <= n <= MAG_NORM_RANGE_GAUSS[1]):  # NaN fails too
            self._rejected += 1
            return
        m = (mx, my, mz)
        rec = self._stuck["mag"]  # `_is_stuck` inline (the motion test only for a repeated reading)
        if m != rec[0]:
            rec[0], rec[1] = m, t
        else:
            gx, gy, gz = self._gyro_last
            if gx * gx + gy * gy + gz * gz > 0.04 and t - rec[1] > STUCK_S * 1e6:
                self._rejected += 1
                return
        self._mag_q.append((t - self._mag_delay_us, m))

    def _queue_baro(self, t: int, alt) -> None:
        try:
            alt = float(alt)
        except (TypeError, ValueError):
            self._rejected += 1
            return
        if not (BARO_RANGE_M[0] <= alt <= BARO_RANGE_M[1]):
            self._rejected += 1
            return
        rec = self._stuck["baro"]  # `_is_stuck` inline (the motion test only for a repeated reading)
        if alt != rec[0]:
            rec[0], rec[1] = alt, t
        elif self._aligned and abs(self._xo[6]) > 0.5 and t - rec[1] > STUCK_S * 1e6:
            self._rejected += 1
            return
        self._baro_q.append((t - self._baro_delay_us, alt))

    def _advance(self) -> None:
        """Move the horizon over the oldest buffered IMU sample and fuse what is due there."""
        row = self._buf[self._head]
        self._head = (self._head + 1) % self._buf.shape[0]
        self._count -= 1
        self._times.popleft()
        self._t_ekf_us = t = int(row[0])
        if not self._aligned:
            self._align(row)
            return
        self._prev[0:6] = self._x[4:10]
        self._prev[6] = row[1] * 1e6
        self._k.predict(self._x, self._p, row, self._noise, self._bounds)
        self._fuse_due(t)

    def _fuse_due(self, t: int) -> None:
        """Fuse the observations due at horizon time `t` (baro, mag, GPS, then constant position)."""
        bq, mq, gq = self._baro_q, self._mag_q, self._gps_q
        while bq and bq[0][0] <= t:
            self._fuse_baro(t, bq.popleft()[1])
        while mq and mq[0][0] <= t:
            self._fuse_mag(t, mq.popleft()[1])
        while gq and gq[0][0] <= t:
            t_obs, g = gq.popleft()
            self._fuse_gps(t, t_obs, g)
        if not self._gps_in_use() and t - self._t_fake_pos >= FAKE_POS_PERIOD_S * 1e6:
            self._fuse_fake_pos(t)

    def _step_fused(self, t: int, dt: float, slot: int, gx: float, gy: float, gz: float, ax: float, ay: float,
                    az: float, pg: tuple, pa: tuple) -> bool:
        """The rest of `on_imu` (ring row `slot` written, the horizon advanced, the output predictor)
        in one `ekf_fast.sample_step` call: the same steps, in the same order and with the same
        arithmetic, as the readable sequence (row write, `_advance`, `propagate`). False (nothing
        done) when it does not apply: more than one ring row due, or more than one baro or mag
        reading due at the row. GPS and constant-position fusion, and a baro reading refused by its
        gate, stay the shell's (`_fuse_due` after the kernel)."""
        times = self._times
        horizon = t - self._horizon_us
        adv, t_row, finish = -1, 0, True
        baro = mag = None
        if times[0] <= horizon:
            if len(times) > 1 and times[1] <= horizon:
                return False
            t_row = times[0]
            bq, mq = self._baro_q, self._mag_q
            baro_due = bool(bq) and bq[0][0] <= t_row
            mag_due = bool(mq) and mq[0][0] <= t_row
            if (baro_due and len(bq) > 1 and bq[1][0] <= t_row) or (mag_due and len(mq) > 1 and mq[1][0] <= t_row):
                return False
            adv = self._head
            self._head = (adv + 1) % self._buf.shape[0]
            self._count -= 1
            times.popleft()
            self._t_ekf_us = t_row
            if baro_due:
                baro = bq.popleft()[1]
            if mag_due:
                mag = mq.popleft()[1]
            gq, t_gps = self._gps_q, self._t_gps_fused
            gps_in_use = t_gps is not None and t_row - t_gps < GPS_LOST_US  # _gps_in_use()
            finish = not (gq and gq[0][0] <= t_row) and (gps_in_use or t_row - self._t_fake_pos < FAKE_POS_PERIOD_US)
        flags = DO_FINISH if finish else 0
        baro_m = mx = my = mz = 0.0
        if baro is not None:
            flags |= DO_BARO
            baro_m = baro - self._baro_ref_m
        if mag is not None:
            flags |= DO_MAG
            mx, my, mz = mag
        out = np.empty(13)
        code = self._sample_step(self._buf, self._rcache, self._p, self._w, self._bounds, self._idx, slot, t, dt,
                                 gx, gy, gz, ax, ay, az, pg[0], pg[1], pg[2], pa[0], pa[1], pa[2], adv, flags, baro_m,
                                 mx, my, mz, self._head, self._count, out)
        x = self._x
        if adv >= 0:
            if code == STEP_AT_BARO:  # the kernel stopped after the prediction
                self._fuse_baro(t_row, baro)
                if mag is not None:
                    self._fuse_mag(t_row, mag)
            elif flags & (DO_BARO | DO_MAG):
                res = self._res
                _, b, _, _, m, m_innov, m_ratio = res.tolist()
                if b != OBS_NONE:  # gate passed (`_fuse_baro`'s bookkeeping; numpy floats, as there)
                    self._innov["baro_vpos"] = res[ekf_fast.R_BARO_INNOV]
                    self._ratios["hgt"] = res[ekf_fast.R_BARO_RATIO]
                    self._innov_sorted = None
                    if b == OBS_FUSED:
                        self._t_baro_fused = t_row
                        self._t_baro_refused_since = None
                if m == OBS_FUSED or m == OBS_GATED:  # `_fuse_mag`'s bookkeeping
                    self._innov["heading"] = m_innov
                    self._innov_sorted = None
                    self._ratio_seen("mag", t_row, m_ratio)
            if code != STEP_DONE:
                self._fuse_due(t_row)
                xo = self._xo
                ekf_fast.propagate(xo, x, self._buf, self._head, self._count)
                self._state = _vehicle_state(t, xo, gx - x[10], gy - x[11], gz - x[12])
                return True
        self._state = VehicleState(t, out[0:4], out[4:7], out[7:10], out[10:13])
        return True

    # alignment -----------------------------------------------------------------------------
    def _align(self, row) -> None:
        t = int(row[0])
        acc = self._align_acc
        acc[0] += row[5] * row[1]
        acc[1] += row[6] * row[1]
        acc[2] += row[7] * row[1]
        self._align_t_s += row[1]
        while self._baro_q and self._baro_q[0][0] <= t:
            self._align_baro.append(self._baro_q.popleft()[1])
        while self._mag_q and self._mag_q[0][0] <= t:
            self._align_mag = self._mag_q.popleft()[1]
        while self._gps_q and self._gps_q[0][0] <= t:
            self._gps_q.popleft()
        if self._align_t_s < ALIGN_TIME_S or self._align_mag is None or not self._align_baro:
            return
        fx, fy, fz = (a / self._align_t_s for a in acc)
        if abs(math.sqrt(fx * fx + fy * fy + fz * fz) - G) > 0.1 * G:  # not at rest: start the average again
            self._align_acc, self._align_t_s, self._align_baro = [0.0, 0.0, 0.0], 0.0, []
            return
        phi, theta = tilt_from_accel(fx, fy, fz)
        psi = yaw_from_mag(quat_from_euler(phi, theta, 0.0), self._align_mag, self.config.mag_declination_rad)
        self._x[:] = 0.0
        self._x[0:4] = quat_from_euler(phi, theta, psi)
        self._baro_ref_m = sum(self._align_baro) / len(self._align_baro)
        d = [INIT_TILT_RAD ** 2] * 2 + [INIT_YAW_RAD ** 2] + [INIT_VEL_M_S ** 2] * 3 + [INIT_POS_M ** 2] * 2 + \
            [self.config.baro_noise_m ** 2] + [INIT_GYRO_BIAS_RAD_S ** 2] * 3 + [INIT_ACCEL_BIAS_M_S2 ** 2] * 3
        self._p[:] = np.diag(d)
        self._aligned = True
        self._t_fake_pos = t
        self._fake_pos = (0.0, 0.0)
        self._t_baro_fused = t

    # fusion ---------------------------------------------------------------------------------
    def _fuse_scalar(self, i: int, innov: float, s: float) -> bool:
        """Fuse a direct observation of error state i (H = e_i) with innovation variance s."""
        self._idx[0] = i
        self._h[0], self._h[1], self._h[2] = 1.0, 0.0, 0.0
        return bool(self._k.fuse(self._x, self._p, self._idx, self._h, innov, s, self._bounds))

    def _ratio_seen(self, kind: str, t: int, ratio: float) -> bool:
        self._ratios[kind] = ratio
        if ratio > 1.0:
            self._t_ratio_fail = t
            self._rejected += 1
            return False
        return True

    def _fuse_baro(self, t: int, alt_m: float) -> None:
        z = alt_m - self._baro_ref_m
        r = self.config.baro_noise_m ** 2
        innov = z + self._x[9]  # z - h(x), h = -p_d
        s = self._p[8, 8] + r
        self._innov["baro_vpos"] = innov
        self._innov_sorted = None
        if self._ratio_seen("hgt", t, test_ratio(innov, s, self.config.baro_gate)):
            self._idx[0] = I_POS + 2
            self._h[0], self._h[1], self._h[2] = -1.0, 0.0, 0.0
            if self._k.fuse(self._x, self._p, self._idx, self._h, innov, s, self._bounds):
                self._t_baro_fused = t
                self._t_baro_refused_since = None
            return
        if self._t_baro_refused_since is None:
            self._t_baro_refused_since = t
            self._refused("baro", None)
        self._refused("baro", innov)
        if t - self._t_baro_refused_since > BARO_RESET_S * 1e6:
            if self._steady("baro", BARO_STEADY_M):  # a shifted baro: the height follows it
                self._x[9] = -z
                self._reset_block(I_POS + 2, 1, r)
                self._t_baro_fused = t
            self._t_baro_refused_since = None  # garbage: refused on (the height dead-reckons)

    def _fuse_mag(self, t: int, m) -> None:
        c = self.config
        p = self._p
        model = heading_model(self._x[0:4].tolist(), m, c.mag_declination_rad, c.mag_noise_gauss,
                              ((p[0, 0], p[0, 1]), (p[1, 0], p[1, 1])))
        if model is None:
            return
        innov, idx, h, r = model
        self._idx[0], self._idx[1], self._idx[2] = idx
        self._h[0], self._h[1], self._h[2] = h
        s = self._k.innovation_variance(self._p, self._idx, self._h, r)
        self._innov["heading"] = innov
        self._innov_sorted = None
        if self._ratio_seen("mag", t, test_ratio(innov, s, c.mag_gate)):
            self._k.fuse(self._x, self._p, self._idx, self._h, innov, s, self._bounds)

    def _gps_in_use(self) -> bool:
        return self._t_gps_fused is not None and self._t_ekf_us - self._t_gps_fused < GPS_LOST_S * 1e6

    def _at_obs_time(self, i: int, lag_us: float) -> float:
        """State component x[4 + i] (velocity 0-2, position 3-5) interpolated back to the
        observation time, `lag_us` before the horizon (< one IMU period): the horizon only moves in
        IMU steps, and at 17 m/s² a 4 ms step is 7 cm/s (docs, "Delayed fusion")."""
        frac = min(1.0, lag_us / self._prev[6])
        cur = self._x[4 + i]
        return cur - (cur - self._prev[i]) * frac

    def _fuse_gps(self, t: int, t_obs: int, g) -> None:
        if g is None or not g[5]:  # no fix, or below the start checks
            self._t_gps_good_since = None
            return
        lat, lon, alt, vel, eph, _ = g
        if self._t_gps_good_since is None:
            self._t_gps_good_since = t
        c = self.config
        if self._origin is None:
            if t - self._t_gps_good_since < c.req_gps_healthy_s * 1e6:
                return
            self._origin = GeodeticOrigin(lat, lon, alt + float(self._x[9]))  # keep the baro-relative height
            self._reset_to_gps(t, 0.0, 0.0, vel, eph)
            return
        n, e, _ = ned_from_geodetic(lat, lon, alt, self._origin.lat_deg, self._origin.lon_deg, self._origin.alt_amsl_m)
        if self._t_gps_fused is None or t - self._t_gps_fused > c.noaid_timeout_s * 1e6:
            self._reset_to_gps(t, n, e, vel, eph)
            return
        p = self._p
        lag = t - t_obs
        at = self._at_obs_time
        fused = False
        ok_vel = ok_pos = True
        if vel is not None:
            rv = c.gps_vel_noise_m_s ** 2
            innov = [vel[i] - at(i, lag) for i in range(3)]
            ratio = max(test_ratio(innov[i], p[3 + i, 3 + i] + rv, c.gps_vel_gate) for i in range(3))
            self._innov["gps_hvel[0]"], self._innov["gps_hvel[1]"], self._innov["gps_vvel"] = innov
            self._innov_sorted = None
            ok_vel = self._ratio_seen("vel", t, ratio)
            if ok_vel:
                for i in range(3):
                    fused |= self._fuse_scalar(I_VEL + i, vel[i] - at(i, lag), p[3 + i, 3 + i] + rv)
        rp = max(eph, c.gps_pos_noise_m) ** 2
        z = (n, e)
        innov = [z[i] - at(3 + i, lag) for i in range(2)]
        ratio = max(test_ratio(innov[i], p[6 + i, 6 + i] + rp, c.gps_pos_gate) for i in range(2))
        self._innov["gps_hpos[0]"], self._innov["gps_hpos[1]"] = innov
        self._innov_sorted = None
        ok_pos = self._ratio_seen("pos", t, ratio)
        if ok_pos:
            for i in range(2):
                fused |= self._fuse_scalar(I_POS + i, z[i] - at(3 + i, lag), p[6 + i, 6 + i] + rp)
        self._gps_glitch = not ok_pos
        if fused and ok_vel and ok_pos:
            self._t_gps_fused, self._t_gps_refused_since = t, None
            return
        if self._t_gps_refused_since is None:
            self._t_gps_refused_since = t
            self._refused("gps_n", None)
            self._refused("gps_e", None)
        self._refused("gps_n", innov[0])
        self._refused("gps_e", innov[1])
        if t - self._t_gps_refused_since > GPS_RESET_S * 1e6:
            if self._steady("gps_n", GPS_STEADY_M) and self._steady("gps_e", GPS_STEADY_M):
                self._reset_to_gps(t, n, e, vel, eph)  # a jump of the solution: the estimate follows
            else:
                self._t_gps_refused_since = None  # garbage: refused on

    def _reset_to_gps(self, t: int, n: float, e: float, vel, eph: float) -> None:
        """PX4's reset on starting (or resuming) GPS aiding: horizontal position (and velocity) set
        to the measurement, their covariance rows cleared and set to its noise."""
        c = self.config
        self._x[7], self._x[8] = n, e
        self._reset_block(I_POS, 2, max(eph, c.gps_pos_noise_m) ** 2)
        if vel is not None:
            self._x[4:7] = vel
            self._reset_block(I_VEL, 3, c.gps_vel_noise_m_s ** 2)
        self._t_gps_fused, self._t_gps_refused_since = t, None
        self._const_pos = False
        self._gps_glitch = False

    def _reset_block(self, i0: int, n: int, var: float) -> None:
        p = self._p
        p[i0:i0 + n, :] = 0.0
        p[:, i0:i0 + n] = 0.0
        for i in range(i0, i0 + n):
            p[i, i] = var

    def _fuse_fake_pos(self, t: int) -> None:
        """Constant-position fusion while nothing aids the horizontal states (PX4's fake position):
        keeps velocity and tilt bounded at rest; noise 0.5 m before the first GPS, EKF2_NOAID_NOISE
        after. Gated at 3 SD (not counted as a refused sample): a vehicle that dead-reckons away
        from the held point at speed is not pulled back to it (that corrupted tilt and biases)."""
        if not self._const_pos:
            self._const_pos = True
            self._fake_pos = (float(self._x[7]), float(self._x[8]))
        if self._origin is not None and self._t_gps_fused is not None and \
                t - self._t_gps_fused < self.config.noaid_timeout_s * 1e6:
            return  # dead reckoning: the fake position starts at the timeout
        self._t_fake_pos = t
        r = (FAKE_POS_AT_REST_M if self._origin is None else self.config.noaid_noise_m) ** 2
        p = self._p
        innov = [self._fake_pos[i] - self._x[7 + i] for i in range(2)]
        if max(test_ratio(innov[i], p[6 + i, 6 + i] + r, FAKE_POS_GATE) for i in range(2)) > 1.0:
            return
        for i in range(2):
            self._fuse_scalar(I_POS + i, self._fake_pos[i] - self._x[7 + i], p[6 + i, 6 + i] + r)

    # introspection for tests and the benchmark ----------------------------------------------
    @property
    def covariance(self) -> np.ndarray:
        """A copy of the error-state covariance P (15, 15) at the fusion horizon."""
        return self._p.copy()

    @property
    def biases(self) -> tuple[np.ndarray, np.ndarray]:
        """(gyro bias [rad/s], accel bias [m/s²]) estimates (FRD)."""
        return self._x[10:13].copy(), self._x[13:16].copy()


def _vehicle_state(t_us: int, xo: np.ndarray, p: float, q: float, r: float) -> VehicleState:
    return VehicleState(t_us, xo[0:4].copy(), np.array((p, q, r)), xo[7:10].copy(), xo[4:7].copy())


_HEALTH_FIELDS = tuple(f.name for f in dataclasses.fields(EstimatorHealth))
_HEALTH_RATIO_MEMORY_US = RATIO_MEMORY_S * 1e6  # health(): the products it compares against
_HEALTH_ATTITUDE_OK_RAD = 3 * CONV_TILT_RAD
_sqrt, _new, _set = math.sqrt, object.__new__, object.__setattr__
if getattr(EstimatorHealth, "__post_init__", None) is not None or hasattr(EstimatorHealth, "__slots__"):
    raise ImportError("ekf._estimator_health assumes EstimatorHealth's plain dataclass __init__")  # pragma: no cover


def _estimator_health(values: dict) -> EstimatorHealth:
    """`EstimatorHealth(**values)` (every field, in field order) without the frozen dataclass's
    `__init__` (3 µs for 18 keyword fields, once per sample): the same instance, whose `__dict__`
    is exactly what that `__init__` would have set (tests/estimation/test_fast_reference.py)."""
    h = object.__new__(EstimatorHealth)
    object.__setattr__(h, "__dict__", values)
    return h



def _gps_jump_m(prev: tuple, t_us: int, lat_deg: float, lon_deg: float) -> float:
    """How far [m] a solution at (lat, lon) is from where the previous one (time, lat, lon, vel)
    and its velocity put the receiver at `t_us`."""
    t0, lat0, lon0, vel0 = prev
    dt = (t_us - t0) * 1e-6
    vn, ve = (vel0[0], vel0[1]) if vel0 is not None else (0.0, 0.0)
    n, e, _ = ned_from_geodetic(lat_deg, lon_deg, 0.0, lat0, lon0, 0.0)
    return math.hypot(n - vn * dt, e - ve * dt)
