"""Scenarios as data: per-channel sums of sinusoids, steps and ramps, duration, initial state.

A scenario file is TOML::

    name = "thesis-1"
    description = "..."
    duration_s = 20.0

    [initial]                 # hover at rest, the attitude offset is part of the scenario
    altitude_m = 10.0
    phi_deg = 10.0            # or phi_rad; same for theta, psi
    theta_deg = -10.0
    psi_deg = 5.0

    [[phi]]                   # channels: z, phi, theta, psi; each a list of terms (may be absent: 0)
    kind = "sin"              # r = amplitude * sin(2 pi freq_hz t + phase) + offset
    amplitude_deg = 45.0      # angles: *_deg or *_rad; z: *_m
    freq_hz = 0.2             # or omega_rad_s, or period_s
    phase_deg = 0.0           # optional
    [[z]]
    kind = "step"             # r = amplitude for t >= t_s
    amplitude_m = 1.0
    t_s = 2.0
    [[psi]]
    kind = "ramp"             # r = slope * (min(t, t_end_s) - t_s) for t >= t_s
    slope_deg_s = 10.0
    t_s = 1.0
    t_end_s = 4.0             # optional (default: never stops)

The altitude reference is relative to the initial hover altitude. Errors name the file and entry.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

CHANNELS = ("z", "phi", "theta", "psi")
ANGLE_CHANNELS = ("phi", "theta", "psi")
KINDS = ("sin", "step", "ramp")


class ScenarioError(ValueError):
    """A scenario file or table is malformed."""


@dataclass(frozen=True)
class SignalTerm:
    """One term of a channel's reference, SI units (rad for angles, m for z)."""

    kind: str
    amplitude: float = 0.0
    omega_rad_s: float = 0.0
    phase_rad: float = 0.0
    offset: float = 0.0
    slope: float = 0.0
    t_s: float = 0.0
    t_end_s: float = math.inf

    def derivatives(self, t_s: float, out: np.ndarray) -> None:
        """Add r, r', r'', r''', r'''' of this term at t to `out` (5,)."""
        if self.kind == "sin":
            w, arg = self.omega_rad_s, self.omega_rad_s * t_s + self.phase_rad
            s, c = math.sin(arg), math.cos(arg)
            a = self.amplitude
            out[0] += a * s + self.offset
            out[1] += a * w * c
            out[2] -= a * w * w * s
            out[3] -= a * w ** 3 * c
            out[4] += a * w ** 4 * s
        elif self.kind == "step":
            if t_s >= self.t_s:
                out[0] += self.amplitude
        else:  # ramp
            if t_s >= self.t_s:
                out[0] += self.slope * (min(t_s, self.t_end_s) - self.t_s)
                if t_s < self.t_end_s:
                    out[1] += self.slope


@dataclass(frozen=True)
class InitialState:
    """Hover at rest at `altitude_m` with the given attitude [rad]."""

    altitude_m: float = 10.0
    phi_rad: float = 0.0
    theta_rad: float = 0.0
    psi_rad: float = 0.0


@dataclass(frozen=True)
class Scenario:
    """A reference scenario: channels (z relative to the start, phi, theta, psi), duration, start."""

    name: str
    duration_s: float
    initial: InitialState
    channels: dict[str, tuple[SignalTerm, ...]] = field(default_factory=dict)
    description: str = ""

    def derivatives(self, t_s: float) -> np.ndarray:
        """(4, 5): rows z (absolute altitude), phi, theta, psi; columns derivative orders 0..4."""
        out = np.zeros((4, 5))
        for i, ch in enumerate(CHANNELS):
            for term in self.channels.get(ch, ()):
                term.derivatives(t_s, out[i])
        out[0, 0] += self.initial.altitude_m
        return out

    def reference(self, time_s: np.ndarray) -> np.ndarray:
        """(N, 4) reference [phi, theta, psi, z_rel] at the given times (z relative to the start)."""
        time_s = np.asarray(time_s, dtype=float)
        out = np.empty((time_s.size, 4))
        for k, t in enumerate(time_s):
            d = self.derivatives(float(t))
            out[k] = (d[1, 0], d[2, 0], d[3, 0], d[0, 0] - self.initial.altitude_m)
        return out

    def trajectory(self) -> "ScenarioTrajectory":
        return ScenarioTrajectory(self)


class ScenarioTrajectory:
    """The controller's `Trajectory` view of a scenario (absolute altitude)."""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario

    def derivatives(self, t_s: float) -> np.ndarray:
        return self.scenario.derivatives(t_s)


# -- parsing -----------------------------------------------------------------------------------

_TOP_KEYS = {"name", "description", "duration_s", "initial", *CHANNELS}
_INITIAL_KEYS = {"altitude_m", "phi_deg", "phi_rad", "theta_deg", "theta_rad", "psi_deg", "psi_rad"}


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _angle_or_si(d: dict, base: str, channel: str, where: str, default: float | None = 0.0) -> float | None:
    """Read `base_deg` / `base_rad` for angle channels or `base_m` (`base_m_s` for slopes) for z."""
    if channel in ANGLE_CHANNELS:
        suffixes = {"_deg": math.pi / 180.0, "_rad": 1.0} if base != "slope" else {"_deg_s": math.pi / 180.0, "_rad_s": 1.0}
    else:
        suffixes = {"_m": 1.0} if base != "slope" else {"_m_s": 1.0}
    found = [(base + s, f) for s, f in suffixes.items() if base + s in d]
    if len(found) > 1:
        raise ScenarioError(f"{where}: give only one of {[k for k, _ in found]}")
    if not found:
        return default
    key, factor = found[0]
    return _number(d[key], f"{where}.{key}") * factor


def _parse_term(d: dict, channel: str, where: str) -> SignalTerm:
    if not isinstance(d, dict):
        raise ScenarioError(f"{where}: expected a table, got {d!r}")
    kind = d.get("kind")
    if kind not in KINDS:
        raise ScenarioError(f"{where}.kind: expected one of {list(KINDS)}, got {kind!r}")
    unit = "_m" if channel == "z" else ""
    allowed = {"kind"}
    for base in ("amplitude", "offset", "slope"):
        if channel == "z":
            allowed |= {base + ("_m_s" if base == "slope" else "_m")}
        else:
            allowed |= {base + s for s in (("_deg_s", "_rad_s") if base == "slope" else ("_deg", "_rad"))}
    allowed |= {"freq_hz", "omega_rad_s", "period_s", "phase_deg", "phase_rad", "t_s", "t_end_s"}
    unknown = set(d) - allowed
    if unknown:
        raise ScenarioError(f"{where}: unknown key(s) {sorted(unknown)} (channel {channel!r} takes e.g. "
                            f"amplitude{unit or '_deg'}, freq_hz, phase_deg, t_s)")
    t_s = _number(d.get("t_s", 0.0), f"{where}.t_s")
    if kind == "sin":
        amp = _angle_or_si(d, "amplitude", channel, where, None)
        if amp is None:
            raise ScenarioError(f"{where}: a sin term needs amplitude{'_m' if channel == 'z' else '_deg or amplitude_rad'}")
        freqs = [k for k in ("freq_hz", "omega_rad_s", "period_s") if k in d]
        if len(freqs) != 1:
            raise ScenarioError(f"{where}: a sin term needs exactly one of freq_hz, omega_rad_s, period_s")
        v = _number(d[freqs[0]], f"{where}.{freqs[0]}")
        if v <= 0:
            raise ScenarioError(f"{where}.{freqs[0]}: must be > 0, got {v}")
        omega = {"freq_hz": 2 * math.pi * v, "omega_rad_s": v, "period_s": 2 * math.pi / v}[freqs[0]]
        if "phase_deg" in d and "phase_rad" in d:
            raise ScenarioError(f"{where}: give only one of phase_deg, phase_rad")
        phase = math.radians(_number(d["phase_deg"], f"{where}.phase_deg")) if "phase_deg" in d else \
            _number(d.get("phase_rad", 0.0), f"{where}.phase_rad")
        offset = _angle_or_si(d, "offset", channel, where)
        return SignalTerm("sin", amplitude=amp, omega_rad_s=omega, phase_rad=phase, offset=offset)
    if kind == "step":
        amp = _angle_or_si(d, "amplitude", channel, where, None)
        if amp is None:
            raise ScenarioError(f"{where}: a step term needs an amplitude")
        return SignalTerm("step", amplitude=amp, t_s=t_s)
    slope = _angle_or_si(d, "slope", channel, where, None)
    if slope is None:
        raise ScenarioError(f"{where}: a ramp term needs a slope{'_m_s' if channel == 'z' else '_deg_s'}")
    t_end = _number(d.get("t_end_s", math.inf) if d.get("t_end_s") is not None else math.inf, f"{where}.t_end_s") \
        if "t_end_s" in d else math.inf
    if t_end <= t_s:
        raise ScenarioError(f"{where}: t_end_s must be after t_s")
    return SignalTerm("ramp", slope=slope, t_s=t_s, t_end_s=t_end)


def scenario_from_dict(data: dict, source: str = "<scenario>") -> Scenario:
    """Build a `Scenario` from parsed TOML; raises `ScenarioError` naming `source` and the entry."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: expected a table at the top level")
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise ScenarioError(f"{source}: unknown key(s) {sorted(unknown)}; allowed: {sorted(_TOP_KEYS)}")
    if "duration_s" not in data:
        raise ScenarioError(f"{source}: missing duration_s")
    duration = _number(data["duration_s"], f"{source}: duration_s")
    if duration <= 0:
        raise ScenarioError(f"{source}: duration_s must be > 0, got {duration}")
    init = data.get("initial", {})
    if not isinstance(init, dict):
        raise ScenarioError(f"{source}: [initial] must be a table")
    bad = set(init) - _INITIAL_KEYS
    if bad:
        raise ScenarioError(f"{source}: [initial] unknown key(s) {sorted(bad)}; allowed: {sorted(_INITIAL_KEYS)}")
    angles = {}
    for a in ANGLE_CHANNELS:
        angles[a] = _angle_or_si(init, a, a, f"{source}: initial") if (a + "_deg" in init or a + "_rad" in init) else 0.0
    alt = _number(init.get("altitude_m", 10.0), f"{source}: initial.altitude_m")
    if alt <= 0:
        raise ScenarioError(f"{source}: initial.altitude_m must be above the ground (> 0), got {alt}")
    for a in ("phi", "theta"):
        if abs(angles[a]) >= math.pi / 2:
            raise ScenarioError(f"{source}: initial {a} must be within ±90°")
    channels = {}
    for ch in CHANNELS:
        terms = data.get(ch, [])
        if isinstance(terms, dict):
            terms = [terms]
        if not isinstance(terms, list):
            raise ScenarioError(f"{source}: {ch} must be a list of terms ([[{ch}]] tables)")
        channels[ch] = tuple(_parse_term(t, ch, f"{source}: {ch}[{i}]") for i, t in enumerate(terms))
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise ScenarioError(f"{source}: name must be a string")
    return Scenario(
        name=name,
        duration_s=duration,
        initial=InitialState(altitude_m=alt, phi_rad=angles["phi"], theta_rad=angles["theta"], psi_rad=angles["psi"]),
        channels=channels,
        description=str(data.get("description", "")),
    )


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario TOML file (module docstring); raises `ScenarioError` on any problem."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read scenario file: {exc.strerror or exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    return scenario_from_dict(data, str(path))


def thesis_scenario(number: int) -> Scenario:
    """The thesis' scenario 1, 2 or 3 (docs/results.md), shipped in `thesis/scenarios/`."""
    if number not in (1, 2, 3):
        raise ScenarioError(f"thesis scenarios are 1, 2 and 3, got {number!r}")
    res = resources.files("thesis") / "scenarios" / f"scenario{number}.toml"
    try:
        data = tomllib.loads(res.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ScenarioError(f"packaged scenario {number} unreadable: {exc}") from None
    return scenario_from_dict(data, f"scenario{number}.toml")
