"""Bounding-box polytope of the scheduling vector with multilinear vertex weights (Apkarian).

Vertex i takes rho_j = upper_j where bit j of i is set, lower_j otherwise. The weights

    pi_i(rho) = prod_j ( t_j if bit j of i else 1 - t_j ),  t_j = (rho_j - lower_j) / (upper_j - lower_j)

are >= 0, sum to 1, and reproduce any multi-affine matrix function exactly inside the box:
M(rho) = sum_i pi_i(rho) M(vertex_i).
"""
from __future__ import annotations

import numpy as np

from autopilot.lpv.box import SchedulingBox


class Polytope:
    """Vertices and weights of a box in R^N (2^N vertices)."""

    def __init__(self, box: SchedulingBox):
        self.box = box
        self.lower = box.rho_lower.copy()
        self.upper = box.rho_upper.copy()
        self.n_params = self.lower.size
        self.n_vertices = 1 << self.n_params
        idx = np.arange(self.n_vertices)
        bits = (idx[:, None] >> np.arange(self.n_params)[None, :]) & 1
        self.vertices = np.where(bits == 1, self.upper, self.lower)
        self.vertices.setflags(write=False)
        self._inv_span = 1.0 / (self.upper - self.lower)
        self.clip_count = 0

    def clip(self, rho: np.ndarray) -> tuple[np.ndarray, bool]:
        """rho clipped into the box, and whether it was outside (the guarantee was left).

        Non-finite entries are replaced by the box centre and count as outside.
        """
        rho = np.asarray(rho, dtype=float)
        finite = np.isfinite(rho)
        safe = np.where(finite, rho, 0.5 * (self.lower + self.upper))
        clipped = np.minimum(np.maximum(safe, self.lower), self.upper)
        outside = bool((not finite.all()) or np.any(clipped != safe))
        if outside:
            self.clip_count += 1
        return clipped, outside

    def coordinates(self, rho: np.ndarray) -> np.ndarray:
        """t in [0, 1]^N of an (already clipped) rho."""
        return (np.asarray(rho, dtype=float) - self.lower) * self._inv_span

    def weights(self, rho: np.ndarray) -> np.ndarray:
        """pi(rho) (2^N,) for rho inside the box (clip first)."""
        t = np.clip(self.coordinates(rho), 0.0, 1.0)
        w = np.ones(1)
        for j in range(self.n_params):
            # entries with bit j set land at index + 2^j: [(1 - t_j) w, t_j w]
            w = np.concatenate([w * (1.0 - t[j]), w * t[j]])
        return w
