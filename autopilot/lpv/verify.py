"""Independent verification of a synthesis result with numpy only (docs/lpv_design.md §4).

Nothing from the solver is trusted: given X and the vertex gains K_i, this recomputes
  1. X > 0 (Lyapunov matrix positive definite);
  2. every vertex LMI's largest eigenvalue (scaled coordinates, as posed) below -margin;
  3. every vertex closed loop A_i + B K_i with its eigenvalues inside the region;
  4. frozen-parameter closed loops A(rho) + B K(rho) at random interior rho inside the region;
  5. the ZOH-discretised closed loop at the loop rate stable (spectral radius < 1) at every
     vertex and at the random points.
A result is `verified` only if all hold.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import scipy.linalg

from autopilot.lpv.model import B_AUG, N_AUG, LpvModel
from autopilot.lpv.polytope import Polytope
from autopilot.lpv.regions import Region


@dataclass(frozen=True)
class VerificationReport:
    verified: bool
    x_min_eig: float
    min_lmi_margin: float  # min over vertices and LMIs of -lambda_max (scaled); > 0 required
    max_real_part: float  # largest Re of any vertex closed-loop eigenvalue
    max_abs_eig: float
    min_region_distance_vertices: float  # > 0: all vertex eigenvalues inside the region
    interior_points: int
    interior_failures: int
    min_region_distance_interior: float
    loop_hz: float
    discrete_ok: bool
    max_discrete_radius: float
    max_gain_norm: float
    failures: tuple[str, ...]

    def as_dict(self) -> dict:
        return asdict(self)


def lmi_max_eigs(region: Region, a_s: np.ndarray, b_s: np.ndarray, x_s: np.ndarray, y_s: np.ndarray) -> list[float]:
    """Largest eigenvalue of each of the region's LMIs at one vertex (scaled coordinates)."""
    m = a_s @ x_s + b_s @ y_s
    out = []
    if region.alpha is not None:
        out.append(np.linalg.eigvalsh(m + m.T + 2.0 * region.alpha * x_s)[-1])
    if region.disk_r is not None:
        r, q = region.disk_r, region.disk_q
        out.append(np.linalg.eigvalsh(np.block([[-r * x_s, q * x_s + m], [q * x_s + m.T, -r * x_s]]))[-1])
    if region.cone_deg is not None:
        t = math.radians(region.cone_deg)
        s, c = math.sin(t), math.cos(t)
        out.append(np.linalg.eigvalsh(np.block([[s * (m + m.T), c * (m - m.T)], [c * (m.T - m), s * (m + m.T)]]))[-1])
    return out


def discrete_radius(a_cl_cont: np.ndarray, a_aug: np.ndarray, gain: np.ndarray, dt_s: float) -> float:
    """Spectral radius of the ZOH closed loop x+ = (Phi + Gamma K) x, Phi = e^{A dt}, w held over dt."""
    n, m = a_aug.shape[0], B_AUG.shape[1]
    big = np.zeros((n + m, n + m))
    big[:n, :n] = a_aug
    big[:n, n:] = B_AUG
    e = scipy.linalg.expm(big * dt_s)
    phi, gamma = e[:n, :n], e[:n, n:]
    return float(np.max(np.abs(np.linalg.eigvals(phi + gamma @ gain))))


def verify(
    model: LpvModel,
    poly: Polytope,
    region: Region,
    x_lyap: np.ndarray,
    vertex_gains: np.ndarray,
    state_scaling: np.ndarray,
    *,
    loop_hz: float,
    margin: float,
    n_interior: int = 200,
    seed: int = 0,
) -> VerificationReport:
    """Check a design (module docstring). `margin` is the LMI margin the result must keep."""
    failures: list[str] = []
    n_v = poly.n_vertices
    vertex_gains = np.asarray(vertex_gains, dtype=float)
    if vertex_gains.shape != (n_v, B_AUG.shape[1], N_AUG) or not np.all(np.isfinite(vertex_gains)):
        raise ValueError(f"vertex gains must be finite with shape {(n_v, 4, N_AUG)}")
    s = np.asarray(state_scaling, dtype=float)
    s_mat, s_inv = np.diag(s), np.diag(1.0 / s)
    x_s = s_mat @ x_lyap @ s_mat
    x_s = 0.5 * (x_s + x_s.T)
    x_min = float(np.linalg.eigvalsh(x_s)[0])
    if not x_min > 0.0:
        failures.append(f"X not positive definite (min eig {x_min:.3g})")
    b_s = s_mat @ B_AUG
    dt = 1.0 / loop_hz
    worst_lmi = -np.inf
    max_re, max_abs, min_dist, max_rad = -np.inf, 0.0, np.inf, 0.0
    for i, v in enumerate(poly.vertices):
        a = model.a_aug(v)
        k = vertex_gains[i]
        a_s = s_mat @ a @ s_inv
        y_s = (k @ s_inv) @ x_s  # K_s = K S^-1, Y_s = K_s X_s
        worst_lmi = max(worst_lmi, max(lmi_max_eigs(region, a_s, b_s, x_s, y_s)))
        a_cl = a + B_AUG @ k
        eig = np.linalg.eigvals(a_cl)
        max_re = max(max_re, float(eig.real.max()))
        max_abs = max(max_abs, float(np.abs(eig).max()))
        min_dist = min(min_dist, region.distance_inside(eig))
        max_rad = max(max_rad, discrete_radius(a_cl, a, k, dt))
    min_lmi_margin = float(-worst_lmi)
    if not min_lmi_margin >= margin:
        failures.append(f"LMI margin {min_lmi_margin:.3g} below required {margin:.3g}")
    if not min_dist > 0.0:
        failures.append(f"vertex eigenvalue outside the region (distance {min_dist:.3g})")

    rng = np.random.default_rng(seed)
    interior_fail, min_dist_int = 0, np.inf
    for _ in range(n_interior):
        rho = rng.uniform(poly.lower, poly.upper)
        k = np.tensordot(poly.weights(rho), vertex_gains, axes=1)
        a = model.a_aug(rho)
        eig = np.linalg.eigvals(a + B_AUG @ k)
        d = region.distance_inside(eig)
        min_dist_int = min(min_dist_int, d)
        interior_fail += int(not d > 0.0)
        max_rad = max(max_rad, discrete_radius(a + B_AUG @ k, a, k, dt))
    if interior_fail:
        failures.append(f"{interior_fail}/{n_interior} interior frozen-rho closed loops outside the region")
    discrete_ok = bool(max_rad < 1.0)
    if not discrete_ok:
        failures.append(f"ZOH closed loop at {loop_hz:g} Hz unstable (spectral radius {max_rad:.4f})")
    max_gain = float(max(np.linalg.norm(k, 2) for k in vertex_gains))
    return VerificationReport(
        verified=not failures,
        x_min_eig=x_min,
        min_lmi_margin=min_lmi_margin,
        max_real_part=max_re,
        max_abs_eig=max_abs,
        min_region_distance_vertices=float(min_dist),
        interior_points=n_interior,
        interior_failures=interior_fail,
        min_region_distance_interior=float(min_dist_int),
        loop_hz=loop_hz,
        discrete_ok=discrete_ok,
        max_discrete_radius=max_rad,
        max_gain_norm=max_gain,
        failures=tuple(failures),
    )


def min_stable_loop_hz(model: LpvModel, poly: Polytope, vertex_gains: np.ndarray, lo_hz: float = 5.0, hi_hz: float = 5000.0) -> float:
    """Lowest loop rate at which every vertex ZOH closed loop is stable (bisection on log rate)."""
    a_v = [model.a_aug(v) for v in poly.vertices]

    def stable(hz: float) -> bool:
        return all(discrete_radius(a + B_AUG @ k, a, k, 1.0 / hz) < 1.0 for a, k in zip(a_v, vertex_gains))

    if not stable(hi_hz):
        return math.inf
    if stable(lo_hz):
        return lo_hz
    for _ in range(30):
        mid = math.sqrt(lo_hz * hi_hz)
        if stable(mid):
            hi_hz = mid
        else:
            lo_hz = mid
        if hi_hz / lo_hz < 1.01:
            break
    return hi_hz
