"""Summary figures of a campaign: each metric against each mismatch that varies, per scheme.

`sweep_figure(rows, axis)` draws, for one varied parameter (a mismatch scale or the gust level),
a grid of panels: rows = metrics (`SWEEP_METRICS`: RMS error after settling and settling time,
of the worst angle and of the altitude), columns = scenarios. Every finished run is a dot at its
parameter value (coloured by scheme, jittered sideways so schemes do not hide one another); the
line is the median over all other parameters (seeds, the other mismatches) at each value -- at
each decile bin for a Monte Carlo, whose values are all distinct. A run whose channels never
settled is drawn as a triangle at the top of its settling panel; a failed run (diverged,
timeout, error) as a red cross at the top of every panel of its column. RMS panels whose values
span more than 30x use a log axis. Files: `sweep_<axis>.png`.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from thesis.campaign.spec import MISMATCHES

SWEEP_AXES = (*MISMATCHES, "gust_std_m_s")
# (name, axis label, value of a row): the angles and the altitude apart (a persistent altitude
# offset would otherwise hide every angle's settling time behind "never settled")
SWEEP_METRICS = (
    ("rms_angle", "RMS error after settling,\nworst angle [deg]", lambda r: r["rms_err_worst_deg"]),
    ("rms_z", "RMS error after settling,\naltitude [m]", lambda r: r["rms_err_z_m"]),
    ("settling_angle", "settling time,\nworst angle [s]",
     lambda r: max(r["settling_phi_s"], r["settling_theta_s"], r["settling_psi_s"])),
    ("settling_z", "settling time,\naltitude [s]", lambda r: r["settling_z_s"]),
)
SCHEME_COLOURS = {1: "tab:blue", 2: "tab:orange", 3: "tab:green"}
LOG_SCALE_RATIO = 30.0  # RMS panels switch to a log axis when the values span more than this
MAX_DISTINCT_FOR_LINES = 8  # more distinct values than this: medians over decile bins
AXIS_LABELS = {"mass_scale": "mass / nominal", "ixx_scale": "Ixx, Iyy / nominal", "izz_scale": "Izz / nominal",
               "b_scale": "thrust coefficient b / nominal", "d_scale": "drag coefficient d / nominal",
               "tau_scale": "rotor time constant / nominal", "gust_std_m_s": "gust std [m/s]"}


def varied_axes(rows: list[dict]) -> list[str]:
    """The sweep axes taking more than one value among `rows`."""
    return [a for a in SWEEP_AXES if len({r[a] for r in rows}) > 1]


def binned_median(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(x, median y) at each distinct x, or at decile bins of x when there are many distinct values;
    non-finite y count as +inf (a run that never settled is the worst case, not a missing one)."""
    y = np.where(np.isfinite(y), y, np.inf)
    values = np.unique(x)
    if values.size <= MAX_DISTINCT_FOR_LINES:
        return values, np.array([np.median(y[x == v]) for v in values])
    edges = np.unique(np.quantile(x, np.linspace(0.0, 1.0, 11)))
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, edges.size - 2)
    xs, ys = [], []
    for b in range(edges.size - 1):
        m = idx == b
        if m.any():
            xs.append(float(np.median(x[m])))
            ys.append(float(np.median(y[m])))
    return np.array(xs), np.array(ys)


def sweep_figure(rows: list[dict], axis: str, path: Path) -> Path:
    """One `sweep_<axis>.png` (module docstring) from the table rows; returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenarios = sorted({r["scenario"] for r in rows})
    schemes = sorted({r["scheme"] for r in rows})
    values = sorted({r[axis] for r in rows})
    span = (values[-1] - values[0]) or 1.0
    jitter = {k: (i - (len(schemes) - 1) / 2) * 0.012 * span for i, k in enumerate(schemes)}
    height_in = 2.6 * len(SWEEP_METRICS) + 1.0
    fig, axes = plt.subplots(len(SWEEP_METRICS), len(scenarios), figsize=(max(6.5, 4.2 * len(scenarios)), height_in),
                             squeeze=False, sharex=True)
    for j, sc in enumerate(scenarios):
        in_sc = [r for r in rows if r["scenario"] == sc]
        for i, (metric, ylabel, value) in enumerate(SWEEP_METRICS):
            ax = axes[i][j]
            ok = [r for r in in_sc if not r["failed"]]
            finite = [value(r) for r in ok if math.isfinite(value(r))]
            top = max(finite) * 1.15 if finite else 1.0
            if metric.startswith("settling"):
                top = max([top] + [r["duration_s"] for r in ok if not math.isfinite(value(r))])
            for k in schemes:
                mine = [r for r in ok if r["scheme"] == k]
                if not mine:
                    continue
                x = np.array([r[axis] for r in mine], dtype=float)
                y = np.array([value(r) for r in mine], dtype=float)
                fin = np.isfinite(y)
                c = SCHEME_COLOURS.get(k, "k")
                ax.scatter(x[fin] + jitter[k], y[fin], s=12, color=c, alpha=0.45, linewidths=0)
                if (~fin).any():
                    ax.scatter(x[~fin] + jitter[k], np.full((~fin).sum(), top), marker="^", s=30, color=c)
                xm, ym = binned_median(x, y)
                ax.plot(xm, np.where(np.isfinite(ym), ym, top), "-o", color=c, ms=4, lw=1.6,
                        label=f"scheme {k} (median)")
            bad = [r for r in in_sc if r["failed"]]
            if bad:
                ax.scatter([r[axis] for r in bad], [top] * len(bad), marker="x", s=40, color="red", label="failed run")
            positive = [v for v in finite if v > 0]
            if metric.startswith("rms") and positive and max(positive) > LOG_SCALE_RATIO * min(positive):
                ax.set_yscale("log")  # a few diverging runs would flatten every other point
                ax.set_ylim(bottom=min(positive) / 2, top=top * 1.5)
            else:
                ax.set_ylim(bottom=0.0, top=top * 1.05)
            ax.grid(True, alpha=0.3)
            if i == 0:
                ax.set_title(f"scenario {sc}")
            if j == 0:
                ax.set_ylabel(ylabel)
            if i == len(SWEEP_METRICS) - 1:
                ax.set_xlabel(AXIS_LABELS.get(axis, axis))
    legend = {}
    for ax in axes.ravel():
        for h, lab in zip(*ax.get_legend_handles_labels()):
            legend.setdefault(lab, h)
    if legend:
        fig.legend(list(legend.values()), list(legend), loc="upper center", ncol=len(legend), fontsize=8, frameon=False,
                   bbox_to_anchor=(0.5, 0.995))
    fig.suptitle(f"{len(rows)} runs against {AXIS_LABELS.get(axis, axis)}\n"
                 "dots: runs; ▲: never settled; lines: median over the other parameters",
                 fontsize=9, y=1 - 0.3 / height_in)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.7 / height_in))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def summary_figures(rows: list[dict], out_dir: Path) -> list[Path]:
    """`sweep_<axis>.png` for every varied axis (none when nothing varies)."""
    if not rows:
        return []
    return [sweep_figure(rows, a, Path(out_dir) / f"sweep_{a}.png") for a in varied_axes(rows)]
