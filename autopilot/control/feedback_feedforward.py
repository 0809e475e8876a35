"""Scheme 1: feedback with feed-forward (thesis 4.12).

    w[k] = w_ref[k] + K(p[k]) [x_aug[k] - x_aug_ref[k]; xi[k]],   x_aug_ref = [x_ref; u_ref]

the particular case G = I, Q = I, M = 0 of (4.6), with the integrators xi' = (x - x_ref)_c of the
design's channels (none in the thesis' design). x_ref, u_ref come from the reference generator
and the feed-forward inverse (`LpvController`); w_ref is the exact one-period prefilter inverse of
u_ref. For the design model the tracking error obeys
e' = (A_big(p) + B K(p)) e + d, where d = f(x_ref + e) - f(x_ref) - A(rho) e collects what the
quasi-LPV form does not make linear in e (d = 0 at e = 0).
"""
from __future__ import annotations

import numpy as np

from autopilot.control.lpv_controller import LpvController


class FeedbackFeedforward(LpvController):
    """Scheme 1 (module docstring)."""

    scheme = 1
    name = "feedback + feed-forward"

    def _law(self, x: np.ndarray, rho: np.ndarray, p_c) -> tuple[np.ndarray, np.ndarray]:
        xr, ur = self.x_ref.tolist(), self.u_ref.tolist()
        e = self.aug_error(x.tolist(), self.prefilter.xu.tolist(), xr, ur)
        fb = self.schedule.feedback(p_c, e).tolist()
        w = np.array([a + b for a, b in zip(self.w_ref.tolist(), fb)])
        return w, np.array(xr + ur)
