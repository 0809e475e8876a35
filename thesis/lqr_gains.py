"""An uncertified stand-in gain schedule: LQR at every vertex of the scheduling box.

K(rho) = sum_i pi_i(rho) K_i with K_i the LQR gain of the frozen vertex model (A_aug(v_i), B_AUG).
It stabilises every frozen vertex model but carries no LMI certificate (no common Lyapunov
matrix, no pole region); it exists so that the study can run where the LMI solver is not
available (`lpv-thesis --gains lqr`). The thesis' design is `--gains lmi` (autopilot.lpv.design).
"""
from __future__ import annotations

import numpy as np
import scipy.linalg

from autopilot.lpv.box import SchedulingBox
from autopilot.lpv.model import B_AUG, LpvModel
from autopilot.lpv.polytope import Polytope
from quadrotor.vehicle import VehicleParams

# state weights on [z', z, phi', phi, theta', theta, psi', psi, xu1..4], input weight
Q_DIAG = (4.0, 40.0, 1.0, 400.0, 1.0, 400.0, 1.0, 100.0, 1e-4, 1e-4, 1e-4, 1e-4)
R_WEIGHT = 1e-3


class VertexLqrSchedule:
    """K(rho) interpolated multilinearly between vertex LQR gains (module docstring)."""

    def __init__(self, vehicle: VehicleParams, box: SchedulingBox):
        self.polytope = Polytope(box)
        model = LpvModel(vehicle)
        q, r = np.diag(Q_DIAG), np.eye(4) * R_WEIGHT
        gains = []
        for v in self.polytope.vertices:
            a = model.a_aug(v)
            p = scipy.linalg.solve_continuous_are(a, B_AUG, q, r)
            gains.append(-np.linalg.solve(r, B_AUG.T @ p))
        self.vertex_gains = np.array(gains)  # (2^N, 4, 12)
        self._flat = self.vertex_gains.reshape(len(gains), -1)

    def gain(self, rho: np.ndarray) -> np.ndarray:
        rho_c, _ = self.polytope.clip(rho)
        return (self.polytope.weights(rho_c) @ self._flat).reshape(4, 12)

    def feedback(self, rho: np.ndarray, e_aug: np.ndarray) -> np.ndarray:
        return self.gain(rho) @ e_aug


class LqrDesign:
    """Design-shaped holder (`.schedule`, `.box`) of the stand-in schedule."""

    def __init__(self, vehicle: VehicleParams, box: str = "thesis"):
        self.box = SchedulingBox.by_name(box)
        self.schedule = VertexLqrSchedule(vehicle, self.box)
        self.certified = False
