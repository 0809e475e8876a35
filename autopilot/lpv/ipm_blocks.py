"""The blocks of the fast method's SDP: S = C - A^T v per block family, A(Z), and the Schur blocks.

Variables v = (t, x, Y_1..Y_N): t the normalised objective, x the coordinates of X in the
admissible basis (X = mat(B_x x)), Y_i (m x n) per posed vertex. Families of blocks:

    region LMI j (one block per vertex):  S = -F_j(X, Y_i) - c_t t I,   F_j = L (x) X + Mc (x) M_i + Mc' (x) M_i'
    lower bound (one block):              S = X - t I
    upper bound (one block):              S = rho I - X
    gain (one block per vertex):          S = [[I_m, Y_i], [Y_i', X]]      (Y_i X^-1 Y_i' <= I)

Schur complement entries <A_p, W A_q W> (W the NT scaling of the block, W = G G'): for a unit
E = e_a e_c' every family's scaled matrix has the form G' A_E G = sum_k p_ka r_kc' + r_kc p_ka',
with columns p of a factor P and r of a factor R (k over the d Kronecker blocks), so

    <G'A_E G, G'A_E' G> = 2 sum_{k,k'} (P1'P2)[(k,a),(k',a')] (R'R)[(k,c),(k',c')]
                                   + (P1'R)[(k,a),(k',c')] (R'P2)[(k,c),(k',a')].

Region LMI: R = G', P_X = G' (Mc (x) A_i + L/2 (x) I), P_Y = G' (Mc (x) B). Gain block (d = 1):
R = G' J2, P_X = -R / 2, P_Y = -G' J1 (J1, J2 select the Y rows and the X rows). The t row is
A(c_t W^2). tests/lpv/test_fast_synthesis.py holds all of this equal to the dense sum over explicit
matrices on random data.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from autopilot.lpv.lmi import LmiProblem, region_lmis


def sym(a: np.ndarray) -> np.ndarray:
    return 0.5 * (a + np.swapaxes(a, -1, -2))


@dataclass(frozen=True)
class Family:
    """One family of blocks (module docstring). kind: "region", "bound" or "gain"."""

    kind: str
    l: np.ndarray  # (d, d) (bound: L = [-1] lower, [1] upper)
    mc: np.ndarray  # (d, d)
    a: np.ndarray | None  # (N, n, n) for region families
    c_t: float  # coefficient of t
    c0: float  # bound: S = c0 I - ...; region and gain: 0

    @property
    def d(self) -> int:
        return self.l.shape[0]

    @property
    def per_vertex(self) -> bool:
        return self.kind != "bound"


def families(problem: LmiProblem, *, gain_objective: bool, upper_bound: float) -> list[Family]:
    """Region LMIs (t weighted by the margin), X >= t I, X <= rho I, and optionally the gain blocks."""
    one, zero = np.ones((1, 1)), np.zeros((1, 1))
    out = [Family("region", lmi.l, lmi.mc, problem.a_s, problem.margin, 0.0) for lmi in region_lmis(problem.region)]
    out.append(Family("bound", -one, zero, None, 1.0, 0.0))
    out.append(Family("bound", one, zero, None, 0.0, float(upper_bound)))
    if gain_objective:
        out.append(Family("gain", one, zero, None, 0.0, 0.0))
    return out


class Operators:
    """A^T v, A(Z) and the block-arrow Schur complement for the families of one problem."""

    def __init__(self, problem: LmiProblem, fams: list[Family]):
        self.p = problem
        self.n, self.m, self.n_v = problem.n, problem.m, problem.n_vertices
        self.bx = problem.x_basis
        self.nx = self.bx.shape[1]
        self.fam = fams
        n, m = self.n, self.m
        self.sizes = [m + n if f.kind == "gain" else f.d * n for f in fams]
        self.counts = [self.n_v if f.per_vertex else 1 for f in fams]
        self.nu = float(sum(s * c for s, c in zip(self.sizes, self.counts)))
        self.psi_x, self.kron_b = [], []  # region/bound: P_X = G' psi_x, P_Y = G' kron_b
        for f in fams:
            half_l = np.kron(0.5 * f.l, np.eye(n))
            if f.kind == "region":
                self.psi_x.append(np.einsum("kl,iab->ikalb", f.mc, f.a).reshape(self.n_v, f.d * n, f.d * n) + half_l)
                self.kron_b.append(np.kron(f.mc, problem.b_s))
            else:
                self.psi_x.append(half_l[None])
                self.kron_b.append(None)
        zx, zy = np.zeros((n, n)), np.zeros((self.n_v, m, n))
        self.const = [self.slack(f, 0.0, zx, zy) for f in fams]  # C per family

    def mat_x(self, x: np.ndarray) -> np.ndarray:
        return (self.bx @ x).reshape(self.n, self.n)

    def slack(self, f: Family, t: float, xm: np.ndarray, y: np.ndarray) -> np.ndarray:
        """S = C - A^T v for the family (N_f, s, s)."""
        n, m = self.n, self.m
        if f.kind == "gain":
            out = np.empty((self.n_v, m + n, m + n))
            out[:, :m, :m] = np.eye(m)
            out[:, :m, m:] = y
            out[:, m:, :m] = np.swapaxes(y, 1, 2)
            out[:, m:, m:] = xm
            return out
        s = f.d * n
        out = -np.kron(f.l, xm)[None]
        if f.kind == "region":
            mm = f.a @ xm + self.p.b_s @ y
            km = np.einsum("kl,iab->ikalb", f.mc, mm).reshape(self.n_v, s, s)
            out = out - km - np.swapaxes(km, 1, 2)
        return out + (f.c0 - f.c_t * t) * np.eye(s)

    def apply(self, k: int, t: float, xm: np.ndarray, y: np.ndarray) -> np.ndarray:
        """A^T v for family k: C - S(v)."""
        return self.const[k] - self.slack(self.fam[k], t, xm, y)

    def const_inner(self, f: Family, z: np.ndarray) -> float:
        """<C, Z>: the primal objective's part of the family."""
        if f.kind == "gain":
            return float(np.trace(z[:, : self.m, : self.m], axis1=1, axis2=2).sum())
        return f.c0 * float(np.trace(z, axis1=1, axis2=2).sum())

    def adjoint(self, f: Family, z: np.ndarray) -> tuple[float, np.ndarray, np.ndarray | None]:
        """A(Z) for the family's blocks: (t part, X part as an (n, n) matrix, Y part (N, m, n) or None)."""
        n, m, d = self.n, self.m, f.d
        if f.kind == "gain":
            return 0.0, -sym(z[:, m:, m:].sum(axis=0)), -2.0 * z[:, :m, m:]
        z5 = z.reshape(z.shape[0], d, n, d, n)
        xpart = np.einsum("kl,ikalb->ab", f.l, z5)
        ypart = None
        if f.kind == "region":
            gm = 2.0 * np.einsum("kl,ikalb->iab", f.mc, z5)
            xpart = xpart + np.einsum("iba,ibc->ac", f.a, gm)
            ypart = self.p.b_s.T @ gm
        tpart = f.c_t * float(np.trace(z, axis1=1, axis2=2).sum())
        return tpart, sym(xpart), ypart

    def adjoint_all(self, zs: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """A(Z) over all families as (global part [t, x] (1 + n_x,), vertex part (N, m n))."""
        tt, xx, yy = 0.0, np.zeros((self.n, self.n)), np.zeros((self.n_v, self.m, self.n))
        for f, z in zip(self.fam, zs):
            t, x, y = self.adjoint(f, z)
            tt += t
            xx += x
            if y is not None:
                yy += y
        return np.concatenate([[tt], self.bx.T @ xx.ravel()]), yy.reshape(self.n_v, -1)

    def apply_v(self, g: np.ndarray, yv: np.ndarray) -> list[np.ndarray]:
        """A^T v per family for v = (global [t, x], vertex Y (N, m n))."""
        xm = self.mat_x(g[1:])
        y = yv.reshape(self.n_v, self.m, self.n)
        return [self.apply(k, g[0], xm, y) for k in range(len(self.fam))]

    def _gram(self, p1, p2, r, rr, d, summed: bool) -> np.ndarray:
        """<G' A_(a,c) G, G' A_(a',c') G> for unit E on both sides (module docstring).

        p1 (N, s, d r1), p2 (N, s, d r2), r (N, s, d n), rr = r' r (N, d n, d n).
        Returns (r1 n, r2 n) summed over the blocks, or (N, r1 n, r2 n).
        """
        n_b, n = p1.shape[0], self.n
        r1, r2 = p1.shape[2] // d, p2.shape[2] // d
        p1t = np.swapaxes(p1, 1, 2)
        q = (p1t @ p2).reshape(n_b, d, r1, d, r2)
        w5 = rr.reshape(n_b, d, n, d, n)
        g1 = (p1t @ r).reshape(n_b, d, r1, d, n)
        g2 = (np.swapaxes(r, 1, 2) @ p2).reshape(n_b, d, n, d, r2)
        if summed:  # contract over (block, k, k') in one product each
            t1 = q.transpose(2, 4, 0, 1, 3).reshape(r1 * r2, -1) @ w5.transpose(0, 1, 3, 2, 4).reshape(-1, n * n)
            t2 = g1.transpose(2, 4, 0, 1, 3).reshape(r1 * n, -1) @ g2.transpose(0, 1, 3, 2, 4).reshape(-1, n * r2)
            out = t1.reshape(r1, r2, n, n).transpose(0, 2, 1, 3) + t2.reshape(r1, n, n, r2).transpose(0, 2, 3, 1)
            return 2.0 * out.reshape(r1 * n, r2 * n)
        t1 = q.transpose(0, 2, 4, 1, 3).reshape(n_b, r1 * r2, d * d) @ w5.transpose(0, 1, 3, 2, 4).reshape(n_b, d * d, n * n)
        t2 = g1.transpose(0, 2, 4, 1, 3).reshape(n_b, r1 * n, d * d) @ g2.transpose(0, 1, 3, 2, 4).reshape(n_b, d * d, n * r2)
        out = t1.reshape(n_b, r1, r2, n, n).transpose(0, 1, 3, 2, 4) + t2.reshape(n_b, r1, n, n, r2).transpose(0, 1, 3, 4, 2)
        return 2.0 * out.reshape(n_b, r1 * n, r2 * n)

    def _factors(self, f: Family, k: int, g: np.ndarray, w: np.ndarray):
        """(P_X, P_Y or None, R, R'R) of family k at the NT factor G (module docstring)."""
        gt = np.swapaxes(g, 1, 2)
        if f.kind == "gain":
            m = self.m
            r = gt[:, :, m:]
            return -0.5 * r, -gt[:, :, :m], r, w[:, m:, m:]
        py = None if self.kron_b[k] is None else gt @ self.kron_b[k]
        return gt @ self.psi_x[k], py, gt, w

    def schur(self, g_list: list[np.ndarray], w_list: list[np.ndarray]):
        """Block-arrow Schur complement: (M_gg, M_gi (N, ng, m n), M_ii (N, m n, m n))."""
        n, m, nv, ng, nx = self.n, self.m, self.n_v, 1 + self.nx, self.nx
        xx = np.zeros((n * n, n * n))
        m_gi = np.zeros((nv, ng, m * n))
        m_ii = np.zeros((nv, m * n, m * n))
        m_gg = np.zeros((ng, ng))
        for k, (f, g, w) in enumerate(zip(self.fam, g_list, w_list)):
            px, py, r, rr = self._factors(f, k, g, w)
            d = 1 if f.kind == "gain" else f.d
            xx += self._gram(px, px, r, rr, d, summed=True)
            if f.c_t:  # the t row: <A_t, W A_p W> = A(c_t W^2)_p
                tt, xt, yt = self.adjoint(f, f.c_t * (w @ w))
                m_gg[0, 0] += tt
                m_gg[0, 1:] += self.bx.T @ xt.ravel()
                if yt is not None:
                    m_gi[:, 0, :] += yt.reshape(nv, -1)
            if py is not None:
                xy = self._gram(px, py, r, rr, d, summed=False)
                nb, nn, nq = xy.shape
                m_gi[:, 1:, :] += (self.bx.T @ xy.transpose(1, 0, 2).reshape(nn, nb * nq)).reshape(nx, nb, nq).transpose(1, 0, 2)
                m_ii += self._gram(py, py, r, rr, d, summed=False)
        m_gg[1:, 1:] = self.bx.T @ xx @ self.bx
        m_gg[1:, 0] = m_gg[0, 1:]
        return m_gg, m_gi, m_ii
