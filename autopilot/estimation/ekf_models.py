"""Measurement models and the initial alignment of the EKF (pure functions, plain floats).

Each model returns what a scalar fusion needs: the innovation `z - h(x)`, the sparse Jacobian row
with respect to the error state (indices into δx = [δθ, δv, δp, δb_g, δb_a], see `ekf_core`) and
the observation variance. Equations: docs/estimation.md ("Fusion", "Alignment").
"""
from __future__ import annotations

import math

# error-state indices
I_THETA, I_VEL, I_POS, I_BG, I_BA = 0, 3, 6, 9, 12


def wrap_pi(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def tilt_from_accel(ax: float, ay: float, az: float) -> tuple[float, float]:
    """(roll, pitch) [rad] of a vehicle at rest from its specific force f = Rᵀ(-g e3) (docs eq. A1):
    φ = atan2(-f_y, -f_z), θ = atan2(f_x, √(f_y² + f_z²))."""
    return math.atan2(-ay, -az), math.atan2(ax, math.hypot(ay, az))


def quat_from_euler(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """q = q_z(ψ) q_y(θ) q_x(φ), w first."""
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def rotate_to_ned(q, v) -> tuple[float, float, float]:
    """R(q) v for v in FRD."""
    w, x, y, z = q
    a, b, c = v
    return ((1 - 2 * (y * y + z * z)) * a + 2 * (x * y - w * z) * b + 2 * (x * z + w * y) * c,
            2 * (x * y + w * z) * a + (1 - 2 * (x * x + z * z)) * b + 2 * (y * z - w * x) * c,
            2 * (x * z - w * y) * a + 2 * (y * z + w * x) * b + (1 - 2 * (x * x + y * y)) * c)


def yaw_from_mag(q_tilt, mag_frd, declination_rad: float) -> float:
    """Heading ψ [rad] of a vehicle with roll/pitch `q_tilt` (yaw 0) measuring `mag_frd` (docs A2):
    the field de-tilted to the level frame points at D - ψ, so ψ = D - atan2(m_e, m_n)."""
    mn, me, _ = rotate_to_ned(q_tilt, mag_frd)
    return wrap_pi(declination_rad - math.atan2(me, mn))


def heading_model(q, mag_frd, declination_rad: float, mag_noise_gauss: float, p_tilt=None):
    """Magnetic heading fusion (docs eq. F6-F9).

    The measured field rotated to NED with the estimated attitude, m̂ = R(q) m, points at the
    declination D̂ = atan2(m̂_e, m̂_n); the observation is the known declination D, so the
    innovation is D - D̂ (the tilt-compensated heading error). It is fused as a measurement of the
    heading alone, H = (0, 0, 1) on the NED attitude error (a rotation about down), as PX4's
    heading fusion does: the exact Jacobian,
    ∂D̂/∂δθ = (-m̂_n m̂_d, -m̂_e m̂_d, m̂_n² + m̂_e²) / (m̂_n² + m̂_e²), also has the tilt sensitivity
    that the field's inclination (~63° here: a factor ~2) gives a tilt-compensated heading; used as
    it is, magnetometer noise walked the tilt off along the direction that nothing else observes at
    rest. That sensitivity is instead counted as noise (a "consider" term): the heading variance
    is (σ_m / |m̂_h|)² + h_t P_tilt h_tᵀ with h_t the tilt part of the exact Jacobian and P_tilt
    (2, 2) the tilt covariance, σ_m = EKF2_MAG_NOISE.

    Returns (innovation, (i0, i1, i2), (h0, h1, h2), variance), or None where the horizontal field
    is under 0.05 gauss (no heading information).
    """
    mn, me, md = rotate_to_ned(q, mag_frd)
    h2 = mn * mn + me * me
    if h2 < 0.05 * 0.05:
        return None
    innov = wrap_pi(declination_rad - math.atan2(me, mn))
    var = mag_noise_gauss * mag_noise_gauss / h2
    if p_tilt is not None:
        tx, ty = -mn * md / h2, -me * md / h2
        var += tx * tx * p_tilt[0][0] + 2.0 * tx * ty * p_tilt[0][1] + ty * ty * p_tilt[1][1]
    return innov, (I_THETA, I_THETA + 1, I_THETA + 2), (0.0, 0.0, 1.0), var


def test_ratio(innov: float, s: float, gate: float) -> float:
    """EKF2's innovation test ratio innov² / (gate² S); > 1 fails the gate."""
    return innov * innov / (gate * gate * s)
