"""Rotor-lag compensation: the command that makes a first-order motor follow the planned speed.

The design model takes the rotor speeds to be the prefilter state, u = xu (thesis 3.42–3.46);
the vehicle's motors lag their command with a time constant tau (docs/conventions.md §2, `motor_tau_s`):
O' = (c - O) / tau. Over one period with the command c held (zero-order hold),

    O[k+1] = beta O[k] + (1 - beta) c[k],     beta = exp(-dt / tau),

so the command that brings a rotor from O[k] to a wanted O[k+1] in one period is the exact
one-period inverse c[k] = (O[k+1] - beta O[k]) / (1 - beta) (the same construction as the
prefilter feed-forward, `DiscretePrefilter.input_for`).

`MotorLagCompensator` applies that inverse to the feed-forward part only: the loop's rotor
command is the prefilter state xu[k+1] plus

    c_ref[k] - u_ref[k+1] = beta / (1 - beta) (u_ref[k+1] - u_ref[k])      (~ tau u_ref')

so a rotor that starts on the feed-forward u_ref[k] is on u_ref[k+1] one period later, and the
lag acts only on the (small) feedback correction, which the LMI design treats as unmodelled
dynamics. Compensating the feedback path too would multiply every feedback increment by
1 / (1 - beta) (5.5 at 250 Hz and 20 ms) with vertex gains of ~1e4: the rotors would saturate.
With tau = 0 it is the identity.
"""
from __future__ import annotations

import math



class MotorLagCompensator:
    """Feed-forward inverse of a first-order rotor lag (module docstring).

    Parameters
    ----------
    tau_s : motor time constant [s] (0: no compensation)
    dt_s : control period [s]
    omega_max_rad_s : rotor speed limit; commands are clipped to [0, omega_max]
    """

    def __init__(self, tau_s: float, dt_s: float, omega_max_rad_s: float):
        if not (math.isfinite(tau_s) and tau_s >= 0.0 and dt_s > 0.0):
            raise ValueError(f"need tau_s >= 0 and dt_s > 0, got {tau_s!r}, {dt_s!r}")
        self.tau_s = float(tau_s)
        self.beta = math.exp(-dt_s / tau_s) if tau_s > 0.0 else 0.0
        self.lead = self.beta / (1.0 - self.beta)
        self.omega_max_rad_s = float(omega_max_rad_s)

    def command(self, xu_next, u_ref_next, u_ref_now) -> list[float]:
        """Rotor command for the coming period: xu[k+1] + lead (u_ref[k+1] - u_ref[k]), clipped to
        [0, omega_max] (4 floats each; the readable numpy form is
        `autopilot.control.readable.motor_lag_command`)."""
        lead, hi = self.lead, self.omega_max_rad_s
        out = []
        for xn, un, uc in zip(xu_next, u_ref_next, u_ref_now):
            c = (un - uc) * lead + xn
            out.append(0.0 if c < 0.0 else hi if c > hi else c)  # NaN passes, as in np.clip
        return out
