"""Independent verification of a synthesis result with numpy only (docs/lpv_design.md §4).

Nothing from the solver is trusted: given X and the vertex gains K_i, this recomputes
  1. X > 0 (Lyapunov matrix positive definite);
  2. every vertex LMI's largest eigenvalue (scaled coordinates, as posed) below -margin;
  3. every vertex closed loop A_i + B K_i with its eigenvalues inside the region;
  4. frozen-parameter closed loops A(p) + B K(p) at random interior p inside the region;
  5. the decay rate the common Lyapunov matrix proves, for any variation of p in the box:
     with P = X^-1 and V = e' P e, V' <= -2 r V where
         2 r = min over points of -lambda_max(P^-1/2 (A_cl' P + P A_cl) P^-1/2),
     evaluated at every vertex (A_cl(p) is a convex combination of the vertex loops and the
     expression is convex in A_cl, so the vertices bound the box) and at the random points;
     r >= alpha is required (it is the half-plane LMI read as a rate);
  6. the closed loop at the loop rate stable (spectral radius < 1) at every vertex and random
     point, discretised as the controller runs it: [x; xu] by the zero-order hold of w, the
     integrator states by forward Euler, xi[k+1] = xi[k] + dt e_c[k] (`discrete_closed_loop`).
A result is `verified` only if all hold.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import scipy.linalg

from autopilot.lpv.model import LpvModel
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
    min_decay_rate: float  # r of check 5 [1/s]: V = e' X^-1 e decays at least as e^{-2 r t}
    failures: tuple[str, ...]

    def as_dict(self) -> dict:
        return asdict(self)


def lmi_max_eigs(region: Region, a_s: np.ndarray, b_s: np.ndarray, x_s: np.ndarray, y_s: np.ndarray) -> list[float]:
    """Largest eigenvalue of each of the region's LMIs at one vertex (scaled coordinates)."""
    return [float(v[0]) for v in lmi_max_eigs_batched(region, a_s[None], b_s, x_s, y_s[None])]


def lmi_max_eigs_batched(region: Region, a_s: np.ndarray, b_s: np.ndarray, x_s: np.ndarray,
                         y_s: np.ndarray) -> list[np.ndarray]:
    """Per LMI of the region, the largest eigenvalue at each of N vertices (a_s (N, n, n),
    y_s (N, m, n); scaled coordinates), with M = A X + B Y written out:
    half-plane M + M' + 2 alpha X, disk [[-r X, q X + M], [q X + M', -r X]],
    cone [[s (M + M'), c (M - M')], [c (M' - M), s (M + M')]]."""
    m = a_s @ x_s + b_s @ y_s
    mt = np.swapaxes(m, 1, 2)
    xb = np.broadcast_to(x_s, m.shape)
    out = []
    if region.alpha is not None:
        out.append(np.linalg.eigvalsh(m + mt + 2.0 * region.alpha * xb)[:, -1])
    if region.disk_r is not None:
        r, q = region.disk_r, region.disk_q
        top = np.concatenate([-r * xb, q * xb + m], axis=2)
        bottom = np.concatenate([q * xb + mt, -r * xb], axis=2)
        out.append(np.linalg.eigvalsh(np.concatenate([top, bottom], axis=1))[:, -1])
    if region.cone_deg is not None:
        t = math.radians(region.cone_deg)
        sn, c = math.sin(t), math.cos(t)
        top = np.concatenate([sn * (m + mt), c * (m - mt)], axis=2)
        bottom = np.concatenate([c * (mt - m), sn * (m + mt)], axis=2)
        out.append(np.linalg.eigvalsh(np.concatenate([top, bottom], axis=1))[:, -1])
    return out


def discrete_closed_loop(a_aug: np.ndarray, b_aug: np.ndarray, gain: np.ndarray, dt_s: float,
                         integrator_positions: tuple[int, ...] = ()) -> np.ndarray:
    """The closed loop over one period as the controller runs it: F = Phi + Gamma K.

    The first n - n_i states ([x; xu]) by the zero-order hold of w over dt (Phi_p = e^{A_p dt}),
    the n_i integrator states (last) by forward Euler, xi[k+1] = xi[k] + dt x_pos[k]:

        Phi = [[Phi_p, 0], [dt C_I, I]],   Gamma = [Gamma_p; 0],   C_I picks the positions.

    Batched: a_aug (..., n, n) and gain (..., m, n) give (..., n, n).
    """
    n, m = b_aug.shape
    n_i = len(integrator_positions)
    n_p = n - n_i
    lead = np.broadcast_shapes(np.shape(a_aug)[:-2], np.shape(gain)[:-2])
    big = np.zeros(lead + (n_p + m, n_p + m))
    big[..., :n_p, :n_p] = np.asarray(a_aug)[..., :n_p, :n_p]
    big[..., :n_p, n_p:] = b_aug[:n_p]
    flat = big.reshape(-1, n_p + m, n_p + m) * dt_s  # one expm per matrix: scipy's batched form is slower here
    e = np.array([scipy.linalg.expm(b) for b in flat]).reshape(big.shape)
    phi = np.zeros(lead + (n, n))
    phi[..., :n_p, :n_p] = e[..., :n_p, :n_p]
    for k, pos in enumerate(integrator_positions):
        phi[..., n_p + k, pos] = dt_s
        phi[..., n_p + k, n_p + k] = 1.0
    gamma = np.zeros(lead + (n, m))
    gamma[..., :n_p, :] = e[..., :n_p, n_p:]
    return phi + gamma @ gain


def discrete_radius(a_aug: np.ndarray, b_aug: np.ndarray, gain: np.ndarray, dt_s: float,
                    integrator_positions: tuple[int, ...] = ()) -> float:
    """Spectral radius of `discrete_closed_loop` (w held over dt; integrators forward Euler); the
    largest over a batch."""
    return float(np.max(np.abs(np.linalg.eigvals(discrete_closed_loop(a_aug, b_aug, gain, dt_s,
                                                                     integrator_positions)))))


def motor_mismatch_radius(model: LpvModel, p: np.ndarray, gain: np.ndarray, dt_s: float, plant_tau_s: float) -> float:
    """Spectral radius of the frozen loop at parameters p when the real motor's time constant is
    `plant_tau_s` and the controller keeps its model (not certified: the certificate assumes the
    modelled motor). Discrete state [x; O; xu; xi]: the plant [x; O] with
    x' = A x + B(p) O, O' = (c - O)/tau_plant (O = c for tau_plant = 0) under the held command c;
    the controller's xu[k+1] = a xu[k] + (1 - a) w[k], w = K [x; xu; xi], xi by forward Euler;
    c = clip(w) with the motor as prefilter, c = xu[k+1] with the filter (the lead of
    `motor_lag.py` acts on the reference only). Linear: clipping is not modelled."""
    a = model.a_aug(p)
    n_x, n_u = 8, model.n_u
    pos = tuple(model.integrator_positions)
    n_o = n_u if plant_tau_s > 0.0 else 0
    n_c = n_x + n_o
    cont = np.zeros((n_c + n_u, n_c + n_u))
    cont[:n_x, :n_x] = a[:n_x, :n_x]
    if n_o:
        cont[:n_x, n_x:n_c] = a[:n_x, n_x:n_x + n_u]
        cont[n_x:n_c, n_x:n_c] = -np.eye(n_u) / plant_tau_s
        cont[n_x:n_c, n_c:] = np.eye(n_u) / plant_tau_s
    else:
        cont[:n_x, n_c:] = a[:n_x, n_x:n_x + n_u]
    e = scipy.linalg.expm(cont * dt_s)
    phi, gamma = e[:n_c, :n_c], e[:n_c, n_c:]
    beta = math.exp(-model.prefilter_pole_rad_s * dt_s)
    dim = n_c + n_u + len(pos)
    w_row = np.zeros((n_u, dim))  # w = K_x x + K_u xu + K_xi xi
    w_row[:, :n_x] = gain[:, :n_x]
    w_row[:, n_c:n_c + n_u] = gain[:, n_x:n_x + n_u]
    w_row[:, n_c + n_u:] = gain[:, n_x + n_u:]
    xu_next = (1.0 - beta) * w_row
    xu_next[:, n_c:n_c + n_u] += beta * np.eye(n_u)
    cmd = w_row if model.options.prefilter.name == "MOTOR" else xu_next
    f = np.zeros((dim, dim))
    f[:n_c, :n_c] = phi
    f[:n_c] += gamma @ cmd
    f[n_c:n_c + n_u] = xu_next
    for k, ps in enumerate(pos):
        f[n_c + n_u + k, ps] = dt_s
        f[n_c + n_u + k, n_c + n_u + k] = 1.0
    return float(np.max(np.abs(np.linalg.eigvals(f))))


def decay_rate(a_cl_s: np.ndarray, x_s_half: np.ndarray, x_s_half_inv: np.ndarray) -> float:
    """r with V' <= -2 r V for V = e' X^-1 e under e' = A_cl e (scaled coordinates, X^1/2 given):
    2 r = -lambda_max(X^1/2 A' X^-1/2 + X^-1/2 A X^1/2) (check 5 of the module docstring); the
    smallest over a batch a_cl_s (..., n, n)."""
    m = x_s_half_inv @ a_cl_s @ x_s_half
    return float(-0.5 * np.linalg.eigvalsh(m + np.swapaxes(m, -1, -2))[..., -1].max())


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
    b_aug = np.asarray(model.b_aug, dtype=float)
    n, m = b_aug.shape
    vertex_gains = np.asarray(vertex_gains, dtype=float)
    if vertex_gains.shape != (n_v, m, n) or not np.all(np.isfinite(vertex_gains)):
        raise ValueError(f"vertex gains must be finite with shape {(n_v, m, n)}")
    s = np.asarray(state_scaling, dtype=float)
    s_mat, s_inv = np.diag(s), np.diag(1.0 / s)
    x_s = s_mat @ x_lyap @ s_mat
    x_s = 0.5 * (x_s + x_s.T)
    x_min = float(np.linalg.eigvalsh(x_s)[0])
    if not x_min > 0.0:
        failures.append(f"X not positive definite (min eig {x_min:.3g})")
    b_s = s_mat @ b_aug
    dt = 1.0 / loop_hz
    ints = tuple(model.integrator_positions)
    lam, vec = np.linalg.eigh(x_s)
    lam = np.maximum(lam, 1e-300)
    x_half, x_half_inv = (vec * np.sqrt(lam)) @ vec.T, (vec / np.sqrt(lam)) @ vec.T
    # vertices (batched: every vertex at once)
    a_v = np.array([model.a_aug(v) for v in poly.vertices])
    a_s = s_mat @ a_v @ s_inv
    y_s = (vertex_gains @ s_inv) @ x_s  # K_s = K S^-1, Y_s = K_s X_s
    worst_lmi = max(float(v.max()) for v in lmi_max_eigs_batched(region, a_s, b_s, x_s, y_s))
    a_cl = a_v + b_aug @ vertex_gains
    eig = np.linalg.eigvals(a_cl)
    max_re, max_abs = float(eig.real.max()), float(np.abs(eig).max())
    min_dist = region.distance_inside(eig.ravel())
    min_rate = decay_rate(s_mat @ a_cl @ s_inv, x_half, x_half_inv)
    max_rad = discrete_radius(a_v, b_aug, vertex_gains, dt, ints)
    min_lmi_margin = float(-worst_lmi)
    if not min_lmi_margin >= margin:
        failures.append(f"LMI margin {min_lmi_margin:.3g} below required {margin:.3g}")
    if not min_dist > 0.0:
        failures.append(f"vertex eigenvalue outside the region (distance {min_dist:.3g})")

    # random interior points, frozen
    rng = np.random.default_rng(seed)
    pts = rng.uniform(poly.lower, poly.upper, (n_interior, poly.n_params))
    k_int = np.tensordot(np.array([poly.weights(p) for p in pts]), vertex_gains, axes=1)
    a_int = np.array([model.a_aug(p) for p in pts])
    a_cl_int = a_int + b_aug @ k_int
    eig_int = np.linalg.eigvals(a_cl_int)
    dist = np.array([region.distance_inside(e) for e in eig_int])
    interior_fail = int(np.sum(~(dist > 0.0)))
    min_dist_int = float(dist.min()) if n_interior else math.inf
    if n_interior:
        min_rate = min(min_rate, decay_rate(s_mat @ a_cl_int @ s_inv, x_half, x_half_inv))
        max_rad = max(max_rad, discrete_radius(a_int, b_aug, k_int, dt, ints))
    if interior_fail:
        failures.append(f"{interior_fail}/{n_interior} interior frozen-rho closed loops outside the region")
    if region.alpha is not None and not min_rate >= region.alpha:
        failures.append(f"common-X decay rate {min_rate:.4g} below alpha {region.alpha:g}")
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
        min_decay_rate=float(min_rate),
        failures=tuple(failures),
    )


def min_stable_loop_hz(model: LpvModel, poly: Polytope, vertex_gains: np.ndarray, lo_hz: float = 5.0, hi_hz: float = 5000.0) -> float:
    """Lowest loop rate at which every vertex ZOH closed loop is stable (bisection on log rate)."""
    a_v = np.array([model.a_aug(v) for v in poly.vertices])
    b_aug = np.asarray(model.b_aug, dtype=float)
    ints = tuple(model.integrator_positions)

    def stable(hz: float) -> bool:
        return discrete_radius(a_v, b_aug, vertex_gains, 1.0 / hz, ints) < 1.0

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
