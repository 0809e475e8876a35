"""Exact symmetries of the polytopic LPV model, used to cut the LMI problem to orbit representatives.

The "+" quadrotor with alternating rotor spins is invariant under the 180° rotation about the body z
axis (rotors 1<->3, 2<->4, phi -> -phi, theta -> -theta) and, when Ixx = Iyy, under the reflections
through the two vertical diagonal planes (which swap roll and pitch, reverse yaw and swap rotor pairs
of opposite spin). Such a map acts as a signed permutation T of the augmented state, a permutation P
of the inputs and a permutation g of the box vertices with

    A_aug(v_g(i)) = T A_aug(v_i) T^-1,      T B_aug = B_aug P.

On integrator states T acts as on their channel's position (xi_z fixed, xi_psi changes sign under
the reflections, xi_phi <-> ±xi_theta); on the box parameters as the rotor permutation acts on the
parameterisation's rotor coordinates (`parameterisation.rotor_parameter_map`: for the thrust-gain
form the mean, cc mean and cc are invariant and the differentials are permuted with signs).

If (X, Y_i) solves the vertex LMIs, so does (T X T', P Y_g^-1(i) T'); by convexity the group average
does too, so an invariant solution exists and the LMIs at one vertex per orbit imply all others.
Every candidate map is checked numerically at every vertex before it is used; a map that does not
hold for the given vehicle (e.g. Ixx != Iyy) is dropped.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from autopilot.lpv.model import (CHANNEL_POSITION, IPHI, IPHI_DOT, IPSI, IPSI_DOT, ITHETA, ITHETA_DOT, IZ, IZ_DOT,
                                 N_AUG, N_U, N_X, LpvModel)
from autopilot.lpv.parameterisation import Parameterisation, rotor_parameter_map
from autopilot.lpv.polytope import Polytope


@dataclass(frozen=True)
class SymmetryCandidate:
    """A candidate map: signed permutations of the augmented state (T), inputs (P) and rho (R)."""

    name: str
    t_state: np.ndarray  # (n, n)
    p_input: np.ndarray  # (m, m)
    r_rho: np.ndarray  # (N_rho, N_rho)


@dataclass(frozen=True)
class Symmetry:
    name: str
    t_state: np.ndarray  # (n, n) signed permutation of the augmented state
    p_input: np.ndarray  # (m, m) permutation of the inputs
    vertex_map: np.ndarray  # (2^N,) vertex i -> vertex g(i)


# (new state index, sign, old state index) for the 8 design states; rotor permutation new <- old
_QUADROTOR_MAPS = {
    "rot180": (
        [(IZ_DOT, 1, IZ_DOT), (IZ, 1, IZ), (IPHI_DOT, -1, IPHI_DOT), (IPHI, -1, IPHI),
         (ITHETA_DOT, -1, ITHETA_DOT), (ITHETA, -1, ITHETA), (IPSI_DOT, 1, IPSI_DOT), (IPSI, 1, IPSI)],
        [2, 3, 0, 1],
    ),
    "diag12": (
        [(IZ_DOT, 1, IZ_DOT), (IZ, 1, IZ), (IPHI_DOT, -1, ITHETA_DOT), (IPHI, -1, ITHETA),
         (ITHETA_DOT, -1, IPHI_DOT), (ITHETA, -1, IPHI), (IPSI_DOT, -1, IPSI_DOT), (IPSI, -1, IPSI)],
        [1, 0, 3, 2],
    ),
    "diag14": (
        [(IZ_DOT, 1, IZ_DOT), (IZ, 1, IZ), (IPHI_DOT, 1, ITHETA_DOT), (IPHI, 1, ITHETA),
         (ITHETA_DOT, 1, IPHI_DOT), (ITHETA, 1, IPHI), (IPSI_DOT, -1, IPSI_DOT), (IPSI, -1, IPSI)],
        [3, 2, 1, 0],
    ),
}


def quadrotor_candidates(parameterisation: Parameterisation = Parameterisation.ROTOR,
                         integrators: tuple[str, ...] = ()) -> list[SymmetryCandidate]:
    """The three candidate maps of the prefiltered quadrotor model (module docstring).

    State [x (8); xu (4); xi]: T acts on the design states as listed, as P on the prefilter states
    and on each integrator as on its channel's position; a map that sends an integrated channel to
    one without an integrator is no candidate. Parameters: `rotor_parameter_map`.
    """
    out = []
    n = N_AUG + len(integrators)
    channel_of = {pos: c for c, pos in CHANNEL_POSITION.items()}
    for name, (state_map, rotor_perm) in _QUADROTOR_MAPS.items():
        t = np.zeros((n, n))
        for new, sign, old in state_map:
            t[new, old] = sign
        p = np.zeros((N_U, N_U))
        for new, old in enumerate(rotor_perm):
            p[new, old] = 1.0
        t[N_X:N_AUG, N_X:N_AUG] = p
        ok = True
        for k, ch in enumerate(integrators):
            pos = CHANNEL_POSITION[ch]
            new = int(np.flatnonzero(t[:N_X, pos])[0])
            if channel_of[new] not in integrators:
                ok = False
                break
            t[N_AUG + integrators.index(channel_of[new]), N_AUG + k] = t[new, pos]
        if not ok:
            continue
        rates = [IPHI_DOT, ITHETA_DOT, IPSI_DOT]
        r = rotor_parameter_map(parameterisation, p, t[np.ix_(rates, rates)])
        out.append(SymmetryCandidate(name, t, p, r))
    return out


def find_symmetries(
    model: LpvModel,
    poly: Polytope,
    candidates: list[SymmetryCandidate] | None = None,
    tol: float = 1e-12,
) -> list[Symmetry]:
    """The candidate symmetries that hold exactly for this model and box (checked at every vertex).

    `candidates` defaults to `quadrotor_candidates` of the model's parameterisation and
    integrators; a candidate whose shapes do not fit the model (another state or input dimension)
    is skipped, as is one that fails a check.
    """
    if candidates is None:
        candidates = quadrotor_candidates(model.parameterisation, model.integrator_channels)
    b = model.b_aug
    n, m = b.shape
    a_v = np.array([model.a_aug(v) for v in poly.vertices])
    scale = np.abs(a_v).max()
    found = []
    for cand in candidates:
        t, p, r = cand.t_state, cand.p_input, cand.r_rho
        if t.shape != (n, n) or p.shape != (m, m) or r.shape != (poly.n_params, poly.n_params):
            continue
        if np.abs(t @ b - b @ p).max() > tol * max(1.0, np.abs(b).max()):
            continue
        vmap = np.empty(poly.n_vertices, dtype=int)
        ok = True
        for i, v in enumerate(poly.vertices):
            image = r @ v
            j = int(np.argmin(np.abs(poly.vertices - image).sum(axis=1)))
            if np.abs(poly.vertices[j] - image).max() > tol * max(1.0, np.abs(image).max()):
                ok = False
                break
            if np.abs(t @ a_v[i] @ t.T - a_v[j]).max() > tol * scale:
                ok = False
                break
            vmap[i] = j
        if ok:
            found.append(Symmetry(cand.name, t, p, vmap))
    return found


def orbits(n_vertices: int, symmetries: list[Symmetry]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Orbit representatives under the group generated by `symmetries`.

    Returns (reps, rep_of, how): for each vertex i, rep_of[i] is its representative and how[i] the
    index (into `symmetries`, or -1 for identity) of a group element mapping rep_of[i] to i. The
    candidate set is closed (rot180 ∘ diag12 = diag14), so one element always suffices.
    """
    rep_of = np.full(n_vertices, -1)
    how = np.full(n_vertices, -1)
    reps = []
    for i in range(n_vertices):
        if rep_of[i] >= 0:
            continue
        reps.append(i)
        rep_of[i] = i
        for k, s in enumerate(symmetries):
            j = s.vertex_map[i]
            if rep_of[j] < 0:
                rep_of[j] = i
                how[j] = k
    return np.array(reps), rep_of, how


def invariant_basis(shape: tuple[int, int], maps: list[tuple[np.ndarray, np.ndarray]], symmetric: bool) -> np.ndarray:
    """Orthonormal basis (as columns of vec(.) in column-major order) of the matrices Z with
    L Z R' = Z for every (L, R) in `maps` (a group given by all its non-identity elements).

    Built by projecting the canonical basis with the Reynolds operator (the group average), so no
    equality constraints are needed in the LMI problem: redundant equalities make interior-point
    KKT systems singular.
    """
    rows, cols = shape
    images = []
    for a in range(rows):
        for b in range(cols):
            if symmetric and b < a:
                continue
            e = np.zeros(shape)
            e[a, b] = 1.0
            if symmetric:
                e[b, a] = 1.0
            avg = e.copy()
            for left, right in maps:
                avg += left @ e @ right.T
            images.append((avg / (1 + len(maps))).ravel(order="F"))
    mat = np.array(images).T
    u, sv, _ = np.linalg.svd(mat, full_matrices=False)
    rank = int(np.sum(sv > 1e-9 * sv[0]))
    return u[:, :rank]
