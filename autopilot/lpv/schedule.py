"""The gain schedule K(rho) = sum_i pi_i(rho) K_i, evaluated in every control step.

The multilinear weights factor over any split of the parameters: with the low n_a parameter bits
forming index a and the high n_b bits index b (vertex i = a + 2^n_a b),

    pi_i = wa_a(t_0..t_{n_a-1}) * wb_b(t_{n_a}..t_{N-1}),
    K(rho) = sum_a wa_a sum_b wb_b K_{a + 2^n_a b},

so two small weight vectors (16 entries each for N = 8; 16 and 32 for the 9 parameters of the
thrust-gain box, 512 vertices), built in plain Python from the parameters, and two matrix-vector
products replace the 2^N-entry weight vector. Allocation-free after
construction apart from the two 16-entry Python lists: numpy writes into preallocated buffers.
The returned arrays are views into internal buffers, valid until the next call; copy them to keep.
"""
from __future__ import annotations

import numpy as np

from autopilot.lpv.polytope import Polytope


def _weights_1d(t: list[float]) -> list[float]:
    """Multilinear weights of a box in len(t) parameters (bit j of the index <-> t[j])."""
    w = [1.0]
    for tj in t:
        c = 1.0 - tj
        w = [x * c for x in w] + [x * tj for x in w]
    return w


class GainSchedule:
    """Vertex gains K_i (2^N, n_u, n_x) and their multilinear interpolation over the polytope.

    `gain(rho)` clips rho into the box first (the polytope counts how often it had to), so K stays
    a convex combination of certified vertex gains; `last_outside` tells whether the last call left
    the box (non-finite entries count as outside and take the box centre).
    """

    def __init__(self, polytope: Polytope, vertex_gains: np.ndarray):
        vertex_gains = np.asarray(vertex_gains, dtype=float)
        n_v = polytope.n_vertices
        if vertex_gains.ndim != 3 or vertex_gains.shape[0] != n_v:
            raise ValueError(f"vertex_gains must be ({n_v}, n_u, n_x), got {vertex_gains.shape}")
        if not np.all(np.isfinite(vertex_gains)):
            raise ValueError("vertex gains contain non-finite values")
        self.polytope = polytope
        self.vertex_gains = vertex_gains.copy()
        self.vertex_gains.setflags(write=False)
        self.n_u, self.n_x = vertex_gains.shape[1:]
        n = polytope.n_params
        self._n_a = n // 2
        n_a, n_b = 1 << self._n_a, 1 << (n - self._n_a)
        size = self.n_u * self.n_x
        # [b, a * size + k] = K_{a + n_a b} flattened: contracting b first leaves (n_a, size)
        self._k_b = np.ascontiguousarray(self.vertex_gains.reshape(n_b, n_a * size))
        self._lower = [float(v) for v in polytope.lower]
        self._inv_span = [float(v) for v in 1.0 / (polytope.upper - polytope.lower)]
        self._wa = np.empty(n_a)
        self._wb = np.empty(n_b)
        self._partial = np.empty(n_a * size)
        self._partial_view = self._partial.reshape(n_a, size)
        self._k = np.empty(size)
        self._k_view = self._k.reshape(self.n_u, self.n_x)
        self._out = np.empty(self.n_u)
        self.last_outside = False

    def _coordinates(self, rho) -> list[float]:
        """Box coordinates t in [0, 1] of rho (the box's parameters), clipped; sets last_outside."""
        if len(rho) != len(self._lower):
            raise ValueError(f"the box has {len(self._lower)} parameters, got {len(rho)}")
        t = []
        outside = False
        for r, lo, inv in zip(rho, self._lower, self._inv_span):
            v = (float(r) - lo) * inv
            if not 0.0 <= v <= 1.0:  # also catches NaN
                outside = True
                v = 0.0 if v < 0.0 else 1.0 if v > 1.0 else 0.5
            t.append(v)
        self.last_outside = outside
        if outside:
            self.polytope.clip_count += 1
        return t

    def weights(self, rho: np.ndarray) -> np.ndarray:
        """pi(rho) (2^N,) of the clipped rho (allocates: for tests and analysis, not the loop)."""
        t = self._coordinates(rho)
        wa = np.array(_weights_1d(t[: self._n_a]))
        wb = np.array(_weights_1d(t[self._n_a :]))
        return np.outer(wb, wa).ravel()

    def gain(self, rho: np.ndarray) -> np.ndarray:
        """K(rho) (n_u, n_x), view into an internal buffer."""
        t = self._coordinates(rho)
        self._wa[:] = _weights_1d(t[: self._n_a])
        self._wb[:] = _weights_1d(t[self._n_a :])
        np.dot(self._wb, self._k_b, out=self._partial)
        np.dot(self._wa, self._partial_view, out=self._k)
        return self._k_view

    def feedback(self, rho: np.ndarray, e_aug: np.ndarray) -> np.ndarray:
        """K(rho) @ e_aug (n_u,), view into an internal buffer."""
        np.dot(self.gain(rho), e_aug, out=self._out)
        return self._out
