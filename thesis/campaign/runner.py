"""One campaign run on a Dask worker: fly the `RunSpec`, always return its row, never raise.

In process (default) the run is `thesis.run.run_scenario` (controller on the truth) or
`thesis.sensor_flight.fly_on_ekf` (on the EKF with realistic sensors), with the plant's
mismatched parameters, the spec's wind and gusts, the nominal model in the controller, and a
`FlightWatch` that ends a diverged flight or one over its wall-time budget. With
`Backend.SITL` it is one `lpv-fly` stack flown by `gcs_scripts/fly_scenario.py`
(`thesis.campaign.sitl_run`). Whatever happens becomes the row's status and reason.
"""
from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass

from quadrotor.airframe import BRESCIANI
from thesis.campaign import sitl_run
from thesis.campaign.spec import Backend, Estimator, RunSpec
from thesis.campaign.table import Status, make_row
from thesis.campaign.watch import FlightWatch, RunDiverged, RunTimedOut

LOOP_HZ = 250.0
REASON_MAX_CHARS = 500
KNOWN = (RunDiverged, RunTimedOut, sitl_run.SitlFlightFailed, sitl_run.SitlTimedOut, sitl_run.SitlError)


@dataclass(frozen=True)
class RunOptions:
    """How runs are executed (not part of a run's id): timeout_s is the wall-time budget of one run."""

    timeout_s: float = 600.0

    def __post_init__(self) -> None:
        if not (self.timeout_s > 0):
            raise ValueError(f"timeout_s must be > 0, got {self.timeout_s!r}")


@functools.lru_cache(maxsize=4)
def load_design(design: str = "default", alpha: float | None = None, disk_r: float | None = None,
                cone_deg: float | None = None):
    """The verified gain design named `design` ("default" or "thesis": its box and model options,
    `autopilot.lpv.design.DESIGN_PRESETS`) with the region overrides; once per worker process.
    Both named designs are shipped for the default region (loaded and re-verified, never solved);
    another region is solved once and cached."""
    from thesis.campaign.spec import design_preset
    from thesis.cli import load_design as load
    from thesis.cli import study_region

    box, options = design_preset(design)
    return load(box, LOOP_HZ, study_region(alpha, disk_r, cone_deg), options=options)


def fly_in_process(spec: RunSpec, design, watch: FlightWatch) -> tuple[dict, dict | None]:
    """(metrics report, EKF accuracy or None) of `spec` flown in this process."""
    from thesis.run import run_scenario, score_log

    scenario = spec.scenario_to_fly()
    plant = spec.plant_vehicle()
    if spec.estimator is Estimator.TRUTH:
        res = run_scenario(scenario, spec.scheme, design, model=spec.model, plant_vehicle=plant,
                           controller_vehicle=BRESCIANI, loop_hz=LOOP_HZ, environment=spec.environment(), watch=watch)
        return res.metrics.as_report(), None
    from thesis.sensor_flight import SensorFlightOptions, fly_on_ekf

    options = SensorFlightOptions(noise=spec.noise, seed=spec.seed, wind_ned_m_s=spec.wind_ned_m_s,
                                  gust_std_m_s=spec.gust_std_m_s, warmup_s=spec.ekf_warmup_s)
    res = fly_on_ekf(scenario, spec.scheme, design, options, model=spec.model, vehicle=plant,
                     controller_vehicle=BRESCIANI, loop_hz=LOOP_HZ, watch=watch)
    _, _, metrics = score_log(scenario, res.log, plant)
    est = res.metrics
    return metrics.as_report(), {"est_att_rms_deg": est.att_rms_deg, "est_yaw_rms_deg": est.yaw_rms_deg,
                                 "est_alt_rms_m": est.alt_rms_m}


def _reason(exc: BaseException, known: tuple[type, ...] = ()) -> str:
    """The failure's message; an unexpected exception's type name in front of it."""
    text = str(exc) if isinstance(exc, known) else f"{type(exc).__name__}: {exc}"
    return text[:REASON_MAX_CHARS]


def execute_run(spec: RunSpec, options: RunOptions = RunOptions()) -> dict:
    """Fly `spec` and return its table row (`thesis.campaign.table.COLUMNS`); exceptions become the
    row's status: `RunDiverged` -> diverged, `RunTimedOut` -> timeout, anything else -> error."""
    t0 = time.perf_counter()
    try:
        if spec.backend is Backend.SITL:
            report = sitl_run.fly_sitl(spec, options.timeout_s)
            estimate = None
        else:
            design = load_design(*spec.design_key())
            t0 = time.perf_counter()  # the flight's own wall time
            report, estimate = fly_in_process(spec, design, FlightWatch(options.timeout_s))
    except (RunDiverged, sitl_run.SitlFlightFailed) as exc:
        return make_row(spec, Status.DIVERGED, reason=_reason(exc, KNOWN), wall_time_s=time.perf_counter() - t0)
    except (RunTimedOut, sitl_run.SitlTimedOut) as exc:
        return make_row(spec, Status.TIMEOUT, reason=_reason(exc, KNOWN), wall_time_s=time.perf_counter() - t0)
    except Exception as exc:  # noqa: BLE001 - a failed run is a row, never a crashed campaign
        return make_row(spec, Status.ERROR, reason=_reason(exc), wall_time_s=time.perf_counter() - t0)
    wall = time.perf_counter() - t0
    if not all(math.isfinite(v) for v in (report["saturation_frac"], report["control_effort_rad_s"])):
        return make_row(spec, Status.DIVERGED, reason="non-finite metrics", report=report, wall_time_s=wall)
    return make_row(spec, Status.OK, report=report, estimate=estimate, wall_time_s=wall)
