"""The polytope's vertex weights pi_i(rho) and the few vertices that dominate K(rho) (for the log).

With box coordinates t_j = clip((rho_j - lo_j) / (hi_j - lo_j), 0, 1) (a non-finite rho_j takes the
box centre, as `autopilot.lpv.schedule.GainSchedule` does) the multilinear weights are

    pi_i(rho) = prod_j ( t_j if bit j of i is set else 1 - t_j ),   sum_i pi_i = 1, pi_i >= 0,

vertex i having parameter j at its upper bound when bit j of i is set (the ordering of
`GainSchedule`). K(rho) = sum_i pi_i K_i (docs/lpv_design.md).
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np


def box_coordinates(rho: Sequence[float], lower: Sequence[float], upper: Sequence[float]) -> list[float]:
    """t_j in [0, 1] for each parameter (clipped; NaN -> 0.5)."""
    if not (len(rho) == len(lower) == len(upper)):
        raise ValueError(f"rho ({len(rho)}), lower ({len(lower)}) and upper ({len(upper)}) differ in length")
    t = []
    for r, lo, hi in zip(rho, lower, upper):
        v = (float(r) - float(lo)) / (float(hi) - float(lo))
        t.append(0.5 if not math.isfinite(v) else min(1.0, max(0.0, v)))
    return t


def vertex_weights(rho: Sequence[float], lower: Sequence[float], upper: Sequence[float]) -> np.ndarray:
    """All 2^N weights pi_i(rho), index i as in `GainSchedule` (bit j <-> parameter j)."""
    w = np.ones(1)
    for tj in box_coordinates(rho, lower, upper):
        w = np.concatenate((w * (1.0 - tj), w * tj))
    return w


def dominant_vertices(rho: Sequence[float], lower: Sequence[float], upper: Sequence[float],
                      k: int = 4) -> tuple[tuple[int, ...], tuple[float, ...]]:
    """The `k` largest weights and their vertex indices, largest first (ties: lower index first).

    Returns
    -------
    (indices, weights), each of length min(k, 2^N).
    """
    w = vertex_weights(rho, lower, upper)
    order = np.argsort(-w, kind="stable")[:k]
    return tuple(int(i) for i in order), tuple(float(w[i]) for i in order)
