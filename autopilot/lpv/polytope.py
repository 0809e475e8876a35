"""Bounding-box polytope of the scheduling parameters with multilinear vertex weights (Apkarian).

Vertex i takes rho_j = upper_j where bit j of i is set, lower_j otherwise. The weights

    pi_i(rho) = prod_j ( t_j if bit j of i else 1 - t_j ),  t_j = (rho_j - lower_j) / (upper_j - lower_j)

are >= 0, sum to 1, and reproduce any multi-affine matrix function exactly inside the box:
M(rho) = sum_i pi_i(rho) M(vertex_i).
"""
from __future__ import annotations

import math

import numpy as np

from autopilot.lpv.box import SchedulingBox


class Polytope:
    """Vertices and weights of a box in R^N (2^N vertices)."""

    def __init__(self, box: SchedulingBox):
        self.box = box
        self.lower = box.lower_array
        self.upper = box.upper_array
        self.n_params = self.lower.size
        self.n_vertices = 1 << self.n_params
        idx = np.arange(self.n_vertices)
        bits = (idx[:, None] >> np.arange(self.n_params)[None, :]) & 1
        self.vertices = np.where(bits == 1, self.upper, self.lower)
        self.vertices.setflags(write=False)
        self._inv_span = 1.0 / (self.upper - self.lower)
        self._lower = [float(v) for v in self.lower]
        self._upper = [float(v) for v in self.upper]
        self.clip_count = 0

    def clip(self, rho) -> tuple[list[float], bool]:
        """The parameters rho (of the box's parameterisation) clipped into the box, and whether
        they were outside (the guarantee was left).

        Non-finite entries are replaced by the box centre and count as outside. Plain floats (it
        runs every control step; the readable numpy form is `autopilot.control.readable.clip_to_box`).
        """
        out, outside = [], False
        inf = math.inf
        for v, lo, hi in zip(rho, self._lower, self._upper):
            v = float(v)
            if not lo <= v <= hi:
                outside = True
                if -inf < v < lo:
                    v = lo
                elif hi < v < inf:
                    v = hi
                else:  # NaN or ±inf
                    v = 0.5 * (lo + hi)
            out.append(v)
        if outside:
            self.clip_count += 1
        return out, outside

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
