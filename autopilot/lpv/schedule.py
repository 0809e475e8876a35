"""The gain schedule K(rho) = sum_i pi_i(rho) K_i, evaluated in every control step.

Allocation-free after construction: all intermediate arrays are preallocated and the numpy calls
write into them (`out=`). The returned arrays are views into internal buffers, valid until the next
call; copy them if you keep them.
"""
from __future__ import annotations

import numpy as np

from autopilot.lpv.polytope import Polytope


class GainSchedule:
    """Vertex gains K_i (2^N, n_u, n_x) and their multilinear interpolation over the polytope.

    `gain(rho)` clips rho into the box first (the polytope counts how often it had to), so K stays
    a convex combination of certified vertex gains; `last_outside` tells whether the last call left
    the box.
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
        self._lower, self._upper = polytope.lower, polytope.upper
        self._inv_span = 1.0 / (polytope.upper - polytope.lower)
        bits = (np.arange(n_v)[:, None] >> np.arange(n)[None, :]) & 1
        # pair[0] = 1 - t, pair[1] = t, flattened: index bit * n + j picks the factor of vertex i
        self._take = (bits * n + np.arange(n)[None, :]).astype(np.intp)
        self._k_flat = self.vertex_gains.reshape(n_v, -1)
        self._t = np.empty(n)
        self._pair = np.empty((2, n))
        self._factors = np.empty((n_v, n))
        self._w = np.empty(n_v)
        self._k = np.empty(self.n_u * self.n_x)
        self._k_view = self._k.reshape(self.n_u, self.n_x)
        self._out = np.empty(self.n_u)
        self.last_outside = False

    def weights(self, rho: np.ndarray) -> np.ndarray:
        """pi(rho) of the clipped rho (view into an internal buffer)."""
        t = self._t
        np.subtract(rho, self._lower, out=t)
        np.multiply(t, self._inv_span, out=t)
        finite = np.isfinite(t)
        if not finite.all():
            t[~finite] = 0.5
            self.last_outside = True
            self.polytope.clip_count += 1
        elif t.min() < 0.0 or t.max() > 1.0:
            self.last_outside = True
            self.polytope.clip_count += 1
        else:
            self.last_outside = False
        np.clip(t, 0.0, 1.0, out=t)
        np.subtract(1.0, t, out=self._pair[0])
        self._pair[1] = t
        np.take(self._pair.ravel(), self._take, out=self._factors)
        np.prod(self._factors, axis=1, out=self._w)
        return self._w

    def gain(self, rho: np.ndarray) -> np.ndarray:
        """K(rho) (n_u, n_x), view into an internal buffer."""
        np.dot(self.weights(rho), self._k_flat, out=self._k)
        return self._k_view

    def feedback(self, rho: np.ndarray, e_aug: np.ndarray) -> np.ndarray:
        """K(rho) @ e_aug (n_u,), view into an internal buffer."""
        np.dot(self.gain(rho), e_aug, out=self._out)
        return self._out
