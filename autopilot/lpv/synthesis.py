"""LMI pole-placement synthesis over the polytopic LPV model (thesis 2.3.1, 4.1; DESIGN §5).

Find X = X' > 0 and one Y_i per vertex such that, with M_i = A_i X + B Y_i,

    half-plane  Re z < -alpha :  M_i + M_i' + 2 alpha X < 0
    disk |z + q| < r          :  [[-r X, q X + M_i], [q X + M_i', -r X]] < 0
    cone |Im z| < -Re z tan t :  [[sin t (M_i + M_i'), cos t (M_i - M_i')],
                                  [cos t (M_i' - M_i), sin t (M_i + M_i')]] < 0

(Chilali & Gahinet 1996), then K_i = Y_i X^-1 and K(rho) = sum_i pi_i(rho) K_i. With the constant
B of the prefiltered model, A(rho) + B K(rho) = sum_i pi_i (A_i + B K_i) exactly, so the vertex
LMIs hold on the whole box.

Numerics: the problem is posed in scaled coordinates x_s = S x (S diagonal, chosen so that the
weakly actuated altitude and yaw channels see input gains of the order of roll/pitch), with the
normalisation X_s >= I and the objective min kappa, X_s <= kappa I (a well-conditioned Lyapunov
matrix keeps gains moderate). Strict inequalities are imposed with a margin: every LMI <= -margin I.
Exact symmetries of the model (autopilot.lpv.symmetry) reduce the vertex LMIs to one vertex per orbit.
"""
from __future__ import annotations

import math
import os
import sys
import threading
import time
from dataclasses import dataclass
from typing import Callable

import cvxpy as cp
import numpy as np

from autopilot.lpv.model import B_AUG, IPHI_DOT, IPSI, IPSI_DOT, IZ, IZ_DOT, N_AUG, N_U, N_X, LpvModel
from autopilot.lpv.polytope import Polytope
from autopilot.lpv.regions import Region
from autopilot.lpv.symmetry import Symmetry, find_symmetries, invariant_basis, orbits


# faer's supernodal LDL is ~3x faster than the default qdldl on these dense PSD blocks; SCS is the
# fallback when Clarabel fails numerically (bounded: first-order methods can crawl on SDPs).
SOLVER_OPTIONS = {
    "CLARABEL": {"direct_solve_method": "faer"},
    "SCS": {"eps": 1e-7, "max_iters": 100_000, "time_limit_secs": 300.0},
}


class SynthesisInfeasible(RuntimeError):
    """No common X and vertex gains place the poles in the region over the box."""


@dataclass(frozen=True)
class SynthesisResult:
    """Gains and certificate, unscaled: w = K_i x_aug at vertex i, Lyapunov matrix X (P = X^-1)."""

    x_lyap: np.ndarray  # (12, 12)
    vertex_gains: np.ndarray  # (2^N, 4, 12)
    vertex_y: np.ndarray  # (2^N, 4, 12): Y_i = K_i X
    state_scaling: np.ndarray  # (12,) diagonal of S
    margin: float
    solver: str
    status: str
    solve_s: float
    n_lmi_vertices: int  # vertices whose LMIs were posed (orbit representatives)
    symmetries: tuple[str, ...]


def state_scaling(model: LpvModel, poly: Polytope) -> np.ndarray:
    """Diagonal S that balances the input gains of the z, attitude and yaw channels.

    The largest |B(rho)| entry of each channel's acceleration row over the box is brought to the
    roll row's value; the kinematic row of each channel takes the same scale (keeps A_s[z, z'] = 1).
    """
    b_max = np.max(np.abs(np.array([model.b(v) for v in poly.vertices])), axis=(0, 2))
    ref = b_max[IPHI_DOT]
    s = np.ones(N_AUG)
    for rate, pos in ((IZ_DOT, IZ), (IPSI_DOT, IPSI)):
        if b_max[rate] > 0.0:
            s[rate] = s[pos] = ref / b_max[rate]
    return s


def _lmi_blocks(region: Region, m: cp.Expression, x: cp.Expression) -> list[tuple[str, cp.Expression, int]]:
    """The region's LMIs in M and X as (name, symmetric expression < 0, size)."""
    out = []
    if region.alpha is not None:
        out.append(("half-plane", m + m.T + 2.0 * region.alpha * x, N_AUG))
    if region.disk_r is not None:
        r, q = region.disk_r, region.disk_q
        out.append(("disk", cp.bmat([[-r * x, q * x + m], [q * x + m.T, -r * x]]), 2 * N_AUG))
    if region.cone_deg is not None:
        t = math.radians(region.cone_deg)
        s, c = math.sin(t), math.cos(t)
        out.append(("cone", cp.bmat([[s * (m + m.T), c * (m - m.T)], [c * (m.T - m), s * (m + m.T)]]), 2 * N_AUG))
    return out


class _Ticker:
    """Prints elapsed time while a blocking solve runs (progress for the CLI)."""

    def __init__(self, progress: Callable[[str], None] | None, label: str):
        self._progress, self._label = progress, label
        self._stop = threading.Event()
        self._thread = None

    def __enter__(self):
        if self._progress is not None:
            t0 = time.perf_counter()

            def run():
                while not self._stop.wait(1.0):
                    self._progress(f"{self._label}: {time.perf_counter() - t0:.0f} s")

            self._thread = threading.Thread(target=run, daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)


def synthesize(
    model: LpvModel,
    poly: Polytope,
    region: Region,
    *,
    margin: float = 1e-3,
    use_symmetry: bool = True,
    solvers: tuple[str, ...] = ("CLARABEL", "SCS"),
    vertex_subset: np.ndarray | None = None,
    progress: Callable[[str], None] | None = None,
) -> SynthesisResult:
    """Solve the vertex LMIs for a common X and vertex gains (module docstring).

    Parameters
    ----------
    model, poly : the LPV model and the polytope of its scheduling box
    region : the pole region (its LMIs are imposed jointly)
    margin : every LMI is imposed as <= -margin I (scaled coordinates, X_s >= I)
    use_symmetry : reduce to orbit representatives (exact; see autopilot.lpv.symmetry)
    solvers : tried in order until one returns an optimal solution
    vertex_subset : pose the LMIs only at these vertex indices (benchmarks on 16/64 vertices);
        gains are then returned for those vertices only, the others are NaN
    progress : called with short status strings while solving

    Raises
    ------
    SynthesisInfeasible
        if every solver reports the problem infeasible (or fails to solve it).
    """
    if margin <= 0.0:
        raise ValueError(f"margin must be > 0, got {margin}")
    n_v = poly.n_vertices
    s = state_scaling(model, poly)
    s_mat, s_inv = np.diag(s), np.diag(1.0 / s)
    b_s = s_mat @ B_AUG
    a_s = np.array([s_mat @ model.a_aug(v) @ s_inv for v in poly.vertices])

    if vertex_subset is not None:
        syms: list[Symmetry] = []
        posed = np.asarray(vertex_subset, dtype=int)
        rep_of, how = posed.copy(), np.full(posed.size, -1)
    elif use_symmetry:
        syms = find_symmetries(model, poly)
        for sym in syms:  # the scaling must commute with the symmetry for the reduction to hold
            if np.abs(sym.t_state @ s_mat - s_mat @ sym.t_state).max() > 0.0:
                raise AssertionError(f"state scaling does not commute with symmetry {sym.name}")
        posed, rep_of, how = orbits(n_v, syms)
    else:
        syms = []
        posed = np.arange(n_v)
        rep_of, how = posed.copy(), np.full(n_v, -1)

    x = cp.Variable((N_AUG, N_AUG), symmetric=True)
    cons = [x >> np.eye(N_AUG)]
    if syms:  # X in the invariant subspace: its upper triangle equals a combination of the basis
        bx = invariant_basis((N_AUG, N_AUG), [(g.t_state, g.t_state) for g in syms], symmetric=True)
        upper = np.array([a + N_AUG * b for b in range(N_AUG) for a in range(b + 1)])
        cons.append(cp.vec(x, order="F")[upper] == bx[upper] @ cp.Variable(bx.shape[1]))
    ys = {}
    for i in posed:
        stab = [(g.p_input, g.t_state) for g in syms if g.vertex_map[i] == i]
        if stab:  # a representative fixed by a symmetry needs an invariant Y (P Y T' = Y)
            by = invariant_basis((N_U, N_AUG), stab, symmetric=False)
            y = cp.Variable((N_U, N_AUG))
            cons.append(cp.vec(y, order="F") == by @ cp.Variable(by.shape[1]))
        else:
            y = cp.Variable((N_U, N_AUG))
        ys[int(i)] = y
        m = a_s[i] @ x + b_s @ y
        for _, lmi, size in _lmi_blocks(region, m, x):
            cons.append(lmi << -margin * np.eye(size))
    problem = cp.Problem(cp.Minimize(0), cons)

    t0 = time.perf_counter()
    status, used, errors = "not solved", "", []
    for solver in solvers:
        opts = dict(SOLVER_OPTIONS.get(solver, {}))
        if os.environ.get("LPV_SOLVER_VERBOSE"):
            opts["verbose"] = True
        if progress:
            progress(f"solving {len(posed)} vertex LMI sets ({region.describe()}) with {solver}")
        try:
            with _Ticker(progress, f"{solver} running"):
                problem.solve(solver=solver, **opts)
        except (cp.error.SolverError, ValueError, ArithmeticError) as exc:
            errors.append(f"{solver}: {exc}")
            continue
        status, used = problem.status, solver
        if status == cp.OPTIMAL and x.value is not None:
            break
        errors.append(f"{solver}: {status}")
        if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            break  # a certificate of infeasibility: another solver will not find gains
    solve_s = time.perf_counter() - t0
    if status != cp.OPTIMAL or x.value is None:
        raise SynthesisInfeasible(
            f"no gains place the poles in {region.describe()} over {poly.box.describe()} "
            f"({'; '.join(errors) or status})"
        )

    x_s = 0.5 * (x.value + x.value.T)
    y_s = np.full((n_v, N_U, N_AUG), np.nan)
    for i in posed:
        y_s[i] = ys[int(i)].value
    if vertex_subset is None:
        for i in range(n_v):  # expand orbits: Y_g(r) = P Y_r T'
            r, k = rep_of[i], how[i]
            if k >= 0:
                y_s[i] = syms[k].p_input @ y_s[r] @ syms[k].t_state.T
    x_s_inv = np.linalg.inv(x_s)
    k_s = y_s @ x_s_inv
    # unscaled: K = K_s S, X = S^-1 X_s S^-1, Y = K X = Y_s S^-1
    gains = k_s @ s_mat
    return SynthesisResult(
        x_lyap=s_inv @ x_s @ s_inv,
        vertex_gains=gains,
        vertex_y=y_s @ s_inv,
        state_scaling=s,
        margin=margin,
        solver=used,
        status=status,
        solve_s=solve_s,
        n_lmi_vertices=int(len(posed)),
        symmetries=tuple(sym.name for sym in syms),
    )


def progress_to_stderr(msg: str) -> None:
    print(f"[lpv-synth] {msg}", file=sys.stderr, flush=True)
