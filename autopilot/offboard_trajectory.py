"""Offboard setpoints as samples of a smooth trajectory (`LPV_OFB_TRAJ = 1`).

PX4 treats every offboard setpoint as a value to hold until the next one. A client that flies a
smooth trajectory can do better: if each SET_ATTITUDE_TARGET / SET_POSITION_TARGET_LOCAL_NED
carries in `time_boot_ms` the vehicle time it is a sample of (and its rate: body rates, vz), the
vehicle reconstructs the trajectory between the samples and hands the reference generator the
value and its derivatives at every control step, as the in-process study's analytic r(t) does
(docs/mavlink.md, "Offboard trajectories").

Per channel (altitude up, roll, pitch, yaw) a short history of (t, value, rate) samples is kept,
in time order. At vehicle time t between two samples (t0, y0, m0) and (t1, y1, m1), h = t1 - t0,
tau = (t - t0) / h, the cubic Hermite interpolant

    r(t) = H00(tau) y0 + h H10(tau) m0 + H01(tau) y1 + h H11(tau) m1
    H00 = 2 tau^3 - 3 tau^2 + 1,  H10 = tau^3 - 2 tau^2 + tau,  H01 = -2 tau^3 + 3 tau^2,  H11 = tau^3 - tau^2

gives r, r', r'', r''' (r'''' = 0); it matches value and rate at both samples, and its error on a
smooth trajectory is O(h^4 |r''''|). A sample without a rate gets the Catmull-Rom slope of its
neighbours. Past the newest sample (the client fell behind) the trajectory is continued with
constant acceleration from the newest sample: r = y + m dt + a dt^2 / 2, a = r'' of the newest
segment at its end. Before the oldest sample it is held. Yaw is unwrapped across samples and the
value wrapped back to [-pi, pi).

Pure: samples and vehicle time in, the (value, 4 derivatives) rows out.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from quadrotor.frames import euler_rates_from_body_rates_floats, wrap_pi

HISTORY = 8  # samples kept per channel (a 50 Hz stream: 160 ms)


@dataclass(frozen=True, slots=True)
class Sample:
    t_s: float
    value: float
    rate: float | None


class ChannelHistory:
    """The samples of one channel (module docstring). `angle=True` unwraps across ±pi."""

    def __init__(self, angle: bool = False) -> None:
        self.angle = angle
        self._samples: deque[Sample] = deque(maxlen=HISTORY)

    def __len__(self) -> int:
        return len(self._samples)

    def clear(self) -> None:
        self._samples.clear()

    def add(self, t_s: float, value: float, rate: float | None) -> None:
        s = self._samples
        if self.angle and s:
            ref = s[-1].value if t_s >= s[-1].t_s else s[0].value
            value = ref + wrap_pi(value - ref)
        sample = Sample(t_s, value, rate)
        if not s or t_s > s[-1].t_s:
            s.append(sample)
            return
        items = [x for x in s if x.t_s != t_s] + [sample]  # a repeat replaces, a late one is inserted
        items.sort(key=lambda x: x.t_s)
        s.clear()
        s.extend(items[-HISTORY:])

    def _slope(self, i: int) -> float:
        s = self._samples
        if s[i].rate is not None:
            return s[i].rate
        lo, hi = max(i - 1, 0), min(i + 1, len(s) - 1)
        if hi == lo:
            return 0.0
        return (s[hi].value - s[lo].value) / (s[hi].t_s - s[lo].t_s)

    def derivatives(self, t_s: float) -> tuple[float, float, float, float, float] | None:
        """(r, r', r'', r''', r'''') at `t_s`, or None without samples."""
        s = self._samples
        if not s:
            return None
        if t_s < s[0].t_s:
            r = s[0].value
            return (wrap_pi(r) if self.angle else r, 0.0, 0.0, 0.0, 0.0)
        i = next((k for k in range(len(s) - 1) if s[k].t_s <= t_s < s[k + 1].t_s), None)
        if i is not None:
            r = _hermite(s[i].t_s, s[i].value, self._slope(i), s[i + 1].t_s, s[i + 1].value, self._slope(i + 1), t_s)
        else:  # past the newest sample: constant acceleration from it
            last = s[-1]
            m = self._slope(len(s) - 1)
            a = 0.0
            if len(s) >= 2:
                a = _hermite(s[-2].t_s, s[-2].value, self._slope(len(s) - 2), last.t_s, last.value, m, last.t_s)[2]
            dt = t_s - last.t_s
            r = (last.value + m * dt + 0.5 * a * dt * dt, m + a * dt, a, 0.0, 0.0)
        return (wrap_pi(r[0]) if self.angle else r[0], *r[1:])


def _hermite(t0: float, y0: float, m0: float, t1: float, y1: float, m1: float, t: float):
    """Cubic Hermite interpolant through (t0, y0, m0), (t1, y1, m1) and its derivatives at t."""
    h = t1 - t0
    u = (t - t0) / h
    u2, u3 = u * u, u * u * u
    r = (2 * u3 - 3 * u2 + 1) * y0 + h * (u3 - 2 * u2 + u) * m0 + (-2 * u3 + 3 * u2) * y1 + h * (u3 - u2) * m1
    d1 = ((6 * u2 - 6 * u) * y0 + h * (3 * u2 - 4 * u + 1) * m0 + (-6 * u2 + 6 * u) * y1 + h * (3 * u2 - 2 * u) * m1) / h
    d2 = ((12 * u - 6) * y0 + h * (6 * u - 4) * m0 + (-12 * u + 6) * y1 + h * (6 * u - 2) * m1) / (h * h)
    d3 = (12 * y0 + 6 * h * m0 - 12 * y1 + 6 * h * m1) / (h * h * h)
    return r, d1, d2, d3, 0.0


class OffboardTrajectory:
    """The four channel histories, fed from setpoint messages (module docstring)."""

    def __init__(self) -> None:
        self.altitude = ChannelHistory()
        self.attitude = (ChannelHistory(), ChannelHistory(), ChannelHistory(angle=True))

    def clear(self) -> None:
        self.altitude.clear()
        for ch in self.attitude:
            ch.clear()

    def add_attitude(self, t_us: int, phi_rad: float, theta_rad: float, psi_rad: float,
                     body_rates_rad_s: tuple[float, float, float] | None) -> None:
        """An attitude sample; the body rates (if given) are turned into Euler rates T(phi, theta) w."""
        rates: tuple[float | None, ...] = (None, None, None)
        if body_rates_rad_s is not None:
            rates = euler_rates_from_body_rates_floats(phi_rad, theta_rad, *body_rates_rad_s)
        t = t_us * 1e-6
        for ch, value, rate in zip(self.attitude, (phi_rad, theta_rad, psi_rad), rates):
            ch.add(t, value, rate)

    def add_altitude(self, t_us: int, altitude_m: float, climb_rate_m_s: float | None) -> None:
        self.altitude.add(t_us * 1e-6, altitude_m, climb_rate_m_s)

    def attitude_rows(self, now_us: int) -> tuple[tuple[float, ...], ...] | None:
        """Rows (phi, theta, psi) x (value, 4 derivatives) at `now_us`, None without samples."""
        rows = [ch.derivatives(now_us * 1e-6) for ch in self.attitude]
        return None if any(r is None for r in rows) else tuple(rows)

    def altitude_row(self, now_us: int) -> tuple[float, ...] | None:
        return self.altitude.derivatives(now_us * 1e-6)


def finite_rows(rows) -> bool:
    """Every row present and every entry finite."""
    return rows is not None and all(r is not None for r in rows) and math.isfinite(sum(sum(r) for r in rows))
