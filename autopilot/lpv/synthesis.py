"""LMI pole-placement synthesis over the polytopic LPV model (thesis 2.3.1, 4.1; docs/lpv_design.md §3).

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
normalisation X_s >= I; strict inequalities are imposed with a margin: every LMI <= -margin I.
Exact symmetries of the model (autopilot.lpv.symmetry) reduce the vertex LMIs to one vertex per orbit.

Two solvers for this one problem (autopilot.lpv.lmi, docs/lpv_design.md §3, §8):
  * FAST (default): the block-arrow interior-point method of autopilot.lpv.ipm. Among the
    certificates it seeks small gains (min mu with K_i X_s K_i' <= mu I). Its answer is checked
    here against the posed constraints (X_s >= I, every LMI <= -margin I, by eigenvalues); when
    it has none (or the check fails) the reference path runs.
  * REFERENCE: the cvxpy formulation of autopilot.lpv.reference (feasibility, objective 0),
    Clarabel then SCS. Only this path declares infeasibility (SynthesisInfeasible), on the
    solver's certificate.
Dimensions come from the model (`n_aug`, `n_u`, `b_aug`), so an extended model reuses the pipeline.
"""
from __future__ import annotations

import enum
import sys
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from autopilot.lpv.ipm import IpmFailed, IpmSettings, solve_fast
from autopilot.lpv.lmi import LmiProblem, PosedLmis, certificate_margins, symmetric_basis
from autopilot.lpv.model import IPHI_DOT, IPSI, IPSI_DOT, IZ, IZ_DOT, N_AUG, LpvModel
from autopilot.lpv.polytope import Polytope
from autopilot.lpv.reference import SOLVER_OPTIONS, SynthesisInfeasible, Ticker, solve_reference
from autopilot.lpv.regions import Region
from autopilot.lpv.symmetry import Symmetry, find_symmetries, invariant_basis, orbits


class Method(enum.Enum):
    """FAST: the block-arrow interior-point method (autopilot.lpv.ipm), the reference when it
    gives no certificate. REFERENCE: cvxpy + Clarabel (SCS) only."""

    FAST = "fast"
    REFERENCE = "reference"


@dataclass(frozen=True)
class WarmStart:
    """A previous design (unscaled) to start the fast method from: same model and box."""

    x_lyap: np.ndarray  # (n, n)
    vertex_gains: np.ndarray  # (2^N, m, n)


@dataclass(frozen=True)
class SynthesisResult:
    """Gains and certificate, unscaled: w = K_i x_aug at vertex i, Lyapunov matrix X (P = X^-1)."""

    x_lyap: np.ndarray  # (n, n)
    vertex_gains: np.ndarray  # (2^N, m, n)
    vertex_y: np.ndarray  # (2^N, m, n): Y_i = K_i X
    state_scaling: np.ndarray  # (n,) diagonal of S
    margin: float
    solver: str  # "IPM" (fast path), "CLARABEL" or "SCS" (reference path)
    status: str
    solve_s: float
    n_lmi_vertices: int  # vertices whose LMIs were posed (orbit representatives)
    symmetries: tuple[str, ...]
    iterations: int = 0  # fast path iterations (0 for the reference path)
    note: str = ""  # why the reference path ran after the fast one, if it did
    solve_cpu_s: float = 0.0  # process CPU time of the solve (the machine may be shared)


def state_scaling(model: LpvModel, poly: Polytope) -> np.ndarray:
    """Diagonal S that balances the input gains of the z, attitude and yaw channels.

    The largest |B(p)| entry of each channel's acceleration row over the box is brought to the
    roll row's value; the kinematic row of each channel takes the same scale (keeps A_s[z, z'] = 1);
    an integrator state takes its channel's position scale times `model.integrator_scale_per_s`.
    The prefilter states keep scale 1.
    """
    b_max = np.max(np.abs(np.array([model.input_block(v) for v in poly.vertices])), axis=(0, 2))
    ref = b_max[IPHI_DOT]
    s = np.ones(model.n_aug)
    for rate, pos in ((IZ_DOT, IZ), (IPSI_DOT, IPSI)):
        if b_max[rate] > 0.0:
            s[rate] = s[pos] = ref / b_max[rate]
    for k, pos in enumerate(model.integrator_positions):
        s[N_AUG + k] = s[pos] * model.integrator_scale_per_s
    return s


def pose(
    model: LpvModel,
    poly: Polytope,
    region: Region,
    margin: float,
    *,
    use_symmetry: bool = True,
    vertex_subset: np.ndarray | None = None,
    scaling: np.ndarray | None = None,
) -> PosedLmis:
    """Scaled vertex matrices, symmetry reduction and the admissible-X basis (module docstring)."""
    n_v = poly.n_vertices
    b = np.asarray(model.b_aug, dtype=float)
    n = b.shape[0]
    s = state_scaling(model, poly) if scaling is None else np.asarray(scaling, dtype=float)
    if s.shape != (n,) or not np.all(s > 0.0):
        raise ValueError(f"state scaling must be ({n},) and positive")
    s_mat, s_inv = np.diag(s), np.diag(1.0 / s)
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
    if syms:
        bx = invariant_basis((n, n), [(g.t_state, g.t_state) for g in syms], symmetric=True)
    else:
        bx = symmetric_basis(n)
    stab = tuple(tuple(k for k, g in enumerate(syms) if g.vertex_map[i] == i) for i in posed)
    problem = LmiProblem(a_s[posed], s_mat @ b, region, margin, bx)
    return PosedLmis(problem, posed, rep_of, how, tuple(syms), stab, s, vertex_subset is None)


def _solve_fast(posed: PosedLmis, warm: WarmStart | None, progress) -> tuple[np.ndarray, np.ndarray, int]:
    p = posed.problem
    x0 = y0 = None
    if warm is not None:
        s = posed.state_scaling
        x0 = np.diag(s) @ warm.x_lyap @ np.diag(s)  # X_s = S X S, Y_s = K_s X_s, K_s = K S^-1
        y0 = warm.vertex_gains[posed.posed] @ np.diag(1.0 / s) @ x0
        if x0.shape != (p.n, p.n) or not (np.all(np.isfinite(x0)) and np.all(np.isfinite(y0))):
            x0 = y0 = None
    if progress:
        progress(f"solving {len(posed.posed)} vertex LMI sets ({p.region.describe()}) with the block-arrow IPM"
                 + (" from the warm start" if x0 is not None else ""))
    with Ticker(progress, "IPM running"):
        res = solve_fast(p, x0=x0, y0=y0, settings=IpmSettings())
    y_s = res.y_s.copy()
    for k, stab in enumerate(posed.stabilizers):  # representative fixed by symmetries: average (convex)
        if stab:
            group = [posed.symmetries[g] for g in stab]
            y_s[k] = (y_s[k] + sum(g.p_input @ y_s[k] @ g.t_state.T for g in group)) / (1 + len(group))
    return res.x_s, y_s, res.iterations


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
    method: Method = Method.FAST,
    warm_start: WarmStart | None = None,
    scaling: np.ndarray | None = None,
) -> SynthesisResult:
    """Solve the vertex LMIs for a common X and vertex gains (module docstring).

    Parameters
    ----------
    model, poly : the LPV model and the polytope of its scheduling box
    region : the pole region (its LMIs are imposed jointly)
    margin : every LMI is imposed as <= -margin I (scaled coordinates, X_s >= I)
    use_symmetry : reduce to orbit representatives (exact; see autopilot.lpv.symmetry)
    solvers : the reference path's solvers, tried in order until one returns an optimal solution
    vertex_subset : pose the LMIs only at these vertex indices (benchmarks on 16/64 vertices);
        gains are then returned for those vertices only, the others are NaN
    progress : called with short status strings while solving
    method : FAST (block-arrow IPM, the reference path if it gives no certificate) or REFERENCE
    warm_start : a previous design of the same model and box to start the fast method from
    scaling : the diagonal state scaling S (default `state_scaling(model, poly)`)

    Raises
    ------
    SynthesisInfeasible
        if the reference path's solvers report the problem infeasible (or fail to solve it); the
        fast path never declares infeasibility.
    """
    if margin <= 0.0:
        raise ValueError(f"margin must be > 0, got {margin}")
    posed = pose(model, poly, region, margin, use_symmetry=use_symmetry, vertex_subset=vertex_subset, scaling=scaling)
    describe = f"{region.describe()} over {poly.box.describe()} ({model.describe()})"
    t0, c0 = time.perf_counter(), time.process_time()
    note, iterations = "", 0
    x_s = None
    if method is Method.FAST:
        try:
            x_s, y_s, iterations = _solve_fast(posed, warm_start, progress)
            used, status = "IPM", "optimal"
            x_min, lmi_margin = certificate_margins(posed.problem, x_s, y_s)
            if not (x_min >= 1.0 and lmi_margin >= margin):
                raise IpmFailed(f"certificate check failed (min eig X_s {x_min:.3g}, LMI margin {lmi_margin:.3g})")
        except (IpmFailed, np.linalg.LinAlgError) as exc:  # no certificate, or numerical trouble
            note = f"fast path: {exc}; reference path used"
            x_s = None
            if progress:
                progress(note)
    if x_s is None:
        x_s, y_s, used, status = solve_reference(posed, solvers, progress, describe + (f"; {note}" if note else ""))
    solve_s, cpu_s = time.perf_counter() - t0, time.process_time() - c0
    return _expand(posed, x_s, y_s, poly.n_vertices, used, status, (solve_s, cpu_s), iterations, note)


def _expand(posed: PosedLmis, x_s, y_posed, n_v, used, status, times, iterations, note) -> SynthesisResult:
    """Unscaled gains at every vertex: Y_g(r) = P Y_r T' on each orbit, K = Y X^-1."""
    p = posed.problem
    y_s = np.full((n_v, p.m, p.n), np.nan)
    y_s[posed.posed] = y_posed
    if posed.expand:
        for i in range(n_v):
            r, k = posed.rep_of[i], posed.how[i]
            if k >= 0:
                sym = posed.symmetries[k]
                y_s[i] = sym.p_input @ y_s[r] @ sym.t_state.T
    s = posed.state_scaling
    s_mat, s_inv = np.diag(s), np.diag(1.0 / s)
    k_s = y_s @ np.linalg.inv(x_s)
    # unscaled: K = K_s S, X = S^-1 X_s S^-1, Y = K X = Y_s S^-1
    return SynthesisResult(
        x_lyap=s_inv @ x_s @ s_inv,
        vertex_gains=k_s @ s_mat,
        vertex_y=y_s @ s_inv,
        state_scaling=s,
        margin=p.margin,
        solver=used,
        status=status,
        solve_s=times[0],
        solve_cpu_s=times[1],
        n_lmi_vertices=int(len(posed.posed)),
        symmetries=tuple(sym.name for sym in posed.symmetries),
        iterations=iterations,
        note=note,
    )


def progress_to_stderr(msg: str) -> None:
    print(f"[lpv-synth] {msg}", file=sys.stderr, flush=True)


__all__ = [
    "Method",
    "PosedLmis",
    "SOLVER_OPTIONS",
    "SynthesisInfeasible",
    "SynthesisResult",
    "WarmStart",
    "pose",
    "state_scaling",
    "synthesize",
]
