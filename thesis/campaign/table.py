"""The campaign's result table: its columns (declared once), a run's row, the append-only store.

One row per run: every `RunSpec` field, the plant's resulting parameters, the tracking metrics of
`thesis.metrics` in display units (angles in degrees, z in metres; "worst" over the angles for the
errors, over all four channels for settling and overshoot), the estimator's accuracy (EKF in
process), and the outcome. Settling is +inf for a channel that never settled; every metric is NaN
in a failed run. `COLUMNS` is the single source of the schema: the Parquet/CSV writers, the row
builders and the column table of docs/campaign.md (a test holds them together) all read it.

A row is a dict keyed by the column names: the currency of both the JSON lines and Arrow
(`Table.from_pylist`); the table is built in `COLUMNS` order and types.

`ResultStore` keeps `runs.jsonl` in the campaign directory: one JSON object per finished run,
appended and flushed to disk as the run finishes, so a campaign that is stopped loses nothing but
the runs in flight; a line cut by a crash is skipped when read back.
"""
from __future__ import annotations

import json
import math
import os
import socket
from dataclasses import dataclass
from enum import Enum
from pathlib import Path

from thesis.campaign.spec import MISMATCHES, RunSpec
from thesis.metrics import CHANNEL_NAMES

ANGLES = CHANNEL_NAMES[:3]
WORST = "worst"


class Status(str, Enum):
    """How a run ended."""

    OK = "ok"
    DIVERGED = "diverged"  # the plant left the flyable envelope (thesis.campaign.watch), or the SITL flight failed
    TIMEOUT = "timeout"  # the run's wall-time budget ran out
    ERROR = "error"  # an exception: bad input, a crashed process, a lost worker


@dataclass(frozen=True)
class Column:
    """One column: name, type ("int", "float", "str", "bool"), unit, meaning."""

    name: str
    kind: str
    unit: str
    doc: str


def _metric_columns() -> list[Column]:
    cols = []
    for ch in (*CHANNEL_NAMES, WORST):
        cols.append(Column(f"settling_{ch}_s", "float", "s",
                           f"settling time of {ch} (2 % band; +inf: never settled)"
                           if ch != WORST else "largest settling time over the four channels"))
    for ch in (*CHANNEL_NAMES, WORST):
        cols.append(Column(f"overshoot_{ch}_pct", "float", "%",
                           f"overshoot of {ch}" if ch != WORST else "largest overshoot"))
    for metric, what in (("max_abs_err", "largest absolute error"), ("rms_err", "RMS error after settling"),):
        for ch in (*CHANNEL_NAMES, WORST):
            unit = "m" if ch == "z" else "deg"
            doc = f"{what} of {ch}" if ch != WORST else f"{what}, largest over phi, theta, psi"
            cols.append(Column(f"{metric}_{ch}_{unit}", "float", unit, doc))
    for ch in (*CHANNEL_NAMES, WORST):
        cols.append(Column(f"rel_err_{ch}_pct", "float", "%",
                           f"largest error after settling of {ch} / amplitude" if ch != WORST
                           else "largest relative error"))
    cols += [
        Column("saturation_frac", "float", "", "share of control periods with a rotor command at 0 or OMEGA_MAX"),
        Column("control_effort_rad_s", "float", "rad/s",
               "RMS of the rotor commands' deviation from the plant's hover speed"),
        Column("rho_outside_frac", "float", "",
               "share of control periods with the scheduling vector outside the design box"),
    ]
    return cols


COLUMNS: tuple[Column, ...] = (
    Column("run_id", "str", "", "stable id: hash of every parameter below (thesis/campaign/spec.py)"),
    Column("label", "str", "", "short description of the run"),
    Column("scenario", "int", "", "thesis scenario 1, 2 or 3"),
    Column("scheme", "int", "", "control scheme 1, 2 or 3"),
    Column("estimator", "str", "", "truth or ekf: what the controller flies on"),
    Column("backend", "str", "", "inprocess or sitl"),
    Column("model", "str", "", "plant model: rigid or thesis"),
    *(Column(m, "float", "", f"plant {m.removesuffix('_scale')} / nominal") for m in MISMATCHES),
    Column("wind_n_m_s", "float", "m/s", "steady wind, north"),
    Column("wind_e_m_s", "float", "m/s", "steady wind, east"),
    Column("wind_d_m_s", "float", "m/s", "steady wind, down"),
    Column("gust_std_m_s", "float", "m/s", "gust standard deviation per axis"),
    Column("noise", "str", "", "sensor noise preset (none on the truth)"),
    Column("seed", "int", "", "seed of sensor noise and gusts (0 when nothing is random)"),
    Column("duration_s", "float", "s", "flown part of the scenario"),
    Column("ekf_warmup_s", "float", "s", "EKF time on the stand before the flight (in process)"),
    Column("design", "str", "", "named gain design: default (integral, box flight) or thesis"),
    Column("box", "str", "", "scheduling box of the gain design"),
    Column("alpha", "float", "1/s", "LMI region decay rate (empty: the design's default)"),
    Column("disk_r", "float", "1/s", "LMI region disk radius (empty: default)"),
    Column("cone_deg", "float", "deg", "LMI region cone half-angle (empty: default)"),
    Column("plant_mass_kg", "float", "kg", "plant mass"),
    Column("plant_ixx_kg_m2", "float", "kg m²", "plant roll inertia"),
    Column("plant_iyy_kg_m2", "float", "kg m²", "plant pitch inertia"),
    Column("plant_izz_kg_m2", "float", "kg m²", "plant yaw inertia"),
    Column("plant_b_n_s2", "float", "N s²", "plant thrust coefficient"),
    Column("plant_d_n_m_s2", "float", "N m s²", "plant drag (yaw torque) coefficient"),
    Column("plant_tau_s", "float", "s", "plant rotor time constant"),
    Column("status", "str", "", "ok, diverged, timeout or error"),
    Column("failed", "bool", "", "status is not ok"),
    Column("reason", "str", "", "why the run failed (empty when ok)"),
    *_metric_columns(),
    Column("est_att_rms_deg", "float", "deg", "EKF tilt error RMS vs the truth (in-process EKF runs)"),
    Column("est_yaw_rms_deg", "float", "deg", "EKF yaw error RMS"),
    Column("est_alt_rms_m", "float", "m", "EKF height error RMS"),
    Column("wall_time_s", "float", "s", "wall time of the run (the flight; the design load excluded)"),
    Column("worker", "str", "", "host:pid of the process that ran it"),
)
COLUMN_NAMES = tuple(c.name for c in COLUMNS)
METRIC_NAMES = tuple(c.name for c in _metric_columns())


def _num(v) -> float:
    return math.nan if v is None else float(v)


def metric_values(report: dict) -> dict[str, float]:
    """The metric columns from a `RunMetrics.as_report()` dict (as `lpv-thesis --json` and
    `fly_scenario.py --json` print it: None = not finite, which for settling means never settled)."""
    out = {}
    for ch in (*CHANNEL_NAMES, WORST):
        s = report["settling_s"][ch]
        out[f"settling_{ch}_s"] = math.inf if s is None else float(s)
        out[f"overshoot_{ch}_pct"] = _num(report["overshoot_pct"][ch])
        out[f"rel_err_{ch}_pct"] = _num(report["rel_err_pct"][ch])
        unit = "m" if ch == "z" else "deg"
        out[f"max_abs_err_{ch}_{unit}"] = _num(report["max_abs_err"][ch])
        out[f"rms_err_{ch}_{unit}"] = _num(report["rms_err"][ch])
    for name in ("saturation_frac", "control_effort_rad_s", "rho_outside_frac"):
        out[name] = _num(report[name])
    return out


def spec_values(spec: RunSpec) -> dict:
    """The parameter columns of `spec` (and the plant parameters they give)."""
    c = spec.canonical()
    wind = c.pop("wind_ned_m_s")
    v = spec.plant_vehicle()
    scenario_s = spec.scenario_to_fly().duration_s
    c.update(run_id=spec.run_id, label=spec.label, box=spec.box, wind_n_m_s=wind[0], wind_e_m_s=wind[1], wind_d_m_s=wind[2],
             duration_s=scenario_s, plant_mass_kg=v.mass_kg, plant_ixx_kg_m2=v.ixx_kg_m2, plant_iyy_kg_m2=v.iyy_kg_m2,
             plant_izz_kg_m2=v.izz_kg_m2, plant_b_n_s2=v.thrust_coeff_n_s2, plant_d_n_m_s2=v.drag_coeff_n_m_s2,
             plant_tau_s=v.motor_tau_s)
    return c


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def make_row(spec: RunSpec, status: Status, *, reason: str = "", report: dict | None = None,
             estimate: dict | None = None, wall_time_s: float = math.nan) -> dict:
    """A complete row: parameters, outcome, metrics (NaN without a report), estimator accuracy."""
    row = dict.fromkeys(COLUMN_NAMES)
    row.update(spec_values(spec))
    row.update(dict.fromkeys(METRIC_NAMES, math.nan))
    row.update(est_att_rms_deg=math.nan, est_yaw_rms_deg=math.nan, est_alt_rms_m=math.nan)
    if report is not None:
        row.update(metric_values(report))
    if estimate is not None:
        row.update(estimate)
    row.update(status=Status(status).value, failed=Status(status) is not Status.OK, reason=reason,
               wall_time_s=float(wall_time_s), worker=worker_name())
    return row


class ResultStore:
    """`runs.jsonl` in the campaign directory: append a row as it finishes, read them all back."""

    FILE = "runs.jsonl"

    def __init__(self, out_dir: Path) -> None:
        self.out_dir = Path(out_dir)
        self.path = self.out_dir / self.FILE
        self.skipped_lines = 0

    def load(self) -> dict[str, dict]:
        """Rows by run id (a later row of the same id replaces an earlier one); torn or foreign
        lines are skipped and counted in `skipped_lines`."""
        rows: dict[str, dict] = {}
        self.skipped_lines = 0
        if not self.path.exists():
            return rows
        with self.path.open(encoding="utf-8") as f:
            for line in f:
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:
                    self.skipped_lines += 1
                    continue
                if not isinstance(row, dict) or not isinstance(row.get("run_id"), str):
                    self.skipped_lines += 1
                    continue
                rows[row["run_id"]] = row
        return rows

    def append(self, row: dict) -> None:
        """One line (JSON; inf and NaN as Infinity/NaN), flushed and synced before returning."""
        self.out_dir.mkdir(parents=True, exist_ok=True)
        line = json.dumps(row, separators=(",", ":")) + "\n"
        with self.path.open("a", encoding="utf-8") as f:
            f.write(line)
            f.flush()
            os.fsync(f.fileno())


def arrow_table(rows: list[dict]):
    """A pyarrow Table of `rows` in `COLUMNS` order and types (missing keys are null)."""
    import pyarrow as pa

    types = {"int": pa.int64(), "float": pa.float64(), "str": pa.string(), "bool": pa.bool_()}
    schema = pa.schema([pa.field(c.name, types[c.kind]) for c in COLUMNS])
    return pa.Table.from_pylist([{k: r.get(k) for k in COLUMN_NAMES} for r in rows], schema=schema)


def write_tables(rows: list[dict], out_dir: Path, stem: str = "runs") -> tuple[Path, Path]:
    """`<stem>.parquet` and `<stem>.csv` in `out_dir` (written to a temporary name, then renamed)."""
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    table = arrow_table(rows)
    paths = out_dir / f"{stem}.parquet", out_dir / f"{stem}.csv"
    writers = ((paths[0], lambda p: pq.write_table(table, p)), (paths[1], lambda p: pacsv.write_csv(table, p)))
    for path, write in writers:
        tmp = path.with_name(path.name + ".tmp")
        write(str(tmp))
        os.replace(tmp, path)
    return paths
