"""Block-arrow primal-dual interior-point method for the vertex LMIs (the fast synthesis path).

The strict LMIs of `autopilot.lpv.lmi` are homogeneous in (X, Y_i), so they are feasible iff

    maximise t  over (t, X, Y_1..Y_N)
    s.t.  S_ij = -F_j(X, Y_i) - t I >= 0     (every posed vertex i, region LMI j)
          S_lo = X - t I >= 0,   S_hi = I - X >= 0

has an optimum t* > 0. Any point with t > 0 scales (by c = max(1/lambda_min(X), margin/t_lmi)) into
exactly the certificate the reference poses: X_s >= I, every F <= -margin I. This is the dual form
max b'v s.t. S = C - A^T v >= 0 of a standard SDP (b = e_t); its primal is min <C, Z> s.t.
A(Z) = b, Z >= 0. Both are solved by a Mehrotra predictor-corrector method with the
Nesterov-Todd scaling W (W S W = Z), as in SDPT3 (Toh, Todd & Tütüncü 1999):

    M dv = r_p - A(H),   M_pq = sum_blocks <A_p, W A_q W>,   dS = -A^T dv,   dZ = H - W dS W,

H from the linearised, symmetrised complementarity in the scaled space (predictor: H = -Z).
The dual iterate stays feasible (S is recomputed from v), the primal starts infeasible.

Structure, the reason this is fast: the variables are the common (t, X) and one Y_i per vertex,
and vertex i's blocks involve only (t, X, Y_i), so M is block-arrow: a small dense global block,
and per vertex a dense (m n x m n) block coupled only to the global one. One block elimination
(Schur complement onto (t, X)) solves it. The entries <A_p, W A_q W> come in closed form from the
Kronecker structure of F (for a unit E = e_a e_c', G' F(E) G = sum_k p_ka g_kc' + g_kc p_ka'),
so a block costs O(d^2 n^2 (n + m)^2) instead of the O(p^2 s^2) of generic SDP codes, and nothing
of size (number of variables)^2 over all vertices is ever formed.

Infeasibility is never declared here: when t stays <= 0 (or the method stalls) the caller falls
back to the reference path, whose solver certifies infeasibility (synthesis.py).
Sizes n, m, d and the vertex count come from the data; nothing is specific to the quadrotor.
This module is above ~300 lines because the method is one unit (scaling, Schur blocks, step).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.linalg

from threadpoolctl import threadpool_limits

from autopilot.lpv.lmi import LmiProblem, certificate_margins, region_lmis


class IpmFailed(RuntimeError):
    """The fast method did not deliver a certificate (stalled, numerical trouble, or t* <= 0)."""


@dataclass(frozen=True)
class IpmSettings:
    max_iter: int = 60
    time_limit_s: float = 60.0
    rel_gap: float = 0.25  # stop when (primal objective - t) <= rel_gap t ...
    feas_tol: float = 1e-6  # ... and the primal residual is below this (b = e_t: relative)
    step_fraction: float = 0.98  # fraction of the step to the boundary
    blas_threads: int = 1
    min_t: float = 1e-9  # give up (caller falls back) once t* is bounded below this


@dataclass(frozen=True)
class IpmResult:
    x_s: np.ndarray  # (n, n) certificate, scaled coordinates: X_s >= I
    y_s: np.ndarray  # (N, m, n) vertex Y_i: every F(X_s, Y_i) <= -margin I
    t: float  # margin of the normalised problem at the returned iterate
    iterations: int
    solve_s: float
    history: tuple[tuple[float, float, float], ...]  # (t, primal objective, relative primal residual)


@dataclass(frozen=True)
class _Family:
    """Blocks S = c0 I - c_t t I - F(X, Y) sharing (L, Mc): one per vertex, or a single common one."""

    l: np.ndarray  # (d, d)
    mc: np.ndarray  # (d, d)
    a: np.ndarray | None  # (N, n, n) vertex matrices, None for the blocks in X alone
    c_t: float
    c0: float

    @property
    def d(self) -> int:
        return self.l.shape[0]


def _families(problem: LmiProblem) -> list[_Family]:
    fam = [_Family(lmi.l, lmi.mc, problem.a_s, problem.margin, 0.0) for lmi in region_lmis(problem.region)]
    zero = np.zeros((1, 1))
    fam.append(_Family(np.array([[-1.0]]), zero, None, 1.0, 0.0))  # X - t I >= 0
    fam.append(_Family(np.array([[1.0]]), zero, None, 0.0, 1.0))  # I - X >= 0
    return fam


def _sym(a: np.ndarray) -> np.ndarray:
    return 0.5 * (a + np.swapaxes(a, -1, -2))


class _Operators:
    """F, its adjoint and the Schur-complement blocks for the families of one problem."""

    def __init__(self, problem: LmiProblem):
        self.p = problem
        self.n, self.m, self.n_v = problem.n, problem.m, problem.n_vertices
        self.bx = problem.x_basis
        self.nx = self.bx.shape[1]
        self.fam = _families(problem)
        n = self.n
        self.sizes = [f.d * n for f in self.fam]
        self.nu = float(sum(s * (self.n_v if f.a is not None else 1) for s, f in zip(self.sizes, self.fam)))
        # per family, the constant parts of P_X = G' Psi_X and P_Y = G' (Mc (x) B)
        self.psi_x = []
        self.kron_b = []
        for f in self.fam:
            half_l = np.kron(0.5 * f.l, np.eye(n))
            if f.a is None:
                self.psi_x.append(half_l[None])
                self.kron_b.append(None)
            else:
                self.psi_x.append(np.einsum("kl,iab->ikalb", f.mc, f.a).reshape(self.n_v, f.d * n, f.d * n) + half_l)
                self.kron_b.append(np.kron(f.mc, problem.b_s))

    def mat_x(self, x: np.ndarray) -> np.ndarray:
        return (self.bx @ x).reshape(self.n, self.n)

    def forward(self, f: _Family, t: float, xm: np.ndarray, y: np.ndarray) -> np.ndarray:
        """A^T v restricted to the family: c_t t I + F(X, Y) (N_f, s, s)."""
        s = f.d * self.n
        kl = np.kron(f.l, xm)[None]
        if f.a is None:
            out = kl.copy()
        else:
            mm = f.a @ xm + self.p.b_s @ y
            km = np.einsum("kl,iab->ikalb", f.mc, mm).reshape(self.n_v, s, s)
            out = kl + km + np.swapaxes(km, 1, 2)
        if f.c_t:
            out = out + f.c_t * t * np.eye(s)
        return out

    def slack(self, f: _Family, t: float, xm: np.ndarray, y: np.ndarray) -> np.ndarray:
        s = self.forward(f, t, xm, y)
        if f.c0:
            s = f.c0 * np.eye(s.shape[-1]) - s
        else:
            s = -s
        return s

    def adjoint(self, f: _Family, z: np.ndarray) -> tuple[float, np.ndarray, np.ndarray | None]:
        """A(Z) for the family's blocks: (t part, X part as an (n, n) matrix, Y part (N, m, n))."""
        n, d = self.n, f.d
        z5 = z.reshape(z.shape[0], d, n, d, n)
        xpart = np.einsum("kl,ikalb->ab", f.l, z5)
        ypart = None
        if f.a is not None:
            gm = 2.0 * np.einsum("kl,ikalb->iab", f.mc, z5)
            xpart = xpart + np.einsum("iba,ibc->ac", f.a, gm)
            ypart = self.p.b_s.T @ gm
        tpart = f.c_t * float(np.trace(z, axis1=1, axis2=2).sum())
        return tpart, _sym(xpart), ypart

    def adjoint_all(self, zs: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """A(Z) over all families as (global part [t, x] (1 + n_x,), vertex part (N, m n))."""
        tt, xx, yy = 0.0, np.zeros((self.n, self.n)), np.zeros((self.n_v, self.m, self.n))
        for f, z in zip(self.fam, zs):
            t, x, y = self.adjoint(f, z)
            tt += t
            xx += x
            if y is not None:
                yy += y
        g = np.concatenate([[tt], self.bx.T @ xx.ravel()])
        return g, yy.reshape(self.n_v, -1)

    def apply_v(self, g: np.ndarray, yv: np.ndarray) -> list[np.ndarray]:
        """A^T v per family for v = (global [t, x], vertex Y (N, m n))."""
        xm = self.mat_x(g[1:])
        y = yv.reshape(self.n_v, self.m, self.n)
        return [self.forward(f, g[0], xm, y) for f in self.fam]

    # --- Schur complement -------------------------------------------------------------------
    def _gram(self, p1, p2, gam, w, d, summed: bool) -> np.ndarray:
        """<G' A_(a,c) G, G' A_(a',c') G> for unit E = e_a e_c' on both sides (module docstring).

        p1 (N, s, d r1), p2 (N, s, d r2), gam = G' (N, s, s), w = G G' (N, s, s).
        Returns (r1 n, r2 n) summed over blocks, or (N, r1 n, r2 n).
        """
        n_b, n = p1.shape[0], self.n
        r1, r2 = p1.shape[2] // d, p2.shape[2] // d
        p1t = np.swapaxes(p1, 1, 2)
        q = (p1t @ p2).reshape(n_b, d, r1, d, r2)
        w5 = w.reshape(n_b, d, n, d, n)
        g1 = (p1t @ gam).reshape(n_b, d, r1, d, n)
        g2 = (np.swapaxes(gam, 1, 2) @ p2).reshape(n_b, d, n, d, r2)
        if summed:  # contract over (block, k, k') in one product each
            t1 = q.transpose(2, 4, 0, 1, 3).reshape(r1 * r2, -1) @ w5.transpose(0, 1, 3, 2, 4).reshape(-1, n * n)
            t2 = g1.transpose(2, 4, 0, 1, 3).reshape(r1 * n, -1) @ g2.transpose(0, 1, 3, 2, 4).reshape(-1, n * r2)
            out = t1.reshape(r1, r2, n, n).transpose(0, 2, 1, 3) + t2.reshape(r1, n, n, r2).transpose(0, 2, 3, 1)
            return 2.0 * out.reshape(r1 * n, r2 * n)
        t1 = q.transpose(0, 2, 4, 1, 3).reshape(n_b, r1 * r2, d * d) @ w5.transpose(0, 1, 3, 2, 4).reshape(n_b, d * d, n * n)
        t2 = g1.transpose(0, 2, 4, 1, 3).reshape(n_b, r1 * n, d * d) @ g2.transpose(0, 1, 3, 2, 4).reshape(n_b, d * d, n * r2)
        out = t1.reshape(n_b, r1, r2, n, n).transpose(0, 1, 3, 2, 4) + t2.reshape(n_b, r1, n, n, r2).transpose(0, 1, 3, 4, 2)
        return 2.0 * out.reshape(n_b, r1 * n, r2 * n)

    def schur(self, scal: list["_Scaling"]):
        """Block-arrow Schur complement: (M_gg, M_gi (N, ng, m n), M_ii (N, m n, m n))."""
        n, m, nv, ng = self.n, self.m, self.n_v, 1 + self.nx
        xx = np.zeros((n * n, n * n))
        m_gi = np.zeros((nv, ng, m * n))
        m_ii = np.zeros((nv, m * n, m * n))
        m_gg = np.zeros((ng, ng))
        for f, sc, psi, kb in zip(self.fam, scal, self.psi_x, self.kron_b):
            gam = np.swapaxes(sc.g, 1, 2)
            px = gam @ psi
            xx += self._gram(px, px, gam, sc.w, f.d, summed=True)
            if f.c_t:  # the t row: <A_t, W A_p W> = A(c_t W^2)_p
                tt, xt, yt = self.adjoint(f, f.c_t * (sc.w @ sc.w))
                m_gg[0, 0] += tt
                m_gg[0, 1:] += self.bx.T @ xt.ravel()
                if yt is not None:
                    m_gi[:, 0, :] += yt.reshape(nv, -1)
            if kb is not None:
                py = gam @ kb
                xy = self._gram(px, py, gam, sc.w, f.d, summed=False)
                nb, nn, nq = xy.shape
                m_gi[:, 1:, :] += (self.bx.T @ xy.transpose(1, 0, 2).reshape(nn, nb * nq)).reshape(self.nx, nb, nq).transpose(1, 0, 2)
                m_ii += self._gram(py, py, gam, sc.w, f.d, summed=False)
        m_gg[1:, 1:] = self.bx.T @ xx @ self.bx
        m_gg[1:, 0] = m_gg[0, 1:]
        return m_gg, m_gi, m_ii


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
    ev, u = np.linalg.eigh(_sym(np.swapaxes(lc, 1, 2) @ z @ lc))
    lam = np.sqrt(np.maximum(ev, 1e-300))
    root = np.sqrt(lam)
    g = np.swapaxes(lc_inv, 1, 2) @ u * root[:, None, :]
    g_inv = (np.swapaxes(u, 1, 2) / root[:, :, None]) @ np.swapaxes(lc, 1, 2)
    return _Scaling(g, g_inv, lam, g @ np.swapaxes(g, 1, 2))


def _max_step(lam: np.ndarray, d_scaled: np.ndarray) -> float:
    """Largest alpha with diag(lam) + alpha D >= 0 (D symmetric, scaled space)."""
    r = 1.0 / np.sqrt(lam)
    e = np.linalg.eigvalsh(_sym(d_scaled) * r[:, :, None] * r[:, None, :])[:, 0].min()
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
        self.ch_g = scipy.linalg.cho_factor(_sym(s_g))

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
    ops = _Operators(problem)
    n, m, nv = ops.n, ops.m, ops.n_v
    if x0 is None:
        x0, y0 = 0.5 * np.eye(n), np.zeros((nv, m, n))
    else:
        x0 = _sym(np.asarray(x0, dtype=float))
        y0 = np.zeros((nv, m, n)) if y0 is None else np.asarray(y0, dtype=float)
        if x0.shape != (n, n) or y0.shape != (nv, m, n):
            raise ValueError(f"warm start must be X ({n}, {n}) and Y ({nv}, {m}, {n})")
        top = np.linalg.eigvalsh(x0)[-1]
        if not (np.isfinite(top) and top > 0.0 and np.all(np.isfinite(y0))):
            raise ValueError("warm start X must be finite and positive definite")
        x0, y0 = 0.5 * x0 / top, 0.5 * y0 / top
    g = np.concatenate([[0.0], ops.bx.T @ x0.ravel()])
    yv = y0.reshape(nv, -1).copy()
    # t0 below every slack's smallest eigenvalue: a strictly feasible dual start
    pre = [ops.slack(f, 0.0, ops.mat_x(g[1:]), yv.reshape(nv, m, n)) for f in ops.fam]
    low = min(float(np.linalg.eigvalsh(s)[:, 0].min()) / f.c_t for s, f in zip(pre, ops.fam) if f.c_t)
    g[0] = low - 0.1 * (1.0 + abs(low))
    slacks = _slacks(ops, g, yv)
    inv = [np.linalg.inv(s) for s in slacks]
    mu0 = 1.0 / sum(f.c_t * float(np.trace(si, axis1=1, axis2=2).sum()) for f, si in zip(ops.fam, inv))
    zs = [mu0 * _sym(si) for si in inv]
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
        pobj = sum(f.c0 * float(np.trace(z, axis1=1, axis2=2).sum()) for f, z in zip(ops.fam, zs))
        history.append((t, pobj, res))
        if t > 0.0 and res <= settings.feas_tol and pobj - t <= settings.rel_gap * t:
            break
        if res <= settings.feas_tol and pobj <= settings.min_t:
            # pobj bounds t* from above (primal feasible): no certificate worth having
            raise IpmFailed(f"t* <= {pobj:.2g} (condition bound > {1.0 / max(pobj, 1e-300):.2g}) at iteration {it}")
        mu = sum(float(np.sum(z * s)) for z, s in zip(zs, slacks)) / ops.nu
        scal = [_nt_scaling(s, z) for s, z in zip(slacks, zs)]
        try:
            schur = _Schur(*ops.schur(scal))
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
        dz = [_sym(h - sc.w @ d @ sc.w) for h, sc, d in zip(hs, scal, ds)]
        dzt = [sc.g_inv @ d @ np.swapaxes(sc.g_inv, 1, 2) for sc, d in zip(scal, dz)]
        dst = [np.swapaxes(sc.g, 1, 2) @ d @ sc.g for sc, d in zip(scal, ds)]
        aps = [_max_step(sc.lam, d) for sc, d in zip(scal, dzt)]
        ads = [_max_step(sc.lam, d) for sc, d in zip(scal, dst)]
        ap_max, ad_max = min(aps), min(ads)
        ap = min(1.0, settings.step_fraction * ap_max)
        ad = min(1.0, settings.step_fraction * ad_max)
        zs = [_sym(z + ap * d) for z, d in zip(zs, dz)]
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
    return _certificate(problem, ops, xm, y, float(g[0]), it, time.perf_counter() - t_start, history)


def _slacks(ops: _Operators, g: np.ndarray, yv: np.ndarray) -> list[np.ndarray]:
    xm = ops.mat_x(g[1:])
    y = yv.reshape(ops.n_v, ops.m, ops.n)
    out = [ops.slack(f, g[0], xm, y) for f in ops.fam]
    for s in out:  # raises LinAlgError if not positive definite
        np.linalg.cholesky(s)
    return out


def _certificate(problem, ops, xm, y, t, it, solve_s, history) -> IpmResult:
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


def _equilibration(problem: LmiProblem, x_guess: np.ndarray | None, settings: IpmSettings) -> np.ndarray:
    """Diagonal D = diag(X)^-1/2 that brings a (guessed) solution X to unit diagonal.

    The guess is the warm start's X, or else the solution of the same problem at its first
    vertex alone (a few ms). The normalised problem's optimum t* is bounded by 1/cond(X), so this
    is what keeps it well scaled (t* 8e-6 -> 7e-4 on the default design, 47 -> ~22 iterations).
    """
    if x_guess is None:
        pilot = LmiProblem(problem.a_s[:1], problem.b_s, problem.region, problem.margin, problem.x_basis)
        try:
            x_guess = solve_ipm(pilot, settings=IpmSettings(max_iter=settings.max_iter, rel_gap=0.1)).x_s
        except IpmFailed:
            return np.ones(problem.n)
    diag = np.diag(x_guess)
    if not (np.all(np.isfinite(diag)) and np.all(diag > 0.0)):
        return np.ones(problem.n)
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

    The returned X_s >= I and every F(X_s, Y_i) <= -margin I hold in the problem's own
    coordinates (checked by eigenvalues here; the caller verifies independently again).
    Runs with one BLAS thread: the blocks are small, and threads only add overhead (measured).
    """
    with threadpool_limits(limits=settings.blas_threads, user_api="blas"):
        d = _equilibration(problem, x0, settings)
        inner = _congruence(problem, d)
        dm, di = np.diag(d), np.diag(1.0 / d)
        w0 = None if x0 is None else (dm @ x0 @ dm, None if y0 is None else y0 @ dm)
        res = solve_ipm(inner, x0=None if w0 is None else w0[0], y0=None if w0 is None else w0[1],
                        settings=settings, log=log)
        return _certificate(problem, None, di @ res.x_s @ di, res.y_s @ di, res.t, res.iterations,
                            res.solve_s, res.history)
