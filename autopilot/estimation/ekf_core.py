"""The EKF's arithmetic, readable form: nominal-state propagation, covariance prediction and
scalar measurement fusion in plain matrix notation (docs/estimation.md gives every equation).

This is the reference; `ekf_fast` is the same arithmetic compiled with numba and written for
speed (block-sparse products), and a randomised test holds the two equal. Both modules expose the
same four functions with the same signatures and in-place semantics, so `ekf.Ekf` runs on either.

Layout
------
Nominal state `x` (16,): q_ned_frd [0:4] (w, x, y, z), vel_ned_m_s [4:7], pos_ned_m [7:10],
gyro bias [10:13] rad/s, accel bias [13:16] m/s².
Error state (15,): attitude error δθ [0:3] (a rotation vector in NED: q_true = Exp(δθ) ⊗ q),
δv [3:6], δp [6:9], δb_g [9:12], δb_a [12:15]. `P` (15, 15) is its covariance.
IMU row (8,): time_us, dt_s, gyro_frd_rad_s (3), accel_frd_m_s2 (3).
`noise` (4,): gyro noise [rad/s], accel noise [m/s²], gyro bias noise [rad/s²], accel bias
noise [m/s³] (EKF2_GYR_NOISE, EKF2_ACC_NOISE, EKF2_GYR_B_NOISE, EKF2_ACC_B_NOISE).
`var_bounds` (2, 15): smallest and largest variance kept per error state.
"""
from __future__ import annotations

import numpy as np

G_M_S2 = 9.80665
N_STATES = 16
N_ERR = 15


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b (w first)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw])


def quat_from_rotvec(theta: np.ndarray) -> np.ndarray:
    """Exp(θ): the unit quaternion of the rotation vector θ [rad]."""
    angle = float(np.sqrt(theta @ theta))
    if angle < 1e-12:
        q = np.array([1.0, 0.5 * theta[0], 0.5 * theta[1], 0.5 * theta[2]])
        return q / np.sqrt(q @ q)
    s = np.sin(0.5 * angle) / angle
    return np.array([np.cos(0.5 * angle), s * theta[0], s * theta[1], s * theta[2]])


def dcm(q: np.ndarray) -> np.ndarray:
    """R(q), v_ned = R v_frd."""
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def skew(v: np.ndarray) -> np.ndarray:
    """[v]×, so that [v]× u = v × u."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _nominal_step(x: np.ndarray, row: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One strapdown step: (x_next, R_mean, a_frd) for IMU row `row` (docs eq. P1-P4).

    ω = ω_m - b_g, a = f_m - b_a; q+ = q ⊗ Exp(ω dt); a_ned = ½(R(q) + R(q+)) a + g e3;
    v+ = v + a_ned dt; p+ = p + ½(v + v+) dt.
    """
    dt = row[1]
    omega = row[2:5] - x[10:13]
    accel = row[5:8] - x[13:16]
    q0 = x[0:4]
    q1 = quat_mul(q0, quat_from_rotvec(omega * dt))
    q1 = q1 / np.sqrt(q1 @ q1)
    r_mean = 0.5 * (dcm(q0) + dcm(q1))
    a_ned = r_mean @ accel + np.array([0.0, 0.0, G_M_S2])
    out = x.copy()
    out[0:4] = q1
    out[4:7] = x[4:7] + a_ned * dt
    out[7:10] = x[7:10] + 0.5 * (x[4:7] + out[4:7]) * dt
    return out, r_mean, accel


def transition_matrix(r_mean: np.ndarray, accel_frd: np.ndarray, dt: float) -> np.ndarray:
    """F = I + A dt of the error state (docs eq. P5)."""
    f = np.eye(N_ERR)
    f[0:3, 9:12] = -r_mean * dt
    f[3:6, 0:3] = -skew(r_mean @ accel_frd) * dt
    f[3:6, 12:15] = -r_mean * dt
    f[6:9, 3:6] = np.eye(3) * dt
    return f


def process_noise(noise: np.ndarray, dt: float) -> np.ndarray:
    """Q = diag((σ_g dt)² I, (σ_a dt)² I, 0, (σ_bg dt)² I, (σ_ba dt)² I) (docs eq. P6, EKF2's)."""
    d = np.concatenate([np.full(3, (noise[0] * dt) ** 2), np.full(3, (noise[1] * dt) ** 2), np.zeros(3),
                        np.full(3, (noise[2] * dt) ** 2), np.full(3, (noise[3] * dt) ** 2)])
    return np.diag(d)


def constrain_covariance(p: np.ndarray, var_bounds: np.ndarray) -> None:
    """Symmetrise P and clip its diagonal into [var_bounds[0], var_bounds[1]] (in place)."""
    p[:] = 0.5 * (p + p.T)
    idx = np.arange(N_ERR)
    p[idx, idx] = np.clip(p[idx, idx], var_bounds[0], var_bounds[1])


def predict(x: np.ndarray, p: np.ndarray, row: np.ndarray, noise: np.ndarray, var_bounds: np.ndarray) -> None:
    """Propagate state and covariance over one IMU sample, in place: P+ = F P Fᵀ + Q."""
    x_next, r_mean, accel = _nominal_step(x, row)
    f = transition_matrix(r_mean, accel, row[1])
    p[:] = f @ p @ f.T + process_noise(noise, row[1])
    constrain_covariance(p, var_bounds)
    x[:] = x_next


def propagate(x_out: np.ndarray, x: np.ndarray, buf: np.ndarray, start: int, count: int) -> None:
    """x_out = x propagated through `count` IMU rows of the ring `buf` from index `start` (the
    output predictor: the delayed-horizon state brought to the newest sample)."""
    y = x.copy()
    cap = buf.shape[0]
    for k in range(count):
        y, _, _ = _nominal_step(y, buf[(start + k) % cap])
    x_out[:] = y


def innovation_variance(p: np.ndarray, idx: np.ndarray, h: np.ndarray, r_var: float) -> float:
    """S = H P Hᵀ + R for a scalar measurement whose Jacobian row has h[j] at error state idx[j]."""
    hrow = np.zeros(N_ERR)
    np.add.at(hrow, idx, h)
    return float(hrow @ p @ hrow + r_var)


def inject(x: np.ndarray, dx: np.ndarray) -> None:
    """x ⊕ δx: q ← Exp(δθ) ⊗ q (normalised), the rest added (docs eq. F3)."""
    q = quat_mul(quat_from_rotvec(dx[0:3]), x[0:4])
    x[0:4] = q / np.sqrt(q @ q)
    x[4:16] += dx[3:15]


def fuse(x: np.ndarray, p: np.ndarray, idx: np.ndarray, h: np.ndarray, innov: float, s: float,
         var_bounds: np.ndarray) -> bool:
    """Scalar Kalman update with innovation `innov` = z - h(x) and its variance `s` (docs eq. F1-F2):
    K = P Hᵀ / S, P+ = P - K H P, x+ = x ⊕ K·innov. Returns False (nothing changed) when the update
    would make a variance negative."""
    hrow = np.zeros(N_ERR)
    np.add.at(hrow, idx, h)
    ph = p @ hrow
    k = ph / s
    p_new = p - np.outer(k, ph)
    if np.any(np.diag(p_new) < 0.0):
        return False
    p[:] = p_new
    constrain_covariance(p, var_bounds)
    inject(x, k * innov)
    return True
