"""Tables laid out like the thesis' Tables 5.1–5.3 (one per scenario, a row per scheme)."""
from __future__ import annotations

import csv
import io
import math

from thesis.metrics import CHANNEL_NAMES
from thesis.reference_numbers import THESIS_TABLES

METRICS = ("settling_s", "overshoot_pct", "max_abs_err", "rel_err_pct", "rms_err")
HEADERS = {
    "settling_s": "Settling time [s]",
    "overshoot_pct": "Overshoot [%]",
    "max_abs_err": "Absolute error [deg]",
    "rel_err_pct": "Relative error [%]",
    "rms_err": "RMS error after settling [deg]",
}


def _fmt(v, digits: int = 2) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return f"{v:.{digits}f}"


def scenario_table_md(scenario: int, reports: dict[int, dict], with_thesis: bool = True) -> str:
    """Worst case per scheme (angles; z in its own columns), thesis numbers in brackets."""
    head = ["Scheme"] + [HEADERS[m] for m in METRICS] + ["z RMS [cm]", "z settling [s]", "Rotor saturation [%]"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for scheme in sorted(reports):
        rep = reports[scheme]
        thesis = THESIS_TABLES.get(scenario, {}).get(scheme, {})
        cells = [f"Scheme {scheme}"]
        for m in METRICS:
            ours = rep[m]["worst"]
            cell = _fmt(ours, 3 if m == "rms_err" else 2)
            if with_thesis and thesis.get(m) is not None:
                cell += f" ({_fmt(thesis[m], 1)})"
            cells.append(cell)
        z_rms = rep["rms_err"]["z"]
        cells.append(_fmt(None if z_rms is None else 100.0 * z_rms, 2))
        cells.append(_fmt(rep["settling_s"]["z"]))
        cells.append(_fmt(100.0 * rep["saturation_frac"], 1))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def channel_table_md(reports: dict[int, dict], metric: str) -> str:
    """One metric per scheme and channel (angles in degrees, z in metres)."""
    head = ["Scheme"] + list(CHANNEL_NAMES)
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for scheme in sorted(reports):
        vals = reports[scheme][metric]
        lines.append("| " + " | ".join([f"Scheme {scheme}"] + [_fmt(vals[c], 3) for c in CHANNEL_NAMES]) + " |")
    return "\n".join(lines) + "\n"


def results_csv(all_reports: dict[tuple[int, int], dict]) -> str:
    """Long format: scenario, scheme, metric, channel, value (angles deg, z m; empty = never)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["scenario", "scheme", "metric", "channel", "value"])
    for (sc, scheme), rep in sorted(all_reports.items()):
        for m in METRICS:
            for ch in CHANNEL_NAMES + ("worst",):
                v = rep[m][ch]
                w.writerow([sc, scheme, m, ch, "" if v is None else f"{v:.6g}"])
        for m in ("saturation_frac", "control_effort_rad_s", "rho_outside_frac"):
            w.writerow([sc, scheme, m, "all", f"{rep[m]:.6g}"])
    return buf.getvalue()
