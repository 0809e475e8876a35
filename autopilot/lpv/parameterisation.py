"""Scheduling parameterisations: the coordinates the LPV box is drawn in (docs/lpv_design.md §1).

Both keep the embedding f(x, u) = A(p) x + B(p) u + c of the design model exact and every entry
multi-affine in the parameters p, so the box polytope with multilinear weights is exact inside the
box. They start from the same physical scheduling vector (thesis 3.28)

    rho = (O1, O2, O3, O4, cos(phi) cos(theta), phi', theta', psi')

* ROTOR (the thesis'): p = rho.
* THRUST_GAIN: p = (cc_mean, mean, d_roll, d_pitch, d_yaw, cc, phi', theta', psi') with the mean
  and differential rotor speeds (a linear, invertible change of the four rotor coordinates)

      mean = (O1 + O2 + O3 + O4) / 4,   d_roll = (O4 - O2) / 2,   d_pitch = (O1 - O3) / 2,
      d_yaw = (O1 + O3 - O2 - O4) / 4,                              cc = cos(phi) cos(theta),

  O = H [mean, d_roll, d_pitch, d_yaw] (H below), Or = O2 + O4 - O1 - O3 = -4 d_yaw, and the
  altitude row's input gain cc (b/m) O_i written as (b/m) (cc_mean + cc (H_d d)_i) with its own
  parameter cc_mean = cc mean (H_d: the columns of H for the differentials). The attitude rows use
  mean and d. At every physical point cc_mean = cc mean, so the box in the nine parameters
  contains the physical set and the embedding stays exact; cc_mean is bounded by hover physics
  (cc mean² ~ m (g + z'') / (4 b)), so its range is ~4x where cc x mean would span ~28x.

`params_from_rho_values` runs in every control step (plain floats); `params_from_rho` is its
readable numpy form (tests hold them equal).
"""
from __future__ import annotations

import enum
from typing import Callable, Sequence

import numpy as np

# O = H [mean, d_roll, d_pitch, d_yaw]
H_MEAN_DIFF = np.array([[1.0, 0.0, 1.0, 1.0],
                        [1.0, -1.0, 0.0, -1.0],
                        [1.0, 0.0, -1.0, 1.0],
                        [1.0, 1.0, 0.0, -1.0]])
H_MEAN_DIFF.setflags(write=False)
H_INV = np.linalg.inv(H_MEAN_DIFF)
H_INV.setflags(write=False)


class Parameterisation(enum.Enum):
    """How rho is written as the box's parameters (module docstring)."""

    ROTOR = "rotor"
    THRUST_GAIN = "thrust_gain"


PARAM_NAMES: dict[Parameterisation, tuple[str, ...]] = {
    Parameterisation.ROTOR: ("omega1", "omega2", "omega3", "omega4", "cphi_ctheta", "phi_dot", "theta_dot",
                             "psi_dot"),
    Parameterisation.THRUST_GAIN: ("cc_mean", "mean", "d_roll", "d_pitch", "d_yaw", "cphi_ctheta", "phi_dot",
                                   "theta_dot", "psi_dot"),
}
N_RHO = 8


def _rotor_values(rho: Sequence[float]) -> list[float]:
    return list(rho)


def _thrust_gain_values(rho: Sequence[float]) -> list[float]:
    o1, o2, o3, o4, cc, phd, thd, psd = rho
    mean = 0.25 * (o1 + o2 + o3 + o4)
    return [cc * mean, mean, 0.5 * (o4 - o2), 0.5 * (o1 - o3), 0.25 * (o1 + o3 - o2 - o4), cc, phd, thd, psd]


_VALUES: dict[Parameterisation, Callable[[Sequence[float]], list[float]]] = {
    Parameterisation.ROTOR: _rotor_values,
    Parameterisation.THRUST_GAIN: _thrust_gain_values,
}


def n_params(kind: Parameterisation) -> int:
    return len(PARAM_NAMES[kind])


def values_function(kind: Parameterisation) -> Callable[[Sequence[float]], list[float]]:
    """The plain-float map rho (8 floats) -> parameters (a list), for the control step."""
    return _VALUES[kind]


def params_from_rho_values(kind: Parameterisation, rho: Sequence[float]) -> list[float]:
    """The box parameters of rho as plain floats (module docstring; ~15 flops)."""
    return _VALUES[kind](rho)


def params_from_rho(kind: Parameterisation, rho: np.ndarray) -> np.ndarray:
    """Readable numpy form of `params_from_rho_values`: [cc mean, H⁻¹ O, cc, rates] or rho itself."""
    rho = np.asarray(rho, dtype=float)
    if rho.shape != (N_RHO,):
        raise ValueError(f"rho must be ({N_RHO},), got {rho.shape}")
    if kind is Parameterisation.ROTOR:
        return rho.copy()
    md = H_INV @ rho[:4]
    return np.concatenate([[rho[4] * md[0]], md, rho[4:]])


def thesis_rho(kind: Parameterisation, p: np.ndarray) -> np.ndarray:
    """The rho (O1..O4, cc, rates) whose rotor, tilt and rate entries the parameters p carry.

    For THRUST_GAIN the altitude row's gain is not a function of this rho alone (cc_mean is a
    parameter of its own): `autopilot.lpv.model.LpvModel.a_aug` applies it."""
    p = np.asarray(p, dtype=float)
    if p.shape != (n_params(kind),):
        raise ValueError(f"{kind.value} parameters must be ({n_params(kind)},), got {p.shape}")
    if kind is Parameterisation.ROTOR:
        return p.copy()
    return np.concatenate([H_MEAN_DIFF @ p[1:5], p[5:]])


def thrust_row_speeds(kind: Parameterisation, p: np.ndarray) -> np.ndarray:
    """The four numbers g_i with B[z', i] = (b/m) g_i: cc O_i (ROTOR) or cc_mean + cc (H_d d)_i."""
    p = np.asarray(p, dtype=float)
    if kind is Parameterisation.ROTOR:
        return p[4] * p[:4]
    return p[0] + p[5] * (H_MEAN_DIFF[:, 1:] @ p[2:5])


def rotor_parameter_map(kind: Parameterisation, rotor_perm: np.ndarray, rate_map: np.ndarray) -> np.ndarray:
    """The linear map of the parameters induced by a rotor permutation P (O -> P O, tilt fixed)
    and a signed permutation of the Euler rates (symmetry reduction, `autopilot.lpv.symmetry`).

    THRUST_GAIN: mean and differentials map by H⁻¹ P H, cc_mean and cc are invariant."""
    n = n_params(kind)
    r = np.zeros((n, n))
    if kind is Parameterisation.ROTOR:
        r[:4, :4] = rotor_perm
        r[4, 4] = 1.0
        r[5:, 5:] = rate_map
    else:
        r[0, 0] = 1.0
        r[1:5, 1:5] = H_INV @ rotor_perm @ H_MEAN_DIFF
        r[5, 5] = 1.0
        r[6:, 6:] = rate_map
    return r
