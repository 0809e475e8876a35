"""Block-arrow primal-dual interior-point method for the vertex LMIs (the fast synthesis path).

The region LMIs of `autopilot.lpv.lmi` are homogeneous in (X, Y_i). The method solves

    maximise t  over (t, X, Y_1..Y_N)
    s.t.  -F_j(X, Y_i) - margin t I >= 0        (every posed vertex i, region LMI j)
          X - t I >= 0,   rho I - X >= 0        (rho = 1e4: keeps the problem bounded, inactive)
          [[I, Y_i], [Y_i', X]] >= 0            (gain objective; Y_i X^-1 Y_i' <= I)

Scaling a point with t > 0 by c = 1/t gives X_s = c X >= I, every F <= -margin I (exactly the
reference's constraints) and K_i X_s K_i' <= (1/t) I: maximising t is minimising the gain bound
mu in K_i X_s K_i' <= mu I over the reference's feasible set (`objective="condition"` drops the
gain blocks and bounds X <= I instead: t = 1/kappa, X_s <= kappa I). The LMIs are strictly
feasible iff t* > 0, so nothing is lost; `_certificate` scales the returned iterate by
c = 1.01 max(1/lambda_min(X), margin/min_j(-lambda_max F_j)), computed by eigenvalues.

This is the dual form max b'v s.t. S = C - A^T v >= 0 of a standard SDP (b = e_t), its primal
min <C, Z> s.t. A(Z) = b, Z >= 0. Both are solved by a Mehrotra predictor-corrector method with
the Nesterov-Todd scaling W (W S W = Z), as in SDPT3 (Toh, Todd & Tütüncü 1999):

    M dv = r_p - A(H),   M_pq = sum_blocks <A_p, W A_q W>,   dS = -A^T dv,   dZ = H - W dS W,

H from the linearised, symmetrised complementarity in the scaled space (predictor: H = -Z).
The dual iterate stays feasible (S is recomputed from v), the primal starts infeasible.

Structure, the reason this is fast: the variables are the common (t, X) and one Y_i per vertex,
and vertex i's blocks involve only (t, X, Y_i), so M is block-arrow: a small dense global block,
and per vertex a dense (m n x m n) block coupled only to the global one; one block elimination
(Schur complement onto (t, X)) solves it. The entries <A_p, W A_q W> come in closed form from the
Kronecker structure of the blocks (autopilot.lpv.ipm_blocks), so nothing of size (number of
variables)^2 is ever formed.

Start: the same problem at the first vertex alone (a few ms) gives X0 and Y0 (or a warm start
does), and D = diag(X0)^-1/2 equilibrates the state (`_congruence`), which keeps t* away from the
round-off floor. Stop: t > 0 and either within `rel_gap` of the primal bound or no longer moving.

Infeasibility is never declared here: when t* is bounded near 0 (or the method stalls) the caller
falls back to the reference path, whose solver certifies infeasibility (synthesis.py).
Sizes n, m and the vertex count come from the data; nothing is specific to the quadrotor.
(A little over 300 lines: the method is one unit; its block algebra is in ipm_blocks.py.)
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.linalg

from threadpoolctl import threadpool_limits

from autopilot.lpv.ipm_blocks import Operators, families, sym
from autopilot.lpv.lmi import LmiProblem, certificate_margins


class IpmFailed(RuntimeError):
    """The fast method did not deliver a certificate (stalled, numerical trouble, or t* <= 0)."""


@dataclass(frozen=True)
class IpmSettings:
    max_iter: int = 60
    time_limit_s: float = 60.0
    rel_gap: float = 0.25  # stop when (primal objective - t) <= rel_gap t ...
    feas_tol: float = 1e-6  # ... and the primal residual is below this (b = e_t: relative)
    stall_gain: float = 0.03  # or when t > 0 has gained less than this fraction in two iterations
    step_fraction: float = 0.95  # fraction of the step to the boundary
    blas_threads: int = 1
    objective: str = "gain"  # "gain": min mu, K_i X_s K_i' <= mu I; "condition": min kappa, X_s <= kappa I
    upper_bound: float = 1e4  # X <= rho I in the normalised problem (keeps it bounded; inactive)
    min_t: float = 1e-9  # give up (caller falls back) once t* is bounded below this


@dataclass(frozen=True)
class IpmResult:
    x_s: np.ndarray  # (n, n) certificate, scaled coordinates: X_s >= I
    y_s: np.ndarray  # (N, m, n) vertex Y_i: every F(X_s, Y_i) <= -margin I
    t: float  # margin of the normalised problem at the returned iterate
    iterations: int
    solve_s: float
    history: tuple[tuple[float, float, float], ...]  # (t, primal objective, relative primal residual)


@dataclass
class _Scaling:
    """Nesterov-Todd scaling of one family: G with G' S G = G^-1 Z G^-T = diag(lam), W = G G'."""

    g: np.ndarray
    g_inv: np.ndarray
    lam: np.ndarray
    w: np.ndarray


def _nt_scaling(s: np.ndarray, z: np.ndarray) -> _Scaling:
    lc = np.linalg.cholesky(s)
    lc_inv = np.linalg.inv(lc)
    ev, u = np.linalg.eigh(sym(np.swapaxes(lc, 1, 2) @ z @ lc))
    lam = np.sqrt(np.maximum(ev, 1e-300))
    root = np.sqrt(lam)
    g = np.swapaxes(lc_inv, 1, 2) @ u * root[:, None, :]
    g_inv = (np.swapaxes(u, 1, 2) / root[:, :, None]) @ np.swapaxes(lc, 1, 2)
    return _Scaling(g, g_inv, lam, g @ np.swapaxes(g, 1, 2))


def _max_step(lam: np.ndarray, d_scaled: np.ndarray) -> float:
    """Largest alpha with diag(lam) + alpha D >= 0 (D symmetric, scaled space)."""
    r = 1.0 / np.sqrt(lam)
    e = np.linalg.eigvalsh(sym(d_scaled) * r[:, :, None] * r[:, None, :])[:, 0].min()
    return np.inf if e >= 0.0 else float(-1.0 / e)


class _Schur:
    """Factorised block-arrow system; solves M dv = rhs for several right-hand sides."""

    def __init__(self, m_gg, m_gi, m_ii):
        k = m_ii.shape[1]
        reg = 1e-14 * np.maximum(np.trace(m_ii, axis1=1, axis2=2) / k, 1e-300)
        chol = np.linalg.cholesky(m_ii + reg[:, None, None] * np.eye(k))
        self.l_inv = np.linalg.inv(chol)  # M_ii^-1 = L^-T L^-1
        self.m_gi = m_gi
        self.ii_ig = self._solve_ii(np.swapaxes(m_gi, 1, 2))
        ng, nk = m_gi.shape[1], m_gi.shape[0] * m_gi.shape[2]
        s_g = m_gg - m_gi.transpose(1, 0, 2).reshape(ng, nk) @ self.ii_ig.reshape(nk, ng)
        self.ch_g = scipy.linalg.cho_factor(sym(s_g))

    def _solve_ii(self, r: np.ndarray) -> np.ndarray:
        return np.swapaxes(self.l_inv, 1, 2) @ (self.l_inv @ r)

    def solve(self, rg: np.ndarray, ri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        u = self._solve_ii(ri[:, :, None])[:, :, 0]
        dg = scipy.linalg.cho_solve(self.ch_g, rg - self.m_gi.transpose(1, 0, 2).reshape(rg.size, -1) @ u.ravel())
        return dg, u - (self.ii_ig @ dg[:, None])[:, :, 0]


def solve_ipm(
    problem: LmiProblem,
    *,
    x0: np.ndarray | None = None,
    y0: np.ndarray | None = None,
    settings: IpmSettings = IpmSettings(),
    log: Callable[[str], None] | None = None,
) -> IpmResult:
    """Solve the normalised problem (module docstring) and scale the iterate into a certificate.

    Parameters
    ----------
    problem : the vertex LMIs (scaled coordinates)
    x0, y0 : optional start (warm start), any positive scale: X (n, n) > 0 and Y (N, m, n)
    settings : iteration and tolerance limits
    log : called with one line per iteration (t, primal objective, residual, step lengths, sigma)

    Raises
    ------
    IpmFailed : no certificate (t* <= 0 within the limits, or numerical failure)
    """
    t_start = time.perf_counter()
    ops = Operators(problem, families(problem, gain_objective=settings.objective == "gain",
                                      upper_bound=settings.upper_bound))
    n, m, nv = ops.n, ops.m, ops.n_v
    if x0 is None:
        x0, y0 = 0.5 * np.eye(n), np.zeros((nv, m, n))
    else:
        x0 = sym(np.asarray(x0, dtype=float))
        y0 = np.zeros((nv, m, n)) if y0 is None else np.asarray(y0, dtype=float)
        if x0.shape != (n, n) or y0.shape != (nv, m, n):
            raise ValueError(f"warm start must be X ({n}, {n}) and Y ({nv}, {m}, {n})")
        top = np.linalg.eigvalsh(x0)[-1]
        if not (np.isfinite(top) and top > 0.0 and np.all(np.isfinite(y0))):
            raise ValueError("warm start X must be finite and positive definite")
        x0, y0 = 0.5 * x0 / top, 0.5 * y0 / top
        if settings.objective == "gain":  # inside the gain blocks: Y_i X^-1 Y_i' < I
            worst = max(float(np.linalg.eigvalsh(yi @ np.linalg.solve(x0, yi.T))[-1]) for yi in y0)
            if worst > 0.5:
                x0, y0 = 0.5 / worst * x0, 0.5 / worst * y0
    g = np.concatenate([[0.0], ops.bx.T @ x0.ravel()])
    yv = y0.reshape(nv, -1).copy()
    # t0 below every slack's smallest eigenvalue: a strictly feasible dual start
    pre = [ops.slack(f, 0.0, ops.mat_x(g[1:]), yv.reshape(nv, m, n)) for f in ops.fam]
    low = min(float(np.linalg.eigvalsh(s)[:, 0].min()) / f.c_t for s, f in zip(pre, ops.fam) if f.c_t)
    g[0] = low - 0.1 * (1.0 + abs(low))
    slacks = _slacks(ops, g, yv)
    inv = [np.linalg.inv(s) for s in slacks]
    mu0 = 1.0 / sum(f.c_t * float(np.trace(si, axis1=1, axis2=2).sum()) for f, si in zip(ops.fam, inv))
    zs = [mu0 * sym(si) for si in inv]
    b_g = np.zeros(1 + ops.nx)
    b_g[0] = 1.0
    history = []
    for it in range(settings.max_iter):
        if time.perf_counter() - t_start > settings.time_limit_s:
            raise IpmFailed(f"time limit {settings.time_limit_s:g} s after {it} iterations")
        ag, ai = ops.adjoint_all(zs)
        rg, ri = b_g - ag, -ai
        res = max(float(np.abs(rg).max()), float(np.abs(ri).max()))
        t = float(g[0])
        pobj = sum(ops.const_inner(f, z) for f, z in zip(ops.fam, zs))
        history.append((t, pobj, res))
        if t > 0.0 and res <= settings.feas_tol and pobj - t <= settings.rel_gap * t:
            break  # within rel_gap of the optimum, certified by the primal bound
        if t > 0.0 and len(history) > 2 and t - history[-3][0] <= settings.stall_gain * t:
            break  # a certificate, and t no longer moves: more iterations only polish the objective
        if res <= settings.feas_tol and pobj <= settings.min_t:
            # pobj bounds t* from above (primal feasible): no certificate worth having
            raise IpmFailed(f"t* <= {pobj:.2g} (condition bound > {1.0 / max(pobj, 1e-300):.2g}) at iteration {it}")
        mu = sum(float(np.sum(z * s)) for z, s in zip(zs, slacks)) / ops.nu
        scal = [_nt_scaling(s, z) for s, z in zip(slacks, zs)]
        try:
            schur = _Schur(*ops.schur([sc.g for sc in scal], [sc.w for sc in scal]))
        except np.linalg.LinAlgError as exc:
            raise IpmFailed(f"Schur complement not positive definite at iteration {it}: {exc}") from None
        # predictor (sigma = 0): H = -Z, so the right-hand side is b
        dg, dy = schur.solve(b_g.copy(), np.zeros_like(yv))
        ds = [-a for a in ops.apply_v(dg, dy)]
        dz = [-z - sc.w @ d @ sc.w for z, sc, d in zip(zs, scal, ds)]
        dzt = [sc.g_inv @ d @ np.swapaxes(sc.g_inv, 1, 2) for sc, d in zip(scal, dz)]
        dst = [np.swapaxes(sc.g, 1, 2) @ d @ sc.g for sc, d in zip(scal, ds)]
        ap = min(1.0, min(_max_step(sc.lam, d) for sc, d in zip(scal, dzt)))
        ad = min(1.0, min(_max_step(sc.lam, d) for sc, d in zip(scal, dst)))
        mu_aff = sum(float(np.sum((z + ap * dzi) * (s + ad * dsi))) for z, dzi, s, dsi in zip(zs, dz, slacks, ds)) / ops.nu
        sigma = min(1.0, max(0.0, mu_aff / mu)) ** 3
        # corrector: scaled complementarity with the second-order term
        hs = []
        for sc, zt, st in zip(scal, dzt, dst):
            lam = sc.lam
            r = -(zt @ st + st @ zt)
            idx = np.arange(lam.shape[1])
            r[:, idx, idx] += 2.0 * sigma * mu - 2.0 * lam * lam
            ht = r / (lam[:, :, None] + lam[:, None, :])
            hs.append(sc.g @ ht @ np.swapaxes(sc.g, 1, 2))
        hg, hi = ops.adjoint_all(hs)
        dg, dy = schur.solve(rg - hg, ri - hi)
        ds = [-a for a in ops.apply_v(dg, dy)]
        dz = [sym(h - sc.w @ d @ sc.w) for h, sc, d in zip(hs, scal, ds)]
        dzt = [sc.g_inv @ d @ np.swapaxes(sc.g_inv, 1, 2) for sc, d in zip(scal, dz)]
        dst = [np.swapaxes(sc.g, 1, 2) @ d @ sc.g for sc, d in zip(scal, ds)]
        aps = [_max_step(sc.lam, d) for sc, d in zip(scal, dzt)]
        ads = [_max_step(sc.lam, d) for sc, d in zip(scal, dst)]
        ap_max, ad_max = min(aps), min(ads)
        ap = min(1.0, settings.step_fraction * ap_max)
        ad = min(1.0, settings.step_fraction * ad_max)
        zs = [sym(z + ap * d) for z, d in zip(zs, dz)]
        g = g + ad * dg
        yv = yv + ad * dy
        if log is not None:
            log(f"{it:3d} t {t:+.6e} pobj {pobj:.6e} res {res:.1e} mu {mu:.1e} ap {ap:.3f} ad {ad:.3f} sigma {sigma:.2e} " + " ".join(f"{a:.2g}/{b:.2g}" for a, b in zip(aps, ads)))
        try:
            slacks = _slacks(ops, g, yv)
        except np.linalg.LinAlgError:
            raise IpmFailed(f"dual slack lost definiteness at iteration {it}") from None
    else:
        raise IpmFailed(f"no certificate after {settings.max_iter} iterations (t = {g[0]:.3g})")
    xm = ops.mat_x(g[1:])
    y = yv.reshape(nv, m, n)
    return _certificate(problem, xm, y, float(g[0]), it, time.perf_counter() - t_start, history)


def _slacks(ops: Operators, g: np.ndarray, yv: np.ndarray) -> list[np.ndarray]:
    xm = ops.mat_x(g[1:])
    y = yv.reshape(ops.n_v, ops.m, ops.n)
    out = [ops.slack(f, g[0], xm, y) for f in ops.fam]
    for s in out:  # raises LinAlgError if not positive definite
        np.linalg.cholesky(s)
    return out


def _certificate(problem, xm, y, t, it, solve_s, history) -> IpmResult:
    """Scale (X, Y) by c so that X_s >= I and every LMI <= -margin I (checked by eigenvalues)."""
    x_min, lmi_margin = certificate_margins(problem, xm, y)
    if not (x_min > 0.0 and lmi_margin > 0.0):
        raise IpmFailed(f"iterate is no certificate (min eig X {x_min:.3g}, LMI margin {lmi_margin:.3g})")
    c = 1.01 * max(1.0 / x_min, problem.margin / lmi_margin)
    return IpmResult(c * xm, c * y, t, it, solve_s, tuple(history))


def _congruence(problem: LmiProblem, d: np.ndarray) -> LmiProblem:
    """The same LMIs in the coordinates x' = D x (D = diag(d) > 0): A -> D A D^-1, B -> D B,
    X -> D X D, Y -> Y D. Each F is multiplied by I (x) D on both sides, so definiteness and
    feasibility are unchanged; only the normalised problem's conditioning is."""
    dm, di = np.diag(d), np.diag(1.0 / d)
    basis, _ = np.linalg.qr(np.kron(dm, dm) @ problem.x_basis)
    return LmiProblem(dm @ problem.a_s @ di, dm @ problem.b_s, problem.region, problem.margin, basis)


def _pilot(problem: LmiProblem, settings: IpmSettings) -> tuple[np.ndarray, np.ndarray] | None:
    """The same problem at its first vertex alone (a few ms): a start and a scale for the full one."""
    pilot = LmiProblem(problem.a_s[:1], problem.b_s, problem.region, problem.margin, problem.x_basis)
    try:
        res = solve_ipm(pilot, settings=dataclasses.replace(settings, rel_gap=0.1))
    except IpmFailed:
        return None
    return res.x_s, np.repeat(res.y_s, problem.n_vertices, axis=0)


def _equilibration(x_guess: np.ndarray | None, n: int) -> np.ndarray:
    """Diagonal D = diag(X)^-1/2 that brings a (guessed) solution X to unit diagonal.

    The normalised problem's optimum t* is bounded by 1/cond(D X D), so this keeps it well scaled
    (default design, condition objective: t* 8e-6 -> 7e-4, 47 -> ~22 iterations).
    """
    if x_guess is None:
        return np.ones(n)
    diag = np.diag(x_guess)
    if not (np.all(np.isfinite(diag)) and np.all(diag > 0.0)):
        return np.ones(n)
    d = 1.0 / np.sqrt(diag)
    return d / d.max()


def solve_fast(
    problem: LmiProblem,
    *,
    x0: np.ndarray | None = None,
    y0: np.ndarray | None = None,
    settings: IpmSettings = IpmSettings(),
    log: Callable[[str], None] | None = None,
) -> IpmResult:
    """Equilibrate, solve with `solve_ipm`, map back and scale into a certificate of `problem`.

    Without a warm start (x0, y0) the problem at its first vertex alone is solved first and its
    X (and Y, at every vertex) is the start; D = diag(X0)^-1/2 equilibrates the state (see
    `_congruence`). The returned X_s >= I and every F(X_s, Y_i) <= -margin I hold in the problem's
    own coordinates (checked by eigenvalues here; the caller verifies independently again).
    Runs with one BLAS thread: the blocks are small, and threads only add overhead (measured).
    """
    with threadpool_limits(limits=settings.blas_threads, user_api="blas"):
        if x0 is None:
            start = _pilot(problem, settings)
            if start is not None:
                x0, y0 = start
        d = _equilibration(x0, problem.n)
        inner = _congruence(problem, d)
        dm, di = np.diag(d), np.diag(1.0 / d)
        res = solve_ipm(inner, x0=None if x0 is None else dm @ x0 @ dm,
                        y0=None if (x0 is None or y0 is None) else y0 @ dm, settings=settings, log=log)
        return _certificate(problem, di @ res.x_s @ di, res.y_s @ di, res.t, res.iterations,
                            res.solve_s, res.history)
