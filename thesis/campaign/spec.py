"""What one campaign run is (`RunSpec`), its stable id, and the grid / Monte Carlo that make a campaign.

A run is a thesis scenario flown by one control scheme on a plant whose parameters are the nominal
vehicle's (`quadrotor.airframe.BRESCIANI`) times the mismatch scales, in a world with steady wind
and seeded gusts, with the controller on the truth or on the EKF, in process or as a SITL stack.
The controller always keeps the nominal model: the scales are the plant's model mismatch.

The run id is the first 16 hex digits of SHA-256 over the canonical JSON of every field (sorted
keys, enums by value, floats by `repr`), so it is the same in every process and session: a
restarted campaign recognises what it has already run (docs/campaign.md, "Resuming").
Fields that cannot change a run are normalised before hashing: on the truth the sensors are not
used (noise "none", no warm-up), and a run with nothing random (truth without gusts, or the EKF on
noiseless sensors without gusts) has seed 0, so `--seeds N` does not repeat identical runs.
"""
from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from quadrotor.airframe import BRESCIANI, VehicleParams
from sitl.environment import Environment, Wind
from sitl.sensors import NOISE_PRESETS
from thesis.scenario import Scenario, thesis_scenario

WINDY_DRAG_N_S_M = 0.1  # linear drag with wind or gusts, as lpv-sitl and thesis.sensor_flight
THESIS_SCENARIOS = (1, 2, 3)
# the named gain designs (autopilot.lpv.design.DESIGN_PRESETS: box, model options), both shipped
# in autopilot/lpv/data for the default region, so a campaign on either never solves the LMIs
DESIGNS = ("default", "thesis")
SCHEMES = (1, 2, 3)
MODELS = ("rigid", "thesis")


class Estimator(str, Enum):
    """What the controller flies on."""

    TRUTH = "truth"  # the plant's full state (the thesis' assumption)
    EKF = "ekf"  # the EKF on the plant's sensors (data-sheet noise, GPS latency, HIL codec)


class Backend(str, Enum):
    """Where a run flies."""

    INPROCESS = "inprocess"  # thesis.run / thesis.sensor_flight inside the Dask worker
    SITL = "sitl"  # one lpv-fly stack (plant + autopilot processes) flown over MAVLink


# mismatch field of RunSpec -> the VehicleParams fields it scales
MISMATCH_FIELDS: dict[str, tuple[str, ...]] = {
    "mass_scale": ("mass_kg",),
    "ixx_scale": ("ixx_kg_m2", "iyy_kg_m2"),  # roll and pitch inertia together (symmetric airframe)
    "izz_scale": ("izz_kg_m2",),
    "b_scale": ("thrust_coeff_n_s2",),
    "d_scale": ("drag_coeff_n_m_s2",),
    "tau_scale": ("motor_tau_s",),
}
MISMATCHES = tuple(MISMATCH_FIELDS)


class SpecError(ValueError):
    """A run or campaign description is invalid."""


def _finite(name: str, value: float, low: float = -math.inf, strict: bool = False) -> float:
    v = float(value)
    if not math.isfinite(v) or v < low or (strict and v == low):
        raise SpecError(f"{name} must be a finite number {'>' if strict else '>='} {low:g}, got {value!r}")
    return v + 0.0  # -0.0 -> 0.0: one canonical zero for the run id


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign (every field is a column of the result table).

    scenario : thesis scenario 1, 2 or 3;  scheme : control scheme 1, 2 or 3
    estimator, backend : `Estimator`, `Backend`;  model : plant model "rigid" or "thesis"
    mass_scale ... tau_scale : plant parameter = nominal x scale (`MISMATCH_FIELDS`)
    wind_ned_m_s : steady wind [m/s];  gust_std_m_s : gust standard deviation per axis [m/s]
    noise : sensor preset (`sitl.sensors.NOISE_PRESETS`, EKF only);  seed : sensor noise and gusts
    duration_s : fly only the first `duration_s` of the scenario (None: all of it)
    ekf_warmup_s : EKF time on the stand before the flight (in process, EKF only)
    design : the named gain design, "default" (the product's integral design: box flight,
        z and psi integrators, the motor as prefilter) or "thesis" (box thesis, no integrators,
        the 100 rad/s prefilter) -- `autopilot.lpv.design.DESIGN_PRESETS`
    alpha, disk_r, cone_deg : LMI region overrides (None: the design's default region; another
        region is solved once and cached)
    """

    scenario: int
    scheme: int
    estimator: Estimator = Estimator.TRUTH
    backend: Backend = Backend.INPROCESS
    model: str = "rigid"
    mass_scale: float = 1.0
    ixx_scale: float = 1.0
    izz_scale: float = 1.0
    b_scale: float = 1.0
    d_scale: float = 1.0
    tau_scale: float = 1.0
    wind_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_std_m_s: float = 0.0
    noise: str = "realistic"
    seed: int = 0
    duration_s: float | None = None
    ekf_warmup_s: float = 15.0
    design: str = "default"
    alpha: float | None = None
    disk_r: float | None = None
    cone_deg: float | None = None

    def __post_init__(self) -> None:
        def put(name, value):
            object.__setattr__(self, name, value)

        if self.scenario not in THESIS_SCENARIOS:
            raise SpecError(f"scenario must be one of {THESIS_SCENARIOS}, got {self.scenario!r}")
        if self.scheme not in SCHEMES:
            raise SpecError(f"scheme must be one of {SCHEMES}, got {self.scheme!r}")
        put("estimator", Estimator(self.estimator))
        put("backend", Backend(self.backend))
        if self.model not in MODELS:
            raise SpecError(f"model must be one of {MODELS}, got {self.model!r}")
        for name in MISMATCHES:
            put(name, _finite(name, getattr(self, name), 0.0, strict=name != "tau_scale"))
        wind = tuple(self.wind_ned_m_s)
        if len(wind) != 3:
            raise SpecError(f"wind_ned_m_s must be N,E,D, got {self.wind_ned_m_s!r}")
        put("wind_ned_m_s", tuple(_finite("wind_ned_m_s", w) for w in wind))
        put("gust_std_m_s", _finite("gust_std_m_s", self.gust_std_m_s, 0.0))
        if self.noise not in NOISE_PRESETS:
            raise SpecError(f"noise must be one of {sorted(NOISE_PRESETS)}, got {self.noise!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise SpecError(f"seed must be an integer >= 0, got {self.seed!r}")
        put("seed", int(self.seed))
        if self.duration_s is not None:
            put("duration_s", _finite("duration_s", self.duration_s, 0.0, strict=True))
        put("ekf_warmup_s", _finite("ekf_warmup_s", self.ekf_warmup_s, 0.0))
        if self.design not in DESIGNS:
            raise SpecError(f"design must be one of {DESIGNS}, got {self.design!r}")
        for name in ("alpha", "disk_r", "cone_deg"):
            if getattr(self, name) is not None:
                put(name, _finite(name, getattr(self, name), 0.0, strict=True))
        if self.estimator is Estimator.TRUTH:  # the sensors play no part
            put("noise", "none")
            put("ekf_warmup_s", 0.0)
        if not self.is_random:
            put("seed", 0)

    @property
    def is_random(self) -> bool:
        """Whether the seed changes the run (gusts, or sensor noise under the EKF)."""
        return self.gust_std_m_s > 0.0 or (self.estimator is Estimator.EKF and self.noise != "none")

    @property
    def windy(self) -> bool:
        return self.wind_ned_m_s != (0.0, 0.0, 0.0) or self.gust_std_m_s > 0.0

    def canonical(self) -> dict:
        """Every field as plain JSON values (enums by value, tuples as lists)."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            out[f.name] = v.value if isinstance(v, Enum) else list(v) if isinstance(v, tuple) else v
        return out

    @property
    def run_id(self) -> str:
        text = json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]

    @property
    def label(self) -> str:
        """A short human-readable description (progress, figures, reports)."""
        mism = " ".join(f"{n.removesuffix('_scale')}x{getattr(self, n):g}"
                        for n in MISMATCHES if getattr(self, n) != 1.0)
        world = []
        if self.wind_ned_m_s != (0.0, 0.0, 0.0):
            world.append("wind " + ",".join(f"{w:g}" for w in self.wind_ned_m_s))
        if self.gust_std_m_s > 0:
            world.append(f"gust {self.gust_std_m_s:g}")
        parts = [f"sc{self.scenario} k{self.scheme} {self.estimator.value}", mism, " ".join(world),
                 f"seed {self.seed}" if self.is_random else "",
                 self.backend.value if self.backend is Backend.SITL else "",
                 f"{self.design} design" if self.design != DESIGNS[0] else ""]
        return " ".join(p for p in parts if p)

    # -- what the run flies ---------------------------------------------------------------
    def scenario_to_fly(self) -> Scenario:
        """The thesis scenario, cut to `duration_s` when given."""
        sc = thesis_scenario(self.scenario)
        if self.duration_s is not None and self.duration_s < sc.duration_s:
            sc = dataclasses.replace(sc, duration_s=self.duration_s)
        return sc

    def plant_vehicle(self, nominal: VehicleParams = BRESCIANI) -> VehicleParams:
        """The plant's parameters: nominal x scale for every mismatch (`MISMATCH_FIELDS`)."""
        overrides = {}
        for name, params in MISMATCH_FIELDS.items():
            for p in params:
                overrides[p] = getattr(nominal, p) * getattr(self, name)
        return nominal.replace(**overrides)

    def environment(self) -> Environment:
        """Ground at home level; steady wind plus seeded gusts; linear drag when windy (lpv-sitl's rule)."""
        return Environment(ground_down_m=0.0, drag_n_s_m=WINDY_DRAG_N_S_M if self.windy else 0.0,
                           wind=Wind(steady_ned_m_s=self.wind_ned_m_s, gust_std_m_s=self.gust_std_m_s, seed=self.seed))

    @property
    def box(self) -> str:
        """The scheduling box preset of the run's design."""
        return design_preset(self.design)[0]

    def design_key(self) -> tuple:
        return (self.design, self.alpha, self.disk_r, self.cone_deg)


@dataclass(frozen=True)
class CampaignAxes:
    """The values a campaign crosses (every tuple an axis) and the settings common to all its runs.

    In a grid every combination is a run (times seeds 0..seeds-1 where the seed matters); in a
    Monte Carlo (`monte_carlo`) the mismatch and gust axes are ranges [min, max] to draw from.
    """

    scenarios: tuple[int, ...] = (1,)
    schemes: tuple[int, ...] = (1,)
    estimators: tuple[Estimator, ...] = (Estimator.TRUTH,)
    mass_scale: tuple[float, ...] = (1.0,)
    ixx_scale: tuple[float, ...] = (1.0,)
    izz_scale: tuple[float, ...] = (1.0,)
    b_scale: tuple[float, ...] = (1.0,)
    d_scale: tuple[float, ...] = (1.0,)
    tau_scale: tuple[float, ...] = (1.0,)
    winds_ned_m_s: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, 0.0),)
    gust_std_m_s: tuple[float, ...] = (0.0,)
    seeds: int = 1
    common: dict = dataclasses.field(default_factory=dict)  # RunSpec fields shared by every run

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, tuple) and not v:
                raise SpecError(f"{f.name}: give at least one value")
        if isinstance(self.seeds, bool) or not isinstance(self.seeds, int) or self.seeds < 1:
            raise SpecError(f"seeds must be an integer >= 1, got {self.seeds!r}")
        bad = set(self.common) - {f.name for f in dataclasses.fields(RunSpec)}
        axes = {"scenario", "scheme", "estimator", "seed", "wind_ned_m_s", "gust_std_m_s", *MISMATCHES}
        if bad or axes & set(self.common):
            raise SpecError(f"common: not a shared RunSpec field: {sorted(set(self.common))}")


def design_preset(name: str):
    """(box preset name, `DesignOptions`) of the named design."""
    from autopilot.lpv.design import DESIGN_PRESETS

    try:
        return DESIGN_PRESETS[name]
    except KeyError:
        raise SpecError(f"design must be one of {DESIGNS}, got {name!r}") from None


def _unique(specs) -> list[RunSpec]:
    seen: dict[str, RunSpec] = {}
    for s in specs:
        seen.setdefault(s.run_id, s)
    return list(seen.values())


def grid(axes: CampaignAxes) -> list[RunSpec]:
    """Every combination of the axes (order: scenario, scheme, estimator, mismatches, wind, gust,
    seed), without duplicates (a seed that changes nothing is run once)."""
    specs = []
    for sc, k, est, *mism, wind, gust, seed in itertools.product(
            axes.scenarios, axes.schemes, axes.estimators, *(getattr(axes, m) for m in MISMATCHES),
            axes.winds_ned_m_s, axes.gust_std_m_s, range(axes.seeds)):
        specs.append(RunSpec(scenario=sc, scheme=k, estimator=est, **dict(zip(MISMATCHES, mism)),
                             wind_ned_m_s=wind, gust_std_m_s=gust, seed=seed, **axes.common))
    return _unique(specs)


def draw(axes: CampaignAxes, index: int, mc_seed: int = 0) -> dict:
    """Plant and world of Monte Carlo draw `index`: every mismatch and the gust level uniform in
    [min, max] of its axis (fixed when the axis has one value), the wind one of the given vectors,
    the seed `index`. Draw i depends on (mc_seed, i) only: a longer campaign keeps the first draws."""
    rng = np.random.default_rng([int(mc_seed), int(index)])
    out = {}
    for name in (*MISMATCHES, "gust_std_m_s"):
        values = getattr(axes, name)
        lo, hi = min(values), max(values)
        u = float(rng.uniform())  # drawn for every axis, so adding a range does not shift the others
        out[name] = lo + (hi - lo) * u if hi > lo else lo
    out["wind_ned_m_s"] = axes.winds_ned_m_s[int(rng.integers(len(axes.winds_ned_m_s)))]
    out["seed"] = int(index)
    return out


def monte_carlo(axes: CampaignAxes, n_draws: int, mc_seed: int = 0) -> list[RunSpec]:
    """`n_draws` random plants and worlds (`draw`), each flown by every scenario x scheme x estimator."""
    if isinstance(n_draws, bool) or not isinstance(n_draws, int) or n_draws < 1:
        raise SpecError(f"the number of Monte Carlo draws must be an integer >= 1, got {n_draws!r}")
    specs = []
    for i in range(n_draws):
        d = draw(axes, i, mc_seed)
        for sc, k, est in itertools.product(axes.scenarios, axes.schemes, axes.estimators):
            specs.append(RunSpec(scenario=sc, scheme=k, estimator=est, **d, **axes.common))
    return _unique(specs)
