"""The vertex LMI problem, stated once for both solvers (the cvxpy reference and the fast IPM).

Chilali & Gahinet (1996) write an LMI region as {z : L + z Mc + conj(z) Mc' < 0} with a symmetric
d x d matrix L and a d x d matrix Mc (its characteristic matrices); the closed loop A + B K has its
eigenvalues in the region for some X > 0 iff, with M = A X + B Y and Y = K X,

    F(X, Y) = L (x) X + Mc (x) M + Mc' (x) M' < 0          ((x): Kronecker product, size d n).

The three regions of this project (docs/lpv_design.md §3):

    half-plane Re z < -alpha :  L = [2 alpha],                Mc = [1]
    disk |z + q| < r          :  L = [[-r, q], [q, -r]],       Mc = [[0, 1], [0, 0]]
    cone |Im z| < -Re z tan t :  L = 0 (2 x 2),                Mc = [[sin t, cos t], [-cos t, sin t]]

which expand to exactly the blocks written out in `synthesis._lmi_blocks` and `verify.lmi_max_eigs`
(tests/lpv/test_fast_synthesis.py checks the expansion). A problem instance is posed in scaled
coordinates (x_s = S x): vertex matrices A_i (n x n) at the posed vertices, a constant B (n x m),
the region, the margin and an orthonormal basis of the admissible X (the symmetry-invariant
subspace, or all symmetric matrices). Nothing here depends on the quadrotor: n and m come from the
matrices.

The certificate both solvers must deliver: X_s >= I and every F(X_s, Y_i) <= -margin I.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.lpv.regions import Region
from autopilot.lpv.symmetry import Symmetry


@dataclass(frozen=True)
class RegionLmi:
    """One LMI region by its characteristic matrices (module docstring)."""

    name: str
    l: np.ndarray  # (d, d) symmetric
    mc: np.ndarray  # (d, d)

    @property
    def d(self) -> int:
        return self.l.shape[0]


def region_lmis(region: Region) -> tuple[RegionLmi, ...]:
    """The characteristic matrices of the region's half-plane, disk and cone (those present)."""
    out = []
    if region.alpha is not None:
        out.append(RegionLmi("half-plane", np.array([[2.0 * region.alpha]]), np.array([[1.0]])))
    if region.disk_r is not None:
        r, q = region.disk_r, region.disk_q
        out.append(RegionLmi("disk", np.array([[-r, q], [q, -r]]), np.array([[0.0, 1.0], [0.0, 0.0]])))
    if region.cone_deg is not None:
        t = math.radians(region.cone_deg)
        s, c = math.sin(t), math.cos(t)
        out.append(RegionLmi("cone", np.zeros((2, 2)), np.array([[s, c], [-c, s]])))
    return tuple(out)


def region_lmi_value(lmi: RegionLmi, a: np.ndarray, b: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """F(X, Y_i) = L (x) X + Mc (x) M_i + Mc' (x) M_i', M_i = A_i X + B Y_i, batched over vertices.

    a : (N, n, n), b : (n, m), x : (n, n) symmetric, y : (N, m, n)  ->  (N, d n, d n)
    """
    m = a @ x + b @ y
    n_v, n = m.shape[0], m.shape[1]
    d = lmi.d
    km = np.einsum("kl,iab->ikalb", lmi.mc, m).reshape(n_v, d * n, d * n)
    return np.kron(lmi.l, x)[None] + km + np.swapaxes(km, 1, 2)


@dataclass(frozen=True)
class LmiProblem:
    """The vertex LMIs in scaled coordinates (module docstring). Shapes are checked on entry."""

    a_s: np.ndarray  # (N, n, n) scaled vertex matrices at the posed vertices
    b_s: np.ndarray  # (n, m) scaled constant input matrix
    region: Region
    margin: float
    x_basis: np.ndarray  # (n*n, n_x) orthonormal basis of vec(X) (symmetric matrices)

    def __post_init__(self) -> None:
        a, b, bx = self.a_s, self.b_s, self.x_basis
        if a.ndim != 3 or a.shape[1] != a.shape[2]:
            raise ValueError(f"a_s must be (N, n, n), got {a.shape}")
        n = a.shape[1]
        if b.ndim != 2 or b.shape[0] != n:
            raise ValueError(f"b_s must be ({n}, m), got {b.shape}")
        if bx.ndim != 2 or bx.shape[0] != n * n or bx.shape[1] < 1:
            raise ValueError(f"x_basis must be ({n * n}, n_x), got {bx.shape}")
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b)) and np.all(np.isfinite(bx))):
            raise ValueError("problem data must be finite")
        if not self.margin > 0.0:
            raise ValueError(f"margin must be > 0, got {self.margin}")

    @property
    def n(self) -> int:
        return self.a_s.shape[1]

    @property
    def m(self) -> int:
        return self.b_s.shape[1]

    @property
    def n_vertices(self) -> int:
        return self.a_s.shape[0]


def symmetric_basis(n: int) -> np.ndarray:
    """Orthonormal basis (n*n, n(n+1)/2) of vec of the symmetric n x n matrices."""
    cols = []
    for a in range(n):
        for b in range(a, n):
            e = np.zeros((n, n))
            if a == b:
                e[a, a] = 1.0
            else:
                e[a, b] = e[b, a] = math.sqrt(0.5)
            cols.append(e.ravel())
    return np.array(cols).T


def certificate_margins(problem: LmiProblem, x_s: np.ndarray, y_s: np.ndarray) -> tuple[float, float]:
    """(min eig of X_s, min over vertices and LMIs of -lambda_max F) of a candidate solution.

    The candidate is a certificate iff the first is >= 1 and the second >= margin.
    """
    x_min = float(np.linalg.eigvalsh(0.5 * (x_s + x_s.T))[0])
    worst = np.inf
    for lmi in region_lmis(problem.region):
        f = region_lmi_value(lmi, problem.a_s, problem.b_s, x_s, y_s)
        worst = min(worst, float(-np.linalg.eigvalsh(f)[:, -1].max()))
    return x_min, worst


@dataclass(frozen=True)
class PosedLmis:
    """The LMIs as posed (scaled coordinates, orbit representatives) and how to expand them."""

    problem: LmiProblem
    posed: np.ndarray  # vertex indices whose LMIs are posed
    rep_of: np.ndarray  # (2^N,) representative of each vertex
    how: np.ndarray  # (2^N,) index into symmetries of the element mapping rep_of[i] to i, -1: identity
    symmetries: tuple[Symmetry, ...]
    stabilizers: tuple[tuple[int, ...], ...]  # per posed vertex, the symmetries that fix it
    state_scaling: np.ndarray
    expand: bool  # False when a vertex subset was posed (the other vertices get NaN gains)
