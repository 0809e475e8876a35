"""Quasi-LPV design model of the quadrotor's attitude and altitude (thesis ch. 3, docs/lpv_design.md §1).

State (thesis 3.29), altitude z up:  x = [z', z, phi', phi, theta', theta, psi', psi]
Input: rotor speeds u = [O1, O2, O3, O4] [rad/s]

Nonlinear design model (3.23c–f corrected, Euler rates in place of p, q, r):

    z''     = -g + cos(phi) cos(theta) b (O1² + O2² + O3² + O4²) / m
    phi''   = (Iyy - Izz)/Ixx theta' psi' - J_TP/Ixx Or theta' + b l (O4² - O2²) / Ixx
    theta'' = (Izz - Ixx)/Iyy phi' psi'   + J_TP/Iyy Or phi'   + b l (O1² - O3²) / Iyy
    psi''   = (Ixx - Iyy)/Izz phi' theta' + d (O1² + O3² - O2² - O4²) / Izz
    Or      = O2 + O4 - O1 - O3

Exact quasi-LPV embedding f(x, u) = A(rho) x + B(rho) u + c with the scheduling vector (3.28)
rho = (O1, O2, O3, O4, cos(phi) cos(theta), phi', theta', psi'); the coupling products are split
half on each rate as in the thesis (3.34–3.39), the gravity term stays affine in c (docs/lpv_design.md §2: the
thesis' a23 = -g / (2 max(|x3|, eps)) is unbounded near hover and is not used).

Apkarian prefilter (3.42–3.46): xu' = -p xu + p w, u = xu, so that the augmented model
[x; xu]' = A_aug(rho) [x; xu] + B_aug w + c_aug has a constant input matrix; p = 100 rad/s in the
thesis (B_AUG), or 1/motor_tau_s when the motor itself is the prefilter (`autopilot.lpv.options`).

Integral action (docs/lpv_design.md §1): xi_c' = e_c for the integrated channels c, appended as
[x; xu; xi], A_big(p) = [[A_aug(p), 0], [C_I, 0]], B = [0; p I; 0]. The box parameters p are those
of a parameterisation of rho (`autopilot.lpv.parameterisation`); `LpvModel(vehicle)` alone is the
thesis' model (rotor parameters, 100 rad/s, no integrators).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.lpv.options import CHANNELS, DesignOptions
from autopilot.lpv.parameterisation import Parameterisation, n_params, params_from_rho, thesis_rho, thrust_row_speeds
from quadrotor.airframe import VehicleParams

IZ_DOT, IZ, IPHI_DOT, IPHI, ITHETA_DOT, ITHETA, IPSI_DOT, IPSI = range(8)
N_X = 8
N_U = 4
N_AUG = N_X + N_U  # design and prefilter states; integrators follow
N_RHO = 8
PREFILTER_POLE_RAD_S = 100.0  # the thesis' prefilter
CHANNEL_POSITION = {"z": IZ, "phi": IPHI, "theta": ITHETA, "psi": IPSI}
CHANNEL_RATE = {"z": IZ_DOT, "phi": IPHI_DOT, "theta": ITHETA_DOT, "psi": IPSI_DOT}
if tuple(CHANNEL_POSITION) != CHANNELS:  # pragma: no cover - a table error, caught at import
    raise ValueError("CHANNEL_POSITION and autopilot.lpv.options.CHANNELS disagree")

RHO_NAMES = ("omega1", "omega2", "omega3", "omega4", "cphi_ctheta", "phi_dot", "theta_dot", "psi_dot")

B_AUG = np.vstack([np.zeros((N_X, N_U)), PREFILTER_POLE_RAD_S * np.eye(N_U)])
B_AUG.setflags(write=False)


def design_vector_field(x: np.ndarray, omega_rad_s: np.ndarray, vehicle: VehicleParams) -> np.ndarray:
    """Nonlinear design model f(x, u) (module docstring; thesis 3.23c–f corrected, docs/conventions.md §3).

    Parameters
    ----------
    x : (8,) design state [z', z, phi', phi, theta', theta, psi', psi] (z altitude up) [m, m/s, rad, rad/s]
    omega_rad_s : (4,) rotor speeds [rad/s]
    vehicle : the controller's model of the vehicle

    Returns
    -------
    (8,) state derivative.
    """
    v = vehicle
    zd, _, phd, ph, thd, th, psd, _ = x
    o1, o2, o3, o4 = omega_rad_s
    sq = (o1 * o1, o2 * o2, o3 * o3, o4 * o4)
    o_r = o2 + o4 - o1 - o3
    b, bl, d = v.thrust_coeff_n_s2, v.thrust_coeff_n_s2 * v.arm_length_m, v.drag_coeff_n_m_s2
    ixx, iyy, izz, jtp = v.ixx_kg_m2, v.iyy_kg_m2, v.izz_kg_m2, v.j_tp_n_m_s2
    out = np.empty(N_X)
    out[IZ_DOT] = -v.gravity_m_s2 + math.cos(ph) * math.cos(th) * b * sum(sq) / v.mass_kg
    out[IZ] = zd
    out[IPHI_DOT] = ((iyy - izz) * thd * psd - jtp * o_r * thd + bl * (sq[3] - sq[1])) / ixx
    out[IPHI] = phd
    out[ITHETA_DOT] = ((izz - ixx) * phd * psd + jtp * o_r * phd + bl * (sq[0] - sq[2])) / iyy
    out[ITHETA] = thd
    out[IPSI_DOT] = ((ixx - iyy) * phd * thd + d * (sq[0] + sq[2] - sq[1] - sq[3])) / izz
    out[IPSI] = psd
    return out


def scheduling_vector(x: np.ndarray, omega_rad_s: np.ndarray) -> np.ndarray:
    """rho = (O1, O2, O3, O4, cos(phi) cos(theta), phi', theta', psi') (thesis 3.28)."""
    return np.array(
        [
            omega_rad_s[0],
            omega_rad_s[1],
            omega_rad_s[2],
            omega_rad_s[3],
            math.cos(x[IPHI]) * math.cos(x[ITHETA]),
            x[IPHI_DOT],
            x[ITHETA_DOT],
            x[IPSI_DOT],
        ]
    )


@dataclass(frozen=True)
class DesignCoefficients:
    """The constant coefficients of the design model (module docstring), computed once."""

    kx: float  # (Iyy - Izz) / Ixx
    ky: float  # (Izz - Ixx) / Iyy
    kz: float  # (Ixx - Iyy) / Izz
    jx: float  # J_TP / Ixx
    jy: float  # J_TP / Iyy
    b_m: float  # b / m
    bl_x: float  # b l / Ixx
    bl_y: float  # b l / Iyy
    d_z: float  # d / Izz
    g: float

    @staticmethod
    def from_vehicle(v: VehicleParams) -> "DesignCoefficients":
        b, bl = v.thrust_coeff_n_s2, v.thrust_coeff_n_s2 * v.arm_length_m
        return DesignCoefficients(
            kx=(v.iyy_kg_m2 - v.izz_kg_m2) / v.ixx_kg_m2,
            ky=(v.izz_kg_m2 - v.ixx_kg_m2) / v.iyy_kg_m2,
            kz=(v.ixx_kg_m2 - v.iyy_kg_m2) / v.izz_kg_m2,
            jx=v.j_tp_n_m_s2 / v.ixx_kg_m2,
            jy=v.j_tp_n_m_s2 / v.iyy_kg_m2,
            b_m=b / v.mass_kg,
            bl_x=bl / v.ixx_kg_m2,
            bl_y=bl / v.iyy_kg_m2,
            d_z=v.drag_coeff_n_m_s2 / v.izz_kg_m2,
            g=v.gravity_m_s2,
        )

    def rate_couplings(self, rho) -> tuple[float, float, float, float, float, float]:
        """The rho-dependent entries of A: A[phi'', theta'], A[phi'', psi'], A[theta'', phi'],
        A[theta'', psi'], A[psi'', phi'], A[psi'', theta'] (couplings split half/half, gyroscopic)."""
        o1, o2, o3, o4, _, phd, thd, psd = rho
        o_r = o2 + o4 - o1 - o3
        return (
            0.5 * self.kx * psd - self.jx * o_r,
            0.5 * self.kx * thd,
            0.5 * self.ky * psd + self.jy * o_r,
            0.5 * self.ky * phd,
            0.5 * self.kz * thd,
            0.5 * self.kz * phd,
        )


class LpvModel:
    """A(rho), B(rho), c and the augmented form [x; xu; xi] of the design model (module docstring).

    The synthesis pipeline uses `a_aug(p)` (p: the box parameters), `b_aug`, `n_aug`, `n_u`,
    `input_block(p)` (for the default state scaling) and the integrator layout
    (`integrator_positions`, `integrator_scale_per_s`).

    Every entry of A_aug is multi-affine in p, so the bounding-box polytope with multilinear
    weights is exact inside the box (Apkarian, Gahinet & Becker 1995).

    Parameters
    ----------
    vehicle : the controller's model of the vehicle
    parameterisation : the coordinates of the box (default: the thesis' rotor speeds)
    options : integrators and prefilter (default: the thesis' model, `DesignOptions.thesis()`)
    """

    def __init__(self, vehicle: VehicleParams, parameterisation: Parameterisation = Parameterisation.ROTOR,
                 options: DesignOptions | None = None):
        self.vehicle = vehicle
        self.parameterisation = Parameterisation(parameterisation)
        self.options = options = DesignOptions.thesis() if options is None else options
        self.n_params = n_params(self.parameterisation)
        self.prefilter_pole_rad_s = options.prefilter_pole_rad_s(vehicle)
        self.integrator_channels = options.integrators
        self.integrator_positions = tuple(CHANNEL_POSITION[c] for c in options.integrators)
        self.integrator_scale_per_s = options.integrator_scale_per_s
        self.n_int = len(self.integrator_positions)
        # dimensions and the constant input matrix of the augmented model: the synthesis,
        # verification and symmetry code read them here
        self.n_aug, self.n_u = N_AUG + self.n_int, N_U
        b_aug = np.zeros((self.n_aug, N_U))
        b_aug[N_X:N_AUG] = self.prefilter_pole_rad_s * np.eye(N_U)
        b_aug.setflags(write=False)
        self.b_aug = b_aug
        self.coefficients = k = DesignCoefficients.from_vehicle(vehicle)
        self._b_m, self._bl_x, self._bl_y, self._d_z = k.b_m, k.bl_x, k.bl_y, k.d_z
        c = np.zeros(N_X)
        c[IZ_DOT] = -k.g
        c.setflags(write=False)
        self.c = c
        c_aug = np.zeros(self.n_aug)
        c_aug[:N_X] = c
        c_aug.setflags(write=False)
        self.c_aug = c_aug

    def a(self, rho: np.ndarray) -> np.ndarray:
        """A(rho) (8, 8): kinematic integrators, rate couplings split half/half, gyroscopic term."""
        a = np.zeros((N_X, N_X))
        a[IZ, IZ_DOT] = 1.0
        a[IPHI, IPHI_DOT] = 1.0
        a[ITHETA, ITHETA_DOT] = 1.0
        a[IPSI, IPSI_DOT] = 1.0
        (
            a[IPHI_DOT, ITHETA_DOT],
            a[IPHI_DOT, IPSI_DOT],
            a[ITHETA_DOT, IPHI_DOT],
            a[ITHETA_DOT, IPSI_DOT],
            a[IPSI_DOT, IPHI_DOT],
            a[IPSI_DOT, ITHETA_DOT],
        ) = self.coefficients.rate_couplings(rho)
        return a

    def b(self, rho: np.ndarray) -> np.ndarray:
        """B(rho) (8, 4) of the thesis rho: thrust and torques as (coefficient x O_k) x O_k."""
        o1, o2, o3, o4, cc = rho[0], rho[1], rho[2], rho[3], rho[4]
        b = np.zeros((N_X, N_U))
        b[IZ_DOT] = cc * self._b_m * np.array([o1, o2, o3, o4])
        b[IPHI_DOT] = self._bl_x * np.array([0.0, -o2, 0.0, o4])
        b[ITHETA_DOT] = self._bl_y * np.array([o1, 0.0, -o3, 0.0])
        b[IPSI_DOT] = self._d_z * np.array([o1, -o2, o3, -o4])
        return b

    def input_block(self, p: np.ndarray) -> np.ndarray:
        """B(p) (8, 4) at box parameters p: the thesis B with the altitude row (b/m) g(p)
        (`autopilot.lpv.parameterisation.thrust_row_speeds`)."""
        b = self.b(thesis_rho(self.parameterisation, p))
        b[IZ_DOT] = self._b_m * thrust_row_speeds(self.parameterisation, p)
        return b

    def a_aug(self, p: np.ndarray) -> np.ndarray:
        """A_big(p) = [[A(rho), B(p), 0], [0, -pole I, 0], [C_I, 0, 0]] (3.44, 3.47 with integrators)."""
        out = np.zeros((self.n_aug, self.n_aug))
        out[:N_X, :N_X] = self.a(thesis_rho(self.parameterisation, p))
        out[:N_X, N_X:N_AUG] = self.input_block(p)
        out[N_X:N_AUG, N_X:N_AUG] = -self.prefilter_pole_rad_s * np.eye(N_U)
        for k, pos in enumerate(self.integrator_positions):
            out[N_AUG + k, pos] = 1.0
        return out

    def vector_field_lpv(self, x: np.ndarray, omega_rad_s: np.ndarray) -> np.ndarray:
        """A(p) x + B(p) u + c with p the box parameters of rho = scheduling_vector(x, u) (the
        model's parameterisation); equals design_vector_field."""
        p = params_from_rho(self.parameterisation, scheduling_vector(x, omega_rad_s))
        return (self.a(thesis_rho(self.parameterisation, p)) @ x
                + self.input_block(p) @ np.asarray(omega_rad_s, dtype=float) + self.c)

    def describe(self) -> str:
        return f"{self.parameterisation.value} parameters, {self.options.describe()}"
