"""Figures like the thesis' 5.1–5.18: reference vs response, errors and rotor speeds (PNG, Agg)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from thesis.run import RunResult  # noqa: E402

LABELS = (("phi", "deg"), ("theta", "deg"), ("psi", "deg"), ("z", "m"))


def plot_run(result: RunResult, path: str | Path) -> Path:
    """One PNG: per channel reference vs response (left) and error (right), rotor speeds below."""
    path = Path(path)
    t = result.log.time_s - result.log.time_s[0]
    ref, resp = result.reference.copy(), result.response.copy()
    err = resp - ref
    err[:, 2] = (err[:, 2] + np.pi) % (2 * np.pi) - np.pi
    scale = np.array([180 / np.pi] * 3 + [1.0])
    fig = plt.figure(figsize=(11, 11), dpi=80)
    gs = fig.add_gridspec(5, 2, height_ratios=[1, 1, 1, 1, 1.2])
    for i, (name, unit) in enumerate(LABELS):
        ax = fig.add_subplot(gs[i, 0])
        ax.plot(t, ref[:, i] * scale[i], "k--", lw=1, label="reference r(t)")
        ax.plot(t, resp[:, i] * scale[i], "C0", lw=1.2, label="response")
        ax.set_ylabel(f"{name} [{unit}]")
        ax.grid(alpha=0.3)
        if i == 0:
            ax.legend(loc="upper right", fontsize=8)
        ax2 = fig.add_subplot(gs[i, 1])
        ax2.plot(t, err[:, i] * scale[i], "C3", lw=1)
        band = 0.02 * result.metrics.channels[name].amplitude * scale[i]
        ax2.axhline(band, color="0.5", lw=0.8, ls=":")
        ax2.axhline(-band, color="0.5", lw=0.8, ls=":")
        ts = result.metrics.channels[name].settling_s
        if np.isfinite(ts):
            ax2.axvline(ts, color="C2", lw=0.8, ls="--")
        ax2.set_ylabel(f"error {name} [{unit}]")
        ax2.grid(alpha=0.3)
    ax = fig.add_subplot(gs[4, :])
    cmd = result.log.rotor_omega_cmd_rad_s
    for j in range(4):
        ax.plot(t, cmd[:, j], lw=0.9, label=f"O{j + 1}")
    ax.set_ylabel("rotor command [rad/s]")
    ax.set_xlabel("t [s]")
    ax.legend(ncol=4, fontsize=8)
    ax.grid(alpha=0.3)
    fig.suptitle(f"{result.scenario.name}, scheme {result.scheme}, {result.model} plant "
                 f"(2 % band dotted, settling dashed)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path
