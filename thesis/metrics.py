"""Tracking metrics per channel (phi, theta, psi, z) and the worst case (thesis ch. 5, docs/results.md).

With e = y - r on samples t_0..t_N-1 and A the channel's reference amplitude, A = max |r - r(t_0)|
(at least `amplitude_floor`, for constant references):

- settling time: the first t after which |e| < band = 2 % A holds until the end (inf if the last
  sample is outside the band, t_0 if it never leaves it);
- overshoot [%]: how far y leaves the reference envelope, 100 max(0, max y - max r, min r - min y) / A
  (a step 0 -> A: the usual (peak - A) / A);
- max abs error: max |e| over the whole run;
- relative error [%]: 100 max |e| / A after settling;
- RMS error after settling: sqrt(mean e²) over [t_settle, end] (over the second half of the run
  when the channel never settles);
- rotor saturation fraction: share of control periods with any rotor command at 0 or OMEGA_MAX;
- control effort: RMS deviation of the rotor commands from hover [rad/s].
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

CHANNEL_NAMES = ("phi", "theta", "psi", "z")
BAND_FRACTION = 0.02
ANGLE_AMPLITUDE_FLOOR_RAD = math.radians(5.0)
Z_AMPLITUDE_FLOOR_M = 0.25


def amplitude(reference: np.ndarray, floor: float = 0.0) -> float:
    """A = max |r - r(t_0)|, at least `floor`."""
    r = np.asarray(reference, dtype=float)
    return max(float(np.max(np.abs(r - r[0]))) if r.size else 0.0, floor)


def settling_time(time_s: np.ndarray, error: np.ndarray, band: float) -> float:
    """First time after which |error| < band until the end (inf: never; time_s[0]: always)."""
    t = np.asarray(time_s, dtype=float)
    outside = np.abs(np.asarray(error, dtype=float)) >= band
    if not outside.any():
        return float(t[0])
    last = int(np.flatnonzero(outside)[-1])
    if last == t.size - 1:
        return math.inf
    return float(t[last + 1])


def overshoot_pct(reference: np.ndarray, response: np.ndarray, amp: float) -> float:
    """100 max(0, max y - max r, min r - min y) / A."""
    r, y = np.asarray(reference, dtype=float), np.asarray(response, dtype=float)
    excess = max(0.0, float(y.max() - r.max()), float(r.min() - y.min()))
    return 100.0 * excess / amp


def saturation_fraction(rotor_cmd_rad_s: np.ndarray, omega_max_rad_s: float, tol_rad_s: float = 1e-6) -> float:
    """Share of samples with any rotor command at 0 or at OMEGA_MAX."""
    u = np.asarray(rotor_cmd_rad_s, dtype=float)
    if u.size == 0:
        return 0.0
    sat = np.any((u <= tol_rad_s) | (u >= omega_max_rad_s - tol_rad_s), axis=1)
    return float(np.mean(sat))


def control_effort_rms(rotor_cmd_rad_s: np.ndarray, hover_omega_rad_s: float) -> float:
    """RMS of (u_i - u_hover) over samples and rotors [rad/s]."""
    u = np.asarray(rotor_cmd_rad_s, dtype=float)
    return float(np.sqrt(np.mean((u - hover_omega_rad_s) ** 2))) if u.size else 0.0


@dataclass(frozen=True)
class ChannelMetrics:
    """Metrics of one channel, SI units (rad or m)."""

    settling_s: float
    overshoot_pct: float
    max_abs_err: float
    rel_err_pct: float
    rms_err: float
    amplitude: float
    settled: bool


def channel_metrics(time_s: np.ndarray, reference: np.ndarray, response: np.ndarray, amplitude_floor: float = 0.0,
                    wrap: bool = False) -> ChannelMetrics:
    """All the per-channel metrics of the module docstring (`wrap`: angle error wrapped to ±pi)."""
    t = np.asarray(time_s, dtype=float)
    r = np.asarray(reference, dtype=float)
    y = np.asarray(response, dtype=float)
    if not (t.shape == r.shape == y.shape) or t.ndim != 1 or t.size < 2:
        raise ValueError(f"time, reference and response must be equal-length 1-D arrays (>= 2), got "
                         f"{t.shape}, {r.shape}, {y.shape}")
    e = y - r
    if wrap:
        e = (e + math.pi) % (2 * math.pi) - math.pi
    amp = amplitude(r, amplitude_floor)
    if not amp > 0.0:
        raise ValueError("the reference is constant: give a positive amplitude_floor for the 2 % band")
    ts = settling_time(t, e, BAND_FRACTION * amp)
    settled = math.isfinite(ts)
    window = t >= (ts if settled else t[0] + 0.5 * (t[-1] - t[0]))
    ew = e[window]
    return ChannelMetrics(
        settling_s=ts,
        overshoot_pct=overshoot_pct(r, y, amp),
        max_abs_err=float(np.max(np.abs(e))),
        rel_err_pct=100.0 * float(np.max(np.abs(ew))) / amp,
        rms_err=float(np.sqrt(np.mean(ew * ew))),
        amplitude=amp,
        settled=settled,
    )


@dataclass(frozen=True)
class RunMetrics:
    """Metrics of one run: per channel (phi, theta, psi, z) and the rotor usage."""

    channels: dict[str, ChannelMetrics]
    saturation_frac: float
    control_effort_rad_s: float
    rho_outside_frac: float = 0.0

    def worst(self, field: str, names: tuple[str, ...] = CHANNEL_NAMES, scale: dict[str, float] | None = None) -> float:
        """Largest value of `field` over channels (after multiplying by `scale[name]`)."""
        scale = scale or {}
        return max(getattr(self.channels[n], field) * scale.get(n, 1.0) for n in names)

    def as_report(self) -> dict:
        """Display units: angles in degrees, z in metres; per channel and worst case."""
        deg = 180.0 / math.pi
        scale = {"phi": deg, "theta": deg, "psi": deg, "z": 1.0}
        out: dict = {}
        for f in ("settling_s", "overshoot_pct", "max_abs_err", "rel_err_pct", "rms_err"):
            per = {}
            for n in CHANNEL_NAMES:
                v = getattr(self.channels[n], f)
                if f in ("max_abs_err", "rms_err"):
                    v *= scale[n]
                per[n] = None if not math.isfinite(v) else v
            finite = [v for v in per.values() if v is not None]
            per["worst"] = None if len(finite) < len(per) else max(finite)
            if f in ("max_abs_err", "rms_err"):  # mixed units: worst over the angles only, z apart
                angs = [per[n] for n in CHANNEL_NAMES[:3]]
                per["worst"] = None if None in angs else max(angs)
            out[f] = per
        out["saturation_frac"] = self.saturation_frac
        out["control_effort_rad_s"] = self.control_effort_rad_s
        out["rho_outside_frac"] = self.rho_outside_frac
        return out


def run_metrics(time_s: np.ndarray, reference: np.ndarray, response: np.ndarray, rotor_cmd_rad_s: np.ndarray,
                omega_max_rad_s: float, hover_omega_rad_s: float, rho_outside: np.ndarray | None = None) -> RunMetrics:
    """Metrics of a run; `reference` and `response` are (N, 4) [phi, theta, psi, z] in rad and m."""
    ref, resp = np.asarray(reference, dtype=float), np.asarray(response, dtype=float)
    if ref.ndim != 2 or ref.shape[1] != 4 or ref.shape != resp.shape:
        raise ValueError(f"reference and response must be (N, 4), got {ref.shape} and {resp.shape}")
    floors = (ANGLE_AMPLITUDE_FLOOR_RAD,) * 3 + (Z_AMPLITUDE_FLOOR_M,)
    chans = {
        n: channel_metrics(time_s, ref[:, i], resp[:, i], floors[i], wrap=(n == "psi"))
        for i, n in enumerate(CHANNEL_NAMES)
    }
    return RunMetrics(
        channels=chans,
        saturation_frac=saturation_fraction(rotor_cmd_rad_s, omega_max_rad_s),
        control_effort_rad_s=control_effort_rms(rotor_cmd_rad_s, hover_omega_rad_s),
        rho_outside_frac=float(np.mean(rho_outside)) if rho_outside is not None and len(rho_outside) else 0.0,
    )


def to_plain(m: ChannelMetrics) -> dict:
    return asdict(m)
