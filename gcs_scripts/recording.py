"""Telemetry recording for a scenario flight: ATTITUDE, LOCAL_POSITION_NED and the autopilot's
DEBUG_FLOAT_ARRAY "LPV" (rotor commands, rho outside the design box), all stamped with vehicle
time, merged on the ATTITUDE grid and turned into the thesis' `RunResult` (thesis/ computes the
metrics and draws the figures, exactly as for `lpv-thesis`)."""
from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

LPV_ARRAY_ID = 1
LPV_RHO_OUTSIDE = 8  # DEBUG_FLOAT_ARRAY "LPV" indices (docs/mavlink.md)
LPV_ROTOR_CMD = slice(16, 20)


@dataclass
class TelemetryRecorder:
    """Hook `on_message` into the message loop; `active` gates recording."""

    active: bool = True
    attitude: list[tuple[float, float, float, float]] = field(default_factory=list)  # t, phi, theta, psi
    altitude: list[tuple[float, float]] = field(default_factory=list)  # t, altitude above home (m)
    lpv: list[tuple[float, float, float, float, float, float]] = field(default_factory=list)  # t, O1..O4, outside

    def on_message(self, msg) -> None:
        if not self.active:
            return
        kind = msg.get_type()
        if kind == "ATTITUDE":
            self.attitude.append((msg.time_boot_ms * 1e-3, msg.roll, msg.pitch, msg.yaw))
        elif kind == "LOCAL_POSITION_NED":
            self.altitude.append((msg.time_boot_ms * 1e-3, -msg.z))
        elif kind == "DEBUG_FLOAT_ARRAY" and msg.array_id == LPV_ARRAY_ID:
            d = msg.data
            self.lpv.append((msg.time_usec * 1e-6, *d[LPV_ROTOR_CMD], d[LPV_RHO_OUTSIDE]))


@dataclass(frozen=True)
class FlightLog:
    """Duck-typed like `sitl.simulate.SimulationLog` for `thesis.figures.plot_run` (time_s,
    euler_rad, altitude_m, rotor_omega_cmd_rad_s, rho_outside_box), one row per ATTITUDE sample."""

    time_s: np.ndarray
    euler_rad: np.ndarray
    altitude_m: np.ndarray
    rotor_omega_cmd_rad_s: np.ndarray
    rho_outside_box: np.ndarray

    def __len__(self) -> int:
        return len(self.time_s)


def _held(t_grid: np.ndarray, t: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Zero-order hold: for each grid time the last sample at or before it (the first one before)."""
    idx = np.clip(np.searchsorted(t, t_grid, side="right") - 1, 0, len(t) - 1)
    return values[idx]


def merge(rec: TelemetryRecorder, t_start_s: float, t_end_s: float) -> FlightLog:
    """The recorded streams on the ATTITUDE grid within [t_start_s, t_end_s] (vehicle time)."""
    if not rec.attitude or not rec.altitude or not rec.lpv:
        raise ValueError(f"telemetry missing: {len(rec.attitude)} ATTITUDE, {len(rec.altitude)} "
                         f"LOCAL_POSITION_NED, {len(rec.lpv)} DEBUG_FLOAT_ARRAY samples")
    att = np.array(sorted(set(rec.attitude)))
    alt = np.array(sorted(set(rec.altitude)))
    lpv = np.array(sorted(set(rec.lpv)))
    keep = (att[:, 0] >= t_start_s) & (att[:, 0] <= t_end_s)
    if keep.sum() < 10:
        raise ValueError(f"only {int(keep.sum())} ATTITUDE samples in the scenario window")
    t = att[keep, 0]
    return FlightLog(
        time_s=t,
        euler_rad=att[keep, 1:4],
        altitude_m=np.interp(t, alt[:, 0], alt[:, 1]),
        rotor_omega_cmd_rad_s=_held(t, lpv[:, 0], lpv[:, 1:5]),
        rho_outside_box=_held(t, lpv[:, 0], lpv[:, 5]) > 0.5,
    )


def write_csv(path: Path, log: FlightLog, reference: np.ndarray, response: np.ndarray, t0_s: float) -> Path:
    """One row per sample: scenario time, vehicle time, reference, response, altitude, rotor commands."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_s", "vehicle_time_s", "phi_ref_rad", "theta_ref_rad", "psi_ref_rad", "z_ref_m",
                    "phi_rad", "theta_rad", "psi_rad", "z_m", "altitude_m",
                    "omega1_cmd_rad_s", "omega2_cmd_rad_s", "omega3_cmd_rad_s", "omega4_cmd_rad_s", "rho_outside"])
        for k in range(len(log)):
            w.writerow([f"{log.time_s[k] - t0_s:.4f}", f"{log.time_s[k]:.4f}",
                        *(f"{v:.6g}" for v in reference[k]), *(f"{v:.6g}" for v in response[k]),
                        f"{log.altitude_m[k]:.4f}", *(f"{v:.2f}" for v in log.rotor_omega_cmd_rad_s[k]),
                        int(log.rho_outside_box[k])])
    return path
