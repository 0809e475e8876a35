"""The reference synthesis path: the vertex LMIs written out in cvxpy, solved by Clarabel (SCS).

Readable and generic, and the only path that declares a region infeasible (on the solver's
certificate). It poses the same problem as the fast path (autopilot.lpv.lmi): X_s >= I, every
region LMI <= -margin I at every posed vertex, X in the symmetry-invariant subspace, and an
invariant Y at a representative that a symmetry fixes; the objective is 0 (feasibility).
"""
from __future__ import annotations

import math
import os
import threading
import time
from typing import Callable

import cvxpy as cp
import numpy as np

from autopilot.lpv.lmi import PosedLmis
from autopilot.lpv.regions import Region
from autopilot.lpv.symmetry import invariant_basis

# faer's supernodal LDL is ~3x faster than the default qdldl on these dense PSD blocks; SCS is the
# fallback when Clarabel fails numerically (bounded: first-order methods can crawl on SDPs).
SOLVER_OPTIONS = {
    "CLARABEL": {"direct_solve_method": "faer"},
    "SCS": {"eps": 1e-7, "max_iters": 100_000, "time_limit_secs": 300.0},
}


class SynthesisInfeasible(RuntimeError):
    """No common X and vertex gains place the poles in the region over the box."""


def _lmi_blocks(region: Region, m: cp.Expression, x: cp.Expression, n: int) -> list[tuple[str, cp.Expression, int]]:
    """The region's LMIs in M and X as (name, symmetric expression < 0, size)."""
    out = []
    if region.alpha is not None:
        out.append(("half-plane", m + m.T + 2.0 * region.alpha * x, n))
    if region.disk_r is not None:
        r, q = region.disk_r, region.disk_q
        out.append(("disk", cp.bmat([[-r * x, q * x + m], [q * x + m.T, -r * x]]), 2 * n))
    if region.cone_deg is not None:
        t = math.radians(region.cone_deg)
        s, c = math.sin(t), math.cos(t)
        out.append(("cone", cp.bmat([[s * (m + m.T), c * (m - m.T)], [c * (m.T - m), s * (m + m.T)]]), 2 * n))
    return out


class Ticker:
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


def reference_problem(posed: PosedLmis) -> tuple[cp.Problem, cp.Variable, dict[int, cp.Variable]]:
    """The cvxpy formulation (the readable reference): X_s >= I, every LMI <= -margin I,
    X in the invariant subspace, and an invariant Y at a representative fixed by a symmetry."""
    p = posed.problem
    n, m = p.n, p.m
    x = cp.Variable((n, n), symmetric=True)
    cons = [x >> np.eye(n)]
    if posed.symmetries:  # X in the invariant subspace: its upper triangle equals a combination of the basis
        bx = p.x_basis
        upper = np.array([a + n * b for b in range(n) for a in range(b + 1)])
        cons.append(cp.vec(x, order="F")[upper] == bx[upper] @ cp.Variable(bx.shape[1]))
    ys = {}
    for k, i in enumerate(posed.posed):
        stab = [(posed.symmetries[g].p_input, posed.symmetries[g].t_state) for g in posed.stabilizers[k]]
        y = cp.Variable((m, n))
        if stab:  # a representative fixed by a symmetry needs an invariant Y (P Y T' = Y)
            by = invariant_basis((m, n), stab, symmetric=False)
            cons.append(cp.vec(y, order="F") == by @ cp.Variable(by.shape[1]))
        ys[int(i)] = y
        mm = p.a_s[k] @ x + p.b_s @ y
        for _, lmi, size in _lmi_blocks(p.region, mm, x, n):
            cons.append(lmi << -p.margin * np.eye(size))
    return cp.Problem(cp.Minimize(0), cons), x, ys


def solve_reference(posed: PosedLmis, solvers, progress, describe) -> tuple[np.ndarray, np.ndarray, str, str]:
    problem, x, ys = reference_problem(posed)
    status, used, errors = "not solved", "", []
    for solver in solvers:
        opts = dict(SOLVER_OPTIONS.get(solver, {}))
        if os.environ.get("LPV_SOLVER_VERBOSE"):
            opts["verbose"] = True
        if progress:
            progress(f"solving {len(posed.posed)} vertex LMI sets ({posed.problem.region.describe()}) with {solver}")
        try:
            with Ticker(progress, f"{solver} running"):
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
    if status != cp.OPTIMAL or x.value is None:
        raise SynthesisInfeasible(f"no gains place the poles in {describe} ({'; '.join(errors) or status})")
    y_s = np.array([ys[int(i)].value for i in posed.posed])
    return 0.5 * (x.value + x.value.T), y_s, used, status


